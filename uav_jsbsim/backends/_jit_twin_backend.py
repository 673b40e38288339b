"""Compiled kernel of :meth:`~uav_jsbsim.backends.twin_backend.TwinBackend.step`: still air, AB2.

One call steps every member: the command clipped to the aircraft's limits, the twin's
derivatives (:func:`uav_jsbsim.model._jit_twin.derivatives_row`, the same formulas operation for
operation), the AB2 update ``x + dt (1.5 f - 0.5 f_prev)`` and psi wrapped to (-pi, pi] as
:func:`uav_jsbsim.angles.wrap_pi` does. ``tests/test_jit_core.py``
compares it with the numpy step, and ``scripts/compare_jit.py`` whole missions.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim._jit import kernel
from uav_jsbsim.model._jit_twin import U_HI0, U_LO0, derivatives_air_row, derivatives_row, shift_air_row

__all__ = ["TWIN_SOURCE_SHA256", "twin_ab2_air_step", "twin_ab2_step", "twin_air_shift_wrap"]

#: digest of ``uav_jsbsim/model/_jit_twin.py``, whose kernels compile in here: numba's cache watches
#: only this file, so an edit there must change this line (``tests/test_jit_core.py`` checks it)
TWIN_SOURCE_SHA256 = "bbaa831850068a8b"

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@kernel
def _wrap_pi(a: float) -> float:
    """:func:`uav_jsbsim.angles.wrap_pi` of one angle (rad)."""
    if a > -_PI and a <= _PI:
        return a
    if not math.isfinite(a):
        return math.nan
    # numba's float % is CPython's: fmod with the sign fixed to the divisor's, which is numpy's np.mod
    wrapped = _PI - (_PI - a) % _TWO_PI
    return _PI if wrapped <= -_PI else wrapped


@kernel
def twin_ab2_step(
    x: np.ndarray,
    u_active: np.ndarray,
    u_new: np.ndarray,
    apply_now: bool,
    f_prev: np.ndarray,
    first: bool,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    dt_s: float,
    x_out: np.ndarray,
    f_out: np.ndarray,
    u_clipped: np.ndarray,
) -> None:
    """One still-air AB2 step of N members of the twin.

    ``x`` (N, 12) and ``u_active`` (N, 4): the state and the command acting over the step;
    ``u_new`` (N, 4): the command just given, clipped into ``u_clipped`` (with ``apply_now``,
    no input latency, it acts over this step already); ``f_prev`` (N, 12): the last step's
    derivatives (``first``: none yet, JSBSim's start-up uses the present ones). Writes the new
    state ``x_out`` and this step's derivatives ``f_out``. ``consts``, ``env``, ``layers``: see
    :mod:`uav_jsbsim.model._jit_twin`.
    """
    for i in range(x.shape[0]):
        k = consts[i]
        for j in range(4):  # clip_command: np.minimum(np.maximum(u, lo), hi), NaN kept
            v = u_new[i, j]
            lo, hi = k[U_LO0 + j], k[U_HI0 + j]
            v = lo if v < lo else v
            u_clipped[i, j] = hi if v > hi else v
        u = u_clipped[i] if apply_now else u_active[i]
        f = f_out[i]
        derivatives_row(k, x[i], u, env, layers, f)
        fp = f if first else f_prev[i]
        for j in range(12):
            x_out[i, j] = x[i, j] + dt_s * (1.5 * f[j] - 0.5 * fp[j])
        x_out[i, 8] = _wrap_pi(x_out[i, 8])


@kernel
def twin_ab2_air_step(
    x: np.ndarray,
    u_active: np.ndarray,
    u_new: np.ndarray,
    apply_now: bool,
    f_prev: np.ndarray,
    first: bool,
    consts: np.ndarray,
    env: np.ndarray,
    layers: np.ndarray,
    dt_s: float,
    wind: np.ndarray,
    pqr: np.ndarray,
    has_rate: bool,
    wind_rate: np.ndarray,
    x_out: np.ndarray,
    f_out: np.ndarray,
    u_clipped: np.ndarray,
) -> None:
    """The first half of one AB2 step in moving air: :func:`twin_ab2_step` with the air held, no wrap.

    ``wind`` (N, 3) NED m/s, ``pqr`` (N, 3) body rad/s and (with ``has_rate``) ``wind_rate``
    (N, 3) NED m/s^2: the air each member felt at the last step (``AirSample``). Writes the
    new state before the air's change and psi's wrap (:func:`twin_air_shift_wrap`, after the
    air source has been sampled at it), ``f_out`` and ``u_clipped`` as :func:`twin_ab2_step`.
    """
    for i in range(x.shape[0]):
        k = consts[i]
        for j in range(4):  # clip_command: np.minimum(np.maximum(u, lo), hi), NaN kept
            v = u_new[i, j]
            lo, hi = k[U_LO0 + j], k[U_HI0 + j]
            v = lo if v < lo else v
            u_clipped[i, j] = hi if v > hi else v
        u = u_clipped[i] if apply_now else u_active[i]
        f = f_out[i]
        derivatives_air_row(k, x[i], u, env, layers, wind[i], pqr[i], has_rate, wind_rate[i], f)
        fp = f if first else f_prev[i]
        for j in range(12):
            x_out[i, j] = x[i, j] + dt_s * (1.5 * f[j] - 0.5 * fp[j])


@kernel
def twin_air_shift_wrap(x: np.ndarray, wind_new: np.ndarray, wind_old: np.ndarray) -> bool:
    """The end of a step in moving air, in place on ``x`` (N, 12): the wind's change, then psi's wrap.

    As :meth:`TwinBackend.step`: if any member's wind (N, 3, NED m/s) changed (``delta.any()``:
    a NaN counts), every member's air-relative velocity takes its change
    (:func:`uav_jsbsim.model._jit_twin.shift_air_row`); then psi is wrapped to (-pi, pi].
    Returns whether the state was shifted.
    """
    n = x.shape[0]
    changed = False
    for i in range(n):
        for j in range(3):
            if wind_new[i, j] - wind_old[i, j] != 0.0:
                changed = True
    if changed:
        for i in range(n):
            xi = x[i]
            shift_air_row(
                xi, wind_new[i, 0] - wind_old[i, 0], wind_new[i, 1] - wind_old[i, 1],
                wind_new[i, 2] - wind_old[i, 2], xi,
            )  # fmt: skip
    for i in range(n):
        x[i, 8] = _wrap_pi(x[i, 8])
    return changed
