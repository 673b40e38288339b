"""Compiled kernels of the path preview (see :mod:`uav_jsbsim._jit`): prediction model and interpolation.

The same floating-point operations, in the same order, as
:func:`uav_jsbsim.guidance.pipeline.kinematic_step` and the end of
:meth:`~uav_jsbsim.guidance.pipeline.FormationGuidance.preview_rates` (their numpy versions stay the
reference; ``tests/test_jit_core.py`` compares the two).
"""

from __future__ import annotations

import math

import numpy as np

from .. import _jit_state
from .._jit import kernel
from .._jit_state import _velocity_row

__all__ = ["DEPENDENCIES", "DEPENDENCY_SHA256", "kinematic_step_kernel", "preview_interpolate_kernel"]

#: the modules whose kernels these compile in, and their digest (numba's cache watches only this file:
#: a change there must change the digest, which tests/test_jit_evaluate.py checks)
DEPENDENCIES = (_jit_state,)
DEPENDENCY_SHA256 = "2f395196b35a0777"


@kernel
def _euler_dot(p: float, q: float, r: float, phi: float, theta: float) -> tuple:
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < 1e-6:  # the Euler singularity, as kinematic_step guards it
        ct = math.copysign(1e-6, ct)
    qr = q * sf + r * cf
    return p + qr * math.sin(theta) / ct, q * cf - r * sf, qr / ct


@kernel
def kinematic_step_kernel(x0: np.ndarray, rates: np.ndarray, dt_s: float, x1: np.ndarray) -> None:
    """:func:`~uav_jsbsim.guidance.pipeline.kinematic_step` into ``x1`` (N, 12): Heun on the Euler angles,
    trapezoidal rule on the position, body rates held at ``rates`` (N, 3)."""
    half = 0.5 * dt_s
    for i in range(x0.shape[0]):
        for j in range(12):
            x1[i, j] = x0[i, j]
        p, q, r = rates[i, 0], rates[i, 1], rates[i, 2]
        x1[i, 9], x1[i, 10], x1[i, 11] = p, q, r
        phi0, th0, psi0 = x0[i, 6], x0[i, 7], x0[i, 8]
        a1, b1, c1 = _euler_dot(p, q, r, phi0, th0)
        phi1, th1 = phi0 + dt_s * a1, th0 + dt_s * b1
        a2, b2, c2 = _euler_dot(p, q, r, phi1, th1)
        phi = phi0 + half * (a1 + a2)
        th = th0 + half * (b1 + b2)
        psi = psi0 + half * (c1 + c2)
        x1[i, 6], x1[i, 7], x1[i, 8] = phi, th, psi
        vt, a, b = x0[i, 3], x0[i, 4], x0[i, 5]
        n0, e0, d0 = _velocity_row(vt, a, b, phi0, th0, psi0)
        n1, e1, d1 = _velocity_row(vt, a, b, phi, th, psi)
        x1[i, 0] = x0[i, 0] + half * (n0 + n1)
        x1[i, 1] = x0[i, 1] + half * (e0 + e1)
        x1[i, 2] = x0[i, 2] + half * (d0 + d1)


@kernel
def preview_interpolate_kernel(
    times: np.ndarray, samples: np.ndarray, tau: np.ndarray, out: np.ndarray
) -> None:
    """The preview's linear interpolation of ``samples`` (S, N, 3) at ``times`` (S,) onto ``tau`` (H,):
    ``out`` (N, H, 3); at a switch (two samples at one time) the later one from it on."""
    s = times.shape[0]
    for j in range(tau.shape[0]):
        t = tau[j]
        # np.searchsorted(times, t, side="right"), clipped to [1, S - 1]
        hi = 0
        while hi < s and times[hi] <= t:
            hi += 1
        hi = min(max(hi, 1), s - 1)
        lo = hi - 1
        span = times[hi] - times[lo]
        if span > 0:
            w = min(max((t - times[lo]) / span, 0.0), 1.0)
        else:
            w = 1.0
        for i in range(samples.shape[1]):
            for c in range(3):
                out[i, j, c] = samples[lo, i, c] * (1.0 - w) + samples[hi, i, c] * w
