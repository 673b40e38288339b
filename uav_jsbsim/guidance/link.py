"""The link between members: what each member knows of the others (``[comms]``).

With ``comms.model = "ideal"`` (the default) every member reads every other
member's state of the same tick, exactly: :class:`IdealLink`, the null object,
and the guidance's path is today's. With ``"radio"`` (:class:`RadioLink`)
each member broadcasts its state at ``rate_hz``; every directed link
(sender -> receiver) delivers each message after ``latency_s + jitter_s u``
(u uniform on [0, 1)), unless it is lost:

* by the loss process of ``[comms.loss]``: independent losses (``"bernoulli"``,
  probability p) or the two-state Gilbert-Elliott chain (``"gilbert_elliott"``,
  Gilbert 1960 / Elliott 1963): in the bad state every message is lost, in the
  good one none; from the long-run loss fraction p and the mean burst length b
  the chain's transition probabilities are P(bad -> good) = 1/b and
  P(good -> bad) = p / ((1 - p) b), so that the stationary bad fraction is p;
* beyond ``range_m`` (the distance between the two states at sending);
* in a scheduled outage ``[[comms.outages]]``: a message whose flight
  [sent, arrival] overlaps the outage window [start_s, start_s + duration_s)
  of a link it touches is lost (nothing is received during the window).

The receiver keeps the newest message (by time stamp) from each sender and
extrapolates it to the present (:mod:`~uav_jsbsim.guidance.dead_reckoning`: constant
speed, climb and turn rate); the age of the information goes to the laws (the
separation margin, the fallback on a silent leader). Each link's randomness
is its own stream seeded from the mission seed and the link's two indices.

The link takes whatever (N, 12) states the references are given as what each
member broadcasts (the truth, or an estimate when a mission flies on one).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from uav_jsbsim.guidance.dead_reckoning import dead_reckon
from uav_jsbsim.validate import at_defaults, within
from uav_jsbsim.validate import require as _require

if TYPE_CHECKING:
    from uav_jsbsim.mission import Mission

__all__ = [
    "CommsSection",
    "IdealLink",
    "LinkOverride",
    "LinkSettings",
    "LinkStats",
    "LossSection",
    "OutageSpec",
    "RadioLink",
    "dead_reckon",
    "make_link",
]

#: Stream tag of the links' seeds (distinct from the air's member seeds).
_LINK_STREAM = 0x4C494E4B  # "LINK"
#: Messages per block of a link's random draws (its stream gives the same numbers in blocks or one by one).
_DRAW_BLOCK = 256
#: The keys of ``[comms]`` a ``[[comms.links]]`` entry can override.
_LINK_FIELDS = ("rate_hz", "latency_s", "jitter_s", "loss", "range_m")
#: The numbers of ``[comms]`` that are always set (each refused unless a finite number).
_NUMBERS = ("rate_hz", "latency_s", "jitter_s", "timeout_s", "fallback_slot_scale", "age_margin_m_s")
#: Bounds of the settings (refused beyond them).
MAX_RATE_HZ = 1000.0
MAX_LATENCY_S = 10.0
MAX_LOSS = 0.95
MAX_BURST = 10_000.0
MAX_RANGE_M = 1_000_000.0
MAX_TIMEOUT_S = 600.0


def _finite(name: str, value: float) -> None:
    _require(isinstance(value, int | float) and not isinstance(value, bool), f"{name} must be a number")
    _require(math.isfinite(value), f"{name} must be finite, got {value!r}")


@dataclass(frozen=True)
class LossSection:
    """``[comms.loss]``: which messages are lost.

    ``model``: ``"none"``, ``"bernoulli"`` (each message lost with ``probability``)
    or ``"gilbert_elliott"`` (losses in bursts of mean length ``mean_burst``
    messages, long-run loss fraction ``probability``).
    """

    model: Literal["none", "bernoulli", "gilbert_elliott"] = "none"
    #: long-run fraction of messages lost, [0, 0.95]
    probability: float = 0.0
    #: mean number of consecutive losses (gilbert_elliott only), >= 1
    mean_burst: float | None = None

    def __post_init__(self) -> None:
        _finite("loss.probability", self.probability)
        tail = " (a link that loses everything is an outage: use [[comms.outages]])"
        within("loss.probability", self.probability, 0, MAX_LOSS, tail=tail)
        if self.model == "none":
            _require(
                self.probability == 0.0 and self.mean_burst is None,
                "loss.probability and mean_burst apply to loss.model = 'bernoulli' or "
                "'gilbert_elliott'; with 'none' nothing is lost: remove them or pick a loss model",
            )
            return
        # probability 0 is allowed (nothing lost): a sweep may start from the intact link
        if self.model == "bernoulli":
            _require(
                self.mean_burst is None,
                "loss.mean_burst applies to model = 'gilbert_elliott' (Bernoulli losses come in "
                "bursts of mean length 1 / (1 - probability)): remove it or use 'gilbert_elliott'",
            )
            return
        _require(self.mean_burst is not None, "loss.model = 'gilbert_elliott' needs loss.mean_burst")
        _finite("loss.mean_burst", self.mean_burst)
        lowest = max(1.0, self.probability / (1.0 - self.probability))
        unit = f"messages for probability {self.probability:g} (a burst is at least one message, and "
        unit += "P(good -> bad) = p / ((1 - p) b) must stay <= 1)"
        within("loss.mean_burst", self.mean_burst, lowest, MAX_BURST, unit)

    @property
    def p_good_to_bad(self) -> float:
        """Gilbert-Elliott P(good -> bad) per message (0 without bursts)."""
        if self.model != "gilbert_elliott":
            return 0.0
        return self.probability / ((1.0 - self.probability) * self.mean_burst)

    @property
    def p_bad_to_good(self) -> float:
        """Gilbert-Elliott P(bad -> good) per message = 1 / mean_burst."""
        return 1.0 / self.mean_burst if self.model == "gilbert_elliott" else 1.0


@dataclass(frozen=True)
class OutageSpec:
    """``[[comms.outages]]``: a scheduled total outage of some links.

    ``members``: the links to or from these members' indices are cut; empty (the default): every link.
    """

    start_s: float
    duration_s: float
    members: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        # the loader prefixes the entry ("comms.outages[1].start_s ...")
        _finite("start_s", self.start_s)
        _finite("duration_s", self.duration_s)
        _require(self.start_s >= 0.0, f"start_s must be >= 0 s, got {self.start_s!r}")
        _require(
            0.0 < self.duration_s <= 1e6, f"duration_s must be within (0, 1e6] s, got {self.duration_s!r}"
        )
        _require(
            all(m >= 0 for m in self.members), f"members must be member indices >= 0, got {self.members}"
        )
        _require(len(set(self.members)) == len(self.members), f"members lists a member twice: {self.members}")

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def cuts(self, sender: int, receiver: int) -> bool:
        """This outage cuts the link sender -> receiver."""
        return not self.members or sender in self.members or receiver in self.members


@dataclass(frozen=True)
class LinkOverride:
    """``[[comms.links]]``: one directed link's own settings; each absent key keeps the mission's ``[comms]``.

    ``sender`` and ``receiver`` are member names (``members[i].name``, or ``uav<i+1>`` without one).
    """

    sender: str
    receiver: str
    #: this link's broadcasts per second (Hz), (0, 1000]
    rate_hz: float | None = None
    #: fixed part of this link's delivery delay (s), [0, 10]
    latency_s: float | None = None
    #: random part of this link's delay (s), [0, 10]
    jitter_s: float | None = None
    #: this link's loss process (a whole ``[comms.loss]`` table)
    loss: LossSection | None = None
    #: this link's range limit (m), (0, 1e6]
    range_m: float | None = None

    def __post_init__(self) -> None:
        # the loader prefixes the entry ("comms.links[1].latency_s ...")
        _require(
            self.sender != self.receiver,
            f"sender and receiver are both {self.sender!r}: a member does not send to itself; "
            "name two different members",
        )
        for name, lo, hi, open_lo in (
            ("rate_hz", 0.0, MAX_RATE_HZ, True),
            ("latency_s", 0.0, MAX_LATENCY_S, False),
            ("jitter_s", 0.0, MAX_LATENCY_S, False),
            ("range_m", 0.0, MAX_RANGE_M, True),
        ):
            v = getattr(self, name)
            if v is not None:
                _finite(name, v)
                within(name, v, lo, hi, open_low=open_lo, tail=" (or absent: the mission's [comms] value)")

    @property
    def key(self) -> tuple[str, str]:
        return self.sender, self.receiver


@dataclass(frozen=True)
class LinkSettings:
    """The settings one directed link flies with: the mission's ``[comms]`` with its own overrides."""

    rate_hz: float
    latency_s: float
    jitter_s: float
    loss: LossSection
    range_m: float | None

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def worst_age_s(self) -> float:
        """Age an intact link's newest message can reach: latency + jitter + one broadcast period."""
        return self.latency_s + self.jitter_s + self.period_s


