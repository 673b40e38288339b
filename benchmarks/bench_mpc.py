"""Per-step cost of the rate MPC's solver paths, as ratios to the closed-form LQ solution.

Runs the MPC in closed loop on its own prediction model (three DI-linearised
integrator axes per member) for two references: one that keeps every
constraint inactive (so every path is the closed form) and a square wave
beyond the rate bounds (so QPs are solved on most steps). The baseline is the
unconstrained closed-form LQ plan (one batched matrix product) measured in the
same run; every path's mean per-step time is printed in microseconds and as a
multiple of that baseline.

Usage::

    python -m benchmarks.bench_mpc [--members 1] [--steps 200] [--horizons 10 20 200]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import qpsolvers

from uav_jsbsim.control.base import STATUS_FALLBACK, STATUS_SOLVED
from uav_jsbsim.control.mpc import IntegratorMPC

TS_S = 0.005


def reference(kind: str, n_members: int, k: int, horizon: int) -> np.ndarray:
    """(N, 3, n) references r_{k+1} .. r_{k+n} for scenario ``kind``."""
    t = (k + 1 + np.arange(horizon)) * TS_S
    phase = np.arange(n_members)[:, None] * 0.013  # members a little out of step
    if kind == "inactive":
        base = 0.2 * np.sin(2.0 * np.pi * 0.5 * (t[None, :] + phase))
        return np.stack([base, 0.5 * base, 0.5 * base], axis=1)
    square = np.where(((t[None, :] + phase) % 0.6) < 0.3, 1.0, -1.0)
    return np.stack([3.0 * square, 1.5 * square, 1.5 * square], axis=1)


def run(solver: str, kind: str, horizon: int, n_members: int, n_steps: int) -> dict[str, float]:
    """Mean per-step solve time (s) and solver statistics of one path."""
    mpc = IntegratorMPC(n_members=n_members, horizon=horizon, ts_s=TS_S, solver=solver)
    omega = np.zeros((n_members, 3))
    v_prev = np.zeros((n_members, 3))
    times, qp_share, iters, fallbacks = [], [], [], 0
    for k in range(n_steps):
        ref = reference(kind, n_members, k, horizon)
        t0 = time.perf_counter()
        sol = mpc.solve(omega, ref, v_prev)
        times.append(time.perf_counter() - t0)
        qp = sol.status == STATUS_SOLVED
        qp_share.append(qp.mean())
        iters.append(sol.iterations[qp].mean() if qp.any() else 0.0)
        fallbacks += int((sol.status == STATUS_FALLBACK).sum())
        v_prev = sol.v_rad_s2[:, :, 0]
        omega = omega + TS_S * v_prev
    return {
        "time_s": float(np.mean(times)),
        "qp_share": float(np.mean(qp_share)),
        "iters": float(np.mean(iters)),
        "fallbacks": fallbacks,
    }


def baseline(horizon: int, n_members: int, n_steps: int) -> float:
    """Mean time (s) of the unconstrained closed-form LQ plan alone."""
    mpc = IntegratorMPC(n_members=n_members, horizon=horizon, ts_s=TS_S, solver="closed_form")
    omega = np.zeros((n_members, 3))
    refs = [reference("active", n_members, k, horizon) for k in range(n_steps)]
    t0 = time.perf_counter()
    for ref in refs:
        mpc.unconstrained(omega, ref)
    return (time.perf_counter() - t0) / n_steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=1, help="members solved per step (default 1)")
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps per measurement")
    ap.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 200])
    args = ap.parse_args()
    warnings.filterwarnings("ignore", message="The default value of raise_error")  # qpsolvers -> OSQP

    solvers = ["closed_form", "daqp", "osqp"] + [
        f"qpsolvers:{s}" for s in sorted(qpsolvers.available_solvers)
    ]
    print(f"MPC per-step cost, {args.members} member(s) x 3 axes, Ts = {TS_S} s, {args.steps} steps")
    print("ratio = mean step time / unconstrained closed-form LQ plan (same run)\n")
    cols = (("n_h", 4), ("reference", 9), ("solver", 16), ("us/step", 10), ("ratio", 8), ("QP share", 9))
    header = " ".join(f"{name:>{width}}" for name, width in cols) + f" {'iters':>7}"
    print(header)
    print("-" * len(header))
    for horizon in args.horizons:
        base_s = baseline(horizon, args.members, args.steps)
        lq = f"{horizon:>4} {'-':>9} {'LQ closed form':>16} {base_s * 1e6:>10.1f} {1.0:>8.2f}"
        print(f"{lq} {'-':>9} {'-':>7}")
        for kind in ("inactive", "active"):
            for solver in solvers:
                r = run(solver, kind, horizon, args.members, args.steps)
                note = f"  ({r['fallbacks']} fallbacks)" if r["fallbacks"] and solver != "closed_form" else ""
                print(
                    f"{horizon:>4} {kind:>9} {solver:>16} {r['time_s'] * 1e6:>10.1f} "
                    f"{r['time_s'] / base_s:>8.2f} {r['qp_share']:>9.2f} {r['iters']:>7.1f}{note}"
                )
        print()


if __name__ == "__main__":
    main()
