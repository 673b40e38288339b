"""Estimation-error statistics of a run's log (``summary.json``'s ``metrics.estimation``), and its plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["CHI2_3DOF_95", "estimation_headline", "estimation_metrics", "plot_estimation"]

#: 95 % quantile of the chi-square distribution with 3 degrees of freedom (a 3-vector's NEES)
CHI2_3DOF_95 = 7.8147
_ANGLES = ("alpha_rad", "beta_rad", "phi_rad", "theta_rad", "psi_rad")
_CHANNELS = ("x_m", "y_m", "z_m", "vt_m_s", *_ANGLES, "p_rad_s", "q_rad_s", "r_rad_s")


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _errors(g: pd.DataFrame) -> dict[str, np.ndarray]:
    """Estimate minus truth per channel (angles wrapped to (-pi, pi])."""
    out = {}
    for c in _CHANNELS:
        e = g[f"est_{c}"].to_numpy() - g[c].to_numpy()
        out[c] = _wrap(e) if c in _ANGLES else e
    return out


def estimation_metrics(log: pd.DataFrame) -> dict:
    """Per member: RMS and largest error of each estimated channel, the horizontal position's, and
    the NEES of attitude and position (mean, and the fraction of rows within the 95 % chi-square bound).

    Angles are reported in degrees (``*_deg``) beside radians. Empty when the log has no estimate.
    """
    if "est_x_m" not in log:
        return {}
    out: dict = {}
    member_col = log.columns[1]
    for member, g in log.groupby(member_col, sort=False):
        e = _errors(g)
        m: dict = {}
        for c, v in e.items():
            m[c] = {"rms": float(np.sqrt(np.mean(v * v))), "max_abs": float(np.max(np.abs(v)))}
            if c.endswith("_rad"):
                m[c.replace("_rad", "_deg")] = {k: math.degrees(val) for k, val in m[c].items()}
        horiz = np.hypot(e["x_m"], e["y_m"])
        m["horizontal_m"] = {"rms": float(np.sqrt(np.mean(horiz**2))), "max_abs": float(horiz.max())}
        for key in ("att", "pos"):
            nees = g[f"est_nees_{key}"].to_numpy()
            nees = nees[np.isfinite(nees)]
            m[f"nees_{key}"] = {
                "mean": float(nees.mean()) if nees.size else None,
                "fraction_within_95": float(np.mean(nees <= CHI2_3DOF_95)) if nees.size else None,
                "dof": 3,
            }
        out[str(member)] = m
    return out


def estimation_headline(metrics: dict) -> str:
    """One line: each member's roll/pitch/heading and horizontal-position RMS errors."""
    parts = [
        f"{member}: roll {m['phi_deg']['rms']:.2f}, pitch {m['theta_deg']['rms']:.2f}, heading "
        f"{m['psi_deg']['rms']:.2f} deg, horizontal {m['horizontal_m']['rms']:.2f} m"
        for member, m in metrics.items()
    ]
    return "estimation RMS errors: " + "; ".join(parts)


def plot_estimation(log: pd.DataFrame, out_dir: Path) -> list[str]:
    """``estimation_<member>.png``: estimate minus truth of attitude and position with the filter's
    3-sigma bounds; returns the file names."""
    import matplotlib.pyplot as plt

    if "est_x_m" not in log:
        return []
    files = []
    member_col = log.columns[1]
    for member, g in log.groupby(member_col, sort=False):
        e = _errors(g)
        t = g["t_s"].to_numpy() if "t_s" in g else g.iloc[:, 0].to_numpy()
        fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        rows = (("phi_rad", "x_m"), ("theta_rad", "y_m"), ("psi_rad", "z_m"))
        for r, pair in enumerate(rows):
            for col, c in enumerate(pair):
                ax = axes[r, col]
                deg = c.endswith("_rad")
                k = 180.0 / math.pi if deg else 1.0
                sd = g[f"est_sd_{c}"].to_numpy() * k
                ax.plot(t, e[c] * k, lw=0.8, label="estimate - truth")
                ax.fill_between(t, -3 * sd, 3 * sd, color="0.85", label="filter 3 sigma")
                ax.set_ylabel(c.replace("_rad", " (deg)").replace("_m", " (m)"))
                ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="upper right", fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"{member}: estimation error and the EKF's 3-sigma bounds")
        fig.tight_layout()
        name = f"estimation_{member}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        files.append(name)
    return files
