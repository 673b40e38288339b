"""Compiled kernels of the attitude DI's outer loop (``AttitudeDI.step`` when its inner loop runs compiled).

:func:`attitude_outer` does, member by member, what the numpy code of
:meth:`~uav_jsbsim.control.di.AttitudeDI.step` and
:meth:`~uav_jsbsim.control.di.AttitudeDI.rate_command` does: the errors of phi, theta,
beta with the bank error wrapped (:func:`uav_jsbsim.angles.wrap_pi`), the PI law, the
force term h of the sideslip equation
(:meth:`~uav_jsbsim.control.onboard.OnboardModel.beta_dot_force_term`, from the twin's
derivatives at the current state and last command), the 3x3 inversion of the kinematics
``M(x) rates = wanted - [0, 0, h]`` (numpy's LAPACK ``dgesv`` as
:func:`uav_jsbsim.control._jit_control.solve3` rounds it), the hold of singular
members, the clip to the rate bound and the anti-windup of the integrators.
:func:`attitude_di_tick` follows it with the inner RateDI tick
(:func:`uav_jsbsim.control._jit_control.rate_di_tick`) in the same call.
:func:`classical_attitude_tick` is the tick of the classical autopilot
(:class:`~uav_jsbsim.control.pid.ClassicalAttitude`: airspeed PI, PID on the attitude
errors, yaw damper, clip with anti-windup). Every
operation is the numpy code's, in its order, so the results are its bits.

A solve that :func:`~uav_jsbsim.control._jit_control.solve3` cannot reproduce (a
non-finite entry, e.g. a NaN state, or a zero or subnormal pivot) is left to numpy: the
kernels return :data:`OUTER_NUMPY` and the caller runs the numpy tick (nothing of the
controller has been written).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim._jit import kernel
from uav_jsbsim.backends import _jit_twin_backend
from uav_jsbsim.control import _jit_control
from uav_jsbsim.control._jit_control import rate_di_tick, solve3
from uav_jsbsim.kernels.scalar import wrap_pi as _wrap_pi
from uav_jsbsim.model import _jit_twin
from uav_jsbsim.model._jit_twin import derivatives_row

__all__ = [
    "CFG_DT",
    "CFG_K",
    "CFG_KI",
    "CFG_RATE_MAX",
    "DEPENDENCIES",
    "DEPENDENCY_SHA256",
    "N_CFG",
    "OUTER_NUMPY",
    "attitude_di_tick",
    "attitude_outer",
    "classical_attitude_tick",
]

#: the modules whose kernels these compile in, and their digest (numba's cache watches only this file:
#: a change there must change the digest, which tests/test_jit_attitude.py checks)
DEPENDENCIES = (_jit_twin, _jit_control, _jit_twin_backend)
DEPENDENCY_SHA256 = "85a74ec8d0e2e404"

#: return code: the outer loop's solve is left to numpy (the inner codes are _jit_control's DONE, SOLVE_NUMPY)
OUTER_NUMPY = 3

# Layout of the outer loop's configuration row: K (3), K_i (3), rate bound (3), dt.
CFG_K, CFG_KI, CFG_RATE_MAX, CFG_DT = 0, 3, 6, 9
N_CFG = 10

#: singular-inversion threshold of AttitudeDI.rate_command (on |det M| and on |cos theta|)
_SINGULAR = 1e-3


@kernel
def _clip_arrays(a: float, lo: float, hi: float) -> float:
    """numpy's clip of ``a`` with array bounds (its scalar loop): ``min(max(a, lo), hi)``, NaN kept.

    The order matters only for a zero of the other sign at a zero bound (numpy gives the bound).
    """
    m = a if (a != a or a > lo) else lo
    return m if (m != m or m < hi) else hi


@kernel
def attitude_outer(
    x: np.ndarray,
    att_ref: np.ndarray,
    integral: np.ndarray,
    rate_cmd: np.ndarray,
    u_last: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    cfg: np.ndarray,
    wanted: np.ndarray,
    clipped: np.ndarray,
    integral_new: np.ndarray,
) -> bool:
    """The outer PI + kinematic inversion of N members: ``wanted``, ``clipped`` (N, 3) and the integral.

    ``x`` (N, 12) state, ``att_ref`` (N, 3) [phi, theta, beta] references (rad),
    ``integral`` (N, 3) the PI integrators (rad s), ``rate_cmd`` (N, 3) the last rate
    command (rad/s, held where M is singular), ``u_last`` (N, 4) the inner loop's last
    command (for h). False: a solve is left to numpy (the outputs are incomplete).
    """
    dt = cfg[CFG_DT]
    xdot = np.empty(12)
    m = np.empty((3, 3))
    rhs = np.empty(3)
    rates = np.empty(3)
    err = np.empty(3)
    acc = np.empty(3)
    for i in range(x.shape[0]):
        xi = x[i]
        # errors (bank the short way round), integral, PI law
        err[0] = _wrap_pi(att_ref[i, 0] - xi[6])
        err[1] = att_ref[i, 1] - xi[7]
        err[2] = att_ref[i, 2] - xi[5]
        for a in range(3):
            acc[a] = integral[i, a] + err[a] * dt
            wanted[i, a] = cfg[CFG_K + a] * err[a] + cfg[CFG_KI + a] * acc[a]
        # rate_command: M(x) rates = wanted - [0, 0, h]
        phi, theta, alpha = xi[6], xi[7], xi[4]
        sf, cf, tt = math.sin(phi), math.cos(phi), math.tan(theta)
        sa, ca = math.sin(alpha), math.cos(alpha)
        det = -(cf * ca + tt * sa)
        if abs(det) < _SINGULAR or abs(math.cos(theta)) < _SINGULAR:
            for a in range(3):
                rates[a] = rate_cmd[i, a]  # hold the last command
        else:
            # OnboardModel.beta_dot_force_term: beta_dot minus the rate kinematics
            derivatives_row(consts[i], xi, u_last[i], env, layers, xdot)
            h = xdot[5] - (xi[9] * math.sin(alpha) - xi[11] * math.cos(alpha))
            m[0, 0], m[0, 1], m[0, 2] = 1.0, tt * sf, tt * cf
            m[1, 0], m[1, 1], m[1, 2] = 0.0, cf, -sf
            m[2, 0], m[2, 1], m[2, 2] = sa, 0.0, -ca
            rhs[0], rhs[1], rhs[2] = wanted[i, 0], wanted[i, 1], wanted[i, 2] - h
            if not solve3(m, rhs, rates):
                return False
        # clip (np.clip: NaN kept), anti-windup: a clipped member keeps its integrators
        frozen = False
        for a in range(3):
            r, hi = rates[a], cfg[CFG_RATE_MAX + a]
            c = _clip_arrays(r, -hi, hi)
            clipped[i, a] = c
            frozen |= c != r
        for a in range(3):
            integral_new[i, a] = integral[i, a] if frozen else acc[a]
    return True


@kernel
def attitude_di_tick(
    x: np.ndarray,
    att_ref: np.ndarray,
    integral: np.ndarray,
    rate_cmd: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    trim: np.ndarray,
    air_integral: np.ndarray,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    cfg: np.ndarray,
    cfg_inner: np.ndarray,
    wanted: np.ndarray,
    clipped: np.ndarray,
    integral_new: np.ndarray,
    thr: np.ndarray,
    air_integral_new: np.ndarray,
    xp: np.ndarray,
    v: np.ndarray,
    sat: np.ndarray,
    u: np.ndarray,
) -> int:
    """:func:`attitude_outer`, then the RateDI tick on the clipped rate command, in one call.

    Returns :data:`OUTER_NUMPY` (stopped after the outer loop: run the numpy tick), or the
    inner tick's code (:data:`~uav_jsbsim.control._jit_control.DONE` or
    :data:`~uav_jsbsim.control._jit_control.SOLVE_NUMPY`, see
    :func:`~uav_jsbsim.control._jit_control.rate_di_tick`).
    """
    if not attitude_outer(
        x, att_ref, integral, rate_cmd, u_prev, consts, env, layers, cfg, wanted, clipped, integral_new
    ):
        return OUTER_NUMPY
    return rate_di_tick(
        x, clipped, vt_ref, u_prev, trim, air_integral, consts, env, layers, cfg_inner, thr,
        air_integral_new, xp, v, sat, u,
    )  # fmt: skip


# --- the classical autopilot (ClassicalAttitude.step) ---------------------------------------------

# Layout of ClassicalAttitude's configuration row: the airspeed loop (AirspeedPI.kernel_config),
# kp (3), ki (3), kd (2), the yaw damper gain, dt, the surface limits lo (3), hi (3), g0.
CCFG_AIR_DT, CCFG_AIR_KP, CCFG_AIR_KI, CCFG_THR_LO, CCFG_THR_HI = range(5)
CCFG_KP, CCFG_KI, CCFG_KD, CCFG_KYD, CCFG_DT, CCFG_LO, CCFG_HI, CCFG_G0 = 5, 8, 11, 13, 14, 15, 18, 21
N_CCFG = 22


@kernel
def classical_attitude_tick(
    x: np.ndarray,
    att_ref: np.ndarray,
    vt_ref: np.ndarray,
    air_trim: np.ndarray,
    air_integral: np.ndarray,
    trim: np.ndarray,
    integral: np.ndarray,
    cfg: np.ndarray,
    err_out: np.ndarray,
    air_integral_new: np.ndarray,
    integral_new: np.ndarray,
    u: np.ndarray,
) -> None:
    """One ClassicalAttitude tick of N members (the numpy code's operations, in its order).

    ``x`` (N, 12), ``att_ref`` (N, 3) [phi, theta, beta] (rad), ``vt_ref`` (N,) (m/s),
    ``air_trim``, ``air_integral`` (N,) the airspeed loop's, ``trim`` (N, 3) the surface trim
    (rad), ``integral`` (N, 3) the PID integrators (rad s). Outputs: the attitude errors
    ``err_out`` (N, 3), the new integrators and the command ``u`` (N, 4).
    """
    dt_air, kp_air, ki_air = cfg[CCFG_AIR_DT], cfg[CCFG_AIR_KP], cfg[CCFG_AIR_KI]
    thr_lo, thr_hi = cfg[CCFG_THR_LO], cfg[CCFG_THR_HI]
    dt = cfg[CCFG_DT]
    raw = np.empty(3)
    for i in range(x.shape[0]):
        xi = x[i]
        # AirspeedPI.step
        e = vt_ref[i] - xi[3]
        i0 = air_integral[i]
        acc = i0 + e * dt_air
        t = air_trim[i] + kp_air * e + ki_air * acc
        u[i, 3] = thr_hi if t > thr_hi else thr_lo if t < thr_lo else t  # clip, scalar bounds (NaN kept)
        wind_up = (t > thr_hi and e > 0.0) or (t < thr_lo and e < 0.0)
        air_integral_new[i] = i0 if wind_up else acc
        # attitude errors (bank the short way round), the coordinated-turn yaw rate
        err_out[i, 0] = _wrap_pi(att_ref[i, 0] - xi[6])
        err_out[i, 1] = att_ref[i, 1] - xi[7]
        err_out[i, 2] = att_ref[i, 2] - xi[5]
        r_turn = cfg[CCFG_G0] * math.sin(xi[6]) * math.cos(xi[7]) / xi[3]
        for a in range(3):
            raw[a] = (
                trim[i, a]
                + cfg[CCFG_KP + a] * err_out[i, a]
                + cfg[CCFG_KI + a] * (integral[i, a] + err_out[i, a] * dt)
            )
        raw[0] = raw[0] - cfg[CCFG_KD] * xi[9]
        raw[1] = raw[1] - cfg[CCFG_KD + 1] * xi[10]
        raw[2] = raw[2] + cfg[CCFG_KYD] * (xi[11] - r_turn)
        # _Classical._surfaces: clip; integrate only where that does not deepen a saturation
        for a in range(3):
            r, lo, hi = raw[a], cfg[CCFG_LO + a], cfg[CCFG_HI + a]
            u[i, a] = _clip_arrays(r, lo, hi)
            push = cfg[CCFG_KI + a] * err_out[i, a]
            wind = (r > hi and push > 0.0) or (r < lo and push < 0.0)
            integral_new[i, a] = integral[i, a] if wind else integral[i, a] + err_out[i, a] * dt
