"""The onboard model that dynamic inversion inverts.

Built from an :class:`~uav_jsbsim.model.params.AircraftParams` and an
:class:`~uav_jsbsim.model.twin.Environment` that may differ from the truth
model (robustness studies give the controller a perturbed copy through
``params.replace(...)``). Every number and formula comes from the twin's own
functions (:func:`~uav_jsbsim.model.twin.angular_acceleration_basis`, i.e.
:func:`~uav_jsbsim.model.twin.rate_dynamics` of the moments of
:func:`~uav_jsbsim.model.twin.aero_forces_moments`, and
:func:`~uav_jsbsim.model.twin.derivatives`, and their compiled rows
:func:`~uav_jsbsim.model._jit_twin.basis_row` and
:func:`~uav_jsbsim.model._jit_twin.derivatives_row`, which the controllers' ticks call
through :meth:`OnboardModel.record`); nothing is copied here.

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

from uav_jsbsim.control._jit_control import Onboard, invert_rows
from uav_jsbsim.model import _jit_twin
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment, angular_acceleration_basis, clip_command, derivatives
from uav_jsbsim.state import Z


class OnboardModel:
    """Onboard model of N members (one row per member).

    Parameters
    ----------
    params : aircraft parameters the controller believes in (scalars or (N,) arrays)
    env : environment the controller believes in (density, gravity); the stock
        :class:`~uav_jsbsim.model.twin.Environment` (the kernels read its numbers, not its methods)
    """

    def __init__(self, params: AircraftParams, env: Environment) -> None:
        self.params = params
        self.env = env
        self._env_row = _jit_twin.environment_row(env)
        self._layers = _jit_twin.layer_table(env.atmosphere)
        self._records: dict[int, Onboard] = {}

    def record(self, n_members: int, delay_s: float = 0.0) -> Onboard:
        """The model of ``n_members`` members as the kernels read it, predicting ``delay_s`` (s) ahead.

        Raises
        ------
        ValueError
            When per-member parameter arrays do not have ``n_members`` rows.
        """
        rec = self._records.get(n_members)
        if rec is None:
            consts = _jit_twin.constants_rows(self.params, n_members)
            if consts is None:
                raise ValueError(
                    f"the onboard model's per-member parameter arrays do not have {n_members} rows "
                    "(one per member)"
                )
            rec = self._records[n_members] = Onboard(consts, self._env_row, self._layers, 0.0)
        return rec._replace(delay_s=float(delay_s))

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
        self, x: np.ndarray, v: np.ndarray, throttle: np.ndarray, u_hold: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Dynamic inversion: deflections that make omega_dot equal ``v`` (the law of the controllers' ticks).

        Parameters
        ----------
        x : (N, 12) state
        v : (N, 3) desired [p_dot, q_dot, r_dot] (rad/s^2), the virtual input
        throttle : (N,) throttle 0..1
        u_hold : (N, >= 3) deflections (rad) kept where G is singular (default zeros)

        Returns
        -------
        delta : (N, 3) [da, de, dr] (rad) = G^-1 (v - F), clipped to the aircraft's limits
        saturated : (N, 3) bool, which deflections hit a limit (all three where G is singular)
        """
        x = np.ascontiguousarray(x, dtype=float)
        n = x.shape[0]
        hold = np.zeros((n, 3)) if u_hold is None else np.ascontiguousarray(u_hold, dtype=float)
        v = np.ascontiguousarray(np.broadcast_to(v, (n, 3)), dtype=float)
        thr = np.ascontiguousarray(np.broadcast_to(throttle, (n,)), dtype=float)
        u, saturated = invert_rows(tuple(self.record(n)), x, v, thr, hold)
        return u[:, :3], saturated

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Full state derivative (N, 12) of the onboard model (twin's equations)."""
        return derivatives(x, clip_command(u, self.params), self.params, self.env)
