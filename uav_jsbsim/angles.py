"""Angle wrapping: the one ``wrap_pi`` of the package.

Every angle difference that has to go "the short way round" (course errors,
bank errors, heading errors in a cross-check, the twin's yaw state) is wrapped
with :func:`wrap_pi`, so the whole package agrees on the convention at exactly
half a turn: ``+-pi`` maps to ``+pi``, i.e. a course error of exactly 180 deg
is a turn to the *right* (positive), as in the rules of the air.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["wrap_pi"]


def wrap_pi(angle_rad: ArrayLike) -> np.ndarray:
    """Wrap angles to the half-open interval ``(-pi, pi]`` (rad), element-wise.

    ``wrap_pi(a)`` differs from ``a`` by a whole number of turns (up to the
    rounding of that many turns); ``-pi`` (and every odd multiple of pi) maps to
    ``+pi``. Angles already in the interval are returned unchanged (bit for
    bit), so wrapping is idempotent and small angles keep their precision.
    Non-finite inputs give NaN.
    """
    a = np.array(angle_rad, dtype=float)  # a copy: the result never aliases the input
    inside = (a > -np.pi) & (a <= np.pi)
    if inside.all():  # the common case (errors of one tick), cheap
        return a
    with np.errstate(invalid="ignore"):
        wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    # np.mod may round up to the full turn for a hair beyond +pi: that is +pi
    wrapped = np.where(wrapped <= -np.pi, np.pi, wrapped)
    return np.where(inside, a, wrapped)
