"""The run report of real tiny runs: the demo's search opened in headless Chromium, a grid run in both
fidelities, and runs that are still going on or were interrupted."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from powder_codesign.analysis import report
from powder_codesign.search import Registry
from powder_codesign.train import checkpoint
from powder_codesign.utils.log import quiet


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def open_in_chromium(chromium: str, html, screenshot, profile) -> tuple[str, list[str]]:
    """The DOM after the page's scripts ran, the console messages, and a screenshot of the page."""
    url = html.resolve().as_uri()
    base = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--user-data-dir={profile}"]
    dom = subprocess.run([*base, "--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000", "--dump-dom", url],
                         capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    console = [line for line in dom.stderr.splitlines() if ":CONSOLE" in line]
    shot = subprocess.run([*base, f"--screenshot={screenshot}", "--window-size=1280,5200", url], capture_output=True,
                          text=True, timeout=120)
    assert shot.returncode == 0 and screenshot.exists(), shot.stderr[-2000:]
    return dom.stdout, console


def test_the_demo_search_writes_a_self_contained_report_that_opens_in_chromium(demo_run, chromium, tmp_path):
    out, summary = demo_run
    html = out / "report" / "index.html"
    assert summary["report"] == str(html) and html.exists()
    result = json.loads((out / "report" / "report.json").read_text())
    assert result["partial"] is False and result["trials"] == summary["trials"] == 2
    assert {"best-1", "rollout", "kpca", "unique-configurations", "learning-curves", "against-standard"} <= \
        set(result["figures"])
    comparison = summary["comparison"]  # the demo's best design against the standard tool, in the report too
    assert result["against_standard"] == {"best_mg": comparison["best"]["error_mg"],
                                          "standard_mg": comparison["standard"]["error_mg"],
                                          "improvement": comparison["improvement"]}
    rows = read_csv(result["tables"]["against_standard"])
    assert [r["tool"] for r in rows] == ["best", "standard"] and rows[1]["key"] == "d1.00-w1.00-s00000000000000"
    assert result["animation"]["controller"].startswith("SAC policy") and result["animation"]["frames"] == 11
    text = html.read_text()
    sources = re.findall(r'<img [^>]*src="([^"]*)"', text)
    assert len(sources) == len(result["figures"]) and all(s.startswith("data:image/") for s in sources)
    assert "<link" not in text and "http://" not in text and "https://" not in text  # nothing to fetch
    for name, path in result["figures"].items():
        assert Image.open(path).size[0] > 100, name  # the figures are also files

    dom, console = open_in_chromium(chromium, html, tmp_path / "screenshot.png", tmp_path / "profile")
    assert f'data-figures="{len(sources)}/{len(sources)}"' in dom  # every <img> complete with naturalWidth > 0
    assert console == []
    assert 'data-partial="false"' in dom
    image = np.asarray(Image.open(tmp_path / "screenshot.png").convert("L"))
    assert image.shape == (5200, 1280) and image.std() > 10  # a page was drawn, not a blank screen
    print(f"screenshot: {tmp_path / 'screenshot.png'}")


def test_the_report_of_a_grid_run_in_both_fidelities(grid_run, tmp_path):
    result = report(grid_run, out=tmp_path / "r", best=1, animation=False, log=quiet)
    assert result["partial"] is False and result["job"] == "grid" and result["animation"] is None
    assert result["fidelity_gap"]["n"] == 2 and result["ranking"]["high"]["designs"] == 2
    assert {"grid-low", "grid-high", "fidelity-gap", "rank-shift", "kpca", "best-1", "learning-curves"} == \
        set(result["figures"])
    assert json.loads((tmp_path / "r" / "report.json").read_text()) == result
    records = {r.key: r for r in Registry(grid_run)}
    rows = read_csv(result["tables"]["errors_high"])
    assert {r["key"] for r in rows} == set(records)
    for row in rows:
        assert float(row["error_mg"]) == pytest.approx(np.mean(records[row["key"]].scores["high"]), abs=1e-5)
        assert row["seeds"] == "2"
    gap = {r["key"]: r for r in read_csv(result["tables"]["fidelity_gap"])}
    for key, r in records.items():
        assert float(gap[key]["gap_mg"]) == pytest.approx(np.mean(r.scores["high"]) - np.mean(r.scores["low"]),
                                                          abs=1e-5)
    # 4 episodes per seed: the TensorBoard log has the 4th episode's error, as curve.csv has
    curves = read_csv(result["tables"]["learning_curves"])
    assert [(c["seed"], c["source"], c["episode"]) for c in curves] == [("0", "tensorboard", "4"),
                                                                        ("1", "tensorboard", "4")]
    best = records[curves[0]["key"]]
    csv_curve = read_csv(checkpoint.file(grid_run / best.snapshot / best.key / "seed-0", "curve.csv"))
    assert float(curves[0]["error_mg"]) == pytest.approx(float(csv_curve[3]["error_mg"]), abs=1e-5)


def test_a_run_in_progress_or_interrupted_gives_a_partial_report(demo_run, tmp_path):
    out, _ = demo_run
    run = tmp_path / "killed"
    shutil.copytree(out, run, ignore=shutil.ignore_patterns("report"))
    (run / "summary.json").unlink()
    with open(run / "trials.jsonl", "ab") as fh:
        fh.write(b'{"budget": 3, "design": {"depth')  # killed while writing
    before = (run / "trials.jsonl").read_bytes()
    result = report(run, best=1, animation=False, log=quiet)
    assert result["partial"] is True and result["trials"] == 2
    assert any("torn line" in p for p in result["partial_reasons"])
    assert any("no summary.json" in p for p in result["partial_reasons"])
    assert (run / "trials.jsonl").read_bytes() == before  # the report never writes into the run
    text = (run / "report" / "index.html").read_text()
    assert 'data-partial="true"' in text and "Partial report" in text and "torn line" in text
    assert {"best-1", "kpca", "unique-configurations"} <= set(result["figures"])

    (run / "trials.jsonl").unlink()  # a run that has just started
    (run / "progress.csv").unlink()
    empty = report(run, best=1, animation=False, log=quiet)
    assert empty["partial"] and empty["figures"] == {} and empty["records"] == 0
    assert not (run / "report" / "figures" / "kpca.png").exists()  # the earlier report's figures are gone
    assert "No design has a score yet" in (run / "report" / "index.html").read_text()
