"""An error-state INS/GPS extended Kalman filter per member, one kernel call a tick.

The nominal state integrates the IMU (strapdown, flat non-rotating earth): position and
velocity in NED, the attitude quaternion body -> NED, and holds the gyro and accelerometer
biases, the GPS Gauss-Markov error (Beard & McLain 2012, eq. 7.17) and the horizontal wind.
The 20 error states (position, velocity, attitude angle in body axes, the two biases, the GPS
error, the wind) carry the covariance (Sola 2017, "Quaternion kinematics for the error-state
Kalman filter", secs. 5.3-6.3, local angular error). GPS position and velocity, barometric
altitude, pitot airspeed and magnetic heading are fused one scalar at a time (diagonal
measurement noise), then the error is injected into the nominal state.

A GPS fix that reaches the filter ``L`` ticks after it was taken is fused at the time it was
taken: each tick's starting state, covariance and measurements are kept in a ring of ``L + 1``
ticks; a late fix rolls the filter back to its tick, fuses it there and runs the stored ticks
again up to now (the "recalculation" method of Larsen, Andersen, Ravn and Poulsen 1998,
"Incorporation of time delayed measurements in a discrete-time Kalman filter", Proc. 37th IEEE
CDC: the optimal estimate, at the cost of L re-run ticks per fix).

The true state enters only the diagnostics (normalised estimation error squared), never the filter.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import wrap_pi

__all__ = ["DIAG_NAMES", "LAG_ROW", "N_ERR", "N_NOM", "EkfArrays", "ekf_rows", "nominal_from_truth"]

#: error-state size and the nominal state's size (quaternion: 4 numbers for 3 angles)
N_ERR, N_NOM = 20, 21
#: error-state blocks: position, velocity, attitude, gyro bias, accel bias, GPS error, wind (N, E)
E_P, E_V, E_TH, E_BG, E_BA, E_GPS, E_W = 0, 3, 6, 9, 12, 15, 18
#: nominal-state blocks
X_P, X_V, X_Q, X_BG, X_BA, X_GPS, X_W = 0, 3, 6, 10, 13, 16, 19

DIAG_NAMES: tuple[str, ...] = (
    "est_sd_x_m", "est_sd_y_m", "est_sd_z_m",
    "est_vn_m_s", "est_ve_m_s", "est_vd_m_s",
    "est_sd_phi_rad", "est_sd_theta_rad", "est_sd_psi_rad",
    "est_wind_n_m_s", "est_wind_e_m_s",
    "est_bias_p_rad_s", "est_bias_q_rad_s", "est_bias_r_rad_s",
    "est_nees_att", "est_nees_pos",
)  # fmt: skip


#: Indices of the filter's parameter row (:func:`uav_jsbsim.sensing.estimator.ekf_parameter_row`).
EKF_G = 0
EKF_GYRO_VAR = 1
EKF_ACC_VAR = 2
EKF_GB_WALK_VAR = 3
EKF_AB_WALK_VAR = 4
EKF_WIND_WALK_VAR = 5
EKF_GPS_POS_VAR = 6
EKF_GPS_VEL_VAR = 7
EKF_BARO_VAR = 8
EKF_AIRSPEED_VAR = 9
EKF_HEADING_VAR = 10
EKF_GPS_K = 11
EKF_GPS_Q_NE = 12
EKF_GPS_Q_D = 13
EKF_IMU_DT = 14
EKF_SIDESLIP_VAR = 15
#: age of a GPS fix when it arrives (ticks) that the filter undoes; 0: fused as current
EKF_GPS_LAG = 16
EKF_N = 17

#: one tick of the lag ring: nominal state, covariance, then that tick's measurements and flags
LAG_XS, LAG_P, LAG_M, LAG_F = 0, N_NOM, N_NOM + N_ERR * N_ERR, N_NOM + N_ERR * N_ERR + 15
LAG_ROW = LAG_F + 4


class EkfArrays(NamedTuple):
    """Every member's filter state, as :func:`ekf_rows` reads and writes it."""

    #: nominal states (N, N_NOM)
    xs: np.ndarray
    #: error covariances (N, N_ERR, N_ERR)
    p: np.ndarray
    #: lag rings (N, B, LAG_ROW), B at least the largest EKF_GPS_LAG + 1
    lag: np.ndarray
    #: scratch (3, N_ERR, N_ERR)
    work: np.ndarray


