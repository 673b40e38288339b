"""Fixed-obstacle avoidance: the paper's log law per member, and a formation that avoids as one body.

Clearance is the distance to the obstacle *centre*, as in the paper; each
obstacle's safety radius is reported separately (diagnostics, metrics) and
used by the ``"rigid"`` mode. Who reacts, and how, is the mode
``FormationParams.obstacle_avoiders`` (:data:`AVOIDERS`); every mode is one
function of :data:`AVOIDANCE_MODES`, and the dispatch has no default:

``"all"``
    every member runs the log law (eq. 9) on its course rate below
    ``obstacle_trigger_m`` (also the law's d0), turning away on its own side;
    contributions of several obstacles add up. Members on either side of an
    obstacle turn opposite ways and the formation splits.
``"leader"``
    the paper's assignment: only the formation leaders (the roots of the
    leader chains) react at ``obstacle_trigger_m``; the followers keep their
    slots and react only as a safety net inside ``follower_obstacle_trigger_m``.
``"formation"``
    every member reacts at ``obstacle_trigger_m``, but all turn to the side
    their formation leader turns to, so the formation passes on one side.
``"rigid"``
    the formation avoids as one body. The leader steers so that *every slot*
    of its formation clears each obstacle's safety radius plus
    ``rigid_margin_m``, and the followers keep their slots (they react only
    as a safety net inside an obstacle's safety radius). The leader's plan is
    a collision-cone (velocity-obstacle) test on the formation's slots: flying
    straight on at course chi, slot i passes an obstacle within a clearance
    ``R`` iff chi lies inside the cone of half-angle ``asin(R / d_i)`` around
    the slot's bearing to it (:func:`blocked_courses`). When the leader's LOS
    course lies inside the union of the cones of its slots, the leader is
    commanded the nearer edge of that union (:func:`clear_course`), i.e. the
    smallest course change after which every slot passes clear; once the LOS
    course is outside every cone the leader flies its LOS course again. The
    slots are taken rigid (the formation translates with the leader: exact for
    NED slots, for heading-frame slots exact only while the heading holds).
    This mode is not in the paper; the paper modifies the leader's yaw rate
    by the log law and leaves the followers' clearance open.

All functions are pure and vectorised over members and obstacles.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim._fastnp import clip, norm_rows
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.guidance.slots import LeaderTree
from uav_jsbsim.guidance.swarm import log_law, side_toward

if TYPE_CHECKING:
    from uav_jsbsim.guidance.pipeline import FormationParams

__all__ = [
    "AVOIDANCE_MODES",
    "AVOIDERS",
    "AvoidanceInputs",
    "Avoiders",
    "ObstacleGeometry",
    "blocked_courses",
    "clear_course",
    "closest_approach_m",
    "obstacle_geometry",
]

Avoiders = Literal["all", "leader", "formation", "rigid"]
#: the valid values of ``FormationParams.obstacle_avoiders``
AVOIDERS: tuple[str, ...] = get_args(Avoiders)


@dataclass(frozen=True)
class ObstacleGeometry:
    """Members and obstacles at one tick.

    Attributes
    ----------
    centres_ned_m : (M, 3) obstacle centres (m, NED)
    rel_ned_m : (N, M, 3) obstacle centre minus member position (m, NED)
    distance_m : (N, M) distances to the centres (m)
    radius_m : (M,) safety radii (m)
    index : (N,) nearest obstacle of each member
    clearance_m : (N,) distance to it (m)
    margin_m : (N,) clearance minus that obstacle's safety radius (m)
    violation : (N,) bool, margin < 0
    """

    centres_ned_m: np.ndarray
    rel_ned_m: np.ndarray
    distance_m: np.ndarray
    radius_m: np.ndarray
    index: np.ndarray
    clearance_m: np.ndarray
    margin_m: np.ndarray
    violation: np.ndarray


def obstacle_geometry(
    pos_ned_m: np.ndarray, obstacles_ned_m: np.ndarray, radius_m: ArrayLike | None = None
) -> ObstacleGeometry:
    """Distances of the (N, 3) members to the (M, 3) obstacle centres (M >= 1); radii default 0."""
    obs = np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(0.0 if radius_m is None else radius_m, dtype=float), (obs.shape[0],))
    rel = obs[None, :, :] - pos_ned_m[:, None, :]
    dist = norm_rows(rel, axis=2)
    idx = np.argmin(dist, axis=1)
    clear = dist[np.arange(dist.shape[0]), idx]
    margin = clear - radius[idx]
    return ObstacleGeometry(obs, rel, dist, radius, idx, clear, margin, margin < 0)


@dataclass(frozen=True)
class AvoidanceInputs:
    """What an avoidance mode sees at one tick (all (N, ...) arrays over members).

    Attributes
    ----------
    pos_ned_m : (N, 3) positions (m)
    v_ned_m_s : (N, 3) velocities (m/s)
    chi_rad : (N,) courses (rad)
    chi_los_rad : (N,) course the LOS law steers to (bearing of the target; the
        present course where there is no target) (rad)
    los_psi_dot_rad_s : (N,) the LOS law's course-rate command (rad/s)
    psi_dot_max_rad_s : (N,) largest course rate the bank limit allows (rad/s)
    k_n_1_s : the LOS gain K_N (1/s) the leader's course loop uses in ``"rigid"``
    geometry : members and obstacles
    tree : who follows whom
    offsets : zero-argument function returning the (N, 3) nominal slot of every
        member relative to its root (:func:`uav_jsbsim.guidance.slots.formation_offsets_m`);
        called only by a mode that needs it (``"rigid"`` near an obstacle), and
        then once (:attr:`formation_offsets_m`)
    """

    pos_ned_m: np.ndarray
    v_ned_m_s: np.ndarray
    chi_rad: np.ndarray
    chi_los_rad: np.ndarray
    los_psi_dot_rad_s: np.ndarray
    psi_dot_max_rad_s: np.ndarray
    k_n_1_s: float
    geometry: ObstacleGeometry
    tree: LeaderTree
    offsets: Callable[[], np.ndarray]

    @functools.cached_property
    def formation_offsets_m(self) -> np.ndarray:
        """(N, 3) nominal slots relative to the roots (m, NED), computed on first use."""
        return self.offsets()


def _log_law_turns(
    inp: AvoidanceInputs, trigger_m: np.ndarray, fp: FormationParams, side_of: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (9) on the course rate with per-member (or per member and obstacle) triggers.

    ``side_of``: take the turn side of these members (rows) instead of each member's own.
    Returns ``(delta_course_rate_rad_s (N,), active (N,))``.
    """
    g = inp.geometry
    delta = log_law(g.distance_m, trigger_m, fp.k_obs_rad_s, fp.max_obstacle_rad_s)
    side = side_toward(inp.v_ned_m_s[:, None, :], g.rel_ned_m)
    if side_of is not None:
        side = side[side_of]
    d_psi = clip((side * delta).sum(axis=1), -fp.max_obstacle_rad_s, fp.max_obstacle_rad_s)
    return d_psi, (g.distance_m < trigger_m).any(axis=1)


