"""Dynamic inversion: body-rate inner loop and attitude/sideslip outer loop (paper, Fig. 13).

Inner loop
    The onboard model gives ``omega_dot = F(x, throttle) + G(x) delta``
    (:class:`~uav_jsbsim.control.onboard.OnboardModel`). For a virtual input
    v (the wanted [p_dot, q_dot, r_dot]) the deflections
    ``delta = G^-1 (v - F)`` make each axis an integrator ``omega_dot = v``
    (exactly when onboard and truth models agree and no surface saturates).
    :class:`RateDI` closes it with a proportional rate loop
    ``v = K_omega (omega_ref - omega)``, so each axis becomes a first-order lag
    with time constant 1/K_omega; :class:`~uav_jsbsim.control.mpc.RateMPC`
    plans v with preview instead.

Outer loop
    :class:`AttitudeDI` chooses the wanted phi_dot, theta_dot, beta_dot by PI
    laws on the errors of phi, theta, beta and inverts the kinematics to get
    the body-rate command (see :func:`~uav_jsbsim.control._jit_attitude.attitude_rates_rows`),
    which the inner loop (DI + P, or DI + MPC) tracks.

Input latency
    Both backends apply a command one step late (it acts on the motion from
    t_{k+1} on). With ``input_delay_s > 0`` the controllers predict the state
    that far ahead with the onboard model (one Euler step under the previous
    command) and invert at the predicted state, which removes the delay from
    the loop as far as the model is right. With ``input_delay_s = 0`` the
    discrete DI-P loop is ``omega_{k+2} = omega_{k+1} + dt K (r - omega_k)``:
    stable for K dt < 1 and well damped (real poles) for K dt < 1/4; the
    default K = 20 1/s at dt = 5 ms gives K dt = 0.1, poles 0.887 and 0.113.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uav_jsbsim.control._jit_attitude import (
    AttitudeGains,
    OuterOut,
    attitude_di_tick,
    attitude_outer,
)
from uav_jsbsim.control._jit_control import DIOut, rate_di_tick
from uav_jsbsim.control.airspeed import KI_AIRSPEED_1_M, KP_AIRSPEED_S_M
from uav_jsbsim.control.base import Controller, Reference, StepInfo
from uav_jsbsim.control.mpc import rate_mpc_from_options
from uav_jsbsim.control.surface_loop import SurfaceLoop, as_f64, attitude_reference, rate_reference
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import N_STATE, RATES, as_members
from uav_jsbsim.validate import per_axis

__all__ = [
    "KI_ATT_1_S2",
    "K_ATT_1_S",
    "K_RATE_1_S",
    "RATE_CMD_MAX_RAD_S",
    "AttitudeDI",
    "RateDI",
]

#: Default rate-loop gain K_omega of :class:`RateDI` per axis (1/s): a 0.05 s
#: first-order response of p, q and r.
K_RATE_1_S = (20.0, 20.0, 20.0)
#: Default proportional gains of the attitude DI on [phi, theta, beta] (1/s),
#: five times slower than the rate loop so the loops stay separated.
K_ATT_1_S = (4.0, 4.0, 4.0)
#: Default integral gains (1/s^2): k^2 / 4 gives a critically damped
#: s^2 + k s + ki of the inverted (integrator) attitude dynamics.
KI_ATT_1_S2 = (4.0, 4.0, 4.0)
#: Default bound on the body-rate command of the attitude DI (rad/s).
RATE_CMD_MAX_RAD_S = (1.5, 1.0, 1.0)


class RateDI(SurfaceLoop):
    """Dynamic inversion with a proportional body-rate loop.

    ``v = K_omega (omega_ref - omega)``, ``delta = G^-1 (v - F)``, one compiled call per tick
    (:func:`uav_jsbsim.control._jit_control.rate_di_tick`). Where ``G`` is singular the last
    deflections are held.

    Parameters
    ----------
    params, env : onboard model
    n_members : number of members
    dt_s : control period (s)
    k_rate_1_s : K_omega per axis (1/s), default :data:`K_RATE_1_S`
    input_delay_s : latency compensation (s), see the module docstring
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains

    Reference fields used: ``rates_rad_s`` (column 0), ``airspeed_m_s``.
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float = 0.005,
        k_rate_1_s: float | Sequence[float] = K_RATE_1_S,
        input_delay_s: float = 0.0,
        kp_airspeed_s_m: float = KP_AIRSPEED_S_M,
        ki_airspeed_1_m: float = KI_AIRSPEED_1_M,
    ) -> None:
        super().__init__(
            params=params,
            env=env,
            n_members=n_members,
            dt_s=dt_s,
            input_delay_s=input_delay_s,
            kp_airspeed_s_m=kp_airspeed_s_m,
            ki_airspeed_1_m=ki_airspeed_1_m,
        )
        self.k_rate_1_s = per_axis("k_rate_1_s", k_rate_1_s, allow_zero=False)

    def _tick(self, x: np.ndarray, omega_ref: np.ndarray, ref: Reference) -> DIOut:
        """The compiled tick on fresh outputs; nothing of the controller is written."""
        out = DIOut.empty(self.n_members)
        rate_di_tick(
            self.onboard_args,
            self.airspeed.loop_args,
            self.k_rate_1_s,
            x,
            omega_ref,
            self._airspeed_ref(ref),
            self._u_prev,
            self.airspeed.integral_m,
            tuple(out),
        )
        return out

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        omega_ref = as_f64(rate_reference(ref, self.n_members)[:, 0, :])
        out = self._tick(x, omega_ref, ref)
        self.airspeed.commit(out.air_integral)
        self._u_prev = out.u
        info = StepInfo.empty(self.n_members)
        info.rate_cmd_rad_s = omega_ref.copy()
        info.extra = {"v_rad_s2": out.v, "di_saturated": out.saturated}
        return out.u.copy(), info


