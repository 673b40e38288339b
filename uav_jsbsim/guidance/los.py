"""Line-of-sight (LOS) waypoint guidance, the paper's eqs. (4)-(8), and the altitude hold.

The waypoint sequencing that picks each member's target is in
:mod:`uav_jsbsim.guidance.waypoints`.

Frames and signs (the paper leaves them open; these are the choices made here)
------------------------------------------------------------------------------
* Everything geometric is computed in the local NED mission frame (x north,
  y east, z down; ``z = -50`` is 50 m above the origin). ``V_T`` is the NED
  velocity vector of the member over the *ground*: the air-relative velocity
  of the state (:func:`uav_jsbsim.state.velocity_ned_m_s`) plus the wind it
  feels, handed in as ``v_ground_ned_m_s`` (in still air the two are the same
  and the state's velocity is used). The course ``chi`` and flight-path angle
  ``gamma`` of the geometry are those of the ground track, so a crosswind does
  not pull the member off its line (Beard & McLain 2012, sec. 2.3 and ch. 10:
  path following steers the course, not the heading). ``LOSParams.track =
  "heading"`` keeps the air-relative velocity instead (the aircraft points at
  the waypoint and drifts downwind of it; for comparisons). The coordinated
  turn itself (bank, turn rate ``g tan(phi) / V``) stays relative to the air.
* Eq. (4): ``LOS = x_c - x_w`` points *from the waypoint to the UAV*. Then
  ``LOS x V = V x (x_w - x_c)`` is the rotation axis that turns the velocity
  toward the waypoint (right-hand rule), so eq. (8) ``K_N eps n`` reads as the
  angular-velocity vector, in NED, that rotates ``V`` onto the line of sight.
  Body rates are that vector in body axes: ``[p, q, r] = R_b2n^T (K_N eps n)``.
  Examples (level flight, heading north): waypoint to the east gives a
  positive yaw rate (turn right); waypoint above (more negative z) gives a
  positive pitch rate (nose up).
* Eq. (6): ``arcsin`` folds angles beyond 90 deg back (a waypoint behind the
  UAV would look "almost straight ahead"). Here
  ``eps = atan2(|LOS x V|, -LOS . V)`` is the true angle between ``V`` and the
  direction to the waypoint, in ``[0, pi]``; a waypoint behind gives the
  largest command.
* Eq. (7): the paper's ``n`` has magnitude ``sin(eps)``; here it is normalised
  to a unit vector so that eq. (8) has magnitude ``K_N eps``. Degenerate cases:
  waypoint dead ahead (or the UAV on the waypoint, or zero speed): ``eps = 0``
  and ``n = 0`` (no command). Waypoint dead behind: ``n`` is the NED down axis
  (made orthogonal to ``V``), i.e. a turn to the *right*, the same side the
  coordinated mode picks for a course error of exactly 180 deg.

Coordinated mode (``LOSParams.coordinated = True``, the default)
----------------------------------------------------------------
A fixed-wing aircraft turns by banking; eq. (8) taken literally turns it with
body yaw rate (a flat, skidding turn). The coordinated mode splits the LOS
rotation into

* a heading part: course-rate command ``psi_dot_c = K_N chi_err`` where
  ``chi_err`` (in ``(-pi, pi]``) is the horizontal angle from the ground track
  to the bearing of the waypoint, saturated at the turn rate the bank limit
  allows, ``g tan(phi_max) / V`` (so that additive avoidance terms keep
  authority); bank command ``phi_c = atan(V psi_dot_c / g)`` clipped to
  ``+-phi_max``; roll-rate command
  ``p_c = k_phi (phi_c - phi) - psi_dot sin(theta)``;
* a flight-path part: flight-path-angle command ``gamma_c`` = the elevation of
  the waypoint seen from the UAV (climb toward its altitude), or the output of
  the altitude hold, clipped to ``+-gamma_max``; ``gamma_dot_c = k_gamma
  (gamma_c - gamma)``;
* the body rates of a coordinated turn at the *present* bank angle:
  ``psi_dot = g tan(phi) / V`` (phi clipped to ``+-phi_max``),
  ``q = psi_dot sin(phi) cos(theta) + gamma_dot_c cos(phi)``,
  ``r = psi_dot cos(phi) cos(theta) - gamma_dot_c sin(phi)``.
  Using the present bank (not the commanded one) keeps the turn coordinated
  while the roll loop is still rolling in.

For small angles ``K_N chi_err`` and ``K_N (gamma_c - gamma)`` are the vertical
and horizontal-axis components of eq. (8); they are computed from the course
and flight-path errors separately because the literal components fail for a
waypoint behind and slightly above (eq. (8) then asks for a loop, whose
vertical component, the heading part, is zero). ``eps`` and ``n`` of the
paper's form are still returned for logging. ``coordinated = False`` gives the
paper's pure form (with the optional altitude hold replacing the flight-path
component of the rotation).

Targets that are not finite (a member without waypoints) produce "no target":
wings level and level flight in coordinated mode, zero rates in the pure form.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance._choices import check_choices, check_signs
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.frames import velocity_ned_row
from uav_jsbsim.kernels.scalar import clip, norm3, sign, wrap_pi
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.state import as_members

__all__ = [
    "AltitudeHold",
    "LOSCommand",
    "LOSGains",
    "LOSInputs",
    "LOSParams",
    "los_command",
]


#: The airspeed term's default dead zone (m/s): the airspeed errors turbulence alone makes.
_DEFAULT_SPEED_DEADBAND_M_S = 1.5


class LOSGains(NamedTuple):
    """The LOS law's gains and limits as the kernels read them (SI units, rad; :attr:`LOSParams.gains`)."""

    k_n_1_s: float
    max_bank_rad: float
    k_phi_1_s: float
    k_gamma_1_s: float
    max_climb_rad: float
    limit_p_rad_s: float
    limit_q_rad_s: float
    limit_r_rad_s: float
    min_speed_m_s: float
    coordinated: bool
    kp_alt_rad_m: float
    ki_alt_rad_m_s: float
    k_speed_gamma_s_m: float
    speed_deadband_m_s: float
    max_descent_rad: float


