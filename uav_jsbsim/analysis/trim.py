"""Wings-level, straight and level trim on either backend.

Unknowns: alpha, beta, elevator, aileron, rudder, throttle. Equations: the six
accelerations VT_dot, beta_dot, alpha_dot, p_dot, q_dot, r_dot vanish, with
phi = 0, p = q = r = 0 and theta = alpha (level flight: with phi = 0 the
climb rate -u sin(theta) + w cos(theta) is zero exactly when theta = alpha,
whatever beta). Beta is free because the propeller torque needs a little
aileron, and the aileron and rudder a little sideslip, to be balanced.
Solved with scipy's least-squares (trust-region reflective, bounded by the
aircraft's limits) on the backend's own derivative function, so a JSBSim trim
is JSBSim's trim.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from uav_jsbsim.backends.base import Backend
from uav_jsbsim.errors import TrimError, UserError
from uav_jsbsim.state import ALPHA, BETA, N_STATE, THETA, VT, P, Q, R

_RESIDUAL_COLS = (VT, BETA, ALPHA, P, Q, R)
#: A trim counts as converged when the largest acceleration residual is below this.
TRIM_TOLERANCE = 1e-8
#: Airspeeds (m/s) a trim is attempted at: the range the mission files accept for a
#: member's airspeed. Below it a small UAV is stalled, above it beyond any small
#: airframe's dive speed (and the derivative of V_T divides by V_T).
TRIM_AIRSPEED_RANGE_M_S = (10.0, 60.0)
# Where the shipped aerosonde trims, measured with the twin in 1 m/s steps over the
# airspeed range (tests/test_cli_model.py re-measures the sea-level ends).
_AEROSONDE_ENVELOPE = (
    "the aerosonde trims at about 16-37 m/s at sea level, 17-37 m/s at 1000 m, 21-37 m/s at "
    "5000 m, 28-36 m/s at 10000 m and nowhere above about 13 km"
)
# Stands in for a non-finite acceleration (e.g. no air at all) so that the solver backs
# away from it instead of stopping; never a converged residual.
_NOT_FINITE = 1e6


@dataclass(frozen=True)
class Trim:
    """A trimmed flight condition. Angles in rad, airspeed m/s, altitude m above MSL."""

    airspeed_m_s: float
    altitude_m: float
    temperature_offset_K: float
    alpha_rad: float
    beta_rad: float
    theta_rad: float
    elevator_rad: float
    aileron_rad: float
    rudder_rad: float
    throttle: float
    residual: float
    backend: str

    def state(self, position_ned_m=(0.0, 0.0, 0.0), psi_rad: float = 0.0) -> np.ndarray:
        """Full 12-state vector of this trim at a mission-frame position and heading."""
        x = np.zeros(N_STATE)
        x[0:3] = position_ned_m
        x[VT], x[ALPHA], x[BETA], x[THETA] = self.airspeed_m_s, self.alpha_rad, self.beta_rad, self.theta_rad
        x[8] = psi_rad
        return x

    def command(self) -> np.ndarray:
        """Trim command [aileron, elevator, rudder, throttle]."""
        return np.array([self.aileron_rad, self.elevator_rad, self.rudder_rad, self.throttle])

    def as_dict(self) -> dict:
        return asdict(self)


def _assemble(z: np.ndarray, vt: float, z_down_m: float) -> tuple[np.ndarray, np.ndarray]:
    alpha, beta, de, da, dr, dt = z
    x = np.zeros(N_STATE)
    x[2] = z_down_m
    x[VT], x[ALPHA], x[BETA], x[THETA] = vt, alpha, beta, alpha
    return x, np.array([da, de, dr, dt])


def trim(
    backend: Backend,
    airspeed_m_s: float,
    *,
    z_down_m: float = 0.0,
    altitude_m: float | None = None,
    temperature_offset_K: float = 0.0,
    name: str = "",
    member: int = 0,
) -> Trim:
    """Trim ``backend`` for wings-level straight and level flight.

    Parameters
    ----------
    backend : the model to trim (its derivative function is used)
    airspeed_m_s : true airspeed (m/s)
    z_down_m : mission-frame down position at which to trim (m); altitude: the reference minus this
    altitude_m, temperature_offset_K : reported in the result (the backend's environment defines them)
    member : whose aircraft, where members fly different table-driven files

    Raises
    ------
    TrimError
        When the accelerations cannot be driven below :data:`TRIM_TOLERANCE`
        within the control limits (the message carries the residual).
    """
    lo_v, hi_v = TRIM_AIRSPEED_RANGE_M_S
    if not lo_v <= airspeed_m_s <= hi_v:  # also refuses NaN
        raise UserError(f"airspeed must be within [{lo_v:g}, {hi_v:g}] m/s, got {airspeed_m_s!r}")
    if getattr(backend, "fleet", None) is not None:  # a table-driven aircraft: JSBSim's own FGTrim
        return backend.fleet_trim(airspeed_m_s, z_down_m, altitude_m, temperature_offset_K, name, member)
    lim = backend.params.limits
    lo = np.array([-0.4, -0.5, lim["elevator"][0], lim["aileron"][0], lim["rudder"][0], lim["throttle"][0]])
    hi = np.array([0.4, 0.5, lim["elevator"][1], lim["aileron"][1], lim["rudder"][1], lim["throttle"][1]])
    saw_not_finite = False

    def residual(z: np.ndarray) -> np.ndarray:
        nonlocal saw_not_finite
        x, u = _assemble(z, airspeed_m_s, z_down_m)
        with np.errstate(all="ignore"):
            r = backend.derivatives(x, u)[0][list(_RESIDUAL_COLS)]
        if not np.all(np.isfinite(r)):
            saw_not_finite = True
            r = np.where(np.isfinite(r), r, _NOT_FINITE)
        return r

    z0 = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.5])
    best = None
    # A second start from a higher throttle helps at the edges of the envelope.
    for start in (z0, np.array([0.15, 0.0, -0.1, 0.0, 0.0, 0.9])):
        start = np.clip(start, lo, hi)
        sol = least_squares(
            residual, start, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400,
            x_scale=np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.5]),
        )  # fmt: skip
        res = float(np.max(np.abs(sol.fun)))
        if best is None or res < best[1]:
            best = (sol.x, res)
        if res < TRIM_TOLERANCE:
            break
    z, res = best
    if not res < TRIM_TOLERANCE:
        above = "" if altitude_m is None else f", {altitude_m:g} m above MSL"
        where = f"{airspeed_m_s:g} m/s{above}, temperature offset {temperature_offset_K:g} K"
        if saw_not_finite and res >= _NOT_FINITE:
            raise TrimError(
                f"trim failed at {where}: the model's accelerations are not finite there (no usable "
                "air?). Trim at a lower altitude, within the aircraft's envelope.",
                residual=math.inf,
            )
        names = ("alpha", "beta", "elevator", "aileron", "rudder", "throttle")
        at_limit = [
            n for n, v, a, b in zip(names, z, lo, hi, strict=True) if np.isclose(v, a) or np.isclose(v, b)
        ]
        hint = f" ({', '.join(at_limit)} at its limit)" if at_limit else ""
        envelope = "try another airspeed or a lower altitude"
        if backend.params.name == "aerosonde":
            envelope = f"{_AEROSONDE_ENVELOPE}; {envelope}"
        raise TrimError(
            f"trim did not converge at {where}: largest acceleration residual {res:.3g}{hint}. "
            f"The airframe cannot hold level flight there; {envelope}",
            residual=res,
        )
    alpha, beta, de, da, dr, dt = (float(v) for v in z)
    return Trim(
        airspeed_m_s=float(airspeed_m_s),
        altitude_m=float(altitude_m) if altitude_m is not None else float("nan"),
        temperature_offset_K=float(temperature_offset_K),
        alpha_rad=alpha,
        beta_rad=beta,
        theta_rad=alpha,
        elevator_rad=de,
        aileron_rad=da,
        rudder_rad=dr,
        throttle=dt,
        residual=res,
        backend=name,
    )
