"""The reference Python twin: the paper's 6-DOF model as a pure, vectorised function.

State and command layouts are those of :mod:`uav_jsbsim.state`. The force
equations are written in the wind frame as in the paper's eqs. (1)-(3)
(Stevens & Lewis form, thrust along body x), the moment equations with the
Stevens & Lewis inertia constants c1..c9, 3-2-1 Euler kinematics and the
navigation equation (body velocity rotated to NED). Aerodynamics and
propulsion follow Beard & McLain chapter 4 and McLain's motor/propeller
model; every number comes from :class:`~uav_jsbsim.model.params.AircraftParams`
(parsed from the aircraft XML that JSBSim loads).

All functions accept ``(N, 12)`` states and ``(N, 4)`` commands and broadcast
parameters of shape ``()`` or ``(N,)``.

Speed: the controllers call these functions several times per tick for a
handful of members, where numpy's fixed cost per operation (~0.5 us), not the
arithmetic, is the bill. So the equations are written once, in private
functions on "rows": (N,) arrays with one value per member or, for a few
members, the Python floats of one member at a time (a float operation costs
~20 ns). They take the sines and cosines of all angles in one call, assemble
outputs by assignment (no ``np.stack``, ``einsum`` or ``np.clip``) and read
every number and function from a per-``AircraftParams`` cache in the row
type's flavour (see :class:`_Constants`): float rows still call numpy's own
transcendentals (``exp``, ``tan``, ``sin``, ``cos``; on some CPUs numpy's are
SIMD code whose last bit differs from the C library's), +, -, *, / and sqrt
are correctly rounded in both. Every expression keeps the operand order of the
formula it codes (squares are written ``x * x``, which is what numpy computes
for ``x ** 2`` on arrays), so the row types give the same bits
(``tests/test_fast_paths.py``, ``tests/test_twin_speedup.py``).
"""

from __future__ import annotations

import math
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.model.environment import AirSample
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.paths import planet_file
from uav_jsbsim.state import ALPHA, BETA, PHI, PSI, THETA, VT, P, Q, R, Z, dcm_elements

TWO_PI = 2.0 * math.pi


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
        object.__setattr__(self, "atmosphere", StandardAtmosphere(self.temperature_offset_K))
        # 0-d copies: numpy's cheapest operand for arrays (floats are for numpy scalars).
        for name in ("h_ref_m", "planet_radius_m", "gm_m3_s2"):
            object.__setattr__(self, "_" + name, np.asarray(getattr(self, name), dtype=float))

    def altitude_m(self, z_m: np.ndarray) -> np.ndarray:
        """Altitude above MSL (m) of a mission-frame down coordinate."""
        h_ref = self._h_ref_m if isinstance(z_m, np.ndarray) else self.h_ref_m
        return h_ref - z_m

    def gravity_m_s2(self, h_m: np.ndarray) -> np.ndarray:
        if isinstance(h_m, np.ndarray):
            r_h = self._planet_radius_m + h_m
            return self._gm_m3_s2 / (r_h * r_h)
        r_h = self.planet_radius_m + h_m
        return self.gm_m3_s2 / (r_h * r_h)


def inertia_constants(params: AircraftParams) -> tuple[float, ...]:
    """Stevens & Lewis c1..c9 (Table 2.5-1) from Jx, Jy, Jz, Jxz."""
    jx, jy, jz, jxz = params.Jx_kg_m2, params.Jy_kg_m2, params.Jz_kg_m2, params.Jxz_kg_m2
    gam = jx * jz - jxz**2
    return (
        ((jy - jz) * jz - jxz**2) / gam,
        (jx - jy + jz) * jxz / gam,
        jz / gam,
        jxz / gam,
        (jz - jx) / jy,
        jxz / jy,
        1.0 / jy,
        (jx * (jx - jy) + jxz**2) / gam,
        jx / gam,
    )


# --- Per-parameter-set constants ----------------------------------------------------------

_PARAM_FIELDS = ("mass_kg", "Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2", "Jxz_kg_m2", "S_m2", "b_m", "c_m")


