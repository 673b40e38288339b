"""The shared frozen turbulence field against the analytic Dryden statistics.

Oracles written here from the theory, not from the generator:

* isotropic turbulence with Dryden's longitudinal correlation f(r) = e^(-r/L) has the transverse
  correlation g(r) = f + r f'/2 = (1 - r/2L) e^(-r/L) (von Karman & Howarth 1938; Batchelor 1953);
* MIL-F-8785C 3.7.2: above 2000 ft L = 1750 ft (533.4 m); sigma from Fig. 7 (curve 1e-3 at 3445 ft
  between 9.6 ft/s at 1750 ft and 10.6 ft/s at 3750 ft); below 1000 ft L_w = h,
  L_u = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20, sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4;
* Taylor's frozen field: a member at airspeed V sees the correlation of the separation V tau after
  a lag tau; a member in trail by d meets the same gusts d / V later;
* p_g = (w_R - w_L) / b over the span: E[p^2] = 2 sigma^2 (1 - g(b)) / b^2; q_g from w_g through
  (s/V) / (1 + 4bs/(pi V)): E[q^2] = integral of |H|^2 times the transverse one-dimensional
  spectrum (sigma^2 L / pi) (1 + 3 (kL)^2) / (1 + (kL)^2)^2 (quadrature here).

Every statistic comes from 100 realisations (seeds 0..99, so the test is not flaky), each sampled
at a few hundred points far apart. The correlations must be within the issue's +-0.05, and the
test asserts that three standard errors of the estimate (from the realisations' spread) fit in
that band, so that it resolves the band; the other statistics take 4 standard errors plus the
model's own deviation (named where it is used).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from benchmarks import air_spectra as spectra
from uav_jsbsim.analysis.air import sample_air
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.environment import AirConfig, WindField, WindSection, air_config
from uav_jsbsim.model.turbulence_field import dryden_energy_cdf

FT = 0.3048
L_HIGH_M = 1750.0 * FT
REALISATIONS = 100
SEPARATIONS_M = (0.0, 10.0, 50.0, 100.0, 300.0, 1000.0)

MISSION = spectra.MISSION_TEMPLATE  # the benchmark's mission: one definition of the sampled air


@pytest.fixture(scope="module")
def high_mission(tmp_path_factory):
    p = tmp_path_factory.mktemp("air") / "air.toml"
    p.write_text(MISSION.format(h_ref=1000.0, z=-50.0))
    return p


def _seeded(path, seeds):
    """The mission of ``path`` with each seed (the same as ``load_mission(path, [f"seed={s}"])``)."""
    m = load_mission(path)
    return [dataclasses.replace(m, seed=s) for s in seeds]


def f_long(r, length):
    return np.exp(-np.asarray(r) / length)


def g_trans(r, length):
    r = np.asarray(r)
    return (1.0 - r / (2.0 * length)) * np.exp(-r / length)


def _correlation(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The correlation coefficient of the zero-mean a and b (R realisations, P points): the mean
    of the realisations' coefficients, and its standard error from their spread."""
    per = (a * b).sum(axis=1) / np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))
    return float(per.mean()), float(per.std(ddof=1) / math.sqrt(len(per)))


def test_dryden_energy_spectrum_integrates_to_its_cdf():
    e = lambda x: 16.0 / (3.0 * math.pi) * x**4 / (1.0 + x * x) ** 3  # noqa: E731
    for x in (0.1, 1.0, 7.0, 300.0):
        assert dryden_energy_cdf(x) == pytest.approx(quad(e, 0.0, x, limit=200)[0], rel=1e-9)
    assert dryden_energy_cdf(1e12) == pytest.approx(1.0, abs=1e-10)


