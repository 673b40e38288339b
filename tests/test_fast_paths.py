"""The per-tick fast paths give the bits of the vectorised paths and of the pre-change code.

A few members run member by member on Python floats (twin rows, onboard model,
airspeed loop, DI and DI + MPC ticks, tick bookkeeping), many on (N,) arrays.
The float paths perform the same floating-point operations in the same order
and leave the transcendentals, the MPC's matrix product and the 3x3 solves to
the same numpy calls, so these tests demand exact equality, for N = 1, 2, 8, 64
(each path forced, whatever N would choose). The references below are the
pre-change implementations, rewritten here from the array-row functions of the
twin (which the change did not touch) and plain numpy.
"""

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.control.airspeed import AirspeedPI
from uav_jsbsim.control.base import (
    STATUS_CLOSED_FORM,
    STATUS_FALLBACK,
    STATUS_NONE,
    STATUS_SOLVED,
    Reference,
    StepInfo,
)
from uav_jsbsim.control.di import RateDI
from uav_jsbsim.control.mpc import RateMPC
from uav_jsbsim.control.onboard import OnboardModel, solve_batched
from uav_jsbsim.model import twin
from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.sim.loop import TickStats
from uav_jsbsim.state import RATES, VT, Z

NS = [1, 2, 8, 64]
DT_S = 0.005


def _states(n, rng, rate_scale=1.0):
    x = np.zeros((n, 12))
    x[:, :2] = rng.uniform(-2000, 2000, (n, 2))
    x[:, Z] = rng.uniform(-400, 100, n)
    x[:, VT] = rng.uniform(15, 38, n)
    x[:, 4] = rng.uniform(-0.2, 0.5, n)  # alpha, into the stall blend
    x[:, 5] = rng.uniform(-0.2, 0.2, n)
    x[:, 6] = rng.uniform(-1.0, 1.0, n)
    x[:, 7] = rng.uniform(-0.5, 0.5, n)
    x[:, 8] = rng.uniform(-3.1, 3.1, n)
    x[:, RATES] = rng.uniform(-1, 1, (n, 3)) * rate_scale
    return x


def _commands(n, rng):
    return np.column_stack([rng.uniform(-0.6, 0.6, (n, 3)), rng.uniform(-0.2, 1.2, n)])  # some beyond limits


# --- references: the pre-change array code -------------------------------------------


def _ref_derivatives(params, env, x, u):
    k = twin._flavours(params)[0]
    ut = np.minimum(np.maximum(u.T, k.u_lo_rows), k.u_hi_rows)
    return twin._derivatives(k, x.T.copy(), ut, env, None).T.copy()


def _ref_basis(params, x, throttle, rho):
    k, xt, n = twin._flavours(params)[0], x.T.copy(), x.shape[0]
    _, qs_b, qs_c, _, _, _, torque, roll0, pitch0, yaw0 = twin._moment_parts(k, xt, rho, throttle)
    rows = twin._rate_dynamics(
        k, xt[9], xt[10], xt[11], qs_b * (roll0 + k.roll_cases) - torque, qs_c * (pitch0 + k.pitch_cases),
        qs_b * (yaw0 + k.yaw_cases),
    )  # fmt: skip
    w = np.empty((3, 4, n))
    w[0], w[1], w[2] = (a.reshape(4, n) for a in rows)
    return w.transpose(1, 2, 0)


def _ref_invert(params, env, x, v, throttle):
    rho = env.atmosphere.density_kg_m3(env.altitude_m(x[:, Z]))
    w4 = _ref_basis(params, x, throttle, rho)
    f, g = w4[0], (w4[1:] - w4[0]).transpose(1, 2, 0)
    delta = np.linalg.solve(g, (v - f)[:, :, None])[:, :, 0]
    lo, hi = params.limit_arrays()
    clipped = np.clip(delta, np.asarray(lo, float)[:3], np.asarray(hi, float)[:3])
    return clipped, clipped != delta


class _RefAirspeed:
    """The pre-change AirspeedPI.step."""

    def __init__(self, pi: AirspeedPI, trim):
        self.pi, self.trim, self.integral = pi, np.array(trim, float), np.zeros(len(trim))

    def step(self, vt, ref):
        pi = self.pi
        err = np.broadcast_to(np.asarray(ref, dtype=float), vt.shape) - vt
        integral = self.integral + err * pi.dt_s
        raw = self.trim + pi.kp_s_m * err + pi.ki_1_m * integral
        out = np.clip(raw, pi.throttle_min, pi.throttle_max)
        wind_up = ((raw > pi.throttle_max) & (err > 0.0)) | ((raw < pi.throttle_min) & (err < 0.0))
        self.integral = np.where(wind_up, self.integral, integral)
        return out


