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

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim._jit_state import arrays_equal
from uav_jsbsim.guidance.evaluate import GuidanceConstants, as_plain, evaluate_entry
from uav_jsbsim.guidance.formation import formation_kernel
from uav_jsbsim.guidance.formation_types import (
    LAW_ALIGNMENT,
    LAW_ATTRACTION,
    LAW_OBSTACLE,
    LAW_REPULSION,
    LAW_SLOT,
    FormationGains,
    FormationInputs,
    FormationOutput,
    FormationParams,
    FormationScene,
    LazyDiagnostics,
    formation_output,
    leader_tree,
)
from uav_jsbsim.guidance.los import (
    AIRSPEED,
    CHI_ERR,
    GAMMA_DOT,
    PSI_DOT,
    RATES,
    AltitudeHold,
    LOSCommand,
    LOSParams,
    los_fields,
    velocities_ned,
)
from uav_jsbsim.guidance.preview import kinematic_step_kernel, preview_entry, step_preview_entry
from uav_jsbsim.guidance.slots import LeaderTree, check_slots
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.state import VT, as_members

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
    "LazyDiagnostics",
    "formation_commands",
    "kinematic_step",
    "leader_tree",
]

#: Default spacing (s) of the law evaluations of :meth:`FormationGuidance.preview_rates`.
PREVIEW_STEP_S = 0.25

_NO_WIND = np.empty((0, 3))
#: The members' axis in each buffer of one evaluation, as :meth:`FormationGuidance.step_views` lists them:
#: positions, targets, integrators, airspeeds; LOS vectors (3, N, 3), scalars (8, N), valid (N,);
#: formation floats, ints, flags (rows, N), rates (N, 3); the six waypoint arrays (N, ...).
#: Position of ``avoiders`` in :class:`~uav_jsbsim.guidance.formation_types.FormationGains`.
_AVOIDERS = FormationGains._fields.index("avoiders")
_MEMBER_AXES = (0, 0, 0, 0, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0)


def formation_scene(
    n_members: int,
    slots: np.ndarray | None,
    tree: LeaderTree,
    obstacles_ned_m: ArrayLike | None,
    obstacle_radius_m: ArrayLike | None,
) -> FormationScene:
    """The mission's constants for the formation kernel (zero slots, (0, 3) obstacles when absent)."""
    slots_c = np.zeros((n_members, 3)) if slots is None else np.ascontiguousarray(slots, dtype=np.float64)
    centres = np.zeros((0, 3))
    if obstacles_ned_m is not None and np.size(obstacles_ned_m) > 0:
        centres = np.ascontiguousarray(np.asarray(obstacles_ned_m, dtype=np.float64).reshape(-1, 3))
    radius = np.asarray(0.0 if obstacle_radius_m is None else obstacle_radius_m, dtype=np.float64)
    radius = np.ascontiguousarray(np.broadcast_to(radius, (centres.shape[0],)))
    return FormationScene(slots_c, tree.arrays, centres, radius)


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
    fp = params or FormationParams()
    lp = los_params or LOSParams()
    x = np.ascontiguousarray(as_members(x, 12), dtype=np.float64)
    n = x.shape[0]
    v_air = velocities_ned(x)
    v_track = v_air
    if v_ground_ned_m_s is not None:
        v_track = np.ascontiguousarray(as_members(v_ground_ned_m_s, 3), dtype=np.float64)
    slots = check_slots(slots_m, n)
    tree = leaders if isinstance(leaders, LeaderTree) else leader_tree(n, fp, slots, leaders)
    if tree.has_followers and slots is None:
        raise ValueError("followers need slot offsets (slots_m)")
    scene = formation_scene(n, slots, tree, obstacles_ned_m, obstacle_radius_m)
    los_vectors, los_scalars = np.zeros((3, n, 3)), np.zeros((8, n))
    rows = [AIRSPEED, PSI_DOT, GAMMA_DOT, CHI_ERR]
    los_scalars[rows] = los.airspeed_m_s, los.psi_dot_cmd_rad_s, los.gamma_dot_cmd_rad_s, los.chi_err_rad
    if not lp.coordinated:
        if los.rates_rad_s is None:
            raise ValueError("the pure form needs the LOS command's body rates (los_command(..., full=True))")
        los_vectors[RATES] = los.rates_rad_s
    inputs = FormationInputs(x, v_air, v_track, v_ground_ned_m_s is not None, los_vectors, los_scalars)
    return formation_output(formation_kernel(inputs, scene, fp.gains, lp.gains), diagnostics)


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
    if a.dtype == b.dtype == np.float64 and a.ndim == b.ndim == 2:
        return bool(arrays_equal(a, b))
    return bool(np.array_equal(a, b))


