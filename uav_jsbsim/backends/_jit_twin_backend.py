"""Kernels of :meth:`~uav_jsbsim.backends.twin_backend.TwinBackend.step`: every integrator, any air.

One call of :func:`twin_step` steps every member: the new command clipped to the aircraft's
limits, the twin's derivatives (:mod:`uav_jsbsim.model._jit_twin`) with the air held over the
step, the integrator (two-step Adams-Bashforth with JSBSim's start-up, classical Runge-Kutta or
rectangular Euler, with sub-steps) and psi wrapped to (-pi, pi] as JSBSim reports it. In moving
air :func:`twin_air_change` then applies the air's change, sampled at the new state.

``plan`` (5,) float64: the step ``dt_s``, the scheme (:data:`AB2`, :data:`RK4`, :data:`EULER`), the
sub-steps, 1.0 when a new command acts at once (no input latency), and 1.0 before the first
step (AB2 then uses the present derivatives for the missing history; the kernel clears it).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip, wrap_pi
from uav_jsbsim.model._jit_twin import (
    _STILL_AIR,
    MASS,
    U_HI0,
    U_LO0,
    _body_forces_moments,
    density,
    derivatives_air_row,
    rk4_row,
    shift_air_row,
)

__all__ = [
    "AB2",
    "EULER",
    "PLAN_FIRST",
    "RK4",
    "SCHEMES",
    "make_plan",
    "twin_air_change",
    "twin_rate_derivatives",
    "twin_specific_force",
    "twin_step",
]

AB2, RK4, EULER = 0, 1, 2
#: scheme names as TwinBackend(integrator=...) takes them
SCHEMES = {"ab2": AB2, "rk4": RK4, "euler": EULER}
PLAN_DT, PLAN_SCHEME, PLAN_SUBSTEPS, PLAN_APPLY_NOW, PLAN_FIRST = range(5)


def make_plan(dt_s: float, integrator: str, substeps: int, apply_now: bool) -> np.ndarray:
    """The ``plan`` array of :func:`twin_step` (before the first step)."""
    return np.array([dt_s, SCHEMES[integrator], substeps, 1.0 if apply_now else 0.0, 1.0])


@kernel
def _clip_new_command(k: np.ndarray, commands: np.ndarray, i: int) -> None:
    """Member ``i``'s new command ``commands[1, i]`` within its limits, in place (NaN kept)."""
    for j in range(4):
        commands[1, i, j] = clip(commands[1, i, j], k[U_LO0 + j], k[U_HI0 + j])


@kernel
def _end_member(commands: np.ndarray, i: int, x_out: np.ndarray) -> None:
    """psi wrapped to (-pi, pi] (as JSBSim reports it); the new command acts from now on."""
    x_out[i, 8] = wrap_pi(x_out[i, 8])
    for j in range(4):
        commands[0, i, j] = commands[1, i, j]


@kernel
def _ab2_rows(k, env, layers, plan, x, commands, air, f_hist, x_out) -> None:
    """Two-step Adams-Bashforth ``x + dt (1.5 f - 0.5 f_prev)`` for every member (JSBSim's scheme)."""
    dt_s = plan[PLAN_DT]
    first = plan[PLAN_FIRST] != 0.0
    u_row = 1 if plan[PLAN_APPLY_NOW] != 0.0 else 0
    f = np.empty(12)
    for i in range(x.shape[0]):
        _clip_new_command(k[i], commands, i)
        derivatives_air_row(k[i], x[i], commands[u_row, i], env, layers, air[i], f)
        fh = f_hist[i]
        for j in range(12):
            f_prev = f[j] if first else fh[j]
            x_out[i, j] = x[i, j] + dt_s * (1.5 * f[j] - 0.5 * f_prev)
            fh[j] = f[j]
        _end_member(commands, i, x_out)


