"""The air of the twin written once as kernels: shear, gusts, Dryden turbulence, the wind field and
the shared frozen turbulence field (:mod:`uav_jsbsim.model.turbulence_field`).

Sources: MIL-F-8785C (1980) section 3.7 (Dryden spectra, scale lengths, intensities, Fig. 7);
MIL-HDBK-1797 (log shear law, z0 = 0.15 ft); JSBSim's FGWinds (the one-minus-cosine gust).
:mod:`uav_jsbsim.model.environment` holds the configuration and packs these arrays; the random
numbers stay numpy's (drawn in blocks per member there, one (6, N) row handed in per step).

Packed arrays (float64):

* ``table`` (3, 12): MIL-F-8785C Fig. 7 breakpoints (ft) in row 0, the severity's sigma (ft/s)
  in row 1, and in row 2 ``[w20_m_s, b_m, k_p, rtol_airspeed, atol_altitude_m]`` (``k_p`` the p_g
  gain sqrt(0.1 pi^(7/3) 4^(-1/3) b^(-4/3)));
* ``coef`` (12, 2, N): the discrete filters' coefficients in the order of the ``C_*`` rows;
* ``at`` (3, N): the airspeeds, altitudes and step the coefficients were computed for;
* ``state`` (5, 2, N): the filters' states in the order of the ``S_*`` rows;
* ``field`` (14,): the ``F_*`` entries (frame, steady wind, shear, turbulence axes, last time);
  ``gusts`` (G, 8): per gust its trigger time, the end of its window, rise, hold, decay (s) and
  the peak air velocity (NED, m/s).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import sqrt

__all__ = [
    "N_COEF",
    "N_FIELD",
    "N_STATE",
    "SHEAR_LOG",
    "SHEAR_NONE",
    "SHEAR_POWER",
    "dryden_coefficients",
    "dryden_scales",
    "dryden_step",
    "field_fade",
    "field_gusts",
    "field_point",
    "field_point_span",
    "gust_factor",
    "mean_wind_rows",
    "shared_field_sample",
    "shear_factor",
    "turbulence_to_ned",
    "windfield_sample",
]

# rows of the packed coefficients
C_PHI1, C_C1, C_E, C_L11, C_L21, C_L22, C_GAIN2, C_SQ3TAU, C_GAIN1, C_PHIQR, C_KQR, C_TAU2 = range(12)
N_COEF = 12
# rows of the packed filter states: g1 (u, p), z1 (v, w), z2 (v, w), qr (q, r), vw (v, w)
S_G1, S_Z1, S_Z2, S_QR, S_VW = range(5)
N_STATE = 5
# the settings row of ``table``
T_W20, T_B, T_KP, T_RTOL, T_ATOL = range(5)
# the wind field's row
(F_H_REF, F_GROUND, F_STEADY_N, F_STEADY_E, F_STEADY_D, F_LAW, F_REF, F_PARAM, F_LOG_REF,
 F_TURBULENT, F_COS, F_SIN, F_T_PREV, F_SPARE) = range(14)  # fmt: skip
N_FIELD = 14
# shear laws
SHEAR_NONE, SHEAR_POWER, SHEAR_LOG = 0, 1, 2

_FT_M = 0.3048
_PI = math.pi
_SQRT3 = math.sqrt(3.0)


# --- MIL-F-8785C Dryden turbulence -------------------------------------------------------------


@kernel
def _interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """Linear interpolation in increasing ``xp``, the end values beyond (NaN kept)."""
    m = xp.shape[0]
    if x != x:
        return x
    if x <= xp[0]:
        return fp[0]
    if x >= xp[m - 1]:
        return fp[m - 1]
    j = 0
    while xp[j + 1] < x:
        j += 1
    return fp[j] + (fp[j + 1] - fp[j]) * (x - xp[j]) / (xp[j + 1] - xp[j])


@kernel
def dryden_scales(altitude_m: float, table: np.ndarray) -> tuple[float, float, float, float]:
    """MIL-F-8785C 3.7.2 intensities and scale lengths ``(sigma_u, sigma_w, L_u, L_w)`` (m/s, m).

    Below 1000 ft: L_w = h, L_u = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20,
    sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4 (h in ft, at least 10 ft as in JSBSim); above
    2000 ft: L = 1750 ft and sigma from the Fig. 7 curve; linear between, as JSBSim does.
    """
    h = max(altitude_m / _FT_M, 10.0) if altitude_m == altitude_m else altitude_m
    sw_low = 0.1 * table[2, T_W20] / _FT_M
    if h <= 1000.0:
        base = 0.177 + 0.000823 * h
        l_u, l_w, s_u, s_w = h / base**1.2, h, sw_low / base**0.4, sw_low
    else:
        poe = _interp(h, table[0], table[1])
        frac = min((h - 1000.0) / 1000.0, 1.0)
        length = 1000.0 + frac * 750.0
        sigma = sw_low + frac * (poe - sw_low)
        l_u, l_w, s_u, s_w = length, length, sigma, sigma
    return s_u * _FT_M, s_w * _FT_M, l_u * _FT_M, l_w * _FT_M


@kernel
def _decay_integrals(x: float) -> tuple[float, float, float]:
    """e^-x sum_{k>=n} x^k/k! for n = 1, 2, 3 (x >= 0): expm1, then Taylor series below 0.05
    (relative error < 1e-12) and the closed form above."""
    f0 = -math.expm1(-x)
    e = math.exp(-x)
    if x < 0.05:
        f1 = e * (0.5 * x * x) * (1 + x / 3 * (1 + x / 4 * (1 + x / 5 * (1 + x / 6 * (1 + x / 7)))))
        f2 = e * (x * x * x / 6) * (1 + x / 4 * (1 + x / 5 * (1 + x / 6 * (1 + x / 7 * (1 + x / 8)))))
        return f0, f1, f2
    f1 = f0 - x * e
    return f0, f1, f1 - 0.5 * x * x * e


@kernel
def _second_order(coef: np.ndarray, k: int, i: int, tau_s: float, sigma: float, h_s: float) -> None:
    """The exact discretisation over ``h_s`` of the Dryden form sigma sqrt(tau/pi) (1 + sqrt(3) tau s)
    / (1 + tau s)^2: states z1' = -a z1 + n, z2' = z1 - a z2 (white noise of intensity pi), the
    step's noise covariance and its Cholesky factor."""
    a = 1.0 / tau_s
    f0, f1, f2 = _decay_integrals(2.0 * a * h_s)
    l11 = math.sqrt(_PI * f0 / (2.0 * a))
    l21 = _PI * f1 / (4.0 * a * a) / l11
    coef[C_L11, k, i] = l11
    coef[C_L21, k, i] = l21
    coef[C_L22, k, i] = sqrt(max(_PI * f2 / (4.0 * a * a * a) - l21 * l21, 0.0))
    coef[C_E, k, i] = math.exp(-a * h_s)
    coef[C_GAIN2, k, i] = sigma * math.sqrt(tau_s / _PI) * a * a
    coef[C_SQ3TAU, k, i] = _SQRT3 * tau_s
    coef[C_TAU2, k, i] = tau_s


