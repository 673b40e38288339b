"""The reference Python twin: the paper's 6-DOF model as a pure, vectorised function.

State and command layouts are those of :mod:`uav_jsbsim.state`. The force
equations are written in the wind frame as in the paper's eqs. (1)-(3)
(Stevens & Lewis form, thrust along body x), the moment equations with the
Stevens & Lewis inertia constants c1..c9, 3-2-1 Euler kinematics and the
navigation equation (body velocity rotated to NED). Aerodynamics and
propulsion follow Beard & McLain chapter 4 and McLain's motor/propeller
model; every number comes from :class:`~uav_jsbsim.model.params.AircraftParams`
(parsed from the aircraft XML that JSBSim loads).

All functions accept ``(N, 12)`` states and ``(N, 4)`` commands and broadcast
parameters of shape ``()`` or ``(N,)``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.paths import planet_file
from uav_jsbsim.state import ALPHA, BETA, PHI, PSI, THETA, VT, P, Q, R, Z, dcm_body_to_ned

TWO_PI = 2.0 * math.pi


def flat_planet() -> tuple[float, float]:
    root = ET.parse(planet_file("flat_earth")).getroot()
    to_m = {"M": 1.0, "FT": 0.3048}
    a = root.find("semimajor_axis")
    gm = root.find("GM")
    radius_m = float(a.text) * to_m[a.get("unit", "FT")]
    gm_m3_s2 = float(gm.text) * to_m[gm.get("unit", "FT3/SEC2").split("3")[0]] ** 3
    return radius_m, gm_m3_s2


@dataclass(frozen=True)
class Environment:
    """Where the twin flies: atmosphere, mission-frame reference altitude, gravity.

    Gravity is point-mass ``GM / (R + h)^2`` with the radius and GM of the flat
    planet file that the JSBSim backend loads in its flat-earth mode, so that the
    two see the same g at every altitude.
    """

    h_ref_m: float = 1000.0
    temperature_offset_K: float = 0.0
    planet_radius_m: float = field(default_factory=lambda: flat_planet()[0])
    gm_m3_s2: float = field(default_factory=lambda: flat_planet()[1])

    def __post_init__(self) -> None:
        object.__setattr__(self, "atmosphere", StandardAtmosphere(self.temperature_offset_K))

    def altitude_m(self, z_m: np.ndarray) -> np.ndarray:
        """Altitude above MSL (m) of a mission-frame down coordinate."""
        return self.h_ref_m - z_m

    def gravity_m_s2(self, h_m: np.ndarray) -> np.ndarray:
        return self.gm_m3_s2 / (self.planet_radius_m + h_m) ** 2


def stall_sigma(alpha: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Beard & McLain's stall blending function sigma(alpha) in [0, 1]."""
    m, a0 = params.M_stall, params.alpha0_stall_rad
    e1 = np.exp(-m * (alpha - a0))
    e2 = np.exp(m * (alpha + a0))
    return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))


def propeller(va_m_s: np.ndarray, throttle: np.ndarray, rho: np.ndarray, params: AircraftParams):
    """Motor/propeller thrust (N), reaction torque (N m) and shaft speed (rad/s)."""
    d = params.D_m
    kq, kv, r_ohm = params.KQ_N_m_A, params.KV_V_s_rad, params.R_ohm
    v_in = params.V_max_V * throttle
    a = rho * d**5 * params.C_Q0 / TWO_PI**2
    b = rho * d**4 * params.C_Q1 * va_m_s / TWO_PI + kq * kv / r_ohm
    c = rho * d**3 * params.C_Q2 * va_m_s**2 - kq * v_in / r_ohm + kq * params.i0_A
    omega = (-b + np.sqrt(b**2 - 4.0 * a * c)) / (2.0 * a)
    j = TWO_PI * va_m_s / (omega * d)
    n2 = (omega / TWO_PI) ** 2
    thrust = rho * n2 * d**4 * (params.C_T2 * j**2 + params.C_T1 * j + params.C_T0)
    torque = rho * n2 * d**5 * (params.C_Q2 * j**2 + params.C_Q1 * j + params.C_Q0)
    return thrust, torque, omega


