"""Per-member sensors: ``[[members]] sensors = {...}`` over the mission's ``[sensors]``.

Measured from the sensors themselves (a fake truth, no flight dynamics): a member with 10x the
gyro noise measures 10x the deviation while the other keeps its own stream; a member with a 5 Hz
GPS gets 5 fixes a second. Every override tried wrong, through --set and campaign dispersions.
"""

from __future__ import annotations

import math
import pickle
import tomllib

import numpy as np
import pytest

from uav_jsbsim.campaign.draws import plan
from uav_jsbsim.campaign.spec import CampaignSpecError, campaign_from_dict
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import dump_mission, load_mission, mission_from_dict
from uav_jsbsim.paths import missions_dir
from uav_jsbsim.sensing import member_sensors
from uav_jsbsim.sensing._jit_ekf import EKF_GPS_LAG, EKF_GYRO_VAR
from uav_jsbsim.sensing.estimator import EstimatedSensing
from uav_jsbsim.sensing.sensors import SensorSuite, SensorTiming
from uav_jsbsim.sensing.settings import GpsSpec, ImuSpec, SensorsSection

RHO0, G = 1.112, 9.80
GYRO_SIGMA = math.radians(0.13)  # Beard & McLain Table 7.1
ON = ("sensors.model='beard_mclain'", "estimation.kind='ekf'")


def _formation(*overrides: str):
    return load_mission("formation_obstacle.toml", [*ON, *overrides])


class _Backend:
    def __init__(self, n: int) -> None:
        self.n_members = n
        self.wind_ned_m_s = np.zeros((n, 3))
        self.specific_force_body_m_s2 = np.tile([0.0, 0.0, -G], (n, 1))


def _record(sections, ticks: int, dt: float = 0.005, seed: int = 3):
    n = len(sections)
    suite = SensorSuite(sections, SensorTiming(dt, RHO0), seed, n)
    x = np.zeros((n, 12))
    x[:, 2], x[:, 3] = -50.0, 25.0
    f_b = np.tile([0.0, 0.0, -G], (n, 1))
    meas = np.empty((ticks, n, suite.meas.shape[1]))
    flags = np.empty((ticks, n, 4), dtype=np.int64)
    for k in range(ticks):
        suite.measure(k, x, f_b, np.zeros((n, 3)))
        meas[k], flags[k] = suite.meas, suite.flags
    return meas, flags


def test_mission_override_reaches_only_its_member():
    m = _formation(
        "members.1.sensors.imu.gyro_sigma_rad_s=0.0227", "members.1.sensors.gps.rate_hz=5.0",
        "sensors.gps.latency_s=0.1",
    )  # fmt: skip
    master, slave = member_sensors(m)
    assert master == m.sensors and master.imu.gyro_sigma_rad_s == pytest.approx(GYRO_SIGMA)
    assert slave.imu.gyro_sigma_rad_s == 0.0227 and slave.gps.rate_hz == 5.0
    assert slave.gps.latency_s == 0.1  # the keys it does not override are the mission's
    assert slave.air_data == m.sensors.air_data
    assert pickle.loads(pickle.dumps(m)) == m
    assert mission_from_dict(tomllib.loads(dump_mission(m))) == m
    # written in the file as an inline table of the member
    text = (missions_dir() / "formation_obstacle.toml").read_text()
    text = text.replace('name = "slave"', 'name = "slave"\nsensors = { gps = { rate_hz = 5.0 } }')
    data = tomllib.loads(text + "\n[sensors]\nmodel = 'beard_mclain'\n")
    assert member_sensors(mission_from_dict(data))[1].gps.rate_hz == 5.0


