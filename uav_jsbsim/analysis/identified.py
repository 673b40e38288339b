"""One aircraft's rigid-body modes and surface power, identified on the flown model at trim.

The model is linearised about its trim by central differences of the backend's own state
derivative (:func:`uav_jsbsim.analysis.modes.linearise`: JSBSim's accelerations, ``run_ic`` at
each perturbed state), for the parametric Aerosonde and for a table-driven aircraft of JSBSim's
fleet alike (trimmed by FGTrim). From the Jacobians come

* the modes: short period, phugoid, roll subsidence, Dutch roll, spiral
  (:func:`uav_jsbsim.analysis.modes.rigid_body_modes`);
* Beard & McLain's (2012, sec. 5.4) transfer-function coefficients of the successive-loop
  design, read off the rows of p, q, r, beta:
  ``p_dot = -a_phi1 p + a_phi2 da``, ``q_dot = -a_theta1 q - a_theta2 alpha + a_theta3 de``,
  ``r_dot = -a_r1 r + a_r2 dr``, ``beta_dot = -a_beta1 beta + a_beta2 dr``;
* the surface power ``d [p_dot, q_dot, r_dot] / d [da, de, dr]`` per unit dynamic pressure.

A function of ONE aircraft at ONE condition (name or file, airspeed, altitude), cached in
memory: a formation of different aircraft asks it per member.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from uav_jsbsim.analysis.modes import Mode

__all__ = ["IdentifiedModes", "LoopCoefficients", "identify_modes"]

# rows / columns of the linearisation (uav_jsbsim.analysis.modes.LINEAR_STATES)
_ALPHA, _BETA, _P, _Q, _R = 1, 2, 5, 6, 7


@dataclass(frozen=True)
class LoopCoefficients:
    """Beard & McLain's transfer-function coefficients at a trim (1/s, 1/s^2, rad/s^2 per rad)."""

    a_phi1: float
    a_phi2: float
    a_theta1: float
    a_theta2: float
    a_theta3: float
    a_r1: float
    a_r2: float
    a_beta1: float
    a_beta2: float


@dataclass(frozen=True)
class IdentifiedModes:
    """What :func:`identify_modes` found.

    Attributes
    ----------
    aircraft, airspeed_m_s, altitude_m : the condition (m/s; m above MSL)
    qbar_pa : dynamic pressure there (Pa)
    modes : the named rigid-body modes
    coefficients : :class:`LoopCoefficients`
    surface_power_per_qbar : (3, 3) rows p_dot, q_dot, r_dot, columns aileron, elevator, rudder
        (rad/s^2 per rad per Pa)
    surface_limits_rad : ((lo, hi) aileron, elevator, rudder) (rad), the command limits
    """

    aircraft: str
    airspeed_m_s: float
    altitude_m: float
    qbar_pa: float
    modes: tuple[Mode, ...]
    coefficients: LoopCoefficients
    surface_power_per_qbar: tuple[tuple[float, float, float], ...]
    surface_limits_rad: tuple[tuple[float, float], ...]

    def travel_rad(self, axis: int) -> float:
        """The smaller of the two deflections of surface ``axis`` from 0 (rad): what it can give both ways."""
        lo, hi = self.surface_limits_rad[axis]
        return float(min(-lo, hi))


def identify_modes(
    aircraft: str, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float = 0.0
) -> IdentifiedModes:
    """Trim ``aircraft`` at ``airspeed_m_s``, ``altitude_m`` on JSBSim and identify its modes there.

    Raises
    ------
    TrimError
        Where it does not trim (the message names where it does).
    """
    return _identify(str(aircraft), float(airspeed_m_s), float(altitude_m), float(temperature_offset_K))


@cache
def _identify(aircraft: str, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float):
    from uav_jsbsim.analysis.envelope import explain_trim_failure
    from uav_jsbsim.analysis.modes import linearise, rigid_body_modes
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
    from uav_jsbsim.errors import TrimError
    from uav_jsbsim.model.atmosphere import StandardAtmosphere

    earth = EarthOptions(h_ref_m=altitude_m, temperature_offset_K=temperature_offset_K)
    backend = JSBSimBackend(1, aircraft=aircraft, earth=earth)
    try:
        tr = trim(backend, airspeed_m_s, altitude_m=altitude_m, temperature_offset_K=temperature_offset_K)
    except TrimError as exc:
        raise explain_trim_failure(backend, exc, altitude_m, temperature_offset_K) from None
    a, b = linearise(backend, tr)
    rho = StandardAtmosphere(temperature_offset_K).density_kg_m3(altitude_m)
    qbar = 0.5 * rho * airspeed_m_s**2
    c = LoopCoefficients(
        a_phi1=-a[_P, _P], a_phi2=b[_P, 0], a_theta1=-a[_Q, _Q], a_theta2=-a[_Q, _ALPHA],
        a_theta3=b[_Q, 1], a_r1=-a[_R, _R], a_r2=b[_R, 2], a_beta1=-a[_BETA, _BETA], a_beta2=b[_BETA, 2],
    )  # fmt: skip
    power = np.asarray(b[_P : _R + 1, 0:3]) / qbar
    limits = backend.params.limits
    return IdentifiedModes(
        aircraft=aircraft, airspeed_m_s=airspeed_m_s, altitude_m=altitude_m, qbar_pa=float(qbar),
        modes=tuple(rigid_body_modes(a)),
        coefficients=LoopCoefficients(*(float(v) for v in vars(c).values())),
        surface_power_per_qbar=tuple(tuple(float(v) for v in row) for row in power),
        surface_limits_rad=tuple(
            (float(limits[k][0]), float(limits[k][1])) for k in ("aileron", "elevator", "rudder")
        ),
    )  # fmt: skip
