"""The metrics of one run (the columns of runs.csv) and the default pass criteria.

Each metric is read from the run's ``summary.json`` dict (see
:mod:`uav_jsbsim.sim.summary`). Which metrics a campaign records is fixed
before it starts, from its missions (waypoint metrics for a waypoint mission,
separation for a formation, ...), so runs.csv has one header from the first
row to the last. A metric a run cannot provide (a crash before the first
waypoint) is left empty.

Summary keys read (the contract with the runner)::

    status, detail, sim_time_s, wall_time_s
    metrics.waypoints[member][k].miss_distance_m     (against guidance.acceptance_radius_m)
    metrics.obstacles.{min_clearance_m, per_member[member][k].margin_m}
    metrics.separation.{min_distance_m, violated}
    metrics.formation[member].{rms_m, max_m, final_m}
    metrics.tracking[signal][member].ise
    metrics.mpc.{fallback_fraction, iterations.mean, solve_time_s.mean, solve_time_s.p99}
    attitude[axis].{ise_rad2_s, settling_time_s, steady_error_rad}   (axis: phi, theta, beta)
    comparison.total_ise_rad2_s[kind]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from uav_jsbsim.campaign.spec import Criterion
from uav_jsbsim.mission import Mission
from uav_jsbsim.sim.metrics import reached_within
from uav_jsbsim.sim.termination import ExitStatus

#: Columns every row has, before the inputs and the metrics.
ID_COLUMNS = ("run", "seed", "point", "draw", "status", "detail")
#: Columns that differ between two flights of the same run (clocks, hosts): left out of determinism checks.
TIMING_COLUMNS = ("wall_time_s", "run_time_s", "mpc_solve_time_mean_s", "mpc_solve_time_p99_s", "worker")
#: A run whose flight condition the airframe cannot trim (a corner of a swept envelope, e.g. below the
#: stall speed at altitude): recorded, but not a trial of the controller, so it is left out of the
#: pass rates and does not make the campaign fail the way an ``error`` (a fault) does.
UNTRIMMABLE = "untrimmable"
#: Statuses of a run that has a result. ``interrupted`` (Ctrl-C) is never recorded: resume re-flies it.
FINAL_STATUSES = (*(s.value for s in ExitStatus if s is not ExitStatus.INTERRUPTED), UNTRIMMABLE)
#: Recorded statuses of runs that never flew a trial: not in the denominators of the pass rates.
NOT_FLOWN = (UNTRIMMABLE,)


@dataclass(frozen=True)
class Metric:
    """One numeric column of runs.csv."""

    name: str
    unit: str
    description: str
    extract: Callable[[dict], float | None]
    timing: bool = False


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if v is None or isinstance(v, str):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _get(d: Any, *keys: Any) -> Any:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _values(items: Iterable[Any]) -> list[float | None]:
    return [_num(v) for v in items]


def _max_all(vals: list[float | None]) -> float | None:
    """Max of all values, or None when any is missing (a missing one could be the worst)."""
    if not vals or any(v is None for v in vals):
        return None
    return max(vals)


def _waypoint_rows(s: dict) -> list[dict]:
    wps = _get(s, "metrics", "waypoints") or {}
    return [r for rows in wps.values() for r in (rows or [])]


def acceptance_radius_m(mission: Mission) -> float:
    """``guidance.acceptance_radius_m`` (a typed section, or the plain table with its documented default)."""
    g = mission.guidance
    if isinstance(g, dict):
        from uav_jsbsim.guidance.settings import GuidanceSettings

        return float(g.get("acceptance_radius_m", GuidanceSettings.acceptance_radius_m))
    return float(g.acceptance_radius_m)


def _wp_missed(radius_m: float) -> Callable[[dict], float | None]:
    """Waypoints whose closest approach stayed outside the acceptance radius (or that were never approached).

    Not the waypoint manager's switch: with ``switching = "plane"`` a waypoint is
    passed by crossing its plane however far from it the member is.
    """

    def f(s: dict) -> float | None:
        if _get(s, "metrics", "waypoints") is None:
            return None
        misses = _values(r.get("miss_distance_m") for r in _waypoint_rows(s))
        return float(sum(not reached_within(d, radius_m) for d in misses))

    return f


def _obstacle_margin(s: dict) -> float | None:
    per = _get(s, "metrics", "obstacles", "per_member") or {}
    vals = [v for v in _values(r.get("margin_m") for rows in per.values() for r in rows) if v is not None]
    return min(vals) if vals else None


def _formation(key: str) -> Callable[[dict], float | None]:
    """The worst follower's ``metrics.formation[member][key]``."""

    def f(s: dict) -> float | None:
        per = _get(s, "metrics", "formation")
        return _max_all(_values(m.get(key) for m in per.values())) if per else None

    return f


def _tracking_ise(signal: str) -> Callable[[dict], float | None]:
    def f(s: dict) -> float | None:
        per = _get(s, "metrics", "tracking", signal)
        if not per:
            return None
        vals = _values(m.get("ise") for m in per.values())
        return None if any(v is None for v in vals) else float(sum(vals))

    return f