def test_ten_times_the_gyro_noise_and_a_5_hz_gps_on_one_member():
    """60 s at 200 Hz: member 1's gyros read 10x member 0's deviation, its GPS 5 fixes a second
    (member 0's 1); member 0's measurements are those of a mission without the override."""
    base = SensorsSection(model="beard_mclain")
    loud = SensorsSection(
        model="beard_mclain", imu=ImuSpec(gyro_sigma_rad_s=10 * GYRO_SIGMA), gps=GpsSpec(rate_hz=5.0)
    )
    meas, flags = _record((base, loud), 12000)
    gyro = meas[:, :, 0:3]  # the truth's rates are zero
    assert np.std(gyro[:, 0]) == pytest.approx(GYRO_SIGMA, rel=0.05)
    assert np.std(gyro[:, 1]) == pytest.approx(10 * GYRO_SIGMA, rel=0.05)
    assert flags[:, 0, 1].sum() == 60 and flags[:, 1, 1].sum() == 300
    same, _ = _record((base, base), 12000)
    assert np.array_equal(meas[:, 0], same[:, 0], equal_nan=True)


def test_each_member_filter_takes_its_own_sensors():
    """The filter's noise is its member's sensor's (10x deviation: 100x variance) and its GPS lag
    its member's latency."""
    base = SensorsSection(model="beard_mclain", gps=GpsSpec(latency_s=0.05))
    loud = SensorsSection(model="beard_mclain", imu=ImuSpec(gyro_sigma_rad_s=10 * GYRO_SIGMA))
    m = _formation()
    f = EstimatedSensing(_Backend(2), (base, loud), m.estimation, SensorTiming(0.005, RHO0), 0, G)
    assert f.prm[1, EKF_GYRO_VAR] == pytest.approx(100 * f.prm[0, EKF_GYRO_VAR])
    assert f.prm[:, EKF_GPS_LAG].tolist() == [10.0, 0.0]
    assert f.st.lag.shape[1] == 11


# (overrides on formation_obstacle with sensors + EKF on, words the message must contain)
WRONG = [
    (("members.5.sensors.gps.rate_hz=5.0",), "members.5 is not an index"),
    (("members.1.sensors.gps.rate=5.0",), "unknown key members[1].sensors.gps.rate"),
    (("members.1.sensors.gyro.sigma=0.1",), "unknown key members[1].sensors.gyro"),
    (
        ("members.1.sensors.imu.gyro_sigma_rad_s=nan",),
        "members[1].sensors.imu.gyro_sigma_rad_s must be finite",
    ),
    (
        ("members.1.sensors.imu.gyro_sigma_rad_s=-0.01",),
        "members[1].sensors.imu.gyro_sigma_rad_s must be within",
    ),
    (("members.1.sensors.imu.gyro_sigma_rad_s='loud'",), "members[1].sensors.imu.gyro_sigma_rad_s must be a"),
    (("members.1.sensors.gps.rate_hz=0.0",), "members[1].sensors.gps.rate_hz must be within [0.1, 50]"),
    (("members.1.sensors.gps.rate_hz=3.0",), "members[1].sensors.gps.rate_hz = 3 Hz must divide"),
    (
        ("members.1.sensors.gps.latency_s=0.0123",),
        "members[1].sensors.gps.latency_s = 0.0123 s must be a whole",
    ),
    (("members.1.sensors.gps.latency_s=2.0",), "members[1].sensors.gps.latency_s must be within [0, 1 /"),
    (
        ("members.1.sensors.gps.outages_s=[[900.0, 910.0]]",),
        "members[1].sensors.gps.outages_s[0] starts at 900",
    ),
    (("members.1.sensors=5",), "members[1].sensors must be a table"),
    (("members.1.sensors.model='truth'",), "members[1].sensors.model = 'truth' (slave) differs"),
]


@pytest.mark.parametrize(("overrides", "words"), WRONG, ids=[w for _, w in WRONG])
def test_wrong_member_override_is_refused_naming_the_member(overrides, words):
    with pytest.raises(UserError) as exc:
        _formation(*overrides)
    assert words in str(exc.value)


