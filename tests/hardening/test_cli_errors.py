"""The CLI cases of issue #15: each gives one line on stderr and exit code 2 (no traceback, nothing silently
wrong)."""

from __future__ import annotations

import json

import pytest

from powder_codesign import ToolDesign
from powder_codesign.errors import InputError
from powder_codesign.search import Registry
from powder_codesign.train import checkpoint
from tests.analysis.handmade import add, search_folder
from tests.hardening.conftest import TINY, cli_run, one_line_error


@pytest.fixture
def blocked(tmp_path):
    """A path under a regular file: no folder can be made there (the tests run as root, so a read-only
    folder would not stop a write)."""
    (tmp_path / "blocker").write_text("a file, not a folder")
    return tmp_path / "blocker" / "sub"


def test_unwritable_outputs_are_one_line_errors(capsys, blocked, trained_run, exported_policy, tmp_path):
    search_folder(tmp_path / "search")
    cases = [
        ["design", "export", "--preset", "standard", "--out", blocked],
        ["simulate", "--preset", "standard", "--friction", "0.5", "--particles", "10", "--actions", "0,0",
         "--no-gif", "--out", blocked],
        ["train", "--episodes", "1", "--out", blocked, *TINY],
        ["evaluate", "--baseline", "--episodes-per-material", "1", "--out", blocked, "--materials", "salt"],
        ["tune-baseline", "--candidates", "1", "--episodes-per-material", "1", "--out", blocked],
        ["search", "--settings", "demo", "--out", blocked],
        ["grid", "--settings", "demo", "--out", blocked],
        ["report", "--run", tmp_path / "search", "--out", blocked, "--no-animation"],
        ["export-policy", "--run", trained_run, "--out", blocked / "p.onnx"],
        ["materials", "calibrate", "mine=30", "--budget", "1", "--fidelity", "low", "--library", blocked / "lib.json"],
        ["deploy", "--policy", exported_policy, "--log", blocked / "log.jsonl", "--steps", "1"],
    ]
    for args in cases:
        code, _, err = cli_run(capsys, *args)
        line = one_line_error(code, err)
        assert "blocker" in line, (args, line)


@pytest.mark.parametrize("content", [None, "", "[]", "{\"materials\": 3}", "{not json", "{\"materials\": [{}]}"])
def test_a_bad_library_file_is_named(capsys, tmp_path, content):
    path = tmp_path / "lib.json"
    if content is not None:
        path.write_text(content)
    code, _, err = cli_run(capsys, "materials", "list", "--library", path)
    assert str(path) in one_line_error(code, err)


@pytest.mark.parametrize("pair, field", [("learning_rate=abc", "learning_rate"), ("gamma=nan", "gamma"),
                                         ("batch_size=1.5", "batch_size"), ("tau=inf", "tau"),
                                         ("net_arch=0,16", "net_arch"), ("ent_coef=-1", "ent_coef"),
                                         ("target_entropy=x", "target_entropy"), ("nope=1", "unknown")])
def test_bad_sac_settings_are_one_line_errors(capsys, tmp_path, pair, field):
    code, _, err = cli_run(capsys, "train", "--episodes", "1", "--out", tmp_path, "--sac", pair)
    assert field in one_line_error(code, err)


def test_a_nan_layer_height_is_refused(capsys, tmp_path):
    """Before: exit 0 and a spike-less STL while the JSON listed the spikes."""
    for value in ("nan", "inf", "-1"):
        code, _, err = cli_run(capsys, "design", "export", "--preset", "config-6", "--layer-height", value,
                               "--out", tmp_path)
        assert "--layer-height" in one_line_error(code, err)
    assert not list(tmp_path.iterdir())


def test_a_layer_taller_than_the_lowest_spike_is_refused_not_rounded_up(capsys, tmp_path):
    """Before: --layer-height 2 rounded config-6's 1.5 mm spikes up to one 2 mm layer and said nothing."""
    code, _, err = cli_run(capsys, "design", "export", "--preset", "config-6", "--layer-height", "2",
                           "--out", tmp_path / "out")
    message = one_line_error(code, err)
    assert "layer_height" in message and "1.5 mm" in message
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    with pytest.raises(InputError, match="layer_height"):
        ToolDesign.preset("config-7").mesh(layer_height=0.8)  # its spikes are 0.7 mm
    code, out, _ = cli_run(capsys, "design", "export", "--preset", "config-6", "--layer-height", "0.4",
                           "--out", tmp_path / "ok", "--json")
    assert code == 0 and json.loads(out)["printed_spike_heights_mm"] == [1.6] * 14  # 1.5 mm: four 0.4 mm layers


