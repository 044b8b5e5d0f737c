"""Rendering speed: time to draw one rollout frame (side and top views, and the side view alone) of the
standard tool holding n settled particles, on one core.

    PYTHONPATH=src python benchmarks/render_speed.py [--particles 300,1000] [--repeats 5]

Prints a Markdown table of the median and the worst of the repeats (seconds per frame). The first frame of
each renderer is drawn once before timing (matplotlib's fonts and the vial's mesh load then). This replaces
the wall-clock bound ("a frame in under 1 s") that a test used to assert.
"""

from __future__ import annotations

import argparse
import statistics
import time

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim.loading import settled_bed
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.snapshot import Snapshot
from powder_codesign.viz.frames import FrameRenderer


def _snapshot(n: int) -> tuple[PowderSim, Snapshot]:
    design, params = ToolDesign(), ParticleParams()
    sim = PowderSim(design, fidelity_config("low"), seed=0)
    sim.load(settled_bed(design, params, n, fidelity_config("low"), seed=0), params)
    return sim, Snapshot.capture(sim)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", default="300,1000", help="comma-separated loads")
    parser.add_argument("--repeats", type=int, default=5, help="frames timed per load and view")
    args = parser.parse_args()
    print("| particles | views | median s/frame | worst s/frame | frame (h × w) |")
    print("|---:|---|---:|---:|---|")
    for n in (int(x) for x in args.particles.split(",")):
        sim, snap = _snapshot(n)
        for top, views in ((True, "side + top"), (False, "side")):
            renderer = FrameRenderer(sim.design, sim.config, top=top)
            renderer.render(snap)  # warm-up
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                renderer.render(snap)
                times.append(time.perf_counter() - start)
            h, w = renderer.shape[:2]
            print(f"| {n} | {views} | {statistics.median(times):.3f} | {max(times):.3f} | {h} × {w} |")


if __name__ == "__main__":
    main()
