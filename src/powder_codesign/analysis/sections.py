"""The sections of the run report: each computes its analysis, writes its figures and tables, adds its
figures to the report's result (what ``--json`` prints) and returns its HTML."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.analysis import figures, tables
from powder_codesign.analysis import html as H
from powder_codesign.analysis.curves import learning_curves
from powder_codesign.analysis.kpca import kpca
from powder_codesign.analysis.runfolder import RunData
from powder_codesign.analysis.tables import Table, error_table, evaluated, latest_per_design, ranking_table
from powder_codesign.morphology.render import render_design_png
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.registry import TrialRecord
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_text, read_json
from powder_codesign.utils.log import Log


class Writer:
    """Writes figures and tables under the report folder *out* and remembers them (relative paths)."""

    def __init__(self, out: Path):
        self.out = out
        self.figures: dict[str, str] = {}
        self.tables: dict[str, str] = {}

    def figure(self, name: str, data: bytes, ext: str = "png") -> str:
        rel = f"figures/{name}.{ext}"
        atomic_write_bytes(self.out / rel, data)
        self.figures[name] = rel
        return rel

    def table(self, t: Table) -> str:
        rel = f"tables/{t.name}.csv"
        atomic_write_text(self.out / rel, t.csv_text())
        self.tables[t.name] = rel
        return rel

    def remove_stale(self) -> None:
        """Delete figures and tables an earlier report wrote that this one did not."""
        keep = {self.out / p for p in (*self.figures.values(), *self.tables.values())}
        for folder, patterns in (("figures", ("*.png", "*.gif")), ("tables", ("*.csv",))):
            for pattern in patterns:
                for path in (self.out / folder).glob(pattern):
                    if path not in keep:
                        path.unlink()


@dataclass
class Context:
    """What every section works with.

    :param run: the run.
    :param top: its best designs (best first).
    :param writer: where figures and tables go.
    :param result: the report's figures, filled in by the sections.
    :param notes: remarks for the reader (what is missing and why).
    :param log: progress sink.
    """

    run: RunData
    top: list[TrialRecord]
    writer: Writer
    log: Log
    result: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _span(pair: tuple[float, float]) -> str:
    """``15`` or ``10–20``."""
    return f"{pair[0]:g}" if pair[0] == pair[1] else f"{pair[0]:g}–{pair[1]:g}"


def overview(ctx: Context) -> H.Section:
    """The run's settings and what it has spent."""
    run, result = ctx.run, ctx.result
    c = run.config
    trials = [r for r in run.records if r.kind == "trial"]
    grid = [r for r in run.records if r.kind in ("grid", "warmstart")]
    spent = run.registry.episodes_spent(kinds=(run.own_kind,))
    unique = run.registry.unique_configurations(kinds=(run.own_kind,))
    result.update(trials=len(trials), grid_designs=len(grid), episodes_spent=spent, unique_configurations=unique)
    items: list[tuple[str, object]] = [("job", run.label), ("score fidelity", c.fidelity),
                                       ("evaluated in", ", ".join(run.fidelities) or "—")]
    if run.job == "search":
        items += [("budgets", f"{list(c.rungs)} episodes (η = {c.eta})"), ("seeds per trial", c.n_seeds),
                  ("similarity", f"σ = {c.sigma}, φ = {c.phi}" if c.use_similarity else "off"),
                  ("trials", len(trials)), ("episodes spent", f"{spent} of {c.total_episodes}")]
    else:
        items += [("grid budget", f"{c.grid_episodes} episodes"), ("seeds per design", c.grid_seeds),
                  ("episodes spent", spent)]
    items += [("unique configurations", unique), ("grid designs", len(grid)),
              ("evaluation", f"{c.eval_episodes} episodes per material, target {_span(c.task.target_mg)} mg, "
                             f"materials {', '.join(c.task.materials)}")]
    if run.summary and not run.partial and run.job == "search":
        items.append(("stopped", run.summary.get("stopped")))
    return H.Section("Overview", [H.facts(items)])


