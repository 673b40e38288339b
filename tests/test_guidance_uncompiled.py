"""The guidance laws give the same numbers compiled and uncompiled (``UAV_JSBSIM_JIT=off``): one body each.

A formation with a leader, a follower, an obstacle, wind and the path preview is
flown for a few hundred guidance ticks on the preview's kinematic model in this
process and in a subprocess with the other setting of the switch; the commands
agree to 1e-12 relative.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from uav_jsbsim.kernels import COMPILED, JIT_ENV

SCENARIO = """
import sys
import numpy as np
from uav_jsbsim.guidance.los import LOSParams
from uav_jsbsim.guidance.pipeline import FormationGuidance, FormationParams, kinematic_step
from uav_jsbsim.guidance.waypoints import WaypointManager

def fly():
    wps = [[[800, 0, -50], [800, 800, -60], [0, 800, -50]], [[800, 50, -50], [800, 850, -60], [0, 850, -50]]]
    for avoiders in ("all", "rigid"):
        fp = FormationParams(obstacle_avoiders=avoiders, slot_frame="heading")
        g = FormationGuidance(
            WaypointManager(wps), LOSParams(), fp,
            leaders=[None, 0], slots_m=[[0, 0, 0], [-40, 40, 0]], obstacles_ned_m=[[400, 20, -50]],
            obstacle_radius_m=30.0, airspeed_m_s=25.0,
        )
        x = np.zeros((2, 12))
        x[:, 2], x[:, 3], x[:, 4] = -50.0, 25.0, 0.05
        x[1, :2] = (-40.0, 40.0)
        wind = np.array([[2.0, -3.0, 0.0], [2.0, -3.0, 0.0]])
        out = []
        for k in range(400):
            step = g.step(0.1 * k, x, wind)
            out.append(step.rates_rad_s.ravel())
            out.append(step.airspeed_m_s)
            if k % 50 == 0:
                out.append(g.preview_rates(0.1 * k, x, 40, 0.02).ravel())
            x = kinematic_step(x, step.rates_rad_s, 0.1)
    return np.concatenate(out)

if __name__ == "__main__":
    np.save(sys.argv[1], fly())
"""


def test_compiled_and_uncompiled_guidance_agree(tmp_path: Path) -> None:
    script = tmp_path / "scenario.py"
    script.write_text(SCENARIO)
    here = tmp_path / "here.npy"
    other = tmp_path / "other.npy"
    env = {k: v for k, v in os.environ.items() if k != JIT_ENV}
    env[JIT_ENV] = "off" if COMPILED else "auto"
    subprocess.run([sys.executable, str(script), str(here)], check=True, timeout=900)
    subprocess.run([sys.executable, str(script), str(other)], check=True, timeout=900, env=env)
    a, b = np.load(here), np.load(other)
    assert a.shape == b.shape and a.size > 2000
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
