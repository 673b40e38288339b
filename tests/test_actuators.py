"""Surface actuators (``[aircraft.actuators]``): a first-order lag and a rate limit on both backends.

Oracles: the analytic step response of a lag 1 - exp(-t / tau) (63.2 % at tau), the slope of a
rate limit, JSBSim's own ``<actuator>`` (the twin against it on the same commands), and the
shipped file (ideal actuators leave JSBSim on it: the paper's missions untouched).
"""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.actuators import ActuatorSection, rewrite_actuators
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.paths import missions_dir

DT = 0.005
ENV = Environment(h_ref_m=1000.0)


def first_order(**kw) -> ActuatorSection:
    return ActuatorSection(model="first_order", **kw)


@pytest.fixture(scope="module")
def trimmed(params):
    tr = trim(TwinBackend(1, env=ENV, params=params), 23.0, z_down_m=-100.0, altitude_m=1100.0)
    return tr.state((0.0, 0.0, -100.0), 0.0), tr.command()


def fly(backend, x0, u0, commands):
    """The surfaces (K, 3) and the rates (K, 3) after each step of ``commands`` (K, 4)."""
    backend.reset(x0, u0)
    pos, rates = [], []
    for u in commands:
        x = backend.step(u[None, :])
        pos.append(backend.surface_positions_rad[0].copy())
        rates.append(x[0, 9:12].copy())
    return np.array(pos), np.array(rates)


def elevator_step(u0, size_rad, steps):
    u = np.repeat(u0[None, :], steps, axis=0)
    u[:, 1] += size_rad
    return u


def test_lag_reaches_63_percent_at_tau(params, trimmed):
    """A step through the lag alone (rate limit out of reach): 1 - exp(-t / tau) to 0.2 % of the step."""
    x0, u0 = trimmed
    tau = 0.04
    act = first_order(time_constant_s=tau, rate_limit_deg_s=5000.0)
    twin = TwinBackend(1, DT, params=params, env=ENV).fit_actuators(act)
    pos, _ = fly(twin, x0, u0, elevator_step(u0, 0.05, 40))
    frac = (pos[:, 1] - u0[1]) / 0.05
    # The command is sampled once a frame: Tustin's rule sees it rise over the first frame, i.e. the
    # step acts from half a frame on; the position after step k is the one at t = k dt.
    t = DT * np.arange(1, 41) - DT / 2
    assert np.max(np.abs(frac - (1.0 - np.exp(-t / tau)))) < 2e-3
    t63 = np.interp(1.0 - math.exp(-1.0), frac, t)  # frac increases
    assert t63 == pytest.approx(tau, abs=0.05 * DT)
    assert np.all(pos[:, [0, 2]] == u0[[0, 2]])  # the other surfaces are at rest on their trim


def test_rate_limit_slope_and_ideal_surfaces(params, trimmed):
    x0, u0 = trimmed
    rate = 60.0
    act = first_order(time_constant_s=DT, rate_limit_deg_s=rate)
    twin = TwinBackend(1, DT, params=params, env=ENV).fit_actuators(act)
    pos, _ = fly(twin, x0, u0, elevator_step(u0, 0.3, 100))
    slope_deg_s = np.degrees(np.diff(pos[:, 1])) / DT
    assert np.allclose(slope_deg_s[:50], rate, rtol=1e-9)  # 0.3 rad at 60 deg/s: 0.29 s on the limit
    assert pos[-1, 1] == pytest.approx(u0[1] + 0.3, abs=1e-9)
    ideal = TwinBackend(1, DT, params=params, env=ENV).fit_actuators(ActuatorSection())
    pos, _ = fly(ideal, x0, u0, elevator_step(u0, 0.3, 3))
    assert np.all(pos[:, 1] == u0[1] + 0.3)  # ideal: the command from the next step on
    big = elevator_step(u0, 2.0, 3)
    assert np.all(fly(ideal, x0, u0, big)[0][:, 1] == 0.5236)  # within the travel


