"""Actuator study: the formation's margins with servos on the surfaces, DI-MPC beside INDI-MPC.

Flies ``missions/rate_tracking.toml`` (16 s, the rate loop alone) and
``missions/formation_actuators.toml`` (the paper's formation and obstacle, JSBSim) with each
actuator of :data:`ACTUATORS` (ideal, then first-order lags with rate limits from a fast servo to a
slow one) and each controller of :data:`CONTROLLERS`, and tabulates the margins of
``scripts/model_error_study.py`` (clearance >= 60 m, separation >= 35 m, slot error <= 25 m during
the avoidance and <= 1 m at the end, every waypoint within 25 m; bold: missed).

    python scripts/actuator_study.py --out runs/actuators            # 16 runs, one at a time
    python scripts/actuator_study.py --out runs/actuators --docs     # and the table into docs/controllers.md

Writes ``<out>/actuators.md`` and ``<out>/actuators.json``; runs already in ``<out>`` are read.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from scripts.model_error_study import (
    CLEARANCE_MIN_M,
    SEPARATION_MIN_M,
    SLOT_AVOID_MAX_M,
    SLOT_FINAL_MAX_M,
    WP_MISS_MAX_M,
    formation_margins,
)
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "missions" / "formation_actuators.toml"
#: the rate loop alone (square waves on p and q): where the servos show first
RATES_MISSION = ROOT / "missions" / "rate_tracking.toml"
#: (label, tau (s), rate limit (deg/s)): the surfaces from ideal (None) to a slow servo
ACTUATORS = (
    ("ideal", None, None),
    ("tau 0.02 s, 120 deg/s", 0.02, 120.0),
    ("tau 0.05 s, 60 deg/s", 0.05, 60.0),
    ("tau 0.1 s, 30 deg/s", 0.1, 30.0),
)
CONTROLLERS = (("DI-MPC", "di_mpc"), ("INDI-MPC", "indi_mpc"))
DOCS_PAGE = ROOT / "docs" / "controllers.md"
DOCS_BEGIN, DOCS_END = "<!-- actuator-study: begin -->", "<!-- actuator-study: end -->"


def _sets(actuator: str, controller: str) -> list[str]:
    _, tau, rate = next(a for a in ACTUATORS if a[0] == actuator)
    sets = [f"controller.kind={dict(CONTROLLERS)[controller]}"]
    if tau is None:
        return [*sets, "aircraft.actuators.model=ideal"]
    return [*sets, "aircraft.actuators.model=first_order", f"aircraft.actuators.time_constant_s={tau}",
            f"aircraft.actuators.rate_limit_deg_s={rate}"]  # fmt: skip


def fly_rates(actuator: str, controller: str, out: Path) -> dict:
    """``rate_tracking`` (JSBSim, 16 s): the RMS rate errors (rad/s)."""
    mission = load_mission(RATES_MISSION, _sets(actuator, controller))
    if not (out / "summary.json").is_file():
        run_mission(mission, str(out), progress=False, plots=False)
    s = json.loads((out / "summary.json").read_text())
    tracking = s["metrics"]["tracking"]
    rms = {a: max(v["rms"] for v in tracking[f"{a}_rad_s"].values()) for a in "pqr"}
    return {"actuator": actuator, "controller": controller, "status": s["status"], **rms}


def rates_markdown(rows: list[dict]) -> str:
    lines = ["| actuator | controller | RMS error p / q / r (rad/s) |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['actuator']} | {r['controller']} | {r['p']:.3f} / {r['q']:.3f} / {r['r']:.3f} |")
    return "\n".join(lines) + "\n"


def fly(actuator: str, controller: str, out: Path) -> dict:
    mission = load_mission(MISSION, _sets(actuator, controller))
    if not (out / "summary.json").is_file():
        run_mission(mission, str(out), progress=False, plots=False)
    obstacle = np.asarray(mission.obstacles[0].position_m, dtype=float)
    margins = formation_margins(str(out), obstacle, mission.formation.obstacle_trigger_m)
    return {"actuator": actuator, "controller": controller, **margins}


def missed(row: dict) -> set[str]:
    checks = {
        "clearance_m": row["clearance_m"] >= CLEARANCE_MIN_M,
        "separation_m": row["separation_m"] >= SEPARATION_MIN_M,
        "slot_avoid_m": row["slot_avoid_m"] <= SLOT_AVOID_MAX_M,
        "slot_final_m": row["slot_final_m"] <= SLOT_FINAL_MAX_M,
        "wp_miss_m": row["wp_miss_m"] <= WP_MISS_MAX_M,
    }
    return {k for k, ok in checks.items() if not ok}


def markdown(rows: list[dict]) -> str:
    lines = [
        "| actuator | controller | status | clearance (m) | separation (m) | slot error in avoidance (m) "
        "| final slot error (m) | worst waypoint pass (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        bad = missed(r)
        cells = [
            f"**{r[k]:.{p}f}**" if k in bad else f"{r[k]:.{p}f}"
            for k, p in (("clearance_m", 1), ("separation_m", 1), ("slot_avoid_m", 1), ("slot_final_m", 2),
                         ("wp_miss_m", 1))
        ]  # fmt: skip
        lines.append(f"| {r['actuator']} | {r['controller']} | {r['status']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_docs(text: str, page: Path = DOCS_PAGE) -> None:
    doc = page.read_text()
    head, rest = doc.split(DOCS_BEGIN, 1)
    _, tail = rest.split(DOCS_END, 1)
    page.write_text(f"{head}{DOCS_BEGIN}\n{text}{DOCS_END}{tail}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--docs", action="store_true", help="write the table into docs/controllers.md")
    ap.add_argument("--no-formation", action="store_true", help="the rate-tracking runs only (minutes)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, rate_rows = [], []
    for k, (actuator, _, _) in enumerate(ACTUATORS):
        for c, (controller, _) in enumerate(CONTROLLERS):
            rate_rows.append(fly_rates(actuator, controller, args.out / f"rates_a{k}_c{c}"))
            print(json.dumps(rate_rows[-1]), flush=True)
            if not args.no_formation:
                rows.append(fly(actuator, controller, args.out / f"a{k}_c{c}"))
                print(json.dumps(rows[-1]), flush=True)
    text = "`rate_tracking` (JSBSim, 16 s):\n\n" + rates_markdown(rate_rows)
    if rows:
        text += "\n`formation_actuators` (JSBSim, 260 s; bold: a margin missed):\n\n" + markdown(rows)
    (args.out / "actuators.md").write_text(text)
    (args.out / "actuators.json").write_text(json.dumps({"rates": rate_rows, "formation": rows}, indent=1))
    if args.docs:
        write_docs(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