def _numbers(params: AircraftParams) -> dict:
    """Every number the model equations read, by name: the parameters and derived constants.

    Derived constants are evaluated with the same expressions (and operand
    types) as an evaluation inside the equations would use, so caching them
    changes no bit.
    """
    d = params.D_m
    derived = {
        "induced_drag": math.pi * params.e_oswald * params.AR,  # pi e AR
        "d3": d**3,
        "d4": d**4,
        "d5": d**5,
        "kq_kv_r": params.KQ_N_m_A * params.KV_V_s_rad / params.R_ohm,
        "kq_i0": params.KQ_N_m_A * params.i0_A,
        "neg_m_stall": -params.M_stall,
        **dict(zip([f"c{i}" for i in range(1, 10)], inertia_constants(params), strict=True)),
        # The formulas' literals too, so that they come in the row type's fastest operand type.
        **dict(half=0.5, one=1.0, two=2.0, four=4.0, two_pi=TWO_PI, two_pi_sq=TWO_PI**2),
    }
    clash = sorted((derived.keys() | _CONSTANTS_OWN) & set(params.coef))
    if clash:
        raise UserError(f"{params.source}: coefficient name(s) {clash} clash with names the twin uses")
    return {**{name: getattr(params, name) for name in _PARAM_FIELDS}, **params.coef, **derived}


# Attributes _Constants sets besides the numbers (the functions are the row type's).
_CONSTANTS_OWN = {
    "c", "u_lo", "u_hi", "u_lo_rows", "u_hi_rows", "roll_cases", "pitch_cases", "yaw_cases",
    "exp", "sqrt", "sign", "sin", "cos", "tan", "empty",
}  # fmt: skip


# The functions of float rows. Transcendentals are numpy's own (on some CPUs numpy's exp and
# tan are SIMD code whose last bit differs from the C library's ``math`` functions), so a
# float row gets the bits an array row gets; +, -, *, / and sqrt are correctly rounded in both.
def _exp_float(v: float) -> float:
    return float(np.exp(v))


def _tan_float(v: float) -> float:
    return float(np.tan(v))


def _sin_floats(v: list) -> list:
    return np.sin(v).tolist()


def _cos_floats(v: list) -> list:
    return np.cos(v).tolist()


def _sign_float(a: float) -> float:
    # np.sign: 0.0 for both zeros, NaN for NaN
    return 1.0 if a > 0.0 else -1.0 if a < 0.0 else 0.0 if a == 0.0 else a


def _empty_rows(xt: np.ndarray) -> np.ndarray:
    return np.empty(xt.shape)


def _empty_floats(xt: list) -> list:
    return [0.0] * len(xt)