def test_jsbsim_actuator_against_the_twin(params, trimmed):
    """The same commands: JSBSim's FCS <actuator> and the twin's law give the same surfaces, and the
    motion they cause agrees within the cross-check's tolerance."""
    x0, u0 = trimmed
    act = first_order(time_constant_s=(0.03, 0.05, 0.04), rate_limit_deg_s=(90.0, 60.0, 120.0))
    k = np.arange(200)
    u = np.repeat(u0[None, :], 200, axis=0)
    u[10:, 1] += np.where((k[10:] // 60) % 2 == 0, 0.1, -0.1)
    u[20:, 0] += 0.08 * np.sin(0.1 * k[20:])
    u[30:, 2] += 0.6  # beyond the travel: clipped after the actuator, on both
    jsb = JSBSimBackend(1, DT, earth=EarthOptions(h_ref_m=1000.0), actuators=act)
    pos_j, rates_j = fly(jsb, x0, u0, u)
    pos_t, rates_t = fly(TwinBackend(1, DT, params=params, env=ENV).fit_actuators(act), x0, u0, u)
    assert np.max(np.abs(pos_j - pos_t)) < 1e-15
    # rates up to 3.6 rad/s over 1 s: within 1e-4 of them (the twin against JSBSim, as in the cross-check)
    assert np.max(np.abs(rates_j - rates_t)) < 1e-4 * np.max(np.abs(rates_j))
    assert pos_j[-1, 2] == pytest.approx(0.5236)
    lagged = pos_j[10:20, 1] - u0[1]
    assert 0.0 < lagged[0] < lagged[-1] < 0.1  # lagging the 0.1 rad step, not on it
    # a second reset flies the first again (fresh executives: JSBSim's actuators keep their memories)
    again, _ = fly(jsb, x0, u0, u)
    assert np.array_equal(again, pos_j)


def test_ideal_keeps_the_shipped_file(params):
    b = JSBSimBackend(1, DT, earth=EarthOptions(h_ref_m=1000.0), actuators=ActuatorSection())
    assert b.actuators is None
    with b._aircraft_dir(b._rewrite_file, b.actuators) as folder:
        assert folder is None  # JSBSim loads the root's file itself
    assert load_mission("formation_obstacle.toml").aircraft.actuators == ActuatorSection()


def test_rewrite_refuses_an_fcs_it_cannot_read(tmp_path, params):
    src = Path(params.source)
    dst = tmp_path / src.name
    shutil.copy(src, dst)
    text = dst.read_text().replace("<gain>1.0</gain>", "<gain>2.0</gain>", 1)
    dst.write_text(text)
    with pytest.raises(ValueError, match="pass-through <pure_gain>"):
        rewrite_actuators(dst, first_order())


@pytest.mark.parametrize(
    ("setting", "match"),
    [
        ('model = "second_order"', "aircraft.actuators.model"),
        ('model = "first_order"\ntime_constant_s = "fast"', "time_constant_s"),
        ('model = "first_order"\ntime_constant_s = nan', "time_constant_s"),
        ('model = "first_order"\ntime_constant_s = -0.05', "time_constant_s"),
        ('model = "first_order"\ntime_constant_s = 0.0', "time_constant_s"),
        ('model = "first_order"\ntime_constant_s = 1e6', "time_constant_s"),
        ('model = "first_order"\ntime_constant_s = [0.05, 0.05]', "time_constant_s"),
        ('model = "first_order"\nrate_limit_deg_s = 0', "rate_limit_deg_s"),
        ('model = "first_order"\nrate_limit_deg_s = 1e9', "rate_limit_deg_s"),
        ('model = "first_order"\nrate_limit_deg_s = true', "rate_limit_deg_s"),
        ('model = "first_order"\nrate_limt_deg_s = 60', "unknown key aircraft.actuators.rate_limt_deg_s"),
        ('model = "first_order"\ntime_constant_s = 0.002', "below sim.dt_s"),
    ],
)
def test_settings_refused(tmp_path, setting, match):
    text = (missions_dir() / "rate_tracking.toml").read_text() + f"\n[aircraft.actuators]\n{setting}\n"
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(UserError, match=match.replace("[", r"\[")):
        load_mission(path)


@pytest.mark.parametrize("model", ["ideal", "first_order"])
def test_indi_takes_its_increment_about_the_reported_surfaces(params, trimmed, model):
    """INDI through servos (the twin's actuators): the base delta0 of each increment is the surface
    position the backend reports, which lags the last command; the rate loop still converges."""
    from uav_jsbsim.control import Reference
    from uav_jsbsim.control.indi import IndiGains, RateINDI

    x0, u0 = trimmed
    act = ActuatorSection(model=model, time_constant_s=0.05, rate_limit_deg_s=60.0)
    twin = TwinBackend(1, DT, params=params, env=ENV).fit_actuators(act)
    ctrl = RateINDI(params=params, env=ENV, dt_s=DT, input_delay_s=DT, outputs=twin.outputs(),
                    gains=IndiGains(angular_acceleration="backend", k_rate_1_s=10.0))  # fmt: skip
    x = twin.reset(x0, u0)
    ctrl.reset(x0, u0)
    ref = Reference(airspeed_m_s=np.array([23.0]), rates_rad_s=np.array([[[0.3, 0.1, 0.0]]]))
    gaps, u_last = [], u0.copy()
    for _ in range(300):
        surfaces = twin.surface_positions_rad[0].copy()
        u, info = ctrl.step(0.0, x, ref)
        delta0 = u[0, :3] - info.log_values[0, 3:]  # the command minus the increment
        np.testing.assert_allclose(delta0, surfaces, atol=1e-15)
        gaps.append(np.max(np.abs(surfaces - np.clip(u_last[:3], -0.5236, 0.5236))))
        u_last = u[0]
        x = twin.step(u)
    assert (max(gaps) > 1e-3) == (model == "first_order")  # the servo lags; the ideal surface does not
    # Stable, near the reference. The moment drifts as the bank grows (D' rad/s^3): the P loop's error
    # D' T / k takes the servo's tau in place of the step for T, 10x larger here (docs/controllers.md).
    tol = 0.01 if model == "ideal" else 0.08
    np.testing.assert_allclose(x[0, 9:11], [0.3, 0.1], atol=tol)


def test_jsbsim_servos_with_a_rewritten_mass(trimmed):
    """Servos and a mass override share the rewritten copy of the aircraft file."""
    x0, u0 = trimmed
    act = first_order(time_constant_s=0.05, rate_limit_deg_s=5000.0)
    jsb = JSBSimBackend(1, DT, earth=EarthOptions(h_ref_m=1000.0), params_overrides={"mass_kg": 12.5},
                        actuators=act)  # fmt: skip
    assert jsb.read_property(0, "inertia/mass-slugs") == pytest.approx(12.5 / 14.593903, rel=1e-6)
    pos, _ = fly(jsb, x0, u0, elevator_step(u0, 0.05, 10))
    frac = (pos[:, 1] - u0[1]) / 0.05
    assert frac[0] == pytest.approx(DT / (2 * 0.05 + DT), rel=1e-12)  # Tustin's first frame: ca
