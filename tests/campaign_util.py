"""Small campaigns for the campaign tests (twin backend, a second or two of flight each)."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

#: Attitude hold on the twin, 1.5 s, with the classical comparison: 2 points x 2 runs.
ATTITUDE: dict[str, Any] = {
    "name": "tiny_attitude",
    "mission": "attitude_hold.toml",
    "runs": 2,
    "seed": 7,
    "set": {"sim.backend": "twin", "sim.duration_s": 1.5, "sim.linger_s": 0.0},
    "sweep": [{"field": "members.0.airspeed_m_s", "values": [22.0, 28.0]}],
    "dispersion": [
        {
            "field": "aircraft.truth_overrides.Cm_alpha",
            "distribution": "uniform",
            "low": -0.2,
            "high": 0.2,
            "relative": True,
        },
        {
            "field": "aircraft.truth_overrides.mass_kg",
            "distribution": "normal",
            "sigma": 0.05,
            "relative": True,
        },
    ],
}

#: The two-UAV formation with the obstacle on the twin, 4 s: every formation metric exists.
FORMATION: dict[str, Any] = {
    "name": "tiny_formation",
    "mission": "formation_obstacle.toml",
    "runs": 6,
    "seed": 3,
    # A short leg each, so that the runs complete (pass their waypoints) within seconds.
    "set": {
        "sim.backend": "twin",
        "sim.duration_s": 8.0,
        "sim.linger_s": 0.0,
        "mpc.horizon": 5,
        "members.0.waypoints_m": [[200.0, 200.0, -50.0]],
        "members.1.waypoints_m": [[200.0, 250.0, -50.0]],
        "obstacles.0.position_m": [400.0, 300.0, -50.0],
    },
    "dispersion": [
        {"field": "members.1.initial_position_m.1", "distribution": "normal", "sigma": 15.0},
        {
            "field": "aircraft.truth_overrides.Cn_beta",
            "distribution": "uniform",
            "low": -0.2,
            "high": 0.2,
            "relative": True,
        },
    ],
    "criterion": [
        {"name": "separation_45m", "metric": "separation_min_m", "min": 45.0},
        {"name": "slot", "metric": "slot_error_max_m", "max": 10.0},
    ],
}


def spec_dict(base: dict[str, Any], **changes: Any) -> dict[str, Any]:
    d = copy.deepcopy(base)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(d: dict[str, Any]) -> str:
    """A campaign dict as TOML: scalars first, then [set], [report], then the arrays of tables."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict | list)]
    for table in ("set", "report"):
        if table in d:
            lines.append(f"[{table}]")
            lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in d[table].items()]
    for arr in ("sweep", "dispersion", "criterion"):
        for item in d.get(arr, []):
            lines.append(f"[[{arr}]]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


def write_spec(folder: Path, d: dict[str, Any], name: str = "campaign.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(to_toml(d))
    return path


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def without(rows: list[dict[str, str]], columns: tuple[str, ...]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in columns} for r in rows]


_FLOWN: dict[str, tuple[Path, Any, list[dict[str, str]]]] = {}


def attitude_on_two_workers(tmp_path_factory: Any) -> tuple[Path, Any, list[dict[str, str]]]:
    """(folder, result, rows) of :data:`ATTITUDE` flown on a local pool of 2 workers, flown once per test
    process: the reference of tests/test_campaign_run.py and tests/test_campaign_dask.py (one xdist group,
    so one worker flies it for both). Read it, never write into its folder."""
    from uav_jsbsim.campaign import campaign_from_dict, run_campaign

    if "attitude" not in _FLOWN:  # a test process has one session, so one tmp_path_factory
        folder = tmp_path_factory.mktemp("pool") / "two_workers"
        spec = campaign_from_dict(ATTITUDE, folder.parent / f"{folder.name}.toml")
        res = run_campaign(spec, folder, progress=False, workers=2)
        _FLOWN["attitude"] = (folder, res, read_rows(folder / "runs.csv"))
    return _FLOWN["attitude"]
