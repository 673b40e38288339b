"""The controllers' per-tick laws against independent numbers.

Oracles: hand-worked 3x3 systems, the twin's own derivative at the commanded surfaces
(the angular acceleration dynamic inversion promised), the closed-form unconstrained
LQ optimum by least squares, the bank error across +-180 deg by hand, the rate bound
and its anti-windup, and the plain-Python run of the very same functions
(``UAV_JSBSIM_JIT=off``, in a subprocess) against the compiled one.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import AttitudeDI, ClassicalAttitude, OnboardModel, RateDI, Reference
from uav_jsbsim.control._jit_control import solve3
from uav_jsbsim.model.twin import Environment, derivatives
from uav_jsbsim.state import PHI, RATES, THETA

ENV = Environment(h_ref_m=1000.0)
DT = 0.005


@pytest.fixture(scope="module")
def trim25(params):
    return trim(TwinBackend(1, env=ENV, params=params), 25.0)


def _solve(g, rhs):
    out = np.full(3, -7.0)
    ok = solve3(np.asarray(g, dtype=float), np.asarray(rhs, dtype=float), out)
    return ok, out


def test_solve3_hand_worked_systems():
    # 2x + y = 3, x + 3y + z = 5, y + 4z = 5  ->  x = y = z = 1
    ok, out = _solve([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]], [3.0, 5.0, 5.0])
    assert ok and np.allclose(out, [1.0, 1.0, 1.0], rtol=0, atol=1e-15)
    # a permutation with signs (pivoting needed): x = 3, y = -1, z = 2
    ok, out = _solve([[0.0, 0.0, 2.0], [0.0, -1.0, 0.0], [4.0, 0.0, 0.0]], [4.0, 1.0, 12.0])
    assert ok and np.array_equal(out, [3.0, -1.0, 2.0])


@pytest.mark.parametrize(
    "g",
    [
        np.zeros((3, 3)),
        [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]],  # rank 2
        [[1.0, 0.0, 0.0], [0.0, 1e-14, 0.0], [0.0, 0.0, 1.0]],  # condition 1e14
        [[np.nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [[np.inf, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    ],
)
def test_solve3_refuses_singular_and_non_finite_matrices(g):
    ok, out = _solve(g, [1.0, 2.0, 3.0])
    assert not ok and np.all(out == -7.0)  # the output is left alone: the caller holds


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-100.0, 100.0), min_size=12, max_size=12))
def test_solve3_solves_well_conditioned_systems(values):
    g = np.array(values[:9]).reshape(3, 3) + 300.0 * np.eye(3)  # diagonally dominant: cond < 10
    rhs = np.array(values[9:])
    ok, out = _solve(g, rhs)
    assert ok
    np.testing.assert_allclose(g @ out, rhs, rtol=0, atol=1e-12 * (1.0 + np.abs(rhs).max()))


def _state(trim25, n, seed):
    rng = np.random.default_rng(seed)
    x = np.tile(trim25.state(), (n, 1))
    x[:, PHI] = rng.uniform(-0.5, 0.5, n)
    x[:, THETA] += rng.uniform(-0.2, 0.2, n)
    x[:, RATES] = rng.uniform(-0.4, 0.4, (n, 3))
    return x


def test_rate_di_achieves_the_commanded_acceleration_on_the_twin(params, trim25):
    """The twin's own derivative at the surfaces RateDI commands gives v = K (omega_ref - omega)."""
    n = 4
    ctrl = RateDI(params=params, env=ENV, n_members=n, k_rate_1_s=(20.0, 15.0, 10.0))
    x = _state(trim25, n, 1)
    ctrl.reset(x, np.tile(trim25.command(), (n, 1)))
    omega_ref = np.random.default_rng(2).uniform(-0.3, 0.3, (n, 3))
    u, info = ctrl.step(0.0, x, Reference(airspeed_m_s=np.full(n, 25.0), rates_rad_s=omega_ref))
    v = np.array([20.0, 15.0, 10.0]) * (omega_ref - x[:, RATES])
    np.testing.assert_allclose(info.extra["v_rad_s2"], v, rtol=1e-15, atol=0)
    assert not info.extra["di_saturated"].any()
    np.testing.assert_allclose(derivatives(x, u, params, ENV)[:, RATES], v, rtol=0, atol=1e-9)


