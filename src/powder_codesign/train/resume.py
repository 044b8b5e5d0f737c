"""What a checkpoint keeps besides the networks, so that a resumed run continues exactly where it stopped,
and loading that needs no unpickling:

- the random streams: PyTorch's, NumPy's and Python's global generators (SB3 samples actions and
  minibatches from them), the action space's (random actions before learning starts) and each environment's
  as it was when its pending episode was drawn (``rng.json``; one state, or a list of them for several
  environments);
- the replay buffer's filled part as plain arrays (``replay_buffer.npz``, read with ``allow_pickle=False``);
- the networks and optimisers from SB3's ``model.zip`` through ``torch.load(weights_only=True)`` (SB3's own
  loader without its data part, which is cloudpickle), and SB3's counters from the checkpoint's state.
"""

from __future__ import annotations

import base64
import json
import random
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.errors import InputError

BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")


def rng_state(model: Any) -> dict[str, Any]:
    """Every random stream the next episode and update draw from (JSON-ready)."""
    import torch

    name, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    return {
        "torch": base64.b64encode(torch.get_rng_state().numpy().tobytes()).decode("ascii"),
        "numpy": [name, keys.tolist(), int(pos), int(has_gauss), float(cached)],
        "python": [version, list(internal), gauss],
        "action_space": model.action_space.np_random.bit_generator.state,
        "episode": _episode_states(model),
    }


def restore_rng(model: Any, state: dict[str, Any]) -> None:
    """Set every stream to *state* and draw the pending episode again (the model's next observation)."""
    import torch

    try:
        torch.set_rng_state(torch.from_numpy(np.frombuffer(base64.b64decode(state["torch"]), dtype=np.uint8).copy()))
        name, keys, pos, has_gauss, cached = state["numpy"]
        np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
        version, internal, gauss = state["python"]
        random.setstate((version, tuple(internal), gauss))
        model.action_space.np_random.bit_generator.state = state["action_space"]
        episodes = state["episode"] if isinstance(state["episode"], list) else [state["episode"]]
        if len(episodes) != model.env.num_envs:
            raise ValueError(f"{len(episodes)} environment states for {model.env.num_envs} environments")
        for index, episode in enumerate(episodes):
            model.env.env_method("replay_episode", episode, indices=[index])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise InputError(f"rng: the saved random state is malformed ({type(exc).__name__}: {exc})") from None
    model.env._reset_seeds()  # the next reset continues the stream instead of reseeding it
    model._last_obs = model.env.reset()
    model._last_episode_starts = np.ones((model.env.num_envs,), dtype=bool)


def _episode_states(model: Any) -> dict[str, Any] | list[dict[str, Any]]:
    """The random state each environment drew its pending episode from (a single one for one environment)."""
    states = model.env.get_attr("episode_rng_state")
    return states[0] if len(states) == 1 else states


def write_rng(path: Path, model: Any) -> None:
    path.write_text(json.dumps(rng_state(model)), encoding="utf-8")


def save_buffer(buffer: Any, path: Path) -> None:
    """The filled part of an SB3 ``ReplayBuffer`` as plain arrays."""
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {f: getattr(buffer, f)[:n] for f in BUFFER_FIELDS if getattr(buffer, f, None) is not None}
    with open(path, "wb") as fh:
        np.savez(fh, pos=np.int64(buffer.pos), full=np.bool_(buffer.full), **arrays)


def load_buffer(buffer: Any, path: Path) -> None:
    """Fill an empty SB3 ``ReplayBuffer`` (of the same spaces and size) from :func:`save_buffer`'s file."""
    with np.load(path, allow_pickle=False) as data:
        for f in BUFFER_FIELDS:
            target = getattr(buffer, f, None)
            if target is None or f not in data:
                continue
            values = data[f]
            if values.shape[1:] != target.shape[1:] or len(values) > len(target):
                raise InputError(f"{path}: {f} has shape {values.shape}, the buffer holds {target.shape}")
            target[: len(values)] = values
        buffer.pos, buffer.full = int(data["pos"]), bool(data["full"])


def load_weights(model: Any, path: Path) -> None:
    """Networks, optimisers and the learnt entropy coefficient from SB3's *path* (``model.zip``) into *model*,
    with ``torch.load(weights_only=True)``: nothing in the file is unpickled as code."""
    from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr

    _, params, variables = load_from_zip_file(str(path), device="cpu", load_data=False)
    model.set_parameters(params, exact_match=True, device="cpu")
    for name, value in (variables or {}).items():
        if value is not None:
            recursive_setattr(model, f"{name}.data", value.data)


def restore_counters(model: Any, state: dict[str, Any]) -> None:
    for name in COUNTERS:
        setattr(model, name, int(state["sb3"][name]))


def counters(model: Any) -> dict[str, int]:
    return {name: int(getattr(model, name)) for name in COUNTERS}
