"""``uav-jsbsim`` command line: trim, modes, crosscheck, run, reproduce.

Errors a user can cause end in one line on stderr and exit code 2 (argparse's
own errors too); a failed cross-check or a mission that did not complete exits
1. Every option is checked before anything flies: numbers against the ranges
below, the aircraft against the JSBSim root, an inputs file row by row.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence

from uav_jsbsim.errors import UserError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
PROG = "uav-jsbsim"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("uav-jsbsim")
    except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
        return "unknown (not installed)"


def _one_line(text: str) -> str:
    """``text`` on one line: runs of whitespace become one space, other unprintables escapes."""
    text = " ".join(text.split())
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where there is none (required or unset options)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.required:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (and whose help shows defaults)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def add_argument(self, *args, **kwargs):
        # An option without a help text would not show its default: give it one that does.
        if kwargs.get("help") is None and kwargs.get("default") not in (None, argparse.SUPPRESS):
            kwargs["help"] = "default: %(default)s"
        return super().add_argument(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        ns, extras = super().parse_known_args(args, namespace)
        # Python 3.11's argparse turns "--airspeed=--" into an empty list instead of an error.
        for a in self._actions:
            if a.nargs is None and a.type is not None and isinstance(getattr(ns, a.dest, None), list):
                self.error(f"argument {'/'.join(a.option_strings)}: expected one argument")
        return ns, extras

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


# argparse prefixes a type function's message with "argument --name: ".
def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def _positive(text: str) -> float:
    v = _number(text)
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def _within(bounds: tuple[float, float], unit: str, why: str = "") -> Callable[[str], float]:
    lo, hi = bounds

    def conv(text: str) -> float:
        v = _number(text)
        if not lo <= v <= hi:  # also refuses NaN
            why_ = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(f"must be within [{lo:g}, {hi:g}] {unit}{why_}, got {text!r}")
        return v

    return conv


def _add_flight_condition(p: argparse.ArgumentParser, *, backend: bool = True) -> None:
    from uav_jsbsim.analysis.trim import TRIM_AIRSPEED_RANGE_M_S
    from uav_jsbsim.model.atmosphere import ALTITUDE_RANGE_M, TEMPERATURE_OFFSET_RANGE_K

    if backend:
        p.add_argument("--backend", choices=("jsbsim", "twin"), default="jsbsim", help="model to use")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft under the JSBSim root's aircraft/")
    p.add_argument(
        "--airspeed", type=_within(TRIM_AIRSPEED_RANGE_M_S, "m/s"), default=25.0,
        help=f"true airspeed, m/s, within [{TRIM_AIRSPEED_RANGE_M_S[0]:g}, {TRIM_AIRSPEED_RANGE_M_S[1]:g}]",
    )  # fmt: skip
    p.add_argument(
        "--altitude", type=_within(ALTITUDE_RANGE_M, "m", "the 1976 standard atmosphere"),
        default=1000.0,
        help=f"altitude above MSL, m, within [{ALTITUDE_RANGE_M[0]:g}, {ALTITUDE_RANGE_M[1]:g}]",
    )  # fmt: skip
    p.add_argument(
        "--temperature-offset",
        type=_within(TEMPERATURE_OFFSET_RANGE_K, "K", "Earth's recorded extremes"),
        default=0.0,
        help="offset to the standard-atmosphere temperature, K, within "
        f"[{TEMPERATURE_OFFSET_RANGE_K[0]:g}, {TEMPERATURE_OFFSET_RANGE_K[1]:g}]",
    )
    p.add_argument(
        "--earth", choices=("flat", "wgs84"), default=None,
        help="JSBSim's earth model (the twin's earth is flat; default: flat)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _load_aircraft(args: argparse.Namespace):
    """The aircraft's parameters, or a UserError naming --aircraft (unknown name, broken file)."""
    from uav_jsbsim.model.params import load_params

    try:
        return load_params(args.aircraft)
    except UserError as exc:
        raise UserError(f"--aircraft {args.aircraft}: {exc}") from None


def _earth(args: argparse.Namespace) -> str:
    """The earth model, refusing it for the twin (which has one earth: the flat one)."""
    if getattr(args, "backend", "jsbsim") == "twin" and args.earth is not None:
        raise UserError("--earth applies to the JSBSim backend only; the twin flies the flat earth")
    return args.earth or "flat"


def _backend(args: argparse.Namespace):
    earth = _earth(args)
    params = _load_aircraft(args)
    if args.backend == "jsbsim":
        from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

        return JSBSimBackend(
            1,
            aircraft=args.aircraft,
            earth=EarthOptions(
                model=earth, h_ref_m=args.altitude, temperature_offset_K=args.temperature_offset
            ),
        )
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.twin import Environment

    return TwinBackend(
        1,
        params=params,
        env=Environment(h_ref_m=args.altitude, temperature_offset_K=args.temperature_offset),
    )


def _trim(args: argparse.Namespace, backend=None):
    from uav_jsbsim.analysis.trim import trim

    return trim(
        backend or _backend(args), args.airspeed, altitude_m=args.altitude,
        temperature_offset_K=args.temperature_offset, name=args.backend,
    )  # fmt: skip


