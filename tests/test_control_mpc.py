"""The rate MPC against independent QP solutions, its preview lead, constraints and fallbacks.

The reference QP is built here from the cost as written in the issue, in the
physical variables (v in rad/s^2), and solved by the Lawson-Hanson least-
distance method through scipy's NNLS: an exact active-set method that shares
no code with the controller. Unconstrained cases are checked against
``numpy.linalg.lstsq`` on the stacked least-squares form of the same cost.
"""

import functools

import numpy as np
import pytest
import qpsolvers
from scipy.optimize import nnls

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import (
    STATUS_CLOSED_FORM,
    STATUS_FALLBACK,
    STATUS_SOLVED,
    IntegratorMPC,
    RateDI,
    RateMPC,
    Reference,
)
from uav_jsbsim.control.mpc import MPCSettings, RateMPCGains, horizon_columns
from uav_jsbsim.model.twin import Environment

# qpsolvers calls OSQP's solve() without raise_error, which OSQP 1.x warns about.
pytestmark = pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")

TS = 0.005
ENV = Environment(h_ref_m=1000.0)
QP_SOLVERS = ["daqp", "osqp"] + [f"qpsolvers:{s}" for s in sorted(qpsolvers.available_solvers)]
# n_h = 200 (the paper's long horizon) against the reference QP takes tens of seconds: slow, still in CI.
HORIZONS = [10, 20, pytest.param(200, marks=pytest.mark.slow)]


def dense_qp(n, ts, w_y, w_v, w_dv, v_max, w_max, omega0, ref, v_prev):
    """The issue's cost as 0.5 v'Hv + f'v subject to Cv <= d.

    sum_i w_y (omega_i - r_i)^2 + w_v v_{i-1}^2 + w_dv (v_{i-1} - v_{i-2})^2, |v| <= v_max, |omega| <= w_max.
    """
    low, diff, h, c = _dense_matrices(n, ts, w_y, w_v, w_dv)
    e1 = np.eye(n)[0]
    f = 2.0 * (w_y * ts * low.T @ (omega0 - ref) - w_dv * v_prev * diff.T @ e1)
    d = np.concatenate([np.full(2 * n, v_max), np.full(n, w_max - omega0), np.full(n, w_max + omega0)])
    return h, f, c, d


@functools.cache
def _dense_matrices(n, ts, w_y, w_v, w_dv):
    """dense_qp's matrices that do not depend on the state (once per horizon and weights; read-only)."""
    low = np.tril(np.ones((n, n)))  # omega_{k+1..k+n} = omega0 + ts * low @ v
    diff = np.eye(n) - np.eye(n, k=-1)
    h = 2.0 * (w_y * ts**2 * low.T @ low + w_v * np.eye(n) + w_dv * diff.T @ diff)
    c = np.vstack([np.eye(n), -np.eye(n), ts * low, -ts * low])
    for a in (low, diff, h, c):
        a.flags.writeable = False
    return low, diff, h, c


def reference_qp(h, f, c, d):
    """Exact solution of min 0.5 x'Hx + f'x s.t. Cx <= d (Lawson & Hanson, ch. 23: LDP by NNLS).

    The LDP is solved on a working set of the constraints, grown by those the solution violates until it
    violates none: the optimum over a subset that satisfies every constraint is the optimum of the whole
    problem (its feasible set holds the whole problem's), so this is the same exact, unique optimum with
    NNLS on the few constraints that can bind instead of all 4 n (the same answer, a fraction of the time).
    """
    r_inv = _r_inv(h.tobytes(), h.shape[0])
    x0 = -r_inv @ (r_inv.T @ f)  # H^-1 = R^-1 R^-T
    work = np.zeros(len(d), dtype=bool)  # first those the unconstrained optimum x0 violates
    x = x0
    while True:
        violated = c @ x > d + 1e-12 * (1.0 + np.abs(d))
        if not np.any(violated & ~work):
            return x
        work |= violated
        x = _ldp(r_inv, x0, c[work], d[work])


@functools.cache
def _r_inv(h_bytes, n):
    """R^-1 of H = R'R (Cholesky), once per H: the members' and the steps' problems share their H."""
    h = np.frombuffer(h_bytes).reshape(n, n)
    return np.linalg.inv(np.linalg.cholesky(h).T)


