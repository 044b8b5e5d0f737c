"""The closed loop for one dose (SPEC §7): read the balance → ask the policy → command the robot.

``dispense()`` tares, then for each step waits (bounded) for a stable reading, forms the observation, asks
the policy, commands the robot (incline, then shake) and appends the step to the log file at once (flushed
and synced, so a crash keeps the steps so far). It ends with a final reading and the error |target − final|.
A balance or robot error stops the loop with ``DoseAborted``, which carries the steps done; the log is kept.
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

from powder_codesign.deploy.balance import Balance, BalanceError, Reading
from powder_codesign.deploy.onnx_policy import PolicyStep
from powder_codesign.deploy.robot import Robot, RobotError

LOG_FORMATS = ("jsonl", "csv")


class DosePolicy(Protocol):
    """What the loop asks: an ``OnnxPolicy``, or anything with the same ``step``."""

    def step(self, reading_mg: float, target_mg: float, pitch_deg: float) -> PolicyStep: ...


@dataclass(frozen=True)
class StepRecord:
    """One logged step: the reading it acted on, the policy's action and the commands sent.

    ``pitch_deg`` is the pitch observed before the step; ``incline_deg`` the change commanded (the policy's
    incline, kept within the robot's pitch range as the environment keeps the pitch within [0°, 45°]).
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


@dataclass(frozen=True)
class DoseResult:
    """A finished dose: the final reading and its error, every step, and where the log is."""

    target_mg: float
    final_mg: float
    final_stable: bool
    error_mg: float
    steps: tuple[StepRecord, ...]
    log: str | None
    duration_s: float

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
        return {"error": str(self), "failed_step": self.failed_step, "log": self.log,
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
        raise ValueError(f"{name}: {value!r} must be a finite number ≥ {low:g}")
    return float(value)


def dispense(policy: DosePolicy, balance: Balance, robot: Robot, target_mg: float, steps: int = 10,
             log: str | Path | None = None, *, stable_timeout_s: float = 5.0, poll_s: float = 0.05, tare: bool = True,
             on_step: Callable[[StepRecord], None] | None = None) -> DoseResult:
    """Dispense one dose of *target_mg* in *steps* steps.

    :param policy: an ``OnnxPolicy`` (or anything with its ``step``).
    :param balance: the balance under the vial; tared first unless *tare* is false.
    :param robot: the robot holding the loaded tool at the dispensing pose; it enforces its limits.
    :param log: the step log (``.csv`` for CSV, otherwise JSON Lines); ``None``: no file.
    :param stable_timeout_s: how long each reading waits for a stable value before it takes an unstable one.
    :param on_step: called with each step's record after it is logged (e.g. to print it).
    :raises DoseAborted: a balance or robot error stopped the loop (the log keeps the steps done).
    """
    target = _number("target_mg", target_mg, 0.0)
    if target <= 0:
        raise ValueError(f"target_mg: {target_mg!r} must be positive")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps: {steps!r} must be an integer ≥ 1")
    _number("stable_timeout_s", stable_timeout_s, 0.0)
    _number("poll_s", poll_s, 0.0)
    step_log = StepLog(log) if log is not None else None
    log_name = str(step_log.path) if step_log is not None else None
    records: list[StepRecord] = []
    started = time.monotonic()
    current = 0
    try:
        if tare:
            balance.tare()
        for current in range(1, steps + 1):
            reading = read_settled(balance, stable_timeout_s, poll_s)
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
                                incline_deg=incline, shake_mm=decision.shake_mm)
            records.append(record)
            if step_log is not None:
                step_log.write(record)
            if on_step is not None:
                on_step(record)
        current = steps + 1
        final = read_settled(balance, stable_timeout_s, poll_s)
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
                      duration_s=time.monotonic() - started)