class AttitudeDI(Controller):
    """Outer PI dynamic inversion of phi, theta, beta on top of a rate inner loop.

    Wanted rates of the controlled variables (PI on the errors e = ref - y)::

        [phi_dot, theta_dot, beta_dot]_d = K e + K_i integral(e)

    and the body rates that produce them, from the Euler kinematics and the
    twin's wind-frame sideslip equation::

        phi_dot   = p + tan(theta) (q sin(phi) + r cos(phi))
        theta_dot = q cos(phi) - r sin(phi)
        beta_dot  = p sin(alpha) - r cos(alpha) + h(x, u)
        h = (Y + m g2 - FT cos(alpha) sin(beta)) / (m VT)

    i.e. ``M(x) [p, q, r] = [phi_dot_d, theta_dot_d, beta_dot_d - h]`` with
    ``M = [[1, tan(theta) sin(phi), tan(theta) cos(phi)], [0, cos(phi), -sin(phi)],
    [sin(alpha), 0, -cos(alpha)]]``, ``det M = -(cos(phi) cos(alpha) + tan(theta) sin(alpha))``.
    h is taken from the onboard model at the current state and last command
    (it depends weakly on the deflections through CY_da, CY_dr; the integrator
    absorbs the difference). M is singular only near cos(phi) cos(alpha)
    cos(theta) + sin(theta) sin(alpha) = 0 (bank near 90 deg) and at theta =
    +-90 deg (Euler singularity); there the rate command is held at its last
    value. The command is clipped to ``rate_cmd_max_rad_s``; the integrators
    of a clipped member stop (anti-windup). The law is
    :func:`uav_jsbsim.control._jit_attitude.attitude_outer`; with a RateDI inner loop
    both run in one compiled call per tick.

    Parameters
    ----------
    params, env : onboard model
    n_members : number of members
    dt_s : control period (s)
    k_att_1_s : proportional gains on [phi, theta, beta] errors (1/s)
    ki_att_1_s2 : integral gains (1/s^2)
    rate_cmd_max_rad_s : bound on |p_c|, |q_c|, |r_c| (rad/s)
    inner : ``"di"`` (:class:`RateDI`), ``"mpc"`` (:class:`~uav_jsbsim.control.mpc.RateMPC`), or a
        rate loop built by the caller (a :class:`~uav_jsbsim.control.surface_loop.SurfaceLoop`, e.g.
        :class:`~uav_jsbsim.control.indi.RateINDI`; ``inner_options`` then unused)
    inner_options : keyword arguments of the inner controller (its gains,
        ``input_delay_s``, airspeed gains, MPC weights and solver)

    Reference fields used: ``attitude_rad`` (N, 3) [phi, theta, beta], ``airspeed_m_s``.
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float = 0.005,
        k_att_1_s: float | Sequence[float] = K_ATT_1_S,
        ki_att_1_s2: float | Sequence[float] = KI_ATT_1_S2,
        rate_cmd_max_rad_s: float | Sequence[float] = RATE_CMD_MAX_RAD_S,
        inner: str | SurfaceLoop = "di",
        inner_options: Mapping[str, Any] | None = None,
    ) -> None:
        self.k_att_1_s = per_axis("k_att_1_s", k_att_1_s)
        self.ki_att_1_s2 = per_axis("ki_att_1_s2", ki_att_1_s2)
        self.rate_cmd_max_rad_s = per_axis("rate_cmd_max_rad_s", rate_cmd_max_rad_s, allow_zero=False)
        options = dict(inner_options or {})
        common = {"params": params, "env": env, "n_members": n_members, "dt_s": dt_s}
        if inner == "di":
            self.inner: SurfaceLoop = RateDI(**common, **options)
        elif inner == "mpc":
            options.setdefault("ts_s", dt_s)
            self.inner = rate_mpc_from_options(options, **common)
        elif isinstance(inner, SurfaceLoop):  # a rate loop built by the caller (the INDI kinds)
            self.inner = inner
        else:
            raise ValueError(f"inner loop must be 'di' or 'mpc', got {inner!r}")
        self.dt_s = self.inner.dt_s
        self.n_members = self.inner.n_members
        self.model = self.inner.model
        #: the inner loop's own log columns (INDI's), logged through the outer loop
        self.log_columns = tuple(getattr(self.inner, "log_columns", ()))
        self._inner_di = isinstance(self.inner, RateDI)
        k_rate = self.inner.k_rate_1_s if self._inner_di else np.zeros(3)
        #: the outer loop's settings as the kernels read them
        self.gains = AttitudeGains(
            self.k_att_1_s, self.ki_att_1_s2, self.rate_cmd_max_rad_s, float(self.dt_s), k_rate
        )
        self._gains_args = tuple(self.gains)
        self._integral = np.zeros((self.n_members, 3))
        self._rate_cmd = np.zeros((self.n_members, 3))

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        self.inner.reset(x0, u_trim)
        self._integral = np.zeros((self.n_members, 3))
        x0 = np.broadcast_to(as_members(x0, N_STATE), (self.n_members, N_STATE))
        self._rate_cmd = x0[:, RATES].copy()

    def _attitude_ref(self, x: np.ndarray, ref: Reference, *, required: bool = True) -> np.ndarray:
        return attitude_reference(x, ref, self.n_members, "AttitudeDI", required)

    def _tick(self, x: np.ndarray, att_ref: np.ndarray, ref: Reference) -> tuple[OuterOut, DIOut | None]:
        """The compiled outer loop (and, with a RateDI, its tick) on fresh outputs: nothing is written."""
        inner, n = self.inner, self.n_members
        out = OuterOut.empty(n)
        if not self._inner_di:
            attitude_outer(
                inner.onboard_args,
                self._gains_args,
                x,
                att_ref,
                self._integral,
                self._rate_cmd,
                inner.last_command,
                tuple(out),
            )
            return out, None
        inner_out = DIOut.empty(n)
        memory = (self._integral, self._rate_cmd, inner.last_command, inner.airspeed.integral_m)
        attitude_di_tick(
            inner.onboard_args,
            inner.airspeed.loop_args,
            self._gains_args,
            x,
            att_ref,
            inner._airspeed_ref(ref),
            memory,
            tuple(out),
            tuple(inner_out),
        )
        return out, inner_out

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:
        """Compile (or load) the ticks (a rate reference of the present rates): nothing is written."""
        x = self.inner._members(x)
        self.inner.warm_up(x, Reference(airspeed_m_s=ref.airspeed_m_s, rates_rad_s=x[:, None, RATES]))
        self._tick(x, self._attitude_ref(x, ref, required=False), ref)

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self.inner._members(x)
        out, inner_out = self._tick(x, self._attitude_ref(x, ref), ref)
        self._integral, self._rate_cmd = out.integral, out.clipped
        inner = self.inner
        if inner_out is not None:
            inner.airspeed.commit(inner_out.air_integral)
            inner._u_prev = inner_out.u
            u = inner_out.u.copy()
            info = StepInfo.empty(self.n_members)
            info.extra = {"v_rad_s2": inner_out.v, "di_saturated": inner_out.saturated}
        else:
            inner_ref = Reference(airspeed_m_s=ref.airspeed_m_s, rates_rad_s=out.clipped[:, None, :])
            u, info = inner.step(t_s, x, inner_ref)
        info.rate_cmd_rad_s = out.clipped.copy()
        info.extra["attitude_rate_wanted"] = out.wanted
        return u, info
