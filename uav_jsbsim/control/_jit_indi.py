"""The per-tick law of incremental nonlinear dynamic inversion (INDI), written once (``@kernel``).

INDI (Sieberling, Chu & Mulder 2010, eq. 12) inverts only the increment of the rate dynamics
about the measured present::

    omega_dot = omega_dot0 + G (delta - delta0)      =>      delta = delta0 + G^-1 (nu - omega_dot0)

``omega_dot0`` is the measured angular acceleration, ``delta0`` the measured surface positions,
``G`` the control effectiveness. Every moment that does not depend on the surfaces (the
aerodynamic model error, the mass, the turbulence) is inside the measurement. Two sources of
``omega_dot0`` (:data:`SOURCE_FILTERED`, :data:`SOURCE_BACKEND`):

* the rates differentiated through a second-order Butterworth low-pass (Tustin, prewarped),
  ``omega_dot0 = (omega_f,k - omega_f,k-1) / dt``, with the SAME filter on the surface positions
  (the synchronisation of Smeur, Chu & de Croon 2016, sec. III.B): the increment is taken about
  filtered surfaces of the same delay. The rates at step k were integrated with the surfaces of
  step k-2 (the backend's one-step input latency), so the surface filter takes the measurement
  of the previous tick;
* the backend's own value (an ideal reference), with the present surfaces.

``G`` comes from the onboard model at the present state (its moment columns,
:func:`~uav_jsbsim.model._jit_twin.basis_row`) or from a table identified on the flown model,
``G = qbar * B(qbar)`` (:mod:`uav_jsbsim.analysis.effectiveness`), interpolated in dynamic
pressure. The latency is predicted without a model: ``omega_pred = omega + delay * omega_dot0``.
The virtual input ``nu`` is a proportional rate loop (``indi``) or the paper's MPC on the
integrators ``omega_dot = nu`` (``indi_mpc``, :func:`indi_mpc_tick`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.control._jit_control import AirspeedLoop, MPCGains, Onboard, airspeed_pi, plan_axis, solve3
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip
from uav_jsbsim.model._jit_twin import U_HI0, U_LO0, basis_row, density

__all__ = [
    "SOURCE_BACKEND",
    "SOURCE_FILTERED",
    "IndiLoop",
    "IndiMeasured",
    "IndiOut",
    "butterworth2",
    "indi_command",
    "indi_mpc_tick",
    "indi_p_tick",
]

#: ``omega_dot0`` from the filtered derivative of the rates (the default) / from the backend
SOURCE_FILTERED, SOURCE_BACKEND = 0, 1


def butterworth2(cutoff_hz: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Second-order Butterworth low-pass, Tustin with prewarping: ``(b (3,), a (2,))``.

    ``y_k = b0 x_k + b1 x_k-1 + b2 x_k-2 - a1 y_k-1 - a2 y_k-2``; unit gain at DC
    (``sum(b) = 1 + a1 + a2``). Setup code, plain numpy.
    """
    k = math.tan(math.pi * cutoff_hz * dt_s)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    b = np.array([b0, 2.0 * b0, b0])
    a = np.array([2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm])
    return b, a


class IndiLoop(NamedTuple):
    """Settings of the INDI tick."""

    #: control period (s) and the latency prediction time (s)
    dt_s: float
    delay_s: float
    #: :data:`SOURCE_FILTERED` or :data:`SOURCE_BACKEND`
    source: int
    #: (3,) and (2,) the filter's coefficients (:func:`butterworth2`)
    b: np.ndarray
    a: np.ndarray
    #: True: ``G`` from the identified table; False: from the onboard model
    identified: bool
    #: (N, K) dynamic pressures of the table (Pa), increasing; (N, K, 3, 3) G / qbar there
    qbar_pa: np.ndarray
    g_per_qbar: np.ndarray
    #: (3,) K_omega of the proportional rate loop (1/s), ``indi`` only
    k_rate: np.ndarray


class IndiMeasured(NamedTuple):
    """What the tick reads of the plant and of its own memory."""

    #: (N, 3) the backend's angular accelerations (rad/s^2; read with :data:`SOURCE_BACKEND` only)
    omega_dot: np.ndarray
    #: (N, 3) the surfaces acting now (rad) and those of the previous tick (rad)
    surfaces: np.ndarray
    surfaces_prev: np.ndarray
    #: (N, 2, 4, 3) the filters' memory: [rates, surfaces] x [x_k-1, x_k-2, y_k-1, y_k-2] x axis
    filters: np.ndarray
    #: (N, 4) the last command, (N,) the airspeed loop's integral (m), (N, 3) the last move nu
    u_prev: np.ndarray
    air_integral: np.ndarray
    nu_prev: np.ndarray


