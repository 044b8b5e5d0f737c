"""Training speed: SAC episodes per second on the weighing task (simulation + learning) on one core, the
share of the time spent in each, and the episodes per second of two runs training side by side on the two
cores (one process each, one thread each: the way a search uses the machine).

    .venv/bin/python benchmarks/train_speed.py [--episodes 20] [--repeats 3] [--net 256,256] [--workers 1,2]

Each measurement is a real :class:`~powder_codesign.train.TrainingRun` of the standard tool in low
fidelity (checkpoints included, in a temporary folder), learning from the second episode on. The time in
``env.reset``/``env.step`` is the simulation; the rest (action sampling, gradient steps, buffer,
checkpoints) is learning. Prints a Markdown table of medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import gymnasium as gym

from powder_codesign.train import LearnerSettings, TrainingRun


class StepTimer(gym.Wrapper):
    """Accumulates the wall time spent in the wrapped environment's ``reset`` and ``step``."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.seconds = 0.0

    def reset(self, **kwargs):
        start = time.perf_counter()
        try:
            return self.env.reset(**kwargs)
        finally:
            self.seconds += time.perf_counter() - start

    def step(self, action):
        start = time.perf_counter()
        try:
            return self.env.step(action)
        finally:
            self.seconds += time.perf_counter() - start


class TimedRun(TrainingRun):
    """A training run whose environments are timed."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.timers: list[StepTimer] = []

    def make_env(self) -> gym.Env:
        self.timers.append(StepTimer(super().make_env()))
        return self.timers[-1]


def measure(episodes: int, settings: LearnerSettings, seed: int) -> tuple[float, float]:
    """Wall time and simulation time of training *episodes* episodes from scratch (one thread)."""
    from powder_codesign.search.trial import limit_threads

    limit_threads(1)
    with tempfile.TemporaryDirectory() as root:
        run = TimedRun(root, "standard", seed=seed, settings=settings, checkpoint_every=10)
        start = time.perf_counter()
        run.train(episodes, progress=False)
        return time.perf_counter() - start, sum(t.seconds for t in run.timers)


def side_by_side(workers: int, episodes: int, settings: LearnerSettings, seed: int) -> tuple[float, float]:
    """Wall time of *workers* runs of *episodes* episodes training at once in separate processes, and the
    median share of their time in simulation."""
    with ProcessPoolExecutor(workers) as pool:
        start = time.perf_counter()
        results = list(pool.map(measure, [episodes] * workers, [settings] * workers,
                                [seed * workers + k for k in range(workers)]))
        wall = time.perf_counter() - start
    return wall, statistics.median(s / w for w, s in results)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--net", default="256,256", help="hidden layer widths")
    parser.add_argument("--gradient-steps", type=int, default=1)
    parser.add_argument("--workers", default="1,2", help="runs training side by side, one process each")
    args = parser.parse_args()
    settings = LearnerSettings(net_arch=tuple(int(n) for n in args.net.split(",")), gradient_steps=args.gradient_steps,
                           learning_starts_episodes=1)
    measure(2, settings, seed=0)  # warm-up: numba compiles or loads its cache, beds settle
    print(f"SAC {args.net}, {args.gradient_steps} gradient step(s) per env step, {args.episodes} episodes per run, "
          f"one thread per run, median of {args.repeats}")
    print("| runs side by side | episodes/s (all runs) | s/episode (one run) | simulation | learning |")
    print("|---|---|---|---|---|")
    for workers in (int(w) for w in args.workers.split(",")):
        runs = [side_by_side(workers, args.episodes, settings, seed=r) for r in range(args.repeats)]
        wall = statistics.median(w for w, _ in runs)
        sim_share = statistics.median(s for _, s in runs)
        print(f"| {workers} | {workers * args.episodes / wall:.3f} | {wall / args.episodes:.2f} | {sim_share:.0%} | "
              f"{1 - sim_share:.0%} |", flush=True)


if __name__ == "__main__":
    main()
