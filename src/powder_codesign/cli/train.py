"""``powder-codesign train`` and ``powder-codesign evaluate`` (SPEC §4)."""

from __future__ import annotations

import csv
import dataclasses
import io
from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import (
    JSON_OPTION,
    design_options,
    emit,
    fidelity_option,
    out_option,
    progress,
    progress_bar,
    resolve_design,
)
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.sim.loading import DEFAULT_FILL
from powder_codesign.train import LearnerSettings, ScriptedController, TrainingRun, evaluate
from powder_codesign.train.settings import field_names
from powder_codesign.utils.config import from_mapping
from powder_codesign.utils.io import atomic_write_json, atomic_write_text, writable_folder


def task_from_options(materials: str | None, target_mg: float | None, load_mg: str | None,
                      base: TaskConfig | None = None) -> TaskConfig:
    """The task the ``--materials``, ``--target-mg`` and ``--load-mg`` options describe (the rest: *base*'s, or
    the defaults)."""
    fields: dict[str, Any] = {}
    if target_mg is not None:
        fields["target_mg"] = target_mg
    if materials:
        fields["materials"] = tuple(m.strip() for m in materials.split(",") if m.strip())
    if load_mg:
        try:
            lo, hi = (float(v) for v in load_mg.split(","))
        except ValueError:
            raise click.BadParameter(f"{load_mg!r} must be 'LOW,HIGH' in mg", param_hint="--load-mg") from None
        fields["load_mg"] = (lo, hi)
    return dataclasses.replace(base or TaskConfig(), **fields)


ENV_OPTIONS = [
    click.option("--materials", default=None, metavar="A,B",
                 help="Materials drawn per episode (default: sand, salt, sugar, semolina)."),
    click.option("--target-mg", type=float, default=None, help=f"Target dose in mg (default {DEFAULT_TARGET_MG:g})."),
    click.option("--load-mg", default=None, metavar="LOW,HIGH",
                 help="Initial load of the standard tool in mg, scaled with capacity (default: a fill of "
                      f"{DEFAULT_FILL[0]:.0%}–{DEFAULT_FILL[1]:.0%} of the tool's measured capacity)."),
]


def _number(text: str) -> int | float | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _flag(text: str) -> int | float | str | bool:
    lowered = text.strip().lower()
    return {"true": True, "false": False}.get(lowered, _number(text))


def learner_settings(pairs: tuple[str, ...], config: Path | None = None) -> LearnerSettings:
    """LearnerSettings from a YAML/TOML file (*config*) and ``NAME=VALUE`` pairs over it (``net_arch=128,128``;
    numbers, ``true``/``false``, ``auto`` or an algorithm's name)."""
    values: dict[str, Any] = {} if config is None else asdict(LearnerSettings.load(config))
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise click.BadParameter(f"{pair!r} must be NAME=VALUE", param_hint="--learner")
        try:
            values[name] = (tuple(int(v) for v in text.split(",")) if name == "net_arch" else _flag(text))
        except ValueError:
            raise click.BadParameter(f"net_arch: {text!r} must be comma-separated layer widths",
                                     param_hint="--learner") from None
    try:
        return from_mapping(LearnerSettings, values, "learner")
    except ValueError as error:
        raise click.BadParameter(str(error), param_hint="--learner") from None


def env_options(func):
    for option in reversed(ENV_OPTIONS):
        func = option(func)
    return func


@click.command("train")
@design_options
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of networks and environment.")
@click.option("--episodes", type=click.IntRange(min=1), default=330, show_default=True,
              help="Total training budget in episodes (a run resumes up to it).")
@out_option("train", "Root folder of training runs (<out>/<design key>/seed-<n>).")
@fidelity_option("Training fidelity.")
@click.option("--warm-start", "warm_start", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="Folder of a trained run whose networks start this one.")
@click.option("--checkpoint-every", type=click.IntRange(min=1), default=None,
              help="Episodes between checkpoints (default 5, rounded up to a multiple of n_envs).")
@click.option("--learner-config", "config", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None,
              help="A YAML or TOML file of learner settings (the names below, at the top level or under "
                   "'learner:', e.g. configs/learners/tqc.yaml); --learner pairs override it.")
