"""The compiled DI and DI + MPC ticks (``path="jit"``) give the float and array paths' results.

Pieces first (the onboard model's derivative, density and angular-acceleration basis,
the OpenBLAS-rounded 3x3 solve and MPC product), then whole controller ticks of
:class:`RateDI` and :class:`RateMPC` run side by side on the three paths with the same
inputs: with and without the latency prediction, integral action, saturated surfaces,
states into the stall blend, plans that need the QP, per-member parameters, NaN members,
N = 1, 2, 8, 64. Floats are compared to :data:`uav_jsbsim._jit.RTOL` (on this project's
machine they are bit-identical; another BLAS or CPU may round the solve and the product
differently in the last bit), codes and flags exactly.
"""

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.control import _jit_control as jc
from uav_jsbsim.control.base import STATUS_CLOSED_FORM, STATUS_FALLBACK, STATUS_SOLVED, Reference
from uav_jsbsim.control.di import AttitudeDI, RateDI
from uav_jsbsim.control.mpc import RateMPC
from uav_jsbsim.control.onboard import solve_batched
from uav_jsbsim.model import _jit_twin as jt
from uav_jsbsim.model import twin
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import RATES, VT, Z

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba is not available (or UAV_JSBSIM_JIT=off)")

NS = [1, 2, 8, 64]
DT_S = 0.005
ENVS = [Environment(), Environment(h_ref_m=300.0, temperature_offset_K=-20.0)]


def close(fast, ref):
    np.testing.assert_allclose(fast, ref, rtol=_jit.RTOL, atol=1e-15)


def _states(n, rng, rate_scale=1.0, stall=False):
    x = np.zeros((n, 12))
    x[:, :2] = rng.uniform(-2000, 2000, (n, 2))
    x[:, Z] = rng.uniform(-400, 100, n)
    x[:, VT] = rng.uniform(15, 38, n)
    x[:, 4] = rng.uniform(-0.2, 0.8 if stall else 0.5, n)  # alpha, into (and past) the stall blend
    x[:, 5] = rng.uniform(-0.2, 0.2, n)
    x[:, 6] = rng.uniform(-1.0, 1.0, n)
    x[:, 7] = rng.uniform(-0.5, 0.5, n)
    x[:, 8] = rng.uniform(-3.1, 3.1, n)
    x[:, RATES] = rng.uniform(-1, 1, (n, 3)) * rate_scale
    return x


def _commands(n, rng):
    return np.column_stack([rng.uniform(-0.6, 0.6, (n, 3)), rng.uniform(-0.2, 1.2, n)])  # some beyond limits


def test_the_tick_kernels_know_the_twin_rows_they_compile_in():
    # numba's cache would keep kernels compiled with an older _jit_twin.py (see TWIN_SOURCE_SHA256)
    digest = hashlib.sha256(Path(jt.__file__).read_bytes().replace(b"\r\n", b"\n")).hexdigest()[:16]
    assert digest == jc.TWIN_SOURCE_SHA256, f"update _jit_control.TWIN_SOURCE_SHA256 to {digest!r}"


# --- the onboard model's pieces -------------------------------------------------------------


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("env", ENVS)
def test_derivatives_density_basis_equal_the_twin(params, env, n):
    rng = np.random.default_rng(n)
    k, rows = twin.float_constants(params), jt.constants_rows(params, n)
    e, layers = jt.environment_row(env), jt.layer_table(env.atmosphere)
    for _ in range(6):
        x, u = _states(n, rng, stall=True), _commands(n, rng)
        if n == 64:
            x[:32, Z] = rng.uniform(-30000, 2000, 32)  # several atmosphere layers
        out = np.empty((n, 12))
        jt.derivatives_rows(rows, x, u, e, layers, out)
        close(out, np.array(twin.derivatives_floats(k, x.tolist(), u.tolist(), env)))
        close(out, twin.derivatives(x, u, params, env))
        h = env.altitude_m(x[:, Z])
        rho = env.atmosphere.density_kg_m3(h)
        close([jt.density(hi, layers) for hi in h], rho)
        thr = u[:, 3].clip(0, 1)
        basis = np.empty((n, 4, 3))
        jt.basis_rows(rows, x, thr, rho, basis)
        close(basis.transpose(1, 0, 2), twin.angular_acceleration_basis(x, thr, params, rho))


