"""The per-tick laws of the DI and DI + MPC controllers, written once (:func:`~uav_jsbsim.kernels.kernel`).

Each law is a small function on one member's numbers; the ``*_rows`` and ``*_tick``
functions loop over the members. The controllers of :mod:`uav_jsbsim.control.di`,
:mod:`uav_jsbsim.control.mpc` and :mod:`uav_jsbsim.control.airspeed` call these and
nothing else for their arithmetic. Settings travel as the records below (NamedTuples,
built once per controller, rebuilt on ``reset`` where they hold the trim).

* the airspeed PI on throttle with conditional integration (:func:`airspeed_pi`);
* the latency prediction: one Euler step of the onboard model (:func:`predict_row`,
  the twin's :func:`~uav_jsbsim.model._jit_twin.derivatives_row`);
* dynamic inversion ``delta = G^-1 (v - F)`` (paper, eq. 16; ``F`` and ``G`` from the
  twin's :func:`~uav_jsbsim.model._jit_twin.basis_row`), clipped to the surface limits;
  a singular ``G`` holds the last deflections (:func:`invert_row`);
* the MPC's unconstrained optimum ``V = K (R - omega_k) + k_p v_{k-1}`` and its
  constraint check (:func:`plan_axis`, see :mod:`uav_jsbsim.control.mpc`).

The functions the controllers call (``*_rows``, ``*_tick``, :func:`mpc_command`) take each
record as the record or as its plain ``tuple(record)`` and rebuild the record first: numba
types a plain tuple of arrays in its fast path, a NamedTuple field by field in Python, which
would cost more than the tick's arithmetic at a few members. They hand the plain argument on
to each other, so each compiles once.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip
from uav_jsbsim.model._jit_twin import U_HI0, U_LO0, basis_row, density, derivatives_row

__all__ = [
    "SINGULAR_RTOL",
    "AirspeedLoop",
    "DIOut",
    "MPCGains",
    "MPCMemory",
    "MPCOut",
    "Onboard",
    "airspeed_pi",
    "airspeed_rows",
    "invert_row",
    "invert_rows",
    "mpc_command",
    "plan_axis",
    "plan_rows",
    "predict_row",
    "rate_di_tick",
    "rate_mpc_tick",
    "solve3",
]

#: A 3x3 matrix counts as singular when ``|det| <= SINGULAR_RTOL * max|entry|^3`` (or is not finite).
SINGULAR_RTOL = 1e-12


class Onboard(NamedTuple):
    """The onboard model of N members, as the kernels read it."""

    #: (N, K) the twin's constants per member (:func:`uav_jsbsim.model._jit_twin.constants_rows`)
    consts: np.ndarray
    #: (3,) ``[h_ref_m, planet_radius_m, gm_m3_s2]`` (:func:`uav_jsbsim.model._jit_twin.environment_row`)
    env: np.ndarray
    #: (8, 10) the atmosphere's layers (:func:`uav_jsbsim.model._jit_twin.layer_table`)
    layers: np.ndarray
    #: prediction time of the latency compensation (s); 0 disables it
    delay_s: float


class AirspeedLoop(NamedTuple):
    """Settings of the airspeed PI (:class:`~uav_jsbsim.control.airspeed.AirspeedPI`)."""

    dt_s: float
    kp_s_m: float
    ki_1_m: float
    throttle_min: float
    throttle_max: float
    #: (N,) trim throttle, the feed-forward (set on reset)
    trim: np.ndarray


class MPCGains(NamedTuple):
    """Settings of the MPC tick (:class:`~uav_jsbsim.control.mpc.RateMPC`)."""

    #: prediction step Ts (s)
    ts_s: float
    #: control period (s), the integral action's step
    dt_s: float
    #: whether the w_dinput term (``k_p v_{k-1}``) is on
    use_prev: bool
    #: whether the integral action on the rate error is on
    integral_on: bool
    #: latency shift of the reference (samples): the plan reads r_{k+1+s} .. r_{k+n+s}
    ref_shift: int
    #: (3,) bound on |v| (rad/s^2) and (3,) on the predicted |omega| (rad/s)
    v_max: np.ndarray
    w_max: np.ndarray
    #: (3,) integral gain on the rate error (1/s^2)
    ki_rate: np.ndarray
    #: (3, n, n) closed-form gain K and (3, n) the gain k_p of the last move
    gain: np.ndarray
    gain_prev: np.ndarray


# --- airspeed, prediction, inversion ----------------------------------------------------------


@kernel
def airspeed_pi(air: AirspeedLoop, i: int, vt_m_s: float, vt_ref_m_s: float, integral_m: float):
    """Throttle and the new integral of member ``i``: PI on the airspeed error, conditional integration.

    ``throttle = trim + kp e + ki int(e)`` clipped to the limits; the integral holds while the
    output is saturated in the direction of the error.
    """
    err = vt_ref_m_s - vt_m_s
    acc = integral_m + err * air.dt_s
    raw = air.trim[i] + air.kp_s_m * err + air.ki_1_m * acc
    lo, hi = air.throttle_min, air.throttle_max
    wind_up = (raw > hi and err > 0.0) or (raw < lo and err < 0.0)
    return clip(raw, lo, hi), (integral_m if wind_up else acc)


@kernel
def airspeed_rows(air: AirspeedLoop, vt_m_s: np.ndarray, vt_ref_m_s: np.ndarray, integral_m: np.ndarray):
    """:func:`airspeed_pi` of every member: ``(throttle (N,), integral (N,))``."""
    air = AirspeedLoop(*air)
    n = vt_m_s.shape[0]
    thr, integral_new = np.empty(n), np.empty(n)
    for i in range(n):
        thr[i], integral_new[i] = airspeed_pi(air, i, vt_m_s[i], vt_ref_m_s[i], integral_m[i])
    return thr, integral_new


@kernel
def predict_row(ob: Onboard, i: int, x: np.ndarray, u_prev: np.ndarray, out: np.ndarray, xdot: np.ndarray):
    """``out = x + delay f(x, u_prev)``: member ``i`` one Euler step ahead under the last command.

    ``xdot`` (12,): scratch.
    """
    if ob.delay_s <= 0.0:
        for j in range(12):  # element by element: a slice copy compiles numba's shape-error message
            out[j] = x[j]
        return
    derivatives_row(ob.consts[i], x, u_prev, ob.env, ob.layers, xdot)
    for j in range(12):
        out[j] = x[j] + ob.delay_s * xdot[j]


@kernel
def solve3(g: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """``out = g^-1 rhs`` for a 3x3 ``g`` by Cramer's rule; False (``out`` unset) where ``g`` is singular.

    ``x_j = sum_r C_rj b_r / det(g)``, ``C_rj`` the cofactor of ``g[r, j]`` (``g^-1 = C^T / det``).
    """
    c00 = g[1, 1] * g[2, 2] - g[1, 2] * g[2, 1]
    c01 = g[1, 2] * g[2, 0] - g[1, 0] * g[2, 2]
    c02 = g[1, 0] * g[2, 1] - g[1, 1] * g[2, 0]
    c10 = g[2, 1] * g[0, 2] - g[2, 2] * g[0, 1]
    c11 = g[2, 2] * g[0, 0] - g[2, 0] * g[0, 2]
    c12 = g[2, 0] * g[0, 1] - g[2, 1] * g[0, 0]
    c20 = g[0, 1] * g[1, 2] - g[0, 2] * g[1, 1]
    c21 = g[0, 2] * g[1, 0] - g[0, 0] * g[1, 2]
    c22 = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
    det = g[0, 0] * c00 + g[0, 1] * c01 + g[0, 2] * c02
    scale = 0.0
    for r in range(3):
        for c in range(3):
            scale = max(scale, abs(g[r, c]))
    if not abs(det) > SINGULAR_RTOL * scale * scale * scale:  # also NaN and inf entries
        return False
    x0 = (c00 * rhs[0] + c10 * rhs[1] + c20 * rhs[2]) / det
    x1 = (c01 * rhs[0] + c11 * rhs[1] + c21 * rhs[2]) / det
    x2 = (c02 * rhs[0] + c12 * rhs[1] + c22 * rhs[2]) / det
    if not math.isfinite(x0 + x1 + x2):
        return False
    out[0], out[1], out[2] = x0, x1, x2
    return True


@kernel
def invert_row(ob: Onboard, i: int, xp: np.ndarray, v: np.ndarray, throttle: float, u, sat, work) -> None:
    """Dynamic inversion of member ``i`` into ``u`` (4,), saturation into ``sat`` (3,): ``G^-1 (v - F)``.

    ``omega_dot = F(x, throttle) + G(x) delta`` exactly (the moments are linear in the
    deflections), with ``F`` the accelerations at zero deflection and column j of ``G`` the
    effect of a unit deflection j; ``delta`` is clipped to the surface limits. ``u[:3]`` holds
    the last deflections on entry: a singular ``G`` (no control power, a NaN state) keeps
    them, flagged saturated. ``u[3] = throttle``. ``work`` (9, 3): scratch.
    """
    w4, g, rhs, delta = work[0:4], work[4:7], work[7], work[8]
    basis_row(ob.consts[i], xp, throttle, density(ob.env[0] - xp[2], ob.layers), w4)
    for r in range(3):
        for j in range(3):
            g[r, j] = w4[1 + j, r] - w4[0, r]
        rhs[r] = v[r] - w4[0, r]
    u[3] = throttle
    sat[:] = True
    if solve3(g, rhs, delta):
        for j in range(3):
            u[j] = clip(delta[j], ob.consts[i, U_LO0 + j], ob.consts[i, U_HI0 + j])
            sat[j] = u[j] != delta[j]


@kernel
def _invert_into(ob: Onboard, xp: np.ndarray, v: np.ndarray, thr: np.ndarray, u_hold, u, sat) -> None:
    """:func:`invert_row` of every member into ``u`` (N, 4) and ``sat`` (N, 3); ``u_hold`` (N, >= 3) held."""
    work = np.empty((9, 3))
    for i in range(xp.shape[0]):
        for a in range(3):  # element by element: a slice copy compiles numba's shape-error message
            u[i, a] = u_hold[i, a]
        invert_row(ob, i, xp[i], v[i], thr[i], u[i], sat[i], work)


@kernel
def invert_rows(onboard: Onboard, xp: np.ndarray, v: np.ndarray, throttle: np.ndarray, u_hold: np.ndarray):
    """:func:`invert_row` of every member: ``(u (N, 4), saturated (N, 3))``; ``u_hold`` (N, >= 3) held."""
    n = xp.shape[0]
    u, sat = np.empty((n, 4)), np.empty((n, 3), dtype=np.bool_)
    _invert_into(Onboard(*onboard), xp, v, throttle, u_hold, u, sat)
    return u, sat


class DIOut(NamedTuple):
    """What a RateDI tick writes (allocated by the caller: numba boxes returned arrays slowly)."""

    #: (N,) throttle and (N,) the airspeed loop's new integral (m)
    throttle: np.ndarray
    air_integral: np.ndarray
    #: (N, 12) the latency-predicted state
    x_pred: np.ndarray
    #: (N, 3) the virtual input v (rad/s^2), (N, 3) bool saturation, (N, 4) the command
    v: np.ndarray
    saturated: np.ndarray
    u: np.ndarray

    @classmethod
    def empty(cls, n: int) -> DIOut:
        z3 = np.empty((n, 3))
        return cls(
            np.empty(n), np.empty(n), np.empty((n, 12)), z3, np.empty((n, 3), np.bool_), np.empty((n, 4))
        )


@kernel
def _front(
    ob: Onboard, air: AirspeedLoop, x: np.ndarray, vt_ref, u_prev, air_integral, thr, integral_new, xp
):
    """Airspeed PI and latency prediction of every member into ``thr``, ``integral_new``, ``xp``."""
    xdot = np.empty(12)
    for i in range(x.shape[0]):
        thr[i], integral_new[i] = airspeed_pi(air, i, x[i, 3], vt_ref[i], air_integral[i])
        predict_row(ob, i, x[i], u_prev[i], xp[i], xdot)


@kernel
def rate_di_tick(
    onboard: Onboard, air: AirspeedLoop, k_rate, x, omega_ref, vt_ref, u_prev, air_integral, out
):
    """One RateDI tick into ``out`` (:class:`DIOut`): throttle, prediction, ``v``, inversion.

    ``v = K_omega (omega_ref - omega_pred)``.

    ``k_rate`` (3,) K_omega (1/s), ``x`` (N, 12), ``omega_ref`` (N, 3) (rad/s), ``vt_ref`` (N,) (m/s),
    ``u_prev`` (N, 4) the last command, ``air_integral`` (N,) the airspeed loop's integral.
    """
    ob, o = Onboard(*onboard), DIOut(*out)
    _front(ob, AirspeedLoop(*air), x, vt_ref, u_prev, air_integral, o.throttle, o.air_integral, o.x_pred)
    for i in range(x.shape[0]):
        for a in range(3):
            o.v[i, a] = k_rate[a] * (omega_ref[i, a] - o.x_pred[i, 9 + a])
    _invert_into(ob, o.x_pred, o.v, o.throttle, u_prev, o.u, o.saturated)


# --- the MPC --------------------------------------------------------------------------------------


@kernel
def plan_axis(
    mpc: MPCGains, a: int, omega0: float, err: np.ndarray, v_prev: float, plan_v, plan_rates
) -> bool:
    """The unconstrained plan of one (member, axis) into ``plan_v``, ``plan_rates`` (n,); True: it violates.

    ``V = K (R - omega_k) + k_p v_{k-1}`` (``err`` = R - omega_k), the rates
    ``omega_{k+i} = omega_k + Ts sum_{j<i} v_j``, checked against |v| <= v_max and |omega| <= omega_max.
    """
    n = err.shape[0]
    gain = mpc.gain[a]
    bad = False
    rate = omega0
    for r in range(n):
        s = 0.0
        for k in range(n):
            s += gain[r, k] * err[k]
        if mpc.use_prev:
            s += mpc.gain_prev[a, r] * v_prev
        plan_v[r] = s
        rate += mpc.ts_s * s
        plan_rates[r] = rate
        bad |= abs(s) > mpc.v_max[a] or abs(rate) > mpc.w_max[a]
    return bad


@kernel
def plan_rows(mpc: MPCGains, omega0: np.ndarray, ref: np.ndarray, v_prev: np.ndarray):
    """:func:`plan_axis` of every member and axis: ``ref`` (N, 3, n) -> ``(plan_v, plan_rates, violated)``."""
    mpc = MPCGains(*mpc)
    nm, n = ref.shape[0], ref.shape[2]
    plan_v, plan_rates = np.empty((nm, 3, n)), np.empty((nm, 3, n))
    violated = np.empty((nm, 3), dtype=np.bool_)
    err = np.empty(n)
    for i in range(nm):
        for a in range(3):
            for c in range(n):
                err[c] = ref[i, a, c] - omega0[i, a]
            violated[i, a] = plan_axis(
                mpc, a, omega0[i, a], err, v_prev[i, a], plan_v[i, a], plan_rates[i, a]
            )
    return plan_v, plan_rates, violated


class MPCMemory(NamedTuple):
    """What a RateMPC tick reads of the controller's memory."""

    #: (N, 4) the last command, (N, 3) the last applied move (rad/s^2)
    u_prev: np.ndarray
    v_prev: np.ndarray
    #: (N, 3) the rate-error integral (rad), (N,) the airspeed loop's integral (m)
    rate_integral: np.ndarray
    air_integral: np.ndarray


