"""Fixed-obstacle avoidance: the paper's log law per member, and a formation that avoids as one body.

Clearance is the distance to the obstacle *centre*, as in the paper; each
obstacle's safety radius is reported separately (diagnostics, metrics) and
used by the ``"rigid"`` mode. Who reacts, and how, is the mode
``FormationParams.obstacle_avoiders`` (:data:`AVOIDERS`, the kernels' codes
:data:`AVOIDER_CODES`):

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

The laws are kernels of one member (:func:`obstacle_turn`, :func:`collision_cone`,
:func:`clear_course_kernel`, :func:`rigid_plan`) that the formation kernel runs for
every member; :func:`blocked_courses` and :func:`clear_course` are the same laws
over arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.guidance.formation_types import (
    AV_FORMATION,
    AV_LEADER,
    AV_RIGID,
    AVOIDER_CODES,
    AVOIDERS,
    B_OBSTACLE,
    F_D_OBS,
    Avoiders,
    FormationGains,
    FormationInputs,
    FormationScene,
)
from uav_jsbsim.guidance.los import CHI_ERR, PSI_DOT, LOSGains
from uav_jsbsim.guidance.swarm import log_law_scalar, side_of
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip, norm3, wrap_pi
from uav_jsbsim.model.atmosphere import G0_M_S2

__all__ = [
    "AVOIDERS",
    "AVOIDER_CODES",
    "Avoiders",
    "blocked_courses",
    "clear_course",
    "clear_course_kernel",
    "closest_approach_m",
    "collision_cone",
    "obstacle_turn",
    "rigid_plan",
]


@kernel
def obstacle_turn(
    dist: np.ndarray,
    i: int,
    side_row: int,
    trigger_m: float,
    inp: FormationInputs,
    scene: FormationScene,
    fg: FormationGains,
) -> tuple[float, bool]:
    """Eq. (9) on member i's course rate, summed over the obstacles: (increment (rad/s), active).

    Each obstacle j inside the trigger adds ``side * k_obs ln(d_ij / trigger)``, the
    side (:func:`~uav_jsbsim.guidance.swarm.side_of`) taken from member ``side_row``;
    ``trigger_m`` NaN: each obstacle's safety radius (the ``"rigid"`` safety net).
    """
    v, x, c = inp.v_track_ned_m_s, inp.x, scene.centres_ned_m
    total = 0.0
    active = False
    for j in range(c.shape[0]):
        trig = scene.radius_m[j] if math.isnan(trigger_m) else trigger_m
        delta = log_law_scalar(dist[i, j], trig, fg.k_obs_rad_s, fg.max_obstacle_rad_s)
        side = side_of(v[side_row, 0], v[side_row, 1], c[j, 0] - x[side_row, 0], c[j, 1] - x[side_row, 1])
        total += side * delta
        active = active or dist[i, j] < trig
    return clip(total, -fg.max_obstacle_rad_s, fg.max_obstacle_rad_s), active


@kernel
def obstacle_turns(
    dist: np.ndarray,
    inp: FormationInputs,
    scene: FormationScene,
    fg: FormationGains,
    fout: np.ndarray,
    bout: np.ndarray,
) -> None:
    """The log-law modes: every member's turn into ``fout[F_D_OBS]`` and its flag into ``bout[B_OBSTACLE]``.

    ``"all"``: own trigger and side; ``"leader"``: the followers' own (smaller) trigger;
    ``"formation"``: the side of the member's root; ``"rigid"``: followers only inside
    the safety radius, the roots' plan is :func:`rigid_plan`.
    """
    root = scene.tree.root
    for i in range(inp.x.shape[0]):
        is_root = root[i] == i
        trig = fg.obstacle_trigger_m
        if fg.avoiders == AV_LEADER and not is_root:
            trig = fg.follower_obstacle_trigger_m
        elif fg.avoiders == AV_RIGID:
            trig = math.nan
        side_row = root[i] if fg.avoiders == AV_FORMATION else i
        val, active = obstacle_turn(dist, i, side_row, trig, inp, scene, fg)
        if fg.avoiders == AV_RIGID and is_root:
            val, active = 0.0, False
        fout[F_D_OBS, i] = val
        bout[B_OBSTACLE, i] = active


@kernel
def collision_cone(r0: float, r1: float, r2: float, clearance_m: float) -> tuple[float, float]:
    """Bearing (rad) and half-angle (rad; -1: empty) of the courses that pass the obstacle too close.

    ``(r0, r1, r2)`` is the obstacle centre relative to the point (m, NED). Straight level
    flight at course chi passes it below ``R_h = sqrt(R^2 - dz^2)`` iff chi is within
    ``asin(R_h / d_h)`` of the bearing; a point inside ``R_h`` has half the circle blocked.
    """
    bearing = math.atan2(r1, r0)
    r_h2 = clearance_m * clearance_m - r2 * r2
    if not r_h2 > 0.0:
        return bearing, -1.0
    r_h = math.sqrt(r_h2)
    d_h = math.hypot(r0, r1)
    return bearing, (math.asin(min(r_h / d_h, 1.0)) if d_h > r_h else 0.5 * math.pi)


@kernel
def _grow_union(lo_k: np.ndarray, hi_k: np.ndarray, nk: int, lo: float, hi: float) -> tuple[float, float]:
    """The connected union [lo, hi] of the cones [lo_k, hi_k] around 0, also across the back (+-2 pi)."""
    for _ in range(nk):
        grown = False
        for shift in (0.0, 2.0 * math.pi, -2.0 * math.pi):
            for q in range(nk):
                a, b = lo_k[q] + shift, hi_k[q] + shift
                if a <= hi and b > hi:
                    hi, grown = b, True
                if b >= lo and a < lo:
                    lo, grown = a, True
        if not grown:
            break
    return lo, hi


@kernel
def clear_course_kernel(chi_desired_rad: float, bearing: np.ndarray, half: np.ndarray) -> tuple[float, bool]:
    """:func:`clear_course` of the cones ``(bearing, half)`` (C,): (course (rad), was it blocked)."""
    n = bearing.shape[0]
    lo_k = np.empty(n)
    hi_k = np.empty(n)
    nk = 0
    lo, hi = 0.0, 0.0
    inside = False
    for q in range(n):
        if half[q] < 0.0:
            continue
        centre = wrap_pi(bearing[q] - chi_desired_rad)
        lo_k[nk], hi_k[nk] = centre - half[q], centre + half[q]
        if lo_k[nk] < 0.0 < hi_k[nk]:
            lo = lo_k[nk] if not inside else min(lo, lo_k[nk])
            hi = hi_k[nk] if not inside else max(hi, hi_k[nk])
            inside = True
        nk += 1
    if not inside:
        return chi_desired_rad, False
    lo, hi = _grow_union(lo_k, hi_k, nk, lo, hi)
    if hi - lo >= 2.0 * math.pi:  # the cones close the circle: away from the widest cone's obstacle
        widest = 0
        for q in range(n):
            if half[q] > half[widest]:
                widest = q
        return wrap_pi(bearing[widest] + math.pi), True
    edge = hi if hi <= -lo else lo  # the nearer edge; a tie turns right
    return wrap_pi(chi_desired_rad + edge), True


@kernel
def _formation_blocked(
    x: np.ndarray, r: int, offsets: np.ndarray, scene: FormationScene, fg: FormationGains
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Collision cones of every slot of root r's formation (slot-major), and whether any slot is near."""
    root, c, rad = scene.tree.root, scene.centres_ned_m, scene.radius_m
    m = c.shape[0]
    n_slots = 0  # loops, not np.flatnonzero(root == r): numba compiles those two for every signature
    for i in range(root.shape[0]):
        if root[i] == r:
            n_slots += 1
    bearing = np.empty(n_slots * m)
    half = np.empty(n_slots * m)
    near = False
    k = 0  # the slot's place among root r's members
    for i in range(root.shape[0]):
        if root[i] != r:
            continue
        for j in range(m):
            r0 = c[j, 0] - (x[r, 0] + offsets[i, 0])
            r1 = c[j, 1] - (x[r, 1] + offsets[i, 1])
            r2 = c[j, 2] - (x[r, 2] + offsets[i, 2])
            near = near or norm3(r0, r1, r2) < fg.obstacle_trigger_m
            bearing[k * m + j], half[k * m + j] = collision_cone(r0, r1, r2, rad[j] + fg.rigid_margin_m)
        k += 1
    return bearing, half, near


