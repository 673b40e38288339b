"""INDI-MPC's closed loop against DI-MPC's: a paired ratio of loop CPU time per tick.

What is measured: the run loop (:meth:`uav_jsbsim.sim.loop.Simulation.run`, the log written to
memory) of ``missions/formation_obstacle.toml`` on JSBSim, its first ``--duration`` seconds,
flown with ``controller.kind = "di_mpc"`` and ``"indi_mpc"`` alternately, ``--reps`` times.
Each INDI run is divided by the mean of the DI runs just before and just after it (the pairing
cancels most of a slow spell of the shared machine), and the median of those ratios is printed,
with their range. Below 1: INDI's loop is cheaper. Times are this process's CPU time.

INDI drops the onboard model's moment evaluation and its latency prediction (one Euler step of the
full twin) and adds the read-back of three surface positions from JSBSim and the filters.

    python -m benchmarks.bench_indi --duration 20 --reps 5
"""

from __future__ import annotations

import argparse
import io
import statistics
import time

from uav_jsbsim.mission import Mission, load_mission
from uav_jsbsim.paths import missions_dir
from uav_jsbsim.sim.assemble import assemble

CLOCK = time.process_time


def mission(kind: str, duration_s: float) -> Mission:
    """The formation mission with ``kind``, ``duration_s`` of it, plots off."""
    sets = [f"controller.kind={kind}", f"sim.duration_s={duration_s}", "logging.plots=false"]
    return load_mission(missions_dir() / "formation_obstacle.toml", sets)


def loop_cpu_per_tick(m: Mission) -> float:
    """Loop CPU seconds per tick of one flight of ``m`` (assembly not counted)."""
    sim, _ = assemble(m, None, log_stream=io.StringIO())
    t0 = CLOCK()
    out = sim.run()
    if out.traceback:
        raise RuntimeError(out.traceback)
    return (CLOCK() - t0) / max(out.steps, 1)


def paired_ratios(duration_s: float, reps: int) -> tuple[list[float], list[float], list[float]]:
    """``(ratios, di ticks, indi ticks)``: each INDI tick over the mean of the DI ticks around it."""
    di_m, indi_m = mission("di_mpc", duration_s), mission("indi_mpc", duration_s)
    for k in ("di_mpc", "indi_mpc"):  # load (or compile) the kernels: a one-time cost per process
        loop_cpu_per_tick(mission(k, 0.1))
    before = loop_cpu_per_tick(di_m)
    ratios, di, indi = [], [before], []
    for _ in range(reps):
        t = loop_cpu_per_tick(indi_m)
        after = loop_cpu_per_tick(di_m)
        ratios.append(t / (0.5 * (before + after)))
        indi.append(t)
        di.append(after)
        before = after
    return ratios, di, indi


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    ap.add_argument("--reps", type=int, default=5, help="INDI runs, each between two DI runs (default 5)")
    args = ap.parse_args(argv)
    if not args.duration > 0 or args.reps < 1:
        ap.error("--duration must be positive and --reps at least 1")
    ratios, di, indi = paired_ratios(args.duration, args.reps)
    print(f"formation_obstacle, {args.duration:g} s on JSBSim, {args.reps} paired repetitions (CPU time)")
    print(f"  DI-MPC   loop {1e6 * statistics.median(di):8.1f} us/tick (median)")
    print(f"  INDI-MPC loop {1e6 * statistics.median(indi):8.1f} us/tick (median)")
    lo, hi = min(ratios), max(ratios)
    print(f"  INDI / DI paired ratio {statistics.median(ratios):.3f} (range {lo:.3f}-{hi:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
