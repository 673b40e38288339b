"""After a run: metrics into ``summary.json``, plots into PNG files.

Reads the run's own ``log.csv`` back (so the summary describes exactly what
was logged), computes the metrics of :mod:`uav_jsbsim.sim.metrics`, adds the
experiment-specific ones (rate tracking with preview lead, attitude hold), and
writes the JSON atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from uav_jsbsim.mission import Mission, mission_to_toml_dict
from uav_jsbsim.sim.jsonio import write_json_atomic
from uav_jsbsim.sim.metrics import (
    WAYPOINT_OUTCOMES,
    _f,
    compute_metrics,
    formation_metrics,
    settling_time,
    switch_response_metrics,
)

#: Band for "settled" and "steady" attitude errors (rad). Our choice (0.57 deg): the paper
#: gives no band, it shows the responses (Figs. 10-11).
ATTITUDE_BAND_RAD = 0.01


def rate_tracking_metrics(log: pd.DataFrame, mission: Mission) -> dict:
    """Preview lead at every square-wave edge, and how much the command moves.

    For each edge of the p and q references (time t_e, jump from r- to r+):
    ``fraction_at_edge`` is (y(t_e) - r-) / (r+ - r-), the share of the jump the
    rate has already made when the reference jumps (> 0 means the response
    started before the edge: preview); ``lead_s`` is how long before t_e the
    rate had made 10 % of the jump (NaN if it had not by t_e).
    """
    out: dict[str, Any] = {}
    m0 = log[log.member == log.member.iloc[0]].sort_values("t_s")
    t = m0.t_s.to_numpy()
    for axis in ("p", "q", "r"):
        sig = getattr(mission.reference, axis)
        y = m0[f"{axis}_rad_s"].to_numpy()
        edges = []
        for te in sig.edges_s(t[-1] - 0.5):
            before, after = (float(sig(te + d)) for d in (-1e-6, 1e-6))
            jump = after - before
            if abs(jump) < 1e-9 or sig.shape != "square":
                continue
            frac = float((np.interp(te, t, y) - before) / jump)
            win = (t >= te - 0.5) & (t <= te)
            moved = (y[win] - before) / jump >= 0.1
            lead = float(te - t[win][np.argmax(moved)]) if moved.any() else float("nan")
            edges.append({"t_edge_s": float(te), "fraction_at_edge": frac, "lead_s": _f(lead)})
        if edges:
            leads = [e["lead_s"] for e in edges if e["lead_s"] is not None]
            out[axis] = {
                "edges": edges,
                "mean_fraction_at_edge": float(np.mean([e["fraction_at_edge"] for e in edges])),
                "mean_lead_s": float(np.mean(leads)) if leads else None,
            }
    # Smoothness of the virtual input: largest step-to-step change of each surface.
    for c in ("aileron_rad", "elevator_rad", "rudder_rad"):
        out.setdefault("max_surface_step_rad", {})[c] = float(np.max(np.abs(np.diff(m0[c].to_numpy()))))
    return out


def attitude_metrics(log: pd.DataFrame, mission: Mission) -> dict:
    """Steady error (mean |e| over the last quarter), ISE and settling time per attitude axis."""
    out: dict[str, Any] = {}
    m0 = log[log.member == log.member.iloc[0]].sort_values("t_s")
    t = m0.t_s.to_numpy()
    t_start = max((getattr(mission.reference, a).start_s for a in ("phi", "theta", "beta")), default=0.0)
    tail = t >= t[0] + 0.75 * (t[-1] - t[0])
    after = t >= t_start
    for axis in ("phi", "theta", "beta"):
        y = m0[f"{axis}_rad"].to_numpy()
        r = m0[f"{axis}_ref_rad"].to_numpy()
        e = y - r
        ise = float(np.sum(0.5 * (e[after][1:] ** 2 + e[after][:-1] ** 2) * np.diff(t[after])))
        ts = settling_time(t, y, float(r[-1]), ATTITUDE_BAND_RAD, t_start_s=t_start)
        out[axis] = {
            "steady_error_rad": float(np.mean(np.abs(e[tail]))),
            "max_abs_error_after_settling_rad": float(np.max(np.abs(e[tail]))),
            "ise_rad2_s": ise,
            "settling_time_s": _f(ts),
        }
    out["band_rad"] = ATTITUDE_BAND_RAD
    return out


def _geometry(mission: Mission) -> dict:
    """The mission's geometry as the metrics and the plots take it (waypoints: a waypoint mission's)."""
    names = mission.member_names()
    obstacles = mission.obstacles
    return {
        "waypoints_ned_m": {
            n: np.asarray(m.waypoints_m, dtype=float).reshape(-1, 3)
            for n, m in zip(names, mission.members, strict=True)
        }
        if mission.reference.kind == "waypoints"
        else None,
        "acceptance_radius_m": mission.guidance.acceptance_radius_m,
        "obstacles_ned_m": np.array([o.position_m for o in obstacles], dtype=float).reshape(-1, 3)
        if obstacles
        else None,
        "safety_radius_m": np.array([o.safety_radius_m for o in obstacles]) if obstacles else None,
    }


def write_outputs(
    mission: Mission,
    out: Path,
    *,
    outcome,
    trims: list,
    references,
    plots: bool,
) -> dict:
    """Write ``summary.json`` (and plots) for a run that ended with ``outcome``; return the summary.

    The summary is written whatever happens here: a failure while computing
    metrics or drawing plots is recorded (``post_error``), not raised.
    """
    from uav_jsbsim.sim.logger import read_log

    log_path = out / "log.csv"
    log, torn = read_log(log_path) if log_path.is_file() else (pd.DataFrame(), 0)
    sim_time = float(log.t_s.max()) if len(log) else 0.0
    summary: dict[str, Any] = {
        "mission": mission.name,
        "status": outcome.status.value,
        "detail": outcome.reason,
        "backend": mission.sim.backend,
        "earth": mission.sim.earth,
        "controller": mission.controller.kind,
        "seed": mission.seed,
        "members": mission.member_names(),
        # each member's aircraft, where they fly different files (members[i].aircraft)
        **({"member_aircraft": list(mission.member_aircraft())} if mission.mixed_aircraft else {}),
        "steps": outcome.steps,
        "rows_logged": outcome.rows_logged,
        "sim_time_s": sim_time,
        "wall_time_s": outcome.wall_time_s,
        "kernel_warmup_s": outcome.kernel_warmup_s,
        "realtime_factor": sim_time / outcome.wall_time_s if outcome.wall_time_s > 0 else None,
        "trim": [t.as_dict() for t in trims],
        "headline": [],
    }
    if outcome.traceback:
        summary["traceback"] = outcome.traceback.splitlines()[-12:]
    if torn:
        summary["log_torn_lines_dropped"] = torn
    stats = outcome.stats.as_dict()
    summary["controller_steps"] = stats
    try:
        if len(log):
            _metrics_and_plots(summary, log, mission, references, stats, out, plots)
    except Exception as exc:
        summary["post_error"] = f"{type(exc).__name__}: {exc}"
    if mission.logging.export and len(log):
        try:  # replay files (logging.export), also of a run that did not complete
            from uav_jsbsim.post.export import write_exports

            summary["exports"] = write_exports(out, mission)
        except Exception as exc:
            summary["export_error"] = f"{type(exc).__name__}: {exc}"
    _limits(summary, mission)
    summary["mission_resolved"] = mission_to_toml_dict(mission)
    write_json_atomic(out / "summary.json", summary)
    return summary


def _metrics_and_plots(summary: dict, log: pd.DataFrame, mission: Mission, references, stats: dict, out: Path,
                       plots: bool) -> None:  # fmt: skip
    kind = mission.reference.kind
    geo = _geometry(mission)
    fp = mission.formation
    names = mission.member_names()
    windy = not mission.wind.is_still
    # in wind the guidance puts heading-frame slots on the leader's ground course (guidance.track)
    axis_column = "course_rad" if windy and mission.guidance.track == "course" else "psi_rad"
    metrics = compute_metrics(log, **geo, min_separation_m=fp.min_separation_m)
    # Slot errors: each follower against its own leader (leader chains allowed).
    for li in sorted({m.leader for m in mission.members if m.leader is not None}):
        slots = {n: np.asarray(m.slot_offset_m, dtype=float)
                 for n, m in zip(names, mission.members, strict=True) if m.leader == li}  # fmt: skip
        metrics.setdefault("formation", {}).update(
            formation_metrics(log, names[li], slots, slot_frame=fp.slot_frame, axis_column=axis_column)
        )
    if stats.get("solve_time_s") or "mpc_status" in log:
        metrics["mpc"] = stats  # counted per member and control tick, not per logged row
    summary["metrics"] = metrics
    if kind == "rates":
        summary["rate_tracking"] = rate_tracking_metrics(log, mission)
        for ax, v in summary["rate_tracking"].items():
            if isinstance(v, dict) and "mean_fraction_at_edge" in v:
                # the log names its members: the tracking errors are keyed by name (the first member's)
                rms = metrics["tracking"][f"{ax}_rad_s"][names[0]]["rms"]
                summary["headline"].append(
                    f"{ax}: at the square-wave edges the rate has already made "
                    f"{100 * v['mean_fraction_at_edge']:.0f}% of the jump (preview); "
                    f"RMS error {rms:.3g} rad/s"
                )
    elif kind == "attitude":
        summary["attitude"] = attitude_metrics(log, mission)
        for ax in ("phi", "theta", "beta"):
            a = summary["attitude"][ax]
            summary["headline"].append(
                f"{ax}: steady error {a['steady_error_rad']:.2e} rad, ISE {a['ise_rad2_s']:.3e} rad^2 s, "
                f"settling ({ATTITUDE_BAND_RAD} rad band) "
                + (f"{a['settling_time_s']:.2f} s" if a["settling_time_s"] is not None else "never")
            )
    else:
        _guidance_headlines(summary, log, metrics, mission, references, geo)
    if metrics.get("air"):
        summary["headline"].append(_air_headline(metrics["air"]))
    mpc = metrics.get("mpc")
    if mpc and mpc.get("solve_time_s", {}).get("mean") is not None:
        st = mpc["solve_time_s"]
        counts = ", ".join(f"{k} {v}" for k, v in mpc.get("status_counts", {}).items())
        summary["headline"].append(
            f"MPC solve time mean {1e6 * st['mean']:.1f} us, p99 {1e6 * st['p99']:.1f} us per member-step; "
            f"status counts: {counts}"
        )
    if mission.estimation.on:
        from uav_jsbsim.sensing.metrics import estimation_headline, estimation_metrics, plot_estimation

        metrics["estimation"] = estimation_metrics(log)
        summary["headline"].append(estimation_headline(metrics["estimation"]))
    if plots:
        summary["plots"] = _write_plots(log, mission, geo, out)
        if mission.estimation.on:
            summary["plots"] += plot_estimation(log, out)


def _limits(summary: dict, mission: Mission) -> None:
    """A table-driven aircraft's guidance limits and formation speeds, and where they came from."""
    from uav_jsbsim.guidance.settings import limits_headline, limits_report

    try:
        report = limits_report(mission)
    except Exception as exc:  # a summary is written whatever happens
        summary["limits_error"] = f"{type(exc).__name__}: {exc}"
        return
    if report is not None:
        summary["limits"] = report
        summary["headline"].append(limits_headline(report))


