"""Swarm rules between members: the log law of eq. (9), repulsion, attraction and alignment.

Every function here is pure and vectorised over members: it takes the
positions and velocities of *one* tick and returns per-member increments
(and a bool mask of the members the rule acted on). The pipeline
(:func:`uav_jsbsim.guidance.pipeline.formation_commands`) adds them up.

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
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim._fastnp import clip, norm_rows
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.state import as_members

__all__ = [
    "NearestNeighbours",
    "alignment",
    "attraction",
    "log_law",
    "nearest_neighbours",
    "pairwise_distances_m",
    "repulsion_airspeed_m_s",
    "repulsion_course_rate_rad_s",
    "side_toward",
]


def log_law(d_m: ArrayLike, d0_m: ArrayLike, gain: float, max_abs: float = math.inf) -> np.ndarray:
    """Eq. (9): ``gain * ln(d / d0)`` for ``0 < d < d0``, 0 for ``d >= d0``, clipped.

    Parameters
    ----------
    d_m : distances (m), any shape; ``d <= 0`` gives the clipped limit
    d0_m : threshold clearance d0 (m), > 0; a scalar or an array broadcasting
        against ``d_m`` (one threshold per member, say)
    gain : K (units of the output)
    max_abs : clip magnitude of the output (same units as ``gain``)

    Returns
    -------
    Array of the broadcast shape: 0 outside the threshold, sign of ``-gain``
    inside, magnitude growing as d -> 0 up to ``max_abs``. NaN distances give 0.
    """
    d = np.asarray(d_m, dtype=float)
    inside = np.isfinite(d) & (d < d0_m)
    with np.errstate(divide="ignore"):
        raw = gain * np.log(np.maximum(d, 0.0) / d0_m)
    out = np.where(inside, raw, 0.0)
    return clip(out, -max_abs, max_abs)


def pairwise_distances_m(pos_ned_m: ArrayLike) -> np.ndarray:
    """(N, N) distances between members (m); the diagonal is +inf."""
    pos = as_members(pos_ned_m, 3)
    d = norm_rows(pos[:, None, :] - pos[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d


def side_toward(v_ned: np.ndarray, rel_ned: np.ndarray) -> np.ndarray:
    """+1 if ``rel`` is to the right of ``v`` (horizontal cross product, NED z down), else -1.

    Zero cross product (dead ahead/behind) gives -1, so that ``K ln(d/d0) < 0``
    times it turns right. Shapes broadcast over leading axes (..., 3).
    """
    cz = v_ned[..., 0] * rel_ned[..., 1] - v_ned[..., 1] * rel_ned[..., 0]
    scale = np.hypot(v_ned[..., 0], v_ned[..., 1]) * np.hypot(rel_ned[..., 0], rel_ned[..., 1])
    return np.where(cz > 1e-9 * scale, 1.0, -1.0)


@dataclass(frozen=True)
class NearestNeighbours:
    """Each member's nearest other member at one tick.

    Attributes
    ----------
    distances_m : (N, N) pairwise distances (m), +inf on the diagonal
    index : (N,) index of the nearest member (-1 when N = 1)
    distance_m : (N,) distance to it (m; +inf when N = 1)
    rel_ned_m : (N, 3) its position relative to the member (m, NED; zeros when N = 1)
    """

    distances_m: np.ndarray
    index: np.ndarray
    distance_m: np.ndarray
    rel_ned_m: np.ndarray


def nearest_neighbours(pos_ned_m: np.ndarray) -> NearestNeighbours:
    """Nearest member of every member (ties: the lower index), from the (N, 3) positions (m)."""
    pos = as_members(pos_ned_m, 3)
    n = pos.shape[0]
    dist = pairwise_distances_m(pos)
    if n > 1:
        idx = np.argmin(dist, axis=1)
        return NearestNeighbours(dist, idx, dist[np.arange(n), idx], pos[idx] - pos)
    return NearestNeighbours(dist, np.full(n, -1), np.full(n, np.inf), np.zeros((n, 3)))


def repulsion_airspeed_m_s(
    nn: NearestNeighbours, v_ned_m_s: np.ndarray, d0_m: float, gain_m_s: float, max_abs_m_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (9) on the airspeed reference: slow down behind the nearest member, speed up ahead of it.

    Returns
    -------
    delta_airspeed_m_s : (N,) increments of the airspeed reference (m/s)
    active : (N,) bool, nearest member inside ``d0_m``
    """
    n = nn.index.shape[0]
    active = nn.distance_m < d0_m
    if not active.any():
        return np.zeros(n), active
    delta = log_law(nn.distance_m, d0_m, gain_m_s, max_abs_m_s)
    ahead = np.einsum("ni,ni->n", nn.rel_ned_m, v_ned_m_s)
    # exactly abeam: the lower index counts as in front (speeds up)
    sign = np.where(ahead > 0, 1.0, np.where(ahead < 0, -1.0, np.where(np.arange(n) < nn.index, -1, 1)))
    return np.where(active, sign * delta, 0.0), active


def repulsion_course_rate_rad_s(
    nn: NearestNeighbours, v_ned_m_s: np.ndarray, d0_m: float, gain_rad_s: float, max_abs_rad_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (9) on the course rate: turn away from the nearest member inside ``d0_m``.

    Returns ``(delta_course_rate_rad_s (N,), active (N,))``.
    """
    active = nn.distance_m < d0_m
    if not active.any():
        return np.zeros(nn.index.shape[0]), active
    delta = log_law(nn.distance_m, d0_m, gain_rad_s, max_abs_rad_s)
    return np.where(active, side_toward(v_ned_m_s, nn.rel_ned_m) * delta, 0.0), active


def attraction(
    nn: NearestNeighbours, chi_rad: np.ndarray, eligible: np.ndarray, d_max_m: float, gain_1_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Turn toward the nearest member when it is farther than ``d_max_m`` (horizontal only).

    ``delta = gain (bearing - chi)`` (rad/s) for the ``eligible`` members.
    Returns ``(delta_course_rate_rad_s (N,), active (N,))``.
    """
    active = eligible & (nn.distance_m > d_max_m) & np.isfinite(nn.distance_m)
    if not active.any():
        return np.zeros(chi_rad.shape[0]), active
    bearing = np.arctan2(nn.rel_ned_m[:, 1], nn.rel_ned_m[:, 0])
    return np.where(active, gain_1_s * wrap_pi(bearing - chi_rad), 0.0), active


def alignment(
    distances_m: np.ndarray, chi_rad: np.ndarray, eligible: np.ndarray, radius_m: float, gain_1_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Turn toward the circular mean course of the other members within ``radius_m``.

    ``delta = gain (mean_course - chi)`` (rad/s) for the ``eligible`` members
    that have at least one neighbour inside the radius.
    Returns ``(delta_course_rate_rad_s (N,), active (N,))``.
    """
    n = chi_rad.shape[0]
    if n < 2:
        return np.zeros(n), np.zeros(n, dtype=bool)
    near = distances_m < radius_m
    active = eligible & near.any(axis=1)
    if not active.any():
        return np.zeros(n), active
    mean_chi = np.arctan2(near @ np.sin(chi_rad), near @ np.cos(chi_rad))
    return np.where(active, gain_1_s * wrap_pi(mean_chi - chi_rad), 0.0), active
