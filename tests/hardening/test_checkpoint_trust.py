"""Checkpoints commit atomically as a whole, and files that can run code are not unpickled (issue #15)."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import pytest

from powder_codesign.search import Registry
from powder_codesign.search.run import policy_path
from powder_codesign.train import CheckpointError, TrainingRun, checkpoint
from tests.analysis.handmade import add, search_folder
from tests.hardening.conftest import cli_run, one_line_error


def test_an_interrupted_commit_leaves_the_previous_checkpoint_readable(tmp_path):
    first = checkpoint.new_folder(tmp_path, "one")
    (first / "a.txt").write_text("first")
    checkpoint.commit(tmp_path, first, {"n": 1})
    # a commit killed after writing (some of) its files, before the manifest switch
    debris = checkpoint.new_folder(tmp_path, "two")
    (debris / "a.txt").write_text("half of the sec")
    assert checkpoint.read(tmp_path) == {"n": 1}
    assert checkpoint.file(tmp_path, "a.txt").read_text() == "first"
    third = checkpoint.new_folder(tmp_path, "three")
    (third / "a.txt").write_text("third")
    checkpoint.commit(tmp_path, third, {"n": 3})
    assert checkpoint.read(tmp_path) == {"n": 3}
    # the debris is gone; the checkpoint just replaced is kept for a reader that may still use it
    assert sorted(p.name for p in (tmp_path / checkpoint.STORE).iterdir()) == sorted([first.name, third.name])
    with pytest.raises(ValueError, match="is not a checkpoint folder"):
        checkpoint.commit(tmp_path, tmp_path / "elsewhere", {})


def test_a_manifest_pointing_outside_its_run_is_refused(tmp_path):
    files = checkpoint.new_folder(tmp_path, "one")
    (files / "a.txt").write_text("x")
    checkpoint.commit(tmp_path, files, {"n": 1})
    manifest = tmp_path / checkpoint.MANIFEST
    data = json.loads(manifest.read_text())
    for folder, name in (("../evil", "a.txt"), ("/etc", "a.txt"), (f"{checkpoint.STORE}/../../x", "a.txt"),
                         (data["folder"], "../a.txt")):
        manifest.write_text(json.dumps(data | {"folder": folder, "files": {name: data["files"]["a.txt"]}}))
        with pytest.raises(CheckpointError, match=r"is not a checkpoint folder|is not allowed"):
            checkpoint.read(tmp_path)


def test_a_checkpoint_of_the_flat_layout_still_reads(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    (tmp_path / checkpoint.MANIFEST).write_text(json.dumps({"files": {"a.txt": checkpoint.sha256(tmp_path / "a.txt")},
                                                            "state": {"n": 0}}))
    assert checkpoint.read(tmp_path) == {"n": 0} and checkpoint.file(tmp_path, "a.txt") == tmp_path / "a.txt"
    files = checkpoint.new_folder(tmp_path, "new")
    (files / "a.txt").write_text("new")
    checkpoint.commit(tmp_path, files, {"n": 1})
    assert checkpoint.read(tmp_path) == {"n": 1} and not (tmp_path / "a.txt").exists()


class _Payload:
    """Unpickling this creates *marker*: what a hostile model.zip or pickle would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _poison(run_folder: Path, marker: Path) -> None:
    """Put a pickled payload in model.zip's data (cloudpickle in SB3) and re-sign the manifest."""
    zip_path = checkpoint.file(run_folder, "model.zip")
    with zipfile.ZipFile(zip_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data["policy_class"] = {":type:": "<class 'abc.ABCMeta'>",
                            ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker))).decode()}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as archive:
        for name, blob in entries.items():
            archive.writestr(name, blob)
    manifest = run_folder / checkpoint.MANIFEST
    saved = json.loads(manifest.read_text())
    saved["files"]["model.zip"] = checkpoint.sha256(zip_path)
    manifest.write_text(json.dumps(saved))


def test_a_hostile_model_zip_runs_no_code(capsys, run_copy, tmp_path):
    """Before: model.zip (cloudpickle inside SB3) ran its payload on export-policy, evaluate --run,
    --warm-start, train resume and report."""
    from stable_baselines3 import SAC

    marker = tmp_path / "pwned"
    _poison(run_copy, marker)
    for args in (["export-policy", "--run", run_copy, "--out", tmp_path / "p.onnx"],
                 ["evaluate", "--run", run_copy, "--episodes-per-material", "1"],
                 ["train", "--preset", "config-6", "--episodes", "1", "--out", tmp_path / "other",
                  "--materials", "salt", "--target-mg", "2", "--load-mg", "6,8", "--learner-name", "sac",
                  "--sac", "net_arch=16,16",
                  "--sac", "batch_size=16", "--sac", "learning_starts_episodes=1", "--warm-start", run_copy]):
        code, _, err = cli_run(capsys, *args)
        assert code == 0, err
        assert not marker.exists(), args
    run = TrainingRun.from_folder(run_copy)
    run.train(3, progress=False)  # resume
    assert not marker.exists()
    assert not list(run.folder.rglob("*.pkl"))  # the replay buffer is plain arrays
    _poison(run_copy, marker)
    with pytest.raises(Exception):  # noqa: B017 - SB3's own loader runs the payload, then fails on what it made
        SAC.load(checkpoint.file(run_copy, "model.zip"), device="cpu")
    assert marker.exists()  # … which is why it is not used


def test_a_snapshot_outside_the_run_folder_is_refused(capsys, tmp_path, trained_run):
    """Before: report followed a record's snapshot '../evilroot' out of the run folder."""
    run = tmp_path / "run"
    registry = search_folder(run)
    evil = tmp_path / "evilroot"
    shutil.copytree(trained_run.parent.parent, evil)
    record = add(registry, "standard", 2, [1.0])
    lines = registry.path.read_text().replace('"snapshot": null', '"snapshot": "../evilroot"')
    registry.path.write_text(lines)
    assert Registry(run, repair=False).records[0].snapshot == "../evilroot" and record.index == 0
    with pytest.raises(ValueError, match="outside the run folder"):
        policy_path(run, "../evilroot")
    with pytest.raises(ValueError, match="outside the run folder"):
        policy_path(run, str(evil))
    assert policy_path(run, "policies/x") == (run / "policies" / "x").resolve()
    code, _, err = cli_run(capsys, "report", "--run", run, "--out", tmp_path / "report")
    assert "snapshot: '../evilroot'" in one_line_error(code, err)
