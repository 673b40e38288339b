"""Plots of a tidy flight log, for N = 1..10 members.

Every ``plot_*`` function takes the log DataFrame (columns ``t_s``, ``member``,
``x_m``, ... as written by the logger), optional mission geometry and an
optional output path, and returns the :class:`~matplotlib.figure.Figure` (also
written as a PNG when a path is given), so that tests and notebooks can
inspect what was drawn. :func:`plot_all` writes every figure and returns the
paths. Figures are built on the Agg canvas directly (no pyplot, no display, no
global state), so plotting is safe in worker processes and threads.

Members are named as in the log's ``member`` column: a mission name (a string,
e.g. ``"master"``) is shown as is, an integer index as ``member <i>``; they are
taken in the order they first appear in the log (the mission's order), which is
also the order of a per-member geometry sequence.

Conventions: the horizontal plots put **east on the horizontal axis and north
on the vertical axis** (a map); the 3-D plot draws east and north to one
scale and stretches the altitude by a round factor stated on its axis;
altitude is ``-z`` (m above the mission origin); angles and rates
are shown in degrees and deg/s; each member has one colour in all figures;
references are dashed in the member's colour. Columns that are not in the log
are skipped (the panel says so). Each track line is labelled with the
member's name, each reference line ``"<name> reference"``.
"""

from __future__ import annotations

import inspect
import numbers
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from itertools import combinations
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)
from numpy.typing import ArrayLike

from uav_jsbsim.sim.metrics import members, obstacle_geometry, per_member_geometry

__all__ = [
    "PlotScene",
    "plot_air_data",
    "plot_all",
    "plot_attitude",
    "plot_clearance",
    "plot_controls",
    "plot_rates",
    "plot_top_view",
    "plot_trajectory_3d",
    "plot_wind",
]

Geometry = Mapping[Any, ArrayLike] | Sequence[ArrayLike] | None

#: Candidate column names of the actuator commands (first found is used).
CONTROL_COLUMNS: dict[str, tuple[str, ...]] = {
    "aileron": ("aileron_rad", "da_rad", "aileron_cmd_rad"),
    "elevator": ("elevator_rad", "de_rad", "elevator_cmd_rad"),
    "rudder": ("rudder_rad", "dr_rad", "rudder_cmd_rad"),
    "throttle": ("throttle", "dt", "throttle_cmd"),
}
DPI = 120


def _colour(i: int) -> str:
    return f"C{i % 10}"