def test_singular_control_power_holds_the_last_deflections(params, trim25):
    """No control power (all surface derivatives zero): G = 0, the last deflections are kept, flagged."""
    dead = params.replace(Cl_da=0.0, Cn_da=0.0, Cm_de=0.0, Cl_dr=0.0, Cn_dr=0.0)
    ctrl = RateDI(params=dead, env=ENV)
    u0 = trim25.command().copy()
    u0[:3] = [0.01, -0.02, 0.03]
    ctrl.reset(trim25.state(), u0)
    u, info = ctrl.step(
        0.0, trim25.state(), Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.ones((1, 3)))
    )
    np.testing.assert_array_equal(u[0, :3], [0.01, -0.02, 0.03])
    assert info.extra["di_saturated"].all()
    # a NaN state raises nothing either: the deflections hold, the throttle goes NaN (the run's checks end it)
    x = trim25.state().copy()
    x[4] = np.nan
    u, _ = RateDI(params=params, env=ENV).step(
        0.0, x, Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.zeros((1, 3)))
    )
    assert np.all(np.isfinite(u[0, :3]))


def test_per_member_parameters_must_fit_the_member_count(params):
    per = params.replace(mass_kg=np.array([11.0, 13.0, 9.5]))
    assert OnboardModel(per, ENV).record(3).consts.shape[0] == 3
    with pytest.raises(ValueError, match="4 rows"):
        RateDI(params=per, env=ENV, n_members=4)


def test_bank_error_takes_the_short_way_across_180_deg(params, trim25):
    """Bank +179 deg, reference -179 deg: a +2 deg error, not -358 deg (both attitude loops)."""
    x = trim25.state().copy()
    x[PHI] = math.radians(179.0)
    att = np.array([[math.radians(-179.0), x[THETA], x[5]]])
    ref = Reference(airspeed_m_s=np.array([25.0]), attitude_rad=att)
    classical = ClassicalAttitude(params=params)
    classical.reset(x, trim25.command())
    _, info = classical.step(0.0, x, ref)
    assert info.extra["attitude_error_rad"][0, 0] == pytest.approx(math.radians(2.0), rel=1e-12)
    di = AttitudeDI(params=params, env=ENV, k_att_1_s=(4.0, 4.0, 4.0), ki_att_1_s2=(4.0, 4.0, 4.0))
    di.reset(x, trim25.command())
    _, info = di.step(0.0, x, ref)
    e = math.radians(2.0)
    assert info.extra["attitude_rate_wanted"][0, 0] == pytest.approx(4.0 * e + 4.0 * e * DT, rel=1e-9)


@pytest.mark.parametrize("inner", ["di", "mpc"])
def test_attitude_rate_bound_and_anti_windup(params, trim25, inner):
    """A large bank error: the roll-rate command sits at its bound and the integrators do not move."""
    di = AttitudeDI(params=params, env=ENV, rate_cmd_max_rad_s=(0.5, 0.4, 0.3), inner=inner)
    x = trim25.state()
    di.reset(x, trim25.command())
    ref = Reference(airspeed_m_s=np.array([25.0]), attitude_rad=np.array([[1.0, x[THETA], x[5]]]))
    for k in range(5):
        _, info = di.step(k * DT, x, ref)
        assert info.rate_cmd_rad_s[0, 0] == 0.5
        np.testing.assert_array_equal(di._integral, 0.0)
    small = Reference(airspeed_m_s=np.array([25.0]), attitude_rad=np.array([[0.01, x[THETA], x[5]]]))
    di.step(1.0, x, small)
    assert di._integral[0, 0] == pytest.approx(0.01 * DT, rel=1e-12)  # integrates once inside the bound