@kernel
def dryden_coefficients(h_s: float, airspeed_m_s, altitude_m, table, coef, at) -> None:
    """The discrete filters' coefficients for the step ``h_s`` (s) at each member's airspeed and
    altitude into ``coef``; ``at`` records them. u_g and p_g first order (time constants L_u/V and
    4b/(pi V)); v_g, w_g second order (L_v = L_u, L_w); q_g = (s/V)/(1 + 4b s/(pi V)) w_g,
    r_g = (s/V)/(1 + 3b s/(pi V)) v_g, ramp-invariant."""
    b_m = table[2, T_B]
    for i in range(airspeed_m_s.shape[0]):
        v = max(airspeed_m_s[i], 1.0)
        s_u, s_w, l_u, l_w = dryden_scales(altitude_m[i], table)
        sigma_p = table[2, T_KP] * s_w * l_w ** (-1.0 / 3.0)  # MIL-F-8785C's Phi_p
        for k in range(2):
            tau1 = l_u / v if k == 0 else 4.0 * b_m / (_PI * v)  # u, p
            coef[C_PHI1, k, i] = math.exp(-h_s / tau1)
            coef[C_C1, k, i] = math.sqrt(-math.expm1(-2.0 * h_s / tau1))
            coef[C_GAIN1, k, i] = s_u if k == 0 else sigma_p
            _second_order(coef, k, i, l_u / v if k == 0 else l_w / v, s_u if k == 0 else s_w, h_s)  # v, w
            tau_qr = 4.0 * b_m / (_PI * v) if k == 0 else 3.0 * b_m / (_PI * v)  # q from w, r from v
            phi_qr = math.exp(-h_s / tau_qr)
            coef[C_PHIQR, k, i] = phi_qr
            coef[C_KQR, k, i] = (1.0 - phi_qr) / (v * h_s)
        at[0, i] = airspeed_m_s[i]
        at[1, i] = altitude_m[i]
        at[2, i] = h_s