class LOSInputs(NamedTuple):
    """What the LOS kernel reads for one tick (C-contiguous float64 arrays, one row per member).

    ``gamma_cmd_rad`` and ``airspeed_m_s`` with 0 rows mean "absent": the
    waypoint elevation, and each member's present airspeed (held).
    """

    x: np.ndarray  # (N, 12) states
    targets_ned_m: np.ndarray  # (N, 3) LOS targets (m); a non-finite row: no target
    v_air_ned_m_s: np.ndarray  # (N, 3) air-relative velocity (m/s)
    v_track_ned_m_s: np.ndarray  # (N, 3) velocity whose course is steered: ground (wind) or air (m/s)
    gamma_cmd_rad: np.ndarray  # (N,) or (0,) flight-path-angle command (rad)
    airspeed_m_s: np.ndarray  # (N,) or (0,) airspeed reference (m/s)


# rows of the LOS kernel's output buffers: vectors (3, N, 3) and scalars (8, N)
RATES, N_NED, OMEGA = range(3)
AIRSPEED, EPS, DISTANCE, CHI_ERR, PSI_DOT, GAMMA_CMD, GAMMA_DOT, PHI_CMD = range(8)


@dataclass(frozen=True)
class LOSParams:
    """Gains and limits of the LOS guidance (SI units, radians).

    Attributes
    ----------
    k_n_1_s : K_N of eq. (8) (1/s). 0.5 1/s: a heading loop about 4x slower than
        the roll loop, and a 30 deg course error already asks for the bank limit
        at 25 m/s.
    coordinated : split the command into bank-to-turn and flight path (see the
        module docstring); False gives the paper's literal eq. (8).
    max_bank_rad : bank limit phi_max, 35 deg (turn radius ~90 m at 25 m/s).
    k_phi_1_s : roll loop gain k_phi (1/s) of ``p_c = k_phi (phi_c - phi)``; 2 1/s
        is well inside what the rate loop tracks.
    k_gamma_1_s : flight-path loop gain (1/s), equal to K_N by default so that
        both channels match eq. (8) to first order.
    max_climb_rad : flight-path-angle limit gamma_max (climb and descent), 10 deg:
        a small UAV's climb margin at cruise throttle.
    max_descent_rad : the descent limit where it differs from the climb limit
        (rad, > 0); None (default): ``max_climb_rad``. An airframe climbs
        steadily at most at its full-throttle climb angle and descends without
        gaining airspeed only down to its idle glide angle (Beard & McLain
        2012, sec. 6.5: the climb and descend zones of the altitude hold).
    rate_limit_rad_s : symmetric limits on the output [p, q, r] commands (rad/s).
    altitude_hold : if True, the flight-path command comes from a PI on the
        altitude error (:class:`AltitudeHold`) instead of the waypoint elevation.
    kp_alt_rad_m, ki_alt_rad_m_s : altitude-hold PI gains: 0.005 rad/m (20 m
        error -> 5.7 deg climb; altitude time constant 1/(V kp) ~ 8 s at 25 m/s)
        and 2e-4 rad/(m s) (integral time ~ 25 s, slower than the P loop).
    k_speed_gamma_s_m, speed_deadband_m_s : the altitude hold's airspeed
        term (rad of flight path per m/s, and m/s): ``gamma_c += k dz(V - V_ref)``
        with the dead zone ``dz`` of half-width ``speed_deadband_m_s``; V_ref is
        the member's final airspeed reference (slot corrections included).
        Where the throttle cannot hold the airspeed (idle in a long updraft,
        full in a long downdraft) the flight path
        gives up altitude for airspeed, as the airspeed-on-pitch zones of the
        altitude state machine of Beard & McLain 2012 (sec. 6.5) and the
        energy balance of a TECS (Lambregts 1983) do; the altitude integrator
        is frozen meanwhile. Default 0: off (the hold as before).
    min_speed_m_s : speed floor used in divisions by V (m/s).
    track : ``"course"`` (default): steer the ground track, from the ground
        velocity (air-relative velocity + wind); ``"heading"``: steer the
        air-relative velocity (the guidance before wind was modelled; the
        member drifts downwind). The same in still air.

    The turn relations use standard gravity ``G0_M_S2``. The airspeed reference
    is not a guidance gain: it comes from each member's mission airspeed (see
    :func:`los_command`).
    """

    k_n_1_s: float = 0.5
    coordinated: bool = True
    max_bank_rad: float = math.radians(35.0)
    k_phi_1_s: float = 2.0
    k_gamma_1_s: float = 0.5
    max_climb_rad: float = math.radians(10.0)
    max_descent_rad: float | None = None
    rate_limit_rad_s: tuple[float, float, float] = (1.0, 0.6, 0.6)
    altitude_hold: bool = False
    kp_alt_rad_m: float = 0.005
    ki_alt_rad_m_s: float = 2e-4
    k_speed_gamma_s_m: float = 0.0
    speed_deadband_m_s: float = _DEFAULT_SPEED_DEADBAND_M_S
    min_speed_m_s: float = 1.0
    track: Literal["course", "heading"] = "course"

    def __post_init__(self) -> None:
        check_choices(self, "guidance")
        check_signs(self, "guidance", ("k_n_1_s", "k_phi_1_s", "k_gamma_1_s", "min_speed_m_s"))
        # None: the mission's "derive from the aircraft" (guidance.settings), the climb limit for the descent
        for name, upper_deg, tail in (
            ("max_bank_rad", 80, ""),
            ("max_climb_rad", 45, ""),
            ("max_descent_rad", 45, " (or absent: the climb limit)"),
        ):
            value, upper = getattr(self, name), math.radians(upper_deg)
            if value is not None and not (isinstance(value, int | float) and 0 < value <= upper):
                msg = f"guidance.{name} must be in (0, {upper:.3f}] rad{tail}, got {value!r}"
                raise UserError(f"{msg}; give it in radians")
        if self.rate_limit_rad_s is not None and (
            len(self.rate_limit_rad_s) != 3 or not all(v > 0 for v in self.rate_limit_rad_s)
        ):
            raise UserError(
                f"guidance.rate_limit_rad_s must be three positive numbers [p, q, r], "
                f"got {self.rate_limit_rad_s!r}"
            )
        if self.kp_alt_rad_m < 0 or self.ki_alt_rad_m_s < 0:
            raise UserError("guidance.kp_alt_rad_m and guidance.ki_alt_rad_m_s must be >= 0")
        for name, upper in (("k_speed_gamma_s_m", 0.5), ("speed_deadband_m_s", 10.0)):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value <= upper):
                raise UserError(
                    f"guidance.{name} must be a number in [0, {upper}], got {value!r} "
                    "(0.5 rad per m/s: 1 m/s already asks for 29 deg of flight path)"
                )
        if self.k_speed_gamma_s_m == 0 and self.speed_deadband_m_s != _DEFAULT_SPEED_DEADBAND_M_S:
            raise UserError(
                f"guidance.speed_deadband_m_s = {self.speed_deadband_m_s!r} is the airspeed term's dead "
                "zone, and the term is off (guidance.k_speed_gamma_s_m = 0): set the gain too, or remove it"
            )
        if self.k_speed_gamma_s_m > 0 and not self.altitude_hold:
            raise UserError(
                "guidance.k_speed_gamma_s_m is a term of the altitude hold: set guidance.altitude_hold = true"
            )

    @functools.cached_property
    def gains(self) -> LOSGains:
        """These settings as the kernels read them (built once: the parameters are frozen)."""
        # the other fields carry the parameters' own names
        rates = ("limit_p_rad_s", "limit_q_rad_s", "limit_r_rad_s")
        descent = self.max_climb_rad if self.max_descent_rad is None else self.max_descent_rad
        own = {"coordinated": bool(self.coordinated), "max_descent_rad": float(descent)}
        own.update(zip(rates, map(float, self.rate_limit_rad_s), strict=True))
        return LOSGains(**{f: own[f] if f in own else float(getattr(self, f)) for f in LOSGains._fields})


