"""The reports saved under results/reproduction/ (issue 17) are complete and open in Chromium."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.analysis.test_report import open_in_chromium

RESULTS = Path(__file__).resolve().parents[2] / "results" / "reproduction"


@pytest.mark.parametrize("experiment", ["grid", "similarity"])
def test_a_saved_report_opens_with_every_figure(experiment, chromium, tmp_path):
    html = RESULTS / experiment / "report" / "index.html"
    saved = json.loads((html.parent / "report.json").read_text())
    text = html.read_text()
    sources = re.findall(r'<img [^>]*src="([^"]*)"', text)
    assert saved["partial"] is False and len(sources) == len(saved["figures"]) > 0
    assert all(s.startswith("data:image/") for s in sources) and "https://" not in text
    dom, console = open_in_chromium(chromium, html, tmp_path / "screenshot.png", tmp_path / "profile")
    assert f'data-figures="{len(sources)}/{len(sources)}"' in dom and console == []
