"""The Python twin: the paper's 6-DOF model, for N members at once.

State and command layouts are those of :mod:`uav_jsbsim.state`. The equations
(the paper's wind-frame force equations, eqs. 1-3; Stevens & Lewis's moment
equations; 3-2-1 Euler kinematics; the navigation equation; Beard & McLain's
aerodynamics and McLain's motor/propeller model) are written once, as the
kernels of :mod:`uav_jsbsim.model._jit_twin`, with every number from
:class:`~uav_jsbsim.model.params.AircraftParams` (parsed from the aircraft XML
that JSBSim loads). The functions here take ``(N, 12)`` states and ``(N, 4)``
commands, pack the constants (cached per parameter set) and call the kernels.
"""

from __future__ import annotations

import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from uav_jsbsim.model import _jit_twin
from uav_jsbsim.model._jit_twin import N_AIR, inertia_constants
from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.model.environment import AirSample
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.paths import planet_file
from uav_jsbsim.state import N_CMD, N_STATE

__all__ = [
    "Environment",
    "aero_forces_moments",
    "air_rows",
    "angular_acceleration_basis",
    "clip_command",
    "constants",
    "derivatives",
    "flat_planet",
    "inertia_constants",
]


def flat_planet() -> tuple[float, float]:
    root = ET.parse(planet_file("flat_earth")).getroot()
    to_m = {"M": 1.0, "FT": 0.3048}
    a = root.find("semimajor_axis")
    gm = root.find("GM")
    radius_m = float(a.text) * to_m[a.get("unit", "FT")]
    gm_m3_s2 = float(gm.text) * to_m[gm.get("unit", "FT3/SEC2").split("3")[0]] ** 3
    return radius_m, gm_m3_s2


@dataclass(frozen=True)
class Environment:
    """Where the twin flies: atmosphere, mission-frame reference altitude, gravity.

    Gravity is point-mass ``GM / (R + h)^2`` with the radius and GM of the flat
    planet file that the JSBSim backend loads in its flat-earth mode, so that the
    two see the same g at every altitude.

    The moving air (wind, gusts, turbulence) is the other half of the
    environment: an :class:`~uav_jsbsim.model.environment.AirSample` passed to
    :func:`derivatives` beside this object, produced each step by an
    :class:`~uav_jsbsim.model.environment.AirSource` (the project's
    ``WindField`` or a replay of JSBSim's air); see ``TwinBackend(air=...)``.
    """

    h_ref_m: float = 1000.0
    temperature_offset_K: float = 0.0
    planet_radius_m: float = field(default_factory=lambda: flat_planet()[0])
    gm_m3_s2: float = field(default_factory=lambda: flat_planet()[1])

    def __post_init__(self) -> None:
        atmosphere = StandardAtmosphere(self.temperature_offset_K)
        object.__setattr__(self, "atmosphere", atmosphere)
        #: ``[h_ref_m, planet_radius_m, gm_m3_s2]`` and the layer table, as the kernels take them
        object.__setattr__(self, "row", _jit_twin.environment_row(self))
        object.__setattr__(self, "layers", _jit_twin.layer_table(atmosphere))

    def altitude_m(self, z_m: np.ndarray) -> np.ndarray:
        """Altitude above MSL (m) of a mission-frame down coordinate."""
        return self.h_ref_m - z_m

    def gravity_m_s2(self, h_m: np.ndarray) -> np.ndarray:
        """Point-mass gravity GM / (R + h)^2 (m/s^2) at altitude ``h_m`` (m MSL)."""
        r_h = self.planet_radius_m + np.asarray(h_m, dtype=float)
        return self.gm_m3_s2 / (r_h * r_h)


# --- packing ---------------------------------------------------------------------------------

_CONSTANTS: dict[tuple[int, int], np.ndarray | None] = {}


def constants(params: AircraftParams, n_members: int) -> np.ndarray:
    """(N, K) constants rows of ``params`` for ``n_members`` (cached per params object and N).

    Raises ValueError when a per-member parameter array does not have N entries.
    """
    key = (id(params), n_members)  # params are unhashable (dict fields)
    rows = _CONSTANTS.get(key)
    if rows is None:
        rows = _jit_twin.constants_rows(params, n_members)
        if rows is None:
            raise ValueError(f"per-member parameter arrays do not fit {n_members} members")
        rows.setflags(write=False)
        weakref.finalize(params, _CONSTANTS.pop, key, None)  # dropped with the params object
        _CONSTANTS[key] = rows
    return rows


