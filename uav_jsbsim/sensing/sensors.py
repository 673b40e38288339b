"""The sensor suite of every member: settings -> parameter row, seeded noise, one kernel call a tick.

Noise is drawn in chunks of :data:`CHUNK_TICKS` ticks from one ``numpy`` generator per member
(seeded from the mission seed by :func:`sensor_seeds`), so a tick costs one kernel call and no
allocation; member i's stream depends only on the mission seed and i.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uav_jsbsim.sensing import _jit_sensors as K
from uav_jsbsim.sensing._jit_sensors import MEAS_NAMES, N_NOISE, N_SENSOR_STATE, sense_rows
from uav_jsbsim.sensing.settings import G0_M_S2, SensorsSection

__all__ = [
    "CHUNK_TICKS",
    "SensorSuite",
    "SensorTiming",
    "parameter_row",
    "parameter_rows",
    "per_member",
    "sensor_seeds",
    "ticks_per_sample",
]

#: ticks of noise drawn at once
CHUNK_TICKS = 512
#: spawn key that separates the sensors' streams from the air's (both derive from the mission seed)
_SPAWN_KEY = 22


def sensor_seeds(root_seed: int, n_members: int) -> list[np.random.SeedSequence]:
    """One independent seed sequence per member, from the mission seed (numpy SeedSequence spawning)."""
    return np.random.SeedSequence(int(root_seed), spawn_key=(_SPAWN_KEY,)).spawn(n_members)


def ticks_per_sample(rate_hz: float | None, dt_s: float, where: str) -> int:
    """Simulation ticks between two samples of a sensor at ``rate_hz`` (None: every tick).

    Raises ValueError unless the sensor's period is a whole number of ticks (the loop is fixed-step).
    """
    if rate_hz is None:
        return 1
    ratio = 1.0 / (rate_hz * dt_s)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-6 * ratio:
        raise ValueError(
            f"{where} = {rate_hz:g} Hz must divide the simulation rate 1 / sim.dt_s = {1.0 / dt_s:g} Hz "
            "(a sensor samples on whole ticks): pick a rate whose period is a multiple of sim.dt_s"
        )
    return n


@dataclass(frozen=True)
class SensorTiming:
    """The fixed-step clock and the air the pressure sensors convert with."""

    dt_s: float
    #: air density at the mission frame's reference altitude (kg/m^3), B&M eqs. 7.9-7.10
    rho0_kg_m3: float
    duration_s: float = math.inf


def _gauss_markov(sigma: float, tau_s: float, period_s: float) -> tuple[float, float]:
    """Discrete first-order Gauss-Markov of steady-state deviation ``sigma``: (decay, driving deviation)."""
    a = math.exp(-period_s / tau_s)
    return a, sigma * math.sqrt(max(1.0 - a * a, 0.0))


def parameter_row(s: SensorsSection, timing: SensorTiming) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's parameter row (:class:`~uav_jsbsim.sensing._jit_sensors.PRM`) and the outage
    windows as (M, 2) ticks [start, end)."""
    dt = timing.dt_s
    p = np.zeros(K.PRM_N)
    imu, gps, air, mag = s.imu, s.gps, s.air_data, s.mag
    n_imu = ticks_per_sample(imu.rate_hz, dt, "sensors.imu.rate_hz")
    n_gps = ticks_per_sample(gps.rate_hz, dt, "sensors.gps.rate_hz")
    p[K.PRM_IMU_EVERY] = n_imu
    p[K.PRM_GYRO_SIGMA], p[K.PRM_GYRO_SAT] = imu.gyro_sigma_rad_s, imu.gyro_saturation_rad_s
    p[K.PRM_GYRO_A], p[K.PRM_GYRO_DRIVE] = _gauss_markov(
        imu.gyro_bias_sigma_rad_s, imu.gyro_bias_tau_s, n_imu * dt
    )
    p[K.PRM_ACC_SIGMA], p[K.PRM_ACC_SAT] = imu.accel_sigma_m_s2, imu.accel_saturation_m_s2
    p[K.PRM_ACC_A], p[K.PRM_ACC_DRIVE] = _gauss_markov(
        imu.accel_bias_sigma_m_s2, imu.accel_bias_tau_s, n_imu * dt
    )
    p[K.PRM_GPS_EVERY] = n_gps
    # B&M eq. 7.17 at their T = 1 s: eta's deviation is gm_sigma; at another period T the same
    # continuous process (steady state sigma^2 / (1 - exp(-2 k))) is kept.
    t_gps = n_gps * dt
    a1 = math.exp(-gps.gm_k_per_s)
    steady = 1.0 / math.sqrt(1.0 - a1 * a1)
    p[K.PRM_GPS_A] = math.exp(-gps.gm_k_per_s * t_gps)
    scale = steady * math.sqrt(1.0 - p[K.PRM_GPS_A] ** 2)
    p[K.PRM_GPS_DRIVE_NE], p[K.PRM_GPS_DRIVE_D] = gps.gm_sigma_ne_m * scale, gps.gm_sigma_d_m * scale
    p[K.PRM_GPS_VEL_SIGMA] = gps.velocity_sigma_m_s
    p[K.PRM_GPS_LATENCY] = round(gps.latency_s / dt)
    p[K.PRM_GPS_DROP] = gps.dropout_probability
    p[K.PRM_AIR_EVERY] = ticks_per_sample(air.rate_hz, dt, "sensors.air_data.rate_hz")
    p[K.PRM_RHO0], p[K.PRM_G0] = timing.rho0_kg_m3, G0_M_S2
    p[K.PRM_STATIC_SIGMA], p[K.PRM_DIFF_SIGMA] = air.static_pressure_sigma_pa, air.diff_pressure_sigma_pa
    p[K.PRM_MAG_EVERY] = ticks_per_sample(mag.rate_hz, dt, "sensors.mag.rate_hz")
    p[K.PRM_MAG_SIGMA], p[K.PRM_MAG_BIAS] = mag.sigma_rad, mag.bias_rad
    outages = np.array([[t0 / dt, t1 / dt] for t0, t1 in gps.outages_s], dtype=np.float64).reshape(-1, 2)
    return p, np.ascontiguousarray(np.ceil(outages - 1e-9))


