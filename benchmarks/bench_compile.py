"""First-run compile time of the README's first command, with and without the second compiling process.

What is measured: ``uav-jsbsim run missions/formation_obstacle.toml`` (the
first ``--duration`` simulated seconds) in a fresh process with an empty numba
cache folder, its ``kernel_warmup_s`` from summary.json: the wall time from the
start of the run to the first tick, which is all compiling on a cold cache.

Two ways, interleaved ``--reps`` times so a slow spell of the shared machine
falls on both:

``one CPU``
    the process pinned to one CPU (``taskset``): :mod:`uav_jsbsim.kernels.aside`
    starts no second process, every kernel compiles in this one, one after the other;
``two CPUs``
    as a user runs it on the two-core machines: the guidance laws compile in a
    second process while this one compiles the controller, the log formatter
    and the checks.

``ratio`` is each repetition's two-CPU time over its one-CPU time (median).
Run: ``python -m benchmarks.bench_compile [--reps 2] [--duration 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "formation_obstacle.toml"


def cold_compile_s(cpus: str, duration_s: float) -> float:
    """``kernel_warmup_s`` of one run on an empty cache folder, pinned to ``cpus`` (taskset list)."""
    work = Path(tempfile.mkdtemp(prefix="uav_jsbsim-bench-compile-"))
    try:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "cache"), "JSBSIM_DEBUG": "0", "MPLBACKEND": "Agg"}
        cmd = ["taskset", "-c", cpus, sys.executable, "-m", "uav_jsbsim", "run", str(MISSION)]
        cmd += ["--out", str(work / "run"), "--quiet", "--set", f"sim.duration_s={duration_s}"]
        subprocess.run(cmd, env=env, check=False, capture_output=True)  # a 2 s run times out: exit 1
        return float(json.loads((work / "run" / "summary.json").read_text())["kernel_warmup_s"])
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds flown (s)")
    args = ap.parse_args(argv)
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        raise SystemExit("bench_compile needs two CPUs")
    one, two = [], []
    for _ in range(args.reps):
        one.append(cold_compile_s(str(cpus[0]), args.duration))
        two.append(cold_compile_s(f"{cpus[0]},{cpus[1]}", args.duration))
    ratios = [b / a for a, b in zip(one, two, strict=True)]
    print("| first-run compile (formation_obstacle) | one CPU s | two CPUs s | ratio |")
    print("|---|---|---|---|")
    print(
        f"| median of {args.reps} (range) | {statistics.median(one):.0f} ({min(one):.0f}-{max(one):.0f}) "
        f"| {statistics.median(two):.0f} ({min(two):.0f}-{max(two):.0f}) | {statistics.median(ratios):.2f} |"
    )


if __name__ == "__main__":
    main()