@kernel
def _dcm(q: np.ndarray, r: np.ndarray) -> None:
    """``r`` (3, 3) = rotation body -> NED of the unit quaternion ``q`` = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@kernel
def _rotate_quat(q: np.ndarray, ax: float, ay: float, az: float) -> None:
    """``q`` <- q (x) exp(a / 2), a rotation vector in body axes (rad), renormalised."""
    angle = math.sqrt(ax * ax + ay * ay + az * az)
    if angle > 1e-12:
        s = math.sin(0.5 * angle) / angle
        dw, dx, dy, dz = math.cos(0.5 * angle), ax * s, ay * s, az * s
    else:
        dw, dx, dy, dz = 1.0, 0.5 * ax, 0.5 * ay, 0.5 * az
    w, x, y, z = q[0], q[1], q[2], q[3]
    q[0] = w * dw - x * dx - y * dy - z * dz
    q[1] = w * dx + x * dw + y * dz - z * dy
    q[2] = w * dy - x * dz + y * dw + z * dx
    q[3] = w * dz + x * dy - y * dx + z * dw
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for j in range(4):
        q[j] /= norm


@kernel
def nominal_from_truth(x: np.ndarray, v_ned: np.ndarray, xs: np.ndarray) -> None:
    """The nominal state at the start: position, ground velocity and attitude of the true state
    row ``x``; biases, GPS error and wind zero."""
    for j in range(N_NOM):
        xs[j] = 0.0
    for a in range(3):
        xs[X_P + a] = x[a]
        xs[X_V + a] = v_ned[a]
    cf, sf = math.cos(0.5 * x[6]), math.sin(0.5 * x[6])
    ct, st = math.cos(0.5 * x[7]), math.sin(0.5 * x[7])
    cp, sp = math.cos(0.5 * x[8]), math.sin(0.5 * x[8])
    xs[X_Q] = cf * ct * cp + sf * st * sp
    xs[X_Q + 1] = sf * ct * cp - cf * st * sp
    xs[X_Q + 2] = cf * st * cp + sf * ct * sp
    xs[X_Q + 3] = cf * ct * sp - sf * st * cp


@kernel
def _put(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n: int, i: int, j: int, v: float) -> int:
    """Append the entry (i, j, v) to a sparse matrix held as three arrays of which ``n`` are used."""
    rows[n], cols[n], vals[n] = i, j, v
    return n + 1


@kernel
def _predict(
    xs: np.ndarray, p: np.ndarray, m: np.ndarray, prm: np.ndarray, r: np.ndarray, g: np.ndarray
) -> None:
    """Strapdown step over one IMU period and P <- F P F' + Q, F = I + A dt (Sola 2017, eq. 269)."""
    dt = prm[EKF_IMU_DT]
    _dcm(xs[X_Q : X_Q + 4], r)
    w0, w1, w2 = m[0] - xs[X_BG], m[1] - xs[X_BG + 1], m[2] - xs[X_BG + 2]
    a0, a1, a2 = m[3] - xs[X_BA], m[4] - xs[X_BA + 1], m[5] - xs[X_BA + 2]
    for i in range(3):
        acc = r[i, 0] * a0 + r[i, 1] * a1 + r[i, 2] * a2 + (prm[EKF_G] if i == 2 else 0.0)
        xs[X_P + i] += xs[X_V + i] * dt + 0.5 * acc * dt * dt
        xs[X_V + i] += acc * dt
    _rotate_quat(xs[X_Q : X_Q + 4], w0 * dt, w1 * dt, w2 * dt)
    # F = I + A dt, A sparse (Sola 2017, eq. 269): its 33 non-zeros (row, column, value dt)
    nz_r, nz_c, nz_v = np.empty(40, np.int64), np.empty(40, np.int64), np.empty(40)
    n = 0
    for i in range(3):
        n = _put(nz_r, nz_c, nz_v, n, E_P + i, E_V + i, dt)
        n = _put(nz_r, nz_c, nz_v, n, E_TH + i, E_BG + i, -dt)
        n = _put(nz_r, nz_c, nz_v, n, E_GPS + i, E_GPS + i, -prm[EKF_GPS_K] * dt)
        for j in range(3):
            n = _put(nz_r, nz_c, nz_v, n, E_V + i, E_BA + j, -r[i, j] * dt)
        # -R [a]x, with [v]x = [[0, -v2, v1], [v2, 0, -v0], [-v1, v0, 0]]
        n = _put(nz_r, nz_c, nz_v, n, E_V + i, E_TH, -(r[i, 1] * a2 - r[i, 2] * a1) * dt)
        n = _put(nz_r, nz_c, nz_v, n, E_V + i, E_TH + 1, -(r[i, 2] * a0 - r[i, 0] * a2) * dt)
        n = _put(nz_r, nz_c, nz_v, n, E_V + i, E_TH + 2, -(r[i, 0] * a1 - r[i, 1] * a0) * dt)
    # -[w]x
    n = _put(nz_r, nz_c, nz_v, n, E_TH, E_TH + 1, w2 * dt)
    n = _put(nz_r, nz_c, nz_v, n, E_TH, E_TH + 2, -w1 * dt)
    n = _put(nz_r, nz_c, nz_v, n, E_TH + 1, E_TH, -w2 * dt)
    n = _put(nz_r, nz_c, nz_v, n, E_TH + 1, E_TH + 2, w0 * dt)
    n = _put(nz_r, nz_c, nz_v, n, E_TH + 2, E_TH, w1 * dt)
    n = _put(nz_r, nz_c, nz_v, n, E_TH + 2, E_TH + 1, -w0 * dt)
    # F P F' = G + G (A dt)' with G = P + (A dt) P: two sparse passes instead of two dense products
    g[:, :] = p
    for e in range(n):
        i, k, a = nz_r[e], nz_c[e], nz_v[e]
        for j in range(N_ERR):
            g[i, j] += a * p[k, j]
    p[:, :] = g
    for e in range(n):
        j, k, a = nz_r[e], nz_c[e], nz_v[e]
        for i in range(N_ERR):
            p[i, j] += a * g[i, k]
    q_diag = (
        (E_V, prm[EKF_ACC_VAR] * dt * dt), (E_TH, prm[EKF_GYRO_VAR] * dt * dt),
        (E_BG, prm[EKF_GB_WALK_VAR] * dt), (E_BA, prm[EKF_AB_WALK_VAR] * dt),
    )  # fmt: skip
    for start, var in q_diag:
        for a in range(3):
            p[start + a, start + a] += var
    p[E_GPS, E_GPS] += prm[EKF_GPS_Q_NE] * dt
    p[E_GPS + 1, E_GPS + 1] += prm[EKF_GPS_Q_NE] * dt
    p[E_GPS + 2, E_GPS + 2] += prm[EKF_GPS_Q_D] * dt
    p[E_W, E_W] += prm[EKF_WIND_WALK_VAR] * dt
    p[E_W + 1, E_W + 1] += prm[EKF_WIND_WALK_VAR] * dt