def per_member(
    settings: SensorsSection | Sequence[SensorsSection], n_members: int
) -> tuple[SensorsSection, ...]:
    """Each member's settings: one section for all, or one per member."""
    if isinstance(settings, SensorsSection):
        return (settings,) * n_members
    settings = tuple(settings)
    if len(settings) != n_members:
        raise ValueError(f"{len(settings)} sensor sections for {n_members} members")
    return settings


def parameter_rows(
    settings: tuple[SensorsSection, ...], timing: SensorTiming
) -> tuple[np.ndarray, np.ndarray]:
    """Every member's parameter row, (N, PRM_N), and outage windows, (N, M, 2) ticks [start, end)
    (members with fewer windows padded with the empty window [0, 0))."""
    rows = [parameter_row(s, timing) for s in settings]
    prm = np.ascontiguousarray(np.stack([p for p, _ in rows]))
    outages = np.zeros((len(rows), max(len(o) for _, o in rows), 2))
    for i, (_, o) in enumerate(rows):
        outages[i, : len(o)] = o
    return prm, outages


class SensorSuite:
    """Every member's sensors, stepped once a tick (:meth:`measure`).

    Parameters
    ----------
    settings : the ``[sensors]`` table (``model = "beard_mclain"``), one for all members or one each
    timing : the step and the density the pressure sensors convert with
    seed : the mission seed; n_members : how many members
    """

    names: tuple[str, ...] = MEAS_NAMES

    def __init__(self, settings: SensorsSection | Sequence[SensorsSection], timing: SensorTiming, seed: int,
                 n_members: int) -> None:  # fmt: skip
        self.settings = per_member(settings, n_members)
        self.n_members = n_members
        self.prm, self.outages = parameter_rows(self.settings, timing)
        self._seeds = sensor_seeds(seed, n_members)
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: fresh streams, biases drawn from their steady state, GPS error zero."""
        n = self.n_members
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in self._seeds]
        self._chunk = np.zeros((CHUNK_TICKS, n, N_NOISE))  # chunk[row] is C-contiguous
        self._row = CHUNK_TICKS  # drawn at the first tick
        self.state = np.zeros((n, N_SENSOR_STATE))
        self.state[:, 15] = -1.0
        for i, rng in enumerate(self._rngs):
            imu = self.settings[i].imu
            self.state[i, 0:3] = imu.gyro_bias_sigma_rad_s * rng.standard_normal(3)
            self.state[i, 3:6] = imu.accel_bias_sigma_m_s2 * rng.standard_normal(3)
        self.meas = np.full((n, len(MEAS_NAMES)), np.nan)
        self.flags = np.zeros((n, 4), dtype=np.int64)

    def _draw(self) -> None:
        for i, rng in enumerate(self._rngs):
            self._chunk[:, i, : N_NOISE - 1] = rng.standard_normal((CHUNK_TICKS, N_NOISE - 1))
            self._chunk[:, i, N_NOISE - 1] = rng.random(CHUNK_TICKS)
        self._row = 0

    def measure(self, k: int, x: np.ndarray, f_body_m_s2: np.ndarray, wind_ned_m_s: np.ndarray) -> None:
        """Sample tick ``k`` from the true states ``x`` (N, 12), the true specific force (N, 3, body,
        m/s^2) and the wind (N, 3, NED, m/s): fills :attr:`meas` (N, 15) and :attr:`flags` (N, 4)."""
        if self._row == CHUNK_TICKS:
            self._draw()
        noise = self._chunk[self._row]
        self._row += 1
        sense_rows(
            k, x, f_body_m_s2, wind_ned_m_s, noise, self.prm, self.outages, self.state, self.meas, self.flags
        )
