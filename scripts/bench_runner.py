"""Closed-loop cost of a swarm mission, as a multiple of raw JSBSim stepping.

What is measured: :func:`uav_jsbsim.sim.runner.run_mission` (``progress=False,
plots=False``) on a ``missions/swarm.toml``-like mission built in code: a
leader on the swarm mission's waypoints and F followers in a grid of slots
behind it (50 m apart, in the leader's heading frame), DI + MPC (horizon 10),
LOS guidance and the formation/avoidance laws every 4 steps, the swarm's two
obstacles, logging every 20 steps, ``--duration`` simulated seconds (default
10 s) at dt = 0.005 s, flown once on the JSBSim backend and once on the twin
backend (AB2). With F followers there are N = F + 1 members.

Columns (medians over ``--reps`` repetitions; every repetition flies every F
on both backends, each F preceded by its baseline, so the runs are
interleaved):

``wall/sim``
    wall seconds of the run loop (``RunResult.wall_time_s``: from the first
    tick to the last, logging included) per simulated second; below 1 is faster
    than real time.
``us/mstep``
    the same loop time per member-step, microseconds.
``raw us``
    the baseline: raw JSBSim stepping of the same N in the same process run
    (N bare ``FGFDMExec``, configured as the backend does, four command writes
    and ``run()`` per member, no read-back; see ``bench_stepping.py``).
``x raw``
    us/mstep divided by raw us: the closed-loop overhead factor. For the JSBSim
    backend it is the cost of guidance + DI-MPC + logging + state I/O on top of
    the physics (1.0 would be free); ``raw share`` is its inverse, the fraction
    of the loop spent in JSBSim proper. For the twin it compares the whole
    Python loop with what JSBSim alone would have cost.
``setup s``
    ``run_mission`` call time minus the loop (backend construction, trims,
    controller set-up, summary writing), per run; not in the ratios.

Below the table the loop time per tick is fitted as ``a + b N``: ``a`` is the
fixed cost of a tick whatever the member count (Python and numpy call
overhead of the vectorised controller and laws), ``b`` the cost of one more
member, also shown as a multiple of the raw JSBSim slope (the marginal
closed-loop overhead factor). ``spread`` is the larger (max - min) / median of
the run's and the baseline's repetitions: a hint of how noisy the machine was.

Absolute times depend on the (shared, noisy) machine; read the ratios.
``--profile`` adds a cProfile breakdown of one run with F = 20 followers on
each backend (top 10 functions by own time); profiling inflates Python-heavy
code, so use it for where the time goes, not for how much.

Usage::

    python scripts/bench_runner.py             # F = 2 6 20 50, 10 s missions, < 2 min on 2 cores
    python scripts/bench_runner.py --quick     # F = 2 6 20, 2 s missions, < 30 s
    python scripts/bench_runner.py --profile   # also where the time goes at F = 20
"""

from __future__ import annotations

import argparse
import cProfile
import math
import os
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ["JSBSIM_DEBUG"] = "0"  # before jsbsim is imported anywhere
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_stepping, next to this file

import numpy as np
from bench_stepping import DT_S, RawJSBSim, initial_conditions, level_trims, timed

from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim
from uav_jsbsim.mission import Mission, mission_from_dict
from uav_jsbsim.sim.runner import run_mission

FULL_FOLLOWERS = (2, 6, 20, 50)
QUICK_FOLLOWERS = (2, 6, 20)
PROFILE_FOLLOWERS = 20
SLOT_SPACING_M = 50.0
BACKENDS = ("jsbsim", "twin")
#: raw-baseline steps per repetition (the raw path is cheap; 1000 steps is plenty)
RAW_STEPS = 1000