# --- the twin's rows ------------------------------------------------------------------


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("env", [Environment(), Environment(h_ref_m=300.0, temperature_offset_K=-20.0)])
def test_float_rows_equal_array_rows(params, env, n):
    rng = np.random.default_rng(n)
    k = twin.float_constants(params)
    for _ in range(5):
        x, u = _states(n, rng), _commands(n, rng)
        ref = _ref_derivatives(params, env, x, u)
        fast = np.array(twin.derivatives_floats(k, x.tolist(), u.tolist(), env))
        np.testing.assert_array_equal(fast, ref)
        np.testing.assert_array_equal(twin.derivatives(x, u, params, env), ref)  # whichever path N picks
        thr = u[:, 3].clip(0, 1)
        rho = env.atmosphere.density_kg_m3(env.altitude_m(x[:, Z]))
        basis = np.array(
            [twin.basis_floats(k, xi, t, r) for xi, t, r in zip(x.tolist(), thr, rho, strict=True)]
        )
        np.testing.assert_array_equal(basis.transpose(1, 0, 2), _ref_basis(params, x, thr, rho))
        np.testing.assert_array_equal(
            twin.angular_acceleration_basis(x, thr, params, rho), _ref_basis(params, x, thr, rho)
        )


def test_float_rows_in_moving_air_equal_array_rows(params):
    from uav_jsbsim.model.environment import AirSample

    rng = np.random.default_rng(7)
    env = Environment()
    reps = twin.MAX_MEMBERS_FLOAT_ROWS + 1  # the same members repeated: enough rows for the array path
    for n in (1, 2, 8):
        x, u = _states(n, rng), _commands(n, rng)
        for rate in (None, rng.normal(0, 0.5, (n, 3))):
            air = AirSample(rng.normal(0, 5, (n, 3)), rng.normal(0, 0.1, (n, 3)), rate)
            fast = twin.derivatives(x, u, params, env, air=air)  # n <= threshold: floats
            tile = lambda a: None if a is None else np.tile(a, (reps, 1))  # noqa: E731
            air_big = AirSample(tile(air.wind_ned_m_s), tile(air.turbulence_pqr_rad_s), tile(rate))
            slow = twin.derivatives(tile(x), tile(u), params, env, air=air_big)[:n]
            np.testing.assert_array_equal(fast, slow)


def test_density_floats_equal_the_array_path():
    atm = StandardAtmosphere(12.0)
    rng = np.random.default_rng(3)
    for h in (
        rng.uniform(-500, 3000, 1), rng.uniform(-500, 3000, 2), rng.uniform(0, 30000, 8),  # 1 or more layers
        np.array([10990.0, 11010.0]), np.array([1000.0, np.nan]), np.array([15000.0, 16000.0]),
    ):  # fmt: skip
        fast = atm.density_floats(h.tolist())
        np.testing.assert_array_equal(fast, atm.density_kg_m3(h))


# --- onboard model, airspeed loop ---------------------------------------------------------


@pytest.mark.parametrize("n", NS)
def test_onboard_float_methods_equal_reference(params, n):
    env = Environment()
    model = OnboardModel(params, env)
    rng = np.random.default_rng(10 + n)
    saturated = []
    for _ in range(8):
        x, u = _states(n, rng), _commands(n, rng)
        xp = x + DT_S * _ref_derivatives(params, env, x, u)
        fast_xp = np.array(model.predict_floats(x.tolist(), u.tolist(), DT_S))
        np.testing.assert_array_equal(fast_xp, xp)
        np.testing.assert_array_equal(model.predict(x, u, DT_S), xp)
        v, thr = rng.normal(0, 20, (n, 3)), rng.uniform(0, 1, n)
        delta, sat = _ref_invert(params, env, xp, v, thr)
        fd, fs = model.invert_floats(xp.tolist(), v.tolist(), thr.tolist())
        np.testing.assert_array_equal(np.array(fd), delta)
        np.testing.assert_array_equal(fs, sat)
        ad, asat = model.invert(xp, v, thr)
        np.testing.assert_array_equal(ad, delta)
        np.testing.assert_array_equal(asat, sat)
        saturated.append(sat)
    assert np.any(saturated) and not np.all(saturated)  # the clipping was exercised both ways


def test_solve_batched_is_numpys_solve():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(9, 3, 3)), rng.normal(size=(9, 3, 1))
    np.testing.assert_array_equal(solve_batched(a, b), np.linalg.solve(a, b))
    a[4] = 0.0
    with pytest.raises(np.linalg.LinAlgError):
        solve_batched(a, b)