class IndiOut(NamedTuple):
    """What an INDI tick writes (allocated by the caller)."""

    throttle: np.ndarray
    air_integral: np.ndarray
    #: (N, 2, 4, 3) the filters' new memory
    filters: np.ndarray
    #: (N, 6) what the log shows: omega_dot0 (rad/s^2) in columns 0-2, the increment
    #: ``delta - delta0`` after the limits (rad) in columns 3-5
    log: np.ndarray
    #: (N, 3) the surfaces delta0 the increment adds to (rad), the predicted rates (rad/s)
    delta0: np.ndarray
    omega_pred: np.ndarray
    #: (N, 3, 3) the effectiveness G used (rad/s^2 per rad)
    g: np.ndarray
    #: (N, 3) nu (rad/s^2), saturation; (N, 4) the command
    nu: np.ndarray
    saturated: np.ndarray
    u: np.ndarray
    #: (N, 3, n) the MPC's unconstrained plans and their rates, (N, 3) bool: a plan violates a bound
    plan_v: np.ndarray
    plan_rates: np.ndarray
    violated: np.ndarray

    @classmethod
    def empty(cls, n: int, horizon: int = 1) -> IndiOut:
        e, b = np.empty, np.bool_
        plan = (n, 3, horizon)
        z3 = (n, 3)
        return cls(
            e(n), e(n), e((n, 2, 4, 3)), e((n, 6)), e(z3), e(z3), e((n, 3, 3)),
            e(z3), e(z3, b), e((n, 4)), e(plan), e(plan), e(z3, b),
        )  # fmt: skip


@kernel
def _biquad(
    b: np.ndarray, a: np.ndarray, x: float, mem_in: np.ndarray, mem_out: np.ndarray, a_: int
) -> float:
    """One step of the Butterworth filter of axis ``a_``: ``mem_in`` (4, 3) -> ``mem_out``; the new output."""
    y = b[0] * x + b[1] * mem_in[0, a_] + b[2] * mem_in[1, a_] - a[0] * mem_in[2, a_] - a[1] * mem_in[3, a_]
    mem_out[0, a_], mem_out[1, a_] = x, mem_in[0, a_]
    mem_out[2, a_], mem_out[3, a_] = y, mem_in[2, a_]
    return y


@kernel
def _effectiveness_row(ob: Onboard, lp: IndiLoop, i: int, x: np.ndarray, throttle: float, g, w4) -> None:
    """``g`` (3, 3) of member ``i``: the onboard model's columns, or the identified table at qbar(x)."""
    rho = density(ob.env[0] - x[2], ob.layers)
    if lp.identified:
        qbar = 0.5 * rho * x[3] * x[3]
        tab = lp.qbar_pa[i]
        last = tab.shape[0] - 1
        k, w = 0, 0.0  # the interval and weight of the interpolation, held at the table's ends
        if qbar >= tab[last]:
            k, w = max(last - 1, 0), 1.0 if last > 0 else 0.0
        elif qbar > tab[0]:
            while tab[k + 1] < qbar:
                k += 1
            w = (qbar - tab[k]) / (tab[k + 1] - tab[k])
        k1 = min(k + 1, last)
        for r in range(3):
            for c in range(3):
                g[r, c] = qbar * ((1.0 - w) * lp.g_per_qbar[i, k, r, c] + w * lp.g_per_qbar[i, k1, r, c])
        return
    basis_row(ob.consts[i], x, throttle, rho, w4)
    for r in range(3):
        for c in range(3):
            g[r, c] = w4[1 + c, r] - w4[0, r]


