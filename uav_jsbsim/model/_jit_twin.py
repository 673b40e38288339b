"""The twin's equations, written once as kernels: one member's rows of floats at a time.

The paper's 6-DOF model: the force equations in the wind frame (paper eqs. 1-3, Stevens &
Lewis 2003 eq. 2.5-10 form, thrust along body x), the moment equations with Stevens & Lewis's
inertia constants c1..c9 (Table 2.5-1), 3-2-1 Euler kinematics and the navigation equation;
aerodynamics and the stall blend of Beard & McLain 2012 (eqs. 4.9-4.19) and McLain's
motor/propeller model (Beard & McLain supplement, ch. 4). Every kernel is plain Python that
numba compiles (:func:`uav_jsbsim.kernels.kernel`); :mod:`uav_jsbsim.model.twin` packs arrays
and calls them, the controllers and the twin backend call them directly.

Inputs, all float64 arrays:

* ``k``: one member's constants row (:func:`constants_rows`, the layout of :data:`CONSTANT_NAMES`);
* ``x`` (12,) state and ``u`` (4,) command (clipped here, as JSBSim's FCS clips);
* ``env`` ``[h_ref_m, planet_radius_m, gm_m3_s2]`` (:func:`environment_row`) and ``layers``, the
  1976 atmosphere's layer table (:func:`layer_table`);
* ``air`` (9,): the wind over ground (NED, m/s), the turbulence's angular rates (body, rad/s) and
  the wind's rate along the path (NED, m/s^2; zeros when the air is held over a step), the
  layout of :data:`AIR_WIND`, :data:`AIR_PQR`, :data:`AIR_RATE`.

Plain Python raises where numba returns inf or NaN (a division by zero, ``exp`` overflow, the
square root of a negative number): the helpers of :mod:`uav_jsbsim.kernels.scalar` return what
numba returns, so both runs agree.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import div, exp, sign, sqrt
from uav_jsbsim.model.atmosphere import density, layer_table
from uav_jsbsim.model.params import AircraftParams

__all__ = [
    "AIR_PQR",
    "AIR_RATE",
    "AIR_WIND",
    "CONSTANT_NAMES",
    "N_AIR",
    "U_HI0",
    "U_LO0",
    "basis_row",
    "basis_rows",
    "clip_rows",
    "constants_rows",
    "density",
    "derivatives_air_row",
    "derivatives_row",
    "derivatives_rows",
    "environment_row",
    "forces_moments_rows",
    "inertia_constants",
    "layer_table",
    "shift_air_row",
]

#: The order of a constants row: parameters, derived constants, then the command limits.
CONSTANT_NAMES = (
    "mass_kg", "S_m2", "b_m", "c_m", "D_m",
    "V_max_V", "KQ_N_m_A", "R_ohm", "C_Q0", "C_Q1", "C_Q2", "C_T0", "C_T1", "C_T2",
    "d3", "d4", "d5", "kq_kv_r", "kq_i0",
    "M_stall", "alpha0_stall_rad", "induced_drag",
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
    M_STALL, ALPHA0_STALL, INDUCED_DRAG,
    CL0, CL_ALPHA, CL_Q, CL_DE, CD_P, CD_Q, CD_DE,
    CY0, CY_BETA, CY_P, CY_R, CY_DA, CY_DR,
    CL0_ROLL, CL_BETA, CL_P, CL_R, CL_DA, CL_DR,
    CM0, CM_ALPHA, CM_Q, CM_DE,
    CN0, CN_BETA, CN_P, CN_R, CN_DA, CN_DR,
    C1, C2, C3, C4, C5, C6, C7, C8, C9,
    U_LO0, U_LO1, U_LO2, U_LO3, U_HI0, U_HI1, U_HI2, U_HI3,
) = range(len(CONSTANT_NAMES))  # fmt: skip
N_CONSTANTS = len(CONSTANT_NAMES)

#: Offsets in an air row: wind over ground (NED), turbulence rates (body), wind rate (NED).
AIR_WIND, AIR_PQR, AIR_RATE = 0, 3, 6
N_AIR = 9
_STILL_AIR = np.zeros(N_AIR)  # a global array: numba compiles it in as a constant

_TWO_PI = 2.0 * math.pi
_TWO_PI_SQ = _TWO_PI * _TWO_PI


# --- constants (set-up, numpy) ---------------------------------------------------------------


def inertia_constants(params: AircraftParams) -> tuple:
    """Stevens & Lewis c1..c9 (Table 2.5-1) from Jx, Jy, Jz, Jxz (floats or (N,) arrays)."""
    jx, jy, jz, jxz = params.Jx_kg_m2, params.Jy_kg_m2, params.Jz_kg_m2, params.Jxz_kg_m2
    gam = jx * jz - jxz**2
    return (
        ((jy - jz) * jz - jxz**2) / gam,
        (jx - jy + jz) * jxz / gam,
        jz / gam,
        jxz / gam,
        (jz - jx) / jy,
        jxz / jy,
        1.0 / jy,
        (jx * (jx - jy) + jxz**2) / gam,
        jx / gam,
    )


def _constant_values(params: AircraftParams) -> dict:
    """Every number of a constants row by name (parameters, coefficients, derived constants)."""
    d = params.D_m
    values = {n: getattr(params, n) for n in ("mass_kg", "S_m2", "b_m", "c_m")}
    values.update(params.coef)
    values.update(
        d3=d**3,
        d4=d**4,
        d5=d**5,
        kq_kv_r=params.KQ_N_m_A * params.KV_V_s_rad / params.R_ohm,
        kq_i0=params.KQ_N_m_A * params.i0_A,
        induced_drag=math.pi * params.e_oswald * params.AR,  # pi e AR
    )
    values.update(zip([f"c{i}" for i in range(1, 10)], inertia_constants(params), strict=True))
    lo, hi = params.limit_arrays()
    values.update({f"u_lo{j}": lo[j] for j in range(4)})
    values.update({f"u_hi{j}": hi[j] for j in range(4)})
    return values


def constants_rows(params: AircraftParams, n_members: int) -> np.ndarray | None:
    """(N, :data:`N_CONSTANTS`) float64 constants of ``params`` per member; None if they do not fit N.

    Scalars are repeated on every row; per-member ``(N,)`` parameter arrays fill their column.
    """
    values = _constant_values(params)
    rows = np.empty((n_members, N_CONSTANTS))
    for j, name in enumerate(CONSTANT_NAMES):
        value = np.asarray(values[name], dtype=float)
        if value.ndim > 1 or (value.ndim == 1 and value.shape[0] != n_members):
            return None
        rows[:, j] = value
    return rows


def environment_row(env) -> np.ndarray:
    """``[h_ref_m, planet_radius_m, gm_m3_s2]`` of ``env`` (altitude and gravity of the twin)."""
    return np.array([env.h_ref_m, env.planet_radius_m, env.gm_m3_s2], dtype=float)


# --- gravity ----------------------------------------------------------------------------------


@kernel
def _gravity(env: np.ndarray, h_m: float) -> float:
    """Point-mass gravity ``GM / (R + h)^2`` (m/s^2) of the flat planet file."""
    r_h = env[1] + h_m
    return div(env[2], r_h * r_h)


# --- aerodynamics and propulsion -------------------------------------------------------------


@kernel
def _clip(v: float, lo: float, hi: float) -> float:
    """``v`` within ``[lo, hi]``, NaN kept (the FCS limits)."""
    v = lo if v < lo else v
    return hi if v > hi else v


@kernel
def _stall_sigma(k: np.ndarray, alpha: float) -> float:
    """Beard & McLain eq. 4.10: the stall blend sigma(alpha) in [0, 1]."""
    e1 = exp(-k[M_STALL] * (alpha - k[ALPHA0_STALL]))
    e2 = exp(k[M_STALL] * (alpha + k[ALPHA0_STALL]))
    if e1 == math.inf or e2 == math.inf:
        return 1.0  # the limit of the blend far beyond the stall
    one_e1 = 1.0 + e1
    return (one_e1 + e2) / (one_e1 * (1.0 + e2))


@kernel
def _propeller(k: np.ndarray, va: float, throttle: float, rho: float) -> tuple[float, float]:
    """Thrust (N) and torque (N m): McLain's motor/propeller model, the shaft speed from its quadratic."""
    v_in = k[V_MAX] * throttle
    a = rho * k[D5] * k[C_Q0] / _TWO_PI_SQ
    b = rho * k[D4] * k[C_Q1] * va / _TWO_PI + k[KQ_KV_R]
    c = rho * k[D3] * k[C_Q2] * (va * va) - k[KQ] * v_in / k[R_OHM] + k[KQ_I0]
    omega = div(sqrt(b * b - 4.0 * a * c) - b, 2.0 * a)
    j = div(_TWO_PI * va, omega * k[D_M])  # advance ratio
    n = omega / _TWO_PI
    rho_n2 = rho * (n * n)
    j2 = j * j
    thrust = rho_n2 * k[D4] * (k[C_T2] * j2 + k[C_T1] * j + k[C_T0])
    torque = rho_n2 * k[D5] * (k[C_Q2] * j2 + k[C_Q1] * j + k[C_Q0])
    return thrust, torque