@dataclass(frozen=True)
class CommsSection:
    """``[comms]``: the link between members (the default ``"ideal"``: every state, exact and instant).

    The other keys apply to ``model = "radio"`` only (refused with ``"ideal"``).
    """

    model: Literal["ideal", "radio"] = "ideal"
    #: broadcasts per second of each member (Hz), (0, 1000] and at most one per simulation tick
    rate_hz: float = 10.0
    #: fixed part of the delivery delay (s), [0, 10]
    latency_s: float = 0.1
    #: random part of the delay: + jitter_s * u, u uniform on [0, 1) (s), [0, 10]
    jitter_s: float = 0.0
    loss: LossSection = field(default_factory=LossSection)
    #: largest distance (m) between sender and receiver at which a message gets through; None: no limit
    range_m: float | None = None
    outages: tuple[OutageSpec, ...] = ()
    #: per directed link, its own rate, latency, jitter, loss or range (``[[comms.links]]``)
    links: tuple[LinkOverride, ...] = ()
    #: age (s) of the leader's newest message beyond which a follower falls back
    timeout_s: float = 1.0
    #: the fallback: "widen" keeps the slot on the dead-reckoned leader, offset scaled by
    #: fallback_slot_scale; "waypoints" drops the slot and flies the member's own waypoints
    fallback: Literal["widen", "waypoints"] = "widen"
    #: obstacles during the fallback: "leader" (it keeps the mission's assignment, e.g. the leader's
    #: "rigid" plan for its slot), "own" (the follower avoids them itself, obstacle_avoiders = "all"
    #: for it) or "formation" (itself, but to its root leader's side, as obstacle_avoiders = "formation")
    fallback_avoidance: Literal["own", "formation", "leader"] = "leader"
    #: how a follower predicts its silent leader in the fallback: "laws" (the leader flown from its
    #: last message by the mission's own guidance laws, its plan for the obstacles included, on the
    #: kinematic model of the path preview) or "dead_reckoning" (the last message at constant speed
    #: and turn rate)
    fallback_prediction: Literal["laws", "dead_reckoning"] = "laws"
    #: factor on the slot offset in the "widen" fallback, [1, 5]
    fallback_slot_scale: float = 1.5
    #: growth of the repulsion distance d0 with the age of the neighbours' information (m per s), [0, 100]
    age_margin_m_s: float = 5.0

    def __post_init__(self) -> None:
        if self.model == "ideal":
            at_defaults(
                self,
                "model",
                "comms.{name} applies to comms.model = 'radio'; the 'ideal' link delivers every state "
                "exactly and instantly: set comms.model = 'radio' or remove comms.{name}",
            )
            return
        for name in _NUMBERS:
            _finite(f"comms.{name}", getattr(self, name))
        within("comms.rate_hz", self.rate_hz, 0, MAX_RATE_HZ, "Hz", open_low=True)
        for name in ("latency_s", "jitter_s"):
            within(f"comms.{name}", getattr(self, name), 0, MAX_LATENCY_S, "s")
        if self.range_m is not None:
            _finite("comms.range_m", self.range_m)
            within("comms.range_m", self.range_m, 0, MAX_RANGE_M, "m (or absent: no limit)", open_low=True)
        within("comms.timeout_s", self.timeout_s, 0, MAX_TIMEOUT_S, "s", open_low=True)
        # An intact link's newest message is up to latency + jitter + one broadcast period old.
        worst = self.settings(None).worst_age_s
        _require(
            self.timeout_s > worst,
            f"comms.timeout_s = {self.timeout_s:g} s cannot tell a silent leader from an intact link: "
            f"an intact link's newest message is up to latency_s + jitter_s + 1/rate_hz = {worst:g} s old; "
            "raise comms.timeout_s above that",
        )
        self._check_links()
        _require(
            self.fallback_prediction == "dead_reckoning" or self.fallback_avoidance == "leader",
            f"comms.fallback_avoidance = {self.fallback_avoidance!r} cannot go with "
            "comms.fallback_prediction = 'laws': the follower predicts its leader by the mission's laws, "
            "obstacle assignment included, so it keeps that assignment; "
            "set comms.fallback_avoidance = 'leader', or comms.fallback_prediction = 'dead_reckoning' "
            "to avoid on its own",
        )
        within("comms.fallback_slot_scale", self.fallback_slot_scale, 1, 5)
        within("comms.age_margin_m_s", self.age_margin_m_s, 0, 100, "m/s")

    def _check_links(self) -> None:
        seen: dict[tuple[str, str], int] = {}
        for k, o in enumerate(self.links):
            _require(
                o.key not in seen,
                f"comms.links[{k}] is the link {o.sender!r} -> {o.receiver!r} again (also comms.links"
                f"[{seen.get(o.key)}]): give each directed link one entry",
            )
            seen[o.key] = k
            worst = self.settings(o).worst_age_s
            _require(
                self.timeout_s > worst,
                f"comms.links[{k}] ({o.sender!r} -> {o.receiver!r}): its newest message can be "
                f"latency_s + jitter_s + 1/rate_hz = {worst:g} s old on an intact link, beyond "
                f"comms.timeout_s = {self.timeout_s:g} s: raise comms.timeout_s or lower the link's delay",
            )

    def settings(self, override: LinkOverride | None) -> LinkSettings:
        """One link's settings: the mission's, with ``override``'s present keys (None: the mission's)."""
        own = {} if override is None else override.__dict__
        pick = {f: own.get(f) if own.get(f) is not None else getattr(self, f) for f in _LINK_FIELDS}
        return LinkSettings(**pick)

    @property
    def ideal(self) -> bool:
        return self.model == "ideal"

    def check_mission(self, mission: Mission) -> None:
        """The parts that need the rest of the mission (members, time step, duration)."""
        if self.ideal:
            return
        n = mission.n_members
        _require(
            mission.reference.kind == "waypoints" and n >= 2,
            "comms.model = 'radio' links the members' formation laws: it needs reference.kind = "
            f"'waypoints' and at least two members (got {mission.reference.kind!r}, {n} member(s))",
        )
        _require(
            self.rate_hz * mission.sim.dt_s <= 1.0 + 1e-9,
            f"comms.rate_hz = {self.rate_hz:g} Hz is faster than one broadcast per simulation tick "
            f"(sim.dt_s = {mission.sim.dt_s:g} s): at most {1.0 / mission.sim.dt_s:g} Hz",
        )
        names = mission.member_names()
        for k, o in enumerate(self.links):
            for end in ("sender", "receiver"):
                _require(
                    getattr(o, end) in names,
                    f"comms.links[{k}].{end} = {getattr(o, end)!r} is not a member; the members are "
                    f"{', '.join(repr(x) for x in names)}",
                )
            _require(
                o.rate_hz is None or o.rate_hz * mission.sim.dt_s <= 1.0 + 1e-9,
                f"comms.links[{k}].rate_hz = {o.rate_hz} Hz is faster than one broadcast per simulation "
                f"tick (sim.dt_s = {mission.sim.dt_s:g} s): at most {1.0 / mission.sim.dt_s:g} Hz",
            )
        for k, o in enumerate(self.outages):
            _require(
                all(m < n for m in o.members),
                f"comms.outages[{k}].members = {list(o.members)} names a member beyond 0..{n - 1}",
            )
            _require(
                o.start_s < mission.sim.duration_s,
                f"comms.outages[{k}].start_s = {o.start_s:g} s is after the end of the run "
                f"(sim.duration_s = {mission.sim.duration_s:g} s)",
            )


