"""One compiled call per guidance evaluation: waypoints -> lookahead -> altitude hold -> LOS -> formation.

:meth:`uav_jsbsim.guidance.pipeline.FormationGuidance.step` chains the laws of
the guidance modules; called one by one, their argument conversions cost more
than the laws. :func:`evaluate_kernel` runs the chain in one kernel on the
mission's constants (:class:`GuidanceConstants`, built once) and the
guidance's state (:class:`GuidanceState`, read each evaluation; the waypoint
arrays are advanced in place, the rest is returned).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.guidance.formation import formation_kernel
from uav_jsbsim.guidance.formation_types import F_AIRSPEED, FormationGains, FormationInputs, FormationScene
from uav_jsbsim.guidance.los import LOSGains, LOSInputs, altitude_hold_kernel, los_kernel, velocities_ned
from uav_jsbsim.guidance.slots import TreeArrays, lookahead_target
from uav_jsbsim.guidance.waypoints import WaypointState, WaypointTable, advance_waypoints
from uav_jsbsim.kernels import kernel

__all__ = [
    "GuidanceConstants",
    "GuidanceState",
    "as_plain",
    "constants_of",
    "evaluate_entry",
    "evaluate_kernel",
    "state_of",
]


class GuidanceConstants(NamedTuple):
    """A mission's fixed guidance data, as the kernels read it."""

    waypoints: WaypointTable
    scene: FormationScene
    formation: FormationGains
    los: LOSGains
    lookahead_on: bool  # "waypoint" followers: LOS target = slot + slot_lookahead_m ahead
    slot_lookahead_m: float
    altitude_hold: bool
    slot_altitude_plan: bool  # "waypoint" followers: target altitude = the leader's target's, not its own


class GuidanceState(NamedTuple):
    """The guidance's state at an evaluation (the waypoint arrays are updated in place)."""

    waypoints: WaypointState
    prev_pos_ned_m: np.ndarray  # (N, 3) positions at the previous waypoint update
    t_prev_s: float  # its time
    integral_m_s: np.ndarray  # (N,) altitude-hold integrators
    airspeed_m_s: np.ndarray  # (N,) airspeed references (the mission's, or latched)


@kernel
def _apply_lookahead(x: np.ndarray, axis: np.ndarray, k: GuidanceConstants, targets: np.ndarray) -> None:
    """Followers' LOS targets replaced by their slot + lookahead along their leader's axis (where finite).

    With ``slot_altitude_plan`` the target's altitude is the leader's own target altitude + the slot's
    down offset (leaders first, so that a chain inherits the root's plan).
    """
    tree, slots = k.scene.tree, k.scene.slots_m
    for q in range(x.shape[0]):
        i = tree.depth_order[q]
        if not tree.follower[i]:
            continue
        j = tree.leader[i]
        psi = axis[j] if axis.shape[0] > 0 else x[j, 8]
        a, b, c = lookahead_target(x, slots, i, psi, k.formation.heading_frame, k.slot_lookahead_m, j)
        if k.slot_altitude_plan and math.isfinite(targets[j, 2]):
            c = c - x[j, 2] + targets[j, 2]  # the leader's planned altitude replaces its present one
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            targets[i, 0], targets[i, 1], targets[i, 2] = a, b, c