class MPCOut(NamedTuple):
    """What a RateMPC tick writes (allocated by the caller)."""

    throttle: np.ndarray
    air_integral: np.ndarray
    x_pred: np.ndarray
    #: (N, 3, n) the unconstrained plans and their rates, (N, 3) bool: the plan violates a bound
    plan_v: np.ndarray
    plan_rates: np.ndarray
    violated: np.ndarray
    #: (N, 3) the applied move v_0 + ki I (rad/s^2), (N, 4) the command, (N, 3) saturation
    v_cmd: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    #: (N, 3) the new rate-error integral (rad)
    rate_integral: np.ndarray

    @classmethod
    def empty(cls, n: int, horizon: int) -> MPCOut:
        e, b = np.empty, np.bool_
        plan = (n, 3, horizon)
        return cls(
            e(n),
            e(n),
            e((n, 12)),
            e(plan),
            e(plan),
            e((n, 3), b),
            e((n, 3)),
            e((n, 4)),
            e((n, 3), b),
            e((n, 3)),
        )


@kernel
def _mpc_command(ob: Onboard, gains: MPCGains, x, rates, v0, memory: MPCMemory, o: MPCOut) -> None:
    """The move applied after a plan: ``v = v_0 + ki I``, the inversion, the integral update.

    ``I += dt (r_k - omega_k)`` on the measured rates, held on an axis whose surface
    saturated (anti-windup).
    """
    on = gains.integral_on
    for i in range(x.shape[0]):
        for a in range(3):
            o.v_cmd[i, a] = v0[i, a] + gains.ki_rate[a] * memory.rate_integral[i, a] if on else v0[i, a]
    _invert_into(ob, o.x_pred, o.v_cmd, o.throttle, memory.u_prev, o.u, o.saturated)
    for i in range(x.shape[0]):
        for a in range(3):
            step = 0.0 if (o.saturated[i, a] or not on) else gains.dt_s * (rates[i, 0, a] - x[i, 9 + a])
            o.rate_integral[i, a] = memory.rate_integral[i, a] + step


