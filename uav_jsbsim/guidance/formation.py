"""Formation keeping, swarm rules and obstacle avoidance on top of the LOS commands.

All laws are pure functions of the states of *one* tick (lockstep): a
member's command at tick k depends only on the states of tick k (its own and
the other members'), the LOS command of that tick and fixed geometry.
:class:`FormationGuidance` bundles them with the two stateful pieces (waypoint
sequencing and the optional altitude integrator), whose state is explicit.

The log law (eq. 9)
-------------------
``delta = K ln(d / d0)`` for ``0 < d < d0`` and 0 for ``d >= d0``. For K > 0
it is negative inside the threshold and its magnitude grows without bound as
``d -> 0``; it is clipped to ``+-max_abs`` (which is also the value at
``d <= 0``). How the (negative) delta is applied decides the direction:

* **throttle** channel (the paper's choice for member-member clearance): the
  delta is added to the airspeed reference (m/s) of the member that has the
  neighbour *ahead* (it slows down) and subtracted for the member that has it
  behind (it speeds up); "ahead" is ``(p_j - p_i) . V_i > 0``; exactly abeam,
  the member with the lower index counts as the one in front.
* **yaw_rate** channel (member-member, optional) and **obstacles** (always):
  the delta is added to the course-rate command with the sign of
  ``(V_i x (p_j - p_i))_z`` (NED z down: positive when the other body is to the
  right), so ``K ln(d/d0) < 0`` turns *away* from it. Dead ahead or dead behind
  (zero cross product) the member turns **right**, as in the rules of the air.

Channels of the corrections
---------------------------
Every steering correction is a course-rate increment ``d_psi_dot`` (rad/s,
positive = right) or a flight-path-rate increment ``d_gamma_dot`` (rad/s,
positive = up). In the coordinated mode (:class:`~uav_jsbsim.guidance.los.LOSParams`)
they are added to the LOS course/flight-path rates *before* the bank/turn
conversion, so an avoidance turn is a banked turn (bounded by the bank
limit). In the paper's pure form they are added to the body yaw rate r and
pitch rate q directly ("the yaw angular rate is modified").

Rules
-----
* Repulsion (all members): from the nearest member when closer than
  ``d0_m``, through the log law on the channel ``repulsion_channel``.
* Attraction (not the leader): when the nearest member is farther than
  ``d_max_m``, turn toward it: ``k_attract (bearing - chi)``, horizontal only
  (altitudes come from the waypoints).
* Alignment (not the leader): ``k_align (mean_course - chi)`` over the other
  members within ``align_radius_m`` (circular mean of their courses).
* Obstacles (all members): clearance = distance to the obstacle *centre*, as
  in the paper; the safety radius is reported separately (diagnostics,
  metrics). Below ``obstacle_trigger_m`` the log law with
  ``d0 = obstacle_trigger_m`` turns the member away; contributions of several
  obstacles add up.
* Leader/follower (when ``leader_index`` is set and slots are given): each
  follower's slot is ``leader position + offset``, the offset in NED
  (``slot_frame="ned"``) or in the leader's heading frame [forward, right,
  down] rotated by the leader's yaw angle psi (``"heading"``). The slot error
  ``e = slot - p`` is resolved along the leader's heading (along, cross,
  down). Along-track -> airspeed reference ``V_leader + k_along e_along``
  (clipped ``+-max_along_m_s``); with ``follower_correction="rate"`` the
  follower keeps flying its own waypoints and cross/vertical errors add
  ``k_cross e_cross`` to the course rate and ``-k_vert e_down`` to the
  flight-path rate (the LOS term provides the damping); with
  ``"waypoint"`` the follower's LOS target is replaced by a point
  ``slot_lookahead_m`` ahead of its slot along the leader's heading
  (:func:`follower_targets`, done by :class:`FormationGuidance`).

The airspeed reference is finally clipped to ``[airspeed_min_m_s,
airspeed_max_m_s]`` and the rates to ``LOSParams.rate_limit_rad_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.los import (
    AltitudeHold,
    LOSCommand,
    LOSParams,
    WaypointManager,
    coordinated_body_rates,
    course_and_flight_path,
    los_command,
    wrap_pi,
)
from uav_jsbsim.state import POS, PSI, VT, Z, as_members, velocity_ned_m_s

__all__ = [
    "LAW_ALIGNMENT",
    "LAW_ATTRACTION",
    "LAW_OBSTACLE",
    "LAW_REPULSION",
    "LAW_SLOT",
    "FormationGuidance",
    "FormationOutput",
    "FormationParams",
    "GuidanceOutput",
    "follower_targets",
    "formation_commands",
    "log_law",
    "pairwise_distances_m",
    "slot_errors_m",
    "slot_positions_ned_m",
]

#: Bits of the ``active_laws`` diagnostic.
LAW_REPULSION = 1
LAW_ATTRACTION = 2
LAW_ALIGNMENT = 4
LAW_OBSTACLE = 8
LAW_SLOT = 16


def log_law(d_m: ArrayLike, d0_m: float, gain: float, max_abs: float = math.inf) -> np.ndarray:
    """Eq. (9): ``gain * ln(d / d0)`` for ``0 < d < d0``, 0 for ``d >= d0``, clipped.

    Parameters
    ----------
    d_m : distances (m), any shape; ``d <= 0`` gives the clipped limit
    d0_m : threshold clearance d0 (m), > 0
    gain : K (units of the output)
    max_abs : clip magnitude of the output (same units as ``gain``)

    Returns
    -------
    Array of the shape of ``d_m``: 0 outside the threshold, sign of ``-gain``
    inside, magnitude growing as d -> 0 up to ``max_abs``. NaN distances give 0.
    """
    d = np.asarray(d_m, dtype=float)
    inside = np.isfinite(d) & (d < d0_m)
    with np.errstate(divide="ignore"):
        raw = gain * np.log(np.maximum(d, 0.0) / d0_m)
    out = np.where(inside, raw, 0.0)
    return np.clip(out, -max_abs, max_abs)


@dataclass(frozen=True)
class FormationParams:
    """Gains and distances of the formation, swarm and avoidance laws (SI units).

    Defaults are for an Aerosonde-class UAV (2.9 m span, 25 m/s, ~90 m turn
    radius at 35 deg bank) flying the paper's 50 m spacing.

    Attributes
    ----------
    d0_m : repulsion threshold clearance d0 of eq. (9) (m); 30 m = ~10 spans,
        inside the paper's 50 m spacing so a nominal formation is quiet.
    d_max_m : maximum formation distance (m); beyond it a member is attracted
        to its nearest neighbour. 150 m = 3x the nominal spacing.
    min_separation_m : safety threshold (m) for reporting (diagnostic flag,
        plots, metrics); not used by any law. 10 m ~ 3 spans.
    repulsion_channel : ``"throttle"`` (airspeed reference, the paper) or
        ``"yaw_rate"`` (course rate).
    k_th_m_s : log-law gain K_th on the airspeed reference (m/s): at d = d0/2 the
        reference changes by 3.5 m/s.
    max_repulsion_m_s : clip of the airspeed repulsion (m/s).
    k_rep_rad_s : log-law gain for the ``"yaw_rate"`` channel (rad/s).
    max_repulsion_rad_s : clip of that course-rate increment (rad/s).
    k_attract_1_s : attraction gain on the bearing error to the nearest member
        (1/s); below K_N so the waypoints still dominate.
    k_align_1_s : alignment gain on the error to the neighbours' mean course (1/s).
    align_radius_m : neighbours within this distance are used for alignment (m).
    enable_repulsion, enable_attraction, enable_alignment, enable_obstacles :
        switch the rules on/off.
    obstacle_trigger_m : trigger clearance (m), the paper's 250 m; it is also the
        d0 of the obstacle log law.
    k_obs_rad_s : obstacle log-law gain (rad/s). 1 rad/s: at 150 m clearance the
        avoidance (0.51 rad/s) beats the largest LOS course-rate command (the
        bank-limited 0.27 rad/s), so the member keeps turning away.
    max_obstacle_rad_s : clip of the obstacle course-rate increment (rad/s).
    obstacle_avoiders : ``"all"`` (default): every member runs the obstacle law
        with the trigger above; ``"leader"``: as in the paper, only the master's
        yaw rate is modified at ``obstacle_trigger_m``, and the followers, which
        keep their slots on the master, react only as a safety net inside
        ``follower_obstacle_trigger_m``. With ``"all"`` a follower on the other
        side of the obstacle turns the other way and the formation splits.
    follower_obstacle_trigger_m : followers' trigger (and log-law d0) in the
        ``"leader"`` mode (m).
        ``"formation"``: every member reacts at ``obstacle_trigger_m``, but all
        turn to the side the leader turns to, so the formation passes the
        obstacle on one side.
    leader_index : index of the leader (master); None: no leader/follower law
        and no exemptions.
    slot_frame : ``"ned"`` (offsets in NED, as the paper's waypoint lists) or
        ``"heading"`` (offsets [forward, right, down] in the leader's heading frame).
    follower_correction : ``"rate"`` or ``"waypoint"`` (see module docstring).
    k_along_1_s : along-track gain (m/s per m): 10 m behind -> +1 m/s; with the
        leader's airspeed as base this is a 10 s first-order convergence.
    max_along_m_s : clip of the along-track airspeed correction (m/s).
    follow_leader_speed : base the follower's airspeed on the leader's present
        airspeed (True) instead of its own mission airspeed.
    k_cross_rad_s_m : cross-track gain (rad/s per m); with K_N = 0.5 1/s and
        25 m/s the lateral loop has omega_n ~ 0.22 rad/s, damping ~1.1.
    k_vert_rad_s_m : vertical gain (rad/s per m) on the flight-path rate.
    max_cross_rad_s : clip of each of those two increments (rad/s).
    slot_lookahead_m : lookahead ahead of the slot in the ``"waypoint"`` mode
        (m); 200 m gives omega_n ~ 0.25 rad/s, damping ~1 with K_N = 0.5.
    airspeed_min_m_s, airspeed_max_m_s : envelope of the airspeed reference
        (m/s); 18 m/s keeps a margin above the stall, 32 m/s is near full throttle.
    """

    d0_m: float = 30.0
    d_max_m: float = 150.0
    min_separation_m: float = 10.0
    repulsion_channel: Literal["throttle", "yaw_rate"] = "throttle"
    k_th_m_s: float = 5.0
    max_repulsion_m_s: float = 8.0
    k_rep_rad_s: float = 0.3
    max_repulsion_rad_s: float = 0.5
    k_attract_1_s: float = 0.3
    k_align_1_s: float = 0.1
    align_radius_m: float = 150.0
    enable_repulsion: bool = True
    enable_attraction: bool = True
    enable_alignment: bool = True
    enable_obstacles: bool = True
    obstacle_trigger_m: float = 250.0
    k_obs_rad_s: float = 1.0
    max_obstacle_rad_s: float = 1.0
    obstacle_avoiders: Literal["all", "leader", "formation"] = "all"
    follower_obstacle_trigger_m: float = 100.0
    leader_index: int | None = None
    slot_frame: Literal["ned", "heading"] = "ned"
    follower_correction: Literal["rate", "waypoint"] = "rate"
    k_along_1_s: float = 0.1
    max_along_m_s: float = 5.0
    follow_leader_speed: bool = True
    k_cross_rad_s_m: float = 2e-3
    k_vert_rad_s_m: float = 2e-3
    max_cross_rad_s: float = 0.2
    slot_lookahead_m: float = 200.0
    airspeed_min_m_s: float = 18.0
    airspeed_max_m_s: float = 32.0

    def __post_init__(self) -> None:
        positive = (
            "d0_m", "d_max_m", "min_separation_m", "obstacle_trigger_m", "align_radius_m",
            "max_repulsion_m_s", "max_repulsion_rad_s", "max_obstacle_rad_s", "max_along_m_s",
            "follower_obstacle_trigger_m",
            "max_cross_rad_s", "slot_lookahead_m", "airspeed_min_m_s",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise UserError(f"formation.{name} must be a positive number, got {value!r}")
        nonneg = (
            "k_th_m_s", "k_rep_rad_s", "k_attract_1_s", "k_align_1_s", "k_obs_rad_s",
            "k_along_1_s", "k_cross_rad_s_m", "k_vert_rad_s_m",
        )  # fmt: skip
        for name in nonneg:
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise UserError(f"formation.{name} must be a number >= 0, got {value!r}")
        if self.d_max_m <= self.d0_m:
            raise UserError(
                f"formation.d_max_m ({self.d_max_m}) must exceed formation.d0_m ({self.d0_m}): "
                "attraction and repulsion would fight"
            )
        if self.airspeed_max_m_s <= self.airspeed_min_m_s:
            raise UserError("formation.airspeed_max_m_s must exceed formation.airspeed_min_m_s")
        if self.repulsion_channel not in ("throttle", "yaw_rate"):
            raise UserError(
                "formation.repulsion_channel must be 'throttle' or 'yaw_rate', "
                f"got {self.repulsion_channel!r}"
            )
        if self.slot_frame not in ("ned", "heading"):
            raise UserError(f"formation.slot_frame must be 'ned' or 'heading', got {self.slot_frame!r}")
        if self.follower_correction not in ("rate", "waypoint"):
            raise UserError(
                "formation.follower_correction must be 'rate' or 'waypoint', "
                f"got {self.follower_correction!r}"
            )
        if self.leader_index is not None and self.leader_index < 0:
            raise UserError(f"formation.leader_index must be >= 0 or None, got {self.leader_index!r}")


def pairwise_distances_m(pos_ned_m: ArrayLike) -> np.ndarray:
    """(N, N) distances between members (m); the diagonal is +inf."""
    pos = as_members(pos_ned_m, 3)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d


def _heading_axes(psi_rad: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Forward and right horizontal unit vectors (NED) for yaw angles psi, each (..., 3)."""
    psi = np.asarray(psi_rad, dtype=float)
    zero = np.zeros_like(psi)
    fwd = np.stack([np.cos(psi), np.sin(psi), zero], axis=-1)
    right = np.stack([-np.sin(psi), np.cos(psi), zero], axis=-1)
    return fwd, right


def slot_positions_ned_m(
    leader_pos_ned_m: ArrayLike,
    leader_psi_rad: ArrayLike,
    slots_m: ArrayLike,
    frame: Literal["ned", "heading"] = "ned",
) -> np.ndarray:
    """Commanded slot positions from the leader's position and yaw angle.

    Parameters
    ----------
    leader_pos_ned_m : (3,) or (T, 3) leader positions (m, NED)
    leader_psi_rad : scalar or (T,) leader yaw angle psi (rad)
    slots_m : (N, 3) offsets (m): NED [north, east, down] for ``frame="ned"``,
        [forward, right, down] in the leader's heading frame for ``"heading"``
    frame : offset frame

    Returns
    -------
    (N, 3) for a single leader position, (T, N, 3) for T positions
    """
    lp = np.asarray(leader_pos_ned_m, dtype=float)
    psi = np.asarray(leader_psi_rad, dtype=float)
    slots = np.asarray(slots_m, dtype=float).reshape(-1, 3)
    if frame == "ned":
        offset = np.broadcast_to(slots, psi.shape + slots.shape)
    elif frame == "heading":
        fwd, right = _heading_axes(psi)
        down = np.array([0.0, 0.0, 1.0])
        offset = (
            slots[..., 0:1] * fwd[..., None, :]
            + slots[..., 1:2] * right[..., None, :]
            + slots[..., 2:3] * down
        )
    else:
        raise UserError(f"slot frame must be 'ned' or 'heading', got {frame!r}")
    return lp[..., None, :] + offset


def slot_errors_m(
    pos_ned_m: np.ndarray, slot_ned_m: np.ndarray, leader_psi_rad: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slot error ``slot - p`` resolved along the leader's heading: (along, cross, down), m.

    Positive along: the slot is ahead (speed up); positive cross: the slot is to
    the right; positive down: the slot is below.
    """
    e = np.asarray(slot_ned_m, dtype=float) - np.asarray(pos_ned_m, dtype=float)
    fwd, right = _heading_axes(leader_psi_rad)
    return (
        np.einsum("...i,...i->...", e, fwd),
        np.einsum("...i,...i->...", e, right),
        e[..., 2],
    )


def _followers(n_members: int, params: FormationParams, slots: np.ndarray | None) -> np.ndarray:
    """(N,) bool: members that keep a slot (not the leader, finite slot row)."""
    mask = np.zeros(n_members, dtype=bool)
    if params.leader_index is None or slots is None:
        return mask
    if params.leader_index >= n_members:
        raise UserError(f"formation.leader_index {params.leader_index} is not a member (N = {n_members})")
    mask = np.all(np.isfinite(slots), axis=1)
    mask[params.leader_index] = False
    return mask


def _check_slots(slots_m: ArrayLike | None, n_members: int) -> np.ndarray | None:
    if slots_m is None:
        return None
    slots = np.asarray(slots_m, dtype=float)
    if slots.shape != (n_members, 3):
        raise UserError(f"formation slots must have shape ({n_members}, 3), got {slots.shape}")
    return slots


def follower_targets(x: np.ndarray, slots_m: ArrayLike, params: FormationParams) -> np.ndarray:
    """LOS targets of the followers in the ``"waypoint"`` mode: slot + lookahead along the leader.

    Parameters
    ----------
    x : (N, 12) states
    slots_m : (N, 3) slot offsets (frame ``params.slot_frame``)
    params : formation parameters (``leader_index`` must be set)

    Returns
    -------
    (N, 3) targets (m, NED); NaN rows for the leader and members without a slot
    """
    x = as_members(x, 12)
    slots = _check_slots(slots_m, x.shape[0])
    out = np.full((x.shape[0], 3), np.nan)
    follow = _followers(x.shape[0], params, slots)
    if not follow.any():
        return out
    lead = params.leader_index
    slot_pos = slot_positions_ned_m(x[lead, POS], x[lead, PSI], slots, params.slot_frame)
    fwd, _ = _heading_axes(x[lead, PSI])
    out[follow] = slot_pos[follow] + params.slot_lookahead_m * fwd
    return out


@dataclass
class FormationOutput:
    """Result of :func:`formation_commands` for one tick.

    Attributes
    ----------
    rates_rad_s : (N, 3) body-rate commands [p, q, r] (rad/s)
    airspeed_m_s : (N,) airspeed references (m/s)
    diagnostics : dict of (N,) arrays, see :func:`formation_commands`
    """

    rates_rad_s: np.ndarray
    airspeed_m_s: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)


def formation_commands(
    x: np.ndarray,
    los: LOSCommand,
    params: FormationParams | None = None,
    los_params: LOSParams | None = None,
    *,
    slots_m: ArrayLike | None = None,
    obstacles_ned_m: ArrayLike | None = None,
    obstacle_radius_m: ArrayLike | None = None,
) -> FormationOutput:
    """Apply the formation, swarm and obstacle laws to the LOS commands of one tick (pure).

    Parameters
    ----------
    x : (N, 12) states of all members at this tick
    los : LOS commands of this tick (:func:`~uav_jsbsim.guidance.los.los_command`)
    params : formation parameters (default :class:`FormationParams`)
    los_params : the guidance parameters the LOS command was made with
        (coordinated or pure form, limits)
    slots_m : optional (N, 3) slot offsets (leader row ignored; NaN rows: no slot)
    obstacles_ned_m : optional (N_obs, 3) obstacle centres (m, NED)
    obstacle_radius_m : optional scalar or (N_obs,) safety radii (m), reported only

    Returns
    -------
    FormationOutput
        ``diagnostics`` holds (N,) arrays: the final ``phi_cmd_rad`` (bank
        command, NaN in the pure form), ``psi_dot_cmd_rad_s`` and
        ``gamma_dot_cmd_rad_s`` (course/flight-path-rate commands including the
        corrections), ``nn_distance_m`` (inf when N = 1),
        ``nn_index`` (-1), ``obstacle_clearance_m`` (distance to the nearest
        obstacle centre; NaN without obstacles), ``obstacle_index`` (-1),
        ``obstacle_margin_m`` (clearance - safety radius of that obstacle),
        ``law_repulsion``, ``law_attraction``, ``law_alignment``,
        ``law_obstacle``, ``law_slot`` (bool), ``active_laws`` (int bitmask of
        ``LAW_*``), ``separation_violation`` (nn distance < min_separation_m),
        ``obstacle_violation`` (clearance < safety radius),
        ``delta_airspeed_m_s``, ``delta_psi_dot_rad_s``,
        ``delta_gamma_dot_rad_s``, ``delta_obstacle_rad_s``,
        ``slot_x_m``/``slot_y_m``/``slot_z_m`` (commanded slot, NaN for
        non-followers), ``slot_err_along_m``, ``slot_err_cross_m``,
        ``slot_err_down_m``, ``slot_err_m``.
    """
    fp = params or FormationParams()
    lp = los_params or LOSParams()
    x = as_members(x, 12)
    n = x.shape[0]
    pos = x[:, POS]
    v_ned = velocity_ned_m_s(x)
    chi, _ = course_and_flight_path(v_ned)
    if fp.leader_index is not None and fp.leader_index >= n:
        raise UserError(f"formation.leader_index {fp.leader_index} is not a member (N = {n})")
    slots = _check_slots(slots_m, n)
    follow = _followers(n, fp, slots)
    exempt = np.zeros(n, dtype=bool)
    if fp.leader_index is not None:
        exempt[fp.leader_index] = True

    d_psi = np.zeros(n)
    d_gamma = np.zeros(n)
    d_v = np.zeros(n)
    base_v = np.asarray(los.airspeed_m_s, dtype=float).copy()

    # --- nearest neighbour ------------------------------------------------
    dist = pairwise_distances_m(pos)
    if n > 1:
        nn_idx = np.argmin(dist, axis=1)
        nn_d = dist[np.arange(n), nn_idx]
        rel_nn = pos[nn_idx] - pos
    else:
        nn_idx = np.full(n, -1)
        nn_d = np.full(n, np.inf)
        rel_nn = np.zeros((n, 3))

    # --- repulsion (log law) ----------------------------------------------
    rep = fp.enable_repulsion & (nn_d < fp.d0_m)
    if rep.any():
        if fp.repulsion_channel == "throttle":
            delta = log_law(nn_d, fp.d0_m, fp.k_th_m_s, fp.max_repulsion_m_s)
            ahead = np.einsum("ni,ni->n", rel_nn, v_ned)
            # exactly abeam: the lower index counts as in front (speeds up)
            sign = np.where(ahead > 0, 1.0, np.where(ahead < 0, -1.0, np.where(np.arange(n) < nn_idx, -1, 1)))
            d_v += np.where(rep, sign * delta, 0.0)
        else:
            delta = log_law(nn_d, fp.d0_m, fp.k_rep_rad_s, fp.max_repulsion_rad_s)
            d_psi += np.where(rep, _side_toward(v_ned, rel_nn) * delta, 0.0)

    # --- attraction -------------------------------------------------------
    att = fp.enable_attraction & ~exempt & (nn_d > fp.d_max_m) & np.isfinite(nn_d)
    if att.any():
        bearing = np.arctan2(rel_nn[:, 1], rel_nn[:, 0])
        d_psi += np.where(att, fp.k_attract_1_s * wrap_pi(bearing - chi), 0.0)

    # --- alignment --------------------------------------------------------
    ali = np.zeros(n, dtype=bool)
    if fp.enable_alignment and n > 1:
        near = dist < fp.align_radius_m
        ali = ~exempt & near.any(axis=1)
        if ali.any():
            s = near @ np.sin(chi)
            c = near @ np.cos(chi)
            mean_chi = np.arctan2(s, c)
            d_psi += np.where(ali, fp.k_align_1_s * wrap_pi(mean_chi - chi), 0.0)

    # --- fixed obstacles ----------------------------------------------------
    obs_clear = np.full(n, np.nan)
    obs_idx = np.full(n, -1)
    obs_margin = np.full(n, np.nan)
    obs_violation = np.zeros(n, dtype=bool)
    obs_active = np.zeros(n, dtype=bool)
    d_obs = np.zeros(n)
    if obstacles_ned_m is not None and np.size(obstacles_ned_m) > 0:
        obs = np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
        radius = np.broadcast_to(
            np.asarray(0.0 if obstacle_radius_m is None else obstacle_radius_m, dtype=float), (obs.shape[0],)
        )
        rel = obs[None, :, :] - pos[:, None, :]  # (N, N_obs, 3)
        d_o = np.linalg.norm(rel, axis=2)
        obs_idx = np.argmin(d_o, axis=1)
        obs_clear = d_o[np.arange(n), obs_idx]
        obs_margin = obs_clear - radius[obs_idx]
        obs_violation = obs_margin < 0
        if fp.enable_obstacles:
            trigger = np.full((n, 1), fp.obstacle_trigger_m)
            if fp.obstacle_avoiders == "leader" and fp.leader_index is not None:
                trigger[:] = fp.follower_obstacle_trigger_m
                trigger[fp.leader_index] = fp.obstacle_trigger_m
            delta = log_law(d_o, trigger, fp.k_obs_rad_s, fp.max_obstacle_rad_s)
            side = _side_toward(np.repeat(v_ned[:, None, :], obs.shape[0], axis=1), rel)
            if fp.obstacle_avoiders == "formation" and fp.leader_index is not None:
                # Everyone turns to the side the leader turns to, so the formation
                # passes the obstacle as one instead of splitting around it.
                side = np.broadcast_to(side[fp.leader_index], side.shape)
            d_obs = np.clip((side * delta).sum(axis=1), -fp.max_obstacle_rad_s, fp.max_obstacle_rad_s)
            obs_active = (d_o < trigger).any(axis=1)
            d_psi += d_obs

    # --- leader / follower slot keeping --------------------------------------
    slot_pos = np.full((n, 3), np.nan)
    e_along = np.full(n, np.nan)
    e_cross = np.full(n, np.nan)
    e_down = np.full(n, np.nan)
    if follow.any():
        lead = fp.leader_index
        psi_l = x[lead, PSI]
        slot_pos[follow] = slot_positions_ned_m(x[lead, POS], psi_l, slots, fp.slot_frame)[follow]
        ea, ec, ed = slot_errors_m(pos[follow], slot_pos[follow], psi_l)
        e_along[follow], e_cross[follow], e_down[follow] = ea, ec, ed
        if fp.follow_leader_speed:
            base_v[follow] = x[lead, VT]
        d_v[follow] += np.clip(fp.k_along_1_s * ea, -fp.max_along_m_s, fp.max_along_m_s)
        if fp.follower_correction == "rate":
            d_psi[follow] += np.clip(fp.k_cross_rad_s_m * ec, -fp.max_cross_rad_s, fp.max_cross_rad_s)
            d_gamma[follow] += np.clip(-fp.k_vert_rad_s_m * ed, -fp.max_cross_rad_s, fp.max_cross_rad_s)

    # --- combine ----------------------------------------------------------
    airspeed = np.clip(base_v + d_v, fp.airspeed_min_m_s, fp.airspeed_max_m_s)
    psi_dot_cmd = los.psi_dot_cmd_rad_s + d_psi
    gamma_dot_cmd = los.gamma_dot_cmd_rad_s + d_gamma
    if lp.coordinated:
        rates, phi_cmd = coordinated_body_rates(x, psi_dot_cmd, gamma_dot_cmd, lp)
    else:
        lim = np.asarray(lp.rate_limit_rad_s, dtype=float)
        rates = np.clip(los.rates_rad_s + np.stack([np.zeros(n), d_gamma, d_psi], axis=1), -lim, lim)
        phi_cmd = np.full(n, np.nan)

    slot_law = follow.copy()
    active = (
        rep * LAW_REPULSION
        + att * LAW_ATTRACTION
        + ali * LAW_ALIGNMENT
        + obs_active * LAW_OBSTACLE
        + slot_law * LAW_SLOT
    ).astype(int)
    diagnostics = {
        "phi_cmd_rad": phi_cmd,
        "psi_dot_cmd_rad_s": psi_dot_cmd,
        "gamma_dot_cmd_rad_s": gamma_dot_cmd,
        "nn_distance_m": nn_d,
        "nn_index": nn_idx.astype(int),
        "obstacle_clearance_m": obs_clear,
        "obstacle_index": np.asarray(obs_idx, dtype=int),
        "obstacle_margin_m": obs_margin,
        "law_repulsion": rep,
        "law_attraction": att,
        "law_alignment": ali,
        "law_obstacle": obs_active,
        "law_slot": slot_law,
        "active_laws": active,
        "separation_violation": nn_d < fp.min_separation_m,
        "obstacle_violation": obs_violation,
        "delta_airspeed_m_s": airspeed - np.asarray(los.airspeed_m_s, dtype=float),
        "delta_psi_dot_rad_s": d_psi,
        "delta_gamma_dot_rad_s": d_gamma,
        "delta_obstacle_rad_s": d_obs,
        "slot_x_m": slot_pos[:, 0],
        "slot_y_m": slot_pos[:, 1],
        "slot_z_m": slot_pos[:, 2],
        "slot_err_along_m": e_along,
        "slot_err_cross_m": e_cross,
        "slot_err_down_m": e_down,
        "slot_err_m": np.sqrt(e_along**2 + e_cross**2 + e_down**2),
    }
    return FormationOutput(rates_rad_s=rates, airspeed_m_s=airspeed, diagnostics=diagnostics)


def _side_toward(v_ned: np.ndarray, rel_ned: np.ndarray) -> np.ndarray:
    """+1 if ``rel`` is to the right of ``v`` (horizontal cross product, NED z down), else -1.

    Zero cross product (dead ahead/behind) gives -1, so that ``K ln(d/d0) < 0``
    times it turns right.
    """
    cz = v_ned[..., 0] * rel_ned[..., 1] - v_ned[..., 1] * rel_ned[..., 0]
    scale = np.hypot(v_ned[..., 0], v_ned[..., 1]) * np.hypot(rel_ned[..., 0], rel_ned[..., 1])
    return np.where(cz > 1e-9 * scale, 1.0, -1.0)


@dataclass
class GuidanceOutput:
    """Everything one guidance tick produces.

    Attributes
    ----------
    rates_rad_s : (N, 3) body-rate commands [p, q, r] for the controller (rad/s)
    airspeed_m_s : (N,) airspeed references (m/s)
    target_ned_m : (N, 3) LOS target used this tick (m, NED)
    los : the LOS command before the formation laws
    formation : the formation output
    diagnostics : flat dict of (N,) arrays, ready to be logged as columns
    """

    rates_rad_s: np.ndarray
    airspeed_m_s: np.ndarray
    target_ned_m: np.ndarray
    los: LOSCommand
    formation: FormationOutput
    diagnostics: dict[str, np.ndarray]


class FormationGuidance:
    """Waypoints -> LOS -> formation laws for all members, one call per guidance tick.

    State (explicit): the :class:`~uav_jsbsim.guidance.los.WaypointManager`,
    the :class:`~uav_jsbsim.guidance.los.AltitudeHold` integrators (when
    ``los_params.altitude_hold``) and the time of the previous call. Everything
    else is recomputed from the states of the tick.

    Parameters
    ----------
    waypoints : the members' waypoint manager
    los_params : LOS guidance parameters
    formation_params : formation parameters
    slots_m : optional (N, 3) slot offsets (frame ``formation_params.slot_frame``)
    obstacles_ned_m : optional (N_obs, 3) obstacle centres (m, NED)
    obstacle_radius_m : optional scalar or (N_obs,) safety radii (m)
    airspeed_m_s : optional scalar or (N,) mission airspeed (default
        ``los_params.airspeed_m_s``)
    """

    def __init__(
        self,
        waypoints: WaypointManager,
        los_params: LOSParams | None = None,
        formation_params: FormationParams | None = None,
        *,
        slots_m: ArrayLike | None = None,
        obstacles_ned_m: ArrayLike | None = None,
        obstacle_radius_m: ArrayLike | Sequence[float] | None = None,
        airspeed_m_s: ArrayLike | None = None,
    ) -> None:
        self.waypoints = waypoints
        self.los_params = los_params or LOSParams()
        self.formation_params = formation_params or FormationParams()
        n = waypoints.n_members
        self.slots_m = _check_slots(slots_m, n)
        self.obstacles_ned_m = (
            None if obstacles_ned_m is None else np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
        )
        self.obstacle_radius_m = obstacle_radius_m
        self.airspeed_m_s = (
            np.full(n, self.los_params.airspeed_m_s)
            if airspeed_m_s is None
            else np.broadcast_to(np.asarray(airspeed_m_s, dtype=float), (n,)).copy()
        )
        self.altitude_hold = AltitudeHold(n, self.los_params)
        self._last_t: float | None = None

    @property
    def n_members(self) -> int:
        return self.waypoints.n_members

    def reset(self) -> None:
        """Clear waypoint progress, integrators and the time of the last call."""
        self.waypoints.reset()
        self.altitude_hold.reset()
        self._last_t = None

    def step(self, t_s: float, x: np.ndarray) -> GuidanceOutput:
        """Guidance for all members at time ``t_s`` from the states ``x`` (N, 12) of that tick."""
        x = as_members(x, 12)
        if x.shape[0] != self.n_members:
            raise ValueError(f"x has {x.shape[0]} rows for {self.n_members} members")
        fp = self.formation_params
        target = self.waypoints.update(t_s, x[:, POS])
        if fp.follower_correction == "waypoint" and self.slots_m is not None and fp.leader_index is not None:
            shifted = follower_targets(x, self.slots_m, fp)
            rows = np.all(np.isfinite(shifted), axis=1)
            target[rows] = shifted[rows]
        gamma_cmd = None
        if self.los_params.altitude_hold:
            dt_s = 0.0 if self._last_t is None else max(t_s - self._last_t, 0.0)
            gamma_cmd = self.altitude_hold.step(dt_s, x[:, Z], target[:, 2])
        self._last_t = float(t_s)
        los = los_command(x, target, self.los_params, gamma_cmd_rad=gamma_cmd, airspeed_m_s=self.airspeed_m_s)
        form = formation_commands(
            x,
            los,
            fp,
            self.los_params,
            slots_m=self.slots_m,
            obstacles_ned_m=self.obstacles_ned_m,
            obstacle_radius_m=self.obstacle_radius_m,
        )
        diagnostics: dict[str, np.ndarray] = {
            "wp_index": self.waypoints.index.copy(),
            "wp_finished": self.waypoints.finished.copy(),
            "target_x_m": target[:, 0],
            "target_y_m": target[:, 1],
            "target_z_m": target[:, 2],
            **los.log_columns(),
            **form.diagnostics,
        }
        return GuidanceOutput(
            rates_rad_s=form.rates_rad_s,
            airspeed_m_s=form.airspeed_m_s,
            target_ned_m=target,
            los=los,
            formation=form,
            diagnostics=diagnostics,
        )