@kernel
def _scalar_update(
    p: np.ndarray, h: np.ndarray, resid: float, var: float, dx: np.ndarray, ph: np.ndarray
) -> None:
    """A scalar measurement, ``resid = z - h(x_nominal)`` of variance ``var``: ``dx`` and P updated."""
    for i in range(N_ERR):
        s = 0.0
        for j in range(N_ERR):
            if h[j] != 0.0:
                s += p[i, j] * h[j]
        ph[i] = s
    s_var = var
    innov = resid
    for j in range(N_ERR):
        s_var += h[j] * ph[j]
        innov -= h[j] * dx[j]
    if not s_var > 0.0:
        return
    for i in range(N_ERR):
        k_i = ph[i] / s_var
        dx[i] += k_i * innov
        for j in range(N_ERR):
            p[i, j] -= k_i * ph[j]


@kernel
def _inject(xs: np.ndarray, p: np.ndarray, dx: np.ndarray) -> None:
    """Nominal state <- nominal (+) error; the error back to zero; P symmetrised."""
    for a in range(3):
        xs[X_P + a] += dx[E_P + a]
        xs[X_V + a] += dx[E_V + a]
        xs[X_BG + a] += dx[E_BG + a]
        xs[X_BA + a] += dx[E_BA + a]
        xs[X_GPS + a] += dx[E_GPS + a]
    xs[X_W] += dx[E_W]
    xs[X_W + 1] += dx[E_W + 1]
    _rotate_quat(xs[X_Q : X_Q + 4], dx[E_TH], dx[E_TH + 1], dx[E_TH + 2])
    for i in range(N_ERR):
        dx[i] = 0.0
        for j in range(i + 1, N_ERR):
            s = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = s
            p[j, i] = s


