"""Dynamic inversion: the onboard model, the DI rate loop and the attitude DI, on the twin.

Expected numbers come from outside the controller: finite differences of the
twin's derivative function, the analytic first-order response 1 - exp(-k t),
the Euler kinematics, and the paper's set-point phi = 0.2, theta = 0.1, beta = 0.
"""

import numpy as np
import pytest

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import AttitudeDI, OnboardModel, RateDI, Reference, make_controller
from uav_jsbsim.control._jit_attitude import attitude_rates_rows
from uav_jsbsim.model.twin import Environment, derivatives
from uav_jsbsim.state import ALPHA, BETA, PHI, RATES, THETA, VT

ENV = Environment(h_ref_m=1000.0)


@pytest.fixture(scope="module")
def trim25(params):
    return trim(TwinBackend(1, env=ENV, params=params), 25.0)


def _random_states(trim25, n, seed=0):
    """States around trim with non-zero rates, sideslip and attitude."""
    rng = np.random.default_rng(seed)
    x = np.tile(trim25.state(), (n, 1))
    x[:, VT] += rng.uniform(-5.0, 8.0, n)
    x[:, ALPHA] += rng.uniform(-0.05, 0.08, n)
    x[:, BETA] += rng.uniform(-0.08, 0.08, n)
    x[:, PHI] = rng.uniform(-0.6, 0.6, n)
    x[:, THETA] = rng.uniform(-0.3, 0.3, n)
    x[:, RATES] = rng.uniform(-0.6, 0.6, (n, 3))
    thr = rng.uniform(0.3, 0.9, n)
    return x, thr


def _run(ctrl, backend, x0, u0, ref_fn, n_steps):
    x = backend.reset(x0, u0).copy()
    ctrl.reset(x0, u0)
    xs, us, infos = [x.copy()], [], []
    for k in range(n_steps):
        u, info = ctrl.step(k * backend.dt_s, x, ref_fn(k * backend.dt_s))
        x = backend.step(u).copy()
        xs.append(x)
        us.append(u)
        infos.append(info)
    return np.array(xs), np.array(us), infos


def test_affine_model_matches_finite_differences_of_the_twin(params, trim25):
    x, thr = _random_states(trim25, 6)
    f, g = OnboardModel(params, ENV).rate_affine(x, thr)
    u0 = np.zeros((6, 4))
    u0[:, 3] = thr
    assert np.allclose(f, derivatives(x, u0, params, ENV)[:, 9:12], rtol=0, atol=1e-12)
    h = 1e-4  # central differences are exact for a model linear in the deflections
    for j in range(3):
        up, um = u0.copy(), u0.copy()
        up[:, j], um[:, j] = h, -h
        fd = (derivatives(x, up, params, ENV)[:, 9:12] - derivatives(x, um, params, ENV)[:, 9:12]) / (2 * h)
        assert np.allclose(g[:, :, j], fd, rtol=1e-7, atol=1e-7)
    # Jxz and the cross derivatives make G a full lateral block.
    assert np.all(np.abs(g[:, 0, 2]) > 0.1) and np.all(np.abs(g[:, 2, 0]) > 0.1)


def test_inversion_gives_the_commanded_angular_acceleration(params, trim25):
    x, thr = _random_states(trim25, 8, seed=1)
    rng = np.random.default_rng(2)
    v = rng.uniform(-3.0, 3.0, (8, 3))
    delta, saturated = OnboardModel(params, ENV).invert(x, v, thr)
    assert not saturated.any()
    u = np.column_stack([delta, thr])
    omega_dot = derivatives(x, u, params, ENV)[:, 9:12]
    assert np.max(np.abs(omega_dot - v)) < 1e-9
    # A wrong onboard model does not: the check above can fail.
    wrong = OnboardModel(params.replace(Cl_da=1.3 * params.Cl_da, Cm0=params.Cm0 + 0.01), ENV)
    delta_w, _ = wrong.invert(x, v, thr)
    omega_dot_w = derivatives(x, np.column_stack([delta_w, thr]), params, ENV)[:, 9:12]
    assert np.max(np.abs(omega_dot_w - v)) > 0.1


def test_per_member_parameters_give_per_member_inversion(params, trim25):
    x, thr = _random_states(trim25, 3, seed=3)
    cl_da = np.array([0.15, 0.17, 0.2])
    jx = np.array([0.8, 0.85, 0.9])
    batch = OnboardModel(params.replace(Cl_da=cl_da, Jx_kg_m2=jx), ENV).rate_affine(x, thr)
    for i in range(3):
        single = OnboardModel(params.replace(Cl_da=float(cl_da[i]), Jx_kg_m2=float(jx[i])), ENV)
        f_i, g_i = single.rate_affine(x[i : i + 1], thr[i : i + 1])
        assert np.allclose(batch[0][i], f_i[0], rtol=1e-13, atol=1e-13)
        assert np.allclose(batch[1][i], g_i[0], rtol=1e-13, atol=1e-13)


