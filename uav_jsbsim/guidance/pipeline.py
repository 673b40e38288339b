"""The guidance pipeline: waypoints -> LOS -> formation, swarm and avoidance laws, for all members.

All laws are pure functions of the states of *one* tick (lockstep): a
member's command at tick k depends only on the states of tick k (its own and
the other members'), the LOS command of that tick and fixed geometry.
:func:`formation_commands` composes them; :class:`FormationGuidance` adds the
two stateful pieces (waypoint sequencing, :mod:`uav_jsbsim.guidance.waypoints`,
and the optional altitude integrators), whose state is explicit.

Channels of the corrections
---------------------------
Every steering correction is a course-rate increment ``d_psi_dot`` (rad/s,
positive = right) or a flight-path-rate increment ``d_gamma_dot`` (rad/s,
positive = up). In the coordinated mode (:class:`~uav_jsbsim.guidance.los.LOSParams`)
they are added to the LOS course/flight-path rates *before* the bank/turn
conversion, so an avoidance turn is a banked turn (bounded by the bank
limit). In the paper's pure form they are added to the body yaw rate r and
pitch rate q directly ("the yaw angular rate is modified").

Rules (in the order they are added)
-----------------------------------
* Repulsion (all members, :mod:`~uav_jsbsim.guidance.swarm`): from the
  nearest member when closer than ``d0_m``, through the log law on the
  channel ``repulsion_channel``.
* Attraction (not a formation leader): when the nearest member is farther
  than ``d_max_m``, turn toward it: ``k_attract (bearing - chi)``, horizontal
  only (altitudes come from the waypoints).
* Alignment (not a formation leader): ``k_align (mean_course - chi)`` over the
  other members within ``align_radius_m`` (circular mean of their courses).
* Obstacles (:mod:`~uav_jsbsim.guidance.avoidance`): who reacts and how is
  ``obstacle_avoiders``.
* Leader/follower (:mod:`~uav_jsbsim.guidance.slots`): each follower's slot
  is its own leader's position + offset (chains allowed). The slot error
  ``e = slot - p`` is resolved along that leader's heading, or its ground
  course in wind (along, cross, down). Along-track -> airspeed reference
  ``V_leader + k_along e_along`` (clipped ``+-max_along_m_s``); with ``follower_correction="rate"`` the
  follower keeps flying its own waypoints and cross/vertical errors add
  ``k_cross e_cross`` to the course rate and ``-k_vert e_down`` to the
  flight-path rate (the LOS term provides the damping); with ``"waypoint"``
  the follower's LOS target is replaced by a point ``slot_lookahead_m`` ahead
  of its slot along its leader's heading (done by :class:`FormationGuidance`).

The airspeed reference is finally clipped to ``[airspeed_min_m_s,
airspeed_max_m_s]`` and the rates to ``LOSParams.rate_limit_rad_s``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim import _jit
from uav_jsbsim._fastnp import clip
from uav_jsbsim._jit_state import arrays_equal
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance import _jit_evaluate, _jit_formation
from uav_jsbsim.guidance._choices import check_choices
from uav_jsbsim.guidance._jit_preview import kinematic_step_kernel, preview_interpolate_kernel
from uav_jsbsim.guidance._jit_slots import FRAME_CODES, apply_lookahead_kernel
from uav_jsbsim.guidance.avoidance import (
    AVOIDANCE_MODES,
    AvoidanceInputs,
    Avoiders,
    obstacle_geometry,
)
from uav_jsbsim.guidance.los import (
    AltitudeHold,
    LOSCommand,
    LOSParams,
    coordinated_body_rates,
    los_command,
)
from uav_jsbsim.guidance.slots import (
    LeaderTree,
    SlotFrame,
    check_slots,
    formation_offsets_m,
    lookahead_targets_ned_m,
    slot_errors_m,
    slots_on_leaders_ned_m,
)
from uav_jsbsim.guidance.swarm import (
    alignment,
    attraction,
    nearest_neighbours,
    repulsion_airspeed_m_s,
    repulsion_course_rate_rad_s,
)
from uav_jsbsim.guidance.waypoints import WaypointManager, WaypointSnapshot
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.state import PHI, POS, PSI, RATES, THETA, VT, Z, as_members, velocity_ned_m_s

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
    "hold_rates",
    "kinematic_step",
    "leader_tree",
]

#: Default spacing (s) of the law evaluations of :meth:`FormationGuidance.preview_rates`.
PREVIEW_STEP_S = 0.25

#: Bits of the ``active_laws`` diagnostic.
LAW_REPULSION = 1
LAW_ATTRACTION = 2
LAW_ALIGNMENT = 4
LAW_OBSTACLE = 8
LAW_SLOT = 16


@dataclass(frozen=True)
class FormationParams:
    """Gains and distances of the formation, swarm and avoidance laws (SI units): ``[formation]``.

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
    repulsion_channel : ``"throttle"`` (the airspeed reference; the paper puts
        this law on the throttle) or ``"yaw_rate"`` (course rate).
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
        d0 of the obstacle log law, and in ``"rigid"`` the distance of a slot to
        an obstacle below which the leader plans for it.
    k_obs_rad_s : obstacle log-law gain (rad/s). 1 rad/s: at 150 m clearance the
        avoidance (0.51 rad/s) beats the largest LOS course-rate command (the
        bank-limited 0.27 rad/s), so the member keeps turning away.
    max_obstacle_rad_s : clip of the obstacle course-rate increment (rad/s).
    obstacle_avoiders : who reacts to obstacles, one of
        :data:`~uav_jsbsim.guidance.avoidance.AVOIDERS`: ``"all"`` (default),
        ``"leader"`` (the paper's assignment), ``"formation"`` or ``"rigid"``;
        see :mod:`uav_jsbsim.guidance.avoidance`.
    follower_obstacle_trigger_m : followers' trigger (and log-law d0) in the
        ``"leader"`` mode (m).
    rigid_margin_m : in ``"rigid"``, every slot is planned to pass each obstacle
        centre at its safety radius plus this margin (m); 15 m covers the slot
        and course-tracking errors of the manoeuvre.
    leader_index : single-leader shorthand of the Python API: every other
        member with a finite slot row follows this member. None: the leaders
        come from :class:`FormationGuidance`'s ``leaders`` (per member), or
        there are none.
    slot_frame : ``"ned"`` (offsets in NED, as the paper's waypoint lists) or
        ``"heading"`` (offsets [forward, right, down] in the leader's heading frame).
    follower_correction : ``"rate"`` or ``"waypoint"`` (see the module docstring).
    k_along_1_s : along-track gain (m/s per m): 10 m behind -> +1 m/s; with the
        leader's airspeed as base this is a 10 s first-order convergence.
    max_along_m_s : clip of the along-track airspeed correction (m/s).
    follow_leader_speed : base the follower's airspeed on its leader's present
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
    obstacle_avoiders: Avoiders = "all"
    follower_obstacle_trigger_m: float = 100.0
    rigid_margin_m: float = 15.0
    leader_index: int | None = None
    slot_frame: SlotFrame = "ned"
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
        check_choices(self, "formation")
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
            "k_along_1_s", "k_cross_rad_s_m", "k_vert_rad_s_m", "rigid_margin_m",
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
        if self.leader_index is not None and self.leader_index < 0:
            raise UserError(f"formation.leader_index must be >= 0 or None, got {self.leader_index!r}")


def leader_tree(
    n_members: int,
    params: FormationParams,
    slots_m: ArrayLike | None = None,
    leaders: Sequence[int | None] | None = None,
) -> LeaderTree:
    """Who follows whom: per-member ``leaders``, or the ``params.leader_index`` shorthand, or nobody."""
    if leaders is not None:
        if params.leader_index is not None:
            raise UserError(
                "give the leaders either per member or as formation.leader_index, not both "
                f"(leader_index = {params.leader_index})"
            )
        if len(leaders) != n_members:
            raise UserError(f"leaders must have one entry per member ({n_members}), got {len(leaders)}")
        return LeaderTree.from_leaders(leaders, slots_m)
    if params.leader_index is not None:
        return LeaderTree.single(n_members, params.leader_index, slots_m)
    return LeaderTree.none(n_members)


def follower_targets(
    x: np.ndarray,
    slots_m: ArrayLike,
    params: FormationParams,
    *,
    leaders: Sequence[int | None] | None = None,
) -> np.ndarray:
    """LOS targets of the followers in the ``"waypoint"`` mode: slot + lookahead along their leader.

    Parameters
    ----------
    x : (N, 12) states
    slots_m : (N, 3) slot offsets (frame ``params.slot_frame``)
    params : formation parameters
    leaders : per-member leaders (default: ``params.leader_index``)

    Returns
    -------
    (N, 3) targets (m, NED); NaN rows for members that keep no slot
    """
    x = as_members(x, 12)
    tree = leader_tree(x.shape[0], params, slots_m, leaders)
    return lookahead_targets_ned_m(x, slots_m, tree, params.slot_frame, params.slot_lookahead_m)


def _offsets_of(slots: np.ndarray | None, tree: LeaderTree, frame: str, axis_rad: np.ndarray) -> np.ndarray:
    """The formation's nominal shape for the avoidance laws (zeros without slots)."""
    if slots is None:
        return np.zeros((tree.n_members, 3))
    return formation_offsets_m(slots, tree, frame, axis_rad[tree.root])


class LazyDiagnostics(Mapping[str, np.ndarray]):
    """A read-only dict of log values, built on first use.

    The guidance runs every few ticks, the log reads its values every few of those: building
    some forty column views that nobody reads cost more than the laws of a two-UAV formation.
    ``build`` must return what an eager dict would have held at construction (it captures the
    arrays of that evaluation, which nothing changes afterwards).
    """

    __slots__ = ("_build", "_data")

    def __init__(self, build: Callable[[], dict[str, np.ndarray]]) -> None:
        self._build: Callable[[], dict[str, np.ndarray]] | None = build
        self._data: dict[str, np.ndarray] | None = None

    def _dict(self) -> dict[str, np.ndarray]:
        data = self._data
        if data is None:
            data = self._data = self._build()
            self._build = None
        return data

    def __getitem__(self, key: str) -> np.ndarray:
        return self._dict()[key]

    def get(self, key: str, default=None):
        return self._dict().get(key, default)

    def __iter__(self) -> Iterator[str]:
        return iter(self._dict())

    def __len__(self) -> int:
        return len(self._dict())

    def __repr__(self) -> str:
        return f"LazyDiagnostics({self._dict()!r})"

    def __reduce__(self):  # pickled (and deep-copied) as the plain dict it stands for
        return (dict, (self._dict(),))


@dataclass
class FormationOutput:
    """Result of :func:`formation_commands` for one tick.

    Attributes
    ----------
    rates_rad_s : (N, 3) body-rate commands [p, q, r] (rad/s)
    airspeed_m_s : (N,) airspeed references (m/s)
    diagnostics : (N,) arrays by name, see :func:`formation_commands` (a dict, or a
        :class:`LazyDiagnostics`)
    """

    rates_rad_s: np.ndarray
    airspeed_m_s: np.ndarray
    diagnostics: Mapping[str, np.ndarray] = field(default_factory=dict)


def formation_commands(
    x: np.ndarray,
    los: LOSCommand,
    params: FormationParams | None = None,
    los_params: LOSParams | None = None,
    *,
    leaders: Sequence[int | None] | LeaderTree | None = None,
    slots_m: ArrayLike | None = None,
    obstacles_ned_m: ArrayLike | None = None,
    obstacle_radius_m: ArrayLike | None = None,
    v_ground_ned_m_s: ArrayLike | None = None,
    v_air_ned_m_s: np.ndarray | None = None,
    diagnostics: bool = True,
) -> FormationOutput:
    """Apply the formation, swarm and obstacle laws to the LOS commands of one tick (pure).

    Parameters
    ----------
    x : (N, 12) states of all members at this tick
    los : LOS commands of this tick (:func:`~uav_jsbsim.guidance.los.los_command`)
    params : formation parameters (default :class:`FormationParams`)
    los_params : the guidance parameters the LOS command was made with
        (coordinated or pure form, limits)
    leaders : per-member leader indices (None: no leader), chains allowed, or a
        prebuilt :class:`~uav_jsbsim.guidance.slots.LeaderTree`; default:
        ``params.leader_index`` (single leader) or nobody
    slots_m : optional (N, 3) slot offsets (leader rows ignored; NaN rows: no slot)
    obstacles_ned_m : optional (N_obs, 3) obstacle centres (m, NED)
    obstacle_radius_m : optional scalar or (N_obs,) safety radii (m): reported,
        and the clearance the ``"rigid"`` mode plans for
    v_ground_ned_m_s : optional (N, 3) velocities over the ground (m/s, NED):
        air-relative + wind. Given, the laws use the ground courses (and the
        leaders' ground courses as the slots' forward axes); default: the
        states' air-relative velocities and yaw angles (still air)
    v_air_ned_m_s : optional (N, 3) air-relative NED velocity of ``x`` (m/s),
        when the caller has it already
    diagnostics : False leaves ``diagnostics`` empty (the path preview needs
        only the commands); the commands are the same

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
    if _jit.ENABLED:  # compiled kernel, same arithmetic (uav_jsbsim.guidance._jit_formation)
        fast = _jit_formation.formation_commands_jit(
            x, los, params, los_params, leaders=leaders, slots_m=slots_m, obstacles_ned_m=obstacles_ned_m,
            obstacle_radius_m=obstacle_radius_m, v_ground_ned_m_s=v_ground_ned_m_s,
            v_air_ned_m_s=v_air_ned_m_s, diagnostics=diagnostics,
        )  # fmt: skip
        if fast is not None:
            return fast
    fp = params or FormationParams()
    lp = los_params or LOSParams()
    x = as_members(x, 12)
    n = x.shape[0]
    pos = x[:, POS]
    v_air = velocity_ned_m_s(x) if v_air_ned_m_s is None else v_air_ned_m_s
    v_ned = v_air if v_ground_ned_m_s is None else as_members(v_ground_ned_m_s, 3)
    chi = np.arctan2(v_ned[:, 1], v_ned[:, 0])  # the course of course_and_flight_path
    # forward axis of the slots: the yaw angle in still air, the ground course in wind
    axis_rad = x[:, PSI] if v_ground_ned_m_s is None else chi
    slots = check_slots(slots_m, n)
    tree = leaders if isinstance(leaders, LeaderTree) else leader_tree(n, fp, slots, leaders)
    follow = tree.follower

    d_psi = np.zeros(n)
    d_gamma = np.zeros(n)
    d_v = np.zeros(n)
    base_v = np.asarray(los.airspeed_m_s, dtype=float).copy()
    off = np.zeros(n, dtype=bool)

    # --- swarm rules --------------------------------------------------------
    nn = nearest_neighbours(pos)
    rep = off
    if fp.enable_repulsion:
        if fp.repulsion_channel == "throttle":
            dv_rep, rep = repulsion_airspeed_m_s(nn, v_ned, fp.d0_m, fp.k_th_m_s, fp.max_repulsion_m_s)
            d_v += dv_rep
        else:
            dpsi_rep, rep = repulsion_course_rate_rad_s(
                nn, v_ned, fp.d0_m, fp.k_rep_rad_s, fp.max_repulsion_rad_s
            )
            d_psi += dpsi_rep
    att = off
    if fp.enable_attraction:
        dpsi_att, att = attraction(nn, chi, ~tree.exempt, fp.d_max_m, fp.k_attract_1_s)
        d_psi += dpsi_att
    ali = off
    if fp.enable_alignment:
        dpsi_ali, ali = alignment(nn.distances_m, chi, ~tree.exempt, fp.align_radius_m, fp.k_align_1_s)
        d_psi += dpsi_ali

    # --- fixed obstacles ----------------------------------------------------
    obs_clear = np.full(n, np.nan)
    obs_idx = np.full(n, -1)
    obs_margin = np.full(n, np.nan)
    obs_violation = off
    obs_active = off
    d_obs = np.zeros(n)
    if obstacles_ned_m is not None and np.size(obstacles_ned_m) > 0:
        geom = obstacle_geometry(pos, obstacles_ned_m, obstacle_radius_m)
        obs_idx, obs_clear, obs_margin = geom.index, geom.clearance_m, geom.margin_m
        obs_violation = geom.violation
        if fp.enable_obstacles:
            vt = np.maximum(x[:, VT], lp.min_speed_m_s)
            inputs = AvoidanceInputs(
                pos_ned_m=pos,
                v_ned_m_s=v_ned,
                chi_rad=chi,
                chi_los_rad=chi + los.chi_err_rad,
                los_psi_dot_rad_s=np.asarray(los.psi_dot_cmd_rad_s, dtype=float),
                psi_dot_max_rad_s=G0_M_S2 * math.tan(lp.max_bank_rad) / vt,
                k_n_1_s=lp.k_n_1_s,
                geometry=geom,
                tree=tree,
                offsets=functools.partial(_offsets_of, slots, tree, fp.slot_frame, axis_rad),
            )
            d_obs, obs_active = AVOIDANCE_MODES[fp.obstacle_avoiders](inputs, fp)
            d_psi += d_obs

    # --- leader / follower slot keeping --------------------------------------
    slot_pos = np.full((n, 3), np.nan)
    e_along = np.full(n, np.nan)
    e_cross = np.full(n, np.nan)
    e_down = np.full(n, np.nan)
    if follow.any():
        lead = tree.leader[follow]
        psi_l = axis_rad[lead]
        slot_pos, _ = slots_on_leaders_ned_m(x, slots, tree, fp.slot_frame, axis_rad)
        ea, ec, ed = slot_errors_m(pos[follow], slot_pos[follow], psi_l)
        e_along[follow], e_cross[follow], e_down[follow] = ea, ec, ed
        if fp.follow_leader_speed:
            base_v[follow] = x[lead, VT]
        d_v[follow] += clip(fp.k_along_1_s * ea, -fp.max_along_m_s, fp.max_along_m_s)
        if fp.follower_correction == "rate":
            d_psi[follow] += clip(fp.k_cross_rad_s_m * ec, -fp.max_cross_rad_s, fp.max_cross_rad_s)
            d_gamma[follow] += clip(-fp.k_vert_rad_s_m * ed, -fp.max_cross_rad_s, fp.max_cross_rad_s)

    # --- combine ----------------------------------------------------------
    airspeed = clip(base_v + d_v, fp.airspeed_min_m_s, fp.airspeed_max_m_s)
    psi_dot_cmd = los.psi_dot_cmd_rad_s + d_psi
    gamma_dot_cmd = los.gamma_dot_cmd_rad_s + d_gamma
    if lp.coordinated:
        rates, phi_cmd = coordinated_body_rates(x, psi_dot_cmd, gamma_dot_cmd, lp, v_air_ned_m_s=v_air)
    else:
        lim = np.asarray(lp.rate_limit_rad_s, dtype=float)
        rates = clip(los.rates_rad_s + np.stack([np.zeros(n), d_gamma, d_psi], axis=1), -lim, lim)
        phi_cmd = np.full(n, np.nan)
    if not diagnostics:
        return FormationOutput(rates_rad_s=rates, airspeed_m_s=airspeed)

    slot_law = follow.copy()
    active = (
        rep * LAW_REPULSION
        + att * LAW_ATTRACTION
        + ali * LAW_ALIGNMENT
        + obs_active * LAW_OBSTACLE
        + slot_law * LAW_SLOT
    ).astype(int)
    diag = {
        "phi_cmd_rad": phi_cmd,
        "psi_dot_cmd_rad_s": psi_dot_cmd,
        "gamma_dot_cmd_rad_s": gamma_dot_cmd,
        "nn_distance_m": nn.distance_m,
        "nn_index": nn.index.astype(int),
        "obstacle_clearance_m": obs_clear,
        "obstacle_index": np.asarray(obs_idx, dtype=int),
        "obstacle_margin_m": obs_margin,
        "law_repulsion": rep,
        "law_attraction": att,
        "law_alignment": ali,
        "law_obstacle": obs_active,
        "law_slot": slot_law,
        "active_laws": active,
        "separation_violation": nn.distance_m < fp.min_separation_m,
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
    return FormationOutput(rates_rad_s=rates, airspeed_m_s=airspeed, diagnostics=diag)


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
    diagnostics : flat mapping of (N,) arrays, ready to be logged as columns (a
        :class:`LazyDiagnostics`: built when first read)
    """

    rates_rad_s: np.ndarray
    airspeed_m_s: np.ndarray
    target_ned_m: np.ndarray
    los: LOSCommand
    formation: FormationOutput
    diagnostics: Mapping[str, np.ndarray]


def _same_states(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.array_equal`` of two state arrays (one compiled call for the usual float64 ones)."""
    if _jit.ENABLED and a.dtype == b.dtype == np.float64 and a.ndim == b.ndim == 2:
        return arrays_equal(a, b)
    return bool(np.array_equal(a, b))


class FormationGuidance:
    """Waypoints -> LOS -> formation laws for all members, one call per guidance tick.

    State (explicit): the :class:`~uav_jsbsim.guidance.waypoints.WaypointManager`,
    the :class:`~uav_jsbsim.guidance.los.AltitudeHold` integrators (when
    ``los_params.altitude_hold``), the time of the previous call and, without
    a mission airspeed, the airspeed latched at the first call. Everything
    else is recomputed from the states of the tick.

    Parameters
    ----------
    waypoints : the members' waypoint manager
    los_params : LOS guidance parameters
    formation_params : formation parameters
    leaders : optional per-member leader indices (None: no leader), chains
        allowed; the default is ``formation_params.leader_index`` (single leader)
    slots_m : optional (N, 3) slot offsets (frame ``formation_params.slot_frame``)
    obstacles_ned_m : optional (N_obs, 3) obstacle centres (m, NED)
    obstacle_radius_m : optional scalar or (N_obs,) safety radii (m)
    airspeed_m_s : scalar or (N,) mission airspeed (m/s); default: each
        member's airspeed at the first call after :meth:`reset` (held)
    """

    def __init__(
        self,
        waypoints: WaypointManager,
        los_params: LOSParams | None = None,
        formation_params: FormationParams | None = None,
        *,
        leaders: Sequence[int | None] | None = None,
        slots_m: ArrayLike | None = None,
        obstacles_ned_m: ArrayLike | None = None,
        obstacle_radius_m: ArrayLike | Sequence[float] | None = None,
        airspeed_m_s: ArrayLike | None = None,
    ) -> None:
        self.waypoints = waypoints
        self.los_params = los_params or LOSParams()
        self.formation_params = formation_params or FormationParams()
        n = waypoints.n_members
        self.slots_m = check_slots(slots_m, n)
        #: who follows whom (derived once)
        self.tree = leader_tree(n, self.formation_params, self.slots_m, leaders)
        self.obstacles_ned_m = (
            None if obstacles_ned_m is None else np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
        )
        self.obstacle_radius_m = obstacle_radius_m
        self._mission_airspeed = (
            None
            if airspeed_m_s is None
            else np.broadcast_to(np.asarray(airspeed_m_s, dtype=float), (n,)).copy()
        )
        self.airspeed_m_s = None if self._mission_airspeed is None else self._mission_airspeed.copy()
        self.altitude_hold = AltitudeHold(n, self.los_params)
        self._last_t: float | None = None
        # (t, x, rates) of the last step: column 0 of a preview right after it
        self._last_step: tuple[float, np.ndarray, np.ndarray] | None = None
        #: (constants' identities, the compiled evaluation or None), built on first use
        self._compiled: tuple[tuple, _jit_evaluate.CompiledEvaluation | None] | None = None

    @property
    def n_members(self) -> int:
        return self.waypoints.n_members

    def reset(self) -> None:
        """Clear waypoint progress, integrators and the time of the last call."""
        self.waypoints.reset()
        self.altitude_hold.reset()
        self._last_t = None
        self._last_step = None
        self.airspeed_m_s = None if self._mission_airspeed is None else self._mission_airspeed.copy()

    def step(self, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> GuidanceOutput:
        """Guidance for all members at time ``t_s`` from the states ``x`` (N, 12) of that tick.

        ``wind_ned_m_s``: optional (N, 3) wind each member feels (m/s, NED). With
        ``los_params.track = "course"`` the laws then steer the ground velocity
        (air-relative + wind); None (still air) or ``"heading"``: the air-relative one.
        """
        x = as_members(x, 12)
        if x.shape[0] != self.n_members:
            raise ValueError(f"x has {x.shape[0]} rows for {self.n_members} members")
        target, los, form = self._evaluate(t_s, x, wind_ned_m_s)
        self._last_step = (float(t_s), x.copy(), form.rates_rad_s.copy())
        wp_index, wp_finished = self.waypoints.index.copy(), self.waypoints.finished  # now, not when read
        diagnostics = LazyDiagnostics(
            lambda: {
                "wp_index": wp_index,
                "wp_finished": wp_finished,
                "target_x_m": target[:, 0],
                "target_y_m": target[:, 1],
                "target_z_m": target[:, 2],
                **los.log_columns(),
                **form.diagnostics,
            }
        )
        return GuidanceOutput(
            rates_rad_s=form.rates_rad_s,
            airspeed_m_s=form.airspeed_m_s,
            target_ned_m=target,
            los=los,
            formation=form,
            diagnostics=diagnostics,
        )

    def _evaluate(
        self, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None, *, diagnostics: bool = True
    ) -> tuple[np.ndarray, LOSCommand, FormationOutput]:
        """One tick of the laws: advances the waypoint manager and the integrators to ``t_s``.

        The preview rolls the laws forward in still air (``wind_ned_m_s`` None): the wind is not
        predicted; it asks for the commands only (``diagnostics=False``: the same commands, no log values).
        """
        if _jit.ENABLED:  # the whole chain in one compiled call, the same bits (guidance/_jit_evaluate.py)
            compiled = self._compiled_evaluation()
            if compiled is not None:
                out = compiled.evaluate(t_s, x, wind_ned_m_s, diagnostics)
                if out is not None:
                    return out
        v_air = velocity_ned_m_s(x)  # once per evaluation: every law below reads it
        v_ground = axis = None
        if wind_ned_m_s is not None and self.los_params.track == "course":
            v_ground = v_air + as_members(wind_ned_m_s, 3)
            axis = np.arctan2(v_ground[:, 1], v_ground[:, 0])  # ground course (course_and_flight_path)
        if self.airspeed_m_s is None:
            self.airspeed_m_s = x[:, VT].copy()
        fp = self.formation_params
        target = self.waypoints.update(t_s, x[:, POS])
        if fp.follower_correction == "waypoint" and self.slots_m is not None and self.tree.has_followers:
            if _jit.ENABLED and fp.slot_frame in FRAME_CODES:  # the same bits, compiled, in place
                use_axis = axis is not None
                apply_lookahead_kernel(
                    x, self.slots_m, self.tree.leader, self.tree.follower, axis if use_axis else _NO_AXIS,
                    use_axis, FRAME_CODES[fp.slot_frame], float(fp.slot_lookahead_m), target,
                )  # fmt: skip
            else:
                shifted = lookahead_targets_ned_m(
                    x, self.slots_m, self.tree, fp.slot_frame, fp.slot_lookahead_m, axis_rad=axis
                )
                rows = np.all(np.isfinite(shifted), axis=1)
                target[rows] = shifted[rows]
        gamma_cmd = None
        if self.los_params.altitude_hold:
            dt_s = 0.0 if self._last_t is None else max(t_s - self._last_t, 0.0)
            gamma_cmd = self.altitude_hold.step(dt_s, x[:, Z], target[:, 2])
        self._last_t = float(t_s)
        los = los_command(
            x, target, self.los_params, gamma_cmd_rad=gamma_cmd, airspeed_m_s=self.airspeed_m_s,
            v_ground_ned_m_s=v_ground, v_air_ned_m_s=v_air, full=diagnostics,
        )  # fmt: skip
        form = formation_commands(
            x,
            los,
            fp,
            self.los_params,
            leaders=self.tree,
            slots_m=self.slots_m,
            obstacles_ned_m=self.obstacles_ned_m,
            obstacle_radius_m=self.obstacle_radius_m,
            v_ground_ned_m_s=v_ground,
            v_air_ned_m_s=v_air,
            diagnostics=diagnostics,
        )
        return target, los, form

    def warm_up(
        self,
        t_s: float,
        x: np.ndarray,
        wind_ned_m_s: np.ndarray | None = None,
        preview_steps: int = 0,
        ts_s: float = 0.005,
    ) -> None:
        """Compile (or load from disk) the kernels :meth:`step` and :meth:`preview_rates` call.

        Runs them once at ``(t_s, x)`` and puts every piece of state back: the next
        :meth:`step` is as if this had not been called.
        """
        compiled = self._compiled_evaluation() if _jit.ENABLED else None
        if compiled is None:
            return
        x = as_members(x, 12)
        saved, last_step = self._save_state(), self._last_step
        try:
            out = compiled.evaluate(t_s, x, wind_ned_m_s, True)
            if out is not None and preview_steps > 0:
                _jit_evaluate.preview_rates(
                    compiled, t_s, x, out[2].rates_rad_s, preview_steps, ts_s, PREVIEW_STEP_S
                )
        finally:
            self._restore_state(saved)
            self._last_step = last_step

    def _compiled_evaluation(self) -> _jit_evaluate.CompiledEvaluation | None:
        """The compiled chain of this guidance's laws (rebuilt if a constant of the laws was replaced)."""
        key = (
            id(self.tree), id(self.slots_m), id(self.obstacles_ned_m), id(self.obstacle_radius_m),
            id(self.formation_params), id(self.los_params), id(self.waypoints),
        )  # fmt: skip
        if self._compiled is None or self._compiled[0] != key:
            self._compiled = (key, _jit_evaluate.CompiledEvaluation.build(self))
        return self._compiled[1]

    def preview_rates(
        self, t_s: float, x: np.ndarray, n_steps: int, ts_s: float, *, step_s: float = PREVIEW_STEP_S
    ) -> np.ndarray:
        """Body-rate commands the guidance will give over the next ``n_steps`` samples of ``ts_s``.

        The path preview of the MPC: the whole pipeline (waypoint switching,
        LOS, formation and avoidance laws, for all members at once) is rolled
        forward from the states ``x`` at ``t_s`` on a kinematic model of the
        aircraft, so that a coming waypoint switch or avoidance turn is in the
        reference before the aircraft gets there.

        Prediction model (:func:`kinematic_step`): every member tracks the
        commanded body rates exactly (rigid-body Euler kinematics), flies at its
        present airspeed, angle of attack and sideslip (held), in still air.
        The laws are evaluated on a grid of absolute times (multiples of
        ``step_s``, so that consecutive previews agree) and at every predicted
        waypoint switch, located by bisection on the predicted path to within
        ``ts_s``; between evaluations the commands are interpolated linearly,
        and a switch is a step at its predicted time (as the guidance's own
        command steps when the target changes).

        Limits: the real rate loop lags its command (about 1/20 s with the
        default MPC/DI gains) and the airspeed follows its reference slowly, so
        the predicted path runs slightly ahead of the flown one; wind, gusts
        and the airspeed changes of slot keeping are not predicted; changes of
        the laws other than waypoint switches (an obstacle trigger, a follower's
        slot corrections) are resolved to ``step_s``. The prediction is only as
        good as the horizon is short compared with the guidance's own time
        constants (1/K_N = 2 s, the roll loop 1/k_phi = 0.5 s): for a 1 s
        horizon (n_h = 200 at 5 ms) it is close, for horizons of many seconds
        it is a rough guess.

        The method is pure as seen from outside: the waypoint manager, the
        altitude integrators and every other piece of state are saved and put
        back, so the flight records are untouched and :meth:`step` continues
        as if it had not been called. Column 0 is the command for ``x`` at
        ``t_s`` (what :meth:`step` at ``t_s`` returns; when :meth:`step` was
        just called with the same ``t_s`` and ``x`` its result is reused).

        Parameters
        ----------
        t_s : time of ``x`` (s)
        x : (N, 12) states
        n_steps : number of future samples H (>= 0)
        ts_s : spacing of the samples (s), > 0 (the MPC's prediction step)
        step_s : spacing of the law evaluations of the roll-out (s), > 0. The
            cost is about one pipeline evaluation per ``step_s`` of horizon (at
            least one) plus one per predicted waypoint switch; the default
            0.25 s is half the roll loop's time constant.

        Returns
        -------
        (N, n_steps + 1, 3) body-rate commands [p, q, r] (rad/s) at
        ``t_s + j ts_s``, j = 0 .. n_steps
        """
        x = as_members(x, 12)
        if x.shape[0] != self.n_members:
            raise ValueError(f"x has {x.shape[0]} rows for {self.n_members} members")
        if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 0:
            raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
        if not (math.isfinite(ts_s) and ts_s > 0 and math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"ts_s and step_s must be positive (s), got {ts_s!r} and {step_s!r}")
        n_steps = int(n_steps)
        t_end = t_s + n_steps * ts_s
        last = self._last_step
        # right after step(t_s, x) the command of column 0 is known and the state is at t_s
        fresh = last is not None and last[0] == t_s and _same_states(last[1], x)
        compiled = self._compiled_evaluation() if _jit.ENABLED else None
        if compiled is not None and fresh:  # the roll-out in one compiled call, the same bits
            out = _jit_evaluate.preview_rates(compiled, t_s, x, last[2], n_steps, ts_s, step_s)
            if out is not None:
                return out
        saved = self._save_state()
        try:
            rates = last[2].copy() if fresh else self._evaluate(t_s, x, diagnostics=False)[2].rates_rad_s
            times, samples = [float(t_s)], [rates]
            t_c, x_c = float(t_s), x.copy()
            # grid of absolute times; the first point at least a quarter step ahead
            t_next = (math.floor(t_c / step_s + 0.25) + 1) * step_s
            while t_c < t_end - 1e-12:
                snap = self.waypoints.snapshot()
                index0 = self.waypoints.index.copy()
                x_n = kinematic_step(x_c, rates, t_next - t_c)
                self.waypoints.update(t_next, x_n[:, POS])
                t_n = t_next
                if np.any(self.waypoints.index != index0):
                    t_n = self._switch_time(snap, index0, t_c, x_c, rates, t_next, ts_s)
                    x_n = kinematic_step(x_c, rates, t_n - t_c)
                    times.append(t_n)  # the command holds up to the switch, then steps
                    samples.append(rates)
                self.waypoints.restore(snap)
                rates = self._evaluate(t_n, x_n, diagnostics=False)[2].rates_rad_s
                times.append(t_n)
                samples.append(rates)
                if t_n >= t_next - 1e-12:
                    t_next += step_s
                t_c, x_c = t_n, x_n
        finally:
            self._restore_state(saved)
        times_a = np.asarray(times)
        samples_a = np.asarray(samples)  # (S, N, 3)
        tau = t_s + np.arange(n_steps + 1) * ts_s
        if times_a.size == 1:
            return np.repeat(samples_a[0][:, None, :], n_steps + 1, axis=1)
        if _jit.ENABLED:  # the same bits, compiled
            out_j = np.empty((samples_a.shape[1], tau.size, 3))
            preview_interpolate_kernel(times_a, samples_a, tau, out_j)
            return out_j
        # linear interpolation; at a switch (two samples at one time) the later one from it on
        hi = clip(np.searchsorted(times_a, tau, side="right"), 1, times_a.size - 1)
        lo = hi - 1
        span = times_a[hi] - times_a[lo]
        w = np.where(span > 0, clip((tau - times_a[lo]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 1.0)
        out = samples_a[lo] * (1.0 - w[:, None, None]) + samples_a[hi] * w[:, None, None]
        return out.transpose(1, 0, 2)

    def _switch_time(
        self,
        snap: WaypointSnapshot,
        index0: np.ndarray,
        t_c: float,
        x_c: np.ndarray,
        rates: np.ndarray,
        t_n: float,
        tol_s: float,
    ) -> float:
        """Earliest time in (t_c, t_n] at which a member's waypoint switches (bisection, to tol_s)."""
        lo, hi = t_c, t_n
        while hi - lo > tol_s:
            mid = 0.5 * (lo + hi)
            self.waypoints.restore(snap)
            self.waypoints.update(mid, kinematic_step(x_c, rates, mid - t_c)[:, POS])
            if np.any(self.waypoints.index != index0):
                hi = mid
            else:
                lo = mid
        return hi

    def _save_state(self) -> tuple:
        return (
            self.waypoints.snapshot(),
            self.altitude_hold.integral_m_s.copy(),
            self._last_t,
            None if self.airspeed_m_s is None else self.airspeed_m_s.copy(),
        )

    def _restore_state(self, saved: tuple) -> None:
        wp, integral, last_t, airspeed = saved
        self.waypoints.restore(wp)
        self.altitude_hold.integral_m_s = integral
        self._last_t = last_t
        self.airspeed_m_s = airspeed


#: placeholder forward axes for the lookahead kernel when none are given (it reads psi then)
_NO_AXIS = np.zeros(0)


def kinematic_step(x: np.ndarray, rates_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
    """The preview's prediction model: perfect rate tracking, airspeed, alpha and beta held, still air.

    Advances the (N, 12) states by ``dt_s`` with the body rates held at
    ``rates_rad_s`` (N, 3): the Euler angles by the rigid-body kinematics
    (``phi_dot = p + (q sin phi + r cos phi) tan theta``, ``theta_dot = q cos
    phi - r sin phi``, ``psi_dot = (q sin phi + r cos phi) / cos theta``), Heun's
    method, and the position by the trapezoidal rule on the NED velocity. The
    body-rate columns of the result are the held rates. Returns a new array.
    """
    x0 = np.asarray(x, dtype=float)
    rates = np.asarray(rates_rad_s, dtype=float)
    if _jit.ENABLED and x0.ndim == 2 and rates.ndim == 2:  # the same bits, compiled
        x1 = np.empty_like(x0)
        kinematic_step_kernel(x0, rates, float(dt_s), x1)
        return x1

    def euler_dot(xx: np.ndarray) -> np.ndarray:
        p, q, r = rates[:, 0], rates[:, 1], rates[:, 2]
        sf, cf = np.sin(xx[:, PHI]), np.cos(xx[:, PHI])
        ct = np.cos(xx[:, THETA])
        ct = np.where(np.abs(ct) < 1e-6, np.copysign(1e-6, ct), ct)
        qr = q * sf + r * cf
        return np.stack([p + qr * np.sin(xx[:, THETA]) / ct, q * cf - r * sf, qr / ct], axis=1)

    x1 = x0.copy()
    x1[:, RATES] = rates
    k1 = euler_dot(x0)
    x1[:, PHI : PSI + 1] = x0[:, PHI : PSI + 1] + dt_s * k1
    k2 = euler_dot(x1)
    x1[:, PHI : PSI + 1] = x0[:, PHI : PSI + 1] + 0.5 * dt_s * (k1 + k2)
    x1[:, POS] = x0[:, POS] + 0.5 * dt_s * (velocity_ned_m_s(x0) + velocity_ned_m_s(x1))
    return x1


def hold_rates(rates_rad_s: np.ndarray, n_steps: int) -> np.ndarray:
    """The ``"hold"`` preview: the present (N, 3) command repeated, (N, n_steps + 1, 3)."""
    rates = np.asarray(rates_rad_s, dtype=float)
    return np.repeat(rates[:, None, :], int(n_steps) + 1, axis=1)