@kernel
def _moment_parts(k: np.ndarray, x: np.ndarray, rho: float, throttle: float, pa: float, qa: float, ra: float):
    """What the moments need besides the deflections: ``(qbar S, b/2V, c/2V, thrust, torque,
    roll0, pitch0, yaw0)``, the last three the deflection-free roll, pitch, yaw coefficient sums
    (Beard & McLain eqs. 4.14-4.16). ``pa, qa, ra``: the body rates relative to the air."""
    vt, a, b = x[3], x[4], x[5]
    qbar_s = 0.5 * rho * (vt * vt) * k[S_M2]
    two_vt = 2.0 * vt
    bi2v = div(k[B_M], two_vt)
    ci2v = div(k[C_M], two_vt)
    thrust, torque = _propeller(k, vt, throttle, rho)
    roll0 = k[CL0_ROLL] + k[CL_BETA] * b + k[CL_P] * bi2v * pa + k[CL_R] * bi2v * ra
    pitch0 = k[CM0] + k[CM_ALPHA] * a + k[CM_Q] * ci2v * qa
    yaw0 = k[CN0] + k[CN_BETA] * b + k[CN_P] * bi2v * pa + k[CN_R] * bi2v * ra
    return qbar_s, bi2v, ci2v, thrust, torque, roll0, pitch0, yaw0


