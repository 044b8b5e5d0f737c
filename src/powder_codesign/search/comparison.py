"""The best design of a search against the standard tool, on the same evaluation episodes.

The standard tool is trained as a cold trial of the search would be at the best design's budget (from the
run's base policy if it has one, with the same learner, seeds and task), into ``<run>/comparison``; then
both designs' policies are evaluated with one episode seed, held out from the search's evaluations, so
every episode (powder, fill fraction, noise) is the same for both, and a paired t-test compares them
episode by episode (``test``). ``comparison.json`` keeps the result;
a repeated call with the same settings returns it, and an interrupted one resumes the training.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.morphology import ToolDesign
from powder_codesign.search.base_policy import BasePolicies
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.objective import evaluate_runs, training_run
from powder_codesign.search.registry import Registry, TrialRecord
from powder_codesign.search.run import policy_path
from powder_codesign.sim.config import Fidelity
from powder_codesign.train import TrainingRun
from powder_codesign.utils.io import atomic_write_json, read_json
from powder_codesign.utils.log import Log, stderr_log

#: Added to the search's seed for the comparison's episodes: none of them is one the search scored.
SEED_OFFSET = 7919


def compare_with_standard(out: str | Path, config: SearchConfig, *, episodes_per_material: int = 3,
                          fidelity: str = Fidelity.HIGH.value, log: Log = stderr_log) -> dict[str, Any] | None:
    """Train the standard tool like the best design's trials and evaluate both on the same episodes.

    :param out: the search's run folder.
    :param episodes_per_material: evaluation episodes E per material and seed.
    :param fidelity: the evaluation fidelity (``high``: the bench's digital twin).
    :returns: the comparison (also in ``<out>/comparison.json``), or ``None`` if the search has no result.
    """
    layout = RunLayout(out)
    best = Registry(out).best()
    if not best:
        return None
    best_record = best[0]
    standard = ToolDesign.preset("standard")
    settings = {"best": best_record.key, "budget": best_record.budget, "episodes_per_material": episodes_per_material,
                "fidelity": fidelity, "seed": config.seed + SEED_OFFSET}
    if layout.comparison.exists():
        saved = read_json(layout.comparison, "a comparison")
        if isinstance(saved, dict) and saved.get("settings") == settings:
            return saved
    log(f"comparison: the standard tool trained {best_record.budget} episodes per seed, as the best design's "
        f"trials were; then both evaluated in {fidelity} fidelity, E = {episodes_per_material} per material")
    standard_runs = train_like_a_cold_trial(layout, config, standard, best_record.budget, config.seeds,
                                            layout.comparison_policies)
    rows = {}
    for name, design, runs in (("best", best_record.tool, policies_of(layout, config, best_record)),
                               ("standard", standard, standard_runs)):
        rows[name] = _evaluate(runs, design, config, fidelity, episodes_per_material, settings["seed"])
        log(f"comparison: {name} ({design.key}) {rows[name]['error_mg']:.3f} mg")
    materials = list(rows["best"]["errors"])
    pairs = [[e for m in materials for e in rows[name]["errors"][m]] for name in ("best", "standard")]
    result = {"settings": settings, **rows,
              "improvement": 1.0 - rows["best"]["error_mg"] / rows["standard"]["error_mg"]
              if rows["standard"]["error_mg"] > 0 else None,
              "test": paired_test(*pairs)}
    atomic_write_json(layout.comparison, result)
    return result


def train_like_a_cold_trial(layout: RunLayout, config: SearchConfig, design: ToolDesign, budget: int,
                            seeds: Sequence[int], root: Path, first: int = 0) -> list[TrainingRun]:
    """Train (or resume) *design*'s runs of *seeds* under *root* to *budget* as a cold trial of the search would
    be: from the run's base policy if it has one (the ``first + i``-th base seed in turn, its replay buffer
    along), else from scratch, with the search's learner and task."""
    base = BasePolicies.read(layout.base) if config.base_policy is not None else None
    runs = []
    for i, seed in enumerate(seeds, first):
        run = training_run(config, root, design, seed)
        warm = base.run(base.nearest(design, config.similarity_weights)[0], i) if base is not None else None
        run.train(budget, warm_start=warm, progress=False, warm_start_buffer=warm is not None)
        runs.append(run)
    return runs


def policies_of(layout: RunLayout, config: SearchConfig, record: TrialRecord) -> list[TrainingRun]:
    """The trained runs of *record*: its snapshot, or its lineage (which a best record never moved beyond)."""
    root = policy_path(layout.path, record.snapshot) if record.snapshot else layout.lineage(str(record.lineage))
    return [TrainingRun(root, record.tool, seed, fidelity=config.fidelity, task=config.task, settings=config.learner)
            for seed in record.seeds]


def format_p(p: float | None) -> str:
    """A p-value for people: three significant digits, or "–" where the test is undefined."""
    return "–" if p is None else f"{p:.3g}"


def paired_test(a: list[float], b: list[float]) -> dict[str, Any]:
    """Two-sided paired t-test of *a* against *b* (the same episodes): n, mean difference a − b, t, p."""
    from scipy import stats

    x, y = np.asarray(a, float), np.asarray(b, float)
    d = x - y
    if len(d) < 2 or not np.any(d != d[0]):  # no spread of the differences: t is undefined
        return {"n": len(d), "mean_difference_mg": float(d.mean()) if len(d) else None, "t": None,
                "p_value": None}
    t = stats.ttest_rel(x, y)
    return {"n": len(d), "mean_difference_mg": float(d.mean()), "t": float(t.statistic),
            "p_value": float(t.pvalue)}


def _evaluate(runs: list[TrainingRun], design: ToolDesign, config: SearchConfig, fidelity: str, episodes: int,
              seed: int) -> dict[str, Any]:
    results = evaluate_runs(runs, design, config, fidelity, episodes, seed)
    materials = list(results[0].errors)
    return {"key": design.key, "design": design.to_dict(),
            "error_mg": float(np.mean([r.score for r in results])),
            "per_material": {m: float(np.mean([np.mean(r.errors[m]) for r in results])) for m in materials},
            "errors": {m: [e for r in results for e in r.errors[m]] for m in materials}}
