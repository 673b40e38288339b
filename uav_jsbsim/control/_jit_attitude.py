"""The per-tick laws of the attitude loops, written once (compiled by :func:`~uav_jsbsim.kernels.kernel`).

* :func:`attitude_outer`: the attitude DI's outer loop
  (:class:`~uav_jsbsim.control.di.AttitudeDI`): PI on the errors of phi, theta, beta
  (the bank error the short way round), the inversion of the kinematics
  ``M(x) [p, q, r] = [phi_dot, theta_dot, beta_dot - h]`` (:func:`attitude_rates`), the
  rate bound with anti-windup; :func:`attitude_di_tick` follows it with the RateDI tick.
* :func:`classical_attitude_tick`: the classical autopilot
  (:class:`~uav_jsbsim.control.pid.ClassicalAttitude`; Beard & McLain 2012, ch. 6).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.control._jit_control import AirspeedLoop, Onboard, airspeed_pi, rate_di_tick, solve3
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip, wrap_pi
from uav_jsbsim.model._jit_twin import derivatives_row

__all__ = [
    "SINGULAR",
    "AttitudeGains",
    "ClassicalGains",
    "ClassicalOut",
    "OuterOut",
    "attitude_di_tick",
    "attitude_outer",
    "attitude_rates",
    "attitude_rates_rows",
    "classical_attitude_tick",
]

#: M(x) counts as singular where |det M| or |cos theta| is below this: the rate command is held
SINGULAR = 1e-3


class AttitudeGains(NamedTuple):
    """Settings of the attitude DI's outer loop."""

    #: (3,) proportional gains on [phi, theta, beta] errors (1/s)
    k: np.ndarray
    #: (3,) integral gains (1/s^2)
    ki: np.ndarray
    #: (3,) bound on |p_c|, |q_c|, |r_c| (rad/s)
    rate_max: np.ndarray
    #: control period (s)
    dt_s: float
    #: (3,) K_omega of the RateDI inner loop (1/s), read by :func:`attitude_di_tick` only
    k_rate: np.ndarray


class ClassicalGains(NamedTuple):
    """Settings of the classical attitude autopilot, per channel [aileron, elevator, rudder]."""

    kp: np.ndarray
    ki: np.ndarray
    #: (2,) rate damping of roll and pitch
    kd: np.ndarray
    #: rudder per rad/s of yaw rate beyond the coordinated-turn rate
    k_yaw_damper: float
    dt_s: float
    #: (3,) surface limits (rad)
    lo: np.ndarray
    hi: np.ndarray
    #: (N, 3) surface trim (rad), set on reset
    trim: np.ndarray
    #: gravity (m/s^2) of the coordinated-turn rate
    g0_m_s2: float


@kernel
def attitude_rates(ob: Onboard, i: int, x: np.ndarray, u_last, wanted: np.ndarray, out, work) -> bool:
    """Body rates of member ``i`` into ``out`` (3,) giving ``wanted`` = [phi_dot, theta_dot, beta_dot].

    Euler kinematics and the twin's wind-frame sideslip equation::

        phi_dot   = p + tan(theta) (q sin(phi) + r cos(phi))
        theta_dot = q cos(phi) - r sin(phi)
        beta_dot  = p sin(alpha) - r cos(alpha) + h(x, u)

    with h from the twin's derivative at ``x`` and the last command ``u_last``;
    ``det M = -(cos(phi) cos(alpha) + tan(theta) sin(alpha))``. False: M is singular
    (bank near 90 deg, theta near +-90 deg) and ``out`` is left as it was. ``work`` (5, 12): scratch.
    """
    phi, theta, alpha = x[6], x[7], x[4]
    sf, cf, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    sa, ca = math.sin(alpha), math.cos(alpha)
    if not abs(ct) >= SINGULAR:
        return False
    tt = math.tan(theta)
    if not abs(cf * ca + tt * sa) >= SINGULAR:
        return False
    xdot, m, rhs = work[0], work[1:4, :3], work[4, :3]
    derivatives_row(ob.consts[i], x, u_last, ob.env, ob.layers, xdot)
    h = xdot[5] - (x[9] * sa - x[11] * ca)  # beta_dot minus its rate kinematics
    m[0, 0], m[0, 1], m[0, 2] = 1.0, tt * sf, tt * cf
    m[1, 0], m[1, 1], m[1, 2] = 0.0, cf, -sf
    m[2, 0], m[2, 1], m[2, 2] = sa, 0.0, -ca
    rhs[0], rhs[1], rhs[2] = wanted[0], wanted[1], wanted[2] - h
    return solve3(m, rhs, out)


@kernel
def attitude_rates_rows(onboard: Onboard, x: np.ndarray, u_last: np.ndarray, wanted: np.ndarray, hold):
    """:func:`attitude_rates` of every member: ``(rates (N, 3), singular (N,))``; singular: ``hold``."""
    ob = Onboard(*onboard)
    n = x.shape[0]
    rates, singular, work = np.empty((n, 3)), np.empty(n, dtype=np.bool_), np.empty((5, 12))
    for i in range(n):
        rates[i] = hold[i]
        singular[i] = not attitude_rates(ob, i, x[i], u_last[i], wanted[i], rates[i], work)
    return rates, singular


class OuterOut(NamedTuple):
    """What the outer loop writes (allocated by the caller), each (N, 3)."""

    #: [phi_dot, theta_dot, beta_dot] wanted (rad/s), the clipped rate command (rad/s), the integrals (rad s)
    wanted: np.ndarray
    clipped: np.ndarray
    integral: np.ndarray

    @classmethod
    def empty(cls, n: int) -> OuterOut:
        return cls(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))


