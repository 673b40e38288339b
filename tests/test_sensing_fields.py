"""Meta-test: every [sensors] and [estimation] field, changed through --set with the EKF on, is
refused or changes what is flown (0.6 s of missions/waypoints.toml on the twin, two GPS fixes at
2 Hz; every state, command, measurement and estimate of the log compared), after
tests/test_schema_meta.py."""

from __future__ import annotations

import dataclasses
import hashlib
import io

import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sensing.settings import (
    AirDataSpec,
    EstimationSection,
    GpsSpec,
    ImuSpec,
    MagSpec,
    SensorsSection,
)
from uav_jsbsim.sim.assemble import assemble

pytestmark = pytest.mark.slow

BASE = [
    "sim.backend='twin'", "sim.duration_s=0.6", "logging.every_n_steps=1", "logging.plots=false",
    "sensors.model='beard_mclain'", "estimation.kind='ekf'",
]  # fmt: skip

#: field -> (extra overrides it needs to act, the changed value)
CHANGES: dict[str, tuple[tuple[str, ...], str]] = {
    "sensors.model": ((), "'truth'"),
    "sensors.imu.rate_hz": ((), "100.0"),
    "sensors.imu.gyro_sigma_rad_s": ((), "0.01"),
    "sensors.imu.gyro_bias_sigma_rad_s": ((), "0.01"),
    "sensors.imu.gyro_bias_tau_s": (("sensors.imu.gyro_bias_sigma_rad_s=0.01",), "0.5"),
    "sensors.imu.gyro_saturation_rad_s": ((), "0.001"),
    "sensors.imu.accel_sigma_m_s2": ((), "0.1"),
    "sensors.imu.accel_bias_sigma_m_s2": ((), "0.1"),
    "sensors.imu.accel_bias_tau_s": (("sensors.imu.accel_bias_sigma_m_s2=0.1",), "0.5"),
    "sensors.gps.rate_hz": ((), "2.0"),
    "sensors.gps.gm_sigma_ne_m": ((), "2.0"),
    "sensors.gps.gm_sigma_d_m": ((), "2.0"),
    "sensors.gps.gm_k_per_s": ((), "0.5"),
    "sensors.gps.velocity_sigma_m_s": ((), "0.5"),
    "sensors.gps.latency_s": ((), "0.1"),
    "sensors.gps.dropout_probability": ((), "0.99"),
    "sensors.gps.outages_s": ((), "[[0.0, 1.5]]"),
    "sensors.air_data.rate_hz": ((), "50.0"),
    "sensors.air_data.static_pressure_sigma_pa": ((), "100.0"),
    "sensors.air_data.diff_pressure_sigma_pa": ((), "20.0"),
    "sensors.mag.rate_hz": ((), "50.0"),
    "sensors.mag.sigma_rad": ((), "0.01"),
    "sensors.mag.bias_rad": ((), "0.05"),
    "estimation.kind": ((), "'truth'"),
    "estimation.gps_latency_compensation": (("sensors.gps.latency_s=0.1",), "'none'"),
    # a member's own sensors (waypoints.toml's one member)
    "members.0.sensors.imu.gyro_sigma_rad_s": ((), "0.01"),
}
#: fields whose law cannot act in 0.6 s of level flight, with the condition it needs
ACTS_ONLY_WHEN = {
    "sensors.imu.accel_saturation_m_s2": "a specific force beyond it (1.5 g or more)",
}


def _estimation_changes() -> None:
    for f in dataclasses.fields(EstimationSection):
        if f.name not in ("kind", "gps_latency_compensation"):
            CHANGES[f"estimation.{f.name}"] = ((), "0.3" if f.name.startswith("initial_attitude") else "0.5")


_estimation_changes()


def _digest(overrides: list[str]) -> str:
    buf = io.StringIO()
    buf.close = lambda: None  # the loop closes its log; keep the text
    sim, _ = assemble(load_mission("waypoints.toml", overrides), None, log_stream=buf)
    out = sim.run()
    assert not out.traceback, out.traceback
    lines = buf.getvalue().splitlines()
    header = lines[0].split(",")
    drop = {header.index(c) for c in header if c == "mpc_solve_time_s"}  # wall clock
    return hashlib.sha256(
        "\n".join(",".join(v for j, v in enumerate(ln.split(",")) if j not in drop) for ln in lines).encode()
    ).hexdigest()


@pytest.fixture(scope="module")
def baselines() -> dict[tuple[str, ...], str]:
    return {}


def test_every_field_is_listed():
    sections = {
        "sensors": SensorsSection, "sensors.imu": ImuSpec, "sensors.gps": GpsSpec,
        "sensors.air_data": AirDataSpec, "sensors.mag": MagSpec, "estimation": EstimationSection,
    }  # fmt: skip
    tables = ("imu", "gps", "air_data", "mag")
    leaves = {
        f"{p}.{f.name}"
        for p, cls in sections.items()
        for f in dataclasses.fields(cls)
        if f.name not in tables
    }
    assert leaves == {c for c in CHANGES if not c.startswith("members.")} | set(ACTS_ONLY_WHEN)


@pytest.mark.parametrize("path", sorted(CHANGES))
def test_every_field_changes_the_flight_or_is_refused(baselines, path):
    extra, value = CHANGES[path]
    base = [*BASE, *extra]
    try:
        changed = _digest([*base, f"{path}={value}"])
    except UserError:
        return  # refused before anything flew
    key = tuple(base)
    if key not in baselines:
        baselines[key] = _digest(base)
    assert changed != baselines[key], f"{path} = {value} was accepted and changed nothing flown"
