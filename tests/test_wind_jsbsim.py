"""JSBSim's own air through the backend: steady wind, gusts, shear, seeded turbulence, and the crosscheck."""

import json
import math

import numpy as np
import pytest

from uav_jsbsim.analysis.crosscheck import CrosscheckSettings, run_crosscheck
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.cli import main
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.environment import (
    GustSpec,
    ShearSpec,
    TurbulenceSection,
    WindSection,
    air_config,
)

DT = 0.005
EARTH = EarthOptions(h_ref_m=1000.0)


@pytest.fixture(scope="module")
def trimmed(jsb):
    tr = trim(jsb, 25.0, altitude_m=1000.0)
    return tr.state(psi_rad=0.3), tr.command()


def _fly(backend, x0, u0, n):
    xs, winds, rates = [backend.reset(x0, u0).copy()], [backend.wind_ned_m_s], [backend.turbulence_pqr_rad_s]
    for _ in range(n):
        xs.append(backend.step(np.atleast_2d(u0)).copy())
        winds.append(backend.wind_ned_m_s)
        rates.append(backend.turbulence_pqr_rad_s)
    return np.array(xs), np.array(winds), np.array(rates)


def test_still_air_backend_reports_no_wind(jsb):
    assert jsb.wind_ned_m_s.shape == (1, 3) and not jsb.wind_ned_m_s.any()
    assert not jsb.turbulence_pqr_rad_s.any()


def test_steady_wind_starts_in_the_air_relative_state_and_drifts(trimmed):
    x0, u0 = trimmed
    wind = WindSection(speed_m_s=8.0, from_deg=315.0)
    still = _fly(JSBSimBackend(1, DT, earth=EARTH), x0, u0, 400)[0][:, 0]
    xs, winds, _ = _fly(JSBSimBackend(1, DT, earth=EARTH, air=air_config(wind, 0, 1)), x0, u0, 400)
    xs = xs[:, 0]
    np.testing.assert_allclose(xs[0, 3:], x0[3:], atol=1e-9)  # V_T, alpha, beta are relative to the air
    np.testing.assert_allclose(winds[:, 0], np.tile(wind.steady_ned_m_s, (401, 1)), atol=1e-9)
    np.testing.assert_allclose(xs[:, 3:], still[:, 3:], rtol=0, atol=1e-7)  # Galilean, to rounding
    t = np.arange(401) * DT
    np.testing.assert_allclose(
        xs[:, :3] - still[:, :3], t[:, None] * np.array(wind.steady_ned_m_s), atol=1e-6
    )