def test_a_search_config_with_an_unknown_material_is_refused(capsys, tmp_path):
    """Before: it validated, every trial crashed, the budget was spent and the search exited 0."""
    config = tmp_path / "c.yaml"
    config.write_text("preset: demo\nmaterials: [nope]\n")
    code, _, err = cli_run(capsys, "search", "--config", config, "--out", tmp_path / "run")
    assert "materials: ['nope'] not in the material library" in one_line_error(code, err)
    assert not (tmp_path / "run").exists()


def test_evaluate_run_refuses_a_design_option(capsys, trained_run):
    """Before: --preset was ignored without a word."""
    code, _, err = cli_run(capsys, "evaluate", "--run", trained_run, "--preset", "config-6")
    assert "--run evaluates the run's own design" in one_line_error(code, err)


@pytest.mark.parametrize("damage", ["truncate", "garbage-manifest", "empty-manifest", "no-design"])
def test_a_corrupt_checkpoint_is_a_one_line_error_everywhere(capsys, run_copy, tmp_path, damage):
    manifest = run_copy / "checkpoint.json"
    if damage == "truncate":
        model = checkpoint.file(run_copy, "model.zip")
        model.write_bytes(model.read_bytes()[: model.stat().st_size // 2])
    elif damage == "garbage-manifest":
        manifest.write_bytes(b"\x00\xffgarbage")
    elif damage == "empty-manifest":
        manifest.write_text("")
    else:
        data = json.loads(manifest.read_text())
        del data["state"]["design"]
        manifest.write_text(json.dumps(data))
    uses = [["train", "--preset", "config-6", "--episodes", "1", "--out", tmp_path / "other", *TINY,
             "--warm-start", run_copy],
            ["evaluate", "--run", run_copy, "--episodes-per-material", "1"],
            ["export-policy", "--run", run_copy, "--out", tmp_path / "p.onnx"]]
    if damage != "no-design":  # a resume takes its design from the command line, not from the state
        uses.append(["train", "--preset", "standard", "--episodes", "3", "--out", run_copy.parent.parent, *TINY])
    for args in uses:
        code, _, err = cli_run(capsys, *args)
        assert str(run_copy) in one_line_error(code, err), args


def test_a_corrupt_run_file_is_named(capsys, tmp_path):
    """Before: 'Expecting value: line 1 …' without the file."""
    run = tmp_path / "run"
    search_folder(run)
    (run / "run.json").write_text("{\"job\": ")
    for args in (["search", "--settings", "demo", "--out", run, "--resume"],
                 ["report", "--run", run, "--no-animation"]):
        code, _, err = cli_run(capsys, *args)
        assert str(run / "run.json") in one_line_error(code, err)


def test_a_duplicated_trial_line_is_counted_once(tmp_path):
    """Before: a duplicated line of trials.jsonl was counted twice on --resume (ask and episodes twice)."""
    registry = search_folder(tmp_path)
    add(registry, "standard", 3, [1.0])
    add(registry, "config-6", 3, [2.0])
    lines = registry.path.read_text().splitlines(keepends=True)
    registry.path.write_text(lines[0] + lines[0] + lines[1] + lines[1])
    reader = Registry(tmp_path, repair=False)
    assert len(reader) == 2 and reader.duplicates == 2 and reader.episodes_spent() == 6
    assert registry.path.read_text() == lines[0] + lines[0] + lines[1] + lines[1]  # a reader changes nothing
    resumed = Registry(tmp_path)
    assert len(resumed) == 2 and registry.path.read_text() == "".join(lines)
    registry.path.write_text(lines[1] + lines[0])  # out of order: not a duplicate, an error naming the line
    with pytest.raises(ValueError, match=r"trials\.jsonl: line 1 holds trial index 1, but the next index is 0"):
        Registry(tmp_path)