def _guidance_headlines(
    summary: dict, log: pd.DataFrame, metrics: dict, mission: Mission, references, geo: dict
) -> None:
    """A waypoint mission's summary lines: preview, waypoints, obstacles, separation, slots."""
    names = mission.member_names()
    summary.update(references.summary())
    if mission.controller.kind in ("di_mpc",):
        # How early the response to the first waypoint switch starts (the MPC's preview).
        sw = switch_response_metrics(log, names[0])
        summary["preview"] = {"mode": mission.mpc.preview, "horizon": mission.mpc.horizon, "first_switch": sw}
        if sw.get("lead_s") is not None:
            summary["headline"].append(
                f"preview ({mission.mpc.preview}, n_h = {mission.mpc.horizon}): the roll-rate response "
                f"to the first waypoint switch starts {sw['lead_s']:+.3f} s before it"
            )
    if metrics.get("waypoints"):
        summary["headline"].append(_waypoint_headline(metrics["waypoints"], geo["acceptance_radius_m"]))
    if metrics.get("obstacles"):
        summary["headline"].append(_obstacle_headline(metrics["obstacles"]))
    if metrics.get("separation"):
        s = metrics["separation"]
        summary["headline"].append(
            f"minimum separation {s['min_distance_m']:.1f} m between members {'-'.join(s['pair'])} "
            f"at t = {s['t_s']:.1f} s"
        )
    for member, f in (metrics.get("formation") or {}).items():
        summary["headline"].append(
            f"slot error of member {member}: RMS {f['rms_m']:.1f} m, max {f['max_m']:.1f} m "
            f"(t = {f['t_max_s']:.1f} s), final {f['final_m']:.2f} m"
        )


