"""``uav-jsbsim export RUN_DIR --format acmi|acmi-zip|kml [--out FILE]``: replay files of a run."""

from __future__ import annotations

import argparse

from uav_jsbsim.cli.common import EXIT_OK
from uav_jsbsim.mission import EXPORT_FORMATS


def cmd_export(args: argparse.Namespace) -> int:
    from uav_jsbsim.post.export import export_run

    path = export_run(args.run_dir, args.format, args.out, reference_time=args.start)
    print(f"{args.format}: {path}")
    return EXIT_OK


def add_commands(sub) -> None:
    e = sub.add_parser(
        "export",
        help="write a run folder's flight as a Tacview (ACMI 2.2) or Google Earth (KML) replay file",
    )
    e.add_argument(
        "run_dir", metavar="RUN_DIR", help="the --out folder of uav-jsbsim run (log.csv, mission.toml)"
    )
    e.add_argument(
        "--format", required=True, choices=EXPORT_FORMATS,
        help="acmi: Tacview text; acmi-zip: the same, zipped (.zip.acmi); kml: Google Earth; "
        "html: an interactive 3-D plot (needs plotly: the [html] extra)",
    )  # fmt: skip
    e.add_argument(
        "--out",
        help="file to write (default: RUN_DIR/replay.acmi, replay.zip.acmi, replay.kml, trajectory_3d.html)",
    )
    e.add_argument("--start", help="UTC time of t = 0 in the file, e.g. 2024-05-01T09:30:00Z "
                   "(default 2000-01-01T12:00:00Z: a mission has no date)")  # fmt: skip
    e.set_defaults(func=cmd_export)
