"""``uav-jsbsim reproduce``: every experiment of the paper, one report.

Runs the shipped missions (rate tracking with n_h = 20 and 200, single-UAV
waypoints with n_h = 20 and 200, the two-UAV formation with the obstacle, and
the inner/outer-loop DI attitude hold against the classical controller) and
writes ``DIR/report.md`` with every figure and a table of our metrics next to
what the paper reports or shows.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from uav_jsbsim.campaign.batch import run_with_comparisons
from uav_jsbsim.mission import load_mission


@dataclass(frozen=True)
class Experiment:
    key: str
    mission: str
    overrides: tuple[str, ...]
    title: str
    paper: str


EXPERIMENTS = (
    Experiment("rate_nh20", "rate_tracking.toml", ("mpc.horizon=20",), "Rate tracking, DI + MPC, n_h = 20",
               "Fig. 3: p, q square waves and r sawtooth tracked; the response changes before the commanded change"),
    Experiment("rate_nh200", "rate_tracking.toml", ("mpc.horizon=200",), "Rate tracking, DI + MPC, n_h = 200",
               "Fig. 4b: the long horizon smooths the surface command"),
    Experiment("rate_constrained", "rate_tracking.toml", ("mpc.horizon=20", "mpc.v_max_rad_s2=2.0", "mpc.rate_max_rad_s=0.31"), "Rate tracking with active MPC constraints (|v| <= 2 rad/s^2, |omega| <= 0.31 rad/s)",
               "(not in the paper) the QP path in flight: constraints bind at the edges"),
    Experiment("waypoints_hold", "waypoints.toml", ("mpc.horizon=20", 'mpc.preview="hold"', "logging.every_n_steps=1"),
               "Single UAV, LOS waypoints, n_h = 20, preview held (no path preview)",
               "(comparison) the MPC sees only the present LOS command: nothing to anticipate"),
    Experiment("waypoints_nh20", "waypoints.toml", ("mpc.horizon=20", "logging.every_n_steps=1"), "Single UAV, LOS waypoints, n_h = 20",
               "Figs. 4a, 5: the UAV follows the path [100,0,0] -> [500,50,-50] -> [750,60,-80]"),
    Experiment("waypoints_nh200", "waypoints.toml", ("mpc.horizon=200", "logging.every_n_steps=1"), "Single UAV, LOS waypoints, n_h = 200",
               "Fig. 4b: same path, smoother command"),
    Experiment("formation", "formation_obstacle.toml", (), "Two UAVs, formation and obstacle, n_h = 10",
               "Figs. 6-9: avoidance starts below 250 m clearance; both follow the path and keep the formation"),
    Experiment("attitude", "attitude_hold.toml", (), "Inner/outer-loop DI attitude hold vs classical",
               "Figs. 10-12: phi = 0.2, theta = 0.1, beta = 0 rad held; DI superior to the classical controller"),
)  # fmt: skip

_QUICK = {
    "rate_tracking.toml": ("sim.duration_s=6",),
    "waypoints.toml": ("sim.duration_s=20",),
    "formation_obstacle.toml": ("sim.duration_s=30", "logging.every_n_steps=40"),
    "attitude_hold.toml": ("sim.duration_s=8",),
}


def _num(v: float | None, fmt: str) -> str:
    return "n/a" if v is None else format(v, fmt)


def _rows(key: str, s: dict) -> list[tuple[str, str, str]]:
    """(quantity, ours, paper) rows for the report table."""
    m = s.get("metrics", {})
    rows: list[tuple[str, str, str]] = [("exit status", s["status"], "-")]
    if "rate_tracking" in s:
        rt = s["rate_tracking"]
        for ax in ("p", "q"):
            if ax in rt:
                rows.append(
                    (f"{ax}: share of each square-wave jump made before the edge",
                     f"{100 * rt[ax]['mean_fraction_at_edge']:.0f} %", "> 0 (response leads the command)")
                )  # fmt: skip
        for ax in ("p", "q", "r"):
            per_member = m.get("tracking", {}).get(f"{ax}_rad_s", {})
            tr = next(iter(per_member.values()), None)  # the single member's
            if tr:
                rows.append((f"{ax} RMS tracking error", f"{tr['rms']:.3g} rad/s", "small (Fig. 3: tracked)"))
        mss = rt.get("max_surface_step_rad", {})
        rows.append(
            ("largest surface step per 5 ms (a, e, r)",
             ", ".join(f"{v:.2e}" for v in mss.values()) + " rad", "smaller with n_h = 200")
        )  # fmt: skip
    if "attitude" in s:
        for ax in ("phi", "theta", "beta"):
            a = s["attitude"][ax]
            rows.append((f"{ax} steady error", f"{a['steady_error_rad']:.1e} rad", "held (Figs. 10-11)"))
        comp = s.get("comparison", {})
        if "total_ise_rad2_s" in comp:
            tot = comp["total_ise_rad2_s"]
            rows.append(
                ("total attitude ISE, DI vs classical",
                 " vs ".join(f"{k} {v:.3e}" for k, v in tot.items()) + " rad^2 s",
                 "DI superior")
            )  # fmt: skip
            rows.append(("winner (ISE)", comp["winner_by_ise"], "dynamic inversion"))
            for kind, c in comp["controllers"].items():
                ts = [c[ax]["settling_time_s"] for ax in ("phi", "theta")]
                txt = ", ".join("never" if v is None else f"{v:.2f} s" for v in ts)
                rows.append((f"{kind}: phi, theta settling (0.01 rad band)", txt, "-"))
    pv = s.get("preview", {}).get("first_switch", {})
    if pv.get("lead_s") is not None:
        rows.append((f"roll-rate response lead before the first waypoint switch ({s['preview']['mode']})",
                     f"{pv['lead_s']:+.3f} s", "> 0: the response changes before the command (Fig. 4a)"))  # fmt: skip
        late = pv.get("max_surface_step_after_1s_rad") or {}
        if late:
            rows.append(("largest surface step per tick after the first second (a, e, r)",
                         ", ".join(f"{v:.2e}" for v in late.values()) + " rad", "smaller with n_h = 200 (Fig. 4b)"))  # fmt: skip
    for member, rs in (m.get("waypoints") or {}).items():
        for r in rs:
            rows.append(
                (f"member {member} waypoint {r['index']} {r['waypoint_ned_m']} miss distance",
                 f"{_num(r['miss_distance_m'], '.2f')} m ({'reached' if r['reached'] else 'MISSED'})", "passed")
            )  # fmt: skip
    for member, rs in (m.get("obstacles") or {}).get("per_member", {}).items():
        for r in rs:
            rows.append(
                (f"member {member} min clearance to obstacle {r['obstacle']}",
                 f"{r['min_clearance_m']:.1f} m (safety radius {r['safety_radius_m']:g} m)",
                 "avoidance triggered below 250 m (Fig. 6)")
            )  # fmt: skip
    sep = m.get("separation")
    if sep:
        rows.append(("minimum distance between members", f"{sep['min_distance_m']:.1f} m at {sep['t_s']:.1f} s",
                     "no collision (Fig. 9)"))  # fmt: skip
    for member, f in (m.get("formation") or {}).items():
        rows.append(
            (f"member {member} slot error RMS / max / final",
             f"{f['rms_m']:.1f} / {f['max_m']:.1f} / {f['final_m']:.2f} m", "formation kept (Fig. 9)")
        )  # fmt: skip
    mpc = m.get("mpc", {})
    st = mpc.get("solve_time_s", {})
    if st.get("mean") is not None:
        rows.append(("MPC solve time mean / p99", f"{1e6 * st['mean']:.1f} / {1e6 * st['p99']:.1f} us", "-"))
        counts = ", ".join(f"{k} {v}" for k, v in mpc.get("status_counts", {}).items())
        rows.append(("MPC steps by status", counts, "-"))
    rows.append(
        ("wall time (real-time factor)", f"{s['wall_time_s']:.1f} s ({s['realtime_factor']:.1f}x)", "-")
    )
    return rows


def reproduce(
    out_dir: str | Path, *, backend: str = "jsbsim", quick: bool = False, overwrite: bool = False
) -> Path:
    """Run every experiment into ``out_dir/<key>`` and write ``out_dir/report.md``."""
    from uav_jsbsim.sim.outdir import claim_out_dir

    missions = []
    for ex in EXPERIMENTS:  # every mission is validated before anything flies
        overrides = [*ex.overrides, f"sim.backend={backend}"]
        if quick:
            overrides += list(_QUICK.get(ex.mission, ()))
        missions.append(load_mission(ex.mission, overrides))
    with claim_out_dir(out_dir, overwrite=overwrite) as claimed:
        return _reproduce(claimed.path, missions, backend, quick)


def _reproduce(out: Path, missions: list, backend: str, quick: bool) -> Path:
    sections = []
    t0 = time.perf_counter()
    for ex, mission in zip(EXPERIMENTS, missions, strict=True):
        print(f"[reproduce] {ex.title} ...", flush=True)
        res = run_with_comparisons(mission, out / ex.key, progress=None)
        sections.append((ex, res.summary))
    lines = [
        '# Reproduction of "Nonlinear control for UAV formation flying"',
        "",
        f"Backend: `{backend}`{' (quick: shortened runs)' if quick else ''}. "
        f"Total wall time {time.perf_counter() - t0:.0f} s. Every number below is read from the run's "
        "`summary.json`; the paper gives figures, not tables, so its column says what the figure shows.",
        "",
        "The paper's aircraft data is not available: the airframe is Beard & McLain's Aerosonde "
        "(docs/aircraft.md in the package's repository). Positions are NED in metres, z = -50 is 50 m above the mission origin (1000 m MSL).",
        "",
    ]
    for ex, s in sections:
        lines += [
            f"## {ex.title}",
            "",
            f"Paper: {ex.paper}.",
            "",
            "| quantity | this run | paper |",
            "|---|---|---|",
        ]
        lines += [f"| {a} | {b} | {c} |" for a, b, c in _rows(ex.key, s)]
        lines.append("")
        lines += [f"![{ex.key} {png}]({os.path.join(ex.key, png)})" for png in s.get("plots", [])]
        others = [k for k in (s.get("comparison") or {}).get("controllers", ()) if k != s["controller"]]
        lines += [f"![{kind} attitude]({ex.key}/compare_{kind}/attitude.png)" for kind in others]
        lines.append("")
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
