"""The formation's settings and result types, shared by the laws and the pipeline (a leaf module).

:class:`FormationParams` is the ``[formation]`` section; :class:`FormationGains`,
:class:`FormationScene` and :class:`FormationInputs` are what the formation
kernel (:mod:`uav_jsbsim.guidance.formation`) reads: the settings, the
mission's constants (slots, leader tree, obstacles) and one tick's inputs.

The records' layouts and the output rows (``F_*``, ``I_*``, ``B_*``) are compiled
into the ``@kernel`` laws that read them: this docstring names the marker, so
the compile cache key (:func:`uav_jsbsim.kernels.cache_key`) covers this file too.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple, get_args

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance._choices import check_choices, check_signs
from uav_jsbsim.guidance.slots import FRAME_CODES, LeaderTree, SlotFrame, TreeArrays

__all__ = [
    "AVOIDERS",
    "AVOIDER_CODES",
    "LAW_ALIGNMENT",
    "LAW_ATTRACTION",
    "LAW_OBSTACLE",
    "LAW_REPULSION",
    "LAW_SLOT",
    "Avoiders",
    "FormationGains",
    "FormationInputs",
    "FormationOutput",
    "FormationParams",
    "FormationScene",
    "LazyDiagnostics",
    "formation_output",
    "leader_tree",
]

Avoiders = Literal["all", "leader", "formation", "rigid"]
#: the valid values of ``FormationParams.obstacle_avoiders``
AVOIDERS: tuple[str, ...] = get_args(Avoiders)
#: the kernels' code of each value of :data:`AVOIDERS`
AVOIDER_CODES: dict[str, int] = {"all": 0, "leader": 1, "formation": 2, "rigid": 3}
AV_ALL, AV_LEADER, AV_FORMATION, AV_RIGID = 0, 1, 2, 3

#: Bits of the ``active_laws`` diagnostic.
LAW_REPULSION = 1
LAW_ATTRACTION = 2
LAW_ALIGNMENT = 4
LAW_OBSTACLE = 8
LAW_SLOT = 16


# rows of the formation kernel's outputs: floats (18, N), ints (3, N), flags (7, N)
(
    F_AIRSPEED,
    F_PSI_DOT,
    F_GAMMA_DOT,
    F_NN_DIST,
    F_OBS_CLEAR,
    F_OBS_MARGIN,
    F_D_PSI,
    F_D_GAMMA,
    F_D_OBS,
    F_SLOT_X,
    F_SLOT_Y,
    F_SLOT_Z,
    F_E_ALONG,
    F_E_CROSS,
    F_E_DOWN,
    F_SLOT_ERR,
    F_D_AIRSPEED,
    F_PHI_CMD,
) = range(18)
N_FLOAT_ROWS = 18
I_NN_INDEX, I_OBS_INDEX, I_ACTIVE = range(3)
B_REPULSION, B_ATTRACTION, B_ALIGNMENT, B_OBSTACLE, B_SLOT, B_SEP_VIOLATION, B_OBS_VIOLATION = range(7)


class FormationGains(NamedTuple):
    """:class:`FormationParams` as the kernels read them (SI units; the choices as flags and codes)."""

    d0_m: float
    d_max_m: float
    min_separation_m: float
    k_th_m_s: float
    max_repulsion_m_s: float
    k_rep_rad_s: float
    max_repulsion_rad_s: float
    k_attract_1_s: float
    k_align_1_s: float
    align_radius_m: float
    obstacle_trigger_m: float
    k_obs_rad_s: float
    max_obstacle_rad_s: float
    follower_obstacle_trigger_m: float
    rigid_margin_m: float
    k_along_1_s: float
    max_along_m_s: float
    k_cross_rad_s_m: float
    k_vert_rad_s_m: float
    max_cross_rad_s: float
    airspeed_min_m_s: float
    airspeed_max_m_s: float
    yaw_rate_repulsion: bool
    enable_repulsion: bool
    enable_attraction: bool
    enable_alignment: bool
    enable_obstacles: bool
    avoiders: int  # AVOIDER_CODES
    heading_frame: bool
    rate_correction: bool
    follow_leader_speed: bool


_N_FLOAT_GAINS = 22


class FormationScene(NamedTuple):
    """A mission's constants for the formation kernel (C-contiguous float64 arrays)."""

    slots_m: np.ndarray  # (N, 3) slot offsets (zeros without slots)
    tree: TreeArrays
    centres_ned_m: np.ndarray  # (M, 3) obstacle centres, M = 0 without obstacles
    radius_m: np.ndarray  # (M,) safety radii