@kernel
def _substep_rows(k, env, layers, plan, x, commands, air, x_out) -> None:
    """Classical Runge-Kutta or rectangular Euler over the plan's sub-steps for every member."""
    rk4 = int(plan[PLAN_SCHEME]) == RK4
    substeps = int(plan[PLAN_SUBSTEPS])
    h_s = plan[PLAN_DT] / substeps
    u_row = 1 if plan[PLAN_APPLY_NOW] != 0.0 else 0
    scratch = np.empty((5, 12))
    f = np.empty(12)
    for i in range(x.shape[0]):
        _clip_new_command(k[i], commands, i)
        xi, u, out = x[i], commands[u_row, i], x_out[i]
        for j in range(12):
            out[j] = xi[j]
        for _ in range(substeps):
            if rk4:
                rk4_row(k[i], out, u, env, layers, air[i], h_s, scratch, out)
            else:
                derivatives_air_row(k[i], out, u, env, layers, air[i], f)
                for j in range(12):
                    out[j] = out[j] + h_s * f[j]
        _end_member(commands, i, x_out)


@kernel
def twin_step(k, env, layers, plan, x, commands, air, f_hist, x_out) -> None:
    """One step of N members of the twin into ``x_out`` (N, 12).

    ``k`` (N, K) constants rows, ``env``, ``layers``: see :mod:`uav_jsbsim.model._jit_twin`;
    ``x`` (N, 12) the state; ``commands`` (2, N, 4): ``[0]`` the command acting over the step,
    ``[1]`` the one just given, clipped here in place (and acting at once with the plan's flag);
    on return ``[0]`` holds the clipped new command. ``air`` (N, 9): the air rows held over the
    step; ``f_hist`` (N, 12): the last step's derivatives (AB2's history, updated).
    """
    if int(plan[PLAN_SCHEME]) == AB2:
        _ab2_rows(k, env, layers, plan, x, commands, air, f_hist, x_out)
    else:
        _substep_rows(k, env, layers, plan, x, commands, air, x_out)
    plan[PLAN_FIRST] = 0.0


@kernel
def twin_air_change(x: np.ndarray, air: np.ndarray, wind_new: np.ndarray, pqr_new: np.ndarray) -> bool:
    """The air sampled at the new state ``x`` (N, 12) replaces the air rows ``air`` (N, 9), in place.

    If any member's wind (N, 3, NED m/s) changed (a NaN counts), every member's air-relative
    velocity takes its change with the ground velocity kept
    (:func:`uav_jsbsim.model._jit_twin.shift_air_row`). Returns whether the state was shifted.
    """
    n = x.shape[0]
    changed = False
    for i in range(n):
        for j in range(3):
            if wind_new[i, j] - air[i, j] != 0.0:
                changed = True
    for i in range(n):
        if changed:
            xi = x[i]
            shift_air_row(
                xi, wind_new[i, 0] - air[i, 0], wind_new[i, 1] - air[i, 1], wind_new[i, 2] - air[i, 2], xi
            )
        for j in range(3):
            air[i, j] = wind_new[i, j]
            air[i, 3 + j] = pqr_new[i, j]
    return changed


@kernel
def twin_rate_derivatives(k, env, layers, x, u_now, air, out) -> None:
    """The twin's [p_dot, q_dot, r_dot] (N, 3) into ``out``: its derivative at ``x`` under ``u_now``.

    ``u_now`` (N, 4): the command acting over the next step (the backend's ``commands[0]``),
    ``air`` (N, 9): the air rows held over it. Read on demand (INDI), never by :func:`twin_step`.
    """
    f = np.empty(12)
    for i in range(x.shape[0]):
        derivatives_air_row(k[i], x[i], u_now[i], env, layers, air[i], f)
        for j in range(3):
            out[i, j] = f[9 + j]


@kernel
def twin_specific_force(k, env, layers, x, u_now, out) -> None:
    """The specific force (N, 3, body axes, m/s^2) at ``x`` under ``u_now`` (the command acting):
    thrust and aerodynamic force over the mass, the damping on the body rates (still air).
    Read on demand (the accelerometers), never by :func:`twin_step`."""
    for i in range(x.shape[0]):
        u, a = u_now[i], x[i, 4]
        rho = density(env[0] - x[i, 2], layers)
        thrust, fx, fy, fz, _, _, _ = _body_forces_moments(
            k[i], x[i], u[0], u[1], u[2], u[3], rho, _STILL_AIR, math.sin(a), math.cos(a)
        )
        m = k[i, MASS]
        out[i, 0], out[i, 1], out[i, 2] = (fx + thrust) / m, fy / m, fz / m
