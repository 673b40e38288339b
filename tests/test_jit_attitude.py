"""The compiled attitude DI (uav_jsbsim.control._jit_attitude) against its numpy tick: the same bits.

Each comparison flies two controllers built alike, one on the compiled outer loop (``jit``
True, the default with numba) and one forced onto the numpy reference (``jit`` False; its
inner loop is the same), from the same state, and compares commands, diagnostics and
the controller's state after every tick.
"""

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import AttitudeDI, ClassicalAttitude, Reference, _jit_attitude
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import ALPHA, BETA, PHI, RATES, THETA, VT

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba kernels not in use (UAV_JSBSIM_JIT=off)")

ENV = Environment(h_ref_m=1000.0)
TOL = {"rtol": _jit.RTOL, "atol": 1e-15}


@pytest.fixture(scope="module")
def trim25(params):
    return trim(TwinBackend(1, env=ENV, params=params), 25.0)


def _pair(params, n, inner, *, fallback=False):
    fast = AttitudeDI(params=params, env=ENV, n_members=n, inner=inner)
    ref = AttitudeDI(params=params, env=ENV, n_members=n, inner=inner)
    assert fast.jit, "the compiled outer loop is not in use"
    ref.jit = False  # the numpy reference tick
    if not fallback:  # every tick must be the compiled one

        def no_numpy(*args):
            raise AssertionError("the compiled tick fell back to numpy")

        fast._step_numpy = no_numpy
    return fast, ref


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, what
    if a.dtype == bool or np.issubdtype(a.dtype, np.integer):
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        np.testing.assert_allclose(a, b, err_msg=what, **TOL)


def _step_both(fast, ref, t, x, r):
    uf, inf = fast.step(t, x, r)
    ur, inr = ref.step(t, x, r)
    _same(uf, ur, "command")
    _same(inf.rate_cmd_rad_s, inr.rate_cmd_rad_s, "rate_cmd_rad_s")
    for name in ("iterations", "status"):
        _same(getattr(inf, name), getattr(inr, name), name)
    assert inf.solve_time_s.shape == inr.solve_time_s.shape  # (a wall time with the MPC)
    assert list(inf.extra) == list(inr.extra)
    for key in inf.extra:
        _same(inf.extra[key], inr.extra[key], key)
    _same(fast._integral, ref._integral, "integral")
    _same(fast._rate_cmd, ref._rate_cmd, "rate command held")
    _same(fast.inner.last_command, ref.inner.last_command, "last command")
    _same(fast.inner.airspeed.integral_m, ref.inner.airspeed.integral_m, "airspeed integral")
    return uf, inf


def _random_states(trim25, n, rng):
    x = np.tile(trim25.state(), (n, 1))
    x[:, VT] += rng.uniform(-5.0, 8.0, n)
    x[:, ALPHA] += rng.uniform(-0.05, 0.08, n)
    x[:, BETA] += rng.uniform(-0.08, 0.08, n)
    x[:, PHI] = rng.uniform(-math.pi, math.pi, n)
    x[:, THETA] = rng.uniform(-0.4, 0.4, n)
    x[:, RATES] = rng.uniform(-0.6, 0.6, (n, 3))
    return x


def _attitudes(rng, n):
    return np.column_stack(
        [rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.1, 0.1, n)]
    )


def test_dependency_digest_is_current():
    # numba's cache watches only the file a kernel is defined in (see _jit_attitude.DEPENDENCIES)
    digest = hashlib.sha256()
    for dep in _jit_attitude.DEPENDENCIES:
        digest.update(Path(dep.__file__).read_bytes().replace(b"\r\n", b"\n"))
    want = digest.hexdigest()[:16]
    assert want == _jit_attitude.DEPENDENCY_SHA256, f"set _jit_attitude.DEPENDENCY_SHA256 = {want!r}"


@pytest.mark.parametrize("inner", ["di", "mpc"])
@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_random_ticks_compiled_equal_numpy(params, trim25, inner, n):
    """Single ticks from random states, references, integrators, held commands and last commands."""
    rng = np.random.default_rng(n + (100 if inner == "mpc" else 0))
    fast, ref = _pair(params, n, inner)
    u0 = np.tile(trim25.command(), (n, 1))
    for k in range(6):
        x = _random_states(trim25, n, rng)
        for c in (fast, ref):
            c.reset(x, u0)
        integral = rng.uniform(-0.3, 0.3, (n, 3))
        held = rng.uniform(-0.5, 0.5, (n, 3))
        u_last = u0 + np.column_stack([rng.uniform(-0.1, 0.1, (n, 3)), np.zeros(n)])
        for c in (fast, ref):
            c._integral, c._rate_cmd = integral.copy(), held.copy()
            c.inner._u_prev = u_last.copy()
        r = Reference(airspeed_m_s=rng.uniform(20.0, 30.0, n), attitude_rad=_attitudes(rng, n))
        _step_both(fast, ref, 0.005 * k, x, r)


