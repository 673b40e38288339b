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
from uav_jsbsim.model._jit_twin import U_HI0, U_LO0, derivatives_row

__all__ = ["TWIN_SOURCE_SHA256", "twin_ab2_step"]

#: digest of ``uav_jsbsim/model/_jit_twin.py``, whose kernels compile in here: numba's cache watches
#: only this file, so an edit there must change this line (``tests/test_jit_core.py`` checks it)
TWIN_SOURCE_SHA256 = "391bf7fb6a970d41"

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
