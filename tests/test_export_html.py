"""The interactive 3-D plot (plotly): what is drawn, the stated vertical scale, the file."""

import numpy as np
import pandas as pd
import pytest

from tests.test_export import flight_rows, run_folder
from uav_jsbsim.cli import main
from uav_jsbsim.post.html import trajectory_figure
from uav_jsbsim.post.replay import load_replay


def test_the_figure_draws_the_log_with_the_altitude_stretched_as_its_axis_says(tmp_path):
    rows = flight_rows()
    run_folder(tmp_path, rows)
    fig = trajectory_figure(load_replay(tmp_path))
    lines = [t for t in fig.data if t.type == "scatter3d" and t.mode == "lines"]
    assert [t.name for t in lines] == ["lead", "wing"]
    log = pd.DataFrame(rows)
    for t in lines:
        mine = log[log.member == t.name]
        np.testing.assert_array_equal(t.x, mine.y_m)  # east
        np.testing.assert_array_equal(t.y, mine.x_m)  # north
        np.testing.assert_array_equal(t.z, -mine.z_m)  # altitude, in metres
    assert sum(t.type == "surface" for t in fig.data) == 1  # the obstacle's safety sphere
    scene = fig.layout.scene
    ratio = scene.aspectratio
    k = int(scene.zaxis.title.text.split("x")[-1])
    assert k in (1, 2, 5, 10, 20, 50, 100) and k > 1
    # box per metre: east and north alike, altitude k times more, k as the axis title says
    e_span, n_span = np.ptp(log.y_m), np.ptp(log.x_m)  # the tracks span the waypoints and the obstacle
    assert ratio.x / ratio.y == pytest.approx(e_span / n_span, rel=1e-9)
    # altitude: from the obstacle sphere's bottom (50 - 40 m) to the highest logged point
    assert ratio.z / ratio.x == pytest.approx(k * (-log.z_m.min() - 10.0) / e_span, rel=1e-9)
    assert f"vertical scale x{k}" in fig.layout.title.text


def test_export_html_writes_one_self_contained_file_the_same_twice(tmp_path, capsys):
    run_folder(tmp_path, flight_rows(5))
    assert main(["export", str(tmp_path), "--format", "html"]) == 0
    a = (tmp_path / "trajectory_3d.html").read_bytes()
    assert b"uav_jsbsim_trajectory_3d" in a and b"plotly" in a and len(a) > 1_000_000  # plotly.js inside
    assert main(["export", str(tmp_path), "--format", "html"]) == 0
    assert (tmp_path / "trajectory_3d.html").read_bytes() == a


def test_the_html_export_is_refused_before_flying_without_plotly(monkeypatch):
    import importlib.util

    from tests.test_export import mission_dict
    from uav_jsbsim.errors import UserError
    from uav_jsbsim.mission import mission_from_dict

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "plotly" else real(name, *a)
    )
    with pytest.raises(UserError, match=r"needs plotly: pip install 'uav-jsbsim\[html\]'"):
        mission_from_dict(mission_dict(export=["acmi", "html"]))
    mission_from_dict(mission_dict(export=["acmi"]))  # the others need nothing
