"""What each member knows of its own state: sensors -> estimator -> the state the controllers see.

:class:`TruthSensing` (the default) is the null object: the controllers, the guidance and the
formation laws read the true state, nothing is measured and nothing is logged (the paper's runs).
:class:`EstimatedSensing` measures every member with a :class:`~uav_jsbsim.sensing.sensors.SensorSuite`
and, with ``estimation.kind = "ekf"``, estimates each member's state with the error-state
INS/GPS filter of :mod:`uav_jsbsim.sensing._jit_ekf`; the estimates of all members, an (N, 12)
array, are what the references and the controller read, so a follower's formation law sees
what its leader estimated.

Why not ``filterpy``: its ``KalmanFilter``/``ExtendedKalmanFilter`` step one filter per Python
object in numpy (tens of microseconds per call for a 20-state filter); the formation flies 200
ticks per simulated second, so N members' filters would cost several times JSBSim's own step.
The error-state reset (injecting the attitude error into a quaternion) is outside its model
anyway. The filter here is one compiled kernel call per tick for all members.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from uav_jsbsim.sensing import _jit_ekf as K
from uav_jsbsim.sensing._jit_ekf import (
    DIAG_NAMES,
    E_BA,
    E_BG,
    E_P,
    E_TH,
    E_V,
    E_W,
    LAG_ROW,
    N_ERR,
    N_NOM,
    EkfArrays,
    ekf_rows,
    nominal_from_truth,
)
from uav_jsbsim.sensing.sensors import SensorSuite, SensorTiming, ticks_per_sample
from uav_jsbsim.sensing.settings import G0_M_S2, EstimationSection, SensorsSection
from uav_jsbsim.state import STATE_NAMES, velocity_ned_m_s

__all__ = [
    "EST_NAMES",
    "SENSED_TRUTH_NAMES",
    "EstimatedSensing",
    "Sensing",
    "TruthSensing",
    "ekf_parameter_row",
]

#: The estimate, named like the truth columns with the prefix ``est_``.
EST_NAMES: tuple[str, ...] = tuple(f"est_{n}" for n in STATE_NAMES)
#: True values the sensors measure that the state columns do not hold: specific force (body
#: axes) and ground velocity (NED).
SENSED_TRUTH_NAMES: tuple[str, ...] = ("fx_m_s2", "fy_m_s2", "fz_m_s2", "vn_m_s", "ve_m_s", "vd_m_s")


class Sensing(Protocol):
    """Between the backend's true state and the references/controller."""

    def reset(self, x0: np.ndarray) -> None: ...

    def update(self, k: int, x_true: np.ndarray, wind_ned_m_s: np.ndarray | None):
        """``(x_seen, wind_seen)`` of tick ``k``: the states (N, 12) and winds the laws read."""
        ...

    def log_groups(self) -> dict[str, tuple[str, ...]]: ...

    def log_values(self) -> dict[str, np.ndarray]: ...

    def warm_up(self, x: np.ndarray) -> None: ...


class TruthSensing:
    """The null object: every law reads the truth; no columns, no cost."""

    def reset(self, x0: np.ndarray) -> None:
        pass

    def update(self, k: int, x_true: np.ndarray, wind_ned_m_s: np.ndarray | None):
        return x_true, wind_ned_m_s

    def log_groups(self) -> dict[str, tuple[str, ...]]:
        return {}

    def log_values(self) -> dict[str, np.ndarray]:
        return {}

    def warm_up(self, x: np.ndarray) -> None:
        pass


