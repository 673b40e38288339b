"""What every command shares: exit codes, one-line argparse errors, number types, the flight condition."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from uav_jsbsim.errors import UserError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
PROG = "uav-jsbsim"


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("uav-jsbsim")
    except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
        return "unknown (not installed)"


def one_line(text: str) -> str:
    """``text`` on one line: runs of whitespace become one space, other unprintables escapes."""
    text = " ".join(text.split())
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where there is none (required or unset options)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.required:
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (and whose help shows defaults)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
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
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


# argparse prefixes a type function's message with "argument --name: ".
def number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def positive(text: str) -> float:
    v = number(text)
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def within(bounds: tuple[float, float], unit: str, why: str = "") -> Callable[[str], float]:
    lo, hi = bounds

    def conv(text: str) -> float:
        v = number(text)
        if not lo <= v <= hi:  # also refuses NaN
            why_ = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(f"must be within [{lo:g}, {hi:g}] {unit}{why_}, got {text!r}")
        return v

    return conv


def add_flight_condition(p: argparse.ArgumentParser, *, backend: bool = True) -> None:
    from uav_jsbsim.analysis.trim import TRIM_AIRSPEED_RANGE_M_S
    from uav_jsbsim.model.atmosphere import ALTITUDE_RANGE_M, TEMPERATURE_OFFSET_RANGE_K

    if backend:
        p.add_argument("--backend", choices=("jsbsim", "twin"), default="jsbsim", help="model to use")
    p.add_argument("--aircraft", default="aerosonde", help="aircraft under the JSBSim root's aircraft/")
    p.add_argument(
        "--airspeed", type=within(TRIM_AIRSPEED_RANGE_M_S, "m/s"), default=25.0,
        help=f"true airspeed, m/s, within [{TRIM_AIRSPEED_RANGE_M_S[0]:g}, {TRIM_AIRSPEED_RANGE_M_S[1]:g}]",
    )  # fmt: skip
    p.add_argument(
        "--altitude", type=within(ALTITUDE_RANGE_M, "m", "the 1976 standard atmosphere"),
        default=1000.0,
        help=f"altitude above MSL, m, within [{ALTITUDE_RANGE_M[0]:g}, {ALTITUDE_RANGE_M[1]:g}]",
    )  # fmt: skip
    p.add_argument(
        "--temperature-offset",
        type=within(TEMPERATURE_OFFSET_RANGE_K, "K", "Earth's recorded extremes"),
        default=0.0,
        help="offset to the standard-atmosphere temperature, K, within "
        f"[{TEMPERATURE_OFFSET_RANGE_K[0]:g}, {TEMPERATURE_OFFSET_RANGE_K[1]:g}]",
    )
    p.add_argument(
        "--earth", choices=("flat", "wgs84"), default=None,
        help="JSBSim's earth model (the twin's earth is flat; default: flat)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")


def load_aircraft(args: argparse.Namespace):
    """The aircraft's parameters, or a UserError naming --aircraft (unknown name, broken file)."""
    from uav_jsbsim.model.params import load_params

    try:
        return load_params(args.aircraft)
    except UserError as exc:
        raise UserError(f"--aircraft {args.aircraft}: {exc}") from None


def earth_model(args: argparse.Namespace) -> str:
    """The earth model, refusing it for the twin (which has one earth: the flat one)."""
    if getattr(args, "backend", "jsbsim") == "twin" and args.earth is not None:
        raise UserError("--earth applies to the JSBSim backend only; the twin flies the flat earth")
    return args.earth or "flat"


def make_backend(args: argparse.Namespace):
    earth = earth_model(args)
    params = load_aircraft(args)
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


def trim_at(args: argparse.Namespace, backend=None):
    from uav_jsbsim.analysis.envelope import explain_trim_failure
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.errors import TrimError

    backend = backend or make_backend(args)
    try:
        return trim(
            backend, args.airspeed, altitude_m=args.altitude, temperature_offset_K=args.temperature_offset,
            name=args.backend,
        )  # fmt: skip
    except TrimError as exc:  # a table-driven aircraft: where it does trim
        raise explain_trim_failure(backend, exc, args.altitude, args.temperature_offset) from None