_AXES = ("phi", "theta", "beta")


def _attitude_sum(s: dict) -> float | None:
    vals = _values(_get(s, "attitude", a, "ise_rad2_s") for a in _AXES)
    return None if any(v is None for v in vals) else float(sum(vals))


def _attitude_settled(s: dict) -> float | None:
    if _get(s, "attitude") is None:
        return None
    return float(all(_num(_get(s, "attitude", a, "settling_time_s")) is not None for a in _AXES))


def _attitude_max(key: str) -> Callable[[dict], float | None]:
    """The largest ``attitude[axis][key]`` over phi, theta, beta."""
    return lambda s: _max_all(_values(_get(s, "attitude", a, key) for a in _AXES))


def _ise_ratio(main: str, kind: str) -> Callable[[dict], float | None]:
    def f(s: dict) -> float | None:
        a, b = (_num(_get(s, "comparison", "total_ise_rad2_s", k)) for k in (kind, main))
        return a / b if a is not None and b else None

    return f


#: Unit and description of each fixed-name metric (the ``ise_*``, ``compare_*`` and ``ise_ratio_*``
#: columns are named after the mission's signals and controllers, below).
_COLUMNS: dict[str, tuple[str, str]] = {
    "sim_time_s": ("s", "simulated time flown"),
    "wall_time_s": ("s", "wall-clock time of the flight loop"),
    "wp_missed": (
        "",
        "waypoints whose closest approach is outside guidance.acceptance_radius_m (all members)",
    ),
    "wp_miss_max_m": ("m", "largest miss distance over all waypoints (empty if one was never approached)"),
    "obstacle_clearance_min_m": ("m", "closest approach of any member to an obstacle centre"),
    "obstacle_margin_min_m": ("m", "closest approach minus the safety radius (worst pair)"),
    "separation_min_m": ("m", "smallest distance between two members"),
    "separation_violated": ("", "1 if two members came closer than formation.min_separation_m"),
    "slot_error_rms_m": ("m", "RMS slot error of the worst follower"),
    "slot_error_max_m": ("m", "largest slot error of any follower"),
    "slot_error_final_m": ("m", "slot error at the end of the run (worst follower)"),
    "attitude_ise_rad2_s": ("rad^2 s", "ISE of phi + theta + beta after the step"),
    "attitude_settled": ("", "1 if phi, theta and beta all settled in the 0.01 rad band"),
    "attitude_settling_max_s": ("s", "slowest settling time of phi, theta, beta"),
    "attitude_steady_error_max_rad": ("rad", "largest steady error of phi, theta, beta"),
    "mpc_fallback_fraction": ("", "share of MPC solves that fell back"),
    "mpc_iterations_mean": ("", "mean QP iterations per solve"),
    "mpc_solve_time_mean_s": ("s", "mean MPC solve time"),
    "mpc_solve_time_p99_s": ("s", "99th percentile MPC solve time"),
    "run_time_s": ("s", "wall-clock time of the whole run in its worker"),
}


def _metric(name: str, extract: Callable[[dict], float | None], timing: bool = False) -> Metric:
    """The metric ``name`` of :data:`_COLUMNS`, read from a summary by ``extract``."""
    return Metric(name, *_COLUMNS[name], extract, timing)


def _at(*keys: str) -> Callable[[dict], float | None]:
    """The number at ``summary[keys[0]][keys[1]]...`` (None when missing)."""
    return lambda s: _num(_get(s, *keys))


def metrics_for(mission: Mission) -> list[Metric]:
    """The metrics that apply to ``mission``, in column order."""
    m = [_metric("sim_time_s", _at("sim_time_s"))]
    m += _geometry_metrics(mission)
    m += _tracking_metrics(mission)
    m += _mpc_metrics(mission)
    m.append(_metric("wall_time_s", _at("wall_time_s"), timing=True))
    return m


def _geometry_metrics(mission: Mission) -> list[Metric]:
    """Waypoints, obstacles, separation and slots: what the mission's geometry gives."""
    m: list[Metric] = []
    if mission.reference.kind == "waypoints":
        m += [
            _metric("wp_missed", _wp_missed(acceptance_radius_m(mission))),
            _metric(
                "wp_miss_max_m",
                lambda s: _max_all(_values(r.get("miss_distance_m") for r in _waypoint_rows(s))),
            ),
        ]
    if mission.obstacles:
        m += [
            _metric("obstacle_clearance_min_m", _at("metrics", "obstacles", "min_clearance_m")),
            _metric("obstacle_margin_min_m", _obstacle_margin),
        ]
    if mission.n_members > 1:
        m += [
            _metric("separation_min_m", _at("metrics", "separation", "min_distance_m")),
            _metric("separation_violated", _at("metrics", "separation", "violated")),
        ]
    if any(mm.leader is not None for mm in mission.members):
        m += [_metric(f"slot_error_{k}_m", _formation(k + "_m")) for k in ("rms", "max", "final")]
    return m


