"""Bad input to the environment and the simulator: a ValueError naming the field, never a crash (issue #15)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import powder_codesign  # noqa: F401  (registers the environment)
from powder_codesign.env.task import TaskConfig
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim.materials import ParticleParams

SMALL = {"load_mg": (6.0, 8.0), "target_mg": 2.0}


@pytest.fixture(autouse=True)
def _bed_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("POWDER_CODESIGN_CACHE", str(tmp_path / "cache"))


def test_a_nan_action_is_a_value_error_not_a_segfault(tmp_path):
    """Before: exit 139 (segmentation fault) in the kernel. Run in a child so that a crash fails the test."""
    code = (
        "import numpy as np, gymnasium as gym, powder_codesign\n"
        "env = gym.make('PowderWeighing-v0', load_mg=(6.0, 8.0), target_mg=2.0)\n"
        "env.reset(seed=0)\n"
        "for a in ([np.nan, 0.0], [0.0, np.nan]):\n"
        "    try:\n"
        "        env.step(np.array(a))\n"
        "    except ValueError as e:\n"
        "        print('ValueError', e)\n"
        "env.step(np.zeros(2))\n"
        "print('alive')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          env={"POWDER_CODESIGN_CACHE": str(tmp_path), "PATH": "/usr/bin:/bin",
                               "PYTHONPATH": ":".join(sys.path)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("ValueError action:") == 2 and done.stdout.rstrip().endswith("alive")


@pytest.mark.parametrize("action", [[np.inf, 0.0], [0.0, -np.inf], [1.0], [1.0, 2.0, 3.0], ["a", "b"], "0.5",
                                    None, [[0.1, 0.2], [0.3, 0.4]], {"a": 1}, [True, False]])
def test_bad_actions_are_value_errors_and_leave_the_episode_usable(action):
    env = gym.make("PowderWeighing-v0", **SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: .* is not allowed; give two finite numbers"):
        env.step(action)
    assert env.unwrapped.steps_done == 0
    env.step(np.array([[0.5, -1.0]]))  # a (1, 2) batch of one is still accepted


@pytest.mark.parametrize("method, args", [("step", (np.nan, 0.0)), ("step", (0.0, np.inf)), ("incline", (np.nan,)),
                                          ("shake", (np.nan,)), ("step", ("1", 0.0))])
def test_the_simulator_rejects_non_finite_motions(method, args):
    sim = PowderSim(ToolDesign(), fidelity_config("low"))
    sim.load(np.array([[0.0, 0.0, -1.0]]), ParticleParams())
    with pytest.raises(ValueError, match="must be a finite number"):
        getattr(sim, method)(*args)


@pytest.mark.parametrize("field, value", [("target_mg", "15"), ("target_mg", b"15"), ("target_mg", np.nan),
                                          ("target_mg", (np.nan, 5.0)), ("target_mg", (1.0, np.inf)),
                                          ("target_mg", True), ("target_mg", ("1", "5")), ("target_mg", (5, 1)),
                                          ("target_mg", None), ("target_mg", {"a": 1}), ("load_mg", "40,60"),
                                          ("load_mg", (40.0, 60.0, 80.0)), ("load_mg", -1.0),
                                          ("materials", 5), ("materials", [1, 2]), ("materials", []),
                                          ("steps", True), ("steps", 2.5), ("max_incline_deg", np.nan),
                                          ("max_shake_mm", np.inf), ("max_shake_mm", "3")])
def test_bad_task_fields_are_value_errors_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}: "):
        TaskConfig(**{field: value})


def test_a_string_target_is_rejected_by_gym_make():
    """Before: target_mg="15" gave the range (1.0, 5.0) built from the string's characters."""
    with pytest.raises(ValueError, match="target_mg: '15' must be a number or a \\(low, high\\) pair"):
        gym.make("PowderWeighing-v0", target_mg="15")
    assert TaskConfig(target_mg=np.float32(15.0)).target_mg == (15.0, 15.0)
    assert TaskConfig(target_mg=[10, 20]).target_mg == (10.0, 20.0)


def test_a_drawn_load_never_asks_for_more_particles_than_the_settled_bed_holds():
    """Before: config-6 in high fidelity drew 4723 particles from a bed that kept 4722 after settling."""
    env = gym.make("PowderWeighing-v0", load_mg=(6.0, 6.0), target_mg=2.0, materials=["salt"]).unwrapped
    n = env.particle_range[1]
    env.reset(seed=0)  # settles the bed of n particles
    bed = env._beds[("salt", env.parameter_set)]
    env._beds[("salt", env.parameter_set)] = bed[: n - 1]  # as if settling had lost one over the rim
    env.reset(seed=0, options={"parameter_set": env.parameter_set})
    assert len(env.sim.pos) == n - 1
    with pytest.raises(ValueError, match=f"n_particles: {n} must be in \\[1, {n - 1}\\]"):
        env.reset(seed=0, options={"parameter_set": env.parameter_set, "n_particles": n})


@pytest.mark.parametrize("fidelity", ["low", "high"])
def test_every_preset_builds_in_both_fidelities_and_its_largest_load_fits_the_bowl(fidelity):
    """Without simulating: the environment of every preset builds and the lattice that the bed settles from
    holds its largest load (the draw is then capped at the settled bed, test above)."""
    from powder_codesign.morphology.presets import PRESETS
    from powder_codesign.sim.loading import lattice_fill

    for name in PRESETS:
        env = gym.make("PowderWeighing-v0", design=name, fidelity=fidelity).unwrapped
        lo, hi = env.particle_range
        assert 1 <= lo <= hi
        points = lattice_fill(env.design, hi, fidelity_config("low").radius_mm, np.random.default_rng(0))
        assert len(points) == hi, name