def ekf_parameter_row(
    est: EstimationSection, sensors: SensorsSection, timing: SensorTiming, g_m_s2: float
) -> np.ndarray:
    """One member's filter settings as its kernel reads them (:class:`~uav_jsbsim.sensing._jit_ekf.EKF`).

    A setting left at None takes the deviation of the member's sensor it describes (the
    static-pressure noise converted to metres with rho0 g, the differential one to m/s at 25 m/s).
    """
    imu, gps, air = sensors.imu, sensors.gps, sensors.air_data
    dt_s, rho0 = timing.dt_s, timing.rho0_kg_m3

    def pick(value: float | None, default: float) -> float:
        return (value if value is not None else default) ** 2

    p = np.zeros(K.EKF_N)
    p[K.EKF_G] = g_m_s2
    factor = est.imu_noise_factor
    p[K.EKF_GYRO_VAR] = pick(est.gyro_sigma_rad_s, factor * max(imu.gyro_sigma_rad_s, 1e-6))
    p[K.EKF_ACC_VAR] = pick(est.accel_sigma_m_s2, factor * max(imu.accel_sigma_m_s2, 1e-5))
    p[K.EKF_GB_WALK_VAR] = est.gyro_bias_walk_rad_s_sqrt_s**2
    p[K.EKF_AB_WALK_VAR] = est.accel_bias_walk_m_s2_sqrt_s**2
    p[K.EKF_WIND_WALK_VAR] = est.wind_walk_m_s_sqrt_s**2
    p[K.EKF_GPS_POS_VAR] = est.gps_position_sigma_m**2
    p[K.EKF_GPS_VEL_VAR] = pick(est.gps_velocity_sigma_m_s, max(gps.velocity_sigma_m_s, 1e-3))
    p[K.EKF_HEADING_VAR] = pick(est.heading_sigma_rad, max(sensors.mag.sigma_rad, 1e-5))
    p[K.EKF_BARO_VAR] = pick(est.baro_sigma_m, max(air.static_pressure_sigma_pa, 1e-3) / (rho0 * G0_M_S2))
    # pitot: d Va = d p_diff / (rho Va), taken at 25 m/s (the airframe's cruise)
    va_sigma = max(air.diff_pressure_sigma_pa, 1e-3) / (rho0 * 25.0)
    p[K.EKF_AIRSPEED_VAR] = pick(est.airspeed_sigma_m_s, va_sigma)
    # The GPS error as the filter models it: d nu = -k nu dt + dW, with the intensity that gives the
    # sensor's steady state sigma^2 / (1 - exp(-2 k)) (B&M eq. 7.17 at T = 1 s): 2 k steady.
    k = gps.gm_k_per_s
    steady = 1.0 / (1.0 - math.exp(-2.0 * k))
    p[K.EKF_GPS_K] = k
    p[K.EKF_GPS_Q_NE] = 2.0 * k * steady * gps.gm_sigma_ne_m**2
    p[K.EKF_GPS_Q_D] = 2.0 * k * steady * gps.gm_sigma_d_m**2
    p[K.EKF_SIDESLIP_VAR] = est.sideslip_sigma_rad**2
    p[K.EKF_IMU_DT] = ticks_per_sample(imu.rate_hz, dt_s, "sensors.imu.rate_hz") * dt_s
    if est.gps_latency_compensation == "replay":
        p[K.EKF_GPS_LAG] = round(gps.latency_s / dt_s)
    return p


