"""``uav-jsbsim crosscheck``: fly the twin and JSBSim with the same inputs and compare."""

from __future__ import annotations

import argparse
import json

from uav_jsbsim.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    add_flight_condition,
    earth_model,
    load_aircraft,
    positive,
    within,
)
from uav_jsbsim.errors import UserError


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.crosscheck import (
        CrosscheckSettings,
        Tolerances,
        crosscheck_steps,
        read_inputs,
        run_crosscheck,
        write_crosscheck,
    )

    # Everything the user gave is checked before anything flies.
    earth = earth_model(args)
    crosscheck_steps(args.duration, args.dt)
    params = load_aircraft(args)
    if params.table_driven:
        raise UserError(
            f"--aircraft {args.aircraft} is table-driven (JSBSim's own tables): there is no twin of it to "
            "cross-check; crosscheck compares JSBSim with the twin of a parametric aircraft (e.g. aerosonde)"
        )
    inputs = read_inputs(args.inputs, params, duration_s=args.duration) if args.inputs else None
    tol = Tolerances(args.tol_position, args.tol_airspeed, args.tol_angle, args.tol_rate)
    air = {}
    if args.mission:  # the air of a mission file: its [wind] table, seed and ground altitude
        from uav_jsbsim.mission import load_mission

        m = load_mission(args.mission)
        air = {"wind": m.wind, "seed": m.seed, "ground_altitude_m": m.sim.ground_altitude_m}
    from uav_jsbsim.sim.outdir import claim_out_dir

    with claim_out_dir(args.out, overwrite=args.overwrite, command="crosscheck") as claimed:
        settings = CrosscheckSettings(
            aircraft=args.aircraft,
            airspeed_m_s=args.airspeed,
            altitude_m=args.altitude,
            temperature_offset_K=args.temperature_offset,
            duration_s=args.duration,
            dt_s=args.dt,
            earth=earth,
            **air,
        )
        res = run_crosscheck(settings, inputs=inputs, tolerances=tol)
        summary = write_crosscheck(res, claimed.path)
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"Cross-check twin vs JSBSim ({args.aircraft}, {earth} earth), {args.duration:g} s "
            f"at dt {args.dt:g} s -> {args.out}"
        )
        if "wind" in res.info:
            print(
                f"  in the air of {args.mission} (the twin replays JSBSim's), "
                f"wind up to {res.info['max_wind_m_s']:.1f} m/s"
            )
        print(f"  {'column':10s} {'max |err|':>11s} {'rms':>11s} {'tolerance':>10s}")
        for c, v in res.max_error.items():
            flag = "" if v <= res.tolerances[c] else "  FAIL"
            print(f"  {c:10s} {v:11.3e} {res.rms_error[c]:11.3e} {res.tolerances[c]:10.1e}{flag}")
        print("PASS: every error within tolerance" if res.passed else "FAIL: see the columns marked FAIL")
    return EXIT_OK if res.passed else EXIT_FAILED


def add_commands(sub) -> None:
    """Register ``crosscheck`` on the ``uav-jsbsim`` sub-command parser."""
    from uav_jsbsim.analysis.crosscheck import DT_RANGE_S, MAX_STEPS

    c = sub.add_parser(
        "crosscheck",
        help="fly the twin and JSBSim with the same inputs and compare",
        description="Fly the twin and JSBSim from JSBSim's trim with the same commands and compare "
        "their states (both models load --aircraft).",
    )
    add_flight_condition(c, backend=False)
    c.add_argument(
        "--inputs",
        help="CSV with exactly the columns t_s,aileron_rad,elevator_rad,rudder_rad,throttle (absolute "
        "commands, held from each t_s on; trim before the first); default: built-in doublets and multi-sines",
    )
    c.add_argument("--mission", help="fly in the air of this mission file's [wind] table (and its seed)")
    c.add_argument(
        "--duration", type=positive, default=20.0,
        help=f"s; a whole number of --dt steps, at most {MAX_STEPS:,} steps",
    )  # fmt: skip
    c.add_argument(
        "--dt", type=within(DT_RANGE_S, "s"), default=0.005,
        help=f"step, s, within [{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}]",
    )  # fmt: skip
    c.add_argument("--out", required=True, help="output folder (new or empty; see --overwrite)")
    c.add_argument("--overwrite", action="store_true", help="clear an earlier cross-check's folder first")
    c.add_argument("--tol-position", type=positive, default=0.5, help="largest |JSBSim - twin| in x, y, z, m")
    c.add_argument("--tol-airspeed", type=positive, default=0.05, help="largest |JSBSim - twin| in V_T, m/s")
    c.add_argument(
        "--tol-angle", type=positive, default=2e-3, help="largest |JSBSim - twin| in an angle, rad"
    )
    c.add_argument(
        "--tol-rate", type=positive, default=1e-2, help="largest |JSBSim - twin| in p, q, r, rad/s"
    )
    c.set_defaults(func=cmd_crosscheck)