def _members(a: np.ndarray, n: int, *width: int) -> np.ndarray:
    """``a`` broadcast to (n, *width) float64 in C order (a copy only when needed)."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (n, *width) or not a.flags.c_contiguous:
        a = np.ascontiguousarray(np.broadcast_to(a, (n, *width)))
    return a


def air_rows(air: AirSample | None, n: int) -> np.ndarray:
    """(N, 9) air rows of the kernels (wind NED, turbulence rates body, wind rate NED; zeros: still air)."""
    rows = np.zeros((n, N_AIR))
    if air is not None:
        rows[:, 0:3] = air.wind_ned_m_s
        rows[:, 3:6] = air.turbulence_pqr_rad_s
        if air.wind_rate_ned_m_s2 is not None:
            rows[:, 6:9] = air.wind_rate_ned_m_s2
    return rows


# --- public functions ------------------------------------------------------------------------


def clip_command(u: np.ndarray, params: AircraftParams) -> np.ndarray:
    """The command (N, 4) within the aircraft file's deflection and throttle limits (as JSBSim's FCS)."""
    u = np.asarray(u, dtype=np.float64)
    # C-contiguous and writable: one compiled signature whatever is passed (a broadcast view is read-only)
    rows = np.require(u.reshape(-1, N_CMD), np.float64, ["C", "W"])
    out = np.empty(rows.shape)
    _jit_twin.clip_rows(constants(params, rows.shape[0]), rows, out)
    return out.reshape(u.shape)


def derivatives(
    x: np.ndarray,
    u: np.ndarray,
    params: AircraftParams,
    env: Environment,
    *,
    rho: np.ndarray | None = None,
    air: AirSample | None = None,
) -> np.ndarray:
    """Time derivative of the state, the paper's model, in still or moving air.

    The state's V_T, alpha, beta are relative to the air; x, y, z are over
    ground. In moving air (``air``): the position rate is the air-relative
    velocity plus the wind; the aerodynamic damping terms see the body rates
    minus the turbulence's angular rates (as JSBSim's ``velocities/p-aero-rad_sec``);
    and a wind that changes along the path at dW/dt (``air.wind_rate_ned_m_s2``)
    adds -dW/dt, projected on the wind axes, to the V_T, beta and alpha
    equations, exactly where gravity enters them (the air-relative velocity
    feels the air's acceleration as an inertial force). Steady wind leaves the
    air-relative motion unchanged.

    Parameters
    ----------
    x : (N, 12) state (see :mod:`uav_jsbsim.state`)
    u : (N, 4) command (or (1, 4) for all); clipped to the aircraft's limits here, as JSBSim's FCS does
    params : aircraft parameters
    env : atmosphere, reference altitude and gravity
    rho : accepted for compatibility and not read: the kernel computes the density from ``env``
    air : the air each member feels (None: still air)

    Returns
    -------
    (N, 12) array: [x_dot, y_dot, z_dot, VT_dot, alpha_dot, beta_dot,
    phi_dot, theta_dot, psi_dot, p_dot, q_dot, r_dot] in SI units.
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    x = _members(x, n, N_STATE)
    out = np.empty((n, N_STATE))
    _jit_twin.derivatives_rows(
        constants(params, n), x, _members(u, n, N_CMD), env.row, env.layers, air_rows(air, n), out
    )
    return out


def angular_acceleration_basis(
    x: np.ndarray, throttle: np.ndarray, params: AircraftParams, rho: np.ndarray
) -> np.ndarray:
    """Body angular accelerations for zero deflections and for each unit deflection.

    Parameters
    ----------
    x : (N, 12) state
    throttle : (N,) throttle (or a scalar for all members)
    params : aircraft parameters
    rho : (N,) air density at the members' altitudes (kg/m^3)

    Returns
    -------
    (4, N, 3) array: ``[0]`` the body angular accelerations (rad/s^2) with command
    [0, 0, 0, throttle]; ``[1 + j]`` the same with a deflection of 1 rad on surface j
    (aileron, elevator, rudder).
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    out = np.empty((n, 4, 3))
    _jit_twin.basis_rows(
        constants(params, n), _members(x, n, N_STATE), _members(throttle, n), _members(rho, n), out
    )
    return out.transpose(1, 0, 2)


def aero_forces_moments(x: np.ndarray, u: np.ndarray, params: AircraftParams, rho: np.ndarray):
    """Aerodynamic + propulsive forces and moments in still air (``u`` used as given, not clipped).

    Returns
    -------
    thrust_N : (N,) propeller thrust along body x
    f_aero_b_N : (N, 3) aerodynamic force in body axes (without thrust and gravity)
    m_b_N_m : (N, 3) total moment about the CG in body axes (aero + propeller torque)
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    out = np.empty((n, 7))
    _jit_twin.forces_moments_rows(
        constants(params, n), _members(x, n, N_STATE), _members(u, n, N_CMD), _members(rho, n), out
    )
    return out[:, 0].copy(), out[:, 1:4].copy(), out[:, 4:7].copy()
