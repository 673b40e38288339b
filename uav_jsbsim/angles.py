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

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import wrap_pi as wrap_pi_scalar

__all__ = ["wrap_pi"]


@kernel
def _wrap_pi_in_place(a_rad: np.ndarray) -> None:
    """:func:`uav_jsbsim.kernels.scalar.wrap_pi` of every entry of the 1-D array ``a_rad``, in place."""
    for i in range(a_rad.shape[0]):
        a_rad[i] = wrap_pi_scalar(a_rad[i])


def wrap_pi(angle_rad: ArrayLike) -> np.ndarray:
    """Wrap angles to the half-open interval ``(-pi, pi]`` (rad), element-wise.

    ``wrap_pi(a)`` differs from ``a`` by a whole number of turns (up to the
    rounding of that many turns); ``-pi`` (and every odd multiple of pi) maps to
    ``+pi``. Angles already in the interval are returned unchanged (bit for
    bit), so wrapping is idempotent and small angles keep their precision.
    Non-finite inputs give NaN. The law is the scalar
    :func:`uav_jsbsim.kernels.scalar.wrap_pi`, applied to each entry.
    """
    a = np.array(angle_rad, dtype=np.float64)  # a copy: the result never aliases the input
    _wrap_pi_in_place(a.reshape(-1))  # a view of the fresh contiguous copy
    return a
