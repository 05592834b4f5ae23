"""The one number checker: every value read from a file, a parameter or a caller goes through it.

``number`` accepts a real number (an int is a number; a bool, a string or None is not), refuses
NaN and infinities, and checks an optional range; ``per_axis`` takes a scalar (broadcast) or
one value per axis; ``vector`` a fixed-size sequence. A string is never iterated: ``"fast"`` is
"expected a number", not four characters. Errors are ConfigErrors whose text starts with the
offending field's dotted name: ``controller.kv.y: must be >= 0, got -1.0``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from wmr_controller.common.constants import AXES
from wmr_controller.common.errors import ConfigError


def is_number(value) -> bool:
    """A real number that is not a bool (numpy scalars included)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_sequence(value) -> bool:
    """A list, tuple or 1-D+ array: never a string or a mapping."""
    return isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim >= 1)


def range_text(minimum=None, maximum=None, exclusive_minimum=False, exclusive_maximum=False):
    """``(0, 10]``-style text of a range; '' when unbounded."""
    if minimum is None and maximum is None:
        return ""
    lo = "-inf" if minimum is None else f"{minimum:g}"
    hi = "inf" if maximum is None else f"{maximum:g}"
    left = "(" if exclusive_minimum or minimum is None else "["
    right = ")" if exclusive_maximum or maximum is None else "]"
    return f"{left}{lo}, {hi}{right}"


def check_range(
    value: float,
    name: str,
    minimum=None,
    maximum=None,
    exclusive_minimum=False,
    exclusive_maximum=False,
) -> float:
    """``value`` if it lies in the range, else a ConfigError naming ``name`` and the bound."""
    if minimum is not None:
        if exclusive_minimum and not value > minimum:
            raise ConfigError(f"{name}: must be > {minimum:g}, got {value!r}")
        if not exclusive_minimum and not value >= minimum:
            raise ConfigError(f"{name}: must be >= {minimum:g}, got {value!r}")
    if maximum is not None:
        if exclusive_maximum and not value < maximum:
            raise ConfigError(f"{name}: must be < {maximum:g}, got {value!r}")
        if not exclusive_maximum and not value <= maximum:
            raise ConfigError(f"{name}: must be <= {maximum:g}, got {value!r}")
    return value


def number(
    value,
    name: str,
    minimum=None,
    maximum=None,
    exclusive_minimum=False,
    exclusive_maximum=False,
) -> float:
    """A finite float in the range; ConfigError naming ``name`` otherwise."""
    if not is_number(value):
        raise ConfigError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value!r}")
    return check_range(value, name, minimum, maximum, exclusive_minimum, exclusive_maximum)


def positive(value, name: str, maximum=None) -> float:
    """``number(value, name)`` that must be > 0."""
    return number(value, name, 0.0, maximum, exclusive_minimum=True)


def integer(value, name: str, minimum=None, maximum=None) -> int:
    """An int (not a bool, not a float) in the range."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{name}: expected an integer, got {value!r}")
    return int(check_range(int(value), name, minimum, maximum))


def vector(value, name: str, size: int, **limits) -> np.ndarray:
    """A sequence of ``size`` numbers (each checked as ``name[i]``) as a float array."""
    if not is_sequence(value) or len(value) != size:
        raise ConfigError(f"{name}: expected {size} numbers, got {value!r}")
    return np.array([number(v, f"{name}[{i}]", **limits) for i, v in enumerate(value)])


def per_axis(value, name: str, minimum=0.0, maximum=None) -> tuple[float, float, float]:
    """A number broadcast to (x, y, theta), or one number per axis, each checked as
    ``name.<axis>`` (finite, in [minimum, maximum])."""
    if is_number(value):
        values = (value,) * 3
    elif is_sequence(value):
        if len(value) != 3:
            raise ConfigError(f"{name}: expected 3 values (x, y, theta), got {len(value)}")
        values = tuple(value)
    else:
        raise ConfigError(f"{name}: expected a number or 3 numbers (x, y, theta), got {value!r}")
    return tuple(
        number(v, f"{name}.{axis}", minimum, maximum) for axis, v in zip(AXES, values, strict=True)
    )


def require_finite(name: str, values) -> None:
    """ConfigError ``name.<axis>: must be finite`` for the first non-finite of (x, y, theta):
    the laws' per-sample input check (plain floats, no conversions)."""
    for axis, v in zip(AXES, values, strict=True):
        if not math.isfinite(v):
            raise ConfigError(f"{name}.{axis}: must be finite, got {v!r}")