def _tracking_metrics(mission: Mission) -> list[Metric]:
    """Tracking errors (ISE) and, for an attitude mission, settling and the comparison runs."""
    m: list[Metric] = []
    kind = mission.reference.kind
    signals = ("p_rad_s", "q_rad_s", "r_rad_s") if kind in ("rates", "waypoints") else ()
    for sig in (*signals, "vt_m_s"):
        unit = "m^2/s" if sig == "vt_m_s" else "rad^2/s"
        text = f"integral of the squared {sig} tracking error, summed over members"
        m.append(Metric(f"ise_{sig}", unit, text, _tracking_ise(sig)))
    if kind == "attitude":
        m += [
            _metric("attitude_ise_rad2_s", _attitude_sum),
            _metric("attitude_settled", _attitude_settled),
            _metric("attitude_settling_max_s", _attitude_max("settling_time_s")),
            _metric("attitude_steady_error_max_rad", _attitude_max("steady_error_rad")),
        ]
        main = mission.controller.kind
        for other in mission.compare.controllers:
            same_run = f"attitude ISE of '{other}' on the same run"
            ratio = f"ISE of '{other}' / ISE of '{main}' (> 1: '{main}' tracks better)"
            m += [
                Metric(
                    f"compare_{other}_ise_rad2_s",
                    "rad^2 s",
                    same_run,
                    _at("comparison", "total_ise_rad2_s", other),
                ),
                Metric(f"ise_ratio_{other}", "", ratio, _ise_ratio(main, other)),
            ]
    return m


def _mpc_metrics(mission: Mission) -> list[Metric]:
    """The MPC's solves, when the controller has one."""
    from uav_jsbsim.control.registry import controller_kind

    if not controller_kind(mission.controller.kind).uses_mpc:
        return []
    m = [
        _metric("mpc_fallback_fraction", _at("metrics", "mpc", "fallback_fraction")),
        _metric("mpc_iterations_mean", _at("metrics", "mpc", "iterations", "mean")),
    ]
    if mission.logging.solve_time:
        m += [
            _metric(f"mpc_solve_time_{k}_s", _at("metrics", "mpc", "solve_time_s", k), timing=True)
            for k in ("mean", "p99")
        ]
    return m


def campaign_metrics(missions: Iterable[Mission]) -> list[Metric]:
    """Union of :func:`metrics_for` over the missions, first-seen order; run_time_s last."""
    seen: dict[str, Metric] = {}
    timing: dict[str, Metric] = {}
    for mission in missions:
        for met in metrics_for(mission):
            (timing if met.timing else seen).setdefault(met.name, met)
    out = list(seen.values()) + list(timing.values())
    out.append(_metric("run_time_s", lambda s: None, timing=True))
    return out


def row_metrics(summary: dict, mission: Mission) -> dict[str, float | None]:
    """Metric values of one run (the applicable ones)."""
    return {m.name: m.extract(summary) for m in metrics_for(mission)}


#: Statuses that are no result: a run ending so (Ctrl-C inside it) is never recorded; --resume re-flies it.
NOT_A_RESULT = ("interrupted",)


def is_result(status: str) -> bool:
    """Whether a run that ended with ``status`` is recorded: any status but ``interrupted``, including
    one the runner may add later (FINAL_STATUSES only orders the counts)."""
    return bool(status) and status not in NOT_A_RESULT


#: The criteria :func:`default_criteria` picks from: each applies when its metric is recorded.
_DEFAULT_CRITERIA = (
    Criterion(
        "waypoints_reached",
        "wp_missed",
        max=0.0,
        description="every waypoint reached within the acceptance radius",
    ),
    Criterion(
        "obstacle_clearance",
        "obstacle_margin_min_m",
        min=0.0,
        description="no member inside an obstacle's safety radius",
    ),
    Criterion(
        "separation",
        "separation_violated",
        max=0.0,
        description="no two members closer than formation.min_separation_m",
    ),
    Criterion(
        "attitude_settled",
        "attitude_settled",
        min=1.0,
        description="phi, theta, beta settle in the 0.01 rad band",
    ),
)


def default_criteria(missions: Iterable[Mission]) -> list[Criterion]:
    """Pass criteria when the campaign names none (each follows from the mission itself).

    * ``waypoints_reached``: every waypoint reached within the acceptance radius (waypoint missions);
    * ``obstacle_clearance``: no member inside an obstacle's safety radius (missions with obstacles);
    * ``separation``: no two members closer than ``formation.min_separation_m`` (formations);
    * ``attitude_settled``: phi, theta, beta settle in the 0.01 rad band (attitude missions).

    Every run must also have completed (the ``completed`` criterion, always first).
    """
    names = {m.name for mission in missions for m in metrics_for(mission)}
    return [c for c in _DEFAULT_CRITERIA if c.metric in names]
