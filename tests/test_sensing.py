"""Sensors and the EKF against independent numbers: configured statistics, analytic flights, Riccati.

Every case drives :mod:`uav_jsbsim.sensing` directly with a known truth (no flight dynamics):
a fake backend hands the sensors the true specific force and wind.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from uav_jsbsim.sensing._jit_ekf import DIAG_NAMES, E_TH, X_Q
from uav_jsbsim.sensing.estimator import EstimatedSensing, TruthSensing
from uav_jsbsim.sensing.sensors import SensorSuite, SensorTiming
from uav_jsbsim.sensing.settings import G0_M_S2, EstimationSection, GpsSpec, ImuSpec, MagSpec, SensorsSection

RHO0 = 1.112  # kg/m^3, any density: the pressure sensors convert with it both ways
G = 9.80


class FakeBackend:
    """The two outputs the sensors read, set by the test."""

    def __init__(self, n: int = 1) -> None:
        self.n_members = n
        self.wind_ned_m_s = np.zeros((n, 3))
        self.specific_force_body_m_s2 = np.tile([0.0, 0.0, -G], (n, 1))


def _level(n: int = 1, vt: float = 25.0) -> np.ndarray:
    x = np.zeros((n, 12))
    x[:, 3] = vt
    x[:, 2] = -50.0
    return x


def _record(suite: SensorSuite, x: np.ndarray, f_b: np.ndarray, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """Measurements (ticks, N, 15) and flags (ticks, N, 4) of a constant truth."""
    meas = np.empty((ticks, *suite.meas.shape))
    flags = np.empty((ticks, *suite.flags.shape), dtype=np.int64)
    wind = np.zeros((x.shape[0], 3))
    for k in range(ticks):
        suite.measure(k, x, f_b, wind)
        meas[k] = suite.meas
        flags[k] = suite.flags
    return meas, flags


def test_sensor_noise_and_rates_match_the_settings():
    """100 s at 200 Hz: each white noise's deviation within 5 % of its setting, each sensor's rate exact."""
    s = SensorsSection(
        model="beard_mclain",
        imu=ImuSpec(rate_hz=100.0),
        gps=GpsSpec(rate_hz=5.0),
        mag=MagSpec(rate_hz=50.0, sigma_rad=0.01),
    )
    dt = 0.005
    suite = SensorSuite(s, SensorTiming(dt, RHO0), seed=3, n_members=2)
    x = _level(2)
    f_b = np.tile([0.0, 0.0, -G], (2, 1))
    meas, flags = _record(suite, x, f_b, 20000)
    imu = flags[:, :, 0] == 1
    assert imu.sum(axis=0).tolist() == [10000, 10000]  # 100 Hz over 100 s
    assert (flags[:, :, 1].sum(axis=0) == 500).all()  # GPS 5 Hz
    assert (flags[:, :, 2].sum(axis=0) == 20000).all()  # air data every tick
    assert (flags[:, :, 3].sum(axis=0) == 5000).all()  # mag 50 Hz
    gyro = meas[:, :, 0:3][imu] - x[0, 9:12]
    accel = meas[:, :, 3:6][imu] - f_b[0]
    assert np.std(gyro) == pytest.approx(math.radians(0.13), rel=0.05)  # Beard & McLain Table 7.1
    assert np.std(accel) == pytest.approx(0.0025 * G0_M_S2, rel=0.05)
    baro = meas[:, :, 12] - x[0, 2]
    assert np.std(baro) == pytest.approx(10.0 / (RHO0 * G0_M_S2), rel=0.05)  # 0.01 kPa over rho g
    pitot = meas[:, :, 13] - x[0, 3]
    assert np.std(pitot) == pytest.approx(2.0 / (RHO0 * 25.0), rel=0.05)  # d Va = d p / (rho Va)
    mag = meas[flags[:, :, 3] == 1][:, 14]
    assert np.std(mag) == pytest.approx(0.01, rel=0.05)
    gps = flags[:, :, 1] == 1
    v_err = meas[:, :, 9:12][gps] - [25.0, 0.0, 0.0]
    assert np.std(v_err) == pytest.approx(0.05, rel=0.05)


def test_gps_error_is_beard_mclain_gauss_markov():
    """At 1 Hz (B&M's T_s) the error's innovations nu[k+1] - exp(-k T) nu[k] have deviation sigma;
    with a short time constant the steady deviation and the correlation time follow too."""
    dt = 0.05
    s = SensorsSection(model="beard_mclain")
    suite = SensorSuite(s, SensorTiming(dt, RHO0), seed=1, n_members=1)
    x = _level()
    meas, flags = _record(suite, x, np.array([[0.0, 0.0, -G]]), 40000)  # 2000 s
    fix = meas[flags[:, 0, 1] == 1, 0, 6:9] - x[0, :3]
    assert len(fix) == 2000
    a = math.exp(-1.0 / 1100.0)
    innov = fix[1:] - a * fix[:-1]
    assert np.std(innov[:, :2]) == pytest.approx(0.21, rel=0.05)
    assert np.std(innov[:, 2]) == pytest.approx(0.40, rel=0.07)
    assert np.abs(fix[0]).max() < 3 * 0.40  # starts at zero, as mavsim_python's

    k_gps, rate = 1.0 / 5.0, 10.0
    s = SensorsSection(model="beard_mclain", gps=GpsSpec(rate_hz=rate, gm_k_per_s=k_gps))
    suite = SensorSuite(s, SensorTiming(dt, RHO0), seed=2, n_members=1)
    meas, flags = _record(suite, x, np.array([[0.0, 0.0, -G]]), 80000)  # 4000 s = 800 time constants
    nu = meas[flags[:, 0, 1] == 1, 0, 6:8] - x[0, :2]
    steady = 0.21 / math.sqrt(1.0 - math.exp(-2.0 * k_gps))  # B&M's sigma is eta's at T = 1 s
    assert np.std(nu) == pytest.approx(steady, rel=0.10)
    rho = np.mean(nu[1:] * nu[:-1]) / np.mean(nu * nu)
    tau_s = -(1.0 / rate) / math.log(rho)
    assert tau_s == pytest.approx(1.0 / k_gps, rel=0.10)


def test_imu_bias_gauss_markov_saturation():
    s = SensorsSection(
        model="beard_mclain",
        imu=ImuSpec(gyro_bias_sigma_rad_s=0.01, gyro_bias_tau_s=2.0, gyro_saturation_rad_s=1.0),
    )
    dt = 0.05
    suite = SensorSuite(s, SensorTiming(dt, RHO0), seed=4, n_members=1)
    x = _level()
    x[0, 9] = 3.0  # beyond the saturation
    bias = np.empty((40000, 3))
    wind = np.zeros((1, 3))
    for k in range(len(bias)):
        suite.measure(k, x, np.array([[0.0, 0.0, -G]]), wind)
        bias[k] = suite.state[0, :3]
        assert suite.meas[0, 0] == 1.0
    assert np.std(bias[:, 1:]) == pytest.approx(0.01, rel=0.10)
    rho = np.mean(bias[1:, 1:] * bias[:-1, 1:]) / np.mean(bias[:, 1:] ** 2)
    assert -dt / math.log(rho) == pytest.approx(2.0, rel=0.10)


def test_gps_latency_dropouts_outages():
    dt = 0.01
    gps = GpsSpec(rate_hz=2.0, gm_sigma_ne_m=0.0, gm_sigma_d_m=0.0, velocity_sigma_m_s=0.0, latency_s=0.2,
                  dropout_probability=0.3, outages_s=((20.0, 30.0),))  # fmt: skip
    suite = SensorSuite(SensorsSection(model="beard_mclain", gps=gps), SensorTiming(dt, RHO0), 5, 1)
    x = _level()
    wind = np.zeros((1, 3))
    got, lost_in_outage = [], 0
    for k in range(10000):  # 100 s, 200 fixes
        x[0, 0] = 25.0 * k * dt
        suite.measure(k, x, np.array([[0.0, 0.0, -G]]), wind)
        if suite.flags[0, 1]:
            got.append((k, suite.meas[0, 6]))
            lost_in_outage += 2000 <= k < 3020
    ks = np.array([k for k, _ in got])
    north = np.array([n for _, n in got])
    assert np.allclose(north, 25.0 * (ks - 20) * dt)  # the fix taken 0.2 s (20 ticks) earlier
    assert (ks % 50 == 20).all()
    assert lost_in_outage == 0
    outside = 180  # fixes outside the 10 s outage
    frac = 1 - len(got) / outside
    assert abs(frac - 0.3) < 3 * math.sqrt(0.3 * 0.7 / outside)


def test_seeds_repeat_and_members_differ():
    s = SensorsSection(model="beard_mclain")
    timing = SensorTiming(0.005, RHO0)
    x = _level(3)
    f_b = np.tile([0.0, 0.0, -G], (3, 1))
    a, _ = _record(SensorSuite(s, timing, 7, 3), x, f_b, 600)
    b, _ = _record(SensorSuite(s, timing, 7, 3), x, f_b, 600)
    c, _ = _record(SensorSuite(s, timing, 8, 3), x, f_b, 600)
    two, _ = _record(SensorSuite(s, timing, 7, 2), x[:2], f_b[:2], 600)
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.allclose(a[:, 0, :3], c[:, 0, :3])
    assert not np.allclose(a[:, 0, :3], a[:, 1, :3])
    assert np.array_equal(a[:, :2], two, equal_nan=True)  # member i's stream ignores how many there are


def _filter(est: EstimationSection | None = None, sensors: SensorsSection | None = None, dt: float = 0.01,
            n: int = 1) -> tuple[EstimatedSensing, FakeBackend]:  # fmt: skip
    backend = FakeBackend(n)
    sensors = sensors or SensorsSection(model="beard_mclain")
    est = est or EstimationSection(kind="ekf")
    return EstimatedSensing(backend, sensors, est, SensorTiming(dt, RHO0), 0, G), backend


def _roll_pitch_quat(phi: float, theta: float) -> np.ndarray:
    cf, sf, ct, st = math.cos(phi / 2), math.sin(phi / 2), math.cos(theta / 2), math.sin(theta / 2)
    return np.array([cf * ct, sf * ct, cf * st, -sf * st])


def test_stationary_attitude_from_gravity():
    """At rest and level, a filter started 3 deg off in roll and -2 deg in pitch finds the level
    attitude from the accelerometers' gravity alone (GPS velocity zero). A magnetometer of 0.3 deg:
    with the default 0.03 deg one, linearising its heading at the 3 deg roll error couples pitch and
    heading so tightly that 0.2 deg of the pitch error stays in the x accelerometer bias (at rest
    the two cannot be told apart)."""
    est = EstimationSection(kind="ekf", initial_attitude_sigma_rad=math.radians(3.0))
    f, _ = _filter(est, SensorsSection(model="beard_mclain", mag=MagSpec(sigma_rad=math.radians(0.3))))
    x = np.zeros((1, 12))
    x[0, 2] = -50.0
    f.reset(x)
    f.xs[0, X_Q : X_Q + 4] = _roll_pitch_quat(math.radians(3.0), math.radians(-2.0))
    for k in range(3000):  # 30 s
        seen, _ = f.update(k, x, None)
    assert abs(math.degrees(seen[0, 6])) < 0.1  # a 30th of the initial error
    assert abs(math.degrees(seen[0, 7])) < 0.1


def test_heading_channel_reaches_the_riccati_steady_state():
    """At rest and level, heading and the z gyro bias form a 2-state system of their own (the
    vertical specific force does not couple heading into velocity): its posterior variance is the
    discrete algebraic Riccati equation's (scipy), heading measured every tick."""
    dt, sig_g, walk, sig_m = 0.01, 0.002, 1e-3, math.radians(0.5)
    est = EstimationSection(kind="ekf", gyro_sigma_rad_s=sig_g, gyro_bias_walk_rad_s_sqrt_s=walk,
                            heading_sigma_rad=sig_m)  # fmt: skip
    f, _ = _filter(est, dt=dt)
    x = np.zeros((1, 12))
    x[0, 2] = -50.0
    f.reset(x)
    for k in range(6000):
        f.update(k, x, None)
    a = np.array([[1.0, -dt], [0.0, 1.0]])
    q = np.diag([sig_g**2 * dt**2, walk**2 * dt])
    h = np.array([[1.0, 0.0]])
    prior = solve_discrete_are(a.T, h.T, q, np.array([[sig_m**2]]))
    post = prior - prior @ h.T @ h @ prior / (h @ prior @ h.T + sig_m**2)
    assert f.p[0, E_TH + 2, E_TH + 2] == pytest.approx(post[0, 0], rel=1e-3)
    assert f.p[0, 11, 11] == pytest.approx(post[1, 1], rel=1e-3)
    assert f.diag[0, DIAG_NAMES.index("est_sd_psi_rad")] == pytest.approx(math.sqrt(post[0, 0]), rel=1e-3)


def test_constant_rate_turn():
    """A level coordinated turn at 25 m/s and 0.2 rad/s, flown analytically (bank atan(V w / g),
    body rates (0, w sin phi, w cos phi), specific force (0, 0, -g / cos phi)): the filter holds
    roll within 0.2 deg, heading within 0.1 deg and position within 1 m."""
    dt, v, w = 0.01, 25.0, 0.2
    phi = math.atan(v * w / G)
    f, backend = _filter(dt=dt)
    backend.specific_force_body_m_s2 = np.array([[0.0, 0.0, -G / math.cos(phi)]])
    radius = v / w
    x = np.zeros((1, 12))
    x[0, 2], x[0, 3], x[0, 6] = -50.0, v, phi
    x[0, 10], x[0, 11] = w * math.sin(phi), w * math.cos(phi)
    errors = []
    for k in range(6000):  # 60 s, almost two turns
        t = k * dt
        psi = w * t
        x[0, 0], x[0, 1], x[0, 8] = radius * math.sin(psi), radius * (1 - math.cos(psi)), math.atan2(
            math.sin(psi), math.cos(psi))  # fmt: skip
        if k == 0:
            f.reset(x)
        seen, _ = f.update(k, x, None)
        errors.append(seen[0] - x[0])
    e = np.array(errors)
    e[:, 8] = (e[:, 8] + math.pi) % (2 * math.pi) - math.pi
    assert np.degrees(np.sqrt(np.mean(e[:, 6] ** 2))) < 0.2
    assert np.degrees(np.sqrt(np.mean(e[:, 8] ** 2))) < 0.1
    assert np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)) < 1.0
    assert np.degrees(np.abs(e[:, 5]).max()) < 1.0  # sideslip (truly zero)


def test_truth_is_a_null_object():
    t = TruthSensing()
    x, w = np.zeros((2, 12)), np.ones((2, 3))
    seen, wind = t.update(0, x, w)
    assert seen is x and wind is w
    assert t.log_groups() == {} and t.log_values() == {}
