"""Compiled kernels (numba) of the LOS guidance: :func:`~uav_jsbsim.guidance.los.los_command`,
:func:`~uav_jsbsim.guidance.los.coordinated_body_rates` and
:meth:`~uav_jsbsim.guidance.los.AltitudeHold.step`.

The numpy code in :mod:`uav_jsbsim.guidance.los` is the reference (eqs. 4-8 of
the paper, the coordinated turn of Beard & McLain 2012, ch. 9-10); the kernels
below redo it member by member with the same floating-point operations in the
same order, so that on this machine they give its very bits. Where numpy's
order is not the obvious one it is spelled out:

* ``np.einsum("ni,ni->n", a, b)`` on contiguous (N, 3) rows adds
  ``(a0 b0 + a2 b2) + a1 b1`` (its two-wide SIMD accumulator), see :func:`_einsum3`;
  einsum sums onto a zeroed output, so a sum is never -0;
* row norms (``np.linalg.norm(.., axis=1)``, ``norm_rows``) add in order
  ``(a0^2 + a1^2) + a2^2``;
* ``np.einsum("nji,nj->ni", R, w)`` adds ``(R0i w0 + R1i w1) + R2i w2``;
* the ``clip`` ufunc keeps ``x`` on a tie with scalar bounds (``x >= lo``) and
  takes the bound on a tie with array bounds (``x > lo``), which only differ in
  the sign of a zero (:func:`_clip_s`, :func:`_clip_a`); ``np.maximum`` takes
  the second argument on a tie (:func:`_maximum`). NaN propagates in all.

The wrappers (:func:`los_command_arrays`, :func:`coordinated_body_rates_fast`,
:func:`altitude_hold_step`) convert the inputs once (float64, C-contiguous)
and call one kernel; they return ``None`` for a call they do not support (the
caller then runs the numpy code): odd shapes that numpy would broadcast, and a
velocity whose rows are not contiguous (numpy's ``einsum`` adds in another order then).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uav_jsbsim import _jit_state
from uav_jsbsim._jit import kernel
from uav_jsbsim._jit_state import _velocity_row
from uav_jsbsim.model.atmosphere import G0_M_S2

__all__ = ["altitude_hold_step", "coordinated_body_rates_fast", "los_command_arrays"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: the modules whose kernels these compile in, and their digest (numba's cache watches only this file:
#: a change there must change the digest, which tests/test_jit_evaluate.py checks)
DEPENDENCIES = (_jit_state,)
DEPENDENCY_SHA256 = "2f395196b35a0777"

_EMPTY_1 = np.empty(0)
_EMPTY_3 = np.empty((0, 3))

# layout of the parameter vector handed to the kernels (built once per LOSParams)
_K_N, _MAX_BANK, _K_PHI, _K_GAMMA, _MAX_CLIMB, _LIM_P, _LIM_Q, _LIM_R, _MIN_SPEED, _COORDINATED = range(10)
# rows of the kernel's output buffers
_RATES, _N_NED, _OMEGA = range(3)
_AIRSPEED, _EPS, _DISTANCE, _CHI_ERR, _PSI_DOT, _GAMMA, _GAMMA_DOT, _PHI_CMD = range(8)
_N_SCALARS = 8


# --- scalar helpers: numpy's semantics, one element ---------------------------------------------


@kernel
def _clip_s(x: float, lo: float, hi: float) -> float:
    """``clip`` ufunc with scalar bounds (a tie keeps ``x``; NaN in any argument gives NaN)."""
    if x != x:
        return x
    y = x if x >= lo else lo
    if y != y:
        return y
    return y if y <= hi else hi


@kernel
def _clip_a(x: float, lo: float, hi: float) -> float:
    """``clip`` ufunc with array bounds (a tie takes the bound; NaN in any argument gives NaN)."""
    if x != x:
        return x
    y = x if x > lo else lo
    if y != y:
        return y
    return y if y < hi else hi


@kernel
def _maximum(a: float, b: float) -> float:
    """``np.maximum(a, b)`` (NaN propagates; a tie gives ``b``)."""
    if a != a:
        return a
    return a if a > b else b


@kernel
def _einsum3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``np.einsum("ni,ni->n")`` of one contiguous row of three: ``(a0 b0 + a2 b2) + a1 b1``.

    einsum accumulates onto a zeroed output: ``+ 0.0`` turns a -0 sum into +0 as that does.
    """
    return ((a0 * b0 + a2 * b2) + a1 * b1) + 0.0