# --- the links -------------------------------------------------------------------------------------------


@dataclass
class LinkStats:
    """One directed link's record (sender -> receiver)."""

    sent: int = 0
    delivered: int = 0
    lost: int = 0  # by the loss process
    out_of_range: int = 0
    in_outage: int = 0
    latencies_s: list[float] = field(default_factory=list)
    arrivals_s: list[float] = field(default_factory=list)
    #: per message sent, lost by the loss process (for the burst lengths)
    loss_sequence: list[bool] = field(default_factory=list)

    @property
    def dropped(self) -> int:
        return self.lost + self.out_of_range + self.in_outage

    def loss_bursts(self) -> list[int]:
        """Lengths of the runs of consecutive messages lost by the loss process."""
        return [len(list(run)) for lost, run in itertools.groupby(self.loss_sequence) if lost]

    def summary(self, t_end_s: float) -> dict:
        lat = np.asarray(self.latencies_s)
        gaps = np.diff([0.0, *sorted(self.arrivals_s), t_end_s])
        bursts = self.loss_bursts()
        return {
            "sent": self.sent,
            "delivered": self.delivered,
            "dropped": self.dropped,
            "dropped_loss": self.lost,
            "dropped_range": self.out_of_range,
            "dropped_outage": self.in_outage,
            "loss_fraction": self.lost / self.sent if self.sent else None,
            "mean_loss_burst": float(np.mean(bursts)) if bursts else None,
            "mean_latency_s": float(lat.mean()) if lat.size else None,
            "p95_latency_s": float(np.percentile(lat, 95)) if lat.size else None,
            "longest_gap_s": float(gaps.max()) if gaps.size else None,
        }


