"""``uav-jsbsim`` command line: one module per command.

``trim`` and ``modes`` (:mod:`~uav_jsbsim.cli.model`), ``crosscheck``
(:mod:`~uav_jsbsim.cli.crosscheck`), ``run`` and ``reproduce``
(:mod:`~uav_jsbsim.cli.run`), ``campaign`` (:mod:`~uav_jsbsim.cli.campaign`),
``export`` (:mod:`~uav_jsbsim.cli.export`), ``air`` (:mod:`~uav_jsbsim.cli.air`),
``aircraft list`` (:mod:`~uav_jsbsim.cli.aircraft`);
what they share is in :mod:`~uav_jsbsim.cli.common`.

Errors a user can cause end in one line on stderr and exit code 2 (argparse's
own errors too); a failed cross-check or a mission that did not complete exits
1. Every option is checked before anything flies: numbers against their ranges,
the aircraft against the JSBSim root, an inputs file row by row.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from uav_jsbsim.cli.common import EXIT_INTERNAL, EXIT_USAGE, PROG, Parser, one_line, package_version
from uav_jsbsim.errors import UserError

__all__ = ["build_parser", "main"]


#: the command modules, in the order ``--help`` lists their commands; each has ``add_commands(sub)``
COMMAND_MODULES = ("model", "crosscheck", "run", "campaign", "export", "air", "aircraft")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog=PROG,
        description="UAV formation flight with dynamic inversion + MPC on JSBSim, and its Python twin.",
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"uav_jsbsim.cli.{name}").add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:  # the environment's UAV_JSBSIM_JIT is read here, before anything else imports the kernels
        from uav_jsbsim import kernels  # noqa: F401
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

        message = one_line(str(exc))  # one line, whatever the message (or a name in it) held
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
            f"{PROG} {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(set UAV_JSBSIM_DEBUG=1 for the traceback, and please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
