"""Closed-loop cost of a swarm mission, as a multiple of raw JSBSim stepping.

What is measured: the run loop (:meth:`uav_jsbsim.sim.loop.Simulation.run` of
the simulation :func:`uav_jsbsim.sim.assemble.assemble` builds, the log written
to memory) of two kinds of mission:

1. ``missions/formation_obstacle.toml`` itself (the paper's two-UAV formation
   with the obstacle, DI + MPC, guidance every 4 steps, log every 20), its
   first ``--formation-duration`` seconds on JSBSim: the real-time factor and
   the loop cost as a multiple of raw JSBSim stepping of the same two aircraft;
2. a ``missions/swarm.toml``-like mission built in code: a
leader on the swarm mission's waypoints and F followers in a grid of slots
behind it (50 m apart, in the leader's heading frame), DI + MPC (horizon 10),
LOS guidance and the formation/avoidance laws every 4 steps, the swarm's two
obstacles, logging every 20 steps, ``--duration`` simulated seconds (default
10 s) at dt = 0.005 s, flown once on the JSBSim backend and once on the twin
backend (AB2). With F followers there are N = F + 1 members (N = 1: the leader
alone).

Times are this process's CPU time (``time.process_time``): on a shared machine
the wall clock also counts the time spent waiting for a core.

Columns (medians over ``--reps`` repetitions; every repetition flies every F
on both backends, each run between two measurements of its baseline, so the runs are
interleaved):

``cpu/sim``
    CPU seconds of the run loop (from the first tick to the last, logging
    included) per simulated second; below 1 is faster than real time (``RTF``
    is its inverse, the real-time factor).
``us/mstep``
    the same loop time per member-step, microseconds.
``raw us``
    the baseline: raw JSBSim stepping of the same N in the same process run
    (N bare ``FGFDMExec``, configured as the backend does, four command writes
    and ``run()`` per member, no read-back; see ``bench_stepping.py``).
``x raw``
    the closed-loop overhead factor: each repetition's us/mstep divided by the
    raw stepping measured just before and just after that run (their mean; the
    median over the repetitions is shown, ``x raw range`` the lowest and the
    highest). Pairing each run with its own baseline cancels most of a slow spell
    of the shared machine, which a ratio of two medians would not. For the JSBSim
    backend it is the cost of guidance + DI-MPC + logging + state I/O on top of
    the physics (1.0 would be free); ``raw share`` is its inverse, the fraction
    of the loop spent in JSBSim proper. For the twin it compares the whole
    Python loop with what JSBSim alone would have cost.
``setup s``
    ``assemble`` time (backend construction, trims, controller set-up), per
    run; not in the ratios.

Below the table the loop time per tick is fitted as ``a + b N``: ``a`` is the
fixed cost of a tick whatever the member count (Python and numpy call
overhead of the vectorised controller and laws), ``b`` the cost of one more
member, also shown as a multiple of the raw JSBSim slope (the marginal
closed-loop overhead factor). ``spread`` is the larger (max - min) / median of
the run's and the baseline's repetitions: a hint of how noisy the machine was.

Absolute times depend on the (shared, noisy) machine; read the ratios.
``--profile`` adds a cProfile breakdown of one run of the formation mission
and one with F = 20 followers on each backend (top 10 functions by own time); profiling inflates Python-heavy
code, so use it for where the time goes, not for how much.

Usage::

    python -m benchmarks.bench_runner             # N = 1 2 8 32 64, 5 s missions, a few minutes on 2 cores
    python -m benchmarks.bench_runner --quick     # N = 1 2 8 64, 2 s missions
    python -m benchmarks.bench_runner --profile   # also where the time goes at F = 20
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import datetime
import io
import math
import os
import platform
import pstats
import re
import statistics
import subprocess
from pathlib import Path

os.environ["JSBSIM_DEBUG"] = "0"  # before jsbsim is imported anywhere

import numpy as np

from benchmarks.bench_stepping import CLOCK, DT_S, RawJSBSim, initial_conditions, level_trims, timed
from uav_jsbsim import kernels
from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim
from uav_jsbsim.mission import Mission, load_mission, mission_from_dict
from uav_jsbsim.paths import missions_dir
from uav_jsbsim.sim.assemble import assemble

FULL_FOLLOWERS = (0, 1, 7, 31, 63)  # N = 1, 2, 8, 32, 64
QUICK_FOLLOWERS = (0, 1, 7, 63)
FORMATION = "missions/formation_obstacle.toml"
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
    """Assemble and fly a mission, the log into memory: (loop CPU s, setup CPU s, steps, status)."""
    t0 = CLOCK()
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    t1 = CLOCK()
    out = sim.run()
    loop = CLOCK() - t1
    if out.traceback:
        raise RuntimeError(out.traceback)
    return loop, t1 - t0, out.steps, out.status.value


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
    # x raw of one repetition: its closed loop over the mean of the raw stepping measured just before
    # and just after it (the machine's slow spells last seconds: a paired ratio cancels most of them)
    paired: dict[tuple[int, str], list[float]] = {(nf, b): [] for nf in followers for b in BACKENDS}
    for _ in range(reps):
        for nf, (raw, x0, u0, missions) in setups.items():
            before = raw_per_member_step(raw, x0, u0, RAW_STEPS)
            for b in BACKENDS:
                cpu, set_up, k, st = fly(missions[b])
                after = raw_per_member_step(raw, x0, u0, RAW_STEPS)
                per_step = cpu / (k * (nf + 1))
                loop[nf, b].append(per_step)
                paired[nf, b].append(per_step / (0.5 * (before + after)))
                raw_s[nf].extend((before, after))
                before = after
                setup[nf, b].append(set_up)
                steps[nf, b] = k
                status[nf, b].add(st)
    rows = []
    for nf in followers:
        n = nf + 1
        raw_med = statistics.median(raw_s[nf])
        for b in BACKENDS:
            per = statistics.median(loop[nf, b])
            ratios = paired[nf, b]
            rows.append(
                {
                    "followers": nf,
                    "n": n,
                    "backend": b,
                    "steps": steps[nf, b],
                    "status": ",".join(sorted(status[nf, b])),
                    "per_member_step_s": per,
                    "cpu_per_sim_s": per * n / DT_S,
                    "raw_s": raw_med,
                    "ratio": statistics.median(ratios),
                    "ratio_range": (min(ratios), max(ratios)),
                    "setup_s": statistics.median(setup[nf, b]),
                    "spread": (max(loop[nf, b]) - min(loop[nf, b])) / per,
                    "raw_spread": (max(raw_s[nf]) - min(raw_s[nf])) / raw_med,
                }
            )
    return rows


def formation_mission(duration_s: float) -> Mission:
    return load_mission(missions_dir() / "formation_obstacle.toml", [f"sim.duration_s={duration_s}"])


def measure_formation(duration_s: float, reps: int) -> dict:
    """The formation mission's loop CPU per tick and RTF, beside raw JSBSim stepping of its 2 aircraft."""
    mission = formation_mission(duration_s)
    n = mission.n_members
    raw = RawJSBSim(n, DT_S)
    x0, u0 = initial_conditions(n, level_trims()[0])
    raw_per_member_step(raw, x0, u0, 20)  # warm-up
    t0 = CLOCK()
    fly(formation_mission(0.1))  # loads (or compiles) the kernels: a one-time cost per process
    load_s = CLOCK() - t0
    ticks, paired, raws, status = [], [], [], set()  # each run over its own baseline (see measure())
    before = raw_per_member_step(raw, x0, u0, RAW_STEPS) * n
    for _ in range(reps):
        cpu, _, k, st = fly(mission)
        after = raw_per_member_step(raw, x0, u0, RAW_STEPS) * n
        ticks.append(cpu / k)
        paired.append(cpu / k / (0.5 * (before + after)))
        raws.extend((before, after))
        before = after
        status.add(st)
    tick = statistics.median(ticks)
    return {
        "n": n,
        "raw_tick_s": statistics.median(raws),
        "status": ",".join(sorted(status)),
        "load_s": load_s,
        "tick_s": tick,
        "ratio": statistics.median(paired),
        "ratio_range": (min(paired), max(paired)),
        "rtf": DT_S / tick,
        "spread": (max(ticks) - min(ticks)) / tick,
    }


