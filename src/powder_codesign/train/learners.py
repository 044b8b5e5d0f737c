"""The Stable-Baselines3 model a :class:`~powder_codesign.train.settings.LearnerSettings` describes: SAC (with
DroQ's dropout and layer-norm critics if asked), or sb3-contrib's TQC or CrossQ. Imported only to train."""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.sac.policies import SACPolicy

from powder_codesign.train.settings import LearnerSettings


class DroQCritic(ContinuousCritic):
    """SB3's twin Q-networks with dropout and layer normalisation after each hidden layer (linear → dropout →
    layer norm → ReLU, as in Hiraoka et al. 2022, "Dropout Q-functions for doubly efficient RL")."""

    def __init__(self, *args: Any, dropout: float = 0.01, layer_norm: bool = True, **kwargs: Any):
        super().__init__(*args, **kwargs)
        extras: list[Any] = []
        if dropout > 0:
            extras.append(lambda _features: torch.nn.Dropout(dropout))
        if layer_norm:
            extras.append(torch.nn.LayerNorm)
        activation = kwargs.get("activation_fn", torch.nn.ReLU)
        inputs = int(kwargs["features_dim"]) + int(self.action_space.shape[0])
        self.q_networks = []
        for index in range(self.n_critics):
            q_net = torch.nn.Sequential(*create_mlp(inputs, 1, kwargs["net_arch"], activation,
                                                    post_linear_modules=extras))
            self.add_module(f"qf{index}", q_net)  # replaces the plain network of the same name
            self.q_networks.append(q_net)


class DroQPolicy(SACPolicy):
    """SAC's policy with :class:`DroQCritic` critics.

    :param critic_dropout: the critics' dropout probability.
    :param critic_layer_norm: layer normalisation in the critics.
    """

    def __init__(self, *args: Any, critic_dropout: float = 0.01, critic_layer_norm: bool = True, **kwargs: Any):
        self._droq = {"dropout": float(critic_dropout), "layer_norm": bool(critic_layer_norm)}  # read by _build
        super().__init__(*args, **kwargs)

    def make_critic(self, features_extractor: Any = None) -> DroQCritic:
        kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return DroQCritic(**kwargs, **self._droq).to(self.device)


def algorithm_class(settings: LearnerSettings) -> type:
    """The SB3 class that trains with *settings*."""
    if settings.algorithm == "tqc":
        from sb3_contrib import TQC

        return TQC
    if settings.algorithm == "crossq":
        from sb3_contrib import CrossQ

        return CrossQ
    return SAC


def make_model(settings: LearnerSettings, env: Any, seed: int, steps_per_episode: int,
               tensorboard_log: str | None = None) -> Any:
    """A fresh, untrained model for *env* (a Gymnasium env or an SB3 ``VecEnv``)."""
    s = settings
    common: dict[str, Any] = dict(
        learning_rate=s.learning_rate, batch_size=s.batch_size, gradient_steps=s.gradient_steps,
        learning_starts=s.learning_starts_episodes * steps_per_episode, gamma=s.gamma,
        ent_coef=s.ent_coef, target_entropy=s.target_entropy, seed=seed, device="cpu",
        tensorboard_log=tensorboard_log, verbose=0)
    policy_kwargs: dict[str, Any] = {"net_arch": list(s.net_arch), "n_critics": s.n_critics}
    policy: Any = "MlpPolicy"
    if s.algorithm == "tqc":
        common.update(tau=s.tau, top_quantiles_to_drop_per_net=s.top_quantiles_to_drop)
        policy_kwargs["n_quantiles"] = s.n_quantiles
    elif s.algorithm == "sac":
        common["tau"] = s.tau
        if s.critic_dropout > 0 or s.critic_layer_norm:
            policy = DroQPolicy
            policy_kwargs.update(critic_dropout=s.critic_dropout, critic_layer_norm=s.critic_layer_norm)
    return algorithm_class(s)(policy, env, policy_kwargs=policy_kwargs, **common)