def _ldp(r_inv, x0, c, d):
    """min 0.5 x'Hx + f'x s.t. Cx <= d, as the least-distance problem min |w| s.t. G w >= hh by NNLS."""
    g = -c @ r_inv  # with x = R^-1 w + x0: G w >= hh
    hh = c @ x0 - d
    n = r_inv.shape[0]
    e = np.vstack([g.T, hh[None, :]])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    u, _ = nnls(e, rhs, maxiter=20 * e.shape[1])
    res = e @ u - rhs
    assert abs(res[-1]) > 1e-9, "reference problem infeasible"
    return r_inv @ (-res[:n] / res[-1]) + x0


def lstsq_plan(n, ts, w_y, w_v, w_dv, omega0, ref, v_prev):
    """Unconstrained optimum as a stacked linear least-squares problem."""
    low = np.tril(np.ones((n, n)))
    diff = np.eye(n) - np.eye(n, k=-1)
    a = np.vstack([np.sqrt(w_y) * ts * low, np.sqrt(w_v) * np.eye(n), np.sqrt(w_dv) * diff])
    b = np.concatenate([np.sqrt(w_y) * (ref - omega0), np.zeros(n), np.sqrt(w_dv) * v_prev * np.eye(n)[0]])
    return np.linalg.lstsq(a, b, rcond=None)[0]


def _square_refs(rng, n_members, n):
    """References with steps larger than the rate bound, so constraints are active."""
    level = rng.uniform(-8.0, 8.0, (n_members, 3, 1))
    edge = rng.integers(1, n, (n_members, 3, 1))
    idx = np.arange(n)[None, None, :]
    return np.where(idx < edge, level, -0.6 * level)


def _mpc(n, solver, n_members=3, **kw):
    kw.setdefault("w_dinput", (0.0, 1e-4, 1e-3))
    kw.setdefault("w_input", (2.5e-3, 1e-2, 4e-3))
    return IntegratorMPC(n_members=n_members, horizon=n, ts_s=TS, solver=solver, **kw)


@functools.cache
def _reference_sequence(n, n_steps=4):
    """A receding-horizon sequence solved by the reference QP: inputs and optimal plans."""
    rng = np.random.default_rng(n)
    mpc = _mpc(n, "closed_form")  # only for its weights and bounds
    omega = rng.uniform(-0.8, 0.8, (3, 3))
    v_prev = rng.uniform(-5.0, 5.0, (3, 3))
    refs = _square_refs(rng, 3, n + n_steps)
    steps = []
    for k in range(n_steps):
        ref = refs[:, :, k : k + n]
        v_ref = np.empty((3, 3, n))
        active = np.zeros((3, 3), dtype=bool)
        for i in range(3):
            for a in range(3):
                prob = dense_qp(
                    n, TS, mpc.w_rate[a], mpc.w_input[a], mpc.w_dinput[a], mpc.v_max[a], mpc.rate_max[a],
                    omega[i, a], ref[i, a], v_prev[i, a],
                )  # fmt: skip
                v_ref[i, a] = reference_qp(*prob)
                active[i, a] = np.any(prob[2] @ v_ref[i, a] >= prob[3] - 1e-9)
        steps.append((omega, ref, v_prev, v_ref, active))
        v_prev = v_ref[:, :, 0]
        omega = omega + TS * v_prev
    return steps


@pytest.mark.parametrize("n", HORIZONS)
@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_constrained_plans_equal_the_reference_qp(n, solver):
    """Consecutive receding-horizon problems (so the warm starts are in play) against the reference."""
    mpc = _mpc(n, solver)
    steps = _reference_sequence(n)
    n_active = sum(int(step[4].sum()) for step in steps)
    assert n_active >= 12  # most of the 36 problems have active constraints
    for k, (omega, ref, v_prev, v_ref, active) in enumerate(steps):
        sol = mpc.solve(omega, ref, v_prev)
        err = np.max(np.abs(sol.v_rad_s2 - v_ref), axis=2)
        assert np.all(err < 1e-6 * mpc.v_max), (k, err)
        assert np.array_equal(sol.status, np.where(active, STATUS_SOLVED, STATUS_CLOSED_FORM))
        assert np.allclose(sol.rates_rad_s, omega[:, :, None] + TS * np.cumsum(sol.v_rad_s2, axis=2))


