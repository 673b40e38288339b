"""The formation laws of one tick for all members, in one kernel (:func:`formation_kernel`).

The swarm rules of :mod:`~uav_jsbsim.guidance.swarm` (repulsion on either
channel, attraction, alignment), the obstacle laws of
:mod:`~uav_jsbsim.guidance.avoidance` (the log law of eq. 9 in the four
modes, the ``"rigid"`` collision cones), the leader/follower slot keeping of
:mod:`~uav_jsbsim.guidance.slots`, then the sum of the increments, the clips and
the final body rates (the coordinated turn of :mod:`~uav_jsbsim.guidance.los`,
or the paper's pure form). The rules and their order are described in
:mod:`uav_jsbsim.guidance.pipeline`; :func:`~uav_jsbsim.guidance.pipeline.formation_commands`
and the fused evaluation call this kernel.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.guidance.avoidance import obstacle_turns, rigid_plan
from uav_jsbsim.guidance.formation_types import (
    AV_RIGID,
    B_ALIGNMENT,
    B_ATTRACTION,
    B_OBS_VIOLATION,
    B_OBSTACLE,
    B_REPULSION,
    B_SEP_VIOLATION,
    B_SLOT,
    F_AIRSPEED,
    F_D_AIRSPEED,
    F_D_GAMMA,
    F_D_OBS,
    F_D_PSI,
    F_E_ALONG,
    F_E_CROSS,
    F_E_DOWN,
    F_GAMMA_DOT,
    F_NN_DIST,
    F_OBS_CLEAR,
    F_OBS_MARGIN,
    F_PHI_CMD,
    F_PSI_DOT,
    F_SLOT_ERR,
    F_SLOT_X,
    I_ACTIVE,
    I_NN_INDEX,
    I_OBS_INDEX,
    LAW_ALIGNMENT,
    LAW_ATTRACTION,
    LAW_OBSTACLE,
    LAW_REPULSION,
    LAW_SLOT,
    N_FLOAT_ROWS,
    FormationGains,
    FormationInputs,
    FormationScene,
)
from uav_jsbsim.guidance.los import (
    AIRSPEED,
    GAMMA_DOT,
    PSI_DOT,
    RATES,
    LOSGains,
    coordinated_rates,
    flight_path_rad,
)
from uav_jsbsim.guidance.slots import formation_offsets, slot_error, slot_offset_ned
from uav_jsbsim.guidance.swarm import (
    alignment_rate,
    attraction_rate,
    log_law_scalar,
    repulsion_airspeed,
    side_of,
)
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip, norm3

__all__ = ["formation_kernel"]


@kernel
def _neighbours(x: np.ndarray, fout: np.ndarray, iout: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairwise distances (N, N; inf on the diagonal) and each member's nearest one (ties: lower index).

    Writes the nearest distance (inf when N = 1) and index (-1) and returns its
    relative position (N, 3) (zeros when N = 1).
    """
    n = x.shape[0]
    dist = np.empty((n, n))
    rel = np.zeros((n, 3))
    for i in range(n):
        dist[i, i] = math.inf
        for j in range(i + 1, n):
            dist[i, j] = norm3(x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2])
            dist[j, i] = dist[i, j]
    for i in range(n):
        k = -1
        for j in range(n):
            if j != i and (k < 0 or dist[i, j] < dist[i, k]):
                k = j
        iout[I_NN_INDEX, i] = k
        fout[F_NN_DIST, i] = math.inf if k < 0 else dist[i, k]
        if k >= 0:
            for c in range(3):
                rel[i, c] = x[k, c] - x[i, c]
    return dist, rel


@kernel
def _repulsion(
    inp: FormationInputs, rel: np.ndarray, iout: np.ndarray, fg: FormationGains, out: tuple
) -> None:
    """Eq. (9) from the nearest member inside d0, on the airspeed reference or the course rate."""
    fout, bout, d_v = out
    v = inp.v_track_ned_m_s
    for i in range(inp.x.shape[0]):
        d = fout[F_NN_DIST, i]
        bout[B_REPULSION, i] = d < fg.d0_m
        if not d < fg.d0_m:
            continue
        if fg.yaw_rate_repulsion:  # turn away from it
            delta = log_law_scalar(d, fg.d0_m, fg.k_rep_rad_s, fg.max_repulsion_rad_s)
            fout[F_D_PSI, i] += side_of(v[i, 0], v[i, 1], rel[i, 0], rel[i, 1]) * delta
        else:  # slow down behind it, speed up ahead of it
            delta = log_law_scalar(d, fg.d0_m, fg.k_th_m_s, fg.max_repulsion_m_s)
            ahead = rel[i, 0] * v[i, 0] + rel[i, 1] * v[i, 1] + rel[i, 2] * v[i, 2]
            d_v[i] += repulsion_airspeed(delta, ahead, i < iout[I_NN_INDEX, i])


