"""Linearisation about a trim and the classical rigid-body modes.

The Jacobian of the backend's own derivative function (JSBSim's accelerations
for the JSBSim backend, the twin's for the twin) is taken by central
differences over the eight states that shape the rigid-body dynamics,
[V_T, alpha, beta, phi, theta, p, q, r] (position and heading only integrate).
Its eigenvalues are the modes of the full coupled model; they are named by
matching each to the nearest eigenvalue of the decoupled longitudinal
(V_T, alpha, theta, q) or lateral-directional (beta, phi, p, r) block, where
the textbook classification is unambiguous: the faster longitudinal pair is
the short period, the slower the phugoid; the lateral pair is the Dutch roll,
the fastest real root the roll subsidence, the slowest the spiral.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from uav_jsbsim.analysis.trim import Trim
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.state import ALPHA, BETA, PHI, THETA, VT, P, Q, R

LINEAR_STATES = (VT, ALPHA, BETA, PHI, THETA, P, Q, R)
_LON = (0, 1, 4, 6)  # indices into LINEAR_STATES
_LAT = (2, 3, 5, 7)
_STEP = np.array([1e-4, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6])


@dataclass(frozen=True)
class Mode:
    """One rigid-body mode: eigenvalue (1/s), natural frequency (rad/s), damping ratio."""

    name: str
    real: float
    imag: float
    wn_rad_s: float
    zeta: float

    def as_dict(self) -> dict:
        return asdict(self)


def linearise(backend: Backend, tr: Trim) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A (8x8) and B (8x4) of the backend's dynamics at a trim, central differences."""
    x0 = tr.state()
    u0 = tr.command()
    n = len(LINEAR_STATES)
    xs = np.tile(x0, (2 * n + 8, 1))
    us = np.tile(u0, (2 * n + 8, 1))
    for j, col in enumerate(LINEAR_STATES):
        xs[2 * j, col] += _STEP[j]
        xs[2 * j + 1, col] -= _STEP[j]
    du = 1e-6
    for j in range(4):
        us[2 * n + 2 * j, j] += du
        us[2 * n + 2 * j + 1, j] -= du
    f = backend.derivatives(xs, us)[:, list(LINEAR_STATES)]
    a = np.empty((n, n))
    for j in range(n):
        a[:, j] = (f[2 * j] - f[2 * j + 1]) / (2 * _STEP[j])
    b = np.empty((n, 4))
    for j in range(4):
        b[:, j] = (f[2 * n + 2 * j] - f[2 * n + 2 * j + 1]) / (2 * du)
    return a, b


def _mode(name: str, lam: complex) -> Mode:
    wn = abs(lam)
    zeta = -lam.real / wn if wn > 0 else 1.0
    return Mode(name, float(lam.real), float(abs(lam.imag)), float(wn), float(zeta))


def _classify_block(eigs: np.ndarray, kind: str) -> list[tuple[str, complex]]:
    cplx = sorted([e for e in eigs if e.imag > 1e-9], key=abs)
    real = sorted([e for e in eigs if abs(e.imag) <= 1e-9], key=lambda e: e.real)
    out: list[tuple[str, complex]] = []
    if kind == "lon":
        names = ["phugoid", "short_period"]
        if len(cplx) == 2:
            out = list(zip(names, cplx, strict=False))
        elif len(cplx) == 1:  # one pair oscillatory, the other split into real roots
            slow_real = sorted(real, key=abs)
            if abs(cplx[0]) > max(abs(r) for r in real):
                out = [("short_period", cplx[0])] + [("phugoid_real", r) for r in slow_real]
            else:
                out = [("phugoid", cplx[0])] + [("short_period_real", r) for r in slow_real]
        else:
            out = [(f"longitudinal_real_{i}", r) for i, r in enumerate(real)]
    else:
        if cplx:
            out.append(("dutch_roll", cplx[-1]))
        if real:
            out.append(("roll", real[0]))
            out.append(("spiral", real[-1]))
    return out


def rigid_body_modes(a: np.ndarray) -> list[Mode]:
    """Name the eigenvalues of the full 8x8 Jacobian (one entry per complex pair)."""
    named: list[tuple[str, complex]] = []
    for idx, kind in ((_LON, "lon"), (_LAT, "lat")):
        sub = a[np.ix_(idx, idx)]
        named += _classify_block(np.linalg.eigvals(sub), kind)
    full = list(np.linalg.eigvals(a))
    modes = []
    for name, lam_dec in named:
        j = int(np.argmin([abs(e - lam_dec) if e.imag >= -1e-12 else np.inf for e in full]))
        lam = full.pop(j)
        if abs(lam.imag) > 1e-9:
            # drop the conjugate too
            k = int(np.argmin([abs(e - np.conj(lam)) for e in full]))
            full.pop(k)
        modes.append(_mode(name, complex(lam)))
    order = ["short_period", "phugoid", "roll", "dutch_roll", "spiral"]
    modes.sort(key=lambda m: order.index(m.name) if m.name in order else len(order))
    return modes