def _write_plots(log: pd.DataFrame, mission: Mission, geo: dict, out: Path) -> list[str]:
    """The PNG plots of the run; their file names."""
    from uav_jsbsim.sim.plots import PlotScene, plot_all

    scene = PlotScene(
        **geo,
        obstacle_trigger_m=mission.formation.obstacle_trigger_m if mission.obstacles else None,
        d0_m=mission.formation.d0_m if mission.n_members > 1 else None,
        min_separation_m=mission.formation.min_separation_m if mission.n_members > 1 else None,
        d_max_m=mission.formation.d_max_m if mission.n_members > 1 else None,
        wind=not mission.wind.is_still,
    )
    files = plot_all(log, out, scene)
    if mission.n_members == 1 and not mission.obstacles:
        # Nothing to be clear of: the clearance figure would be empty.
        Path(files.pop("clearance")).unlink(missing_ok=True)
    return sorted(Path(p).name for p in files.values())


def _waypoint_headline(wps: dict, radius: float) -> str:
    parts = []
    for member, rows in wps.items():
        if rows:
            n = {o: sum(r["outcome"] == o for r in rows) for o in WAYPOINT_OUTCOMES}
            text = f"member {member}: {n['reached']}/{len(rows)} reached"
            if n["passed"]:
                text += f", {n['passed']} passed outside the radius"
            if n["not_reached"]:
                text += f", {n['not_reached']} not reached"
            misses = [r["miss_distance_m"] for r in rows if r["miss_distance_m"] is not None]
            parts.append(text + (f" (worst miss {max(misses):.1f} m)" if misses else ""))
    return f"waypoints (acceptance radius {radius:g} m): " + "; ".join(parts)