@kernel
def _attraction_alignment(
    dist: np.ndarray, rel: np.ndarray, chi: np.ndarray, exempt: np.ndarray, fg: FormationGains, out: tuple
) -> None:
    """Attraction to the nearest member beyond d_max, alignment with the neighbours (not for leaders)."""
    fout, bout, _ = out
    n = chi.shape[0]
    for i in range(n):
        d = fout[F_NN_DIST, i]
        if fg.enable_attraction:
            active = (not exempt[i]) and d > fg.d_max_m and math.isfinite(d)
            bout[B_ATTRACTION, i] = active
            if active:
                fout[F_D_PSI, i] += attraction_rate(rel[i, 0], rel[i, 1], chi[i], fg.k_attract_1_s)
        if fg.enable_alignment and n >= 2:
            s_sum, c_sum, near = 0.0, 0.0, False
            for j in range(n):
                if dist[i, j] < fg.align_radius_m:
                    s_sum += math.sin(chi[j])
                    c_sum += math.cos(chi[j])
                    near = True
            active = (not exempt[i]) and near
            bout[B_ALIGNMENT, i] = active
            if active:
                fout[F_D_PSI, i] += alignment_rate(s_sum, c_sum, chi[i], fg.k_align_1_s)


@kernel
def _obstacle_laws(
    inp: FormationInputs,
    scene: FormationScene,
    chi: np.ndarray,
    axis: np.ndarray,
    fg: FormationGains,
    lg: LOSGains,
    out: tuple,
    iout: np.ndarray,
) -> None:
    """Nearest obstacle, clearance and margin of every member, then the avoidance mode's turns."""
    fout, bout, _ = out
    x, c = inp.x, scene.centres_ned_m
    n, m = x.shape[0], c.shape[0]
    dist = np.empty((n, m))
    for i in range(n):
        k = 0
        for j in range(m):
            dist[i, j] = norm3(c[j, 0] - x[i, 0], c[j, 1] - x[i, 1], c[j, 2] - x[i, 2])
            if dist[i, j] < dist[i, k]:
                k = j
        iout[I_OBS_INDEX, i] = k
        fout[F_OBS_CLEAR, i] = dist[i, k]
        fout[F_OBS_MARGIN, i] = dist[i, k] - scene.radius_m[k]
        bout[B_OBS_VIOLATION, i] = fout[F_OBS_MARGIN, i] < 0.0
    if not fg.enable_obstacles:
        return
    obstacle_turns(dist, inp, scene, fg, fout, bout)
    if fg.avoiders == AV_RIGID:
        offsets = formation_offsets(scene.slots_m, scene.tree, axis, fg.heading_frame)
        rigid_plan(inp, scene, chi, offsets, fg, lg, fout, bout)
    for i in range(n):
        fout[F_D_PSI, i] += fout[F_D_OBS, i]


@kernel
def _slot_laws(
    inp: FormationInputs,
    scene: FormationScene,
    axis: np.ndarray,
    fg: FormationGains,
    fout: np.ndarray,
    base_v: np.ndarray,
    d_v: np.ndarray,
) -> None:
    """Slot keeping: the slot on the own leader, its error along/across the leader's axis, the corrections.

    Along-track: airspeed ``V_leader + k_along e_along``; with ``"rate"`` the cross and
    vertical errors add ``k_cross e_cross`` to the course rate, ``-k_vert e_down`` to the flight path.
    """
    x, slots, tree = inp.x, scene.slots_m, scene.tree
    for i in range(x.shape[0]):
        if not tree.follower[i]:
            continue
        ld = tree.leader[i]
        d = slot_offset_ned(slots[i, 0], slots[i, 1], slots[i, 2], axis[ld], fg.heading_frame)
        for c in range(3):
            fout[F_SLOT_X + c, i] = x[ld, c] + d[c]
        e0, e1, e2 = (
            fout[F_SLOT_X, i] - x[i, 0],
            fout[F_SLOT_X + 1, i] - x[i, 1],
            fout[F_SLOT_X + 2, i] - x[i, 2],
        )
        e_along, e_cross = slot_error(e0, e1, axis[ld])
        fout[F_E_ALONG, i], fout[F_E_CROSS, i], fout[F_E_DOWN, i] = e_along, e_cross, e2
        fout[F_SLOT_ERR, i] = norm3(e_along, e_cross, e2)
        if fg.follow_leader_speed:
            base_v[i] = x[ld, 3]
        d_v[i] += clip(fg.k_along_1_s * e_along, -fg.max_along_m_s, fg.max_along_m_s)
        if fg.rate_correction:
            fout[F_D_PSI, i] += clip(fg.k_cross_rad_s_m * e_cross, -fg.max_cross_rad_s, fg.max_cross_rad_s)
            fout[F_D_GAMMA, i] += clip(-fg.k_vert_rad_s_m * e2, -fg.max_cross_rad_s, fg.max_cross_rad_s)


