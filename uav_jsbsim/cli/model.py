"""``uav-jsbsim trim`` and ``uav-jsbsim modes``: the aircraft model at a flight condition."""

from __future__ import annotations

import argparse
import json

from uav_jsbsim.cli.common import EXIT_OK, add_flight_condition, make_backend, trim_at


def cmd_trim(args: argparse.Namespace) -> int:
    tr = trim_at(args)
    d = tr.as_dict()
    if args.json:
        print(json.dumps(d))
    else:
        print(
            f"Trim on {args.backend} ({args.aircraft}): V_T {tr.airspeed_m_s:g} m/s at {tr.altitude_m:g} m, "
            f"dT {tr.temperature_offset_K:g} K"
        )
        for k in list(d)[3:10]:  # Trim's fields alpha_rad .. throttle: the trimmed angles and commands
            print(f"  {k:14s} {d[k]: .6f}")
        print(f"  {'residual':14s} {tr.residual:.2e}")
    return EXIT_OK


def cmd_modes(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.modes import linearise, rigid_body_modes

    backend = make_backend(args)
    tr = trim_at(args, backend)
    a, _ = linearise(backend, tr)
    modes = rigid_body_modes(a)
    if args.json:
        print(
            json.dumps({"backend": args.backend, "trim": tr.as_dict(), "modes": [m.as_dict() for m in modes]})
        )
    else:
        print(
            f"Rigid-body modes on {args.backend} ({args.aircraft}) at {args.airspeed:g} m/s, "
            f"{args.altitude:g} m:"
        )
        print(f"  {'mode':14s} {'eigenvalue (1/s)':>26s} {'wn (rad/s)':>11s} {'zeta':>8s}")
        for m in modes:
            eig = f"{m.real:.4f} ± {m.imag:.4f}j" if m.imag else f"{m.real:.4f}"
            print(f"  {m.name:14s} {eig:>26s} {m.wn_rad_s:11.4f} {m.zeta:8.4f}")
    return EXIT_OK


def add_commands(sub) -> None:
    """Register ``trim`` and ``modes`` on the ``uav-jsbsim`` sub-command parser."""
    t = sub.add_parser("trim", help="wings-level straight and level trim")
    add_flight_condition(t)
    t.set_defaults(func=cmd_trim)

    m = sub.add_parser("modes", help="linearise at trim and print the rigid-body modes")
    add_flight_condition(m)
    m.set_defaults(func=cmd_modes)
