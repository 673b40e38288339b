"""Classical baseline autopilots: PID attitude/sideslip hold and PI rate loops.

Successive loop closure in the style of Beard & McLain, *Small Unmanned
Aircraft* (2012), chapter 6, on the Aerosonde at 25 m/s and 1000 m
(rho = 1.112 kg/m^3, qbar = 347 Pa). Their transfer-function coefficients
for this airframe, from the aircraft file's coefficients, are

==========  ========  =============================================================
a_phi1      19.8 1/s  roll damping: -qbar S b C_p_p b / (2 Va), C_p = Gamma3 Cl + Gamma4 Cn
a_phi2      115       roll control power qbar S b C_p_da (rad/s^2 per rad of aileron)
a_theta1    4.6 1/s   pitch damping -qbar S c Cm_q c / (2 Va) / Jy
a_theta2    87.6      pitch stiffness -qbar S c Cm_alpha / Jy (1/s^2)
a_theta3    -31.7     elevator power qbar S c Cm_de / Jy (rad/s^2 per rad)
a_r         -21.8     yaw control power of the rudder (rad/s^2 per rad)
==========  ========  =============================================================

and the gains below follow their design rules (surface limit 0.52 rad):

* Roll (aileron, PID): ``da = da_trim + kp_phi e_phi + ki_phi int(e_phi) - kd_phi p``.
  kp_phi = 1.5 puts omega_n = sqrt(a_phi2 kp) = 13 rad/s; kd_phi = 0.035 gives
  zeta = (a_phi1 + a_phi2 kd) / (2 omega_n) = 0.9; ki_phi = 0.5 removes the
  steady error a turn's yaw-roll coupling leaves.
* Pitch (elevator, PID): ``de = de_trim + kp_theta e_theta + ki_theta int(e_theta) - kd_theta q``
  with negative gains (positive elevator pitches nose down): kp_theta = -1.0
  (omega_n = sqrt(a_theta2 + kp a_theta3) = 10.9 rad/s), kd_theta = -0.33
  (zeta = 0.7). The loop's DC gain is only kp a3 / (a2 + kp a3) = 0.27, so an
  integrator ki_theta = -2.0 carries the steady pitch.
* Sideslip (rudder, PI + yaw damper): ``dr = dr_trim + kp_beta e_beta + ki_beta int(e_beta)
  + k_r (r - r_turn)``: a positive rudder yaws the nose left (Cn_dr < 0) and
  so increases beta, mostly through the yaw rate, a little through CY_dr;
  this is B&M's sideslip hold plus a damper on the yaw rate in excess of the
  coordinated-turn rate r_turn = g sin(phi) cos(theta) / VT (the Dutch roll
  of this airframe is lightly damped).

:class:`ClassicalRate` closes PI loops on p, q, r directly, with the same
trim feed-forward: ``delta = delta_trim + kp e_omega + ki int(e_omega)``.

A table-driven aircraft (JSBSim's fleet) gets its gains from the same rules on its own
identified coefficients and surface travel (:func:`derived_gains`, filled into the mission's
``controller.gains`` where unset by :func:`resolve_classical_gains`); the Aerosonde keeps the
constants below.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from uav_jsbsim.control._jit_attitude import ClassicalGains, ClassicalOut, classical_attitude_tick
from uav_jsbsim.control.airspeed import KI_AIRSPEED_1_M, KP_AIRSPEED_S_M, AirspeedPI
from uav_jsbsim.control.base import Controller, Reference, StepInfo
from uav_jsbsim.control.surface_loop import as_f64, attitude_reference, checked_members, rate_reference
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.state import N_CMD, RATES, THR, VT, as_members
from uav_jsbsim.validate import member_count, positive

if TYPE_CHECKING:
    from uav_jsbsim.analysis.identified import IdentifiedModes
    from uav_jsbsim.mission import Mission

#: Default attitude/sideslip gains (see the module docstring for the design).
KP_PHI = 1.5
KI_PHI = 0.5
KD_PHI = 0.035
KP_THETA = -1.0
KI_THETA = -2.0
KD_THETA = -0.33
KP_BETA = 2.0
KI_BETA = 4.0
K_YAW_DAMPER = 0.5
#: Default PI rate-loop gains [p, q, r]: rad of surface per rad/s (kp) and per rad (ki).
KP_RATE = (0.25, -0.6, -0.8)
KI_RATE = (10.0, -6.0, -8.0)


#: The derived gains of a table-driven aircraft (:func:`derived_gains`) follow Beard & McLain's
#: (2012, ch. 6) rules with the design targets the Aerosonde's own gains above put on its
#: coefficients (the table of the module docstring), so that the rules give back those gains on it:
#: the error (rad/s) of p, q, r at which the rate loop's P part reaches the surface's travel
#: (0.5236 rad / KP_RATE) ...
_RATE_ERROR_AT_TRAVEL = (0.5236 / 0.25, 0.5236 / 0.6, 0.5236 / 0.8)
#: ... and the damping of each PI loop's two poles on ``omega_dot = -a1 omega + a2 delta``,
#: ``zeta = (a1 + a2 kp) / (2 sqrt(a2 ki))``: (19.8 + 115 * 0.25) / (2 sqrt(115 * 10)) etc.
_RATE_ZETA = (0.716, 0.857, 0.701)
#: the attitude errors (rad) at which the P parts reach the travel: 20 deg of roll, 30 deg of pitch,
#: 15 deg of sideslip, and the yaw-rate error (rad/s) of the damper
_ATTITUDE_ERROR_AT_TRAVEL = (0.5236 / KP_PHI, 0.5236 / -KP_THETA, 0.5236 / KP_BETA, 0.5236 / K_YAW_DAMPER)
#: the roll and pitch loops' damping (zeta = (a1 + a2 kd) / (2 omega_n), omega_n^2 = a_phi2 kp_phi,
#: a_theta2 + a_theta3 kp_theta) and their integrators' corners as fractions of omega_n
_ATTITUDE_ZETA = (0.910, 0.691)
_INTEGRATOR_PER_OMEGA = (KI_PHI / KP_PHI / 13.107, KI_THETA / KP_THETA / 10.922)


def derived_gains(kind: str, modes: IdentifiedModes) -> dict[str, float | tuple[float, ...]]:
    """``[controller.gains]`` of ``kind`` (``classical``, ``classical_rate``) for the aircraft of ``modes``.

    Beard & McLain (2012) ch. 6, successive loop closure, on the identified coefficients
    (:class:`~uav_jsbsim.analysis.identified.LoopCoefficients`) and the surfaces' travel:

    * rate loops (``classical_rate``), per axis with ``omega_dot = -a1 omega + a2 delta``
      (p: a_phi1, a_phi2; q: a_theta1, a_theta3; r: a_r1, a_r2): the P gain reaches the travel at
      the error :data:`_RATE_ERROR_AT_TRAVEL`, ``kp = sign(a2) travel / e``; the PI's poles at
      damping zeta, ``omega_n = (a1 + |a2 kp|) / (2 zeta)``, ``ki = sign(a2) omega_n^2 / |a2|``;
    * attitude loops (``classical``): ``kp_phi = sign(a_phi2) travel / e_phi``,
      ``omega_n^2 = |a_phi2 kp_phi|``, ``kd_phi = sign(a_phi2) max(2 zeta omega_n - a_phi1, 0) / |a_phi2|``;
      pitch the same with ``omega_n^2 = a_theta2 + a_theta3 kp_theta``; the integrators' corners
      in proportion to omega_n; sideslip and yaw damper at their saturating errors.

    On the Aerosonde's coefficients these rules give back :data:`KP_RATE`, :data:`KI_RATE` and
    the attitude defaults (the design targets are theirs).
    """
    c = modes.coefficients
    if kind == "classical_rate":
        planes = ((c.a_phi1, c.a_phi2), (c.a_theta1, c.a_theta3), (c.a_r1, c.a_r2))
        kp, ki = [], []
        for axis, (a1, a2) in enumerate(planes):
            sign = 1.0 if a2 >= 0.0 else -1.0
            k = modes.travel_rad(axis) / _RATE_ERROR_AT_TRAVEL[axis]
            wn = max(a1 + abs(a2) * k, 1e-3) / (2.0 * _RATE_ZETA[axis])
            kp.append(sign * k)
            ki.append(sign * wn**2 / max(abs(a2), 1e-9))
        return {"kp_rate": tuple(kp), "ki_rate": tuple(ki)}
    if kind != "classical":
        raise ValueError(
            f"no derived gains for controller kind {kind!r}; classical and classical_rate have them"
        )
    e_phi, e_theta, e_beta, e_r = _ATTITUDE_ERROR_AT_TRAVEL
    s_phi = 1.0 if c.a_phi2 >= 0.0 else -1.0
    s_theta = 1.0 if c.a_theta3 >= 0.0 else -1.0
    s_beta = 1.0 if c.a_beta2 >= 0.0 else -1.0
    kp_phi = s_phi * modes.travel_rad(0) / e_phi
    wn_phi = float(np.sqrt(abs(c.a_phi2 * kp_phi)))
    kd_phi = s_phi * max(2.0 * _ATTITUDE_ZETA[0] * wn_phi - c.a_phi1, 0.0) / max(abs(c.a_phi2), 1e-9)
    kp_theta = s_theta * modes.travel_rad(1) / e_theta
    wn_theta = float(np.sqrt(max(c.a_theta2 + c.a_theta3 * kp_theta, 1e-6)))
    kd_theta = (
        s_theta * max(2.0 * _ATTITUDE_ZETA[1] * wn_theta - c.a_theta1, 0.0) / max(abs(c.a_theta3), 1e-9)
    )
    kp_beta = s_beta * modes.travel_rad(2) / e_beta
    return {
        "kp_phi": kp_phi, "ki_phi": kp_phi * _INTEGRATOR_PER_OMEGA[0] * wn_phi, "kd_phi": kd_phi,
        "kp_theta": kp_theta, "ki_theta": kp_theta * _INTEGRATOR_PER_OMEGA[1] * wn_theta,
        "kd_theta": kd_theta,
        "kp_beta": kp_beta, "ki_beta": kp_beta * KI_BETA / KP_BETA,
        "k_yaw_damper": modes.travel_rad(2) / e_r,
    }  # fmt: skip


def resolve_classical_gains(mission: Mission, kind: str | None = None) -> dict | None:
    """``mission.controller.gains`` with the derived ones (:func:`derived_gains`) filled in where unset,
    for a classical kind on a table-driven aircraft; None where nothing is derived (the parametric
    aircraft keeps today's defaults). ``kind``: another kind than ``controller.kind`` (a compared
    one), which gets the derived gains alone."""
    from uav_jsbsim.analysis.identified import identify_modes
    from uav_jsbsim.errors import UserError
    from uav_jsbsim.guidance.settings import mission_condition
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    own = kind is None or kind == mission.controller.kind
    kind = mission.controller.kind if kind is None else kind
    names = tuple(dict.fromkeys(mission.member_aircraft()))
    if kind not in ("classical", "classical_rate") or all(resolve_aircraft(n).parametric for n in names):
        return None
    if len(names) > 1:  # one set of gains for every member
        raise UserError(
            f"controller.kind = {kind!r} flies one set of gains, and the members fly {', '.join(names)}: "
            "its gains are derived per aircraft; fly one aircraft, set every controller.gains, or fly an "
            "INDI kind (identified per member)"
        )
    v, h_m = mission_condition(mission)
    modes = identify_modes(names[0], v, h_m, mission.sim.temperature_offset_K)
    return {**derived_gains(kind, modes), **(mission.controller.gains if own else {})}


def _finite(name: str, value: float | Sequence[float], shape: tuple[int, ...] = ()) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if shape and arr.ndim == 0:
        arr = np.full(shape, float(arr))
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape or 'scalar'}, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


class _Classical(Controller):
    """Trim feed-forward, surface limits with anti-windup, airspeed loop."""

    def __init__(
        self,
        *,
        params: AircraftParams,
        n_members: int,
        dt_s: float,
        kp_airspeed_s_m: float,
        ki_airspeed_1_m: float,
    ) -> None:
        self.n_members = member_count(n_members)
        self.dt_s = positive("dt_s", dt_s)
        self.params = params
        lo, hi = params.limit_arrays()
        self._lo, self._hi = np.asarray(lo[:3], dtype=float), np.asarray(hi[:3], dtype=float)
        self.airspeed = AirspeedPI(
            dt_s=self.dt_s,
            n_members=self.n_members,
            kp_s_m=kp_airspeed_s_m,
            ki_1_m=ki_airspeed_1_m,
            throttle_min=lo[THR],
            throttle_max=hi[THR],
        )
        self._trim = np.zeros((self.n_members, 3))
        self._integral = np.zeros((self.n_members, 3))

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        u = np.broadcast_to(as_members(u_trim, N_CMD), (self.n_members, N_CMD))
        self._trim = u[:, :3].copy()
        self._integral = np.zeros((self.n_members, 3))
        self.airspeed.reset(u[:, THR])

    def _members(self, x: np.ndarray) -> np.ndarray:
        return checked_members(x, self.n_members)

    def _surfaces(self, raw: np.ndarray, err: np.ndarray, ki: np.ndarray) -> np.ndarray:
        """Clip to the limits; integrate only where that does not deepen a saturation."""
        out = np.clip(raw, self._lo, self._hi)
        push = ki * err  # direction the integrator would move the surface
        wind_up = ((raw > self._hi) & (push > 0.0)) | ((raw < self._lo) & (push < 0.0))
        self._integral = np.where(wind_up, self._integral, self._integral + err * self.dt_s)
        return out


@dataclass(frozen=True)
class ClassicalAttitudeGains:
    """The gains of :class:`ClassicalAttitude` (the ``[controller.gains]`` of ``kind = "classical"``).

    Every value must be finite; the signs are free (the elevator gains are negative).

    Parameters
    ----------
    kp_phi, ki_phi, kd_phi : aileron per rad, per rad s, per rad/s
    kp_theta, ki_theta, kd_theta : elevator gains (negative: positive elevator is nose down)
    kp_beta, ki_beta : rudder per rad of sideslip, per rad s
    k_yaw_damper : rudder per rad/s of yaw rate beyond the coordinated-turn rate
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains
    """

    kp_phi: float = KP_PHI
    ki_phi: float = KI_PHI
    kd_phi: float = KD_PHI
    kp_theta: float = KP_THETA
    ki_theta: float = KI_THETA
    kd_theta: float = KD_THETA
    kp_beta: float = KP_BETA
    ki_beta: float = KI_BETA
    k_yaw_damper: float = K_YAW_DAMPER
    kp_airspeed_s_m: float = KP_AIRSPEED_S_M
    ki_airspeed_1_m: float = KI_AIRSPEED_1_M

    def __post_init__(self) -> None:
        for f in fields(self)[:9]:  # the airspeed gains are checked by AirspeedPI
            _finite(f.name, getattr(self, f.name))


class ClassicalAttitude(_Classical):
    """PID roll and pitch hold, PI sideslip hold with yaw damper, trim feed-forward.

    Parameters
    ----------
    params : aircraft parameters (for the surface and throttle limits only)
    n_members : number of members
    dt_s : control period (s)
    gains : :class:`ClassicalAttitudeGains`

    Reference fields used: ``attitude_rad`` (N, 3) [phi, theta, beta], ``airspeed_m_s``.

    The law is :func:`uav_jsbsim.control._jit_attitude.classical_attitude_tick` (one call per tick).
    """

    #: the record of its ``[controller.gains]`` (names, defaults, docs)
    GAINS = ClassicalAttitudeGains

    def __init__(
        self,
        *,
        params: AircraftParams,
        n_members: int = 1,
        dt_s: float = 0.005,
        gains: ClassicalAttitudeGains = ClassicalAttitudeGains(),
    ) -> None:
        super().__init__(
            params=params,
            n_members=n_members,
            dt_s=dt_s,
            kp_airspeed_s_m=gains.kp_airspeed_s_m,
            ki_airspeed_1_m=gains.ki_airspeed_1_m,
        )
        # Per channel [aileron, elevator, rudder].
        self.kp = np.array([gains.kp_phi, gains.kp_theta, gains.kp_beta], dtype=float)
        self.ki = np.array([gains.ki_phi, gains.ki_theta, gains.ki_beta], dtype=float)
        self.kd = np.array([gains.kd_phi, gains.kd_theta], dtype=float)
        self.k_yaw_damper = float(gains.k_yaw_damper)
        self._gains_at_reset()

    def _gains_at_reset(self) -> None:
        #: the settings as the kernel reads them (the surface trim included)
        self.gains = ClassicalGains(
            self.kp,
            self.ki,
            self.kd,
            self.k_yaw_damper,
            float(self.dt_s),
            self._lo,
            self._hi,
            as_f64(self._trim),
            G0_M_S2,
        )
        self._gains_args = tuple(self.gains)

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        super().reset(x0, u_trim)
        self._gains_at_reset()

    def _attitude_ref(self, x: np.ndarray, ref: Reference, *, required: bool = True) -> np.ndarray:
        return attitude_reference(x, ref, self.n_members, "ClassicalAttitude", required)

    def _tick(self, x: np.ndarray, att_ref: np.ndarray, ref: Reference) -> ClassicalOut:
        """The compiled tick on fresh outputs; nothing of the controller is written."""
        vt_ref = np.empty(self.n_members)
        vt_ref[:] = ref.airspeed_m_s
        out = ClassicalOut.empty(self.n_members)
        classical_attitude_tick(
            self.airspeed.loop_args,
            self._gains_args,
            x,
            att_ref,
            vt_ref,
            self.airspeed.integral_m,
            self._integral,
            tuple(out),
        )
        return out

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = as_f64(self._members(x))
        out = self._tick(x, self._attitude_ref(x, ref), ref)
        self.airspeed.commit(out.air_integral)
        self._integral = out.integral
        info = StepInfo.empty(self.n_members)
        info.extra = {"attitude_error_rad": out.err}
        return out.u, info

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:
        """Compile (or load) the compiled tick before the run: the controller is untouched."""
        x = as_f64(self._members(x))
        self._tick(x, self._attitude_ref(x, ref, required=False), ref)


class ClassicalRate(_Classical):
    """PI body-rate loops on aileron (p), elevator (q) and rudder (r) with trim feed-forward.

    Parameters
    ----------
    params : aircraft parameters (surface and throttle limits)
    n_members : number of members
    dt_s : control period (s)
    kp_rate : (3,) rad of surface per rad/s of rate error, default :data:`KP_RATE`
    ki_rate : (3,) rad of surface per rad of integrated rate error, default :data:`KI_RATE`
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains

    Reference fields used: ``rates_rad_s`` (column 0), ``airspeed_m_s``.
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        n_members: int = 1,
        dt_s: float = 0.005,
        kp_rate: float | Sequence[float] = KP_RATE,
        ki_rate: float | Sequence[float] = KI_RATE,
        kp_airspeed_s_m: float = KP_AIRSPEED_S_M,
        ki_airspeed_1_m: float = KI_AIRSPEED_1_M,
    ) -> None:
        super().__init__(
            params=params,
            n_members=n_members,
            dt_s=dt_s,
            kp_airspeed_s_m=kp_airspeed_s_m,
            ki_airspeed_1_m=ki_airspeed_1_m,
        )
        self.kp = _finite("kp_rate", kp_rate, (3,))
        self.ki = _finite("ki_rate", ki_rate, (3,))

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        omega_ref = rate_reference(ref, self.n_members)[:, 0, :]
        throttle = self.airspeed.step(x[:, VT], ref.airspeed_m_s)
        err = omega_ref - x[:, RATES]
        raw = self._trim + self.kp * err + self.ki * (self._integral + err * self.dt_s)
        delta = self._surfaces(raw, err, self.ki)
        info = StepInfo.empty(self.n_members)
        info.rate_cmd_rad_s = omega_ref.copy()
        u = np.empty((self.n_members, N_CMD))
        u[:, :3] = delta
        u[:, THR] = throttle
        return u, info
