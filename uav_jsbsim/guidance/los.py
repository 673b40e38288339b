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

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim import _jit
from uav_jsbsim._fastnp import clip, norm_rows
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance import _jit_los
from uav_jsbsim.guidance._choices import check_choices
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.state import PHI, POS, PSI, THETA, VT, as_members, dcm_body_to_ned, velocity_ned_m_s

__all__ = [
    "AltitudeHold",
    "LOSCommand",
    "LOSParams",
    "coordinated_body_rates",
    "course_and_flight_path",
    "los_command",
    "los_geometry",
]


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
    rate_limit_rad_s : symmetric limits on the output [p, q, r] commands (rad/s).
    altitude_hold : if True, the flight-path command comes from a PI on the
        altitude error (:class:`AltitudeHold`) instead of the waypoint elevation.
    kp_alt_rad_m, ki_alt_rad_m_s : altitude-hold PI gains: 0.005 rad/m (20 m
        error -> 5.7 deg climb; altitude time constant 1/(V kp) ~ 8 s at 25 m/s)
        and 2e-4 rad/(m s) (integral time ~ 25 s, slower than the P loop).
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
    rate_limit_rad_s: tuple[float, float, float] = (1.0, 0.6, 0.6)
    altitude_hold: bool = False
    kp_alt_rad_m: float = 0.005
    ki_alt_rad_m_s: float = 2e-4
    min_speed_m_s: float = 1.0
    track: Literal["course", "heading"] = "course"

    def __post_init__(self) -> None:
        check_choices(self, "guidance")
        positive = ("k_n_1_s", "k_phi_1_s", "k_gamma_1_s", "min_speed_m_s")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise UserError(f"guidance.{name} must be a positive number, got {value!r}")
        for name, upper in (("max_bank_rad", math.radians(80.0)), ("max_climb_rad", math.radians(45.0))):
            value = getattr(self, name)
            if not (0 < value <= upper):
                raise UserError(
                    f"guidance.{name} must be in (0, {upper:.3f}] rad, got {value!r}; give it in radians"
                )
        if len(self.rate_limit_rad_s) != 3 or not all(v > 0 for v in self.rate_limit_rad_s):
            raise UserError(
                f"guidance.rate_limit_rad_s must be three positive numbers [p, q, r], "
                f"got {self.rate_limit_rad_s!r}"
            )
        if self.kp_alt_rad_m < 0 or self.ki_alt_rad_m_s < 0:
            raise UserError("guidance.kp_alt_rad_m and guidance.ki_alt_rad_m_s must be >= 0")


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
        """Flat ``(N,)`` arrays for the tidy log, e.g. ``los_eps_rad``, ``los_n_x``.

        These are the LOS-only values; the final commands (after the formation
        laws) are in :class:`~uav_jsbsim.guidance.pipeline.FormationOutput`.
        """
        return {
            f"{prefix}eps_rad": self.eps_rad,
            f"{prefix}n_x": self.n_ned[:, 0],
            f"{prefix}n_y": self.n_ned[:, 1],
            f"{prefix}n_z": self.n_ned[:, 2],
            f"{prefix}distance_m": self.distance_m,
            f"{prefix}chi_err_rad": self.chi_err_rad,
            f"{prefix}psi_dot_cmd_rad_s": self.psi_dot_cmd_rad_s,
            f"{prefix}gamma_cmd_rad": self.gamma_cmd_rad,
            f"{prefix}gamma_dot_cmd_rad_s": self.gamma_dot_cmd_rad_s,
            f"{prefix}phi_cmd_rad": self.phi_cmd_rad,
        }