def test_override_on_a_truth_mission_is_refused():
    for over, words in (
        ("members.1.sensors.gps.rate_hz=5.0", "members[1].sensors.gps is set but sensors.model = 'truth'"),
        (
            "members.1.sensors.model='beard_mclain'",
            "members[1].sensors.model = 'beard_mclain' (slave) differs",
        ),
    ):
        with pytest.raises(UserError) as exc:
            load_mission("formation_obstacle.toml", [over])
        assert words in str(exc.value)


def _campaign(**dispersion) -> dict:
    return {
        "mission": str(missions_dir() / "formation_obstacle.toml"),
        "runs": 4,
        "seed": 1,
        "set": {"sensors.model": "beard_mclain", "estimation.kind": "ekf", "sim.duration_s": 5.0},
        "dispersion": [dispersion],
    }


def test_campaign_disperses_one_member_sensor(tmp_path):
    """A campaign draws one member's gyro noise (uniform, bounds given), and relative to a nominal
    the member's table holds (``[set]``); the other member keeps the mission's."""
    spec = campaign_from_dict(
        _campaign(
            field="members.1.sensors.imu.gyro_sigma_rad_s", distribution="uniform", low=0.001, high=0.01
        ),
        tmp_path / "c.toml",
    )
    runs = plan(spec).runs
    drawn = [member_sensors(r.mission)[1].imu.gyro_sigma_rad_s for r in runs]
    assert len(set(drawn)) == 4 and all(0.001 <= v <= 0.01 for v in drawn)
    assert all(member_sensors(r.mission)[0].imu.gyro_sigma_rad_s == pytest.approx(GYRO_SIGMA) for r in runs)
    d = _campaign(
        field="members.1.sensors.gps.gm_sigma_ne_m", distribution="normal", sigma=0.1, relative=True
    )
    d["set"]["members.1.sensors.gps.gm_sigma_ne_m"] = 0.21
    runs = plan(campaign_from_dict(d, tmp_path / "c.toml")).runs
    drawn = [member_sensors(r.mission)[1].gps.gm_sigma_ne_m for r in runs]
    assert len(set(drawn)) == 4 and all(abs(v - 0.21) < 0.21 for v in drawn)
    bad = _campaign(
        field="members.1.sensors.imu.gyro_sigma_rad_s", distribution="uniform", low=-1.0, high=-0.5
    )
    words = r"members\[1\]\.sensors\.imu\.gyro_sigma_rad_s must be within"
    with pytest.raises(CampaignSpecError, match=words):
        plan(campaign_from_dict(bad, tmp_path / "c.toml"))


def test_override_flies_end_to_end(tmp_path):
    """5 s of formation_sensors on the twin, the slave with 10x the gyro noise and a 5 Hz GPS: its
    logged gyro error has 10x the deviation of the master's, and it logs 5 fixes a second."""
    import pandas as pd

    from uav_jsbsim.sim.runner import run_mission

    loud = f"members.1.sensors.imu.gyro_sigma_rad_s={10 * GYRO_SIGMA!r}"
    m = load_mission(
        "formation_sensors.toml",
        [
            "sim.backend='twin'", "sim.duration_s=5.0", "logging.every_n_steps=1", "logging.plots=false",
            loud, "members.1.sensors.gps.rate_hz=5.0",
        ],
    )  # fmt: skip
    run_mission(m, tmp_path, progress=False)
    log = pd.read_csv(tmp_path / "log.csv")
    sd, fixes = {}, {}
    for name, rows in log.groupby("member"):
        measured = rows[["meas_p_rad_s", "meas_q_rad_s", "meas_r_rad_s"]].to_numpy()
        sd[name] = np.std(measured - rows[["p_rad_s", "q_rad_s", "r_rad_s"]].to_numpy())
        new_fix = rows.meas_x_m.diff().fillna(1.0) != 0.0
        fixes[name] = int((new_fix & (rows.t_s < 5.0)).sum())  # over [0, 5) s
    assert sd["master"] == pytest.approx(GYRO_SIGMA, rel=0.10)
    assert sd["slave"] == pytest.approx(10 * GYRO_SIGMA, rel=0.10)
    assert fixes == {"master": 5, "slave": 25}