def test_jsbsim_cosine_gust_is_the_project_field_gust(trimmed):
    """Shape, timing, frame and direction of FGWinds' gust = the project's definition, to rounding."""
    x0, u0 = trimmed
    wind = WindSection(gusts=(
        GustSpec(start_s=0.2012, rise_s=0.3, hold_s=0.2, decay_s=0.4, speed_m_s=5.0, from_deg=30.0),
        GustSpec(start_s=1.3, rise_s=0.25, hold_s=0.0, decay_s=0.25, ned_m_s=(1.0, -2.0, 3.0)),
    ))  # fmt: skip
    cfg = air_config(wind, 0, 1)
    _, winds, _ = _fly(JSBSimBackend(1, DT, earth=EARTH, air=cfg), x0, u0, 400)
    # The expectation from the definitions, not from the package's conversion: a gust from 30 deg
    # blows toward 210 deg, so its peak is 5 m/s (-cos 30, -sin 30, 0); FGWinds' 1 - cos shape.
    c30, s30 = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    peaks = [(-5.0 * c30, -5.0 * s30, 0.0), (1.0, -2.0, 3.0)]

    def shape(g, t):
        rise, hold, decay = g.rise_s, g.hold_s, g.decay_s
        if 0.0 <= t <= rise:
            return (1.0 - math.cos(math.pi * t / rise)) / 2.0
        if rise < t <= rise + hold:
            return 1.0
        if rise + hold < t <= rise + hold + decay:
            return (1.0 + math.cos(math.pi * (t - rise - hold) / decay)) / 2.0
        return 0.0

    starts = [math.ceil(g.start_s / DT - 1e-9) * DT for g in wind.gusts]  # gusts start on the step grid
    gusts = list(zip(wind.gusts, starts, peaks, strict=True))
    expected = np.array([sum(shape(g, k * DT - t0) * np.array(p) for g, t0, p in gusts) for k in range(401)])
    assert np.abs(expected).max() > 4.0  # both gusts happened
    # FGWinds ends a gust one sample early: on the step whose next elapsed time passes the
    # duration it zeroes the gust before adding it up. There the project's profile (which
    # ends smoothly) is still within (pi dt / (2 decay))^2 of zero: take JSBSim's zero.
    t = np.arange(401) * DT
    for g in wind.gusts:
        t0 = np.ceil(g.start_s / DT - 1e-9) * DT
        last = (t - t0 > g.end_s - g.start_s - DT - 1e-9) & (t - t0 <= g.end_s - g.start_s + 1e-9)
        assert 1 <= last.sum() <= 2  # (the second, at the very end, is zero in both)
        assert np.abs(expected[last]).max() < (math.pi * DT / (2 * g.decay_s)) ** 2 * 5.0
        expected[last] = 0.0
    np.testing.assert_allclose(winds[:, 0], expected, atol=1e-9)


def test_shear_follows_each_members_height(trimmed, params):
    x0, u0 = trimmed
    wind = WindSection(speed_m_s=6.0, from_deg=0.0, shear=ShearSpec(reference_height_m=10.0, exponent=0.2))
    xs0 = np.tile(x0, (2, 1))
    xs0[1, 2] = -200.0  # 200 m higher
    cfg = air_config(wind, 0, 2, ground_altitude_m=950.0)
    backend = JSBSimBackend(2, DT, earth=EARTH, air=cfg)
    u = np.tile(u0, (2, 1))
    u[:, 1] -= 0.02  # climb, so that the height changes
    backend.reset(xs0, np.tile(u0, (2, 1)))
    for k in range(600):
        z_before = backend._x[:, 2].copy()
        backend.step(u)
        heights = 1000.0 - z_before - 950.0  # the shear is written from the height at the step's start
        law = -6.0 * (heights / 10.0) ** 0.2
        np.testing.assert_allclose(backend.wind_ned_m_s[:, 0], law, rtol=1e-9, err_msg=f"step {k}")
    assert backend._x[0, 2] < -1.0  # it climbed, and the wind it felt grew with it:
    assert backend.wind_ned_m_s[0, 0] < -6.0 * (50.0 / 10.0) ** 0.2 - 1e-3
    assert backend.wind_ned_m_s[1, 0] < backend.wind_ned_m_s[0, 0] - 2.0  # higher up, more wind


def test_turbulence_is_seeded_per_member_and_reproducible(trimmed):
    x0, u0 = trimmed
    wind = WindSection(
        speed_m_s=5.0,
        from_deg=200.0,
        turbulence=TurbulenceSection(model="tustin", severity="moderate", field="independent"),
    )
    xs0 = np.tile(x0, (2, 1))
    xs0[1, 1] = 60.0
    u = np.tile(u0, (2, 1))
    backend = JSBSimBackend(2, DT, earth=EARTH, air=air_config(wind, 3, 2))
    a = _fly(backend, xs0, u, 300)
    again = _fly(backend, xs0, u, 300)  # the same backend, reset again
    b = _fly(JSBSimBackend(2, DT, earth=EARTH, air=air_config(wind, 3, 2)), xs0, u, 300)
    c = _fly(JSBSimBackend(2, DT, earth=EARTH, air=air_config(wind, 4, 2)), xs0, u, 300)
    for x, y, z in zip(a, again, b, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)
    assert not np.allclose(a[1], c[1])
    assert not np.allclose(a[1][:, 0], a[1][:, 1])  # members feel different turbulence
    turb = a[1][:, 0] - np.array(wind.steady_ned_m_s)
    assert np.abs(turb).max() > 0.2 and np.abs(a[2]).max() > 0.01  # JSBSim's turbulence acts
    assert np.all(np.isfinite(a[0]))


