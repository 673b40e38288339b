"""Campaign throughput: runs per second on 1 and 2 local workers and on a 2-worker Dask LocalCluster.

What is measured: the same campaign -- ``--runs`` draws of the attitude-hold
mission (``missions/attitude_hold.toml``: attitude DI, no [compare]) with the
truth model's Cm_alpha dispersed by +-20 %, ``--duration`` simulated seconds
each (default 10 s) on ``--backend`` (default JSBSim) -- mapped by each
executor. Each executor is started and warmed up first (its worker processes
exist and have flown one run each), then :meth:`RunExecutor.run` is timed
over all the runs, so the numbers are steady-state throughput, not start-up
(start-up is printed separately). The runs are the campaign's own jobs
(:func:`uav_jsbsim.campaign.prepare`), so each worker flies exactly what
``uav-jsbsim campaign`` would.

Columns: ``runs/s`` (runs divided by the timed wall time; median over
``--reps`` repetitions, the executors interleaved), ``x 1 worker`` (that rate
over the one-worker rate: the speed-up; 2.0 is perfect on 2 cores), ``start
s`` (executor start + warm-up). Absolute times depend on the (shared, noisy)
machine; read the ratios. The last line is the machine itself: the speed-up of
2 over 1 processes of pure-Python arithmetic in the same pool, measured just
before, with the load average -- on a machine other jobs keep busy, no
executor can beat it. The issue's target: 2 local workers >= 1.7x one on an
otherwise idle 2-core machine.

Usage::

    python -m benchmarks.bench_campaign                 # 12 runs x 10 s on JSBSim, ~2 min on 2 cores
    python -m benchmarks.bench_campaign --quick         # 6 runs x 4 s
    python -m benchmarks.bench_campaign --no-dask       # local pool only
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("JSBSIM_DEBUG", "0")

from uav_jsbsim.campaign import campaign_from_dict, prepare
from uav_jsbsim.campaign.executors import DaskExecutor, LocalPool, RunExecutor
from uav_jsbsim.campaign.worker import Job


def jobs_for(runs: int, duration_s: float, backend: str) -> list[Job]:
    spec = campaign_from_dict(
        {
            "mission": "attitude_hold.toml",
            "runs": runs,
            "seed": 1,
            "set": {
                "sim.backend": backend,
                "sim.duration_s": duration_s,
                "sim.linger_s": 0.0,
                "compare.controllers": [],
            },
            "dispersion": [
                {
                    "field": "aircraft.truth_overrides.Cm_alpha",
                    "distribution": "uniform",
                    "relative": True,
                    "low": -0.2,
                    "high": 0.2,
                }
            ],
        },
        Path(tempfile.gettempdir()) / "bench_campaign.toml",
    )
    return [Job(r.run, r.mission) for r in prepare(spec).plan.runs]


def measure(ex: RunExecutor, jobs: list[Job], warmup: list[Job]) -> tuple[float, float]:
    """(start-up + warm-up seconds, runs per second over ``jobs``)."""
    done: list[str] = []
    t0 = time.perf_counter()
    ex.start()
    ex.run(warmup, lambda o: None)
    t1 = time.perf_counter()
    ex.run(jobs, lambda o: done.append(o.status))
    t2 = time.perf_counter()
    ex.close()
    bad = [s for s in done if s != "completed"]
    if len(done) != len(jobs) or bad:
        raise SystemExit(f"{ex.describe()}: {len(done)} outcomes, not completed: {bad}")
    return t1 - t0, len(jobs) / (t2 - t1)


def _burn(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def machine_speedup(n: int = 4_000_000) -> float:
    """Tasks/s of 2 over 1 processes of pure-Python arithmetic (what the machine gives right now)."""
    from concurrent.futures import ProcessPoolExecutor

    rates = []
    for w in (1, 2):
        with ProcessPoolExecutor(w) as ex:
            list(ex.map(_burn, [1000] * w))
            t = time.perf_counter()
            list(ex.map(_burn, [n] * 4))
            rates.append(4 / (time.perf_counter() - t))
    return rates[1] / rates[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=12, help="runs timed per executor (default 12)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--backend", choices=("jsbsim", "twin"), default="jsbsim")
    ap.add_argument("--quick", action="store_true", help="6 runs of 4 s")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    ap.add_argument("--reps", type=int, default=1, help="repetitions, executors interleaved (default 1)")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.duration = 6, 4.0
    jobs = jobs_for(args.runs, args.duration, args.backend)
    warm = [Job(j.run, j.mission) for j in jobs[:2]]
    print(f"{args.runs} runs of attitude_hold, {args.duration:g} s simulated each on {args.backend}; "
          f"{os.cpu_count()} cores")  # fmt: skip

    def executors() -> list[tuple[str, RunExecutor]]:
        out: list[tuple[str, RunExecutor]] = [
            ("local, 1 worker", LocalPool(1)),
            ("local, 2 workers", LocalPool(2)),
        ]
        if not args.no_dask:
            try:
                out.append(("Dask LocalCluster, 2 workers", DaskExecutor(workers=2)))
            except Exception as exc:  # distributed not installed
                print(f"  (no Dask: {exc})")
        return out

    machine = machine_speedup()
    results: dict[str, list[tuple[float, float]]] = {}
    for _ in range(max(1, args.reps)):
        for name, ex in executors():
            results.setdefault(name, []).append(
                measure(ex, jobs, warm[: 1 if name.endswith("1 worker") else 2])
            )
    print(f"  {'executor':30s} {'runs/s':>8s} {'x 1 worker':>11s} {'start s':>8s}")
    base = None
    for name, reps in results.items():
        rate = statistics.median(r for _, r in reps)
        start_s = statistics.median(s for s, _ in reps)
        base = base or rate
        print(f"  {name:30s} {rate:8.3f} {rate / base:11.2f} {start_s:8.2f}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"  machine: 2 vs 1 processes of pure-Python arithmetic {machine:.2f}x (load average {load:.1f})")


if __name__ == "__main__":
    main()