@kernel
def _lift_drag(k: np.ndarray, a: float, sa: float, ca: float, ci2v: float, qa: float, de: float):
    """Lift and drag coefficients with the stall blend (Beard & McLain eqs. 4.9, 4.11, 4.12)."""
    sigma = _stall_sigma(k, a)
    cl_lin = k[CL0] + k[CL_ALPHA] * a
    cl_a = (1.0 - sigma) * cl_lin + sigma * 2.0 * sign(a) * (sa * sa) * ca  # flat plate beyond stall
    cd_a = k[CD_P] + cl_lin * cl_lin / k[INDUCED_DRAG]  # parabolic drag polar
    return cl_a + k[CL_Q] * ci2v * qa + k[CL_DE] * de, cd_a + k[CD_Q] * ci2v * qa + k[CD_DE] * de


@kernel
def _rate_dynamics(k: np.ndarray, p: float, q: float, r: float, ll: float, mm: float, nn: float):
    """Stevens & Lewis eq. 2.5-20: body angular accelerations (rad/s^2) from the moments (N m)."""
    return (
        (k[C1] * r + k[C2] * p) * q + k[C3] * ll + k[C4] * nn,
        k[C5] * p * r - k[C6] * (p * p - r * r) + k[C7] * mm,
        (k[C8] * p - k[C2] * r) * q + k[C4] * ll + k[C9] * nn,
    )


@kernel
def _body_forces_moments(k, x, da: float, de: float, dr: float, dt: float, rho: float, air, sa, ca):
    """Thrust, body-axis aerodynamic forces and the moments of one member: ``(T, fx, fy, fz, L, M, N)``.

    ``da, de, dr, dt``: the clipped command; the damping sees the body rates minus the air's (JSBSim's
    ``velocities/p-aero-rad_sec``).
    """
    a, b = x[4], x[5]
    pa, qa, ra = x[9] - air[AIR_PQR], x[10] - air[AIR_PQR + 1], x[11] - air[AIR_PQR + 2]
    qbar_s, bi2v, ci2v, thrust, torque, roll0, pitch0, yaw0 = _moment_parts(k, x, rho, dt, pa, qa, ra)
    ll = qbar_s * k[B_M] * (roll0 + k[CL_DA] * da + k[CL_DR] * dr) - torque
    mm = qbar_s * k[C_M] * (pitch0 + k[CM_DE] * de)
    nn = qbar_s * k[B_M] * (yaw0 + k[CN_DA] * da + k[CN_DR] * dr)
    cl, cd = _lift_drag(k, a, sa, ca, ci2v, qa, de)
    fx = qbar_s * (sa * cl - ca * cd)  # Beard & McLain eq. 4.19: stability to body axes
    fz = qbar_s * (-sa * cd - ca * cl)
    cy = k[CY0] + k[CY_BETA] * b + k[CY_P] * bi2v * pa + k[CY_R] * bi2v * ra
    fy = qbar_s * (cy + k[CY_DA] * da + k[CY_DR] * dr)
    return thrust, fx, fy, fz, ll, mm, nn


