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

The per-member laws (:func:`slot_offset_ned`, :func:`slot_error`) are
kernels, shared by the formation laws and the followers' lookahead targets.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple, get_args

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.errors import UserError
from uav_jsbsim.kernels import kernel

__all__ = [
    "FRAME_CODES",
    "SLOT_FRAMES",
    "LeaderTree",
    "SlotFrame",
    "TreeArrays",
    "check_slots",
    "formation_offsets",
    "heading_axes",
    "slot_error",
    "slot_offset_ned",
    "slot_positions_ned_m",
]

SlotFrame = Literal["ned", "heading"]
#: the valid values of :data:`SlotFrame`
SLOT_FRAMES: tuple[str, ...] = get_args(SlotFrame)
#: the slot frames as the kernels' codes
FRAME_CODES: dict[str, int] = {"ned": 0, "heading": 1}


class TreeArrays(NamedTuple):
    """A :class:`LeaderTree` as the kernels read it (C-contiguous arrays)."""

    leader: np.ndarray  # (N,) int64, -1 for none
    follower: np.ndarray  # (N,) bool
    root: np.ndarray  # (N,) int64
    exempt: np.ndarray  # (N,) bool
    depth_order: np.ndarray  # (N,) int64, members by depth (roots first)


@kernel
def slot_offset_ned(
    o0: float, o1: float, o2: float, axis_rad: float, heading: bool
) -> tuple[float, float, float]:
    """A slot offset in NED (m): as given (NED frame), or [forward, right, down] rotated by the axis."""
    if not heading:
        return o0, o1, o2
    c, s = math.cos(axis_rad), math.sin(axis_rad)
    return o0 * c - o1 * s, o0 * s + o1 * c, o2


@kernel
def slot_error(e0: float, e1: float, axis_rad: float) -> tuple[float, float]:
    """Horizontal slot error ``slot - p`` (NED, m) along and across the leader's axis (m).

    Positive along: the slot is ahead (speed up); positive cross: the slot is to the right.
    """
    c, s = math.cos(axis_rad), math.sin(axis_rad)
    return e0 * c + e1 * s, -e0 * s + e1 * c


@kernel
def lookahead_target(
    x: np.ndarray, slots: np.ndarray, i: int, axis_rad: float, heading: bool, lookahead_m: float, leader: int
) -> tuple[float, float, float]:
    """Follower i's slot on its ``leader`` plus ``lookahead_m`` along the leader's axis (m, NED)."""
    d0, d1, d2 = slot_offset_ned(slots[i, 0], slots[i, 1], slots[i, 2], axis_rad, heading)
    return (
        x[leader, 0] + d0 + lookahead_m * math.cos(axis_rad),
        x[leader, 1] + d1 + lookahead_m * math.sin(axis_rad),
        x[leader, 2] + d2,
    )


@kernel
def formation_offsets(slots: np.ndarray, tree: TreeArrays, axis_rad: np.ndarray, heading: bool) -> np.ndarray:
    """(N, 3) nominal slot of every member relative to its root (m, NED); zeros for roots.

    The links add up along a chain; in the heading frame each is rotated by the
    root's forward axis (the formation's shape with every member on the root's heading).
    """
    n = slots.shape[0]
    out = np.zeros((n, 3))
    for q in range(n):  # roots first: a member's offset is its link plus its leader's offset
        i = tree.depth_order[q]
        if tree.follower[i]:
            d = slot_offset_ned(slots[i, 0], slots[i, 1], slots[i, 2], axis_rad[tree.root[i]], heading)
            for c in range(3):
                out[i, c] = d[c] + out[tree.leader[i], c]
    return out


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

    @functools.cached_property
    def arrays(self) -> TreeArrays:
        """The tree as the kernels read it (built once: the tree is fixed for a mission)."""
        return TreeArrays(
            np.ascontiguousarray(self.leader, dtype=np.int64),
            np.ascontiguousarray(self.follower, dtype=np.bool_),
            np.ascontiguousarray(self.root, dtype=np.int64),
            np.ascontiguousarray(self.exempt, dtype=np.bool_),
            np.argsort(self.depth, kind="stable").astype(np.int64),
        )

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
        lead = int(leader_index)
        tree = cls.from_leaders([None if i == lead else lead for i in range(n_members)], slots_m)
        tree.exempt[lead] = True
        return tree
