"""``uav-jsbsim run`` and ``uav-jsbsim reproduce``."""

from __future__ import annotations

import argparse
import sys

from uav_jsbsim.cli.common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    from uav_jsbsim.campaign.batch import run_with_comparisons
    from uav_jsbsim.mission import load_mission

    overrides = list(args.set or [])
    if args.backend:
        overrides.append(f"sim.backend={args.backend}")
    if args.flightgear is not None:
        from uav_jsbsim.errors import UserError
        from uav_jsbsim.mission import parse_flightgear_address

        try:
            host, port = parse_flightgear_address(args.flightgear)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        overrides.append(f'logging.flightgear="{host}:{port}"')
    if args.flightgear_rate is not None:
        overrides.append(f"logging.flightgear_rate_hz={args.flightgear_rate!r}")
    mission = load_mission(args.mission, overrides)
    result = run_with_comparisons(
        mission, args.out, progress=None if not args.quiet else False, overwrite=args.overwrite
    )
    s = result.summary
    print(f"{mission.name}: {s['status']}" + (f" ({s['detail']})" if s.get("detail") else ""))
    if s.get("post_error"):
        print(f"  post-processing failed: {s['post_error']}", file=sys.stderr)
    rtf = s.get("realtime_factor")
    pace = f"{rtf:.1f}x real time" if rtf is not None else "too short to time"
    print(f"  flew {s['sim_time_s']:.2f} s of {mission.sim.duration_s:g} s in {s['wall_time_s']:.1f} s wall "
          f"({pace}); log: {result.out_dir / 'log.csv'}")  # fmt: skip
    if s.get("kernel_warmup_s", 0.0) > 1.0:
        print(f"  (before that, {s['kernel_warmup_s']:.0f} s compiling the per-tick kernels: once per "
              "machine, cached on disk)")  # fmt: skip
    for line in s.get("headline", []):
        print(f"  {line}")
    if s.get("plots"):
        print(f"  plots: {', '.join(s['plots'])}")
    if s["status"] == "interrupted":
        return EXIT_INTERRUPTED
    if s["status"] == "error":
        print(
            f"uav-jsbsim run: error: {s['detail']} (log and summary kept in {result.out_dir})",
            file=sys.stderr,
        )
    return EXIT_OK if s["status"] == "completed" else EXIT_FAILED


def cmd_reproduce(args: argparse.Namespace) -> int:
    from uav_jsbsim.sim.reproduce import reproduce

    report = reproduce(args.out, backend=args.backend, quick=args.quick, overwrite=args.overwrite)
    print(f"report: {report}")
    return EXIT_OK


def add_commands(sub) -> None:
    r = sub.add_parser("run", help="fly a mission file; write log.csv, summary.json and plots")
    r.add_argument(
        "mission", help="mission TOML (a path, or the name of a shipped mission such as waypoints.toml)"
    )
    r.add_argument("--out", required=True, help="output folder (new or empty; see --overwrite)")
    r.add_argument("--overwrite", action="store_true", help="clear an earlier run's output folder first")
    r.add_argument(
        "--backend", choices=("jsbsim", "twin"), help="override sim.backend (default: the mission's)"
    )
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a mission field, e.g. --set mpc.horizon=200 (repeatable)")  # fmt: skip
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--flightgear", metavar="[HOST:]PORT",
                   help="stream every member live to FlightGear (native-fdm over UDP), member i on PORT + i "
                   "(sets logging.flightgear; needs sim.earth = 'wgs84')")  # fmt: skip
    r.add_argument("--flightgear-rate", type=float, metavar="HZ",
                   help="packets per second and member (sets logging.flightgear_rate_hz)")  # fmt: skip
    r.set_defaults(func=cmd_run)

    p = sub.add_parser("reproduce", help="run every experiment of the paper and write DIR/report.md")
    p.add_argument("--out", required=True, help="output folder (new or empty; see --overwrite)")
    p.add_argument("--overwrite", action="store_true", help="clear an earlier reproduce folder first")
    p.add_argument("--backend", choices=("jsbsim", "twin"), default="jsbsim", help="model to fly")
    p.add_argument("--quick", action="store_true", help="shorter runs (for smoke tests)")
    p.set_defaults(func=cmd_reproduce)
