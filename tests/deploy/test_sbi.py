"""The SBI wire format on literal lines, exact unit conversion and the driver's settings (no port needed)."""

from __future__ import annotations

from decimal import Decimal

import pytest

from powder_codesign.deploy import (
    BalanceDeviceError,
    BalanceOverload,
    BalanceProtocolError,
    SartoriusConfig,
)
from powder_codesign.deploy.mass_units import MG_PER_UNIT, from_mg, to_mg
from powder_codesign.deploy.sbi import command, format_line, format_special, parse_line, step_mg

pytestmark = pytest.mark.timeout(10)


def line16(sign: str, value: str, unit: str) -> str:
    text = f"{sign}{value:>9} {unit:<3}\r\n"
    assert len(text) == 16
    return text


@pytest.mark.parametrize(
    ("raw", "mass_mg", "stable", "unit", "ident"),
    [
        ("+  12.3456 g  \r\n", 12345.6, True, "g", ""),  # 16 characters, positions as documented
        ("+   0.0123 g  \r\n", 12.3, True, "g", ""),
        ("-   0.0123 g  \r\n", -12.3, True, "g", ""),
        ("     0.000 g  \r\n", 0.0, True, "g", ""),  # sign position blank at zero
        ("+    123.4 mg \r\n", 123.4, True, "mg", ""),
        ("+ 0.012345 kg \r\n", 12345.0, True, "kg", ""),
        ("+   0.0123    \r\n", 12.3, False, None, ""),  # no unit: unstable
        ("+   123,56 g  \r\n", 123560.0, True, "g", ""),  # decimal comma
        ("+  123.5[6]g  \r\n", 123560.0, True, "g", ""),  # bracketed non-verified digit
        ("+  123.5[6] g \r\n", 123560.0, True, "g", ""),
        ("+     1234 ct \r\n", 246800.0, True, "ct", ""),
        ("N     +   1.2345 g  \r\n", 1234.5, True, "g", "N"),  # 22 characters with ID code
        ("G#    +   0.0101 g  \r\n", 10.1, True, "g", "G#"),
        ("T     -  10.0000 g  \r\n", -10000.0, True, "g", "T"),
        ("N     +   0.1234    \r\n", 123.4, False, None, "N"),
        ("+   0.0123 g  ", 12.3, True, "g", ""),  # terminator optional
    ],
)
def test_literal_lines(raw: str, mass_mg: float, stable: bool, unit: str | None, ident: str) -> None:
    assert len(raw.rstrip("\r\n")) in (14, 20)
    reading = parse_line(raw)
    assert (reading.mass_mg, reading.stable, reading.unit, reading.ident, reading.raw) == (
        mass_mg,
        stable,
        unit,
        ident,
        raw,
    )


def test_bytes_are_accepted() -> None:
    assert parse_line(b"N     +   1.2345 g  \r\n").mass_mg == 1234.5


def test_unstable_reading_uses_the_fallback_unit() -> None:
    raw = line16("+", "123.4", "")
    assert parse_line(raw, fallback_unit="mg").mass_mg == 123.4
    assert parse_line(raw, fallback_unit="g").mass_mg == 123400.0
    assert parse_line(raw, fallback_unit="kg").mass_mg == 123_400_000.0
    with pytest.raises(ValueError, match="fallback_unit: 'pcs' is not a mass unit"):
        parse_line(raw, fallback_unit="pcs")


@pytest.mark.parametrize("value", ["12.3456", "0.1234", "1.2345", "0.0001", "99.9999", "0.0013"])
def test_conversion_to_mg_is_exact(value: str) -> None:
    assert parse_line(line16("+", value, "g")).mass_mg == float(Decimal(value) * 1000)
    assert parse_line(line16("+", value, "kg")).mass_mg == float(Decimal(value) * 1_000_000)
    assert parse_line(line16("+", value, "mg")).mass_mg == float(value)