@pytest.fixture(scope="module")
def correlations(high_mission):
    """Gusts at base points and at the separations along, across the mean wind and up, sampled
    with ``sample_air`` for seeds 0..99 at t = 20 s (after the fade-in)."""
    rng = np.random.default_rng(12345)
    p_base = 300
    heading = math.radians(135.0)  # the mean wind from 315 deg blows toward 135 deg
    axes = np.array(
        [
            [math.cos(heading), math.sin(heading), 0.0],
            [-math.sin(heading), math.cos(heading), 0.0],
            [0, 0, -1.0],
        ]
    )  # along the wind, across it, up (NED)
    out = np.zeros((len(SEPARATIONS_M), 3, 3, REALISATIONS, 2, p_base))  # sep, direction, component
    for s, mission in enumerate(_seeded(high_mission, range(REALISATIONS))):
        base = np.column_stack([rng.uniform(-5e4, 5e4, (p_base, 2)), np.full(p_base, -50.0)])
        pts = [base]
        for r in SEPARATIONS_M:
            pts += [base + r * axes[d] for d in range(3)]
        xyz = np.vstack(pts)
        rows = np.column_stack([np.full(len(xyz), 20.0), np.zeros(len(xyz)), xyz])
        steady = np.array(mission.wind.steady_ned_m_s)
        gust = (sample_air(mission, rows) - steady) @ axes.T  # components along, across, up
        g0 = gust[:p_base]
        for j in range(len(SEPARATIONS_M)):
            for d in range(3):
                k = 1 + 3 * j + d
                out[j, d, :, s, 0] = g0.T
                out[j, d, :, s, 1] = gust[k * p_base : (k + 1) * p_base].T
    return out


@pytest.mark.parametrize("direction", [0, 1, 2], ids=["along-wind", "across-wind", "vertical"])
def test_correlations_are_dryden_f_and_g_in_every_direction(correlations, direction):
    """The component along the separation correlates as f(r), the two normal to it as g(r)."""
    for j, r in enumerate(SEPARATIONS_M):
        for c in range(3):
            a, b = correlations[j, direction, c, :, 0], correlations[j, direction, c, :, 1]
            rho, se = _correlation(a, b)
            expected = f_long(r, L_HIGH_M) if c == direction else g_trans(r, L_HIGH_M)
            assert 3.0 * se <= 0.05, (r, c, se)  # the sample resolves the issue's +-0.05 (3 sigma)
            assert abs(rho - expected) <= 0.05, (
                f"r = {r} m, direction {direction}, component {c}",
                rho,
                expected,
            )


def test_intensities_are_mil_f_8785c_fig7(correlations):
    """sigma at 1050 m (3445 ft), moderate (1e-3): 9.6 + (3445 - 1750) / 2000 * 1.0 ft/s (Fig. 7)."""
    sigma_ft_s = 9.6 + (1050.0 / FT - 1750.0) / 2000.0 * (10.6 - 9.6)
    g = correlations[0, 0, :, :, 0]  # (component, realisation, point)
    sig_s = np.sqrt((g * g).mean(axis=2))  # per component and realisation
    for c in range(3):
        rms = math.sqrt((sig_s[c] ** 2).mean())
        se = (sig_s[c] ** 2).std(ddof=1) / math.sqrt(REALISATIONS) / (2.0 * rms)
        assert rms == pytest.approx(sigma_ft_s * FT, abs=max(4.0 * se, 0.02 * rms)), c


def test_low_altitude_scale_lengths_and_intensities(tmp_path):
    """100 m above the ground: L_w = h, L_u from MIL-F-8785C's formula, sigma_u / sigma_w too."""
    p = tmp_path / "low.toml"
    p.write_text(MISSION.format(h_ref=50.0, z=-50.0))  # 100 m above the ground at sea level
    h_ft = 100.0 / FT
    base = 0.177 + 0.000823 * h_ft
    l_u, l_w = h_ft / base**1.2 * FT, 100.0
    sigma_w = 0.1 * 30.0 * 1852.0 / 3600.0  # 0.1 W20, moderate: 30 kt
    sigma_u = sigma_w / base**0.4
    rng = np.random.default_rng(7)
    a_all, b_all = np.zeros((REALISATIONS, 60, 3)), np.zeros((REALISATIONS, 60, 3))
    r = 50.0
    for s, m in enumerate(_seeded(p, range(REALISATIONS))):
        base_pts = np.column_stack([rng.uniform(-2e4, 2e4, (60, 2)), np.full(60, -50.0)])
        along = base_pts + np.array([r, 0.0, 0.0])  # u: f(r; L_u); w: g(r; L_w)
        xyz = np.vstack([base_pts, along])
        rows = np.column_stack([np.full(120, 30.0), np.zeros(120), xyz])
        gust = sample_air(m, rows) - np.array(m.wind.steady_ned_m_s)
        a_all[s], b_all[s] = gust[:60], gust[60:]
    for c, expected in ((0, f_long(r, l_u)), (2, g_trans(r, l_w))):
        rho, se = _correlation(a_all[:, :, c], b_all[:, :, c])
        assert 3.0 * se <= 0.05 and abs(rho - expected) <= 0.05, (c, rho, expected, se)
    assert math.sqrt((a_all[:, :, 0] ** 2).mean()) == pytest.approx(sigma_u, rel=0.05)
    assert math.sqrt((a_all[:, :, 2] ** 2).mean()) == pytest.approx(sigma_w, rel=0.05)


