"""Missions in wind on JSBSim, end to end (slow): course guidance in a crosswind, formation_wind.toml.

JSBSim applies the air (its FGWinds: steady wind, one-minus-cosine gust, MIL-F-8785C Dryden
turbulence); the guidance sees only the wind each member felt, read back from JSBSim.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.assemble import assemble
from uav_jsbsim.sim.runner import run_mission

pytestmark = pytest.mark.slow

CROSSWIND = ["wind.speed_m_s=8", "wind.from_deg=270", "logging.plots=false", "sim.backend=jsbsim"]


def fly(name, out, *overrides):
    m = load_mission(name, list(overrides))
    return m, run_mission(m, out, progress=False).summary


def test_crosswind_waypoints_course_guidance_passes_within_15_m_heading_guidance_does_not(tmp_path):
    """waypoints.toml with a steady 8 m/s wind from the west, across its northward path."""
    _, course = fly("waypoints.toml", tmp_path / "course", *CROSSWIND)
    _, heading = fly("waypoints.toml", tmp_path / "heading", *CROSSWIND, 'guidance.track="heading"')
    rows_c = course["metrics"]["waypoints"]["uav1"]
    rows_h = heading["metrics"]["waypoints"]["uav1"]
    assert course["status"] == "completed"
    assert [r["reached"] for r in rows_c] == [True, True]
    assert max(r["miss_distance_m"] for r in rows_c) <= 15.0
    # Pointing the nose at the waypoints: the wind carries the aircraft downwind (east) of them.
    assert max(r["miss_distance_m"] for r in rows_h) > 15.0
    log = pd.read_csv(tmp_path / "heading" / "log.csv")
    assert log.y_m.max() > 60.0 + 15.0  # east of both waypoints (y = 50, 60 m) by more than 15 m
    # Both flew in the air JSBSim was given: 8 m/s toward the east, read back from FGWinds.
    np.testing.assert_allclose(log[["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]].mean(), [0.0, 8.0, 0.0],
                               atol=1e-6)  # fmt: skip


@pytest.fixture(scope="module")
def formation_wind(tmp_path_factory):
    out = tmp_path_factory.mktemp("formation_wind")
    mission = load_mission("formation_wind.toml")
    summary = run_mission(mission, out, progress=False).summary
    return mission, summary, pd.read_csv(out / "log.csv")


def test_formation_wind_on_jsbsim_meets_the_issue_criteria(formation_wind):
    mission, s, _log = formation_wind
    assert mission.sim.backend == "jsbsim"
    assert mission.controller.kind == "indi_mpc"  # seeds 0-9 hold every criterion (docs/wind.md)
    assert s["status"] == "completed", s["detail"]
    m = s["metrics"]
    for member, rows in m["waypoints"].items():
        assert len(rows) == 3, member
        assert all(r["reached"] and r["miss_distance_m"] <= 30.0 for r in rows), (member, rows)
    for member, rows in m["obstacles"]["per_member"].items():
        assert rows[0]["min_clearance_m"] >= 60.0, member
    assert m["separation"]["min_distance_m"] >= 25.0
    for member, air in m["air"]["per_member"].items():
        assert air["airspeed_within_band_fraction"] >= 0.95, (member, air)
    assert "wind.png" in s["plots"]


def test_formation_wind_flew_in_the_wind_and_turbulence_it_asked_for(formation_wind):
    mission, _s, log = formation_wind
    w = mission.wind
    steady = np.array(w.steady_ned_m_s)
    gust = w.gusts[0]
    for _name, tr in log.groupby("member"):
        wind = tr[["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]].to_numpy()
        t = tr.t_s.to_numpy()
        calm = (t < gust.start_s) | (t > gust.end_s)
        # Outside the gust the mean is the steady wind: turbulence has zero mean (a ~250 s sample of
        # a process with a ~20 s correlation time: ~12 independent values, sigma / sqrt(12) ~ 0.9 m/s).
        np.testing.assert_allclose(wind[calm].mean(axis=0), steady, atol=2.7)
        # moderate turbulence at ~1050 m above the ground: MIL-F-8785C Fig. 7, curve 1e-3,
        # sigma ~ 10.4 ft/s = 3.2 m/s on each axis (JSBSim's table)
        sigma = wind[calm].std(axis=0)
        assert np.all((sigma > 1.5) & (sigma < 5.0)), sigma
    # the gust (JSBSim's cosine gust, checked against the project's field in test_wind_jsbsim) came
    # while the avoidance acted: somebody was inside the 250 m trigger
    during = log[(log.t_s >= gust.start_s) & (log.t_s <= gust.end_s)]
    assert during.law_obstacle.astype(bool).any()


def _short_log(*overrides: str) -> pd.DataFrame:
    m = load_mission("formation_wind.toml", ["sim.duration_s=15", "logging.solve_time=false", *overrides])

    class Kept(io.StringIO):
        def close(self) -> None:
            self.text = self.getvalue()
            super().close()

    buf = Kept()
    sim, _ = assemble(m, None, log_stream=buf)
    sim.run()
    return pd.read_csv(io.StringIO(buf.text))


def test_formation_wind_same_seed_same_log_other_seed_other_log():
    a = _short_log()
    b = _short_log()
    c = _short_log("seed=1")
    pd.testing.assert_frame_equal(a, b)
    assert a.shape == c.shape
    assert not np.array_equal(a.wind_n_m_s.to_numpy(), c.wind_n_m_s.to_numpy())
    assert not np.array_equal(a.x_m.to_numpy(), c.x_m.to_numpy())
