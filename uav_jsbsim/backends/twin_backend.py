"""Backend that integrates the Python twin: all members in one compiled call per step."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from uav_jsbsim.backends._jit_twin_backend import (
    PLAN_FIRST,
    SCHEMES,
    make_plan,
    twin_air_change,
    twin_rate_derivatives,
    twin_specific_force,
    twin_step,
)
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.errors import UserError
from uav_jsbsim.model import twin
from uav_jsbsim.model._jit_actuators import actuators_reset, actuators_step
from uav_jsbsim.model.actuators import ActuatorSection
from uav_jsbsim.model.environment import AirConfig, AirSample, AirSource, RecordedAir, WindField
from uav_jsbsim.model.params import AircraftParams, load_params
from uav_jsbsim.model.twin import Environment, clip_command, derivatives
from uav_jsbsim.state import N_CMD, N_STATE, as_members


class TwinBackend(Backend):
    """N members of the twin model, stepped together with RK4.

    Parameters
    ----------
    n_members : number of aircraft
    dt_s : step (s)
    params : aircraft parameters (default: parsed from ``aircraft/<aircraft>``)
    aircraft : aircraft name, used when ``params`` is not given
    params_overrides : model perturbations by :class:`AircraftParams` name, validated
        like the JSBSim backend's (:meth:`AircraftParams.with_overrides`); applied to
        ``params``
    env : environment (reference altitude, temperature offset, gravity)
    input_delay_steps : 1 (default) reproduces JSBSim's one-step input latency
        (a command acts from the next step on); 0 applies it at once.
    integrator : ``"ab2"`` (default) is the two-step Adams-Bashforth scheme that
        the JSBSim backend uses, with JSBSim's start-up (the derivative history is
        filled with the initial derivative); ``"rk4"`` is classical Runge-Kutta;
        ``"euler"`` rectangular Euler. Matching JSBSim's scheme removes the
        integrator's own error from a cross-check: Adams-Bashforth over a step
        change of a control overshoots by dt/2 times the jump in acceleration
        (0.05 rad/s in roll rate for an 0.08 rad aileron step at dt = 0.005 s),
        which RK4 does not do.
    substeps : integration sub-steps per ``dt_s`` (RK4 and Euler only)
    air : the moving air: an :class:`~uav_jsbsim.model.environment.AirConfig`
        (the mission's ``[wind]`` and member seeds: the project's own
        :class:`~uav_jsbsim.model.environment.WindField`), or any
        :class:`~uav_jsbsim.model.environment.AirSource`, e.g. a
        :class:`~uav_jsbsim.model.environment.RecordedAir` replay of the air a
        JSBSim run applied. None: still air.

    The air is handled as JSBSim handles it: sampled once per step at the new
    state, held over the next step (position rate = air-relative velocity +
    wind, damping on the air-relative rates), and its change between two steps
    applied to the air-relative velocity with the ground velocity kept
    (:func:`~uav_jsbsim.model._jit_twin.shift_air_row`). The continuous-time
    terms of a changing wind (``AirSample.wind_rate_ned_m_s2``) are for callers
    of :func:`~uav_jsbsim.model.twin.derivatives` with a known smooth field.
    """

    def __init__(
        self,
        n_members: int = 1,
        dt_s: float = 0.005,
        *,
        params: AircraftParams | None = None,
        aircraft: str = "aerosonde",
        params_overrides: Mapping[str, float] | None = None,
        env: Environment | None = None,
        input_delay_steps: int = 1,
        integrator: str = "ab2",
        substeps: int = 1,
        air: AirConfig | AirSource | None = None,
    ) -> None:
        if input_delay_steps not in (0, 1):
            raise ValueError("input_delay_steps must be 0 or 1")
        if integrator not in SCHEMES:
            raise UserError(f"unknown twin integrator '{integrator}'; use 'ab2', 'rk4' or 'euler'")
        if int(substeps) < 1:
            raise ValueError("substeps must be at least 1")
        self.integrator = integrator
        self.n_members = n = int(n_members)
        self.dt_s = float(dt_s)
        base = params if params is not None else load_params(aircraft)
        if base.table_driven:
            raise UserError(
                f"aircraft {base.name!r} is table-driven (JSBSim's own tables): there is no twin of it; "
                "fly it on the JSBSim backend"
            )
        self.params = base.with_overrides(dict(params_overrides or {}), "params_overrides")
        self.env = env or Environment()
        self.input_delay_steps = input_delay_steps
        self.substeps = int(substeps)
        #: the kernels' inputs (see _jit_twin_backend): the model they fly, as each takes it first
        #: (constants rows, environment row, layers), and the plan of a step
        self._model = (twin.constants(self.params, n), self.env.row, self.env.layers)
        self._plan = make_plan(self.dt_s, integrator, self.substeps, input_delay_steps == 0)
        self._x = np.zeros((n, N_STATE))
        #: [0] the command acting over the next step, [1] room for the one given to step()
        self._commands = np.zeros((2, n, N_CMD))
        self._f_hist = np.zeros((n, N_STATE))
        self._steps = 0
        self.air_source: AirSource | None = self._air_source(air)
        self._air: AirSample | None = None
        #: (N, 9) air rows held over the next step (zeros: still air)
        self._air_rows = np.zeros((n, 9))
        #: the surface actuators (:meth:`fit_actuators`), their coefficients (3, 3) and memories
        #: (N, 3, 3); None: ideal surfaces
        self.actuators: ActuatorSection | None = None
        self._act_coef = None
        self._act_memory = np.zeros((n, 3, 3))

    def fit_actuators(self, actuators: ActuatorSection | None) -> TwinBackend:
        """Fly the surfaces through ``actuators`` from the next :meth:`reset` on; returns the backend.

        ``first_order`` runs JSBSim's ``<actuator>`` law (lag, then rate limit, then the clip) on
        every new command before the step (:func:`~uav_jsbsim.model._jit_actuators.actuators_step`);
        None or ``ideal``: the command acts as given, within the limits.
        """
        self.actuators = None if actuators is None or actuators.ideal else actuators
        self._act_coef = None if self.actuators is None else self.actuators.coefficients(self.dt_s)
        return self

    def _air_source(self, air: AirConfig | AirSource | None) -> AirSource | None:
        if air is None:
            return None
        if isinstance(air, AirConfig):
            if air.n_members != self.n_members:
                raise ValueError(f"air has seeds for {air.n_members} members, backend has {self.n_members}")
            if air.is_still:
                return None
            b_m = float(np.max(self.params.b_m))
            return WindField(air, wingspan_m=b_m, h_ref_m=self.env.h_ref_m, dt_s=self.dt_s)
        if isinstance(air, RecordedAir) and air.n != self.n_members:
            raise ValueError(f"recorded air has {air.n} members, backend has {self.n_members}")
        return air

    def reset(self, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
        x = as_members(x0, N_STATE)
        if x.shape[0] != self.n_members:
            raise ValueError(f"x0 has {x.shape[0]} members, backend has {self.n_members}")
        self._x = np.array(x, dtype=np.float64, order="C")
        u0 = np.ascontiguousarray(
            np.broadcast_to(as_members(u0, N_CMD), (self.n_members, N_CMD)), dtype=float
        )
        self._commands[0] = clip_command(u0, self.params)
        if self.actuators is not None:  # JSBSim's first frame: the memories take the command as given
            actuators_reset(self._act_memory, u0)
        self._plan[PLAN_FIRST] = 1.0
        self._steps = 0
        self._air = None if self.air_source is None else self.air_source.reset(self._x)
        self._air_rows = twin.air_rows(self._air, self.n_members)
        return self._x

    def step(self, u: np.ndarray) -> np.ndarray:
        self._commands[1] = as_members(u, N_CMD)  # broadcasts a (1, 4) command to every member
        if self.actuators is not None:  # the surfaces' servos, before the step clips their output
            actuators_step(self._act_coef, self._act_memory, self._commands[1])
        x_new = np.empty((self.n_members, N_STATE))
        twin_step(*self._model, self._plan, self._x, self._commands, self._air_rows, self._f_hist, x_new)
        self._steps += 1
        if self.air_source is not None:
            new = self.air_source.sample(self._steps, self._steps * self.dt_s, x_new)
            n = self.n_members
            twin_air_change(
                x_new, self._air_rows, _rows3(new.wind_ned_m_s, n), _rows3(new.turbulence_pqr_rad_s, n)
            )
            if new.wind_rate_ned_m_s2 is not None:
                self._air_rows[:, 6:9] = new.wind_rate_ned_m_s2
            self._air = new
        self._x = x_new
        return x_new

    def warm_up(self) -> None:
        """Compile (or load) the step's kernels on copies: the backend's state is untouched."""
        air_warm = getattr(self.air_source, "warm_up", None)  # the wind field's sampling kernel
        if air_warm is not None:
            air_warm()
        n = self.n_members
        clip_command(np.zeros((n, N_CMD)), self.params)  # the reset's command limits
        if self.actuators is not None:
            memory, commands = np.zeros((n, 3, 3)), np.zeros((2, n, N_CMD))
            actuators_reset(memory, commands[1])
            actuators_step(self._act_coef, memory, commands[1])
        x = np.zeros((n, N_STATE))
        x[:, 3] = 20.0  # any finite state
        air = np.zeros((n, 9))
        twin_step(*self._model, self._plan.copy(), x, np.zeros((2, n, N_CMD)), air, x.copy(), x.copy())
        twin_air_change(x, air, np.ones((n, 3)), np.zeros((n, 3)))  # C order, as step() passes them

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return derivatives(as_members(x, N_STATE), as_members(u, N_CMD), self.params, self.env)

    @property
    def angular_acceleration_rad_s2(self) -> np.ndarray:
        """(N, 3) the twin's [p_dot, q_dot, r_dot] (rad/s^2) at the present state under the acting command.

        What the next step integrates, as JSBSim's ``accelerations/[pqr]dot-rad_sec2`` after its step
        (the air of the last step included).
        """
        out = np.empty((self.n_members, 3))
        x = np.ascontiguousarray(self._x, dtype=np.float64)
        # commands[0]: the last command, within the limits (the one acting over the next step)
        twin_rate_derivatives(*self._model, x, self._commands[0], self._air_rows, out)
        return out

    @property
    def surface_positions_rad(self) -> np.ndarray:
        """(N, 3) [da, de, dr] (rad) acting now: the last command within the limits (ideal actuators), or
        the actuators' output within them."""
        return self._commands[0, :, :3].copy()

    def surface_positions_into(self, out: np.ndarray) -> np.ndarray:
        """:attr:`surface_positions_rad` into ``out`` (N, 3), without allocating."""
        out[:] = self._commands[0, :, :3]
        return out

    @property
    def wind_ned_m_s(self) -> np.ndarray:
        """(N, 3) wind each member felt at the last step (its own field's, or the replayed), m/s."""
        return super().wind_ned_m_s if self._air is None else self._air.wind_ned_m_s.copy()

    @property
    def specific_force_body_m_s2(self) -> np.ndarray:
        """(N, 3) specific force (body axes, m/s^2) at the present state under the command acting:
        the model's aerodynamic and propeller forces over the mass (the air-relative state, so right
        in moving air too; the damping sees the body rates, not the turbulence's)."""
        out = np.empty((self.n_members, 3))
        x = np.ascontiguousarray(self._x, dtype=np.float64)
        # commands[0]: the last command, within the limits (the one acting over the next step)
        twin_specific_force(*self._model, x, self._commands[0], out)
        return out

    @property
    def turbulence_pqr_rad_s(self) -> np.ndarray:
        """(N, 3) turbulence angular rates (body axes) at the last step, rad/s."""
        return super().turbulence_pqr_rad_s if self._air is None else self._air.turbulence_pqr_rad_s.copy()


def _rows3(a: np.ndarray, n: int) -> np.ndarray:
    """Air values (N, 3) as the kernels take them: float64, C order (broadcast from (1, 3) or (3,))."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.shape == (n, 3):
        return a
    return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), (n, 3)))
