"""Export a trained policy's deterministic action (SAC, TQC, CrossQ or DroQ) to ONNX, with its scaling in a JSON
sidecar (SPEC §7).

The graph is the actor's mean through tanh (what ``model.predict(obs, deterministic=True)`` returns for
a Box action space), followed by Stable-Baselines3's rescaling from [−1, 1] to the action space. The
export checks itself: onnxruntime and PyTorch must agree on random observations before anything is written.
torch, Stable-Baselines3 and onnx are imported only when exporting.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.deploy.onnx_policy import (
    INPUT_NAME,
    OUTPUT_NAME,
    PolicyScaling,
    PolicySidecar,
    file_sha256,
    sidecar_path,
)
from powder_codesign.errors import InputError
from powder_codesign.utils.io import atomic_write_bytes

#: Lowest opset accepted (the legacy exporter supports up to 20).
MIN_OPSET = 17
MAX_OPSET = 20


def _actor_module(policy: Any, low: np.ndarray, high: np.ndarray):
    import torch

    class DeterministicActor(torch.nn.Module):
        """Observation batch → deterministic action, rescaled (or clipped) as SB3's ``predict`` does."""

        def __init__(self) -> None:
            super().__init__()
            self.actor = policy.actor
            self.squash = bool(policy.squash_output)
            self.register_buffer("action_low", torch.as_tensor(low, dtype=torch.float32))
            self.register_buffer("action_high", torch.as_tensor(high, dtype=torch.float32))

        def forward(self, observation: torch.Tensor) -> torch.Tensor:
            action = self.actor(observation, deterministic=True)
            if self.squash:
                return self.action_low + 0.5 * (action + 1.0) * (self.action_high - self.action_low)
            return torch.maximum(torch.minimum(action, self.action_high), self.action_low)

    return DeterministicActor().eval()


def _check_observations(scaling: PolicyScaling, n: int, seed: int) -> np.ndarray:
    """*n* observations uniform in the observation box, its corners first."""
    low, high = np.asarray(scaling.observation_low), np.asarray(scaling.observation_high)
    corners = np.array([[low[i] if (k >> i) & 1 == 0 else high[i] for i in range(3)] for k in range(8)])
    rng = np.random.default_rng(seed)
    random = rng.uniform(low, high, size=(max(n - len(corners), 0), 3))
    return np.concatenate([corners, random])[:n].astype(np.float32)


def export_policy(run: Any, out: str | Path, *, opset: int = MIN_OPSET, check_observations: int = 1000,
                  tolerance: float = 1e-5, seed: int = 0) -> PolicySidecar:
    """Export the deterministic policy of *run* (a ``TrainingRun`` or its folder) to *out* (``.onnx``) and
    write the sidecar ``<out>.json``.

    :param opset: ONNX opset, 17–20.
    :param check_observations: random observations on which onnxruntime must match PyTorch.
    :param tolerance: largest allowed |ONNX − torch| action difference; above it nothing is written.
    :returns: the sidecar (its ``check`` holds the measured difference).
    """
    if isinstance(opset, bool) or not isinstance(opset, int) or not MIN_OPSET <= opset <= MAX_OPSET:
        raise InputError(f"opset: {opset!r} is not allowed; choose an integer in [{MIN_OPSET}, {MAX_OPSET}]")
    if isinstance(check_observations, bool) or not isinstance(check_observations, int) or check_observations < 8:
        raise InputError(f"check_observations: {check_observations!r} must be an integer ≥ 8")
    out = Path(out)
    if out.suffix != ".onnx":
        raise InputError(f"out: {str(out)!r} must end in .onnx")
    if isinstance(run, (str, Path)):
        from powder_codesign.train import TrainingRun

        run = TrainingRun.from_folder(run)
    state = run.state()
    if state is None:
        raise InputError(f"run: {run.folder} holds no training checkpoint (checkpoint.json)")

    from gymnasium import spaces

    env = run.make_env()
    try:
        task = env.unwrapped.task
        obs_space, action_space = env.observation_space, env.action_space
    finally:
        env.close()
    if not (isinstance(action_space, spaces.Box) and action_space.shape == (2,)
            and isinstance(obs_space, spaces.Box) and obs_space.shape == (3,)):
        raise InputError(f"run: spaces {obs_space} → {action_space} are not the weighing task's (3,) → (2,) boxes")
    from powder_codesign.sim.simulator import MAX_PITCH_DEG

    scaling = PolicyScaling(target_scale_mg=task.target_scale, max_pitch_deg=MAX_PITCH_DEG,
                            max_incline_deg=task.max_incline_deg, max_shake_mm=task.max_shake_mm,
                            observation_low=tuple(obs_space.low.tolist()),
                            observation_high=tuple(obs_space.high.tolist()))

    import onnxruntime as ort
    import torch

    model = run.load_model(best=True)
    model.policy.set_training_mode(False)
    module = _actor_module(model.policy, action_space.low, action_space.high)
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation and tracer warnings
        with torch.no_grad():
            torch.onnx.export(module, (torch.zeros(1, 3),), buffer, input_names=[INPUT_NAME],
                              output_names=[OUTPUT_NAME], opset_version=opset, dynamo=False,
                              dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}})
    data = buffer.getvalue()

    observations = _check_observations(scaling, check_observations, seed)
    session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    (onnx_actions,) = session.run([OUTPUT_NAME], {INPUT_NAME: observations})
    torch_actions, _ = model.predict(observations, deterministic=True)
    diff = float(np.max(np.abs(onnx_actions - torch_actions)))
    if not diff <= tolerance:
        raise RuntimeError(f"export of {run.folder}: ONNX and PyTorch actions differ by up to {diff:.3g} "
                           f"(> tolerance {tolerance:g}); nothing was written")

    import stable_baselines3

    atomic_write_bytes(out, data)
    sidecar = PolicySidecar(
        scaling=scaling, design_key=run.design.key, design=run.design.to_dict(),
        run_folder=str(Path(run.folder).resolve()), run_state=state, onnx_sha256=file_sha256(out), opset=opset,
        task={**task.to_dict(), "fidelity": state.get("fidelity")},
        check={"max_abs_diff": diff, "observations": len(observations), "tolerance": tolerance,
               "torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__,
               "onnxruntime": ort.__version__},
    )
    sidecar.write(sidecar_path(out))
    return sidecar