def swarm_mission(n_followers: int, backend: str, duration_s: float) -> Mission:
    """Leader + ``n_followers`` in a grid of slots behind it, as ``missions/swarm.toml``."""
    cols = math.ceil(math.sqrt(n_followers))
    members = [
        {
            "name": "lead",
            "initial_position_m": [0.0, 0.0, -50.0],
            "waypoints_m": [[1500.0, 0.0, -50.0], [2800.0, 900.0, -50.0], [4300.0, 900.0, -50.0]],
        }
    ]
    for j in range(n_followers):
        row, col = divmod(j, cols)
        # [forward, right, down] in the leader's heading frame; the leader starts heading north,
        # so the initial NED position of each follower is its slot.
        slot = [-SLOT_SPACING_M * (row + 1), SLOT_SPACING_M * (col - (cols - 1) / 2), 0.0]
        members.append({"name": f"f{j + 1}", "initial_position_m": slot, "leader": 0, "slot_offset_m": slot})
    return mission_from_dict(
        {
            "name": f"bench_swarm_{n_followers}",
            "sim": {"backend": backend, "duration_s": duration_s, "dt_s": DT_S, "h_ref_m": 1000.0},
            "controller": {"kind": "di_mpc"},
            "mpc": {"horizon": 10},
            "reference": {"kind": "waypoints"},
            "formation": {
                "slot_frame": "heading",
                "follower_correction": "waypoint",
                "obstacle_trigger_m": 250.0,
                "d0_m": 30.0,
            },
            "members": members,
            "obstacles": [
                {"position_m": [1000.0, 330.0, -50.0], "safety_radius_m": 40.0},
                {"position_m": [3500.0, 600.0, -50.0], "safety_radius_m": 40.0},
            ],
            "logging": {"every_n_steps": 20, "plots": False},
        }
    )


def fly(mission: Mission) -> tuple[float, float, int, str]:
    """Run a mission in a temporary folder: (loop wall s, call wall s, steps, status)."""
    with tempfile.TemporaryDirectory(prefix="bench_runner_") as out:
        t0 = time.perf_counter()
        res = run_mission(mission, out, progress=False, plots=False)
        call = time.perf_counter() - t0
    return res.wall_time_s, call, res.steps, res.status.value


def raw_per_member_step(raw: RawJSBSim, x0, u0, steps: int) -> float:
    raw.reset(x0, u0)
    return timed(lambda: raw.step_many(steps)) / (steps * len(raw.fdms))


def measure(followers, duration_s: float, reps: int) -> list[dict]:
    """Median loop time per member-step for each (F, backend), with the raw baseline of the same N.

    Each repetition flies every F on both backends, each preceded by its raw
    baseline, so a slow spell of the machine hits all of them alike.
    """
    trim_jsbsim = level_trims()[0]
    setups = {}
    for nf in followers:
        n = nf + 1
        raw = RawJSBSim(n, DT_S)
        x0, u0 = initial_conditions(n, trim_jsbsim)
        raw_per_member_step(raw, x0, u0, 20)  # warm-up
        setups[nf] = (raw, x0, u0, {b: swarm_mission(nf, b, duration_s) for b in BACKENDS})
    raw_s: dict[int, list[float]] = {nf: [] for nf in followers}
    loop = {(nf, b): [] for nf in followers for b in BACKENDS}
    setup = {(nf, b): [] for nf in followers for b in BACKENDS}
    steps: dict[tuple[int, str], int] = {}
    status = {(nf, b): set() for nf in followers for b in BACKENDS}
    for _ in range(reps):
        for nf, (raw, x0, u0, missions) in setups.items():
            raw_s[nf].append(raw_per_member_step(raw, x0, u0, RAW_STEPS))
            for b in BACKENDS:
                wall, call, k, st = fly(missions[b])
                loop[nf, b].append(wall / (k * (nf + 1)))
                setup[nf, b].append(call - wall)
                steps[nf, b] = k
                status[nf, b].add(st)
    rows = []
    for nf in followers:
        n = nf + 1
        raw_med = statistics.median(raw_s[nf])
        for b in BACKENDS:
            per = statistics.median(loop[nf, b])
            rows.append(
                {
                    "followers": nf,
                    "n": n,
                    "backend": b,
                    "steps": steps[nf, b],
                    "status": ",".join(sorted(status[nf, b])),
                    "per_member_step_s": per,
                    "wall_per_sim_s": per * n / DT_S,
                    "raw_s": raw_med,
                    "ratio": per / raw_med,
                    "setup_s": statistics.median(setup[nf, b]),
                    "spread": (max(loop[nf, b]) - min(loop[nf, b])) / per,
                    "raw_spread": (max(raw_s[nf]) - min(raw_s[nf])) / raw_med,
                }
            )
    return rows