@kernel
def _ground(v_air: np.ndarray, wind: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground velocities (air + wind) and their courses (rad) of the members, (0,)-sized in still air."""
    n = wind.shape[0]
    v_ground = np.empty((n, 3))
    chi = np.empty(n)
    for i in range(n):
        for c in range(3):
            v_ground[i, c] = v_air[i, c] + wind[i, c]
        chi[i] = math.atan2(v_ground[i, 1], v_ground[i, 0])
    return v_ground, chi


@kernel(inline=True)  # glue between the entry and the laws: see kernels.kernel
def evaluate_kernel(
    t_s: float,
    x: np.ndarray,
    wind: np.ndarray,
    dt_alt_s: float,
    st: GuidanceState,
    k: GuidanceConstants,
    full: bool,
):
    """The laws of one evaluation; ``wind`` (N, 3) m/s, or (0, 3): still air (or heading tracking).

    Returns ``(pos, targets, integral, los buffers (vectors, scalars, valid), formation buffers
    (fout, iout, bout, rates))``; ``pos`` is the copy of the positions the waypoint update kept.
    """
    v_air = velocities_ned(x)
    pos = np.empty((x.shape[0], 3))
    for i in range(x.shape[0]):
        for c in range(3):
            pos[i, c] = x[i, c]
    targets = advance_waypoints(t_s, pos, st.prev_pos_ned_m, st.t_prev_s, k.waypoints, st.waypoints)
    ground = wind.shape[0] > 0
    v_ground, axis = _ground(v_air, wind)
    if k.lookahead_on:
        _apply_lookahead(x, axis, k, targets)
    integral, gamma_cmd = st.integral_m_s, np.empty(0)
    if k.altitude_hold:
        integral, gamma_cmd = altitude_hold_kernel(
            dt_alt_s, x[:, 2].copy(), targets[:, 2].copy(), st.integral_m_s, k.los, np.empty(0)
        )
    v_track = v_ground if ground else v_air
    los = los_kernel(LOSInputs(x, targets, v_air, v_track, gamma_cmd, st.airspeed_m_s), k.los, full)
    inputs = FormationInputs(x, v_air, v_track, ground, los[0], los[1])
    form = formation_kernel(inputs, k.scene, k.formation, k.los)
    if k.altitude_hold and k.los.k_speed_gamma_s_m > 0.0:
        # the hold's airspeed term reads V - V_ref against the final reference (slot corrections
        # included), which does not depend on the flight path: a second pass with it
        speed_err = np.empty(x.shape[0])
        for i in range(x.shape[0]):
            speed_err[i] = x[i, 3] - form[0][F_AIRSPEED, i]
        integral, gamma_cmd = altitude_hold_kernel(
            dt_alt_s, x[:, 2].copy(), targets[:, 2].copy(), st.integral_m_s, k.los, speed_err
        )
        los = los_kernel(LOSInputs(x, targets, v_air, v_track, gamma_cmd, st.airspeed_m_s), k.los, full)
        inputs = FormationInputs(x, v_air, v_track, ground, los[0], los[1])
        form = formation_kernel(inputs, k.scene, k.formation, k.los)
    return pos, targets, integral, los, form


# --- the entry from Python ---------------------------------------------------------------------------
# numba types a NamedTuple argument in Python (about 0.5 us per field: 50 us for the constants), a plain
# tuple in C; so the records cross into compiled code as plain tuples (:func:`as_plain`) and are named
# again inside (:func:`constants_of`, :func:`state_of`).


def as_plain(record: tuple) -> tuple:
    """``record`` with every nested NamedTuple turned into a plain tuple (arrays and scalars kept)."""
    return tuple(as_plain(v) if isinstance(v, tuple) else v for v in record)


@kernel
def constants_of(k: tuple) -> GuidanceConstants:
    """The :class:`GuidanceConstants` of its plain tuple (:func:`as_plain`)."""
    w, s = k[0], k[1]
    scene = FormationScene(s[0], TreeArrays(*s[1]), s[2], s[3])
    return GuidanceConstants(
        WaypointTable(*w), scene, FormationGains(*k[2]), LOSGains(*k[3]), k[4], k[5], k[6], k[7]
    )


@kernel
def state_of(st: tuple) -> GuidanceState:
    """The :class:`GuidanceState` of its plain tuple (:func:`as_plain`)."""
    return GuidanceState(WaypointState(*st[0]), st[1], st[2], st[3], st[4])


@kernel
def evaluate_entry(
    t_s: float, x: np.ndarray, wind: np.ndarray, dt_alt_s: float, st: tuple, k: tuple, full: bool
):
    """:func:`evaluate_kernel` with the records as plain tuples (the call from Python)."""
    return evaluate_kernel(t_s, x, wind, dt_alt_s, state_of(st), constants_of(k), full)