@kernel
def _combine(
    inp: FormationInputs,
    tree_follower: np.ndarray,
    fg: FormationGains,
    lg: LOSGains,
    out: tuple,
    iout: np.ndarray,
    base_v: np.ndarray,
) -> np.ndarray:
    """Airspeed reference (clipped), course/flight-path rates with the increments, body rates, flags."""
    fout, bout, d_v = out
    x, los_s = inp.x, inp.los_scalars
    n = x.shape[0]
    rates = np.empty((n, 3))
    for i in range(n):
        air = clip(base_v[i] + d_v[i], fg.airspeed_min_m_s, fg.airspeed_max_m_s)
        fout[F_AIRSPEED, i] = air
        fout[F_D_AIRSPEED, i] = air - los_s[AIRSPEED, i]
        fout[F_PSI_DOT, i] = los_s[PSI_DOT, i] + fout[F_D_PSI, i]
        fout[F_GAMMA_DOT, i] = los_s[GAMMA_DOT, i] + fout[F_D_GAMMA, i]
        if lg.coordinated:
            va = inp.v_air_ned_m_s
            gamma = flight_path_rad(va[i, 0], va[i, 1], va[i, 2])
            p, q, r, phi_c = coordinated_rates(
                x[i, 3], x[i, 6], x[i, 7], gamma, fout[F_PSI_DOT, i], fout[F_GAMMA_DOT, i], lg
            )
        else:  # the paper's pure form: the increments on the body rates q and r
            los_r = inp.los_vectors[RATES]
            p = clip(los_r[i, 0], -lg.limit_p_rad_s, lg.limit_p_rad_s)
            q = clip(los_r[i, 1] + fout[F_D_GAMMA, i], -lg.limit_q_rad_s, lg.limit_q_rad_s)
            r = clip(los_r[i, 2] + fout[F_D_PSI, i], -lg.limit_r_rad_s, lg.limit_r_rad_s)
            phi_c = math.nan
        rates[i, 0], rates[i, 1], rates[i, 2] = p, q, r
        fout[F_PHI_CMD, i] = phi_c
        bout[B_SLOT, i] = tree_follower[i]
        bout[B_SEP_VIOLATION, i] = fout[F_NN_DIST, i] < fg.min_separation_m
        iout[I_ACTIVE, i] = (
            LAW_REPULSION * bout[B_REPULSION, i]
            + LAW_ATTRACTION * bout[B_ATTRACTION, i]
            + LAW_ALIGNMENT * bout[B_ALIGNMENT, i]
            + LAW_OBSTACLE * bout[B_OBSTACLE, i]
            + LAW_SLOT * bout[B_SLOT, i]
        )
    return rates


@kernel
def formation_kernel(
    inp: FormationInputs, scene: FormationScene, fg: FormationGains, lg: LOSGains
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All formation laws of one tick: float rows (18, N), int rows (3, N), flag rows (7, N), rates (N, 3).

    Rows named by ``F_*``, ``I_*``, ``B_*`` of :mod:`~uav_jsbsim.guidance.formation_types`.
    """
    x, v = inp.x, inp.v_track_ned_m_s
    n = x.shape[0]
    fout = np.full((N_FLOAT_ROWS, n), math.nan)
    iout = np.full((3, n), -1, dtype=np.int64)
    bout = np.zeros((7, n), dtype=np.bool_)
    d_v = np.zeros(n)
    base_v = inp.los_scalars[AIRSPEED].copy()
    chi = np.empty(n)
    axis = np.empty(n)  # the slots' forward axes: the yaw angle in still air, the ground course in wind
    for i in range(n):
        chi[i] = math.atan2(v[i, 1], v[i, 0])
        axis[i] = chi[i] if inp.ground else x[i, 8]
        fout[F_D_PSI, i] = 0.0
        fout[F_D_GAMMA, i] = 0.0
        fout[F_D_OBS, i] = 0.0
    out = (fout, bout, d_v)
    dist, rel = _neighbours(x, fout, iout)
    if fg.enable_repulsion:
        _repulsion(inp, rel, iout, fg, out)
    _attraction_alignment(dist, rel, chi, scene.tree.exempt, fg, out)
    if scene.centres_ned_m.shape[0] > 0:
        _obstacle_laws(inp, scene, chi, axis, fg, lg, out, iout)
    _slot_laws(inp, scene, axis, fg, fout, base_v, d_v)
    rates = _combine(inp, scene.tree.follower, fg, lg, out, iout, base_v)
    return fout, iout, bout, rates
