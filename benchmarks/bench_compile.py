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

``ratio`` is each repetition's two-CPU time over its one-CPU time (median). ``CPU s`` is the
processor time (user + sys) of the whole run, its second process included (imports and the few
simulated seconds too): on a shared machine it moves less than the wall time.
Run: ``python -m benchmarks.bench_compile [--reps 2] [--duration 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "formation_obstacle.toml"


def _children_cpu_s() -> float:
    """User + sys seconds of this process's finished children (and theirs)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cold_compile_s(cpus: str, duration_s: float) -> tuple[float, float]:
    """``kernel_warmup_s`` and the CPU seconds of one run on an empty cache folder, pinned to ``cpus``."""
    work = Path(tempfile.mkdtemp(prefix="uav_jsbsim-bench-compile-"))
    try:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(work / "cache"), "JSBSIM_DEBUG": "0", "MPLBACKEND": "Agg"}
        cmd = ["taskset", "-c", cpus, sys.executable, "-m", "uav_jsbsim", "run", str(MISSION)]
        cmd += ["--out", str(work / "run"), "--quiet", "--set", f"sim.duration_s={duration_s}"]
        cpu0 = _children_cpu_s()
        subprocess.run(cmd, env=env, check=False, capture_output=True)  # a 2 s run times out: exit 1
        cpu_s = _children_cpu_s() - cpu0
        return float(json.loads((work / "run" / "summary.json").read_text())["kernel_warmup_s"]), cpu_s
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
    one, two, cpu_one, cpu_two = [], [], [], []
    for _ in range(args.reps):
        for cpu_list, walls, cpus_s in ((str(cpus[0]), one, cpu_one), (f"{cpus[0]},{cpus[1]}", two, cpu_two)):
            wall_s, cpu_s = cold_compile_s(cpu_list, args.duration)
            walls.append(wall_s)
            cpus_s.append(cpu_s)
    ratios = [b / a for a, b in zip(one, two, strict=True)]

    def cell(v: list[float]) -> str:
        return f"{statistics.median(v):.0f} ({min(v):.0f}-{max(v):.0f})"

    print("| first-run compile (formation_obstacle) | one CPU s | two CPUs s | ratio | CPU s one / two |")
    print("|---|---|---|---|---|")
    print(
        f"| median of {args.reps} (range) | {cell(one)} | {cell(two)} | {statistics.median(ratios):.2f} "
        f"| {cell(cpu_one)} / {cell(cpu_two)} |"
    )


if __name__ == "__main__":
    main()
