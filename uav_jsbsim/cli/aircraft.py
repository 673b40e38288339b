"""``uav-jsbsim aircraft list``: the aircraft found, whether the harness can fly each, and where it trims."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from uav_jsbsim.cli.common import EXIT_OK, within


def cmd_aircraft_list(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.fleet_survey import survey

    names = args.names or None
    rows = survey(names, altitude_m=args.altitude, workers=args.workers, time_limit_s=args.time_limit)
    if args.json:
        print(json.dumps([asdict(r) for r in rows]))
        return EXIT_OK
    where = f"at {args.altitude:g} m above MSL" + (f", {args.airspeed:g} m/s" if args.airspeed else "")
    print(f"{'aircraft':<16} {'kind':<10} {'flyable':<8} {'engines':<28} trims at (m/s) {where} / why not")
    for r in rows:
        flyable = r.flyable
        note = r.reason
        if flyable:
            lo, hi = r.trim_range_m_s
            note = f"{lo:g}-{hi:g}"
            if args.airspeed is not None and not lo <= args.airspeed <= hi:
                flyable, note = False, f"{note} (not at {args.airspeed:g} m/s)"
        engines = ", ".join(sorted({e.replace("_engine", "") for e in r.engines})) or "-"
        if len(r.engines) > 1:
            engines = f"{len(r.engines)} x {engines}"
        print(f"{r.name:<16} {r.kind:<10} {'yes' if flyable else 'no':<8} {engines:<28} {note}")
    return EXIT_OK


def add_aircraft_command(sub) -> None:
    """Register ``aircraft list`` on the ``uav-jsbsim`` sub-command parser."""
    from uav_jsbsim.analysis.fleet_survey import TIME_LIMIT_S
    from uav_jsbsim.analysis.trim import TRIM_AIRSPEED_RANGE_M_S
    from uav_jsbsim.model.atmosphere import ALTITUDE_RANGE_M

    a = sub.add_parser(
        "aircraft", help="the aircraft found (the project's, $UAV_JSBSIM_ROOT's, JSBSim's fleet)"
    )
    verbs = a.add_subparsers(dest="verb", required=True, metavar="VERB")
    ls = verbs.add_parser(
        "list",
        help="whether each aircraft can be flown, its engines, the airspeeds it trims at",
        description="Survey every aircraft found (or the NAMES given): flyable (a fixed-wing airplane "
        "with aileron, elevator, rudder and throttle) or why not, its engines, and the airspeed range "
        "it trims at, at --altitude (FGTrim for JSBSim's table-driven aircraft; cached on disk).",
    )
    ls.add_argument("names", nargs="*", help="aircraft to survey (default: all)")
    ls.add_argument(
        "--airspeed", type=within(TRIM_AIRSPEED_RANGE_M_S, "m/s"), default=None,
        help="flyable only if it trims at this true airspeed (m/s)",
    )  # fmt: skip
    ls.add_argument(
        "--altitude", type=within(ALTITUDE_RANGE_M, "m", "the 1976 standard atmosphere"), default=1000.0,
        help="altitude above MSL (m)",
    )  # fmt: skip
    ls.add_argument(
        "--workers", type=int, choices=range(1, 9), default=2, metavar="N", help="processes (1-8)"
    )
    ls.add_argument(
        "--time-limit", type=within((1.0, 600.0), "s"), default=TIME_LIMIT_S,
        help="seconds an aircraft may take before it is reported as too slow",
    )  # fmt: skip
    ls.add_argument("--json", action="store_true", help="print one JSON list")
    ls.set_defaults(func=cmd_aircraft_list)
