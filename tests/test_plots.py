"""Smoke tests: every plot writes a non-empty PNG for 1 and 10 members."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.sim.plots import plot_all, plot_rates, plot_top_view

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def synthetic_log(n_members: int, *, full: bool = True) -> pd.DataFrame:
    t = np.arange(0.0, 30.0, 0.5)
    frames = []
    for m in range(n_members):
        ang = 0.05 * t + m * 0.3
        df = pd.DataFrame(
            {
                "t_s": t,
                "member": m,
                "x_m": 25 * t,
                "y_m": 40.0 * m + 30 * np.sin(ang),
                "z_m": -50.0 - 0.5 * t,
            }
        )
        if full:
            for k, name in enumerate(("p", "q", "r")):
                df[f"{name}_rad_s"] = 0.1 * np.sin(t + k)
                df[f"{name}_ref_rad_s"] = 0.1 * np.sin(t + k + 0.1)
            df["vt_m_s"] = 25 + np.sin(t)
            df["vt_ref_m_s"] = 25.0
            df["alpha_rad"] = 0.05
            df["beta_rad"] = 0.0
            df["phi_rad"] = 0.2 * np.sin(t)
            df["theta_rad"] = 0.05
            df["psi_rad"] = np.mod(0.3 * t, 2 * np.pi) - np.pi
            df["phi_cmd_rad"] = 0.2
            df["aileron_rad"] = 0.01 * np.sin(t)
            df["elevator_rad"] = -0.02
            df["rudder_rad"] = 0.0
            df["throttle"] = 0.6
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


@pytest.mark.parametrize("n_members", [1, 10])
def test_plot_all_writes_pngs(tmp_path, n_members: int) -> None:
    log = synthetic_log(n_members)
    waypoints = [[(300, 40.0 * m, -60), (700, 40.0 * m, -65)] for m in range(n_members)]
    paths = plot_all(
        log,
        tmp_path / "plots",
        waypoints_ned_m=waypoints,
        obstacles_ned_m=[(400, 100, -55), (600, -50, -60)],
        safety_radius_m=[30.0, 20.0],
        d0_m=30.0,
        min_separation_m=10.0,
        d_max_m=150.0,
        prefix="run_",
    )
    assert set(paths) == {
        "trajectory_3d",
        "top_view",
        "clearance",
        "rates",
        "controls",
        "air_data",
        "attitude",
    }
    for path in paths.values():
        assert path.name.startswith("run_") and path.suffix == ".png"
        data = path.read_bytes()
        assert len(data) > 1000 and data.startswith(PNG_MAGIC)


def test_plots_tolerate_missing_columns_and_geometry(tmp_path) -> None:
    log = synthetic_log(3, full=False)
    paths = plot_all(log, tmp_path)
    assert all(p.stat().st_size > 0 for p in paths.values())
    assert plot_rates(log, tmp_path / "r.png").stat().st_size > 0
    assert plot_top_view(log, tmp_path / "nested" / "top.png").stat().st_size > 0
