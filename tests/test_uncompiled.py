"""The laws run uncompiled (``UAV_JSBSIM_JIT=off``) fly the very log the compiled run flies.

With the switch off, the decorator hands every kernel back as the plain function: the same
bodies, run by the Python interpreter. ``formation_obstacle`` (two members, waypoints, the
formation and avoidance laws, DI + MPC) is flown for 5 s on each backend, compiled in this
process and uncompiled in a child process, and the two logs must agree column by column.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim import kernels
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission

#: relative agreement of every logged number (compiled and plain-Python arithmetic may differ in the
#: last bits: numba may contract a * b + c into a fused multiply-add and calls its own libm)
RTOL = 1e-9
#: the absolute floor for values near 0 (SI units: m, rad, m/s, rad/s, 1): |a - b| <= RTOL |a| + ATOL
ATOL = 1e-12
OVERRIDES = ["sim.duration_s=5", "logging.plots=false", "logging.solve_time=false", "logging.every_n_steps=5"]

_FLY = """
import sys
from uav_jsbsim import kernels
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission
assert not kernels.COMPILED
res = run_mission(load_mission("formation_obstacle.toml", sys.argv[2:]), sys.argv[1], progress=False)
print(res.status.value)
"""


def differing_columns(a: pd.DataFrame, b: pd.DataFrame) -> dict[str, float]:
    """Columns where the logs differ beyond ``RTOL``/``ATOL`` (NaN equals NaN), with the worst excess."""
    bad = {}
    for c in a.columns:
        if c == "member":
            if not (a[c] == b[c]).all():
                bad[c] = np.inf
            continue
        x, y = a[c].to_numpy(float), b[c].to_numpy(float)
        same_nan = np.isnan(x) & np.isnan(y)
        excess = np.where(same_nan, 0.0, np.abs(x - y) - (RTOL * np.maximum(np.abs(x), np.abs(y)) + ATOL))
        excess = np.where(np.isnan(excess), np.inf, excess)  # NaN on one side only
        if excess.max(initial=-1.0) > 0.0:
            bad[c] = float(excess.max())
    return bad


def test_the_comparison_catches_a_difference():
    a = pd.DataFrame(
        {"t_s": [0.0, 0.1], "member": ["m", "s"], "x_m": [1000.0, np.nan], "p_rad_s": [0.0, 1e-13]}
    )
    assert differing_columns(a, a.copy()) == {}
    b = a.copy()
    b.loc[0, "x_m"] = 1000.0 * (1 + 3 * RTOL)
    b.loc[1, "p_rad_s"] = 2 * ATOL  # near 0: the floor decides
    assert set(differing_columns(a, b)) == {"x_m", "p_rad_s"}
    b = a.copy()
    b.loc[1, "x_m"] = 0.0  # NaN against a number
    assert set(differing_columns(a, b)) == {"x_m"}


@pytest.mark.slow  # the uncompiled run takes tens of seconds
@pytest.mark.parametrize("backend", ["twin", "jsbsim"])
def test_formation_obstacle_uncompiled_flies_the_compiled_log(backend, tmp_path):
    if not kernels.COMPILED:
        pytest.skip("this run is uncompiled itself: nothing to compare with")
    over = [f"sim.backend={backend}", *OVERRIDES]
    compiled = run_mission(
        load_mission("formation_obstacle.toml", over), tmp_path / "compiled", progress=False
    )
    env = {**os.environ, "UAV_JSBSIM_JIT": "off", "JSBSIM_DEBUG": "0"}
    cmd = [sys.executable, "-c", _FLY, str(tmp_path / "plain"), *over]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split() == [compiled.status.value]
    a = pd.read_csv(tmp_path / "compiled" / "log.csv", dtype={"member": str})
    b = pd.read_csv(tmp_path / "plain" / "log.csv", dtype={"member": str})
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 2 * 201
    assert differing_columns(a, b) == {}