def best_designs(ctx: Context) -> H.Section:
    """The best designs: their errors per material, STL files and renders."""
    run, top, w = ctx.run, ctx.top, ctx.writer
    section = H.Section("Best designs")
    if not top:
        return section.add(H.paragraph("No design has a score yet."))
    rows = []
    for rank, r in enumerate(top, 1):
        stl = RunLayout(run.path).best_stl(rank, r.key)
        rows.append({"rank": rank, "key": r.key, "kind": r.kind, "budget": r.budget, "seeds": len(r.seeds),
                     "error_mg": r.score, **{f"{m}_mg": v for m, v in r.per_material.get(run.fidelity, {}).items()},
                     "stl": os.path.relpath(stl, w.out) if stl.exists() else ""})
    columns = tuple(dict.fromkeys(k for row in rows for k in row))
    t = Table("best", "Best designs", columns, tuple(rows),
              note=f"The best of the run's own {run.own_kind} records at the highest budget they reached; error in "
                   f"{run.fidelity} fidelity, mean over seeds.")
    section.add(H.table(t, w.table(t)))
    gallery = []
    for rank, r in enumerate(top, 1):
        ctx.log(f"report: rendering #{rank} {r.key}")
        data = render_design_png(r.tool, title=f"#{rank} {r.key}: {r.score:.3f} mg at {r.budget} episodes")
        rel = w.figure(f"best-{rank}", data)
        gallery.append(H.figure(data, "png", f"design #{rank}", f"#{rank} {r.key}", rel))
    return section.add(f'<div class="gallery">{"".join(gallery)}</div>')


def against_standard(ctx: Context) -> H.Section:
    """The best design against the standard tool on the same episodes (``comparison.json``, ``demo``); empty
    (not shown) for a run without one."""
    section = H.Section("Against the standard tool")
    path = RunLayout(ctx.run.path).comparison
    if not path.exists():
        return section
    c = read_json(path, "a comparison")
    s, w = c["settings"], ctx.writer
    if not ctx.top or (s["best"], s["budget"]) != (ctx.top[0].key, ctx.top[0].budget):
        if ctx.top:
            ctx.notes.append(f"{path.name} compares {s['best']} at {s['budget']} episodes, not the run's best now "
                             f"({ctx.top[0].key} at {ctx.top[0].budget}); not shown (powder-codesign demo redoes it)")
        return section
    rows = [{"tool": name, "key": c[name]["key"], "error_mg": c[name]["error_mg"],
             **{f"{m}_mg": v for m, v in c[name]["per_material"].items()}} for name in ("best", "standard")]
    t = Table("against_standard", "The best design against the standard tool", tuple(rows[0]), tuple(rows),
              note=f"Both trained alike ({s['budget']} episodes per seed) and evaluated on the same "
                   f"{s['fidelity']}-fidelity episodes, {s['episodes_per_material']} per powder (seed {s['seed']}, "
                   f"none of them scored in the search).")
    data = figures.against_standard(c)
    ctx.result["against_standard"] = {"best_mg": c["best"]["error_mg"], "standard_mg": c["standard"]["error_mg"],
                                      "improvement": c["improvement"]}
    section.add(H.table(t, w.table(t)))
    return section.add(H.figure(data, "png", "errors per powder", "Per powder: bars the means, points the episodes",
                                w.figure("against-standard", data)))


def final_protocol(ctx: Context) -> H.Section:
    """The final protocol (``final.json``, ``powder-codesign final``): the top designs with more seeds against the
    standard tool trained alike, per powder, with the paired test; empty (not shown) for a run without one."""
    section = H.Section("The final protocol")
    path = RunLayout(ctx.run.path).final
    if not path.exists():
        return section
    f = read_json(path, "a final protocol")
    s, w = f["settings"], ctx.writer
    rows = [{"key": d["key"], "budget": d["budget"], "seeds": len(d["seeds"]), "error_mg": d["error_mg"],
             "seed_sd_mg": d["seed_sd_mg"], "standard_mg": d["standard_mg"],
             "standard_seed_sd_mg": d["standard_seed_sd_mg"], "change": d["change"], "p_value": d["p_value"],
             "pairs": d["test"]["n"]} for d in f["designs"]]
    t = Table("final", "The top designs against the standard tool", tuple(rows[0]), tuple(rows),
              note=f"Seeds {s['seeds']} of each design and of the standard tool (trained alike), evaluated on the same "
                   f"{s['fidelity']}-fidelity episodes, {s['episodes_per_material']} per powder and seed (seed "
                   f"{s['seed']}); error: mean over seeds, sd: over seeds; p: paired two-sided t-test over every "
                   f"episode.")
    section.add(H.table(t, w.table(t)))
    c = f["chosen"]
    chosen = next(d for d in f["designs"] if d["key"] == c["key"])
    per = [{"material": m, **row} for m, row in chosen["per_material"].items()]
    t2 = Table("final_per_powder", f"Per powder: {c['key']} against the standard tool", tuple(per[0]), tuple(per),
               note="Means over seeds, their sd over seeds, and the paired t-test over the powder's episodes.")
    section.add(H.table(t2, w.table(t2)))
    ctx.result["final"] = {"chosen": c["key"], "error_mg": chosen["error_mg"], "standard_mg": chosen["standard_mg"],
                           "change": chosen["change"], "p_value": chosen["p_value"]}
    return section.add(f"<p>Chosen: {H.esc(c['key'])}, its STL <code>{H.esc(Path(c['stl']).name)}</code> beside its "
                       f"best seed's ({c['seed']}) policy <code>{H.esc(Path(c['onnx']).name)}</code> in "
                       f"<code>final/chosen/</code>.</p>")