@pytest.mark.parametrize("n", HORIZONS)
@pytest.mark.parametrize("solver", ["closed_form", *QP_SOLVERS])
def test_closed_form_equals_least_squares_when_constraints_are_inactive(n, solver):
    rng = np.random.default_rng(100 + n)
    mpc = _mpc(n, solver, n_members=4, v_max_rad_s2=1e4, rate_max_rad_s=1e3)
    omega = rng.uniform(-0.5, 0.5, (4, 3))
    v_prev = rng.uniform(-2.0, 2.0, (4, 3))
    ref = rng.uniform(-0.5, 0.5, (4, 3, n))
    sol = mpc.solve(omega, ref, v_prev)
    assert np.all(sol.status == STATUS_CLOSED_FORM) and np.all(sol.iterations == 0)
    for i in range(4):
        for a in range(3):
            v_ls = lstsq_plan(
                n, TS, mpc.w_rate[a], mpc.w_input[a], mpc.w_dinput[a], omega[i, a], ref[i, a], v_prev[i, a]
            )
            assert np.max(np.abs(sol.v_rad_s2[i, a] - v_ls)) < 1e-9 * max(1.0, np.abs(v_ls).max())


@pytest.mark.parametrize("solver", ["closed_form", *QP_SOLVERS])
def test_constraints_hold_on_the_plans(solver):
    rng = np.random.default_rng(7)
    for n in (10, 200):
        mpc = _mpc(n, solver, n_members=5)
        omega = rng.uniform(-0.9, 0.9, (5, 3)) * mpc.rate_max
        sol = mpc.solve(omega, _square_refs(rng, 5, n) * 3.0, rng.uniform(-5, 5, (5, 3)))
        tol = 1e-9
        assert np.all(np.abs(sol.v_rad_s2) <= mpc.v_max[None, :, None] * (1 + tol))
        solved = sol.status != STATUS_FALLBACK
        assert np.all(np.abs(sol.rates_rad_s[solved]) <= mpc.rate_max[np.nonzero(solved)[1], None] + tol)
        if solver == "closed_form":
            assert np.any(sol.status == STATUS_FALLBACK)  # no QP: violators get the clipped plan
        else:
            assert np.all(solved) and np.any(sol.status == STATUS_SOLVED)


@pytest.mark.parametrize("solver", ["closed_form", *QP_SOLVERS])
def test_infeasible_problem_falls_back_without_raising(solver):
    mpc = _mpc(20, solver, n_members=2, v_max_rad_s2=2.0, rate_max_rad_s=1.0)
    # Member 0 rolls at 1.5 rad/s, beyond the 1.0 bound, and 2 rad/s^2 cannot bring it back in one step.
    omega = np.array([[1.5, 0.0, 0.0], [0.01, 0.0, 0.0]])
    ref = np.zeros((2, 3, 20))
    sol = mpc.solve(omega, ref)
    assert sol.status[0, 0] == STATUS_FALLBACK
    assert np.all(np.isfinite(sol.v_rad_s2))
    assert sol.v_rad_s2[0, 0, 0] == pytest.approx(-2.0)  # full effort back towards the bound
    assert np.all(sol.status[1] == STATUS_CLOSED_FORM)  # the other member is unaffected
    assert np.array_equal(sol.member_status(), [STATUS_FALLBACK, STATUS_CLOSED_FORM])


@pytest.mark.parametrize(("solver", "options"), [("osqp", {"max_iter": 1}), ("daqp", {"iter_limit": 1})])
def test_solver_failure_falls_back(solver, options):
    mpc = _mpc(200, solver, n_members=1, solver_options=options)
    ref = np.full((1, 3, 200), 3.0)  # far beyond the rate bounds: many active constraints
    sol = mpc.solve(np.zeros((1, 3)), ref)
    assert np.all(sol.status == STATUS_FALLBACK)
    assert np.all(np.isfinite(sol.v_rad_s2))
    assert np.all(np.abs(sol.v_rad_s2) <= mpc.v_max[None, :, None])


def _integrator_loop(n, w_input, n_steps=300, edge_s=0.5, amp=0.5):
    """Closed loop of the MPC on the DI-linearised plant (exact integrators)."""
    mpc = IntegratorMPC(
        n_members=1, horizon=n, ts_s=TS, w_input=w_input, v_max_rad_s2=1e3, rate_max_rad_s=10.0
    )
    omega, vs, ws = np.zeros((1, 3)), [], []
    for k in range(n_steps):
        t = (k + 1 + np.arange(n)) * TS
        ref = np.zeros((1, 3, n))
        ref[0, 0] = np.where(t >= edge_s - 1e-12, amp, 0.0)
        v = mpc.solve(omega, ref).v_rad_s2[:, :, 0]
        omega = omega + TS * v
        vs.append(v[0, 0])
        ws.append(omega[0, 0])
    return np.array(vs), np.array(ws)


