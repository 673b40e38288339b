"""Waypoint sequencing: which point each member's LOS law steers to, and when a waypoint counts as reached.

The manager is the stateful half of waypoint guidance (the LOS law in
:mod:`uav_jsbsim.guidance.los` is pure): the index of the active waypoint,
the leg it started on and the records of the summary (reach times, miss
distances). Its state is explicit: :meth:`WaypointManager.reset` clears it
and :meth:`WaypointManager.snapshot` / :meth:`WaypointManager.restore` save
and put it back, so that a prediction (the path preview of
:meth:`uav_jsbsim.guidance.pipeline.FormationGuidance.preview_rates`) can run
the manager ahead without changing what the flight records.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple, get_args

import numpy as np
from numpy.typing import ArrayLike

from uav_jsbsim.errors import UserError
from uav_jsbsim.kernels import kernel
from uav_jsbsim.state import as_members

__all__ = [
    "SWITCH_RULES",
    "SwitchRule",
    "WaypointManager",
    "WaypointSnapshot",
    "WaypointState",
    "WaypointTable",
    "advance_waypoints",
]

SwitchRule = Literal["radius", "plane", "radius_or_plane"]
#: the valid values of :data:`SwitchRule`
SWITCH_RULES: tuple[str, ...] = get_args(SwitchRule)
#: the kernel's code of each switching rule
SWITCHING_CODES: dict[str, int] = {"radius": 0, "plane": 1, "radius_or_plane": 2}
_RADIUS, _PLANE = 0, 1


class WaypointTable(NamedTuple):
    """A manager's fixed data as the kernel reads it."""

    waypoints_ned_m: np.ndarray  # (N, W, 3) m, NED; NaN padding beyond counts
    counts: np.ndarray  # (N,) int64
    acceptance_radius_m: float
    rule: int  # SWITCHING_CODES
    lookahead_m: float


class WaypointState(NamedTuple):
    """A manager's state arrays (the kernel updates them in place)."""

    index: np.ndarray  # (N,) int64 active waypoint
    reached_time_s: np.ndarray  # (N, W)
    miss_distance_m: np.ndarray  # (N, W)
    closest_time_s: np.ndarray  # (N, W)
    leg_start: np.ndarray  # (N, 3) start of the active leg (m)
    last_dir: np.ndarray  # (N, 3) unit direction of the last leg flown


@kernel
def segment_closest(p0: tuple, p1: tuple, w: tuple) -> tuple[float, float]:
    """Closest distance (m) from the point ``w`` to the segment p0-p1, and its parameter s in [0, 1]."""
    d0, d1, d2 = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    dd = d0 * d0 + d1 * d1 + d2 * d2
    s = 0.0
    if dd > 0.0:
        s = min(max(((w[0] - p0[0]) * d0 + (w[1] - p0[1]) * d1 + (w[2] - p0[2]) * d2) / dd, 0.0), 1.0)
    e0, e1, e2 = p0[0] + s * d0 - w[0], p0[1] + s * d1 - w[1], p0[2] + s * d2 - w[2]
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), s