#: the :class:`LOSCommand` fields logged as they are, after the angle and the rotation vector
_LOG_FIELDS = tuple(
    "distance_m chi_err_rad psi_dot_cmd_rad_s gamma_cmd_rad gamma_dot_cmd_rad_s phi_cmd_rad".split()
)


@dataclass
class LOSCommand:
    """Output of :func:`los_command` for one tick (one row per member).

    Attributes
    ----------
    rates_rad_s : (N, 3) body-rate commands [p_c, q_c, r_c] (rad/s), clipped
        (None from ``los_command(..., full=False)`` in the coordinated form)
    airspeed_m_s : (N,) airspeed reference (m/s)
    eps_rad : (N,) LOS angle between V and the direction to the target, [0, pi]
    n_ned : (N, 3) unit rotation axis of eq. (7) in NED (zeros if eps = 0)
    omega_ned_rad_s : (N, 3) eq. (8) ``K_N eps n`` in NED (rad/s)
    distance_m : (N,) |LOS| (m)
    chi_err_rad : (N,) horizontal course error to the target bearing (rad)
    psi_dot_cmd_rad_s : (N,) course-rate command (rad/s); in the pure form, the
        course-rate component of eq. (8)
    gamma_cmd_rad : (N,) flight-path-angle command (rad)
    gamma_dot_cmd_rad_s : (N,) flight-path-rate command (rad/s)
    phi_cmd_rad : (N,) bank command (rad); NaN in the pure form (None with ``full=False``)
    valid : (N,) bool, False where the target was not finite
    """

    rates_rad_s: np.ndarray | None
    airspeed_m_s: np.ndarray
    eps_rad: np.ndarray
    n_ned: np.ndarray
    omega_ned_rad_s: np.ndarray
    distance_m: np.ndarray
    chi_err_rad: np.ndarray
    psi_dot_cmd_rad_s: np.ndarray
    gamma_cmd_rad: np.ndarray
    gamma_dot_cmd_rad_s: np.ndarray
    phi_cmd_rad: np.ndarray | None
    valid: np.ndarray

    def log_columns(self, prefix: str = "los_") -> dict[str, np.ndarray]:
        """Flat ``(N,)`` arrays for the tidy log, e.g. ``los_eps_rad``, ``los_rot_x_rad``.

        These are the LOS-only values; the final commands (after the formation
        laws) are in :class:`~uav_jsbsim.guidance.pipeline.FormationOutput`.
        ``los_rot_{x,y,z}_rad`` is the rotation vector ``eps n`` of eqs. (6)-(7)
        in NED (rad), what eq. (8) scales by ``K_N``: the unit axis ``n`` alone
        is ill-conditioned as eps -> 0 (a last-bit change of the state turns it
        by ~1e-16 / eps), ``eps n`` is not.
        """
        rot = self.eps_rad[:, None] * self.n_ned
        columns = {f"{prefix}eps_rad": self.eps_rad}
        columns.update((f"{prefix}rot_{c}_rad", rot[:, k]) for k, c in enumerate("xyz"))
        columns.update((f"{prefix}{name}", getattr(self, name)) for name in _LOG_FIELDS)
        return columns


