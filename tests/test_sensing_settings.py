"""Every [sensors] / [estimation] setting tried wrong: type, NaN, negative, zero, huge, misspelt,
incompatible combinations, and rates the fixed-step clock cannot honour."""

from __future__ import annotations

import pickle
from dataclasses import fields

import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import dump_mission, load_mission, mission_from_dict
from uav_jsbsim.sensing.settings import EstimationSection, SensorsSection

ON = ("sensors.model='beard_mclain'",)
EKF = (*ON, "estimation.kind='ekf'")


def _refused(*overrides: str) -> str:
    with pytest.raises(UserError) as exc:
        load_mission("waypoints.toml", list(overrides))
    return str(exc.value)


def test_defaults_are_the_truth_and_the_shipped_missions_keep_them():
    for name in ("waypoints.toml", "formation_obstacle.toml", "swarm.toml"):
        m = load_mission(name)
        assert m.sensors == SensorsSection() and not m.sensors.on
        assert m.estimation == EstimationSection() and not m.estimation.on


def test_sensing_mission_round_trips_and_pickles():
    m = load_mission(
        "waypoints.toml", [*EKF, "sensors.gps.outages_s=[[10.0, 20.0]]", "sensors.gps.rate_hz=5.0"]
    )
    assert pickle.loads(pickle.dumps(m)) == m
    import tomllib

    assert mission_from_dict(tomllib.loads(dump_mission(m))) == m


# (overrides, words the message must contain)
CASES = [
    (("sensors.model='perfect'",), "sensors.model"),
    (("sensors.model=1",), "sensors.model"),
    ((*ON, "sensors.imu.gyro_sigma_rad_s='big'"), "sensors.imu.gyro_sigma_rad_s must be a number"),
    ((*ON, "sensors.imu.gyro_sigma_rad_s=nan"), "sensors.imu.gyro_sigma_rad_s must be finite"),
    ((*ON, "sensors.imu.gyro_sigma_rad_s=-0.1"), "sensors.imu.gyro_sigma_rad_s must be within [0, 1]"),
    ((*ON, "sensors.imu.gyro_sigma_rad_s=1e6"), "sensors.imu.gyro_sigma_rad_s must be within [0, 1]"),
    ((*ON, "sensors.imu.accel_sigma_m_s2=inf"), "sensors.imu.accel_sigma_m_s2 must be finite"),
    (
        (*ON, "sensors.imu.gyro_bias_sigma_rad_s=-1e-3"),
        "sensors.imu.gyro_bias_sigma_rad_s must be within [0, 1]",
    ),
    (
        (*ON, "sensors.imu.accel_bias_sigma_m_s2=100.0"),
        "sensors.imu.accel_bias_sigma_m_s2 must be within [0, 10]",
    ),
    ((*ON, "sensors.imu.gyro_bias_tau_s=0.0"), "sensors.imu.gyro_bias_tau_s must be within (0"),
    ((*ON, "sensors.imu.accel_bias_tau_s=-5.0"), "sensors.imu.accel_bias_tau_s must be within (0"),
    ((*ON, "sensors.imu.gyro_saturation_rad_s=0.0"), "sensors.imu.gyro_saturation_rad_s"),
    ((*ON, "sensors.imu.accel_saturation_m_s2=5.0"), "would clip level flight"),
    ((*ON, "sensors.imu.rate_hz=0.0"), "sensors.imu.rate_hz must be within"),
    ((*ON, "sensors.imu.rate_hz=150.0"), "sensors.imu.rate_hz = 150 Hz must divide"),
    ((*ON, "sensors.imu.rate_hz=1e9"), "sensors.imu.rate_hz must be within"),
    ((*ON, "sensors.imu.gyro_sigma=0.1"), "unknown key sensors.imu.gyro_sigma"),
    ((*ON, "sensors.gyro.sigma=0.1"), "unknown key sensors.gyro"),
    ((*ON, "sensors.gps.rate_hz=0.0"), "sensors.gps.rate_hz must be within [0.1, 50]"),
    ((*ON, "sensors.gps.rate_hz=3.0"), "sensors.gps.rate_hz = 3 Hz must divide"),
    ((*ON, "sensors.gps.rate_hz=true"), "sensors.gps.rate_hz must be a number"),
    ((*ON, "sensors.gps.gm_k_per_s=0.0"), "sensors.gps.gm_k_per_s must be within (0"),
    ((*ON, "sensors.gps.gm_sigma_ne_m=-1.0"), "sensors.gps.gm_sigma_ne_m"),
    ((*ON, "sensors.gps.gm_sigma_d_m=1e9"), "sensors.gps.gm_sigma_d_m"),
    ((*ON, "sensors.gps.velocity_sigma_m_s=nan"), "sensors.gps.velocity_sigma_m_s must be finite"),
    ((*ON, "sensors.gps.latency_s=1.0"), "sensors.gps.latency_s must be within [0, 1 / sensors.gps.rate_hz)"),
    ((*ON, "sensors.gps.latency_s=-0.1"), "sensors.gps.latency_s"),
    ((*ON, "sensors.gps.latency_s=0.0123"), "whole number of sim.dt_s"),
    ((*ON, "sensors.gps.dropout_probability=1.0"), "sensors.gps.dropout_probability must be within [0, 1)"),
    ((*ON, "sensors.gps.dropout_probability=-0.5"), "sensors.gps.dropout_probability"),
    ((*ON, "sensors.gps.outages_s=[[20.0, 10.0]]"), "sensors.gps.outages_s[0]"),
    ((*ON, "sensors.gps.outages_s=[[-1.0, 10.0]]"), "sensors.gps.outages_s[0]"),
    ((*ON, "sensors.gps.outages_s=[[100.0, 110.0]]"), "after the flight ends"),
    ((*ON, "sensors.gps.outages_s=[10.0, 20.0]"), "sensors.gps.outages_s[0] must be a list"),
    ((*ON, "sensors.air_data.static_pressure_sigma_pa=-1.0"), "sensors.air_data.static_pressure_sigma_pa"),
    ((*ON, "sensors.air_data.diff_pressure_sigma_pa=1e9"), "sensors.air_data.diff_pressure_sigma_pa"),
    ((*ON, "sensors.air_data.rate_hz=7.0"), "sensors.air_data.rate_hz = 7 Hz must divide"),
    ((*ON, "sensors.mag.sigma_rad=-0.01"), "sensors.mag.sigma_rad"),
    ((*ON, "sensors.mag.bias_rad=2.0"), "sensors.mag.bias_rad"),
    ((*ON, "sensors.mag.rate_hz=0.3"), "sensors.mag.rate_hz"),
    # incompatible combinations
    (("estimation.kind='ekf'",), "estimation.kind = 'ekf' needs measurements"),
    (("sensors.gps.rate_hz=5.0",), "sensors.gps is set but sensors.model = 'truth'"),
    (("estimation.wind_walk_m_s_sqrt_s=0.1",), "estimation.wind_walk_m_s_sqrt_s is set but estimation.kind"),
    # the filter's noise settings
    (("estimation.kind='kalman'",), "estimation.kind"),
    ((*EKF, "estimation.gyro_sigma_rad_s=0.0"), "estimation.gyro_sigma_rad_s must be within (0, 1]"),
    ((*EKF, "estimation.accel_sigma_m_s2=-1.0"), "estimation.accel_sigma_m_s2 must be within (0, 10]"),
    ((*EKF, "estimation.baro_sigma_m=nan"), "estimation.baro_sigma_m must be finite"),
    ((*EKF, "estimation.heading_sigma_rad=5.0"), "estimation.heading_sigma_rad must be within (0, 1]"),
    ((*EKF, "estimation.initial_position_sigma_m=1e9"), "estimation.initial_position_sigma_m"),
    ((*EKF, "estimation.wind_walk_m_s_sqrt_s='x'"), "estimation.wind_walk_m_s_sqrt_s must be a number"),
    ((*EKF, "estimation.sideslip_sigma_rad=0.0"), "estimation.sideslip_sigma_rad"),
    ((*EKF, "estimation.gps_sigma_m=0.1"), "unknown key estimation.gps_sigma_m"),
    ((*EKF, "estimation.gps_latency_compensation='late'"), "estimation.gps_latency_compensation = 'late'"),
    ((*EKF, "estimation.gps_latency_compensation=true"), "estimation.gps_latency_compensation = True"),
    (("estimation.gps_latency_compensation='none'",), "estimation.gps_latency_compensation is set but"),
]
# every deviation of the filter, zero (a filter certain of it) and negative
CASES += [
    ((*EKF, f"estimation.{f.name}={v}"), f"estimation.{f.name} must be within (0, ")
    for f in fields(EstimationSection)
    if f.name not in ("kind", "gps_latency_compensation")
    for v in ("0.0", "-1.0")
]


