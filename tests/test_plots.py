"""Plots: what is drawn, read back from the returned figures (not file sizes)."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from uav_jsbsim.sim.plots import (
    DEG,
    DPI,
    PlotScene,
    member_label,
    plot_air_data,
    plot_all,
    plot_clearance,
    plot_rates,
    plot_top_view,
    plot_trajectory_3d,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NAMES = ["master", "wing1", "wing2"]


def synthetic_log(members, *, full: bool = True) -> pd.DataFrame:
    """Rows tick by tick, members in mission order within a tick (as the logger writes them)."""
    t = np.arange(0.0, 30.0, 0.5)
    frames = []
    for k, m in enumerate(members):
        ang = 0.05 * t + k * 0.3
        df = pd.DataFrame(
            {"t_s": t, "member": m, "x_m": 25 * t, "y_m": 40.0 * k + 30 * np.sin(ang), "z_m": -50.0 - 0.5 * t}
        )
        if full:
            for j, name in enumerate(("p", "q", "r")):
                df[f"{name}_rad_s"] = 0.1 * np.sin(t + j + k)
                df[f"{name}_ref_rad_s"] = 0.1 * np.sin(t + j + k + 0.1)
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
    return pd.concat(frames).sort_values("t_s", kind="stable").reset_index(drop=True)


def _lines(ax, label):
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def _legend_texts(fig: Figure) -> list[str]:
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_top_view_puts_east_on_the_horizontal_axis_and_north_up():
    log = synthetic_log(NAMES)
    fig = plot_top_view(log)
    ax = fig.axes[0]
    for k, name in enumerate(NAMES):
        (line,) = _lines(ax, name)
        tr = log[log.member == name]
        np.testing.assert_array_equal(line.get_xdata(), tr.y_m.to_numpy())  # east horizontal
        np.testing.assert_array_equal(line.get_ydata(), tr.x_m.to_numpy())  # north vertical
        assert line.get_color() == f"C{k}"
    assert ax.get_xlabel().startswith("east") and ax.get_ylabel().startswith("north")
    assert ax.get_aspect() == 1.0  # equal scale


def test_top_view_draws_trigger_and_safety_circles_with_their_radii():
    log = synthetic_log(NAMES)
    obstacles = [(400.0, 100.0, -55.0), (600.0, -50.0, -60.0)]
    fig = plot_top_view(log, obstacles_ned_m=obstacles, safety_radius_m=[30.0, 20.0], obstacle_trigger_m=180)
    patches = [p for p in fig.axes[0].patches if isinstance(p, Circle)]
    trig = sorted((p.center, p.radius, p.get_linestyle()) for p in patches if p.get_gid() == "trigger")
    safe = sorted((p.center, p.radius) for p in patches if p.get_gid() == "safety")
    # Centres at (east, north) of each obstacle.
    assert trig == sorted([((100.0, 400.0), 180.0, "--"), ((-50.0, 600.0), 180.0, "--")])
    assert safe == sorted([((100.0, 400.0), 30.0), ((-50.0, 600.0), 20.0)])
    assert "trigger 180 m" in _legend_texts(fig)
    # No trigger distance: no trigger circle.
    fig = plot_top_view(log, obstacles_ned_m=obstacles, safety_radius_m=30.0, obstacle_trigger_m=None)
    assert not [p for p in fig.axes[0].patches if p.get_gid() == "trigger"]


def test_waypoints_follow_the_mission_order_of_members_and_their_acceptance_radius():
    log = synthetic_log(["wing2", "master"])  # not alphabetical: mission order is first appearance
    wps = [[(300.0, 80.0, -60.0)], [(700.0, 0.0, -65.0)]]
    fig = plot_top_view(log, waypoints_ned_m=wps, acceptance_radius_m=25.0)
    acc = [p for p in fig.axes[0].patches if p.get_gid() == "acceptance"]
    assert sorted((p.center, p.radius) for p in acc) == [((0.0, 700.0), 25.0), ((80.0, 300.0), 25.0)]
    colour = {p.center: p.get_edgecolor() for p in acc}
    (wing2,) = _lines(fig.axes[0], "wing2")
    from matplotlib.colors import to_rgba

    assert colour[(80.0, 300.0)] == to_rgba(wing2.get_color())  # wing2's waypoint in wing2's colour


def test_members_are_named_by_their_mission_names_or_indices():
    fig = plot_rates(synthetic_log(NAMES))
    assert _legend_texts(fig)[:3] == NAMES
    fig = plot_rates(synthetic_log([0, 1]))
    assert _legend_texts(fig)[:2] == ["member 0", "member 1"]
    assert member_label(np.int64(3)) == "member 3" and member_label("leader") == "leader"
    fig = plot_clearance(synthetic_log(NAMES))
    assert {ln.get_label() for ln in fig.axes[1].get_lines()} >= {"master - wing1", "wing1 - wing2"}


def test_references_are_dashed_and_drawn_from_the_reference_columns():
    log = synthetic_log(NAMES)
    fig = plot_rates(log)
    ax_p = fig.axes[0]
    for name in NAMES:
        tr = log[log.member == name]
        (sig,) = _lines(ax_p, name)
        (ref,) = _lines(ax_p, f"{name} reference")
        assert sig.get_linestyle() == "-" and ref.get_linestyle() == "--"
        assert ref.get_color() == sig.get_color()
        np.testing.assert_allclose(sig.get_ydata(), tr.p_rad_s * DEG)
        np.testing.assert_allclose(ref.get_ydata(), tr.p_ref_rad_s * DEG)
        np.testing.assert_array_equal(ref.get_xdata(), tr.t_s)
    assert "reference / command" in _legend_texts(fig)
    # A quantity without a reference column has no dashed line.
    fig = plot_air_data(log)
    assert not [ln for ln in fig.axes[1].get_lines() if ln.get_linestyle() == "--"]


def _spans(ax) -> np.ndarray:
    return np.array([np.ptp(ax.get_xlim3d()), np.ptp(ax.get_ylim3d()), np.ptp(ax.get_zlim3d())])


def test_trajectory_3d_stretches_the_altitude_by_the_factor_stated_on_the_axis():
    log = synthetic_log(NAMES)  # 725 m north, ~100 m east, 15 m of climb
    fig = plot_trajectory_3d(log, obstacles_ned_m=[(400.0, 100.0, -55.0)], safety_radius_m=30.0)
    ax = fig.axes[0]
    spans, box = _spans(ax), np.asarray(ax.get_box_aspect())
    # East and north: metres per unit of box length the same; the altitude k times more.
    assert box[0] / spans[0] == pytest.approx(box[1] / spans[1], rel=1e-9)
    k = (box[2] / spans[2]) / (box[0] / spans[0])
    assert k == pytest.approx(round(k)) and round(k) in (1, 2, 5, 10, 20, 50, 100)
    assert k > 1  # the climb is a sliver at equal scale
    assert box[2] / box[:2].max() >= 0.3 - 1e-9  # and is now at least 30 % of the widest side
    assert f"vertical scale x{round(k)}" in ax.get_zlabel() and f"x{round(k)}" in ax.get_title()
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "master"]
    e, n, h = line.get_data_3d()
    tr = log[log.member == "master"]
    np.testing.assert_array_equal(e, tr.y_m)
    np.testing.assert_array_equal(n, tr.x_m)
    np.testing.assert_array_equal(h, -tr.z_m)  # the data are metres; only the box is stretched
    # Every point drawn lies inside the limits.
    for j, lim in enumerate((ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())):
        v = np.concatenate([ln.get_data_3d()[j] for ln in ax.get_lines()])
        assert lim[0] <= v.min() and v.max() <= lim[1]


def test_trajectory_3d_ticks_are_few_and_do_not_overlap():
    fig = plot_trajectory_3d(synthetic_log(NAMES))
    fig.canvas.draw()
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        labels = [t for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
        assert 2 <= len(labels) <= 7
        boxes = [t.get_window_extent(renderer) for t in labels]
        for a, b in itertools.pairwise(boxes):
            assert not a.overlaps(b), [t.get_text() for t in labels]


def test_trajectory_3d_at_equal_scale_on_request_and_refuses_a_bad_scale():
    ax = plot_trajectory_3d(synthetic_log(NAMES), vertical_scale=1).axes[0]
    spans, box = _spans(ax), np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(spans / spans.max(), box / box.max(), rtol=1e-9)
    assert "equal scale" in ax.get_title()
    for bad in (0.5, float("nan"), 1e6):
        with pytest.raises(ValueError, match="vertical_scale must be within"):
            plot_trajectory_3d(synthetic_log(NAMES), vertical_scale=bad)


@pytest.mark.slow  # draws and saves every figure for ten members (~10 s)
def test_plot_all_writes_every_png_for_ten_named_members(tmp_path) -> None:
    members = [f"uav{k}" for k in range(10)]
    log = synthetic_log(members)
    waypoints = [[(300, 40.0 * k, -60), (700, 40.0 * k, -65)] for k in range(len(members))]
    scene = PlotScene(
        waypoints_ned_m=waypoints,
        obstacles_ned_m=[(400, 100, -55), (600, -50, -60)],
        safety_radius_m=[30.0, 20.0],
        d0_m=30.0,
        min_separation_m=10.0,
        d_max_m=150.0,
    )
    paths = plot_all(log, tmp_path / "plots", scene, prefix="run_")
    assert set(paths) == {
        "trajectory_3d",
        "top_view",
        "clearance",
        "rates",
        "controls",
        "air_data",
        "attitude",
    }
    for name, path in paths.items():
        assert path == tmp_path / "plots" / f"run_{name}.png"
        assert path.read_bytes().startswith(PNG_MAGIC)


def test_plots_tolerate_missing_columns_and_geometry_for_one_member(tmp_path) -> None:
    log = synthetic_log([0], full=False)
    paths = plot_all(log, tmp_path)
    assert all(p.is_file() for p in paths.values())
    fig = plot_rates(log, tmp_path / "nested" / "r.png")
    assert (tmp_path / "nested" / "r.png").is_file()
    assert [t.get_text() for t in fig.axes[0].texts] == ["p_rad_s not logged"]


@pytest.mark.parametrize("plot", [plot_rates, plot_top_view, plot_trajectory_3d], ids=lambda f: f.__name__)
def test_a_saved_plot_has_the_pixels_matplotlib_saves_with_its_layout_engine(tmp_path, plot) -> None:
    """The plots are laid out once and saved without the engine (savefig would lay out twice and draw
    once unseen); the file must be what matplotlib's own path writes: the figure handed back keeps
    its engine, and saving it again lays it out in savefig."""
    from matplotlib.image import imread

    fig = plot(synthetic_log([0, 1]), tmp_path / "once.png")
    assert fig.get_layout_engine() is not None
    fig.savefig(tmp_path / "engine.png", dpi=DPI)
    once, engine = imread(tmp_path / "once.png"), imread(tmp_path / "engine.png")
    assert once.shape == engine.shape and np.array_equal(once, engine)
