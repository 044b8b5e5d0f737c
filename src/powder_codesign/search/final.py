"""The final protocol (SPEC §5.5, paper §IV-C): the top designs of a search against the standard tool.

The top ``top`` designs (:meth:`Registry.best`, at the highest budget reached) keep the seeds the search
trained and get ``more_seeds`` more, trained as a cold trial of the search would be at their budget (from
the run's base policy if it has one, with the same learner and task); the standard tool is trained the
same way for every one of those seeds. Every seed of every design is then evaluated on the same episodes
(``fidelity``, high by default, E ≥ 10 per powder, an episode seed none of the search's evaluations used),
so each standard-tool episode has a design episode with the same powder, fill and noise: a paired t-test
(``scipy.stats.ttest_rel``, two-sided) per powder and over all powders. The chosen design is the one with
the lowest mean error; its STL and its best seed's policy (ONNX) are written together into
``<run>/final/chosen/``. ``<run>/final.json`` keeps the result; the training runs (``<run>/final/<key>/
seed-<n>``) and each seed's evaluation (``<run>/final/evaluations``) resume when the command is run again.
"""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.search.comparison import format_p, paired_test, policies_of, train_like_a_cold_trial
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.objective import evaluate_runs
from powder_codesign.search.registry import Registry
from powder_codesign.sim.config import Fidelity
from powder_codesign.train import TrainingRun
from powder_codesign.utils.io import atomic_write_json, read_json
from powder_codesign.utils.log import Log, stderr_log

#: Added to the search's seed for the final evaluation's episodes (neither the search's nor the demo
#: comparison's, which adds 7919).
SEED_OFFSET = 104729