def test_frozen_field_a_member_in_trail_meets_the_same_gusts_separation_over_airspeed_later(high_mission):
    """Both fly the same straight line at airspeed V = 25 m/s through the air moving with the
    mean wind; the trailing one, d = 100 m behind, sees the leader's gusts d / V = 4 s later."""
    m = load_mission(high_mission, ["seed=3"])
    w = np.array(m.wind.steady_ned_m_s)
    v_air, d = 25.0, 100.0
    heading = np.array([math.cos(0.3), math.sin(0.3), 0.0])
    t = np.arange(10.0, 60.0, 0.1)
    lead = (v_air * heading + w) * t[:, None]  # position over ground: airspeed plus the wind
    trail = (v_air * heading + w) * (t[:, None]) - d * heading
    lead[:, 2] = trail[:, 2] = -50.0
    rows = np.vstack(
        [np.column_stack([t, np.zeros_like(t), lead]), np.column_stack([t, np.ones_like(t), trail])]
    )
    wind = sample_air(m, rows)
    a, b = wind[: len(t)], wind[len(t) :]
    lag = round(d / v_air / 0.1)
    np.testing.assert_allclose(b[lag:], a[:-lag], atol=1e-9)
    assert np.abs(b - a).max() > 0.5  # not the same gust at the same time


def test_autocorrelation_in_time_is_f_of_airspeed_times_lag(high_mission):
    """A member at V = 25 m/s straight along the mean wind: its along-path gust correlates over a
    lag tau as f(V tau), its vertical gust as g(V tau) (Taylor)."""
    lags_s = np.array([2.0, 4.0, 12.0])  # 50, 100, 300 m
    v_air = 25.0
    series = np.zeros((1 + len(lags_s), 2, REALISATIONS, 200))  # lag, component, realisation, point
    heading = np.array([-math.sqrt(0.5), math.sqrt(0.5), 0.0])  # toward 135 deg: along the wind
    rng = np.random.default_rng(3)
    for s, m in enumerate(_seeded(high_mission, range(REALISATIONS))):
        w = np.array(m.wind.steady_ned_m_s)
        t0 = np.full(200, rng.uniform(10.0, 100.0))  # one time per lag
        start = np.column_stack([rng.uniform(-5e4, 5e4, (200, 2)), np.full(200, -50.0)])
        rows = []
        for tau in (0.0, *lags_s):  # the lags in time order: one sampling of the field for all of them
            t = t0 + tau
            xyz = start + (v_air * heading + w) * t[:, None]
            xyz[:, 2] = -50.0
            rows.append(np.column_stack([t, np.zeros(200), xyz]))
        g = (sample_air(m, np.vstack(rows)) - w).reshape(1 + len(lags_s), 200, 3)
        series[:, 0, s], series[:, 1, s] = g @ heading, g[:, :, 2]
    for k, tau in enumerate(lags_s):
        for c, corr in ((0, f_long), (1, g_trans)):
            rho, se = _correlation(series[0, c], series[k + 1, c])
            expected = corr(v_air * tau, L_HIGH_M)
            assert 3.0 * se <= 0.05 and abs(rho - expected) <= 0.05, (tau, c, rho, expected, se)


def _rates(seed: int, n: int, seconds: float, dt: float) -> np.ndarray:
    from uav_jsbsim.model.environment import TurbulenceSection

    wind = WindSection(turbulence=TurbulenceSection(model="milspec", severity="moderate", field="shared"))
    cfg = air_config(wind, seed, n)
    assert isinstance(cfg, AirConfig) and cfg.shared_field
    field = WindField(cfg, wingspan_m=2.9, h_ref_m=1000.0, dt_s=dt)
    x = np.zeros((n, 12))
    x[:, 0] = np.arange(n) * 20000.0
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    field.reset(x)
    steps = round(seconds / dt)
    out = np.zeros((steps, n, 3))
    for k in range(steps):
        t = 5.0 + k * dt  # after the fade-in
        x[:, 0] = np.arange(n) * 20000.0 + 25.0 * t
        out[k] = field.sample(k + 1, t, x).turbulence_pqr_rad_s
    return out[int(0.5 / dt) :]  # the q, r filters' start-up


