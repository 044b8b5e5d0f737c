"""Kill a job with SIGKILL at random moments, each time restarted in a new process (the kill-and-resume tests)."""

from __future__ import annotations

import random
import signal
import subprocess
import time
from collections.abc import Callable


def kill_at_random_moments(start: Callable[[int], subprocess.Popen], progress: Callable[[], int],
                           finish: Callable[[subprocess.Popen], None], kills: int, rng: random.Random,
                           ahead: tuple[int, int] = (1, 4), delay_s: float = 0.4, timeout_s: float = 120) -> int:
    """Start the job (``start(attempt)``) again and again and kill it once *progress* has moved a random
    number of units (*ahead*) past where this session began, after a random delay up to *delay_s*; stop after
    *kills* kills or when the job finishes first. Returns the number of kills."""
    done = 0
    for attempt in range(3 * kills):
        proc = start(attempt)
        wanted, delay = progress() + rng.randint(*ahead), rng.uniform(0.0, delay_s)
        deadline = time.monotonic() + timeout_s
        while proc.poll() is None and time.monotonic() < deadline:
            if progress() >= wanted:
                time.sleep(delay)  # a random moment: in a unit of work, in a commit, between them
                break
            time.sleep(0.01)
        if proc.poll() is not None:  # it finished before the moment came
            finish(proc)
            break
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
        done += 1
        if done == kills:
            break
    return done
