"""Incremental nonlinear dynamic inversion (INDI) of the body rates, with a P loop or the paper's MPC on top.

``delta = delta0 + G^-1 (nu - omega_dot0)`` (Sieberling, Chu & Mulder 2010; Smeur, Chu & de Croon
2016): only the control effectiveness ``G`` has to be known; every other moment is in the
measured angular acceleration ``omega_dot0``. The law and its filters are
:mod:`uav_jsbsim.control._jit_indi` (one compiled call per tick in the closed form).

Settings (``[controller.gains]``, :class:`IndiGains`):

``angular_acceleration``
    ``"filtered"`` (default, realistic): the measured rates (the ``x`` handed to
    :meth:`RateINDI.step`, so an estimator's rates when one feeds the controller) differentiated
    through a second-order Butterworth low-pass of ``filter_cutoff_hz``, the same filter on the
    surface positions (Smeur 2016's synchronisation); ``"backend"``: the backend's own value
    (JSBSim ``accelerations/[pqr]dot-rad_sec2``, the twin's derivative) and present surfaces, an
    ideal reference.
``effectiveness``
    ``"onboard"`` (default): the onboard model's G at the present flight condition;
    ``"identified"``: identified on the flown model at reset (finite differences of its
    moments at five airspeeds, :mod:`uav_jsbsim.analysis.effectiveness`) and scheduled with
    the dynamic pressure, so no aerodynamic model is used at all.

The surface positions are read from the backend (JSBSim ``fcs/*-pos-rad``) through the
read-only :class:`~uav_jsbsim.backends.base.PlantOutputs` handed over at build time; without
one (a controller built alone) they are the last command within the limits (ideal actuators).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from uav_jsbsim.analysis.effectiveness import identify_effectiveness
from uav_jsbsim.backends.base import PlantOutputs
from uav_jsbsim.control._jit_indi import (
    SOURCE_BACKEND,
    SOURCE_FILTERED,
    IndiLoop,
    IndiOut,
    butterworth2,
    indi_command,
    indi_mpc_tick,
    indi_p_tick,
)
from uav_jsbsim.control.airspeed import KI_AIRSPEED_1_M, KP_AIRSPEED_S_M
from uav_jsbsim.control.base import STATUS_NONE, Reference, StepInfo
from uav_jsbsim.control.di import K_RATE_1_S
from uav_jsbsim.control.mpc import IntegratorMPC, MPCSettings, horizon_columns
from uav_jsbsim.control.surface_loop import SurfaceLoop, as_f64, rate_reference
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import N_STATE, RATES, as_members
from uav_jsbsim.validate import per_axis

__all__ = [
    "ACCELERATION_SOURCES",
    "EFFECTIVENESS_SOURCES",
    "FILTER_CUTOFF_HZ",
    "INDI_LOG_COLUMNS",
    "IndiGains",
    "IndiMPCGains",
    "RateINDI",
    "RateINDIMPC",
]

#: ``controller.gains.angular_acceleration`` values and their kernel codes
ACCELERATION_SOURCES = {"filtered": SOURCE_FILTERED, "backend": SOURCE_BACKEND}
#: ``controller.gains.effectiveness`` values
EFFECTIVENESS_SOURCES = ("onboard", "identified")
#: Default cutoff of the rate-derivative filter (Hz): its group delay (about 0.225 / f_c = 11 ms)
#: is a fifth of the 20 1/s rate loop's time constant; at 200 Hz the Nyquist limit is 100 Hz.
FILTER_CUTOFF_HZ = 20.0
#: The log columns of the INDI kinds: the angular-acceleration estimate and the increment
INDI_LOG_COLUMNS = (
    "p_dot_est_rad_s2", "q_dot_est_rad_s2", "r_dot_est_rad_s2",
    "aileron_inc_rad", "elevator_inc_rad", "rudder_inc_rad",
)  # fmt: skip


def _choice(name: str, value: object, allowed: Sequence[str]) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(
            f"controller.gains.{name} must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}"
        )


@dataclass(frozen=True)
class IndiMPCGains:
    """The gains of ``indi_mpc`` (its ``[controller.gains]``).

    Parameters
    ----------
    angular_acceleration : ``"filtered"`` (default) or ``"backend"`` (see the module docstring)
    filter_cutoff_hz : cutoff of the second-order filter (Hz), within (0, 0.4 / dt): below
        Nyquist with room for the prewarping; used with ``"filtered"``
    effectiveness : ``"onboard"`` (default) or ``"identified"``
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains
    """

    angular_acceleration: str = "filtered"
    filter_cutoff_hz: float = FILTER_CUTOFF_HZ
    effectiveness: str = "onboard"
    kp_airspeed_s_m: float = KP_AIRSPEED_S_M
    ki_airspeed_1_m: float = KI_AIRSPEED_1_M

    def __post_init__(self) -> None:
        _choice("angular_acceleration", self.angular_acceleration, tuple(ACCELERATION_SOURCES))
        _choice("effectiveness", self.effectiveness, EFFECTIVENESS_SOURCES)
        fc = self.filter_cutoff_hz
        if isinstance(fc, bool) or not isinstance(fc, int | float) or not (fc > 0.0 and np.isfinite(fc)):
            raise ValueError(
                f"controller.gains.filter_cutoff_hz must be a positive number of Hz (e.g. 20), got {fc!r}"
            )

    def check_rate(self, dt_s: float) -> None:
        """Refuse a cutoff at or beyond 0.4 / dt (Hz): the filter cannot be discretised there."""
        top = 0.4 / dt_s
        if self.filter_cutoff_hz >= top:
            raise ValueError(
                f"controller.gains.filter_cutoff_hz must be below 0.4 / dt = {top:g} Hz at the control "
                f"period {dt_s:g} s, got {self.filter_cutoff_hz!r}; lower it (20 Hz is the default)"
            )


@dataclass(frozen=True)
class IndiGains(IndiMPCGains):
    """The gains of ``indi``: those of :class:`IndiMPCGains` and the P rate loop's ``k_rate_1_s``.

    Parameters
    ----------
    k_rate_1_s : K_omega of ``nu = K_omega (omega_ref - omega_pred)`` per axis (1/s, positive;
        default 20, a 0.05 s first-order rate response)
    """

    k_rate_1_s: float | Sequence[float] = K_RATE_1_S

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            per_axis("k_rate_1_s", self.k_rate_1_s, allow_zero=False)
        except ValueError as exc:
            raise ValueError(f"controller.gains.{exc}") from None


class RateINDI(SurfaceLoop):
    """INDI body-rate loop with ``nu = K_omega (omega_ref - omega_pred)`` (kind ``indi``).

    Parameters
    ----------
    params, env : the onboard model (its G with ``effectiveness = "onboard"``; the limits)
    n_members : number of members
    dt_s : control period (s)
    input_delay_s : latency (s): the rates are predicted ``omega + delay * omega_dot0``
    gains : :class:`IndiGains`
    outputs : the backend's read-only outputs (surface positions; ``omega_dot0`` with
        ``angular_acceleration = "backend"``; the flown model with ``effectiveness = "identified"``)

    Reference fields used: ``rates_rad_s`` (column 0), ``airspeed_m_s``.
    """

    GAINS = IndiGains
    log_columns = INDI_LOG_COLUMNS

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float = 0.005,
        input_delay_s: float = 0.0,
        gains: IndiMPCGains = IndiGains(),
        outputs: PlantOutputs | None = None,
    ) -> None:
        super().__init__(
            params=params, env=env, n_members=n_members, dt_s=dt_s, input_delay_s=input_delay_s,
            kp_airspeed_s_m=gains.kp_airspeed_s_m, ki_airspeed_1_m=gains.ki_airspeed_1_m,
        )  # fmt: skip
        gains.check_rate(self.dt_s)
        for setting, value in (("angular_acceleration", "backend"), ("effectiveness", "identified")):
            if getattr(gains, setting) == value and outputs is None:
                raise ValueError(
                    f"controller.gains.{setting} = {value!r} needs the backend's measured outputs, and this "
                    f"controller was built without them; build it through the mission (or pass outputs=)"
                )
        if outputs is not None and outputs.n_members != self.n_members:
            raise ValueError(f"outputs has {outputs.n_members} members, controller has {self.n_members}")
        self.outputs = outputs
        b, a = butterworth2(float(gains.filter_cutoff_hz), self.dt_s)
        k_rate = per_axis("k_rate_1_s", getattr(gains, "k_rate_1_s", K_RATE_1_S), allow_zero=False)
        n = self.n_members
        #: the tick's settings as the kernels read them (the identified table filled on reset)
        self.loop = IndiLoop(
            float(self.dt_s), float(self.input_delay_s), ACCELERATION_SOURCES[gains.angular_acceleration],
            b, a, gains.effectiveness == "identified", np.ones((n, 1)), np.zeros((n, 1, 3, 3)), k_rate,
        )  # fmt: skip
        self._loop_args = tuple(self.loop)
        self._identified: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._filters = np.zeros((n, 2, 4, 3))
        self._surfaces_prev = np.zeros((n, 3))
        self._nu_prev = np.zeros((n, 3))
        #: StepInfo's solve time, iterations and status of a step without MPC (read-only, shared)
        self._info_constants = (np.zeros(n), np.zeros(n, dtype=int), np.full(n, STATUS_NONE, dtype=int))
        for a in self._info_constants:
            a.flags.writeable = False
        self._allocate(1)

    def _allocate(self, horizon: int) -> None:
        """Two sets of the tick's outputs and surface reads, used in turn: a tick reads the memories
        (filters, last move) the previous tick wrote into the other set, and allocates nothing."""
        n = self.n_members
        self._outs = (IndiOut.empty(n, horizon), IndiOut.empty(n, horizon))
        self._out_args = tuple(tuple(o) for o in self._outs)
        self._surface_reads = (np.zeros((n, 3)), np.zeros((n, 3)))
        self._turn = 0

    def _next(self, fresh: bool) -> tuple[IndiOut, tuple, np.ndarray]:
        """The output set, its tuple and the surfaces' array of this tick (``fresh``: new ones, for
        a warm-up that must not touch the controller)."""
        if fresh:
            out = IndiOut.empty(self.n_members, self._outs[0].plan_v.shape[2])
            return out, tuple(out), self._surfaces(np.zeros((self.n_members, 3)))
        self._turn ^= 1
        k = self._turn
        return self._outs[k], self._out_args[k], self._surfaces(self._surface_reads[k])

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        super().reset(x0, u_trim)
        n = self.n_members
        x0 = np.ascontiguousarray(np.broadcast_to(as_members(x0, N_STATE), (n, N_STATE)), dtype=float)
        surfaces = self._surfaces(np.zeros((n, 3)))
        if not np.all(np.isfinite(surfaces)):
            raise ValueError("the backend does not report its surface positions, which INDI needs")
        # The filters at rest on the present rates and surfaces: no transient from a cold start.
        self._filters = np.empty((n, 2, 4, 3))
        self._filters[:, 0] = x0[:, None, RATES]
        self._filters[:, 1] = surfaces[:, None, :]
        self._surfaces_prev = surfaces.copy()
        self._nu_prev = np.zeros((n, 3))
        if self.loop.identified:
            self._identify(x0)

    def _identify(self, x0: np.ndarray) -> None:
        """G / qbar of the flown model about the reset's state and trim (cached per state)."""
        key = x0.tobytes() + self._u_prev.tobytes()
        if key not in self._identified:
            rho = self.model.density_kg_m3(x0)
            per_member = getattr(self.outputs, "member_derivatives", None)
            if per_member is None:  # one model for every member (a plain ``derivatives``)
                tables = [identify_effectiveness(self.outputs.derivatives, x0, self._u_prev, rho)]
            else:  # each member on its own flown model (members may fly different aircraft files)
                tables = [
                    identify_effectiveness(
                        partial(per_member, i), x0[i : i + 1], self._u_prev[i : i + 1], rho[i : i + 1]
                    )
                    for i in range(self.n_members)
                ]
            self._identified[key] = (
                np.concatenate([t.qbar_pa for t in tables]),
                np.concatenate([t.g_per_qbar for t in tables]),
            )
        qbar, g = self._identified[key]
        self.loop = self.loop._replace(qbar_pa=qbar, g_per_qbar=g)
        self._loop_args = tuple(self.loop)

    def _surfaces(self, out: np.ndarray) -> np.ndarray:
        """``out`` (N, 3): the surfaces acting now, the backend's, or the last command (ideal actuators)."""
        if self.outputs is None:
            out[:] = self._u_prev[:, :3]
            return out
        return self.outputs.surface_positions_into(out)

    def _measured(self, surfaces: np.ndarray) -> tuple:
        if self.loop.source == SOURCE_BACKEND:
            omega_dot = as_f64(self.outputs.angular_acceleration_rad_s2())
        else:
            omega_dot = surfaces  # not read by the filtered estimate
        return (omega_dot, surfaces, self._surfaces_prev, self._filters, self._u_prev,
                self.airspeed.integral_m, self._nu_prev)  # fmt: skip

    def _commit(self, out: IndiOut, surfaces: np.ndarray) -> StepInfo:
        self.airspeed.commit(out.air_integral)
        self._filters = out.filters
        self._surfaces_prev = surfaces
        self._u_prev = out.u
        self._nu_prev = out.nu  # this set is written again two ticks on, after the next tick read it
        zero_f, zero_i, none = self._info_constants
        extra = {"v_rad_s2": out.nu, "di_saturated": out.saturated}
        return StepInfo(zero_f, zero_i, none, extra=extra, log_values=out.log)

    def _tick(
        self, x: np.ndarray, omega_ref: np.ndarray, ref: Reference, fresh: bool = True
    ) -> tuple[IndiOut, np.ndarray]:
        out, out_args, surfaces = self._next(fresh)
        indi_p_tick(self.onboard_args, self.airspeed.loop_args, self._loop_args, x, omega_ref,
                    self._airspeed_ref(ref), self._measured(surfaces), out_args)  # fmt: skip
        return out, surfaces

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        omega_ref = as_f64(rate_reference(ref, self.n_members)[:, 0, :])
        out, surfaces = self._tick(x, omega_ref, ref, False)
        info = self._commit(out, surfaces)
        info.rate_cmd_rad_s = omega_ref.copy()
        return out.u.copy(), info