def new_figure(*, size: tuple[float, float] = (10.0, 7.0)) -> Figure:
    """A constrained-layout figure of ``size`` (inches, at the plots' dpi) on its own Agg canvas (no
    pyplot state)."""
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _finish(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        # laid out once, then saved with the layout engine set aside: with it set, savefig lays the
        # figure out twice and draws it once unseen first, which costs as much as the drawing itself
        engine = fig.get_layout_engine()
        engine.execute(fig)
        fig.set_layout_engine(None)  # (not "none": a placeholder engine still makes savefig draw twice)
        fig.savefig(out, dpi=DPI)
        fig.set_layout_engine(engine)  # the figure handed back lays itself out again when changed
    return fig


def member_label(member: Any) -> str:
    """A member's name in a legend: its mission name, or ``member <i>`` for an integer index."""
    if isinstance(member, numbers.Integral) and not isinstance(member, bool):
        return f"member {int(member)}"
    return str(member)


def _tracks(log: pd.DataFrame) -> tuple[list[tuple[int, Any, pd.DataFrame]], list[Any]]:
    """(colour index, member, its rows in time order) of each member, and the members in mission order."""
    ids = members(log)
    return [(i, m, log[log["member"] == m].sort_values("t_s", kind="stable")) for i, m in enumerate(ids)], ids


def _waypoints(waypoints_ned_m: Geometry, ids: list[Any]) -> Iterator[tuple[int, np.ndarray]]:
    """(colour index, (K, 3) waypoints NED m) of each member that has waypoints."""
    for m, wps in per_member_geometry(waypoints_ned_m, ids).items():
        yield ids.index(m), np.asarray(wps, dtype=float).reshape(-1, 3)


def _member_legend(fig: Figure, ids: Sequence[Any], extra: Iterable[Line2D] = ()) -> None:
    handles = [Line2D([], [], color=_colour(i), label=member_label(m)) for i, m in enumerate(ids)]
    handles += list(extra)
    fig.legend(handles=handles, loc="outside upper center", ncol=min(len(handles), 6), fontsize="small")


#: Vertical exaggerations the 3-D plot picks from (a round number a reader can multiply by).
NICE_EXAGGERATIONS = (1, 2, 5, 10, 20, 50, 100)
#: The automatic exaggeration makes the altitude box at least this fraction of the widest side.
MIN_VERTICAL_FRACTION = 0.3


def vertical_exaggeration(span_enh_m: np.ndarray) -> int:
    """The smallest of :data:`NICE_EXAGGERATIONS` that makes the altitude span of a box with spans
    ``span_enh_m`` (east, north, altitude; m) at least :data:`MIN_VERTICAL_FRACTION` of its widest
    horizontal side (100 for a level flight)."""
    horizontal = max(float(span_enh_m[0]), float(span_enh_m[1]), 1.0)
    vertical = max(float(span_enh_m[2]), 1e-9)
    for k in NICE_EXAGGERATIONS:
        if k * vertical >= MIN_VERTICAL_FRACTION * horizontal:
            return k
    return NICE_EXAGGERATIONS[-1]


def _scaled_3d(ax, points_enh: np.ndarray, vertical_scale: float | None, min_fraction: float = 0.02) -> float:
    """Limits around the points; a box aspect of the limit spans, the altitude's times the vertical
    scale (None: :func:`vertical_exaggeration`); returns the scale used.

    Each horizontal span is at least ``min_fraction`` of the largest; the altitude span at least 10 m.
    """
    pts = points_enh[np.all(np.isfinite(points_enh), axis=1)]
    if len(pts) == 0:
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    biggest = max(float(span[:2].max()), 1.0)
    span[:2] = np.maximum(span[:2], min_fraction * biggest)
    span[2] = max(span[2], 10.0)
    span = span * 1.05  # 2.5 % margin each side
    k = float(vertical_exaggeration(span)) if vertical_scale is None else float(vertical_scale)
    centre = (lo + hi) / 2
    ax.set_xlim3d(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
    ax.set_ylim3d(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
    ax.set_zlim3d(centre[2] - span[2] / 2, centre[2] + span[2] / 2)
    ax.set_box_aspect((span[0], span[1], k * span[2]))
    return k


def _legible_ticks_3d(ax) -> None:
    """A few round ticks per axis, small labels set off the axis (none overlap at 120 dpi)."""
    from matplotlib.ticker import MaxNLocator

    for axis, n in ((ax.xaxis, 5), (ax.yaxis, 5), (ax.zaxis, 4)):
        axis.set_major_locator(MaxNLocator(nbins=n, steps=[1, 2, 2.5, 5, 10]))
    ax.tick_params(labelsize="small", pad=2)
    ax.zaxis.labelpad = 10


def plot_trajectory_3d(
    log: pd.DataFrame,
    path: str | Path | None = None,
    *,
    waypoints_ned_m: Geometry = None,
    obstacles_ned_m: ArrayLike | None = None,
    safety_radius_m: ArrayLike | None = None,
    vertical_scale: float | None = None,
) -> Figure:
    """3D trajectories (east, north, altitude) with waypoints and obstacle safety spheres.

    East and north are drawn to one scale; the altitude is stretched ``vertical_scale`` times
    (None: a round factor from 1 to 100 that makes the altitude box at least 30 % of the widest
    side, :func:`vertical_exaggeration`; 1: equal scale), stated on the axis and in the title.
    The safety spheres are drawn with the same stretch (ellipsoids on the page).
    """
    if vertical_scale is not None and not (1.0 <= float(vertical_scale) <= 1000.0):
        raise ValueError(f"vertical_scale must be within [1, 1000] (1: equal scale), got {vertical_scale}")
    fig = new_figure(size=(10.0, 8.0))
    ax = fig.add_subplot(projection="3d")
    tracks, ids = _tracks(log)
    extent = [np.zeros((0, 3))]
    for i, m, tr in tracks:
        e, n, h = tr["y_m"].to_numpy(float), tr["x_m"].to_numpy(float), -tr["z_m"].to_numpy(float)
        ax.plot(e, n, h, color=_colour(i), lw=1.5, label=member_label(m))
        ax.scatter(e[:1], n[:1], h[:1], color=_colour(i), marker="o", s=25)
        extent.append(np.column_stack([e, n, h]))
    extra = [
        Line2D([], [], color="k", marker="o", ls="", label="start"),
    ]
    if waypoints_ned_m is not None:
        for i, w in _waypoints(waypoints_ned_m, ids):
            ax.scatter(w[:, 1], w[:, 0], -w[:, 2], color=_colour(i), marker="^", s=40, edgecolors="k")
            extent.append(np.column_stack([w[:, 1], w[:, 0], -w[:, 2]]))
        extra.append(Line2D([], [], color="k", marker="^", ls="", label="waypoint"))
    obs, radius = obstacle_geometry(obstacles_ned_m, safety_radius_m)
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    for o, r in zip(obs, radius, strict=True):
        ax.scatter([o[1]], [o[0]], [-o[2]], color="k", marker="X", s=60)
        extent.append(np.array([[o[1], o[0], -o[2]]]))
        if np.isfinite(r) and r > 0:
            extent.append(np.array([[o[1] - r, o[0] - r, -o[2] - r], [o[1] + r, o[0] + r, -o[2] + r]]))
            ax.plot_wireframe(
                o[1] + r * np.cos(u) * np.sin(v),
                o[0] + r * np.sin(u) * np.sin(v),
                -o[2] + r * np.cos(v),
                color="0.4",
                lw=0.4,
                alpha=0.6,
            )
    if len(obs):
        extra.append(Line2D([], [], color="k", marker="X", ls="", label="obstacle (sphere: safety radius)"))
    k = _scaled_3d(ax, np.vstack(extent), vertical_scale)
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    stretch = "equal scale" if k == 1 else f"vertical scale x{k:g}"
    ax.set_zlabel(f"altitude -z (m)\n{stretch}")
    ax.set_title(f"3D trajectories (mission NED frame, {stretch})")
    _legible_ticks_3d(ax)
    _member_legend(fig, ids, extra)
    return _finish(fig, path)


def plot_top_view(
    log: pd.DataFrame,
    path: str | Path | None = None,
    *,
    waypoints_ned_m: Geometry = None,
    acceptance_radius_m: float | None = 30.0,
    obstacles_ned_m: ArrayLike | None = None,
    safety_radius_m: ArrayLike | None = None,
    obstacle_trigger_m: float | None = 250.0,
) -> Figure:
    """Top view: east horizontal, north vertical, equal scale; trigger and acceptance circles.

    Circles are patches with ``gid`` ``"safety"``, ``"trigger"`` or ``"acceptance"``.
    """
    fig = new_figure(size=(9.0, 9.0))
    ax = fig.add_subplot()
    tracks, ids = _tracks(log)
    for i, m, tr in tracks:
        e, n = tr["y_m"].to_numpy(), tr["x_m"].to_numpy()
        ax.plot(e, n, color=_colour(i), lw=1.5, label=member_label(m))
        ax.plot(e[:1], n[:1], "o", color=_colour(i))
        ax.plot(e[-1:], n[-1:], "s", color=_colour(i), ms=4)
    extra = [
        Line2D([], [], color="k", marker="o", ls="", label="start"),
        Line2D([], [], color="k", marker="s", ls="", ms=4, label="end"),
    ]
    if waypoints_ned_m is not None:
        for i, w in _waypoints(waypoints_ned_m, ids):
            ax.plot(w[:, 1], w[:, 0], "^", color=_colour(i), mec="k", ms=7)
            ax.plot(w[:, 1], w[:, 0], ":", color=_colour(i), lw=0.8)
            if acceptance_radius_m:
                for wp in w:
                    ax.add_patch(
                        Circle((wp[1], wp[0]), acceptance_radius_m, fill=False, ec=_colour(i), ls=":",
                               gid="acceptance")
                    )  # fmt: skip
        label = "waypoint" + (f" ({acceptance_radius_m:g} m acceptance)" if acceptance_radius_m else "")
        extra.append(Line2D([], [], color="k", marker="^", ls=":", label=label))
    obs, radius = obstacle_geometry(obstacles_ned_m, safety_radius_m)
    for o, r in zip(obs, radius, strict=True):
        ax.plot(o[1], o[0], "kX", ms=9)
        if np.isfinite(r) and r > 0:
            ax.add_patch(Circle((o[1], o[0]), r, fc="0.6", ec="k", alpha=0.5, gid="safety"))
        if obstacle_trigger_m:
            ax.add_patch(Circle((o[1], o[0]), obstacle_trigger_m, fill=False, ec="r", ls="--", gid="trigger"))
    if len(obs):
        extra.append(Line2D([], [], color="k", marker="X", ls="", label="obstacle (grey: safety radius)"))
        if obstacle_trigger_m:
            extra.append(Line2D([], [], color="r", ls="--", label=f"trigger {obstacle_trigger_m:g} m"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    ax.set_title("Top view (north up)")
    _member_legend(fig, ids, extra)
    return _finish(fig, path)


def plot_clearance(
    log: pd.DataFrame,
    path: str | Path | None = None,
    *,
    obstacles_ned_m: ArrayLike | None = None,
    safety_radius_m: ArrayLike | None = None,
    obstacle_trigger_m: float | None = 250.0,
    d0_m: float | None = None,
    min_separation_m: float | None = None,
    d_max_m: float | None = None,
) -> Figure:
    """Member-obstacle clearance and member-member distance vs time, with threshold lines.

    Member-member: every pair when there are at most 10 pairs (N <= 5), else
    each member's nearest-neighbour distance.
    """
    fig = new_figure(size=(10.0, 7.5))
    ax_o, ax_m = fig.subplots(2, 1, sharex=True)
    tracks, ids = _tracks(log)
    obs, radius = obstacle_geometry(obstacles_ned_m, safety_radius_m)
    styles = ["-", "--", "-.", ":"]
    if len(obs):
        for i, _m, tr in tracks:
            p = tr[["x_m", "y_m", "z_m"]].to_numpy(float)
            for j, o in enumerate(obs):
                ax_o.plot(
                    tr["t_s"],
                    np.linalg.norm(p - o, axis=1),
                    color=_colour(i),
                    ls=styles[j % len(styles)],
                    lw=1.2,
                )
        if obstacle_trigger_m:
            ax_o.axhline(
                obstacle_trigger_m, color="r", ls="--", lw=1, label=f"trigger {obstacle_trigger_m:g} m"
            )
        for j, r in enumerate(radius):
            if np.isfinite(r):
                ax_o.axhline(
                    r, color="k", ls=styles[j % len(styles)], lw=1, label=f"safety radius obs {j}: {r:g} m"
                )
        ax_o.legend(fontsize="small", loc="upper right")
        if len(obs) > 1:
            ax_o.set_title("line style = obstacle index", fontsize="small")
    else:
        ax_o.text(0.5, 0.5, "no obstacles", ha="center", va="center", transform=ax_o.transAxes)
    ax_o.set_ylabel("clearance to obstacle centre (m)")
    ax_o.grid(True, alpha=0.3)

    if len(ids) > 1:
        piv = log.pivot_table(index="t_s", columns="member", values=["x_m", "y_m", "z_m"], aggfunc="first")
        t = piv.index.to_numpy(float)
        pos = np.stack([piv[c].loc[:, ids].to_numpy(float) for c in ("x_m", "y_m", "z_m")], axis=-1)
        pairs = list(combinations(range(len(ids)), 2))
        if len(pairs) <= 10:
            for k, (a, b) in enumerate(pairs):
                ax_m.plot(t, np.linalg.norm(pos[:, a] - pos[:, b], axis=1), color=f"C{k % 10}",
                          label=f"{member_label(ids[a])} - {member_label(ids[b])}")  # fmt: skip
            ax_m.set_title("member pairs", fontsize="small")
        else:
            d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
            idx = np.arange(len(ids))
            d[:, idx, idx] = np.inf
            for i in idx:
                ax_m.plot(t, d[:, i].min(axis=1), color=_colour(i), label=f"{member_label(ids[i])} nearest")
            ax_m.set_title("nearest-neighbour distance per member", fontsize="small")
        for value, style, name in (
            (d0_m, "--", "repulsion d0"),
            (min_separation_m, "-", "min separation"),
            (d_max_m, ":", "d_max"),
        ):
            if value:
                ax_m.axhline(value, color="k", ls=style, lw=1, label=f"{name} {value:g} m")
        ax_m.legend(fontsize="x-small", ncol=2, loc="upper right")
    else:
        ax_m.text(0.5, 0.5, "single member", ha="center", va="center", transform=ax_m.transAxes)
    ax_m.set_ylabel("member-member distance (m)")
    ax_m.set_xlabel("time t (s)")
    ax_m.grid(True, alpha=0.3)
    _member_legend(fig, ids)
    return _finish(fig, path)


class Panel(NamedTuple):
    """One time-series panel: the first logged of ``signals`` solid, the first logged of ``references``
    in the figure's reference style (labelled ``"<name> <ref_label>"``), both times ``scale``;
    ``unwrap``: angles unwrapped (NaN gaps kept)."""

    signals: Sequence[str]
    references: Sequence[str]
    ylabel: str
    scale: float = 1.0
    ref_label: str = "reference"
    unwrap: bool = False


def _panels(
    log: pd.DataFrame,
    path: str | Path | None,
    panels: Sequence[Panel],
    title: str,
    *,
    ref_style: tuple[str, str] = ("--", "reference / command"),
    panel_height_in: float = 2.4,
) -> Figure:
    """Time-series panels, one per :class:`Panel`; ``ref_style``: the references' line style and legend."""
    fig = new_figure(size=(10.0, panel_height_in * len(panels) + 1.0))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    tracks, ids = _tracks(log)
    ref_ls, ref_legend = ref_style
    any_ref = False
    for ax, panel in zip(axes, panels, strict=True):
        sig = next((c for c in panel.signals if c in log.columns), None)
        ref = next((c for c in panel.references if c in log.columns), None)
        if sig is None:
            text = f"{panel.signals[0]} not logged"
            ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
        for i, m, tr in tracks:
            t = tr["t_s"].to_numpy(float)
            name = member_label(m)
            for col, ls, label in ((sig, "-", name), (ref, ref_ls, f"{name} {panel.ref_label}")):
                if col is None:
                    continue
                y = tr[col].to_numpy(float).copy()
                if panel.unwrap:
                    ok = np.isfinite(y)
                    y[ok] = np.unwrap(y[ok])
                ax.plot(
                    t, y * panel.scale, color=_colour(i), ls=ls, lw=1.2 if ls == "-" else 1.0, label=label
                )
        any_ref |= ref is not None
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(title)
    extra = [Line2D([], [], color="k", ls=ref_ls, label=ref_legend)] if any_ref else []
    _member_legend(fig, ids, extra)
    return _finish(fig, path)


DEG = 180.0 / np.pi


def plot_rates(log: pd.DataFrame, path: str | Path | None = None) -> Figure:
    """Body rates p, q, r (deg/s) and their references/commands (``*_ref_rad_s``)."""
    panels = [
        Panel(["p_rad_s"], ["p_ref_rad_s", "p_cmd_rad_s"], "roll rate p (deg/s)", DEG),
        Panel(["q_rad_s"], ["q_ref_rad_s", "q_cmd_rad_s"], "pitch rate q (deg/s)", DEG),
        Panel(["r_rad_s"], ["r_ref_rad_s", "r_cmd_rad_s"], "yaw rate r (deg/s)", DEG),
    ]
    return _panels(log, path, panels, "Body rates and references")


def plot_controls(log: pd.DataFrame, path: str | Path | None = None) -> Figure:
    """Surface deflections (deg) and throttle (0..1)."""
    panels = [
        Panel(CONTROL_COLUMNS["aileron"], (), "aileron (deg)", DEG),
        Panel(CONTROL_COLUMNS["elevator"], (), "elevator (deg, + nose down)", DEG),
        Panel(CONTROL_COLUMNS["rudder"], (), "rudder (deg)", DEG),
        Panel(CONTROL_COLUMNS["throttle"], (), "throttle (0..1)"),
    ]
    return _panels(log, path, panels, "Actuator commands")


def plot_air_data(log: pd.DataFrame, path: str | Path | None = None) -> Figure:
    """Airspeed (m/s), angle of attack and sideslip (deg), with references when logged."""
    panels = [
        Panel(["vt_m_s"], ["vt_ref_m_s", "airspeed_ref_m_s"], "airspeed V_T (m/s)"),
        Panel(["alpha_rad"], ["alpha_ref_rad"], "angle of attack alpha (deg)", DEG),
        Panel(["beta_rad"], ["beta_ref_rad"], "sideslip beta (deg)", DEG),
    ]
    return _panels(log, path, panels, "Airspeed and aerodynamic angles")


def plot_attitude(log: pd.DataFrame, path: str | Path | None = None) -> Figure:
    """Euler angles phi, theta, psi (deg, psi unwrapped), with references when logged."""
    panels = [
        Panel(["phi_rad"], ["phi_ref_rad", "phi_cmd_rad"], "bank phi (deg)", DEG),
        Panel(["theta_rad"], ["theta_ref_rad"], "pitch theta (deg)", DEG),
        Panel(["psi_rad"], ["psi_ref_rad"], "heading psi (deg, unwrapped)", DEG, unwrap=True),
    ]
    return _panels(log, path, panels, "Euler angles")


#: Panels of :func:`plot_wind`: the solid column, the dotted one (and its label).
WIND_PANELS: tuple[Panel, ...] = (
    Panel(["wind_n_m_s"], (), "wind north (m/s)"),
    Panel(["wind_e_m_s"], (), "wind east (m/s)"),
    Panel(["wind_d_m_s"], (), "wind down (m/s)"),
    Panel(["groundspeed_m_s"], ["vt_m_s"], "ground speed, airspeed (m/s)", ref_label="airspeed"),
    Panel(["course_rad"], ["psi_rad"], "course, heading (deg, unwrapped)", DEG, "heading", unwrap=True),
)


def plot_wind(log: pd.DataFrame, path: str | Path | None = None) -> Figure:
    """The air each member felt and what it did to the flight, against time.

    Panels: the wind's north, east and down components (m/s, the air's
    velocity over the ground, as the backend applied it: steady wind, gusts
    and turbulence); ground speed (solid) with airspeed (dotted); ground
    course (solid) with heading psi (dotted), in degrees, unwrapped -- their
    difference is the crab angle the crosswind asks for. Dotted lines are
    labelled ``"<name> airspeed"`` / ``"<name> heading"``.
    """
    title = "Wind felt by each member; ground speed and course"
    return _panels(log, path, WIND_PANELS, title, ref_style=(":", "airspeed / heading"), panel_height_in=2.2)


@dataclass(frozen=True)
class PlotScene:
    """What :func:`plot_all` draws besides the log: the mission's geometry and limits.

    Attributes
    ----------
    waypoints_ned_m : waypoints (NED, m), one array for all members or one per member
    acceptance_radius_m : waypoint acceptance radius (m), None: not drawn
    obstacles_ned_m : obstacle centres (K, 3) (NED, m)
    safety_radius_m : obstacle safety radii (K,) (m)
    obstacle_trigger_m : distance at which the avoidance starts (m), None: not drawn
    d0_m, min_separation_m, d_max_m : formation distances (m) drawn on the clearance plot
    wind : also draw the ``wind`` figure (a windy mission's log)
    """

    waypoints_ned_m: Geometry = None
    acceptance_radius_m: float | None = 30.0
    obstacles_ned_m: ArrayLike | None = None
    safety_radius_m: ArrayLike | None = None
    obstacle_trigger_m: float | None = 250.0
    d0_m: float | None = None
    min_separation_m: float | None = None
    d_max_m: float | None = None
    wind: bool = False


def plot_all(
    log: pd.DataFrame, out_dir: str | Path, scene: PlotScene | None = None, *, prefix: str = ""
) -> dict[str, Path]:
    """Write every plot into ``out_dir``; returns ``{name: path}``.

    Names: ``trajectory_3d``, ``top_view``, ``clearance``, ``rates``,
    ``controls``, ``air_data``, ``attitude`` and, with ``scene.wind`` (a windy
    mission's log), ``wind`` (files ``<prefix><name>.png``). ``scene``
    (default: :class:`PlotScene` ()) is the geometry drawn over the log.
    """
    sc = PlotScene() if scene is None else scene
    plots = {
        "trajectory_3d": plot_trajectory_3d,
        "top_view": plot_top_view,
        "clearance": plot_clearance,
        "rates": plot_rates,
        "controls": plot_controls,
        "air_data": plot_air_data,
        "attitude": plot_attitude,
    }
    if sc.wind:
        plots["wind"] = plot_wind
    paths = {name: Path(out_dir) / f"{prefix}{name}.png" for name in plots}
    scene_fields = {f.name for f in fields(sc)}
    for name, plot in plots.items():  # each plot draws the scene's fields it takes as keywords
        keys = scene_fields & inspect.signature(plot).parameters.keys()
        plot(log, paths[name], **{k: getattr(sc, k) for k in keys})
    return paths