def test_preview_moves_before_the_edge_and_long_horizon_is_smoother():
    edge_k = round(0.5 / TS) - 1  # ws[k] is omega at t = (k + 1) Ts
    v20, w20 = _integrator_loop(20, 1e-2)
    v200, w200 = _integrator_loop(200, 1e-2)
    assert np.all(w20[: edge_k - 20] == 0.0)  # the edge is not yet in the 20-step view
    assert w20[edge_k - 19] > 0.0  # ... and the response starts as soon as it is
    for w in (w20, w200):
        assert w[edge_k] > 0.2 * 0.5  # a fifth of the step done when the step is commanded
    assert w200[edge_k - 10] > 0.2 * 0.5  # the long horizon starts 50 ms earlier still
    assert np.max(np.abs(np.diff(v200))) < 0.85 * np.max(np.abs(np.diff(v20)))


def test_preview_lead_on_the_twin(params):
    """DI + MPC on the twin (AB2, one-step latency): p starts before a square-wave edge, DI-P does not."""
    backend = TwinBackend(1, TS, env=ENV, params=params)
    tr = trim(backend, 25.0)
    edge_k, n, amp = 100, 200, 0.3

    def fly(ctrl):
        x = backend.reset(tr.state(), tr.command()).copy()
        ctrl.reset(tr.state(), tr.command())
        ps, infos = [x[0, 9]], []
        for k in range(160):
            t = (k + np.arange(n + 1)) * TS
            rates = np.zeros((1, n + 1, 3))
            rates[0, :, 0] = np.where(t >= edge_k * TS - 1e-12, amp, 0.0)
            u, info = ctrl.step(k * TS, x, Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=rates))
            x = backend.step(u).copy()
            ps.append(x[0, 9])
            infos.append(info)
        return np.array(ps), infos

    p_mpc, infos = fly(RateMPC(params=params, env=ENV, mpc=MPCSettings(horizon=n, ts_s=TS)))
    p_di, _ = fly(RateDI(params=params, env=ENV, dt_s=TS))
    assert p_mpc[edge_k] > 0.3 * amp and p_mpc[edge_k - 10] > 0.1 * amp
    assert abs(p_di[edge_k]) < 1e-3 * amp
    assert abs(p_mpc[-1] - amp) < 0.03 * amp and abs(p_di[-1] - amp) < 0.03 * amp
    assert infos[edge_k].rate_cmd_rad_s[0, 0] == amp and infos[edge_k - 1].rate_cmd_rad_s[0, 0] == 0.0
    assert all(np.all(i.solve_time_s >= 0.0) and i.iterations.dtype.kind == "i" for i in infos)


def test_rate_mpc_fallback_in_closed_loop_gives_a_finite_command(params):
    ctrl = RateMPC(params=params, env=ENV, mpc=MPCSettings(horizon=20, v_max_rad_s2=1.0, rate_max_rad_s=0.5))
    tr = trim(TwinBackend(1, TS, env=ENV, params=params), 25.0)
    x = tr.state()
    x[9] = 1.0  # rolling at twice the rate bound
    ctrl.reset(x, tr.command())
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.zeros((1, 21, 3)))
    u, info = ctrl.step(0.0, x, ref)
    assert info.status[0] == STATUS_FALLBACK and np.all(np.isfinite(u))
    lo, hi = params.limit_arrays()
    assert np.all(u >= lo) and np.all(u <= hi)


def test_short_preview_holds_the_last_reference_column(params):
    ctrl = RateMPC(params=params, env=ENV, mpc=MPCSettings(horizon=10, ts_s=TS))
    rates = np.arange(4 * 3, dtype=float).reshape(1, 4, 3)  # H = 3 < n_h = 10
    r = horizon_columns(rates, ctrl.horizon, ctrl.preview_steps - ctrl.horizon)
    expected_cols = [1, 2, 3, 3, 3, 3, 3, 3, 3, 3]
    assert np.array_equal(r[0], rates[0, expected_cols, :].T)
    shifted = RateMPC(params=params, env=ENV, input_delay_s=TS, mpc=MPCSettings(horizon=10, ts_s=TS))
    assert shifted.preview_steps == shifted.horizon + 1  # the latency shifts the reference one sample
    r = horizon_columns(rates, shifted.horizon, shifted.preview_steps - shifted.horizon)
    assert np.array_equal(r[0], rates[0, [2, 3, 3, 3, 3, 3, 3, 3, 3, 3], :].T)


