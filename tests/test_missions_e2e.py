"""The paper's missions, end to end, on both backends (slow: about 3 minutes in all)."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.campaign.batch import run_with_comparisons
from uav_jsbsim.mission import load_mission

pytestmark = pytest.mark.slow

BACKENDS = ["jsbsim", "twin"]


def fly(name, out, *overrides):
    """Fly a shipped mission (and its comparisons) without plots: these tests judge the flight; the plots
    are judged by the README job below, ``reproduce`` and tests/test_plots.py."""
    m = load_mission(name, ["logging.plots=false", *overrides])
    return m, run_with_comparisons(m, out, progress=False).summary


def check_formation_obstacle(s, log, mission):
    assert s["status"] == "completed"
    m = s["metrics"]
    for member, rows in m["waypoints"].items():
        assert len(rows) == 3 and all(r["reached"] for r in rows), (member, rows)
    for member, rows in m["waypoints"].items():
        assert max(r["miss_distance_m"] for r in rows) <= 25.0, (member, rows)
    safety = mission.obstacles[0].safety_radius_m
    for rows in m["obstacles"]["per_member"].values():
        assert rows[0]["min_clearance_m"] >= safety  # every member clears the safety radius (60 m)
    # The avoidance law acted: the master came inside the 250 m trigger and left the straight line.
    master = log[log.member == "master"]
    assert master.law_obstacle.astype(bool).any()
    assert m["obstacles"]["per_member"]["master"][0]["min_clearance_m"] < 250.0
    cross_track = np.abs(master.x_m - master.y_m) / np.sqrt(2.0)
    assert cross_track.max() > 60.0
    # The formation avoids as one body: members never closer than 35 m (slot distance 50 m), the slave
    # within 25 m of its slot while anyone is inside the trigger distance, and back on it at the end.
    assert m["separation"]["min_distance_m"] >= 35.0
    obstacle = np.asarray(mission.obstacles[0].position_m)
    d = np.linalg.norm(log[["x_m", "y_m", "z_m"]].to_numpy() - obstacle, axis=1)
    near = pd.Series(d, index=log.t_s).groupby(level=0).min()
    avoiding = log[(log.member == "slave") & log.t_s.isin(near.index[near < 250.0])]
    assert len(avoiding) > 50 and avoiding.slot_err_m.max() <= 25.0
    assert m["formation"]["slave"]["final_m"] <= 1.0
    end = log[log.t_s == log.t_s.max()].sort_values("member")
    gap = np.linalg.norm(end[["x_m", "y_m", "z_m"]].to_numpy()[0] - end[["x_m", "y_m", "z_m"]].to_numpy()[1])
    assert gap == pytest.approx(50.0, abs=5.0)


def test_readme_main_job_formation_obstacle_on_jsbsim(tmp_path):
    """The README's first command, as a user runs it (console entry point, shipped mission)."""
    out = tmp_path / "formation"
    r = subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", "run", "missions/formation_obstacle.toml", "--out", str(out)],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "completed" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    log = pd.read_csv(out / "log.csv")
    check_formation_obstacle(s, log, load_mission("formation_obstacle.toml"))
    assert set(log.member) == {"master", "slave"}
    for png in ("trajectory_3d.png", "top_view.png", "clearance.png", "rates.png", "controls.png"):
        assert (out / png).stat().st_size > 20_000


def test_formation_obstacle_on_twin(tmp_path):
    m, s = fly("formation_obstacle.toml", tmp_path, "sim.backend=twin")
    check_formation_obstacle(s, pd.read_csv(tmp_path / "log.csv"), m)


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_uav_waypoints(backend, tmp_path):
    _, s = fly("waypoints.toml", tmp_path, f"sim.backend={backend}")
    assert s["status"] == "completed"
    rows = s["metrics"]["waypoints"]["uav1"]
    assert [r["reached"] for r in rows] == [True, True]
    assert all(r["miss_distance_m"] <= 30.0 for r in rows)


