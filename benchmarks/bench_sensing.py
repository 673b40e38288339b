"""Cost of flying on sensors and the EKF, as a multiple of flying on the truth (paired ratio).

``missions/formation_obstacle.toml`` (truth) and ``missions/formation_sensors.toml`` (the same
mission on Beard & McLain sensors and one EKF per member) are flown for their first
``--duration`` seconds on JSBSim, alternately, ``--reps`` times; each sensing run's loop CPU
time is divided by the mean of the truth runs just before and after it, and the median of these
paired ratios is printed (a slow spell of the shared machine cancels in each pair).

    python -m benchmarks.bench_sensing --duration 30 --reps 3
"""

from __future__ import annotations

import argparse
import statistics

from benchmarks.bench_runner import fly
from uav_jsbsim.mission import load_mission
from uav_jsbsim.paths import missions_dir


def measure(duration_s: float, reps: int) -> dict:
    """Loop CPU seconds of the truth and sensing runs, and the paired ratios."""
    over = [f"sim.duration_s={duration_s}", "logging.plots=false"]
    truth = load_mission(missions_dir() / "formation_obstacle.toml", over)
    sensing = load_mission(missions_dir() / "formation_sensors.toml", over)
    fly(sensing)  # compile or load the sensing kernels outside the measurement
    t = [fly(truth)[0]]
    s, ratios = [], []
    for _ in range(reps):
        s.append(fly(sensing)[0])
        t.append(fly(truth)[0])
        ratios.append(s[-1] / (0.5 * (t[-2] + t[-1])))
    return {"truth_s": t, "sensing_s": s, "ratios": ratios, "median_ratio": statistics.median(ratios)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per run (default 30)")
    ap.add_argument(
        "--reps", type=int, default=3, help="sensing runs, each between two truth runs (default 3)"
    )
    a = ap.parse_args(argv)
    r = measure(a.duration, a.reps)
    print(f"formation, {a.duration:g} s on JSBSim, loop CPU s: truth {[round(v, 2) for v in r['truth_s']]}, "
          f"sensors + EKF {[round(v, 2) for v in r['sensing_s']]}")  # fmt: skip
    print(f"sensors + EKF / truth (paired): median {r['median_ratio']:.3f}, "
          f"range {min(r['ratios']):.3f}-{max(r['ratios']):.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