def clip_command(u: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Apply the aircraft file's deflection and throttle limits (as JSBSim's FCS does)."""
    lo, hi = params.limit_arrays()
    return np.clip(u, lo, hi)


def aero_forces_moments(x: np.ndarray, u: np.ndarray, params: AircraftParams, rho: np.ndarray):
    """Aerodynamic + propulsive forces and moments.

    Returns
    -------
    thrust_N : (N,) propeller thrust along body x
    f_aero_b_N : (N, 3) aerodynamic force in body axes (without thrust and gravity)
    m_b_N_m : (N, 3) total moment about the CG in body axes (aero + propeller torque)
    """
    vt, a, b = x[:, VT], x[:, ALPHA], x[:, BETA]
    p, q, r = x[:, P], x[:, Q], x[:, R]
    da, de, dr, dt = u[:, 0], u[:, 1], u[:, 2], u[:, 3]
    qbar_S = 0.5 * rho * vt**2 * params.S_m2
    bi2v = params.b_m / (2.0 * vt)
    ci2v = params.c_m / (2.0 * vt)

    sigma = stall_sigma(a, params)
    cl_lin = params.CL0 + params.CL_alpha * a
    cl_a = (1.0 - sigma) * cl_lin + sigma * 2.0 * np.sign(a) * np.sin(a) ** 2 * np.cos(a)
    cd_a = params.CD_p + cl_lin**2 / (math.pi * params.e_oswald * params.AR)
    cl = cl_a + params.CL_q * ci2v * q + params.CL_de * de
    cd = cd_a + params.CD_q * ci2v * q + params.CD_de * de
    ca, sa = np.cos(a), np.sin(a)
    fx = qbar_S * (-ca * cd + sa * cl)
    fz = qbar_S * (-sa * cd - ca * cl)
    fy = qbar_S * (
        params.CY0 + params.CY_beta * b + params.CY_p * bi2v * p + params.CY_r * bi2v * r
        + params.CY_da * da + params.CY_dr * dr
    )  # fmt: skip
    thrust, torque, _ = propeller(vt, dt, rho, params)
    roll = qbar_S * params.b_m * (
        params.Cl0 + params.Cl_beta * b + params.Cl_p * bi2v * p + params.Cl_r * bi2v * r
        + params.Cl_da * da + params.Cl_dr * dr
    ) - torque  # fmt: skip
    pitch = (
        qbar_S * params.c_m * (params.Cm0 + params.Cm_alpha * a + params.Cm_q * ci2v * q + params.Cm_de * de)
    )
    yaw = qbar_S * params.b_m * (
        params.Cn0 + params.Cn_beta * b + params.Cn_p * bi2v * p + params.Cn_r * bi2v * r
        + params.Cn_da * da + params.Cn_dr * dr
    )  # fmt: skip
    return thrust, np.stack([fx, fy, fz], axis=1), np.stack([roll, pitch, yaw], axis=1)


def inertia_constants(params: AircraftParams) -> tuple[float, ...]:
    """Stevens & Lewis c1..c9 (Table 2.5-1) from Jx, Jy, Jz, Jxz."""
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


def rate_dynamics(x: np.ndarray, moments_N_m: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Body angular accelerations [p_dot, q_dot, r_dot] (rad/s^2), shape (N, 3)."""
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = inertia_constants(params)
    p, q, r = x[:, P], x[:, Q], x[:, R]
    ll, mm, nn = moments_N_m[:, 0], moments_N_m[:, 1], moments_N_m[:, 2]
    return np.stack(
        [
            (c1 * r + c2 * p) * q + c3 * ll + c4 * nn,
            c5 * p * r - c6 * (p**2 - r**2) + c7 * mm,
            (c8 * p - c2 * r) * q + c4 * ll + c9 * nn,
        ],
        axis=1,
    )


def derivatives(x: np.ndarray, u: np.ndarray, params: AircraftParams, env: Environment) -> np.ndarray:
    """Time derivative of the state, the paper's model.

    Parameters
    ----------
    x : (N, 12) state (see :mod:`uav_jsbsim.state`)
    u : (N, 4) command; clipped to the aircraft's limits here, as JSBSim's FCS does
    params : aircraft parameters
    env : atmosphere, reference altitude and gravity

    Returns
    -------
    (N, 12) array: [x_dot, y_dot, z_dot, VT_dot, alpha_dot, beta_dot,
    phi_dot, theta_dot, psi_dot, p_dot, q_dot, r_dot] in SI units.
    """
    u = clip_command(u, params)
    h = env.altitude_m(x[:, Z])
    rho = env.atmosphere.density_kg_m3(h)
    g = env.gravity_m_s2(h)
    m = params.mass_kg
    vt, a, b = x[:, VT], x[:, ALPHA], x[:, BETA]
    phi, theta, psi = x[:, PHI], x[:, THETA], x[:, PSI]
    p, q, r = x[:, P], x[:, Q], x[:, R]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)

    thrust, f_b, mom = aero_forces_moments(x, u, params, rho)
    # Aerodynamic force in wind axes: [-D, Y, -L].
    drag = -(ca * cb * f_b[:, 0] + sb * f_b[:, 1] + sa * cb * f_b[:, 2])
    side = -ca * sb * f_b[:, 0] + cb * f_b[:, 1] - sa * sb * f_b[:, 2]
    lift = -(-sa * f_b[:, 0] + ca * f_b[:, 2])
    # Paper eq. (2): wind-axis rates; eq. (3): gravity in wind axes.
    q_w = -p * ca * sb + q * cb - r * sa * sb
    r_w = -p * sa + r * ca
    g1 = g * (-ca * cb * st + sb * sf * ct + sa * cb * cf * ct)
    g2 = g * (ca * sb * st + cb * sf * ct - sa * sb * cf * ct)
    g3 = g * (sa * st + ca * cf * ct)

    xdot = np.empty_like(x)
    xdot[:, VT] = (thrust * ca * cb - drag) / m + g1
    xdot[:, BETA] = (-thrust * ca * sb + side) / (m * vt) + g2 / vt - r_w
    xdot[:, ALPHA] = ((-thrust * sa - lift) / (m * vt) + g3 / vt + q_w) / cb
    xdot[:, PHI] = p + np.tan(theta) * (q * sf + r * cf)
    xdot[:, THETA] = q * cf - r * sf
    xdot[:, PSI] = (q * sf + r * cf) / ct
    xdot[:, 9:12] = rate_dynamics(x, mom, params)
    uvw = np.stack([vt * ca * cb, vt * sb, vt * sa * cb], axis=1)
    xdot[:, 0:3] = np.einsum("nij,nj->ni", dcm_body_to_ned(phi, theta, psi), uvw)
    return xdot


def rk4_step(
    x: np.ndarray, u: np.ndarray, dt_s: float, params: AircraftParams, env: Environment
) -> np.ndarray:
    """One classical Runge-Kutta step of length ``dt_s`` with the command held (ZOH)."""
    k1 = derivatives(x, u, params, env)
    k2 = derivatives(x + 0.5 * dt_s * k1, u, params, env)
    k3 = derivatives(x + 0.5 * dt_s * k2, u, params, env)
    k4 = derivatives(x + dt_s * k3, u, params, env)
    return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