class _Constants(SimpleNamespace):
    """One AircraftParams' numbers and functions in one of two flavours, for the two kinds of rows.

    ``floats=False``: 0-d arrays (or (N,) per-member arrays) and numpy's
    functions, for (N,) array rows: an operation between an (N,) array and a
    0-d array costs about half one with a Python float. ``floats=True`` (only
    when every parameter is a scalar): Python floats, for the rows of one
    member held as a list of floats: a float operation costs ~20 ns, a numpy
    scalar's ~80 ns, an operation on a small array ~500 ns.

    Built once per params object (see :func:`_flavours`). AircraftParams is a
    frozen dataclass, so the cache cannot go stale (unless someone writes into
    a per-member parameter array in place: don't).
    """

    def __init__(self, params: AircraftParams, numbers: dict, *, floats: bool) -> None:
        to = float if floats else (lambda v: np.asarray(v, dtype=float))
        super().__init__(**{name: to(v) for name, v in numbers.items()})
        self.c = tuple(getattr(self, f"c{i}") for i in range(1, 10))
        lo, hi = params.limit_arrays()
        if floats:
            #: (4,) command limits, as floats
            self.u_lo, self.u_hi = tuple(float(v) for v in lo), tuple(float(v) for v in hi)
            self.u_lo_rows, self.u_hi_rows = self.u_lo, self.u_hi
            self.exp, self.tan, self.sin, self.cos = _exp_float, _tan_float, _sin_floats, _cos_floats
            self.sqrt, self.sign, self.empty = math.sqrt, _sign_float, _empty_floats
        else:
            #: (4,) command limits, for (N, 4) commands
            self.u_lo, self.u_hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
            #: the limits laid out like the command rows: (4, 1) for (4, N)
            self.u_lo_rows, self.u_hi_rows = self.u_lo[:, None], self.u_hi[:, None]
            self.exp, self.tan, self.sin, self.cos = np.exp, np.tan, np.sin, np.cos
            self.sqrt, self.sign, self.empty = np.sqrt, np.sign, _empty_rows

        # Deflection terms of the roll, pitch and yaw sums for the commands [none, unit
        # aileron, unit elevator, unit rudder], on a leading axis of 4 (see
        # angular_acceleration_basis).
        def cases(*values):
            if floats:
                return tuple(values)
            block = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values)))
            return block.reshape(4, -1)  # (4, 1) or (4, N) for (N,) rows

        self.roll_cases = cases(0.0, self.Cl_da, 0.0, self.Cl_dr)
        self.pitch_cases = cases(0.0, 0.0, self.Cm_de, 0.0)
        self.yaw_cases = cases(0.0, self.Cn_da, 0.0, self.Cn_dr)


_CONSTANTS: dict[int, tuple[_Constants, _Constants | None]] = {}

#: Up to this many members, derivatives() evaluates member by member on Python floats
#: (~8 us each) rather than on (N,) arrays (~90 us whatever N is, for small N); the two give
#: the same bits, so this only decides the speed.
MAX_MEMBERS_FLOAT_ROWS = 8


def _flavours(params: AircraftParams) -> tuple[_Constants, _Constants | None]:
    """Cached (array, float) :class:`_Constants` of ``params``; float is None with per-member arrays."""
    key = id(params)  # params are unhashable (dict fields)
    entry = _CONSTANTS.get(key)
    if entry is None:
        numbers = _numbers(params)
        scalar = all(np.ndim(v) == 0 for v in numbers.values())
        entry = (
            _Constants(params, numbers, floats=False),
            _Constants(params, numbers, floats=True) if scalar else None,
        )
        _CONSTANTS[key] = entry
        weakref.finalize(params, _CONSTANTS.pop, key, None)  # dropped with the params object
    return entry


def _constants(params: AircraftParams) -> _Constants:
    return _flavours(params)[0]


def _columns(*rows: np.ndarray) -> np.ndarray:
    """(N, k) array with the given (N,) rows as columns (cheaper than np.stack)."""
    out = np.empty((rows[0].shape[0], len(rows)))
    for i, row in enumerate(rows):
        out[:, i] = row
    return out


# --- The model on rows: arguments are rows (see the module docstring) or broadcast to them ---


def _stall_sigma(k: _Constants, alpha):
    e1 = k.exp(k.neg_m_stall * (alpha - k.alpha0_stall_rad))
    e2 = k.exp(k.M_stall * (alpha + k.alpha0_stall_rad))
    one_e1 = k.one + e1
    return (one_e1 + e2) / (one_e1 * (k.one + e2))


def _propeller(k: _Constants, va, throttle, rho):
    v_in = k.V_max_V * throttle
    a = rho * k.d5 * k.C_Q0 / k.two_pi_sq
    b = rho * k.d4 * k.C_Q1 * va / k.two_pi + k.kq_kv_r
    c = rho * k.d3 * k.C_Q2 * (va * va) - k.KQ_N_m_A * v_in / k.R_ohm + k.kq_i0
    omega = (k.sqrt(b * b - k.four * a * c) - b) / (k.two * a)
    j = k.two_pi * va / (omega * k.D_m)
    n = omega / k.two_pi
    rho_n2 = rho * (n * n)
    j2 = j * j
    thrust = rho_n2 * k.d4 * (k.C_T2 * j2 + k.C_T1 * j + k.C_T0)
    torque = rho_n2 * k.d5 * (k.C_Q2 * j2 + k.C_Q1 * j + k.C_Q0)
    return thrust, torque, omega


