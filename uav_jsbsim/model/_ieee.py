"""Scalar operations that return IEEE results instead of raising, for the model's kernels.

Numba evaluates with numpy's error model (``1.0 / 0.0`` is ``inf``, ``sqrt(-1)`` is NaN) while
plain Python raises; with these the laws behave the same compiled and uncompiled
(``UAV_JSBSIM_JIT=off``).
"""

from __future__ import annotations

import math

from uav_jsbsim.kernels import kernel

__all__ = ["div", "exp", "sqrt"]

_EXP_MAX = 709.782712893384  # math.exp overflows beyond


@kernel
def div(a: float, b: float) -> float:
    """``a / b``; for ``b == 0``: +-inf by the signs, NaN for ``0 / 0`` and NaN."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


@kernel
def exp(a: float) -> float:
    """``math.exp``; inf on overflow, NaN kept."""
    return math.inf if a > _EXP_MAX else math.exp(a)


@kernel
def sqrt(a: float) -> float:
    """``math.sqrt``; NaN for a negative argument."""
    return math.sqrt(a) if a >= 0.0 else math.nan
