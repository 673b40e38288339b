"""Scalar helpers shared by the compiled laws: one wrap_pi, one clip, one sign, the norms, and
IEEE division, exp and sqrt.

Each is a :func:`uav_jsbsim.kernels.kernel`: compiled with numba, or plain
Python with the switch off. They take and return Python floats (numba
``float64``) and never raise: non-finite input gives NaN where the plain
``math`` call would raise. Numba evaluates with numpy's error model (``1.0 / 0.0`` is
``inf``, ``sqrt(-1)`` is NaN) while plain Python raises: :func:`div`, :func:`exp` and
:func:`sqrt` return the IEEE result either way, so a law behaves the same compiled and
uncompiled (``UAV_JSBSIM_JIT=off``).
"""

from __future__ import annotations

import math

from uav_jsbsim.kernels import kernel

__all__ = ["clip", "div", "exp", "norm2", "norm3", "sign", "sqrt", "wrap_pi"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_EXP_MAX = 709.782712893384  # math.exp overflows beyond


@kernel
def wrap_pi(a_rad: float) -> float:
    """Angle wrapped to ``(-pi, pi]`` (rad); ``-pi`` maps to ``+pi``; NaN for non-finite input.

    Angles already inside are returned unchanged (bit for bit), so wrapping is
    idempotent; a course error of exactly half a turn is a turn to the right.
    """
    if a_rad > -_PI and a_rad <= _PI:
        return a_rad
    if not math.isfinite(a_rad):
        return math.nan
    # Python's and numba's float % take the divisor's sign, so the result lies in [0, 2 pi)
    wrapped = _PI - (_PI - a_rad) % _TWO_PI
    return _PI if wrapped <= -_PI else wrapped


@kernel
def clip(a: float, lo: float, hi: float) -> float:
    """``a`` limited to ``[lo, hi]``; NaN stays NaN (as ``np.clip``)."""
    if a < lo:
        return lo
    if a > hi:
        return hi
    return a


@kernel
def sign(a: float) -> float:
    """-1, 0 or +1 by the sign of ``a`` (0 for 0 and NaN)."""
    if a > 0.0:
        return 1.0
    if a < 0.0:
        return -1.0
    return 0.0


@kernel
def norm2(a0: float, a1: float) -> float:
    """Euclidean norm of a 2-vector."""
    return math.sqrt(a0 * a0 + a1 * a1)


@kernel
def norm3(a0: float, a1: float, a2: float) -> float:
    """Euclidean norm of a 3-vector."""
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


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
    """``math.sqrt``; NaN for a negative argument (and NaN)."""
    return math.sqrt(a) if a >= 0.0 else math.nan