# --- the laws, one member at a time ----------------------------------------------------------------


@kernel
def los_angle_axis(
    l0: float, l1: float, l2: float, v0: float, v1: float, v2: float
) -> tuple[float, float, float, float]:
    """Eqs. (6)-(7): LOS angle eps in [0, pi] and unit rotation axis n of ``LOS = x_c - x_w`` and V.

    ``eps = atan2(|LOS x V|, -LOS . V)`` (the true angle between V and the
    direction to the waypoint); ``n = LOS x V / |LOS x V|``. Waypoint dead
    ahead (or on it, or V = 0): eps = 0, n = 0; dead behind: eps = pi and n
    the down axis made orthogonal to V (east for a vertical V): a right turn.
    """
    c0 = l1 * v2 - l2 * v1
    c1 = l2 * v0 - l0 * v2
    c2 = l0 * v1 - l1 * v0
    c_norm = norm3(c0, c1, c2)
    along = -(l0 * v0 + l1 * v1 + l2 * v2)  # (x_w - x_c) . V
    v_norm = norm3(v0, v1, v2)
    scale = norm3(l0, l1, l2) * v_norm
    if c_norm > 1e-9 * scale:
        return math.atan2(c_norm, along), c0 / c_norm, c1 / c_norm, c2 / c_norm
    if not (along < 0.0 and scale > 0.0):
        return 0.0, 0.0, 0.0, 0.0
    h0, h1, h2 = v0 / v_norm, v1 / v_norm, v2 / v_norm
    a0, a1, a2 = (0.0, 1.0, 0.0) if abs(h2) > 0.999 else (0.0, 0.0, 1.0)
    dot = a0 * h0 + a1 * h1 + a2 * h2
    a0, a1, a2 = a0 - dot * h0, a1 - dot * h1, a2 - dot * h2
    a_norm = norm3(a0, a1, a2)
    return math.pi, a0 / a_norm, a1 / a_norm, a2 / a_norm