# --- the state derivative --------------------------------------------------------------------


@kernel
def _dcm(cf: float, sf: float, ct: float, st: float, cp: float, sp: float) -> tuple:
    """The nine elements (row-major) of the body -> NED rotation for 3-2-1 Euler angles."""
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )  # fmt: skip


@kernel
def _dcm_of(x: np.ndarray) -> tuple:
    """:func:`_dcm` of the state's Euler angles."""
    cf, sf, ct, st = math.cos(x[6]), math.sin(x[6]), math.cos(x[7]), math.sin(x[7])
    return _dcm(cf, sf, ct, st, math.cos(x[8]), math.sin(x[8]))


@kernel
def _derivatives_core(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, air: np.ndarray, out
) -> None:
    """State derivative of one member into ``out`` (12,): the paper's eqs. 1-3, Stevens & Lewis's
    moment equations, 3-2-1 kinematics and the navigation equation over ground (air-relative
    velocity plus the wind)."""
    da, de = _clip(u[0], k[U_LO0], k[U_HI0]), _clip(u[1], k[U_LO1], k[U_HI1])
    dr, dt = _clip(u[2], k[U_LO2], k[U_HI2]), _clip(u[3], k[U_LO3], k[U_HI3])
    h = env[0] - x[2]
    rho = density(h, layers)
    m = k[MASS]
    vt, a, b = x[3], x[4], x[5]
    p, q, r = x[9], x[10], x[11]
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    sf, cf, st, ct = math.sin(x[6]), math.cos(x[6]), math.sin(x[7]), math.cos(x[7])
    thrust, fx, fy, fz, ll, mm, nn = _body_forces_moments(k, x, da, de, dr, dt, rho, air, sa, ca)
    # aerodynamic force in wind axes: [-D, Y, -L]
    drag = -(ca * cb * fx + sb * fy + sa * cb * fz)
    side = cb * fy - ca * sb * fx - sa * sb * fz
    lift = sa * fx - ca * fz
    # paper eq. 3: gravity in wind axes
    g = _gravity(env, h)
    g1 = g * (sb * sf * ct - ca * cb * st + sa * cb * cf * ct)
    g2 = g * (ca * sb * st + cb * sf * ct - sa * sb * cf * ct)
    g3 = g * (sa * st + ca * cf * ct)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _dcm(cf, sf, ct, st, math.cos(x[8]), math.sin(x[8]))
    an, ae, ad = -air[AIR_RATE], -air[AIR_RATE + 1], -air[AIR_RATE + 2]
    if an != 0.0 or ae != 0.0 or ad != 0.0:
        # in air accelerating at dW/dt the air-relative velocity obeys the still-air equations
        # with g - dW/dt for g: -dW/dt in wind axes joins g1, g2, g3
        bx = r00 * an + r10 * ae + r20 * ad  # body components (the transpose of body -> NED)
        by = r01 * an + r11 * ae + r21 * ad
        bz = r02 * an + r12 * ae + r22 * ad
        g1 += ca * cb * bx + sb * by + sa * cb * bz
        g2 += cb * by - ca * sb * bx - sa * sb * bz
        g3 += ca * bz - sa * bx
    thrust_ca = thrust * ca
    m_vt = m * vt
    qs_rc = q * sf + r * cf
    out[3] = (thrust_ca * cb - drag) / m + g1
    out[5] = div(side - thrust_ca * sb, m_vt) + div(g2, vt) - (r * ca - p * sa)
    q_w = q * cb - p * ca * sb - r * sa * sb  # paper eq. 2: the wind-axis pitch rate
    out[4] = div(div(-thrust * sa - lift, m_vt) + div(g3, vt) + q_w, cb)
    out[6] = p + math.tan(x[7]) * qs_rc
    out[7] = q * cf - r * sf
    out[8] = div(qs_rc, ct)
    out[9], out[10], out[11] = _rate_dynamics(k, p, q, r, ll, mm, nn)
    u_b, v_b, w_b = vt * ca * cb, vt * sb, vt * sa * cb  # navigation: body air velocity to NED
    out[0] = r00 * u_b + r01 * v_b + r02 * w_b + air[AIR_WIND]
    out[1] = r10 * u_b + r11 * v_b + r12 * w_b + air[AIR_WIND + 1]
    out[2] = r20 * u_b + r21 * v_b + r22 * w_b + air[AIR_WIND + 2]


