"""``uav-jsbsim`` command line: trim, modes, crosscheck, run, reproduce.

Errors a user can cause end in one line on stderr and exit code 2; a failed
cross-check or a mission that did not complete exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from uav_jsbsim.errors import UserError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def _positive(name: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got '{text}'") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a positive finite number, got '{text}'")
        return v

    return conv


def _finite(name: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got '{text}'") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got '{text}'")
        return v

    return conv


def _add_flight_condition(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("jsbsim", "twin"), default="jsbsim", help="model to use")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft under aircraft/ (default aerosonde)")
    p.add_argument("--airspeed", type=_positive("--airspeed"), default=25.0, help="true airspeed, m/s")
    p.add_argument("--altitude", type=_finite("--altitude"), default=1000.0, help="altitude above MSL, m")
    p.add_argument(
        "--temperature-offset", type=_finite("--temperature-offset"), default=0.0,
        help="offset to the standard-atmosphere temperature, K",
    )  # fmt: skip
    p.add_argument("--earth", choices=("flat", "wgs84"), default="flat", help="JSBSim earth model")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _backend(args: argparse.Namespace):
    if args.backend == "jsbsim":
        from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

        return JSBSimBackend(
            1,
            aircraft=args.aircraft,
            earth=EarthOptions(
                model=args.earth, h_ref_m=args.altitude, temperature_offset_K=args.temperature_offset
            ),
        )
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.params import load_params
    from uav_jsbsim.model.twin import Environment

    return TwinBackend(
        1,
        params=load_params(args.aircraft),
        env=Environment(h_ref_m=args.altitude, temperature_offset_K=args.temperature_offset),
    )


def _trim(args: argparse.Namespace):
    from uav_jsbsim.analysis.trim import trim

    return trim(
        _backend(args), args.airspeed, altitude_m=args.altitude,
        temperature_offset_K=args.temperature_offset, name=args.backend,
    )  # fmt: skip


def cmd_trim(args: argparse.Namespace) -> int:
    tr = _trim(args)
    d = tr.as_dict()
    if args.json:
        print(json.dumps(d))
    else:
        print(
            f"Trim on {args.backend}: V_T {tr.airspeed_m_s:g} m/s at {tr.altitude_m:g} m, "
            f"dT {tr.temperature_offset_K:g} K"
        )
        for k in (
            "alpha_rad",
            "beta_rad",
            "theta_rad",
            "elevator_rad",
            "aileron_rad",
            "rudder_rad",
            "throttle",
        ):
            print(f"  {k:14s} {d[k]: .6f}")
        print(f"  {'residual':14s} {tr.residual:.2e}")
    return EXIT_OK


def cmd_modes(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.modes import linearise, rigid_body_modes

    backend = _backend(args)
    from uav_jsbsim.analysis.trim import trim

    tr = trim(backend, args.airspeed, altitude_m=args.altitude, temperature_offset_K=args.temperature_offset)
    a, _ = linearise(backend, tr)
    modes = rigid_body_modes(a)
    if args.json:
        print(
            json.dumps({"backend": args.backend, "trim": tr.as_dict(), "modes": [m.as_dict() for m in modes]})
        )
    else:
        print(f"Rigid-body modes on {args.backend} at {args.airspeed:g} m/s, {args.altitude:g} m:")
        print(f"  {'mode':14s} {'eigenvalue (1/s)':>26s} {'wn (rad/s)':>11s} {'zeta':>8s}")
        for m in modes:
            eig = f"{m.real:.4f} ± {m.imag:.4f}j" if m.imag else f"{m.real:.4f}"
            print(f"  {m.name:14s} {eig:>26s} {m.wn_rad_s:11.4f} {m.zeta:8.4f}")
    return EXIT_OK


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.crosscheck import Tolerances, read_inputs, run_crosscheck, write_crosscheck
    from uav_jsbsim.model.params import load_params

    inputs = read_inputs(args.inputs, load_params("aerosonde")) if args.inputs else None
    tol = Tolerances(args.tol_position, args.tol_airspeed, args.tol_angle, args.tol_rate)
    air = {}
    if args.mission:  # the air of a mission file: its [wind] table, seed and ground altitude
        from uav_jsbsim.mission import load_mission

        m = load_mission(args.mission)
        air = {"wind": m.wind, "seed": m.seed, "ground_altitude_m": m.sim.ground_altitude_m}
    res = run_crosscheck(
        airspeed_m_s=args.airspeed, altitude_m=args.altitude, temperature_offset_K=args.temperature_offset,
        duration_s=args.duration, dt_s=args.dt, earth=args.earth, inputs=inputs, tolerances=tol, **air,
    )  # fmt: skip
    summary = write_crosscheck(res, args.out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"Cross-check twin vs JSBSim ({args.earth} earth), {args.duration:g} s "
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uav-jsbsim",
        description="UAV formation flight with dynamic inversion + MPC on JSBSim, and its Python twin.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("trim", help="wings-level straight and level trim")
    _add_flight_condition(t)
    t.set_defaults(func=cmd_trim)

    m = sub.add_parser("modes", help="linearise at trim and print the rigid-body modes")
    _add_flight_condition(m)
    m.set_defaults(func=cmd_modes)

    c = sub.add_parser("crosscheck", help="fly the twin and JSBSim with the same inputs and compare")
    _add_flight_condition(c)
    c.add_argument("--inputs", help="CSV: t_s,aileron_rad,elevator_rad,rudder_rad,throttle (absolute, ZOH)")
    c.add_argument("--mission", help="fly in the air of this mission file's [wind] table (and its seed)")
    c.add_argument("--duration", type=_positive("--duration"), default=20.0, help="s (default 20)")
    c.add_argument("--dt", type=_positive("--dt"), default=0.005, help="step, s (default 0.005)")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--tol-position", type=_positive("--tol-position"), default=0.5, help="m (default 0.5)")
    c.add_argument(
        "--tol-airspeed", type=_positive("--tol-airspeed"), default=0.05, help="m/s (default 0.05)"
    )
    c.add_argument("--tol-angle", type=_positive("--tol-angle"), default=2e-3, help="rad (default 2e-3)")
    c.add_argument("--tol-rate", type=_positive("--tol-rate"), default=1e-2, help="rad/s (default 1e-2)")
    c.set_defaults(func=cmd_crosscheck)

    try:
        from uav_jsbsim.sim.cli_run import add_run_commands
    except ImportError:  # pragma: no cover - during development only
        pass
    else:
        add_run_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim

    quiet_jsbsim()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UserError as exc:
        print(f"uav-jsbsim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"uav-jsbsim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
