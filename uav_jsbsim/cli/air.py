"""``uav-jsbsim air``: sample a mission's air at given points without flying anything."""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_jsbsim.cli.common import EXIT_OK
from uav_jsbsim.errors import UserError


def cmd_air(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd

    from uav_jsbsim.analysis.air import INPUT_COLUMNS, OUTPUT_COLUMNS, sample_air
    from uav_jsbsim.mission import load_mission

    mission = load_mission(args.mission, list(args.set or []))
    try:
        table = pd.read_csv(args.points)
    except (OSError, ValueError) as exc:
        raise UserError(f"--points {args.points}: cannot read it as CSV ({exc})") from exc
    missing = [c for c in INPUT_COLUMNS if c not in table.columns]
    if missing:
        raise UserError(f"--points {args.points} lacks the column(s) {', '.join(missing)}")
    try:
        points = table[list(INPUT_COLUMNS)].to_numpy(dtype=float)
    except ValueError as exc:
        raise UserError(f"--points {args.points}: a value is not a number ({exc})") from exc
    wind = sample_air(mission, points)
    out = pd.DataFrame(np.column_stack([points, wind]), columns=list(OUTPUT_COLUMNS))
    out["member"] = out["member"].astype(int)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    out.to_csv(args.out, index=False, float_format="%.9g")
    print(f"{mission.name}: the air at {len(out)} points -> {args.out}")
    return EXIT_OK


def add_commands(sub) -> None:
    """Register ``air`` on the ``uav-jsbsim`` sub-command parser."""
    a = sub.add_parser(
        "air",
        help="sample a mission's air (steady + gusts + turbulence) at points, without flying",
        description="Sample the wind a mission's members would feel at the points of a CSV file "
        "(columns t_s, member, x_m, y_m, z_m; mission frame, NED): the output adds "
        "wind_n_m_s, wind_e_m_s, wind_d_m_s.",
    )
    a.add_argument("mission", help="mission TOML (a path, or the name of a shipped mission)")
    a.add_argument("--points", required=True, help="CSV with the columns t_s, member, x_m, y_m, z_m")
    a.add_argument("--out", required=True, help="CSV to write")
    a.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a mission field, e.g. --set seed=3 (repeatable)")  # fmt: skip
    a.set_defaults(func=cmd_air)