@pytest.mark.parametrize("inner", ["di", "mpc"])
@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_closed_loop_compiled_equal_numpy(params, trim25, inner, n):
    """Closed loops on the twin with large steps (clipped rate commands, frozen integrators)."""
    n_steps = 120 if n < 64 else 40
    rng = np.random.default_rng(7 * n)
    fast, ref = _pair(params, n, inner)
    backend = TwinBackend(n, env=ENV, params=params)
    x0, u0 = np.tile(trim25.state(), (n, 1)), np.tile(trim25.command(), (n, 1))
    x = backend.reset(x0, u0).copy()
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    att = _attitudes(rng, n)
    att[0] = [1.2, 0.25, 0.05]  # far from trim: clipped
    clipped = 0
    for k in range(n_steps):
        r = Reference(airspeed_m_s=25.0, attitude_rad=att)
        u, info = _step_both(fast, ref, 0.005 * k, x, r)
        clipped += int((np.abs(info.rate_cmd_rad_s) == fast.rate_cmd_max_rad_s).any())
        x = backend.step(u).copy()
    assert clipped > 0  # the anti-windup branch was flown


@pytest.mark.parametrize("inner", ["di", "mpc"])
def test_bank_wrap_and_singular_members(params, trim25, inner):
    """Bank errors across +-pi, bank near 90 deg (det M near 0) and theta near 90 deg (held commands)."""
    n = 8
    fast, ref = _pair(params, n, inner)
    x = np.tile(trim25.state(), (n, 1))
    x[:, ALPHA] = [0.0, 1e-4, 0.05, 0.05, 0.02, 0.02, 0.05, 0.05]
    x[:, PHI] = [math.pi - 1e-3, -math.pi + 1e-3, math.pi / 2, math.pi / 2 - 2e-5, 0.3, -0.2, 3.1, -3.1]
    x[:, THETA] = [0.1, -0.1, 0.0, 1e-3, math.pi / 2 - 1e-4, -math.pi / 2 + 5e-4, 0.2, -0.2]
    x[:, RATES] = 0.1
    u0 = np.tile(trim25.command(), (n, 1))
    fast.reset(x, u0)
    ref.reset(x, u0)
    held = np.arange(24.0).reshape(n, 3) / 100.0
    for c in (fast, ref):
        c._rate_cmd = held.copy()
    att = np.array([[-math.pi + 1e-3, 0.1, 0.0], [math.pi, -0.1, 0.0], [1.5, 0.0, 0.0], [1.5, 0.0, 0.0],
                    [0.3, 1.5, 0.0], [-0.2, -1.5, 0.0], [-3.1, 0.2, 0.0], [3.1, -0.2, 0.0]])  # fmt: skip
    _, singular = ref.rate_command(x, np.zeros((n, 3)))
    assert singular[[2, 3, 4, 5]].all() and not singular[[0, 1, 6, 7]].any()
    _step_both(fast, ref, 0.0, x, Reference(airspeed_m_s=25.0, attitude_rad=att))
    np.testing.assert_array_equal(fast._rate_cmd[2:6], np.clip(held[2:6], -1.0, 1.0))


def test_nan_state_falls_back_to_numpy(params, trim25):
    """A NaN state leaves the solve to numpy: the tick is numpy's (or raises numpy's error)."""
    n = 2
    fast, ref = _pair(params, n, "di", fallback=True)
    x = np.tile(trim25.state(), (n, 1))
    u0 = np.tile(trim25.command(), (n, 1))
    fast.reset(x, u0)
    ref.reset(x, u0)
    x[1, VT] = np.nan
    r = Reference(airspeed_m_s=25.0, attitude_rad=np.tile([0.2, 0.1, 0.0], (n, 1)))
    try:
        expected = ref.step(0.0, x, r)
    except Exception as exc:  # whatever numpy raises, the compiled path raises too
        with pytest.raises(type(exc)):
            fast.step(0.0, x, r)
        return
    got = fast.step(0.0, x, r)
    np.testing.assert_array_equal(got[0], expected[0])


