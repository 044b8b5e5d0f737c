"""Frames, animations and scripted rollouts of the simulator (SPEC §3 "Rendering"), on small loads."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import re

import numpy as np
import pytest
from PIL import Image

from powder_codesign import ToolDesign
from powder_codesign.sim.motion import MotionConfig
from powder_codesign.sim.rollout import CSV_FIELDS, parse_actions, rollout, summary
from powder_codesign.sim.snapshot import Snapshot, tool_to_world
from powder_codesign.viz.frames import FrameRenderer, gif_bytes, render_rgb
from powder_codesign.viz.rollout import mass_plot_png, rollout_frames, write_rollout_gif
from tests.sim.accounting import counted
from tests.sim.conftest import FREE, loaded_sim, run_actions, tilt_to

# feasible steps (3°, 3 mm: within the arm's limits, SPEC §2.2): 300 particles start to leave the micro-spoon at
# the fourth
TIP_DOWN = [(3.0, 3.0)] * 5


def test_tool_to_world_pitches_about_the_tip_as_the_kernel_does():
    theta = math.radians(30.0)
    a = 8.0
    tip, x_hat = tool_to_world(np.array([[a, 0.0, 0.0], [a + 1.0, 0.0, 0.0]]), theta, a)
    assert tip == pytest.approx([0.0, 0.0, 0.0])
    assert x_hat == pytest.approx([math.cos(theta), 0.0, -math.sin(theta)])
    # the shake's shift moves the tool along its own axis
    assert tool_to_world(np.array([[a, 0.0, 0.0]]), theta, a, -2.0)[0] == pytest.approx(-2.0 * x_hat)
    sim = loaded_sim(n=200)
    tilt_to(sim, 12.0)
    sim.step(0.0, 0.0)
    assert tool_to_world(sim.positions(), sim.pitch, sim.pivot_x) == pytest.approx(sim.world_positions())


def test_a_frame_is_an_image_of_the_renderer_shape_and_shows_powder_moving():
    sim = loaded_sim(n=300)
    renderer = FrameRenderer(sim.design, sim.config)
    snap = Snapshot.capture(sim)
    frame = renderer.render(snap)  # its time: benchmarks/render_speed.py (no wall-clock bounds in tests)
    assert frame.dtype == np.uint8 and frame.shape == renderer.shape
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # not blank
    # the same instant with the powder lowered by 2 mm: only the powder differs
    moved = renderer.render(dataclasses.replace(snap, in_tool=snap.in_tool - np.array([0.0, 0.0, 2.0])))
    assert (moved != frame).any(axis=2).sum() > 100
    assert np.array_equal(renderer.render(snap), frame)  # redrawing is repeatable
    # and after steps that tip powder out of the tool
    run_actions(sim, TIP_DOWN)
    later = render_rgb(sim)
    assert later.shape == frame.shape and (later != frame).any(axis=2).sum() > 100


def test_the_side_view_alone_is_narrower_and_both_fidelities_show_the_vial():
    low, side_only = loaded_sim(n=200), FrameRenderer(ToolDesign(), loaded_sim(n=200).config, top=False)
    both = FrameRenderer(low.design, low.config)
    high = FrameRenderer(low.design, loaded_sim(n=200, fidelity="high").config)
    assert side_only.shape[1] < both.shape[1] and side_only.shape[0] == both.shape[0]
    # the vial counts in both fidelities (SPEC §2.2), so both draw it: the frame reaches down to it
    assert high.shape == both.shape
    assert FrameRenderer(low.design, low.config.replace(vial_drop_mm=20.0)).shape[0] < both.shape[0]
    frame = high.render(Snapshot.capture(loaded_sim(n=200, fidelity="high")))
    assert frame.shape == high.shape


def test_a_single_instant_per_step_is_exactly_an_episode():
    ro = rollout(ToolDesign(), FREE, TIP_DOWN, "low", 300, frames_per_step=1, seed=0)
    assert ro.results == tuple(run_actions(loaded_sim(n=300), TIP_DOWN))
    assert [p.phase for p in ro.curve] == ["start"] + ["end"] * len(TIP_DOWN)
    assert len(ro.snapshots) == len(ro.curve)


def test_instants_within_steps_keep_the_physics_and_the_csv_matches_the_results():
    ro = rollout(ToolDesign(), FREE, TIP_DOWN, "high", 300, frames_per_step=3, seed=1)
    assert len(ro.results) == len(TIP_DOWN) and ro.results[-1].dispensed_mg > 0
    times = [p.time_s for p in ro.curve]
    assert times == sorted(times) and len(set(times)) == len(times)
    assert sum(p.phase == "during" for p in ro.curve) >= 3
    # every instant's masses are the particles counted from the state arrays of the same run, stepped here
    # independently (each departure's fall recomputed), not the reported rest
    sim = loaded_sim(n=300, fidelity="high", seed=1)
    counts = [counted(sim)]
    for incline, shake in TIP_DOWN:
        sim.step(incline, shake, 3, lambda _shift: counts.append(counted(sim)))
        counts.append(counted(sim))
    m = ro.config.particle_mass_mg
    assert [(p.in_tool_mg, p.dispensed_mg, p.spilled_mg) for p in ro.curve] == [
        (c.in_tool * m, c.in_vial * m, c.spilled * m) for c in counts]
    rows = list(csv.DictReader(io.StringIO(ro.csv_text())))
    assert tuple(rows[0]) == CSV_FIELDS and len(rows) == len(ro.curve)
    ends = [r for r in rows if r["phase"] == "end"]
    assert len(ends) == len(ro.results)
    for row, result in zip(ends, ro.results):
        for field in ("time_s", "dispensed_mg", "reading_mg", "spilled_mg", "in_tool_mg", "pitch_deg"):
            assert float(row[field]) == pytest.approx(getattr(result, field), abs=1e-9)
    assert mass_plot_png(ro)[:4] == b"\x89PNG"
    # what the schedule demanded of the arm is reported: here the maximal 3° incline and 3 mm shake
    peaks = summary(ro)
    expected = MotionConfig().shake_peaks(3.0).max(MotionConfig().incline_peaks(3.0))
    assert peaks["peak_acceleration_m_s2"] == pytest.approx(expected.acceleration_m_s2)
    assert peaks["peak_angular_acceleration_rad_s2"] == pytest.approx(expected.angular_acceleration_rad_s2)
    assert peaks["peak_acceleration_m_s2"] <= 9.0 and peaks["peak_angular_acceleration_rad_s2"] <= 17.0


def test_the_gif_has_one_frame_per_recorded_instant(tmp_path):
    ro = rollout(ToolDesign(), FREE, TIP_DOWN[:2], "low", 250, frames_per_step=3, seed=0)
    path = write_rollout_gif(ro, tmp_path / "rollout.gif", fps=10)
    with Image.open(path) as gif:
        assert gif.n_frames == len(ro.snapshots)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert last.shape == rollout_frames(ro)[0].shape


def test_gif_and_action_inputs_are_checked():
    with pytest.raises(ValueError, match="frames: none"):
        gif_bytes([])
    with pytest.raises(ValueError, match="different shapes"):
        gif_bytes([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 6, 3), np.uint8)])
    assert parse_actions("3,2; 3 1;") == ((3.0, 2.0), (3.0, 1.0))
    assert parse_actions("3.4,3;-3.4,0") == ((3.4, 3.0), (-3.4, 0.0))  # within the arm's limits
    for text, fragment in [("", "no steps"), ("3", "actions[0]"), ("3,2;x,1", "actions[1]"),
                           ("3,4", "shake 4 mm is outside [0, 3] mm"), ("50,1", "incline 50°"),
                           # beyond the arm's limits (about 3.5° in 0.15 s): refused before simulating
                           ("3,3;10,3", "actions[1]: incline 10° is outside"), ("-10,0", "incline -10°")]:
        with pytest.raises(ValueError, match=re.escape(fragment)):
            parse_actions(text)
    with pytest.raises(ValueError, match="frames_per_step"):
        rollout(ToolDesign(), FREE, [(1.0, 1.0)], frames_per_step=0)
    with pytest.raises(ValueError, match="fidelity"):
        rollout(ToolDesign(), FREE, [(1.0, 1.0)], fidelity="mid")
