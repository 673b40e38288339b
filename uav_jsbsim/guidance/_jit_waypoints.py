"""Compiled kernel (numba) of :meth:`uav_jsbsim.guidance.waypoints.WaypointManager.update`.

The manager's numpy/Python code is the reference; the kernel runs the same
per-member loop (waypoint acceptance by radius and/or plane, records of miss
distance and reach time, the target ahead on the extended last leg once
finished) on the manager's own state arrays, which it updates in place exactly
as the Python loop does. The small dot products of that code are 1-D
``np.dot`` / ``np.linalg.norm`` calls, i.e. BLAS ``ddot``, which sums the three
products in order onto a zero: :func:`_dot3` does the same.

:func:`update` returns ``None`` for a call it does not support (the caller then
runs the Python loop): a state that is not of the shapes and dtypes
:meth:`~uav_jsbsim.guidance.waypoints.WaypointManager.reset` builds, or a time
that is not a Python/numpy float or int.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uav_jsbsim._jit import kernel

__all__ = ["SWITCHING_CODES", "update"]

#: the kernel's codes of the switching rules (``WaypointManager.switching``)
SWITCHING_CODES: dict[str, int] = {"radius": 0, "plane": 1, "radius_or_plane": 2}
_RADIUS, _PLANE, _RADIUS_OR_PLANE = 0, 1, 2

_F8 = np.dtype(np.float64)
_I8 = np.dtype(np.int64)


@kernel
def _dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``np.dot`` of two 3-vectors (BLAS ddot: in order, onto a zero)."""
    return ((0.0 + a0 * b0) + a1 * b1) + a2 * b2


@kernel
def _update_kernel(
    t_s: float,
    pos: np.ndarray,
    prev: np.ndarray,
    t_prev: float,
    wps: np.ndarray,
    counts: np.ndarray,
    index: np.ndarray,
    reached: np.ndarray,
    miss: np.ndarray,
    closest: np.ndarray,
    leg_start: np.ndarray,
    last_dir: np.ndarray,
    radius_m: float,
    rule: int,
    lookahead_m: float,
) -> np.ndarray:
    """One ``WaypointManager.update`` (the state arrays in place); returns the (N, 3) targets (m, NED).

    State arrays of other shapes than ``reset`` builds, or counts beyond the
    padded width, would index outside the arrays: then nothing is changed and a
    (0, 3) array returned (the caller runs the Python loop, which raises).
    """
    n, width = wps.shape[0], wps.shape[1]
    if not (
        wps.shape[2] == 3
        and pos.shape[0] == n
        and prev.shape[0] == n
        and counts.shape[0] == n
        and index.shape[0] == n
        and leg_start.shape[0] == n
        and last_dir.shape[0] == n
        and reached.shape[0] == n
        and miss.shape[0] == n
        and closest.shape[0] == n
        and reached.shape[1] == width
        and miss.shape[1] == width
        and closest.shape[1] == width
        and pos.shape[1] == 3
        and prev.shape[1] == 3
        and leg_start.shape[1] == 3
        and last_dir.shape[1] == 3
    ):
        return np.empty((0, 3))
    for i in range(n):
        if counts[i] > width or index[i] < 0:
            return np.empty((0, 3))
    for i in range(n):
        p00, p01, p02 = prev[i, 0], prev[i, 1], prev[i, 2]
        p10, p11, p12 = pos[i, 0], pos[i, 1], pos[i, 2]
        # several waypoints may be accepted in one update (coincident waypoints)
        for _ in range(counts[i] + 1):
            k = index[i]
            if k >= counts[i]:
                break
            w0, w1, w2 = wps[i, k, 0], wps[i, k, 1], wps[i, k, 2]
            # _segment_closest: closest point of the segment p0-p1 to the waypoint
            d0, d1, d2 = p10 - p00, p11 - p01, p12 - p02
            dd = _dot3(d0, d1, d2, d0, d1, d2)
            s_min = 0.0
            if not dd <= 0.0:
                s_min = _dot3(w0 - p00, w1 - p01, w2 - p02, d0, d1, d2) / dd
                if 0.0 > s_min:  # Python's max(s, 0.0), then min(s, 1.0)
                    s_min = 0.0
                if 1.0 < s_min:
                    s_min = 1.0
            e0 = p00 + s_min * d0 - w0
            e1 = p01 + s_min * d1 - w1
            e2 = p02 + s_min * d2 - w2
            d_min = math.sqrt(_dot3(e0, e1, e2, e0, e1, e2))
            t_min = t_prev + s_min * (t_s - t_prev)
            if not (miss[i, k] <= d_min):
                miss[i, k] = d_min
                closest[i, k] = t_min
            l0, l1, l2 = w0 - leg_start[i, 0], w1 - leg_start[i, 1], w2 - leg_start[i, 2]
            leg_len = math.sqrt(_dot3(l0, l1, l2, l0, l1, l2))
            in_radius = d_min <= radius_m
            passed = leg_len > 1e-9 and _dot3(p10 - w0, p11 - w1, p12 - w2, l0, l1, l2) >= 0.0
            if rule == _RADIUS:
                accepted = in_radius
            elif rule == _PLANE:
                accepted = passed or (leg_len <= 1e-9 and in_radius)
            else:
                accepted = in_radius or passed
            if not accepted:
                break
            reached[i, k] = t_s
            if leg_len > 1e-9:
                last_dir[i, 0], last_dir[i, 1], last_dir[i, 2] = l0 / leg_len, l1 / leg_len, l2 / leg_len
            leg_start[i, 0], leg_start[i, 1], leg_start[i, 2] = w0, w1, w2
            index[i] = k + 1
            p00, p01, p02 = p10, p11, p12  # the next waypoint's record starts here

    # _targets: the active waypoint, or the point ahead on the extended last leg once finished
    targets = np.empty((n, 3))
    for i in range(n):
        if index[i] < counts[i]:
            k = min(index[i], width - 1)
            targets[i, 0], targets[i, 1], targets[i, 2] = wps[i, k, 0], wps[i, k, 1], wps[i, k, 2]
        elif counts[i] > 0:
            j = counts[i] - 1
            a0, a1, a2 = wps[i, j, 0], wps[i, j, 1], wps[i, j, 2]
            u0, u1, u2 = last_dir[i, 0], last_dir[i, 1], last_dir[i, 2]
            if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(u2)):
                u0, u1, u2 = 1.0, 0.0, 0.0  # leg of zero length: keep north
            s = _dot3(pos[i, 0] - a0, pos[i, 1] - a1, pos[i, 2] - a2, u0, u1, u2)
            if 0.0 > s:  # Python's max(s, 0.0)
                s = 0.0
            ahead = s + lookahead_m
            targets[i, 0], targets[i, 1], targets[i, 2] = a0 + u0 * ahead, a1 + u1 * ahead, a2 + u2 * ahead
        else:
            targets[i, 0] = targets[i, 1] = targets[i, 2] = np.nan
    return targets


