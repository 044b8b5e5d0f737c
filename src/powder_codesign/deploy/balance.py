"""The balance interface every driver implements, the reading it returns and the errors it raises."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import TracebackType
from typing import TypeVar


@dataclass(frozen=True)
class Reading:
    """One weight reading.

    ``mass_mg`` is the displayed (net) value converted to milligrams; ``unit`` is the unit symbol exactly as
    the balance sent it, or ``None`` when it sent none (SBI omits the unit while the reading is unstable);
    ``ident`` is the 6-character ID code of the 22-character format, stripped (``""`` when absent);
    ``raw`` is the line as received, terminator included.
    """

    mass_mg: float
    stable: bool
    unit: str | None
    raw: str
    ident: str = ""


class BalanceError(Exception):
    """Base class of every balance failure."""


class BalanceTimeout(BalanceError):
    """The balance did not answer within the configured timeout (silent balance)."""


class BalanceProtocolError(BalanceError):
    """The balance sent a line that is not a valid reading (garbled, truncated, unknown unit)."""


class BalanceOverload(BalanceError):
    """The load is outside the weighing range: ``High`` (overload) or ``Low`` (underload)."""

    def __init__(self, message: str, *, underload: bool = False) -> None:
        super().__init__(message)
        self.underload = underload


class BalanceDeviceError(BalanceError):
    """The balance reported a status instead of a weight (``Err ###``, ``APP.ERR``, adjustment running…)."""

    def __init__(self, message: str, *, code: str = "") -> None:
        super().__init__(message)
        self.code = code


class ImplausibleReading(BalanceError):
    """A reading the dose cannot have produced: negative beyond the noise, or a jump larger than the tool's
    load (something other than the powder is on the pan, or the balance is faulty)."""


class BalanceDisconnected(BalanceError):
    """The port cannot be opened, went away, or the connection was closed."""


_B = TypeVar("_B", bound="Balance")


class Balance(ABC):
    """A laboratory balance: read the weight, tare, zero; a context manager that closes on exit."""

    @abstractmethod
    def read(self) -> Reading:
        """The current reading, stable or not (check ``Reading.stable``)."""

    @abstractmethod
    def tare(self) -> None:
        """Take the current load as tare, so that readings become net of it."""

    @abstractmethod
    def zero(self) -> None:
        """Set the zero point to the current (nearly empty) load; clears the tare."""

    @abstractmethod
    def close(self) -> None:
        """Release the connection; calling it again does nothing."""

    def __enter__(self: _B) -> _B:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