def animation(ctx: Context, enabled: bool, fidelity: str) -> H.Section:
    """A GIF of one episode of the best design with its policy."""
    from powder_codesign.analysis.animation import rollout_animation

    run, top, result = ctx.run, ctx.top, ctx.result
    section = H.Section("The best tool at work")
    result["animation"] = None
    if not enabled or not top:
        return section
    ctx.log(f"report: simulating an episode of {top[0].key} ({fidelity} fidelity)")
    try:
        a = rollout_animation(run, top[0], fidelity=fidelity)
    except Exception as exc:  # the report goes on without it
        ctx.notes.append(f"rollout animation skipped: {type(exc).__name__}: {exc}")
        return section
    rel = ctx.writer.figure("rollout", a.gif, "gif")
    result["animation"] = {"key": a.key, "controller": a.controller, "fidelity": a.fidelity, "material": a.material,
                           "error_mg": a.error_mg, "frames": a.frames}
    caption = (f"{a.key} with its {a.controller}, {a.fidelity} fidelity, {a.material}: final error "
               f"{a.error_mg:.2f} mg ({a.frames} frames: the start and the end of each step)")
    return section.add(H.figure(a.gif, "gif", "rollout of the best design", caption, rel))


def rankings(ctx: Context) -> H.Section:
    """The anchor ranking in each fidelity."""
    run, w, result = ctx.run, ctx.writer, ctx.result
    section = H.Section("Anchor ranking")
    result["ranking"] = {}
    for fidelity in run.fidelities:
        t, rows = ranking_table(run, fidelity)
        tests = sorted({d.test for d in rows if d.test != "anchor"})
        result["ranking"][fidelity] = {"designs": len(rows), "ranks": max((d.rank for d in rows), default=0),
                                       "rank_1": [d.key for d in rows if d.rank == 1]}
        section.add(f"<h3>{H.esc(t.title)}</h3>").add(H.table(t, w.table(t)))
        if "one seed" in tests:
            section.add(H.paragraph("With one seed per design Student's t-test has no variance estimate; those "
                                    "designs are ordered by mean error alone (test: one seed)."))
    return section


def fidelity_gap(ctx: Context) -> H.Section:
    """The gap between the fidelities, the rank correlation, the scatter and the rank shifts."""
    w = ctx.writer
    section = H.Section("Fidelity gap")
    t, gap = tables.fidelity_gap(ctx.run)
    ctx.result["fidelity_gap"] = gap.to_dict() if gap.n else None
    if not gap.n:
        return section

    def fmt(v: float | None) -> str:
        return "undefined" if v is None else f"{v:.3f}"

    section.add(H.facts([("designs in both fidelities", gap.n), ("mean gap (high − low)", f"{fmt(gap.mean_gap_mg)} mg"),
                         ("mean |gap|", f"{fmt(gap.mean_abs_gap_mg)} mg"),
                         ("Spearman ρ (p)", f"{fmt(gap.spearman)} ({fmt(gap.spearman_p)})"),
                         ("Kendall τ (p)", f"{fmt(gap.kendall)} ({fmt(gap.kendall_p)})")]))
    section.add(H.paragraph("ρ and τ near 1 mean the low-fidelity order predicts the high-fidelity one; they are "
                            "undefined for fewer than two designs or when every error in a fidelity is equal."))
    section.add(H.table(t, w.table(t)))
    data = figures.fidelity_scatter(t.rows, gap)
    section.add(H.figure(data, "png", "fidelity scatter", "Mean error per design in both fidelities",
                         w.figure("fidelity-gap", data)))
    if gap.n >= 2:
        data = figures.rank_shift(gap)
        section.add(H.figure(data, "png", "rank shifts", "Anchor ranks in low and high fidelity",
                             w.figure("rank-shift", data)))
    return section


def heatmaps(ctx: Context) -> H.Section:
    """Heat maps of the grid designs per fidelity."""
    run, w = ctx.run, ctx.writer
    section = H.Section("Grid heat maps")
    records = {f: list(latest_per_design([r for r in evaluated(run, f) if r.kind in ("grid", "warmstart")]).values())
               for f in run.fidelities}
    for fidelity, data in figures.grid_heatmaps({f: rs for f, rs in records.items() if rs}).items():
        section.add(H.figure(data, "png", f"grid heat map {fidelity}",
                             f"Mean error of the grid designs over depth × width, per spike configuration, {fidelity} "
                             f"fidelity (one colour scale for both fidelities)", w.figure(f"grid-{fidelity}", data)))
    return section