def _moment_parts(k: _Constants, xt, rho, throttle, rates=None):
    """What the moments need besides the deflections (and the forces reuse).

    Returns ``(qbar S, qbar S b, qbar S c, b/(2 VT), c/(2 VT), thrust, torque,
    roll0, pitch0, yaw0)``, the last three the deflection-free parts of the
    roll, pitch and yaw coefficient sums. Sums evaluate left to right, so adding
    the deflection terms to these parts is the arithmetic of the whole sums.
    ``rates``: the aerodynamic body rates (body rates minus the turbulence's),
    if they differ from the state's p, q, r.
    """
    vt, a, b = xt[VT], xt[ALPHA], xt[BETA]
    p, q, r = (xt[P], xt[Q], xt[R]) if rates is None else rates
    qbar_S = k.half * rho * (vt * vt) * k.S_m2
    two_vt = k.two * vt
    bi2v = k.b_m / two_vt
    ci2v = k.c_m / two_vt
    thrust, torque, _ = _propeller(k, vt, throttle, rho)
    roll = k.Cl0 + k.Cl_beta * b + k.Cl_p * bi2v * p + k.Cl_r * bi2v * r
    pitch = k.Cm0 + k.Cm_alpha * a + k.Cm_q * ci2v * q
    yaw = k.Cn0 + k.Cn_beta * b + k.Cn_p * bi2v * p + k.Cn_r * bi2v * r
    return qbar_S, qbar_S * k.b_m, qbar_S * k.c_m, bi2v, ci2v, thrust, torque, roll, pitch, yaw


def _aero(k: _Constants, xt, ut, rho, sa, ca, rates=None):
    """Thrust, body-axis aero force rows fx, fy, fz and moment rows roll, pitch, yaw.

    ``xt``, ``ut``: state and command rows; ``sa``, ``ca``: sine and cosine of alpha;
    ``rates``: aerodynamic body rates (p, q, r minus the air's), if not the state's.
    """
    a, b = xt[ALPHA], xt[BETA]
    p, q, r = (xt[P], xt[Q], xt[R]) if rates is None else rates
    da, de, dr, dt = ut[0], ut[1], ut[2], ut[3]
    qbar_S, qbar_S_b, qbar_S_c, bi2v, ci2v, thrust, torque, roll0, pitch0, yaw0 = _moment_parts(
        k, xt, rho, dt, rates
    )
    roll = qbar_S_b * (roll0 + k.Cl_da * da + k.Cl_dr * dr) - torque
    pitch = qbar_S_c * (pitch0 + k.Cm_de * de)
    yaw = qbar_S_b * (yaw0 + k.Cn_da * da + k.Cn_dr * dr)
    sigma = _stall_sigma(k, a)
    cl_lin = k.CL0 + k.CL_alpha * a
    cl_a = (k.one - sigma) * cl_lin + sigma * k.two * k.sign(a) * (sa * sa) * ca
    cd_a = k.CD_p + cl_lin * cl_lin / k.induced_drag
    cl = cl_a + k.CL_q * ci2v * q + k.CL_de * de
    cd = cd_a + k.CD_q * ci2v * q + k.CD_de * de
    fx = qbar_S * (sa * cl - ca * cd)
    fz = qbar_S * (-sa * cd - ca * cl)
    fy = qbar_S * (
        k.CY0 + k.CY_beta * b + k.CY_p * bi2v * p + k.CY_r * bi2v * r + k.CY_da * da + k.CY_dr * dr
    )  # fmt: skip
    return thrust, fx, fy, fz, roll, pitch, yaw


def _rate_dynamics(k: _Constants, p, q, r, ll, mm, nn):
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = k.c
    return (
        (c1 * r + c2 * p) * q + c3 * ll + c4 * nn,
        c5 * p * r - c6 * (p * p - r * r) + c7 * mm,
        (c8 * p - c2 * r) * q + c4 * ll + c9 * nn,
    )