def _is(a: Any, dtype: np.dtype, ndim: int) -> bool:
    """``a`` is a writeable C-contiguous ndarray of ``dtype`` and ``ndim`` (the kernel checks the shapes)."""
    return (
        type(a) is np.ndarray and (a.dtype is dtype or a.dtype == dtype) and a.ndim == ndim and a.flags.carray
    )


def update(mgr: Any, t_s: float, pos: np.ndarray) -> np.ndarray | None:
    """``mgr.update(t_s, pos)`` by the kernel: the (N, 3) targets (m, NED), or None if not supported.

    ``mgr`` is a :class:`~uav_jsbsim.guidance.waypoints.WaypointManager`, ``pos``
    its (N, 3) positions already checked by the caller (m, NED), ``t_s`` the time (s).
    """
    if not isinstance(t_s, (float, int)) or not supported(mgr):
        return None
    wps, counts = mgr.waypoints_ned_m, mgr.counts
    first = mgr._prev_pos is None
    pos_c = np.array(pos, dtype=np.float64, order="C")  # a copy: kept as the previous position
    if first:
        mgr._leg_start = pos_c.copy()
        prev, t_prev = pos_c, float(t_s)
    else:
        prev, t_prev = mgr._prev_pos, float(mgr._prev_t)
    targets = _update_kernel(
        float(t_s),
        pos_c,
        prev,
        t_prev,
        wps,
        counts,
        mgr.index,
        mgr.reached_time_s,
        mgr.miss_distance_m,
        mgr.closest_time_s,
        mgr._leg_start,
        mgr._last_dir,
        float(mgr.acceptance_radius_m),
        SWITCHING_CODES[mgr.switching],
        float(mgr.lookahead_m),
    )
    if targets.shape[0] != wps.shape[0]:
        return None
    mgr._prev_pos = pos_c
    mgr._prev_t = float(t_s)
    return targets


def supported(mgr: Any) -> bool:
    """The manager's state arrays are what :meth:`reset` builds (the kernel updates them in place)."""
    wps, counts = mgr.waypoints_ned_m, mgr.counts
    first = mgr._prev_pos is None
    return bool(
        type(wps) is np.ndarray
        and (wps.dtype is _F8 or wps.dtype == _F8)
        and wps.ndim == 3
        and wps.flags.c_contiguous
        and type(counts) is np.ndarray
        and (counts.dtype is _I8 or counts.dtype == _I8)
        and counts.ndim == 1
        and counts.flags.c_contiguous
        and _is(mgr.index, _I8, 1)
        and _is(mgr.reached_time_s, _F8, 2)
        and _is(mgr.miss_distance_m, _F8, 2)
        and _is(mgr.closest_time_s, _F8, 2)
        and _is(mgr._last_dir, _F8, 2)
        and (first or (_is(mgr._leg_start, _F8, 2) and _is(mgr._prev_pos, _F8, 2)))
    )