@click.option("--learner", "--sac", "learner", multiple=True, metavar="NAME=VALUE",
              help=f"A learner setting (repeatable): {', '.join(field_names())}; e.g. --learner algorithm=tqc "
                   "--learner gradient_steps=4 --learner net_arch=128,128 (docs/train.md). A resumed run must be "
                   "given the same.")
@env_options
@JSON_OPTION
def train_command(preset, depth, width, spikes, seed, episodes, out, fidelity, warm_start, checkpoint_every, config,
                  learner, materials, target_mg, load_mg, as_json) -> None:
    """Train (or resume) a policy (SAC, TQC, CrossQ or DroQ) for one design and seed; progress on stderr."""
    design = resolve_design(preset, depth, width, spikes)
    task = task_from_options(materials, target_mg, load_mg)
    run = TrainingRun(out, design, seed, fidelity=fidelity, task=task, settings=learner_settings(learner, config),
                      checkpoint_every=checkpoint_every)
    donor = None
    if warm_start is not None:
        donor = TrainingRun.from_folder(warm_start, "--warm-start")
    writable_folder(run.folder, "--out")
    with progress_bar(episodes, "episode", f"train {design.key} seed {seed}") as bar:
        bar.update(min(run.episodes, episodes))

        def on_episode(done: int, error_mg: float) -> None:
            bar.update(done - bar.n)
            bar.set_postfix_str(f"error {error_mg:.2f} mg", refresh=False)

        state = run.train(episodes, warm_start=donor, progress=bar.disable, on_episode=on_episode)
    state["folder"] = str(run.folder)
    emit(state, as_json, lambda s: f"{s['key']} seed {s['seed']}: {s['episodes']} episodes, "
                                   f"{s['transitions']} transitions in {s['folder']}")


@click.command("evaluate")
@click.option("--run", "run_folder", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="Folder of a trained run (<root>/<key>/seed-<n>).")
@click.option("--baseline", is_flag=True, help="Evaluate the scripted baseline controller instead.")
@design_options
@fidelity_option("Evaluation fidelity.")
@click.option("--episodes-per-material", type=click.IntRange(min=1), default=10, show_default=True,
              help="Episodes E per material.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the evaluation episodes.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for evaluation.json and errors.csv.")
@env_options
@JSON_OPTION
def evaluate_command(run_folder, baseline, preset, depth, width, spikes, fidelity, episodes_per_material, seed,
                     out, materials, target_mg, load_mg, as_json) -> None:
    """Evaluate a trained policy (or the scripted baseline): the error per material and L.

    The final error per material (mean and standard deviation) and the score L, their mean. With --run the
    task is the run's; --materials, --target-mg and --load-mg change it."""
    if (run_folder is None) == (not baseline):
        raise click.UsageError("give exactly one of --run FOLDER or --baseline")
    if run_folder is not None:
        if any(v is not None for v in (preset, depth, width, spikes)):
            raise click.UsageError("--run evaluates the run's own design; --preset/--depth/--width/--spikes "
                                   "apply to --baseline only")
        run = TrainingRun.from_folder(run_folder, "--run")
        design, controller, label = run.design, run.controller(), str(run_folder)
    else:
        design, controller, label = resolve_design(preset, depth, width, spikes), ScriptedController(), "baseline"
    if out is not None:
        writable_folder(out, "--out")
    progress(f"evaluating {label} on {design.key} ({fidelity} fidelity)")
    task = task_from_options(materials, target_mg, load_mg, base=run.task if run_folder is not None else None)
    with progress_bar(episodes_per_material * len(task.materials), "episode", "evaluate") as bar:
        result = evaluate(controller, design, fidelity, episodes_per_material=episodes_per_material, seed=seed,
                          task=task, progress=lambda done: bar.update(done - bar.n))
    summary = result.to_dict() | {"controller": label}
    if out is not None:
        atomic_write_json(out / "evaluation.json", summary)
        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(["material", "episode", "error_mg", "spilled_mg"])
        for material, errors in result.errors.items():
            for i, (e, s) in enumerate(zip(errors, result.spilled[material])):
                writer.writerow([material, i, e, s])
        atomic_write_text(out / "errors.csv", text.getvalue())
    emit(summary, as_json, lambda s: "\n".join(
        [f"{m:<20} {v['mean_mg']:6.2f} ± {v['std_mg']:.2f} mg" for m, v in s["per_material"].items()]
        + [f"{'L (score)':<20} {s['score_mg']:6.2f} mg"]))