@kernel
def _stale(dt_s: float, airspeed_m_s: np.ndarray, altitude_m: np.ndarray, table, at: np.ndarray) -> bool:
    """The step, an airspeed (relative) or an altitude moved beyond the tolerances since ``at``."""
    for i in range(airspeed_m_s.shape[0]):
        h = at[2, i]
        if abs(dt_s - h) > 1e-9 * h or abs(airspeed_m_s[i] - at[0, i]) > table[2, T_RTOL] * at[0, i]:
            return True
        if abs(altitude_m[i] - at[1, i]) > table[2, T_ATOL]:
            return True
    return False


@kernel
def _advance(coef: np.ndarray, at: np.ndarray, state: np.ndarray, nz: np.ndarray, out: np.ndarray) -> None:
    """The filters' update over the step ``at[2]`` with the noise ``nz`` (6, N) and the output:
    ``out[i]`` = u, v, w (m/s) and p, q, r (rad/s) in turbulence axes."""
    for i in range(state.shape[2]):
        h = at[2, i]
        for k in range(2):
            state[S_G1, k, i] = coef[C_PHI1, k, i] * state[S_G1, k, i] + coef[C_C1, k, i] * nz[k, i]
            z1 = state[S_Z1, k, i]
            e = coef[C_E, k, i]
            n1 = nz[2 + k, i]
            state[S_Z1, k, i] = e * z1 + coef[C_L11, k, i] * n1
            n2 = nz[4 + k, i]
            state[S_Z2, k, i] = (
                e * (state[S_Z2, k, i] + h * z1) + coef[C_L21, k, i] * n1 + coef[C_L22, k, i] * n2
            )
        dvw0, dvw1 = 0.0, 0.0
        for k in range(2):
            vw = coef[C_GAIN2, k, i] * (
                (1.0 - _SQRT3) * state[S_Z2, k, i] + coef[C_SQ3TAU, k, i] * state[S_Z1, k, i]
            )
            if k == 0:
                dvw0 = vw - state[S_VW, 0, i]
            else:
                dvw1 = vw - state[S_VW, 1, i]
            state[S_VW, k, i] = vw
        state[S_QR, 0, i] = coef[C_PHIQR, 0, i] * state[S_QR, 0, i] + coef[C_KQR, 0, i] * dvw1  # q from w
        state[S_QR, 1, i] = coef[C_PHIQR, 1, i] * state[S_QR, 1, i] + coef[C_KQR, 1, i] * dvw0  # r from v
        out[i, 0] = coef[C_GAIN1, 0, i] * state[S_G1, 0, i]
        out[i, 1] = state[S_VW, 0, i]
        out[i, 2] = state[S_VW, 1, i]
        out[i, 3] = coef[C_GAIN1, 1, i] * state[S_G1, 1, i]
        out[i, 4] = state[S_QR, 0, i]
        out[i, 5] = state[S_QR, 1, i]