@kernel
def course_error_rad(to_north_m: float, to_east_m: float, chi_rad: float) -> float:
    """Horizontal angle from the course ``chi_rad`` to the bearing of the target, in (-pi, pi].

    Positive: the target is to the right (turn right). A target straight above
    or below has no bearing: 0.
    """
    if math.hypot(to_north_m, to_east_m) <= 1e-6:
        return 0.0
    return wrap_pi(math.atan2(to_east_m, to_north_m) - chi_rad)


@kernel
def coordinated_rates(
    vt_m_s: float,
    phi_rad: float,
    theta_rad: float,
    gamma_rad: float,
    psi_dot_c: float,
    gamma_dot_c: float,
    g: LOSGains,
) -> tuple[float, float, float, float]:
    """Body rates [p, q, r] (rad/s) and bank command (rad) of a coordinated turn (Beard & McLain 2012, ch. 9).

    ``phi_c = atan(V psi_dot_c / g)``, ``p = k_phi (phi_c - phi) - psi_dot sin(theta)``,
    ``q = psi_dot sin(phi) cos(theta) + gamma_dot cos(phi)``,
    ``r = psi_dot cos(phi) cos(theta) - gamma_dot sin(phi)`` with the turn rate
    of the present bank ``psi_dot = g tan(phi) / V`` (phi clipped for upsets) and
    ``gamma_dot`` limited so that gamma does not pass ``+-gamma_max``.
    """
    vt = max(vt_m_s, g.min_speed_m_s)
    k_g, g_max, bank = g.k_gamma_1_s, g.max_climb_rad, g.max_bank_rad
    gamma_dot = clip(gamma_dot_c, k_g * (-g.max_descent_rad - gamma_rad), k_g * (g_max - gamma_rad))
    phi_c = clip(math.atan(vt * psi_dot_c / G0_M_S2), -bank, bank)
    psi_dot = G0_M_S2 * math.tan(clip(phi_rad, -bank, bank)) / vt
    sf, cf = math.sin(phi_rad), math.cos(phi_rad)
    st, ct = math.sin(theta_rad), math.cos(theta_rad)
    p = clip(g.k_phi_1_s * (phi_c - phi_rad) - psi_dot * st, -g.limit_p_rad_s, g.limit_p_rad_s)
    q = clip(psi_dot * sf * ct + gamma_dot * cf, -g.limit_q_rad_s, g.limit_q_rad_s)
    r = clip(psi_dot * cf * ct - gamma_dot * sf, -g.limit_r_rad_s, g.limit_r_rad_s)
    return p, q, r, phi_c


@kernel
def flight_path_rad(v0: float, v1: float, v2: float) -> float:
    """Flight-path angle gamma (rad, up positive) of a NED velocity."""
    return math.atan2(-v2, math.hypot(v0, v1))


