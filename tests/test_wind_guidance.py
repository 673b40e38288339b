"""Guidance in wind: the LOS and formation laws steer the ground track, fed the wind each member felt.

Fast tests: the guidance laws by hand and in closed loop with point-mass kinematics over
moving air (perfect rate tracking), the loop's wind log group on the twin, the wind plot.
The JSBSim end-to-end missions are in test_wind_missions_e2e.py (slow).
"""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.los import LOSParams, los_command
from uav_jsbsim.guidance.pipeline import FormationGuidance, FormationParams
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.assemble import assemble
from uav_jsbsim.sim.loop import AIR_COLUMNS
from uav_jsbsim.sim.metrics import air_metrics
from uav_jsbsim.sim.plots import PlotScene, plot_all, plot_wind
from uav_jsbsim.state import velocity_ned_m_s


def wind_from(speed_m_s: float, from_deg: float) -> np.ndarray:
    """Air velocity (NED) of a wind blowing FROM ``from_deg`` (computed here, not by the package)."""
    a = math.radians(from_deg + 180.0)  # it blows toward the opposite direction
    return np.array([speed_m_s * math.cos(a), speed_m_s * math.sin(a), 0.0])


def make_x(pos, psi=0.0, *, vt=25.0) -> np.ndarray:
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = vt
    x[:, 8] = psi
    return x


def kinematic_step(x, rates, v_ref, wind, dt):
    """Perfect rate tracking, 2 s airspeed lag, and motion over the ground = air velocity + wind."""
    x = x.copy()
    p, q, r = rates.T
    phi, th = x[:, 6], x[:, 7]
    x[:, 6] += (p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th)) * dt
    x[:, 7] += (q * np.cos(phi) - r * np.sin(phi)) * dt
    x[:, 8] += (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th) * dt
    x[:, 3] += (v_ref - x[:, 3]) / 2.0 * dt
    x[:, :3] += (velocity_ned_m_s(x) + wind) * dt
    return x


# --- the laws by hand -------------------------------------------------------------------------


def test_los_course_error_is_taken_from_the_ground_track():
    # Flying north at 25 m/s in a 10 m/s wind from the west: the ground track is
    # atan2(10, 25) = 21.8 deg east of north. A waypoint due north is 21.8 deg to the LEFT of
    # the track, though dead ahead of the nose.
    x = make_x([0.0, 0.0, -50.0])
    wind = wind_from(10.0, 270.0)
    v_ground = velocity_ned_m_s(x) + wind
    wp = [[1000.0, 0.0, -50.0]]
    air = los_command(x, wp)
    ground = los_command(x, wp, v_ground_ned_m_s=v_ground)
    assert air.chi_err_rad[0] == pytest.approx(0.0, abs=1e-12)
    assert ground.chi_err_rad[0] == pytest.approx(-math.atan2(10.0, 25.0), abs=1e-12)
    assert ground.psi_dot_cmd_rad_s[0] < 0.0 and ground.phi_cmd_rad[0] < 0.0  # turn left, into the wind
    # The LOS angle of eq. (6) is the angle between the ground velocity and the line of sight.
    assert ground.eps_rad[0] == pytest.approx(math.atan2(10.0, 25.0), abs=1e-12)


def test_crab_angle_that_cancels_the_crosswind_asks_for_nothing():
    # Heading into the wind by asin(w/V) puts the ground track on the waypoint: no command.
    w, v = 8.0, 25.0
    crab = -math.asin(w / v)
    x = make_x([0.0, 0.0, -50.0], psi=crab, vt=v)
    v_ground = velocity_ned_m_s(x) + wind_from(w, 270.0)
    assert math.atan2(v_ground[0, 1], v_ground[0, 0]) == pytest.approx(0.0, abs=1e-12)  # the course
    cmd = los_command(x, [[2000.0, 0.0, -50.0]], v_ground_ned_m_s=v_ground)
    assert abs(cmd.chi_err_rad[0]) < 1e-12 and abs(cmd.psi_dot_cmd_rad_s[0]) < 1e-12