@kernel
def _accept_one(
    i: int, t_s: float, p0: tuple, p1: tuple, t_prev: float, tab: WaypointTable, st: WaypointState
) -> bool:
    """Records of member i's active waypoint over the segment p0-p1 flown; accept it? (then advance)."""
    k = st.index[i]
    if k >= tab.counts[i]:
        return False
    w = (tab.waypoints_ned_m[i, k, 0], tab.waypoints_ned_m[i, k, 1], tab.waypoints_ned_m[i, k, 2])
    d_min, s_min = segment_closest(p0, p1, w)
    if not (st.miss_distance_m[i, k] <= d_min):
        st.miss_distance_m[i, k] = d_min
        st.closest_time_s[i, k] = t_prev + s_min * (t_s - t_prev)
    l0, l1, l2 = w[0] - st.leg_start[i, 0], w[1] - st.leg_start[i, 1], w[2] - st.leg_start[i, 2]
    leg_len = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
    in_radius = d_min <= tab.acceptance_radius_m
    # past the plane through the waypoint normal to the leg
    passed = leg_len > 1e-9 and (p1[0] - w[0]) * l0 + (p1[1] - w[1]) * l1 + (p1[2] - w[2]) * l2 >= 0.0
    if tab.rule == _RADIUS:
        accepted = in_radius
    elif tab.rule == _PLANE:
        accepted = passed or (leg_len <= 1e-9 and in_radius)
    else:
        accepted = in_radius or passed
    if not accepted:
        return False
    st.reached_time_s[i, k] = t_s
    if leg_len > 1e-9:
        st.last_dir[i, 0], st.last_dir[i, 1], st.last_dir[i, 2] = l0 / leg_len, l1 / leg_len, l2 / leg_len
    st.leg_start[i, 0], st.leg_start[i, 1], st.leg_start[i, 2] = w
    st.index[i] = k + 1
    return True


@kernel
def _target_row(i: int, pos: np.ndarray, tab: WaypointTable, st: WaypointState, out: np.ndarray) -> None:
    """``out[i]``: the active waypoint, or the point ``lookahead_m`` ahead on the extended last leg."""
    wps = tab.waypoints_ned_m
    if st.index[i] < tab.counts[i]:
        k = st.index[i]
        out[i, 0], out[i, 1], out[i, 2] = wps[i, k, 0], wps[i, k, 1], wps[i, k, 2]
        return
    if tab.counts[i] == 0:
        out[i, 0] = out[i, 1] = out[i, 2] = math.nan
        return
    j = tab.counts[i] - 1
    u0, u1, u2 = st.last_dir[i, 0], st.last_dir[i, 1], st.last_dir[i, 2]
    if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(u2)):
        u0, u1, u2 = 1.0, 0.0, 0.0  # leg of zero length: keep north
    s = (pos[i, 0] - wps[i, j, 0]) * u0 + (pos[i, 1] - wps[i, j, 1]) * u1 + (pos[i, 2] - wps[i, j, 2]) * u2
    ahead = max(s, 0.0) + tab.lookahead_m
    out[i, 0], out[i, 1], out[i, 2] = (
        wps[i, j, 0] + u0 * ahead,
        wps[i, j, 1] + u1 * ahead,
        wps[i, j, 2] + u2 * ahead,
    )


@kernel
def advance_waypoints(
    t_s: float, pos: np.ndarray, prev: np.ndarray, t_prev: float, tab: WaypointTable, st: WaypointState
) -> np.ndarray:
    """:meth:`WaypointManager.update` on its arrays (in place): the (N, 3) targets (m, NED).

    ``pos`` and ``prev`` (N, 3) are the positions at ``t_s`` and at the previous update ``t_prev``.
    """
    n = pos.shape[0]
    for i in range(n):
        p0 = (prev[i, 0], prev[i, 1], prev[i, 2])
        p1 = (pos[i, 0], pos[i, 1], pos[i, 2])
        # several waypoints may be accepted in one update (coincident waypoints)
        for _ in range(tab.counts[i] + 1):
            if not _accept_one(i, t_s, p0, p1, t_prev, tab, st):
                break
            p0 = p1  # the next waypoint's record starts here
    targets = np.empty((n, 3))
    for i in range(n):
        _target_row(i, pos, tab, st, targets)
    return targets


@dataclass(frozen=True)
class WaypointSnapshot:
    """A copy of a :class:`WaypointManager`'s state (see :meth:`WaypointManager.snapshot`)."""

    index: np.ndarray
    reached_time_s: np.ndarray
    miss_distance_m: np.ndarray
    closest_time_s: np.ndarray
    leg_start: np.ndarray
    last_dir: np.ndarray
    prev_pos: np.ndarray | None
    prev_t: float | None


