"""Exclusive run folders (issue 31, item 1), with real processes: a second search, grid or train on a folder a
job holds is refused at once (exit 2, one line naming the folder and the holder's pid) and changes nothing;
the first one finishes; a holder killed with SIGKILL leaves a folder the next ``--resume`` takes over.

The search and grid holders run the real command line with instant trials that wait for a file before they
end (so the second command surely meets a running job); the training holder is a real ``train``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from powder_codesign.search import Registry
from powder_codesign.train import checkpoint
from powder_codesign.utils.lock import LOCK_FILE, holder
from tests.hardening.conftest import TINY
from tests.search.conftest import SMALL_DEMO_YAML

ROOT = Path(__file__).resolve().parents[2]

#: The real command line in a process whose trials are instant but wait for the file argv[1] to exist before
#: they start (and say so with a file ``waiting`` beside it).
HOLDER = """
import sys, time
from pathlib import Path
from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.search import Objective
from tests.search.conftest import install_fake

install_fake()
execute = Objective.execute
release = Path(sys.argv[1])

def waiting_execute(self, *args):
    (release.parent / "waiting").touch()
    while not release.exists():
        time.sleep(0.05)
    return execute(self, *args)

Objective.execute = waiting_execute
sys.exit(run_cli(cli, sys.argv[2:]))
"""


def _env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "POWDER_CODESIGN_CACHE": str(tmp_path / "cache"),
            "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])}


@pytest.fixture
def start(tmp_path):
    """Start a process (argv after the interpreter); every one still running is killed when the test ends."""
    procs: list[subprocess.Popen] = []

    def start(*argv: str) -> subprocess.Popen:
        procs.append(subprocess.Popen([sys.executable, *argv], cwd=ROOT, env=_env(tmp_path), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True))
        return procs[-1]

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _until(condition, proc: subprocess.Popen) -> None:
    """Wait until *condition()* while *proc* runs (a guard against a hang, not a bound on the behaviour)."""
    deadline = time.monotonic() + 600
    while not condition():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the holder never got there"
        time.sleep(0.05)


def _command(tmp_path: Path, *args: str, instant: bool = False) -> subprocess.CompletedProcess:
    """The command line *args* in a new process, to its end; *instant*: its trials instant (they never wait)."""
    if instant:
        (tmp_path / "go").touch()
    argv = ["-c", HOLDER, str(tmp_path / "go")] if instant else ["-m", "powder_codesign"]
    return subprocess.run([sys.executable, *argv, *args], cwd=ROOT, env=_env(tmp_path), capture_output=True,
                          stdin=subprocess.DEVNULL, text=True, timeout=600)


def _wait_for_holder(lock: Path, proc: subprocess.Popen) -> int:
    """The pid in *lock* once *proc* holds it (it must be *proc*'s)."""
    _until(lambda: holder(lock) is not None, proc)
    who = holder(lock)
    assert who is not None and who[1] == proc.pid
    return who[1]


def _files(folder: Path) -> dict[Path, bytes]:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _wait_for_trial(tmp_path: Path, proc: subprocess.Popen) -> None:
    _until((tmp_path / "waiting").exists, proc)


def _refused(result: subprocess.CompletedProcess, folder: Path, pid: int) -> str:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, (result.returncode, result.stderr)
    assert str(folder) in lines[0] and f"pid {pid}" in lines[0] and "in use" in lines[0], lines[0]
    assert "Traceback" not in result.stderr and "shutil" not in result.stderr
    return lines[0]


def _finish(proc: subprocess.Popen) -> str:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return out


@pytest.fixture
def settings(tmp_path) -> Path:
    path = tmp_path / "settings.yaml"
    path.write_text(SMALL_DEMO_YAML + "eval_episodes: 1\nn_initial: 2\nchallengers: 100\ntotal_episodes: 8\n")
    return path


@pytest.mark.slow
def test_a_second_search_on_a_held_folder_is_refused_and_a_killed_holder_is_taken_over(tmp_path, settings, start):
    out, release = tmp_path / "run", tmp_path / "release"
    search = ["search", "--config", str(settings), "--no-grid", "--out", str(out)]
    first = start("-c", HOLDER, str(release), *search)
    pid = _wait_for_holder(out / LOCK_FILE, first)
    _wait_for_trial(tmp_path, first)
    before = _files(out)
    _refused(_command(tmp_path, *search, "--resume", instant=True), out, pid)
    _refused(_command(tmp_path, *search, instant=True), out, pid)  # a fresh search too: no shutil.Error list
    assert _files(out) == before  # the second touched nothing
    release.touch()
    _finish(first)
    trials = [r.index for r in Registry(out, repair=False)]
    assert trials and len(trials) == len(set(trials))  # no index twice: the history is whole

    release.unlink()  # a resume to a larger budget that waits in its first new trial, killed there
    (tmp_path / "waiting").unlink()
    more = [*search, "--resume", "--budget-episodes", "16"]
    killed = start("-c", HOLDER, str(release), *more)
    _wait_for_holder(out / LOCK_FILE, killed)
    _wait_for_trial(tmp_path, killed)
    killed.send_signal(signal.SIGKILL)
    killed.communicate()
    release.touch()
    _finish(start("-c", HOLDER, str(release), *more))  # the next resume takes the folder over and ends the search
    trials = [r.index for r in Registry(out, repair=False)]
    assert sum(r.episodes_spent for r in Registry(out, repair=False)) > 8  # it went on past the first budget
    assert len(trials) == len(set(trials))


def test_a_second_grid_on_a_held_folder_is_refused(tmp_path, settings, start):
    out, release = tmp_path / "grid", tmp_path / "release"
    grid = ["grid", "--config", str(settings), "--designs", "standard", "--out", str(out)]
    first = start("-c", HOLDER, str(release), *grid)
    pid = _wait_for_holder(out / LOCK_FILE, first)
    _refused(_command(tmp_path, *grid, "--resume", instant=True), out, pid)
    release.touch()
    _finish(first)
    assert [r.key for r in Registry(out, repair=False)] == ["d1.00-w1.00-s00000000000000"]


def test_a_second_train_on_a_held_run_is_refused_and_a_killed_holder_is_taken_over(tmp_path, start):
    root = tmp_path / "train"
    train = ["train", "--preset", "standard", "--out", str(root), *TINY]
    first = start("-m", "powder_codesign", *train, "--episodes", "1000")
    _until(lambda: any(root.glob(f"*/seed-0/{LOCK_FILE}")), first)
    locks = list(root.glob(f"*/seed-0/{LOCK_FILE}"))
    folder = locks[0].parent
    pid = _wait_for_holder(locks[0], first)
    _refused(_command(tmp_path, *train, "--episodes", "2"), folder, pid)
    first.send_signal(signal.SIGKILL)
    first.communicate()
    state = checkpoint.read(folder)
    done = 0 if state is None else int(state["episodes"])
    result = _command(tmp_path, *train, "--episodes", str(done + 1), "--json")
    assert result.returncode == 0, result.stderr[-3000:]
    assert checkpoint.read(folder)["episodes"] == done + 1
    assert holder(locks[0]) is None  # released at the end


def test_a_job_that_fails_in_a_folder_it_made_leaves_no_folder_and_keeps_one_that_was_there(tmp_path):
    from powder_codesign.errors import InputError
    from powder_codesign.utils.lock import run_folder

    made = tmp_path / "new" / "run"
    with pytest.raises(InputError), run_folder(made):
        raise InputError("refused")
    assert not (tmp_path / "new").exists()
    there = tmp_path / "there"
    there.mkdir()
    with pytest.raises(InputError), run_folder(there):
        raise InputError("refused")
    assert there.is_dir() and holder(there / LOCK_FILE) is None