def test_density_beyond_the_table_and_nan():
    atm = Environment(temperature_offset_K=12.0).atmosphere
    layers = jt.layer_table(atm)
    h = np.array([-5000.0, -0.0, 10999.0, 11000.0, 20000.0, 51000.0, 84851.0, 86000.0, 90000.0])
    close([jt.density(v, layers) for v in h], atm.density_kg_m3(h))
    assert np.isnan(jt.density(np.nan, layers))


def test_per_member_parameter_rows(params):
    mass = np.array([11.0, 13.0, 9.5])
    per = params.replace(mass_kg=mass, Cm_alpha=np.array([-0.3, -0.4, -0.5]))
    rows = jt.constants_rows(per, 3)
    np.testing.assert_array_equal(rows[:, jt.MASS], mass)
    assert jt.constants_rows(per, 4) is None  # (3,) parameters do not fit 4 members
    x, u = _states(3, np.random.default_rng(1)), _commands(3, np.random.default_rng(2))
    out = np.empty((3, 12))
    jt.derivatives_rows(
        rows, x, u, jt.environment_row(Environment()), jt.layer_table(Environment().atmosphere), out
    )
    close(out, twin.derivatives(x, u, per, Environment()))


# --- the 3x3 solve and the MPC product: OpenBLAS's rounding -------------------------------------


