"""``[sensors]`` and ``[estimation]``: what each member measures and how it estimates its state.

Defaults are the sensor models of Beard & McLain, *Small Unmanned Aircraft* (2012), ch. 7
(Table 7.1 and eqs. 7.1-7.26), with the magnetometer and the GPS ground-velocity noise of the
book's companion code ``mavsim_python`` (``parameters/sensor_parameters.py``). ``sensors.model =
"truth"`` (the default of every shipped paper mission) measures nothing and keeps today's runs;
``"beard_mclain"`` switches these models on, every parameter overridable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal

from uav_jsbsim.validate import at_defaults, require, within

__all__ = [
    "G0_M_S2",
    "AirDataSpec",
    "EstimationSection",
    "GpsSpec",
    "ImuSpec",
    "MagSpec",
    "SensorsSection",
    "merge_member_sensors",
]

#: Standard gravity (m/s^2): Beard & McLain quote the accelerometer noise in g.
G0_M_S2 = 9.80665
_DEG = math.pi / 180.0
#: Fastest sensor rate accepted (Hz): a sensor sampled faster than the simulation is refused anyway.
MAX_RATE_HZ = 10_000.0


def _rate(where: str, value: float | None) -> None:
    if value is not None:
        within(where, value, 1e-3, MAX_RATE_HZ, "Hz")


@dataclass(frozen=True)
class ImuSpec:
    """``[sensors.imu]``: three-axis rate gyros and accelerometers (Beard & McLain eqs. 7.1, 7.3, 7.5).

    Each output is the true value plus a bias plus white noise, clipped at the saturation.
    The bias is a first-order Gauss-Markov process of steady-state standard deviation
    ``*_bias_sigma`` and time constant ``*_bias_tau_s``, drawn from its steady state at t = 0
    (with a time constant much longer than the flight it is the book's constant bias).
    """

    #: samples per second; None: every simulation step (Beard & McLain sample at the autopilot rate)
    rate_hz: float | None = None
    #: gyro white noise (rad/s): 0.13 deg/s (Beard & McLain Table 7.1)
    gyro_sigma_rad_s: float = 0.13 * _DEG
    #: steady-state deviation of the gyro bias (rad/s); 0: none (the book's Table 7.1 gives none)
    gyro_bias_sigma_rad_s: float = 0.0
    #: time constant of the gyro bias's Gauss-Markov process (s)
    gyro_bias_tau_s: float = 1000.0
    #: a typical MEMS gyro's range, 300 deg/s (not from the book)
    gyro_saturation_rad_s: float = 300.0 * _DEG
    #: accelerometer white noise (m/s^2): 0.0025 g (Beard & McLain Table 7.1)
    accel_sigma_m_s2: float = 0.0025 * G0_M_S2
    #: steady-state deviation of the accelerometer bias (m/s^2); 0: none
    accel_bias_sigma_m_s2: float = 0.0
    #: time constant of the accelerometer bias's Gauss-Markov process (s)
    accel_bias_tau_s: float = 1000.0
    #: a typical MEMS accelerometer's range, 16 g (not from the book)
    accel_saturation_m_s2: float = 16.0 * G0_M_S2

    def __post_init__(self) -> None:
        w = "sensors.imu"
        _rate(f"{w}.rate_hz", self.rate_hz)
        within(f"{w}.gyro_sigma_rad_s", self.gyro_sigma_rad_s, 0, 1.0, "rad/s")
        within(f"{w}.gyro_bias_sigma_rad_s", self.gyro_bias_sigma_rad_s, 0, 1.0, "rad/s")
        within(f"{w}.gyro_bias_tau_s", self.gyro_bias_tau_s, 0, 1e7, "s", open_low=True)
        within(f"{w}.gyro_saturation_rad_s", self.gyro_saturation_rad_s, 0, 100.0, "rad/s", open_low=True)
        within(f"{w}.accel_sigma_m_s2", self.accel_sigma_m_s2, 0, 10.0, "m/s^2")
        within(f"{w}.accel_bias_sigma_m_s2", self.accel_bias_sigma_m_s2, 0, 10.0, "m/s^2")
        within(f"{w}.accel_bias_tau_s", self.accel_bias_tau_s, 0, 1e7, "s", open_low=True)
        within(f"{w}.accel_saturation_m_s2", self.accel_saturation_m_s2, 0, 1000.0, "m/s^2", open_low=True)
        require(
            self.accel_saturation_m_s2 > 1.5 * G0_M_S2,
            f"sensors.imu.accel_saturation_m_s2 = {self.accel_saturation_m_s2:g} m/s^2 would clip level "
            "flight's 1 g: give at least 1.5 g (14.7 m/s^2)",
        )


@dataclass(frozen=True)
class GpsSpec:
    """``[sensors.gps]``: north/east/down position and ground velocity (Beard & McLain sec. 7.5).

    The position error is the book's Gauss-Markov process (eq. 7.17),
    ``nu[k+1] = exp(-k_GPS T) nu[k] + eta[k]``, started at zero as in ``mavsim_python``; at the
    book's T = 1 s, ``eta`` has the standard deviation ``gm_sigma_*`` (at other rates the same
    continuous process: ``eta``'s deviation is scaled to keep its steady state). The ground
    velocity has white noise. A fix reaches the autopilot ``latency_s`` after it was taken;
    it is lost with probability ``dropout_probability`` and during every ``outages_s`` window.
    """

    #: fixes per second (Beard & McLain: 1 Hz)
    rate_hz: float = 1.0
    #: deviation of the Gauss-Markov driving noise per 1 s fix, north and east (B&M Table 7.1: 0.21 m)
    gm_sigma_ne_m: float = 0.21
    #: the same, down (B&M Table 7.1: 0.40 m)
    gm_sigma_d_m: float = 0.40
    #: inverse time constant k_GPS of the error (B&M: 1/1100 1/s)
    gm_k_per_s: float = 1.0 / 1100.0
    #: ground-speed noise 0.05 m/s (``mavsim_python``'s gps_Vg_sigma), here on each NED axis
    velocity_sigma_m_s: float = 0.05
    #: age of a fix when it reaches the autopilot (s; whole steps, below the fix period)
    latency_s: float = 0.0
    #: chance that a fix is lost, each fix drawn independently (seeded)
    dropout_probability: float = 0.0
    #: windows [start, end] (s) without any fix
    outages_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        w = "sensors.gps"
        within(f"{w}.rate_hz", self.rate_hz, 0.1, 50.0, "Hz")
        within(f"{w}.gm_sigma_ne_m", self.gm_sigma_ne_m, 0, 100.0, "m")
        within(f"{w}.gm_sigma_d_m", self.gm_sigma_d_m, 0, 100.0, "m")
        within(f"{w}.gm_k_per_s", self.gm_k_per_s, 0, 10.0, "1/s", open_low=True)
        within(f"{w}.velocity_sigma_m_s", self.velocity_sigma_m_s, 0, 10.0, "m/s")
        require(
            0.0 <= self.latency_s < 1.0 / self.rate_hz,
            f"{w}.latency_s must be within [0, 1 / {w}.rate_hz) = [0, {1.0 / self.rate_hz:g}) s "
            f"(one fix in flight at a time), got {self.latency_s!r}",
        )
        require(
            0.0 <= self.dropout_probability < 1.0,
            f"{w}.dropout_probability must be within [0, 1), got {self.dropout_probability!r}",
        )
        for i, (t0, t1) in enumerate(self.outages_s):
            require(
                0.0 <= t0 < t1,
                f"{w}.outages_s[{i}] = [{t0:g}, {t1:g}] must be a window [start, end] (s) "
                "with 0 <= start < end",
            )


@dataclass(frozen=True)
class AirDataSpec:
    """``[sensors.air_data]``: static (barometric altitude) and differential (pitot) pressure.

    Beard & McLain eqs. 7.9-7.10: ``p_static = rho g h + eta`` and ``p_diff = rho Va^2 / 2 + eta``,
    with the air density at the mission frame's reference altitude; Table 7.1: 0.01 kPa and 0.002 kPa.
    """

    #: samples per second; None: every simulation step
    rate_hz: float | None = None
    #: static-pressure noise (Pa): 0.01 kPa (B&M Table 7.1)
    static_pressure_sigma_pa: float = 10.0
    #: differential-pressure noise (Pa): 0.002 kPa (B&M Table 7.1)
    diff_pressure_sigma_pa: float = 2.0

    def __post_init__(self) -> None:
        _rate("sensors.air_data.rate_hz", self.rate_hz)
        within("sensors.air_data.static_pressure_sigma_pa", self.static_pressure_sigma_pa, 0, 1e4, "Pa")
        within("sensors.air_data.diff_pressure_sigma_pa", self.diff_pressure_sigma_pa, 0, 1e3, "Pa")


@dataclass(frozen=True)
class MagSpec:
    """``[sensors.mag]``: magnetic heading = true heading + constant bias + white noise.

    ``mavsim_python``'s magnetometer (``mag_sigma`` = 0.03 deg; its 1 deg ``mag_beta`` bias is
    available as ``bias_rad``, 0 by default: the filter has no state for it).
    """

    #: samples per second; None: every simulation step
    rate_hz: float | None = None
    #: heading noise (rad): 0.03 deg (mavsim_python's mag_sigma)
    sigma_rad: float = 0.03 * _DEG
    #: constant heading bias (rad); the filter does not estimate it
    bias_rad: float = 0.0

    def __post_init__(self) -> None:
        _rate("sensors.mag.rate_hz", self.rate_hz)
        within("sensors.mag.sigma_rad", self.sigma_rad, 0, 1.0, "rad")
        within("sensors.mag.bias_rad", self.bias_rad, -0.5, 0.5, "rad")


@dataclass(frozen=True)
class SensorsSection:
    """``[sensors]``: ``model = "truth"`` (nothing measured: controllers read the true state) or
    ``"beard_mclain"`` (the sub-tables' models, Beard & McLain ch. 7). Seeded from the mission seed,
    one independent stream per member."""

    model: Literal["truth", "beard_mclain"] = "truth"
    imu: ImuSpec = field(default_factory=ImuSpec)
    gps: GpsSpec = field(default_factory=GpsSpec)
    air_data: AirDataSpec = field(default_factory=AirDataSpec)
    mag: MagSpec = field(default_factory=MagSpec)

    def __post_init__(self) -> None:
        if self.model == "truth":
            at_defaults(
                self,
                "model",
                "sensors.{name} is set but sensors.model = 'truth' measures nothing: "
                "set sensors.model = 'beard_mclain' or remove the table",
            )

    @property
    def on(self) -> bool:
        return self.model != "truth"


@dataclass(frozen=True)
class EstimationSection:
    """``[estimation]``: ``kind = "truth"`` (controllers and guidance read the true state) or
    ``"ekf"`` (an error-state INS/GPS extended Kalman filter per member, :mod:`uav_jsbsim.sensing`).

    Noise settings left at None take the deviation of the sensor they describe (the IMU's times
    ``imu_noise_factor``).
    """

    #: "truth": the laws read the true state; "ekf": each member's error-state INS/GPS filter
    kind: Literal["truth", "ekf"] = "truth"
    #: the filter's gyro and accelerometer noise over the sensors' (tuning room for what the strapdown
    #: model leaves out: JSBSim reports the forces of the state before its step); with the default 1
    #: the attitude's NEES on missions/waypoints.toml is within its chi-square bounds (1.5: below them)
    imu_noise_factor: float = 1.0
    #: gyro noise the filter assumes (rad/s); unset: the sensor's times imu_noise_factor
    gyro_sigma_rad_s: float | None = None
    #: accelerometer noise the filter assumes (m/s^2); unset: the sensor's times imu_noise_factor
    accel_sigma_m_s2: float | None = None
    #: random walk of the gyro / accelerometer bias states (per sqrt(s))
    gyro_bias_walk_rad_s_sqrt_s: float = 1e-5
    accel_bias_walk_m_s2_sqrt_s: float = 1e-4
    #: random walk of the horizontal wind states (m/s per sqrt(s))
    wind_walk_m_s_sqrt_s: float = 0.05
    #: white GPS position noise the filter allows besides the Gauss-Markov error it models (m)
    gps_position_sigma_m: float = 0.05
    #: GPS velocity noise the filter assumes (m/s); unset: the sensor's
    gps_velocity_sigma_m_s: float | None = None
    #: barometric altitude noise (m); unset: the static-pressure noise over rho0 g
    baro_sigma_m: float | None = None
    #: pitot airspeed noise (m/s); unset: the differential-pressure noise over rho0 x 25 m/s
    airspeed_sigma_m_s: float | None = None
    #: magnetic heading noise (rad); unset: the sensor's
    heading_sigma_rad: float | None = None
    #: the zero-sideslip pseudo-measurement's deviation (rad): the filter's belief that beta is about 0
    sideslip_sigma_rad: float = 0.05
    #: The filter starts at the true state (an autopilot aligned before take-off): the initial
    #: deviations are an alignment's accuracy. Larger ones are honoured, but their first corrections
    #: (a 2 deg attitude deviation lets the first noisy fixes tilt the estimate by 1 deg within 0.2 s)
    #: kick the DI + MPC loop: formation_sensors then climbs 50 m and misses a waypoint by 31 m.
    initial_position_sigma_m: float = 1.0
    initial_velocity_sigma_m_s: float = 0.1
    initial_attitude_sigma_rad: float = 0.5 * _DEG
    initial_gyro_bias_sigma_rad_s: float = 0.1 * _DEG
    #: 1 mg: in straight flight a pitch error and an x accelerometer bias cannot be told apart, so
    #: this prior bounds the pitch error the filter may settle at (0.06 deg per mg)
    initial_accel_bias_sigma_m_s2: float = 0.01
    initial_wind_sigma_m_s: float = 3.0
    #: a late GPS fix (sensors.gps.latency_s > 0): "replay" fuses it at the tick it was taken and
    #: runs the filter again up to now (Larsen et al. 1998); "none" fuses it as if it were current
    gps_latency_compensation: Literal["replay", "none"] = "replay"

    def __post_init__(self) -> None:
        tops = {
            "factor": 100.0,
            "rad_s": 1.0,
            "m_s2": 10.0,
            "sqrt_s": 10.0,
            "_m": 1e3,
            "m_s": 100.0,
            "_rad": 1.0,
        }
        for f in fields(self):
            if f.name in ("kind", "gps_latency_compensation"):
                continue
            v = getattr(self, f.name)
            if v is None:
                continue
            top = next(t for s, t in tops.items() if f.name.endswith(s))
            why = "(a deviation; 0 would make the filter certain of it)"
            within(f"estimation.{f.name}", v, 0, top, why, open_low=True)
        if self.kind == "truth":
            at_defaults(
                self,
                "kind",
                "estimation.{name} is set but estimation.kind = 'truth' estimates nothing: "
                "set estimation.kind = 'ekf' or remove it",
            )

    @property
    def on(self) -> bool:
        return self.kind != "truth"


def _merged(base: dict, over: dict) -> dict:
    """``base`` with ``over``'s keys replaced, sub-tables merged key by key (copies, inputs untouched)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merged(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def merge_member_sensors(data: dict) -> dict:
    """The parsed mission table with each ``[[members]] sensors`` table completed from ``[sensors]``.

    A member's ``sensors = { gps = { rate_hz = 5.0 } }`` overrides those keys of the mission's
    ``[sensors]`` for that member alone; every other key is the mission's. The result's member
    tables are whole ``[sensors]`` tables (so a resolved mission reads back the same). Tables of
    the wrong type are left as they are for the schema to refuse, naming the field.
    """
    members = data.get("members")
    if not isinstance(members, list) or not any(isinstance(m, dict) and "sensors" in m for m in members):
        return data
    base = data.get("sensors", {})
    if not isinstance(base, dict):
        return data
    out = dict(data)
    out["members"] = [
        {**m, "sensors": _merged(base, m["sensors"])}
        if isinstance(m, dict) and isinstance(m.get("sensors"), dict)
        else m
        for m in members
    ]
    return out