def test_gusts_closer_than_a_step_are_refused():
    wind = WindSection(gusts=(
        GustSpec(start_s=0.01, rise_s=0.01, hold_s=0.0, decay_s=0.01, speed_m_s=2.0, from_deg=0.0),
        GustSpec(start_s=0.031, rise_s=0.01, hold_s=0.0, decay_s=0.01, speed_m_s=2.0, from_deg=0.0),
    ))  # fmt: skip
    with pytest.raises(
        UserError, match=r"wind.gusts\[1\] starts at step 1, while wind.gusts\[0\] still runs"
    ):
        JSBSimBackend(1, 0.05, air=air_config(wind, 0, 1))


CROSSCHECK_MISSION = """
name = "crosscheck in wind"
seed = 5
[reference]
kind = "rates"
[[members]]
airspeed_m_s = 25.0
[wind]
speed_m_s = 8.0
from_deg = 315.0
[wind.turbulence]
model = "milspec"
severity = "moderate"
[[wind.gusts]]
start_s = 5.0
rise_s = 1.0
hold_s = 2.0
decay_s = 1.0
speed_m_s = 5.0
from_deg = 270.0
"""


def test_crosscheck_in_moving_air_within_tolerances(tmp_path):
    """Issue 9: steady wind, a gust and moderate turbulence; the twin replays JSBSim's air."""
    mission = tmp_path / "wind.toml"
    mission.write_text(CROSSCHECK_MISSION)
    m = load_mission(mission)
    settings = CrosscheckSettings(
        duration_s=20.0, wind=m.wind, seed=m.seed, ground_altitude_m=m.sim.ground_altitude_m
    )
    r = run_crosscheck(settings)
    e = r.max_error
    assert max(e["x_m"], e["y_m"], e["z_m"]) < 0.5 and e["vt_m_s"] < 0.05
    assert max(e[c] for c in ("alpha_rad", "beta_rad", "phi_rad", "theta_rad", "psi_rad")) < 2e-3
    assert max(e[c] for c in ("p_rad_s", "q_rad_s", "r_rad_s")) < 1e-2
    assert r.passed
    # The air really moved: 8 m/s plus a 5 m/s gust plus turbulence, with angular rates.
    assert r.info["max_wind_m_s"] > 11.0 and r.info["max_turbulence_rate_rad_s"] > 0.1
    j = r.frame[r.frame.source == "jsbsim"]
    assert np.ptp(j.wind_d_m_s) > 1.0 and np.ptp(j.p_rad_s) > 0.3


def test_crosscheck_cli_takes_the_air_from_a_mission(tmp_path, capsys):
    mission = tmp_path / "wind.toml"
    mission.write_text(CROSSCHECK_MISSION)
    out = tmp_path / "out"
    code = main(["crosscheck", "--mission", str(mission), "--duration", "1", "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["passed"]
    s = summary["settings"]
    assert s["wind"]["turbulence"]["severity"] == "moderate" and s["seed"] == 5
    assert s["max_wind_m_s"] > 8.0
    header = (out / "crosscheck.csv").read_text().splitlines()[0]
    assert header.endswith("wind_n_m_s,wind_e_m_s,wind_d_m_s")


def test_crosscheck_mission_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(CROSSCHECK_MISSION.replace('severity = "moderate"', 'severity = "awful"'))
    assert main(["crosscheck", "--mission", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "wind.turbulence.severity = 'awful' is not allowed" in err and len(err.strip().splitlines()) == 1