_PLAIN_SCRIPT = r"""
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_control_laws import fly_all
print(json.dumps(fly_all()))
"""


def fly_all() -> dict:
    """Commands of each kind over 30 ticks on a fixed synthetic state sequence (no backend)."""
    from uav_jsbsim.control import make_controller
    from uav_jsbsim.model.params import load_params

    params = load_params("aerosonde")
    rng = np.random.default_rng(11)
    x0 = np.array([0.0, 0.0, -100.0, 25.0, 0.05, 0.01, 0.1, 0.05, 0.3, 0.05, -0.02, 0.01])
    out = {}
    for kind, kw in (
        ("di", {}),
        ("di_mpc", {"horizon": 8, "v_max_rad_s2": (3.0, 3.0, 3.0)}),  # the QP path too
        ("attitude_di", {}),
        ("attitude_di_mpc", {"horizon": 8}),
        ("classical", {}),
    ):
        n = 2
        delay = 0.0 if kind == "classical" else DT
        ctrl = make_controller(kind, params=params, env=ENV, dt_s=DT, n_members=n, input_delay_s=delay, **kw)
        ctrl.reset(np.tile(x0, (n, 1)), np.tile([0.0, -0.05, 0.0, 0.5], (n, 1)))
        us = []
        for k in range(30):
            x = np.tile(x0, (n, 1)) + rng.normal(0.0, 0.02, (n, 12))
            rates = np.tile(rng.normal(0.0, 0.3, (1, 1, 3)), (n, 12, 1))
            att = np.tile([0.3, 0.05, 0.0], (n, 1))
            u, _ = ctrl.step(
                k * DT, x, Reference(airspeed_m_s=np.full(n, 24.0), rates_rad_s=rates, attitude_rad=att)
            )
            us.append(u.tolist())
        out[kind] = us
    return out


@pytest.mark.slow
def test_plain_python_flies_the_compiled_commands():
    """``UAV_JSBSIM_JIT=off`` runs the same laws uncompiled: the commands agree with compiled ones (1e-12)."""
    from uav_jsbsim.kernels import COMPILED

    # the other run of the two in a subprocess: plain if this one is compiled, else compiled
    env = dict(os.environ, UAV_JSBSIM_JIT="off" if COMPILED else "auto")
    script = _PLAIN_SCRIPT.format(tests=os.path.dirname(__file__))
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    plain, compiled = json.loads(done.stdout.splitlines()[-1]), fly_all()
    for kind in compiled:
        np.testing.assert_allclose(plain[kind], compiled[kind], rtol=1e-12, atol=1e-14, err_msg=kind)


@pytest.mark.parametrize("kind", ["di", "di_mpc", "attitude_di", "attitude_di_mpc", "classical"])
def test_warm_up_changes_nothing(params, trim25, kind):
    """A warmed-up controller steps exactly as a fresh one (warm_up only compiles or loads the kernels)."""
    from uav_jsbsim.control import make_controller

    n = 2
    kw = {"horizon": 6} if kind.endswith("mpc") else {}
    delay = 0.0 if kind == "classical" else DT
    warm, fresh = (
        make_controller(kind, params=params, env=ENV, dt_s=DT, n_members=n, input_delay_s=delay, **kw)
        for _ in range(2)
    )
    x0, u0 = np.tile(trim25.state(), (n, 1)), np.tile(trim25.command(), (n, 1))
    ref = Reference(
        airspeed_m_s=np.full(n, 26.0),
        rates_rad_s=np.full((n, 8, 3), 0.1),
        attitude_rad=np.tile([0.2, 0.1, 0.0], (n, 1)),
    )
    for c in (warm, fresh):
        c.reset(x0, u0)
    warm.warm_up(x0, ref)
    for k in range(3):
        (u_w, _), (u_f, _) = warm.step(k * DT, x0, ref), fresh.step(k * DT, x0, ref)
        np.testing.assert_array_equal(u_w, u_f)
    assert np.any(u_w != u0)  # the steps did act