def _air_headline(air: dict) -> str:
    band = air["airspeed_band_m_s"]
    parts = []
    for member, r in air["per_member"].items():
        frac = r.get("airspeed_within_band_fraction")
        held = f"airspeed within +-{band:g} m/s {100 * frac:.1f}% of the time" if frac is not None else ""
        parts.append(f"{member}: {held}, wind up to {r['wind_max_m_s']:.1f} m/s".lstrip(", "))
    return "in wind: " + "; ".join(parts)


def _obstacle_headline(obs: dict) -> str:
    return (
        f"closest approach to an obstacle centre: {obs['min_clearance_m']:.1f} m "
        f"(member {obs['member']}, obstacle {obs['obstacle']}, t = {obs['t_s']:.1f} s)"
    )


def comparison_table(main_kind: str, main: dict, others: dict[str, dict]) -> dict:
    """ISE and settling time of each controller on the same mission, and who wins."""
    rows = {main_kind: main, **others}
    table: dict[str, Any] = {"controllers": {}, "headline": []}
    for kind, s in rows.items():
        att = s.get("attitude")
        if att:
            table["controllers"][kind] = {
                ax: {k: att[ax][k] for k in ("ise_rad2_s", "settling_time_s", "steady_error_rad")}
                for ax in ("phi", "theta", "beta")
            }
        elif s.get("metrics", {}).get("tracking"):
            table["controllers"][kind] = {
                sig: v.get("0", next(iter(v.values()))) for sig, v in s["metrics"]["tracking"].items()
            }
    if all("phi" in v for v in table["controllers"].values()) and len(table["controllers"]) > 1:
        total = {
            k: sum(v[ax]["ise_rad2_s"] for ax in ("phi", "theta", "beta"))
            for k, v in table["controllers"].items()
        }
        best = min(total, key=total.get)
        table["total_ise_rad2_s"] = total
        table["winner_by_ise"] = best
        for other in total:
            if other != main_kind:
                ratio = total[other] / total[main_kind] if total[main_kind] > 0 else float("inf")
                verdict = "wins" if best == main_kind else "does NOT win"
                table["headline"].append(
                    f"comparison: {main_kind} {verdict} against {other}: total ISE "
                    f"{total[main_kind]:.3e} vs {total[other]:.3e} rad^2 s ({ratio:.1f}x)"
                )
    return table