@kernel
def dryden_step(dt_s: float, airspeed_m_s, altitude_m, table, coef, at, state, nz, out) -> bool:
    """One step of ``dt_s`` (s): the coefficients again if stale, then the filters with the noise row
    ``nz`` (6, N); ``out`` (N, 6) as :func:`_advance`. Returns whether the coefficients were redone."""
    stale = _stale(dt_s, airspeed_m_s, altitude_m, table, at)
    if stale:
        dryden_coefficients(dt_s, airspeed_m_s, altitude_m, table, coef, at)
    _advance(coef, at, state, nz, out)
    return stale


# --- shear, gusts and the wind field -----------------------------------------------------------


@kernel
def shear_factor(height_agl_m: float, field: np.ndarray) -> float:
    """Scale of the steady horizontal wind at a height above the ground (m): the power law
    (h / h_ref)^n (0 at and below the ground) or the log law ln(h / z0) / ln(h_ref / z0)
    (MIL-HDBK-1797; 0 below z0); 1 without shear."""
    law = int(field[F_LAW])
    h = height_agl_m
    if law == SHEAR_POWER:
        return (h / field[F_REF]) ** field[F_PARAM] if h > 0.0 else 0.0
    if law == SHEAR_LOG:
        return math.log(h / field[F_PARAM]) / field[F_LOG_REF] if h > field[F_PARAM] else 0.0
    return 1.0


@kernel
def gust_factor(rise_s: float, hold_s: float, decay_s: float, t_s: float) -> float:
    """JSBSim's one-minus-cosine gust factor in [0, 1] at ``t_s`` after its start: (1 - cos(pi t /
    rise)) / 2 rising, 1 holding, the mirrored shape decaying, 0 outside."""
    if t_s >= 0.0 and t_s <= rise_s:
        return (1.0 - math.cos(_PI * t_s / rise_s)) / 2.0
    if t_s > rise_s and t_s <= rise_s + hold_s:
        return 1.0
    if t_s > rise_s + hold_s and t_s <= rise_s + hold_s + decay_s:
        return (1.0 - math.cos(_PI * (1.0 - (t_s - rise_s - hold_s) / decay_s))) / 2.0
    return 0.0


@kernel
def mean_wind_rows(t_s: float, x: np.ndarray, field: np.ndarray, gusts: np.ndarray, wind: np.ndarray) -> None:
    """Steady wind with its shear at each member's height plus the gusts at ``t_s``: ``wind`` (N, 3) NED."""
    for i in range(x.shape[0]):
        f = shear_factor(field[F_H_REF] - x[i, 2] - field[F_GROUND], field)
        wind[i, 0] = field[F_STEADY_N] * f
        wind[i, 1] = field[F_STEADY_E] * f
        wind[i, 2] = field[F_STEADY_D]
    for g in range(gusts.shape[0]):
        t0 = gusts[g, 0]
        if t0 <= t_s and t_s <= gusts[g, 1]:
            f = gust_factor(gusts[g, 2], gusts[g, 3], gusts[g, 4], t_s - t0)
            for i in range(x.shape[0]):
                for j in range(3):
                    wind[i, j] += f * gusts[g, 5 + j]