@pytest.mark.parametrize("n", NS)
def test_airspeed_floats_equal_reference(n):
    rng = np.random.default_rng(n)
    trim = rng.uniform(0.2, 0.8, n)
    pi = AirspeedPI(dt_s=DT_S, n_members=n, kp_s_m=0.3, ki_1_m=0.5)
    pi.reset(trim)
    ref = _RefAirspeed(pi, trim)
    for k in range(60):
        vt, vref = rng.uniform(15, 35, n), rng.uniform(15, 35, n)
        expected = ref.step(vt, vref)
        got = pi.step_floats(vt.tolist(), vref.tolist()) if k % 3 else pi.step(vt, vref)  # both kinds mixed
        np.testing.assert_array_equal(np.asarray(got), expected)
        np.testing.assert_array_equal(pi.integral_m, ref.integral)
    assert (expected == 1.0).any() or (expected == 0.0).any()  # saturation and anti-windup ran


# --- the controller ticks -----------------------------------------------------------------


def _tick_inputs(n, rng, k, preview):
    x = _states(n, rng, rate_scale=0.3)
    rates = rng.uniform(-0.3, 0.3, (n, preview, 3))
    return x, Reference(airspeed_m_s=rng.uniform(20, 30, n), rates_rad_s=rates)


@pytest.mark.parametrize("n", NS)
def test_mpc_tick_floats_equal_arrays_and_reference(params, n):
    env = Environment()
    rng = np.random.default_rng(100 + n)
    kw = dict(params=params, env=env, n_members=n, dt_s=DT_S, horizon=10, input_delay_s=DT_S)
    fast, arrays = RateMPC(**kw, path="floats"), RateMPC(**kw, path="arrays")
    assert fast.floats and not arrays.floats
    # "auto": the compiled tick when numba is there (tests/test_jit_control.py), else floats up to 8 members
    assert RateMPC(**kw).path == ("jit" if _jit.ENABLED else "floats" if n <= 8 else "arrays")
    x0, u0 = _states(n, rng), np.tile([0.0, -0.05, 0.0, 0.5], (n, 1))
    for c in (fast, arrays):
        c.reset(x0, u0)
    air_ref, u_prev, v_prev = _RefAirspeed(fast.airspeed, u0[:, 3]), u0.copy(), np.zeros((n, 3))
    closed_form_ticks = 0
    for k in range(25):
        x, ref = _tick_inputs(n, rng, k, preview=1 if k % 2 else 12)
        (uf, inf_), (ua, ina) = fast.step(0.0, x, ref), arrays.step(0.0, x, ref)
        np.testing.assert_array_equal(uf, ua)
        for key in ("v_rad_s2", "di_saturated", "mpc_axis_status"):
            np.testing.assert_array_equal(inf_.extra[key], ina.extra[key])
        np.testing.assert_array_equal(inf_.status, ina.status)
        np.testing.assert_array_equal(inf_.rate_cmd_rad_s, ina.rate_cmd_rad_s)
        # The pre-change tick: airspeed PI, Euler prediction, closed-form plan, inversion.
        thr = air_ref.step(x[:, VT], ref.airspeed_m_s)
        xp = x + DT_S * _ref_derivatives(params, env, x, u_prev)
        horizon = fast.horizon_reference(ref)
        v = fast.core.unconstrained(xp[:, RATES], horizon, v_prev)
        rates = xp[:, RATES][:, :, None] + DT_S * np.cumsum(v, axis=2)
        core = fast.core
        violated = (np.abs(v) > core.v_max[None, :, None]).any(axis=2) | (
            np.abs(rates) > core.rate_max[None, :, None]
        ).any(axis=2)
        status = np.where(violated, STATUS_SOLVED, STATUS_CLOSED_FORM)
        solved = np.where((status == STATUS_SOLVED).any(1), STATUS_SOLVED, STATUS_CLOSED_FORM)
        member = np.where((status == STATUS_FALLBACK).any(1), STATUS_FALLBACK, solved)
        if not violated.any():
            closed_form_ticks += 1
            np.testing.assert_array_equal(inf_.extra["mpc_axis_status"], status)
            np.testing.assert_array_equal(inf_.status, member)
            v0 = v[:, :, 0]
            delta, sat = _ref_invert(params, env, xp, v0, thr)
            np.testing.assert_array_equal(uf[:, :3], delta)
            np.testing.assert_array_equal(uf[:, 3], thr)
            np.testing.assert_array_equal(inf_.extra["di_saturated"], sat)
        u_prev, v_prev = uf.copy(), inf_.extra["v_rad_s2"].copy()
    assert closed_form_ticks >= 5 if n <= 8 else True  # the reference comparison really ran