@kernel
def rigid_plan(
    inp: FormationInputs,
    scene: FormationScene,
    chi: np.ndarray,
    offsets: np.ndarray,
    fg: FormationGains,
    lg: LOSGains,
    fout: np.ndarray,
    bout: np.ndarray,
) -> None:
    """The ``"rigid"`` leaders' plan: steer so that every slot clears every obstacle (collision cones).

    A root near an obstacle whose LOS course lies inside the union of its slots'
    cones is commanded the nearer edge, through the LOS law's own course loop
    ``K_N (chi_cmd - chi)`` clipped at the bank-limited turn rate.
    """
    x = inp.x
    for r in range(x.shape[0]):
        if scene.tree.root[r] != r:
            continue
        bearing, half, near = _formation_blocked(x, r, offsets, scene, fg)
        if not near:
            continue
        chi_cmd, blocked = clear_course_kernel(chi[r] + inp.los_scalars[CHI_ERR, r], bearing, half)
        if not blocked:
            continue
        lim = G0_M_S2 * math.tan(lg.max_bank_rad) / max(x[r, 3], lg.min_speed_m_s)
        want = clip(lg.k_n_1_s * wrap_pi(chi_cmd - chi[r]), -lim, lim)
        fout[F_D_OBS, r] = want - inp.los_scalars[PSI_DOT, r]
        bout[B_OBSTACLE, r] = True


