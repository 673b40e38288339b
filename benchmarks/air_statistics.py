"""The shared field's spatial correlations measured through ``uav-jsbsim air``, against Dryden's.

For each of ``--realisations`` seeds (default 100) the command samples ``formation_wind.toml``'s
air (``--set seed=K``) at 300 base points spread over 100 km at 1050 m and at each separation
0-1000 m along the mean wind, across it and vertically; the correlation coefficient of each
component (along the separation: f(r) = e^(-r/L); normal to it: g(r) = (1 - r/2L) e^(-r/L),
L = 533.4 m) is the mean of the realisations' coefficients. Prints the table and, with
``--plot FILE``, draws measured points over the analytic curves.

Usage::

    python -m benchmarks.air_statistics --plot docs/img/turbulence_correlations.png   # ~1 min
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from uav_jsbsim.cli import main as cli_main

L_M = 1750.0 * 0.3048
SEPARATIONS_M = (0.0, 10.0, 50.0, 100.0, 300.0, 600.0, 1000.0)
HEADING = math.radians(135.0)  # formation_wind's wind from 315 deg blows toward 135 deg
AXES = np.array(
    [
        [math.cos(HEADING), math.sin(HEADING), 0.0],
        [-math.sin(HEADING), math.cos(HEADING), 0.0],
        [0.0, 0.0, -1.0],
    ]
)
DIRECTIONS = ("along the wind", "across the wind", "vertical")


def _points(rng: np.random.Generator, n_base: int) -> np.ndarray:
    base = np.column_stack([rng.uniform(-5e4, 5e4, (n_base, 2)), np.full(n_base, -50.0)])
    xyz = np.vstack([base] + [base + r * AXES[d] for r in SEPARATIONS_M for d in range(3)])
    return np.column_stack([np.full(len(xyz), 20.0), np.zeros(len(xyz)), xyz])


def measure(realisations: int, n_base: int = 300) -> np.ndarray:
    """(separation, direction, component, realisation) correlation coefficients."""
    rng = np.random.default_rng(2026)
    rho = np.zeros((len(SEPARATIONS_M), 3, 3, realisations))
    steady = np.array([-8.0 * math.cos(math.radians(315.0)), -8.0 * math.sin(math.radians(315.0)), 0.0])
    with tempfile.TemporaryDirectory() as tmp:
        pts, out = Path(tmp) / "points.csv", Path(tmp) / "air.csv"
        for s in range(realisations):
            rows = _points(rng, n_base)
            pd.DataFrame(rows, columns=["t_s", "member", "x_m", "y_m", "z_m"]).to_csv(pts, index=False)
            argv = [
                "air",
                "formation_wind.toml",
                "--points",
                str(pts),
                "--out",
                str(out),
                "--set",
                f"seed={s}",
            ]
            if cli_main(argv) != 0:
                raise SystemExit(f"uav-jsbsim air failed for seed {s}")
            wind = pd.read_csv(out)[["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"]].to_numpy()
            gust = (wind - steady) @ AXES.T
            g0 = gust[:n_base]
            for j in range(len(SEPARATIONS_M)):
                for d in range(3):
                    k = 1 + 3 * j + d
                    b = gust[k * n_base : (k + 1) * n_base]
                    rho[j, d, :, s] = (g0 * b).sum(0) / np.sqrt((g0 * g0).sum(0) * (b * b).sum(0))
    return rho


def expected(r: np.ndarray, longitudinal: bool) -> np.ndarray:
    return np.exp(-r / L_M) if longitudinal else (1.0 - r / (2.0 * L_M)) * np.exp(-r / L_M)


def table(rho: np.ndarray) -> str:
    lines = ["| direction | component | " + " | ".join(f"{r:g} m" for r in SEPARATIONS_M) + " |"]
    lines.append("|---|---|" + "---:|" * len(SEPARATIONS_M))
    names = ("along", "across", "vertical")
    for d in range(3):
        for c in range(3):
            mean = rho[:, d, c].mean(axis=1)
            exp = expected(np.array(SEPARATIONS_M), c == d)
            cells = " | ".join(f"{m:.3f} ({e:.3f})" for m, e in zip(mean, exp, strict=True))
            lines.append(f"| {DIRECTIONS[d]} | {names[c]} | {cells} |")
    return "\n".join(lines)


def plot(rho: np.ndarray, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    r_fine = np.linspace(0.0, max(SEPARATIONS_M), 300)
    for d, ax in enumerate(axes):
        ax.plot(r_fine, expected(r_fine, True), "k-", lw=1, label="f(r) = exp(-r/L)")
        ax.plot(r_fine, expected(r_fine, False), "k--", lw=1, label="g(r) = (1 - r/2L) exp(-r/L)")
        for c, marker in zip(range(3), "o^s", strict=True):
            mean = rho[:, d, c].mean(axis=1)
            se = rho[:, d, c].std(axis=1, ddof=1) / math.sqrt(rho.shape[3])
            ax.errorbar(
                SEPARATIONS_M, mean, yerr=3 * se, fmt=marker, ms=4, capsize=2, label=f"component {c + 1}"
            )
        ax.set_title(f"separation {DIRECTIONS[d]}")
        ax.set_xlabel("separation r (m)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("correlation coefficient")
    axes[0].legend(fontsize=7)
    fig.suptitle(
        f"Shared field, {rho.shape[3]} realisations through uav-jsbsim air (bars: 3 standard errors)"
    )
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realisations", type=int, default=100, help="seeds to sample (default 100)")
    ap.add_argument("--plot", help="PNG to draw the measured correlations into")
    args = ap.parse_args(argv)
    if args.realisations < 2:
        ap.error("--realisations must be >= 2")
    rho = measure(args.realisations)
    print(table(rho))
    if args.plot:
        plot(rho, args.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
