"""``uav-jsbsim aircraft list``: the aircraft found, whether the harness can fly each, and where it trims."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict

from uav_jsbsim.cli.common import EXIT_OK, within


def _note(r, airspeed_m_s: float | None) -> tuple[bool, str]:
    """(flyable, the last column) of row ``r``, at ``airspeed_m_s`` if one is asked for."""
    if not r.flyable:
        return False, r.reason
    lo, hi = r.trim_range_m_s
    note = f"{lo:g}-{hi:g}"
    if airspeed_m_s is not None and not lo <= airspeed_m_s <= hi:
        return False, f"{note} (not at {airspeed_m_s:g} m/s)"
    return True, note


def _progress(airspeed_m_s: float | None):
    """Each row on stderr as it arrives (``[n/N] name: yes 26-60``): a counter over one line on a
    terminal, one line per aircraft otherwise."""
    tty = sys.stderr.isatty()

    def on_row(r, done: int, total: int) -> None:
        flyable, note = _note(r, airspeed_m_s)
        text = f"[{done}/{total}] {r.name}: {'yes ' + note if flyable else 'no'}"
        if tty:
            end = "\n" if done == total else ""
            sys.stderr.write(f"\r\033[K{text[:100]}{end}")
        else:
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    return on_row


def cmd_aircraft_list(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.fleet_survey import survey

    names = args.names or None
    on_row = None if args.quiet else _progress(args.airspeed)
    rows = survey(
        names, altitude_m=args.altitude, workers=args.workers, time_limit_s=args.time_limit, on_row=on_row
    )
    if args.json:
        print(json.dumps([asdict(r) for r in rows]))
        return EXIT_OK
    where = f"at {args.altitude:g} m above MSL" + (f", {args.airspeed:g} m/s" if args.airspeed else "")
    print(f"{'aircraft':<16} {'kind':<10} {'flyable':<8} {'engines':<28} trims at (m/s) {where} / why not")
    for r in rows:
        flyable, note = _note(r, args.airspeed)
        engines = ", ".join(sorted({e.replace("_engine", "") for e in r.engines})) or "-"
        if len(r.engines) > 1:
            engines = f"{len(r.engines)} x {engines}"
        print(f"{r.name:<16} {r.kind:<10} {'yes' if flyable else 'no':<8} {engines:<28} {note}")
    return EXIT_OK


def add_commands(sub) -> None:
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
        help="CPU seconds FGTrim may spend on one aircraft before it is listed as timed out",
    )  # fmt: skip
    ls.add_argument("--quiet", action="store_true", help="no progress on stderr")
    ls.add_argument("--json", action="store_true", help="print one JSON list")
    ls.set_defaults(func=cmd_aircraft_list)