def _hold_level(params, truth, ki, steps=600):
    """DI + MPC (nominal onboard model) holding zero rates on a twin flying ``truth``; the pitch rates."""
    backend = TwinBackend(1, TS, env=ENV, params=truth)
    tr = trim(backend, 25.0)
    ctrl = RateMPC(
        params=params,
        env=ENV,
        input_delay_s=TS,
        mpc=MPCSettings(horizon=10, ts_s=TS),
        gains=RateMPCGains(ki_rate_1_s2=ki),
    )
    x = backend.reset(tr.state(), tr.command()).copy()
    ctrl.reset(tr.state(), tr.command())
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.zeros((1, 11, 3)))
    q = []
    for k in range(steps):
        u, _ = ctrl.step(k * TS, x, ref)
        x = backend.step(u).copy()
        q.append(x[0, 10])
    return np.array(q), ctrl


def test_integral_action_removes_the_steady_rate_error_of_a_pitch_moment_model_error(params):
    # The aircraft's elevator is 20 % weaker and its pitch stiffness 20 % larger than the onboard model
    # says: the P-like DI + MPC rate loop settles at a steady pitch-rate error (the aircraft keeps
    # pitching), which the integral action removes; with the true model both hold q = 0.
    truth = params.replace(Cm_de=0.8 * params.Cm_de, Cm_alpha=1.2 * params.Cm_alpha)
    q_p, _ = _hold_level(params, truth, ki=0.0)
    q_i, ctrl = _hold_level(params, truth, ki=50.0)
    q_nominal, _ = _hold_level(params, params, ki=50.0)
    steady_p, steady_i = np.abs(q_p[-100:]).mean(), np.abs(q_i[-100:]).mean()
    assert steady_p > 5e-3  # rad/s: about 0.3 deg/s of unwanted pitching, for good
    assert steady_i < 0.05 * steady_p
    assert np.abs(q_nominal[-100:]).max() < 1e-3
    assert np.all(np.isfinite(ctrl.rate_integral_rad)) and ctrl.rate_integral_rad[0, 1] != 0.0
    ctrl.reset(np.zeros(12), np.zeros(4))
    assert np.all(ctrl.rate_integral_rad == 0.0)


@pytest.mark.parametrize("ki", [0.0, 50.0])
def test_applied_move_is_the_lq_first_move_plus_the_integral(params, ki):
    """Closed loop on a twin with a weaker elevator (a steady rate error builds up): each tick applies
    v = (first move of the least-squares LQ optimum at the measured rates) + ki I, with
    I += dt (r_k - omega_k) held where a surface saturated. ki = 0 is the paper's controller: I stays 0."""
    n_h, w_input = 10, 2.5e-3
    truth = params.replace(Cm_de=0.8 * params.Cm_de)
    backend = TwinBackend(1, TS, env=ENV, params=truth, input_delay_steps=0)
    tr = trim(backend, 25.0)
    ctrl = RateMPC(
        params=params,
        env=ENV,
        mpc=MPCSettings(horizon=n_h, ts_s=TS, w_input=w_input),
        gains=RateMPCGains(ki_rate_1_s2=ki),
    )
    x = backend.reset(tr.state(), tr.command()).copy()
    ctrl.reset(tr.state(), tr.command())
    rates = np.zeros((1, n_h + 1, 3))
    rates[0, 3:, 1] = 0.05  # a pitch-rate step in the preview
    ref = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=rates)
    integral = np.zeros(3)
    for k in range(60):
        u, info = ctrl.step(k * TS, x, ref)
        for a in range(3):
            v_lq = lstsq_plan(n_h, TS, 1.0, w_input, 0.0, x[0, 9 + a], rates[0, 1:, a], 0.0)[0]
            assert info.extra["v_rad_s2"][0, a] == pytest.approx(v_lq + ki * integral[a], rel=1e-9, abs=1e-9)
        if ki:
            integral = integral + np.where(
                info.extra["di_saturated"][0], 0.0, TS * (rates[0, 0] - x[0, 9:12])
            )
        np.testing.assert_allclose(ctrl.rate_integral_rad[0], integral, rtol=1e-12, atol=1e-15)
        x = backend.step(u).copy()
    assert (np.abs(integral).max() > 1e-5) == (ki > 0.0)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), 2500.0, [1.0, 2.0], "fifty"])
def test_integral_gain_out_of_range_is_refused(params, bad):
    with pytest.raises(ValueError, match="ki_rate_1_s2"):
        RateMPCGains(ki_rate_1_s2=bad)
