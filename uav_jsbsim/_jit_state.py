"""The per-tick laws on the ``(N, 12)`` state (:mod:`uav_jsbsim.state`), written once as kernels.

The NED velocity of every member, the exit checks of the run loop (finite,
airspeed band, terrain floor), JSBSim's property values converted to the state
(ft -> m, ECEF -> mission-frame NED, psi wrapped) and an array comparison.
Compiled by :func:`uav_jsbsim.kernels.kernel`, or plain Python with
``UAV_JSBSIM_JIT=off``: the same functions either way.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.frames import velocity_ned_row
from uav_jsbsim.kernels.scalar import wrap_pi

__all__ = [
    "JSBSIM_AIR_VALUES_PER_MEMBER",
    "JSBSIM_VALUES_PER_MEMBER",
    "any_nonzero",
    "arrays_equal",
    "first_crashed",
    "first_diverged",
    "jsbsim_states_kernel",
    "states_sane",
    "velocity_ned_kernel",
    "warm_up",
]

#: ft -> m (JSBSim's length unit; international foot)
_FT_M = 0.3048
#: raw values read from JSBSim per member: vt (ft/s), alpha, beta, phi, theta, psi, p, q, r, ECEF x, y, z (ft)
JSBSIM_VALUES_PER_MEMBER = 12
#: in moving air, after those: the total wind NED (ft/s) and the turbulence rates p, q, r (rad/s)
JSBSIM_AIR_VALUES_PER_MEMBER = JSBSIM_VALUES_PER_MEMBER + 6


@kernel
def velocity_ned_kernel(x: np.ndarray, out: np.ndarray) -> None:
    """``out[i] =`` NED velocity (m/s) of member i of the (N, 12) states ``x`` (air-relative)."""
    for i in range(x.shape[0]):
        n, e, d = velocity_ned_row(x[i, 3], x[i, 4], x[i, 5], x[i, 6], x[i, 7], x[i, 8])
        out[i, 0] = n
        out[i, 1] = e
        out[i, 2] = d


@kernel
def _row_diverged(x: np.ndarray, i: int, lo: float, hi: float) -> bool:
    """Member i has a non-finite entry, or an airspeed (column 3) outside ``(lo, hi]`` (m/s)."""
    for j in range(x.shape[1]):
        if not math.isfinite(x[i, j]):
            return True
    vt = x[i, 3]
    return not (vt > lo and vt <= hi)


@kernel
def first_diverged(x: np.ndarray, lo: float, hi: float) -> int:
    """The first member of the (N, 12) states that diverged (:func:`_row_diverged`), or -1."""
    for i in range(x.shape[0]):
        if _row_diverged(x, i, lo, hi):
            return i
    return -1


@kernel
def first_crashed(x: np.ndarray, col: int, floor: float) -> int:
    """The first member with ``x[i, col] >= floor`` (at or below the terrain, NED down), or -1.

    A NaN is not at the floor (the divergence check reports it).
    """
    for i in range(x.shape[0]):
        if x[i, col] >= floor:
            return i
    return -1


@kernel
def states_sane(x: np.ndarray, lo: float, hi: float, col: int, floor: float) -> bool:
    """No member diverged and every ``x[i, col]`` is below ``floor``: the usual tick, one call."""
    for i in range(x.shape[0]):
        if _row_diverged(x, i, lo, hi) or not (x[i, col] < floor):
            return False
    return True


@kernel
def any_nonzero(a: np.ndarray) -> bool:
    """``a.any()`` of a 1-D array."""
    for i in range(a.shape[0]):
        if a[i] != 0:
            return True
    return False


@kernel
def jsbsim_states_kernel(values: np.ndarray, frame: np.ndarray, x: np.ndarray, air_felt: np.ndarray) -> None:
    """The (N, 12) states ``x`` (SI, mission-frame NED) from the raw JSBSim values of N members.

    ``values``: per member :data:`JSBSIM_VALUES_PER_MEMBER` values (ft/s, rad, rad/s, ft), or
    :data:`JSBSIM_AIR_VALUES_PER_MEMBER` in moving air, whose last six go to ``air_felt`` (N, 6):
    the total wind NED (ft/s -> m/s) and the turbulence rates (rad/s); in still air it is left
    alone. ``frame`` (12,): the mission frame's ECEF origin (m) and its row-major ECEF -> NED
    rotation R, so that NED = R (ECEF - origin). JSBSim's psi in [0, 2 pi) is wrapped to (-pi, pi].
    """
    stride = values.shape[0] // x.shape[0]
    for i in range(x.shape[0]):
        b = stride * i
        dx = values[b + 9] * _FT_M - frame[0]
        dy = values[b + 10] * _FT_M - frame[1]
        dz = values[b + 11] * _FT_M - frame[2]
        x[i, 0] = frame[3] * dx + frame[4] * dy + frame[5] * dz
        x[i, 1] = frame[6] * dx + frame[7] * dy + frame[8] * dz
        x[i, 2] = frame[9] * dx + frame[10] * dy + frame[11] * dz
        x[i, 3] = values[b] * _FT_M
        for j in range(1, 9):
            x[i, 3 + j] = values[b + j]
        x[i, 8] = wrap_pi(values[b + 5])
        if stride == JSBSIM_AIR_VALUES_PER_MEMBER:
            for c in range(3):
                air_felt[i, c] = values[b + 12 + c] * _FT_M
                air_felt[i, 3 + c] = values[b + 15 + c]


@kernel
def arrays_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal(a, b)`` of two 2-D float64 arrays (a NaN is unequal to everything)."""
    if a.shape[0] != b.shape[0] or a.shape[1] != b.shape[1]:
        return False
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not (a[i, j] == b[i, j]):
                return False
    return True


def warm_up(x: np.ndarray) -> None:
    """Compile (or load) the per-tick check kernels on ``x`` (N, 12) float64 states, read only."""
    n = x.shape[0]
    states_sane(x, 1.0, 200.0, 2, 0.0)
    any_nonzero(np.zeros(n, dtype=np.int64))
    arrays_equal(x, x)