def test_solve_equals_numpys_lapack_solve():
    rng = np.random.default_rng(0)
    n = 4000
    g = rng.normal(size=(n, 3, 3)) * 10.0 ** rng.uniform(-3, 3, (n, 3, 3))
    g[:1000] = np.diag([120.0, -25.0, -15.0]) + rng.normal(0, 3, (1000, 3, 3))  # DI-like G
    g[1000:1500, 1, [0, 2]] = 0.0  # the exact zeros of G (the elevator moves only q)
    g[1500:2000] = g[1500:2000][:, [2, 0, 1]]  # every pivot order
    rhs = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-2, 2, (n, 3))
    out = np.empty((n, 3))
    assert jc.solve_rows(g, rhs, out)
    close(out, solve_batched(g, rhs[:, :, None])[:, :, 0])


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((3, 3)),
        np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]]),  # singular, zero second pivot
        np.array([[np.nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        np.array([[np.inf, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        np.diag([1e-310, 1.0, 1.0]),  # subnormal pivot: getf2 skips the scaling, numpy decides
    ],
)
def test_solve_leaves_what_it_cannot_reproduce_to_numpy(bad):
    out = np.empty(3)
    assert not jc.solve3(bad, np.ones(3), out)
    assert jc.solve3(np.eye(3), np.ones(3), out)
    rhs = np.array([1.0, np.nan, 0.0])
    assert not jc.solve3(np.eye(3), rhs, out)


@pytest.mark.parametrize("n_members", [1, 2, 3, 4, 5, 7, 8, 9, 64])
@pytest.mark.parametrize("horizon", [1, 2, 3, 5, 9, 10, 17, 20])
def test_closed_form_product_equals_numpys_matmul(n_members, horizon):
    rng = np.random.default_rng(100 * n_members + horizon)
    gain = rng.normal(size=(3, horizon, horizon))
    for _ in range(3):
        err = rng.normal(size=(n_members, 3, horizon))
        out = np.empty((n_members, 3, horizon))
        jc.closed_form_rows(gain, err, out)
        close(out, np.matmul(gain, err.transpose(1, 2, 0)).transpose(2, 0, 1))


def test_product_sizes_that_stay_with_numpy(params):
    assert jc.mpc_supported(1, 256) and jc.mpc_supported(64, 64) and jc.mpc_supported(2, 256)
    assert not jc.mpc_supported(1, 257)  # beyond one K block
    assert not jc.mpc_supported(64, 65)  # OpenBLAS would use threads
    assert RateMPC(params=params, n_members=64, horizon=65).path == "arrays"
    with pytest.raises(ValueError, match="path 'jit'"):
        RateMPC(params=params, n_members=64, horizon=65, path="jit")


def test_jit_path_needs_the_stock_environment(params):
    @dataclasses.dataclass(frozen=True)
    class Other(Environment):
        pass

    assert RateDI(params=params).path == "jit"
    assert RateDI(params=params, env=Other()).path == "floats"
    with pytest.raises(ValueError, match="path 'jit'"):
        RateDI(params=params, env=Other(), path="jit")


# --- whole ticks on the three paths -------------------------------------------------------------


def _compare_ticks(make, n, rng, *, steps, preview, rate_ref, floats=True, stall=False, nan_member=False):
    """Step the paths side by side; return (saturated flags, MPC axis status) seen."""
    paths = ["jit", "arrays"] + (["floats"] if floats else [])
    cs = {p: make(p) for p in paths}
    assert cs["jit"].path == "jit"
    x0, u0 = _states(n, rng), np.tile([0.0, -0.05, 0.0, 0.5], (n, 1))
    for c in cs.values():
        c.reset(x0, u0)
    sats, statuses = [], []
    for k in range(steps):
        x = _states(n, rng, rate_scale=0.3, stall=stall)
        if nan_member:
            x[n // 2, 3 + k % 9] = np.nan
        rates = rng.uniform(-rate_ref, rate_ref, (n, preview if k % 3 else 1, 3))
        ref = Reference(airspeed_m_s=rng.uniform(20, 30, n), rates_rad_s=rates)
        outs = {p: c.step(0.0, x, ref) for p, c in cs.items()}
        uj, ij = outs["jit"]
        for p in paths[1:]:
            u, info = outs[p]
            close(uj, u)
            assert set(ij.extra) == set(info.extra)
            for key, value in info.extra.items():
                got = ij.extra[key]
                assert got.shape == value.shape and got.dtype == value.dtype, key
                if value.dtype == bool or value.dtype.kind == "i":
                    np.testing.assert_array_equal(got, value)
                else:
                    close(got, value)
            np.testing.assert_array_equal(ij.status, info.status)
            np.testing.assert_array_equal(ij.iterations, info.iterations)
            assert ij.status.dtype == info.status.dtype and ij.iterations.dtype == info.iterations.dtype
            close(ij.rate_cmd_rad_s, info.rate_cmd_rad_s)
            cj, c = cs["jit"], cs[p]
            close(cj.last_command, c.last_command)
            close(cj.airspeed.integral_m, c.airspeed.integral_m)
            if isinstance(c, RateMPC):
                close(cj.rate_integral_rad, c.rate_integral_rad)
                close(cj._v_prev, c._v_prev)
                sj, s = cj.last_solution, c.last_solution
                close(sj.v_rad_s2, s.v_rad_s2)
                close(sj.rates_rad_s, s.rates_rad_s)
                np.testing.assert_array_equal(sj.status, s.status)
                np.testing.assert_array_equal(sj.iterations, s.iterations)
                close(cj.core._z_plan, c.core._z_plan)
                np.testing.assert_array_equal(cj.core._sense, c.core._sense)
        sats.append(ij.extra["di_saturated"])
        if "mpc_axis_status" in ij.extra:
            statuses.append(ij.extra["mpc_axis_status"])
    return np.array(sats), np.array(statuses)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("delay", [0.0, DT_S])
def test_di_tick_jit_equals_floats_and_arrays(params, n, delay):
    rng = np.random.default_rng(300 + n)

    def make(path):
        return RateDI(params=params, env=ENVS[n % 2], n_members=n, dt_s=DT_S, input_delay_s=delay,
                      k_rate_1_s=(20.0, 15.0, 10.0), path=path)  # fmt: skip

    sats, _ = _compare_ticks(make, n, rng, steps=12, preview=1, rate_ref=0.6, floats=n <= 8, stall=True)
    assert sats.any() and not sats.all()  # saturated and free surfaces both ran


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize(("delay", "ki"), [(0.0, 0.0), (DT_S, 0.0), (DT_S, (60.0, 100.0, 0.0))])
def test_mpc_tick_jit_equals_floats_and_arrays(params, n, delay, ki):
    rng = np.random.default_rng(400 + n)

    def make(path):
        return RateMPC(params=params, env=ENVS[n % 2], n_members=n, dt_s=DT_S, horizon=9 if n == 8 else 10,
                       input_delay_s=delay, ki_rate_1_s2=ki, path=path)  # fmt: skip

    sats, status = _compare_ticks(make, n, rng, steps=16, preview=14, rate_ref=0.8, floats=n <= 8)
    assert sats.any() and not sats.all()
    assert (status == STATUS_CLOSED_FORM).any() and (status == STATUS_SOLVED).any()  # closed form and QP


@pytest.mark.parametrize("solver", ["closed_form", "osqp"])
def test_mpc_tick_other_solvers_and_the_input_rate_weight(params, solver):
    rng = np.random.default_rng(7)

    def make(path):
        return RateMPC(params=params, n_members=5, dt_s=DT_S, horizon=7, input_delay_s=DT_S, solver=solver,
                       w_dinput=(1e-4, 0.0, 2e-4), ki_rate_1_s2=40.0, path=path)  # fmt: skip

    _, status = _compare_ticks(make, 5, rng, steps=10, preview=9, rate_ref=1.2, floats=True)
    assert (status == STATUS_CLOSED_FORM).any()
    assert (status == (STATUS_FALLBACK if solver == "closed_form" else STATUS_SOLVED)).any()


def test_ticks_with_per_member_parameters(params):
    per = params.replace(mass_kg=np.array([11.0, 12.5, 10.0]), Cl_da=np.array([0.12, 0.15, 0.17]))
    rng = np.random.default_rng(8)
    for cls in (RateDI, RateMPC):

        def make(path, cls=cls):
            return cls(params=per, n_members=3, dt_s=DT_S, input_delay_s=DT_S, path=path)

        _compare_ticks(make, 3, rng, steps=6, preview=21, rate_ref=0.5, floats=False)
    assert RateMPC(params=per, n_members=3).path == "jit"


def test_a_nan_member_goes_the_numpy_solve_way(params):
    rng = np.random.default_rng(9)
    for cls in (RateDI, RateMPC):
        numpy_inversions = []

        def make(path, cls=cls, calls=numpy_inversions):
            c = cls(params=params, n_members=4, dt_s=DT_S, input_delay_s=DT_S, path=path)
            if path == "jit":  # count the inversions the kernel leaves to numpy
                invert = c.model.invert
                c.model.invert = lambda *a, **kw: calls.append(1) or invert(*a, **kw)
            return c

        with np.errstate(invalid="ignore"):
            _, status = _compare_ticks(make, 4, rng, steps=9, preview=21, rate_ref=1.0, nan_member=True)
        assert len(numpy_inversions) == 9
        if cls is RateMPC:
            assert (status == STATUS_SOLVED).any()  # a QP and a numpy solve in one tick


def test_attitude_di_over_the_compiled_inner_loops(params):
    rng = np.random.default_rng(11)
    for inner in ("di", "mpc"):
        cs = {
            p: AttitudeDI(
                params=params, n_members=2, inner=inner, inner_options={"path": p, "input_delay_s": DT_S}
            )
            for p in ("jit", "floats")
        }
        x0 = _states(2, rng, rate_scale=0.1)
        for c in cs.values():
            c.reset(x0, np.tile([0.0, -0.05, 0.0, 0.5], (2, 1)))
        for _ in range(8):
            x = _states(2, rng, rate_scale=0.2)
            ref = Reference(airspeed_m_s=np.full(2, 25.0), attitude_rad=rng.uniform(-0.3, 0.3, (2, 3)))
            (uj, ij), (uf, inf_) = (c.step(0.0, x, ref) for c in cs.values())
            close(uj, uf)
            close(ij.rate_cmd_rad_s, inf_.rate_cmd_rad_s)