def test_comparison_can_fail(params, trim25):
    """A mutated compiled controller (K_phi off by 1e-9) is caught by the comparison."""
    fast, ref = _pair(params, 1, "di")
    x0, u0 = trim25.state()[None, :], trim25.command()[None, :]
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    fast._jit_cfg[_jit_attitude.CFG_K] *= 1.0 + 1e-9
    with pytest.raises(AssertionError):
        _step_both(fast, ref, 0.0, x0, Reference(airspeed_m_s=25.0, attitude_rad=[[0.2, 0.1, 0.0]]))


def test_warm_up_changes_no_state(params, trim25):
    fast, ref = _pair(params, 2, "di")
    x0, u0 = np.tile(trim25.state(), (2, 1)), np.tile(trim25.command(), (2, 1))
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    r = Reference(airspeed_m_s=25.0, attitude_rad=np.tile([0.2, 0.1, 0.0], (2, 1)))
    fast.warm_up(x0, r)
    for _ in range(3):
        _step_both(fast, ref, 0.0, x0, r)


# --- the classical autopilot ----------------------------------------------------------------------


def _classical_pair(params, n):
    fast = ClassicalAttitude(params=params, n_members=n)
    ref = ClassicalAttitude(params=params, n_members=n)
    assert fast.jit, "the compiled classical tick is not in use"
    ref.jit = False
    return fast, ref


def _classical_both(fast, ref, t, x, r):
    uf, inf = fast.step(t, x, r)
    ur, inr = ref.step(t, x, r)
    _same(uf, ur, "command")
    for name in ("solve_time_s", "iterations", "status"):
        _same(getattr(inf, name), getattr(inr, name), name)
    assert inf.rate_cmd_rad_s is None and inr.rate_cmd_rad_s is None
    assert list(inf.extra) == list(inr.extra)
    for key in inf.extra:
        _same(inf.extra[key], inr.extra[key], key)
    _same(fast._integral, ref._integral, "integral")
    _same(fast.airspeed.integral_m, ref.airspeed.integral_m, "airspeed integral")
    return uf


@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_classical_random_ticks_compiled_equal_numpy(params, trim25, n):
    """Random states, references and integrators (saturated surfaces and throttle, wraps, NaN rows)."""
    rng = np.random.default_rng(300 + n)
    fast, ref = _classical_pair(params, n)
    u0 = np.tile(trim25.command(), (n, 1))
    for k in range(6):
        x = _random_states(trim25, n, rng)
        if k == 5 and n > 1:
            x[1, VT] = np.nan  # a NaN row stays NaN in both (numpy allows it)
        for c in (fast, ref):
            c.reset(x, u0)
        integral = rng.uniform(-0.5, 0.5, (n, 3)) * (k + 1)
        air = rng.uniform(-5.0, 5.0, n)
        for c in (fast, ref):
            c._integral = integral.copy()
            c.airspeed.kernel_commit(air.copy())
        r = Reference(airspeed_m_s=rng.uniform(10.0, 40.0, n), attitude_rad=_attitudes(rng, n))
        u = _classical_both(fast, ref, 0.005 * k, x, r)
    assert (np.abs(u[:, :3]) == np.abs(fast._hi)).any() or n < 8  # saturated surfaces were met


@pytest.mark.parametrize("n", [1, 8])
def test_classical_closed_loop_compiled_equal_numpy(params, trim25, n):
    rng = np.random.default_rng(400 + n)
    fast, ref = _classical_pair(params, n)
    backend = TwinBackend(n, env=ENV, params=params)
    x0, u0 = np.tile(trim25.state(), (n, 1)), np.tile(trim25.command(), (n, 1))
    att = _attitudes(rng, n)
    att[0] = [math.pi - 0.05, 0.2, 0.0]  # the bank error wraps as the aircraft rolls
    x0[0, PHI] = -math.pi + 0.05
    x = backend.reset(x0, u0).copy()
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    fast.warm_up(x, Reference(airspeed_m_s=25.0, attitude_rad=att))
    for k in range(150):
        u = _classical_both(fast, ref, 0.005 * k, x, Reference(airspeed_m_s=25.0, attitude_rad=att))
        x = backend.step(u).copy()


def test_classical_comparison_can_fail(params, trim25):
    fast, ref = _classical_pair(params, 1)
    x0, u0 = trim25.state()[None, :], trim25.command()[None, :]
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    fast._jit_cfg[_jit_attitude.CCFG_KYD] *= 1.0 + 1e-9
    x0 = x0.copy()
    x0[0, RATES] = 0.3
    with pytest.raises(AssertionError):
        _classical_both(fast, ref, 0.0, x0, Reference(airspeed_m_s=25.0, attitude_rad=[[0.2, 0.1, 0.0]]))