def final_protocol(out: str | Path, config: SearchConfig, *, top: int = 3, more_seeds: int = 2,
                   episodes_per_material: int = 10, fidelity: str = Fidelity.HIGH.value,
                   log: Log = stderr_log) -> dict[str, Any] | None:
    """Run the final protocol on the search run *out* (see the module); ``None`` if it has no result."""
    for name, value, low in (("top", top, 1), ("more_seeds", more_seeds, 0),
                             ("episodes_per_material", episodes_per_material, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InputError(f"{name}: {value!r} must be an integer ≥ {low}")
    fidelity = Fidelity.parse(fidelity).value
    layout = RunLayout(out)
    records = Registry(out).best(n=top)
    if not records:
        return None
    seeds = (*config.seeds, *range(config.seed + config.n_seeds, config.seed + config.n_seeds + more_seeds))
    eval_seed = config.seed + SEED_OFFSET
    settings = {"designs": [(r.key, r.budget) for r in records], "seeds": list(seeds), "fidelity": fidelity,
                "episodes_per_material": episodes_per_material, "seed": eval_seed}
    log(f"final: {len(records)} designs and the standard tool, seeds {list(seeds)}, evaluated in {fidelity} "
        f"fidelity, E = {episodes_per_material} per powder (episode seed {eval_seed})")
    standard = ToolDesign.preset("standard")
    evaluated: dict[str, dict[str, Any]] = {}
    for r in records:
        runs = policies_of(layout, config, r) + train_like_a_cold_trial(
            layout, config, r.tool, r.budget, seeds[config.n_seeds:], layout.final_policies, first=config.n_seeds)
        evaluated[r.key] = _seeds(layout, runs, r.tool, config, settings, r.budget, log)
    budgets = sorted({r.budget for r in records})
    baselines = {}
    for budget in budgets:  # the standard tool, trained as each design was (usually one budget)
        runs = train_like_a_cold_trial(layout, config, standard, budget, seeds, layout.final_policies / f"b{budget}")
        baselines[budget] = _seeds(layout, runs, standard, config, settings, budget, log)
    designs = [_compare(r.key, r.design, r.budget, evaluated[r.key], baselines[r.budget]) for r in records]
    chosen = min(designs, key=lambda d: d["error_mg"])
    result = {"settings": settings, "designs": designs,
              "standard": {str(b): _summary(s) for b, s in baselines.items()},
              "chosen": _export(layout, config, records, chosen, evaluated[chosen["key"]])}
    atomic_write_json(layout.final, result)
    change = "" if chosen["change"] is None else f"{100 * chosen['change']:+.0f} %, "
    log(f"final: chosen {chosen['key']}: {chosen['error_mg']:.3f} mg against the standard tool's "
        f"{chosen['standard_mg']:.3f} mg ({change}paired p = {format_p(chosen['p_value'])})")
    return result


def _seeds(layout: RunLayout, runs: list[TrainingRun], design: ToolDesign, config: SearchConfig,
           settings: dict[str, Any], budget: int, log: Log) -> dict[int, dict[str, list[float]]]:
    """seed → material → the errors of its E episodes; each seed's evaluation kept (and reused) on disk."""
    out = {}
    for run in runs:
        path = layout.final_evaluations / design.key / f"b{budget}-seed-{run.seed}.json"
        key = {k: settings[k] for k in ("fidelity", "episodes_per_material", "seed")} | {
            "folder": str(run.folder), "episodes": run.episodes, "validation": (run.state() or {}).get("validation")}
        saved = read_json(path, "an evaluation") if path.exists() else None
        if isinstance(saved, dict) and saved.get("settings") == key:
            out[run.seed] = saved["errors"]
            continue
        result = evaluate_runs([run], design, config, settings["fidelity"], settings["episodes_per_material"],
                               settings["seed"])[0]
        errors = {m: [float(e) for e in v] for m, v in result.errors.items()}
        atomic_write_json(path, {"settings": key, "errors": errors})
        log(f"final: {design.key} seed {run.seed}: {result.score:.3f} mg")
        out[run.seed] = errors
    return out


def _summary(per_seed: dict[int, dict[str, list[float]]]) -> dict[str, Any]:
    """Means over seeds of each seed's mean, their spread (sd over seeds), per powder and for L."""
    materials = list(next(iter(per_seed.values())))
    seed_l = {s: statistics.fmean(statistics.fmean(e[m]) for m in materials) for s, e in per_seed.items()}
    per_material = {}
    for m in materials:
        means = [statistics.fmean(e[m]) for e in per_seed.values()]
        per_material[m] = {"mean_mg": statistics.fmean(means), "seed_sd_mg": _sd(means)}
    return {"error_mg": statistics.fmean(seed_l.values()), "seed_sd_mg": _sd(list(seed_l.values())),
            "per_seed_mg": {str(s): v for s, v in seed_l.items()}, "per_material": per_material}


def _sd(values: list[float]) -> float | None:
    return statistics.stdev(values) if len(values) > 1 else None


def _pairs(ours: dict[int, dict[str, list[float]]], theirs: dict[int, dict[str, list[float]]],
           materials: list[str]) -> tuple[list[float], list[float]]:
    a, b = [], []
    for seed in ours:
        for m in materials:
            a += ours[seed][m]
            b += theirs[seed][m]
    return a, b


def _compare(key: str, design: dict[str, Any], budget: int, ours: dict[int, dict[str, list[float]]],
             theirs: dict[int, dict[str, list[float]]]) -> dict[str, Any]:
    """One design against the standard tool: means, spread over seeds and a paired test, per powder and L."""
    mine, std = _summary(ours), _summary(theirs)
    materials = list(mine["per_material"])
    rows = {}
    for m in materials:
        rows[m] = {"design_mg": mine["per_material"][m]["mean_mg"],
                   "design_seed_sd_mg": mine["per_material"][m]["seed_sd_mg"],
                   "standard_mg": std["per_material"][m]["mean_mg"],
                   "standard_seed_sd_mg": std["per_material"][m]["seed_sd_mg"],
                   **paired_test(*_pairs(ours, theirs, [m]))}
    overall = paired_test(*_pairs(ours, theirs, materials))
    return {"key": key, "design": design, "budget": budget, "seeds": sorted(ours),
            "error_mg": mine["error_mg"], "seed_sd_mg": mine["seed_sd_mg"], "per_seed_mg": mine["per_seed_mg"],
            "standard_mg": std["error_mg"], "standard_seed_sd_mg": std["seed_sd_mg"],
            "change": mine["error_mg"] / std["error_mg"] - 1 if std["error_mg"] > 0 else None,
            "p_value": overall["p_value"], "test": overall, "per_material": rows}


def _export(layout: RunLayout, config: SearchConfig, records: list, chosen: dict[str, Any],
            per_seed: dict[int, dict[str, list[float]]]) -> dict[str, Any]:
    """The chosen design's STL and its best seed's policy (ONNX, with its sidecar) side by side."""
    from powder_codesign.deploy import export_policy

    record = next(r for r in records if r.key == chosen["key"])
    best_seed = int(min(chosen["per_seed_mg"], key=lambda s: chosen["per_seed_mg"][s]))
    runs = {run.seed: run for run in policies_of(layout, config, record)}
    run = runs.get(best_seed) or TrainingRun(layout.final_policies, record.tool, best_seed, fidelity=config.fidelity,
                                             task=config.task, settings=config.learner)
    folder = layout.final_chosen
    stl = record.tool.to_stl(folder / f"{record.key}.stl")
    onnx = folder / f"{record.key}-seed-{best_seed}.onnx"
    export_policy(run, onnx)
    return {"key": record.key, "seed": best_seed, "error_mg": chosen["per_seed_mg"][str(best_seed)],
            "stl": str(stl), "onnx": str(onnx), "policy": str(run.folder)}
