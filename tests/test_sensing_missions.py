"""Sensors and the EKF flown end to end: on JSBSim, sensor statistics from the log, the filter's
accuracy and consistency through the waypoint turns, a 10 s GPS loss; the formation on
estimates on the twin (slow)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2

from uav_jsbsim.mission import load_mission
from uav_jsbsim.sensing.metrics import estimation_metrics
from uav_jsbsim.sensing.settings import G0_M_S2
from uav_jsbsim.sim.runner import run_mission

pytestmark = pytest.mark.slow

OUTAGE_S = (40.0, 50.0)


@pytest.fixture(scope="module")
def waypoints_ekf(tmp_path_factory):
    """missions/waypoints.toml on Beard & McLain's sensors and the EKF, flown on for 100 s, every
    tick logged, GPS lost over 40-50 s."""
    m = load_mission(
        "waypoints.toml",
        [
            "sensors.model='beard_mclain'", "estimation.kind='ekf'", "sim.duration_s=100.0",
            "sim.stop_when_done=false", "logging.every_n_steps=1", "logging.plots=false",
            f"sensors.gps.outages_s=[[{OUTAGE_S[0]}, {OUTAGE_S[1]}]]",
        ],
    )  # fmt: skip
    out = tmp_path_factory.mktemp("waypoints_ekf")
    result = run_mission(m, out, progress=False)
    return m, result, pd.read_csv(out / "log.csv")


def test_sensor_statistics_from_the_log(waypoints_ekf):
    """100 s of meas_ minus truth: deviations within 10 % of the settings, the rates as configured."""
    _, _, log = waypoints_ekf
    rho0 = 1.1117  # the 1976 standard atmosphere at the mission's 1000 m (kg/m^3)
    e = {c: (log[f"meas_{c}"] - log[c]).to_numpy() for c in ("p_rad_s", "q_rad_s", "r_rad_s", "vt_m_s")}
    for c in ("p_rad_s", "q_rad_s", "r_rad_s"):
        assert np.std(e[c]) == pytest.approx(math.radians(0.13), rel=0.10), c
    for c in ("fx_m_s2", "fy_m_s2", "fz_m_s2"):
        assert np.std(log[f"meas_{c}"] - log[c]) == pytest.approx(0.0025 * G0_M_S2, rel=0.10), c
    assert np.std(log.meas_baro_z_m - log.z_m) == pytest.approx(10.0 / (rho0 * G0_M_S2), rel=0.10)
    assert np.std(e["vt_m_s"]) == pytest.approx(2.0 / (rho0 * 25.0), rel=0.10)
    assert np.std(log.meas_psi_rad - log.psi_rad) == pytest.approx(math.radians(0.03), rel=0.10)
    # GPS: one fix a second (held between fixes, NaN when lost), B&M's Gauss-Markov innovations
    fixes = log[log.meas_x_m.diff().fillna(1.0) != 0.0].dropna(subset=["meas_x_m"])
    assert len(fixes) == pytest.approx(100 - 10, abs=1)
    assert np.all(np.isnan(log.meas_x_m[(log.t_s >= OUTAGE_S[0] + 1) & (log.t_s < OUTAGE_S[1])]))
    dv = (fixes[["meas_vn_m_s", "meas_ve_m_s", "meas_vd_m_s"]].to_numpy()
          - fixes[["vn_m_s", "ve_m_s", "vd_m_s"]].to_numpy())  # fmt: skip
    assert np.std(dv) == pytest.approx(0.05, rel=0.10)
    nu = fixes[["meas_x_m", "meas_y_m"]].to_numpy() - fixes[["x_m", "y_m"]].to_numpy()
    t = fixes.t_s.to_numpy()
    step = np.diff(t) == 1.0
    innov = nu[1:][step] - math.exp(-1.0 / 1100.0) * nu[:-1][step]
    assert np.std(innov) == pytest.approx(0.21, rel=0.10)
    assert log.meas_p_rad_s.diff().ne(0.0).mean() > 0.99  # the IMU samples every 5 ms tick


def test_ekf_accuracy_through_the_turns(waypoints_ekf):
    """Before the GPS loss: roll and pitch RMS at most 1 deg, heading 3 deg, horizontal position 1.5 m."""
    _, result, log = waypoints_ekf
    assert result.summary["status"] == "completed"
    m = estimation_metrics(log[log.t_s < OUTAGE_S[0]])["uav1"]
    assert m["phi_deg"]["rms"] <= 1.0 and m["theta_deg"]["rms"] <= 1.0
    assert m["psi_deg"]["rms"] <= 3.0
    assert m["horizontal_m"]["rms"] <= 1.5
    assert "estimation" in result.summary["metrics"]


def test_ekf_is_consistent(waypoints_ekf):
    """NEES before the GPS loss. Attitude, averaged over 1 s blocks (its errors are correlated over
    about a GPS period): the mean lies within the two-sided 99 % chi-square bounds of 40 independent
    3-dof samples. Position: its error is mostly the GPS's Gauss-Markov error, one realisation
    correlated over the whole flight (1100 s), so a single run gives about one independent sample:
    the filter must not be overconfident (95 % of the rows within the 99 % bound, 11.34) nor wildly
    pessimistic (mean above 0.5)."""
    _, _, log = waypoints_ekf
    before = log[log.t_s < OUTAGE_S[0]]
    n = 40
    lo, hi = chi2.ppf(0.005, 3 * n) / n, chi2.ppf(0.995, 3 * n) / n
    blocks = before.groupby(before.t_s.astype(int)).est_nees_att.mean()
    assert lo <= blocks.mean() <= hi, (blocks.mean(), lo, hi)
    pos = before.est_nees_pos
    assert (pos <= chi2.ppf(0.99, 3)).mean() >= 0.95
    assert pos.mean() > 0.5


def test_gps_loss_stays_bounded_and_recovers(waypoints_ekf):
    """10 s without GPS: dead reckoning on the IMU, baro and pitot keeps the horizontal error below
    5 m; within 10 s of the first fix back it is again within 1.5 m, and the filter knew (3 sigma)."""
    _, _, log = waypoints_ekf
    err = np.hypot(log.est_x_m - log.x_m, log.est_y_m - log.y_m)
    during = (log.t_s >= OUTAGE_S[0]) & (log.t_s < OUTAGE_S[1] + 1.0)
    assert err[during].max() < 5.0
    sd = np.hypot(log.est_sd_x_m, log.est_sd_y_m)
    assert (err[during] <= 3.0 * sd[during] + 0.5).all()
    recovered = (log.t_s >= OUTAGE_S[1] + 10.0) & (log.t_s < OUTAGE_S[1] + 20.0)
    assert err[recovered].max() < 1.5
    att = np.degrees(np.abs(np.angle(np.exp(1j * (log.est_phi_rad - log.phi_rad)))))
    assert att[during].max() < 2.0


def test_formation_on_estimates(tmp_path):
    """missions/formation_sensors.toml (formation_obstacle on sensors + one EKF per member, the slave's
    law reading the master's estimate) keeps the issue's margins: clearance >= 60 m, separation
    >= 35 m, slot error <= 25 m while avoiding and <= 3 m at the end, waypoints within 25 m.

    Flown on the twin (the same airframe, read from the same aircraft file, at a fraction of the
    cost): what this proves is the formation laws flying on estimates. The sensors and the filter
    on JSBSim are the waypoint flight above; docs/sensing.md gives this mission's JSBSim figures."""
    m = load_mission("formation_sensors.toml", ["logging.plots=false", "sim.backend='twin'"])
    result = run_mission(m, tmp_path, progress=False)
    s = result.summary
    log = pd.read_csv(tmp_path / "log.csv")
    assert s["status"] == "completed"
    metrics = s["metrics"]
    for member, rows in metrics["waypoints"].items():
        assert len(rows) == 3 and max(r["miss_distance_m"] for r in rows) <= 25.0, (member, rows)
    for rows in metrics["obstacles"]["per_member"].values():
        assert rows[0]["min_clearance_m"] >= 60.0
    assert metrics["separation"]["min_distance_m"] >= 35.0
    obstacle = np.asarray(m.obstacles[0].position_m)
    d = np.linalg.norm(log[["x_m", "y_m", "z_m"]].to_numpy() - obstacle, axis=1)
    near = pd.Series(d, index=log.t_s).groupby(level=0).min()
    avoiding = log[(log.member == "slave") & log.t_s.isin(near.index[near < 250.0])]
    assert len(avoiding) > 50
    # the slot error from the true positions (the log's slot_err_m is what the slave's law saw)
    from uav_jsbsim.guidance.slots import slot_positions_ned_m

    master = log[log.member == "master"].set_index("t_s")
    slave = log[log.member == "slave"].set_index("t_s")
    pos = master[["x_m", "y_m", "z_m"]].to_numpy()
    slot = slot_positions_ned_m(
        pos, master.psi_rad.to_numpy(), [m.members[1].slot_offset_m], m.formation.slot_frame
    )
    err = np.linalg.norm(slave[["x_m", "y_m", "z_m"]].to_numpy() - np.reshape(slot, pos.shape), axis=1)
    during = master.index.isin(avoiding.t_s)
    assert err[during].max() <= 25.0
    assert err[-1] <= 3.0
    est = metrics["estimation"]
    assert set(est) == {"master", "slave"}
    assert all(e["phi_deg"]["rms"] <= 1.0 and e["horizontal_m"]["rms"] <= 1.5 for e in est.values())


def test_specific_force_of_both_backends_in_trimmed_flight():
    """Trimmed level flight: the accelerometers' input is -gravity in body axes, (g sin theta, 0,
    -g cos theta), on JSBSim (its forces over its mass) and on the twin (from its derivative)."""
    from uav_jsbsim.sim.assemble import build_backend, initial_conditions

    for backend_name in ("jsbsim", "twin"):
        m = load_mission("waypoints.toml", [f"sim.backend='{backend_name}'"])
        backend = build_backend(m)
        x0, u0, _ = initial_conditions(m, backend)
        x = backend.reset(x0, u0)
        for _ in range(20):
            x = backend.step(u0)
        f = backend.specific_force_body_m_s2[0]
        g = 9.8035  # flat earth's gravity 1000 m above MSL (GM / (R + h)^2)
        theta = x[0, 7]
        assert f == pytest.approx([g * math.sin(theta), 0.0, -g * math.cos(theta)], abs=0.02), backend_name
        backend.close()