@kernel
def _aid(xs, p, m: np.ndarray, gps: bool, air: bool, mag: bool, prm: np.ndarray, r: np.ndarray, work) -> None:
    """Fuse the aiding measurements that arrived on this tick (GPS, baro + pitot, heading)."""
    h, dx, ph = work[0], work[1], work[2]
    for j in range(N_ERR):
        dx[j] = 0.0
    if gps:
        for a in range(3):
            h[:] = 0.0
            h[E_P + a], h[E_GPS + a] = 1.0, 1.0
            _scalar_update(p, h, m[6 + a] - xs[X_P + a] - xs[X_GPS + a], prm[EKF_GPS_POS_VAR], dx, ph)
            h[:] = 0.0
            h[E_V + a] = 1.0
            _scalar_update(p, h, m[9 + a] - xs[X_V + a], prm[EKF_GPS_VEL_VAR], dx, ph)
    if air:
        h[:] = 0.0
        h[E_P + 2] = 1.0
        _scalar_update(p, h, m[12] - xs[X_P + 2], prm[EKF_BARO_VAR], dx, ph)
        van, vae, vad = xs[X_V] - xs[X_W], xs[X_V + 1] - xs[X_W + 1], xs[X_V + 2]
        va = math.sqrt(van * van + vae * vae + vad * vad)
        if va > 1.0:  # the pitot reads the air-relative speed |v - wind| (B&M eq. 7.10)
            h[:] = 0.0
            h[E_V], h[E_V + 1], h[E_V + 2] = van / va, vae / va, vad / va
            h[E_W], h[E_W + 1] = -van / va, -vae / va
            _scalar_update(p, h, m[13] - va, prm[EKF_AIRSPEED_VAR], dx, ph)
            # Pseudo-measurement: no sideslip, the air velocity's body-y component is zero (as Beard &
            # McLain's ch. 8 filters assume); it makes the cross-track wind observable.
            _dcm(xs[X_Q : X_Q + 4], r)
            vb0 = r[0, 0] * van + r[1, 0] * vae + r[2, 0] * vad
            vb1 = r[0, 1] * van + r[1, 1] * vae + r[2, 1] * vad
            vb2 = r[0, 2] * van + r[1, 2] * vae + r[2, 2] * vad
            h[:] = 0.0
            h[E_V], h[E_V + 1], h[E_V + 2] = r[0, 1], r[1, 1], r[2, 1]
            h[E_W], h[E_W + 1] = -r[0, 1], -r[1, 1]
            h[E_TH], h[E_TH + 2] = vb2, -vb0  # d(R' v)/d(angle error) = [v_b]x, its row 1
            _scalar_update(p, h, -vb1, prm[EKF_SIDESLIP_VAR] * va * va, dx, ph)
    if mag:
        _dcm(xs[X_Q : X_Q + 4], r)
        den = r[0, 0] * r[0, 0] + r[1, 0] * r[1, 0]
        if den > 1e-6:  # heading psi = atan2(R10, R00); its slope in the body-axis angle error
            h[:] = 0.0
            h[E_TH + 1] = (r[1, 0] * r[0, 2] - r[0, 0] * r[1, 2]) / den
            h[E_TH + 2] = (r[0, 0] * r[1, 1] - r[1, 0] * r[0, 1]) / den
            psi = math.atan2(r[1, 0], r[0, 0])
            _scalar_update(p, h, wrap_pi(m[14] - psi), prm[EKF_HEADING_VAR], dx, ph)
    _inject(xs, p, dx)