class EstimatedSensing:
    """Sensors on every member, and (``estimation.kind = "ekf"``) one filter each.

    Parameters
    ----------
    backend : the physics; gives the true specific force (``specific_force_body_m_s2``)
    sensors : the ``[sensors]`` of all members, or one per member
    estimation : the mission's ``[estimation]``
    timing : the step and the reference density; seed : the mission seed
    g_m_s2 : gravity the filter's strapdown integration uses
    """

    def __init__(
        self,
        backend,
        sensors: SensorsSection | Sequence[SensorsSection],
        estimation: EstimationSection,
        timing: SensorTiming,
        seed: int,
        g_m_s2: float,
    ) -> None:
        self.backend = backend
        n = backend.n_members
        self.suite = SensorSuite(sensors, timing, seed, n)
        self.estimating = estimation.on
        self.prm = np.ascontiguousarray(
            np.stack([ekf_parameter_row(estimation, s, timing, g_m_s2) for s in self.suite.settings])
        )
        self.estimation = estimation
        ring = int(self.prm[:, K.EKF_GPS_LAG].max()) + 1
        self.st = EkfArrays(
            np.zeros((n, N_NOM)), np.zeros((n, N_ERR, N_ERR)), np.zeros((n, ring, LAG_ROW)),
            np.zeros((3, N_ERR, N_ERR)),
        )  # fmt: skip
        self.xs, self.p = self.st.xs, self.st.p
        self.x_seen = np.zeros((n, 12))
        self.diag = np.full((n, len(DIAG_NAMES)), np.nan)
        self._truth = np.zeros((n, len(SENSED_TRUTH_NAMES)))
        self._wind_seen = np.zeros((n, 3))

    def _p0(self) -> np.ndarray:
        e = self.estimation
        d = np.zeros(N_ERR)
        d[E_P : E_P + 3] = e.initial_position_sigma_m**2
        d[E_V : E_V + 3] = e.initial_velocity_sigma_m_s**2
        d[E_TH : E_TH + 3] = e.initial_attitude_sigma_rad**2
        d[E_BG : E_BG + 3] = e.initial_gyro_bias_sigma_rad_s**2
        d[E_BA : E_BA + 3] = e.initial_accel_bias_sigma_m_s2**2
        # (the GPS error states E_GPS stay 0: the sensor's error starts at zero, B&M, mavsim_python)
        d[E_W : E_W + 2] = e.initial_wind_sigma_m_s**2
        return np.diag(d)

    def reset(self, x0: np.ndarray) -> None:
        """Sensors back to t = 0; each filter starts at the true position, ground velocity and attitude."""
        self.suite.reset()
        v = velocity_ned_m_s(x0) + self.backend.wind_ned_m_s
        for i in range(x0.shape[0]):
            nominal_from_truth(np.ascontiguousarray(x0[i]), np.ascontiguousarray(v[i]), self.xs[i])
            self.p[i] = self._p0()
        self.x_seen[:] = x0

    def update(self, k: int, x_true: np.ndarray, wind_ned_m_s: np.ndarray | None):
        wind = self.backend.wind_ned_m_s if wind_ned_m_s is None else wind_ned_m_s
        f_b = self.backend.specific_force_body_m_s2
        self.suite.measure(k, x_true, f_b, wind)
        self._truth[:, :3] = f_b
        self._x_true, self._wind = x_true, wind  # the ground velocity is logged only on logged ticks
        if not self.estimating:
            return x_true, wind_ned_m_s
        ekf_rows(k, self.st, self.suite.meas, self.suite.flags, self.prm, x_true, self.x_seen, self.diag)
        if wind_ned_m_s is None:
            return self.x_seen, None
        self._wind_seen[:, :2] = self.xs[:, 19:21]
        return self.x_seen, self._wind_seen

    def log_groups(self) -> dict[str, tuple[str, ...]]:
        groups = {"sensed_truth": SENSED_TRUTH_NAMES, "meas": self.suite.names}
        if self.estimating:
            groups["est"] = EST_NAMES + DIAG_NAMES
        return groups

    def log_values(self) -> dict[str, np.ndarray]:
        self._truth[:, 3:] = velocity_ned_m_s(self._x_true) + self._wind
        out = {"sensed_truth": self._truth, "meas": self.suite.meas}
        if self.estimating:
            out["est"] = np.concatenate([self.x_seen, self.diag], axis=1)
        return out

    def warm_up(self, x: np.ndarray) -> None:
        """Compile (or load) the two kernels on scratch copies (states untouched)."""
        from uav_jsbsim.sensing._jit_sensors import sense_rows

        s = self.suite
        n = x.shape[0]
        sense_rows(0, x, np.zeros((n, 3)), np.zeros((n, 3)), s._chunk[0].copy(), s.prm, s.outages,
                   s.state.copy(), s.meas.copy(), s.flags.copy())  # fmt: skip
        if self.estimating:
            scratch = EkfArrays(*(a.copy() for a in self.st))
            ekf_rows(0, scratch, s.meas.copy() * 0.0, s.flags.copy(), self.prm, x, self.x_seen.copy(),
                     self.diag.copy())  # fmt: skip