def cmd_trim(args: argparse.Namespace) -> int:
    tr = _trim(args)
    d = tr.as_dict()
    if args.json:
        print(json.dumps(d))
    else:
        print(
            f"Trim on {args.backend} ({args.aircraft}): V_T {tr.airspeed_m_s:g} m/s at {tr.altitude_m:g} m, "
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
    tr = _trim(args, backend)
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


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from uav_jsbsim.analysis.crosscheck import (
        Tolerances,
        crosscheck_steps,
        read_inputs,
        run_crosscheck,
        write_crosscheck,
    )

    # Everything the user gave is checked before anything flies.
    earth = _earth(args)
    crosscheck_steps(args.duration, args.dt)
    params = _load_aircraft(args)
    inputs = read_inputs(args.inputs, params, duration_s=args.duration) if args.inputs else None
    tol = Tolerances(args.tol_position, args.tol_airspeed, args.tol_angle, args.tol_rate)
    air = {}
    if args.mission:  # the air of a mission file: its [wind] table, seed and ground altitude
        from uav_jsbsim.mission import load_mission

        m = load_mission(args.mission)
        air = {"wind": m.wind, "seed": m.seed, "ground_altitude_m": m.sim.ground_altitude_m}
    from uav_jsbsim.sim.outdir import claim_out_dir

    with claim_out_dir(args.out, overwrite=args.overwrite, command="crosscheck") as claimed:
        res = run_crosscheck(
            aircraft=args.aircraft, airspeed_m_s=args.airspeed, altitude_m=args.altitude,
            temperature_offset_K=args.temperature_offset, duration_s=args.duration, dt_s=args.dt, earth=earth,
            inputs=inputs, tolerances=tol, **air,
        )  # fmt: skip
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


def build_parser() -> argparse.ArgumentParser:
    from uav_jsbsim.analysis.crosscheck import DT_RANGE_S, MAX_STEPS

    p = _Parser(
        prog=PROG,
        description="UAV formation flight with dynamic inversion + MPC on JSBSim, and its Python twin.",
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser("trim", help="wings-level straight and level trim")
    _add_flight_condition(t)
    t.set_defaults(func=cmd_trim)

    m = sub.add_parser("modes", help="linearise at trim and print the rigid-body modes")
    _add_flight_condition(m)
    m.set_defaults(func=cmd_modes)

    c = sub.add_parser(
        "crosscheck",
        help="fly the twin and JSBSim with the same inputs and compare",
        description="Fly the twin and JSBSim from JSBSim's trim with the same commands and compare "
        "their states (both models load --aircraft).",
    )
    _add_flight_condition(c, backend=False)
    c.add_argument(
        "--inputs",
        help="CSV with exactly the columns t_s,aileron_rad,elevator_rad,rudder_rad,throttle (absolute "
        "commands, held from each t_s on; trim before the first); default: built-in doublets and multi-sines",
    )
    c.add_argument("--mission", help="fly in the air of this mission file's [wind] table (and its seed)")
    c.add_argument(
        "--duration", type=_positive, default=20.0,
        help=f"s; a whole number of --dt steps, at most {MAX_STEPS:,} steps",
    )  # fmt: skip
    c.add_argument(
        "--dt", type=_within(DT_RANGE_S, "s"), default=0.005,
        help=f"step, s, within [{DT_RANGE_S[0]:g}, {DT_RANGE_S[1]:g}]",
    )  # fmt: skip
    c.add_argument("--out", required=True, help="output folder (new or empty; see --overwrite)")
    c.add_argument("--overwrite", action="store_true", help="clear an earlier cross-check's folder first")
    c.add_argument(
        "--tol-position", type=_positive, default=0.5, help="largest |JSBSim - twin| in x, y, z, m"
    )
    c.add_argument("--tol-airspeed", type=_positive, default=0.05, help="largest |JSBSim - twin| in V_T, m/s")
    c.add_argument(
        "--tol-angle", type=_positive, default=2e-3, help="largest |JSBSim - twin| in an angle, rad"
    )
    c.add_argument(
        "--tol-rate", type=_positive, default=1e-2, help="largest |JSBSim - twin| in p, q, r, rad/s"
    )
    c.set_defaults(func=cmd_crosscheck)

    try:
        from uav_jsbsim.sim.cli_run import add_run_commands
    except ImportError:  # pragma: no cover - during development only
        pass
    else:
        add_run_commands(sub)
    __import__("uav_jsbsim.sim.cli_campaign", fromlist=["_"]).add_campaign_command(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:  # the environment's UAV_JSBSIM_JIT is read here, before anything else imports the kernels
        from uav_jsbsim import _jit  # noqa: F401
    except UserError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim

    quiet_jsbsim()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UserError as exc:
        from uav_jsbsim.model.params import AircraftFileError

        message = _one_line(str(exc))  # one line, whatever the message (or a name in it) held
        if isinstance(exc, AircraftFileError) and getattr(args, "aircraft", None):
            message = f"--aircraft {args.aircraft}: {message}"  # JSBSim found it broken
        print(f"{PROG} {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not the user's doing: one line, and how to see more
        if os.environ.get("UAV_JSBSIM_DEBUG"):
            raise
        print(
            f"uav-jsbsim {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(set UAV_JSBSIM_DEBUG=1 for the traceback, and please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
