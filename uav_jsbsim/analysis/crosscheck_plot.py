"""Figure of a cross-check: states of both backends overlaid, and their difference."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from uav_jsbsim.state import STATE_NAMES

_LABELS = {
    "x_m": "x north (m)", "y_m": "y east (m)", "z_m": "z down (m)", "vt_m_s": "V_T (m/s)",
    "alpha_rad": "alpha (rad)", "beta_rad": "beta (rad)", "phi_rad": "phi (rad)",
    "theta_rad": "theta (rad)", "psi_rad": "psi (rad)", "p_rad_s": "p (rad/s)",
    "q_rad_s": "q (rad/s)", "r_rad_s": "r (rad/s)",
}  # fmt: skip


def plot_crosscheck(frame: pd.DataFrame, path: Path, tolerances: dict[str, float]) -> None:
    j = frame[frame.source == "jsbsim"]
    t = frame[frame.source == "twin"]
    d = frame[frame.source == "difference"]
    fig, axes = plt.subplots(8, 3, figsize=(15, 22), sharex=True)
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
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=80)
    plt.close(fig)
