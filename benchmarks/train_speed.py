"""Training speed: episodes per second on the weighing task (simulation + learning) on one core, the
share of the time spent in each, the episodes per second of two runs training side by side on the two
cores (one process each, one thread each: the way a search uses the machine), and of one run stepping
two environments in subprocesses (``n_envs``), per learner.

    .venv/bin/python benchmarks/train_speed.py [--episodes 20] [--repeats 3] [--workers 1,2] [--n-envs 2] \
        [--learners configs/learners/sac.yaml,configs/learners/tqc.yaml]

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
from dataclasses import replace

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
    """Wall time and simulation time of training *episodes* episodes from scratch (one thread; the simulation
    time is 0 with ``n_envs`` > 1, whose environments run in subprocesses)."""
    from powder_codesign.search.trial import limit_threads

    limit_threads(1)
    with tempfile.TemporaryDirectory() as root:
        run = TimedRun(root, "standard", seed=seed, settings=settings, checkpoint_every=10 * settings.n_envs)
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
    parser.add_argument("--learners", default="", help="learner settings files, comma-separated (default: SAC's "
                        "defaults)")
    parser.add_argument("--workers", default="1,2", help="runs training side by side, one process each")
    parser.add_argument("--n-envs", default="", help="also one run stepping this many environments, e.g. 2")
    args = parser.parse_args()
    learners = [LearnerSettings.load(p) for p in args.learners.split(",") if p] or [LearnerSettings()]
    measure(2, LearnerSettings(learning_starts_episodes=1), seed=0)  # warm-up: numba loads its cache, beds settle
    print(f"{args.episodes} episodes per run (learning from the second), one thread per process, "
          f"median of {args.repeats}")
    print("| learner | runs side by side | environments per run | episodes/s (all runs) | s/episode (one run) "
          "| simulation | learning |")
    print("|---|---|---|---|---|---|---|")
    for base in learners:
        settings = replace(base, learning_starts_episodes=1)
        cases = [(int(w), 1) for w in args.workers.split(",") if w] + [(1, int(n)) for n in args.n_envs.split(",") if n]
        for workers, n_envs in cases:
            runs = [side_by_side(workers, args.episodes, replace(settings, n_envs=n_envs), seed=r)
                    for r in range(args.repeats)]
            wall = statistics.median(w for w, _ in runs)
            share = statistics.median(s for _, s in runs)
            split = f"{share:.0%} | {1 - share:.0%}" if n_envs == 1 else "– | –"
            print(f"| {settings.label} | {workers} | {n_envs} | {workers * args.episodes / wall:.3f} | "
                  f"{wall / args.episodes:.2f} | {split} |", flush=True)


if __name__ == "__main__":
    main()
