"""State and command vectors shared by both backends, the controllers and the logger.

A state is a float array of shape ``(N, 12)`` (N members), SI units, local NED
mission frame, in the paper's variables:

====  ============  =====================================================
col   name          meaning
====  ============  =====================================================
0     ``x_m``       north position of the CG in the mission frame (m)
1     ``y_m``       east position (m)
2     ``z_m``       down position (m); ``z = -50`` is 50 m above the origin
3     ``vt_m_s``    true airspeed V_T (m/s)
4     ``alpha_rad`` angle of attack
5     ``beta_rad``  sideslip angle
6-8   ``phi_rad``, ``theta_rad``, ``psi_rad``: 3-2-1 Euler angles w.r.t. local NED
9-11  ``p_rad_s``, ``q_rad_s``, ``r_rad_s``: body angular rates
====  ============  =====================================================

A command is an array of shape ``(N, 4)``: aileron, elevator, rudder (rad,
signs of the reference airframe: positive elevator pitches the nose down),
throttle (0..1).
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim._jit_state import velocity_ned_kernel

STATE_NAMES: tuple[str, ...] = (
    "x_m", "y_m", "z_m", "vt_m_s", "alpha_rad", "beta_rad",
    "phi_rad", "theta_rad", "psi_rad", "p_rad_s", "q_rad_s", "r_rad_s",
)  # fmt: skip
COMMAND_NAMES: tuple[str, ...] = ("aileron_rad", "elevator_rad", "rudder_rad", "throttle")

X, Y, Z, VT, ALPHA, BETA, PHI, THETA, PSI, P, Q, R = range(12)
POS = slice(0, 3)
EULER = slice(6, 9)
RATES = slice(9, 12)
AIL, ELE, RUD, THR = range(4)
N_STATE = 12
N_CMD = 4


def as_members(x: np.ndarray, width: int) -> np.ndarray:
    """View ``x`` as ``(N, width)``; a single vector becomes one member."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"expected shape (N, {width}), got {np.shape(x)}")
    return arr


def dcm_elements(cf, sf, ct, st, cp, sp) -> tuple[np.ndarray, ...]:
    """The nine elements (row-major) of the body -> NED rotation for 3-2-1 Euler angles.

    Arguments are the cosines and sines of phi, theta, psi; the twin's hot path
    has them already and uses the elements directly instead of a (N, 3, 3) matrix.
    """
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )  # fmt: skip


def dcm_body_to_ned(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Rotation matrices body -> NED for 3-2-1 Euler angles, shape (N, 3, 3)."""
    elements = dcm_elements(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi))
    m = np.empty((*np.shape(phi), 9))
    for i, e in enumerate(elements):
        m[..., i] = e
    return m.reshape((*np.shape(phi), 3, 3))


def velocity_ned_m_s(x: np.ndarray) -> np.ndarray:
    """Velocity in NED (m/s), shape (N, 3), of the (N, 12) states: the air-relative velocity
    (equal to the ground velocity in still air), :func:`uav_jsbsim.kernels.frames.velocity_ned_row`."""
    x = np.asarray(x, dtype=np.float64)
    out = np.empty((x.shape[0], 3))
    velocity_ned_kernel(x, out)
    return out
