"""Swarm rules between members: the log law of eq. (9), repulsion, attraction and alignment.

Every rule is a kernel of one member's scalars (the positions and velocities
of *one* tick in, an increment out); the formation laws
(:mod:`uav_jsbsim.guidance.formation`) apply them to every member.
:func:`log_law` and :func:`side_toward` are the same laws over arrays.

The log law (eq. 9)
-------------------
``delta = K ln(d / d0)`` for ``0 < d < d0`` and 0 for ``d >= d0``. For K > 0
it is negative inside the threshold and its magnitude grows without bound as
``d -> 0``; it is clipped to ``+-max_abs`` (which is also the value at
``d <= 0``). How the (negative) delta is applied decides the direction:

* on the **airspeed reference** (``repulsion_channel = "throttle"``): the
  delta is added to the airspeed reference (m/s) of the member that has the
  neighbour *ahead* (it slows down) and subtracted for the member that has it
  behind (it speeds up); "ahead" is ``(p_j - p_i) . V_i > 0``; exactly abeam,
  the member with the lower index counts as the one in front. The paper puts
  its member-member law on the throttle; here it acts on the airspeed
  reference, which the airspeed loop turns into throttle.
* on the **course rate** (``repulsion_channel = "yaw_rate"``, and the obstacle
  laws of :mod:`uav_jsbsim.guidance.avoidance`): the delta is added with the
  sign of ``(V_i x (p_j - p_i))_z`` (NED z down: positive when the other body
  is to the right), so ``K ln(d/d0) < 0`` turns *away* from it. Dead ahead or
  dead behind (zero cross product) the member turns **right**, as in the
  rules of the air (:func:`side_toward`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import clip, wrap_pi

__all__ = [
    "alignment_rate",
    "attraction_rate",
    "log_law",
    "log_law_scalar",
    "repulsion_airspeed",
    "side_of",
    "side_toward",
]


@kernel
def log_law_scalar(d_m: float, d0_m: float, gain: float, max_abs: float) -> float:
    """Eq. (9): ``gain ln(d / d0)`` for ``d < d0``, 0 for ``d >= d0`` (and NaN), clipped to ``+-max_abs``.

    ``d <= 0`` is the limit ``d -> 0+``: ``-max_abs`` for a positive gain, 0 for a zero gain.
    """
    if not (math.isfinite(d_m) and d_m < d0_m):
        return 0.0
    if gain == 0.0:
        return 0.0
    ratio = d_m / d0_m
    if ratio <= 0.0:  # d <= 0, or a ratio that underflows: ln(0) = -inf, guarded (plain Python raises on it)
        return clip(-math.copysign(math.inf, gain), -max_abs, max_abs)
    return clip(gain * math.log(ratio), -max_abs, max_abs)


@kernel
def side_of(vx: float, vy: float, rx: float, ry: float) -> float:
    """+1 if ``r`` is to the right of the horizontal velocity ``v`` (NED z down), else -1.

    ``(V x r)_z = vx ry - vy rx > 0``: to the right. Dead ahead or behind (zero cross
    product): -1, so that ``K ln(d/d0) < 0`` times it turns right (the rules of the air).
    """
    cz = vx * ry - vy * rx
    return 1.0 if cz > 1e-9 * math.hypot(vx, vy) * math.hypot(rx, ry) else -1.0


@kernel
def repulsion_airspeed(delta_m_s: float, ahead_m2_s: float, lower_index: bool) -> float:
    """Eq. (9) on the airspeed reference: ``delta`` (< 0) slows the member with the neighbour ahead.

    ``ahead_m2_s = (p_j - p_i) . V_i``; exactly abeam, the lower index counts as in front (speeds up).
    """
    if ahead_m2_s > 0.0:
        return delta_m_s
    if ahead_m2_s < 0.0:
        return -delta_m_s
    return -delta_m_s if lower_index else delta_m_s


@kernel
def attraction_rate(rel_north_m: float, rel_east_m: float, chi_rad: float, gain_1_s: float) -> float:
    """Turn toward the nearest member: ``gain (bearing - chi)`` (rad/s), horizontal only."""
    return gain_1_s * wrap_pi(math.atan2(rel_east_m, rel_north_m) - chi_rad)


@kernel
def alignment_rate(sin_sum: float, cos_sum: float, chi_rad: float, gain_1_s: float) -> float:
    """Turn toward the neighbours' circular mean course ``atan2(sum sin, sum cos)``: ``gain (mean - chi)``."""
    return gain_1_s * wrap_pi(math.atan2(sin_sum, cos_sum) - chi_rad)


@kernel
def _log_law_kernel(d: np.ndarray, d0: np.ndarray, gain: float, max_abs: float) -> np.ndarray:
    out = np.empty(d.shape[0])
    for k in range(d.shape[0]):
        out[k] = log_law_scalar(d[k], d0[k], gain, max_abs)
    return out


@kernel
def _side_kernel(v: np.ndarray, rel: np.ndarray) -> np.ndarray:
    out = np.empty(v.shape[0])
    for k in range(v.shape[0]):
        out[k] = side_of(v[k, 0], v[k, 1], rel[k, 0], rel[k, 1])
    return out


def log_law(d_m: ArrayLike, d0_m: ArrayLike, gain: float, max_abs: float = math.inf) -> np.ndarray:
    """Eq. (9) of :func:`log_law_scalar` over arrays: ``gain ln(d / d0)`` inside ``d0``, 0 outside, clipped.

    Parameters
    ----------
    d_m : distances (m), any shape; ``d <= 0`` gives the clipped limit
    d0_m : threshold clearance d0 (m), > 0; a scalar or an array broadcasting against ``d_m``
    gain : K (units of the output)
    max_abs : clip magnitude of the output (same units as ``gain``)

    Returns
    -------
    Array of the broadcast shape: 0 outside the threshold, sign of ``-gain``
    inside, magnitude growing as d -> 0 up to ``max_abs``. NaN distances give 0.
    """
    d, d0 = np.broadcast_arrays(np.asarray(d_m, dtype=np.float64), np.asarray(d0_m, dtype=np.float64))
    flat = _log_law_kernel(
        np.ascontiguousarray(d).ravel(), np.ascontiguousarray(d0).ravel(), float(gain), float(max_abs)
    )
    return flat.reshape(d.shape)


def side_toward(v_ned: ArrayLike, rel_ned: ArrayLike) -> np.ndarray:
    """:func:`side_of` over arrays (..., 3): +1 where ``rel`` is to the right of ``v``, else -1."""
    v, rel = np.broadcast_arrays(np.asarray(v_ned, dtype=np.float64), np.asarray(rel_ned, dtype=np.float64))
    flat = _side_kernel(np.ascontiguousarray(v).reshape(-1, 3), np.ascontiguousarray(rel).reshape(-1, 3))
    return flat.reshape(v.shape[:-1])
