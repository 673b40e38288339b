"""Dead reckoning of a neighbour's message: where it is now, from where it was (a constant turn).

Used by :mod:`uav_jsbsim.guidance.link`; kept apart from the link's settings so that editing them
does not touch the compiled laws.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.guidance.los import velocity_ned_row
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import div, wrap_pi

__all__ = ["dead_reckon", "dead_reckon_kernel"]


@kernel
def dead_reckon_kernel(msg: np.ndarray, age_s: np.ndarray, out: np.ndarray) -> None:
    """Each (12,) state row of ``msg`` extrapolated by ``age_s`` (s) into ``out``: a constant turn.

    Speed, climb rate and the heading rate of the Euler kinematics,
    ``psi_dot = (q sin phi + r cos phi) / cos theta`` (Beard & McLain 2012, eq. 3.3),
    held: the horizontal path is the circle of radius V_h / psi_dot through the
    message's position tangent to its course (a straight line when
    |psi_dot age| < 1e-9), the heading advances by ``psi_dot age``; attitude
    (but the heading), rates, airspeed and incidence angles are held.
    """
    for m in range(msg.shape[0]):
        for c in range(12):
            out[m, c] = msg[m, c]
        a = age_s[m]
        if not a > 0.0:  # also NaN: no extrapolation
            continue
        vn, ve, vd = velocity_ned_row(msg[m, 3], msg[m, 4], msg[m, 5], msg[m, 6], msg[m, 7], msg[m, 8])
        phi, theta = msg[m, 6], msg[m, 7]
        w = div(msg[m, 10] * math.sin(phi) + msg[m, 11] * math.cos(phi), math.cos(theta))
        turn = w * a
        if abs(turn) < 1e-9:
            out[m, 0] = msg[m, 0] + vn * a
            out[m, 1] = msg[m, 1] + ve * a
        else:
            vh = math.sqrt(vn * vn + ve * ve)
            chi0 = math.atan2(ve, vn)
            radius = vh / w
            out[m, 0] = msg[m, 0] + radius * (math.sin(chi0 + turn) - math.sin(chi0))
            out[m, 1] = msg[m, 1] + radius * (math.cos(chi0) - math.cos(chi0 + turn))
        out[m, 2] = msg[m, 2] + vd * a
        out[m, 8] = wrap_pi(msg[m, 8] + turn)


def dead_reckon(msg: np.ndarray, age_s: np.ndarray | float) -> np.ndarray:
    """(M, 12) message states extrapolated by ``age_s`` (s, scalar or (M,)): :func:`dead_reckon_kernel`."""
    msg = np.ascontiguousarray(np.atleast_2d(msg), dtype=np.float64)
    age = np.ascontiguousarray(np.broadcast_to(np.asarray(age_s, dtype=np.float64), (msg.shape[0],)))
    out = np.empty_like(msg)
    dead_reckon_kernel(msg, age, out)
    return out
