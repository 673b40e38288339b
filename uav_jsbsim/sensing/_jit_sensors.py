"""The sensor models of one tick, for every member: one kernel call (Beard & McLain 2012, ch. 7).

Inputs per member: the true state row, the true specific force (body axes), the wind, one row of
pre-drawn standard normal and uniform numbers, and the sensors' own state (biases, the GPS
Gauss-Markov error, a fix in flight). Outputs: the measurement row (held between samples) and
which sensors delivered a new sample on this tick.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.frames import velocity_ned_row
from uav_jsbsim.kernels.scalar import clip, sqrt, wrap_pi

__all__ = ["MEAS_NAMES", "N_NOISE", "N_SENSOR_STATE", "sense_rows"]

#: The measurement row (SI, NED, body axes): gyros, accelerometers, GPS position and ground
#: velocity, barometric down position, pitot airspeed, magnetic heading.
MEAS_NAMES: tuple[str, ...] = (
    "meas_p_rad_s", "meas_q_rad_s", "meas_r_rad_s",
    "meas_fx_m_s2", "meas_fy_m_s2", "meas_fz_m_s2",
    "meas_x_m", "meas_y_m", "meas_z_m",
    "meas_vn_m_s", "meas_ve_m_s", "meas_vd_m_s",
    "meas_baro_z_m", "meas_vt_m_s", "meas_psi_rad",
)  # fmt: skip
#: flags: a new sample on this tick from the IMU, the GPS, the air data, the magnetometer
FLAG_IMU, FLAG_GPS, FLAG_AIR, FLAG_MAG = range(4)
#: numbers drawn per member and tick: 21 standard normals, then one uniform in [0, 1) (GPS dropout)
N_NOISE = 22
#: sensor state: gyro bias (3), accel bias (3), GPS error (3), fix in flight (6), its delivery tick
N_SENSOR_STATE = 16


#: Indices of the parameter row (:func:`uav_jsbsim.sensing.sensors.parameter_row`).
PRM_IMU_EVERY = 0
PRM_GYRO_SIGMA = 1
PRM_GYRO_A = 2
PRM_GYRO_DRIVE = 3
PRM_GYRO_SAT = 4
PRM_ACC_SIGMA = 5
PRM_ACC_A = 6
PRM_ACC_DRIVE = 7
PRM_ACC_SAT = 8
PRM_GPS_EVERY = 9
PRM_GPS_A = 10
PRM_GPS_DRIVE_NE = 11
PRM_GPS_DRIVE_D = 12
PRM_GPS_VEL_SIGMA = 13
PRM_GPS_LATENCY = 14
PRM_GPS_DROP = 15
PRM_AIR_EVERY = 16
PRM_RHO0 = 17
PRM_G0 = 18
PRM_STATIC_SIGMA = 19
PRM_DIFF_SIGMA = 20
PRM_MAG_EVERY = 21
PRM_MAG_SIGMA = 22
PRM_MAG_BIAS = 23
PRM_N = 24


@kernel
def _in_outage(k: int, outages: np.ndarray) -> bool:
    """Whether tick ``k`` lies in one of the outage windows [start tick, end tick)."""
    for j in range(outages.shape[0]):
        if outages[j, 0] <= k < outages[j, 1]:
            return True
    return False


@kernel
def _imu(
    x: np.ndarray, f_b: np.ndarray, w: np.ndarray, prm: np.ndarray, st: np.ndarray, m: np.ndarray
) -> None:
    """Gyros and accelerometers: truth + Gauss-Markov bias + white noise, clipped (B&M eqs. 7.1-7.5)."""
    sat_g, sat_a = prm[PRM_GYRO_SAT], prm[PRM_ACC_SAT]
    for a in range(3):
        st[a] = prm[PRM_GYRO_A] * st[a] + prm[PRM_GYRO_DRIVE] * w[3 + a]
        st[3 + a] = prm[PRM_ACC_A] * st[3 + a] + prm[PRM_ACC_DRIVE] * w[9 + a]
        m[a] = clip(x[9 + a] + st[a] + prm[PRM_GYRO_SIGMA] * w[a], -sat_g, sat_g)
        m[3 + a] = clip(f_b[a] + st[3 + a] + prm[PRM_ACC_SIGMA] * w[6 + a], -sat_a, sat_a)


@kernel
def _gps_fix(k: int, x: np.ndarray, wind: np.ndarray, w: np.ndarray, prm: np.ndarray, st: np.ndarray) -> None:
    """A fix taken on tick ``k``: position + Gauss-Markov error (B&M eq. 7.17), ground velocity + noise."""
    drive = (prm[PRM_GPS_DRIVE_NE], prm[PRM_GPS_DRIVE_NE], prm[PRM_GPS_DRIVE_D])
    vn, ve, vd = velocity_ned_row(x[3], x[4], x[5], x[6], x[7], x[8])
    v = (vn + wind[0], ve + wind[1], vd + wind[2])
    for a in range(3):
        st[6 + a] = prm[PRM_GPS_A] * st[6 + a] + drive[a] * w[12 + a]
        st[9 + a] = x[a] + st[6 + a]
        st[12 + a] = v[a] + prm[PRM_GPS_VEL_SIGMA] * w[15 + a]
    st[15] = k + prm[PRM_GPS_LATENCY]


@kernel
def _sense_member(
    k: int,
    x: np.ndarray,
    f_b: np.ndarray,
    wind: np.ndarray,
    w: np.ndarray,
    prm: np.ndarray,
    outages: np.ndarray,
    s: np.ndarray,
    m: np.ndarray,
    flags: np.ndarray,
) -> None:
    """Tick ``k`` of one member's sensors: its rows of :func:`sense_rows`' arrays, its own parameters."""
    for j in range(4):
        flags[j] = 0
    if k % int(prm[PRM_IMU_EVERY]) == 0:
        _imu(x, f_b, w, prm, s, m)
        flags[FLAG_IMU] = 1
    if k % int(prm[PRM_GPS_EVERY]) == 0:
        if w[21] < prm[PRM_GPS_DROP] or _in_outage(k, outages):
            # the error process runs on; no fix reaches the autopilot (logged as NaN)
            s[6] = prm[PRM_GPS_A] * s[6] + prm[PRM_GPS_DRIVE_NE] * w[12]
            s[7] = prm[PRM_GPS_A] * s[7] + prm[PRM_GPS_DRIVE_NE] * w[13]
            s[8] = prm[PRM_GPS_A] * s[8] + prm[PRM_GPS_DRIVE_D] * w[14]
            s[15] = -1.0
            for a in range(6):
                m[6 + a] = math.nan
        else:
            _gps_fix(k, x, wind, w, prm, s)
    if s[15] >= 0.0 and k >= s[15]:
        for a in range(6):
            m[6 + a] = s[9 + a]
        s[15] = -1.0
        flags[FLAG_GPS] = 1
    if k % int(prm[PRM_AIR_EVERY]) == 0:
        rho_g = prm[PRM_RHO0] * prm[PRM_G0]
        # B&M eq. 7.9: p_static = rho g h (+ noise), h the height above the mission origin
        p_static = rho_g * (-x[2]) + prm[PRM_STATIC_SIGMA] * w[18]
        m[12] = -p_static / rho_g
        # B&M eq. 7.10: p_diff = rho Va^2 / 2 (+ noise); a negative reading is read as 0
        p_diff = 0.5 * prm[PRM_RHO0] * x[3] * x[3] + prm[PRM_DIFF_SIGMA] * w[19]
        m[13] = sqrt(2.0 * max(p_diff, 0.0) / prm[PRM_RHO0])
        flags[FLAG_AIR] = 1
    if k % int(prm[PRM_MAG_EVERY]) == 0:
        m[14] = wrap_pi(x[8] + prm[PRM_MAG_BIAS] + prm[PRM_MAG_SIGMA] * w[20])
        flags[FLAG_MAG] = 1


@kernel
def sense_rows(
    k: int,
    x: np.ndarray,
    f_b: np.ndarray,
    wind: np.ndarray,
    noise: np.ndarray,
    prm: np.ndarray,
    outages: np.ndarray,
    st: np.ndarray,
    meas: np.ndarray,
    flags: np.ndarray,
) -> None:
    """Tick ``k`` of every member's sensors: ``meas`` (N, 15) updated where a sensor sampled,
    ``flags`` (N, 4) set to 1 for the sensors that delivered a sample (0 else). ``prm`` (N, PRM_N)
    holds each member's parameters, ``outages`` (N, M, 2) its GPS outage windows in ticks."""
    for i in range(x.shape[0]):
        _sense_member(k, x[i], f_b[i], wind[i], noise[i], prm[i], outages[i], st[i], meas[i], flags[i])
