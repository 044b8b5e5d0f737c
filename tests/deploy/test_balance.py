"""The Sartorius driver against the simulated balance on a real pseudo-terminal, through pyserial."""

from __future__ import annotations

import logging
import os
import re
import time
from collections.abc import Iterator

import pytest
import serial

from powder_codesign.deploy import (
    Balance,
    BalanceDeviceError,
    BalanceDisconnected,
    BalanceOverload,
    BalanceProtocolError,
    BalanceTimeout,
    SartoriusBalance,
    SartoriusConfig,
    SimulatedSartorius,
)

pytestmark = pytest.mark.timeout(20)

# A reply is waited for this long: generous, so a loaded CI machine that starves the simulator's thread for a
# moment does not turn a garbled-reply test into a timeout. Tests where silence is the point use SILENCE_S.
TIMEOUT_S = 5.0
SILENCE_S = 0.3


@pytest.fixture
def sim() -> Iterator[SimulatedSartorius]:
    with SimulatedSartorius(0.0) as simulated:
        yield simulated


def connect(sim: SimulatedSartorius, **settings: object) -> SartoriusBalance:
    options: dict[str, object] = {"timeout": TIMEOUT_S, **settings}
    return SartoriusBalance(SartoriusConfig(port=sim.port, **options))  # type: ignore[arg-type]


@pytest.fixture
def balance(sim: SimulatedSartorius) -> Iterator[SartoriusBalance]:
    with connect(sim) as driver:
        yield driver


def test_simulator_speaks_sbi_on_a_real_pty(sim: SimulatedSartorius) -> None:
    sim.set_mass(12.3)
    assert sim.port.startswith("/dev/") and os.path.exists(sim.port)
    with serial.Serial(port=sim.port, baudrate=9600, parity="O", timeout=1.0) as port:
        port.write(b"\x1bP\r\n")
        assert port.read_until(b"\n") == b"N     +   0.0123 g  \r\n"
        sim.ident = None
        port.write(b"\x1bP")  # CR LF is optional
        assert port.read_until(b"\n") == b"+   0.0123 g  \r\n"


def test_balance_is_a_balance(balance: SartoriusBalance) -> None:
    assert isinstance(balance, Balance)