@kernel
def turbulence_to_ned(x: np.ndarray, field: np.ndarray, turb: np.ndarray, out: np.ndarray) -> None:
    """Turbulence ``turb`` (N, 6) from its axes (x along the mean wind, heading psi_w, z down) added
    to ``out[0]`` (N, 3, NED m/s); its angular rates turned to NED and then into each member's body
    axes in ``out[1]`` (N, 3, rad/s)."""
    c, s = field[F_COS], field[F_SIN]
    for i in range(x.shape[0]):
        u, v, w = turb[i, 0], turb[i, 1], turb[i, 2]
        out[0, i, 0] += c * u - s * v  # R_z(psi_w): turbulence axes -> NED
        out[0, i, 1] += s * u + c * v
        out[0, i, 2] += w
        p, q = turb[i, 3], turb[i, 4]
        wn, we, wd = c * p - s * q, s * p + c * q, turb[i, 5]
        cf, sf = math.cos(x[i, 6]), math.sin(x[i, 6])
        ct, st = math.cos(x[i, 7]), math.sin(x[i, 7])
        cp, sp = math.cos(x[i, 8]), math.sin(x[i, 8])
        # the transpose of the body -> NED rotation (3-2-1 Euler angles)
        out[1, i, 0] = ct * cp * wn + ct * sp * we - st * wd
        out[1, i, 1] = (sf * st * cp - cf * sp) * wn + (sf * st * sp + cf * cp) * we + sf * ct * wd
        out[1, i, 2] = (cf * st * cp + sf * sp) * wn + (cf * st * sp - sf * cp) * we + cf * ct * wd


@kernel
def windfield_sample(t_s: float, x, field, gusts, table, coef, at, state, nz, out) -> bool:
    """The wind field at ``t_s`` for the states ``x`` (N, 12): ``out[0]`` the wind (N, 3, NED m/s),
    ``out[1]`` the turbulence's angular rates (N, 3, body rad/s). The turbulence (if the field has
    it) advances by ``t_s`` minus the last sample's time with the noise row ``nz`` (6, N). Returns
    whether its coefficients were redone."""
    n = x.shape[0]
    mean_wind_rows(t_s, x, field, gusts, out[0])
    stale = False
    if field[F_TURBULENT] != 0.0:
        airspeed, altitude, turb = np.empty(n), np.empty(n), np.empty((n, 6))
        for i in range(n):
            airspeed[i] = x[i, 3]
            altitude[i] = field[F_H_REF] - x[i, 2]
        stale = dryden_step(t_s - field[F_T_PREV], airspeed, altitude, table, coef, at, state, nz, turb)
        turbulence_to_ned(x, field, turb, out)
    else:
        for i in range(n):
            for j in range(3):
                out[1, i, j] = 0.0
    field[F_T_PREV] = t_s
    return stale


# --- the shared frozen field (random Fourier modes) ---------------------------------------------
# ``modes`` (M, 7): per mode its wavevector in units of 1/L (kx, ky, kz, NED), its phase (rad) and
# its amplitude vector for a unit intensity (qx, qy, qz, normal to the wavevector);
# ``frozen`` (N_FROZEN,): the advection velocity (NED, m/s), 1/L of the horizontal (u, v) and the
# vertical (w) components (1/m), the span b (m), the last sample's time (s) and the fade-in time (s);
# ``qr`` (4, N): per member the q_g, r_g filters' outputs and the last v_g, w_g (body axes) fed in.
FZ_WN, FZ_WE, FZ_WD, FZ_INV_LH, FZ_INV_LV, FZ_SPAN, FZ_T_PREV, FZ_FADE = range(8)
N_FROZEN = 8
QR_Q, QR_R, QR_V, QR_W = range(4)


@kernel
def field_point(pn: float, pe: float, pd: float, modes: np.ndarray, frozen: np.ndarray):
    """The unit-intensity field at the point (pn, pe, pd) of the frozen air (m): u, v, w (NED).

    u(p) = sum_n q_n cos(k_n . p / L + phi_n) (Kraichnan 1970; the modes' directions, phases and
    wavenumbers drawn as :mod:`uav_jsbsim.model.turbulence_field` says). The horizontal components
    use L_u, the vertical one L_w (one pass when they are equal, as above 2000 ft)."""
    ih, iv = frozen[FZ_INV_LH], frozen[FZ_INV_LV]
    u, v, w = 0.0, 0.0, 0.0
    for n in range(modes.shape[0]):
        kp = modes[n, 0] * pn + modes[n, 1] * pe + modes[n, 2] * pd
        c = math.cos(kp * ih + modes[n, 3])
        u += modes[n, 4] * c
        v += modes[n, 5] * c
        if iv != ih:
            c = math.cos(kp * iv + modes[n, 3])
        w += modes[n, 6] * c
    return u, v, w