def formation_guidance(**lp) -> FormationGuidance:
    wps = [
        [(1050, 1050, -50), (3050, 3050, -50), (4050, 4050, -50)],
        [(1050, 1100, -50), (3050, 3100, -50), (4050, 4100, -50)],
    ]
    return FormationGuidance(
        WaypointManager(wps),
        LOSParams(**lp),
        FormationParams(leader_index=0, follower_correction="waypoint", obstacle_avoiders="all"),
        slots_m=[(0, 0, 0), (0, 50, 0)],
        obstacles_ned_m=[(2050, 2050, -50)],
        obstacle_radius_m=60.0,
        airspeed_m_s=25.0,
    )


def _same(a, b) -> None:
    assert a.diagnostics.keys() == b.diagnostics.keys()
    np.testing.assert_array_equal(a.rates_rad_s, b.rates_rad_s)
    np.testing.assert_array_equal(a.airspeed_m_s, b.airspeed_m_s)
    for k in a.diagnostics:
        np.testing.assert_array_equal(a.diagnostics[k], b.diagnostics[k], err_msg=k)


def test_still_air_and_heading_track_ignore_the_wind_bit_for_bit():
    rng = np.random.default_rng(3)
    x = make_x([(1800, 1850, -52), (1790, 1905, -49)], psi=0.7)
    x[:, 4:8] += rng.normal(0, 0.05, (2, 4))  # some alpha, beta, phi, theta
    wind = np.array([[-5.7, 5.7, 0.4], [-6.1, 5.2, -0.3]])
    none = formation_guidance().step(10.0, x)
    # Zero wind is still air, to the bit, for the waypoint, swarm and obstacle laws. (Slots
    # are the exception: given a wind, they are laid on the ground course, not on psi.)
    wps = [[(3050, 3050, -50)], [(3050, 3100, -50)]]
    free = [
        FormationGuidance(WaypointManager(wps), obstacles_ned_m=[(2050, 2050, -50)], airspeed_m_s=25.0)
        for _ in range(2)
    ]
    _same(free[0].step(10.0, x), free[1].step(10.0, x, np.zeros((2, 3))))
    heading = formation_guidance(track="heading").step(10.0, x, wind)
    _same(none, heading)  # "heading" steers the air-relative velocity, whatever the wind
    course = formation_guidance().step(10.0, x, wind)
    assert not np.array_equal(course.rates_rad_s, none.rates_rad_s)


def test_slots_sit_on_the_leaders_ground_track_in_wind():
    # Heading-frame slot 50 m to the right: in wind it is 50 m right of the leader's ground course.
    fp = FormationParams(leader_index=0, slot_frame="heading", follower_correction="waypoint")
    g = FormationGuidance(
        WaypointManager([[(5000, 0, -50)], [(5000, 50, -50)]]),
        LOSParams(),
        fp,
        slots_m=[(0, 0, 0), (0, 50, 0)],
        airspeed_m_s=25.0,
    )
    crab = -math.asin(8.0 / 25.0)
    x = make_x([(0, 0, -50), (0, 50, -50)], psi=crab)
    wind = np.tile(wind_from(8.0, 270.0), (2, 1))
    out = g.step(0.0, x, wind)
    d = out.diagnostics
    assert d["slot_x_m"][1] == pytest.approx(0.0, abs=1e-9)
    assert d["slot_y_m"][1] == pytest.approx(50.0, abs=1e-9)  # ground track is north: right is east
    assert d["slot_err_m"][1] == pytest.approx(0.0, abs=1e-9)
    # and the lookahead target of the follower lies ahead along the track (north), not the nose
    assert out.target_ned_m[1, 1] == pytest.approx(50.0, abs=1e-9)
    still = g.step(0.0, x)  # still air: the heading axes (the crabbed nose)
    assert still.diagnostics["slot_y_m"][1] == pytest.approx(50.0 * math.cos(crab), abs=1e-9)


def test_track_option_is_validated():
    with pytest.raises(UserError, match=r"guidance\.track"):
        LOSParams(track="ground")
    with pytest.raises(UserError, match=r"guidance\.track.*'course', 'heading'"):
        load_mission("waypoints.toml", ['guidance.track="nose"'])


