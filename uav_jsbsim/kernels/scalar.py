"""Scalar helpers shared by the compiled laws: one wrap_pi, one clip, one sign, the norms.

Each is a :func:`uav_jsbsim.kernels.kernel`: compiled with numba, or plain
Python with the switch off. They take and return Python floats (numba
``float64``) and never raise: non-finite input gives NaN where the plain
``math`` call would raise.
"""

from __future__ import annotations

import math

from uav_jsbsim.kernels import kernel

__all__ = ["clip", "norm2", "norm3", "sign", "wrap_pi"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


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