@kernel
def _front(ob: Onboard, air: AirspeedLoop, lp: IndiLoop, x, vt_ref, m: IndiMeasured, o: IndiOut) -> None:
    """Throttle, omega_dot0 and delta0 (the filters), the predicted rates and G of every member."""
    w4 = np.empty((4, 3))
    for i in range(x.shape[0]):
        o.throttle[i], o.air_integral[i] = airspeed_pi(air, i, x[i, 3], vt_ref[i], m.air_integral[i])
        mem, new = m.filters[i], o.filters[i]
        for a in range(3):
            y_prev = mem[0, 2, a]
            y = _biquad(lp.b, lp.a, x[i, 9 + a], mem[0], new[0], a)
            ds = _biquad(lp.b, lp.a, m.surfaces_prev[i, a], mem[1], new[1], a)
            if lp.source == SOURCE_FILTERED:
                o.log[i, a] = (y - y_prev) / lp.dt_s
                o.delta0[i, a] = ds
            else:
                o.log[i, a] = m.omega_dot[i, a]
                o.delta0[i, a] = m.surfaces[i, a]
            o.omega_pred[i, a] = x[i, 9 + a] + lp.delay_s * o.log[i, a]
        _effectiveness_row(ob, lp, i, x[i], o.throttle[i], o.g[i], w4)


@kernel
def _increment(ob: Onboard, x: np.ndarray, o: IndiOut) -> None:
    """``delta = delta0 + G^-1 (nu - omega_dot0)`` clipped to the limits; a singular G holds delta0."""
    rhs, inc = np.empty(3), np.empty(3)
    for i in range(x.shape[0]):
        for a in range(3):
            rhs[a] = o.nu[i, a] - o.log[i, a]
        ok = solve3(o.g[i], rhs, inc)
        o.u[i, 3] = o.throttle[i]
        for a in range(3):
            d = o.delta0[i, a] + inc[a] if ok else o.delta0[i, a]
            o.u[i, a] = clip(d, ob.consts[i, U_LO0 + a], ob.consts[i, U_HI0 + a])
            o.saturated[i, a] = (o.u[i, a] != d) or not ok
            o.log[i, 3 + a] = o.u[i, a] - o.delta0[i, a]


@kernel
def indi_p_tick(onboard, air, loop, x, omega_ref, vt_ref, measured, out) -> None:
    """One ``indi`` tick into ``out`` (:class:`IndiOut`): ``nu = K_omega (omega_ref - omega_pred)``."""
    ob, lp, o = Onboard(*onboard), IndiLoop(*loop), IndiOut(*out)
    _front(ob, AirspeedLoop(*air), lp, x, vt_ref, IndiMeasured(*measured), o)
    for i in range(x.shape[0]):
        for a in range(3):
            o.nu[i, a] = lp.k_rate[a] * (omega_ref[i, a] - o.omega_pred[i, a])
    _increment(ob, x, o)


@kernel
def indi_mpc_tick(onboard, air, loop, mpc, x, rates, vt_ref, measured, out) -> bool:
    """One ``indi_mpc`` tick in the MPC's closed form into ``out``; False: a plan violates a bound.

    The plans are those of :func:`~uav_jsbsim.control._jit_control.plan_axis` from the predicted
    rates against the preview ``rates`` (N, H + 1, 3) (columns r_{k+1+s} .. r_{k+n+s}, the last
    held); the command is written only when no plan violates a bound (else the QP finishes the
    plans, then :func:`indi_command`).
    """
    ob, lp, gains, m, o = (
        Onboard(*onboard),
        IndiLoop(*loop),
        MPCGains(*mpc),
        IndiMeasured(*measured),
        IndiOut(*out),
    )
    _front(ob, AirspeedLoop(*air), lp, x, vt_ref, m, o)
    n, last = gains.gain.shape[1], rates.shape[1] - 1
    err = np.empty(n)
    bad = False
    for i in range(x.shape[0]):
        for a in range(3):
            w0 = o.omega_pred[i, a]
            for c in range(n):
                err[c] = rates[i, min(c + 1 + gains.ref_shift, last), a] - w0
            o.violated[i, a] = plan_axis(
                gains, a, w0, err, m.nu_prev[i, a], o.plan_v[i, a], o.plan_rates[i, a]
            )
            bad |= o.violated[i, a]
    if bad:
        return False
    for i in range(x.shape[0]):
        for a in range(3):
            o.nu[i, a] = o.plan_v[i, a, 0]
    _increment(ob, x, o)
    return True


@kernel
def indi_command(onboard, x, nu, out) -> None:
    """The increment of every member for the moves ``nu`` (N, 3) a QP finished, into ``out``."""
    o = IndiOut(*out)
    for i in range(x.shape[0]):
        for a in range(3):
            o.nu[i, a] = nu[i, a]
    _increment(Onboard(*onboard), x, o)