@kernel
def _norm3(a0: float, a1: float, a2: float) -> float:
    """Row norm as numpy reduces it: ``sqrt((a0^2 + a1^2) + a2^2)``."""
    return math.sqrt((a0 * a0 + a1 * a1) + a2 * a2)


@kernel
def _wrap_pi(a: float) -> float:
    """:func:`uav_jsbsim.angles.wrap_pi` of one angle (rad): ``pi - mod(pi - a, 2 pi)`` outside (-pi, pi]."""
    if a > -_PI and a <= _PI:
        return a
    num = _PI - a
    # np.mod (npy_divmod): fmod, then shifted into the sign of the divisor; a zero remainder is +0
    mod = np.fmod(num, _TWO_PI)  # exact (frem), as C fmod
    if mod != 0.0:
        if (_TWO_PI < 0.0) != (mod < 0.0):
            mod += _TWO_PI
    elif mod == 0.0:
        mod = 0.0
    wrapped = _PI - mod
    if wrapped <= -_PI:
        return _PI
    return wrapped


@kernel
def _velocity_ned(x: np.ndarray, i: int, out: np.ndarray) -> None:
    """:func:`uav_jsbsim.state.velocity_ned_m_s` of member ``i`` into ``out[i]`` (m/s)."""
    out[i, 0], out[i, 1], out[i, 2] = _velocity_row(x[i, 3], x[i, 4], x[i, 5], x[i, 6], x[i, 7], x[i, 8])


# --- coordinated turn ----------------------------------------------------------------------------


@kernel
def _coordinated_row(
    x: np.ndarray,
    i: int,
    v_air: np.ndarray,
    psi_dot_c: float,
    gamma_dot_c: float,
    prm: np.ndarray,
    rates: np.ndarray,
    phi_cmd: np.ndarray,
) -> None:
    """One member of ``coordinated_body_rates``: ``rates[i]`` (rad/s) and ``phi_cmd[i]`` (rad)."""
    g = G0_M_S2
    max_bank = prm[_MAX_BANK]
    k_g, g_max = prm[_K_GAMMA], prm[_MAX_CLIMB]
    vt = _maximum(x[i, 3], prm[_MIN_SPEED])
    phi, theta = x[i, 6], x[i, 7]
    gamma = math.atan2(-v_air[i, 2], math.hypot(v_air[i, 0], v_air[i, 1]))
    # flight-path-rate limiter: gamma does not pass +-gamma_max
    gamma_dot = _clip_a(gamma_dot_c, k_g * (-g_max - gamma), k_g * (g_max - gamma))
    phi_c = _clip_s(math.atan(vt * psi_dot_c / g), -max_bank, max_bank)
    # turn rate of the present bank (coordinated, level lift), bank clipped for upsets
    psi_dot = g * math.tan(_clip_s(phi, -max_bank, max_bank)) / vt
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    rates[i, 0] = _clip_a(prm[_K_PHI] * (phi_c - phi) - psi_dot * st, -prm[_LIM_P], prm[_LIM_P])
    rates[i, 1] = _clip_a(psi_dot * sf * ct + gamma_dot * cf, -prm[_LIM_Q], prm[_LIM_Q])
    rates[i, 2] = _clip_a(psi_dot * cf * ct - gamma_dot * sf, -prm[_LIM_R], prm[_LIM_R])
    phi_cmd[i] = phi_c