@kernel
def mpc_command(onboard: Onboard, mpc: MPCGains, x, rates, v0, memory: MPCMemory, out: MPCOut) -> None:
    """:func:`_mpc_command` after a QP finished the plans (``v0`` (N, 3) their first moves) into ``out``."""
    _mpc_command(Onboard(*onboard), MPCGains(*mpc), x, rates, v0, MPCMemory(*memory), MPCOut(*out))


@kernel
def _plan_preview(mpc: MPCGains, rates: np.ndarray, xp: np.ndarray, v_prev: np.ndarray, o: MPCOut) -> bool:
    """The plans against the preview ``rates`` (N, H + 1, 3): columns r_{k+1+s} .. r_{k+n+s}, last held.

    True: some plan violates a bound.
    """
    n, last = mpc.gain.shape[1], rates.shape[1] - 1
    err, cols = np.empty(n), np.empty(n, dtype=np.int64)
    for c in range(n):
        cols[c] = min(c + 1 + mpc.ref_shift, last)
    for i in range(xp.shape[0]):
        for a in range(3):
            w0 = xp[i, 9 + a]
            for c in range(n):
                err[c] = rates[i, cols[c], a] - w0
            o.violated[i, a] = plan_axis(mpc, a, w0, err, v_prev[i, a], o.plan_v[i, a], o.plan_rates[i, a])
    return o.violated.any()


@kernel
def rate_mpc_tick(onboard: Onboard, air: AirspeedLoop, mpc: MPCGains, x, rates, vt_ref, memory, out) -> bool:
    """One RateMPC tick in the closed form into ``out`` (:class:`MPCOut`); False: a plan violates a bound.

    Throttle, prediction and plans are always written; the command only when no plan violates
    a bound (else the QP finishes the plans, then :func:`mpc_command`). ``rates`` (N, H + 1, 3) the
    rate reference with its preview (rad/s), ``vt_ref`` (N,) (m/s), ``memory`` (:class:`MPCMemory`).
    """
    ob, gains, mem, o = Onboard(*onboard), MPCGains(*mpc), MPCMemory(*memory), MPCOut(*out)
    _front(
        ob, AirspeedLoop(*air), x, vt_ref, mem.u_prev, mem.air_integral, o.throttle, o.air_integral, o.x_pred
    )
    if _plan_preview(gains, rates, o.x_pred, mem.v_prev, o):
        return False
    _mpc_command(ob, gains, x, rates, o.plan_v[:, :, 0], mem, o)
    return True
