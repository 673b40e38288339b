"""How a run ends: an :class:`ExitStatus` and a reason, from small checks.

Each check is a function of the tick just flown (:class:`Tick`) that returns
an :class:`Ending` or ``None``; the loop chains them with ``or`` after every
step (after RotorPy's ``simulate()``). The composition root binds their
parameters (the crash floor, the solver-failure limit, the linger time).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from uav_jsbsim._jit_state import any_nonzero, first_crashed, first_diverged, states_sane
from uav_jsbsim.state import Z

__all__ = [
    "DurationEnd",
    "Ending",
    "ExitStatus",
    "StateChecks",
    "Tick",
    "crashed",
    "diverged",
    "first_ending",
    "mission_done",
    "solver_failure",
]


class ExitStatus(StrEnum):
    """How a run ended (``summary.json``'s ``status``)."""

    COMPLETED = "completed"  # flew the whole duration, or passed every waypoint
    TIMED_OUT = "timed_out"  # the duration ran out before every member passed its last waypoint
    CRASHED = "crashed"  # a member reached the terrain altitude
    DIVERGED = "diverged"  # NaN/inf state, or an absurd airspeed
    SOLVER_FAILURE = "solver_failure"  # MPC fell back for too many consecutive steps
    INTERRUPTED = "interrupted"  # Ctrl-C or SIGTERM (the log keeps what was flown)
    ERROR = "error"  # an exception; its message is in summary.json, the log is kept

    @property
    def ok(self) -> bool:
        return self is ExitStatus.COMPLETED


@dataclass(frozen=True)
class Ending:
    status: ExitStatus
    reason: str


@dataclass
class Tick:
    """What the checks see after a step: the time and state reached, and the solver record."""

    t_s: float
    x: np.ndarray
    #: consecutive fallback MPC solves per member
    fallback_run: np.ndarray
    names: Sequence[str]


#: Airspeeds outside this band mean the model has left its envelope (m/s).
AIRSPEED_SANE_M_S = (1.0, 200.0)

Check = Callable[[Tick], Ending | None]


def first_ending(checks: Sequence[Check], tick: Tick) -> Ending | None:
    """The first check that ends the run at ``tick`` (a plain loop: the generator's cost is per tick)."""
    for check in checks:
        ending = check(tick)
        if ending is not None:
            return ending
    return None


def diverged(tick: Tick) -> Ending | None:
    """A state that is not finite, or an airspeed outside :data:`AIRSPEED_SANE_M_S`."""
    lo, hi = AIRSPEED_SANE_M_S
    i = first_diverged(tick.x, lo, hi)
    if i < 0:
        return None
    return Ending(
        ExitStatus.DIVERGED,
        f"member {tick.names[i]}: state not finite or airspeed outside ({lo:g}, {hi:g}] m/s "
        f"at t = {tick.t_s:.3f} s",
    )


def crashed(tick: Tick, *, z_floor_m: float) -> Ending | None:
    """A member at or below the terrain (``z >= z_floor_m``, NED down)."""
    i = first_crashed(tick.x, Z, float(z_floor_m))
    if i < 0:
        return None
    return Ending(ExitStatus.CRASHED, f"member {tick.names[i]} reached the ground at t = {tick.t_s:.3f} s")


@dataclass(frozen=True)
class StateChecks:
    """:func:`diverged`, then :func:`crashed` at ``z_floor_m``: the checks after every step.

    The same endings and reasons as the two in a row; the usual tick (every member finite,
    sane and above the floor) costs one kernel call.
    """

    z_floor_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "z_floor_m", float(self.z_floor_m))  # one kernel signature

    def __call__(self, tick: Tick) -> Ending | None:
        if states_sane(tick.x, *AIRSPEED_SANE_M_S, Z, self.z_floor_m):
            return None
        return diverged(tick) or crashed(tick, z_floor_m=self.z_floor_m)


def solver_failure(tick: Tick, *, max_consecutive: int) -> Ending | None:
    """``max_consecutive`` fallback MPC solves in a row for one member."""
    if max_consecutive > 0 and not any_nonzero(tick.fallback_run):
        return None
    worst = int(np.argmax(tick.fallback_run))
    if tick.fallback_run[worst] < max_consecutive:
        return None
    return Ending(
        ExitStatus.SOLVER_FAILURE,
        f"member {tick.names[worst]}: {int(tick.fallback_run[worst])} consecutive failed MPC solves "
        f"at t = {tick.t_s:.3f} s",
    )


class mission_done:
    """Every member passed its last waypoint, and the run flew on ``linger_s`` after that."""

    def __init__(self, references, linger_s: float) -> None:
        self.references = references  # anything with a ``done`` property
        self.linger_s = linger_s
        self.t_done_s: float | None = None

    def __call__(self, tick: Tick) -> Ending | None:
        if self.t_done_s is None:
            if not self.references.done:
                return None
            self.t_done_s = tick.t_s
        if tick.t_s + 1e-9 < self.t_done_s + self.linger_s:
            return None
        return Ending(
            ExitStatus.COMPLETED, f"every member passed its last waypoint at t = {self.t_done_s:.2f} s"
        )


@dataclass(frozen=True)
class DurationEnd:
    """The ending when ``sim.duration_s`` runs out: completed, or timed out with waypoints left."""

    duration_s: float
    #: the guidance references (with ``done`` and ``progress()``), or None for signal references
    references: object | None = None

    def __call__(self) -> Ending:
        refs = self.references
        if refs is not None and not refs.done:
            return Ending(
                ExitStatus.TIMED_OUT,
                f"sim.duration_s = {self.duration_s:g} s ran out before every member passed its last "
                f"waypoint ({refs.progress()})",
            )
        return Ending(ExitStatus.COMPLETED, f"flew the whole {self.duration_s:g} s")