def test_rate_di_step_is_the_first_order_response(params, trim25):
    """Member i steps axis i; without latency the DI-P loop is omega = r (1 - exp(-k t))."""
    dt = 0.001
    k = np.array([20.0, 15.0, 10.0])
    amp = np.array([0.2, 0.1, 0.1])
    backend = TwinBackend(3, dt, env=ENV, params=params, input_delay_steps=0, integrator="rk4")
    ctrl = RateDI(params=params, env=ENV, n_members=3, dt_s=dt, k_rate_1_s=k)
    ref = Reference(airspeed_m_s=np.full(3, 25.0), rates_rad_s=np.diag(amp)[:, None, :])
    x0, u0 = np.tile(trim25.state(), (3, 1)), np.tile(trim25.command(), (3, 1))
    xs, _, infos = _run(ctrl, backend, x0, u0, lambda t: ref, 250)
    t = np.arange(xs.shape[0]) * dt
    for i in range(3):
        y = xs[:, i, 9 + i] / amp[i]
        # ZOH discretisation at k dt <= 0.02 stays within k dt / (2e) < 0.004 of the exponential.
        assert np.max(np.abs(y - (1.0 - np.exp(-k[i] * t)))) < 0.006
        others = [j for j in range(3) if j != i]
        assert np.max(np.abs(xs[:, i, 9 + np.array(others)])) < 5e-3 * amp[i]
    assert np.array_equal(infos[0].rate_cmd_rad_s, np.diag(amp))


def test_latency_compensation_removes_the_overshoot(params, trim25):
    """With the backends' one-step latency a fast DI-P loop rings; predicting the state fixes it."""
    dt, k = 0.005, 100.0  # k dt = 0.5: z^2 - z + 0.5 has complex poles without compensation
    amp = np.array([0.2, 0.1, 0.1])
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=amp[None, None, :])
    peaks = {}
    for delay in (0.0, dt):
        backend = TwinBackend(1, dt, env=ENV, params=params, input_delay_steps=1, integrator="rk4")
        ctrl = RateDI(params=params, env=ENV, dt_s=dt, k_rate_1_s=k, input_delay_s=delay)
        xs, _, _ = _run(ctrl, backend, trim25.state(), trim25.command(), lambda t: ref, 60)
        y = xs[:, 0, 9:12] / amp
        peaks[delay] = y.max(axis=0)
        if delay > 0:
            n = np.arange(xs.shape[0])
            ideal = 1.0 - (1.0 - k * dt) ** np.maximum(n - 1, 0)  # integrator + one-step delay
            assert np.max(np.abs(y - ideal[:, None])) < 0.03
    assert np.all(peaks[0.0] > 1.1)
    assert np.all(peaks[dt] < 1.01)


def test_rate_command_inverts_the_kinematics_and_sideslip_equation(params, trim25):
    x, thr = _random_states(trim25, 5, seed=4)
    ctrl = AttitudeDI(params=params, env=ENV, n_members=5)
    u_trim = np.tile(trim25.command(), (5, 1))
    u_trim[:, 3] = thr
    ctrl.reset(x, u_trim)
    wanted = np.random.default_rng(5).uniform(-0.3, 0.3, (5, 3))
    inner = ctrl.inner  # the outer loop's inversion, on the controller's own records
    rates, singular = attitude_rates_rows(
        inner.onboard_args, inner._members(x), inner.last_command, wanted, ctrl._rate_cmd
    )
    assert not singular.any()
    xc = x.copy()
    xc[:, RATES] = rates
    xdot = derivatives(xc, u_trim, params, ENV)  # truth equations with those body rates
    assert np.allclose(xdot[:, [PHI, THETA, BETA]], wanted, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", ["attitude_di", "attitude_di_mpc"])
def test_attitude_di_holds_the_paper_set_point(params, trim25, kind):
    dt = 0.005
    backend = TwinBackend(1, dt, env=ENV, params=params)  # default: AB2 with the one-step latency
    ctrl = make_controller(kind, params=params, env=ENV, dt_s=dt, n_members=1)
    target = np.array([0.2, 0.1, 0.0])
    ref = Reference(airspeed_m_s=np.array([25.0]), attitude_rad=target[None, :])
    xs, us, _ = _run(ctrl, backend, trim25.state(), trim25.command(), lambda t: ref, 1400)
    err = xs[:, 0, [PHI, THETA, BETA]] - target
    settled = err[int(4.0 / dt) :]
    assert np.max(np.abs(settled)) < 0.01
    assert np.max(np.abs(err[0])) > 0.09  # it did have to move
    assert np.abs(xs[-1, 0, VT] - 25.0) < 0.5
    lo, hi = params.limit_arrays()
    assert np.all(us >= np.array(lo) - 1e-12) and np.all(us <= np.array(hi) + 1e-12)


@pytest.mark.parametrize(
    ("kind", "gains"),
    [
        ("di_mpc", {"horizon": 0}),
        ("di_mpc", {"ts_s": 0.0}),
        ("di_mpc", {"w_rate": float("nan")}),
        ("di_mpc", {"v_max_rad_s2": (1.0, -1.0, 1.0)}),
        ("di_mpc", {"solver": "no_such_solver"}),
        ("di", {"k_rate_1_s": float("inf")}),
        ("di", {"k_rate_1_s": (1.0, 2.0)}),
        ("di", {"horizon": 10}),
        ("attitude_di", {"k_att_1_s": float("nan")}),
        ("classical", {"kp_phi": float("nan")}),
        ("classical_rate", {"kp_rate": (1.0, 2.0)}),
        ("no_such_kind", {}),
    ],
)
def test_impossible_settings_raise_value_error(params, kind, gains):
    with pytest.raises(ValueError):
        make_controller(kind, params=params, env=ENV, dt_s=0.005, n_members=2, **gains)


def test_missing_reference_field_is_a_clear_error(params, trim25):
    ctrl = make_controller("attitude_di", params=params, env=ENV, dt_s=0.005, n_members=1)
    ctrl.reset(trim25.state(), trim25.command())
    with pytest.raises(ValueError, match="attitude_rad"):
        ctrl.step(0.0, trim25.state(), Reference(airspeed_m_s=np.array([25.0])))