def design_map(ctx: Context) -> H.Section:
    """The kernel PCA map of every evaluated design."""
    run, top, w, result = ctx.run, ctx.top, ctx.writer, ctx.result
    section = H.Section("Design map (kernel PCA)")
    records = sorted(latest_per_design(evaluated(run, run.fidelity)).values(), key=lambda r: r.index)
    result["kpca"] = None
    if len(records) < 2:
        return section.add(H.paragraph("A kernel PCA needs at least two evaluated designs."))
    emb = kpca([r.tool for r in records], run.config.similarity_weights)
    errors = [float(np.mean(r.scores[run.fidelity])) for r in records]
    result["kpca"] = {"designs": len(records), "explained": list(emb.explained)}
    data = figures.kpca_map(emb, records, errors, [r.key for r in top])
    section.add(H.figure(data, "png", "kernel PCA map",
                         "Every evaluated design, placed by kernel PCA with the morphological similarity as the "
                         "kernel, coloured by its error at the highest budget it reached; #n: the best designs",
                         w.figure("kpca", data)))
    t = Table("kpca", "Kernel PCA coordinates", ("key", "kind", "budget", "kpc1", "kpc2", "error_mg"),
              tuple({"key": r.key, "kind": r.kind, "budget": r.budget, "kpc1": float(p[0]), "kpc2": float(p[1]),
                     "error_mg": e} for r, p, e in zip(records, emb.points, errors)))
    w.table(t)
    return section


def exploration(ctx: Context, others: list[RunData]) -> H.Section:
    """Unique configurations against episodes, of this search and the runs compared with it."""
    run, w, result = ctx.run, ctx.writer, ctx.result
    section = H.Section("Exploration")
    runs = ([run] if run.job == "search" else []) + others
    curves = [(r.label, r.progress()) for r in runs]
    curves = [(label, points) for label, points in curves if points]
    result["exploration"] = [{"label": label, "episodes_spent": p[-1].episodes_spent,
                              "unique_configurations": p[-1].unique_configurations} for label, p in curves]
    if not curves:
        return section
    data = figures.unique_configurations(curves)
    section.add(H.figure(data, "png", "unique configurations", "Unique configurations against episodes spent "
                         "(from the trial records)",
                         w.figure("unique-configurations", data)))
    rows = tuple({"run": label, "trials": len(p), "episodes_spent": p[-1].episodes_spent,
                  "unique_configurations": p[-1].unique_configurations,
                  "per_1000_episodes": 1000 * p[-1].unique_configurations / max(p[-1].episodes_spent, 1),
                  "best_error_mg": p[-1].best_error_mg} for label, p in curves)
    t = Table("exploration", "Exploration", ("run", "trials", "episodes_spent", "unique_configurations",
                                             "per_1000_episodes", "best_error_mg"), rows)
    return section.add(H.table(t, w.table(t)))


def learning(ctx: Context) -> H.Section:
    """The learning curves of the best designs' policies."""
    run, top, w, notes, log = ctx.run, ctx.top, ctx.writer, ctx.notes, ctx.log
    section = H.Section("Learning curves")
    panels, rows = [], []
    log("report: reading learning curves")
    for rank, r in enumerate(top, 1):
        curves = learning_curves(run, r)
        if not curves:
            notes.append(f"learning curves: no training logs found for #{rank} {r.key}")
            continue
        panels.append((f"#{rank} {r.key}", curves))
        rows += [{"key": c.key, "seed": c.seed, "source": c.source, "episode": x, "error_mg": y}
                 for c in curves for x, y in zip(c.episodes, c.error_mg)]
    if not panels:
        return section
    data = figures.learning_curves(panels)
    section.add(H.figure(data, "png", "learning curves", "Final error of the training episodes of the best designs' "
                         "policies per seed (TensorBoard: every 4th episode; curve.csv: every episode; line: moving "
                         "average of 10 points)", w.figure("learning-curves", data)))
    w.table(Table("learning_curves", "Learning curves", ("key", "seed", "source", "episode", "error_mg"), tuple(rows)))
    return section


def error_tables(ctx: Context) -> H.Section:
    """Every evaluated design and budget, per fidelity."""
    run, w = ctx.run, ctx.writer
    section = H.Section("Errors per design and material")
    for fidelity in run.fidelities:
        t = error_table(run, fidelity)
        section.add(f"<details{' open' if len(t.rows) <= 12 else ''}><summary>{H.esc(t.title)} ({len(t.rows)} "
                    f"rows)</summary>{H.table(t, w.table(t))}</details>")
    return section
