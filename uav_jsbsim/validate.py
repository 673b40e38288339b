"""The one set of validators for settings (missions, controllers, command line).

Each raises :class:`ValueError` with a message that names the setting, the
value and the accepted range; the typed mission loader turns it into a
:class:`~uav_jsbsim.config.ConfigError` naming the dotted field.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "finite", "in_range", "member_count", "non_negative", "per_axis", "positive", "require", "vector3",
]  # fmt: skip


def require(condition: bool, message: str) -> None:
    """Raise ``ValueError(message)`` unless ``condition``."""
    if not condition:
        raise ValueError(message)


def finite(name: str, value: float) -> float:
    """``value`` as a float; refused unless finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    require(math.isfinite(v), f"{name} must be finite, got {value!r}")
    return v


def in_range(name: str, value: float, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float within the closed interval ``[low, high]``."""
    v = finite(name, value)
    u = f" {unit}" if unit else ""
    require(low <= v <= high, f"{name} must be within [{low:g}, {high:g}]{u}, got {value!r}")
    return v


def vector3(name: str, value: float | Sequence[float]) -> tuple[float, float, float]:
    """A scalar (same value on the three axes) or three numbers, as a 3-tuple of floats."""
    if isinstance(value, int | float):
        v = finite(name, value)
        return (v, v, v)
    vals = tuple(value)
    require(len(vals) == 3, f"{name} must be one number or three [p, q, r], got {len(vals)} values")
    return tuple(finite(f"{name}[{i}]", x) for i, x in enumerate(vals))  # type: ignore[return-value]


def per_axis(name: str, value: float | Sequence[float], *, allow_zero: bool = True) -> np.ndarray:
    """Validate a scalar or 3-sequence setting and return it as a (3,) array.

    Raises
    ------
    ValueError
        If the value is not finite, negative, or zero when ``allow_zero`` is False.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number or 3 numbers (roll, pitch, yaw axes), got {value!r}"
        ) from None
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    elif arr.shape != (3,):
        raise ValueError(f"{name} must be a number or 3 numbers (roll, pitch, yaw axes), got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if np.any(arr < 0.0) or (not allow_zero and np.any(arr == 0.0)):
        kind = "positive" if not allow_zero else "non-negative"
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    return arr


def positive(name: str, value: float) -> float:
    """Validate a positive finite scalar (a period, a gain)."""
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def member_count(n_members: int) -> int:
    """Validate a number of members (a whole number >= 1)."""
    if isinstance(n_members, bool) or int(n_members) != n_members or n_members < 1:
        raise ValueError(f"n_members must be an integer >= 1, got {n_members!r}")
    return int(n_members)


def non_negative(name: str, value: float) -> float:
    """Validate a non-negative finite scalar."""
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return v
