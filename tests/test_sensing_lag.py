"""A late GPS fix fused at the time it was taken (Larsen et al. 1998's recalculation).

Flown analytically (no flight dynamics: a fake backend hands the sensors the true specific
force), 1 Hz GPS, 0.2 s latency. Independent numbers: a filter fed the very same fixes on time
(zero latency: the same noise, the fix taken on the same tick), and the hand-worked lag error
of a fix fused as current, v x latency along the track.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_jsbsim.sensing.estimator import EstimatedSensing
from uav_jsbsim.sensing.sensors import SensorTiming
from uav_jsbsim.sensing.settings import EstimationSection, GpsSpec, SensorsSection

RHO0, G = 1.112, 9.80
DT, V, LATENCY = 0.01, 25.0, 0.2


class _Backend:
    def __init__(self) -> None:
        self.n_members = 1
        self.wind_ned_m_s = np.zeros((1, 3))
        self.specific_force_body_m_s2 = np.array([[0.0, 0.0, -G]])


def _fly(latency_s: float, compensation: str, turn_rad_s: float, seconds: float = 30.0):
    """Level flight at 25 m/s, straight or in a coordinated turn: (estimates, truths, covariances)
    per tick."""
    backend = _Backend()
    sensors = SensorsSection(model="beard_mclain", gps=GpsSpec(latency_s=latency_s))
    est = EstimationSection(kind="ekf", gps_latency_compensation=compensation)
    f = EstimatedSensing(backend, sensors, est, SensorTiming(DT, RHO0), 0, G)
    w = turn_rad_s
    phi = math.atan(V * w / G)
    backend.specific_force_body_m_s2[0, 2] = -G / math.cos(phi)
    x = np.zeros((1, 12))
    x[0, 2], x[0, 3], x[0, 6] = -50.0, V, phi
    x[0, 10], x[0, 11] = w * math.sin(phi), w * math.cos(phi)
    n = round(seconds / DT)
    seen, truth, p = np.empty((n, 12)), np.empty((n, 12)), np.empty((n, 20, 20))
    for k in range(n):
        t = k * DT
        if w:
            psi = w * t
            x[0, 0], x[0, 1] = V / w * math.sin(psi), V / w * (1.0 - math.cos(psi))
            x[0, 8] = math.atan2(math.sin(psi), math.cos(psi))
        else:
            x[0, 0] = V * t
        if k == 0:
            f.reset(x)
        seen[k] = f.update(k, x, None)[0][0]
        truth[k], p[k] = x[0], f.p[0]
    return seen, truth, p


def _horizontal_rms(seen: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean((seen[:, 0] - truth[:, 0]) ** 2 + (seen[:, 1] - truth[:, 1]) ** 2)))


RUNS = {"on time": (0.0, "replay"), "replayed": (LATENCY, "replay"), "as current": (LATENCY, "none")}


@pytest.fixture(scope="module")
def straight():
    return {name: _fly(lat, c, 0.0) for name, (lat, c) in RUNS.items()}


@pytest.fixture(scope="module")
def turning():
    """A 0.2 rad/s turn (bank 27 deg, radius 125 m), almost one circle."""
    return {name: _fly(lat, c, 0.2) for name, (lat, c) in RUNS.items()}


def test_replayed_fix_gives_the_on_time_filter(straight, turning):
    """From the tick a late fix arrives on, the replaying filter holds exactly the estimate and
    covariance of a filter that had the same fix on time, straight and turning."""
    lag = round(LATENCY / DT)
    for runs in (straight, turning):
        seen0, _, p0 = runs["on time"]
        seen1, _, p1 = runs["replayed"]
        arrivals = np.arange(lag, len(seen0), round(1.0 / DT))
        assert np.array_equal(seen0[arrivals], seen1[arrivals])
        assert np.array_equal(p0[arrivals], p1[arrivals])
        # between a fix's time and its arrival the late filter dead-reckons on the IMU
        assert np.abs(seen1[:, :2] - seen0[:, :2]).max() < 0.3


def test_fix_fused_as_current_lags_by_v_times_latency(straight):
    """Hand-worked: straight at 25 m/s, a fix 0.2 s old places the aircraft 25 x 0.2 = 5 m behind.
    Fused as current (the GPS position trusted to centimetres) the estimate sits about that far
    behind along the track; replayed, it is as close as the on-time filter's."""
    seen, truth, _ = straight["as current"]
    late = slice(round(5.0 / DT), None)  # after the first fixes
    along = seen[late, 0] - truth[late, 0]
    assert np.mean(along) == pytest.approx(-V * LATENCY, rel=0.15)
    on_time = _horizontal_rms(*straight["on time"][:2])
    assert _horizontal_rms(*straight["replayed"][:2]) <= 1.1 * on_time + 0.02
    assert on_time < 0.1 * V * LATENCY


def test_turning_with_latency(turning):
    """In the turn: the replayed filter's horizontal RMS error is within 10 % of the on-time one,
    the filter that fuses the fix as current is off by most of v x latency."""
    rms = {name: _horizontal_rms(seen, truth) for name, (seen, truth, _) in turning.items()}
    assert rms["replayed"] <= 1.1 * rms["on time"] + 0.02, rms
    assert rms["as current"] >= 0.7 * V * LATENCY, rms
    assert rms["as current"] >= 10 * rms["replayed"], rms
