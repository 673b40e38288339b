"""Metrics on synthetic trajectories with answers computed by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.sim.metrics import (
    compute_metrics,
    formation_metrics,
    obstacle_metrics,
    separation_metrics,
    settling_time,
    tracking_metrics,
    waypoint_metrics,
)


def tidy(t: np.ndarray, tracks: dict[int, np.ndarray], **columns: dict[int, np.ndarray]) -> pd.DataFrame:
    """Tidy log from per-member (T, 3) positions and optional per-member columns."""
    frames = []
    for m, pos in tracks.items():
        df = pd.DataFrame({"t_s": t, "member": m, "x_m": pos[:, 0], "y_m": pos[:, 1], "z_m": pos[:, 2]})
        for name, per_member in columns.items():
            df[name] = per_member[m]
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def line(t: np.ndarray, start, velocity) -> np.ndarray:
    return np.asarray(start, float) + t[:, None] * np.asarray(velocity, float)


def test_waypoint_pass_known_miss_and_time() -> None:
    # 25 m/s north, 20 m east of the waypoint at x = 500: closest 20 m at t = 20 s; coarse 0.7 s logging
    t = np.arange(0.0, 40.0, 0.7)
    log = tidy(t, {0: line(t, (0, 20, -50), (25, 0, 0))})
    rows = waypoint_metrics(log, [[(500, 0, -50)]], acceptance_radius_m=30.0)["0"]
    assert rows[0]["miss_distance_m"] == pytest.approx(20.0)
    assert rows[0]["t_closest_s"] == pytest.approx(20.0)
    # entering the 30 m sphere: x = 500 - sqrt(30^2 - 20^2)
    assert rows[0]["t_accept_s"] == pytest.approx((500 - math.sqrt(500)) / 25)
    assert rows[0]["reached"]


def test_waypoints_in_sequence_and_missed() -> None:
    t = np.arange(0.0, 60.0, 0.5)
    log = tidy(t, {0: line(t, (0, 0, 0), (10, 0, 0))})
    rows = waypoint_metrics(log, {0: [(100, 5, 0), (300, -8, 0), (200, 100, 0)]})["0"]
    assert [r["miss_distance_m"] for r in rows[:2]] == pytest.approx([5.0, 8.0])
    assert [r["t_closest_s"] for r in rows[:2]] == pytest.approx([10.0, 30.0])
    # the third one lies behind the second pass: closest is right after t = 30 s, never accepted
    assert rows[2]["miss_distance_m"] == pytest.approx(math.hypot(100, 100))
    assert not rows[2]["reached"] and rows[2]["t_accept_s"] is None


def test_waypoint_windows_from_wp_index() -> None:
    t = np.arange(0.0, 40.0, 1.0)
    pos = line(t, (0, 3, 0), (10, 0, 0))
    wp_index = (t >= 8).astype(int) + (t >= 28).astype(int)  # switched on the 30 m radius
    log = tidy(t, {0: pos}, wp_index={0: wp_index})
    rows = waypoint_metrics(log, [[(100, 0, 0), (300, 0, 0)]])["0"]
    assert rows[0]["t_switch_s"] == 8.0 and rows[1]["t_switch_s"] == 28.0
    # the 30 m sphere is entered at x = 100 - sqrt(30^2 - 3^2) (the log is linear between samples)
    assert rows[0]["t_accept_s"] == pytest.approx((100 - math.sqrt(891)) / 10)
    assert rows[0]["miss_distance_m"] == pytest.approx(3.0)  # closest approach just after the switch
    assert [r["outcome"] for r in rows] == ["reached", "reached"]


def _passed_far_log() -> pd.DataFrame:
    """North at 20 m/s, 57.8 m east of the waypoint (2000, 0); the manager switches on its plane."""
    t = np.arange(0.0, 150.0, 0.5)
    pos = line(t, (0, 57.8, -50), (20, 0, 0))
    return tidy(t, {0: pos}, wp_index={0: (t >= 100.0).astype(int)})


def test_a_waypoint_passed_outside_the_radius_is_not_reached():
    """The switch happened (plane crossed) but the closest approach was 57.8 m > 30 m: passed, a miss."""
    rows = waypoint_metrics(_passed_far_log(), [[(2000, 0, -50)]], acceptance_radius_m=30.0)["0"]
    (r,) = rows
    assert r["miss_distance_m"] == pytest.approx(57.8)
    assert r["t_switch_s"] == 100.0 and r["t_accept_s"] is None
    assert r["outcome"] == "passed" and r["reached"] is False


def test_summary_text_metrics_and_wp_missed_count_the_same_misses():
    """The formation_wind seed-2 contradiction: 'reached' under a 30 m radius with a 57.8 m miss."""
    from uav_jsbsim.campaign.rows import row_metrics
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.sim.summary import _waypoint_headline

    wps = {"slave": waypoint_metrics(_passed_far_log(), [[(2000, 0, -50)]], acceptance_radius_m=30.0)["0"]}
    # two more waypoints of the same member: reached at 12 m, and still ahead when the run ends
    t = np.arange(0.0, 150.0, 0.5)
    near = waypoint_metrics(tidy(t, {0: line(t, (0, 12, -50), (20, 0, 0))}), [[(2000, 0, -50)]])["0"]
    never = waypoint_metrics(tidy(t, {0: line(t, (0, 0, -50), (20, 0, 0))}), [[(5000, 0, -50)]])["0"]
    wps["slave"] += near + never
    assert [r["outcome"] for r in wps["slave"]] == ["passed", "reached", "not_reached"]
    text = _waypoint_headline(wps, 30.0)
    assert "member slave: 1/3 reached, 1 passed outside the radius, 1 not reached" in text
    assert "acceptance radius 30 m" in text and "3/3" not in text
    summary = {"metrics": {"waypoints": wps}}
    assert sum(not r["reached"] for r in wps["slave"]) == 2
    assert row_metrics(summary, load_mission("waypoints.toml"))["wp_missed"] == 2.0


def test_crossing_members_known_minimum_distance() -> None:
    # A: north at 20 m/s from (-400, 0); B: east at 15 m/s from (50, -300);
    # A - B = (-450 + 20t, 300 - 15t): minimum at t = 13500/625 = 21.6 s, |(-18, -24)| = 30 m
    t = np.arange(0.0, 50.0, 0.3)
    tracks = {
        0: line(t, (-400, 0, -50), (20, 0, 0)),
        1: line(t, (50, -300, -50), (0, 15, 0)),
        2: line(t, (5000, 5000, -50), (0, 0, 0)),
    }
    out = separation_metrics(tidy(t, tracks), min_separation_m=10.0)
    assert out["min_distance_m"] == pytest.approx(30.0)
    assert out["t_s"] == pytest.approx(21.6)
    assert out["pair"] == ["0", "1"]
    assert set(out["pairs"]) == {"0-1", "0-2", "1-2"}
    assert out["violated"] is False


def test_circle_around_obstacle_known_clearance() -> None:
    # circle of radius 300 about the origin at 25 m/s starting at angle pi/2; obstacle at (100, 0):
    # clearance 200 m at angle 0 (= 2 pi), i.e. t = 1.5 pi / omega
    omega = 25.0 / 300.0
    t = np.arange(0.0, 2 * math.pi / omega, 0.1)
    ang = math.pi / 2 + omega * t
    pos = np.stack([300 * np.cos(ang), 300 * np.sin(ang), np.full_like(t, -50)], axis=1)
    log = tidy(t, {0: pos})
    out = obstacle_metrics(log, [(100, 0, -50), (0, 0, -50)], safety_radius_m=[150.0, 310.0])
    first, centre = out["per_member"]["0"]
    assert first["min_clearance_m"] == pytest.approx(200.0, abs=1e-2)
    assert first["t_s"] == pytest.approx(1.5 * math.pi / omega, abs=0.05)
    assert first["margin_m"] == pytest.approx(50.0, abs=1e-2) and not first["violated"]
    assert centre["min_clearance_m"] == pytest.approx(300.0, abs=1e-2) and centre["violated"]
    assert out["min_clearance_m"] == pytest.approx(200.0, abs=1e-2) and out["obstacle"] == 0


def test_formation_error_constant_offset() -> None:
    t = np.arange(0.0, 30.0, 0.5)
    leader = line(t, (0, 0, -50), (25, 0, 0))
    slots = [(0, 0, 0), (0, 50, 0)]
    follower = leader + np.array([0, 50, 0]) + np.array([3.0, 4.0, 0.0])  # 5 m off its slot
    out = formation_metrics(tidy(t, {0: leader, 1: follower}), 0, slots)
    assert list(out) == ["1"]
    assert out["1"]["rms_m"] == pytest.approx(5.0)
    assert out["1"]["max_m"] == pytest.approx(5.0)


def test_formation_error_heading_frame_linear_error() -> None:
    # leader flying east (psi = pi/2): slot [-50 forward, 30 right] = 50 m west and 30 m south
    t = np.linspace(0.0, 10.0, 1001)
    leader = line(t, (0, 0, -50), (0, 25, 0))
    err = np.stack([np.zeros_like(t), np.zeros_like(t), 0.2 * t], axis=1)  # grows 0 -> 2 m
    follower = leader + np.array([-30.0, -50.0, 0.0]) + err
    log = tidy(t, {0: leader, 1: follower}, psi_rad={0: np.full_like(t, math.pi / 2), 1: np.zeros_like(t)})
    out = formation_metrics(log, 0, {1: (-50, 30, 0)}, slot_frame="heading")["1"]
    assert out["max_m"] == pytest.approx(2.0) and out["t_max_s"] == pytest.approx(10.0)
    assert out["rms_m"] == pytest.approx(2.0 / math.sqrt(3), rel=1e-4)  # RMS of a ramp
    assert out["mean_m"] == pytest.approx(1.0)


def test_tracking_errors() -> None:
    t = np.linspace(0.0, 10.0, 101)
    p_ref = np.sin(t)
    log = tidy(
        t,
        {0: np.zeros((101, 3))},
        p_rad_s={0: p_ref + 0.1},
        p_ref_rad_s={0: p_ref},
        q_rad_s={0: np.zeros(101)},
    )
    out = tracking_metrics(log)
    assert list(out) == ["p_rad_s"]
    assert out["p_rad_s"]["0"]["ise"] == pytest.approx(0.01 * 10.0)
    assert out["p_rad_s"]["0"]["rms"] == pytest.approx(0.1)
    assert out["p_rad_s"]["0"]["max_abs"] == pytest.approx(0.1)


def test_settling_time() -> None:
    t = np.arange(0.0, 20.0, 0.001)
    y = 1.0 - np.exp(-t / 2.0)
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(2.0 * math.log(50.0), abs=2e-3)
    assert settling_time(t, y, 1.0, 1.5) == 0.0
    assert math.isnan(settling_time(t, y, 2.0, 0.1))
    assert settling_time(t + 5.0, y, 1.0, 0.02, t_start_s=5.0) == pytest.approx(
        2.0 * math.log(50.0), abs=2e-3
    )


def test_controller_statistics_count_ticks_not_log_rows() -> None:
    from uav_jsbsim.control.base import StepInfo
    from uav_jsbsim.sim.loop import TickStats

    stats = TickStats()
    # Two members over three control ticks: statuses and times chosen by hand.
    for st, t in (([0, 1], [1e-4, 2e-3]), ([1, 2], [3e-3, 1e-3]), ([-1, 1], [0.0, 4e-3])):
        stats.add(StepInfo(np.array(t), np.array([3, 7]), np.array(st)))
    out = stats.as_dict()
    assert out["member_steps"] == 6
    assert out["status_counts"] == {"none": 1, "closed_form": 1, "solved": 3, "fallback": 1}
    assert out["fallback_fraction"] == pytest.approx(1 / 5)  # the STATUS_NONE member-step is excluded
    assert out["solve_time_s"]["mean"] == pytest.approx((1e-4 + 2e-3 + 3e-3 + 1e-3 + 4e-3) / 5)
    assert out["solve_time_s"]["max"] == pytest.approx(4e-3)
    # percentiles from the log-spaced histogram: within one bin (~6 %) of the exact value
    assert out["solve_time_s"]["p50"] == pytest.approx(2e-3, rel=0.07)
    assert out["iterations"]["max"] == 7


def test_compute_metrics_is_strict_json() -> None:
    t = np.arange(0.0, 20.0, 0.5)
    tracks = {0: line(t, (0, 0, -50), (25, 0, 0)), 1: line(t, (0, 50, -50), (25, 0, 0))}
    log = tidy(
        t, tracks, p_rad_s={0: np.zeros(40), 1: np.zeros(40)}, p_ref_rad_s={0: np.ones(40), 1: np.nan * t}
    )
    out = compute_metrics(
        log,
        waypoints_ned_m=[[(250, 0, -50), (9000, 0, -50)], [(250, 50, -50)]],
        obstacles_ned_m=[(200, 25, -50)],
        safety_radius_m=10.0,
        leader=0,
        slots_m=[(0, 0, 0), (0, 50, 0)],
        min_separation_m=10.0,
    )
    text = json.dumps(out, allow_nan=False)
    assert set(out) >= {"waypoints", "obstacles", "separation", "formation", "tracking", "duration_s"}
    assert out["formation"]["1"]["rms_m"] == pytest.approx(0.0)
    assert out["separation"]["min_distance_m"] == pytest.approx(50.0)
    assert out["tracking"]["p_rad_s"]["1"]["rms"] is None
    assert "NaN" not in text


def test_switch_response_lead_and_surface_steps() -> None:
    """A roll rate that starts moving 0.2 s before the waypoint switch has a lead of 0.2 s."""
    from uav_jsbsim.sim.metrics import switch_response_metrics

    t = np.round(np.arange(0.0, 10.0, 0.01), 10)
    p = np.where(t >= 4.8, 0.3 * (1.0 - np.exp(-(t - 4.8) / 0.3)), 0.0)  # onset 4.8 s
    wp = np.where(t >= 5.0, 1, 0)  # switch at 5.0 s
    ail = np.where(t >= 7.0, 0.01, 0.0)  # one step of 0.01 rad, inside the window
    log = tidy(t, {0: line(t, (0, 0, 0), (25, 0, 0))}, p_rad_s={0: p}, wp_index={0: wp},
               aileron_rad={0: ail}, elevator_rad={0: 0 * t}, rudder_rad={0: 0 * t})  # fmt: skip
    r = switch_response_metrics(log)
    assert r["t_switch_s"] == pytest.approx(5.0)
    # 5 % of the peak deviation (0.3 (1 - e^-26.7) ~ 0.3) is reached 0.3 ln(1/0.95) = 0.0154 s after onset
    assert r["lead_s"] == pytest.approx(0.2 - 0.02, abs=0.011)
    assert r["max_surface_step_rad"]["aileron_rad"] == pytest.approx(0.01)
    assert r["max_surface_step_rad"]["elevator_rad"] == 0.0
    no_switch = tidy(t, {0: line(t, (0, 0, 0), (25, 0, 0))}, p_rad_s={0: p}, wp_index={0: 0 * wp})
    assert switch_response_metrics(no_switch)["lead_s"] is None