@kernel
def _blocked_kernel(s: np.ndarray, o: np.ndarray, clearance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bearing = np.empty((s.shape[0], o.shape[0]))
    half = np.empty((s.shape[0], o.shape[0]))
    for k in range(s.shape[0]):
        for j in range(o.shape[0]):
            bearing[k, j], half[k, j] = collision_cone(
                o[j, 0] - s[k, 0], o[j, 1] - s[k, 1], o[j, 2] - s[k, 2], clearance[j]
            )
    return bearing, half


def blocked_courses(
    start_ned_m: ArrayLike, obstacles_ned_m: ArrayLike, clearance_m: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Collision cones (:func:`collision_cone`): the courses that pass an obstacle too close.

    Parameters
    ----------
    start_ned_m : (K, 3) points (m, NED)
    obstacles_ned_m : (M, 3) obstacle centres (m, NED)
    clearance_m : scalar or (M,) required clearance from each centre (m)

    Returns
    -------
    bearing_rad : (K, M) bearing of each obstacle from each point (rad, from north)
    half_angle_rad : (K, M) half-angle of the cone (rad); < 0: nothing blocked (more
        than the clearance above or below)
    """
    s = np.ascontiguousarray(np.asarray(start_ned_m, dtype=np.float64).reshape(-1, 3))
    o = np.ascontiguousarray(np.asarray(obstacles_ned_m, dtype=np.float64).reshape(-1, 3))
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(clearance_m, dtype=np.float64), (o.shape[0],)))
    return _blocked_kernel(s, o, r)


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
    bearing = np.ascontiguousarray(np.asarray(bearing_rad, dtype=np.float64).ravel())
    half = np.ascontiguousarray(np.asarray(half_angle_rad, dtype=np.float64).ravel())
    chi, blocked = clear_course_kernel(float(chi_desired_rad), bearing, half)
    return float(chi), bool(blocked)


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
    return np.linalg.norm(rel - along[..., None] * u[:, None, :], axis=2)