def _all(inp: AvoidanceInputs, fp: FormationParams) -> tuple[np.ndarray, np.ndarray]:
    n = inp.pos_ned_m.shape[0]
    return _log_law_turns(inp, np.full((n, 1), fp.obstacle_trigger_m), fp)


def _leader(inp: AvoidanceInputs, fp: FormationParams) -> tuple[np.ndarray, np.ndarray]:
    is_root = inp.tree.root == np.arange(inp.tree.n_members)
    trigger = np.where(is_root, fp.obstacle_trigger_m, fp.follower_obstacle_trigger_m)[:, None]
    return _log_law_turns(inp, trigger, fp)


def _formation(inp: AvoidanceInputs, fp: FormationParams) -> tuple[np.ndarray, np.ndarray]:
    n = inp.pos_ned_m.shape[0]
    return _log_law_turns(inp, np.full((n, 1), fp.obstacle_trigger_m), fp, side_of=inp.tree.root)


def _rigid(inp: AvoidanceInputs, fp: FormationParams) -> tuple[np.ndarray, np.ndarray]:
    tree, g = inp.tree, inp.geometry
    n = tree.n_members
    is_root = tree.root == np.arange(n)
    # followers: only a safety net inside the safety radius (the leader's plan should keep them out)
    net_trigger = np.broadcast_to(g.radius_m[None, :], g.distance_m.shape)
    d_psi, active = _log_law_turns(inp, net_trigger, fp)
    d_psi = np.where(is_root, 0.0, d_psi)
    active = active & ~is_root
    clearance = g.radius_m + fp.rigid_margin_m
    centres = g.centres_ned_m
    for r in np.flatnonzero(is_root):
        members = np.flatnonzero(tree.root == r)
        slots = inp.pos_ned_m[r] + inp.formation_offsets_m[members]
        dist = norm_rows(centres[None, :, :] - slots[:, None, :], axis=2)
        if not (dist < fp.obstacle_trigger_m).any():
            continue
        bearing, half = blocked_courses(slots, centres, clearance)
        chi_cmd, blocked = clear_course(inp.chi_los_rad[r], bearing.ravel(), half.ravel())
        if not blocked:
            continue
        lim = inp.psi_dot_max_rad_s[r]
        want = clip(inp.k_n_1_s * wrap_pi(chi_cmd - inp.chi_rad[r]), -lim, lim)
        d_psi[r] = want - inp.los_psi_dot_rad_s[r]
        active[r] = True
    return d_psi, active


#: one function per value of :data:`AVOIDERS`: (inputs, params) -> (course-rate increments, active)
AVOIDANCE_MODES: dict[str, Callable[[AvoidanceInputs, FormationParams], tuple[np.ndarray, np.ndarray]]] = {
    "all": _all,
    "leader": _leader,
    "formation": _formation,
    "rigid": _rigid,
}
if set(AVOIDANCE_MODES) != set(AVOIDERS):  # pragma: no cover - a programming error, caught at import
    raise RuntimeError("AVOIDANCE_MODES must have one entry per value of Avoiders")


