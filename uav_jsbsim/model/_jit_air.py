"""Compiled kernels (numba) of the twin's air source: :meth:`~uav_jsbsim.model.environment.WindField.sample`
and :meth:`~uav_jsbsim.model.environment.DrydenTurbulence.step` (see :mod:`uav_jsbsim._jit`).

The numpy code in :mod:`uav_jsbsim.model.environment` is the reference (MIL-F-8785C 3.7 Dryden
spectra, MIL-HDBK-1797 shear, JSBSim's FGWinds cosine gust); the kernels redo it member by member
with the same floating-point operations in the same order, so that on this machine they give its
very bits. The random numbers stay numpy's: the caller draws them in blocks exactly as the numpy
code does and passes the block and the row to use. Orders that are not the obvious one:

* ``np.einsum("nji,nj->ni", R, w)`` adds ``(R0i w0 + R1i w1) + R2i w2`` onto a zero (never -0);
* ``np.maximum``/``np.minimum`` propagate NaN and take the second argument on a tie; ``np.clip``
  with scalar bounds keeps ``x`` on a tie;
* ``x ** 3`` on an array is ``pow(x, 3.0)`` (numpy's fast scalar powers are 0.5, 1, 2, -1 only),
  so the kernels write ``x ** 3.0`` (numba would multiply for an integer exponent);
* ``np.interp``: ``slope * (x - xp[j]) + fp[j]`` with ``slope = (fp[j+1] - fp[j]) / (xp[j+1] - xp[j])``
  for ``xp[j] <= x < xp[j+1]``, the end values outside and at the last breakpoint.

Packed layouts (the wrappers in :mod:`~uav_jsbsim.model.environment` keep the numpy attributes as
views of these): coefficients ``coef`` (11, 2, N) in the order of the ``C_*`` constants, filter
states ``state`` (5, 2, N) in the order of the ``S_*`` constants, ``at`` (2, N) the airspeeds and
altitudes the coefficients were computed at (their step is ``hbuf[0]``).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim._jit import kernel

__all__ = [
    "N_COEF",
    "N_STATE",
    "SHEAR_LOG",
    "SHEAR_NONE",
    "SHEAR_POWER",
    "dryden_coefficients_kernel",
    "dryden_step_kernel",
    "windfield_sample_kernel",
]

# rows of the packed coefficients
C_PHI1, C_C1, C_E, C_L11, C_L21, C_L22, C_GAIN2, C_SQ3TAU, C_GAIN1, C_PHIQR, C_KQR = range(11)
N_COEF = 11
# rows of the packed filter states: g1 (u, p), z1 (v, w), z2 (v, w), qr (q, r), vw (v, w)
S_G1, S_Z1, S_Z2, S_QR, S_VW = range(5)
N_STATE = 5
# shear laws
SHEAR_NONE, SHEAR_POWER, SHEAR_LOG = 0, 1, 2

_FT_M = 0.3048
_PI = math.pi
_SQRT3 = math.sqrt(3.0)


@kernel
def _maximum(a: float, b: float) -> float:
    """``np.maximum(a, b)``: NaN propagates, a tie gives ``b``."""
    if a != a:
        return a
    return a if a > b else b


@kernel
def _minimum(a: float, b: float) -> float:
    """``np.minimum(a, b)``: NaN propagates, a tie gives ``b``."""
    if a != a:
        return a
    return a if a < b else b


@kernel
def _clip01(x: float) -> float:
    """``np.clip(x, 0.0, 1.0)`` (scalar bounds: a tie keeps ``x``; NaN propagates)."""
    if x != x:
        return x
    y = x if x >= 0.0 else 0.0
    return y if y <= 1.0 else 1.0


@kernel
def _interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """``np.interp(x, xp, fp)`` for increasing ``xp`` (numpy's formula and its NaN fallbacks)."""
    m = xp.shape[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[m - 1]:
        return fp[m - 1]
    if x == xp[m - 1]:
        return fp[m - 1]
    j = 0
    while j < m - 2 and xp[j + 1] <= x:
        j += 1
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    r = slope * (x - xp[j]) + fp[j]
    if r != r:
        r = slope * (x - xp[j + 1]) + fp[j + 1]
        if r != r and fp[j] == fp[j + 1]:
            r = fp[j]
    return r


@kernel
def _decay_integrals(x: float) -> tuple:
    """:func:`~uav_jsbsim.model.environment._decay_integrals` for one value."""
    f0 = -math.expm1(-x)
    e = math.exp(-x)
    f1_direct = f0 - x * e
    f2_direct = f1_direct - 0.5 * x * x * e
    if x < 0.05:
        xs = _minimum(x, 0.05)
        f1 = e * (0.5 * xs * xs) * (1 + xs / 3 * (1 + xs / 4 * (1 + xs / 5 * (1 + xs / 6 * (1 + xs / 7)))))
        f2 = e * (xs**3.0 / 6) * (1 + xs / 4 * (1 + xs / 5 * (1 + xs / 6 * (1 + xs / 7 * (1 + xs / 8)))))
        return f0, f1, f2
    return f0, f1_direct, f2_direct


@kernel
def dryden_coefficients_kernel(
    dt_s: float,
    airspeed_m_s: np.ndarray,
    altitude_m: np.ndarray,
    poe_alt_ft: np.ndarray,
    poe_sigma_ft_s: np.ndarray,
    w20_m_s: float,
    b_m: float,
    k_p: float,
    coef: np.ndarray,
    tau2: np.ndarray,
    at: np.ndarray,
    hbuf: np.ndarray,
) -> None:
    """``DrydenTurbulence._coefficients`` (with ``parameters`` and ``dryden_parameters``) into ``coef``.

    ``poe_sigma_ft_s`` is the MIL-F-8785C Fig. 7 row of the severity; ``k_p`` the p_g gain constant
    sqrt(0.1 pi^(7/3) 4^(-1/3) b^(-4/3)) as the numpy code computes it.
    """
    h = dt_s
    w20 = w20_m_s / _FT_M
    for i in range(airspeed_m_s.shape[0]):
        v = _maximum(airspeed_m_s[i], 1.0)
        # dryden_parameters (ft, ft/s)
        hf = _maximum(altitude_m[i] / _FT_M, 10.0)
        base = 0.177 + 0.000823 * _minimum(hf, 1000.0)
        low_lu = hf / base**1.2
        low_sw = 0.1 * w20 + 0.0 * hf
        low_su = low_sw / base**0.4
        frac = _clip01((hf - 1000.0) / 1000.0)
        poe = _interp((hf * _FT_M) / _FT_M, poe_alt_ft, poe_sigma_ft_s) * _FT_M / _FT_M
        mid_l = 1000.0 + frac * 750.0
        mid_s = 0.1 * w20 + frac * (poe - 0.1 * w20)
        if hf <= 1000.0:
            l_u, l_w, s_u, s_w = low_lu, hf, low_su, low_sw
        elif hf > 2000.0:
            l_u, l_w, s_u, s_w = 1750.0, 1750.0, poe, poe
        else:
            l_u, l_w, s_u, s_w = mid_l, mid_l, mid_s, mid_s
        s_u, s_w, l_u, l_w = s_u * _FT_M, s_w * _FT_M, l_u * _FT_M, l_w * _FT_M
        # parameters
        sigma_p = k_p * s_w * l_w ** (-1.0 / 3.0)
        tau_u = l_u / v
        tau_w = l_w / v
        tau_p = 4.0 * b_m / (_PI * v)
        tau_q = 4.0 * b_m / (_PI * v)
        tau_r = 3.0 * b_m / (_PI * v)
        for k in range(2):
            tau1 = tau_u if k == 0 else tau_p
            coef[C_PHI1, k, i] = math.exp(-h / tau1)
            coef[C_C1, k, i] = math.sqrt(-math.expm1(-2.0 * h / tau1))
            t2 = tau_u if k == 0 else tau_w
            a = 1.0 / t2
            f0, f1, f2 = _decay_integrals(2.0 * a * h)
            q0 = _PI * f0 / (2.0 * a)
            q1 = _PI * f1 / (4.0 * a * a)
            q2 = _PI * f2 / (4.0 * a**3.0)
            l11 = math.sqrt(q0)
            l21 = q1 / l11
            coef[C_L11, k, i] = l11
            coef[C_L21, k, i] = l21
            coef[C_L22, k, i] = math.sqrt(_maximum(q2 - l21 * l21, 0.0))
            coef[C_E, k, i] = math.exp(-a * h)
            sigma2 = s_u if k == 0 else s_w
            coef[C_GAIN2, k, i] = sigma2 * math.sqrt(t2 / _PI) * a * a
            coef[C_SQ3TAU, k, i] = _SQRT3 * t2
            coef[C_GAIN1, k, i] = s_u if k == 0 else sigma_p
            tqr = tau_q if k == 0 else tau_r
            phi_qr = math.exp(-h / tqr)
            coef[C_PHIQR, k, i] = phi_qr
            coef[C_KQR, k, i] = (1.0 - phi_qr) / (v * h)
            tau2[k, i] = t2
        at[0, i] = airspeed_m_s[i]
        at[1, i] = altitude_m[i]
    hbuf[0] = h


@kernel
def _stale(
    dt_s: float,
    airspeed_m_s: np.ndarray,
    altitude_m: np.ndarray,
    at: np.ndarray,
    h: float,
    rtol: float,
    atol: float,
) -> bool:
    """``DrydenTurbulence._stale``: the step, an airspeed or an altitude moved beyond the tolerances."""
    if abs(dt_s - h) > 1e-9 * h:
        return True
    for i in range(airspeed_m_s.shape[0]):
        v = at[0, i]
        if abs(airspeed_m_s[i] - v) > rtol * v:
            return True
    for i in range(altitude_m.shape[0]):
        if abs(altitude_m[i] - at[1, i]) > atol:
            return True
    return False


@kernel
def _advance(
    coef: np.ndarray, h: float, state: np.ndarray, nz: np.ndarray, uvw: np.ndarray, pqr: np.ndarray
) -> None:
    """``DrydenTurbulence.step`` after the coefficients: the filters' update and ``_output``."""
    for i in range(state.shape[2]):
        for k in range(2):
            state[S_G1, k, i] = coef[C_PHI1, k, i] * state[S_G1, k, i] + coef[C_C1, k, i] * nz[k, i]
            z1 = state[S_Z1, k, i]
            e = coef[C_E, k, i]
            n1 = nz[2 + k, i]
            state[S_Z1, k, i] = e * z1 + coef[C_L11, k, i] * n1
            state[S_Z2, k, i] = (
                e * (state[S_Z2, k, i] + h * z1) + coef[C_L21, k, i] * n1 + coef[C_L22, k, i] * nz[4 + k, i]
            )
        dv = 0.0
        dw = 0.0
        for k in range(2):
            vw = coef[C_GAIN2, k, i] * (
                (1.0 - _SQRT3) * state[S_Z2, k, i] + coef[C_SQ3TAU, k, i] * state[S_Z1, k, i]
            )
            if k == 0:
                dv = vw - state[S_VW, 0, i]
            else:
                dw = vw - state[S_VW, 1, i]
            state[S_VW, k, i] = vw
        # q from w, r from v
        state[S_QR, 0, i] = coef[C_PHIQR, 0, i] * state[S_QR, 0, i] + coef[C_KQR, 0, i] * dw
        state[S_QR, 1, i] = coef[C_PHIQR, 1, i] * state[S_QR, 1, i] + coef[C_KQR, 1, i] * dv
        uvw[i, 0] = coef[C_GAIN1, 0, i] * state[S_G1, 0, i]
        uvw[i, 1] = state[S_VW, 0, i]
        uvw[i, 2] = state[S_VW, 1, i]
        pqr[i, 0] = coef[C_GAIN1, 1, i] * state[S_G1, 1, i]
        pqr[i, 1] = state[S_QR, 0, i]
        pqr[i, 2] = state[S_QR, 1, i]


@kernel
def dryden_step_kernel(
    dt_s: float,
    airspeed_m_s: np.ndarray,
    altitude_m: np.ndarray,
    rtol: float,
    atol: float,
    poe_alt_ft: np.ndarray,
    poe_sigma_ft_s: np.ndarray,
    w20_m_s: float,
    b_m: float,
    k_p: float,
    coef: np.ndarray,
    tau2: np.ndarray,
    at: np.ndarray,
    hbuf: np.ndarray,
    state: np.ndarray,
    noise: np.ndarray,
    row: int,
    uvw: np.ndarray,
    pqr: np.ndarray,
) -> bool:
    """``DrydenTurbulence.step`` with the noise row ``noise[row]`` (6, N); True when it recomputed the
    coefficients (the caller then refreshes its ``_h``/``_at``)."""
    stale = _stale(dt_s, airspeed_m_s, altitude_m, at, hbuf[0], rtol, atol)
    if stale:
        dryden_coefficients_kernel(
            dt_s,
            airspeed_m_s,
            altitude_m,
            poe_alt_ft,
            poe_sigma_ft_s,
            w20_m_s,
            b_m,
            k_p,
            coef,
            tau2,
            at,
            hbuf,
        )
    _advance(coef, hbuf[0], state, noise[row], uvw, pqr)
    return stale


@kernel
def _gust_factor(rise: float, hold: float, decay: float, t: float) -> float:
    """:func:`~uav_jsbsim.model.environment.cosine_gust_profile` at one elapsed time ``t`` (s)."""
    if t >= 0 and t <= rise:
        return (1.0 - math.cos(_PI * t / rise)) / 2.0
    if t > rise and t <= rise + hold:
        return 1.0
    if t > rise + hold and t <= rise + hold + decay:
        return (1.0 - math.cos(_PI * (1.0 - (t - rise - hold) / decay))) / 2.0
    return 0.0


@kernel
def windfield_sample_kernel(
    t_s: float,
    x: np.ndarray,
    h_ref_m: float,
    ground_altitude_m: float,
    steady: np.ndarray,
    shear_law: int,
    shear_ref_m: float,
    shear_param: float,
    shear_log_ref: float,
    gusts: np.ndarray,
    turbulent: bool,
    cos_psi: float,
    sin_psi: float,
    dt_s: float,
    rtol: float,
    atol: float,
    poe_alt_ft: np.ndarray,
    poe_sigma_ft_s: np.ndarray,
    w20_m_s: float,
    b_m: float,
    k_p: float,
    coef: np.ndarray,
    tau2: np.ndarray,
    at: np.ndarray,
    hbuf: np.ndarray,
    state: np.ndarray,
    noise: np.ndarray,
    row: int,
    alt: np.ndarray,
    uvw: np.ndarray,
    pqr_turb: np.ndarray,
    wind: np.ndarray,
    pqr: np.ndarray,
) -> bool:
    """``WindField.sample`` at ``t_s`` for the states ``x`` (N, 12): ``wind`` (N, 3) NED m/s, ``pqr``
    (N, 3) body rad/s; True when the turbulence recomputed its coefficients.

    ``gusts`` (G, 8): per gust its trigger time t0, the end of its window (``t0 + end - start``),
    rise, hold, decay (s) and peak NED air velocity (m/s). ``shear_param`` is the power-law exponent
    or the log law's z0 (m); ``shear_log_ref`` = ln(h_ref / z0). ``alt``, ``uvw``, ``pqr_turb``: scratch.
    """
    n = x.shape[0]
    for i in range(n):
        alt[i] = h_ref_m - x[i, 2]
    stale = False
    if turbulent:
        stale = _stale(dt_s, x[:, 3], alt, at, hbuf[0], rtol, atol)
        if stale:
            dryden_coefficients_kernel(
                dt_s, x[:, 3], alt, poe_alt_ft, poe_sigma_ft_s, w20_m_s, b_m, k_p, coef, tau2, at, hbuf
            )
        _advance(coef, hbuf[0], state, noise[row], uvw, pqr_turb)
    # steady wind with its shear (WindSection.steady_wind_at, ShearSpec.factor)
    for i in range(n):
        hg = alt[i] - ground_altitude_m
        if shear_law == SHEAR_NONE:
            wind[i, 0] = steady[0]
            wind[i, 1] = steady[1]
        else:
            f = 0.0
            if shear_law == SHEAR_POWER:
                if hg > 0.0:
                    f = (_maximum(hg, 1e-300) / shear_ref_m) ** shear_param
            elif hg > shear_param:
                f = math.log(_maximum(hg, shear_param) / shear_param) / shear_log_ref
            wind[i, 0] = steady[0] * f
            wind[i, 1] = steady[1] * f
        wind[i, 2] = steady[2]
    # gusts (mean_wind_ned)
    for g in range(gusts.shape[0]):
        t0 = gusts[g, 0]
        if t0 <= t_s and t_s <= gusts[g, 1]:
            f = _gust_factor(gusts[g, 2], gusts[g, 3], gusts[g, 4], t_s - t0)
            for i in range(n):
                for j in range(3):
                    wind[i, j] += f * gusts[g, 5 + j]
    if not turbulent:
        for i in range(n):
            for j in range(3):
                pqr[i, j] = 0.0
        return stale
    c, s = cos_psi, sin_psi
    for i in range(n):
        # _turbulence_ned: turbulence axes -> NED, then the rates into body axes (_body_from_ned)
        u, v, w = uvw[i, 0], uvw[i, 1], uvw[i, 2]
        wind[i, 0] = wind[i, 0] + (c * u - s * v)
        wind[i, 1] = wind[i, 1] + (s * u + c * v)
        wind[i, 2] = wind[i, 2] + w
        p, q, r = pqr_turb[i, 0], pqr_turb[i, 1], pqr_turb[i, 2]
        w0 = c * p - s * q
        w1 = s * p + c * q
        w2 = r
        phi, theta, psi = x[i, 6], x[i, 7], x[i, 8]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        # dcm_elements, einsum "nji,nj->ni": (R0i w0 + R1i w1) + R2i w2, onto a zero
        pqr[i, 0] = ((ct * cp * w0 + ct * sp * w1) + -st * w2) + 0.0
        pqr[i, 1] = (((sf * st * cp - cf * sp) * w0 + (sf * st * sp + cf * cp) * w1) + sf * ct * w2) + 0.0
        pqr[i, 2] = (((cf * st * cp + sf * sp) * w0 + (cf * st * sp - sf * cp) * w1) + cf * ct * w2) + 0.0
    return stale