@kernel
def _nees3(e0: float, e1: float, e2: float, c: np.ndarray) -> float:
    """e' C^-1 e for a 3x3 covariance ``c`` (Cramer's rule); NaN when C is singular."""
    a, b, cc = c[0, 0], c[0, 1], c[0, 2]
    d, e, f = c[1, 1], c[1, 2], c[2, 2]
    i00, i01, i02 = d * f - e * e, cc * e - b * f, b * e - cc * d
    i11, i12, i22 = a * f - cc * cc, b * cc - a * e, a * d - b * b
    det = a * i00 + b * i01 + cc * i02
    if not det > 0.0:
        return math.nan
    quad = (
        i00 * e0 * e0 + i11 * e1 * e1 + i22 * e2 * e2 + 2.0 * (i01 * e0 * e1 + i02 * e0 * e2 + i12 * e1 * e2)
    )
    return quad / det


@kernel
def _output(
    xs, p, m: np.ndarray, x_true: np.ndarray, r: np.ndarray, c: np.ndarray, out: np.ndarray, diag
) -> None:
    """The estimate as a state row (the layout of :mod:`uav_jsbsim.state`) and the diagnostics row."""
    _dcm(xs[X_Q : X_Q + 4], r)
    phi, theta, psi = (
        math.atan2(r[2, 1], r[2, 2]),
        -math.asin(max(-1.0, min(1.0, r[2, 0]))),
        math.atan2(r[1, 0], r[0, 0]),
    )
    van, vae, vad = xs[X_V] - xs[X_W], xs[X_V + 1] - xs[X_W + 1], xs[X_V + 2]
    u = r[0, 0] * van + r[1, 0] * vae + r[2, 0] * vad  # body axes: R' v_air
    v = r[0, 1] * van + r[1, 1] * vae + r[2, 1] * vad
    w = r[0, 2] * van + r[1, 2] * vae + r[2, 2] * vad
    vt = math.sqrt(u * u + v * v + w * w)
    for a in range(3):
        out[a] = xs[X_P + a]
        out[9 + a] = m[a] - xs[X_BG + a]
    out[3], out[4] = vt, math.atan2(w, u)
    out[5] = math.asin(max(-1.0, min(1.0, v / vt))) if vt > 0.0 else 0.0
    out[6], out[7], out[8] = phi, theta, psi
    # Euler-angle covariance: d(Euler) = E d(theta_body), E the body-rate -> Euler-rate matrix
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    e_mat = ((1.0, sf * tt, cf * tt), (0.0, cf, -sf), (0.0, sf / ct, cf / ct))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for l in range(3):
                    s += e_mat[i][k] * p[E_TH + k, E_TH + l] * e_mat[j][l]
            c[i, j] = s
    for a in range(3):
        diag[a] = math.sqrt(max(p[E_P + a, E_P + a], 0.0))
        diag[3 + a] = xs[X_V + a]
        diag[6 + a] = math.sqrt(max(c[a, a], 0.0))
        diag[11 + a] = xs[X_BG + a]
    diag[9], diag[10] = xs[X_W], xs[X_W + 1]
    diag[14] = _nees3(wrap_pi(x_true[6] - phi), wrap_pi(x_true[7] - theta), wrap_pi(x_true[8] - psi), c)
    diag[15] = _nees3(
        x_true[0] - out[0], x_true[1] - out[1], x_true[2] - out[2], p[E_P : E_P + 3, E_P : E_P + 3]
    )