@kernel
def _coordinated_kernel(
    x: np.ndarray, psi_dot_c: np.ndarray, gamma_dot_c: np.ndarray, v_air_in: np.ndarray, prm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``coordinated_body_rates`` for all members; ``v_air_in`` with 0 rows: computed from ``x``."""
    n = x.shape[0]
    v_air = v_air_in
    if v_air_in.shape[0] != n:
        v_air = np.empty((n, 3))
        for i in range(n):
            _velocity_ned(x, i, v_air)
    rates = np.empty((n, 3))
    phi_cmd = np.empty(n)
    for i in range(n):
        _coordinated_row(x, i, v_air, psi_dot_c[i], gamma_dot_c[i], prm, rates, phi_cmd)
    return rates, phi_cmd


# --- LOS command ---------------------------------------------------------------------------------


@kernel
def _los_kernel(
    x: np.ndarray,
    wp: np.ndarray,
    v_air_in: np.ndarray,
    v_ground: np.ndarray,
    gamma_cmd: np.ndarray,
    airspeed: np.ndarray,
    prm: np.ndarray,
    full: bool,
):
    """``los_command`` for all members (see its docstring; eqs. 4-8 of the paper).

    Optional inputs are passed with 0 rows when absent: ``v_air_in`` (computed
    from ``x``), ``v_ground`` (still air: the air velocity), ``gamma_cmd`` (the
    waypoint elevation), ``airspeed`` (hold each member's present airspeed).
    Returns ``(vectors (3, N, 3), scalars (8, N), valid (N,))`` holding the
    fields of ``LOSCommand`` (rows named by ``_RATES`` ..., ``_AIRSPEED`` ...);
    ``rates`` and ``phi_cmd`` are not filled in the coordinated form with
    ``full`` False.
    """
    n = x.shape[0]
    k_n, k_g, g_max = prm[_K_N], prm[_K_GAMMA], prm[_MAX_CLIMB]
    coordinated = prm[_COORDINATED] != 0.0
    v_air = v_air_in
    if v_air_in.shape[0] != n:
        v_air = np.empty((n, 3))
        for i in range(n):
            _velocity_ned(x, i, v_air)
    v_ned = v_ground if v_ground.shape[0] == n else v_air
    has_gamma_cmd = gamma_cmd.shape[0] == n
    # three buffers, not twelve arrays: returning an array from a kernel costs ~0.5 us
    vectors = np.empty((3, n, 3))  # rates, n, omega: each vectors[j] is a C-contiguous (N, 3)
    scalars = np.empty((_N_SCALARS, n))  # each row a C-contiguous (N,)
    valid_out = np.empty(n, dtype=np.bool_)
    rates, n_out, omega_out = vectors[_RATES], vectors[_N_NED], vectors[_OMEGA]
    v_ref, eps_out, distance = scalars[_AIRSPEED], scalars[_EPS], scalars[_DISTANCE]
    chi_err_out, psi_dot_out = scalars[_CHI_ERR], scalars[_PSI_DOT]
    gamma_c_out, gamma_dot_out, phi_cmd = scalars[_GAMMA], scalars[_GAMMA_DOT], scalars[_PHI_CMD]
    psi_dot_max_num = G0_M_S2 * math.tan(prm[_MAX_BANK])
    for i in range(n):
        valid = (math.isfinite(wp[i, 0]) and math.isfinite(wp[i, 1])) and math.isfinite(wp[i, 2])
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        if valid:
            wx, wy, wz = wp[i, 0], wp[i, 1], wp[i, 2]
        else:
            wx, wy, wz = px, py, pz
        v0, v1, v2 = v_ned[i, 0], v_ned[i, 1], v_ned[i, 2]

        # los_geometry: eqs. (4), (6), (7)
        l0, l1, l2 = px - wx, py - wy, pz - wz
        c0 = l1 * v2 - l2 * v1
        c1 = l2 * v0 - l0 * v2
        c2 = l0 * v1 - l1 * v0
        c_norm = _norm3(c0, c1, c2)
        along = -_einsum3(l0, l1, l2, v0, v1, v2)
        eps = math.atan2(c_norm, along)
        los_norm = _norm3(l0, l1, l2)
        scale = los_norm * _norm3(v0, v1, v2)
        ok = c_norm > 1e-9 * scale
        n0 = n1 = n2 = 0.0
        if ok:
            n0, n1, n2 = c0 / c_norm, c1 / c_norm, c2 / c_norm
        elif along < 0.0 and scale > 0.0:
            # waypoint dead behind: the down axis made orthogonal to V (east for a vertical V)
            v_norm = _norm3(v0, v1, v2)
            h0, h1, h2 = v0 / v_norm, v1 / v_norm, v2 / v_norm
            a0, a1, a2 = 0.0, 0.0, 1.0
            if abs(h2) > 0.999:
                a0, a1, a2 = 0.0, 1.0, 0.0
            dot = _einsum3(a0, a1, a2, h0, h1, h2)
            a0 -= dot * h0
            a1 -= dot * h1
            a2 -= dot * h2
            a_norm = _norm3(a0, a1, a2)
            n0, n1, n2 = a0 / a_norm, a1 / a_norm, a2 / a_norm
            eps = _PI
        else:
            eps = 0.0
        k_eps = k_n * eps
        o0, o1, o2 = k_eps * n0, k_eps * n1, k_eps * n2  # eq. (8), in NED
        vt = _maximum(x[i, 3], prm[_MIN_SPEED])
        # course_and_flight_path of v_ned
        chi = math.atan2(v1, v0)
        gamma = math.atan2(-v2, math.hypot(v0, v1))

        t0, t1, t2 = wx - px, wy - py, wz - pz
        horiz_m = math.hypot(t0, t1)
        # waypoint straight above/below: no defined bearing, no heading command
        chi_err = _wrap_pi(math.atan2(t1, t0) - chi) if horiz_m > 1e-6 else 0.0
        if has_gamma_cmd:
            gamma_c = gamma_cmd[i]
        elif valid:
            gamma_c = math.atan2(-t2, horiz_m)
        else:
            gamma_c = 0.0
        gamma_c = _clip_s(gamma_c, -g_max, g_max)

        if coordinated:
            psi_dot_max = psi_dot_max_num / vt
            psi_dot_c = _clip_a(k_n * chi_err, -psi_dot_max, psi_dot_max) if valid else 0.0
            gamma_dot_c = k_g * (gamma_c - gamma)
            if full:
                _coordinated_row(x, i, v_air, psi_dot_c, gamma_dot_c, prm, rates, phi_cmd)
        else:
            # frame of the velocity: right (horizontal) and "down" (V x right) axes
            r0, r1, r2 = -math.sin(chi), math.cos(chi), 0.0
            v_div = _maximum(_norm3(v0, v1, v2), 1e-12)
            h0, h1, h2 = v0 / v_div, v1 / v_div, v2 / v_div
            d0 = h1 * r2 - h2 * r1
            d1 = h2 * r0 - h0 * r2
            d2 = h0 * r1 - h1 * r0
            w0, w1, w2 = o0, o1, o2
            if has_gamma_cmd:
                gd = k_g * (gamma_c - gamma)
                corr = gd - _einsum3(w0, w1, w2, r0, r1, r2)
                w0 = w0 + corr * r0
                w1 = w1 + corr * r1
                w2 = w2 + corr * r2
            if not valid:
                w0 = w1 = w2 = 0.0
            phi, theta, psi = x[i, 6], x[i, 7], x[i, 8]
            cf, sf = math.cos(phi), math.sin(phi)
            ct, st = math.cos(theta), math.sin(theta)
            cp, sp = math.cos(psi), math.sin(psi)
            # body rates = R_b2n^T omega (dcm_elements, einsum "nji,nj->ni": in order, onto a zero)
            b0 = ((ct * cp * w0 + ct * sp * w1) + -st * w2) + 0.0
            b1 = (((sf * st * cp - cf * sp) * w0 + (sf * st * sp + cf * cp) * w1) + sf * ct * w2) + 0.0
            b2 = (((cf * st * cp + sf * sp) * w0 + (cf * st * sp - sf * cp) * w1) + cf * ct * w2) + 0.0
            rates[i, 0] = _clip_a(b0, -prm[_LIM_P], prm[_LIM_P])
            rates[i, 1] = _clip_a(b1, -prm[_LIM_Q], prm[_LIM_Q])
            rates[i, 2] = _clip_a(b2, -prm[_LIM_R], prm[_LIM_R])
            psi_dot_c = _einsum3(w0, w1, w2, d0, d1, d2) / _maximum(math.cos(gamma), 1e-3)
            gamma_dot_c = _einsum3(w0, w1, w2, r0, r1, r2)
            phi_cmd[i] = np.nan

        v_ref[i] = airspeed[i] if airspeed.shape[0] == n else x[i, 3]
        if valid:
            eps_out[i] = eps
            n_out[i, 0], n_out[i, 1], n_out[i, 2] = n0, n1, n2
            omega_out[i, 0], omega_out[i, 1], omega_out[i, 2] = o0, o1, o2
            distance[i] = los_norm
            chi_err_out[i] = chi_err
        else:
            eps_out[i] = 0.0
            n_out[i, 0] = n_out[i, 1] = n_out[i, 2] = 0.0
            omega_out[i, 0] = omega_out[i, 1] = omega_out[i, 2] = 0.0
            distance[i] = np.nan
            chi_err_out[i] = 0.0
        psi_dot_out[i] = psi_dot_c
        gamma_c_out[i] = gamma_c
        gamma_dot_out[i] = gamma_dot_c
        valid_out[i] = valid
    return vectors, scalars, valid_out


# --- altitude hold -------------------------------------------------------------------------------


@kernel
def _sign(a: float) -> float:
    """``np.sign`` of one float (NaN for NaN)."""
    if a > 0.0:
        return 1.0
    if a < 0.0:
        return -1.0
    if a == 0.0:
        return 0.0
    return a


@kernel
def _altitude_hold_kernel(
    dt_s: float,
    z: np.ndarray,
    z_ref: np.ndarray,
    integral: np.ndarray,
    kp: float,
    ki: float,
    g_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``AltitudeHold.step``: the new integrators (m s) and gamma_c (rad), one PI per member."""
    n = z.shape[0]
    new_integral = np.empty(n)
    gamma = np.empty(n)
    for i in range(n):
        err = z[i] - z_ref[i] if math.isfinite(z_ref[i]) else 0.0
        integ = integral[i]
        unsat = kp * err + ki * (integ + err * dt_s)
        # anti-windup: freeze while saturated in the direction of the error
        winding = abs(unsat) > g_max and _sign(unsat) == _sign(err)
        integ = integ if winding else integ + err * dt_s
        new_integral[i] = integ
        gamma[i] = _clip_s(kp * err + ki * integ, -g_max, g_max)
    return new_integral, gamma


# --- wrappers ------------------------------------------------------------------------------------

# parameter vectors by LOSParams (frozen dataclass: the values cannot change under an identity)
_PARAMS: dict[int, tuple[Any, np.ndarray]] = {}


def _param_vector(p: Any) -> np.ndarray:
    """The kernels' parameter vector of a :class:`~uav_jsbsim.guidance.los.LOSParams`, built once."""
    entry = _PARAMS.get(id(p))
    if entry is not None and entry[0] is p:
        return entry[1]
    lim = p.rate_limit_rad_s
    vec = np.array(
        [
            p.k_n_1_s,
            p.max_bank_rad,
            p.k_phi_1_s,
            p.k_gamma_1_s,
            p.max_climb_rad,
            lim[0],
            lim[1],
            lim[2],
            p.min_speed_m_s,
            1.0 if p.coordinated else 0.0,
        ],
        dtype=np.float64,
    )
    if len(_PARAMS) > 256:  # parameter sets of a long campaign process: do not grow without bound
        _PARAMS.clear()
    _PARAMS[id(p)] = (p, vec)  # the entry holds p: its id is not reused while cached
    return vec


_F8 = np.dtype(np.float64)


def _contiguous(a: np.ndarray) -> np.ndarray:
    """``a`` (float64) as a C-contiguous array, without a copy when it is one already."""
    return a if a.flags.c_contiguous else np.ascontiguousarray(a)


def _rows3(a: Any, n: int, *, summed: bool) -> np.ndarray | None:
    """``a`` as float64 C-contiguous (n, 3), or None when the kernel cannot stand in for numpy.

    None: not of that shape (numpy would broadcast or raise), or, with
    ``summed`` (numpy's ``einsum`` sums its rows), rows that are not contiguous:
    einsum adds their components in another order.
    """
    # `is` first (cheap); arrays numba allocated carry an equal dtype object that is not the singleton
    arr = (
        a if type(a) is np.ndarray and (a.dtype is _F8 or a.dtype == _F8) else np.asarray(a, dtype=np.float64)
    )
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.shape != (n, 3) or (summed and arr.strides[1] != 8):
        return None
    return _contiguous(arr)


def _vector(value: Any, n: int) -> np.ndarray:
    """``np.broadcast_to(value, (n,))`` as a float64 C-contiguous array (raises like numpy)."""
    if type(value) is np.ndarray and (value.dtype is _F8 or value.dtype == _F8) and value.shape == (n,):
        return _contiguous(value)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)))