class FormationInputs(NamedTuple):
    """One tick's inputs of the formation kernel (C-contiguous float64 arrays, one row per member)."""

    x: np.ndarray  # (N, 12) states
    v_air_ned_m_s: np.ndarray  # (N, 3) air-relative velocities (m/s)
    v_track_ned_m_s: np.ndarray  # (N, 3) the velocities the laws steer: ground (in wind) or air (m/s)
    ground: bool  # the slots' forward axes are the ground courses (else the yaw angles)
    los_vectors: np.ndarray  # (3, N, 3) the LOS kernel's vector buffer (its body rates in the pure form)
    los_scalars: np.ndarray  # (8, N) the LOS kernel's scalar buffer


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
    slot_altitude : where the ``"waypoint"`` follower's target altitude comes
        from: ``"leader"`` (default, the paper's leader/follower law: the
        leader's present altitude + the slot's down offset) or ``"plan"`` (the
        altitude of the leader's current target, i.e. its waypoint, + the down
        offset). With ``"plan"`` a follower does not copy its leader's vertical
        excursions in turbulence: both hold the planned altitude, the
        horizontal slot still follows the leader's actual position. Only with
        ``follower_correction = "waypoint"``.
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
    slot_altitude: Literal["leader", "plan"] = "leader"
    airspeed_min_m_s: float = 18.0
    airspeed_max_m_s: float = 32.0

    def __post_init__(self) -> None:
        check_choices(self, "formation")
        positive = (
            "d0_m d_max_m min_separation_m obstacle_trigger_m align_radius_m max_repulsion_m_s "
            "max_repulsion_rad_s max_obstacle_rad_s max_along_m_s follower_obstacle_trigger_m "
            "max_cross_rad_s slot_lookahead_m airspeed_min_m_s"
        ).split()
        nonneg = (
            "k_th_m_s k_rep_rad_s k_attract_1_s k_align_1_s k_obs_rad_s k_along_1_s k_cross_rad_s_m "
            "k_vert_rad_s_m rigid_margin_m"
        ).split()
        check_signs(self, "formation", tuple(positive), tuple(nonneg))
        if self.d_max_m <= self.d0_m:
            raise UserError(
                f"formation.d_max_m ({self.d_max_m}) must exceed formation.d0_m ({self.d0_m}): "
                "attraction and repulsion would fight"
            )
        band = (self.airspeed_min_m_s, self.airspeed_max_m_s)
        if None not in band and self.airspeed_max_m_s <= self.airspeed_min_m_s:
            raise UserError("formation.airspeed_max_m_s must exceed formation.airspeed_min_m_s")
        if self.slot_altitude == "plan" and self.follower_correction != "waypoint":
            raise UserError(
                'formation.slot_altitude = "plan" needs formation.follower_correction = "waypoint" '
                f'(got {self.follower_correction!r}); the "rate" correction holds the leader\'s altitude'
            )
        if self.leader_index is not None and self.leader_index < 0:
            raise UserError(f"formation.leader_index must be >= 0 or None, got {self.leader_index!r}")

    @functools.cached_property
    def gains(self) -> FormationGains:
        """These settings as the kernels read them (built once: the parameters are frozen)."""
        # the float fields carry the parameters' own names, in order
        floats = (float(getattr(self, name)) for name in FormationGains._fields[:_N_FLOAT_GAINS])
        return FormationGains(
            *floats,
            self.repulsion_channel == "yaw_rate",
            bool(self.enable_repulsion),
            bool(self.enable_attraction),
            bool(self.enable_alignment),
            bool(self.enable_obstacles),
            AVOIDER_CODES[self.obstacle_avoiders],
            FRAME_CODES[self.slot_frame] == 1,
            self.follower_correction == "rate",
            bool(self.follow_leader_speed),
        )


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


#: the diagnostics of :func:`~uav_jsbsim.guidance.pipeline.formation_commands`: (name, buffer, row)
_DIAGNOSTIC_ROWS = (
    ("phi_cmd_rad", 0, F_PHI_CMD),
    ("psi_dot_cmd_rad_s", 0, F_PSI_DOT),
    ("gamma_dot_cmd_rad_s", 0, F_GAMMA_DOT),
    ("nn_distance_m", 0, F_NN_DIST),
    ("nn_index", 1, I_NN_INDEX),
    ("obstacle_clearance_m", 0, F_OBS_CLEAR),
    ("obstacle_index", 1, I_OBS_INDEX),
    ("obstacle_margin_m", 0, F_OBS_MARGIN),
    ("law_repulsion", 2, B_REPULSION),
    ("law_attraction", 2, B_ATTRACTION),
    ("law_alignment", 2, B_ALIGNMENT),
    ("law_obstacle", 2, B_OBSTACLE),
    ("law_slot", 2, B_SLOT),
    ("active_laws", 1, I_ACTIVE),
    ("separation_violation", 2, B_SEP_VIOLATION),
    ("obstacle_violation", 2, B_OBS_VIOLATION),
    ("delta_airspeed_m_s", 0, F_D_AIRSPEED),
    ("delta_psi_dot_rad_s", 0, F_D_PSI),
    ("delta_gamma_dot_rad_s", 0, F_D_GAMMA),
    ("delta_obstacle_rad_s", 0, F_D_OBS),
    ("slot_x_m", 0, F_SLOT_X),
    ("slot_y_m", 0, F_SLOT_Y),
    ("slot_z_m", 0, F_SLOT_Z),
    ("slot_err_along_m", 0, F_E_ALONG),
    ("slot_err_cross_m", 0, F_E_CROSS),
    ("slot_err_down_m", 0, F_E_DOWN),
    ("slot_err_m", 0, F_SLOT_ERR),
)


def formation_output(buffers: tuple, diagnostics: bool) -> FormationOutput:
    """The :class:`FormationOutput` of the formation kernel's ``(floats, ints, flags, rates)``.

    The (N,) diagnostics are views of the buffers' rows, built when the log first reads them.
    """
    floats, ints, flags, rates = buffers
    if not diagnostics:
        return FormationOutput(rates_rad_s=rates, airspeed_m_s=floats[F_AIRSPEED])
    rows = (floats, ints, flags)
    diag = LazyDiagnostics(lambda: {name: rows[b][row] for name, b, row in _DIAGNOSTIC_ROWS})
    return FormationOutput(rates_rad_s=rates, airspeed_m_s=floats[F_AIRSPEED], diagnostics=diag)
