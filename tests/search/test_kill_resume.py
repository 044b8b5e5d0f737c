"""A one-worker search killed with SIGKILL at random moments, each time resumed in a new process (another
string-hash salt), ends with the trials, results and episodes of an uninterrupted run. Instant trials."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from powder_codesign.search import Registry
from tests.killing import kill_at_random_moments

ROOT = Path(__file__).resolve().parents[2]
SEARCH = """
import sys
from pathlib import Path
from powder_codesign.search import run_search
from tests.search.conftest import install_fake, small_demo

install_fake()
out = Path(sys.argv[1])
config = small_demo(eval_episodes=1, challengers=200, n_initial=4, min_trials=3, total_episodes=60,
                    use_similarity=True)
run_search(config, out, resume=(out / "run.json").exists(), log=lambda m: None)
"""
KILLS = 4


def _search(out: Path, salt: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONHASHSEED": salt, "POWDER_CODESIGN_CACHE": str(out.parent / "cache")}
    return subprocess.Popen([sys.executable, "-c", SEARCH, str(out)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _records(out: Path) -> list[tuple]:
    return [(r.key, r.budget, r.episodes, r.score, r.warm_start, r.ask, r.told_after)
            for r in Registry(out, repair=False) if r.kind == "trial"]


def _finish(proc: subprocess.Popen) -> None:
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_loses_and_repeats_nothing(tmp_path):
    reference_dir = tmp_path / "reference"
    _finish(_search(reference_dir, "1"))
    reference = _records(reference_dir)
    assert len(reference) > 12 and any(r[4] for r in reference)  # past the initial design, with warm starts

    out = tmp_path / "killed"

    def records() -> int:
        return len(_records(out)) if (out / "trials.jsonl").exists() else 0

    kills = kill_at_random_moments(lambda attempt: _search(out, str(attempt + 2)), records, _finish, KILLS,
                                   random.Random(0))
    if kills == KILLS:
        _finish(_search(out, "99"))
    assert kills >= 2
    assert _records(out) == reference  # every trial once, the same results, asks and episodes
    assert sum(r.episodes_spent for r in Registry(out) if r.kind == "trial") == \
        sum(r.episodes_spent for r in Registry(reference_dir) if r.kind == "trial")