# --- closed loop over moving air (kinematics) ----------------------------------------------------


def fly_waypoints(track: str, wind: np.ndarray, dt: float = 0.05) -> list[float]:
    """The waypoint mission's path in kinematics; the closest approach to each waypoint (m)."""
    wps = np.array([(500.0, 50.0, -50.0), (750.0, 60.0, -80.0)])
    wpm = WaypointManager([wps], acceptance_radius_m=30.0, switching="radius_or_plane")
    g = FormationGuidance(wpm, LOSParams(track=track), airspeed_m_s=25.0)
    x = make_x([100.0, 0.0, 0.0], psi=math.atan2(50.0, 400.0))
    track_m = [x[0, :3].copy()]
    for k in range(int(40 / dt)):
        out = g.step(k * dt, x, wind[None, :])
        x = kinematic_step(x, out.rates_rad_s, out.airspeed_m_s, wind[None, :], dt)
        track_m.append(x[0, :3].copy())
    assert wpm.finished[0]
    a, b = np.array(track_m[:-1]), np.array(track_m[1:])
    misses = []
    for w in wps:  # closest approach on the straight segments between samples
        ab = b - a
        s = np.clip(np.einsum("ki,ki->k", w - a, ab) / np.maximum(np.einsum("ki,ki->k", ab, ab), 1e-12), 0, 1)
        misses.append(float(np.linalg.norm(a + s[:, None] * ab - w, axis=1).min()))
    return misses


def test_course_guidance_passes_the_waypoints_in_a_crosswind_heading_guidance_misses():
    wind = wind_from(8.0, 270.0)
    course = fly_waypoints("course", wind)
    heading = fly_waypoints("heading", wind)
    still = fly_waypoints("course", np.zeros(3))
    assert len(course) == len(heading) == len(still) == 2
    # Steering the ground track puts it through the waypoints as in still air ...
    assert max(course) < 2.0 and max(still) < 2.0
    # ... pointing the nose at them lets the wind carry the aircraft downwind (east) of the line.
    assert max(heading) > 15.0


def test_formation_with_obstacle_in_crosswind_closed_loop():
    """The formation_wind geometry in kinematics: 8 m/s from the north-west, across the path."""
    wind = np.tile(wind_from(8.0, 315.0), (2, 1))
    result = {}
    for track in ("course", "heading"):
        g = formation_guidance(track=track)
        x = make_x([(50, 50, -50), (50, 100, -50)], psi=math.pi / 4)
        dt, clearance, separation, off_line = 0.2, np.full(2, np.inf), np.inf, 0.0
        miss = np.full(3, np.inf)  # the master's closest approach to each of its waypoints
        wps = g.waypoints.waypoints_ned_m[0]
        for k in range(int(260 / dt)):
            out = g.step(k * dt, x, wind)
            clearance = np.minimum(clearance, out.diagnostics["obstacle_clearance_m"])
            separation = min(separation, out.diagnostics["nn_distance_m"].min())
            miss = np.minimum(miss, np.linalg.norm(wps - x[0, :3], axis=1))
            if k * dt < 90.0:  # before the obstacle: the master's distance from its line x = y
                off_line = max(off_line, abs(x[0, 0] - x[0, 1]) / math.sqrt(2.0))
            x = kinematic_step(x, out.rates_rad_s, out.airspeed_m_s, wind, dt)
        result[track] = (g.waypoints.finished.all(), clearance, separation, miss, off_line)
    finished, clearance, separation, miss, off_line = result["course"]
    assert finished and clearance.min() > 60.0 and separation > 25.0
    assert miss.max() < 6.0  # 25 m/s x 0.2 s steps: within about a step of each waypoint
    assert off_line < 20.0  # the drift of the start-up turn, then straight to the waypoint
    # Pointing the nose at the waypoints is pursuit in a current: the wind carries the master
    # ~170 m off its line before it curls back to the waypoint, and the pair closes within 25 m.
    _, _, separation_h, miss_h, off_line_h = result["heading"]
    assert off_line_h > 100.0 and separation_h < 25.0 and miss_h.max() > 2.0 * miss.max()


