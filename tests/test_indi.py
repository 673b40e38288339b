"""Incremental NDI: the increment worked by hand, the closed loop on an integrator plant, its
stability bound 0 < G_true / G_assumed < 2, the identified effectiveness, and the settings.

Oracles: arithmetic on a diagonal effectiveness, the analytic first-order response 1 - exp(-k t)
of a P rate loop, the pole 1 - rho of the ideal discrete increment (Sieberling et al. 2010), the
twin's own moment columns (OnboardModel.rate_affine) and JSBSim's moments.
"""

import math

import numpy as np
import pytest

from uav_jsbsim.analysis.effectiveness import EffectivenessTable, identify_effectiveness
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import OnboardModel, Reference, make_controller
from uav_jsbsim.control._jit_indi import butterworth2
from uav_jsbsim.control.indi import INDI_LOG_COLUMNS, IndiGains, IndiMPCGains, RateINDI
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import RATES, VT

ENV = Environment(h_ref_m=1000.0)
DT = 0.005


@pytest.fixture(scope="module")
def trim25(params):
    return trim(TwinBackend(1, env=ENV, params=params), 25.0)


class IntegratorPlant:
    """omega_dot = d + G_true delta, the rates integrated by Euler; the backends' one-step latency.

    After ``step(u_k)``: the state was integrated with the acceleration of ``u_{k-1}``, and the
    reported acceleration and surfaces are those of ``u_k`` (what JSBSim reports after its run).
    Only the rates move; the rest of the state is held (the flight condition of G).
    """

    def __init__(self, x0, u0, g_true, d):
        self.x = np.array(x0, dtype=float).reshape(1, 12)
        self.u = np.array(u0, dtype=float).reshape(1, 4)
        self.g, self.d = np.asarray(g_true, float), np.asarray(d, float)
        self.n_members = 1

    def accel(self):
        return (self.d + self.g @ self.u[0, :3])[None, :]

    def angular_acceleration_rad_s2(self):
        return self.accel()

    def surface_positions_rad(self):
        return self.u[:, :3].copy()

    def surface_positions_into(self, out):
        out[:] = self.u[:, :3]
        return out

    def derivatives(self, x, u):
        out = np.zeros((len(x), 12))
        out[:, RATES] = self.d + u[:, :3] @ self.g.T
        return out

    def step(self, u):
        self.x[:, RATES] += DT * self.accel()
        self.u = np.array(u, dtype=float).reshape(1, 4)
        return self.x.copy()


def _fly(ctrl, plant, omega_ref, n):
    ctrl.reset(plant.x.copy(), plant.u.copy())
    x, rates, incs = plant.x.copy(), [], []
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.asarray(omega_ref, float).reshape(1, 1, 3))
    for _ in range(n):
        u, info = ctrl.step(0.0, x, ref)
        incs.append(info.log_values[0, 3:].copy())
        x = plant.step(u)
        rates.append(x[0, RATES].copy())
    return np.array(rates), np.array(incs)


