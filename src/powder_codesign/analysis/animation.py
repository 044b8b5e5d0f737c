"""An animation of a design at work: one episode of ``PowderWeighing-v0`` driven by the design's trained
policy (its first seed), or by the scripted baseline when the run no longer holds the policy; one frame
at the start and after each step (:mod:`powder_codesign.viz.frames`)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from powder_codesign.analysis.curves import policy_root
from powder_codesign.analysis.runfolder import RunData
from powder_codesign.env import ENV_ID
from powder_codesign.search.registry import TrialRecord
from powder_codesign.sim.config import Fidelity
from powder_codesign.train import ScriptedController, TrainingRun
from powder_codesign.viz.frames import gif_bytes

FPS = 2.0


@dataclass(frozen=True)
class Animation:
    """A GIF and what it shows."""

    gif: bytes
    key: str
    controller: str
    fidelity: str
    material: str
    error_mg: float
    frames: int


def _controller(run: RunData, record: TrialRecord):
    root = policy_root(run, record)
    if root is not None and record.seeds:
        policy = TrainingRun(root, record.tool, record.seeds[0], fidelity=run.config.fidelity,
                             task=run.config.task, settings=run.config.learner)
        state = policy.state()
        if state is not None:
            return policy.controller(), (f"{policy.settings.algorithm.upper()} policy (seed {record.seeds[0]}, "
                                         f"{state['episodes']} episodes)")
    return ScriptedController(), "scripted baseline (the run holds no policy for this design)"


def rollout_animation(run: RunData, record: TrialRecord, fidelity: str = Fidelity.HIGH, seed: int = 0) -> Animation:
    """One episode of *record*'s design in *fidelity* with its policy, on the run's first material."""
    controller, label = _controller(run, record)
    env = gym.make(ENV_ID, design=record.tool, fidelity=fidelity, render_mode="rgb_array", task=run.config.task)
    try:
        material = env.unwrapped.task.materials[0]
        obs, info = env.reset(seed=seed, options={"material": material})
        frames = [env.render()]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(controller(obs))
            frames.append(env.render())
            done = terminated or truncated
    finally:
        env.close()
    return Animation(gif_bytes(frames, fps=FPS, hold_last_s=1.5), record.key, label, fidelity, material,
                     float(info["error_mg"]), len(frames))