class IdealLink:
    """The null link: every member knows every state of the same tick, exactly (age 0)."""

    ideal = True

    def __init__(self, n_members: int) -> None:
        self.n_members = n_members

    def send(self, t_s: float, x: np.ndarray) -> None:
        """Nothing to do: the states are read directly."""

    def receive(self, t_s: float) -> None:
        """Nothing to do."""

    def views(self, t_s: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, N, 12) what each member knows (every row the truth) and (N, N) ages (zeros)."""
        n = self.n_members
        return np.broadcast_to(x, (n, *x.shape)).copy(), np.zeros((n, n))

    def summary(self, t_end_s: float) -> dict:
        return {}


class RadioLink:
    """Broadcasts at a rate, over directed links with delay, loss, range and outages (see the module).

    Parameters
    ----------
    comms : the ``[comms]`` section (``model = "radio"``)
    n_members : number of members N
    seed : the mission seed (each link's stream: the seed, a tag, the sender and the receiver)
    names : the members' names, which ``comms.links`` refer to (default ``uav1`` ... ``uavN``)
    """

    ideal = False

    def __init__(
        self, comms: CommsSection, n_members: int, seed: int, names: Sequence[str] | None = None
    ) -> None:
        self.comms = comms
        self.n_members = n = n_members
        self.links = [(s, r) for s in range(n) for r in range(n) if s != r]
        index = {name: i for i, name in enumerate(names or [f"uav{i + 1}" for i in range(n)])}
        own = {(index[o.sender], index[o.receiver]): o for o in comms.links}
        #: each directed link's settings: the mission's, or its [[comms.links]] entry's
        self.settings = {link: comms.settings(own.get(link)) for link in self.links}
        self._n_link_sent = dict.fromkeys(self.links, 0)
        self._next_due_s = 0.0  # the earliest next broadcast of any link
        self._rng = {
            link: np.random.default_rng(np.random.SeedSequence([seed, _LINK_STREAM, link[0], link[1]]))
            for link in self.links
        }
        #: each link's block of draws not yet used, and the next row
        self._block = dict.fromkeys(self.links, (np.empty((0, 2)), 0))
        self._bad = dict.fromkeys(self.links, False)  # Gilbert-Elliott chain state
        self._outages = {link: [o for o in comms.outages if o.cuts(*link)] for link in self.links}
        self.stats = {link: LinkStats() for link in self.links}
        self._in_flight: list[tuple[float, float, int, int, np.ndarray]] = []  # arrival, stamp, s, r, state
        #: newest message received by member r from member s: state rows and time stamps
        self.latest = np.zeros((n, n, 12))
        self.stamp_s = np.full((n, n), np.nan)
        self._started = False
        self._t_last_s = 0.0

    def send(self, t_s: float, x: np.ndarray) -> None:
        """Broadcast on every link whose broadcast is due (call every simulation tick)."""
        if not self._started:
            # before the first message arrives each member knows the others' start (the pre-flight plan)
            self.latest[:] = x[None, :, :]
            self.stamp_s[:] = t_s
            self._started = True
        if t_s < self._next_due_s - 1e-9:
            return
        due = math.inf
        x = np.array(x, dtype=np.float64)  # one copy of this tick's states: its rows are the messages
        for s, r in self.links:
            c, k = self.settings[(s, r)], self._n_link_sent[(s, r)]
            if t_s < k * c.period_s - 1e-9:
                due = min(due, k * c.period_s)
                continue
            self._n_link_sent[(s, r)] = k + 1
            due = min(due, (k + 1) * c.period_s)
            self._send_one(t_s, x, (s, r), c)
        self._next_due_s = due

    def _send_one(self, t_s: float, x: np.ndarray, link: tuple[int, int], c: LinkSettings) -> None:
        """One message on one link: its loss draw, delay, range and outages."""
        s, r = link
        st = self.stats[link]
        u_loss, u_delay = self._draw(link)  # both drawn for every message: the streams stay aligned
        lost = self._step_loss(link, u_loss, c.loss)
        st.sent += 1
        st.loss_sequence.append(lost)
        arrival = t_s + c.latency_s + c.jitter_s * u_delay
        if lost:
            st.lost += 1
        elif c.range_m is not None and math.dist(x[s, 0:3], x[r, 0:3]) > c.range_m:
            st.out_of_range += 1
        elif any(t_s < o.end_s and arrival >= o.start_s for o in self._outages[link]):
            st.in_outage += 1
        else:
            self._in_flight.append((arrival, t_s, s, r, x[s]))

    def _draw(self, link: tuple[int, int]) -> tuple[float, float]:
        """The link's next two uniform draws (its stream read in blocks: the same numbers, fewer calls)."""
        block, k = self._block[link]
        if k >= block.shape[0]:
            block, k = self._rng[link].random((_DRAW_BLOCK, 2)), 0
        self._block[link] = (block, k + 1)
        return block[k, 0], block[k, 1]

    def _step_loss(self, link: tuple[int, int], u: float, loss: LossSection) -> bool:
        if loss.model == "none":
            return False
        if loss.model == "bernoulli":
            return bool(u < loss.probability)
        # Gilbert-Elliott: the chain moves, then the state decides (bad: lost)
        bad = self._bad[link]
        bad = bool(u >= loss.p_bad_to_good) if bad else bool(u < loss.p_good_to_bad)
        self._bad[link] = bad
        return bad

    def receive(self, t_s: float) -> None:
        """Deliver every message that has arrived by ``t_s``; each receiver keeps the newest per sender."""
        self._t_last_s = t_s
        keep = []
        for item in self._in_flight:
            arrival, stamp, s, r, state = item
            if arrival > t_s + 1e-12:
                keep.append(item)
                continue
            st = self.stats[(s, r)]
            st.delivered += 1
            st.latencies_s.append(arrival - stamp)
            st.arrivals_s.append(arrival)
            if not stamp <= self.stamp_s[r, s]:  # newer than what the receiver holds
                self.latest[r, s] = state
                self.stamp_s[r, s] = stamp
        self._in_flight = keep

    def ages(self, t_s: float) -> np.ndarray:
        """(N, N) age (s) of what member i holds of member j (0 on the diagonal)."""
        age = t_s - self.stamp_s
        np.fill_diagonal(age, 0.0)
        return age

    def views(self, t_s: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, N, 12): row i is what member i knows (its own state, the others dead-reckoned); (N, N) ages."""
        n = self.n_members
        age = self.ages(t_s)
        views = dead_reckon(self.latest.reshape(n * n, 12), age.reshape(n * n)).reshape(n, n, 12)
        for i in range(n):
            views[i, i] = x[i]
        return views, age

    def summary(self, t_end_s: float | None = None) -> dict:
        """Per link ``"s->r"``: sent, delivered, dropped (and why), latency mean and p95, longest gap."""
        t_end = self._t_last_s if t_end_s is None else t_end_s
        return {f"{s}->{r}": self.stats[(s, r)].summary(t_end) for s, r in self.links}


def make_link(mission: Mission) -> IdealLink | RadioLink:
    """The mission's link: the null object for ``comms.model = "ideal"``."""
    if mission.comms.ideal:
        return IdealLink(mission.n_members)
    return RadioLink(mission.comms, mission.n_members, mission.seed, mission.member_names())
