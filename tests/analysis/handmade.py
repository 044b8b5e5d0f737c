"""Hand-made run folders with known scores (real run.json and trials.jsonl, written by the search's own
writers; no training)."""

from __future__ import annotations

from pathlib import Path

from powder_codesign import ToolDesign
from powder_codesign.search import Registry, TrialRecord, preset
from powder_codesign.search.run import prepare_run


def add(registry: Registry, design: ToolDesign | str, budget: int, low: list[float] | None,
        high: list[float] | None = None, kind: str = "trial") -> TrialRecord:
    """Append a finished record of *design* at *budget* with per-seed errors in each fidelity."""
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    scores = {f: s for f, s in (("low", low), ("high", high)) if s}
    first = next(iter(scores.values()))
    n = len(first)
    return registry.append(TrialRecord(
        index=registry.next_index(), kind=kind, key=design.key, design=design.to_dict(), budget=budget,
        seeds=list(range(n)), episodes=[0 if kind == "warmstart" else budget] * n, total_episodes=[budget] * n,
        lineage=None, snapshot=None, score=sum(first) / n, scores=scores,
        per_material={f: {"salt": sum(s) / n, "sand": sum(s) / n + 1.0} for f, s in scores.items()}))


def search_folder(path: Path) -> Registry:
    """An empty search run folder on the paper preset."""
    prepare_run(path, preset("paper"), "search", False, extra={"grid": None})
    return Registry(path)