def print_formation(r: dict, duration_s: float, reps: int) -> None:
    print(
        f"{FORMATION} on JSBSim, first {duration_s:g} s (N = {r['n']}, DI + MPC, guidance every 4 steps, "
        f"log every 20), median of {reps} reps, CPU time; raw JSBSim stepping of the same {r['n']} aircraft "
        f"{r['raw_tick_s'] * 1e6:.1f} us per tick:"
    )
    lo, hi = r["ratio_range"]
    print(
        f"  {_kernels_label()}: closed loop {r['tick_s'] * 1e6:7.1f} us per tick = "
        f"{r['rtf']:6.1f}x real time, "
        f"{r['ratio']:5.2f}x raw ({lo:.2f}-{hi:.2f}, each run over the raw stepping around it; "
        f"spread {100 * r['spread']:.0f}%)"
    )
    print(f"  first run in this process (kernel load or compile) {r['load_s']:.2f} s CPU")
    print(f"  status {r['status']}\n")


def _kernels_label() -> str:
    return "compiled kernels" if kernels.COMPILED else f"plain kernels ({kernels.JIT_ENV}={kernels.MODE})"


def print_table(rows: list[dict], duration_s: float, reps: int) -> None:
    print(
        f"Swarm closed loop (DI + MPC horizon 10, guidance every 4 steps, log every 20; "
        f"{_kernels_label()}), "
        f"{duration_s:g} s missions at dt = {DT_S} s, median of {reps} reps"
    )
    print("x raw = closed-loop us per member-step / raw JSBSim stepping of the same N (same run)\n")
    head = (
        f"{'F':>3} {'N':>3} {'backend':>7} {'cpu/sim':>8} {'us/mstep':>9} {'raw us':>7} {'x raw':>6} "
        f"{'x raw range':>11} {'raw share':>9} {'setup s':>7} {'spread':>6} {'status':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        share = f"{100 / r['ratio']:>8.1f}%" if r["backend"] == "jsbsim" else f"{'-':>9}"
        spread = max(r["spread"], r["raw_spread"])
        lo, hi = r["ratio_range"]
        print(
            f"{r['followers']:>3} {r['n']:>3} {r['backend']:>7} {r['cpu_per_sim_s']:>8.3f} "
            f"{r['per_member_step_s'] * 1e6:>9.1f} {r['raw_s'] * 1e6:>7.2f} {r['ratio']:>6.2f} "
            f"{lo:>5.2f}-{hi:<5.2f} {share} {r['setup_s']:>7.2f} {100 * spread:>5.0f}% {r['status']:>9}"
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
    ("references (guidance + formation laws)", "uav_jsbsim/sim/references.py", "update"),
    ("logging (_log rows + CSV flush)", "uav_jsbsim/sim/loop.py", "_log"),
    ("", "uav_jsbsim/sim/logger.py", "flush"),
    ("tick bookkeeping (TickStats.add)", "uav_jsbsim/sim/loop.py", "add"),
    ("exit checks", "uav_jsbsim/sim/termination.py", "diverged"),
    ("", "uav_jsbsim/sim/termination.py", "crashed"),
    ("", "uav_jsbsim/sim/termination.py", "solver_failure"),
    ("", "uav_jsbsim/sim/termination.py", "__call__"),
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
    out.append(["rest of the loop (Simulation.run itself)", total - sum(ct for _, ct in out)])
    return [(label, ct) for label, ct in out]


def _profile_one(label: str, mission: Mission, backend: str, top: int) -> None:
    """cProfile the run loop of ``mission`` (assembled outside the profile): top functions and the parts."""
    fly(mission)  # warm-up (imports, caches)
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    prof = cProfile.Profile()
    prof.enable()
    out = sim.run()
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt
    print(f"\ncProfile, {label}, {out.steps} steps: {total:.2f} s profiled (run loop); top {top} by own time")
    head = f"{'tottime s':>9} {'share':>6} {'ncalls':>9} {'us/call':>8} {'cumtime s':>9}  function"
    print(head)
    print("-" * 100)
    entries = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    for (filename, lineno, func), (_cc, nc, tt, ct, _callers) in entries:
        print(
            f"{tt:>9.3f} {100 * tt / total:>5.1f}% {nc:>9} {1e6 * tt / nc:>8.2f} {ct:>9.3f}  "
            f"{_where(filename, lineno, func)}"
        )
    print(f"\nwhere the time goes (cumulative, share of the {total:.2f} s loop):")
    for part, ct in _breakdown(st, backend, total):
        print(f"  {ct:>7.3f} s {100 * ct / total:>5.1f}%  {part}")


def profile(duration_s: float, formation_duration_s: float, top: int = 10) -> None:
    _profile_one(f"{FORMATION} on JSBSim (N = 2)", formation_mission(formation_duration_s), "jsbsim", top)
    n = PROFILE_FOLLOWERS + 1
    for b in BACKENDS:
        mission = swarm_mission(PROFILE_FOLLOWERS, b, duration_s)
        _profile_one(f"swarm, {b} backend, F = {PROFILE_FOLLOWERS} followers (N = {n})", mission, b, top)


#: the markers around the table that ``--write-table FILE`` replaces in FILE
TABLE_BEGIN, TABLE_END = "<!-- bench_runner:begin -->", "<!-- bench_runner:end -->"
_TABLE_RE = re.compile(re.escape(TABLE_BEGIN) + r".*?" + re.escape(TABLE_END), re.DOTALL)


def _stamp() -> str:
    """Date (UTC), commit and CPU model of this measurement."""
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return f"{date}, commit {commit}, {cpu}, {os.cpu_count()} logical cores"


def _ratio(r: dict) -> str:
    lo, hi = r["ratio_range"]
    return f"{r['ratio']:.2f} ({lo:.2f}-{hi:.2f})"


def markdown_table(formation: dict, rows: list[dict], *, reps: int, durations_s: tuple[float, float]) -> str:
    """The measured ratios as markdown (what ``--write-table`` puts between the markers)."""
    fdur, sdur = durations_s
    lines = [
        f"Measured {_stamp()}; {_kernels_label()}; CPU time, medians of {reps} repetition(s); each ratio "
        "is a run over the raw JSBSim stepping measured around it (paired range in brackets). "
        "Regenerate with `python -m benchmarks.bench_runner --write-table FILE`.",
        "",
        "| formation_obstacle on JSBSim (N = 2, first "
        f"{fdur:g} s) | us per tick | x raw JSBSim | x real time |",
        "|---|---:|---:|---:|",
        f"| DI + MPC, guidance every 4 steps | {formation['tick_s'] * 1e6:.1f} | {_ratio(formation)} | "
        f"{formation['rtf']:.1f} |",
        "",
    ]
    ns = sorted({r["n"] for r in rows})
    lines.append(f"| swarm ({sdur:g} s), N = | " + " | ".join(str(n) for n in ns) + " |")
    lines.append("|---|" + "---:|" * len(ns))
    for b in BACKENDS:
        by_n = {r["n"]: r for r in rows if r["backend"] == b}
        per = [f"{by_n[n]['per_member_step_s'] * 1e6:.1f}" for n in ns]
        lines.append(f"| {b}: us per member-step | " + " | ".join(per) + " |")
        lines.append(f"| {b}: x raw JSBSim | " + " | ".join(_ratio(by_n[n]) for n in ns) + " |")
    return "\n".join(lines)


def replace_table(text: str, table: str) -> str:
    """``text`` with what lies between :data:`TABLE_BEGIN` and :data:`TABLE_END` replaced by ``table``."""
    if len(_TABLE_RE.findall(text)) != 1:
        raise ValueError(f"expected exactly one {TABLE_BEGIN} ... {TABLE_END} block")
    return _TABLE_RE.sub(lambda _: f"{TABLE_BEGIN}\n{table}\n{TABLE_END}", text)


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"F in {QUICK_FOLLOWERS}, 2 s missions, 3 reps")
    ap.add_argument(
        "--formation-duration",
        type=float,
        help="simulated seconds of the formation mission (default 20, quick 5)",
    )
    ap.add_argument("--followers", type=int, nargs="+", help=f"follower counts (default {FULL_FOLLOWERS})")
    ap.add_argument("--duration", type=float, help="simulated seconds per swarm run (default 5, quick 2)")
    ap.add_argument("--reps", type=int, default=3, help="repetitions, median reported (default 3)")
    ap.add_argument(
        "--profile", action="store_true", help=f"cProfile one run per backend at F = {PROFILE_FOLLOWERS}"
    )
    ap.add_argument(
        "--write-table",
        metavar="FILE",
        type=Path,
        help=f"replace the text between {TABLE_BEGIN} and {TABLE_END} in FILE with a table of the ratios",
    )
    args = ap.parse_args(argv)
    if args.write_table is not None:  # refused before anything is measured
        try:
            replace_table(args.write_table.read_text(), "")
        except (OSError, ValueError) as exc:
            ap.error(f"--write-table {args.write_table}: {exc}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    quiet_jsbsim()
    followers = tuple(args.followers or (QUICK_FOLLOWERS if args.quick else FULL_FOLLOWERS))
    duration = args.duration or (2.0 if args.quick else 5.0)
    fdur = args.formation_duration or (5.0 if args.quick else 20.0)
    formation = measure_formation(fdur, args.reps)
    print_formation(formation, fdur, args.reps)
    rows = measure(followers, duration, args.reps)
    print_table(rows, duration, args.reps)
    if args.write_table is not None:
        table = markdown_table(formation, rows, reps=args.reps, durations_s=(fdur, duration))
        path: Path = args.write_table
        path.write_text(replace_table(path.read_text(), table))
        print(f"\ntable written to {path}")
    if args.profile:
        profile(duration, fdur)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
