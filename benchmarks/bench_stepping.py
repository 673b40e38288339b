"""Per-member-step cost of the physics paths, as ratios to raw JSBSim stepping.

What is measured (all members fly wings-level from a trim at 25 m/s, 50 m above
the mission-frame origin, with the constant trim command, so every member flies
level for the whole measurement):

``raw``
    N ``jsbsim.FGFDMExec`` instances configured exactly as
    :class:`~uav_jsbsim.backends.jsbsim_backend.JSBSimBackend` configures them
    (flat-earth planet file, point-mass gravity, same dt, Adams-Bashforth 2 for
    rates and positions, same atmosphere offset). Each step writes the four
    command properties through cached property nodes and calls ``fdm.run()``;
    no state is read back. This is the floor: JSBSim's own cost plus the
    minimum of Python needed to drive it.
``backend``
    ``JSBSimBackend.step(u)``: the same commands written, ``run()``, and the
    12-state read back into the (N, 12) array (unit conversion, ECEF -> NED).
``twin-ab2`` / ``twin-rk4``
    ``TwinBackend.step(u)`` with the Adams-Bashforth 2 (one derivative call per
    step) and RK4 (four) integrators: AB2 in still air is one compiled call for
    all members when numba is in use (``UAV_JSBSIM_JIT``), RK4 is vectorised over
    the members with numpy.

Every path is timed for ``--steps`` steps, ``--reps`` times, all paths and
all N interleaved within each repetition (a slow spell of the machine hits
them alike); the table shows the median of the repetitions. Times are
microseconds of CPU time per member-step (the process's CPU time of a step
divided by N: on a shared machine the wall clock also counts waiting for a core). Read the
ratios, not the absolute numbers (the machine is shared): ``backend/raw`` is
the harness overhead of the JSBSim backend (1.0 = free), ``ab2/raw`` and
``rk4/raw`` what the Python twin costs relative to JSBSim (below 1 = the twin
is cheaper). The scaling table divides each path's per-member cost at N by
its cost at the smallest N (1.0 = perfectly linear in N; below 1 = a fixed
per-step overhead amortised over the members, as in the vectorised twin).
``spread`` is the largest (max - min) / median over the paths' repetitions at
that N: a hint of how noisy the machine was.

A check at the end confirms that ``raw`` and ``backend`` flew the same
trajectory (same physics, so the comparison is fair) and that the flight stayed
level.

Usage::

    python -m benchmarks.bench_stepping            # N = 1 2 8 32 64, < 2 min on 2 cores
    python -m benchmarks.bench_stepping --quick    # N = 1 8 64, fewer steps, < 30 s
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import time
from collections.abc import Callable

os.environ["JSBSIM_DEBUG"] = "0"  # before jsbsim is imported anywhere

import numpy as np

from uav_jsbsim.analysis.trim import Trim, trim
from uav_jsbsim.backends.jsbsim_backend import (
    FT_M,
    EarthOptions,
    JSBSimBackend,
    command_nodes,
    create_fdm,
    mission_frame,
    quiet_jsbsim,
    set_initial_condition,
)
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.state import VT, Z

DT_S = 0.005
AIRSPEED_M_S = 25.0
Z_DOWN_M = -50.0
SPACING_M = 100.0  # members side by side, 100 m apart in east
FULL_NS = (1, 2, 8, 32, 64)
QUICK_NS = (1, 8, 64)
PATHS = ("raw", "backend", "twin-ab2", "twin-rk4")


class RawJSBSim:
    """N bare FGFDMExec instances, set up as JSBSimBackend does (flat earth, ab2)."""

    def __init__(self, n_members: int, dt_s: float = DT_S, *, integrator: str = "ab2") -> None:
        earth = EarthOptions()  # JSBSimBackend's default: flat, origin at 0/0, 1000 m
        self.frame = mission_frame(earth)
        # The same builder JSBSimBackend uses, so the floor is configured identically.
        self.fdms = [create_fdm("aerosonde", dt_s, earth, integrator) for _ in range(n_members)]
        self.cmd_nodes = [command_nodes(fdm) for fdm in self.fdms]
        self._plan: list[tuple] = []

    def reset(self, x0: np.ndarray, u0: np.ndarray) -> None:
        """Initial conditions as ``JSBSimBackend``; ``u0`` is also the command flown."""
        self._plan = []
        for fdm, nodes, x, u in zip(self.fdms, self.cmd_nodes, x0, u0, strict=True):
            set_initial_condition(fdm, self.frame, x, u, nodes)
            cmd = tuple(float(v) for v in u)
            self._plan.append((fdm.run, *(node.set_double_value for node in nodes), *cmd))

    def step_many(self, steps: int) -> None:
        """``steps`` lockstep steps: per member, 4 command writes and ``run()``."""
        plan = self._plan
        for _ in range(steps):
            for run, s0, s1, s2, s3, c0, c1, c2, c3 in plan:
                s0(c0)
                s1(c1)
                s2(c2)
                s3(c3)
                run()

    def airspeed_m_s(self) -> np.ndarray:
        return np.array([fdm["velocities/vt-fps"] * FT_M for fdm in self.fdms])

    def altitude_m(self) -> np.ndarray:
        return np.array([fdm["position/h-sl-ft"] * FT_M for fdm in self.fdms])


def level_trims() -> tuple[Trim, Trim]:
    """Trim at 25 m/s, 50 m above the origin, on JSBSim and on the twin (each its own)."""
    with JSBSimBackend(1, DT_S) as b:
        tj = trim(b, AIRSPEED_M_S, z_down_m=Z_DOWN_M, name="jsbsim")
    tt = trim(TwinBackend(1, DT_S), AIRSPEED_M_S, z_down_m=Z_DOWN_M, name="twin")
    return tj, tt


def initial_conditions(n: int, tr: Trim) -> tuple[np.ndarray, np.ndarray]:
    """N members side by side, heading north, all at the trim; the trim command for each."""
    x0 = np.array([tr.state((0.0, SPACING_M * i, Z_DOWN_M), 0.0) for i in range(n)])
    u0 = np.tile(tr.command(), (n, 1))
    return x0, u0


#: The clock of every measurement: this process's CPU time. On a shared machine the wall
#: clock also counts the time spent waiting for a core, which hits every path differently.
CLOCK = time.process_time


def timed(fn: Callable[[], None]) -> float:
    """CPU time (s) of ``fn()`` (:data:`CLOCK`) with the garbage collector off (as timeit does)."""
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        t0 = CLOCK()
        fn()
        return CLOCK() - t0
    finally:
        if gc_was_on:
            gc.enable()


def _stepper(backend, u: np.ndarray, steps: int) -> Callable[[], None]:
    step = backend.step

    def loop() -> None:
        for _ in range(steps):
            step(u)

    return loop


class StepPaths:
    """The four stepping paths for one N, each ready to be reset and timed."""

    def __init__(self, n: int, trims: tuple[Trim, Trim], dt_s: float = DT_S) -> None:
        self.n = n
        self.xj, self.uj = initial_conditions(n, trims[0])
        self.xt, self.ut = initial_conditions(n, trims[1])
        self.raw = RawJSBSim(n, dt_s)
        self.backend = JSBSimBackend(n, dt_s)
        self.ab2 = TwinBackend(n, dt_s, integrator="ab2")
        self.rk4 = TwinBackend(n, dt_s, integrator="rk4")

    def run(self, path: str, steps: int) -> float:
        """Reset ``path`` to the trim and return the wall time (s) of ``steps`` steps."""
        if path == "raw":
            self.raw.reset(self.xj, self.uj)
            return timed(lambda: self.raw.step_many(steps))
        if path == "backend":
            self.backend.reset(self.xj, self.uj)
            return timed(_stepper(self.backend, self.uj, steps))
        twin = self.ab2 if path == "twin-ab2" else self.rk4
        twin.reset(self.xt, self.ut)
        return timed(_stepper(twin, self.ut, steps))

    def close(self) -> None:
        self.backend.close()


def measure(ns, steps: int, reps: int, warmup: int = 20) -> tuple[dict, dict, dict]:
    """Median per-member-step time (s) per (N, path), the spread per N, and the sanity checks.

    Every repetition times every (N, path) once, so that a slow spell of the
    machine hits all of them alike rather than one N or one path.
    """
    trims = level_trims()
    all_paths = {n: StepPaths(n, trims) for n in ns}
    for paths in all_paths.values():
        for p in PATHS:
            paths.run(p, warmup)
    samples: dict[tuple[int, str], list[float]] = {(n, p): [] for n in ns for p in PATHS}
    for _ in range(reps):
        for n, paths in all_paths.items():
            for p in PATHS:
                samples[n, p].append(paths.run(p, steps) / (steps * n))
    med = {key: statistics.median(s) for key, s in samples.items()}
    spread = {n: max((max(s) - min(s)) / med[n, p] for (m, p), s in samples.items() if m == n) for n in ns}
    checks: dict[int, dict[str, float]] = {}
    for n, paths in all_paths.items():
        # Same trajectory for raw and backend (both just flew `steps` steps from the trim)?
        vt_raw = paths.raw.airspeed_m_s()
        checks[n] = {
            "raw_vs_backend_vt": float(np.max(np.abs(vt_raw - paths.backend._x[:, VT]))),
            "dz_backend": float(np.max(np.abs(paths.backend._x[:, Z] - paths.xj[:, Z]))),
            "dvt_backend": float(np.max(np.abs(paths.backend._x[:, VT] - AIRSPEED_M_S))),
            "dz_twin": float(np.max(np.abs(paths.rk4._x[:, Z] - paths.xt[:, Z]))),
            "dvt_twin": float(np.max(np.abs(paths.rk4._x[:, VT] - AIRSPEED_M_S))),
        }
        paths.close()
    return med, spread, checks


def print_tables(ns, med: dict, spread: dict, checks: dict, steps: int, reps: int) -> None:
    us = 1e6
    print(f"Per-member-step CPU time, dt = {DT_S} s, {steps} steps x {reps} reps (median), level trim flight")
    print("ratios against raw JSBSim stepping of the same N, measured in this run\n")
    head = (
        f"{'N':>4} {'raw us':>8} {'backend us':>10} {'ab2 us':>8} {'rk4 us':>8} "
        f"{'backend/raw':>11} {'ab2/raw':>8} {'rk4/raw':>8} {'spread':>7}"
    )
    print(head)
    print("-" * len(head))
    for n in ns:
        raw = med[n, "raw"]
        print(
            f"{n:>4} {raw * us:>8.2f} {med[n, 'backend'] * us:>10.2f} {med[n, 'twin-ab2'] * us:>8.2f} "
            f"{med[n, 'twin-rk4'] * us:>8.2f} {med[n, 'backend'] / raw:>11.2f} "
            f"{med[n, 'twin-ab2'] / raw:>8.2f} {med[n, 'twin-rk4'] / raw:>8.2f} {100 * spread[n]:>6.0f}%"
        )
    n0 = ns[0]
    print(f"\nScaling: per-member cost at N / per-member cost at N = {n0} (1.0 = linear in N)\n")
    head = f"{'N':>4} " + " ".join(f"{p:>9}" for p in PATHS)
    print(head)
    print("-" * len(head))
    for n in ns:
        print(f"{n:>4} " + " ".join(f"{med[n, p] / med[n0, p]:>9.2f}" for p in PATHS))
    worst = {k: max(c[k] for c in checks.values()) for k in next(iter(checks.values()))}
    print(
        "\nChecks (all N, after the last repetition): "
        f"max |VT_raw - VT_backend| = {worst['raw_vs_backend_vt']:.1e} m/s (same physics); "
        f"level flight over {steps * DT_S:g} s: JSBSim |dz| <= {worst['dz_backend']:.1e} m, "
        f"|dVT| <= {worst['dvt_backend']:.1e} m/s; twin (rk4) |dz| <= {worst['dz_twin']:.1e} m, "
        f"|dVT| <= {worst['dvt_twin']:.1e} m/s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"N in {QUICK_NS}, 400 steps x 3 reps")
    ap.add_argument("--ns", type=int, nargs="+", help=f"member counts (default {FULL_NS})")
    ap.add_argument("--steps", type=int, help="steps per repetition (default 1000, quick 400)")
    ap.add_argument("--reps", type=int, help="repetitions, median reported (default 5, quick 3)")
    args = ap.parse_args()
    quiet_jsbsim()
    ns = tuple(args.ns or (QUICK_NS if args.quick else FULL_NS))
    steps = args.steps or (400 if args.quick else 1000)
    reps = args.reps or (3 if args.quick else 5)
    med, spread, checks = measure(ns, steps, reps)
    print_tables(ns, med, spread, checks, steps, reps)


if __name__ == "__main__":
    main()