def los_command_arrays(
    x: np.ndarray,
    wp: np.ndarray,
    params: Any,
    gamma_cmd_rad: Any,
    airspeed_m_s: Any,
    v_ground_ned_m_s: Any,
    v_air_ned_m_s: np.ndarray | None,
    full: bool,
) -> tuple | None:
    """The fields of ``LOSCommand`` (in order) from the kernel, or None if the call is not supported.

    ``x`` (N, 12) and ``wp`` (N, 3) are already checked by the caller; units and
    meanings as in :func:`uav_jsbsim.guidance.los.los_command`. The arrays are
    disjoint C-contiguous views of three fresh buffers (one kernel call returns
    three arrays instead of twelve).
    """
    n = x.shape[0]
    v_air = v_ground = _EMPTY_3
    if v_air_ned_m_s is not None:
        # the geometry sums the rows of the velocity it steers: the air velocity in still air
        v_air = _rows3(v_air_ned_m_s, n, summed=v_ground_ned_m_s is None)
        if v_air is None:
            return None
    if v_ground_ned_m_s is not None:
        v_ground = _rows3(v_ground_ned_m_s, n, summed=True)
        if v_ground is None:
            return None
    gamma_cmd = _EMPTY_1 if gamma_cmd_rad is None else _vector(gamma_cmd_rad, n)
    airspeed = _EMPTY_1 if airspeed_m_s is None else _vector(airspeed_m_s, n)
    vectors, scalars, valid = _los_kernel(
        _contiguous(x),
        _contiguous(wp),
        v_air,
        v_ground,
        gamma_cmd,
        airspeed,
        _param_vector(params),
        bool(full),
    )
    return los_fields(vectors, scalars, valid, params.coordinated and not full)


