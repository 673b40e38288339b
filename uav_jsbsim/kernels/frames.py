"""Frame rotations shared by the compiled laws (the state convention of :mod:`uav_jsbsim.state`)."""

from __future__ import annotations

import math

from uav_jsbsim.kernels import kernel

__all__ = ["velocity_ned_row"]


@kernel
def velocity_ned_row(
    vt_m_s: float, alpha_rad: float, beta_rad: float, phi_rad: float, theta_rad: float, psi_rad: float
) -> tuple[float, float, float]:
    """NED velocity (m/s) of one member from V_T, alpha, beta and the 3-2-1 Euler angles.

    Body velocity ``(u, v, w) = V_T (cos a cos b, sin b, sin a cos b)`` rotated
    by the transpose of the NED-to-body DCM (Beard & McLain 2012, eqs. 2.7, 3.14).
    """
    cf, sf = math.cos(phi_rad), math.sin(phi_rad)
    ct, st = math.cos(theta_rad), math.sin(theta_rad)
    cp, sp = math.cos(psi_rad), math.sin(psi_rad)
    cb = math.cos(beta_rad)
    u = vt_m_s * math.cos(alpha_rad) * cb
    v = vt_m_s * math.sin(beta_rad)
    w = vt_m_s * math.sin(alpha_rad) * cb
    n = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    e = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    d = -st * u + sf * ct * v + cf * ct * w
    return n, e, d
