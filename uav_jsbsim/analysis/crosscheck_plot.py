"""Figure of a cross-check: states of both backends overlaid, and their difference."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uav_jsbsim.state import STATE_NAMES

_LABELS = {
    "x_m": "x north (m)", "y_m": "y east (m)", "z_m": "z down (m)", "vt_m_s": "V_T (m/s)",
    "alpha_rad": "alpha (rad)", "beta_rad": "beta (rad)", "phi_rad": "phi (rad)",
    "theta_rad": "theta (rad)", "psi_rad": "psi (rad)", "p_rad_s": "p (rad/s)",
    "q_rad_s": "q (rad/s)", "r_rad_s": "r (rad/s)",
}  # fmt: skip


def plot_crosscheck(frame: pd.DataFrame, path: str | Path | None, tolerances: dict[str, float]) -> Figure:
    """States of both models (top four rows) and their difference (bottom four); returns the figure.

    Written as a PNG when ``path`` is given. Built on the Agg canvas (no pyplot state).
    """
    j = frame[frame.source == "jsbsim"]
    t = frame[frame.source == "twin"]
    d = frame[frame.source == "difference"]
    fig = Figure(figsize=(15, 22))
    FigureCanvasAgg(fig)
    axes = fig.subplots(8, 3, sharex=True)
    for i, col in enumerate(STATE_NAMES):
        ax = axes[(i // 3), i % 3]
        ax.plot(j.t_s, j[col], label="JSBSim", lw=1.6)
        ax.plot(t.t_s, t[col], "--", label="twin", lw=1.2)
        ax.set_ylabel(_LABELS[col])
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(loc="best")
        ax2 = axes[4 + i // 3, i % 3]
        ax2.plot(d.t_s, d[col], color="C3", lw=1.0)
        tol = tolerances.get(col)
        worst = float(d[col].abs().max())
        # The errors are usually orders of magnitude below the tolerance, so the
        # tolerance is stated, not drawn (a line would flatten the error curve).
        ax2.set_title(f"max |Δ| = {worst:.2g}   (tolerance {tol:.2g})", fontsize=9)
        ax2.set_ylabel("Δ " + _LABELS[col])
        ax2.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Twin vs JSBSim: states (top four rows) and JSBSim − twin (bottom four rows)")
    # Fixed margins: tight_layout costs 2 s on 24 panels and gains nothing on this fixed grid.
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.035, top=0.96, hspace=0.35, wspace=0.3)
    if path is not None:
        fig.savefig(path, dpi=80)
    return fig