def los_fields(vectors: np.ndarray, scalars: np.ndarray, valid: np.ndarray, no_rates: bool) -> tuple:
    """The fields of ``LOSCommand`` (in order) from the buffers of :func:`_los_kernel`."""
    return (
        None if no_rates else vectors[_RATES],
        scalars[_AIRSPEED],
        scalars[_EPS],
        vectors[_N_NED],
        vectors[_OMEGA],
        scalars[_DISTANCE],
        scalars[_CHI_ERR],
        scalars[_PSI_DOT],
        scalars[_GAMMA],
        scalars[_GAMMA_DOT],
        None if no_rates else scalars[_PHI_CMD],
        valid,
    )


def coordinated_body_rates_fast(
    x: np.ndarray,
    psi_dot_cmd_rad_s: Any,
    gamma_dot_cmd_rad_s: Any,
    params: Any,
    v_air_ned_m_s: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(rates (N, 3) rad/s, phi_cmd (N,) rad)`` from the kernel, or None if not supported.

    ``x`` is the caller's (N, 12) view; see
    :func:`uav_jsbsim.guidance.los.coordinated_body_rates`.
    """
    n = x.shape[0]
    v_air = _EMPTY_3
    if v_air_ned_m_s is not None:
        v_air = _rows3(v_air_ned_m_s, n, summed=False)
        if v_air is None:
            return None
    return _coordinated_kernel(
        _contiguous(x),
        _vector(psi_dot_cmd_rad_s, n),
        _vector(gamma_dot_cmd_rad_s, n),
        v_air,
        _param_vector(params),
    )


def altitude_hold_step(
    params: Any, integral_m_s: np.ndarray, dt_s: float, z_m: Any, z_ref_m: Any
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(new integrators (N,) m s, gamma_c (N,) rad)`` from the kernel, or None if not supported.

    See :meth:`uav_jsbsim.guidance.los.AltitudeHold.step`.
    """
    z = np.asarray(z_m, dtype=np.float64)
    if (
        z.ndim != 1
        or type(integral_m_s) is not np.ndarray
        or integral_m_s.shape != z.shape
        or integral_m_s.dtype != _F8
    ):
        return None
    n = z.shape[0]
    return _altitude_hold_kernel(
        float(dt_s),
        _contiguous(z),
        _vector(z_ref_m, n),
        _contiguous(integral_m_s),
        float(params.kp_alt_rad_m),
        float(params.ki_alt_rad_m_s),
        float(params.max_climb_rad),
    )