def blocked_courses(
    start_ned_m: ArrayLike, obstacles_ned_m: ArrayLike, clearance_m: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Collision cones: the courses along which a point would pass an obstacle too close.

    A point at ``s`` flying straight and level at course chi passes the centre
    ``o`` at a horizontal distance below ``R_h = sqrt(R^2 - dz^2)`` (``R`` the
    clearance, ``dz`` the height difference) iff chi is within
    ``asin(R_h / d_h)`` of the bearing from ``s`` to ``o`` (``d_h`` the
    horizontal distance). A point already inside ``R_h`` has every course with
    a component toward the obstacle blocked (half-angle pi/2). An obstacle more
    than ``R`` above or below blocks nothing (half-angle -1, an empty cone).

    Parameters
    ----------
    start_ned_m : (K, 3) points (m, NED)
    obstacles_ned_m : (M, 3) obstacle centres (m, NED)
    clearance_m : scalar or (M,) required clearance from each centre (m)

    Returns
    -------
    bearing_rad : (K, M) bearing of each obstacle from each point (rad, from north)
    half_angle_rad : (K, M) half-angle of the cone (rad); < 0: nothing blocked
    """
    s = np.asarray(start_ned_m, dtype=float).reshape(-1, 3)
    o = np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(clearance_m, dtype=float), (o.shape[0],))
    rel = o[None, :, :] - s[:, None, :]
    d_h = np.hypot(rel[..., 0], rel[..., 1])
    r_h2 = r[None, :] ** 2 - rel[..., 2] ** 2
    r_h = np.sqrt(np.maximum(r_h2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.where(d_h > r_h, np.arcsin(np.minimum(r_h / d_h, 1.0)), np.pi / 2)
    half = np.where(r_h2 > 0, half, -1.0)
    return np.arctan2(rel[..., 1], rel[..., 0]), half


def clear_course(
    chi_desired_rad: float, bearing_rad: ArrayLike, half_angle_rad: ArrayLike
) -> tuple[float, bool]:
    """The course nearest to ``chi_desired_rad`` outside the union of cones that contains it.

    Parameters
    ----------
    chi_desired_rad : wanted course (rad)
    bearing_rad, half_angle_rad : (C,) cones (:func:`blocked_courses`, flattened)

    Returns
    -------
    chi_rad : the desired course if no cone contains it; else the nearer edge
        (ties: the right edge, a turn to the right) of the connected union of
        cones around it; if the cones close the whole circle, the course away
        from the widest cone's obstacle
    blocked : whether the desired course was inside a cone
    """
    half = np.asarray(half_angle_rad, dtype=float).ravel()
    centre = wrap_pi(np.asarray(bearing_rad, dtype=float).ravel() - chi_desired_rad)
    keep = half >= 0
    lo_k, hi_k = centre[keep] - half[keep], centre[keep] + half[keep]
    inside = (lo_k < 0) & (hi_k > 0)
    if not inside.any():
        return float(chi_desired_rad), False
    lo, hi = float(lo_k[inside].min()), float(hi_k[inside].max())
    # grow the union through overlapping cones (also those that wrap around the back)
    for _ in range(lo_k.size):
        grown = False
        for shift in (0.0, 2 * np.pi, -2 * np.pi):
            a, b = lo_k + shift, hi_k + shift
            over_hi = (a <= hi) & (b > hi)
            over_lo = (b >= lo) & (a < lo)
            if over_hi.any():
                hi, grown = float(b[over_hi].max()), True
            if over_lo.any():
                lo, grown = float(a[over_lo].min()), True
        if not grown:
            break
    if hi - lo >= 2 * np.pi:
        widest = int(np.argmax(np.where(keep, half, -np.inf)))
        return float(wrap_pi(np.asarray(bearing_rad, dtype=float).ravel()[widest] + np.pi)), True
    edge = hi if hi <= -lo else lo
    return float(wrap_pi(chi_desired_rad + edge)), True


def closest_approach_m(
    start_ned_m: ArrayLike, course_rad: ArrayLike, obstacles_ned_m: ArrayLike
) -> np.ndarray:
    """Closest 3-D distance to each obstacle centre of straight level flight from each start point.

    The point moves from ``start`` (t >= 0 only) along the horizontal unit
    vector of ``course``; an obstacle behind the point gives the present distance.

    Parameters
    ----------
    start_ned_m : (K, 3) start points (m, NED)
    course_rad : scalar or (K,) courses (rad)
    obstacles_ned_m : (M, 3) obstacle centres (m, NED)

    Returns
    -------
    (K, M) closest distances (m)
    """
    s = np.asarray(start_ned_m, dtype=float).reshape(-1, 3)
    chi = np.broadcast_to(np.asarray(course_rad, dtype=float), (s.shape[0],))
    o = np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
    u = np.stack([np.cos(chi), np.sin(chi), np.zeros_like(chi)], axis=-1)
    rel = o[None, :, :] - s[:, None, :]
    along = np.maximum(np.einsum("kmi,ki->km", rel, u), 0.0)
    return norm_rows(rel - along[..., None] * u[:, None, :], axis=2)
