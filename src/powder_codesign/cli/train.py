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
    SEED,
    Bounded,
    comma_names,
    count,
    design_options,
    emit,
    fidelity_option,
    out_option,
    progress,
    progress_bar,
    resolve_design,
)
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.loading import DEFAULT_FILL
from powder_codesign.train import (
    BaselineTuning,
    LearnerSettings,
    ScriptedController,
    TrainingRun,
    evaluate,
    tune_baseline,
)
from powder_codesign.train.named import DEFAULT_LEARNER, LEARNERS
from powder_codesign.train.named import learner as named_learner
from powder_codesign.train.settings import field_names
from powder_codesign.train.tuning import DEFAULT_CANDIDATES, DEFAULT_EPISODES_PER_MATERIAL
from powder_codesign.utils import checks
from powder_codesign.utils.config import from_mapping
from powder_codesign.utils.io import atomic_write_json, atomic_write_text, writable_folder


def task_from_options(materials: str | None, target_mg: float | None, load_mg: str | None,
                      base: TaskConfig | None = None, shake_time: float | None = None) -> TaskConfig:
    """The task the ``--materials``, ``--target-mg``, ``--load-mg`` and ``--shake-time`` options describe (the
    rest: *base*'s, or the defaults)."""
    fields: dict[str, Any] = {}
    if shake_time is not None:
        fields["shake_time_s"] = shake_time
    if target_mg is not None:
        fields["target_mg"] = target_mg
    if materials is not None:
        fields["materials"] = comma_names(materials, "--materials", "material")
    if load_mg:
        try:
            lo, hi = (float(v) for v in load_mg.split(","))
        except ValueError:
            raise click.BadParameter(f"{load_mg!r} must be 'LOW,HIGH' in mg", param_hint="--load-mg") from None
        fields["load_mg"] = (lo, hi)
    return dataclasses.replace(base or TaskConfig(), **fields)