def print_table(rows: list[dict], duration_s: float, reps: int) -> None:
    print(
        f"Closed loop (run_mission, DI + MPC horizon 10, guidance every 4 steps, log every 20), "
        f"{duration_s:g} s missions at dt = {DT_S} s, median of {reps} reps"
    )
    print("x raw = closed-loop us per member-step / raw JSBSim stepping of the same N (same run)\n")
    head = (
        f"{'F':>3} {'N':>3} {'backend':>7} {'wall/sim':>8} {'us/mstep':>9} {'raw us':>7} {'x raw':>6} "
        f"{'raw share':>9} {'setup s':>7} {'spread':>6} {'status':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        share = f"{100 / r['ratio']:>8.1f}%" if r["backend"] == "jsbsim" else f"{'-':>9}"
        spread = max(r["spread"], r["raw_spread"])
        print(
            f"{r['followers']:>3} {r['n']:>3} {r['backend']:>7} {r['wall_per_sim_s']:>8.3f} "
            f"{r['per_member_step_s'] * 1e6:>9.1f} {r['raw_s'] * 1e6:>7.2f} {r['ratio']:>6.1f} "
            f"{share} {r['setup_s']:>7.2f} {100 * spread:>5.0f}% {r['status']:>9}"
        )
    ns = sorted({r["n"] for r in rows})
    if len(ns) >= 2:
        print("\nPer-tick loop time fitted as a + b N (least squares over the N above):")
        raw_b = np.polyfit(ns, [next(r["raw_s"] * r["n"] for r in rows if r["n"] == n) for n in ns], 1)[0]
        for b in BACKENDS:
            sel = [r for r in rows if r["backend"] == b]
            slope, icpt = np.polyfit([r["n"] for r in sel], [r["per_member_step_s"] * r["n"] for r in sel], 1)
            print(
                f"  {b:>6}: a = {icpt * 1e6:7.1f} us per tick (fixed), b = {slope * 1e6:5.1f} us per member "
                f"= {slope / raw_b:4.1f} x the raw JSBSim slope ({raw_b * 1e6:.1f} us per member)"
            )
    short = [r for r in rows if r["steps"] < round(duration_s / DT_S)]
    if short:
        print(f"\nnote: {len(short)} run(s) ended before {duration_s:g} s; per-step numbers still hold")


def _where(filename: str, lineno: int, func: str) -> str:
    if filename == "~":  # built-in / C function
        return func
    p = Path(filename)
    parts = p.parts
    for anchor in ("uav_jsbsim", "site-packages"):
        if anchor in parts:
            i = len(parts) - 1 - parts[::-1].index(anchor)
            rel = Path(*parts[i + (anchor == "site-packages") :])
            return f"{func} ({rel}:{lineno})"
    return f"{func} ({p.name}:{lineno})"


#: (label, file suffix, function name) of the run's parts, for the cumulative breakdown
_PARTS = (
    ("backend.step (physics + state I/O)", "backends/{backend}_backend.py", "step"),
    ("controller.step (DI + MPC)", "uav_jsbsim/control/", "step"),
    ("references (guidance + formation laws)", "uav_jsbsim/sim/runner.py", "update"),
    ("logging (_log rows + CSV flush)", "uav_jsbsim/sim/runner.py", "_log"),
    ("", "uav_jsbsim/sim/logger.py", "flush"),
    ("setup (backend, trims, controller)", "uav_jsbsim/sim/runner.py", "build_backend"),
    ("", "uav_jsbsim/sim/runner.py", "initial_conditions"),
    ("", "uav_jsbsim/sim/wiring.py", "controller_for_mission"),
    ("summary (write_outputs)", "uav_jsbsim/sim/summary.py", "write_outputs"),
)


def _breakdown(st: pstats.Stats, backend: str, total: float) -> list[tuple[str, float]]:
    """Cumulative time of each part of the run (the outermost matching function of each)."""
    out: list[list] = []
    for label, suffix, func in _PARTS:
        suffix = suffix.format(backend=backend)
        cts = [
            v[3] for (f, _line, fn), v in st.stats.items() if fn == func and suffix in f.replace("\\", "/")
        ]
        ct = max(cts, default=0.0)
        if label:
            out.append([label, ct])
        else:
            out[-1][1] += ct
    out.append(["rest of run_mission (loop checks, arrays)", total - sum(ct for _, ct in out)])
    return [(label, ct) for label, ct in out]


def profile(duration_s: float, top: int = 10) -> None:
    n = PROFILE_FOLLOWERS + 1
    for b in BACKENDS:
        mission = swarm_mission(PROFILE_FOLLOWERS, b, duration_s)
        fly(mission)  # warm-up (imports, caches)
        prof = cProfile.Profile()
        with tempfile.TemporaryDirectory(prefix="bench_runner_prof_") as out:
            prof.enable()
            res = run_mission(mission, out, progress=False, plots=False)
            prof.disable()
        st = pstats.Stats(prof)
        total = st.total_tt
        print(
            f"\ncProfile, {b} backend, F = {PROFILE_FOLLOWERS} followers (N = {n}), {res.steps} steps: "
            f"{total:.2f} s profiled (whole run_mission call, setup and summary included); "
            f"top {top} by own time"
        )
        head = f"{'tottime s':>9} {'share':>6} {'ncalls':>9} {'us/call':>8} {'cumtime s':>9}  function"
        print(head)
        print("-" * 100)
        entries = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
        for (filename, lineno, func), (_cc, nc, tt, ct, _callers) in entries:
            print(
                f"{tt:>9.3f} {100 * tt / total:>5.1f}% {nc:>9} {1e6 * tt / nc:>8.2f} {ct:>9.3f}  "
                f"{_where(filename, lineno, func)}"
            )
        call = max(v[3] for (f, _l, fn), v in st.stats.items() if fn == "run_mission")
        print(f"\nwhere the time goes (cumulative, share of the {call:.2f} s run_mission call):")
        for label, ct in _breakdown(st, b, call):
            print(f"  {ct:>7.3f} s {100 * ct / call:>5.1f}%  {label}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"F in {QUICK_FOLLOWERS}, 2 s missions, 3 reps")
    ap.add_argument("--followers", type=int, nargs="+", help=f"follower counts (default {FULL_FOLLOWERS})")
    ap.add_argument("--duration", type=float, help="simulated seconds per run (default 10, quick 2)")
    ap.add_argument("--reps", type=int, default=3, help="repetitions, median reported (default 3)")
    ap.add_argument(
        "--profile", action="store_true", help=f"cProfile one run per backend at F = {PROFILE_FOLLOWERS}"
    )
    args = ap.parse_args()
    quiet_jsbsim()
    followers = tuple(args.followers or (QUICK_FOLLOWERS if args.quick else FULL_FOLLOWERS))
    duration = args.duration or (2.0 if args.quick else 10.0)
    rows = measure(followers, duration, args.reps)
    print_table(rows, duration, args.reps)
    if args.profile:
        profile(duration)


if __name__ == "__main__":
    main()
