"""Compiled kernel of :func:`~uav_jsbsim.guidance.pipeline.formation_commands` (numba, optional).

One kernel runs the whole law stack of one tick member by member: the swarm
rules of :mod:`~uav_jsbsim.guidance.swarm` (nearest neighbours, repulsion on
either channel, attraction, alignment), the fixed-obstacle geometry and the
four avoidance modes of :mod:`~uav_jsbsim.guidance.avoidance` (the log law of
the paper's eq. (9), the formation's common side, the ``"rigid"`` collision
cones and clear course), the leader/follower slot keeping of
:mod:`~uav_jsbsim.guidance.slots` (both slot frames, chains), the combination,
the clips and the diagnostics. The final body-rate step of the coordinated form
(:func:`~uav_jsbsim.guidance.los.coordinated_body_rates`) stays a call from the
wrapper; the pure form's clip is in the kernel.

The numpy functions are the reference: the kernel performs the same
floating-point operations in the same order, including the orders numpy picks
for its reductions on this library stack (the 3-term ``einsum`` dot products
sum ``(p0 + p2) + p1``, ``ndarray.sum`` is numpy's pairwise sum, and the
alignment's ``near @ sin(chi)`` is OpenBLAS's ``dgemv_t`` with its 4-lane
blocking), so on the reference machine the results are bit-identical; elsewhere
they agree to :data:`uav_jsbsim._jit.RTOL` (``tests/test_jit_formation.py``).

:func:`formation_commands_jit` returns None for a call it does not cover (the
caller then runs the numpy code): more than :data:`MAX_MEMBERS` members,
LOS fields that are not (N,) vectors, a pure-form LOS command without rates,
followers without slot offsets, a leader tree of another size or with non-bool
masks.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim._jit import kernel

# cyclic (pipeline imports this module): only its attributes are read, at call time
from uav_jsbsim.guidance import pipeline as _pipeline
from uav_jsbsim.guidance.los import LOSCommand, LOSParams, coordinated_body_rates
from uav_jsbsim.guidance.slots import LeaderTree, check_slots
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.state import as_members, velocity_ned_m_s

if TYPE_CHECKING:
    from uav_jsbsim.guidance.pipeline import FormationOutput, FormationParams

__all__ = ["MAX_MEMBERS", "formation_commands_jit"]

#: largest N the kernel takes: OpenBLAS's dgemv blocks the alignment sums by 2048 columns beyond it
MAX_MEMBERS = 2048

# --- option codes (the string choices of FormationParams) -----------------------------------------
CHANNEL = {"throttle": 0, "yaw_rate": 1}
AVOIDERS = {"all": 0, "leader": 1, "formation": 2, "rigid": 3}
FRAMES = {"ned": 0, "heading": 1}
CORRECTIONS = {"rate": 0, "waypoint": 1}
_AV_LEADER, _AV_FORMATION, _AV_RIGID = 1, 2, 3

# --- layout of the float parameters -----------------------------------------------------------------
(
    _D0, _D_MAX, _MIN_SEP, _K_TH, _MAX_REP_M_S, _K_REP, _MAX_REP_RAD_S, _K_ATT, _K_ALI, _ALIGN_R,
    _OBS_TRIG, _K_OBS, _MAX_OBS, _FOL_TRIG, _RIGID_MARGIN, _K_ALONG, _MAX_ALONG, _K_CROSS, _K_VERT,
    _MAX_CROSS, _V_MIN, _V_MAX, _MIN_SPEED, _G_TAN, _K_N, _LIM_P, _LIM_Q, _LIM_R, _N_FPAR,
) = range(29)  # fmt: skip
# --- layout of the int parameters -------------------------------------------------------------------
(
    _CHANNEL, _EN_REP, _EN_ATT, _EN_ALI, _EN_OBS, _AVOID, _FRAME, _CORR, _FOLLOW_SPEED, _COORD, _N_IPAR,
) = range(11)  # fmt: skip

# --- rows of the kernel's float output (N columns each) ---------------------------------------------
(
    _AIRSPEED, _PSI_DOT, _GAMMA_DOT, _NN_DIST, _OBS_CLEAR, _OBS_MARGIN, _D_PSI, _D_GAMMA, _D_OBS,
    _SLOT_X, _SLOT_Y, _SLOT_Z, _E_ALONG, _E_CROSS, _E_DOWN, _SLOT_ERR, _D_AIRSPEED, _N_FOUT,
) = range(18)  # fmt: skip
# rows of the int output: nn_index, obstacle_index, active_laws; of the bool output: the laws, violations
_NN_INDEX, _OBS_INDEX, _ACTIVE = range(3)
_LAW_REP, _LAW_ATT, _LAW_ALI, _LAW_OBS, _LAW_SLOT, _SEP_VIOL, _OBS_VIOL = range(7)

_PI = math.pi
_TWO_PI = 2.0 * math.pi  # numpy's 2.0 * np.pi
_HALF_PI = math.pi / 2


# =====================================================================================================
# scalar helpers: numpy's element-wise semantics
# =====================================================================================================


@kernel
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` (the ufunc): ``min(max(x, lo), hi)``, NaN in x propagates."""
    y = x if (x != x or x > lo) else lo
    return y if (y != y or y < hi) else hi