def test_rotational_gusts_from_the_span_gradient_and_the_span_filters():
    """p_g, q_g, r_g variances against the Dryden field's theory at b = 2.9 m, V = 25 m/s."""
    b = 2.9  # m; V = 25 m/s
    sigma = (9.6 + (1050.0 / FT - 1750.0) / 2000.0) * FT
    length = L_HIGH_M
    var_p = 2.0 * sigma**2 * (1.0 - g_trans(b, length)) / b**2

    def phi_t(k):  # one-dimensional transverse Dryden spectrum in the wavenumber, one-sided
        x = k * length
        return sigma**2 * length / math.pi * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2

    def var_filtered(c):  # (s/V)/(1 + c b s/(pi V)) on w (c = 4) or v (c = 3)
        h2 = lambda k: k * k / (1.0 + (c * b * k / math.pi) ** 2)  # noqa: E731
        return quad(lambda k: h2(k) * phi_t(k), 0.0, np.inf, limit=400)[0]

    expected = np.array([var_p, var_filtered(4.0), var_filtered(3.0)])
    per = np.array([(_rates(s, 4, 2.0, 0.005) ** 2).mean(axis=(0, 1)) for s in range(REALISATIONS)])
    mean, se = per.mean(axis=0), per.std(axis=0, ddof=1) / math.sqrt(REALISATIONS)
    # 10 %: the field is cut at 0.5 m (MIL's spectra are not; 2-3 % of the span difference), the
    # filters are discretised at 200 Hz; plus 4 standard errors of the 100 realisations
    np.testing.assert_array_less(np.abs(mean - expected), 0.10 * expected + 4.0 * se)
    assert np.all(4.0 * se < 0.25 * expected)


def test_air_command_samples_the_mission_without_flying(high_mission, tmp_path):
    import pandas as pd

    from uav_jsbsim.cli import main

    pts = tmp_path / "points.csv"
    pd.DataFrame(
        {"t_s": [0.0, 20.0, 20.0], "member": [0, 0, 1], "x_m": [0.0, 500.0, 500.0],
         "y_m": [0.0, 0.0, 50.0], "z_m": [-50.0, -50.0, -50.0]}
    ).to_csv(pts, index=False)  # fmt: skip
    out = tmp_path / "air.csv"
    assert main(["air", str(high_mission), "--points", str(pts), "--out", str(out), "--set", "seed=2"]) == 0
    air = pd.read_csv(out)
    assert list(air.columns) == [
        "t_s",
        "member",
        "x_m",
        "y_m",
        "z_m",
        "wind_n_m_s",
        "wind_e_m_s",
        "wind_d_m_s",
    ]
    m = load_mission(high_mission, ["seed=2"])
    wind = air[["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]].to_numpy()
    np.testing.assert_allclose(wind[0], m.wind.steady_ned_m_s, atol=1e-12)  # faded in from 0 at t = 0
    np.testing.assert_allclose(wind, sample_air(m, air.iloc[:, :5].to_numpy()), atol=1e-8)
    assert np.abs(wind[1] - wind[2]).max() > 1e-3  # 50 m apart: correlated, not equal


@pytest.mark.parametrize(
    ("rows", "overrides", "message"),
    [
        ([[0.0, 0, 0.0, 0.0]], [], "points need the columns"),
        ([[0.0, 0, 0.0, 0.0, float("nan")]], [], "not a finite number"),
        ([[-1.0, 0, 0.0, 0.0, 0.0]], [], "t_s must be >= 0"),
        ([[0.0, 2, 0.0, 0.0, 0.0]], [], "member must be a whole number within [0, 1]"),
        ([[0.0, 0.5, 0.0, 0.0, 0.0]], [], "member must be a whole number"),
        (
            [[1.0, 0, 0.0, 0.0, 0.0], [0.5, 0, 0.0, 0.0, 0.0]],
            ['wind.turbulence.field="independent"'],
            "member 0's points must have increasing t_s",
        ),
    ],
)
def test_air_sampling_refuses_bad_points(high_mission, rows, overrides, message):
    from uav_jsbsim.errors import UserError

    m = load_mission(high_mission, overrides)
    with pytest.raises(UserError, match=message.replace("[", r"\[").replace("]", r"\]")):
        sample_air(m, np.array(rows, dtype=float))


def test_air_command_refuses_a_points_file_without_its_columns(high_mission, tmp_path, capsys):
    from uav_jsbsim.cli import main

    pts = tmp_path / "points.csv"
    pts.write_text("t_s,x_m\n0,0\n")
    assert main(["air", str(high_mission), "--points", str(pts), "--out", str(tmp_path / "a.csv")]) == 2
    assert "lacks the column(s) member, y_m, z_m" in capsys.readouterr().err
