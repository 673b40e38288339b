"""Compiled kernel of the followers' lookahead targets (see :mod:`uav_jsbsim._jit`).

:func:`uav_jsbsim.guidance.slots.lookahead_targets_ned_m` (the ``"waypoint"``
follower correction: slot on the own leader + lookahead along the leader's
forward axis) with the operations of its numpy version, in the same order
(``tests/test_jit_core.py`` compares the two).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel

__all__ = ["FRAME_CODES", "apply_lookahead_kernel", "lookahead_targets_kernel"]

#: slot frames as the kernel's integer codes
FRAME_CODES = {"ned": 0, "heading": 1}


@kernel
def _lookahead_row(x, slots, j, i, psi, frame, lookahead_m):
    """Follower i's slot on its leader j plus ``lookahead_m`` along the axis ``psi`` (m, NED)."""
    c, s = math.cos(psi), math.sin(psi)
    o0, o1, o2 = slots[i, 0], slots[i, 1], slots[i, 2]
    if frame == 1:  # leader's [forward, right, down]: o0 f + o1 r + o2 e_z, f = (c, s, 0), r = (-s, c, 0)
        d0 = o0 * c + o1 * -s + o2 * 0.0
        d1 = o0 * s + o1 * c + o2 * 0.0
        d2 = o0 * 0.0 + o1 * 0.0 + o2 * 1.0
    else:
        d0, d1, d2 = o0, o1, o2
    n = (x[j, 0] + d0) + lookahead_m * c
    e = (x[j, 1] + d1) + lookahead_m * s
    return n, e, (x[j, 2] + d2) + lookahead_m * 0.0


@kernel
def lookahead_targets_kernel(
    x: np.ndarray,
    slots: np.ndarray,
    leader: np.ndarray,
    follower: np.ndarray,
    axis_rad: np.ndarray,
    use_axis: bool,
    frame: int,
    lookahead_m: float,
    out: np.ndarray,
) -> None:
    """``out`` (N, 3): follower i's slot on its leader plus ``lookahead_m`` along the leader's forward
    axis (``axis_rad`` when ``use_axis``, else its yaw angle); NaN rows for the others."""
    for i in range(x.shape[0]):
        if not follower[i]:
            out[i, 0] = out[i, 1] = out[i, 2] = np.nan
            continue
        j = leader[i]
        psi = axis_rad[j] if use_axis else x[j, 8]
        out[i, 0], out[i, 1], out[i, 2] = _lookahead_row(x, slots, j, i, psi, frame, lookahead_m)


@kernel
def apply_lookahead_kernel(
    x: np.ndarray,
    slots: np.ndarray,
    leader: np.ndarray,
    follower: np.ndarray,
    axis_rad: np.ndarray,
    use_axis: bool,
    frame: int,
    lookahead_m: float,
    target: np.ndarray,
) -> None:
    """The guidance's use of :func:`lookahead_targets_kernel`: ``target`` rows replaced in place by the
    lookahead targets that are finite (non-followers and non-finite rows keep their waypoint target)."""
    for i in range(x.shape[0]):
        if not follower[i]:
            continue
        j = leader[i]
        psi = axis_rad[j] if use_axis else x[j, 8]
        a, b, c = _lookahead_row(x, slots, j, i, psi, frame, lookahead_m)
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            target[i, 0], target[i, 1], target[i, 2] = a, b, c
