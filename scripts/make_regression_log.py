"""Regenerate the stored regression log ``tests/data/regression_formation/`` (twin, 120 s).

The formation flies through the obstacle encounter (the avoidance law is active from about
100 s, the closest approach follows), so the stored log pins the avoidance and repulsion laws too;
one row every 150 steps (0.75 s) keeps the file below 300 kB.

Run this only when a change of the results is intended (and say why in the commit):
``python scripts/make_regression_log.py``. The test (tests/test_regression_log.py) flies the
stored ``mission.toml`` and compares every column of the log with the stored ``log.csv``.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "regression_formation"
OVERRIDES = [
    "sim.backend=twin",
    "sim.duration_s=120",
    "logging.every_n_steps=150",
    "logging.solve_time=false",
    "logging.plots=false",
]


def main() -> None:
    mission = load_mission("formation_obstacle.toml", OVERRIDES)
    with tempfile.TemporaryDirectory() as tmp:
        res = run_mission(mission, Path(tmp) / "run", progress=False)
        DATA.mkdir(parents=True, exist_ok=True)
        for name in ("log.csv", "mission.toml"):
            shutil.copy(res.out_dir / name, DATA / name)
    print(f"wrote {DATA} ({res.status.value}, {res.steps} steps)")


if __name__ == "__main__":
    main()