def test_increment_by_hand(params, trim25):
    """G diagonal (identified on a linear plant), backend acceleration: u = u0 + (nu - w0) / g."""
    x0, u0 = trim25.state(), trim25.command()
    rho = OnboardModel(params, ENV).density_kg_m3(x0[None, :])[0]
    qbar = 0.5 * rho * x0[VT] ** 2
    g = np.diag([60.0, -16.0, -10.0])
    plant = IntegratorPlant(x0, u0, g, d=[1.0, -2.0, 0.5])
    gains = IndiGains(angular_acceleration="backend", effectiveness="identified", k_rate_1_s=10.0)
    ctrl = RateINDI(params=params, env=ENV, dt_s=DT, outputs=plant, gains=gains)
    ctrl.reset(x0, u0)
    np.testing.assert_allclose(ctrl.loop.g_per_qbar[0, 2] * qbar, g, rtol=1e-9, atol=1e-9)
    x = x0.copy()
    x[RATES] = [0.1, -0.05, 0.02]
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.array([[[0.3, 0.05, 0.0]]]))
    u, info = ctrl.step(0.0, x[None, :], ref)
    w0 = plant.accel()[0]  # 1 + 60 da0, -2 - 16 de0, 0.5 - 10 dr0
    omega_pred = x[RATES]  # no latency set: the prediction is the present rates
    nu = 10.0 * (np.array([0.3, 0.05, 0.0]) - omega_pred)  # [2, 1, -0.2]
    expected = u0[:3] + (nu - w0) / np.diag(g)
    np.testing.assert_allclose(u[0, :3], expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(info.log_values[0, :3], w0, rtol=1e-12)
    np.testing.assert_allclose(info.log_values[0, 3:], expected - u0[:3], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("source", ["backend", "filtered"])
def test_rate_loop_on_integrator_is_first_order_and_rejects_the_unknown_moment(params, trim25, source):
    """A P loop through INDI: omega -> omega_ref as 1 - exp(-k t); an unknown moment step is rejected."""
    x0, u0 = trim25.state(), trim25.command()
    g_model = OnboardModel(params, ENV).rate_affine(x0[None, :], np.array([u0[3]]))[1][0]
    plant = IntegratorPlant(x0, u0, g_model, d=-g_model @ u0[:3])  # at rest under the trim
    k = 10.0
    ctrl = RateINDI(params=params, env=ENV, dt_s=DT, input_delay_s=DT, outputs=plant,
                    gains=IndiGains(angular_acceleration=source, k_rate_1_s=k))  # fmt: skip
    ref = np.array([0.2, -0.1, 0.05])
    rates, _ = _fly(ctrl, plant, ref, 400)
    np.testing.assert_allclose(rates[-1], ref, atol=1e-4)
    if source == "backend":  # ideal: the discrete first-order lag r (1 - (1 - k dt)^n), exactly
        n = np.arange(400)
        np.testing.assert_allclose(rates, ref * (1.0 - (1.0 - k * DT) ** n)[:, None], atol=1e-12)
        t = DT * n  # within 3 % of the continuous 1 - exp(-k t)
        assert np.max(np.abs(rates - ref * (1.0 - np.exp(-k * t))[:, None])) < 0.03 * np.max(np.abs(ref))
    plant.d = plant.d + np.array([3.0, -1.5, 0.8])  # a moment step (rad/s^2) the controller never sees
    x, out = plant.x.copy(), []
    rq = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=ref.reshape(1, 1, 3))
    for _ in range(600):
        u, _info = ctrl.step(0.0, x, rq)
        x = plant.step(u)
        out.append(x[0, RATES].copy())
    np.testing.assert_allclose(out[-1], ref, atol=1e-4)  # no steady error: it is in the measurement


@pytest.mark.parametrize("ratio", [0.1, 0.5, 1.0, 1.5, 1.9, 2.1, 3.0])
def test_stable_exactly_for_effectiveness_ratio_below_two(params, trim25, ratio):
    """The ideal discrete increment has the pole 1 - rho, rho = G_true / G_assumed: stable iff 0 < rho < 2."""
    x0, u0 = trim25.state(), trim25.command()
    g_model = OnboardModel(params, ENV).rate_affine(x0[None, :], np.array([u0[3]]))[1][0]
    plant = IntegratorPlant(x0, u0, ratio * g_model, d=-ratio * g_model @ u0[:3] + [0.2, -0.1, 0.05])
    gains = IndiGains(angular_acceleration="backend", k_rate_1_s=1e-9)  # nu ~ 0: the increment alone
    ctrl = RateINDI(params=params, env=ENV, dt_s=DT, outputs=plant, gains=gains)
    _, incs = _fly(ctrl, plant, [0.0, 0.0, 0.0], 150)
    # increment_{n+1} = (1 - rho) increment_n, before any surface saturates
    np.testing.assert_allclose(incs[1:8], (1.0 - ratio) * incs[:7], rtol=1e-6, atol=1e-10)
    if ratio < 2.0:
        assert np.max(np.abs(incs[-1])) < 1e-6
    else:  # diverges as |1 - rho|^n, then bounces between the surface limits
        assert np.max(np.abs(incs[-1])) > 10 * np.max(np.abs(incs[0]))


@pytest.mark.parametrize("ratio", [0.3, 1.0, 1.8])
def test_filtered_estimate_stays_stable_below_two(params, trim25, ratio):
    """With the synchronised filter (gain <= 1, Smeur 2016) the loop stays stable for 0 < rho < 2."""
    x0, u0 = trim25.state(), trim25.command()
    g_model = OnboardModel(params, ENV).rate_affine(x0[None, :], np.array([u0[3]]))[1][0]
    plant = IntegratorPlant(x0, u0, ratio * g_model, d=[2.0, -1.0, 0.5])
    ctrl = RateINDI(params=params, env=ENV, dt_s=DT, outputs=plant, gains=IndiGains(k_rate_1_s=5.0))
    rates, incs = _fly(ctrl, plant, [0.1, 0.0, 0.0], 1000)
    np.testing.assert_allclose(rates[-1], [0.1, 0.0, 0.0], atol=1e-4)
    assert np.max(np.abs(incs[-100:])) < 1e-5


def test_butterworth_unit_dc_gain_and_cutoff():
    """-3 dB at the cutoff, unit gain at DC, zero at Nyquist (the analogue Butterworth, prewarped)."""
    b, a = butterworth2(20.0, DT)
    assert b.sum() == pytest.approx(1.0 + a.sum())
    z = np.exp(1j * 2 * math.pi * 20.0 * DT)
    h = (b[0] + b[1] / z + b[2] / z**2) / (1 + a[0] / z + a[1] / z**2)
    assert abs(h) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    assert abs(b[0] - b[1] + b[2]) < 1e-15


def test_identified_effectiveness_matches_the_models_own_columns(params, trim25):
    """Finite differences of the twin's moments = the onboard model's G (the moments are linear in delta)."""
    twin = TwinBackend(1, env=ENV, params=params)
    x0, u0 = trim25.state()[None, :], trim25.command()[None, :]
    model = OnboardModel(params, ENV)
    table = identify_effectiveness(twin.derivatives, x0, u0, model.density_kg_m3(x0))
    for k, f in enumerate((0.7, 0.85, 1.0, 1.2, 1.4)):
        x = x0.copy()
        x[0, VT] *= f
        g = model.rate_affine(x, u0[:, 3])[1][0]
        np.testing.assert_allclose(table.g_per_qbar[0, k] * table.qbar_pa[0, k], g, rtol=1e-6, atol=1e-6)
    assert isinstance(table, EffectivenessTable)
    assert table.at(0, table.qbar_pa[0, 2]) == pytest.approx(table.g_per_qbar[0, 2] * table.qbar_pa[0, 2])


def test_identified_on_jsbsim_agrees_with_the_twin(params, jsb, trim25):
    """JSBSim's moments (the same XML) give the twin's G within 2 %: the identification reads the FDM."""
    x0, u0 = trim25.state()[None, :], trim25.command()[None, :]
    model = OnboardModel(params, ENV)
    table = identify_effectiveness(jsb.derivatives, x0, u0, model.density_kg_m3(x0), airspeed_factors=(1.0,))
    g_twin = model.rate_affine(x0, u0[:, 3])[1][0]
    g_jsb = table.g_per_qbar[0, 0] * table.qbar_pa[0, 0]
    for r, c in ((0, 0), (1, 1), (2, 2), (2, 0)):  # the main entries (aileron roll, elevator pitch, ...)
        assert g_jsb[r, c] == pytest.approx(g_twin[r, c], rel=0.02)


@pytest.mark.parametrize(
    ("gains", "match"),
    [
        ({"angular_acceleration": "measured"}, "angular_acceleration must be one of 'filtered', 'backend'"),
        ({"angular_acceleration": 3}, "angular_acceleration must be one of"),
        ({"effectiveness": "model"}, "effectiveness must be one of 'onboard', 'identified'"),
        ({"filter_cutoff_hz": float("nan")}, "filter_cutoff_hz must be a positive number"),
        ({"filter_cutoff_hz": -5.0}, "filter_cutoff_hz must be a positive number"),
        ({"filter_cutoff_hz": 0.0}, "filter_cutoff_hz must be a positive number"),
        ({"filter_cutoff_hz": "fast"}, "filter_cutoff_hz must be a positive number"),
        ({"filter_cutoff_hz": 1e6}, "filter_cutoff_hz must be below 0.4 / dt = 80 Hz"),
        ({"k_rate_1_s": 0.0}, "k_rate_1_s must be positive"),
        ({"k_rate_1_s": [1.0, 2.0]}, "k_rate_1_s must be a number or 3 numbers"),
    ],
)
def test_settings_refused(params, gains, match):
    with pytest.raises(ValueError, match=match):
        make_controller("indi", params=params, env=ENV, dt_s=DT, n_members=1, **gains)


def test_settings_that_need_the_backend_are_refused_without_it(params):
    for setting, value in (("angular_acceleration", "backend"), ("effectiveness", "identified")):
        with pytest.raises(
            ValueError, match=f"{setting} = '{value}' needs the backend's measured outputs".replace("'", ".")
        ):
            make_controller("indi_mpc", params=params, env=ENV, dt_s=DT, n_members=1, **{setting: value})


def test_kinds_refuse_what_they_do_not_have(params):
    with pytest.raises(ValueError, match="has no gain"):
        make_controller("indi_mpc", params=params, env=ENV, dt_s=DT, n_members=1, k_rate_1_s=20.0)
    with pytest.raises(ValueError, match="has no gain"):
        make_controller("indi_mpc", params=params, env=ENV, dt_s=DT, n_members=1, ki_rate_1_s2=50.0)
    with pytest.raises(ValueError, match="has no MPC"):
        make_controller("indi", params=params, env=ENV, dt_s=DT, n_members=1, horizon=10)
    with pytest.raises(ValueError, match=r"has no gain.*angular_acceleraton"):
        make_controller("indi", params=params, env=ENV, dt_s=DT, n_members=1, angular_acceleraton="backend")
    assert IndiMPCGains().angular_acceleration == "filtered"


def test_mission_settings_checked_at_load():
    """A word where a number belongs is refused by the mission file; an INDI word passes on."""
    from uav_jsbsim.config import ConfigError
    from uav_jsbsim.mission import mission_from_dict

    base = {"name": "t", "reference": {"kind": "rates"}, "members": [{"name": "a"}]}
    ok = {**base, "controller": {"kind": "indi_mpc", "gains": {"angular_acceleration": "backend"}}}
    assert mission_from_dict(ok).controller.gains["angular_acceleration"] == "backend"
    bad = {**base, "controller": {"kind": "indi_mpc", "gains": {"filter_cutoff_hz": "high"}}}
    with pytest.raises(
        (ConfigError, ValueError), match=r"controller\.gains\.filter_cutoff_hz must be a number"
    ):
        mission_from_dict(bad)


@pytest.mark.parametrize("kind", ["indi", "indi_mpc", "attitude_indi", "attitude_indi_mpc", "di_mpc"])
def test_log_columns_only_with_the_indi_kinds(tmp_path, params, kind):
    """The estimate and the increment are logged with the INDI kinds only (twin, 0.3 s).

    With ``angular_acceleration = "backend"`` the logged estimate at tick k is the twin's derivative
    at the logged state under the previous command (the one acting over the next step), evaluated
    here by the twin's numpy equations.
    """
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.model.twin import derivatives
    from uav_jsbsim.sim.logger import read_log
    from uav_jsbsim.sim.runner import run_mission
    from uav_jsbsim.state import COMMAND_NAMES, STATE_NAMES

    name = "attitude_hold" if kind.startswith("attitude") else "rate_tracking"
    sets = [f"controller.kind={kind}", "sim.backend=twin", "sim.duration_s=0.3", "logging.plots=false",
            "logging.every_n_steps=1"]  # fmt: skip
    if kind == "indi":
        sets.append("controller.gains.angular_acceleration=backend")
    mission = load_mission(f"missions/{name}.toml", overrides=sets)
    run_mission(mission, tmp_path / kind)
    log, _ = read_log(tmp_path / kind / "log.csv")
    has = [c in log.columns for c in INDI_LOG_COLUMNS]
    assert all(has) if "indi" in kind else not any(has)
    if kind == "indi":
        x, u = log[list(STATE_NAMES)].to_numpy(), log[list(COMMAND_NAMES)].to_numpy()
        env = Environment(h_ref_m=mission.sim.h_ref_m)
        expected = derivatives(x[1:], u[:-1], params, env)[:, RATES]
        np.testing.assert_allclose(
            log[list(INDI_LOG_COLUMNS[:3])].to_numpy()[1:], expected, rtol=1e-6, atol=1e-6
        )


def test_jsbsim_reports_its_own_angular_acceleration_and_surfaces(jsb, trim25):
    """After a step the backend's outputs are JSBSim's accelerations at the new state under the command."""
    x0, u0 = trim25.state(), trim25.command()
    jsb.reset(x0, u0)
    u = u0.copy()
    u[:3] += [0.02, -0.03, 0.01]
    x = jsb.step(u[None, :]).copy()  # the first step under the new command: trim's ~0 before it
    np.testing.assert_allclose(jsb.surface_positions_rad[0], u[:3], atol=1e-12)
    expected = jsb.derivatives(x, u[None, :])[0, RATES]  # run_ic at that state: an evaluation of its own
    np.testing.assert_allclose(jsb.angular_acceleration_rad_s2[0], expected, rtol=2e-3, atol=2e-3)
    assert np.linalg.norm(expected) > 0.1  # the step made a visible acceleration
    outputs = jsb.outputs()
    np.testing.assert_array_equal(outputs.surface_positions_rad(), jsb.surface_positions_rad)
    np.testing.assert_array_equal(outputs.surface_positions_into(np.zeros((1, 3))), jsb.surface_positions_rad)
    assert not hasattr(outputs, "step") and outputs.n_members == 1