def _preview_grid(n_steps: int, ts_s: float, step_s: float) -> tuple[int, float, float]:
    """The preview kernels' ``(n_steps, ts_s, step_s)``, checked (ValueError naming the bad one)."""
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 0:
        raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    if not (math.isfinite(ts_s) and ts_s > 0 and math.isfinite(step_s) and step_s > 0):
        raise ValueError(f"ts_s and step_s must be positive (s), got {ts_s!r} and {step_s!r}")
    return int(n_steps), float(ts_s), float(step_s)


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
        #: (constants' identities, the kernels' constants), built on first use
        self._constants_cache: tuple[tuple, tuple] | None = None
        #: after :meth:`step_views`: (N, N, 3) rate commands of every member in each member's evaluation
        self.view_rates_rad_s: np.ndarray | None = None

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
        x = self._members_states(x)
        target, los, form = self._evaluate(t_s, x, wind_ned_m_s)
        self._last_step = (float(t_s), x.copy(), form.rates_rad_s.copy())
        return self._output(target, los, form)

    def step_and_preview(
        self,
        t_s: float,
        x: np.ndarray,
        n_steps: int,
        ts_s: float,
        wind_ned_m_s: np.ndarray | None = None,
        *,
        step_s: float = PREVIEW_STEP_S,
    ) -> tuple[GuidanceOutput, np.ndarray]:
        """:meth:`step` and then :meth:`preview_rates` from where it leaves the laws, in one compiled call.

        The same numbers as the two calls (arguments as theirs); one call is one compiled entry, whose
        machine code holds the laws once instead of twice (the guidance compiled in 40 CPU s instead of 47).
        Returns the step's output and the (N, n_steps + 1, 3) preview (rad/s).
        """
        x = self._members_states(x)
        grid = _preview_grid(n_steps, ts_s, step_s)
        _, target, _, los_b, form_b, preview = self._evaluate_raw(t_s, x, wind_ned_m_s, True, None, grid)
        los, form = los_fields(*los_b, False), formation_output(form_b, True)
        self._last_step = (float(t_s), x.copy(), form.rates_rad_s.copy())
        return self._output(target, los, form), preview

    def _members_states(self, x: np.ndarray) -> np.ndarray:
        """``x`` as (N, 12) states of this guidance's N members (ValueError otherwise)."""
        x = as_members(x, 12)
        if x.shape[0] != self.n_members:
            raise ValueError(f"x has {x.shape[0]} rows for {self.n_members} members")
        return x

    def _output(self, target: np.ndarray, los: LOSCommand, form: FormationOutput) -> GuidanceOutput:
        """The :class:`GuidanceOutput` of one evaluation (the waypoints' progress read now)."""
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

    def step_views(
        self,
        t_s: float,
        views: np.ndarray,
        wind_ned_m_s: np.ndarray | None = None,
        constants: Sequence[tuple] | None = None,
    ) -> GuidanceOutput:
        """Guidance when each member knows the others only through a link (:mod:`~uav_jsbsim.guidance.link`).

        ``views`` (N, N, 12): row i is what member i knows at ``t_s``, its own state in ``views[i, i]``
        and its neighbours' predicted ones. The laws are evaluated once per member on its view, and
        member i's commands, diagnostics and waypoint/integrator state are those of its own
        evaluation. ``constants``: per member, its version of the laws' constants
        (:meth:`member_constants`); None: the mission's.
        """
        n = self.n_members
        saved, mgr = self._save_state(), self.waypoints
        rows: list[np.ndarray] = []
        self.view_rates_rad_s = np.empty((n, n, 3))
        for i in range(n):
            self._restore_state(saved)
            k = None if constants is None else constants[i]
            x_i = np.ascontiguousarray(views[i], dtype=np.float64)
            pos, target, integral, los_b, form_b = self._evaluate_raw(t_s, x_i, wind_ned_m_s, True, k)
            run = (pos, target, integral, self.airspeed_m_s, *los_b, *form_b, *mgr.state())
            self.view_rates_rad_s[i] = form_b[-1]
            if i == 0:
                rows = [np.array(a, copy=True) for a in run]
                continue
            for out, a, axis in zip(rows, run, _MEMBER_AXES, strict=True):
                if axis == 0:  # (indexing, not np.moveaxis: this runs N x 17 times a guidance tick)
                    out[i] = a[i]
                else:
                    out[:, i] = a[:, i]
        n_los = 3
        pos, target, integral, airspeed = rows[:4]
        los_b, form_b, wp = rows[4 : 4 + n_los], rows[4 + n_los : 8 + n_los], rows[8 + n_los :]
        mgr.index, mgr.reached_time_s, mgr.miss_distance_m, mgr.closest_time_s = wp[:4]
        mgr._leg_start, mgr._last_dir = wp[4], wp[5]
        mgr._prev_pos, mgr._prev_t = pos, float(t_s)
        self.altitude_hold.integral_m_s = integral
        self.airspeed_m_s = airspeed
        self._last_step = None
        los = los_fields(*los_b, False)
        return self._output(target, los, formation_output(tuple(form_b), True))

    def member_constants(
        self, d0_m: np.ndarray, slot_scale: np.ndarray, keep_slot: np.ndarray, avoiders: np.ndarray
    ) -> list[tuple]:
        """Each member's constants for :meth:`step_views`: only what concerns member i itself differs.

        ``d0_m`` (N,): its repulsion distance (m); ``slot_scale`` (N,): the factor on its slot
        offset; ``keep_slot`` (N,) bool: False drops its slot; ``avoiders`` (N,) int: its own
        :data:`~uav_jsbsim.guidance.formation_types.AVOIDER_CODES` (e.g. ``"all"``: it avoids
        obstacles on its own, as when its leader's plan is unknown), -1: the mission's.
        """
        base = self._constants()
        waypoints, scene, gains = base[0], base[1], base[2]
        out = []
        for i in range(self.n_members):
            slots, tree = scene[0], scene[1]
            if slot_scale[i] != 1.0:
                slots = slots.copy()
                slots[i] *= slot_scale[i]
            if not keep_slot[i]:
                follower = tree[1].copy()
                follower[i] = False
                tree = (tree[0], follower, *tree[2:])
            g = (float(d0_m[i]), *gains[1:])
            if avoiders[i] >= 0:
                g = (*g[:_AVOIDERS], int(avoiders[i]), *g[_AVOIDERS + 1 :])
            out.append((waypoints, (slots, tree, *scene[2:]), g, *base[3:]))
        return out

    def _evaluate(
        self,
        t_s: float,
        x: np.ndarray,
        wind_ned_m_s: np.ndarray | None = None,
        *,
        diagnostics: bool = True,
        constants: tuple | None = None,
    ) -> tuple[np.ndarray, LOSCommand, FormationOutput]:
        """One tick of the laws in one compiled call; advances the waypoints and integrators to ``t_s``.

        The preview rolls the laws forward in still air (``wind_ned_m_s`` None): the wind is not
        predicted; it asks for the commands only (``diagnostics=False``: the same commands, no log values).
        ``constants``: a member's own version of :meth:`_constants` (the link's margins and fallback).
        """
        raw = self._evaluate_raw(t_s, x, wind_ned_m_s, diagnostics, constants)
        target, los_b, form_b = raw[1], raw[3], raw[4]
        los = los_fields(*los_b, self.los_params.coordinated and not diagnostics)
        return target, los, formation_output(form_b, diagnostics)

    def _evaluate_raw(
        self,
        t_s: float,
        x: np.ndarray,
        wind_ned_m_s: np.ndarray | None,
        diagnostics: bool,
        constants: tuple | None,
        grid: tuple | None = None,
    ) -> tuple:
        """:meth:`_evaluate`'s kernel buffers ``(pos, target, integral, los buffers, formation buffers)``,
        and with a preview ``grid`` ``(n_steps, ts_s, step_s)`` the preview after them (N, H + 1, 3)."""
        k = self._constants() if constants is None else constants
        x = np.ascontiguousarray(x, dtype=np.float64)
        wind = _NO_WIND
        if wind_ned_m_s is not None and self.los_params.track == "course":
            wind = np.ascontiguousarray(as_members(wind_ned_m_s, 3), dtype=np.float64)
        if self.airspeed_m_s is None:
            self.airspeed_m_s = x[:, VT].copy()
        t = float(t_s)
        mgr = self.waypoints
        if mgr._prev_pos is None:  # the first leg starts here
            mgr._leg_start = x[:, 0:3].copy()
            mgr._prev_pos, mgr._prev_t = mgr._leg_start.copy(), t
        dt_alt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0)
        state = self._state()
        if grid is None:
            out = evaluate_entry(t, x, wind, dt_alt, state, k, bool(diagnostics))
        else:
            out = step_preview_entry(t, x, wind, dt_alt, state, k, bool(diagnostics), grid)
        pos, integral = out[0], out[2]
        mgr._prev_pos, mgr._prev_t = pos, t
        self.altitude_hold.integral_m_s = integral
        self._last_t = t
        return out

    def _constants(self) -> tuple:
        """This guidance's :class:`~uav_jsbsim.guidance.evaluate.GuidanceConstants` as a plain tuple.

        (:func:`~uav_jsbsim.guidance.evaluate.as_plain`; rebuilt if a constant of the laws was replaced.)
        """
        laws = (self.formation_params, self.los_params, self.waypoints)
        key = tuple(map(id, (self.tree, self.slots_m, self.obstacles_ned_m, self.obstacle_radius_m, *laws)))
        if self._constants_cache is None or self._constants_cache[0] != key:
            fp, lp = self.formation_params, self.los_params
            scene = formation_scene(
                self.n_members, self.slots_m, self.tree, self.obstacles_ned_m, self.obstacle_radius_m
            )
            lookahead = (
                fp.follower_correction == "waypoint" and self.slots_m is not None and self.tree.has_followers
            )
            constants = GuidanceConstants(
                self.waypoints.table,
                scene,
                fp.gains,
                lp.gains,
                bool(lookahead),
                float(fp.slot_lookahead_m),
                bool(lp.altitude_hold),
                fp.slot_altitude == "plan",
            )
            self._constants_cache = (key, as_plain(constants))
        return self._constants_cache[1]

    def _state(self) -> tuple:
        """The guidance's :class:`~uav_jsbsim.guidance.evaluate.GuidanceState` after an evaluation (plain)."""
        mgr = self.waypoints
        integral, airspeed = self.altitude_hold.integral_m_s, self.airspeed_m_s
        return (tuple(mgr.state()), mgr._prev_pos, float(mgr._prev_t), integral, airspeed)

    def warm_up(
        self,
        t_s: float,
        x: np.ndarray,
        wind_ned_m_s: np.ndarray | None = None,
        preview_steps: int = 0,
        ts_s: float = 0.005,
        *,
        combined: bool = False,
    ) -> None:
        """Compile (or load from disk) the kernels :meth:`step` and :meth:`preview_rates` call, or with
        ``combined`` (and ``preview_steps > 0``) the one :meth:`step_and_preview` calls.

        Runs them once at ``(t_s, x)`` and puts every piece of state back: the next
        :meth:`step` is as if this had not been called.
        """
        x = as_members(x, 12)
        saved, last_step = self._save_state(), self._last_step
        try:
            if combined and preview_steps > 0:
                self.step_and_preview(t_s, x, preview_steps, ts_s, wind_ned_m_s)
                return
            rates = self._evaluate(t_s, x, wind_ned_m_s)[2].rates_rad_s
            if preview_steps > 0:  # the preview right after that evaluation, as the run calls it
                self.preview_rates(t_s, x, preview_steps, ts_s, rates_rad_s=rates)
        finally:
            self._restore_state(saved)
            self._last_step = last_step

    def preview_rates(
        self,
        t_s: float,
        x: np.ndarray,
        n_steps: int,
        ts_s: float,
        *,
        step_s: float = PREVIEW_STEP_S,
        constants: tuple | None = None,
        rates_rad_s: np.ndarray | None = None,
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
        constants : a member's own constants (:meth:`member_constants`); None: the mission's
        rates_rad_s : (N, 3) column 0, when the laws were just evaluated at ``(t_s, x)`` with these
            ``constants`` (one member's evaluation in :meth:`step_views`): that evaluation is not repeated

        Returns
        -------
        (N, n_steps + 1, 3) body-rate commands [p, q, r] (rad/s) at
        ``t_s + j ts_s``, j = 0 .. n_steps
        """
        x = np.ascontiguousarray(self._members_states(x), dtype=np.float64)
        grid = _preview_grid(n_steps, ts_s, step_s)
        last = self._last_step
        # right after step(t_s, x) the command of column 0 is known and the state is at t_s
        fresh = constants is None and last is not None and last[0] == t_s and _same_states(last[1], x)
        if rates_rad_s is not None:
            fresh, last = True, (t_s, x, rates_rad_s)
        saved = None if fresh else self._save_state()
        try:
            rates = (
                last[2]
                if fresh
                else self._evaluate(t_s, x, diagnostics=False, constants=constants)[2].rates_rad_s
            )
            last_t = math.nan if self._last_t is None else float(self._last_t)
            return preview_entry(
                float(t_s),
                x,
                np.ascontiguousarray(rates, dtype=np.float64),
                grid,
                self._state(),
                self._constants() if constants is None else constants,
                last_t,
            )
        finally:
            if saved is not None:
                self._restore_state(saved)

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


def kinematic_step(x: np.ndarray, rates_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
    """The preview's prediction model: perfect rate tracking, airspeed, alpha and beta held, still air.

    Advances the (N, 12) states by ``dt_s`` with the body rates held at
    ``rates_rad_s`` (N, 3): the Euler angles by the rigid-body kinematics
    (``phi_dot = p + (q sin phi + r cos phi) tan theta``, ``theta_dot = q cos
    phi - r sin phi``, ``psi_dot = (q sin phi + r cos phi) / cos theta``), Heun's
    method, and the position by the trapezoidal rule on the NED velocity. The
    body-rate columns of the result are the held rates. Returns a new array.
    """
    x0 = np.ascontiguousarray(x, dtype=np.float64)
    x1 = np.empty_like(x0)
    kinematic_step_kernel(x0, np.ascontiguousarray(rates_rad_s, dtype=np.float64), float(dt_s), x1)
    return x1