def _derivatives(k: _Constants, xt, ut, env: Environment, rho, air=None):
    """State derivative rows (a (12,) or (12, N) array) of state rows ``xt``, clipped command rows ``ut``.

    ``air``: None (still air) or rows ``(wind_ned, turbulence_pqr, wind_rate_ned or None)``,
    each three rows (see :func:`derivatives`).
    """
    h = env.altitude_m(xt[Z])
    if rho is None:
        rho = env.atmosphere.density_kg_m3(h)
    g = env.gravity_m_s2(h)
    m = k.mass_kg
    vt, p, q, r = xt[VT], xt[P], xt[Q], xt[R]
    # One sin and one cos call for alpha, beta, phi, theta, psi (rows 4..8).
    sa, sb, sf, st, sp = k.sin(xt[ALPHA : PSI + 1])
    ca, cb, cf, ct, cp = k.cos(xt[ALPHA : PSI + 1])

    if air is None:
        thrust, fx, fy, fz, ll, mm, nn = _aero(k, xt, ut, rho, sa, ca)
    else:
        # The aerodynamic damping sees the rates relative to the air (JSBSim's velocities/p-aero-rad_sec).
        pqr_t = air[1]
        rates = (p - pqr_t[0], q - pqr_t[1], r - pqr_t[2])
        thrust, fx, fy, fz, ll, mm, nn = _aero(k, xt, ut, rho, sa, ca, rates)
    # Aerodynamic force in wind axes: [-D, Y, -L].
    ca_cb, sa_cb, ca_sb, sa_sb = ca * cb, sa * cb, ca * sb, sa * sb
    drag = -(ca_cb * fx + sb * fy + sa_cb * fz)
    side = cb * fy - ca_sb * fx - sa_sb * fz
    lift = sa * fx - ca * fz
    # Paper eq. (2): wind-axis rates; eq. (3): gravity in wind axes.
    q_w = q * cb - p * ca * sb - r * sa * sb
    r_w = r * ca - p * sa
    g1 = g * (sb * sf * ct - ca_cb * st + sa_cb * cf * ct)
    g2 = g * (ca_sb * st + cb * sf * ct - sa_sb * cf * ct)
    g3 = g * (sa * st + ca * cf * ct)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_elements(cf, sf, ct, st, cp, sp)
    if air is not None and air[2] is not None:
        # In air that accelerates at dW/dt the air-relative velocity obeys the still-air
        # equations with gravity replaced by g - dW/dt: add -dW/dt in wind axes to g1, g2, g3.
        an, ae, ad = -air[2][0], -air[2][1], -air[2][2]
        bx = r00 * an + r10 * ae + r20 * ad  # body components (transpose of body -> NED)
        by = r01 * an + r11 * ae + r21 * ad
        bz = r02 * an + r12 * ae + r22 * ad
        g1 = g1 + (ca_cb * bx + sb * by + sa_cb * bz)
        g2 = g2 + (cb * by - ca_sb * bx - sa_sb * bz)
        g3 = g3 + (ca * bz - sa * bx)
    thrust_ca = thrust * ca
    m_vt = m * vt
    qs_rc = q * sf + r * cf

    xdot = k.empty(xt)
    xdot[VT] = (thrust_ca * cb - drag) / m + g1
    xdot[BETA] = (side - thrust_ca * sb) / m_vt + g2 / vt - r_w
    xdot[ALPHA] = ((-thrust * sa - lift) / m_vt + g3 / vt + q_w) / cb
    xdot[PHI] = p + k.tan(xt[THETA]) * qs_rc
    xdot[THETA] = q * cf - r * sf
    xdot[PSI] = qs_rc / ct
    xdot[P], xdot[Q], xdot[R] = _rate_dynamics(k, p, q, r, ll, mm, nn)
    # Navigation equation: body velocity [u, v, w] rotated to NED (each sum in the
    # order numpy's einsum adds the terms, so the numbers are einsum's to the bit).
    u_b, v_b, w_b = vt * ca * cb, vt * sb, vt * sa * cb
    xdot[0] = r00 * u_b + r02 * w_b + r01 * v_b
    xdot[1] = r10 * u_b + r12 * w_b + r11 * v_b
    xdot[2] = r20 * u_b + r22 * w_b + r21 * v_b
    if air is not None:
        # Navigation over ground: air-relative velocity plus the wind.
        wind = air[0]
        xdot[0] += wind[0]
        xdot[1] += wind[1]
        xdot[2] += wind[2]
    return xdot