@kernel
def _lag_store(ring: np.ndarray, xs: np.ndarray, p: np.ndarray, m: np.ndarray, flags: np.ndarray) -> None:
    """One tick of the lag ring: the state the tick starts from and what it measured (GPS left out)."""
    for j in range(N_NOM):
        ring[LAG_XS + j] = xs[j]
    for i in range(N_ERR):
        for j in range(N_ERR):
            ring[LAG_P + i * N_ERR + j] = p[i, j]
    for j in range(15):
        ring[LAG_M + j] = m[j]
    for j in range(4):
        ring[LAG_F + j] = flags[j]
    ring[LAG_F + 1] = 0.0


@kernel
def _replay(k: int, lag: int, xs, p, m: np.ndarray, ring: np.ndarray, prm: np.ndarray, work) -> None:
    """The GPS fix in ``m`` arrived on tick ``k``, taken on tick ``k - lag``: back to that tick's
    state, fuse the fix there, run the stored ticks again up to ``k`` (Larsen et al. 1998)."""
    r, f, row = work[0, :3, :3], work[1], work[2, 3]
    then = ring[(k - lag) % (lag + 1)]
    for j in range(N_NOM):
        xs[j] = then[LAG_XS + j]
    for i in range(N_ERR):
        for j in range(N_ERR):
            p[i, j] = then[LAG_P + i * N_ERR + j]
    for t in range(k - lag, k):
        tick = ring[t % (lag + 1)]
        for j in range(15):
            row[j] = tick[LAG_M + j]
        if t == k - lag:
            for j in range(6):
                row[6 + j] = m[6 + j]
        if tick[LAG_F] == 1.0:
            _predict(xs, p, row, prm, r, f)
        _aid(xs, p, row, t == k - lag, tick[LAG_F + 2] == 1.0, tick[LAG_F + 3] == 1.0, prm, r, work[2, :3])


@kernel
def ekf_rows(k: int, st: EkfArrays, meas: np.ndarray, flags: np.ndarray, prm: np.ndarray, x_true, x_seen,
             diag) -> None:  # fmt: skip
    """Tick ``k`` of every member's filter: predict on an IMU sample, fuse the aiding samples (a
    late GPS fix at the tick it was taken), write the estimate ``x_seen`` (N, 12) and the
    diagnostics ``diag`` (N, len(DIAG_NAMES)). ``prm`` (N, EKF_N): each member's settings."""
    work = st.work
    r = work[0, :3, :3]
    for i in range(st.xs.shape[0]):
        xs, p, m, fl = st.xs[i], st.p[i], meas[i], flags[i]
        lag = int(prm[i, EKF_GPS_LAG])
        gps = fl[1] == 1
        if lag > 0:
            if gps and k >= lag:
                _replay(k, lag, xs, p, m, st.lag[i], prm[i], work)
            _lag_store(st.lag[i, k % (lag + 1)], xs, p, m, fl)
            gps = gps and k < lag  # a fix older than the flight: fused as it comes
        if fl[0] == 1:
            _predict(xs, p, m, prm[i], work[0, :3, :3], work[1])
        _aid(xs, p, m, gps, fl[2] == 1, fl[3] == 1, prm[i], r, work[2, :3])
        _output(xs, p, m, x_true[i], r, work[0, 3:6, :3], x_seen[i], diag[i])