@kernel
def ned_to_body(
    phi: float, theta: float, psi: float, w0: float, w1: float, w2: float
) -> tuple[float, float, float]:
    """A NED vector in body axes: ``R_b2n^T w`` (3-2-1 Euler angles, Beard & McLain 2012, eq. 2.4)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    b0 = ct * cp * w0 + ct * sp * w1 - st * w2
    b1 = (sf * st * cp - cf * sp) * w0 + (sf * st * sp + cf * cp) * w1 + sf * ct * w2
    b2 = (cf * st * cp + sf * sp) * w0 + (cf * st * sp - sf * cp) * w1 + cf * ct * w2
    return b0, b1, b2


@kernel
def _pure_form(
    x: np.ndarray,
    i: int,
    omega: tuple,
    v: tuple,
    gamma_dot_c: float,
    valid: bool,
    g: LOSGains,
    rates: np.ndarray,
) -> tuple[float, float]:
    """The paper's literal eq. (8): ``rates[i] = R_b2n^T omega``; returns its course and flight-path rates.

    ``gamma_dot_c`` NaN: keep eq. (8)'s flight-path component; else it replaces it (altitude hold).
    """
    v0, v1, v2 = v
    chi = math.atan2(v1, v0)
    r0, r1 = -math.sin(chi), math.cos(chi)  # the velocity's right axis (horizontal)
    v_div = max(norm3(v0, v1, v2), 1e-12)
    h0, h1, h2 = v0 / v_div, v1 / v_div, v2 / v_div
    d0, d1, d2 = -h2 * r1, h2 * r0, h0 * r1 - h1 * r0  # its "down" axis V x right
    w0, w1, w2 = omega
    if not math.isnan(gamma_dot_c):
        corr = gamma_dot_c - (w0 * r0 + w1 * r1)
        w0, w1 = w0 + corr * r0, w1 + corr * r1
    if not valid:
        w0 = w1 = w2 = 0.0
    b0, b1, b2 = ned_to_body(x[i, 6], x[i, 7], x[i, 8], w0, w1, w2)
    rates[i, 0] = clip(b0, -g.limit_p_rad_s, g.limit_p_rad_s)
    rates[i, 1] = clip(b1, -g.limit_q_rad_s, g.limit_q_rad_s)
    rates[i, 2] = clip(b2, -g.limit_r_rad_s, g.limit_r_rad_s)
    gamma = flight_path_rad(v0, v1, v2)
    return (w0 * d0 + w1 * d1 + w2 * d2) / max(math.cos(gamma), 1e-3), w0 * r0 + w1 * r1


@kernel
def _los_member(
    inp: LOSInputs, i: int, g: LOSGains, full: bool, vectors: np.ndarray, scalars: np.ndarray
) -> bool:
    """Eqs. (4)-(8) and the coordinated split for member ``i``; fills column i of the buffers; valid?"""
    x, wp = inp.x, inp.targets_ned_m
    valid = math.isfinite(wp[i, 0]) and math.isfinite(wp[i, 1]) and math.isfinite(wp[i, 2])
    px, py, pz = x[i, 0], x[i, 1], x[i, 2]
    wx, wy, wz = (wp[i, 0], wp[i, 1], wp[i, 2]) if valid else (px, py, pz)
    v0, v1, v2 = inp.v_track_ned_m_s[i, 0], inp.v_track_ned_m_s[i, 1], inp.v_track_ned_m_s[i, 2]
    eps, n0, n1, n2 = los_angle_axis(px - wx, py - wy, pz - wz, v0, v1, v2)  # eq. (4): LOS = x_c - x_w
    k_eps = g.k_n_1_s * eps  # eq. (8): omega = K_N eps n, in NED
    chi = math.atan2(v1, v0)
    gamma = flight_path_rad(v0, v1, v2)
    chi_err = course_error_rad(wx - px, wy - py, chi)
    has_gamma_cmd = inp.gamma_cmd_rad.shape[0] > 0
    if has_gamma_cmd:
        gamma_c = inp.gamma_cmd_rad[i]
    else:
        gamma_c = math.atan2(-(wz - pz), math.hypot(wx - px, wy - py)) if valid else 0.0
    gamma_c = clip(gamma_c, -g.max_descent_rad, g.max_climb_rad)
    if g.coordinated:
        psi_dot_max = G0_M_S2 * math.tan(g.max_bank_rad) / max(x[i, 3], g.min_speed_m_s)
        psi_dot_c = clip(g.k_n_1_s * chi_err, -psi_dot_max, psi_dot_max) if valid else 0.0
        gamma_dot_c = g.k_gamma_1_s * (gamma_c - gamma)
        if full:
            va = inp.v_air_ned_m_s
            gamma_air = flight_path_rad(va[i, 0], va[i, 1], va[i, 2])
            p, q, r, phi_c = coordinated_rates(
                x[i, 3], x[i, 6], x[i, 7], gamma_air, psi_dot_c, gamma_dot_c, g
            )
            vectors[RATES, i, 0], vectors[RATES, i, 1], vectors[RATES, i, 2] = p, q, r
            scalars[PHI_CMD, i] = phi_c
    else:
        gd = g.k_gamma_1_s * (gamma_c - gamma) if has_gamma_cmd else math.nan
        omega = (k_eps * n0, k_eps * n1, k_eps * n2)
        psi_dot_c, gamma_dot_c = _pure_form(x, i, omega, (v0, v1, v2), gd, valid, g, vectors[RATES])
        scalars[PHI_CMD, i] = math.nan
    k_eps = k_eps if valid else 0.0
    nv = (n0, n1, n2) if valid else (0.0, 0.0, 0.0)
    for c in range(3):
        vectors[N_NED, i, c] = nv[c]
        vectors[OMEGA, i, c] = k_eps * nv[c]
    scalars[AIRSPEED, i] = inp.airspeed_m_s[i] if inp.airspeed_m_s.shape[0] > 0 else x[i, 3]
    scalars[EPS, i] = eps if valid else 0.0
    scalars[DISTANCE, i] = norm3(px - wx, py - wy, pz - wz) if valid else math.nan
    scalars[CHI_ERR, i] = chi_err if valid else 0.0
    scalars[PSI_DOT, i] = psi_dot_c
    scalars[GAMMA_CMD, i] = gamma_c
    scalars[GAMMA_DOT, i] = gamma_dot_c
    return valid


@kernel
def los_kernel(inp: LOSInputs, g: LOSGains, full: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`los_command` for all members: buffers ``vectors`` (3, N, 3), ``scalars`` (8, N), ``valid`` (N,).

    Rows named by ``RATES ...`` and ``AIRSPEED ...``; the coordinated form's
    rates and bank command are zeros without ``full``.
    """
    n = inp.x.shape[0]
    vectors = np.zeros((3, n, 3))  # three buffers, not twelve arrays: each return costs ~0.5 us
    scalars = np.zeros((8, n))
    valid = np.empty(n, dtype=np.bool_)
    for i in range(n):
        valid[i] = _los_member(inp, i, g, full, vectors, scalars)
    return vectors, scalars, valid


