"""An interactive 3-D plot of a run (plotly, the optional extra ``[html]``): one self-contained HTML file.

The same picture as ``trajectory_3d.png`` (:func:`uav_jsbsim.sim.plots.plot_trajectory_3d`):
east, north and altitude of every member in the mission frame, the waypoints, the
obstacles' safety spheres; east and north to one scale, the altitude stretched by
:func:`~uav_jsbsim.sim.plots.vertical_exaggeration`'s round factor, stated on the axis. The
data are metres (hovering shows each point's time and true altitude); the file embeds
plotly.js, so it opens offline in any browser.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.post.replay import Replay
from uav_jsbsim.sim.plots import vertical_exaggeration

__all__ = ["trajectory_figure", "write_html"]

_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _plotly():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise UserError("--format html needs plotly: pip install 'uav-jsbsim[html]'") from None
    return go


def _extent(replay: Replay) -> np.ndarray:
    pts = [tr.ned_m for tr in replay.tracks]
    pts += [np.asarray(m.waypoints_m, dtype=float).reshape(-1, 3) for m in replay.mission.members]
    for o in replay.mission.obstacles:
        r = o.safety_radius_m
        pts.append(np.asarray(o.position_m) + np.array([[-r, -r, -r], [r, r, r]]))
    ned = np.vstack(pts)
    span = np.ptp(ned, axis=0)
    return np.array([max(span[1], 1.0), max(span[0], 1.0), max(span[2], 10.0)])  # east, north, altitude


def trajectory_figure(replay: Replay, *, vertical_scale: float | None = None):
    """The plotly figure of ``replay`` (see the module doc); ``vertical_scale`` None: automatic."""
    go = _plotly()
    span = _extent(replay)
    k = float(vertical_exaggeration(span)) if vertical_scale is None else float(vertical_scale)
    fig = go.Figure()
    for i, tr in enumerate(replay.tracks):
        n, e, d = tr.ned_m.T
        fig.add_trace(go.Scatter3d(
            x=e, y=n, z=-d, mode="lines", name=tr.name, line={"color": _COLOURS[i % 8], "width": 4},
            customdata=tr.t_s, hovertemplate="t = %{customdata:.2f} s<br>east %{x:.1f} m<br>"
            "north %{y:.1f} m<br>altitude %{z:.1f} m<extra>" + tr.name + "</extra>",
        ))  # fmt: skip
    names = replay.mission.member_names()
    for i, (name, member) in enumerate(zip(names, replay.mission.members, strict=True)):
        if member.waypoints_m:
            w = np.asarray(member.waypoints_m, dtype=float)
            marker = {"symbol": "diamond", "size": 5, "color": _COLOURS[i % 8]}
            fig.add_trace(go.Scatter3d(
                x=w[:, 1], y=w[:, 0], z=-w[:, 2], mode="markers", name=f"{name} waypoints", marker=marker
            ))  # fmt: skip
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    for j, o in enumerate(replay.mission.obstacles):
        (n0, e0, d0), r = o.position_m, o.safety_radius_m
        fig.add_trace(go.Surface(
            x=e0 + r * np.cos(u) * np.sin(v), y=n0 + r * np.sin(u) * np.sin(v), z=-d0 + r * np.cos(v),
            opacity=0.3, showscale=False, colorscale=[[0, "grey"], [1, "grey"]],
            name=f"obstacle {j + 1} (safety radius {r:g} m)", showlegend=True,
        ))  # fmt: skip
    stretch = "equal scale" if k == 1 else f"vertical scale x{k:g}"
    top = span / span[:2].max()
    fig.update_layout(
        title=f"{replay.mission.name}: 3D trajectories (mission NED frame, {stretch})",
        scene={"xaxis_title": "east y (m)", "yaxis_title": "north x (m)",
               "zaxis_title": f"altitude -z (m), {stretch}", "aspectmode": "manual",
               "aspectratio": {"x": top[0], "y": top[1], "z": k * top[2]}},
        legend={"orientation": "h"}, margin={"l": 0, "r": 0, "t": 40, "b": 0},
    )  # fmt: skip
    return fig


def write_html(replay: Replay, path: str | Path, **kwargs) -> Path:
    """Write the interactive 3-D plot of ``replay`` as one self-contained HTML file; returns it."""
    p = Path(path)
    fig = trajectory_figure(replay, **kwargs)
    fig.write_html(p, include_plotlyjs=True, full_html=True, div_id="uav_jsbsim_trajectory_3d")
    return p
