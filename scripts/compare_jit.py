"""Fly missions with the compiled kernels and with the numpy code; say whether the logs are the same bits.

The claim of the README's performance section, checkable: each mission is flown twice in
subprocesses, ``UAV_JSBSIM_JIT=off`` (the numpy code) and ``=on`` (the kernels), and the two
``log.csv`` files are compared value by value (the MPC solve-time column, a wall-clock figure, is
left out). Prints one line per mission; exits 1 if any differs or fails.

Usage::

    python scripts/compare_jit.py                          # the shipped missions, 40 s each, on the twin
    python scripts/compare_jit.py --backend jsbsim --duration 260 formation_obstacle.toml
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

MISSIONS = (
    "formation_obstacle.toml", "swarm.toml", "formation_wind.toml", "waypoints.toml",
    "formation_model_error.toml", "rate_tracking.toml", "attitude_hold.toml",
)  # fmt: skip


def fly(mission: str, mode: str, out: Path, backend: str, duration_s: float) -> pd.DataFrame | str:
    """The mission's log with ``UAV_JSBSIM_JIT=mode``, or the error text."""
    exe = Path(sys.executable).with_name("uav-jsbsim")
    cmd = [str(exe), "run", mission, "--out", str(out), "--quiet", "--backend", backend,
           "--set", f"sim.duration_s={duration_s}"]  # fmt: skip
    env = dict(os.environ, UAV_JSBSIM_JIT=mode, JSBSIM_DEBUG="0", MPLBACKEND="Agg")
    run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode not in (0, 1):  # 1: the mission did not complete (timed out): still a log
        return f"exit {run.returncode}: {run.stderr.strip()[-500:]}"
    return pd.read_csv(out / "log.csv")


def differences(a: pd.DataFrame, b: pd.DataFrame) -> list[str]:
    """Columns whose values differ (NaN equals NaN), with the largest difference."""
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return [f"schema or length: {a.shape} vs {b.shape}"]
    out = []
    for c in a.columns:
        if "solve_time" in c:
            continue
        u, v = a[c].to_numpy(), b[c].to_numpy()
        if u.dtype.kind in "fi" and v.dtype.kind in "fi":
            u, v = u.astype(float), v.astype(float)
            same = (u == v) | (np.isnan(u) & np.isnan(v))
            if not same.all():
                out.append(f"{c} (max {np.nanmax(np.abs(u - v)):.3g})")
        elif not (a[c].astype(str) == b[c].astype(str)).all():
            out.append(c)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("missions", nargs="*", default=list(MISSIONS), help="mission files (default: shipped)")
    ap.add_argument("--duration", type=float, default=40.0, help="simulated seconds per mission (default 40)")
    ap.add_argument("--backend", choices=("twin", "jsbsim"), default="twin", help="default twin")
    args = ap.parse_args()
    bad = 0
    with tempfile.TemporaryDirectory(prefix="compare_jit") as tmp:
        for m in args.missions:
            logs = {mode: fly(m, mode, Path(tmp) / f"{Path(m).stem}_{mode}", args.backend, args.duration)
                    for mode in ("off", "on")}  # fmt: skip
            failed = [f"{mode}: {v}" for mode, v in logs.items() if isinstance(v, str)]
            if failed:
                print(f"{m}: FAILED ({'; '.join(failed)})")
                bad += 1
                continue
            diff = differences(logs["off"], logs["on"])
            rows = len(logs["off"])
            verdict = f"identical ({rows} rows)" if not diff else "DIFFERENT: " + ", ".join(diff[:12])
            print(f"{m}: {verdict}")
            bad += bool(diff)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
