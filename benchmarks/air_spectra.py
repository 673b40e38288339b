"""The shared field's spectra along a flight path, measured through ``uav-jsbsim air``, against MIL-F-8785C.

A member flying straight at airspeed V through the frozen field (Taylor's hypothesis) meets the
air along a straight line of the air mass: its gusts in time are the field's along that line,
Omega = omega / V. So each realisation samples the field once (t = 20 s, after the fade-in) at
points ``--spacing`` metres apart along ``--lines`` lines, the first in the mean wind's direction
and the others turned by 90 deg each (the air mass's frame: the field is frozen in it), and
takes the Hann-windowed periodogram of the along-path (u), cross-path (v) and vertical (w) gust.
The mean over ``--realisations`` seeds is compared with MIL-F-8785C's Dryden forms (one-sided, in
the wavenumber Omega, rad/m; 3.7.2.2):

* ``Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)``
* ``Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2`` (and w)

at formation_wind's height (1050 m: L = 1750 ft, sigma = 9.6 ft/s + 1 ft/s per 2000 ft above
1750 ft, the moderate (1e-3) curve of the specification's Fig. 7), in bands of wavenumber, with
each band's standard error from the realisations' spread.

Usage::

    python -m benchmarks.air_spectra --plot docs/img/turbulence_spectra.png   # ~1 min
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np

from uav_jsbsim.analysis.air import sample_air
from uav_jsbsim.mission import Mission, load_mission

FT_M = 0.3048
L_M = 1750.0 * FT_M
ALTITUDE_M = 1050.0
SIGMA_M_S = (9.6 + (ALTITUDE_M / FT_M - 1750.0) / 2000.0) * FT_M
#: the mean wind blows toward 135 deg in formation_wind (from 315 deg)
HEADING_RAD = math.radians(135.0)
COMPONENTS = ("u (along the path)", "v (across it)", "w (vertical)")

#: Two members in formation_wind's air, flying nothing: the tests sample the same air
#: (``{h_ref}`` the reference height, m; ``{z}`` the members' NED down position, m).
MISSION_TEMPLATE = """
name = "air"
seed = 0
[sim]
backend = "twin"
h_ref_m = {h_ref}
[reference]
kind = "rates"
[[members]]
initial_position_m = [0.0, 0.0, {z}]
[[members]]
initial_position_m = [0.0, 50.0, {z}]
[wind]
speed_m_s = 8.0
from_deg = 315.0
[wind.turbulence]
model = "milspec"
severity = "moderate"
"""

MISSION = MISSION_TEMPLATE.format(h_ref=1000.0, z=-50.0)  # 1050 m: ALTITUDE_M


def dryden_u(omega_rad_m: np.ndarray) -> np.ndarray:
    """MIL-F-8785C's longitudinal Dryden spectrum (m^2/s^2 per rad/m, one-sided)."""
    x = L_M * omega_rad_m
    return SIGMA_M_S**2 * 2.0 * L_M / math.pi / (1.0 + x * x)


def dryden_v(omega_rad_m: np.ndarray) -> np.ndarray:
    """MIL-F-8785C's lateral (and vertical) Dryden spectrum (m^2/s^2 per rad/m, one-sided)."""
    x = L_M * omega_rad_m
    return SIGMA_M_S**2 * L_M / math.pi * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def _mission(path: Path) -> Mission:
    path.write_text(MISSION)
    return load_mission(path)


