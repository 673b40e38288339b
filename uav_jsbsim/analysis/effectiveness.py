"""Control effectiveness identified from the flown model: finite differences of its moments.

Incremental dynamic inversion needs only the control effectiveness
``G = d omega_dot / d [da, de, dr]`` (Sieberling, Chu & Mulder 2010; Smeur, Chu & de Croon
2016). Where no aerodynamic model of the aircraft is at hand (JSBSim's own fleet), ``G`` is
measured on the flight-dynamics model itself: central differences of its angular
accelerations with respect to each surface, about a flight condition, at several airspeeds.
The moments of a surface scale with the dynamic pressure ``qbar = rho VT^2 / 2``, so the table
stores ``B = G / qbar`` against ``qbar`` and the controller schedules
``G(qbar) = qbar B(qbar)`` (linear interpolation, held beyond the table's ends).

Backend-agnostic: the model is any ``derivatives(x, u) -> xdot`` on (N, 12) states and (N, 4)
commands (:meth:`uav_jsbsim.backends.base.Backend.derivatives`, JSBSim's ``run_ic`` or the
twin). Setup code, plain numpy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uav_jsbsim.state import N_CMD, N_STATE, RATES, VT, as_members

__all__ = ["AIRSPEED_FACTORS", "STEP_RAD", "EffectivenessTable", "identify_effectiveness"]

#: airspeeds of the schedule, as factors of the flight condition's airspeed
AIRSPEED_FACTORS = (0.7, 0.85, 1.0, 1.2, 1.4)
#: half-width of the central differences (rad): small against the surfaces' travel, large
#: against the model's round-off (JSBSim's moments are linear in the deflections)
STEP_RAD = 0.01


@dataclass(frozen=True)
class EffectivenessTable:
    """``G / qbar`` of N members at K dynamic pressures.

    Attributes
    ----------
    qbar_pa : (N, K) dynamic pressures (Pa), increasing along K
    g_per_qbar : (N, K, 3, 3) ``d [p_dot, q_dot, r_dot] / d [da, de, dr]`` divided by qbar
        (rad/s^2 per rad per Pa); column j is surface j
    """

    qbar_pa: np.ndarray
    g_per_qbar: np.ndarray

    def at(self, member: int, qbar_pa: float) -> np.ndarray:
        """``G`` (3, 3) of ``member`` at ``qbar_pa`` (Pa): ``qbar B(qbar)``, B interpolated."""
        q = self.qbar_pa[member]
        b = np.empty((3, 3))
        flat = self.g_per_qbar[member].reshape(len(q), 9)
        for j in range(9):
            b.flat[j] = np.interp(qbar_pa, q, flat[:, j])
        return qbar_pa * b


def identify_effectiveness(
    derivatives: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    u: np.ndarray,
    density_kg_m3: np.ndarray,
    *,
    airspeed_factors: Sequence[float] = AIRSPEED_FACTORS,
    step_rad: float = STEP_RAD,
) -> EffectivenessTable:
    """Identify ``G / qbar`` of each member about ``(x, u)`` at the airspeeds ``factor * VT``.

    Parameters
    ----------
    derivatives : the flown model, ``(x (M, 12), u (M, 4)) -> xdot (M, 12)``
    x, u : (N, 12) flight conditions (a trim) and (N, 4) their commands
    density_kg_m3 : (N,) air density at each member (kg/m^3), the one the controller schedules with
    airspeed_factors : the schedule's airspeeds relative to each member's (positive, distinct)
    step_rad : half-width of the central differences (rad, positive)

    Raises
    ------
    ValueError
        For a non-positive step, factors or density, or a model that returns non-finite accelerations.
    """
    x = np.array(as_members(x, N_STATE), dtype=float)
    u = np.array(as_members(u, N_CMD), dtype=float)
    n = x.shape[0]
    rho = np.broadcast_to(np.asarray(density_kg_m3, dtype=float), (n,))
    factors = np.sort(np.asarray(airspeed_factors, dtype=float))
    if not (np.isfinite(step_rad) and step_rad > 0.0):
        raise ValueError(f"step_rad must be a positive number of radians, got {step_rad!r}")
    if factors.size == 0 or not np.all(factors > 0.0) or np.unique(factors).size != factors.size:
        raise ValueError(f"airspeed_factors must be distinct positive numbers, got {airspeed_factors!r}")
    if not np.all(rho > 0.0):
        raise ValueError(f"density_kg_m3 must be positive, got {density_kg_m3!r}")
    k = factors.size
    # One batch: every member, airspeed and +-step of each surface (6 evaluations per point).
    xs = np.repeat(x[:, None, :], k, axis=1)
    xs[:, :, VT] = x[:, None, VT] * factors[None, :]
    xb = np.repeat(xs.reshape(n * k, N_STATE), 6, axis=0)
    ub = np.repeat(np.repeat(u, k, axis=0), 6, axis=0).reshape(n * k, 6, N_CMD)
    for j in range(3):
        ub[:, 2 * j, j] += step_rad
        ub[:, 2 * j + 1, j] -= step_rad
    wdot = np.asarray(derivatives(xb, ub.reshape(-1, N_CMD)))[:, RATES].reshape(n, k, 3, 2, 3)
    if not np.all(np.isfinite(wdot)):
        raise ValueError(
            "the model returned non-finite angular accelerations; identify about a flyable state"
        )
    g = (wdot[:, :, :, 0, :] - wdot[:, :, :, 1, :]) / (2.0 * step_rad)  # (n, k, surface, axis)
    qbar = 0.5 * rho[:, None] * xs[:, :, VT] ** 2
    return EffectivenessTable(qbar_pa=qbar, g_per_qbar=g.transpose(0, 1, 3, 2) / qbar[:, :, None, None])