@kernel
def velocities_ned(x: np.ndarray) -> np.ndarray:
    """(N, 3) air-relative NED velocities of the (N, 12) states (m/s)."""
    v = np.empty((x.shape[0], 3))
    for i in range(x.shape[0]):
        v[i, 0], v[i, 1], v[i, 2] = velocity_ned_row(x[i, 3], x[i, 4], x[i, 5], x[i, 6], x[i, 7], x[i, 8])
    return v


@kernel
def altitude_hold_law(
    err_m: float, integral_m_s: float, dt_s: float, speed_err_m_s: float, g: LOSGains
) -> tuple[float, float]:
    """PI altitude hold with anti-windup and the airspeed term: (new integral (m s), gamma_c (rad)).

    ``gamma_c = clip(kp e + ki int(e dt) + k_v dz(V - V_ref), -gamma_descent, gamma_max)``; the integrator is
    frozen while the output is saturated in the direction of the error, and while the airspeed
    error is outside the dead zone (the flight path then trades altitude for airspeed).
    """
    kp, ki, hi, lo = g.kp_alt_rad_m, g.ki_alt_rad_m_s, g.max_climb_rad, -g.max_descent_rad
    excess = abs(speed_err_m_s) - g.speed_deadband_m_s
    speed_term = g.k_speed_gamma_s_m * sign(speed_err_m_s) * excess if excess > 0.0 else 0.0
    unsat = kp * err_m + ki * (integral_m_s + err_m * dt_s) + speed_term
    winding = (unsat > hi and err_m > 0.0) or (unsat < lo and err_m < 0.0)
    frozen = winding or speed_term != 0.0
    integral = integral_m_s if frozen else integral_m_s + err_m * dt_s
    return integral, clip(kp * err_m + ki * integral + speed_term, lo, hi)