def periodograms(
    mission: Mission, realisations: int, spacing_m: float, n_points: int, headings_rad=(HEADING_RAD,)
) -> tuple:
    """Wavenumbers (rad/m) and the (realisation, component, wavenumber) one-sided periodograms.

    Each realisation samples one line per heading (the field is isotropic in the air mass, so every
    heading has the same spectra; lines in several headings see different projections of the same
    modes), and its periodogram is the lines' mean."""
    s = np.arange(n_points) * spacing_m
    win = np.hanning(n_points)
    scale = 2.0 * spacing_m / (win**2).sum() / (2.0 * math.pi)  # per rad/m, one-sided
    out = np.zeros((realisations, 3, n_points // 2 + 1))
    steady = np.array(mission.wind.steady_ned_m_s)
    axes = [
        np.array([[math.cos(h), math.sin(h), 0.0], [-math.sin(h), math.cos(h), 0.0]]) for h in headings_rad
    ]
    for k in range(realisations):
        m = dataclasses.replace(mission, seed=k)
        x0 = np.random.default_rng(k).uniform(-5e4, 5e4, (len(axes), 2))
        pts = np.vstack(
            [
                np.column_stack([np.full(n_points, 20.0), np.zeros(n_points), x0[i, 0] + s * a[0, 0],
                                 x0[i, 1] + s * a[0, 1], np.full(n_points, -50.0)])
                for i, a in enumerate(axes)
            ]
        )  # fmt: skip
        g = (sample_air(m, pts) - steady).reshape(len(axes), n_points, 3)
        for i, a in enumerate(axes):
            for j, series in enumerate((g[i] @ a[0], g[i] @ a[1], -g[i, :, 2])):
                out[k, j] += scale * np.abs(np.fft.rfft((series - series.mean()) * win)) ** 2 / len(axes)
    return 2.0 * math.pi * np.fft.rfftfreq(n_points, spacing_m), out


def band_ratios(omega: np.ndarray, spectra: np.ndarray, edges_omega_l: np.ndarray) -> tuple:
    """Per band (edges in Omega L): mean measured over MIL-F-8785C power, and its standard error."""
    refs = (dryden_u(omega), dryden_v(omega), dryden_v(omega))
    ratio = np.zeros((len(edges_omega_l) - 1, 3))
    se = np.zeros_like(ratio)
    for b, (lo, hi) in enumerate(itertools.pairwise(edges_omega_l)):
        sel = (omega * L_M >= lo) & (omega * L_M < hi)
        for j in range(3):
            per = spectra[:, j, sel].mean(axis=1) / refs[j][sel].mean()
            ratio[b, j] = per.mean()
            se[b, j] = per.std(ddof=1) / math.sqrt(len(per))
    return ratio, se


def table(edges: np.ndarray, ratio: np.ndarray, se: np.ndarray) -> str:
    lines = ["| Omega L | wavelength m | " + " | ".join(COMPONENTS) + " |", "|---|---|---|---|---|"]
    for b in range(len(edges) - 1):
        lam = f"{2 * math.pi * L_M / edges[b + 1]:.0f}-{2 * math.pi * L_M / edges[b]:.0f}"
        cells = " | ".join(f"{ratio[b, j]:.3f} ± {se[b, j]:.3f}" for j in range(3))
        lines.append(f"| {edges[b]:.2f}-{edges[b + 1]:.2f} | {lam} | {cells} |")
    return "\n".join(lines)


def plot(omega: np.ndarray, spectra: np.ndarray, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    keep = omega > 0
    for j, ax in enumerate(axes):
        ref = dryden_u if j == 0 else dryden_v
        # log-spaced averaging for a readable curve
        edges = np.geomspace(omega[keep][0], omega[-1], 60)
        mids, vals = [], []
        for lo, hi in itertools.pairwise(edges):
            sel = (omega >= lo) & (omega < hi)
            if sel.any():
                mids.append(omega[sel].mean())
                vals.append(spectra[:, j, sel].mean())
        ax.loglog(mids, vals, "o", ms=3, label="measured (mean of realisations)")
        ax.loglog(omega[keep], ref(omega[keep]), "k-", lw=1, label="MIL-F-8785C Dryden")
        ax.set_title(COMPONENTS[j])
        ax.set_xlabel("wavenumber Omega (rad/m)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("PSD (m^2/s^2 per rad/m)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Shared field along a flight path at {ALTITUDE_M:.0f} m, moderate: L = {L_M:.0f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realisations", type=int, default=200)
    ap.add_argument("--lines", type=int, default=4, help="lines per realisation, headings 90 deg apart")
    ap.add_argument("--spacing", type=float, default=2.0, help="metres between samples (default 2)")
    ap.add_argument("--points", type=int, default=8192, help="samples per line (default 8192)")
    ap.add_argument("--plot", help="write the spectra plot here (PNG)")
    args = ap.parse_args(argv)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        mission = _mission(Path(tmp) / "air.toml")
        headings = [HEADING_RAD + i * math.pi / 2.0 for i in range(args.lines)]
        omega, spectra = periodograms(mission, args.realisations, args.spacing, args.points, headings)
    edges = np.array([0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0])
    ratio, se = band_ratios(omega, spectra, edges)
    print(
        f"{args.realisations} realisations, {args.lines} lines of {args.points} points {args.spacing:g} m "
        "apart; measured over MIL-F-8785C power per band (± standard error):"
    )
    print(table(edges, ratio, se))
    if args.plot:
        plot(omega, spectra, args.plot)
        print(f"plot: {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