@kernel
def field_point_span(pn: float, pe: float, pd: float, hn: float, he: float, hd: float, modes, frozen):
    """The unit-intensity field at (pn, pe, pd) (m) and its difference between the points
    +-(hn, he, hd) (the half span, NED, m) either side: u, v, w, du, dv, dw.

    cos(a + d) - cos(a - d) = -2 sin(a) sin(d) for each mode (a its phase at the centre, d the
    phase of the half span), sin(d) by its Taylor series where |d| < 0.1 (relative error < 1e-8)."""
    ih, iv = frozen[FZ_INV_LH], frozen[FZ_INV_LV]
    u, v, w, du, dv, dw = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for n in range(modes.shape[0]):
        kp = modes[n, 0] * pn + modes[n, 1] * pe + modes[n, 2] * pd
        ks = modes[n, 0] * hn + modes[n, 1] * he + modes[n, 2] * hd
        a = kp * ih + modes[n, 3]
        d = ks * ih
        c = math.cos(a)
        sd = d * (1.0 - d * d / 6.0 * (1.0 - d * d / 20.0)) if abs(d) < 0.1 else math.sin(d)
        m2 = -2.0 * math.sin(a) * sd
        u += modes[n, 4] * c
        v += modes[n, 5] * c
        du += modes[n, 4] * m2
        dv += modes[n, 5] * m2
        if iv != ih:  # the vertical component's own scale
            a = kp * iv + modes[n, 3]
            d = ks * iv
            c = math.cos(a)
            sd = d * (1.0 - d * d / 6.0 * (1.0 - d * d / 20.0)) if abs(d) < 0.1 else math.sin(d)
            m2 = -2.0 * math.sin(a) * sd
        w += modes[n, 6] * c
        dw += modes[n, 6] * m2
    return u, v, w, du, dv, dw


@kernel
def field_fade(t_s: float, frozen: np.ndarray) -> float:
    """The field's fade-in factor at ``t_s``: (1 - cos(pi t / T)) / 2 over the first T s, then 1
    (the aircraft start in the mean wind, as JSBSim's own filters start at rest)."""
    fade = frozen[FZ_FADE]
    if t_s >= fade:
        return 1.0
    if t_s <= 0.0:
        return 0.0
    return 0.5 * (1.0 - math.cos(_PI * t_s / fade))


@kernel
def field_gusts(t_s: float, x: np.ndarray, h_ref_m: float, table, modes, frozen, out: np.ndarray) -> None:
    """The shared field's gust (NED, m/s) at each member's position at ``t_s`` into ``out`` (N, 3).

    Taylor's frozen field: the member at position r feels the field at r - W t (W the advection
    velocity); intensities sigma_u (= sigma_v) and sigma_w at the member's altitude (MIL-F-8785C
    3.7.2, :func:`dryden_scales`)."""
    wn, we, wd = frozen[FZ_WN] * t_s, frozen[FZ_WE] * t_s, frozen[FZ_WD] * t_s
    fade = field_fade(t_s, frozen)
    for i in range(x.shape[0]):
        s_u, s_w, _l_u, _l_w = dryden_scales(h_ref_m - x[i, 2], table)
        u, v, w = field_point(x[i, 0] - wn, x[i, 1] - we, x[i, 2] - wd, modes, frozen)
        out[i, 0] = fade * s_u * u
        out[i, 1] = fade * s_u * v
        out[i, 2] = fade * s_w * w


