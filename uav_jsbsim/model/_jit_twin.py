"""Compiled kernels of the twin's equations for the onboard model: one member's rows on floats.

The controllers' latency prediction (one Euler step of :func:`~uav_jsbsim.model.twin.derivatives`
in still air) and their inversion (the angular-acceleration basis of
:func:`~uav_jsbsim.model.twin.angular_acceleration_basis`) evaluate the twin's private
row functions (``_derivatives``, ``_moment_parts``, ``_aero``, ``_propeller``,
``_stall_sigma``, ``_rate_dynamics``) and the atmosphere's single-layer formulas
(:meth:`~uav_jsbsim.model.atmosphere.StandardAtmosphere.density_floats`). The functions
here are those formulas again, member by member, with every sum and product associated
as the Python code writes it (left to right; ``x * x`` for squares), so that a kernel
gives the bits of the float and array rows (``tests/test_jit_control.py``). The
equations are the paper's wind-frame force and Stevens & Lewis moment equations, with
Beard & McLain's aerodynamics and propeller model (see :mod:`uav_jsbsim.model.twin`).

Every number comes in a float64 "constants row" per member (:func:`constants_rows`, the
twin's array-flavour numbers, so per-member parameter arrays work too), the environment
as ``[h_ref_m, planet_radius_m, gm_m3_s2]`` (:func:`environment_row`) and the
atmosphere as its layer table (:func:`layer_table`).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim._jit import kernel
from uav_jsbsim.model import twin
from uav_jsbsim.model.atmosphere import EARTH_RADIUS_1976_M, StandardAtmosphere
from uav_jsbsim.model.params import AircraftParams

__all__ = [
    "CONSTANT_NAMES",
    "basis_row",
    "basis_rows",
    "constants_rows",
    "density",
    "derivatives_air_row",
    "derivatives_row",
    "derivatives_rows",
    "environment_row",
    "layer_table",
    "shift_air_row",
    "supports",
]

#: The order of a constants row (names of the twin's ``_Constants``, then the command limits).
CONSTANT_NAMES = (
    "mass_kg", "S_m2", "b_m", "c_m", "D_m",
    "V_max_V", "KQ_N_m_A", "R_ohm", "C_Q0", "C_Q1", "C_Q2", "C_T0", "C_T1", "C_T2",
    "d3", "d4", "d5", "kq_kv_r", "kq_i0",
    "M_stall", "neg_m_stall", "alpha0_stall_rad", "induced_drag",
    "CL0", "CL_alpha", "CL_q", "CL_de", "CD_p", "CD_q", "CD_de",
    "CY0", "CY_beta", "CY_p", "CY_r", "CY_da", "CY_dr",
    "Cl0", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cl_dr",
    "Cm0", "Cm_alpha", "Cm_q", "Cm_de",
    "Cn0", "Cn_beta", "Cn_p", "Cn_r", "Cn_da", "Cn_dr",
    "c1", "c2", "c3", "c4", "c5", "c6", "c7", "c8", "c9",
    "u_lo0", "u_lo1", "u_lo2", "u_lo3", "u_hi0", "u_hi1", "u_hi2", "u_hi3",
)  # fmt: skip
# Their indices (module-level ints: numba compiles them in as constants).
(
    MASS, S_M2, B_M, C_M, D_M,
    V_MAX, KQ, R_OHM, C_Q0, C_Q1, C_Q2, C_T0, C_T1, C_T2,
    D3, D4, D5, KQ_KV_R, KQ_I0,
    M_STALL, NEG_M_STALL, ALPHA0_STALL, INDUCED_DRAG,
    CL0, CL_ALPHA, CL_Q, CL_DE, CD_P, CD_Q, CD_DE,
    CY0, CY_BETA, CY_P, CY_R, CY_DA, CY_DR,
    CL0_ROLL, CL_BETA, CL_P, CL_R, CL_DA, CL_DR,
    CM0, CM_ALPHA, CM_Q, CM_DE,
    CN0, CN_BETA, CN_P, CN_R, CN_DA, CN_DR,
    C1, C2, C3, C4, C5, C6, C7, C8, C9,
    U_LO0, U_LO1, U_LO2, U_LO3, U_HI0, U_HI1, U_HI2, U_HI3,
) = range(len(CONSTANT_NAMES))  # fmt: skip
N_CONSTANTS = len(CONSTANT_NAMES)

# The twin's literals (its _Constants.two_pi, two_pi_sq).
_TWO_PI = twin.TWO_PI
_TWO_PI_SQ = twin.TWO_PI**2
_R_1976 = EARTH_RADIUS_1976_M


def constants_rows(params: AircraftParams, n_members: int) -> np.ndarray | None:
    """(N, :data:`N_CONSTANTS`) float64 constants of ``params`` per member; None if they do not fit N.

    The numbers are the twin's array flavour (``twin._flavours(params)[0]``): scalars
    are repeated on every row, per-member ``(N,)`` parameter arrays fill their column.
    """
    k = twin._flavours(params)[0]
    rows = np.empty((n_members, N_CONSTANTS))
    for j, name in enumerate(CONSTANT_NAMES[:-8]):
        value = np.asarray(getattr(k, name), dtype=float)
        if value.ndim > 1 or (value.ndim == 1 and value.shape[0] != n_members):
            return None
        rows[:, j] = value
    rows[:, U_LO0 : U_LO3 + 1] = k.u_lo
    rows[:, U_HI0 : U_HI3 + 1] = k.u_hi
    return rows


def supports(env: object) -> bool:
    """Whether the kernels compute exactly what ``env`` does (the stock environment and atmosphere)."""
    return type(env) is twin.Environment and type(getattr(env, "atmosphere", None)) is StandardAtmosphere


def environment_row(env: twin.Environment) -> np.ndarray:
    """``[h_ref_m, planet_radius_m, gm_m3_s2]`` of ``env`` (altitude and gravity of the twin)."""
    return np.array([env.h_ref_m, env.planet_radius_m, env.gm_m3_s2], dtype=float)


def layer_table(atmosphere: StandardAtmosphere) -> np.ndarray:
    """(8, 10) per-layer numbers of the single-layer formulas, as ``density_floats`` reads them.

    Columns: h_base, T_std, lapse, T_base, p_base, exponent, R T_base, dT, -g0, R.
    """
    return np.array(atmosphere._layers_float, dtype=float)


# --- the kernels: one member at a time ----------------------------------------------------------


@kernel
def density(h_m: float, layers: np.ndarray) -> float:
    """Air density (kg/m^3) at geometric altitude ``h_m`` (StandardAtmosphere.density_floats, one member)."""
    hg = h_m * _R_1976 / (_R_1976 + h_m)
    # bisect_right(h_base, hg) - 1, at least 0 (below MSL: the first layer); NaN ends up NaN anyway
    i = 0
    while i < 7 and hg >= layers[i + 1, 0]:
        i += 1
    h_b = layers[i, 0]
    t_std = layers[i, 1]
    lapse = layers[i, 2]
    t_b = layers[i, 3]
    p_b = layers[i, 4]
    d = hg - h_b
    if lapse != 0.0:
        ratio = (t_b / (t_b + lapse * d)) ** layers[i, 5]
    else:
        ratio = math.exp(layers[i, 8] * d / layers[i, 6])
    return p_b * ratio / (layers[i, 9] * (t_std + lapse * d + layers[i, 7]))


@kernel
def _propeller(k: np.ndarray, va: float, throttle: float, rho: float) -> tuple[float, float]:
    """Thrust (N) and torque (N m) of McLain's motor/propeller model (twin._propeller)."""
    v_in = k[V_MAX] * throttle
    a = rho * k[D5] * k[C_Q0] / _TWO_PI_SQ
    b = rho * k[D4] * k[C_Q1] * va / _TWO_PI + k[KQ_KV_R]
    c = rho * k[D3] * k[C_Q2] * (va * va) - k[KQ] * v_in / k[R_OHM] + k[KQ_I0]
    omega = (math.sqrt(b * b - 4.0 * a * c) - b) / (2.0 * a)
    j = _TWO_PI * va / (omega * k[D_M])
    n = omega / _TWO_PI
    rho_n2 = rho * (n * n)
    j2 = j * j
    thrust = rho_n2 * k[D4] * (k[C_T2] * j2 + k[C_T1] * j + k[C_T0])
    torque = rho_n2 * k[D5] * (k[C_Q2] * j2 + k[C_Q1] * j + k[C_Q0])
    return thrust, torque


