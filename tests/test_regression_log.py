"""A flown log against a stored one, column by column (as JSBSim's own regression tests do).

The stored run is ``tests/data/regression_formation/`` (the twin formation mission, 120 s through
the obstacle encounter, a row every 0.75 s; its ``mission.toml`` pinned beside the log, so editing
the shipped mission file does not move it).
A difference beyond the tolerance prints a per-column table of the largest differences.
Regenerate with ``scripts/make_regression_log.py`` only for an intended change of results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission

DATA = Path(__file__).parent / "data" / "regression_formation"
#: Absolute tolerance per column family (SI units): floating-point reordering is far below these.
ATOL = {"_m": 1e-6, "_rad": 1e-9, "_rad_s": 1e-9, "_m_s": 1e-8}
DEFAULT_ATOL = 1e-9


def _tolerance(column: str) -> float:
    return next((v for suffix, v in ATOL.items() if column.endswith(suffix)), DEFAULT_ATOL)


def difference_table(stored: pd.DataFrame, flown: pd.DataFrame) -> tuple[list[str], str]:
    """Failing columns and a printable table of max |difference| vs tolerance for every column."""
    lines = [f"{'column':28s} {'max |diff|':>12s} {'tolerance':>10s} {'at t_s':>8s}"]
    failing = []
    for c in stored.columns:
        if c == "member":
            continue
        a = stored[c].to_numpy(float)
        b = flown[c].to_numpy(float)
        both_nan = np.isnan(a) & np.isnan(b)
        d = np.where(both_nan, 0.0, np.abs(a - b))
        d = np.where(np.isnan(d), np.inf, d)  # NaN on one side only is a difference
        i = int(np.argmax(d)) if len(d) else 0
        worst = float(d[i]) if len(d) else 0.0
        tol = _tolerance(c)
        flag = "" if worst <= tol else "  FAIL"
        if flag:
            failing.append(c)
        lines.append(f"{c:28s} {worst:12.3e} {tol:10.1e} {stored.t_s.iloc[i]:8.2f}{flag}")
    return failing, "\n".join(lines)


def test_flown_log_matches_the_stored_log(tmp_path):
    mission = load_mission(DATA / "mission.toml")
    res = run_mission(mission, tmp_path / "run", progress=False)
    stored = pd.read_csv(DATA / "log.csv")
    flown = pd.read_csv(res.out_dir / "log.csv")
    assert list(flown.columns) == list(stored.columns), "the log schema changed"
    assert len(flown) == len(stored), f"{len(flown)} rows flown, {len(stored)} stored"
    assert (flown.member == stored.member).all()
    failing, table = difference_table(stored, flown)
    assert not failing, "flown log differs from tests/data/regression_formation/log.csv:\n" + table


def test_the_comparison_catches_a_change(tmp_path):
    # The table must fail on a perturbed copy: a comparison that cannot fail proves nothing.
    stored = pd.read_csv(DATA / "log.csv")
    changed = stored.copy()
    changed.loc[len(changed) // 2, "phi_rad"] += 1e-6
    failing, table = difference_table(stored, changed)
    assert failing == ["phi_rad"] and "FAIL" in table


def test_the_stored_log_covers_the_obstacle_encounter():
    # a log that never comes within the obstacle's trigger would miss any change to avoidance
    stored = pd.read_csv(DATA / "log.csv")
    mission = load_mission(DATA / "mission.toml")
    (obstacle,) = mission.obstacles
    trigger_m = mission.formation.obstacle_trigger_m
    centre = np.asarray(obstacle.position_m)
    d = np.hypot(stored.x_m - centre[0], stored.y_m - centre[1])
    assert d.min() < trigger_m / 2 and d.iloc[-2:].min() > d.min()  # closest approach, and past it
    active = stored.law_obstacle.fillna(0.0) != 0.0
    assert active.sum() >= 10 and (stored.delta_obstacle_rad_s[active] != 0.0).all()
    assert (DATA / "log.csv").stat().st_size < 300_000
