"""The closed loop for one dose (SPEC §7): read the balance → ask the policy → command the robot.

``dispense()`` tares, then for each step waits (bounded) for a stable reading, forms the observation, asks
the policy, commands the robot (incline, then shake) and appends the step to the log file at once (flushed
and synced, so a crash keeps the steps so far). It ends with a final reading and the error |target − final|.

A dose stops when it is done (SPEC §7): no motion is commanded once a stable reading is within the
tolerance of the target (``end_reason`` ``"done"``) or above it (``"overdosed"`` beyond the tolerance);
otherwise it ends after its steps (``"steps exhausted"``). A balance or robot error, or an implausible
reading (negative beyond the tolerance, a jump larger than the tool's load), stops the loop with
``DoseAborted`` (``"aborted"``), which carries the steps done; the log is kept.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

from powder_codesign.deploy.balance import Balance, BalanceError, ImplausibleReading, Reading
from powder_codesign.deploy.onnx_policy import PolicyStep
from powder_codesign.deploy.robot import Robot, RobotError
from powder_codesign.errors import InputError

LOG_FORMATS = ("jsonl", "csv")
END_REASONS = ("done", "overdosed", "aborted", "steps exhausted")
#: Readability assumed when the balance's display step cannot be read from its lines (mg).
DEFAULT_READABILITY_MG = 0.01
#: The default tolerance of a dose is this many times the balance's readability.
TOLERANCE_STEPS = 5


class DosePolicy(Protocol):
    """What the loop asks: an ``OnnxPolicy``, or anything with the same ``step``."""

    def step(self, reading_mg: float, target_mg: float, pitch_deg: float) -> PolicyStep: ...


@dataclass(frozen=True)
class StepRecord:
    """One logged step: the reading it acted on, the policy's action and the commands sent.

    ``pitch_deg`` is the pitch observed before the step; ``incline_deg`` the change commanded (the policy's
    incline, kept within the robot's pitch range as the environment keeps the pitch within [0°, 45°]);
    ``clamped_deg`` what was cut off (the policy's incline − ``incline_deg``; 0 when nothing was).
    """

    step: int
    time: str
    elapsed_s: float
    target_mg: float
    reading_mg: float
    stable: bool
    pitch_deg: float
    action_incline: float
    action_shake: float
    incline_deg: float
    shake_mm: float
    clamped_deg: float = 0.0


@dataclass(frozen=True)
class DoseResult:
    """A finished dose: the final reading and its error, every step, where the log is, and why it ended
    (``done``, ``overdosed`` or ``steps exhausted``) within which tolerance."""

    target_mg: float
    final_mg: float
    final_stable: bool
    error_mg: float
    steps: tuple[StepRecord, ...]
    log: str | None
    duration_s: float
    end_reason: str = "steps exhausted"
    tolerance_mg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["steps"] = [asdict(s) for s in self.steps]
        return data


class DoseAborted(Exception):
    """The loop stopped on a balance or robot error. ``steps`` are those completed (all of them in the log),
    ``failed_step`` the step it stopped in (0 is the tare, ``steps + 1`` the final reading), ``cause`` the
    error."""

    def __init__(self, message: str, *, steps: tuple[StepRecord, ...], failed_step: int, log: str | None,
                 cause: BaseException) -> None:
        super().__init__(message)
        self.steps = steps
        self.failed_step = failed_step
        self.log = log
        self.cause = cause

    def to_dict(self) -> dict[str, Any]:
        return {"error": str(self), "end_reason": "aborted", "failed_step": self.failed_step, "log": self.log,
                "steps": [asdict(s) for s in self.steps]}


class StepLog:
    """Appends ``StepRecord`` rows to a JSON Lines (default) or CSV (``.csv``) file, each flushed and synced
    as it is written. The file is created anew (an existing one is replaced)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.format = "csv" if self.path.suffix.lower() == ".csv" else "jsonl"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self._csv: Any = None
        if self.format == "csv":
            self._csv = csv.DictWriter(self._fh, fieldnames=[f.name for f in fields(StepRecord)])
            self._csv.writeheader()
            self._sync()

    def write(self, record: StepRecord) -> None:
        if self._csv is not None:
            self._csv.writerow(asdict(record))
        else:
            self._fh.write(json.dumps(asdict(record)) + "\n")
        self._sync()

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def read_log(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a step log (JSON Lines or CSV), with numbers and flags parsed."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    types = {f.name: f.type for f in fields(StepRecord)}
    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            rows.append({k: (int(v) if types[k] == "int" else float(v) if types[k] == "float"
                             else v == "True" if types[k] == "bool" else v) for k, v in row.items()})
    return rows


def read_settled(balance: Balance, timeout_s: float, poll_s: float = 0.05,
                 clock: Callable[[], float] = time.monotonic) -> Reading:
    """The first stable reading within *timeout_s* seconds, or else the last (unstable) one."""
    deadline = clock() + timeout_s
    while True:
        reading = balance.read()
        if reading.stable or clock() >= deadline:
            return reading
        time.sleep(poll_s)


def _number(name: str, value: Any, low: float = -math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < low:
        raise InputError(f"{name}: {value!r} must be a finite number ≥ {low:g}")
    return float(value)


def readability_mg(reading: Reading) -> float | None:
    """The display step of a stable SBI *reading* in mg, or ``None`` when its line does not show it."""
    from powder_codesign.deploy import sbi

    if not reading.stable or not reading.raw.strip():
        return None
    try:
        return sbi.step_mg(reading)
    except (ValueError, IndexError, ArithmeticError):
        return None


def _check_plausible(reading: Reading, previous_mg: float | None, tolerance_mg: float,
                     max_jump_mg: float | None) -> None:
    """A reading that the dose cannot have produced is an ``ImplausibleReading``."""
    mass = reading.mass_mg
    if not math.isfinite(mass):
        raise ImplausibleReading(f"reading {mass!r} mg is not a number")
    if mass < -tolerance_mg:
        raise ImplausibleReading(f"reading {mass:g} mg is negative beyond the tolerance {tolerance_mg:g} mg "
                                 f"(the tare was lost or the pan was touched)")
    if max_jump_mg is not None and previous_mg is not None and abs(mass - previous_mg) > max_jump_mg:
        raise ImplausibleReading(f"reading jumped from {previous_mg:g} mg to {mass:g} mg, more than the tool's "
                                 f"load of {max_jump_mg:g} mg (something else is on the pan)")


def dispense(policy: DosePolicy, balance: Balance, robot: Robot, target_mg: float, steps: int = 10,
             log: str | Path | None = None, *, stable_timeout_s: float = 5.0, poll_s: float = 0.05, tare: bool = True,
             on_step: Callable[[StepRecord], None] | None = None, tolerance_mg: float | None = None,
             max_jump_mg: float | None = None) -> DoseResult:
    """Dispense one dose of *target_mg* in *steps* steps.

    :param policy: an ``OnnxPolicy`` (or anything with its ``step``).
    :param balance: the balance under the vial; tared first unless *tare* is false.
    :param robot: the robot holding the loaded tool at the dispensing pose; it enforces its limits.
    :param log: the step log (``.csv`` for CSV, otherwise JSON Lines); ``None``: no file.
    :param stable_timeout_s: how long each reading waits for a stable value before it takes an unstable one.
    :param on_step: called with each step's record after it is logged (e.g. to print it).
    :param tolerance_mg: the dose is done when a stable reading is within this of the target (default: the
        balance's readability, read from its first stable reading, × 5; 0.01 mg × 5 if it does not show it).
    :param max_jump_mg: the tool's load: a reading that changes by more than this from the one before (or
        from zero after the tare) is implausible and aborts the dose (default: no such check).
    :raises DoseAborted: a balance or robot error, or an implausible reading, stopped the loop (the log keeps
        the steps done).
    """
    target = _number("target_mg", target_mg, 0.0)
    if target <= 0:
        raise InputError(f"target_mg: {target_mg!r} must be positive")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise InputError(f"steps: {steps!r} must be an integer ≥ 1")
    _number("stable_timeout_s", stable_timeout_s, 0.0)
    _number("poll_s", poll_s, 0.0)
    if tolerance_mg is not None and not _number("tolerance_mg", tolerance_mg, 0.0) > 0:
        raise InputError(f"tolerance_mg: {tolerance_mg!r} must be positive")
    if max_jump_mg is not None and not _number("max_jump_mg", max_jump_mg, 0.0) > 0:
        raise InputError(f"max_jump_mg: {max_jump_mg!r} must be positive")
    step_log = StepLog(log) if log is not None else None
    log_name = str(step_log.path) if step_log is not None else None
    records: list[StepRecord] = []
    started = time.monotonic()
    current = 0
    tolerance, end_reason, final = tolerance_mg, "steps exhausted", None
    previous: float | None = 0.0 if tare else None  # without a tare the first reading is not a jump from 0

    def settled() -> Reading:
        nonlocal tolerance, previous
        reading = read_settled(balance, stable_timeout_s, poll_s)
        if tolerance is None and reading.stable:
            tolerance = TOLERANCE_STEPS * (readability_mg(reading) or DEFAULT_READABILITY_MG)
        _check_plausible(reading, previous, tolerance or TOLERANCE_STEPS * DEFAULT_READABILITY_MG, max_jump_mg)
        previous = reading.mass_mg
        return reading

    try:
        if tare:
            balance.tare()
        for current in range(1, steps + 1):
            reading = settled()
            if reading.stable and reading.mass_mg >= target - tolerance:  # type: ignore[operator]
                end_reason = "done" if reading.mass_mg <= target + tolerance else "overdosed"  # type: ignore[operator]
                final = reading  # no motion once the dose is done (or over)
                break
            now = datetime.now(timezone.utc).isoformat(timespec="milliseconds")
            pitch = robot.pitch_deg
            decision = policy.step(reading.mass_mg, target, pitch)
            lim = robot.limits
            incline = min(max(decision.incline_deg, lim.min_pitch_deg - pitch), lim.max_pitch_deg - pitch)
            robot.incline(incline)
            robot.shake(decision.shake_mm)
            record = StepRecord(step=current, time=now, elapsed_s=round(time.monotonic() - started, 6),
                                target_mg=target, reading_mg=reading.mass_mg, stable=reading.stable,
                                pitch_deg=pitch, action_incline=decision.action[0], action_shake=decision.action[1],
                                incline_deg=incline, shake_mm=decision.shake_mm,
                                clamped_deg=decision.incline_deg - incline)
            records.append(record)
            if step_log is not None:
                step_log.write(record)
            if on_step is not None:
                on_step(record)
        if final is None:
            current = steps + 1
            final = settled()
            if final.stable and final.mass_mg > target + tolerance:  # type: ignore[operator]
                end_reason = "overdosed"
            elif final.stable and abs(final.mass_mg - target) <= tolerance:  # type: ignore[operator]
                end_reason = "done"
    except (BalanceError, RobotError) as exc:
        where = {0: "the tare", steps + 1: "the final reading"}.get(current, f"step {current} of {steps}")
        source = "balance" if isinstance(exc, BalanceError) else "robot"
        kept = f"; the log keeps {len(records)} step(s) in {log_name}" if log_name else ""
        raise DoseAborted(f"dose stopped at {where}: {source}: {exc}{kept}", steps=tuple(records),
                          failed_step=current, log=log_name, cause=exc) from exc
    finally:
        if step_log is not None:
            step_log.close()
    return DoseResult(target_mg=target, final_mg=final.mass_mg, final_stable=final.stable,
                      error_mg=abs(target - final.mass_mg), steps=tuple(records), log=log_name,
                      duration_s=time.monotonic() - started, end_reason=end_reason, tolerance_mg=tolerance)
