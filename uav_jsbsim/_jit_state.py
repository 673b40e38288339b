"""Compiled kernel of :func:`uav_jsbsim.state.velocity_ned_m_s` (see :mod:`uav_jsbsim._jit`).

The same floating-point operations, in the same order, as the numpy version
(``tests/test_jit_core.py`` compares them).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel

__all__ = [
    "JSBSIM_VALUES_PER_MEMBER",
    "any_nonzero",
    "arrays_equal",
    "column_below",
    "finite_with_airspeed_in",
    "jsbsim_states_air_kernel",
    "jsbsim_states_kernel",
    "states_sane",
    "velocity_ned_kernel",
    "warm_up",
]

#: ft -> m (JSBSim's length unit), as :data:`uav_jsbsim.backends.jsbsim_backend.FT_M`
_FT_M = 0.3048
#: raw values read from JSBSim per member: vt (ft/s), alpha, beta, phi, theta, psi, p, q, r, ECEF x, y, z (ft)
JSBSIM_VALUES_PER_MEMBER = 12


@kernel
def _velocity_row(vt: float, a: float, b: float, phi: float, theta: float, psi: float) -> tuple:
    """NED velocity (m/s) of one member from V_T, alpha, beta and the 3-2-1 Euler angles."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    cb = math.cos(b)
    u = vt * math.cos(a) * cb
    v = vt * math.sin(b)
    w = vt * math.sin(a) * cb
    # dcm_elements, row-major, summed as velocity_ned_m_s sums them: r0 u + r2 w + r1 v
    n = ct * cp * u + (cf * st * cp + sf * sp) * w + (sf * st * cp - cf * sp) * v
    e = ct * sp * u + (cf * st * sp - sf * cp) * w + (sf * st * sp + cf * cp) * v
    d = -st * u + cf * ct * w + sf * ct * v
    return n, e, d


@kernel
def velocity_ned_kernel(x: np.ndarray, out: np.ndarray) -> None:
    """``out[i] =`` NED velocity of member i of the (N, 12) states ``x`` (m/s)."""
    for i in range(x.shape[0]):
        n, e, d = _velocity_row(x[i, 3], x[i, 4], x[i, 5], x[i, 6], x[i, 7], x[i, 8])
        out[i, 0] = n
        out[i, 1] = e
        out[i, 2] = d


@kernel
def finite_with_airspeed_in(x: np.ndarray, lo: float, hi: float) -> bool:
    """Every entry of the (N, 12) states finite and every airspeed (column 3) in (lo, hi]."""
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not math.isfinite(x[i, j]):
                return False
        vt = x[i, 3]
        if not (vt > lo and vt <= hi):
            return False
    return True


@kernel
def jsbsim_states_air_kernel(
    values: np.ndarray,
    origin_ecef_m: np.ndarray,
    r_ecef2ned: np.ndarray,
    x: np.ndarray,
    wind_ned_m_s: np.ndarray,
    pqr_turb_rad_s: np.ndarray,
) -> None:
    """:func:`jsbsim_states_kernel` in moving air: per member 12 state values, then the total wind
    NED (ft/s) and the turbulence rates (rad/s) JSBSim applied, into ``x``, ``wind_ned_m_s`` (m/s)
    and ``pqr_turb_rad_s`` (``JSBSimBackend._row`` and ``_read_air``, operation for operation)."""
    pi = math.pi
    two_pi = 2.0 * math.pi
    o0, o1, o2 = origin_ecef_m[0], origin_ecef_m[1], origin_ecef_m[2]
    for i in range(x.shape[0]):
        b = 18 * i
        dx = values[b + 9] * _FT_M - o0
        dy = values[b + 10] * _FT_M - o1
        dz = values[b + 11] * _FT_M - o2
        x[i, 0] = r_ecef2ned[0] * dx + r_ecef2ned[1] * dy + r_ecef2ned[2] * dz
        x[i, 1] = r_ecef2ned[3] * dx + r_ecef2ned[4] * dy + r_ecef2ned[5] * dz
        x[i, 2] = r_ecef2ned[6] * dx + r_ecef2ned[7] * dy + r_ecef2ned[8] * dz
        x[i, 3] = values[b] * _FT_M
        for j in range(1, 9):
            x[i, 3 + j] = values[b + j]
        if x[i, 8] > pi:  # JSBSim reports psi in [0, 2 pi)
            x[i, 8] -= two_pi
        for c in range(3):
            wind_ned_m_s[i, c] = values[b + 12 + c] * _FT_M
            pqr_turb_rad_s[i, c] = values[b + 15 + c]


@kernel
def states_sane(x: np.ndarray, lo: float, hi: float, col: int, limit: float) -> bool:
    """:func:`finite_with_airspeed_in` and :func:`column_below` in one pass (both True)."""
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not math.isfinite(x[i, j]):
                return False
        vt = x[i, 3]
        if not (vt > lo and vt <= hi and x[i, col] < limit):
            return False
    return True


@kernel
def column_below(x: np.ndarray, col: int, limit: float) -> bool:
    """``x[:, col].max() < limit``: every entry of the column below ``limit`` (False with a NaN)."""
    for i in range(x.shape[0]):
        if not (x[i, col] < limit):
            return False
    return True


@kernel
def any_nonzero(a: np.ndarray) -> bool:
    """``a.any()`` of a 1-D array, in one compiled call."""
    for i in range(a.shape[0]):
        if a[i] != 0:
            return True
    return False


@kernel
def jsbsim_states_kernel(
    values: np.ndarray, origin_ecef_m: np.ndarray, r_ecef2ned: np.ndarray, x: np.ndarray
) -> None:
    """The (N, 12) states ``x`` from the raw JSBSim values of N members, written in place.

    ``values`` (12 N,): per member, in :data:`JSBSIM_VALUES_PER_MEMBER` order, what the backend's
    property nodes read (ft/s, rad, rad/s, ft); ``origin_ecef_m`` (3,) and ``r_ecef2ned`` (9,),
    row-major: the mission frame. The arithmetic of ``JSBSimBackend._row``, operation for
    operation (``tests/test_jit_core.py`` compares the two).
    """
    pi = math.pi
    two_pi = 2.0 * math.pi
    o0, o1, o2 = origin_ecef_m[0], origin_ecef_m[1], origin_ecef_m[2]
    for i in range(x.shape[0]):
        b = 12 * i
        dx = values[b + 9] * _FT_M - o0
        dy = values[b + 10] * _FT_M - o1
        dz = values[b + 11] * _FT_M - o2
        x[i, 0] = r_ecef2ned[0] * dx + r_ecef2ned[1] * dy + r_ecef2ned[2] * dz
        x[i, 1] = r_ecef2ned[3] * dx + r_ecef2ned[4] * dy + r_ecef2ned[5] * dz
        x[i, 2] = r_ecef2ned[6] * dx + r_ecef2ned[7] * dy + r_ecef2ned[8] * dz
        x[i, 3] = values[b] * _FT_M
        for j in range(1, 9):
            x[i, 3 + j] = values[b + j]
        if x[i, 8] > pi:  # JSBSim reports psi in [0, 2 pi)
            x[i, 8] -= two_pi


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