def course_and_flight_path(v_ned_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Course chi (from north, positive toward east) and flight-path angle gamma (up positive).

    Parameters
    ----------
    v_ned_m_s : (N, 3) NED velocity (m/s)

    Returns
    -------
    chi_rad, gamma_rad : (N,) each
    """
    v = np.asarray(v_ned_m_s, dtype=float)
    v_h = np.hypot(v[:, 0], v[:, 1])
    return np.arctan2(v[:, 1], v[:, 0]), np.arctan2(-v[:, 2], v_h)


def los_geometry(
    pos_ned_m: ArrayLike, wp_ned_m: ArrayLike, v_ned_m_s: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs. (4), (6), (7): LOS vector, LOS angle and unit rotation axis.

    Parameters
    ----------
    pos_ned_m : (N, 3) UAV positions x_c (m, NED)
    wp_ned_m : (N, 3) target waypoints x_w (m, NED)
    v_ned_m_s : (N, 3) velocities V_T (m/s, NED)

    Returns
    -------
    los_ned_m : (N, 3) ``x_c - x_w`` (m)
    eps_rad : (N,) angle between V and ``x_w - x_c`` in [0, pi] (atan2 form)
    n_ned : (N, 3) unit vector along ``LOS x V`` (zeros when eps = 0; the down
        axis made orthogonal to V when the waypoint is dead behind)
    """
    pos = as_members(pos_ned_m, 3)
    wp = as_members(wp_ned_m, 3)
    v = as_members(v_ned_m_s, 3)
    los = pos - wp
    # los x v written out (what np.cross computes, product by product: the same bits, less overhead)
    c = np.empty_like(los)
    c[:, 0] = los[:, 1] * v[:, 2] - los[:, 2] * v[:, 1]
    c[:, 1] = los[:, 2] * v[:, 0] - los[:, 0] * v[:, 2]
    c[:, 2] = los[:, 0] * v[:, 1] - los[:, 1] * v[:, 0]
    c_norm = norm_rows(c, axis=1)
    along = -np.einsum("ni,ni->n", los, v)  # (x_w - x_c) . V
    eps = np.arctan2(c_norm, along)
    scale = norm_rows(los, axis=1) * norm_rows(v, axis=1)
    ok = c_norm > 1e-9 * scale
    n = np.zeros_like(c)
    n[ok] = c[ok] / c_norm[ok, None]
    behind = ~ok & (along < 0) & (scale > 0)
    if np.any(behind):
        v_hat = v[behind] / np.linalg.norm(v[behind], axis=1, keepdims=True)
        axis = np.zeros_like(v_hat)
        axis[:, 2] = 1.0
        # a vertical V has no "right": fall back to east
        vertical = np.abs(v_hat[:, 2]) > 0.999
        axis[vertical] = (0.0, 1.0, 0.0)
        axis -= np.einsum("ni,ni->n", axis, v_hat)[:, None] * v_hat
        n[behind] = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        eps[behind] = np.pi
    eps[~ok & ~behind] = 0.0
    return los, eps, n


def coordinated_body_rates(
    x: np.ndarray,
    psi_dot_cmd_rad_s: ArrayLike,
    gamma_dot_cmd_rad_s: ArrayLike,
    params: LOSParams,
    *,
    v_air_ned_m_s: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Body-rate commands of a coordinated turn for course-rate and flight-path-rate commands.

    The flight-path-rate command is first limited so that gamma does not pass
    ``+-params.max_climb_rad`` (``k_gamma (+-gamma_max - gamma)`` bounds), then
    the relations of the module docstring give [p, q, r], clipped to
    ``params.rate_limit_rad_s``.

    Parameters
    ----------
    x : (N, 12) states
    psi_dot_cmd_rad_s : (N,) course-rate command (rad/s, positive = turn right)
    gamma_dot_cmd_rad_s : (N,) flight-path-rate command (rad/s, positive = pitch up)
    params : guidance parameters
    v_air_ned_m_s : optional (N, 3) air-relative NED velocity of ``x`` (m/s),
        when the caller has it already (:func:`~uav_jsbsim.state.velocity_ned_m_s`)

    Returns
    -------
    rates_rad_s : (N, 3) [p_c, q_c, r_c] (rad/s)
    phi_cmd_rad : (N,) bank command (rad)
    """
    x = as_members(x, 12)
    if _jit.ENABLED:  # compiled kernel, same arithmetic (uav_jsbsim.guidance._jit_los)
        fast = _jit_los.coordinated_body_rates_fast(
            x, psi_dot_cmd_rad_s, gamma_dot_cmd_rad_s, params, v_air_ned_m_s
        )
        if fast is not None:
            return fast
    vt = np.maximum(x[:, VT], params.min_speed_m_s)
    phi, theta = x[:, PHI], x[:, THETA]
    v_air = velocity_ned_m_s(x) if v_air_ned_m_s is None else v_air_ned_m_s
    gamma = np.arctan2(-v_air[:, 2], np.hypot(v_air[:, 0], v_air[:, 1]))  # course_and_flight_path's gamma
    g, k_g, g_max = G0_M_S2, params.k_gamma_1_s, params.max_climb_rad
    gamma_dot_c = _members_vector(gamma_dot_cmd_rad_s, vt.shape)
    gamma_dot = clip(gamma_dot_c, k_g * (-g_max - gamma), k_g * (g_max - gamma))
    psi_dot_c = _members_vector(psi_dot_cmd_rad_s, vt.shape)
    phi_cmd = clip(np.arctan(vt * psi_dot_c / g), -params.max_bank_rad, params.max_bank_rad)
    # turn rate the present bank produces (coordinated, level lift); clipped so an upset
    # attitude does not ask for huge rates
    psi_dot = g * np.tan(clip(phi, -params.max_bank_rad, params.max_bank_rad)) / vt
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    rates = np.empty((vt.shape[0], 3))  # column assignment: cheaper than np.stack for few members
    rates[:, 0] = params.k_phi_1_s * (phi_cmd - phi) - psi_dot * st
    rates[:, 1] = psi_dot * sf * ct + gamma_dot * cf
    rates[:, 2] = psi_dot * cf * ct - gamma_dot * sf
    lim = _rate_limits(params)
    return clip(rates, -lim, lim, out=rates), phi_cmd


def _members_vector(value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` (a scalar broadcast); arrays of that shape pass as they are."""
    if isinstance(value, np.ndarray) and value.shape == shape and value.dtype == float:
        return value
    return np.broadcast_to(np.asarray(value, dtype=float), shape)


def _rate_limits(params: LOSParams) -> np.ndarray:
    """``params.rate_limit_rad_s`` as an array, built once per parameter set (they are frozen)."""
    lim = _RATE_LIMITS.get(params.rate_limit_rad_s)
    if lim is None:
        lim = _RATE_LIMITS[params.rate_limit_rad_s] = np.asarray(params.rate_limit_rad_s, dtype=float)
        lim.setflags(write=False)
    return lim


_RATE_LIMITS: dict[tuple[float, float, float], np.ndarray] = {}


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
    p = params or LOSParams()
    x = as_members(x, 12)
    n_members = x.shape[0]
    wp = as_members(wp_ned_m, 3)
    if wp.shape[0] != n_members:
        raise ValueError(f"wp_ned_m has {wp.shape[0]} rows for {n_members} members")
    if _jit.ENABLED:  # compiled kernel, same arithmetic (uav_jsbsim.guidance._jit_los)
        fast = _jit_los.los_command_arrays(
            x, wp, p, gamma_cmd_rad, airspeed_m_s, v_ground_ned_m_s, v_air_ned_m_s, full
        )
        if fast is not None:
            return LOSCommand(*fast)
    valid = np.all(np.isfinite(wp), axis=1)
    pos = x[:, POS]
    wp_safe = np.where(valid[:, None], wp, pos)
    v_air = velocity_ned_m_s(x) if v_air_ned_m_s is None else v_air_ned_m_s
    v_ned = v_air if v_ground_ned_m_s is None else as_members(v_ground_ned_m_s, 3)
    los, eps, n = los_geometry(pos, wp_safe, v_ned)
    omega_ned = p.k_n_1_s * eps[:, None] * n
    vt = np.maximum(x[:, VT], p.min_speed_m_s)
    chi, gamma = course_and_flight_path(v_ned)

    to_wp = wp_safe - pos
    horiz_m = np.hypot(to_wp[:, 0], to_wp[:, 1])
    # waypoint straight above/below: no defined bearing, no heading command
    chi_err = np.where(horiz_m > 1e-6, wrap_pi(np.arctan2(to_wp[:, 1], to_wp[:, 0]) - chi), 0.0)
    gamma_wp = np.arctan2(-to_wp[:, 2], horiz_m)
    if gamma_cmd_rad is None:
        gamma_c = np.where(valid, gamma_wp, 0.0)
    else:
        gamma_c = np.broadcast_to(np.asarray(gamma_cmd_rad, dtype=float), (n_members,))
    gamma_c = clip(gamma_c, -p.max_climb_rad, p.max_climb_rad)

    if p.coordinated:
        psi_dot_max = G0_M_S2 * np.tan(p.max_bank_rad) / vt
        psi_dot_c = np.where(valid, clip(p.k_n_1_s * chi_err, -psi_dot_max, psi_dot_max), 0.0)
        # gamma_c is already inside the climb limit, so this is within the bounds of
        # coordinated_body_rates' flight-path limiter
        gamma_dot_c = p.k_gamma_1_s * (gamma_c - gamma)
        rates = phi_cmd = None
        if full:
            rates, phi_cmd = coordinated_body_rates(x, psi_dot_c, gamma_dot_c, p, v_air_ned_m_s=v_air)
    else:
        # frame of the velocity: right (horizontal) and "down" (V x right) axes
        e_right = np.stack([-np.sin(chi), np.cos(chi), np.zeros(n_members)], axis=1)
        v_hat = v_ned / np.maximum(np.linalg.norm(v_ned, axis=1, keepdims=True), 1e-12)
        e_down = np.cross(v_hat, e_right)
        lim = np.asarray(p.rate_limit_rad_s, dtype=float)
        omega = omega_ned.copy()
        if gamma_cmd_rad is not None:
            gd = p.k_gamma_1_s * (gamma_c - gamma)
            omega += (gd - np.einsum("ni,ni->n", omega, e_right))[:, None] * e_right
        omega[~valid] = 0.0
        r_b2n = dcm_body_to_ned(x[:, PHI], x[:, THETA], x[:, PSI])
        rates = clip(np.einsum("nji,nj->ni", r_b2n, omega), -lim, lim)
        psi_dot_c = np.einsum("ni,ni->n", omega, e_down) / np.maximum(np.cos(gamma), 1e-3)
        gamma_dot_c = np.einsum("ni,ni->n", omega, e_right)
        phi_cmd = np.full(n_members, np.nan)

    if airspeed_m_s is None:
        v_ref = x[:, VT].copy()
    else:
        v_ref = np.broadcast_to(np.asarray(airspeed_m_s, dtype=float), (n_members,)).copy()
    return LOSCommand(
        rates_rad_s=rates,
        airspeed_m_s=v_ref,
        eps_rad=np.where(valid, eps, 0.0),
        n_ned=np.where(valid[:, None], n, 0.0),
        omega_ned_rad_s=np.where(valid[:, None], omega_ned, 0.0),
        distance_m=np.where(valid, norm_rows(los, axis=1), np.nan),
        chi_err_rad=np.where(valid, chi_err, 0.0),
        psi_dot_cmd_rad_s=psi_dot_c,
        gamma_cmd_rad=gamma_c,
        gamma_dot_cmd_rad_s=gamma_dot_c,
        phi_cmd_rad=phi_cmd,
        valid=valid,
    )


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

    def step(self, dt_s: float, z_m: ArrayLike, z_ref_m: ArrayLike) -> np.ndarray:
        """Advance the integrators by ``dt_s`` and return gamma_c (N,) (rad).

        Non-finite references give zero error (hold) for that member.
        """
        p = self.params
        if _jit.ENABLED:  # compiled kernel, same arithmetic (uav_jsbsim.guidance._jit_los)
            fast = _jit_los.altitude_hold_step(p, self.integral_m_s, dt_s, z_m, z_ref_m)
            if fast is not None:
                self.integral_m_s, gamma_c = fast
                return gamma_c
        z = np.asarray(z_m, dtype=float)
        z_ref = np.broadcast_to(np.asarray(z_ref_m, dtype=float), z.shape)
        err = np.where(np.isfinite(z_ref), z - z_ref, 0.0)
        unsat = p.kp_alt_rad_m * err + p.ki_alt_rad_m_s * (self.integral_m_s + err * dt_s)
        winding = (np.abs(unsat) > p.max_climb_rad) & (np.sign(unsat) == np.sign(err))
        self.integral_m_s = np.where(winding, self.integral_m_s, self.integral_m_s + err * dt_s)
        gamma = p.kp_alt_rad_m * err + p.ki_alt_rad_m_s * self.integral_m_s
        return clip(gamma, -p.max_climb_rad, p.max_climb_rad)