@pytest.mark.parametrize("n", NS)
def test_di_tick_floats_equal_arrays_and_reference(params, n):
    env = Environment()
    rng = np.random.default_rng(200 + n)
    kw = dict(
        params=params, env=env, n_members=n, dt_s=DT_S, input_delay_s=DT_S, k_rate_1_s=(20.0, 15.0, 10.0)
    )
    fast, arrays = RateDI(**kw, path="floats"), RateDI(**kw, path="arrays")
    x0, u0 = _states(n, rng), np.tile([0.0, -0.05, 0.0, 0.5], (n, 1))
    for c in (fast, arrays):
        c.reset(x0, u0)
    air_ref, u_prev = _RefAirspeed(fast.airspeed, u0[:, 3]), u0.copy()
    for k in range(25):
        x, ref = _tick_inputs(n, rng, k, preview=1)
        (uf, inf_), (ua, _) = fast.step(0.0, x, ref), arrays.step(0.0, x, ref)
        np.testing.assert_array_equal(uf, ua)
        thr = air_ref.step(x[:, VT], ref.airspeed_m_s)
        xp = x + DT_S * _ref_derivatives(params, env, x, u_prev)
        v = fast.k_rate_1_s * (ref.rates_rad_s[:, 0, :] - xp[:, RATES])
        delta, sat = _ref_invert(params, env, xp, v, thr)
        np.testing.assert_array_equal(uf[:, :3], delta)
        np.testing.assert_array_equal(uf[:, 3], thr)
        np.testing.assert_array_equal(inf_.extra["v_rad_s2"], v)
        np.testing.assert_array_equal(inf_.extra["di_saturated"], sat)
        u_prev = uf.copy()


def test_path_option_is_validated(params):
    with pytest.raises(ValueError, match="path must be one of"):
        RateDI(params=params, path="fast")
    per_member = params.replace(mass_kg=np.array([13.0, 14.0]))
    with pytest.raises(ValueError, match="per-member"):
        RateMPC(params=per_member, n_members=2, path="floats")
    assert not RateMPC(params=per_member, n_members=2).floats  # auto falls back to arrays


# --- tick bookkeeping -------------------------------------------------------------------


def test_tick_stats_few_members_equal_many():
    rng = np.random.default_rng(5)
    few, many = TickStats(), TickStats()
    for _ in range(200):
        status = rng.choice([STATUS_NONE, STATUS_CLOSED_FORM, STATUS_SOLVED, STATUS_FALLBACK], size=3)
        if rng.random() < 0.2:
            status[:] = STATUS_NONE
        # solve times on a binary grid: their sums are exact in any order
        info = StepInfo(rng.integers(1, 2**12, 3) * 2.0**-24, rng.integers(0, 50, 3), status)
        big = StepInfo(np.tile(info.solve_time_s, 4), np.tile(info.iterations, 4), np.tile(status, 4))
        n_few, n_many = few.add(info), many.add(big)
        assert n_few == int((status == STATUS_FALLBACK).sum()) and n_many == 4 * n_few
    a, b = few.as_dict(), many.as_dict()
    assert a["solve_time_s"] == b["solve_time_s"] and a["iterations"] == b["iterations"]
    assert {k: 4 * v for k, v in a["status_counts"].items()} == b["status_counts"]
    np.testing.assert_array_equal(4 * few.solve_time_hist, many.solve_time_hist)


# --- uav_jsbsim._fastnp: the cheaper spellings of np.clip and np.linalg.norm(axis=) ---------------


@pytest.mark.parametrize("shape", [(1,), (2,), (2, 3), (8, 3), (64, 3), (5, 4, 3), (10000, 3)])
def test_fastnp_clip_and_norm_rows_give_numpys_bits(shape):
    from uav_jsbsim._fastnp import clip, norm_rows

    rng = np.random.default_rng(sum(shape))
    a = rng.normal(size=shape) * 100.0
    flat = a.reshape(-1)
    flat[:: max(1, flat.size // 5)] = np.nan  # NaN propagates through both
    flat[1 :: max(2, flat.size // 3)] = -0.0  # the sign of zero is kept (a later atan2 would see it)
    lo, hi = -50.0, 50.0
    for got, want in (
        (clip(a, lo, hi), np.clip(a, lo, hi)),
        (clip(a, 0.0, 1.0), np.clip(a, 0.0, 1.0)),
        (clip(a, hi, lo), np.clip(a, hi, lo)),  # crossed bounds: numpy gives the upper one
        (clip(a, -np.abs(a), np.abs(a) * 0.5), np.clip(a, -np.abs(a), np.abs(a) * 0.5)),  # array bounds
    ):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))
    ints = np.arange(12).reshape(-1)
    np.testing.assert_array_equal(clip(ints, 2, 7), np.clip(ints, 2, 7))
    assert clip(ints, 2, 7).dtype == np.clip(ints, 2, 7).dtype
    if a.ndim >= 2:
        for axis in range(a.ndim):
            got, want = norm_rows(a, axis=axis), np.linalg.norm(a, axis=axis)
            assert np.array_equal(got, want, equal_nan=True)
