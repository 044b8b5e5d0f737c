"""One check per kind of input value, used wherever such a value enters: the command line's options
(:mod:`powder_codesign.cli.common` wraps them as click types), configuration files and the Python API.

Each returns the value (normalised: a seed as ``int``, a list as a tuple) or raises
:class:`~powder_codesign.errors.InputError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Iterable
from typing import Any

import numpy as np

from powder_codesign.errors import InputError

#: Seeds are unsigned 32-bit integers: what every random generator of the stack (NumPy, PyTorch, SMAC,
#: Gymnasium) accepts.
MAX_SEED = 2**32 - 1
#: Characters a name may not hold: names become file and folder names.
FORBIDDEN_IN_NAMES = ("/", "\\", "\0")

#: Upper bounds of the counts that size a job. Each is far beyond what any run of the toolkit plans, so a larger
#: value is a typo: refused at once, not an allocation that exhausts the memory or a job that cannot end.
#: Particles in a load: 100 000 at 0.05 mg are 5 g, ~30 × what the largest tool (1.5 × 1.5) holds.
MAX_PARTICLES = 100_000
#: Training episodes in all (a run's budget, a search's or a demo's): the paper preset's search is 200 000;
#: 10⁷ are years of training on one core.
MAX_EPISODES = 10_000_000
#: Episodes of one evaluation or tuning per powder, candidates of a tuning, repeats of a measurement.
MAX_REPEATS = 100_000
#: Steps of one dose (an episode is 10).
MAX_STEPS = 1_000
#: Trials in flight at once (Dask workers).
MAX_WORKERS = 1_024


def count(value: Any, field: str, high: int, low: int = 1) -> int:
    """A count: an integer in *low* … *high* (one of the ``MAX_*`` bounds above)."""
    return int(number(value, field, low, high, integer=True))


def is_integer(value: Any) -> bool:
    """An integer, not a boolean (NumPy integers count)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """A real number, not a boolean (NumPy numbers count)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def seed(value: Any, field: str = "seed", count: int = 1) -> int:
    """A seed: an integer in 0 … :data:`MAX_SEED`; with *count*, the seeds ``value … value + count − 1`` must
    all be in range (a search trains seed, seed + 1, …)."""
    if not is_integer(value) or not 0 <= value <= MAX_SEED - (count - 1):
        last = "" if count == 1 else f" (and {field} + {count - 1} ≤ {MAX_SEED} for its {count} seeds)"
        raise InputError(f"{field}: {value!r} is not a seed; allowed are the integers 0 … {MAX_SEED - (count - 1)}"
                         f"{last}")
    return int(value)


def number(value: Any, field: str, low: float = -math.inf, high: float = math.inf, *, low_open: bool = False,
           high_open: bool = False, integer: bool = False) -> float:
    """A finite number (an integer with *integer*) in the interval from *low* to *high* (open at an end with
    *low_open* / *high_open*)."""
    kind = "an integer" if integer else "a finite number"
    ok = (is_integer(value) if integer else is_number(value)) and _finite(value, integer) \
        and (low < value if low_open else low <= value) and (value < high if high_open else value <= high)
    if not ok:
        raise InputError(f"{field}: {value!r} must be {kind} in {interval(low, high, low_open, high_open)}")
    return int(value) if integer else float(value)


def _finite(value: Any, integer: bool) -> bool:
    """A finite number; a Python integer beyond a float's range (``10**400``) is finite as an integer, not as a
    float (``math.isfinite`` would raise ``OverflowError`` on it)."""
    if is_integer(value):
        return integer or abs(value) <= sys.float_info.max
    return math.isfinite(value)


def interval(low: float, high: float, low_open: bool = False, high_open: bool = False) -> str:
    """The interval as text, e.g. ``[1, 100000]`` or ``(0, ∞)``."""
    left = "(" if low_open or low == -math.inf else "["
    right = ")" if high_open or high == math.inf else "]"
    return f"{left}{low:g}, {high:g}{right}".replace("inf", "∞")


def identifier(value: Any, field: str) -> str:
    """A name that can be a file name: a non-empty string without surrounding spaces, path separators or
    NUL, and not ``.`` or ``..``."""
    if not isinstance(value, str) or not value or value != value.strip() or value in (".", "..") \
            or any(c in value for c in FORBIDDEN_IN_NAMES):
        raise InputError(f"{field}: {value!r} is not a name; allowed are non-empty strings without surrounding "
                         "spaces, '/', '\\' or NUL (names become file names)")
    return value


def unique(items: Iterable[Any], field: str, what: str = "item") -> tuple[Any, ...]:
    """*items* as a tuple, refused when empty or when an item comes twice."""
    items = tuple(items)
    if not items:
        raise InputError(f"{field}: the list is empty; give at least one {what}")
    seen: set[Any] = set()
    twice = [x for x in items if x in seen or seen.add(x)]  # type: ignore[func-returns-value]
    if twice:
        raise InputError(f"{field}: {twice[0]!r} is given twice in {list(items)!r}; give each {what} once")
    return items


def comma_list(text: str, field: str, what: str = "name") -> tuple[str, ...]:
    """The comma-separated items of *text* (spaces around them dropped): none empty, none twice, at least one."""
    items = tuple(part.strip() for part in str(text).split(","))
    if any(not item for item in items) and any(items):
        raise InputError(f"{field}: {text!r} has an empty item; give {what}s separated by single commas")
    return unique((i for i in items if i), field, what)


def points(value: Any, field: str, dim: int = 3) -> np.ndarray:
    """Finite points of *dim* coordinates: an array of shape (n, dim), or one point of shape (dim,)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim not in (1, 2) or array.shape[-1] != dim or not np.isfinite(array).all():
        shape = "?" if array is None else tuple(array.shape)
        raise InputError(f"{field}: an array of shape {shape} is not allowed; give finite points of shape (n, {dim}) "
                         f"or one of shape ({dim},)")
    return array.reshape(-1, dim)


def of_type(value: Any, kind: type, field: str, hint: str = "") -> Any:
    """*value*, which must be a *kind*."""
    if not isinstance(value, kind):
        raise InputError(f"{field}: {value!r} is not a {kind.__name__}{hint}")
    return value