@kernel
def derivatives_row(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, out: np.ndarray
) -> None:
    """State derivative of one member in still air into ``out`` (12,); ``u`` is clipped here."""
    _derivatives_core(k, x, u, env, layers, _STILL_AIR, out)


@kernel
def derivatives_air_row(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, air: np.ndarray, out
) -> None:
    """State derivative of one member in the air row ``air`` (9,) into ``out`` (12,)."""
    _derivatives_core(k, x, u, env, layers, air, out)


@kernel
def derivatives_rows(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, env: np.ndarray, layers: np.ndarray, air: np.ndarray, out
) -> None:
    """:func:`derivatives_air_row` of each member: ``k`` (N, K), ``x`` (N, 12), ``u`` (N, 4), air (N, 9)."""
    for i in range(x.shape[0]):
        _derivatives_core(k[i], x[i], u[i], env, layers, air[i], out[i])


@kernel
def clip_rows(k: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """The commands ``u`` (N, 4) within each member's limits into ``out`` (NaN kept)."""
    for i in range(u.shape[0]):
        for j in range(4):
            out[i, j] = _clip(u[i, j], k[i, U_LO0 + j], k[i, U_HI0 + j])


@kernel
def forces_moments_rows(
    k: np.ndarray, x: np.ndarray, u: np.ndarray, rho: np.ndarray, out: np.ndarray
) -> None:
    """Still air, ``u`` as given: per member ``out[i]`` = thrust, body aero force (3), moment (3)."""
    for i in range(x.shape[0]):
        a = x[i, 4]
        ui = u[i]
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6] = _body_forces_moments(
            k[i], x[i], ui[0], ui[1], ui[2], ui[3], rho[i], _STILL_AIR, math.sin(a), math.cos(a)
        )


# --- the angular-acceleration basis of the inversion ------------------------------------------


@kernel
def basis_row(k: np.ndarray, x: np.ndarray, throttle: float, rho: float, out: np.ndarray) -> None:
    """Body angular accelerations of one member into ``out`` (4, 3): for no deflection and a unit
    (1 rad) aileron, elevator and rudder, the command's throttle held (the moments are affine in
    the deflections)."""
    p, q, r = x[9], x[10], x[11]
    qbar_s, _, _, _, torque, roll0, pitch0, yaw0 = _moment_parts(k, x, rho, throttle, p, q, r)
    qs_b = qbar_s * k[B_M]
    qs_c = qbar_s * k[C_M]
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
def basis_rows(k: np.ndarray, x: np.ndarray, throttle: np.ndarray, rho: np.ndarray, out: np.ndarray) -> None:
    """:func:`basis_row` of every member: ``out`` (N, 4, 3)."""
    for i in range(x.shape[0]):
        basis_row(k[i], x[i], throttle[i], rho[i], out[i])


# --- integration and the air's change ---------------------------------------------------------


@kernel
def rk4_row(k, x, u, env: np.ndarray, layers: np.ndarray, air, h_s: float, scratch, out) -> None:
    """One classical Runge-Kutta step of ``h_s`` for one member, command and air held, into ``out``.

    ``scratch`` (5, 12): room for k1..k4 and the intermediate state; ``out`` may be ``x``.
    """
    k1, k2, k3, k4, xs = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    _derivatives_core(k, x, u, env, layers, air, k1)
    for j in range(12):
        xs[j] = x[j] + 0.5 * h_s * k1[j]
    _derivatives_core(k, xs, u, env, layers, air, k2)
    for j in range(12):
        xs[j] = x[j] + 0.5 * h_s * k2[j]
    _derivatives_core(k, xs, u, env, layers, air, k3)
    for j in range(12):
        xs[j] = x[j] + h_s * k3[j]
    _derivatives_core(k, xs, u, env, layers, air, k4)
    for j in range(12):
        out[j] = x[j] + (h_s / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@kernel
def shift_air_row(x: np.ndarray, dn: float, de: float, dd: float, out: np.ndarray) -> None:
    """One member's state after the wind changed by ``(dn, de, dd)`` (NED, m/s), ground velocity kept.

    The body air velocity loses the change turned into body axes; V_T, alpha, beta are derived
    again as JSBSim's FGAuxiliary does (alpha = atan2(w, u), beta = atan2(v, sqrt(u^2 + w^2))).
    ``out`` may be ``x``.
    """
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = _dcm_of(x)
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
