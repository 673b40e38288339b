"""The onboard model that dynamic inversion inverts.

Built from an :class:`~uav_jsbsim.model.params.AircraftParams` and an
:class:`~uav_jsbsim.model.twin.Environment` that may differ from the truth
model (robustness studies give the controller a perturbed copy through
``params.replace(...)``). Every number and formula comes from the twin's own
functions (:func:`~uav_jsbsim.model.twin.angular_acceleration_basis`, i.e.
:func:`~uav_jsbsim.model.twin.rate_dynamics` of the moments of
:func:`~uav_jsbsim.model.twin.aero_forces_moments`, and
:func:`~uav_jsbsim.model.twin.derivatives`); nothing is copied here.

In this model the moments are linear in the surface deflections and the rate
dynamics are affine in the moments, so

    omega_dot = F(x, throttle) + G(x) @ [da, de, dr]

exactly. ``F`` holds the deflection-free moments (static stability, damping,
propeller torque) and the gyroscopic terms; ``G`` is a full 3x3 matrix per
member because p_dot and r_dot couple through Jxz and aileron and rudder both
make roll and yaw moments.
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment, angular_acceleration_basis, clip_command, derivatives
from uav_jsbsim.state import ALPHA, BETA, P, R, Z


class OnboardModel:
    """Vectorised onboard model of N members (one row per member).

    Parameters
    ----------
    params : aircraft parameters the controller believes in (scalars or (N,) arrays)
    env : environment the controller believes in (density, gravity)
    """

    def __init__(self, params: AircraftParams, env: Environment) -> None:
        self.params = params
        self.env = env
        lo, hi = params.limit_arrays()
        #: (4,) lower and upper command limits (rad, rad, rad, 0..1)
        self.u_min = np.asarray(lo, dtype=float)
        self.u_max = np.asarray(hi, dtype=float)
        # The last derivatives call: (x, clipped u, result). A tick of the attitude
        # loop evaluates the model twice at the same state and command
        # (beta_dot_force_term, then the latency prediction); the second is a copy.
        self._last_derivatives: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def density_kg_m3(self, x: np.ndarray) -> np.ndarray:
        """Air density (kg/m^3), shape (N,), at the members' altitudes."""
        return self.env.atmosphere.density_kg_m3(self.env.altitude_m(x[:, Z]))

    def rate_affine(self, x: np.ndarray, throttle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Affine decomposition of the body-rate dynamics.

        Parameters
        ----------
        x : (N, 12) state
        throttle : (N,) throttle 0..1 (the propeller torque enters the roll moment)

        Returns
        -------
        F : (N, 3) [p_dot, q_dot, r_dot] with zero deflections (rad/s^2)
        G : (N, 3, 3) d omega_dot / d [da, de, dr] (rad/s^2 per rad); column j
            is the effect of a unit deflection of surface j
        """
        # Angular accelerations with zero deflections and with each unit deflection.
        w4 = angular_acceleration_basis(x, throttle, self.params, self.density_kg_m3(x))
        f = w4[0]
        # Moments are linear in the deflections and rate_dynamics is affine in the
        # moments, so each difference is exactly one column of G.
        g = (w4[1:] - f).transpose(1, 2, 0)
        return f, g

    def invert(
        self, x: np.ndarray, v: np.ndarray, throttle: np.ndarray, *, clip: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Dynamic inversion: deflections that make omega_dot equal ``v``.

        Parameters
        ----------
        x : (N, 12) state
        v : (N, 3) desired [p_dot, q_dot, r_dot] (rad/s^2), the virtual input
        throttle : (N,) throttle 0..1
        clip : clip the deflections to the aircraft's limits

        Returns
        -------
        delta : (N, 3) [da, de, dr] (rad) = G^-1 (v - F), clipped if ``clip``
        saturated : (N, 3) bool, which deflections hit a limit
        """
        f, g = self.rate_affine(x, throttle)
        delta = np.linalg.solve(g, (v - f)[:, :, None])[:, :, 0]
        if not clip:
            return delta, np.zeros(delta.shape, dtype=bool)
        clipped = np.clip(delta, self.u_min[:3], self.u_max[:3])
        return clipped, clipped != delta

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Full state derivative (N, 12) of the onboard model (twin's equations)."""
        u = clip_command(u, self.params)  # as derivatives() does; clipping twice changes nothing
        last = self._last_derivatives
        if (
            last is not None
            and last[0].shape == x.shape
            and last[1].shape == u.shape
            and (last[0] == x).all()
            and (last[1] == u).all()
        ):
            return last[2].copy()
        xdot = derivatives(x, u, self.params, self.env)
        self._last_derivatives = (x.copy(), u, xdot.copy())
        return xdot

    def predict(self, x: np.ndarray, u: np.ndarray, dt_s: float) -> np.ndarray:
        """State ``dt_s`` ahead by one Euler step with command ``u`` held.

        Used to compensate the backends' one-step input latency: the command
        computed now acts from the next step on, when the aircraft has already
        moved under the previous command.
        """
        if dt_s <= 0.0:
            return x
        return x + dt_s * self.derivatives(x, u)

    def beta_dot_force_term(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The part of beta_dot that is not the body-rate kinematics, shape (N,).

        The twin's wind-frame force equation is
        ``beta_dot = p sin(alpha) - r cos(alpha) + (Y + m g2 - FT cos(alpha) sin(beta)) / (m VT)``;
        this returns the last term, evaluated through the twin's ``derivatives``
        (with command ``u``) minus the rate term, so no formula is duplicated.
        """
        xdot = self.derivatives(x, u)
        a = x[:, ALPHA]
        return xdot[:, BETA] - (x[:, P] * np.sin(a) - x[:, R] * np.cos(a))