@kernel
def _outer(ob: Onboard, gains: AttitudeGains, x, att_ref, integral, rate_cmd, u_last, o: OuterOut) -> None:
    """:func:`attitude_outer` on the records."""
    err, acc, rates, work = np.empty(3), np.empty(3), np.empty(3), np.empty((5, 12))
    for i in range(x.shape[0]):
        err[0] = wrap_pi(att_ref[i, 0] - x[i, 6])
        err[1] = att_ref[i, 1] - x[i, 7]
        err[2] = att_ref[i, 2] - x[i, 5]
        for a in range(3):
            acc[a] = integral[i, a] + err[a] * gains.dt_s
            o.wanted[i, a] = gains.k[a] * err[a] + gains.ki[a] * acc[a]
        for a in range(3):  # element by element: a slice copy compiles numba's shape-error message
            rates[a] = rate_cmd[i, a]
        attitude_rates(ob, i, x[i], u_last[i], o.wanted[i], rates, work)
        frozen = False
        for a in range(3):
            o.clipped[i, a] = clip(rates[a], -gains.rate_max[a], gains.rate_max[a])
            frozen |= o.clipped[i, a] != rates[a]
        o.integral[i] = integral[i] if frozen else acc


@kernel
def attitude_outer(onboard, gains: AttitudeGains, x, att_ref, integral, rate_cmd, u_last, out) -> None:
    """The outer PI + kinematic inversion of every member into ``out`` (:class:`OuterOut`).

    ``wanted = K e + K_i int(e)`` on ``e = ref - [phi, theta, beta]`` (bank wrapped to
    (-pi, pi]); the rates from :func:`attitude_rates` (the last command ``rate_cmd`` held
    where singular), clipped to ``rate_max``; a member whose command was clipped keeps its
    integrators (anti-windup). ``u_last`` (N, 4): the inner loop's last command (for h).
    """
    _outer(Onboard(*onboard), AttitudeGains(*gains), x, att_ref, integral, rate_cmd, u_last, OuterOut(*out))


@kernel
def attitude_di_tick(onboard, air, gains, x, att_ref, vt_ref, memory, out, inner_out) -> None:
    """:func:`attitude_outer` into ``out``, then the RateDI tick on its clipped command into ``inner_out``.

    ``memory`` = ``(integral, rate_cmd, u_prev, air_integral)``: the outer integrals (N, 3),
    the last rate command (N, 3), the last command (N, 4), the airspeed loop's integral (N,);
    ``inner_out``: a :class:`~uav_jsbsim.control._jit_control.DIOut`.
    """
    integral, rate_cmd, u_prev, air_integral = memory
    g, o = AttitudeGains(*gains), OuterOut(*out)
    _outer(Onboard(*onboard), g, x, att_ref, integral, rate_cmd, u_prev, o)
    rate_di_tick(onboard, air, g.k_rate, x, o.clipped, vt_ref, u_prev, air_integral, inner_out)


class ClassicalOut(NamedTuple):
    """What a classical tick writes (allocated by the caller)."""

    #: (N, 3) attitude errors (rad), (N,) the airspeed loop's integral, (N, 3) the PID integrals, (N, 4) u
    err: np.ndarray
    air_integral: np.ndarray
    integral: np.ndarray
    u: np.ndarray

    @classmethod
    def empty(cls, n: int) -> ClassicalOut:
        return cls(np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 4)))


@kernel
def classical_attitude_tick(air, gains, x, att_ref, vt_ref, air_integral, integral, out) -> None:
    """One tick of the classical autopilot into ``out`` (:class:`ClassicalOut`).

    ``da = trim + kp e_phi + ki int(e_phi) - kd p``, ``de`` likewise on theta and q,
    ``dr = trim + kp e_beta + ki int(e_beta) + k_r (r - g sin(phi) cos(theta) / VT)``;
    clipped to the limits, each integrator held where integrating would deepen a saturation.
    """
    air, gains, o = AirspeedLoop(*air), ClassicalGains(*gains), ClassicalOut(*out)
    err, u, integral_new = o.err, o.u, o.integral
    raw = np.empty(3)
    for i in range(x.shape[0]):
        xi = x[i]
        u[i, 3], o.air_integral[i] = airspeed_pi(air, i, xi[3], vt_ref[i], air_integral[i])
        err[i, 0] = wrap_pi(att_ref[i, 0] - xi[6])
        err[i, 1] = att_ref[i, 1] - xi[7]
        err[i, 2] = att_ref[i, 2] - xi[5]
        vt = xi[3] if xi[3] != 0.0 else math.nan  # no coordinated-turn rate at rest (a NaN, as 0/0 compiled)
        r_turn = gains.g0_m_s2 * math.sin(xi[6]) * math.cos(xi[7]) / vt
        for a in range(3):
            raw[a] = (
                gains.trim[i, a]
                + gains.kp[a] * err[i, a]
                + gains.ki[a] * (integral[i, a] + err[i, a] * gains.dt_s)
            )
        raw[0] -= gains.kd[0] * xi[9]
        raw[1] -= gains.kd[1] * xi[10]
        raw[2] += gains.k_yaw_damper * (xi[11] - r_turn)
        for a in range(3):
            u[i, a] = clip(raw[a], gains.lo[a], gains.hi[a])
            push = gains.ki[a] * err[i, a]  # the way the integrator would move the surface
            wind_up = (raw[a] > gains.hi[a] and push > 0.0) or (raw[a] < gains.lo[a] and push < 0.0)
            integral_new[i, a] = integral[i, a] if wind_up else integral[i, a] + err[i, a] * gains.dt_s
