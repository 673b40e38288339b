"""Formation slot geometry: who follows whom, where each slot is, and how far a follower is from it.

A follower's slot is its leader's position plus an offset, in NED
(``frame = "ned"``, as the paper's waypoint lists) or in the leader's heading
frame [forward, right, down] rotated by the leader's yaw angle psi
(``"heading"``). Leaders are per member (:class:`LeaderTree`): member 2 may
follow member 1 which follows member 0 (a chain); each follower keeps its
slot on its *own* leader, and the top of a chain (a member without a leader)
is the formation leader, the *root*, of everyone below it.

In wind the guidance hands in each leader's ground course as its forward
axis (``axis_rad``) instead of psi, so slots, slot errors and lookahead
points stay on the ground track rather than along the crabbed nose.

Everything here is pure and vectorised over members.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim import _jit
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance._jit_slots import FRAME_CODES, lookahead_targets_kernel
from uav_jsbsim.state import POS, PSI, as_members

__all__ = [
    "SLOT_FRAMES",
    "LeaderTree",
    "SlotFrame",
    "check_slots",
    "formation_offsets_m",
    "heading_axes",
    "lookahead_targets_ned_m",
    "slot_errors_m",
    "slot_positions_ned_m",
    "slots_on_leaders_ned_m",
]

#: placeholder forward axes for the kernel when none are given (it reads psi then)
_NO_AXIS = np.zeros(0)

SlotFrame = Literal["ned", "heading"]
#: the valid values of :data:`SlotFrame`
SLOT_FRAMES: tuple[str, ...] = get_args(SlotFrame)


def heading_axes(psi_rad: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Forward and right horizontal unit vectors (NED) for yaw angles psi, each (..., 3)."""
    psi = np.asarray(psi_rad, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    fwd = np.zeros((*psi.shape, 3))  # column assignment: cheaper than np.stack for few members
    right = np.zeros((*psi.shape, 3))
    fwd[..., 0], fwd[..., 1] = c, s
    right[..., 0], right[..., 1] = -s, c
    return fwd, right


def slot_positions_ned_m(
    leader_pos_ned_m: ArrayLike,
    leader_psi_rad: ArrayLike,
    slots_m: ArrayLike,
    frame: SlotFrame = "ned",
) -> np.ndarray:
    """Commanded slot positions from the leader's position and yaw angle.

    Parameters
    ----------
    leader_pos_ned_m : (3,) or (T, 3) leader positions (m, NED)
    leader_psi_rad : scalar or (T,) leader yaw angle psi (rad)
    slots_m : (N, 3) offsets (m): NED [north, east, down] for ``frame="ned"``,
        [forward, right, down] in the leader's heading frame for ``"heading"``
    frame : offset frame

    Returns
    -------
    (N, 3) for a single leader position, (T, N, 3) for T positions
    """
    lp = np.asarray(leader_pos_ned_m, dtype=float)
    psi = np.asarray(leader_psi_rad, dtype=float)
    slots = np.asarray(slots_m, dtype=float).reshape(-1, 3)
    if frame == "ned":
        offset = np.broadcast_to(slots, psi.shape + slots.shape)
    elif frame == "heading":
        fwd, right = heading_axes(psi)
        down = np.array([0.0, 0.0, 1.0])
        offset = (
            slots[..., 0:1] * fwd[..., None, :]
            + slots[..., 1:2] * right[..., None, :]
            + slots[..., 2:3] * down
        )
    else:
        raise UserError(f"slot frame must be one of {', '.join(map(repr, SLOT_FRAMES))}, got {frame!r}")
    return lp[..., None, :] + offset


def slot_errors_m(
    pos_ned_m: np.ndarray, slot_ned_m: np.ndarray, leader_psi_rad: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slot error ``slot - p`` resolved along the leader's heading: (along, cross, down), m.

    Positive along: the slot is ahead (speed up); positive cross: the slot is to
    the right; positive down: the slot is below.
    """
    e = np.asarray(slot_ned_m, dtype=float) - np.asarray(pos_ned_m, dtype=float)
    fwd, right = heading_axes(leader_psi_rad)
    return (
        np.einsum("...i,...i->...", e, fwd),
        np.einsum("...i,...i->...", e, right),
        e[..., 2],
    )


def check_slots(slots_m: ArrayLike | None, n_members: int) -> np.ndarray | None:
    """Slot offsets as an (N, 3) float array (None stays None); the wrong shape is refused."""
    if slots_m is None:
        return None
    slots = np.asarray(slots_m, dtype=float)
    if slots.shape != (n_members, 3):
        raise UserError(f"formation slots must have shape ({n_members}, 3), got {slots.shape}")
    return slots


@dataclass(frozen=True)
class LeaderTree:
    """Who follows whom, derived once from the per-member leaders.

    Attributes
    ----------
    leader : (N,) int, index of each member's leader, -1 for none
    follower : (N,) bool, the member keeps a slot (it has a leader and a finite slot row)
    root : (N,) int, the top of the member's chain (itself for a member without a leader)
    exempt : (N,) bool, a formation leader (a root that someone follows, or the
        single leader given by index): exempt from attraction and alignment
    depth : (N,) int, number of links from the root (0 for roots)
    """

    leader: np.ndarray
    follower: np.ndarray
    root: np.ndarray
    exempt: np.ndarray
    depth: np.ndarray

    @property
    def n_members(self) -> int:
        return self.leader.shape[0]

    @functools.cached_property
    def has_followers(self) -> bool:
        """Someone keeps a slot (computed once: the tree is fixed for a mission)."""
        return bool(self.follower.any())

    @classmethod
    def none(cls, n_members: int) -> LeaderTree:
        """No leaders: everyone is their own root."""
        idx = np.arange(n_members)
        zeros = np.zeros(n_members, dtype=bool)
        return cls(np.full(n_members, -1), zeros, idx, zeros.copy(), np.zeros(n_members, dtype=int))

    @classmethod
    def from_leaders(cls, leaders: Sequence[int | None], slots_m: ArrayLike | None = None) -> LeaderTree:
        """Per-member leaders (``None``: no leader), chains allowed; cycles and self-leaders refused.

        A member keeps a slot when it has a leader and its slot row is finite
        (``slots_m`` (N, 3); None: no slots, nobody keeps one).
        """
        n = len(leaders)
        leader = np.full(n, -1)
        for i, lead in enumerate(leaders):
            if lead is None:
                continue
            if isinstance(lead, bool) or int(lead) != lead or not 0 <= int(lead) < n or int(lead) == i:
                raise UserError(f"members[{i}].leader = {lead!r} is not another member's index (0..{n - 1})")
            leader[i] = int(lead)
        for i in range(n):
            seen = {i}
            j = i
            while leader[j] >= 0:
                j = int(leader[j])
                if j in seen:
                    raise UserError(f"members[{i}].leader: the leaders form a cycle through member {j}")
                seen.add(j)
        slots = check_slots(slots_m, n)
        has_slot = np.zeros(n, dtype=bool) if slots is None else np.all(np.isfinite(slots), axis=1)
        follower = (leader >= 0) & has_slot
        # only slot-keeping links make a chain: a member without a slot is its own root
        leader = np.where(follower, leader, -1)
        root = np.arange(n)
        depth = np.zeros(n, dtype=int)
        for i in range(n):
            j = i
            while leader[j] >= 0:
                j = int(leader[j])
                depth[i] += 1
            root[i] = j
        exempt = np.zeros(n, dtype=bool)
        exempt[root[follower]] = True
        return cls(leader, follower, root, exempt, depth)

    @classmethod
    def single(cls, n_members: int, leader_index: int, slots_m: ArrayLike | None = None) -> LeaderTree:
        """One leader by index; every other member with a finite slot row follows it.

        The leader is exempt (attraction, alignment) even without followers;
        members without a slot are their own roots.
        """
        if not 0 <= leader_index < n_members:
            raise UserError(f"formation.leader_index {leader_index} is not a member (N = {n_members})")
        slots = check_slots(slots_m, n_members)
        follower = np.zeros(n_members, dtype=bool)
        if slots is not None:
            follower = np.all(np.isfinite(slots), axis=1)
        follower[leader_index] = False
        leader = np.where(follower, leader_index, -1)
        root = np.where(follower, leader_index, np.arange(n_members))
        exempt = np.zeros(n_members, dtype=bool)
        exempt[leader_index] = True
        return cls(leader, follower, root, exempt, follower.astype(int))


def lookahead_targets_ned_m(
    x: np.ndarray,
    slots_m: ArrayLike,
    tree: LeaderTree,
    frame: SlotFrame,
    lookahead_m: float,
    axis_rad: ArrayLike | None = None,
) -> np.ndarray:
    """LOS targets of the followers in the ``"waypoint"`` mode: slot + lookahead along their leader.

    Parameters
    ----------
    x : (N, 12) states
    slots_m : (N, 3) slot offsets (frame ``frame``)
    tree : who follows whom
    frame : slot frame
    lookahead_m : distance of the target ahead of the slot along the leader's heading (m)
    axis_rad : optional (N,) forward axis of each member (rad from north; the
        ground course in wind); default its yaw angle psi

    Returns
    -------
    (N, 3) targets (m, NED); NaN rows for members that keep no slot
    """
    x = as_members(x, 12)
    if _jit.ENABLED and frame in FRAME_CODES:  # the same bits, compiled
        slots = check_slots(slots_m, x.shape[0])
        out = np.empty((x.shape[0], 3))
        use_axis = axis_rad is not None
        axis = np.asarray(axis_rad, dtype=float) if use_axis else _NO_AXIS
        lookahead_targets_kernel(
            x, slots, tree.leader, tree.follower, axis, use_axis, FRAME_CODES[frame], float(lookahead_m), out
        )
        return out
    out = np.full((x.shape[0], 3), np.nan)
    if not tree.has_followers:
        return out
    slot_pos, fwd = slots_on_leaders_ned_m(x, check_slots(slots_m, x.shape[0]), tree, frame, axis_rad)
    f = tree.follower
    out[f] = slot_pos[f] + lookahead_m * fwd[f]
    return out


def slots_on_leaders_ned_m(
    x: np.ndarray, slots_m: ArrayLike, tree: LeaderTree, frame: SlotFrame, axis_rad: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) slot positions on each member's own leader (m, NED) and (N, 3) that leader's forward axis.

    ``x`` (N, 12) states, ``slots_m`` (N, 3) offsets in ``frame``, ``axis_rad``
    optional (N,) forward axes (rad from north; default the yaw angles psi).
    Rows of members that keep no slot are NaN.
    """
    slots = check_slots(slots_m, x.shape[0])
    n = x.shape[0]
    slot_pos = np.full((n, 3), np.nan)
    fwd = np.full((n, 3), np.nan)
    f = tree.follower
    lead = tree.leader[f]
    psi_l = x[lead, PSI] if axis_rad is None else np.asarray(axis_rad, dtype=float)[lead]
    f_axis, r_axis = heading_axes(psi_l)
    off = slots[f]
    if frame == "ned":
        offset = off
    elif frame == "heading":
        offset = off[:, 0:1] * f_axis + off[:, 1:2] * r_axis + off[:, 2:3] * np.array([0.0, 0.0, 1.0])
    else:
        raise UserError(f"slot frame must be one of {', '.join(map(repr, SLOT_FRAMES))}, got {frame!r}")
    slot_pos[f] = x[lead][:, POS] + offset
    fwd[f] = f_axis
    return slot_pos, fwd


def formation_offsets_m(
    slots_m: ArrayLike, tree: LeaderTree, frame: SlotFrame, root_psi_rad: ArrayLike
) -> np.ndarray:
    """Nominal position of every member's slot relative to its root (m, NED), (N, 3).

    The offsets of a chain add up along the chain; in the heading frame every
    link is rotated by the root's yaw angle (the formation's nominal shape with
    every member on the root's heading). Roots (and members that keep no slot
    and have no followers) get zeros.

    Parameters
    ----------
    slots_m : (N, 3) slot offsets
    tree : who follows whom
    frame : slot frame
    root_psi_rad : (N,) yaw angle of each member's root (rad); only used for ``"heading"``
    """
    slots = check_slots(slots_m, tree.n_members)
    n = tree.n_members
    out = np.zeros((n, 3))
    if slots is None or not tree.has_followers:
        return out
    psi = np.broadcast_to(np.asarray(root_psi_rad, dtype=float), (n,))
    if frame == "heading":
        f_axis, r_axis = heading_axes(psi)
        link = slots[:, 0:1] * f_axis + slots[:, 1:2] * r_axis + slots[:, 2:3] * np.array([0.0, 0.0, 1.0])
    else:
        link = slots.copy()
    link[~tree.follower] = 0.0
    # walk up the chains: a member's offset is its link plus its leader's offset
    for i in np.argsort(tree.depth, kind="stable"):
        if tree.follower[i]:
            out[i] = link[i] + out[tree.leader[i]]
    return out