@pytest.mark.parametrize(("overrides", "words"), CASES, ids=[c[1][:40] for c in CASES])
def test_wrong_setting_is_refused_naming_the_field(overrides, words):
    assert words in _refused(*overrides)


def test_every_sensing_field_is_tried_wrong():
    """A meta-test: every field of both sections appears in a refused case above."""
    from uav_jsbsim.sensing.settings import AirDataSpec, GpsSpec, ImuSpec, MagSpec

    tried = " ".join(" ".join(o) for o, _ in CASES)
    sections = {"sensors.imu": ImuSpec, "sensors.gps": GpsSpec, "sensors.air_data": AirDataSpec,
                "sensors.mag": MagSpec, "estimation": EstimationSection}  # fmt: skip
    missing = [
        f"{p}.{f.name}" for p, cls in sections.items() for f in fields(cls) if f"{p}.{f.name}=" not in tried
    ]
    assert missing == [], missing


def test_docs_page_example_is_a_valid_sensing_setup():
    import re
    import tomllib
    from pathlib import Path

    from uav_jsbsim.mission import mission_to_toml_dict

    page = Path(__file__).resolve().parent.parent / "docs" / "sensing.md"
    (block,) = re.findall(r"^```toml\n(.*?)^```", page.read_text(encoding="utf-8"), re.S | re.M)
    data = mission_to_toml_dict(load_mission("waypoints.toml", ["sim.duration_s=60.0"]))
    data.update(tomllib.loads(block))
    m = mission_from_dict(data)
    assert m.sensors.gps.rate_hz == 5.0 and m.sensors.gps.outages_s == ((40.0, 50.0),)
    assert m.estimation.kind == "ekf"