@kernel
def _rate_dynamics(k: np.ndarray, p: float, q: float, r: float, ll: float, mm: float, nn: float):
    """Stevens & Lewis body angular accelerations (twin._rate_dynamics)."""
    return (
        (k[C1] * r + k[C2] * p) * q + k[C3] * ll + k[C4] * nn,
        k[C5] * p * r - k[C6] * (p * p - r * r) + k[C7] * mm,
        (k[C8] * p - k[C2] * r) * q + k[C4] * ll + k[C9] * nn,
    )


@kernel
def basis_row(k: np.ndarray, x: np.ndarray, throttle: float, rho: float, out: np.ndarray) -> None:
    """``twin.basis_floats`` of one member into ``out`` (4, 3): omega_dot for no / unit da, de, dr."""
    vt, a, b = x[3], x[4], x[5]
    p, q, r = x[9], x[10], x[11]
    # twin._moment_parts
    qbar_s = 0.5 * rho * (vt * vt) * k[S_M2]
    two_vt = 2.0 * vt
    bi2v = k[B_M] / two_vt
    ci2v = k[C_M] / two_vt
    _, torque = _propeller(k, vt, throttle, rho)
    roll0 = k[CL0_ROLL] + k[CL_BETA] * b + k[CL_P] * bi2v * p + k[CL_R] * bi2v * r
    pitch0 = k[CM0] + k[CM_ALPHA] * a + k[CM_Q] * ci2v * q
    yaw0 = k[CN0] + k[CN_BETA] * b + k[CN_P] * bi2v * p + k[CN_R] * bi2v * r
    qs_b = qbar_s * k[B_M]
    qs_c = qbar_s * k[C_M]
    # the deflection terms of the four commands (twin._Constants.roll_cases etc.)
    for case in range(4):
        rc = k[CL_DA] if case == 1 else k[CL_DR] if case == 3 else 0.0
        pc = k[CM_DE] if case == 2 else 0.0
        yc = k[CN_DA] if case == 1 else k[CN_DR] if case == 3 else 0.0
        w0, w1, w2 = _rate_dynamics(
            k, p, q, r, qs_b * (roll0 + rc) - torque, qs_c * (pitch0 + pc), qs_b * (yaw0 + yc)
        )
        out[case, 0] = w0
        out[case, 1] = w1
        out[case, 2] = w2