@kernel
def _maximum(a: float, b: float) -> float:
    """``np.maximum``: NaN propagates from either argument."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@kernel
def _wrap_pi(a: float) -> float:
    """:func:`uav_jsbsim.angles.wrap_pi` of one angle (rad): ``(-pi, pi]``, NaN for non-finite input."""
    if a > -_PI and a <= _PI:
        return a
    w = _PI - (_PI - a) % _TWO_PI  # float % is np.mod (sign of the divisor)
    if w <= -_PI:
        w = _PI
    return w


@kernel
def _log_law(d: float, d0: float, gain: float, max_abs: float) -> float:
    """:func:`uav_jsbsim.guidance.swarm.log_law` (eq. 9) of one distance (m)."""
    raw = 0.0
    if math.isfinite(d) and d < d0:
        raw = gain * math.log(_maximum(d, 0.0) / d0)
    return _clip(raw, -max_abs, max_abs)


@kernel
def _side(vx: float, vy: float, rx: float, ry: float) -> float:
    """:func:`uav_jsbsim.guidance.swarm.side_toward`: +1 if ``r`` is right of ``v``, else -1."""
    cz = vx * ry - vy * rx
    scale = math.hypot(vx, vy) * math.hypot(rx, ry)
    return 1.0 if cz > 1e-9 * scale else -1.0


@kernel
def _pairwise_block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` for n <= 128 (one block: 8 accumulators)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@kernel
def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` (what ``ndarray.sum`` runs along a contiguous row).

    Beyond 128 terms numpy splits at ``n2 = n // 2 - (n // 2) % 8`` and adds the
    two halves' sums; the recursion is unrolled onto an explicit stack (numba's
    on-disk cache does not take recursive functions).
    """
    if n <= 128:
        return _pairwise_block(a, lo, n)
    # frames (lo, n, stage, left sum); stage 1: waiting for the left half, 2: for the right half
    st_lo = np.empty(64, dtype=np.int64)
    st_n = np.empty(64, dtype=np.int64)
    st_stage = np.zeros(64, dtype=np.int64)
    st_left = np.zeros(64)
    top = 0
    st_lo[0] = lo
    st_n[0] = n
    while True:
        c_lo = st_lo[top]
        c_n = st_n[top]
        if c_n > 128:  # descend into the left half
            h = c_n // 2
            h -= h % 8
            st_stage[top] = 1
            top += 1
            st_lo[top] = c_lo
            st_n[top] = h
            st_stage[top] = 0
            continue
        val = _pairwise_block(a, c_lo, c_n)
        while True:  # deliver val to the parents
            top -= 1
            if top < 0:
                return val
            if st_stage[top] == 1:  # left half done: go right
                st_left[top] = val
                st_stage[top] = 2
                h = st_n[top] // 2
                h -= h % 8
                p_lo = st_lo[top]
                p_n = st_n[top]
                top += 1
                st_lo[top] = p_lo + h
                st_n[top] = p_n - h
                st_stage[top] = 0
                break
            val = st_left[top] + val  # both halves done


@kernel
def _argmin(a: np.ndarray, lo: int, n: int) -> int:
    """``np.argmin`` of ``a[lo:lo + n]``: the first minimum; the first NaN if there is one."""
    best = a[lo]
    idx = 0
    if best != best:
        return 0
    for j in range(1, n):
        v = a[lo + j]
        if not (v >= best):
            best = v
            idx = j
            if v != v:
                break
    return idx


