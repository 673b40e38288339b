"""Cost of the radio link, as a multiple of the ideal link (paired ratio), for 2 and 64 members.

Two missions, each flown on the ideal link and on a ``"radio"`` one (10 Hz, 100 ms, 20 %
Bernoulli loss, the settings of ``missions/formation_link.toml``), on JSBSim:

1. ``missions/formation_obstacle.toml``, its first ``--duration`` seconds (N = 2);
2. the swarm of ``benchmarks/bench_runner.py`` (a leader and 63 followers in a grid of slots,
   the swarm's two obstacles), ``--swarm-duration`` seconds (N = 64).

Each radio run's loop CPU time is divided by the mean of the ideal runs just before and after
it (a slow spell of the shared machine cancels in each pair); the median over ``--reps`` is
printed, with the range. On the radio link the laws run once per member on its own view (and,
with the MPC's path preview, the preview once per member too), so the cost of the guidance grows
as N^2 instead of N.

    python -m benchmarks.bench_comms                  # the table
    python -m benchmarks.bench_comms --write-docs     # and regenerate it in docs/comms.md
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
from pathlib import Path

from benchmarks.bench_runner import fly, swarm_mission
from uav_jsbsim.guidance.link import CommsSection, LossSection
from uav_jsbsim.mission import Mission, load_mission
from uav_jsbsim.paths import missions_dir

RADIO = CommsSection(model="radio", rate_hz=10.0, latency_s=0.1, loss=LossSection("bernoulli", 0.2))
DOCS = Path(__file__).resolve().parents[1] / "docs" / "comms.md"
BEGIN, END = "<!-- bench_comms: begin -->", "<!-- bench_comms: end -->"


def missions(duration_s: float, swarm_duration_s: float) -> list[tuple[str, Mission, Mission]]:
    """(label, ideal, radio) for the formation and the 64-member swarm."""
    over = [f"sim.duration_s={duration_s}", "logging.plots=false"]
    formation = load_mission(missions_dir() / "formation_obstacle.toml", over)
    swarm = swarm_mission(63, "jsbsim", swarm_duration_s)
    return [
        (f"formation (N = 2), {duration_s:g} s", formation, dataclasses.replace(formation, comms=RADIO)),
        (f"swarm (N = 64), {swarm_duration_s:g} s", swarm, dataclasses.replace(swarm, comms=RADIO)),
    ]


def measure(ideal: Mission, radio: Mission, reps: int) -> dict:
    """Loop CPU seconds of the ideal and radio runs, alternately, and the paired ratios."""
    fly(radio)  # compile or load the link's kernels outside the measurement
    t = [fly(ideal)[0]]
    r, ratios = [], []
    for _ in range(reps):
        r.append(fly(radio)[0])
        t.append(fly(ideal)[0])
        ratios.append(r[-1] / (0.5 * (t[-2] + t[-1])))
    return {"ideal_s": t, "radio_s": r, "ratios": ratios, "median": statistics.median(ratios)}


def table(rows: list[tuple[str, dict]], reps: int) -> str:
    lines = [
        "| mission (JSBSim) | loop CPU s, ideal | loop CPU s, radio "
        f"| radio / ideal (median of {reps}, range) |",
        "|---|---|---|---|",
    ]
    for label, r in rows:
        lines.append(
            f"| {label} | {statistics.median(r['ideal_s']):.2f} | {statistics.median(r['radio_s']):.2f} | "
            f"{r['median']:.2f} ({min(r['ratios']):.2f}-{max(r['ratios']):.2f}) |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="formation: simulated s per run (30)")
    ap.add_argument("--swarm-duration", type=float, default=2.0, help="swarm: simulated s per run (2)")
    ap.add_argument("--reps", type=int, default=3, help="radio runs, each between two ideal runs (3)")
    ap.add_argument("--write-docs", action="store_true", help="replace the table in docs/comms.md")
    a = ap.parse_args(argv)
    rows = [(label, measure(i, r, a.reps)) for label, i, r in missions(a.duration, a.swarm_duration)]
    text = table(rows, a.reps)
    print(text)
    if a.write_docs:
        doc = DOCS.read_text(encoding="utf-8")
        block = f"{BEGIN}\n{text}\n{END}"
        pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
        if not pattern.search(doc):
            raise SystemExit(f"{DOCS}: no {BEGIN} ... {END} block to replace")
        DOCS.write_text(pattern.sub(lambda _: block, doc), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