def test_exact_where_float_arithmetic_is_not() -> None:
    assert 12.3456 * 1000 != 12345.6  # the naive product is off by one ulp
    assert parse_line(line16("+", "12.3456", "g")).mass_mg == 12345.6
    assert to_mg("1.5", "lb") == 680388.555
    assert to_mg("2", "oz") == 56699.04625


def test_unit_table_is_exact() -> None:
    assert to_mg("1", "ct") == 200.0
    assert to_mg("7000", "gr") == to_mg("1", "lb")
    assert to_mg("16", "oz") == to_mg("1", "lb")
    assert to_mg("20", "dwt") == to_mg("1", "ozt")
    assert to_mg("1000", "ug") == 1.0
    assert set(MG_PER_UNIT) >= {"mg", "g", "kg", "ct", "lb", "oz"}


def test_from_mg_rounds_like_a_display() -> None:
    assert from_mg(12.34, "g", 4) == Decimal("0.0123")
    assert from_mg(12.35, "g", 4) == Decimal("0.0124")
    assert from_mg(-500.0, "kg", 6) == Decimal("-0.000500")


@pytest.mark.parametrize(
    ("raw", "underload"),
    [
        ("Stat     High       \r\n", False),
        ("   High       \r\n", False),
        ("Stat     Low        \r\n", True),
        ("      Low     \r\n", True),
    ],
)
def test_overload_and_underload(raw: str, underload: bool) -> None:
    with pytest.raises(BalanceOverload, match="underload" if underload else "overloaded") as info:
        parse_line(raw)
    assert info.value.underload is underload


@pytest.mark.parametrize(
    ("raw", "code"),
    [
        ("Stat     Err 302    \r\n", "302"),
        ("   Err 54     \r\n", "54"),
        ("Stat     APP.ERR    \r\n", "APP.ERR"),
        ("   DIS.ERR    \r\n", "DIS.ERR"),
        ("Stat     Cal.Int.   \r\n", "CAL"),
        ("   Cal.Ext.   \r\n", "CAL"),
        ("    ------    \r\n", "----"),
        ("   - - - -    \r\n", "----"),
    ],
)
def test_status_lines(raw: str, code: str) -> None:
    with pytest.raises(BalanceDeviceError) as info:
        parse_line(raw)
    assert info.value.code == code


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ("+   0.0123 g\r\n", "12 characters"),  # truncated
        ("+  12.3\r\n", "7 characters"),
        ("N     +   1.2345 g  X\r\n", "21 characters"),
        ("+   0.01#3 g  \r\n", "not a number"),
        ("+   0.0.23 g  \r\n", "not a number"),
        ("+          g  \r\n", "not a number"),
        ("*   0.0123 g  \r\n", "bad sign"),
        ("+   0.0123xg  \r\n", "bad sign or layout"),
        ("+   0.0\xbf23 g  \r\n", "non-ASCII"),
        ("+   0.0\x0023 g  \r\n", "control"),
        ("+       12 pcs\r\n", "'pcs' .* is not a mass unit"),
        ("+       12 %  \r\n", "'%' .* is not a mass unit"),
        ("+   0.0123 q  \r\n", "'q' .* is not a mass unit"),
        ("1x    +   1.2345 g  \r\n", "ID code"),
        ("Stat     Hello      \r\n", "unknown status"),
        ("              \r\n", "empty line"),
        ("\r\n", "empty line"),
    ],
)
def test_garbled_lines_raise(raw: str, match: str) -> None:
    with pytest.raises(BalanceProtocolError, match=match):
        parse_line(raw)


@pytest.mark.parametrize(
    ("raw", "step"),
    [
        ("N     +   0.0123 g  \r\n", 0.1),
        ("+     12.3 mg \r\n", 0.1),
        ("+ 0.012345 kg \r\n", 1.0),
        ("+  123.5[6]g  \r\n", 10.0),
        ("+     1234 ct \r\n", 200.0),
    ],
)
def test_display_step(raw: str, step: float) -> None:
    assert step_mg(parse_line(raw)) == step


def test_display_step_needs_a_unit() -> None:
    with pytest.raises(ValueError, match="has no unit"):
        step_mg(parse_line("+   0.0123    \r\n"))