@pytest.mark.parametrize("backend", BACKENDS)
def test_rate_tracking_preview_and_horizon_smoothing(backend, tmp_path):
    _, s20 = fly("rate_tracking.toml", tmp_path / "h20", f"sim.backend={backend}", "mpc.horizon=20")
    _, s200 = fly("rate_tracking.toml", tmp_path / "h200", f"sim.backend={backend}", "mpc.horizon=200")
    for s in (s20, s200):
        assert s["status"] == "completed"
        for ax in ("p", "q"):
            edges = s["rate_tracking"][ax]["edges"]
            assert len(edges) >= 4
            # Preview: at every edge the rate has already moved toward the new value.
            assert min(e["fraction_at_edge"] for e in edges) > 0.15
        tr = s["metrics"]["tracking"]
        assert tr["p_rad_s"]["uav1"]["rms"] < 0.1 and tr["q_rad_s"]["uav1"]["rms"] < 0.04
        assert tr["r_rad_s"]["uav1"]["rms"] < 0.04
    # The long horizon anticipates more and moves the surfaces more gently.
    assert (
        s200["rate_tracking"]["p"]["mean_fraction_at_edge"]
        > s20["rate_tracking"]["p"]["mean_fraction_at_edge"]
    )
    for c in ("aileron_rad", "elevator_rad", "rudder_rad"):
        assert (
            s200["rate_tracking"]["max_surface_step_rad"][c]
            <= s20["rate_tracking"]["max_surface_step_rad"][c]
        )


@pytest.mark.parametrize("backend", BACKENDS)
def test_attitude_hold_and_comparison(backend, tmp_path):
    _, s = fly("attitude_hold.toml", tmp_path, f"sim.backend={backend}")
    assert s["status"] == "completed"
    for ax in ("phi", "theta", "beta"):
        assert s["attitude"][ax]["steady_error_rad"] < 0.01
        assert s["attitude"][ax]["max_abs_error_after_settling_rad"] < 0.01
    comp = s["comparison"]
    tot = comp["total_ise_rad2_s"]
    assert set(tot) == {"attitude_di", "classical"}
    assert comp["winner_by_ise"] == min(tot, key=tot.get)  # the verdict follows the numbers
    assert any(("wins" in h) for h in s["headline"])
    classical = json.loads((tmp_path / "compare_classical" / "summary.json").read_text())
    assert classical["controller"] == "classical" and classical["status"] == "completed"


@pytest.mark.parametrize("backend", BACKENDS)
def test_swarm_of_six(backend, tmp_path):
    _m, s = fly("swarm.toml", tmp_path, f"sim.backend={backend}")
    assert s["status"] == "completed" and len(s["members"]) >= 6
    met = s["metrics"]
    assert all(r["reached"] for r in met["waypoints"]["lead"])
    assert met["separation"]["min_distance_m"] > 10.0
    for rows in met["obstacles"]["per_member"].values():
        for r in rows:
            assert r["min_clearance_m"] > r["safety_radius_m"]
    for f in met["formation"].values():
        assert f["final_m"] < 30.0


def test_reproduce_quick_writes_the_report(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", "reproduce", "--out", str(tmp_path), "--quick"],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    report = (tmp_path / "report.md").read_text()
    for title in ("Rate tracking", "LOS waypoints", "formation and obstacle", "attitude hold"):
        assert title in report
    import re

    images = re.findall(r"\]\(([^)]+\.png)\)", report)
    assert len(images) > 20 and all((tmp_path / p).is_file() for p in images)


def test_path_preview_leads_the_waypoint_switch_on_jsbsim(tmp_path):
    """Issue 8 / paper Figs. 4a-4b: the response starts before the switch, earlier with n_h = 200."""
    base = ["sim.backend=jsbsim", "logging.every_n_steps=1", "logging.plots=false"]
    runs = {}
    for key, extra in (("hold", ['mpc.preview="hold"', "mpc.horizon=20"]), ("nh20", ["mpc.horizon=20"]),
                       ("nh200", ["mpc.horizon=200"])):  # fmt: skip
        _, s = fly("waypoints.toml", tmp_path / key, *base, *extra)
        assert s["status"] == "completed"
        assert max(r["miss_distance_m"] for r in s["metrics"]["waypoints"]["uav1"]) <= 15.0
        runs[key] = s["preview"]["first_switch"]
    assert runs["hold"]["lead_s"] < runs["nh20"]["lead_s"] < runs["nh200"]["lead_s"]
    assert runs["nh20"]["lead_s"] > 0.0  # the roll rate moves before the switch
    late20, late200 = (
        runs["nh20"]["max_surface_step_after_1s_rad"],
        runs["nh200"]["max_surface_step_after_1s_rad"],
    )
    assert late200["aileron_rad"] < late20["aileron_rad"] and late200["elevator_rad"] < late20["elevator_rad"]