@kernel
def _gemv_rows(dist: np.ndarray, i: int, radius: float, u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Row i of ``(dist < radius) @ u`` and of ``... @ v``, summed as OpenBLAS's Haswell ``dgemv_t`` does.

    numpy hands the (N, N) matrix-vector product to ``cblas_dgemv`` (N <= 2048
    here): the first ``N - N % 4`` terms go through 4-lane kernels (lanes k mod
    4 summed in order, then ``(l0 + l2) + (l1 + l3)``; rows ``4 (N // 4)`` and
    ``4 (N // 4) + 1`` of an ``N % 4 >= 2`` remainder through a 2-lane kernel,
    ``l_even + l_odd``), the last ``N % 4`` terms are added in order. The
    products are exact (0 or 1 times the value; 0 * NaN stays NaN), so the
    kernels' fused multiply-adds round as a plain sum.
    """
    n = u.shape[0]
    m3 = n & 3
    m2 = n - m3
    yu = 0.0
    yv = 0.0
    if m2 > 0:
        n1 = n >> 2
        if (n & 2) != 0 and 4 * n1 <= i < 4 * n1 + 2:
            u0 = u1 = v0 = v1 = 0.0
            for k in range(0, m2, 2):
                a0 = 1.0 if dist[i, k] < radius else 0.0
                a1 = 1.0 if dist[i, k + 1] < radius else 0.0
                u0 += a0 * u[k]
                u1 += a1 * u[k + 1]
                v0 += a0 * v[k]
                v1 += a1 * v[k + 1]
            yu += u0 + u1
            yv += v0 + v1
        else:
            u0 = u1 = u2 = u3 = v0 = v1 = v2 = v3 = 0.0
            for k in range(0, m2, 4):
                a0 = 1.0 if dist[i, k] < radius else 0.0
                a1 = 1.0 if dist[i, k + 1] < radius else 0.0
                a2 = 1.0 if dist[i, k + 2] < radius else 0.0
                a3 = 1.0 if dist[i, k + 3] < radius else 0.0
                u0 += a0 * u[k]
                u1 += a1 * u[k + 1]
                u2 += a2 * u[k + 2]
                u3 += a3 * u[k + 3]
                v0 += a0 * v[k]
                v1 += a1 * v[k + 1]
                v2 += a2 * v[k + 2]
                v3 += a3 * v[k + 3]
            yu += (u0 + u2) + (u1 + u3)
            yv += (v0 + v2) + (v1 + v3)
    if m3 > 0:
        a = 1.0 if dist[i, m2] < radius else 0.0
        tu = a * u[m2]
        tv = a * v[m2]
        for k in range(m2 + 1, n):
            a = 1.0 if dist[i, k] < radius else 0.0
            tu = tu + a * u[k]
            tv = tv + a * v[k]
        yu += tu
        yv += tv
    return yu, yv


@kernel
def _clear_course(
    chi_desired: float,
    bearing: np.ndarray,
    half: np.ndarray,
    n_cones: int,
    lo_k: np.ndarray,
    hi_k: np.ndarray,
) -> tuple[float, bool]:
    """:func:`~uav_jsbsim.guidance.avoidance.clear_course` of cones 0..n_cones-1 (lo_k, hi_k scratch)."""
    nk = 0
    inside_any = False
    lo = 0.0
    hi = 0.0
    for q in range(n_cones):
        if half[q] >= 0:
            centre = _wrap_pi(bearing[q] - chi_desired)
            a = centre - half[q]
            b = centre + half[q]
            lo_k[nk] = a
            hi_k[nk] = b
            nk += 1
            if a < 0 and b > 0:
                if not inside_any or a < lo:
                    lo = a
                if not inside_any or b > hi:
                    hi = b
                inside_any = True
    if not inside_any:
        return chi_desired, False
    # grow the union through overlapping cones (also those that wrap around the back)
    for _ in range(nk):
        grown = False
        for s in range(3):
            shift = 0.0 if s == 0 else (_TWO_PI if s == 1 else -_TWO_PI)
            found_hi = False
            found_lo = False
            new_hi = hi
            new_lo = lo
            for q in range(nk):
                a = lo_k[q] + shift
                b = hi_k[q] + shift
                if a <= hi and b > hi and (not found_hi or b > new_hi):
                    new_hi = b
                    found_hi = True
                if b >= lo and a < lo and (not found_lo or a < new_lo):
                    new_lo = a
                    found_lo = True
            if found_hi:
                hi = new_hi
                grown = True
            if found_lo:
                lo = new_lo
                grown = True
        if not grown:
            break
    if hi - lo >= _TWO_PI:
        # np.argmax(np.where(keep, half, -inf)): the first largest
        widest = 0
        best = half[0] if half[0] >= 0 else -math.inf
        for q in range(1, n_cones):
            v = half[q] if half[q] >= 0 else -math.inf
            if v > best:
                best = v
                widest = q
        return _wrap_pi(bearing[widest] + _PI), True
    edge = hi if hi <= -lo else lo
    return _wrap_pi(chi_desired + edge), True


# =====================================================================================================
# the kernel
# =====================================================================================================


@kernel
def _formation_kernel(
    x: np.ndarray,
    v_ned: np.ndarray,
    use_ground: int,
    los_psi_dot: np.ndarray,
    los_gamma_dot: np.ndarray,
    los_chi_err: np.ndarray,
    los_airspeed: np.ndarray,
    los_rates: np.ndarray,
    slots: np.ndarray,
    has_slots: int,
    centres: np.ndarray,
    radius: np.ndarray,
    leader: np.ndarray,
    follower: np.ndarray,
    root: np.ndarray,
    exempt: np.ndarray,
    depth_order: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All laws of one tick for the N members (the numpy pipeline's operations, in its order).

    Parameters
    ----------
    x : (N, 12) states; v_ned : (N, 3) velocity the laws use (m/s, NED; ground or air)
    use_ground : 1: the slots' forward axes are the ground courses, 0: the yaw angles
    los_* : the LOS command's (N,) course-rate, flight-path-rate (rad/s), course-error (rad)
        and airspeed (m/s) vectors; los_rates (N, 3) its body rates (pure form only)
    slots : (N, 3) slot offsets (m; zeros when has_slots is 0)
    centres : (M, 3) obstacle centres (m, NED), M = 0 without obstacles; radius : (M,) (m)
    leader, follower, root, exempt : the LeaderTree's arrays; depth_order : argsort of its depth
    fpar, ipar : the parameters (layouts ``_D0 ...`` and ``_CHANNEL ...`` of this module)

    Returns
    -------
    fout : (_N_FOUT, N) float rows; iout : (3, N) int rows; bout : (7, N) bool rows;
    rates : (N, 3) body rates of the pure form (zeros in the coordinated form)
    """
    n = x.shape[0]
    m = centres.shape[0]
    fout = np.empty((_N_FOUT, n))
    iout = np.empty((3, n), dtype=np.int64)
    bout = np.zeros((7, n), dtype=np.bool_)
    rates = np.zeros((n, 3))

    chi = np.empty(n)
    axis = np.empty(n)
    for i in range(n):
        chi[i] = math.atan2(v_ned[i, 1], v_ned[i, 0])
        axis[i] = chi[i] if use_ground != 0 else x[i, 8]
    d_psi = fout[_D_PSI]
    d_gamma = fout[_D_GAMMA]
    d_obs = fout[_D_OBS]
    d_v = np.zeros(n)
    base_v = np.empty(n)
    for i in range(n):
        d_psi[i] = 0.0
        d_gamma[i] = 0.0
        d_obs[i] = 0.0
        base_v[i] = los_airspeed[i]

    # --- nearest neighbours (swarm.nearest_neighbours) ----------------------------------------------
    dist = np.empty((n, n))
    for i in range(n):
        dist[i, i] = math.inf
        for j in range(i + 1, n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            dist[i, j] = d
            dist[j, i] = d  # (p_j - p_i) squares to the same bits
    nn_index = iout[_NN_INDEX]
    nn_dist = fout[_NN_DIST]
    rel = np.zeros((n, 3))
    for i in range(n):
        if n > 1:
            k = _argmin(dist[i], 0, n)
            nn_index[i] = k
            nn_dist[i] = dist[i, k]
            for c in range(3):
                rel[i, c] = x[k, c] - x[i, c]
        else:
            nn_index[i] = -1
            nn_dist[i] = math.inf

    # --- swarm rules ----------------------------------------------------------------------------------
    if ipar[_EN_REP] != 0:
        d0 = fpar[_D0]
        for i in range(n):
            active = nn_dist[i] < d0
            bout[_LAW_REP, i] = active
            if ipar[_CHANNEL] == 0:  # throttle: slow down behind the nearest member, speed up ahead
                val = 0.0
                if active:
                    delta = _log_law(nn_dist[i], d0, fpar[_K_TH], fpar[_MAX_REP_M_S])
                    # einsum("ni,ni->n") of three terms: (p0 + p2) + p1
                    ahead = (rel[i, 0] * v_ned[i, 0] + rel[i, 2] * v_ned[i, 2]) + rel[i, 1] * v_ned[i, 1]
                    if ahead > 0:
                        sign = 1.0
                    elif ahead < 0:
                        sign = -1.0
                    else:  # exactly abeam: the lower index counts as in front
                        sign = -1.0 if i < nn_index[i] else 1.0
                    val = sign * delta
                d_v[i] += val
            else:
                val = 0.0
                if active:
                    delta = _log_law(nn_dist[i], d0, fpar[_K_REP], fpar[_MAX_REP_RAD_S])
                    val = _side(v_ned[i, 0], v_ned[i, 1], rel[i, 0], rel[i, 1]) * delta
                d_psi[i] += val
    if ipar[_EN_ATT] != 0:
        for i in range(n):
            d = nn_dist[i]
            active = (not exempt[i]) and d > fpar[_D_MAX] and math.isfinite(d)
            bout[_LAW_ATT, i] = active
            val = 0.0
            if active:
                val = fpar[_K_ATT] * _wrap_pi(math.atan2(rel[i, 1], rel[i, 0]) - chi[i])
            d_psi[i] += val
    if ipar[_EN_ALI] != 0:
        if n >= 2:
            s_chi = np.empty(n)
            c_chi = np.empty(n)
            for i in range(n):
                s_chi[i] = math.sin(chi[i])
                c_chi[i] = math.cos(chi[i])
            radius_a = fpar[_ALIGN_R]
            for i in range(n):
                near = False
                for j in range(n):
                    if dist[i, j] < radius_a:
                        near = True
                        break
                active = (not exempt[i]) and near
                bout[_LAW_ALI, i] = active
                val = 0.0
                if active:
                    s_sum, c_sum = _gemv_rows(dist, i, radius_a, s_chi, c_chi)
                    mean_chi = math.atan2(s_sum, c_sum)
                    val = fpar[_K_ALI] * _wrap_pi(mean_chi - chi[i])
                d_psi[i] += val
        else:
            for i in range(n):
                d_psi[i] += 0.0

    # --- fixed obstacles (avoidance.obstacle_geometry and the AVOIDANCE_MODES) -----------------------
    obs_clear = fout[_OBS_CLEAR]
    obs_margin = fout[_OBS_MARGIN]
    obs_index = iout[_OBS_INDEX]
    for i in range(n):
        obs_clear[i] = math.nan
        obs_margin[i] = math.nan
        obs_index[i] = -1
    if m > 0:
        orel = np.empty((n, m, 3))
        odist = np.empty((n, m))
        for i in range(n):
            for j in range(m):
                r0 = centres[j, 0] - x[i, 0]
                r1 = centres[j, 1] - x[i, 1]
                r2 = centres[j, 2] - x[i, 2]
                orel[i, j, 0] = r0
                orel[i, j, 1] = r1
                orel[i, j, 2] = r2
                odist[i, j] = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            k = _argmin(odist[i], 0, m)
            obs_index[i] = k
            obs_clear[i] = odist[i, k]
            obs_margin[i] = odist[i, k] - radius[k]
            bout[_OBS_VIOL, i] = obs_margin[i] < 0
        if ipar[_EN_OBS] != 0:
            mode = ipar[_AVOID]
            k_obs = fpar[_K_OBS]
            max_obs = fpar[_MAX_OBS]
            terms = np.empty(m)
            # log-law turns (avoidance._log_law_turns): per-member or per-obstacle trigger, own or root side
            for i in range(n):
                s_row = root[i] if mode == _AV_FORMATION else i
                if mode == _AV_LEADER:
                    trig_i = fpar[_OBS_TRIG] if root[i] == i else fpar[_FOL_TRIG]
                else:
                    trig_i = fpar[_OBS_TRIG]
                active = False
                for j in range(m):
                    trig = radius[j] if mode == _AV_RIGID else trig_i
                    delta = _log_law(odist[i, j], trig, k_obs, max_obs)
                    side = _side(v_ned[s_row, 0], v_ned[s_row, 1], orel[s_row, j, 0], orel[s_row, j, 1])
                    terms[j] = side * delta
                    if odist[i, j] < trig:
                        active = True
                val = _clip(0.0 + _pairwise_sum(terms, 0, m), -max_obs, max_obs)
                if mode == _AV_RIGID and root[i] == i:
                    # rigid: followers only a safety net inside the safety radius; leaders plan below
                    val = 0.0
                    active = False
                d_obs[i] = val
                bout[_LAW_OBS, i] = active
            if mode == _AV_RIGID:
                _rigid_plan(
                    x, chi, axis, los_psi_dot, los_chi_err, slots, has_slots, centres, radius, leader,
                    follower, root, depth_order, fpar, ipar, d_obs, bout[_LAW_OBS],
                )  # fmt: skip
            for i in range(n):
                d_psi[i] += d_obs[i]

    # --- leader / follower slot keeping (slots.slots_on_leaders_ned_m, slots.slot_errors_m) ---------
    e_along = fout[_E_ALONG]
    e_cross = fout[_E_CROSS]
    e_down = fout[_E_DOWN]
    for i in range(n):
        fout[_SLOT_X, i] = math.nan
        fout[_SLOT_Y, i] = math.nan
        fout[_SLOT_Z, i] = math.nan
        e_along[i] = math.nan
        e_cross[i] = math.nan
        e_down[i] = math.nan
    heading = ipar[_FRAME] == 1
    max_cross = fpar[_MAX_CROSS]
    for i in range(n):
        if not follower[i]:
            continue
        ld = leader[i]
        c = math.cos(axis[ld])
        s = math.sin(axis[ld])
        o0 = slots[i, 0]
        o1 = slots[i, 1]
        o2 = slots[i, 2]
        if heading:  # off0 * [c, s, 0] + off1 * [-s, c, 0] + off2 * [0, 0, 1]
            off0 = (o0 * c + o1 * -s) + o2 * 0.0
            off1 = (o0 * s + o1 * c) + o2 * 0.0
            off2 = (o0 * 0.0 + o1 * 0.0) + o2 * 1.0
        else:
            off0 = o0
            off1 = o1
            off2 = o2
        sx = x[ld, 0] + off0
        sy = x[ld, 1] + off1
        sz = x[ld, 2] + off2
        fout[_SLOT_X, i] = sx
        fout[_SLOT_Y, i] = sy
        fout[_SLOT_Z, i] = sz
        e0 = sx - x[i, 0]
        e1 = sy - x[i, 1]
        e2 = sz - x[i, 2]
        # einsum with [c, s, 0] and [-s, c, 0]: (p0 + p2) + p1
        ea = (e0 * c + e2 * 0.0) + e1 * s
        ec = (e0 * -s + e2 * 0.0) + e1 * c
        e_along[i] = ea
        e_cross[i] = ec
        e_down[i] = e2
        if ipar[_FOLLOW_SPEED] != 0:
            base_v[i] = x[ld, 3]
        d_v[i] += _clip(fpar[_K_ALONG] * ea, -fpar[_MAX_ALONG], fpar[_MAX_ALONG])
        if ipar[_CORR] == 0:
            d_psi[i] += _clip(fpar[_K_CROSS] * ec, -max_cross, max_cross)
            d_gamma[i] += _clip(-fpar[_K_VERT] * e2, -max_cross, max_cross)

    # --- combine, diagnostics --------------------------------------------------------------------------
    for i in range(n):
        air = _clip(base_v[i] + d_v[i], fpar[_V_MIN], fpar[_V_MAX])
        fout[_AIRSPEED, i] = air
        fout[_PSI_DOT, i] = los_psi_dot[i] + d_psi[i]
        fout[_GAMMA_DOT, i] = los_gamma_dot[i] + d_gamma[i]
        if ipar[_COORD] == 0:  # the paper's pure form: increments on the body rates q and r
            rates[i, 0] = _clip(los_rates[i, 0] + 0.0, -fpar[_LIM_P], fpar[_LIM_P])
            rates[i, 1] = _clip(los_rates[i, 1] + d_gamma[i], -fpar[_LIM_Q], fpar[_LIM_Q])
            rates[i, 2] = _clip(los_rates[i, 2] + d_psi[i], -fpar[_LIM_R], fpar[_LIM_R])
        fout[_D_AIRSPEED, i] = air - los_airspeed[i]
        fout[_SLOT_ERR, i] = math.sqrt(
            e_along[i] * e_along[i] + e_cross[i] * e_cross[i] + e_down[i] * e_down[i]
        )
        bout[_LAW_SLOT, i] = follower[i]
        bout[_SEP_VIOL, i] = nn_dist[i] < fpar[_MIN_SEP]
        iout[_ACTIVE, i] = (
            int(bout[_LAW_REP, i]) * 1
            + int(bout[_LAW_ATT, i]) * 2
            + int(bout[_LAW_ALI, i]) * 4
            + int(bout[_LAW_OBS, i]) * 8
            + int(follower[i]) * 16
        )
    return fout, iout, bout, rates


@kernel
def _rigid_plan(
    x: np.ndarray,
    chi: np.ndarray,
    axis: np.ndarray,
    los_psi_dot: np.ndarray,
    los_chi_err: np.ndarray,
    slots: np.ndarray,
    has_slots: int,
    centres: np.ndarray,
    radius: np.ndarray,
    leader: np.ndarray,
    follower: np.ndarray,
    root: np.ndarray,
    depth_order: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
    d_obs: np.ndarray,
    law_obs: np.ndarray,
) -> None:
    """The leaders' plan of the ``"rigid"`` mode (avoidance._rigid): every slot clears every obstacle.

    Writes the leaders' course-rate increments into ``d_obs`` and their flags into ``law_obs``.
    """
    n = x.shape[0]
    m = centres.shape[0]
    # slots.formation_offsets_m: each member's nominal slot relative to its root (links rotated by the root)
    offsets = np.zeros((n, 3))
    any_follower = False
    for i in range(n):
        if follower[i]:
            any_follower = True
    if has_slots != 0 and any_follower:
        link = np.zeros((n, 3))
        for i in range(n):
            if not follower[i]:
                continue
            o0 = slots[i, 0]
            o1 = slots[i, 1]
            o2 = slots[i, 2]
            if ipar[_FRAME] == 1:
                c = math.cos(axis[root[i]])
                s = math.sin(axis[root[i]])
                link[i, 0] = (o0 * c + o1 * -s) + o2 * 0.0
                link[i, 1] = (o0 * s + o1 * c) + o2 * 0.0
                link[i, 2] = (o0 * 0.0 + o1 * 0.0) + o2 * 1.0
            else:
                link[i, 0] = o0
                link[i, 1] = o1
                link[i, 2] = o2
        for q in range(n):  # up the chains: a member's offset is its link plus its leader's offset
            i = depth_order[q]
            if follower[i]:
                for c3 in range(3):
                    offsets[i, c3] = link[i, c3] + offsets[leader[i], c3]
    clearance = np.empty(m)
    for j in range(m):
        clearance[j] = radius[j] + fpar[_RIGID_MARGIN]
    members = np.empty(n, dtype=np.int64)
    bearing = np.empty(n * m)
    half = np.empty(n * m)
    lo_k = np.empty(n * m)
    hi_k = np.empty(n * m)
    spos = np.empty((n, 3))
    for r in range(n):
        if root[r] != r:
            continue
        n_mem = 0
        for i in range(n):
            if root[i] == r:
                members[n_mem] = i
                n_mem += 1
        near = False
        for k in range(n_mem):
            for c3 in range(3):
                spos[k, c3] = x[r, c3] + offsets[members[k], c3]
            for j in range(m):
                r0 = centres[j, 0] - spos[k, 0]
                r1 = centres[j, 1] - spos[k, 1]
                r2 = centres[j, 2] - spos[k, 2]
                if math.sqrt(r0 * r0 + r1 * r1 + r2 * r2) < fpar[_OBS_TRIG]:
                    near = True
        if not near:
            continue
        # avoidance.blocked_courses of the slots, flattened (slot-major)
        for k in range(n_mem):
            for j in range(m):
                r0 = centres[j, 0] - spos[k, 0]
                r1 = centres[j, 1] - spos[k, 1]
                r2 = centres[j, 2] - spos[k, 2]
                d_h = math.hypot(r0, r1)
                r_h2 = clearance[j] * clearance[j] - r2 * r2
                r_h = math.sqrt(_maximum(r_h2, 0.0))
                h = math.asin(min(r_h / d_h, 1.0)) if d_h > r_h else _HALF_PI
                half[k * m + j] = h if r_h2 > 0 else -1.0
                bearing[k * m + j] = math.atan2(r1, r0)
        chi_cmd, blocked = _clear_course(chi[r] + los_chi_err[r], bearing, half, n_mem * m, lo_k, hi_k)
        if not blocked:
            continue
        lim = fpar[_G_TAN] / _maximum(x[r, 3], fpar[_MIN_SPEED])
        want = _clip(fpar[_K_N] * _wrap_pi(chi_cmd - chi[r]), -lim, lim)
        d_obs[r] = want - los_psi_dot[r]
        law_obs[r] = True


# =====================================================================================================
# the wrapper
# =====================================================================================================

_EMPTY_CENTRES = np.zeros((0, 3))
_EMPTY_RADIUS = np.zeros(0)
_NO_RATES = np.zeros((1, 3))  # placeholder of the LOS rates in the coordinated form (not read)
_NO_SLOTS_CACHE: dict[int, np.ndarray] = {}

#: (id(fp), id(lp)) -> (fp, lp, fpar, ipar); the parameter sets are frozen
_PARAMS: dict[tuple[int, int], tuple[object, object, np.ndarray, np.ndarray]] = {}
#: id(tree) -> (weak reference to the tree, its arrays for the kernel); a mission's tree is fixed
_TREES: dict[int, tuple[weakref.ref, tuple[np.ndarray, ...]]] = {}
_CACHE_SIZE = 64
_DEFAULTS: list = []


def _encode_params(fp: FormationParams, lp: LOSParams) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's float and int parameter arrays of ``(fp, lp)``, built once per pair of objects."""
    key = (id(fp), id(lp))
    hit = _PARAMS.get(key)
    if hit is not None and hit[0] is fp and hit[1] is lp:
        return hit[2], hit[3]
    fpar = np.empty(_N_FPAR)
    fpar[_D0], fpar[_D_MAX], fpar[_MIN_SEP] = fp.d0_m, fp.d_max_m, fp.min_separation_m
    fpar[_K_TH], fpar[_MAX_REP_M_S] = fp.k_th_m_s, fp.max_repulsion_m_s
    fpar[_K_REP], fpar[_MAX_REP_RAD_S] = fp.k_rep_rad_s, fp.max_repulsion_rad_s
    fpar[_K_ATT], fpar[_K_ALI], fpar[_ALIGN_R] = fp.k_attract_1_s, fp.k_align_1_s, fp.align_radius_m
    fpar[_OBS_TRIG], fpar[_K_OBS], fpar[_MAX_OBS] = (
        fp.obstacle_trigger_m,
        fp.k_obs_rad_s,
        fp.max_obstacle_rad_s,
    )
    fpar[_FOL_TRIG], fpar[_RIGID_MARGIN] = fp.follower_obstacle_trigger_m, fp.rigid_margin_m
    fpar[_K_ALONG], fpar[_MAX_ALONG] = fp.k_along_1_s, fp.max_along_m_s
    fpar[_K_CROSS], fpar[_K_VERT], fpar[_MAX_CROSS] = (
        fp.k_cross_rad_s_m,
        fp.k_vert_rad_s_m,
        fp.max_cross_rad_s,
    )
    fpar[_V_MIN], fpar[_V_MAX] = fp.airspeed_min_m_s, fp.airspeed_max_m_s
    fpar[_MIN_SPEED] = lp.min_speed_m_s
    fpar[_G_TAN] = G0_M_S2 * math.tan(lp.max_bank_rad)  # the numerator of the pipeline's psi_dot_max
    fpar[_K_N] = lp.k_n_1_s
    fpar[_LIM_P], fpar[_LIM_Q], fpar[_LIM_R] = (float(v) for v in lp.rate_limit_rad_s)
    ipar = np.empty(_N_IPAR, dtype=np.int64)
    ipar[_CHANNEL] = CHANNEL[fp.repulsion_channel]
    ipar[_EN_REP], ipar[_EN_ATT] = bool(fp.enable_repulsion), bool(fp.enable_attraction)
    ipar[_EN_ALI], ipar[_EN_OBS] = bool(fp.enable_alignment), bool(fp.enable_obstacles)
    ipar[_AVOID] = AVOIDERS[fp.obstacle_avoiders]
    ipar[_FRAME] = FRAMES[fp.slot_frame]
    ipar[_CORR] = CORRECTIONS[fp.follower_correction]
    ipar[_FOLLOW_SPEED] = bool(fp.follow_leader_speed)
    ipar[_COORD] = bool(lp.coordinated)
    if len(_PARAMS) >= _CACHE_SIZE:
        _PARAMS.clear()
    _PARAMS[key] = (fp, lp, fpar, ipar)
    return fpar, ipar


def _convert_tree(tree: LeaderTree, n: int) -> tuple[np.ndarray, ...] | None:
    """(leader, follower, root, exempt, depth order, any follower) for the kernel, or None if not taken."""
    if tree.n_members != n or tree.follower.dtype != np.bool_ or tree.exempt.dtype != np.bool_:
        return None
    arrays = (
        np.ascontiguousarray(tree.leader, dtype=np.int64),
        np.ascontiguousarray(tree.follower),
        np.ascontiguousarray(tree.root, dtype=np.int64),
        np.ascontiguousarray(tree.exempt),
        np.argsort(tree.depth, kind="stable").astype(np.int64),
    )
    if any(a.shape != (n,) for a in arrays):
        return None
    return (*arrays, bool(arrays[1].any()))


def _tree_arrays(tree: LeaderTree, n: int, persistent: bool) -> tuple[np.ndarray, ...] | None:
    """:func:`_convert_tree`, cached by identity for trees the caller keeps (``persistent``)."""
    if not persistent:
        return _convert_tree(tree, n)
    hit = _TREES.get(id(tree))
    if hit is not None and hit[0]() is tree:
        arrays = hit[1]
        return arrays if arrays[0].shape[0] == n else None
    arrays = _convert_tree(tree, n)
    if arrays is not None:
        if len(_TREES) >= _CACHE_SIZE:
            _TREES.clear()
        _TREES[id(tree)] = (weakref.ref(tree), arrays)
    return arrays


def _vector(value: object, n: int) -> np.ndarray | None:
    """``value`` as a contiguous float64 (N,) array, or None if it is not one (a scalar, say)."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        return None
    return np.ascontiguousarray(a)


def _rows3(value: object, n: int) -> np.ndarray | None:
    """``value`` as a contiguous float64 (N, 3) array (a (3,) vector for N = 1), or None."""
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.shape != (n, 3):
        return None
    return np.ascontiguousarray(a)


def _radii(radius_m: ArrayLike | None, m: int) -> np.ndarray:
    """The (M,) safety radii as obstacle_geometry broadcasts them (m), without np.broadcast_to's cost."""
    if radius_m is None:
        return np.zeros(m)
    r = np.asarray(radius_m, dtype=np.float64)
    if r.shape == (m,):
        return np.ascontiguousarray(r)
    if r.ndim == 0:
        return np.full(m, r)
    return np.ascontiguousarray(np.broadcast_to(r, (m,)))  # (1,) and the errors of other shapes


def _zeros_slots(n: int) -> np.ndarray:
    slots = _NO_SLOTS_CACHE.get(n)
    if slots is None:
        slots = _NO_SLOTS_CACHE[n] = np.zeros((n, 3))
    return slots


def _default_params() -> tuple[FormationParams, LOSParams]:
    """The default parameter sets, built once (the numpy code builds equal ones per call)."""
    if not _DEFAULTS:
        _DEFAULTS.extend((_pipeline.FormationParams(), LOSParams()))
    return _DEFAULTS[0], _DEFAULTS[1]


def formation_commands_jit(
    x: np.ndarray,
    los: LOSCommand,
    params: FormationParams | None,
    los_params: LOSParams | None,
    *,
    leaders: Sequence[int | None] | LeaderTree | None,
    slots_m: ArrayLike | None,
    obstacles_ned_m: ArrayLike | None,
    obstacle_radius_m: ArrayLike | None,
    v_ground_ned_m_s: ArrayLike | None,
    v_air_ned_m_s: np.ndarray | None,
    diagnostics: bool,
) -> FormationOutput | None:
    """:func:`~uav_jsbsim.guidance.pipeline.formation_commands` on the compiled kernel (same arguments).

    Returns the same :class:`~uav_jsbsim.guidance.pipeline.FormationOutput`
    (same diagnostics keys, dtypes and shapes; the (N,) diagnostics are rows of
    a few shared (K, N) buffers), or None when the call is not covered (see the
    module docstring): the caller runs the numpy code then.
    """
    pipeline = _pipeline
    if params is None or los_params is None:
        fp_default, lp_default = _default_params()
        params = params or fp_default
        los_params = los_params or lp_default
    fp, lp = params, los_params
    x = as_members(x, 12)
    n = x.shape[0]
    if n > MAX_MEMBERS:
        return None
    v_air = velocity_ned_m_s(x) if v_air_ned_m_s is None else v_air_ned_m_s
    v_air_c = _rows3(v_air, n)
    if v_air_c is None:
        return None
    if v_ground_ned_m_s is None:
        v_ned, use_ground = v_air_c, 0
    else:
        v_ned = _rows3(v_ground_ned_m_s, n)
        if v_ned is None:
            return None
        use_ground = 1
    slots = check_slots(slots_m, n)
    persistent = isinstance(leaders, LeaderTree)
    tree = leaders if persistent else pipeline.leader_tree(n, fp, slots, leaders)
    tree_arrays = _tree_arrays(tree, n, persistent)
    if tree_arrays is None:
        return None
    leader, follower, root, exempt, depth_order, any_follower = tree_arrays
    if slots is None:
        if any_follower:
            return None  # followers without offsets: the numpy code reports it
        slots_c, has_slots = _zeros_slots(n), 0
    else:
        slots_c, has_slots = np.ascontiguousarray(slots, dtype=np.float64), 1
    psi_dot = _vector(los.psi_dot_cmd_rad_s, n)
    gamma_dot = _vector(los.gamma_dot_cmd_rad_s, n)
    chi_err = _vector(los.chi_err_rad, n)
    airspeed = _vector(los.airspeed_m_s, n)
    if psi_dot is None or gamma_dot is None or chi_err is None or airspeed is None:
        return None
    if lp.coordinated:
        los_rates = _NO_RATES
    else:
        if los.rates_rad_s is None:
            return None
        los_rates = _rows3(los.rates_rad_s, n)
        if los_rates is None:
            return None
    if obstacles_ned_m is not None and np.size(obstacles_ned_m) > 0:
        centres = np.ascontiguousarray(np.asarray(obstacles_ned_m, dtype=np.float64).reshape(-1, 3))
        radius = _radii(obstacle_radius_m, centres.shape[0])
    else:
        centres, radius = _EMPTY_CENTRES, _EMPTY_RADIUS
    fpar, ipar = _encode_params(fp, lp)
    x_c = np.ascontiguousarray(x)

    fout, iout, bout, rates = _formation_kernel(
        x_c, v_ned, use_ground, psi_dot, gamma_dot, chi_err, airspeed, los_rates, slots_c, has_slots,
        centres, radius, leader, follower, root, exempt, depth_order, fpar, ipar,
    )  # fmt: skip
    if lp.coordinated:
        rates, phi_cmd = coordinated_body_rates(x, fout[_PSI_DOT], fout[_GAMMA_DOT], lp, v_air_ned_m_s=v_air)
    else:
        phi_cmd = np.full(n, np.nan)
    return formation_output(fout, iout, bout, rates, phi_cmd, diagnostics)


def formation_output(
    f: np.ndarray, i: np.ndarray, b: np.ndarray, rates: np.ndarray, phi_cmd: np.ndarray, diagnostics: bool
) -> FormationOutput:
    """The :class:`~uav_jsbsim.guidance.pipeline.FormationOutput` of the kernel's buffers and final rates."""
    pipeline = _pipeline
    if not diagnostics:
        return pipeline.FormationOutput(rates_rad_s=rates, airspeed_m_s=f[_AIRSPEED])

    def build() -> dict:
        return {
            "phi_cmd_rad": phi_cmd,
            "psi_dot_cmd_rad_s": f[_PSI_DOT],
            "gamma_dot_cmd_rad_s": f[_GAMMA_DOT],
            "nn_distance_m": f[_NN_DIST],
            "nn_index": i[_NN_INDEX],
            "obstacle_clearance_m": f[_OBS_CLEAR],
            "obstacle_index": i[_OBS_INDEX],
            "obstacle_margin_m": f[_OBS_MARGIN],
            "law_repulsion": b[_LAW_REP],
            "law_attraction": b[_LAW_ATT],
            "law_alignment": b[_LAW_ALI],
            "law_obstacle": b[_LAW_OBS],
            "law_slot": b[_LAW_SLOT],
            "active_laws": i[_ACTIVE],
            "separation_violation": b[_SEP_VIOL],
            "obstacle_violation": b[_OBS_VIOL],
            "delta_airspeed_m_s": f[_D_AIRSPEED],
            "delta_psi_dot_rad_s": f[_D_PSI],
            "delta_gamma_dot_rad_s": f[_D_GAMMA],
            "delta_obstacle_rad_s": f[_D_OBS],
            "slot_x_m": f[_SLOT_X],
            "slot_y_m": f[_SLOT_Y],
            "slot_z_m": f[_SLOT_Z],
            "slot_err_along_m": f[_E_ALONG],
            "slot_err_cross_m": f[_E_CROSS],
            "slot_err_down_m": f[_E_DOWN],
            "slot_err_m": f[_SLOT_ERR],
        }

    # views of this evaluation's fresh buffers, built when the log reads them
    diag = pipeline.LazyDiagnostics(build)
    return pipeline.FormationOutput(rates_rad_s=rates, airspeed_m_s=f[_AIRSPEED], diagnostics=diag)
