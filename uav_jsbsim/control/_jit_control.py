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
    "MPCGains",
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
    n = vt_m_s.shape[0]
    thr, integral_new = np.empty(n), np.empty(n)
    for i in range(n):
        thr[i], integral_new[i] = airspeed_pi(air, i, vt_m_s[i], vt_ref_m_s[i], integral_m[i])
    return thr, integral_new


@kernel
def predict_row(onboard: Onboard, i: int, x: np.ndarray, u_prev: np.ndarray, out: np.ndarray) -> None:
    """``out = x + delay f(x, u_prev)``: member ``i`` one Euler step ahead under the last command."""
    if onboard.delay_s <= 0.0:
        out[:] = x
        return
    xdot = np.empty(12)
    derivatives_row(onboard.consts[i], x, u_prev, onboard.env, onboard.layers, xdot)
    for j in range(12):
        out[j] = x[j] + onboard.delay_s * xdot[j]


@kernel
def solve3(g: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """``out = g^-1 rhs`` for a 3x3 ``g`` by Cramer's rule; False (``out`` unset) where ``g`` is singular.

    ``g^-1 = adj(g) / det(g)``, ``adj(g)[j, i]`` the cofactor of ``g[i, j]``.
    """
    cof = np.empty((3, 3))
    for r in range(3):
        r1, r2 = (r + 1) % 3, (r + 2) % 3  # cyclic order carries the cofactor's sign
        for c in range(3):
            c1, c2 = (c + 1) % 3, (c + 2) % 3
            cof[r, c] = g[r1, c1] * g[r2, c2] - g[r1, c2] * g[r2, c1]
    det = g[0, 0] * cof[0, 0] + g[0, 1] * cof[0, 1] + g[0, 2] * cof[0, 2]
    scale = 0.0
    for r in range(3):
        for c in range(3):
            scale = max(scale, abs(g[r, c]))
    if not abs(det) > SINGULAR_RTOL * scale * scale * scale:  # also NaN and inf entries
        return False
    for j in range(3):
        out[j] = (cof[0, j] * rhs[0] + cof[1, j] * rhs[1] + cof[2, j] * rhs[2]) / det
    return math.isfinite(out[0] + out[1] + out[2])


@kernel
def invert_row(onboard: Onboard, i: int, xp: np.ndarray, v: np.ndarray, throttle: float, u: np.ndarray):
    """Dynamic inversion of member ``i`` into ``u`` (4,): ``delta = G^-1 (v - F)``, clipped; returns sat.

    ``omega_dot = F(x, throttle) + G(x) delta`` exactly (the moments are linear in the
    deflections), with ``F`` the accelerations at zero deflection and column j of ``G`` the
    effect of a unit deflection j. ``u[:3]`` holds the last deflections on entry: a singular
    ``G`` (no control power, a NaN state) keeps them, flagged saturated. ``u[3] = throttle``.
    """
    w4 = np.empty((4, 3))
    basis_row(onboard.consts[i], xp, throttle, density(onboard.env[0] - xp[2], onboard.layers), w4)
    g, rhs, delta = np.empty((3, 3)), np.empty(3), np.empty(3)
    for r in range(3):
        for j in range(3):
            g[r, j] = w4[1 + j, r] - w4[0, r]
        rhs[r] = v[r] - w4[0, r]
    sat = np.ones(3, dtype=np.bool_)
    u[3] = throttle
    if solve3(g, rhs, delta):
        for j in range(3):
            u[j] = clip(delta[j], onboard.consts[i, U_LO0 + j], onboard.consts[i, U_HI0 + j])
            sat[j] = u[j] != delta[j]
    return sat


@kernel
def invert_rows(onboard: Onboard, xp: np.ndarray, v: np.ndarray, throttle: np.ndarray, u_hold: np.ndarray):
    """:func:`invert_row` of every member: ``(u (N, 4), saturated (N, 3))``; ``u_hold`` (N, >= 3) held."""
    n = xp.shape[0]
    u, sat = np.empty((n, 4)), np.empty((n, 3), dtype=np.bool_)
    for i in range(n):
        u[i, :3] = u_hold[i, :3]
        sat[i] = invert_row(onboard, i, xp[i], v[i], throttle[i], u[i])
    return u, sat


@kernel
def _front(onboard: Onboard, air: AirspeedLoop, x: np.ndarray, vt_ref: np.ndarray, u_prev, air_integral):
    """Airspeed PI and latency prediction of every member: ``(throttle, integral, x_pred)``."""
    n = x.shape[0]
    thr, integral_new, xp = np.empty(n), np.empty(n), np.empty((n, 12))
    for i in range(n):
        thr[i], integral_new[i] = airspeed_pi(air, i, x[i, 3], vt_ref[i], air_integral[i])
        predict_row(onboard, i, x[i], u_prev[i], xp[i])
    return thr, integral_new, xp


@kernel
def rate_di_tick(
    onboard: Onboard,
    air: AirspeedLoop,
    k_rate: np.ndarray,
    x: np.ndarray,
    omega_ref: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    air_integral: np.ndarray,
):
    """One RateDI tick: throttle, prediction, ``v = K_omega (omega_ref - omega_pred)``, inversion.

    Returns ``(throttle (N,), airspeed integral (N,), x_pred (N, 12), v (N, 3), saturated (N, 3), u (N, 4))``.
    """
    thr, integral_new, xp = _front(onboard, air, x, vt_ref, u_prev, air_integral)
    v = np.empty((x.shape[0], 3))
    for i in range(x.shape[0]):
        for a in range(3):
            v[i, a] = k_rate[a] * (omega_ref[i, a] - xp[i, 9 + a])
    u, sat = invert_rows(onboard, xp, v, thr, u_prev)
    return thr, integral_new, xp, v, sat, u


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


@kernel
def mpc_command(onboard: Onboard, mpc: MPCGains, x, rates, xp, thr, v0, rate_integral, u_prev):
    """The move applied after a plan: ``v = v_0 + ki I``, the inversion, the integral update.

    ``I += dt (r_k - omega_k)`` on the measured rates, held on an axis whose surface
    saturated (anti-windup). Returns ``(v_cmd (N, 3), u (N, 4), saturated (N, 3), I (N, 3))``.
    """
    n = x.shape[0]
    v_cmd, integral_new = np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        for a in range(3):
            v_cmd[i, a] = v0[i, a] + mpc.ki_rate[a] * rate_integral[i, a] if mpc.integral_on else v0[i, a]
    u, sat = invert_rows(onboard, xp, v_cmd, thr, u_prev)
    for i in range(n):
        for a in range(3):
            step = 0.0 if (sat[i, a] or not mpc.integral_on) else mpc.dt_s * (rates[i, 0, a] - x[i, 9 + a])
            integral_new[i, a] = rate_integral[i, a] + step
    return v_cmd, u, sat, integral_new


@kernel
def _plan_preview(mpc: MPCGains, rates: np.ndarray, xp: np.ndarray, v_prev: np.ndarray):
    """The plans against the preview ``rates`` (N, H + 1, 3): columns r_{k+1+s} .. r_{k+n+s}, last held."""
    nm, n, last = xp.shape[0], mpc.gain.shape[1], rates.shape[1] - 1
    plan_v, plan_rates = np.empty((nm, 3, n)), np.empty((nm, 3, n))
    violated = np.empty((nm, 3), dtype=np.bool_)
    err = np.empty(n)
    for i in range(nm):
        for a in range(3):
            w0 = xp[i, 9 + a]
            for c in range(n):
                err[c] = rates[i, min(c + 1 + mpc.ref_shift, last), a] - w0
            violated[i, a] = plan_axis(mpc, a, w0, err, v_prev[i, a], plan_v[i, a], plan_rates[i, a])
    return plan_v, plan_rates, violated


@kernel
def rate_mpc_tick(
    onboard: Onboard,
    air: AirspeedLoop,
    mpc: MPCGains,
    x: np.ndarray,
    rates: np.ndarray,
    vt_ref: np.ndarray,
    u_prev: np.ndarray,
    v_prev: np.ndarray,
    rate_integral: np.ndarray,
    air_integral: np.ndarray,
):
    """One RateMPC tick in the closed form: throttle, prediction, plans and, if no plan violates, the command.

    Returns ``(done, throttle, airspeed integral, x_pred, plan_v, plan_rates, violated, v_cmd, u,
    saturated, rate integral)``; with ``done`` False (a plan violates a bound: the QP finishes it,
    then :func:`mpc_command`) the last four are empty.
    """
    thr, integral_new, xp = _front(onboard, air, x, vt_ref, u_prev, air_integral)
    plan_v, plan_rates, violated = _plan_preview(mpc, rates, xp, v_prev)
    if violated.any():
        e3 = np.empty((0, 3))
        return False, thr, integral_new, xp, plan_v, plan_rates, violated, e3, np.empty((0, 4)), violated, e3
    v_cmd, u, sat, integral_rate = mpc_command(
        onboard, mpc, x, rates, xp, thr, plan_v[:, :, 0], rate_integral, u_prev
    )
    return True, thr, integral_new, xp, plan_v, plan_rates, violated, v_cmd, u, sat, integral_rate
