"""The one set of validators for settings (missions, controllers, command line).

Each raises :class:`ValueError` with a message that names the setting, the
value and the accepted range; the typed mission loader turns it into a
:class:`~uav_jsbsim.config.ConfigError` naming the dotted field.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "at_defaults", "member_count", "non_negative", "per_axis", "positive", "require", "within",
]  # fmt: skip


def require(condition: bool, message: str) -> None:
    """Raise ``ValueError(message)`` unless ``condition``."""
    if not condition:
        raise ValueError(message)


def _bound(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def within(
    name: str,
    value: Any,
    low: float,
    high: float,
    unit: str = "",
    *,
    open_low: bool = False,
    tail: str = "",
    shown: Callable[[Any], str] = repr,
) -> None:
    """Refuse ``value`` outside ``[low, high]`` (``(low, high]`` with ``open_low``); NaN too.

    A tuple ``value`` is checked element by element (one gain per axis). The message names
    ``name``, the range (float bounds as ``%g``), ``unit``, the whole value (as ``shown`` writes
    it), then ``tail``: ``name must be within [low, high] unit, got value tail``.
    """
    for v in value if isinstance(value, tuple) else (value,):
        if not ((low < v if open_low else low <= v) and v <= high):
            u = f" {unit}" if unit else ""
            bracket = "(" if open_low else "["
            raise ValueError(
                f"{name} must be within {bracket}{_bound(low)}, {_bound(high)}]{u}, got {shown(value)}{tail}"
            )


def at_defaults(obj: Any, keep: str, message: str) -> None:
    """Refuse a field of the dataclass ``obj`` other than ``keep`` set off its default;
    ``message`` names it through ``{name}``."""
    for f in dataclasses.fields(obj):
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        require(f.name == keep or getattr(obj, f.name) == default, message.format(name=f.name))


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
        arr = np.empty(0)  # refused below, as any other shape
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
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