ENV_OPTIONS = [
    click.option("--materials", default=None, metavar="A,B",
                 help="Materials, comma-separated (default: sand, salt, sugar, semolina; in validate, every "
                      "powder of the bench table)."),
    click.option("--target-mg", type=Bounded(0, low_open=True), default=None,
                 help=f"Target dose in mg (default {DEFAULT_TARGET_MG:g})."),
    click.option("--load-mg", default=None, metavar="LOW,HIGH",
                 help="Initial load of the standard tool in mg, scaled with capacity (default: a fill of "
                      f"{DEFAULT_FILL[0]:.0%}–{DEFAULT_FILL[1]:.0%} of the tool's measured capacity)."),
    click.option("--shake-time", type=Bounded(0, low_open=True), default=None, metavar="SECONDS",
                 help="The twin's shake: retraction and return time, each (default 0.05 s, Γ 0.77 for 3 mm); a "
                      "bench parameter, measured with 'powder-codesign shake-test'."),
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


def learner_settings(pairs: tuple[str, ...], config: Path | None = None, name: str | None = None) -> LearnerSettings:
    """LearnerSettings from a named learner (*name*, default :data:`DEFAULT_LEARNER`) or a YAML/TOML file
    (*config*, over SB3's defaults), and ``NAME=VALUE`` pairs over it (``net_arch=128,128``; numbers,
    ``true``/``false``, ``auto`` or an algorithm's name)."""
    if name is not None and config is not None:
        raise click.UsageError("give either --learner-name or --learner-config, not both")
    values: dict[str, Any] = asdict(LearnerSettings.load(config) if config is not None
                                    else named_learner(name or DEFAULT_LEARNER))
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
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of networks and environment.")
@click.option("--episodes", type=count(checks.MAX_EPISODES), default=330, show_default=True,
              help="Total training budget in episodes (a run resumes up to it).")
@out_option("train", "Root folder of training runs (<out>/<design key>/seed-<n>).")
@fidelity_option("Training fidelity.")
@click.option("--warm-start", "warm_start", type=click.Path(exists=True, file_okay=False, path_type=Path),
              default=None, help="Folder of a trained run whose networks start this one (a new run only: refused "
                                 "on a run that has a checkpoint, unless it is the donor that run began from).")
@click.option("--warm-start-buffer", is_flag=True, default=False,
              help="With --warm-start: also start from its replay buffer. Advised for DroQ-like learners (many "
                   "updates per step), which otherwise undo the donor's policy on a near-empty buffer.")
@click.option("--checkpoint-every", type=count(checks.MAX_EPISODES), default=None,
              help="Episodes between checkpoints (default 5, rounded up to a multiple of n_envs).")
@click.option("--learner-name", "learner_name", type=click.Choice(list(LEARNERS)), default=None,
              help=f"A named learner (default {DEFAULT_LEARNER}, the measured best: DroQ at discount 0.9 with "
                   "validation; sac: the paper's); --learner pairs override it.")
@click.option("--learner-config", "config", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None,
              help="Instead of --learner-name, a YAML or TOML file of learner settings over SB3's defaults (the "
                   "names below, at the top level or under 'learner:', e.g. configs/learners/tqc.yaml); "
                   "--learner pairs override it.")
@click.option("--learner", "--sac", "learner", multiple=True, metavar="NAME=VALUE",
              help=f"A learner setting (repeatable): {', '.join(field_names())}; e.g. --learner algorithm=tqc "
                   "--learner gradient_steps=4 --learner net_arch=128,128 (docs/train.md). A resumed run must be "
                   "given the same.")
@env_options
@JSON_OPTION
def train_command(preset, depth, width, spikes, seed, episodes, out, fidelity, warm_start, warm_start_buffer,
                  checkpoint_every, learner_name, config, learner, materials, target_mg, load_mg, shake_time,
                  as_json) -> None:
    """Train (or resume) a policy (SAC, TQC, CrossQ or DroQ) for one design and seed; progress on stderr.

    The learner is droq-g09 unless told (--learner-name sac: the paper's SAC; --learner-config FILE)."""
    if warm_start_buffer and warm_start is None:
        raise click.UsageError("--warm-start-buffer needs --warm-start DIR")
    design = resolve_design(preset, depth, width, spikes)
    task = task_from_options(materials, target_mg, load_mg, shake_time=shake_time)
    settings = learner_settings(learner, config, learner_name)
    run = TrainingRun(out, design, seed, fidelity=fidelity, task=task, settings=settings,
                      checkpoint_every=checkpoint_every)
    donor = None
    if warm_start is not None:
        donor = TrainingRun.from_folder(warm_start, "--warm-start")
        run.check_warm_start(donor, "--warm-start")  # on a run that exists it cannot apply: refused
    writable_folder(run.folder, "--out", keep=False)  # train makes it, and removes it again if refused at once
    with progress_bar(episodes, "episode", f"train {design.key} seed {seed}") as bar:
        bar.update(min(run.episodes, episodes))

        def on_episode(done: int, error_mg: float) -> None:
            bar.update(done - bar.n)
            bar.set_postfix_str(f"error {error_mg:.2f} mg", refresh=False)

        state = run.train(episodes, warm_start=donor, progress=bar.disable, on_episode=on_episode,
                          warm_start_buffer=warm_start_buffer)
    state["folder"] = str(run.folder)
    emit(state, as_json, lambda s: f"{s['key']} seed {s['seed']}: {s['episodes']} episodes, "
                                   f"{s['transitions']} transitions in {s['folder']}" + _best_note(s))


def _best_note(state: dict[str, Any]) -> str:
    """Where a run validates: which policy is its own (the best validated)."""
    best = state.get("validation")
    if best is None:
        return ""
    if "policy_episode" in best:
        return (f" (its policy: the best re-validated, episode {best['policy_episode']}, re-validation L "
                f"{best['revalidation_mg']:.2f} mg; best validation L {best['best_mg']:.2f} mg, episode "
                f"{best['best_episode']})")
    return f" (its policy: the best validated, episode {best['best_episode']}, validation L {best['best_mg']:.2f} mg)"


GAINS_EXAMPLE = "hold_fraction=0.4,ease=2,overshoot=0.3"


def baseline_gains(text: str, design: ToolDesign) -> tuple[ScriptedController, BaselineTuning | None]:
    """The controller ``--gains`` describes: a tune-baseline file of *design* (and the tuning), or
    ``NAME=VALUE`` pairs (the gains not named keep their defaults)."""
    if Path(text).is_file():
        try:
            tuning = BaselineTuning.load(text)
        except InputError as error:
            raise InputError(f"--gains: {error}") from None
        if tuning.design != design.key:
            raise InputError(f"--gains: {text} tuned the design {tuning.design}, not the evaluated {design.key}; "
                             "give that design (--preset/--depth/--width/--spikes) or its own tuning")
        return tuning.controller(), tuning
    if "=" not in text:
        raise InputError(f"--gains: {text!r} is neither a file nor NAME=VALUE pairs such as {GAINS_EXAMPLE}")
    values: dict[str, float] = {}
    for pair in (p.strip() for p in text.split(",")):
        name, _, number = (part.strip() for part in pair.partition("="))
        if not name or name in values:
            raise InputError(f"--gains: {pair!r} in {text!r}: give each gain once, as NAME=VALUE pairs such as "
                             f"{GAINS_EXAMPLE}")
        try:
            values[name] = float(number)
        except ValueError:
            raise InputError(f"--gains: {name}: {number!r} is not a number") from None
    return ScriptedController.from_dict(values, "--gains"), None


@click.command("evaluate")
@click.option("--run", "run_folder", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="Folder of a trained run (<root>/<key>/seed-<n>).")
@click.option("--baseline", is_flag=True, help="Evaluate the scripted baseline controller instead.")
@click.option("--gains", default=None, metavar="FILE_OR_PAIRS",
              help="With --baseline: its gains, from a 'tune-baseline' file of the evaluated design (whose task "
                   f"it then evaluates) or as pairs such as {GAINS_EXAMPLE} (default: the untuned ones).")
@design_options
@fidelity_option("Evaluation fidelity.")
@click.option("--episodes-per-material", type=count(checks.MAX_REPEATS), default=10, show_default=True,
              help="Episodes E per material.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the evaluation episodes.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for evaluation.json and errors.csv.")
@env_options
@JSON_OPTION
def evaluate_command(run_folder, baseline, gains, preset, depth, width, spikes, fidelity, episodes_per_material,
                     seed, out, materials, target_mg, load_mg, shake_time, as_json) -> None:
    """Evaluate a trained policy (or the scripted baseline): the error per material and L.

    The final error per material (mean and standard deviation) and the score L, their mean. With --run the
    task is the run's (with --gains FILE the tuning's); --materials, --target-mg and --load-mg change it."""
    if (run_folder is None) == (not baseline):
        raise click.UsageError("give exactly one of --run FOLDER or --baseline")
    if gains is not None and not baseline:
        raise click.UsageError("--gains sets the gains of --baseline")
    base_task, extra = None, {}
    if run_folder is not None:
        if any(v is not None for v in (preset, depth, width, spikes)):
            raise click.UsageError("--run evaluates the run's own design; --preset/--depth/--width/--spikes "
                                   "apply to --baseline only")
        run = TrainingRun.from_folder(run_folder, "--run")
        design, controller, base_task = run.design, run.controller(), run.task
        label = str(run_folder) + _best_note(run.state() or {})
    else:
        design, controller, tuning = resolve_design(preset, depth, width, spikes), ScriptedController(), None
        if gains is not None:
            controller, tuning = baseline_gains(gains, design)
        label, extra = "baseline", {"gains": controller.gains}
        if tuning is not None:
            label, base_task = f"baseline tuned in {gains}", TaskConfig.from_dict(tuning.task)
    task = task_from_options(materials, target_mg, load_mg, base=base_task, shake_time=shake_time)
    if out is not None:
        writable_folder(out, "--out")
    progress(f"evaluating {label} on {design.key} ({fidelity} fidelity)")
    with progress_bar(episodes_per_material * len(task.materials), "episode", "evaluate") as bar:
        result = evaluate(controller, design, fidelity, episodes_per_material=episodes_per_material, seed=seed,
                          task=task, progress=lambda done: bar.update(done - bar.n))
    summary = result.to_dict() | {"controller": label} | extra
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


@click.command("tune-baseline")
@design_options
@click.option("--candidates", type=count(checks.MAX_REPEATS), default=DEFAULT_CANDIDATES, show_default=True,
              help="Gains scored: the untuned ones, then a scrambled Sobol sample of the search box.")
@click.option("--episodes-per-material", type=count(checks.MAX_REPEATS), default=DEFAULT_EPISODES_PER_MATERIAL,
              show_default=True, help="Episodes per material scoring each candidate (the same for every one).")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Seed of the sample and of its episodes (never those of 'evaluate --seed', which stay held out).")
@out_option("baseline", "Folder of tunings: <out>/<design key>.json, resumed when there with the same settings.")
@fidelity_option("Tuning fidelity.")
@env_options
@JSON_OPTION
def tune_baseline_command(preset, depth, width, spikes, candidates, episodes_per_material, seed, out, fidelity,
                          materials, target_mg, load_mg, shake_time, as_json) -> None:
    """Tune the scripted baseline's gains for one design by a small search; the best gains and L.

    Every candidate is scored on the same episodes; a file already there with the same settings is resumed
    (and extended to more --candidates). Evaluate the tuned controller on held-out episodes with
    'evaluate --baseline --gains FILE'."""
    design = resolve_design(preset, depth, width, spikes)
    task = task_from_options(materials, target_mg, load_mg, shake_time=shake_time)
    path = writable_folder(out, "--out") / f"{design.key}.json"
    if path.exists():
        progress(f"resuming {path}")
    with progress_bar(candidates * episodes_per_material * len(task.materials), "episode",
                      f"tune-baseline {design.key}") as bar:
        tuning = tune_baseline(design, task=task, fidelity=fidelity, candidates=candidates,
                               episodes_per_material=episodes_per_material, seed=seed, checkpoint=path,
                               progress=lambda done: bar.update(done - bar.n))
    summary = tuning.to_dict() | {"file": str(path)}

    def human(s: dict[str, Any]) -> str:
        def row(label: str, gains: dict[str, float], score: float) -> str:
            return f"{label:<10} {' '.join(f'{k}={v:g}' for k, v in gains.items()):<48} L {score:6.2f} mg"

        return "\n".join([
            f"{s['design']}: {s['candidates']} candidates, {tuning.episodes_per_candidate} episode(s) each "
            f"({s['fidelity']} fidelity, seed {s['seed']}) in {s['file']}",
            row("untuned", s["scored"][0]["gains"], s["default_score_mg"]),
            row(f"best #{s['best_index']}", s["best_gains"], s["best_score_mg"]),
            f"(on the tuning's episodes; held out: evaluate --baseline --gains {s['file']})"])

    emit(summary, as_json, human)
