"""Run folders (SPEC §5.4): ``run.json`` records the job and its configuration; a resume must match it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from powder_codesign import __version__
from powder_codesign.errors import InputError
from powder_codesign.search.config import GRID_UNUSED_FIELDS, RESUMABLE_FIELDS, SearchConfig
from powder_codesign.search.layout import RUN_FILE, TRIALS_FILE, RunLayout
from powder_codesign.utils.io import atomic_write_json, read_json
from powder_codesign.utils.lock import LOCK_FILE


def prepare_run(out: Path, config: SearchConfig, job: str, resume: bool, extra: dict[str, Any] | None = None) -> None:
    """Create the run folder *out*, or check that the run it holds is the same job with the same settings.

    Without *resume*, a folder that already holds a run is an error (nothing is overwritten); with it, a
    configuration that differs in anything but the total budget or the workers is an error too."""
    out = Path(out)
    layout = RunLayout(out)
    path = layout.run_file
    extra = extra or {}
    if path.exists():
        saved = read_json(path, "a run file")
        if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict):
            raise InputError(f"{path}: not a run file (no 'config' mapping); restore it or choose another --out")
        if not resume:
            raise InputError(f"out: {str(out)!r} already holds a {saved.get('job')} run; pass --resume to continue "
                             f"it or choose another --out")
        if saved.get("job") != job:
            raise InputError(f"out: {str(out)!r} holds a {saved.get('job')} run, not a {job} run")
        old = SearchConfig.from_run_file(saved["config"], f"{path}: config")
        was, now = old.to_dict(), config.to_dict()
        unused = GRID_UNUSED_FIELDS if job == "grid" else frozenset()
        changes = [(k, was[k], now[k]) for k in old.differences(config, ignore=unused)]
        changes += [(k, saved.get("extra", {}).get(k), extra[k]) for k in sorted(extra)
                    if saved.get("extra", {}).get(k) != extra[k]]
        if changes:
            listed = "; ".join(f"{k} {a!r} -> {b!r}" for k, a, b in changes)
            may = ", ".join(sorted(RESUMABLE_FIELDS))
            raise InputError(f"resume: the settings differ from those {str(out)!r} was started with ({listed}); "
                             f"only {may} may change (use a new --out otherwise)")
    elif out.exists() and any(p.name not in (layout.grid.name, layout.base.name, LOCK_FILE) for p in out.iterdir()):
        raise InputError(f"out: {str(out)!r} exists and is not a run folder; choose an empty or new folder")
    if config.base_policy is not None:  # before run.json: a base that cannot serve leaves no run behind
        from powder_codesign.search.base_policy import import_base

        import_base(config.base_policy, layout.base, config.learner)
    atomic_write_json(path, {"job": job, "config": config.to_dict(), "extra": extra, "version": __version__})


def policy_path(run_dir: str | Path, path: str) -> Path:
    """The folder a record's ``snapshot`` names (relative to the run, or absolute), confined to the run folder
    and the grid folder the run was started with (``run.json``): files that can run code are never loaded
    from elsewhere on a record's say-so. A path outside them is a ``ValueError``."""
    run_dir = Path(run_dir)
    p = Path(path)
    resolved = (p if p.is_absolute() else run_dir / p).resolve()
    roots = [run_dir.resolve()]
    saved = read_json(run_dir / RUN_FILE, "a run file") if (run_dir / RUN_FILE).exists() else {}
    grid = saved.get("extra", {}).get("grid") if isinstance(saved, dict) and isinstance(saved.get("extra"), dict) \
        else None
    if isinstance(grid, str):
        roots.append(Path(grid).resolve())
    if not any(resolved == root or resolved.is_relative_to(root) for root in roots):
        raise InputError(f"snapshot: {path!r} in {run_dir / TRIALS_FILE} is outside the run folder"
                         f"{' and its grid' if len(roots) > 1 else ''}; policies are loaded only from there")
    return resolved
