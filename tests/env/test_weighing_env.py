"""PowderWeighing-v0: the Gymnasium contract, the reward, actions, loads and info (SPEC §3)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import powder_codesign  # noqa: F401  (registers the environment)
from powder_codesign import ToolDesign
from powder_codesign.env import ENV_ID
from powder_codesign.env.task import IN_DISTRIBUTION, TaskConfig
from powder_codesign.sim import fidelity_config
from powder_codesign.sim.loading import brim_full_particles, load_settings
from powder_codesign.sim.rollout import default_particles
from tests.conftest import fresh_bed_cache

SMALL = {"load_mg": (6.0, 8.0), "target_mg": 2.0}  # 120–160 particles: fast


@pytest.fixture(autouse=True, scope="module")
def _bed_cache(tmp_path_factory):
    # one fresh cache for the module: the tool's capacity and the beds are measured once, not per test
    yield from fresh_bed_cache(tmp_path_factory)


@pytest.mark.parametrize("fidelity", ["low", "high"])
def test_env_checker_passes(fidelity):
    env = gym.make("PowderWeighing-v0", fidelity=fidelity, **SMALL)
    check_env(env.unwrapped, skip_render_check=True)


def test_episode_has_ten_steps_and_the_return_telescopes():
    env = gym.make("PowderWeighing-v0", materials=["salt"], **SMALL)
    rng = np.random.default_rng(0)
    for seed in range(2):
        env.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        while not done:
            _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, size=2))
            total += reward
            steps += 1
            done = terminated or truncated
            assert not truncated
        assert steps == 10 and terminated
        assert total == pytest.approx(1.0 - info["error_mg"] / info["target_mg"], abs=1e-12)
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(2))


def test_actions_outside_the_box_are_clipped():
    a = gym.make("PowderWeighing-v0", **SMALL)
    b = gym.make("PowderWeighing-v0", **SMALL)
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(3):
        oa, ra, *_ = a.step(np.array([7.0, 9.0]))
        ob, rb, *_ = b.step(np.array([1.0, 1.0]))
        assert np.array_equal(oa, ob) and ra == rb


def test_info_observation_and_load_scaling():
    env = gym.make("PowderWeighing-v0", design="simbohb-b")
    obs, info = env.reset(seed=1, options={"n_particles": 150})
    for key in ("dispensed_mg", "error_mg", "spilled_mg", "material", "target_mg"):
        assert key in info
    assert obs.dtype == np.float32 and obs.shape == (3,)
    assert obs[0] == 0.0 and obs[1] == pytest.approx(1.0) and obs[2] == 0.0
    standard = gym.make("PowderWeighing-v0")
    ratio = ToolDesign.preset("simbohb-b").capacity() / ToolDesign().capacity()
    lo_b, hi_b = env.unwrapped.particle_range
    lo_s, hi_s = standard.unwrapped.particle_range
    # the default load is a scoop: 80–100 % of the tool's measured capacity (SPEC §3)
    full = brim_full_particles(ToolDesign(), load_settings())  # counted at one setting for both fidelities
    assert (lo_s, hi_s) == (round(0.8 * full), full)
    assert 40.0 < lo_s * 0.05 < hi_s * 0.05 < 80.0  # mg: a micro-spoon's scoop
    # both counts are rounded: the standard's 80 % before the scaling (up to half a particle, times ratio),
    # the scaled capacity and its 80 % after it (half a particle each)
    assert lo_b == pytest.approx(lo_s * ratio, abs=1 + ratio / 2) and hi_b == pytest.approx(hi_s * ratio, abs=1)


def test_a_load_in_mg_overrides_the_fill_and_scales_with_capacity():
    config = fidelity_config("low")
    big = ToolDesign(1.5, 1.5)
    ratio = big.capacity() / ToolDesign().capacity()
    assert TaskConfig(load_mg=(40.0, 60.0)).particle_range(ToolDesign(), config) == (800, 1200)  # 0.05 mg each
    lo, hi = TaskConfig(load_mg=(40.0, 60.0)).particle_range(big, config)
    assert lo == pytest.approx(800 * ratio, abs=1) and hi == pytest.approx(1200 * ratio, abs=1)
    full = brim_full_particles(ToolDesign(), load_settings())
    assert TaskConfig(fill=0.5).particle_range(ToolDesign(), config) == (round(0.5 * full),) * 2
    env = gym.make("PowderWeighing-v0", **SMALL).unwrapped
    assert env.particle_range == (120, 160)
    for bad in ({"fill": (0.9, 0.8)}, {"fill": 1.5}, {"fill": 0.0}):
        with pytest.raises(ValueError, match="fill"):
            TaskConfig(**bad)


def test_materials_and_targets_are_drawn_uniformly_and_reproducibly():
    env = gym.make("PowderWeighing-v0", target_mg=(5.0, 25.0), **{"load_mg": SMALL["load_mg"]})
    seen, targets = set(), []
    for seed in range(40):
        _, info = env.reset(seed=seed)
        seen.add(info["material"])
        targets.append(info["target_mg"])
    assert seen == {"sand", "salt", "sugar", "semolina"}
    assert 5.0 <= min(targets) < max(targets) <= 25.0
    _, first = env.reset(seed=3)
    _, again = env.reset(seed=3)
    assert first == again


def test_bad_arguments_are_clear():
    with pytest.raises(ValueError, match="materials"):
        gym.make("PowderWeighing-v0", materials=["gravel"])
    with pytest.raises(ValueError, match="fidelity"):
        gym.make("PowderWeighing-v0", fidelity="medium")
    with pytest.raises(ValueError, match="target_mg"):
        gym.make("PowderWeighing-v0", target_mg=(20.0, 10.0))


def test_rgb_rendering_shows_the_scene():
    env = gym.make("PowderWeighing-v0", render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 5


def test_maximal_actions_reach_the_default_dose_of_every_in_distribution_powder():
    # SPEC §3: the defaults let a controller dispense 15 mg of every in-distribution material within 10
    # steps (standard tool, middle load: a 90 % fill); and the 28° sand dispenses more than the 41° semolina.
    env = gym.make(ENV_ID).unwrapped
    middle = default_particles(ToolDesign(), fidelity_config("low"))
    assert env.particle_range[0] < middle < env.particle_range[1]
    dispensed = {}
    for name in IN_DISTRIBUTION:
        env.reset(seed=0, options={"material": name, "parameter_set": 0, "n_particles": middle})
        for _ in range(10):
            *_, info = env.step(np.ones(2, dtype=np.float32))
        dispensed[name] = info["dispensed_mg"]
    assert min(dispensed.values()) >= 15.0, dispensed
    assert dispensed["sand"] > dispensed["semolina"], dispensed


def test_the_twins_shake_time_is_a_task_parameter():
    """``shake_time_s`` (a bench parameter, SPEC §2.2's design effects): the shake's peak acceleration is
    2π d / T², 7.54 m/s² for 3 mm at the default 0.05 s and a quarter of it at 0.1 s; too short a time for the
    arm's limits is refused naming the field; an old record without the field reads as the default."""
    peaks = []
    for shake_time in (0.05, 0.1):
        task = TaskConfig(materials=("salt",), shake_time_s=shake_time, **SMALL)
        env = gym.make("PowderWeighing-v0", task=task)
        env.reset(seed=0)
        env.step(np.array([1.0, 1.0], dtype=np.float32))
        peaks.append(env.unwrapped.sim.peaks.acceleration_m_s2)
    assert peaks[0] == pytest.approx(2 * np.pi * 0.003 / 0.05**2, rel=0.01)
    assert peaks[1] == pytest.approx(peaks[0] / 4, rel=0.01)
    with pytest.raises(ValueError, match=r"shake_time_s: a 3 mm shake out and back in 0.02 s each is beyond .*9 m/s²"):
        TaskConfig(shake_time_s=0.02)
    with pytest.raises(ValueError, match=r"max_shake_mm: a 4 mm shake out and back in 0.05 s each is beyond"):
        TaskConfig(max_shake_mm=4.0)
    with pytest.raises(ValueError, match=r"shake_time_s: 5.6e\+102 s is not allowed; a retraction takes at most 1 s"):
        TaskConfig(shake_time_s=5.6e102)
    old = {k: v for k, v in TaskConfig().to_dict().items() if k != "shake_time_s"}
    assert TaskConfig.from_dict(old) == TaskConfig() and TaskConfig(shake_time_s=0.1).to_dict()["shake_time_s"] == 0.1
