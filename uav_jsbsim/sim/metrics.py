"""Metrics from a tidy flight log, returned as JSON-serialisable dicts.

The log is a :class:`pandas.DataFrame` with one row per member per logged step
and at least the columns ``t_s``, ``member``, ``x_m``, ``y_m``, ``z_m`` (SI,
NED mission frame). Optional columns enable more metrics: ``psi_rad`` (slots
in the leader's heading frame), ``wp_index`` (waypoint windows), ``*_ref*``
(tracking errors, e.g. ``p_ref_rad_s`` against ``p_rad_s``), ``mpc_solve_time_s``,
``mpc_iterations``, ``mpc_status``, and in a windy mission's log ``wind_n_m_s``,
``wind_e_m_s``, ``wind_d_m_s``, ``groundspeed_m_s``, ``course_rad`` (the air
each member felt and the airspeed hold in it, :func:`air_metrics`).

Between two logged samples the trajectory is taken as a straight segment, so
closest approaches (to waypoints, obstacles, other members) and their times
are exact for straight-line motion and do not depend on the logging rate.
Time integrals use the trapezoid rule. Missing values are ``None`` in the
output (strict JSON has no NaN). Members are keyed by ``str(member)``.

Geometry arguments indexed per member (waypoints, slots) accept either a
mapping ``member -> array`` or a sequence in the order of
``sorted(log["member"].unique())`` (for members 0..N-1 that is the member id).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from uav_jsbsim.control.base import STATUS_CLOSED_FORM, STATUS_FALLBACK, STATUS_NONE, STATUS_SOLVED
from uav_jsbsim.guidance.slots import slot_positions_ned_m

__all__ = [
    "AIRSPEED_BAND_M_S",
    "air_metrics",
    "compute_metrics",
    "formation_metrics",
    "members",
    "obstacle_geometry",
    "obstacle_metrics",
    "per_member_geometry",
    "separation_metrics",
    "settling_time",
    "switch_response_metrics",
    "tracking_metrics",
    "waypoint_metrics",
]

POS_COLUMNS = ("x_m", "y_m", "z_m")
WIND_COLUMNS = ("wind_n_m_s", "wind_e_m_s", "wind_d_m_s")
#: Half-width of the airspeed band of :func:`air_metrics` (m/s): issue 9's "within +-3 m/s of the reference".
AIRSPEED_BAND_M_S = 3.0
STATUS_NAMES = {
    STATUS_NONE: "none",
    STATUS_CLOSED_FORM: "closed_form",
    STATUS_SOLVED: "solved",
    STATUS_FALLBACK: "fallback",
}


def _f(value: Any) -> float | None:
    """Float, or None for NaN/inf/None (strict JSON)."""
    if value is None:
        return None
    v = float(value)
    return v if np.isfinite(v) else None


def members(log: pd.DataFrame) -> list[Any]:
    """Member ids of the log in the order they first appear (the mission's order)."""
    return pd.unique(log["member"]).tolist()


def _member_track(log: pd.DataFrame, member: Any) -> pd.DataFrame:
    return log[log["member"] == member].sort_values("t_s", kind="stable")


def per_member_geometry(geometry: Mapping[Any, Any] | Sequence[Any], ids: list[Any]) -> dict[Any, Any]:
    """``{member: item}`` from a mapping or a sequence in the order of ``ids``."""
    if isinstance(geometry, Mapping):
        return {m: geometry[m] for m in ids if m in geometry}
    if len(geometry) != len(ids):
        raise ValueError(f"geometry has {len(geometry)} entries for {len(ids)} members {ids}")
    return dict(zip(ids, geometry, strict=True))


def _segments_closest(t_s: np.ndarray, rel_m: np.ndarray) -> tuple[float, float]:
    """Minimum of |rel(t)| for rel piecewise linear between samples; (distance, time).

    Parameters
    ----------
    t_s : (T,) sample times
    rel_m : (T, 3) relative position at the samples
    """
    if len(t_s) == 0:
        return np.nan, np.nan
    d_samples = np.linalg.norm(rel_m, axis=1)
    if len(t_s) == 1:
        return float(d_samples[0]), float(t_s[0])
    r0, dr = rel_m[:-1], np.diff(rel_m, axis=0)
    dd = np.einsum("ni,ni->n", dr, dr)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(dd > 0, -np.einsum("ni,ni->n", r0, dr) / dd, 0.0)
    s = np.clip(np.nan_to_num(s), 0.0, 1.0)
    d_seg = np.linalg.norm(r0 + s[:, None] * dr, axis=1)
    k = int(np.nanargmin(d_seg))
    return float(d_seg[k]), float(t_s[k] + s[k] * (t_s[k + 1] - t_s[k]))


def _first_entry(t_s: np.ndarray, rel_m: np.ndarray, radius_m: float) -> float:
    """First time |rel(t)| <= radius (piecewise linear rel), NaN if never."""
    d = np.linalg.norm(rel_m, axis=1)
    if len(d) == 0:
        return np.nan
    if d[0] <= radius_m:
        return float(t_s[0])
    r0, dr = rel_m[:-1], np.diff(rel_m, axis=0)
    a = np.einsum("ni,ni->n", dr, dr)
    b = 2.0 * np.einsum("ni,ni->n", r0, dr)
    c = np.einsum("ni,ni->n", r0, r0) - radius_m**2
    disc = b * b - 4.0 * a * c
    for k in range(len(a)):
        if a[k] <= 0 or disc[k] < 0:
            continue
        s = (-b[k] - np.sqrt(disc[k])) / (2.0 * a[k])
        if 0.0 <= s <= 1.0:
            return float(t_s[k] + s * (t_s[k + 1] - t_s[k]))
    return np.nan


def waypoint_metrics(
    log: pd.DataFrame,
    waypoints_ned_m: Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    acceptance_radius_m: float = 30.0,
) -> dict[str, list[dict[str, Any]]]:
    """Per member, per waypoint: closest approach (miss distance) and times.

    Window of waypoint k: with a ``wp_index`` column, the rows where the
    waypoint is active or the next one is (the closest approach of a waypoint
    accepted on a radius usually lies just after the switch); without it, from
    the closest-approach time of waypoint k-1 (the start for k = 0) to the end.

    Returns
    -------
    ``{member: [{"index", "waypoint_ned_m", "miss_distance_m", "t_closest_s",
    "t_accept_s", "t_switch_s", "outcome", "reached"}, ...]}``: ``t_accept_s`` is
    the first entry into the acceptance radius within the window (None if never),
    ``t_switch_s`` the waypoint manager's switch to the next waypoint from
    ``wp_index`` (None without it, or if it never switched), ``outcome`` one of
    :data:`WAYPOINT_OUTCOMES` (:func:`waypoint_outcome`), and ``reached`` is
    ``outcome == "reached"``: within the acceptance radius, whatever the switch.
    """
    ids = members(log)
    geometry = per_member_geometry(waypoints_ned_m, ids)
    out: dict[str, list[dict[str, Any]]] = {}
    for m, wps_raw in geometry.items():
        track = _member_track(log, m)
        t = track["t_s"].to_numpy(float)
        pos = track[list(POS_COLUMNS)].to_numpy(float)
        wp_idx = track["wp_index"].to_numpy() if "wp_index" in track else None
        wps = np.asarray(wps_raw, dtype=float).reshape(-1, 3)
        rows: list[dict[str, Any]] = []
        t_prev = t[0] if len(t) else np.nan
        for k, wp in enumerate(wps):
            if wp_idx is not None:
                sel = (wp_idx == k) | (wp_idx == k + 1)
                switched = np.flatnonzero(wp_idx > k)
                t_switch = float(t[switched[0]]) if len(switched) else np.nan
                if not sel.any():
                    rows.append(_wp_row(k, wp, np.nan, np.nan, t_switch))
                    continue
                # keep the segment that leads into the window (the switch happened on it)
                sel[max(int(np.flatnonzero(sel)[0]) - 1, 0)] = True
                tw, pw = t[sel], pos[sel]
            else:
                t_switch = np.nan
                tw, pw = _window(t, pos, t_prev)
                if len(tw) == 0:
                    rows.append(_wp_row(k, wp, np.nan, np.nan, np.nan))
                    continue
            t_acc = _first_entry(tw, pw - wp, acceptance_radius_m)
            d, tc = _segments_closest(tw, pw - wp)
            radius = acceptance_radius_m
            rows.append(_wp_row(k, wp, d, tc, t_switch, t_accept_s=t_acc, radius_m=radius, t_end_s=tw[-1]))
            if np.isfinite(tc):
                t_prev = tc
        out[str(m)] = rows
    return out


def _window(t: np.ndarray, pos: np.ndarray, t_from: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples from ``t_from`` on, starting with the interpolated position at ``t_from``."""
    after = t > t_from
    if not after.any() and not (len(t) and t[-1] == t_from):
        return t[:0], pos[:0]
    p_from = np.array([np.interp(t_from, t, pos[:, c]) for c in range(pos.shape[1])])
    return np.concatenate([[t_from], t[after]]), np.vstack([p_from, pos[after]])


#: what became of a waypoint: within the acceptance radius; left behind outside it (the waypoint
#: manager switched on, e.g. on crossing the waypoint's plane, or the member flew past it and on
#: to the next); never approached (the run ended first)
WAYPOINT_OUTCOMES = ("reached", "passed", "not_reached")


def reached_within(miss_distance_m: float | None, radius_m: float) -> bool:
    """A waypoint is reached only if its closest approach lies within the acceptance radius.

    The one rule the summary text, summary.json and the campaign's ``wp_missed`` count by.
    """
    return miss_distance_m is not None and math.isfinite(miss_distance_m) and miss_distance_m <= radius_m


def waypoint_outcome(miss_distance_m: float | None, left_behind: bool, radius_m: float) -> str:
    """``reached`` within the radius, else ``passed`` if the member left it behind, else ``not_reached``."""
    if reached_within(miss_distance_m, radius_m):
        return "reached"
    return "passed" if left_behind else "not_reached"


def _wp_row(
    k: int,
    wp: np.ndarray,
    d: float,
    tc: float,
    t_switch: float,
    *,
    t_accept_s: float = np.nan,
    radius_m: float = math.inf,
    t_end_s: float = np.nan,
) -> dict[str, Any]:
    # left behind: the manager switched on, or the distance grew again before the window ended
    left_behind = bool(np.isfinite(t_switch) or (np.isfinite(tc) and tc < t_end_s))
    outcome = waypoint_outcome(_f(d), left_behind, radius_m)
    return {
        "index": k,
        "waypoint_ned_m": [float(v) for v in wp],
        "miss_distance_m": _f(d),
        "t_closest_s": _f(tc),
        "t_accept_s": _f(t_accept_s),
        "t_switch_s": _f(t_switch),
        "outcome": outcome,
        "reached": outcome == "reached",
    }


def obstacle_geometry(
    obstacles_ned_m: ArrayLike | None, safety_radius_m: ArrayLike | None
) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres (K, 3) (NED, m) and their safety radii (K,) (m; NaN where none is given)."""
    if obstacles_ned_m is None or np.size(obstacles_ned_m) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    obs = np.asarray(obstacles_ned_m, dtype=float).reshape(-1, 3)
    radius = np.asarray(np.nan if safety_radius_m is None else safety_radius_m, dtype=float)
    return obs, np.broadcast_to(radius, (obs.shape[0],))


def obstacle_metrics(
    log: pd.DataFrame,
    obstacles_ned_m: ArrayLike,
    safety_radius_m: ArrayLike | None = None,
) -> dict[str, Any]:
    """Minimum clearance (distance to the obstacle centre) of each member to each obstacle.

    Returns
    -------
    ``{"per_member": {member: [{"obstacle", "min_clearance_m", "t_s",
    "safety_radius_m", "margin_m", "violated"}, ...]}, "min_clearance_m",
    "t_s", "member", "obstacle"}`` (overall minimum and where it happened).
    """
    obs, radius = obstacle_geometry(obstacles_ned_m, safety_radius_m)
    per_member: dict[str, list[dict[str, Any]]] = {}
    best: tuple[float, float, Any, int] = (np.inf, np.nan, None, -1)
    for m in members(log):
        track = _member_track(log, m)
        t = track["t_s"].to_numpy(float)
        pos = track[list(POS_COLUMNS)].to_numpy(float)
        rows = []
        for j, o in enumerate(obs):
            d, tc = _segments_closest(t, pos - o)
            margin = d - radius[j]
            rows.append(
                {
                    "obstacle": j,
                    "min_clearance_m": _f(d),
                    "t_s": _f(tc),
                    "safety_radius_m": _f(radius[j]),
                    "margin_m": _f(margin),
                    "violated": bool(np.isfinite(margin) and margin < 0),
                }
            )
            if d < best[0]:
                best = (d, tc, m, j)
        per_member[str(m)] = rows
    return {
        "per_member": per_member,
        "min_clearance_m": _f(best[0]),
        "t_s": _f(best[1]),
        "member": None if best[2] is None else str(best[2]),
        "obstacle": int(best[3]),
    }


def _aligned_positions(log: pd.DataFrame) -> tuple[np.ndarray, list[Any], np.ndarray]:
    """Times present for all members, the member ids and positions (T, N, 3)."""
    ids = members(log)
    piv = log.pivot_table(index="t_s", columns="member", values=list(POS_COLUMNS), aggfunc="first")
    piv = piv.dropna()
    t = piv.index.to_numpy(float)
    pos = np.stack([piv[c].loc[:, ids].to_numpy(float) for c in POS_COLUMNS], axis=-1)
    return t, ids, pos


def separation_metrics(log: pd.DataFrame, *, min_separation_m: float | None = None) -> dict[str, Any]:
    """Minimum distance between any two members, when and which pair; per pair too.

    Uses the times at which all members were logged (lockstep).

    Returns
    -------
    ``{"min_distance_m", "t_s", "pair": [a, b], "pairs": {"a-b": {"min_distance_m",
    "t_s"}}, "violated"}`` (``violated`` only with ``min_separation_m``).
    """
    t, ids, pos = _aligned_positions(log)
    out: dict[str, Any] = {"min_distance_m": None, "t_s": None, "pair": None, "pairs": {}}
    best = np.inf
    for a, b in combinations(range(len(ids)), 2):
        d, tc = _segments_closest(t, pos[:, a] - pos[:, b])
        out["pairs"][f"{ids[a]}-{ids[b]}"] = {"min_distance_m": _f(d), "t_s": _f(tc)}
        if d < best:
            best = d
            out.update(min_distance_m=_f(d), t_s=_f(tc), pair=[str(ids[a]), str(ids[b])])
    if min_separation_m is not None:
        out["violated"] = bool(np.isfinite(best) and best < min_separation_m)
    return out


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _time_mean(y: np.ndarray, t: np.ndarray) -> float:
    """Time-weighted mean (trapezoid) of samples ``y`` at ``t``; the sample mean without a time span."""
    if len(t) < 2 or t[-1] <= t[0]:
        return float(np.mean(y))
    return _trapz(y, t) / (t[-1] - t[0])


def formation_metrics(
    log: pd.DataFrame,
    leader: Any,
    slots_m: Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    slot_frame: Literal["ned", "heading"] = "ned",
    t_start_s: float | None = None,
    axis_column: str = "psi_rad",
) -> dict[str, dict[str, float | None]]:
    """Formation-keeping error of each follower: distance to its commanded slot.

    The slot is recomputed from the leader's logged position (and its forward
    axis ``axis_column`` for ``slot_frame="heading"``: ``psi_rad``, or
    ``course_rad`` where the guidance steered the ground track in wind) at the
    same time stamp, as the guidance does.

    Parameters
    ----------
    log : tidy log
    leader : member id of the leader
    slots_m : per-member (3,) offsets (the leader's entry is ignored)
    slot_frame : ``"ned"`` or ``"heading"`` (see :mod:`uav_jsbsim.guidance.slots`)
    t_start_s : ignore samples before this time (e.g. the join-up)

    Returns
    -------
    ``{member: {"rms_m", "max_m", "t_max_s", "mean_m", "final_m"}}`` for every follower
    """
    t, ids, pos = _aligned_positions(log)
    geometry = per_member_geometry(slots_m, ids)
    lead = ids.index(leader)
    if slot_frame == "heading":
        lead_rows = log[log["member"] == leader]
        psi = lead_rows.groupby("t_s")[axis_column].first().reindex(t).to_numpy(float)
    else:
        psi = np.zeros(len(t))
    keep = np.ones(len(t), dtype=bool) if t_start_s is None else t >= t_start_s
    out: dict[str, dict[str, float | None]] = {}
    for m, slot in geometry.items():
        if m == leader:
            continue
        i = ids.index(m)
        slot_pos = slot_positions_ned_m(pos[:, lead], psi, np.asarray(slot, float).reshape(1, 3), slot_frame)
        err = np.linalg.norm(pos[:, i] - slot_pos[:, 0], axis=1)[keep]
        tk = t[keep]
        if len(err) == 0:
            out[str(m)] = {"rms_m": None, "max_m": None, "t_max_s": None, "mean_m": None, "final_m": None}
            continue
        k = int(np.argmax(err))
        out[str(m)] = {
            "rms_m": _f(np.sqrt(_time_mean(err**2, tk))),
            "max_m": _f(err[k]),
            "t_max_s": _f(tk[k]),
            "mean_m": _f(_time_mean(err, tk)),
            "final_m": _f(err[-1]),
        }
    return out


def _ref_pairs(columns: Sequence[str]) -> list[tuple[str, str]]:
    """(signal, reference) column pairs: ``p_ref_rad_s`` -> ``p_rad_s`` etc."""
    cols = set(columns)
    return [
        (c.replace("_ref", "", 1), c) for c in columns if "_ref" in c and c.replace("_ref", "", 1) in cols
    ]


def tracking_metrics(log: pd.DataFrame, *, t_start_s: float | None = None) -> dict[str, dict[str, Any]]:
    """Tracking errors for every signal with a reference column (``X_ref...`` vs ``X...``).

    Error = signal - reference. ``ise`` is the integral of the squared error over
    time (units^2 s), ``rms`` the time-weighted RMS, ``max_abs`` the largest
    absolute error. Rate columns (``p_rad_s`` with ``p_ref_rad_s``) are the
    main use, but any pair (``vt_m_s``/``vt_ref_m_s``, ``phi_rad``/``phi_ref_rad``)
    is included.

    Returns
    -------
    ``{signal: {member: {"ise", "rms", "max_abs"}}}``
    """
    out: dict[str, dict[str, Any]] = {}
    pairs = _ref_pairs(list(log.columns))
    for m in members(log):
        track = _member_track(log, m)
        if t_start_s is not None:
            track = track[track["t_s"] >= t_start_s]
        t = track["t_s"].to_numpy(float)
        for sig, ref in pairs:
            e = track[sig].to_numpy(float) - track[ref].to_numpy(float)
            ok = np.isfinite(e)
            te, ee = t[ok], e[ok]
            out.setdefault(sig, {})[str(m)] = {
                "ise": _f(_trapz(ee**2, te)) if len(ee) else None,
                "rms": _f(np.sqrt(_time_mean(ee**2, te))) if len(ee) else None,
                "max_abs": _f(np.max(np.abs(ee))) if len(ee) else None,
            }
    return out


def settling_time(
    t_s: ArrayLike,
    y: ArrayLike,
    target: float,
    tol: float,
    *,
    t_start_s: float | None = None,
) -> float:
    """Time from ``t_start_s`` until ``y`` enters the band ``|y - target| <= tol`` for good.

    Parameters
    ----------
    t_s : (T,) sample times (s), increasing
    y : (T,) signal
    target : final value of the band centre
    tol : half-width of the band (same units as y), > 0
    t_start_s : start of the manoeuvre (default: first sample)

    Returns
    -------
    Settling time (s): 0 if always inside, NaN if the last sample is outside
    (not settled within the record). The exit is located at the sample after
    the last sample outside the band (no interpolation).
    """
    t = np.asarray(t_s, dtype=float)
    yy = np.asarray(y, dtype=float)
    t0 = t[0] if t_start_s is None else float(t_start_s)
    keep = t >= t0
    t, yy = t[keep], yy[keep]
    if len(t) == 0:
        return np.nan
    outside = ~(np.abs(yy - target) <= tol)
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == len(t) - 1:
        return np.nan
    return float(t[last + 1] - t0)


def air_metrics(log: pd.DataFrame, *, band_m_s: float = AIRSPEED_BAND_M_S) -> dict[str, Any]:
    """The air each member felt and how well its airspeed was held in it (a windy mission's log).

    Airspeed error = ``vt_m_s - vt_ref_m_s``; its statistics are over the
    logged samples (equally spaced in time).

    Returns
    -------
    ``{"airspeed_band_m_s": band, "per_member": {member: {...}}}`` with, per member,
    ``airspeed_within_band_fraction`` (share of samples with ``|error| <= band``),
    ``airspeed_error_rms_m_s``, ``airspeed_error_p95_m_s`` (95th percentile of
    ``|error|``), ``airspeed_error_max_m_s``, ``wind_mean_ned_m_s`` and
    ``wind_std_ned_m_s`` ([north, east, down], m/s), ``wind_max_m_s`` (largest
    wind speed felt), ``groundspeed_mean_m_s``.
    """
    per: dict[str, Any] = {}
    for m in members(log):
        tr = _member_track(log, m)
        row: dict[str, Any] = {}
        if "vt_ref_m_s" in tr:
            e = (tr["vt_m_s"] - tr["vt_ref_m_s"]).to_numpy(float)
            e = np.abs(e[np.isfinite(e)])
            row.update(
                airspeed_within_band_fraction=_f(np.mean(e <= band_m_s)) if len(e) else None,
                airspeed_error_rms_m_s=_f(np.sqrt(np.mean(e**2))) if len(e) else None,
                airspeed_error_p95_m_s=_f(np.percentile(e, 95)) if len(e) else None,
                airspeed_error_max_m_s=_f(e.max()) if len(e) else None,
            )
        w = tr[list(WIND_COLUMNS)].to_numpy(float)
        row.update(
            wind_mean_ned_m_s=[_f(v) for v in w.mean(axis=0)],
            wind_std_ned_m_s=[_f(v) for v in w.std(axis=0)],
            wind_max_m_s=_f(np.linalg.norm(w, axis=1).max()),
        )
        if "groundspeed_m_s" in tr:
            row["groundspeed_mean_m_s"] = _f(tr["groundspeed_m_s"].mean())
        per[str(m)] = row
    return {"airspeed_band_m_s": float(band_m_s), "per_member": per}


SURFACE_COLUMNS = ("aileron_rad", "elevator_rad", "rudder_rad")


def switch_response_metrics(
    log: pd.DataFrame,
    member: Any = 0,
    *,
    switch: int = 0,
    signal: str = "p_rad_s",
    fraction: float = 0.05,
    before_s: float = 3.0,
    after_s: float = 5.0,
) -> dict[str, Any]:
    """How early the response to a waypoint switch starts, and how large the surface steps are.

    The switch time is the first logged time at which ``wp_index`` exceeds
    ``switch``. The response is the deviation of ``signal`` from its value
    ``before_s`` before the switch; its onset is the earliest time from which
    the deviation stays at or above ``fraction`` of its peak (over the window
    ``[t_switch - before_s, t_switch + after_s]``) up to the peak. ``lead_s =
    t_switch - t_onset`` is positive when the response starts before the
    switch (the MPC previewed it). The resolution is the logging interval.

    Returns
    -------
    ``{"t_switch_s", "t_onset_s", "lead_s", "peak_deviation", "max_surface_step_rad",
    "max_surface_step_after_1s_rad"}``; the steps are the largest change of each
    surface command between two logged rows in the switch window, and over the
    whole run after its first second (the very first command, from trim, cannot
    be previewed). None values when the member never switches.
    """
    track = _member_track(log, member)
    t = track["t_s"].to_numpy(float)
    empty = {"t_switch_s": None, "t_onset_s": None, "lead_s": None, "peak_deviation": None,
             "max_surface_step_rad": None, "max_surface_step_after_1s_rad": None}  # fmt: skip
    if "wp_index" not in track or len(t) < 3:
        return empty
    switched = np.flatnonzero(track["wp_index"].to_numpy() > switch)
    if not len(switched):
        return empty
    t_sw = float(t[switched[0]])
    y = track[signal].to_numpy(float)
    k0 = int(np.searchsorted(t, t_sw - before_s))
    win = np.flatnonzero((t >= t[k0]) & (t <= t_sw + after_s))
    dev = np.abs(y - y[k0])
    k_peak = int(win[np.argmax(dev[win])])
    peak = float(dev[k_peak])
    k_on = k_peak
    while k_on - 1 >= win[0] and dev[k_on - 1] >= fraction * peak:
        k_on -= 1
    steps = {}
    steps_late = {}
    for c in SURFACE_COLUMNS:
        if c in track:
            d = np.abs(np.diff(track[c].to_numpy(float)))
            steps[c] = _f(d[win[:-1]].max()) if len(win) > 1 else None
            late = t[1:] > t[0] + 1.0
            steps_late[c] = _f(d[late].max()) if late.any() else None
    return {
        "t_switch_s": t_sw,
        "t_onset_s": float(t[k_on]),
        "lead_s": t_sw - float(t[k_on]),
        "peak_deviation": peak,
        "max_surface_step_rad": steps,
        "max_surface_step_after_1s_rad": steps_late,
    }


def compute_metrics(
    log: pd.DataFrame,
    *,
    waypoints_ned_m: Mapping[Any, ArrayLike] | Sequence[ArrayLike] | None = None,
    acceptance_radius_m: float = 30.0,
    obstacles_ned_m: ArrayLike | None = None,
    safety_radius_m: ArrayLike | None = None,
    leader: Any | None = None,
    slots_m: Mapping[Any, ArrayLike] | Sequence[ArrayLike] | None = None,
    slot_frame: Literal["ned", "heading"] = "ned",
    min_separation_m: float | None = None,
    t_start_s: float | None = None,
) -> dict[str, Any]:
    """All metrics the geometry allows, as one JSON-serialisable dict.

    Keys: ``duration_s``, ``members``, and when applicable ``waypoints``,
    ``obstacles``, ``separation`` (N > 1), ``formation`` (leader and slots
    given), ``tracking`` (reference columns present), ``air`` (wind columns
    present: :func:`air_metrics`). Controller statistics are
    counted per tick by the loop, not from the log.
    ``t_start_s`` applies to the formation and tracking errors only.
    """
    t = log["t_s"].to_numpy(float)
    ids = members(log)
    out: dict[str, Any] = {
        "duration_s": _f(t.max() - t.min()) if len(t) else None,
        "members": [str(m) for m in ids],
    }
    if waypoints_ned_m is not None:
        out["waypoints"] = waypoint_metrics(log, waypoints_ned_m, acceptance_radius_m=acceptance_radius_m)
    if obstacles_ned_m is not None and np.size(obstacles_ned_m) > 0:
        out["obstacles"] = obstacle_metrics(log, obstacles_ned_m, safety_radius_m)
    if len(ids) > 1:
        out["separation"] = separation_metrics(log, min_separation_m=min_separation_m)
    if leader is not None and slots_m is not None:
        out["formation"] = formation_metrics(log, leader, slots_m, slot_frame=slot_frame, t_start_s=t_start_s)
    tracking = tracking_metrics(log, t_start_s=t_start_s)
    if tracking:
        out["tracking"] = tracking
    if all(c in log.columns for c in WIND_COLUMNS):
        out["air"] = air_metrics(log)
    return out