# --- Public functions ----------------------------------------------------------------------


def stall_sigma(alpha: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Beard & McLain's stall blending function sigma(alpha) in [0, 1]."""
    return _stall_sigma(_constants(params), alpha)


def propeller(va_m_s: np.ndarray, throttle: np.ndarray, rho: np.ndarray, params: AircraftParams):
    """Motor/propeller thrust (N), reaction torque (N m) and shaft speed (rad/s)."""
    return _propeller(_constants(params), va_m_s, throttle, rho)


def clip_command(u: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Apply the aircraft file's deflection and throttle limits (as JSBSim's FCS does)."""
    k = _constants(params)
    return np.minimum(np.maximum(u, k.u_lo), k.u_hi)  # np.clip without its Python wrapper's cost


def aero_forces_moments(x: np.ndarray, u: np.ndarray, params: AircraftParams, rho: np.ndarray):
    """Aerodynamic + propulsive forces and moments.

    Returns
    -------
    thrust_N : (N,) propeller thrust along body x
    f_aero_b_N : (N, 3) aerodynamic force in body axes (without thrust and gravity)
    m_b_N_m : (N, 3) total moment about the CG in body axes (aero + propeller torque)
    """
    xt = x.T.copy()
    a = xt[ALPHA]
    thrust, fx, fy, fz, roll, pitch, yaw = _aero(_constants(params), xt, u.T, rho, np.sin(a), np.cos(a))
    return thrust, _columns(fx, fy, fz), _columns(roll, pitch, yaw)


def rate_dynamics(x: np.ndarray, moments_N_m: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Body angular accelerations [p_dot, q_dot, r_dot] (rad/s^2), shape (N, 3)."""
    mt = moments_N_m.T
    return _columns(*_rate_dynamics(_constants(params), x[:, P], x[:, Q], x[:, R], mt[0], mt[1], mt[2]))


def angular_acceleration_basis(
    x: np.ndarray, throttle: np.ndarray, params: AircraftParams, rho: np.ndarray
) -> np.ndarray:
    """Body angular accelerations for zero deflections and for each unit deflection.

    Parameters
    ----------
    x : (N, 12) state
    throttle : (N,) throttle (or a scalar for all members)
    params : aircraft parameters
    rho : (N,) air density at the members' altitudes

    Returns
    -------
    (4, N, 3) array: ``[0]`` is ``rate_dynamics`` of the moments of
    ``aero_forces_moments`` with command [0, 0, 0, throttle]; ``[1 + j]`` the same
    with a deflection of 1 rad on surface j (aileron, elevator, rudder). The
    same numbers as those calls (to the bit: a deflection term ``C * 0.0`` adds
    nothing, ``C * 1.0`` is ``C``), for about the cost of one evaluation on N
    rows instead of four.
    """
    n = x.shape[0]
    arrays, floats = _flavours(params)
    if floats is not None and n <= MAX_MEMBERS_FLOAT_ROWS:
        thr = np.broadcast_to(throttle, (n,)).tolist()
        rh = np.broadcast_to(rho, (n,)).tolist()
        w4 = [basis_floats(floats, xi, t, r) for xi, t, r in zip(x.tolist(), thr, rh, strict=True)]
        return np.array(w4).transpose(1, 0, 2)
    k, xt, throttle = arrays, x.T.copy(), np.broadcast_to(throttle, (n,))
    _, qbar_S_b, qbar_S_c, _, _, _, torque, roll0, pitch0, yaw0 = _moment_parts(k, xt, rho, throttle)
    # Leading axis: the four commands (k.*_cases hold their deflection terms).
    roll = qbar_S_b * (roll0 + k.roll_cases) - torque
    pitch = qbar_S_c * (pitch0 + k.pitch_cases)
    yaw = qbar_S_b * (yaw0 + k.yaw_cases)
    w = np.empty((3, 4, n))
    w[0], w[1], w[2] = (a.reshape(4, n) for a in _rate_dynamics(k, xt[P], xt[Q], xt[R], roll, pitch, yaw))
    return w.transpose(1, 2, 0)


def basis_floats(k: _Constants, xt: list, throttle: float, rho: float) -> list[tuple[float, float, float]]:
    """:func:`angular_acceleration_basis` of one member on float rows: 4 x (p_dot, q_dot, r_dot).

    ``k``: the float flavour of the parameters (:func:`float_constants`); ``xt``: the
    member's state as a list of 12 floats. The same operations, in the same order.
    """
    _, qbar_S_b, qbar_S_c, _, _, _, torque, roll0, pitch0, yaw0 = _moment_parts(k, xt, rho, throttle)
    p, q, r = xt[P], xt[Q], xt[R]
    return [
        _rate_dynamics(k, p, q, r, qbar_S_b * (roll0 + rc) - torque, qbar_S_c * (pitch0 + pc),
                       qbar_S_b * (yaw0 + yc))
        for rc, pc, yc in zip(k.roll_cases, k.pitch_cases, k.yaw_cases, strict=True)
    ]  # fmt: skip


def float_constants(params: AircraftParams) -> _Constants | None:
    """The float flavour of ``params`` for :func:`derivatives_floats` / :func:`basis_floats`.

    None when a parameter is a per-member array (those need the vectorised path).
    """
    return _flavours(params)[1]


def clip_floats(k: _Constants, u: list) -> list:
    """:func:`clip_command` of one member's command (a list of 4 floats)."""
    a, e, r, t = u
    (a0, e0, r0, t0), (a1, e1, r1, t1) = k.u_lo, k.u_hi
    # np.minimum(np.maximum(u, lo), hi), NaN kept: conditionals are cheaper than min/max calls
    return [
        a1 if a > a1 else a0 if a < a0 else a,
        e1 if e > e1 else e0 if e < e0 else e,
        r1 if r > r1 else r0 if r < r0 else r,
        t1 if t > t1 else t0 if t < t0 else t,
    ]


def derivatives_floats(
    k: _Constants, xl: list, ul: list, env: Environment, rhos: list | None = None, air=None
) -> list[list]:
    """:func:`derivatives` of members held as lists of floats: one list of 12 per member.

    ``k``: :func:`float_constants`; ``xl``, ``ul``: per member, the state (12 floats)
    and the command (4 floats, clipped here); ``rhos``: densities per member (computed
    here if None); ``air``: None or per member ``(wind_ned, turbulence_pqr, wind_rate_ned
    or None)``, each three floats. The same bits as the array path.
    """
    if rhos is None:
        rhos = env.atmosphere.density_floats([env.altitude_m(xi[Z]) for xi in xl])
    if air is None:
        return [
            _derivatives(k, xi, clip_floats(k, ui), env, r) for xi, ui, r in zip(xl, ul, rhos, strict=True)
        ]
    return [
        _derivatives(k, xi, clip_floats(k, ui), env, r, a)
        for xi, ui, r, a in zip(xl, ul, rhos, air, strict=True)
    ]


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
    u : (N, 4) command; clipped to the aircraft's limits here, as JSBSim's FCS does
    params : aircraft parameters
    env : atmosphere, reference altitude and gravity
    rho : (N,) air density at the members' altitudes, if the caller has it already
        (it must equal ``env.atmosphere.density_kg_m3(env.altitude_m(x[:, Z]))``)
    air : the air each member feels (None: still air)

    Returns
    -------
    (N, 12) array: [x_dot, y_dot, z_dot, VT_dot, alpha_dot, beta_dot,
    phi_dot, theta_dot, psi_dot, p_dot, q_dot, r_dot] in SI units.
    """
    arrays, floats = _flavours(params)
    n = x.shape[0]
    if floats is None or n > MAX_MEMBERS_FLOAT_ROWS:
        ut = np.minimum(np.maximum(u.T, arrays.u_lo_rows), arrays.u_hi_rows)  # clip_command, as rows
        rows = None
        if air is not None:
            rate = air.wind_rate_ned_m_s2
            rows = (air.wind_ned_m_s.T, air.turbulence_pqr_rad_s.T, None if rate is None else rate.T)
        return _derivatives(arrays, x.T.copy(), ut, env, rho, rows).T.copy()
    # Few members: member by member on Python floats.
    if x.dtype != np.float64 or u.dtype != np.float64:
        x, u = x.astype(float), u.astype(float)
    if u.shape[0] != n:
        u = np.broadcast_to(u, (n, u.shape[1]))  # a (1, 4) command for all members
    rhos = None if rho is None else np.broadcast_to(rho, (n,)).tolist()
    members = None
    if air is not None:
        rate = air.wind_rate_ned_m_s2
        rates = [None] * n if rate is None else rate.tolist()
        members = list(zip(air.wind_ned_m_s.tolist(), air.turbulence_pqr_rad_s.tolist(), rates, strict=True))
    return np.array(derivatives_floats(floats, x.tolist(), u.tolist(), env, rhos, members))


def rk4_step(
    x: np.ndarray,
    u: np.ndarray,
    dt_s: float,
    params: AircraftParams,
    env: Environment,
    air: AirSample | None = None,
) -> np.ndarray:
    """One classical Runge-Kutta step of length ``dt_s`` with the command (and the air) held."""
    k1 = derivatives(x, u, params, env, air=air)
    k2 = derivatives(x + 0.5 * dt_s * k1, u, params, env, air=air)
    k3 = derivatives(x + 0.5 * dt_s * k2, u, params, env, air=air)
    k4 = derivatives(x + dt_s * k3, u, params, env, air=air)
    return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def shift_air_velocity(x: np.ndarray, delta_wind_ned_m_s: np.ndarray) -> np.ndarray:
    """The state after the wind changed by ``delta_wind_ned_m_s`` (N, 3) with the motion over ground kept.

    The ground velocity is the air-relative velocity plus the wind, so a wind
    that changes by dW while the aircraft keeps its ground velocity changes its
    air-relative velocity by -dW: V_T, alpha and beta are recomputed from the
    body-axis air velocity ``[u, v, w] - R_ned->body dW`` (alpha = atan2(w, u),
    beta = atan2(v, sqrt(u^2 + w^2)), as JSBSim's FGAuxiliary). This is what
    JSBSim does when its wind changes between two steps: its state is the
    ground velocity, the air-relative one is derived after every step.
    """
    out = x.copy()
    phi, theta, psi = x[:, PHI], x[:, THETA], x[:, PSI]
    r = dcm_elements(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi))
    dn, de, dd = delta_wind_ned_m_s[:, 0], delta_wind_ned_m_s[:, 1], delta_wind_ned_m_s[:, 2]
    vt, a, b = x[:, VT], x[:, ALPHA], x[:, BETA]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    u_b = vt * ca * cb - (r[0] * dn + r[3] * de + r[6] * dd)
    v_b = vt * sb - (r[1] * dn + r[4] * de + r[7] * dd)
    w_b = vt * sa * cb - (r[2] * dn + r[5] * de + r[8] * dd)
    out[:, VT] = np.sqrt(u_b * u_b + v_b * v_b + w_b * w_b)
    out[:, ALPHA] = np.arctan2(w_b, u_b)
    out[:, BETA] = np.arctan2(v_b, np.sqrt(u_b * u_b + w_b * w_b))
    return out