def test_garbled_bytes_raise() -> None:
    with pytest.raises(BalanceProtocolError, match="non-ASCII"):
        parse_line(b"N     +   1.23\xff\xfe g  \r\n")


@pytest.mark.parametrize("ident", [None, "N", "G#"])
@pytest.mark.parametrize(("value", "unit", "decimals"), [("0.0123", "g", 4), ("-5.5", "mg", 1), ("1.234567", "kg", 6)])
@pytest.mark.parametrize("stable", [True, False])
def test_format_line_round_trips(ident: str | None, value: str, unit: str, decimals: int, stable: bool) -> None:
    line = format_line(Decimal(value), unit, stable, decimals, ident)
    assert len(line) == (16 if ident is None else 22)
    reading = parse_line(line, fallback_unit=unit)
    assert reading.mass_mg == to_mg(value, unit)
    assert reading.stable is stable
    assert reading.ident == (ident or "")


def test_format_line_refuses_values_too_wide() -> None:
    with pytest.raises(ValueError, match="does not fit"):
        format_line(Decimal("123456.7891"), "g", True, 4)


@pytest.mark.parametrize("ident", [True, False])
def test_format_special_lengths(ident: bool) -> None:
    assert len(format_special("High", ident)) == (22 if ident else 16)


def test_commands() -> None:
    assert command("P") == "\x1bP\r\n"
    assert command("T") == "\x1bT\r\n"
    assert command("f3_") == "\x1bf3_\r\n"
    assert command("kP_") == "\x1bkP_\r\n"
    with pytest.raises(ValueError, match="command: 'PP' is not an SBI command"):
        command("PP")


def test_config_defaults() -> None:
    config = SartoriusConfig(port="/dev/ttyUSB0")
    assert (config.baudrate, config.bytesize, config.parity, config.stopbits) == (9600, 8, "O", 1)
    assert (config.timeout, config.retries, config.unit) == (1.0, 2, "g")
    assert (config.tare_command, config.zero_command, config.confirm_s) == ("T", "V", 5.0)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("port", "", "port: '' must be a serial device path"),
        ("baudrate", 9601, "baudrate: 9601 is not allowed; choose one of 600, 1200"),
        ("bytesize", 6, "bytesize: 6 is not allowed; choose one of 7, 8"),
        ("parity", "X", "parity: 'X' is not allowed; choose one of 'N', 'E', 'O', 'M', 'S'"),
        ("stopbits", 3, "stopbits: 3 is not allowed"),
        ("rtscts", "yes", "rtscts: 'yes' is not allowed"),
        ("timeout", 0, r"timeout: 0 must be a number of seconds in \(0, 60\]"),
        ("timeout", float("inf"), "timeout: inf"),
        ("retries", -1, r"retries: -1 must be an integer in \[0, 10\]"),
        ("retries", True, "retries: True"),
        ("unit", "pcs", "unit: 'pcs' is not a mass unit; allowed are ug"),
        ("tare_command", "K", "tare_command: 'K' is not allowed; choose one of 'T', 'U', 'f4_'"),
        ("zero_command", "K", "zero_command: 'K' is not allowed; choose one of 'V', 'f3_', 'T'"),
        ("confirm_s", -1, r"confirm_s: -1 must be a number of seconds in \[0, 60\]"),
    ],
)
def test_config_rejects_bad_values(field: str, value: object, match: str) -> None:
    settings: dict[str, object] = {"port": "/dev/ttyUSB0", field: value}
    with pytest.raises(ValueError, match=match):
        SartoriusConfig(**settings)  # type: ignore[arg-type]


def test_config_from_dict() -> None:
    assert SartoriusConfig.from_dict({"port": "COM3", "baudrate": 1200}).baudrate == 1200
    with pytest.raises(ValueError, match=r"balance: unknown field\(s\) \['baud'\]; allowed are"):
        SartoriusConfig.from_dict({"port": "COM3", "baud": 1200})
    with pytest.raises(ValueError, match=r"balance: missing field\(s\) \['port'\]"):
        SartoriusConfig.from_dict({})
