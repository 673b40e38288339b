"""Model predictive control of the body rates on the dynamic-inversion-linearised plant.

After dynamic inversion each body axis is an integrator of the virtual input v
(the commanded angular acceleration): ``omega_{k+1} = omega_k + Ts v_k``. The
three axes decouple, so each (member, axis) pair has its own small problem:

    minimise    sum_{i=1..n} w_y (omega_{k+i} - r_{k+i})^2 + w_v v_{k+i-1}^2
                             + w_dv (v_{k+i-1} - v_{k+i-2})^2
    subject to  |v_{k+i-1}| <= v_max,   |omega_{k+i}| <= omega_max,   i = 1..n

over the plan ``v_k .. v_{k+n-1}`` (``v_{k-1}`` is the move applied last step).
The references ``r_{k+1} .. r_{k+n}`` are the *future* rate commands: this
preview is why the response starts moving before a commanded step.

Solution path (per member and axis; see :class:`IntegratorMPC`):

1. Closed form. The unconstrained optimum is linear in the tracking error and
   the last move, ``V = K (R - omega_k) + k_p v_{k-1}``; ``K`` and ``k_p``
   depend only on n, Ts and the weights and are computed once. It is evaluated
   member by member and axis by axis in the compiled tick
   (:func:`uav_jsbsim.control._jit_control.plan_axis`). Where it satisfies every
   constraint it *is* the constrained optimum (``STATUS_CLOSED_FORM``, no QP).
2. Only the (member, axis) pairs whose unconstrained plan violates a
   constraint go to a QP solver, set up once per axis at construction and
   warm-started from the member's previous plan shifted by one step:
   DAQP (dual active set, condensed form), OSQP (ADMM, sparse form with the
   rates as extra variables, tight tolerances and polishing), or any solver of
   ``qpsolvers`` (condensed form, set up on every call: that interface has no
   persistent workspace).
3. A problem that is infeasible (a rate already beyond ``omega_max`` that the
   input bound cannot bring back in one step) or that the solver fails on never
   raises: the clipped unconstrained plan is used and the member is flagged
   ``STATUS_FALLBACK``.

Internally the QPs use the rate increments ``z = Ts v`` (rad/s) and the cost
divided by w_y, which puts all variables and constraints on the scale of the
rates themselves (well conditioned for every solver).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from uav_jsbsim.control._jit_control import (
    MPCGains,
    MPCOut,
    mpc_command,
    plan_rows,
    rate_mpc_tick,
)
from uav_jsbsim.control.airspeed import KI_AIRSPEED_1_M, KP_AIRSPEED_S_M
from uav_jsbsim.control.base import (
    STATUS_CLOSED_FORM,
    STATUS_FALLBACK,
    STATUS_SOLVED,
    Reference,
    StepInfo,
)
from uav_jsbsim.control.surface_loop import SurfaceLoop, as_f64, rate_reference
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import RATES
from uav_jsbsim.validate import non_negative, per_axis, positive

#: Default bound on the virtual input |v| (rad/s^2) per axis. About 60 %, 50 %
#: and 55 % of the full-deflection angular acceleration of the Aerosonde at
#: 25 m/s, 1000 m (about 60, 16.5 and 11 rad/s^2), leaving authority for the
#: deflection-free moments F that the inversion has to cancel.
V_MAX_RAD_S2 = (35.0, 8.0, 6.0)
#: Default bound on the predicted body rates |omega| (rad/s) per axis.
RATE_MAX_RAD_S = (2.0, 1.0, 1.0)
#: Default weights. Only the ratio w_input / w_rate matters for the plan: for a
#: long horizon the closed loop is close to a first-order lag with rate
#: sqrt(w_rate / w_input) = 20 1/s, the same as the DI-P default.
W_RATE = 1.0
W_INPUT = 2.5e-3
W_DINPUT = 0.0

#: Solver settings used unless overridden by ``solver_options``.
DAQP_DEFAULTS: dict[str, Any] = {"primal_tol": 1e-10, "iter_limit": 2000}
OSQP_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "polishing": True,
    "polish_refine_iter": 5,
    "max_iter": 20000,
    "verbose": False,
    "warm_starting": True,
}
# The same accuracy for OSQP reached through qpsolvers (its keyword names).
_QPSOLVERS_DEFAULTS: dict[str, dict[str, Any]] = {
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 20000},
    "daqp": {"primal_tol": 1e-10},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "proxqp": {"eps_abs": 1e-10},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10},
}

NATIVE_SOLVERS = ("closed_form", "daqp", "osqp")


def _native_option_names(solver: str) -> set[str]:
    if solver == "daqp":
        import daqp

        return set(daqp.Model().settings)
    if solver == "osqp":
        try:
            from osqp import ext_builtin

            return {a for a in dir(ext_builtin.OSQPSettings()) if not a.startswith("_")}
        except (ImportError, AttributeError):  # another OSQP build: accept what we set ourselves
            return set(OSQP_DEFAULTS)
    return set()


def check_solver(solver: str, options: Mapping[str, Any]) -> str:
    """Validate an MPC solver name and its options; return the name.

    ``closed_form`` takes no options; DAQP and OSQP options must be their own
    setting names (refused otherwise, listing them); options for a qpsolvers
    backend are passed on as they are (qpsolvers documents them per solver).

    Raises
    ------
    ValueError
        Naming the solver or option and what is accepted.
    """
    if not isinstance(solver, str):
        raise ValueError(f"solver must be a string, got {solver!r}")
    if solver in NATIVE_SOLVERS:
        if solver == "closed_form" and options:
            raise ValueError("solver 'closed_form' solves no QP and takes no solver_options")
        known = _native_option_names(solver)
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(
                f"{solver} has no setting(s) {', '.join(unknown)}; its settings: {', '.join(sorted(known))}"
            )
        return solver
    import qpsolvers

    name = solver.removeprefix("qpsolvers:")
    if name not in qpsolvers.available_solvers:
        raise ValueError(
            f"unknown MPC solver '{solver}'; use one of {list(NATIVE_SOLVERS)} or a qpsolvers solver "
            f"installed here: {sorted(qpsolvers.available_solvers)}"
        )
    return solver


def horizon_columns(rates: np.ndarray, horizon: int, shift: int) -> np.ndarray:
    """References r_{k+1+s} .. r_{k+n+s} (N, 3, n) of a preview (N, H + 1, 3) (s: ``shift``; the last
    column held where the preview is shorter)."""
    cols = np.minimum(np.arange(1, horizon + 1) + shift, rates.shape[1] - 1)
    return rates[:, cols, :].transpose(0, 2, 1)


def _shift(a: np.ndarray) -> np.ndarray:
    """Shift a plan one step forward along the last axis, repeating the last entry."""
    return np.concatenate([a[..., 1:], a[..., -1:]], axis=-1)


def _shift_blocks(a: np.ndarray, n: int) -> np.ndarray:
    """:func:`_shift` applied to each length-``n`` block of the last axis."""
    shape = a.shape
    return _shift(a.reshape(*shape[:-1], -1, n)).reshape(shape)


@dataclass
class MPCSolution:
    """Plans of all members and axes for one step.

    Attributes
    ----------
    v_rad_s2 : (N, 3, n) planned virtual inputs v_k .. v_{k+n-1}
    rates_rad_s : (N, 3, n) predicted rates omega_{k+1} .. omega_{k+n}
    status : (N, 3) status code per member and axis (``STATUS_*``)
    iterations : (N, 3) solver iterations (0 for the closed form)
    solve_time_s : (N,) time spent on each member (s): its share of the
        vectorised closed form plus its own QP solves
    """

    v_rad_s2: np.ndarray
    rates_rad_s: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    solve_time_s: np.ndarray

    def member_status(self) -> np.ndarray:
        """(N,) worst status over the axes: fallback > solved > closed form."""
        # The codes are ordered closed form < solved < fallback: the worst is the largest.
        return self.status.max(axis=1)


class _AxisProblem:
    """Constant data of one axis: closed-form gains and the condensed QP."""

    def __init__(self, n: int, ts_s: float, w_y: float, w_v: float, w_dv: float, v_max: float, w_max: float):
        self.n = n
        self.ts_s = ts_s
        self.z_max = ts_s * v_max  # bound on the rate increment per step (rad/s)
        self.w_max = w_max
        lower = np.tril(np.ones((n, n)))
        diff = np.eye(n) - np.eye(n, k=-1)
        self.lower = lower
        # Cost / w_y in z = Ts v: ||L z - E||^2 + c_v ||z||^2 + c_dv ||D z - e1 z_prev||^2.
        self.c_v = w_v / (w_y * ts_s**2)
        self.c_dv = w_dv / (w_y * ts_s**2)
        self.hessian = lower.T @ lower + self.c_v * np.eye(n) + self.c_dv * diff.T @ diff
        # Unconstrained optimum z* = H^-1 (L^T E + c_dv e1 z_prev); in v = z / Ts.
        rhs = np.hstack([lower.T, np.eye(n)[:, :1]])
        sol = np.linalg.solve(self.hessian, rhs)
        self.gain = sol[:, :n] / ts_s  # V = gain @ (R - omega_k) + gain_prev * v_prev
        self.gain_prev = sol[:, n] * self.c_dv  # z_prev / Ts = v_prev: the Ts cancels

    def linear_term(self, err: np.ndarray, z_prev: float) -> np.ndarray:
        """f of the condensed QP 0.5 z^T H z + f^T z for tracking error E (n,)."""
        f = -np.cumsum(err[::-1])[::-1]  # -L^T E without forming L
        f[0] -= self.c_dv * z_prev
        return f


class _DaqpAxis:
    """One DAQP workspace per axis, shared by the members, warm-started by active set."""

    def __init__(self, prob: _AxisProblem, options: Mapping[str, Any]) -> None:
        import daqp

        self.prob = prob
        n = prob.n
        self.model = daqp.Model()
        self._bu = np.concatenate([np.full(n, prob.z_max), np.full(n, prob.w_max)])
        self._bl = -self._bu
        flag = self.model.setup(
            prob.hessian, np.zeros(n), prob.lower, self._bu.copy(), self._bl.copy(), np.zeros(2 * n, np.int32)
        )
        exitflag = flag[0] if isinstance(flag, tuple) else flag
        if exitflag < 0:
            raise ValueError(f"DAQP could not set up the MPC problem (exit flag {exitflag})")
        settings = dict(DAQP_DEFAULTS)
        settings.update(options)
        self.model.settings = settings

    def solve(
        self, f: np.ndarray, omega0: float, sense: np.ndarray
    ) -> tuple[np.ndarray | None, int, np.ndarray]:
        n = self.prob.n
        bu, bl = self._bu.copy(), self._bl.copy()
        bu[n:] -= omega0
        bl[n:] -= omega0
        self.model.update(f=f, bupper=bu, blower=bl, sense=sense)
        z, _, exitflag, info = self.model.solve()
        iters = int(info["iterations"])
        if exitflag < 1 and np.any(sense):
            # A stale warm start can be inconsistent with the new data: retry cold.
            self.model.update(f=f, bupper=bu, blower=bl, sense=np.zeros_like(sense))
            z, _, exitflag, info = self.model.solve()
            iters += int(info["iterations"])
        if exitflag < 1:
            return None, iters, np.zeros_like(sense)
        lam = np.asarray(info["lam"])
        new_sense = np.zeros_like(sense)
        new_sense[lam > 0.0] = 1  # active at the upper bound
        new_sense[lam < 0.0] = 3  # active at the lower bound (ACTIVE | LOWER)
        return np.array(z, dtype=float), iters, new_sense


class _OsqpAxis:
    """One OSQP workspace per axis in the sparse form (variables z and the rates y).

    ``min 0.5 [z; y]^T P [z; y] + q^T [z; y]`` with the dynamics
    ``y_i - y_{i-1} - z_{i-1} = 0`` (y_0 = omega_k) as equality rows and boxes on
    z and y: banded KKT, cheap ADMM iterations even at n = 200. Set up once;
    each solve updates q and the first equality row and warm-starts x and y.
    """

    def __init__(self, prob: _AxisProblem, options: Mapping[str, Any]) -> None:
        import osqp
        import scipy.sparse as sp  # with the solver: the closed-form default needs neither

        self.prob = prob
        n = prob.n
        diff = sp.eye(n) - sp.eye(n, k=-1)
        p_z = prob.c_v * sp.eye(n) + prob.c_dv * (diff.T @ diff)
        p = sp.block_diag([p_z, sp.eye(n)], format="csc")
        a = sp.vstack(
            [
                sp.hstack([-sp.eye(n), diff]),
                sp.hstack([sp.eye(n), sp.csc_matrix((n, n))]),
                sp.eye(2 * n, format="csc")[n:],
            ],
            format="csc",
        )
        self._l = np.concatenate([np.zeros(n), np.full(n, -prob.z_max), np.full(n, -prob.w_max)])
        self._u = -self._l
        self._u[:n] = 0.0
        settings = dict(OSQP_DEFAULTS)
        settings.update(options)
        self.solver = osqp.OSQP()
        self.solver.setup(p, np.zeros(2 * n), a, self._l.copy(), self._u.copy(), **settings)
        self._ok = {osqp.SolverStatus.OSQP_SOLVED}

    def solve(
        self, ref: np.ndarray, z_prev: float, omega0: float, x_warm: np.ndarray, y_warm: np.ndarray
    ) -> tuple[np.ndarray | None, int, np.ndarray, np.ndarray]:
        n = self.prob.n
        q = np.concatenate([np.zeros(n), -ref])
        q[0] = -self.prob.c_dv * z_prev
        lo, up = self._l.copy(), self._u.copy()
        lo[0] = up[0] = omega0
        self.solver.update(q=q, l=lo, u=up)
        self.solver.warm_start(x=x_warm, y=y_warm)
        res = self.solver.solve(raise_error=False)
        iters = int(res.info.iter)
        if res.info.status_val not in self._ok or res.x is None or not np.all(np.isfinite(res.x)):
            return None, iters, x_warm, np.zeros_like(y_warm)
        return np.array(res.x[:n]), iters, np.array(res.x), np.array(res.y)


class _QpsolversAxis:
    """Any ``qpsolvers`` backend on the condensed problem (set up on every call)."""

    def __init__(self, prob: _AxisProblem, name: str, options: Mapping[str, Any]) -> None:
        import qpsolvers
        import scipy.sparse as sp

        self._qp = qpsolvers
        self.prob = prob
        self.name = name
        self.options = dict(_QPSOLVERS_DEFAULTS.get(name, {}))
        self.options.update(options)
        g = np.vstack([prob.lower, -prob.lower])
        # Sparse solvers want CSC input (else qpsolvers converts, and warns, on every call).
        sparse = name in qpsolvers.sparse_solvers and name not in qpsolvers.dense_solvers
        self._p = sp.csc_matrix(prob.hessian) if sparse else prob.hessian
        self._g = sp.csc_matrix(g) if sparse else g
        self._box = np.full(prob.n, prob.z_max)

    def solve(self, f: np.ndarray, omega0: float, z_warm: np.ndarray) -> tuple[np.ndarray | None, int]:
        w = self.prob.w_max
        h = np.concatenate([np.full(self.prob.n, w - omega0), np.full(self.prob.n, w + omega0)])
        problem = self._qp.Problem(self._p, f, self._g, h, lb=-self._box, ub=self._box)
        try:
            sol = self._qp.solve_problem(problem, solver=self.name, initvals=z_warm, **self.options)
        except Exception:  # any solver error means "use the fallback"
            return None, 0
        extras = sol.extras if isinstance(sol.extras, dict) else {}
        info = extras.get("info")
        iters = getattr(info, "iter", None)
        if iters is None and isinstance(info, dict):
            iters = info.get("iterations")
        iters = int(iters) if iters is not None else 0
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            return None, iters
        return np.asarray(sol.x, dtype=float), iters


class IntegratorMPC:
    """The MPC core: N members x 3 decoupled integrator axes.

    Parameters
    ----------
    n_members : number of members
    horizon : prediction horizon n (steps), >= 1
    ts_s : prediction step Ts (s); also the spacing of the reference samples
    w_rate, w_input, w_dinput : weights w_y, w_v, w_dv (scalars or per axis);
        w_rate > 0, the others >= 0 and w_input + w_dinput > 0 (strictly convex)
    v_max_rad_s2 : bound on |v| per axis (rad/s^2), finite and positive
    rate_max_rad_s : bound on the predicted |omega| per axis (rad/s), finite and positive
    solver : ``"daqp"`` (default), ``"osqp"``, ``"closed_form"`` (no QP: violating
        members get the clipped unconstrained plan and ``STATUS_FALLBACK``), any
        name in ``qpsolvers.available_solvers``, or ``"qpsolvers:<name>"`` to
        reach ``daqp``/``osqp`` through qpsolvers
    solver_options : settings passed to the solver (override the defaults
        :data:`DAQP_DEFAULTS`, :data:`OSQP_DEFAULTS`)
    """

    def __init__(
        self,
        *,
        n_members: int = 1,
        horizon: int = 20,
        ts_s: float = 0.005,
        w_rate: float | Sequence[float] = W_RATE,
        w_input: float | Sequence[float] = W_INPUT,
        w_dinput: float | Sequence[float] = W_DINPUT,
        v_max_rad_s2: float | Sequence[float] = V_MAX_RAD_S2,
        rate_max_rad_s: float | Sequence[float] = RATE_MAX_RAD_S,
        solver: str = "daqp",
        solver_options: Mapping[str, Any] | None = None,
    ) -> None:
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1 (steps), got {horizon!r}")
        self.n_members = int(n_members)
        if self.n_members < 1:
            raise ValueError(f"n_members must be >= 1, got {n_members!r}")
        self.horizon = int(horizon)
        self.ts_s = positive("ts_s", ts_s)
        self.w_rate = per_axis("w_rate", w_rate, allow_zero=False)
        self.w_input = per_axis("w_input", w_input)
        self.w_dinput = per_axis("w_dinput", w_dinput)
        if np.any(self.w_input + self.w_dinput <= 0.0):
            raise ValueError(
                "w_input + w_dinput must be > 0 on every axis (the problem must be strictly convex)"
            )
        self.v_max = per_axis("v_max_rad_s2", v_max_rad_s2, allow_zero=False)
        self.rate_max = per_axis("rate_max_rad_s", rate_max_rad_s, allow_zero=False)
        self.solver_name = check_solver(solver, solver_options or {})
        options = dict(solver_options or {})
        self.problems = [
            _AxisProblem(
                self.horizon,
                self.ts_s,
                self.w_rate[a],
                self.w_input[a],
                self.w_dinput[a],
                self.v_max[a],
                self.rate_max[a],
            )
            for a in range(3)
        ]
        if not all(np.all(np.isfinite(p.hessian)) and np.all(np.isfinite(p.gain)) for p in self.problems):
            raise ValueError(
                "the MPC weights make the problem numerically singular (w_input / w_rate and "
                "w_dinput / w_rate must stay within about 1e-12..1e12 of ts_s^2)"
            )
        # The bounds laid out like the plans (1, 3, 1), once.
        self._v_max_b = self.v_max[None, :, None]
        self._gain = np.stack([p.gain for p in self.problems])  # (3, n, n)
        self._gain_prev = np.stack([p.gain_prev for p in self.problems])  # (3, n)
        self._use_prev = bool(np.any(self.w_dinput > 0.0))
        #: the closed form's settings as the kernels read them
        self.gains = MPCGains(
            ts_s=self.ts_s,
            dt_s=self.ts_s,
            use_prev=self._use_prev,
            integral_on=False,
            ref_shift=0,
            v_max=self.v_max,
            w_max=self.rate_max,
            ki_rate=np.zeros(3),
            gain=np.ascontiguousarray(self._gain),
            gain_prev=np.ascontiguousarray(self._gain_prev),
        )
        self._axes: list[Any] = []
        name = self.solver_name
        for prob in self.problems:
            if name == "daqp":
                self._axes.append(_DaqpAxis(prob, options))
            elif name == "osqp":
                self._axes.append(_OsqpAxis(prob, options))
            elif name != "closed_form":
                self._axes.append(_QpsolversAxis(prob, name.removeprefix("qpsolvers:"), options))
        self.reset()

    def reset(self) -> None:
        """Forget the warm starts (plans, active sets, duals)."""
        n, h = self.n_members, self.horizon
        self._v_plan = np.zeros((n, 3, h))  # previous plan (rad/s^2)
        self._sense = np.zeros((n, 3, 2 * h), dtype=np.int32)  # DAQP active sets
        self._y_osqp = np.zeros((n, 3, 3 * h))  # OSQP duals
        self._warm_dirty = False  # False: every active set and dual above is zero

    def unconstrained(
        self, omega0: np.ndarray, ref: np.ndarray, v_prev: np.ndarray | None = None
    ) -> np.ndarray:
        """Closed-form unconstrained plans (N, 3, n) (rad/s^2) of all members and axes at once.

        Parameters
        ----------
        omega0 : (N, 3) current rates (rad/s)
        ref : (N, 3, n) future references r_{k+1} .. r_{k+n} (rad/s)
        v_prev : (N, 3) last applied virtual input (rad/s^2), for the w_dinput term
        """
        return self._plans(omega0, ref, v_prev)[0]

    def _plans(self, omega0: np.ndarray, ref: np.ndarray, v_prev: np.ndarray | None) -> tuple:
        nm, h = self.n_members, self.horizon
        omega0, ref = as_f64(np.asarray(omega0, dtype=float)), as_f64(np.asarray(ref, dtype=float))
        if omega0.shape != (nm, 3) or ref.shape != (nm, 3, h):
            raise ValueError(
                f"expected omega0 (N, 3) and ref (N, 3, {h}) with N = {nm}, got {omega0.shape}, {ref.shape}"
            )
        v_prev = np.zeros((nm, 3)) if v_prev is None else as_f64(np.asarray(v_prev, dtype=float))
        return (*plan_rows(self.gains, omega0, ref, v_prev), omega0, ref, v_prev)

    def solve(self, omega0: np.ndarray, ref: np.ndarray, v_prev: np.ndarray | None = None) -> MPCSolution:
        """Optimal plans for all members (see the module docstring for the path).

        Parameters
        ----------
        omega0 : (N, 3) current (or latency-predicted) rates (rad/s)
        ref : (N, 3, n) references r_{k+1} .. r_{k+n} (rad/s)
        v_prev : (N, 3) last applied virtual input (rad/s^2); zeros if None
        """
        t0 = time.perf_counter()
        v, rates, violated, omega0, ref, v_prev = self._plans(omega0, ref, v_prev)
        times = np.full(self.n_members, (time.perf_counter() - t0) / self.n_members)
        if not violated.any():
            return self.closed_form_solution(v, rates, times)
        return self.complete(omega0, ref, v_prev, v, rates, violated, times)

    def complete(
        self,
        omega0: np.ndarray,
        ref: np.ndarray,
        v_prev: np.ndarray,
        v: np.ndarray,
        rates: np.ndarray,
        violated: np.ndarray,
        times: np.ndarray,
    ) -> MPCSolution:
        """The rest of :meth:`solve` after the closed form: QPs where ``violated``, warm starts.

        ``v``, ``rates`` (N, 3, n): the unconstrained plans and their rates (``v`` is
        completed in place); ``violated`` (N, 3) bool: the pairs whose plan violates a
        constraint; ``times`` (N,): the closed form's share per member (s).
        """
        nm, h, ts = self.n_members, self.horizon, self.ts_s
        vmax = self._v_max_b
        status = np.where(violated, STATUS_SOLVED, STATUS_CLOSED_FORM)
        iterations = np.zeros((nm, 3), dtype=int)
        any_violated = bool(violated.any())

        if any_violated:
            clipped = np.clip(v, -vmax, vmax)
            # Beyond omega_max by more than one step of v_max: no feasible plan exists.
            infeasible = np.abs(omega0) > self.rate_max + ts * self.v_max
            warm_z = _shift(ts * self._v_plan)
            warm_sense = _shift_blocks(self._sense, h)
            for i, a in zip(*np.nonzero(violated), strict=True):
                t1 = time.perf_counter()
                z = None
                if self.solver_name != "closed_form" and not infeasible[i, a]:
                    z, iters = self._solve_qp(
                        i, a, omega0[i, a], ref[i, a], v_prev[i, a], warm_z[i, a], warm_sense[i, a]
                    )
                    iterations[i, a] = iters
                if z is None:
                    v[i, a] = clipped[i, a]
                    status[i, a] = STATUS_FALLBACK
                else:
                    v[i, a] = z / ts
                times[i] += time.perf_counter() - t1
            rates = omega0[:, :, None] + ts * np.cumsum(v, axis=2)
        # Closed-form pairs have no active constraints: their next warm start is "none active".
        if self._warm_dirty:
            self._sense[~violated] = 0
            self._y_osqp[~violated] = 0.0
        self._warm_dirty = any_violated
        self._v_plan = v
        return MPCSolution(v, rates, status, iterations, times)

    def tick_solution(
        self, out: Any, elapsed_s: float, start: tuple | None
    ) -> tuple[MPCSolution, np.ndarray, np.ndarray]:
        """The plans of a compiled tick (``out``: its plans, their rates and violations) and each member's
        iterations and status: the closed form where no plan violated a bound (``start`` None), else
        :meth:`complete` from ``start`` = (omega0 (N, 3), references (N, 3, n), v_prev (N, 3))."""
        times = np.empty(self.n_members)
        times[:] = elapsed_s / self.n_members  # each member's share of the compiled call (s)
        if start is None:
            sol = self.closed_form_solution(out.plan_v, out.plan_rates, times)
            return sol, np.zeros(self.n_members, dtype=int), np.zeros(self.n_members, dtype=int)
        sol = self.complete(*start, out.plan_v, out.plan_rates, out.violated, times)
        return sol, sol.iterations.sum(axis=1), sol.member_status()

    def closed_form_solution(self, v: np.ndarray, rates: np.ndarray, times: np.ndarray) -> MPCSolution:
        """:meth:`complete` of a step where no plan violated a constraint.

        ``v``, ``rates`` (N, 3, n): the plans and their rates; ``times`` (N,): the time they took (s).
        """
        nm = self.n_members
        if self._warm_dirty:  # every pair is closed form: no active set, no duals
            self._sense[...] = 0
            self._y_osqp[...] = 0.0
        self._warm_dirty = False
        self._v_plan = v
        zeros = np.zeros((nm, 3), dtype=int)  # STATUS_CLOSED_FORM and no iterations
        return MPCSolution(v, rates, zeros, zeros.copy(), times)

    def _solve_qp(
        self,
        i: int,
        a: int,
        omega0: float,
        ref: np.ndarray,
        v_prev: float,
        z_warm: np.ndarray,
        sense: np.ndarray,
    ) -> tuple[np.ndarray | None, int]:
        prob, axis = self.problems[a], self._axes[a]
        z_prev = self.ts_s * v_prev
        if self.solver_name == "osqp":
            x_warm = np.concatenate([z_warm, omega0 + np.cumsum(z_warm)])
            y_warm = _shift_blocks(self._y_osqp[i, a], self.horizon)
            z, iters, _, y = axis.solve(ref, z_prev, omega0, x_warm, y_warm)
            self._y_osqp[i, a] = y
            return z, iters
        f = prob.linear_term(ref - omega0, z_prev)
        if self.solver_name == "daqp":
            z, iters, new_sense = axis.solve(f, omega0, sense)
            self._sense[i, a] = new_sense
            return z, iters
        return axis.solve(f, omega0, z_warm)


assert STATUS_CLOSED_FORM == 0  # closed_form_solution builds the codes as zeros

#: Largest accepted ``RateMPCGains.ki_rate_1_s2`` (1/s^2): past it the discrete rate loop at 200 Hz rings.
KI_RATE_MAX_1_S2 = 2000.0


@dataclass(frozen=True)
class MPCSettings:
    """The MPC settings of :class:`RateMPC` (the mission file's ``[mpc]``), checked by :class:`IntegratorMPC`.

    Parameters
    ----------
    ts_s : MPC prediction step (s), the spacing of ``Reference.rates_rad_s``
    horizon, w_rate, w_input, w_dinput, v_max_rad_s2, rate_max_rad_s, solver,
    solver_options : see :class:`IntegratorMPC`
    """

    ts_s: float = 0.005
    horizon: int = 20
    w_rate: float | Sequence[float] = W_RATE
    w_input: float | Sequence[float] = W_INPUT
    w_dinput: float | Sequence[float] = W_DINPUT
    v_max_rad_s2: float | Sequence[float] = V_MAX_RAD_S2
    rate_max_rad_s: float | Sequence[float] = RATE_MAX_RAD_S
    solver: str = "daqp"
    solver_options: Mapping[str, Any] | None = None

    def core_options(self) -> dict[str, Any]:
        """The settings as keyword arguments of :class:`IntegratorMPC`."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class RateMPCGains:
    """The gains of :class:`RateMPC` (its ``[controller.gains]``).

    Parameters
    ----------
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains (see
        :class:`~uav_jsbsim.control.airspeed.AirspeedPI`)
    ki_rate_1_s2 : integral action on the rate error, per axis (1/s^2, within
        [0, :data:`KI_RATE_MAX_1_S2`]); 0 (the default, the paper's DI + MPC)
        turns it off. Not in the paper: with the onboard model's moments off
        (a pitch-stiffness or elevator-power error), the P-like MPC rate loop
        leaves a steady rate error that the guidance turns into a steady climb
        or descent; the integral ``I += dt (r_k - omega_k)`` added to
        the planned first move, ``v = v_MPC + ki I``, removes it (``I``
        integrates the measured error ``r_k - omega_k``: the latency-predicted
        rates carry the model error themselves). The integrator holds on an
        axis whose deflection saturated (anti-windup).
        About a fifth of the MPC's own bandwidth squared (``w_rate / w_input``,
        400 1/s^2 by default), e.g. 50-100 1/s^2, keeps the loop well damped.
    """

    kp_airspeed_s_m: float = KP_AIRSPEED_S_M
    ki_airspeed_1_m: float = KI_AIRSPEED_1_M
    ki_rate_1_s2: float | Sequence[float] = 0.0

    def __post_init__(self) -> None:
        if np.any(per_axis("ki_rate_1_s2", self.ki_rate_1_s2) > KI_RATE_MAX_1_S2):
            raise ValueError(
                f"ki_rate_1_s2 must be within [0, {KI_RATE_MAX_1_S2:g}] 1/s^2 per axis (beyond it the rate "
                f"loop is unstable at these rates), got {self.ki_rate_1_s2!r}"
            )


class RateMPC(SurfaceLoop):
    """Body-rate tracking by MPC on the dynamic-inversion-linearised dynamics.

    Each tick: the airspeed loop sets the throttle; the MPC plans the virtual
    inputs over the horizon against the future rate references
    ``ref.rates_rad_s[:, 1:, :]`` (held at the last column if the preview is
    shorter than the horizon); the first move v_k goes through dynamic
    inversion to the deflections.

    Parameters
    ----------
    params, env : onboard model (may differ from the truth, for robustness)
    n_members : number of members
    dt_s : control period (s); default ``mpc.ts_s``
    input_delay_s : latency between computing a command and its acting on the
        motion (both backends: one backend step). > 0 predicts the state that
        far ahead with the onboard model before planning and inverting, and
        shifts the reference by round(input_delay_s / ts_s) samples.
    mpc : :class:`MPCSettings` (the ``[mpc]`` table)
    gains : :class:`RateMPCGains` (airspeed loop, integral rate action)

    Reference fields used: ``rates_rad_s`` (N, H + 1, 3) (preview), ``airspeed_m_s``.
    """

    #: the record of its ``[controller.gains]`` (names, defaults, docs)
    GAINS = RateMPCGains

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float | None = None,
        input_delay_s: float = 0.0,
        mpc: MPCSettings = MPCSettings(),
        gains: RateMPCGains = RateMPCGains(),
    ) -> None:
        ts_s = positive("ts_s", mpc.ts_s)
        self.ki_rate_1_s2 = per_axis("ki_rate_1_s2", gains.ki_rate_1_s2)
        super().__init__(
            params=params,
            env=env,
            n_members=n_members,
            dt_s=ts_s if dt_s is None else dt_s,
            input_delay_s=input_delay_s,
            kp_airspeed_s_m=gains.kp_airspeed_s_m,
            ki_airspeed_1_m=gains.ki_airspeed_1_m,
        )
        self.core = IntegratorMPC(n_members=self.n_members, **mpc.core_options())
        self.ts_s = ts_s
        self.horizon = self.core.horizon
        self._ref_shift = round(non_negative("input_delay_s", input_delay_s) / ts_s)
        #: preview columns beyond "now" it reads: the horizon, shifted by the latency
        self.preview_steps = self.horizon + self._ref_shift
        self._v_prev = np.zeros((self.n_members, 3))
        #: integral action on: only then is anything added (so ki = 0 gives the paper's controller)
        self._integral_on = bool(np.any(self.ki_rate_1_s2 > 0.0))
        #: (N, 3) integral of the rate error (rad/s * s = rad), see ``ki_rate_1_s2``
        self.rate_integral_rad = np.zeros((self.n_members, 3))
        #: the tick's MPC settings as the kernels read them
        self.gains = self.core.gains._replace(
            dt_s=float(self.dt_s),
            integral_on=self._integral_on,
            ref_shift=int(self._ref_shift),
            ki_rate=self.ki_rate_1_s2,
        )
        self._gains_args = tuple(self.gains)

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        super().reset(x0, u_trim)
        self.core.reset()
        self._v_prev = np.zeros((self.n_members, 3))
        self.rate_integral_rad = np.zeros((self.n_members, 3))

    def _memory(self) -> tuple:
        """The tick's :class:`~uav_jsbsim.control._jit_control.MPCMemory`, as a plain tuple."""
        return (self._u_prev, self._v_prev, self.rate_integral_rad, self.airspeed.integral_m)

    def _tick(self, x: np.ndarray, rates: np.ndarray, ref: Reference) -> tuple[bool, MPCOut, float]:
        """The compiled tick on fresh outputs (:func:`~uav_jsbsim.control._jit_control.rate_mpc_tick`).

        Returns ``(done, out, seconds the compiled call took)``; nothing of the controller is written.
        """
        out = MPCOut.empty(self.n_members, self.horizon)
        args = (self.onboard_args, self.airspeed.loop_args, self._gains_args, x, rates)
        vt_ref, memory, out_args = self._airspeed_ref(ref), self._memory(), tuple(out)
        t0 = time.perf_counter()
        done = rate_mpc_tick(*args, vt_ref, memory, out_args)
        return done, out, time.perf_counter() - t0

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        rates = as_f64(rate_reference(ref, self.n_members, preview=True))
        done, out, elapsed_s = self._tick(x, rates, ref)
        self.airspeed.commit(out.air_integral)
        ref_h = None if done else horizon_columns(rates, self.horizon, self._ref_shift)
        start = None if done else (out.x_pred[:, RATES], ref_h, self._v_prev)
        sol, iterations, status = self.core.tick_solution(out, elapsed_s, start)
        if not done:  # the QPs solved the pairs whose plan violates a bound: their first move's command
            v0 = as_f64(sol.v_rad_s2[:, :, 0])
            mpc_command(self.onboard_args, self._gains_args, x, rates, v0, self._memory(), tuple(out))
        self._u_prev = out.u
        self._v_prev = sol.v_rad_s2[:, :, 0].copy()
        self.rate_integral_rad = out.rate_integral
        info = StepInfo(
            solve_time_s=sol.solve_time_s,
            iterations=iterations,
            status=status,
            rate_cmd_rad_s=rates[:, 0, :].copy(),
            extra={"v_rad_s2": out.v_cmd, "di_saturated": out.saturated, "mpc_axis_status": sol.status},
        )
        return out.u.copy(), info


def rate_mpc_from_options(options: Mapping[str, Any], **common: Any) -> RateMPC:
    """A :class:`RateMPC` from one flat mapping of ``[mpc]`` settings, gains and ``input_delay_s``.

    ``common`` are the other keyword arguments (``params``, ``env``, ``n_members``,
    ``dt_s``); a name that is none of these raises ``TypeError``.
    """
    rest = dict(options)
    mpc = {f.name: rest.pop(f.name) for f in fields(MPCSettings) if f.name in rest}
    gains = {f.name: rest.pop(f.name) for f in fields(RateMPCGains) if f.name in rest}
    return RateMPC(**common, **rest, mpc=MPCSettings(**mpc), gains=RateMPCGains(**gains))