@kernel
def altitude_hold_kernel(
    dt_s: float,
    z_m: np.ndarray,
    z_ref_m: np.ndarray,
    integral_m_s: np.ndarray,
    g: LOSGains,
    speed_err_m_s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`AltitudeHold.step` for all members: the new integrators (m s) and gamma_c (rad).

    ``speed_err_m_s`` (N,) ``V - V_ref`` (m/s), or (0,): no airspeed term.
    """
    n = z_m.shape[0]
    new_integral = np.empty(n)
    gamma = np.empty(n)
    for i in range(n):
        err = z_m[i] - z_ref_m[i] if math.isfinite(z_ref_m[i]) else 0.0  # NED z: positive when too low
        dv = speed_err_m_s[i] if speed_err_m_s.shape[0] == n else 0.0
        new_integral[i], gamma[i] = altitude_hold_law(err, integral_m_s[i], dt_s, dv, g)
    return new_integral, gamma


# --- the public functions ------------------------------------------------------------------------

_NONE = np.empty(0)


def _rows3(a: ArrayLike, n: int, name: str) -> np.ndarray:
    """``a`` as a C-contiguous float64 (n, 3) array (a (3,) vector for one member)."""
    arr = np.ascontiguousarray(as_members(a, 3), dtype=np.float64)
    if arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} rows for {n} members")
    return arr


def _vector(value: ArrayLike | None, n: int) -> np.ndarray:
    """``value`` broadcast to a C-contiguous float64 (n,) array; None: an empty one ("absent")."""
    if value is None:
        return _NONE
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
        return np.ascontiguousarray(value)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)))


def los_fields(vectors: np.ndarray, scalars: np.ndarray, valid: np.ndarray, no_rates: bool) -> LOSCommand:
    """The :class:`LOSCommand` of the LOS kernel's buffers (``no_rates``: the log-only fields are None)."""
    return LOSCommand(
        None if no_rates else vectors[RATES],
        scalars[AIRSPEED],
        scalars[EPS],
        vectors[N_NED],
        vectors[OMEGA],
        scalars[DISTANCE],
        scalars[CHI_ERR],
        scalars[PSI_DOT],
        scalars[GAMMA_CMD],
        scalars[GAMMA_DOT],
        None if no_rates else scalars[PHI_CMD],
        valid,
    )


def los_command(
    x: np.ndarray,
    wp_ned_m: ArrayLike,
    params: LOSParams | None = None,
    *,
    gamma_cmd_rad: ArrayLike | None = None,
    airspeed_m_s: ArrayLike | None = None,
    v_ground_ned_m_s: ArrayLike | None = None,
    v_air_ned_m_s: np.ndarray | None = None,
    full: bool = True,
) -> LOSCommand:
    """Rate commands that turn each member toward its target (eqs. 4-8), pure function.

    Parameters
    ----------
    x : (N, 12) states (layout of :mod:`uav_jsbsim.state`)
    wp_ned_m : (N, 3) current target of each member (m, NED); a non-finite row
        means "no target" (see module docstring)
    params : gains and limits (defaults: :class:`LOSParams`)
    gamma_cmd_rad : optional (N,) flight-path-angle command (e.g. from
        :class:`AltitudeHold`) replacing the waypoint elevation
    airspeed_m_s : optional scalar or (N,) airspeed reference handed through to
        the throttle loop (m/s); default: each member's present airspeed (hold)
    v_ground_ned_m_s : optional (N, 3) velocity over the ground (m/s, NED):
        air-relative velocity + wind; default: the state's air-relative
        velocity (still air)
    v_air_ned_m_s : optional (N, 3) air-relative NED velocity of ``x`` (m/s),
        when the caller has it already
    full : False skips what only the log reads (the coordinated form's
        LOS-only body rates and bank command become None; the path preview
        needs neither); every other field is the same

    Returns
    -------
    LOSCommand
    """
    p = params or _DEFAULT_PARAMS
    x = np.ascontiguousarray(as_members(x, 12))
    n = x.shape[0]
    wp = _rows3(wp_ned_m, n, "wp_ned_m")
    v_air = velocities_ned(x) if v_air_ned_m_s is None else _rows3(v_air_ned_m_s, n, "v_air_ned_m_s")
    v_track = v_air if v_ground_ned_m_s is None else _rows3(v_ground_ned_m_s, n, "v_ground_ned_m_s")
    inputs = LOSInputs(x, wp, v_air, v_track, _vector(gamma_cmd_rad, n), _vector(airspeed_m_s, n))
    vectors, scalars, valid = los_kernel(inputs, p.gains, bool(full))
    return los_fields(vectors, scalars, valid, p.coordinated and not full)


class AltitudeHold:
    """PI altitude hold producing a flight-path-angle command, one integrator per member.

    ``e_z = z - z_ref`` (m, positive when the member is *below* its reference,
    NED z is down), ``gamma_c = clip(kp e_z + ki int(e_z dt), +-gamma_max)``:
    positive (climb) when too low. The integrator is frozen while the output is
    saturated in the direction of the error (anti-windup). The state is explicit:
    :attr:`integral_m_s`; :meth:`reset` clears it.

    Parameters
    ----------
    n_members : number of members N
    params : gains ``kp_alt_rad_m``, ``ki_alt_rad_m_s`` and limit ``max_climb_rad``
    """

    def __init__(self, n_members: int, params: LOSParams | None = None) -> None:
        self.params = params or LOSParams()
        self.integral_m_s = np.zeros(int(n_members))

    def reset(self) -> None:
        self.integral_m_s[:] = 0.0

    def step(
        self, dt_s: float, z_m: ArrayLike, z_ref_m: ArrayLike, speed_err_m_s: ArrayLike | None = None
    ) -> np.ndarray:
        """Advance the integrators by ``dt_s`` and return gamma_c (N,) (rad).

        Non-finite references give zero error (hold) for that member. ``speed_err_m_s`` (N,):
        ``V - V_ref`` (m/s) for the airspeed term (``params.k_speed_gamma_s_m``); None: 0.
        """
        p = self.params
        z = np.ascontiguousarray(np.asarray(z_m, dtype=np.float64).reshape(-1))
        n = z.shape[0]
        integral = np.ascontiguousarray(
            np.broadcast_to(np.asarray(self.integral_m_s, dtype=np.float64), (n,))
        )
        self.integral_m_s, gamma = altitude_hold_kernel(
            float(dt_s), z, _vector(z_ref_m, n), integral, p.gains, _vector(speed_err_m_s, n)
        )
        return gamma


_DEFAULT_PARAMS = LOSParams()