#: the manager's attributes a :class:`WaypointSnapshot` copies, in its fields' order
_SNAPSHOT_ATTRS = tuple(
    "index reached_time_s miss_distance_m closest_time_s _leg_start _last_dir _prev_pos _prev_t".split()
)
#: the records of the summary, in its order
_RECORDS = ("reached_time_s", "miss_distance_m", "closest_time_s")


def _copied(value):
    """A copy of an array (None and floats are immutable: as they are)."""
    return value.copy() if isinstance(value, np.ndarray) else value


class WaypointManager:
    """Per-member waypoint sequencing with reach times and miss distances.

    Members may have different numbers of waypoints; they are stored as an
    ``(N, W, 3)`` array padded with NaN plus :attr:`counts`.

    Switching (``switching``):

    * ``"radius"``: the waypoint is reached when the member comes within
      ``acceptance_radius_m`` of it (checked on the straight segment flown since
      the previous update, so a fast pass between two ticks counts);
    * ``"plane"``: reached when the member crosses the plane through the
      waypoint normal to the leg (leg = previous waypoint, or the position at
      the first update, to this waypoint);
    * ``"radius_or_plane"`` (default): either. The plane test makes sure a
      member that cannot turn tightly enough to hit the sphere (30 m radius vs a
      ~90 m turn radius at 35 deg bank) does not circle the waypoint forever.

    The default acceptance radius, 30 m, is about 1.2 s of flight at 25 m/s and
    a third of the minimum turn radius: small enough to mean "flew over it",
    large enough to be hit by LOS pursuit without overshoot loops.

    After the last waypoint the target is a point ``lookahead_m`` ahead on the
    extension of the last leg (measured from the member's projection on that
    line), i.e. the member keeps flying along the last leg, converging onto it.
    Members without waypoints get NaN targets (``los_command``: "no target").

    Records (for the JSON summary):

    * :attr:`reached_time_s` (N, W): time of the update that accepted the
      waypoint (NaN if never reached);
    * :attr:`miss_distance_m` (N, W): closest approach to the waypoint while it
      was the active one (continuous along the segments between updates; NaN if
      it never became active) and :attr:`closest_time_s` (N, W) its time.

    The state (index, records, previous position) is explicit and cleared by
    :meth:`reset`.

    Parameters
    ----------
    waypoints_ned_m : list of N arrays of shape (W_i, 3), or an (N, W, 3) array
        (NaN rows are padding), in m NED
    acceptance_radius_m : acceptance radius (m)
    switching : switching rule, see above
    lookahead_m : distance of the target ahead on the extended last leg (m)
    """

    def __init__(
        self,
        waypoints_ned_m: Sequence[ArrayLike] | np.ndarray,
        *,
        acceptance_radius_m: float = 30.0,
        switching: SwitchRule = "radius_or_plane",
        lookahead_m: float = 500.0,
    ) -> None:
        self.acceptance_radius_m = float(acceptance_radius_m)
        self.switching = switching
        self.lookahead_m = float(lookahead_m)
        if self.switching not in SWITCH_RULES:
            raise UserError(
                f"waypoint switching must be one of {', '.join(map(repr, SWITCH_RULES))}, "
                f"got {self.switching!r}"
            )
        if not self.acceptance_radius_m > 0:
            raise UserError(f"acceptance_radius_m must be > 0 m, got {self.acceptance_radius_m!r}")
        if not self.lookahead_m > 0:
            raise UserError(f"lookahead_m must be > 0 m, got {self.lookahead_m!r}")
        lists = self._as_lists(waypoints_ned_m)
        n_members = len(lists)
        width = max([len(w) for w in lists] + [1])
        wps = np.full((n_members, width, 3), np.nan)
        for i, w in enumerate(lists):
            wps[i, : len(w)] = w
        #: (N, W, 3) waypoints (m, NED), NaN padding beyond ``counts``
        self.waypoints_ned_m = wps
        #: (N,) number of waypoints of each member
        self.counts = np.array([len(w) for w in lists], dtype=np.int64)
        #: the fixed data as the kernel reads it
        self.table = WaypointTable(
            wps, self.counts, self.acceptance_radius_m, SWITCHING_CODES[self.switching], self.lookahead_m
        )
        self.reset()

    @staticmethod
    def _as_lists(waypoints: Sequence[ArrayLike] | np.ndarray) -> list[np.ndarray]:
        if isinstance(waypoints, np.ndarray) and waypoints.ndim == 3:
            raw = [w[np.all(np.isfinite(w), axis=1)] for w in waypoints]
        else:
            raw = [np.asarray(w, dtype=float).reshape(-1, 3) for w in waypoints]
        for i, w in enumerate(raw):
            if not np.all(np.isfinite(w)):
                raise UserError(f"waypoints of member {i} contain non-finite values")
        return raw

    @property
    def n_members(self) -> int:
        return self.waypoints_ned_m.shape[0]

    @property
    def finished(self) -> np.ndarray:
        """(N,) bool: all waypoints of the member reached (True for members without any)."""
        return self.index >= self.counts

    def reset(self) -> None:
        """Back to the first waypoint; clear records."""
        n, w = self.waypoints_ned_m.shape[:2]
        self.index = np.zeros(n, dtype=np.int64)
        self.reached_time_s = np.full((n, w), np.nan)
        self.miss_distance_m = np.full((n, w), np.nan)
        self.closest_time_s = np.full((n, w), np.nan)
        self._leg_start = np.full((n, 3), np.nan)
        self._last_dir = np.full((n, 3), np.nan)
        self._prev_pos: np.ndarray | None = None
        self._prev_t: float | None = None

    def snapshot(self) -> WaypointSnapshot:
        """A copy of the whole state (index, records, leg and previous position)."""
        return WaypointSnapshot(*(_copied(getattr(self, name)) for name in _SNAPSHOT_ATTRS))

    def restore(self, snap: WaypointSnapshot) -> None:
        """Put back a state saved by :meth:`snapshot` (copies: the snapshot stays reusable)."""
        for name, field in zip(_SNAPSHOT_ATTRS, dataclasses.fields(snap), strict=True):
            setattr(self, name, _copied(getattr(snap, field.name)))

    def update(self, t_s: float, pos_ned_m: ArrayLike) -> np.ndarray:
        """Advance the sequencing with the positions at time ``t_s``; return the targets (N, 3).

        Parameters
        ----------
        t_s : time (s), non-decreasing across calls
        pos_ned_m : (N, 3) member positions (m, NED)

        Returns
        -------
        (N, 3) target of each member (active waypoint, or the point ahead on
        the extended last leg once finished; NaN for members without waypoints)
        """
        pos = np.array(as_members(pos_ned_m, 3), dtype=np.float64, order="C")  # a copy: kept as prev
        if pos.shape[0] != self.n_members:
            raise ValueError(f"pos_ned_m has {pos.shape[0]} rows for {self.n_members} members")
        t = float(t_s)
        if self._prev_pos is None:
            self._leg_start = pos.copy()
            prev, t_prev = pos, t
        else:
            prev, t_prev = self._prev_pos, float(self._prev_t)
        targets = advance_waypoints(t, pos, prev, t_prev, self.table, self.state())
        self._prev_pos = pos
        self._prev_t = t
        return targets

    def state(self) -> WaypointState:
        """The state arrays themselves (not copies), as the kernels update them."""
        return WaypointState(
            self.index,
            self.reached_time_s,
            self.miss_distance_m,
            self.closest_time_s,
            self._leg_start,
            self._last_dir,
        )

    def summary(self) -> dict[str, list]:
        """JSON-serialisable per-member records (None for missing values)."""

        def clean(a: np.ndarray, i: int) -> list[float | None]:
            return [None if not np.isfinite(v) else float(v) for v in a[i, : self.counts[i]]]

        records = {n: [clean(getattr(self, n), i) for i in range(self.n_members)] for n in _RECORDS}
        return {**records, "finished": [bool(f) for f in self.finished]}
