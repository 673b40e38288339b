"""Backend that integrates the Python twin (vectorised over members)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from uav_jsbsim import _jit
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.backends._jit_twin_backend import twin_ab2_air_step, twin_ab2_step, twin_air_shift_wrap
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.errors import UserError
from uav_jsbsim.model import _jit_twin
from uav_jsbsim.model.environment import AirConfig, AirSample, AirSource, RecordedAir, WindField
from uav_jsbsim.model.params import AircraftParams, load_params
from uav_jsbsim.model.twin import Environment, clip_command, derivatives, rk4_step, shift_air_velocity
from uav_jsbsim.state import N_CMD, N_STATE, PSI, as_members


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
    (:func:`~uav_jsbsim.model.twin.shift_air_velocity`). The continuous-time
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
        if integrator not in ("ab2", "rk4", "euler"):
            raise UserError(f"unknown twin integrator '{integrator}'; use 'ab2', 'rk4' or 'euler'")
        self.integrator = integrator
        self.n_members = int(n_members)
        self.dt_s = float(dt_s)
        base = params if params is not None else load_params(aircraft)
        self.params = base.with_overrides(dict(params_overrides or {}), "params_overrides")
        self.env = env or Environment()
        self.input_delay_steps = input_delay_steps
        self.substeps = int(substeps)
        self._x = np.zeros((self.n_members, N_STATE))
        self._u_active = np.zeros((self.n_members, N_CMD))
        self._f_prev: np.ndarray | None = None
        self._steps = 0
        self.air_source: AirSource | None = self._air_source(air)
        self._air: AirSample | None = None
        #: the compiled still-air AB2 step's constants (consts, env, layers), or None (numpy's step)
        self._jit = self._jit_inputs(moving=False)
        #: the same for the compiled AB2 step in moving air (the air source is sampled in numpy)
        self._jit_air = self._jit_inputs(moving=True)

    def _jit_inputs(self, moving: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """What the compiled step needs, when it computes exactly what :meth:`step` does.

        Adams-Bashforth 2 in still air (``moving=False``) or with an air source (``moving=True``),
        the stock environment and parameters that fit N (see :mod:`uav_jsbsim.model._jit_twin`);
        anything else steps with numpy.
        """
        if not (_jit.ENABLED and self.integrator == "ab2" and (self.air_source is not None) == moving):
            return None
        if not _jit_twin.supports(self.env):
            return None
        consts = _jit_twin.constants_rows(self.params, self.n_members)
        if consts is None:
            return None
        return consts, _jit_twin.environment_row(self.env), _jit_twin.layer_table(self.env.atmosphere)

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
        self._x = as_members(x0, N_STATE).copy()
        if self._x.shape[0] != self.n_members:
            raise ValueError(f"x0 has {self._x.shape[0]} members, backend has {self.n_members}")
        self._u_active = clip_command(as_members(u0, N_CMD), self.params).copy()
        self._f_prev = None
        self._steps = 0
        self._air = None if self.air_source is None else self.air_source.reset(self._x)
        return self._x

    def step(self, u: np.ndarray) -> np.ndarray:
        if self._jit is not None:
            return self._step_jit(u)
        if self._jit_air is not None and self._air is not None:
            return self._step_jit_air(u)
        return self._step_numpy(u)

    def _step_numpy(self, u: np.ndarray) -> np.ndarray:
        """:meth:`step` with numpy: every integrator, still or moving air (the reference)."""
        u = clip_command(as_members(u, N_CMD), self.params)
        if self.input_delay_steps == 0:
            self._u_active = u
        x = self._x
        air = self._air
        if self.integrator == "ab2":
            f = derivatives(x, self._u_active, self.params, self.env, air=air)
            f_prev = f if self._f_prev is None else self._f_prev
            x = x + self.dt_s * (1.5 * f - 0.5 * f_prev)
            self._f_prev = f
        else:
            h = self.dt_s / self.substeps
            for _ in range(self.substeps):
                if self.integrator == "rk4":
                    x = rk4_step(x, self._u_active, h, self.params, self.env, air)
                else:
                    x = x + h * derivatives(x, self._u_active, self.params, self.env, air=air)
        self._steps += 1
        if air is not None:
            new = self.air_source.sample(self._steps, self._steps * self.dt_s, x)
            delta = new.wind_ned_m_s - air.wind_ned_m_s
            if delta.any():  # a steady wind leaves the air-relative state exactly as in still air
                x = shift_air_velocity(x, delta)
            self._air = new
        # Keep psi in (-pi, pi] like JSBSim reports it.
        x[:, PSI] = wrap_pi(x[:, PSI])
        self._x = x
        self._u_active = u
        return self._x

    def warm_up(self) -> None:
        """Compile (or load) the compiled step on copies: the backend's state is untouched."""
        air_warm = getattr(self.air_source, "warm_up", None)  # the wind field's sampling kernel
        if air_warm is not None:
            air_warm()
        jit = self._jit if self._jit is not None else self._jit_air
        if jit is None:
            return
        n = self.n_members
        x = np.zeros((n, N_STATE))
        x[:, 3] = 20.0  # any finite state
        u = np.zeros((n, N_CMD))
        consts, env, layers = jit
        out = np.empty((n, N_STATE)), np.empty((n, N_STATE)), np.empty((n, N_CMD))
        if self._jit is not None:
            twin_ab2_step(x, u, u, False, x, True, consts, env, layers, self.dt_s, *out)
            return
        air = np.zeros((n, 3))
        twin_ab2_air_step(x, u, u, False, x, True, consts, env, layers, self.dt_s, air, air, False, air, *out)
        twin_air_shift_wrap(out[0], air + 1.0, air)

    def _jit_command(self, u: np.ndarray) -> np.ndarray:
        """The command as the compiled steps take it: (N, 4) float64, C order (and ``_u_active`` so)."""
        u = as_members(u, N_CMD)
        n = self.n_members
        if u.shape[0] != n or u.dtype != np.float64 or not u.flags.c_contiguous:
            u = np.ascontiguousarray(np.broadcast_to(u, (n, N_CMD)), dtype=np.float64)
        if self._u_active.shape != (n, N_CMD):  # a (1, 4) start command for every member
            self._u_active = np.ascontiguousarray(np.broadcast_to(self._u_active, (n, N_CMD)))
        return u

    def _step_jit(self, u: np.ndarray) -> np.ndarray:
        """:meth:`step` in still air with AB2, in one compiled call (the same bits)."""
        u = self._jit_command(u)
        n = self.n_members
        consts, env, layers = self._jit
        first = self._f_prev is None
        x_new, f, u_clipped = np.empty((n, N_STATE)), np.empty((n, N_STATE)), np.empty((n, N_CMD))
        twin_ab2_step(
            self._x, self._u_active, u, self.input_delay_steps == 0, f if first else self._f_prev, first,
            consts, env, layers, self.dt_s, x_new, f, u_clipped,
        )  # fmt: skip
        self._f_prev = f
        self._steps += 1
        self._x = x_new
        self._u_active = u_clipped
        return x_new

    def _step_jit_air(self, u: np.ndarray) -> np.ndarray:
        """:meth:`step` in moving air with AB2: two compiled calls around the air source's sample.

        The derivatives with the held air and the AB2 update in one call, then the air sampled
        at the new state (a :class:`WindField` in one compiled call of its own, numpy drawing the
        turbulence's random numbers; other sources in Python), then the wind's
        change applied and psi wrapped in the second; the same bits as :meth:`_step_numpy`.
        """
        n = self.n_members
        air = self._air
        wind, pqr = _air_rows(air.wind_ned_m_s, n), _air_rows(air.turbulence_pqr_rad_s, n)
        rate = None if air.wind_rate_ned_m_s2 is None else _air_rows(air.wind_rate_ned_m_s2, n)
        if wind is None or pqr is None or (rate is None and air.wind_rate_ned_m_s2 is not None):
            return self._step_numpy(u)  # air arrays of another shape: numpy broadcasts them
        u = self._jit_command(u)
        consts, env, layers = self._jit_air
        first = self._f_prev is None
        x_new, f, u_clipped = np.empty((n, N_STATE)), np.empty((n, N_STATE)), np.empty((n, N_CMD))
        twin_ab2_air_step(
            self._x, self._u_active, u, self.input_delay_steps == 0, f if first else self._f_prev, first,
            consts, env, layers, self.dt_s, wind, pqr, rate is not None, wind if rate is None else rate,
            x_new, f, u_clipped,
        )  # fmt: skip
        self._f_prev = f
        self._steps += 1
        new = self.air_source.sample(self._steps, self._steps * self.dt_s, x_new)
        wind_new = _air_rows(new.wind_ned_m_s, n)
        if wind_new is not None:
            twin_air_shift_wrap(x_new, wind_new, wind)
        else:  # the numpy code's broadcasting
            delta = new.wind_ned_m_s - air.wind_ned_m_s
            if delta.any():
                x_new = shift_air_velocity(x_new, delta)
            x_new[:, PSI] = wrap_pi(x_new[:, PSI])
        self._air = new
        self._x = x_new
        self._u_active = u_clipped
        return x_new

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return derivatives(as_members(x, N_STATE), as_members(u, N_CMD), self.params, self.env)

    @property
    def wind_ned_m_s(self) -> np.ndarray:
        """(N, 3) wind each member felt at the last step (its own field's, or the replayed), m/s."""
        if self._air is None:
            return np.zeros((self.n_members, 3))
        return self._air.wind_ned_m_s.copy()

    @property
    def turbulence_pqr_rad_s(self) -> np.ndarray:
        """(N, 3) turbulence angular rates (body axes) at the last step, rad/s."""
        if self._air is None:
            return np.zeros((self.n_members, 3))
        return self._air.turbulence_pqr_rad_s.copy()

    @property
    def time_s(self) -> float:
        return self._steps * self.dt_s


def _air_rows(a: np.ndarray, n: int) -> np.ndarray | None:
    """``a`` as the compiled step takes air values: (n, 3) float64 in C order; None if not (n, 3)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.shape == (n, 3):
        return a
    a = np.asarray(a)
    if a.shape != (n, 3) or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        return None
    return np.ascontiguousarray(a, dtype=np.float64)