def test_stable_reading(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.set_mass(12345.6)
    reading = balance.read()
    assert (reading.mass_mg, reading.stable, reading.unit, reading.ident) == (12345.6, True, "g", "N")
    assert reading.raw == "N     +  12.3456 g  \r\n"


def test_unstable_reading_has_no_unit_and_keeps_the_last_one(sim: SimulatedSartorius) -> None:
    sim.unit, sim.decimals = "mg", 1
    with connect(sim) as balance:  # configured unit "g": wrong until a stable reading shows "mg"
        sim.set_mass(250.0)
        assert balance.read().unit == "mg"
        sim.stable = False
        sim.set_mass(251.3)
        reading = balance.read()
    assert (reading.mass_mg, reading.stable, reading.unit) == (251.3, False, None)


def test_unstable_first_reading_uses_the_configured_unit(sim: SimulatedSartorius) -> None:
    sim.unit, sim.decimals, sim.stable = "mg", 1, False
    sim.set_mass(42.5)
    with connect(sim, unit="mg") as balance:
        assert balance.read().mass_mg == 42.5


@pytest.mark.parametrize(
    ("unit", "decimals", "mass_mg", "raw"),
    [
        ("g", 4, 12.3, "N     +   0.0123 g  \r\n"),
        ("mg", 1, 12.3, "N     +     12.3 mg \r\n"),
        ("kg", 6, 12345.0, "N     + 0.012345 kg \r\n"),
        ("ct", 3, 246.8, "N     +    1.234 ct \r\n"),
    ],
)
def test_units_convert_to_mg(
    sim: SimulatedSartorius, balance: SartoriusBalance, unit: str, decimals: int, mass_mg: float, raw: str
) -> None:
    sim.unit, sim.decimals = unit, decimals
    sim.set_mass(mass_mg)
    reading = balance.read()
    assert (reading.raw, reading.unit, reading.mass_mg) == (raw, unit, mass_mg)


@pytest.mark.parametrize("ident", [None, "N", "G#"])
def test_both_line_formats(sim: SimulatedSartorius, balance: SartoriusBalance, ident: str | None) -> None:
    sim.ident = ident
    sim.set_mass(-1.5)
    reading = balance.read()
    assert len(reading.raw) == (16 if ident is None else 22)
    assert (reading.mass_mg, reading.ident) == (-1.5, ident or "")


def test_mass_source_can_be_a_callable(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    masses = iter([1.0, 2.0, 3.0])
    sim.set_mass(lambda: next(masses))
    assert [balance.read().mass_mg for _ in range(3)] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("tare_command", ["T", "U", "f4_"])
def test_tare(sim: SimulatedSartorius, tare_command: str) -> None:
    with connect(sim, tare_command=tare_command) as balance:
        sim.set_mass(15000.0)  # an empty vial, above the zero range: taring is a tare
        balance.tare()
        assert balance.read().mass_mg == 0.0
        sim.set_mass(15012.3)
        assert balance.read().mass_mg == 12.3
    assert sim.commands[0] == tare_command
    assert sim.tare_mg == 15000.0


@pytest.mark.parametrize("zero_command", ["V", "f3_", "T"])
def test_zero(sim: SimulatedSartorius, zero_command: str) -> None:
    with connect(sim, zero_command=zero_command) as balance:
        sim.set_mass(0.7)  # drift of the empty pan, inside the zero range
        assert balance.read().mass_mg == 0.7
        balance.zero()
        assert balance.read().mass_mg == 0.0
    assert zero_command in sim.commands
    assert (sim.zero_mg, sim.tare_mg) == (0.7, 0.0)


def test_zero_clears_the_tare(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.set_mass(15000.0)
    balance.tare()
    sim.set_mass(1.0)
    balance.zero()
    assert balance.read().mass_mg == 0.0
    assert sim.tare_mg == 0.0


def test_tare_waits_for_its_confirmation(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.set_mass(15000.0)
    balance.tare()
    sim.set_mass(15012.3)  # right after tare(): the balance has tared already
    assert balance.read().mass_mg == 12.3
    assert sim.commands == ["T", "P", "P"]


def test_tare_without_confirmation_only_sends(sim: SimulatedSartorius) -> None:
    with connect(sim, confirm_s=0) as balance:
        balance.tare()
        balance.zero()
    deadline = time.monotonic() + 2
    while len(sim.commands) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sim.commands == ["T", "V"]


def test_tare_confirmation_survives_a_garbled_reply(sim: SimulatedSartorius) -> None:
    sim.set_mass(15000.0)
    sim.garble_next(1)
    with connect(sim, retries=0) as balance:
        balance.tare()
    assert sim.commands == ["T", "P", "P"]


def test_unsettled_tare_times_out(sim: SimulatedSartorius) -> None:
    sim.stable = False
    with connect(sim, confirm_s=0.3) as balance:
        start = time.monotonic()
        with pytest.raises(BalanceTimeout, match=r"tare not confirmed: no stable reading within 0\.3 s"):
            balance.tare()
    assert time.monotonic() - start < 0.3 + 1.0


def test_zero_outside_the_zero_range_is_reported(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.set_mass(15000.0)  # a vial on the pan: the ZERO key does nothing
    with pytest.raises(BalanceDeviceError, match=r"zero \(ESC V\) had no effect: the balance reads 15000 mg"):
        balance.zero()
    assert sim.zero_mg == 0.0


@pytest.mark.parametrize("mode", ["noise", "truncate"])
def test_one_garbled_line_is_retried(
    sim: SimulatedSartorius, balance: SartoriusBalance, mode: str, caplog: pytest.LogCaptureFixture
) -> None:
    sim.set_mass(12.3)
    sim.garble_next(1, mode)
    with caplog.at_level(logging.WARNING, logger="powder_codesign.deploy.sartorius"):
        assert balance.read().mass_mg == 12.3
    assert sim.commands.count("P") == 2
    assert "garbled line" in caplog.text and "attempt 1 of 3" in caplog.text


def test_garbled_lines_beyond_the_retries_raise(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.garble_next(3)
    with pytest.raises(BalanceProtocolError, match="no valid reading in 3 replies; last: garbled line"):
        balance.read()
    assert sim.commands.count("P") == 3
    assert balance.read().mass_mg == 0.0  # the next reading is fine again


def test_no_retries_raise_at_once(sim: SimulatedSartorius) -> None:
    sim.garble_next(1, "truncate")
    with connect(sim, retries=0) as balance, pytest.raises(BalanceProtocolError, match="garbled line"):
        balance.read()
    assert sim.commands.count("P") == 1


def test_overload_and_underload(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.set_mass(sim.capacity_mg + 1)
    with pytest.raises(BalanceOverload, match="overloaded") as info:
        balance.read()
    assert not info.value.underload
    sim.set_mass(-0.05 * sim.capacity_mg)
    with pytest.raises(BalanceOverload, match="underload") as info:
        balance.read()
    assert info.value.underload
    assert sim.commands.count("P") == 2  # not retried


def test_device_error(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    sim.special = "Err 302"
    with pytest.raises(BalanceDeviceError, match="error 302") as info:
        balance.read()
    assert info.value.code == "302"


def test_silent_balance_times_out(sim: SimulatedSartorius) -> None:
    sim.silent = True
    with connect(sim, timeout=SILENCE_S) as balance:
        start = time.monotonic()
        expected = rf"no reply from the balance on '{re.escape(sim.port)}' within 0\.3 s"
        with pytest.raises(BalanceTimeout, match=expected):
            balance.read()
        elapsed = time.monotonic() - start
        assert SILENCE_S <= elapsed < SILENCE_S + 1.0
        assert sim.commands.count("P") == 1  # a timeout is not retried
        sim.silent = False
        assert balance.read().mass_mg == 0.0


def test_failing_mass_source_leaves_the_print_unanswered(sim: SimulatedSartorius) -> None:
    def broken() -> float:
        raise RuntimeError("sensor unplugged")

    sim.set_mass(broken)
    with connect(sim, timeout=SILENCE_S) as balance:
        with pytest.raises(BalanceTimeout):
            balance.read()
        assert [str(e) for e in sim.errors] == ["sensor unplugged"]
        sim.set_mass(2.0)
        assert balance.read().mass_mg == 2.0


def test_closed_simulator_is_a_disconnection(sim: SimulatedSartorius, balance: SartoriusBalance) -> None:
    assert balance.read().mass_mg == 0.0
    sim.close()
    with pytest.raises(BalanceDisconnected, match=f"the balance on '{re.escape(sim.port)}' is disconnected"):
        balance.read()
    with pytest.raises(BalanceDisconnected, match="check cable and power"):
        balance.tare()


def test_nonexistent_port() -> None:
    with pytest.raises(BalanceDisconnected, match="cannot open the balance port '/dev/no-such-balance'"):
        SartoriusBalance(SartoriusConfig(port="/dev/no-such-balance", timeout=SILENCE_S))


def test_closed_driver(sim: SimulatedSartorius) -> None:
    with connect(sim) as balance:
        pass
    with pytest.raises(BalanceDisconnected, match="is closed"):
        balance.read()
    balance.close()  # again: nothing happens


def test_simulator_shuts_down_cleanly() -> None:
    sim = SimulatedSartorius(1.0)
    port = sim.port
    sim.close()
    sim.close()
    assert not sim._thread.is_alive()
    assert not os.path.exists(port) or not os.access(port, os.R_OK)


def test_simulator_rejects_unknown_garble_mode(sim: SimulatedSartorius) -> None:
    with pytest.raises(ValueError, match="mode: 'bits' is not allowed; choose one of 'noise', 'truncate'"):
        sim.garble_next(1, "bits")
