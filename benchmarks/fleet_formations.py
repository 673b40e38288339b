"""Fly ``missions/formation_c172p.toml`` with other aircraft of JSBSim's fleet and check the margins.

Each aircraft flies the same mission (``--set aircraft.name=X``; the formation's airspeed envelope
narrowed to the speeds it trims at where the c172p's 35-55 m/s is wider, and with a fourth number
``X:VMIN:VMAX:V`` both members at V m/s instead of 45, the duration stretched to the path, and a
fifth ``:H`` the mission frame's reference altitude instead of 1000 m), one run after the other,
and the table says for each: the trim at the members' speed, the obstacle clearance against the
safety radius + 10 m, the minimum separation against 60 % of the 150 m slot
distance, the final slot error against 2 m, and the waypoints reached. ``MASTER+SLAVE`` flies two
different aircraft (``members.0.aircraft``, ``members.1.aircraft``), as missions/mixed_formation.toml
does with ``c172p+c182``.

    python -m benchmarks.fleet_formations [--out runs/fleet] [AIRCRAFT[:VMIN:VMAX[:V[:H]]] ...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

MISSION = Path(__file__).resolve().parent.parent / "missions" / "formation_c172p.toml"
#: aircraft flown by default, with the formation's airspeed envelope (m/s) inside their trim range
DEFAULT = (
    "c172p:35:55", "c182:35:55", "c172r:35:55", "pa28:42:51", "DHC6:45:58", "T37:46:58", "c172p+c182:35:55",
)  # fmt: skip
SAFETY_RADIUS_M, SLOT_M = 180.0, 150.0
_CLI = "import sys; from uav_jsbsim.cli import main; sys.exit(main(sys.argv[1:]))"


def fly(spec: str, out: Path) -> dict:
    parts = spec.split(":")
    name, vmin, vmax, cruise, h_ref = parts + ["", "35", "55", "45", "1000"][len(parts) :]
    run_dir = out / name
    sets = {"formation.airspeed_min_m_s": vmin, "formation.airspeed_max_m_s": vmax}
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
    r = subprocess.run(cmd, capture_output=True, text=True)
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return {"aircraft": name, "error": (r.stderr or r.stdout).strip().splitlines()[-1:]}
    s = json.loads(summary_path.read_text())
    m = s["metrics"]
    reached = all(w["reached"] for ws in m["waypoints"].values() for w in ws)
    trims = s["trim"][: len(name.split("+"))]  # each aircraft's (member 0's when all fly one)
    row = {
        "aircraft": name, "status": s["status"], "trim_airspeed_m_s": trims[0]["airspeed_m_s"],
        "trim_alpha_deg": [t["alpha_rad"] * 57.29577951308232 for t in trims],
        "trim_throttle": [t["throttle"] for t in trims],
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
    args = ap.parse_args()
    print(
        "| aircraft | trim speed (m/s) | alpha (deg) | throttle | clearance (m, >= 190) | min separation "
        "(m, >= 90) | final slot error (m, <= 2) | waypoints | margins | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in args.aircraft:
        r = fly(spec, args.out)
        if "error" in r:
            print(f"| {r['aircraft']} | refused or failed: {' '.join(r['error'])} |", flush=True)
            continue
        cells = [
            r["aircraft"], f"{r['trim_airspeed_m_s']:g}", ", ".join(f"{a:.2f}" for a in r["trim_alpha_deg"]),
            ", ".join(f"{t:.2f}" for t in r["trim_throttle"]),
            f"{r['clearance_m']:.1f}", f"{r['min_separation_m']:.1f}", f"{r['final_slot_error_m']:.2f}",
            "all" if r["waypoints_reached"] else "not all", "met" if r["meets_margins"] else "NOT met",
            f"{r['wall_time_s']:.0f}",
        ]  # fmt: skip
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
