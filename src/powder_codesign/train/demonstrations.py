"""Demonstrations: episodes of the scripted baseline that fill a fresh run's replay buffer before it learns.

On the twin a random policy never doses: the micro-spoon pours only once it is tilted by 25–40°, and ten
uniform random pitch changes of at most ±5° (clipped at level) rarely get there, so a learner that starts
from random actions sees no reward at all (measured on the standard tool: SAC dispensed nothing in 328 of its
330 episodes, DroQ at most 0.05 mg in any of its first 140; docs/train.md). An off-policy learner can learn
from any behaviour's transitions, so a few episodes of the scripted controller, with Gaussian noise on its
actions for variety, give the critics rewarded transitions from the start (as RLPD, Ball et al. 2023,
starts from prior data).
They are training episodes like the others: they count towards the budget and the learning curve.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from powder_codesign.train.baseline import ScriptedController

#: Offset of the demonstrations' episode seeds from the run's seed: a stream of their own, so that the
#: training environments' episodes are the same with and without demonstrations.
SEED_OFFSET = 1_000_003


def add_demonstrations(model: Any, make_env: Callable[[], gym.Env], episodes: int, noise: float, seed: int,
                       on_episode: Callable[[str, float], None] | None = None) -> None:
    """Run *episodes* episodes of :class:`ScriptedController` (its actions plus N(0, *noise*²), clipped to the
    action box) and add every transition to *model*'s replay buffer.

    The buffer takes one transition per environment at a time, so the episodes run in rounds of the model's
    number of environments (*episodes* is a multiple of it), each in its own environment from *make_env*.

    :param on_episode: called with each finished episode's material and final error (mg).
    """
    buffer = model.replay_buffer
    n = buffer.n_envs
    if episodes % n:
        raise ValueError(f"demonstration_episodes: {episodes} must be a multiple of n_envs ({n})")
    rng = np.random.default_rng(seed + SEED_OFFSET)
    envs = [make_env() for _ in range(n)]
    try:
        for _ in range(episodes // n):
            controllers = [ScriptedController() for _ in range(n)]
            obs = np.array([env.reset(seed=int(rng.integers(2**31)))[0] for env in envs])
            done = np.zeros(n, dtype=bool)
            while not done.all():
                actions = np.array([c(o) for c, o in zip(controllers, obs)], dtype=np.float32)
                actions = np.clip(actions + rng.normal(0.0, noise, actions.shape), -1.0, 1.0).astype(np.float32)
                steps = [env.step(a) for env, a in zip(envs, actions)]
                next_obs = np.array([s[0] for s in steps])
                rewards = np.array([s[1] for s in steps], dtype=np.float32)
                done = np.array([s[2] or s[3] for s in steps])
                infos = [dict(s[4]) for s in steps]
                buffer.add(obs, next_obs, actions, rewards, done, infos)
                obs = next_obs
            if on_episode is not None:
                for info in infos:
                    on_episode(str(info["material"]), float(info["error_mg"]))
    finally:
        for env in envs:
            env.close()