# --- the loop: wind handed to the references, logged ---------------------------------------------


class KeptStream(io.StringIO):
    """A log stream whose text survives the logger closing it."""

    def close(self) -> None:
        self.text = self.getvalue()
        super().close()


def short_run(*overrides: str) -> tuple[pd.DataFrame, object]:
    m = load_mission(
        "waypoints.toml",
        [
            "sim.backend=twin",
            "sim.duration_s=2",
            "logging.plots=false",
            "logging.solve_time=false",
            "logging.every_n_steps=10",
            *overrides,
        ],
    )
    buf = KeptStream()
    sim, _ = assemble(m, None, log_stream=buf)
    outcome = sim.run()
    assert outcome.status.value == "timed_out", outcome.reason  # 2 s: the waypoints are far
    return pd.read_csv(io.StringIO(buf.text)), sim


def test_windy_log_has_the_wind_ground_speed_and_course_still_air_has_none():
    still, _ = short_run()
    assert not set(AIR_COLUMNS) & set(still.columns)
    log, _ = short_run("wind.speed_m_s=8", "wind.from_deg=270")
    w = wind_from(8.0, 270.0)
    np.testing.assert_allclose(
        log[["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]], np.tile(w, (len(log), 1)), atol=1e-12
    )
    x = log[
        [
            "x_m",
            "y_m",
            "z_m",
            "vt_m_s",
            "alpha_rad",
            "beta_rad",
            "phi_rad",
            "theta_rad",
            "psi_rad",
            "p_rad_s",
            "q_rad_s",
            "r_rad_s",
        ]
    ].to_numpy()
    v_ground = velocity_ned_m_s(x) + w
    np.testing.assert_allclose(log.groundspeed_m_s, np.linalg.norm(v_ground, axis=1), rtol=1e-9)
    np.testing.assert_allclose(log.course_rad, np.arctan2(v_ground[:, 1], v_ground[:, 0]), atol=1e-9)
    # the logged track is the ground track: position differences match the logged ground velocity
    dt = np.diff(log.t_s.to_numpy())
    v_fd = np.diff(log[["x_m", "y_m"]].to_numpy(), axis=0) / dt[:, None]
    v_mid = 0.5 * (v_ground[1:, :2] + v_ground[:-1, :2])
    np.testing.assert_allclose(v_fd, v_mid, atol=0.05)


def test_the_loop_hands_the_backends_wind_to_the_guidance():
    class Spy:
        def __init__(self, inner):
            self.inner, self.winds = inner, []

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def update(self, k, t_s, x, wind_ned_m_s=None):
            self.winds.append(None if wind_ned_m_s is None else wind_ned_m_s.copy())
            return self.inner.update(k, t_s, x, wind_ned_m_s)

    for overrides, expect in (((), None), (("wind.speed_m_s=6", "wind.from_deg=180"), wind_from(6, 180))):
        m = load_mission(
            "waypoints.toml", ["sim.backend=twin", "sim.duration_s=0.05", "logging.plots=false", *overrides]
        )
        sim, _ = assemble(m, None, log_stream=io.StringIO())
        sim.references = spy = Spy(sim.references)
        sim.run()
        assert len(spy.winds) == m.sim.n_steps + 1
        if expect is None:
            assert all(w is None for w in spy.winds)
        else:
            for w in spy.winds:
                np.testing.assert_allclose(w, expect[None, :], atol=1e-12)


def test_track_option_changes_a_windy_run_and_not_a_still_one():
    a, _ = short_run("wind.speed_m_s=8", "wind.from_deg=270")
    b, _ = short_run("wind.speed_m_s=8", "wind.from_deg=270", 'guidance.track="heading"')
    assert not np.array_equal(a.p_ref_rad_s, b.p_ref_rad_s)
    c, _ = short_run()
    d, _ = short_run('guidance.track="heading"')
    pd.testing.assert_frame_equal(c, d)


# --- airspeed-hold metric and the wind plot -------------------------------------------------------


def synthetic_wind_log() -> pd.DataFrame:
    t = np.arange(0.0, 20.0, 0.1)
    frames = []
    for k, name in enumerate(("master", "slave")):
        e = np.where(np.arange(len(t)) % 10 == 0, 3.5 + k, 0.5)  # 10 % of samples outside +-3 m/s
        frames.append(
            pd.DataFrame(
                {
                    "t_s": t,
                    "member": name,
                    "x_m": 20 * t,
                    "y_m": 50.0 * k + 8 * t,
                    "z_m": -50.0,
                    "vt_m_s": 25.0 + e,
                    "vt_ref_m_s": 25.0,
                    "psi_rad": -0.3 + 0.01 * t,
                    "wind_n_m_s": -5.0 + np.sin(t),
                    "wind_e_m_s": 5.0 + k,
                    "wind_d_m_s": 0.2 * np.cos(t),
                    "groundspeed_m_s": 24.0 + 0.1 * t,
                    "course_rad": np.mod(0.4 * t, 2 * np.pi) - np.pi,
                }
            )
        )
    return pd.concat(frames).sort_values("t_s", kind="stable").reset_index(drop=True)


def test_air_metrics_count_the_airspeed_band():
    log = synthetic_wind_log()
    air = air_metrics(log)
    m = air["per_member"]["master"]
    assert air["airspeed_band_m_s"] == 3.0
    assert m["airspeed_within_band_fraction"] == pytest.approx(0.9)
    assert m["airspeed_error_max_m_s"] == pytest.approx(3.5)
    assert m["airspeed_error_rms_m_s"] == pytest.approx(math.sqrt(0.1 * 3.5**2 + 0.9 * 0.5**2))
    assert air["per_member"]["slave"]["wind_mean_ned_m_s"][1] == pytest.approx(6.0)


def test_wind_plot_draws_the_logged_wind_ground_speed_and_course():
    log = synthetic_wind_log()
    fig = plot_wind(log)
    axes = fig.axes
    assert len(axes) == 5
    for k, name in enumerate(("master", "slave")):
        tr = log[log.member == name]
        for ax, col in zip(axes[:3], ("wind_n_m_s", "wind_e_m_s", "wind_d_m_s"), strict=True):
            (line,) = [ln for ln in ax.get_lines() if ln.get_label() == name]
            np.testing.assert_array_equal(line.get_ydata(), tr[col].to_numpy())
            assert line.get_color() == f"C{k}"
        (gs,) = [ln for ln in axes[3].get_lines() if ln.get_label() == name]
        (vt,) = [ln for ln in axes[3].get_lines() if ln.get_label() == f"{name} airspeed"]
        np.testing.assert_array_equal(gs.get_ydata(), tr.groundspeed_m_s.to_numpy())
        np.testing.assert_array_equal(vt.get_ydata(), tr.vt_m_s.to_numpy())
        (chi,) = [ln for ln in axes[4].get_lines() if ln.get_label() == name]
        (psi,) = [ln for ln in axes[4].get_lines() if ln.get_label() == f"{name} heading"]
        # course in degrees, unwrapped: no jump of 360 deg
        np.testing.assert_allclose(chi.get_ydata(), np.degrees(np.unwrap(tr.course_rad.to_numpy())))
        assert np.abs(np.diff(chi.get_ydata())).max() < 10.0
        np.testing.assert_allclose(psi.get_ydata(), np.degrees(tr.psi_rad.to_numpy()))


def test_plot_all_adds_the_wind_plot_when_asked(tmp_path):
    # (without ``wind``, test_plots checks that plot_all writes exactly the seven still-air figures)
    log = synthetic_wind_log()
    paths = plot_all(log, tmp_path, PlotScene(wind=True))
    assert set(paths) == {
        "trajectory_3d",
        "top_view",
        "clearance",
        "rates",
        "controls",
        "air_data",
        "attitude",
        "wind",
    }
    assert paths["wind"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