#: the ``[mpc]`` defaults
_DEFAULT_MPC = MPCSettings()


class RateINDIMPC(RateINDI):
    """INDI beneath the paper's MPC (kind ``indi_mpc``): the MPC plans ``nu`` on ``omega_dot = nu``.

    The MPC (:class:`~uav_jsbsim.control.mpc.IntegratorMPC`, its closed form, its QPs and their
    fall-back) is the one of :class:`~uav_jsbsim.control.mpc.RateMPC`, unchanged; it plans from
    the model-free predicted rates ``omega + delay * omega_dot0`` and its first move goes through
    the increment instead of the full inversion.

    Parameters
    ----------
    mpc : :class:`~uav_jsbsim.control.mpc.MPCSettings` (the ``[mpc]`` table)
    gains : :class:`IndiMPCGains`
    others : see :class:`RateINDI`

    Reference fields used: ``rates_rad_s`` (N, H + 1, 3) (preview), ``airspeed_m_s``.
    """

    GAINS = IndiMPCGains

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float | None = None,
        input_delay_s: float = 0.0,
        mpc: MPCSettings = _DEFAULT_MPC,
        gains: IndiMPCGains = IndiMPCGains(),
        outputs: PlantOutputs | None = None,
    ) -> None:
        super().__init__(
            params=params, env=env, n_members=n_members, dt_s=mpc.ts_s if dt_s is None else dt_s,
            input_delay_s=input_delay_s, gains=gains, outputs=outputs,
        )  # fmt: skip
        self.core = IntegratorMPC(n_members=self.n_members, **mpc.core_options())
        self.ts_s = float(mpc.ts_s)
        self.horizon = self.core.horizon
        self._ref_shift = round(self.input_delay_s / self.ts_s)
        #: preview columns beyond "now" it reads: the horizon, shifted by the latency
        self.preview_steps = self.horizon + self._ref_shift
        self.mpc_gains = self.core.gains._replace(
            dt_s=float(self.dt_s), integral_on=False, ref_shift=int(self._ref_shift), ki_rate=np.zeros(3)
        )
        self._mpc_args = tuple(self.mpc_gains)
        self._allocate(self.horizon)

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        super().reset(x0, u_trim)
        self.core.reset()

    def _tick(
        self, x: np.ndarray, rates: np.ndarray, ref: Reference, fresh: bool = True
    ) -> tuple[bool, IndiOut, np.ndarray, float]:
        out, out_args, surfaces = self._next(fresh)
        args = (self.onboard_args, self.airspeed.loop_args, self._loop_args, self._mpc_args, x, rates)
        measured, vt_ref = self._measured(surfaces), self._airspeed_ref(ref)
        t0 = time.perf_counter()
        done = indi_mpc_tick(*args, vt_ref, measured, out_args)
        return done, out, surfaces, time.perf_counter() - t0

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        rates = as_f64(rate_reference(ref, self.n_members, preview=True))
        done, out, surfaces, elapsed_s = self._tick(x, rates, ref, False)
        ref_h = None if done else horizon_columns(rates, self.horizon, self._ref_shift)
        start = None if done else (out.omega_pred, ref_h, self._nu_prev)
        sol, iterations, status = self.core.tick_solution(out, elapsed_s, start)
        if not done:  # the QPs solved the pairs whose plan violates a bound: their first move's increment
            indi_command(self.onboard_args, x, as_f64(sol.v_rad_s2[:, :, 0]), tuple(out))
        info = self._commit(out, surfaces)
        info.solve_time_s, info.iterations, info.status = sol.solve_time_s, iterations, status
        info.rate_cmd_rad_s = rates[:, 0, :].copy()
        info.extra["mpc_axis_status"] = sol.status
        return out.u.copy(), info
