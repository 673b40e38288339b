"""Fly ``missions/formation_c172p.toml`` with other aircraft of JSBSim's fleet and check the margins.

Each aircraft flies the same mission (``--set aircraft.name=X``): its guidance limits and the
formation laws' speeds come from the aircraft's performance at the members' airspeed (the file
leaves them out); with a second number ``X:V`` both members fly at V m/s instead of 45, the
duration stretched to the path, and a third ``:H`` sets the mission frame's reference altitude
instead of 1000 m. ``MASTER+SLAVE`` flies two different aircraft (``members.0.aircraft``,
``members.1.aircraft``), as missions/mixed_formation.toml does with ``c172p+c182``. One run after
the other; the table says for each: the trim at the members' speed, the limits derived (bank,
airspeed band), the obstacle clearance against the safety radius + 10 m, the minimum separation
against 60 % of the 150 m slot distance, the final slot error against 2 m, and the waypoints
reached.

    python -m benchmarks.fleet_formations [--out runs/fleet] [--set KEY=VALUE] [AIRCRAFT[:V[:H]] ...]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

MISSION = Path(__file__).resolve().parent.parent / "missions" / "formation_c172p.toml"
#: aircraft flown by default, at the members' airspeed (m/s) where 45 is not theirs
DEFAULT = ("c172p", "c172r", "c182", "J3Cub:35", "Boeing314:55", "DHC6:55", "T37:55", "c172p+c182")
SAFETY_RADIUS_M, SLOT_M = 180.0, 150.0
_CLI = "import sys; from uav_jsbsim.cli import main; sys.exit(main(sys.argv[1:]))"


def fly(spec: str, out: Path, extra: tuple[str, ...] = ()) -> dict:
    parts = spec.split(":")
    name, cruise, h_ref = parts + ["", "45", "1000"][len(parts) :]
    run_dir = out / spec.replace(":", "_").replace("+", "_")
    sets = {}
    if "+" in name:  # one aircraft per member
        sets.update({f"members.{i}.aircraft": a for i, a in enumerate(name.split("+"))})
    else:
        sets["aircraft.name"] = name
    if float(h_ref) != 1000.0:  # the mission frame's reference altitude (m above MSL)
        sets["sim.h_ref_m"] = h_ref
    if float(cruise) != 45.0:  # both members at the aircraft's own speed, the time to fly the path
        sets.update({f"members.{i}.airspeed_m_s": cruise for i in (0, 1)})
        sets["sim.duration_s"] = f"{17200.0 / float(cruise) + 40.0:.0f}"
    cmd = [sys.executable, "-c", _CLI, "run", str(MISSION), "--out", str(run_dir), "--overwrite", "--quiet"]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    for text in extra:  # the user's own overrides, e.g. controller.kind=classical_rate
        cmd += ["--set", text]
    r = subprocess.run(cmd, capture_output=True, text=True)
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return {"aircraft": spec, "error": (r.stderr or r.stdout).strip().splitlines()[-1:]}
    s = json.loads(summary_path.read_text())
    m = s["metrics"]
    reached = all(w["reached"] for ws in m["waypoints"].values() for w in ws)
    trims = s["trim"][: len(name.split("+"))]  # each aircraft's (member 0's when all fly one)
    flown = s["limits"]["flown"] if "limits" in s else {}
    row = {
        "aircraft": spec, "status": s["status"], "trim_airspeed_m_s": trims[0]["airspeed_m_s"],
        "trim_alpha_deg": [math.degrees(t["alpha_rad"]) for t in trims],
        "trim_throttle": [t["throttle"] for t in trims],
        "bank_deg": math.degrees(flown.get("guidance.max_bank_rad", float("nan"))),
        "band_m_s": (flown.get("formation.airspeed_min_m_s", float("nan")),
                     flown.get("formation.airspeed_max_m_s", float("nan"))),
        "clearance_m": m["obstacles"]["min_clearance_m"],
        "min_separation_m": m["separation"]["min_distance_m"],
        "final_slot_error_m": max(f["final_m"] for f in m["formation"].values()),
        "waypoints_reached": reached,
        "wall_time_s": s["wall_time_s"], "sim_time_s": s["sim_time_s"],
    }  # fmt: skip
    row["meets_margins"] = bool(
        row["clearance_m"] >= SAFETY_RADIUS_M + 10.0 and row["min_separation_m"] >= 0.6 * SLOT_M
        and row["final_slot_error_m"] <= 2.0 and reached and s["status"] == "completed"
    )  # fmt: skip
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("aircraft", nargs="*", default=list(DEFAULT))
    ap.add_argument("--out", type=Path, default=Path("runs/fleet"))
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE override for every run")
    args = ap.parse_args()
    print(
        "| aircraft | trim speed (m/s) | alpha (deg) | throttle | bank (deg) | airspeed band (m/s) | "
        "clearance (m, >= 190) | min separation (m, >= 90) | final slot error (m, <= 2) | waypoints "
        "| margins "
        "| wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for spec in args.aircraft:
        r = fly(spec, args.out, tuple(args.set))
        if "error" in r:
            print(f"| {r['aircraft']} | refused or failed: {' '.join(r['error'])} |", flush=True)
            continue
        cells = [
            r["aircraft"], f"{r['trim_airspeed_m_s']:g}", ", ".join(f"{a:.2f}" for a in r["trim_alpha_deg"]),
            ", ".join(f"{t:.2f}" for t in r["trim_throttle"]), f"{r['bank_deg']:.1f}",
            f"{r['band_m_s'][0]:.1f}-{r['band_m_s'][1]:.1f}",
            f"{r['clearance_m']:.1f}", f"{r['min_separation_m']:.1f}", f"{r['final_slot_error_m']:.2f}",
            "all" if r["waypoints_reached"] else "not all", "met" if r["meets_margins"] else "NOT met",
            f"{r['wall_time_s']:.0f}",
        ]  # fmt: skip
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