@kernel
def _sign(a: float) -> float:
    # np.sign: 0.0 for both zeros, NaN for NaN
    return 1.0 if a > 0.0 else -1.0 if a < 0.0 else 0.0 if a == 0.0 else a


@kernel
def derivatives_row(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, out: np.ndarray
) -> None:
    """``twin.derivatives`` of one member in still air into ``out`` (12,); ``u`` is clipped here."""
    # (x stands in for the air arrays, which still air never reads)
    _derivatives_core(k, x, u, env, layers, False, x, x, False, x, out)


@kernel
def derivatives_air_row(
    k: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    wind: np.ndarray,
    pqr: np.ndarray,
    has_rate: bool,
    wind_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """``twin.derivatives`` of one member in moving air into ``out`` (12,); ``u`` is clipped here.

    ``wind`` (3,): the air's velocity over ground, NED, m/s; ``pqr`` (3,): its angular rates,
    body axes, rad/s (the damping sees the body rates minus these); ``wind_rate`` (3,): dW/dt,
    NED, m/s^2, read only with ``has_rate`` (``AirSample.wind_rate_ned_m_s2`` not None).
    """
    _derivatives_core(k, x, u, env, layers, True, wind, pqr, has_rate, wind_rate, out)


@kernel
def _derivatives_core(
    k: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    moving: bool,
    wind: np.ndarray,
    pqr: np.ndarray,
    has_rate: bool,
    wind_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """twin._derivatives of one member; ``moving``: with the air (else still air, the air unread)."""
    # clip_floats (NaN kept)
    da = k[U_HI0] if u[0] > k[U_HI0] else k[U_LO0] if u[0] < k[U_LO0] else u[0]
    de = k[U_HI1] if u[1] > k[U_HI1] else k[U_LO1] if u[1] < k[U_LO1] else u[1]
    dr = k[U_HI2] if u[2] > k[U_HI2] else k[U_LO2] if u[2] < k[U_LO2] else u[2]
    dt = k[U_HI3] if u[3] > k[U_HI3] else k[U_LO3] if u[3] < k[U_LO3] else u[3]
    h = env[0] - x[2]  # Environment.altitude_m
    rho = density(h, layers)
    r_h = env[1] + h
    g = env[2] / (r_h * r_h)  # Environment.gravity_m_s2
    m = k[MASS]
    vt, a, b = x[3], x[4], x[5]
    p, q, r = x[9], x[10], x[11]
    sa, sb, sf, st, sp = math.sin(a), math.sin(b), math.sin(x[6]), math.sin(x[7]), math.sin(x[8])
    ca, cb, cf, ct, cp = math.cos(a), math.cos(b), math.cos(x[6]), math.cos(x[7]), math.cos(x[8])

    # twin._aero (with twin._moment_parts): the damping sees the rates relative to the air
    if moving:
        pa, qa, ra = p - pqr[0], q - pqr[1], r - pqr[2]
    else:
        pa, qa, ra = p, q, r
    qbar_s = 0.5 * rho * (vt * vt) * k[S_M2]
    two_vt = 2.0 * vt
    bi2v = k[B_M] / two_vt
    ci2v = k[C_M] / two_vt
    thrust, torque = _propeller(k, vt, dt, rho)
    roll0 = k[CL0_ROLL] + k[CL_BETA] * b + k[CL_P] * bi2v * pa + k[CL_R] * bi2v * ra
    pitch0 = k[CM0] + k[CM_ALPHA] * a + k[CM_Q] * ci2v * qa
    yaw0 = k[CN0] + k[CN_BETA] * b + k[CN_P] * bi2v * pa + k[CN_R] * bi2v * ra
    ll = qbar_s * k[B_M] * (roll0 + k[CL_DA] * da + k[CL_DR] * dr) - torque
    mm = qbar_s * k[C_M] * (pitch0 + k[CM_DE] * de)
    nn = qbar_s * k[B_M] * (yaw0 + k[CN_DA] * da + k[CN_DR] * dr)
    # twin._stall_sigma
    e1 = math.exp(k[NEG_M_STALL] * (a - k[ALPHA0_STALL]))
    e2 = math.exp(k[M_STALL] * (a + k[ALPHA0_STALL]))
    one_e1 = 1.0 + e1
    sigma = (one_e1 + e2) / (one_e1 * (1.0 + e2))
    cl_lin = k[CL0] + k[CL_ALPHA] * a
    cl_a = (1.0 - sigma) * cl_lin + sigma * 2.0 * _sign(a) * (sa * sa) * ca
    cd_a = k[CD_P] + cl_lin * cl_lin / k[INDUCED_DRAG]
    cl = cl_a + k[CL_Q] * ci2v * qa + k[CL_DE] * de
    cd = cd_a + k[CD_Q] * ci2v * qa + k[CD_DE] * de
    fx = qbar_s * (sa * cl - ca * cd)
    fz = qbar_s * (-sa * cd - ca * cl)
    fy = qbar_s * (
        k[CY0] + k[CY_BETA] * b + k[CY_P] * bi2v * pa + k[CY_R] * bi2v * ra + k[CY_DA] * da + k[CY_DR] * dr
    )

    # twin._derivatives
    ca_cb, sa_cb, ca_sb, sa_sb = ca * cb, sa * cb, ca * sb, sa * sb
    drag = -(ca_cb * fx + sb * fy + sa_cb * fz)
    side = cb * fy - ca_sb * fx - sa_sb * fz
    lift = sa * fx - ca * fz
    q_w = q * cb - p * ca * sb - r * sa * sb
    r_w = r * ca - p * sa
    g1 = g * (sb * sf * ct - ca_cb * st + sa_cb * cf * ct)
    g2 = g * (ca_sb * st + cb * sf * ct - sa_sb * cf * ct)
    g3 = g * (sa * st + ca * cf * ct)
    # state.dcm_elements(cf, sf, ct, st, cp, sp)
    r00, r01, r02 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
    r10, r11, r12 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
    r20, r21, r22 = -st, sf * ct, cf * ct
    if moving and has_rate:
        # air accelerating at dW/dt: -dW/dt in wind axes joins gravity's g1, g2, g3
        an, ae, ad = -wind_rate[0], -wind_rate[1], -wind_rate[2]
        bx = r00 * an + r10 * ae + r20 * ad
        by = r01 * an + r11 * ae + r21 * ad
        bz = r02 * an + r12 * ae + r22 * ad
        g1 = g1 + (ca_cb * bx + sb * by + sa_cb * bz)
        g2 = g2 + (cb * by - ca_sb * bx - sa_sb * bz)
        g3 = g3 + (ca * bz - sa * bx)
    thrust_ca = thrust * ca
    m_vt = m * vt
    qs_rc = q * sf + r * cf
    out[3] = (thrust_ca * cb - drag) / m + g1
    out[5] = (side - thrust_ca * sb) / m_vt + g2 / vt - r_w
    out[4] = ((-thrust * sa - lift) / m_vt + g3 / vt + q_w) / cb
    out[6] = p + math.tan(x[7]) * qs_rc
    out[7] = q * cf - r * sf
    out[8] = qs_rc / ct
    out[9], out[10], out[11] = _rate_dynamics(k, p, q, r, ll, mm, nn)
    u_b, v_b, w_b = vt * ca * cb, vt * sb, vt * sa * cb
    out[0] = r00 * u_b + r02 * w_b + r01 * v_b
    out[1] = r10 * u_b + r12 * w_b + r11 * v_b
    out[2] = r20 * u_b + r22 * w_b + r21 * v_b
    if moving:  # navigation over ground: air-relative velocity plus the wind
        out[0] += wind[0]
        out[1] += wind[1]
        out[2] += wind[2]


@kernel
def shift_air_row(x: np.ndarray, dn: float, de: float, dd: float, out: np.ndarray) -> None:
    """``twin.shift_air_velocity`` of one member: ``out`` (12,) = ``x`` with V_T, alpha, beta re-derived.

    The wind changed by ``(dn, de, dd)`` (NED, m/s) with the ground velocity kept: the body
    air velocity loses the change turned into body axes. ``out`` may be ``x`` (the row is
    read before it is written).
    """
    cf, sf, ct, st, cp, sp = (
        math.cos(x[6]), math.sin(x[6]), math.cos(x[7]), math.sin(x[7]), math.cos(x[8]), math.sin(x[8])
    )  # fmt: skip
    # state.dcm_elements(cf, sf, ct, st, cp, sp), row-major
    r0, r1, r2 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
    r3, r4, r5 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
    r6, r7, r8 = -st, sf * ct, cf * ct
    vt, a, b = x[3], x[4], x[5]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    u_b = vt * ca * cb - (r0 * dn + r3 * de + r6 * dd)
    v_b = vt * sb - (r1 * dn + r4 * de + r7 * dd)
    w_b = vt * sa * cb - (r2 * dn + r5 * de + r8 * dd)
    for j in range(12):
        out[j] = x[j]
    out[3] = math.sqrt(u_b * u_b + v_b * v_b + w_b * w_b)
    out[4] = math.atan2(w_b, u_b)
    out[5] = math.atan2(v_b, math.sqrt(u_b * u_b + w_b * w_b))


# --- the same over N members (for tests and for callers with whole arrays) --------------------


@kernel
def derivatives_rows(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, out: np.ndarray
) -> None:
    """:func:`derivatives_row` of every member: ``k`` (N, K), ``x`` (N, 12), ``u`` (N, 4) into ``out``."""
    for i in range(x.shape[0]):
        derivatives_row(k[i], x[i], u[i], env, layers, out[i])


@kernel
def basis_rows(k: np.ndarray, x: np.ndarray, throttle: np.ndarray, rho: np.ndarray, out: np.ndarray) -> None:
    """:func:`basis_row` of every member: ``out`` (N, 4, 3) (``angular_acceleration_basis`` transposed)."""
    for i in range(x.shape[0]):
        basis_row(k[i], x[i], throttle[i], rho[i], out[i])