@kernel
def _body_axes(x: np.ndarray, i: int) -> tuple[float, float, float, float, float, float]:
    """The body y and z axes of member ``i`` in NED (columns of the 3-2-1 body -> NED rotation)."""
    cf, sf = math.cos(x[i, 6]), math.sin(x[i, 6])
    ct, st = math.cos(x[i, 7]), math.sin(x[i, 7])
    cp, sp = math.cos(x[i, 8]), math.sin(x[i, 8])
    return (
        sf * st * cp - cf * sp,
        sf * st * sp + cf * cp,
        sf * ct,
        cf * st * cp + sf * sp,
        cf * st * sp - sf * cp,
        cf * ct,
    )


@kernel
def _member_air(i: int, t_s: float, x, field, table, modes, frozen, qr, out) -> None:
    """Member ``i``'s turbulence at ``t_s``: its gust added to ``out[0, i]`` (NED, m/s), its rates
    into ``out[1, i]`` (body axes, rad/s).

    p_g = (w_R - w_L) / b, the difference of the body-z gust between the wing tips (+-b/2 along
    the body y axis): the field's gradient over the span. q_g = (s/V)/(1 + 4b s/(pi V)) w_g and
    r_g = (s/V)/(1 + 3b s/(pi V)) v_g (MIL-F-8785C's span filters, JSBSim's signs) fed with the
    field's body-axis w_g, v_g at the member, discretised ramp-invariant over the step since the
    last sample (none at the first)."""
    s_u, s_w, _l_u, _l_w = dryden_scales(field[F_H_REF] - x[i, 2], table)
    fade = field_fade(t_s, frozen)
    s_u, s_w = fade * s_u, fade * s_w
    pn = x[i, 0] - frozen[FZ_WN] * t_s  # Taylor: the air at r now was at r - W t at t = 0
    pe = x[i, 1] - frozen[FZ_WE] * t_s
    pd = x[i, 2] - frozen[FZ_WD] * t_s
    yn, ye, yd, zn, ze, zd = _body_axes(x, i)
    half = 0.5 * frozen[FZ_SPAN]
    u, v, w, du, dv, dw = field_point_span(pn, pe, pd, half * yn, half * ye, half * yd, modes, frozen)
    gn, ge, gd = s_u * u, s_u * v, s_w * w
    out[0, i, 0] += gn
    out[0, i, 1] += ge
    out[0, i, 2] += gd
    w_tips = zn * s_u * du + ze * s_u * dv + zd * s_w * dw  # body-z gust, right tip minus left
    v_b = yn * gn + ye * ge + yd * gd
    w_b = zn * gn + ze * ge + zd * gd
    dt = t_s - frozen[FZ_T_PREV]
    if dt > 0.0:
        speed = max(x[i, 3], 1.0)
        phi_q = math.exp(-dt * _PI * speed / (4.0 * frozen[FZ_SPAN]))
        phi_r = math.exp(-dt * _PI * speed / (3.0 * frozen[FZ_SPAN]))
        qr[QR_Q, i] = phi_q * qr[QR_Q, i] + (1.0 - phi_q) / (speed * dt) * (w_b - qr[QR_W, i])
        qr[QR_R, i] = phi_r * qr[QR_R, i] + (1.0 - phi_r) / (speed * dt) * (v_b - qr[QR_V, i])
    qr[QR_V, i] = v_b
    qr[QR_W, i] = w_b
    out[1, i, 0] = w_tips / frozen[FZ_SPAN]
    out[1, i, 1] = qr[QR_Q, i]
    out[1, i, 2] = qr[QR_R, i]


@kernel
def shared_field_sample(t_s: float, x, field, gusts, table, modes, frozen, qr, out) -> None:
    """The air at ``t_s`` for the states ``x`` (N, 12) in the shared frozen field: ``out[0]`` the
    wind (steady + shear + gusts + turbulence, N x 3, NED m/s), ``out[1]`` the turbulence rates
    (N x 3, body rad/s). The q_g, r_g filters advance by ``t_s`` minus the last sample's time."""
    mean_wind_rows(t_s, x, field, gusts, out[0])
    for i in range(x.shape[0]):
        _member_air(i, t_s, x, field, table, modes, frozen, qr, out)
    frozen[FZ_T_PREV] = t_s
