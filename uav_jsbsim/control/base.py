"""Controller interface shared by the runner and every controller.

A controller is a small object with ``reset`` and ``step``; it holds no FDM
handle, does no I/O and sees only arrays. All controllers are vectorised over
members: states are ``(N, 12)`` (:mod:`uav_jsbsim.state`), commands ``(N, 4)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

#: Solver status codes recorded in the log (``mpc_status`` column).
STATUS_NONE = -1  # no optimisation this step (controller without MPC)
STATUS_CLOSED_FORM = 0  # unconstrained optimum was feasible: exact, no QP solved
STATUS_SOLVED = 1  # QP solved to tolerance
STATUS_FALLBACK = 2  # solver failed or infeasible: fallback command used


@dataclass
class Reference:
    """What the controller is asked to follow at this tick (one row per member).

    Attributes
    ----------
    rates_rad_s : (N, H + 1, 3) body-rate references [p, q, r] at t, t + Ts, ...,
        t + H Ts (column 0 is "now"); the future columns are the preview the MPC
        uses. H may be 0 for controllers without preview.
    attitude_rad : (N, 3) [phi, theta, beta] references, or None
    airspeed_m_s : (N,) airspeed reference for the throttle loop
    """

    airspeed_m_s: np.ndarray
    rates_rad_s: np.ndarray | None = None
    attitude_rad: np.ndarray | None = None


@dataclass
class StepInfo:
    """Per-member diagnostics of one controller step (logged every step)."""

    solve_time_s: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    #: body-rate command the inner loop tracked this step (N, 3), for the log
    rate_cmd_rad_s: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    #: (N, K) the values of the controller's :attr:`Controller.log_columns`, or None
    log_values: np.ndarray | None = None

    @classmethod
    def empty(cls, n: int) -> StepInfo:
        return cls(np.zeros(n), np.zeros(n, dtype=int), np.full(n, STATUS_NONE, dtype=int))


class Controller(ABC):
    """Template: ``reset`` once per run, then ``step`` every control tick."""

    #: Control period (s). The runner calls ``step`` every dt_s/period ticks.
    dt_s: float
    #: Columns of rate-reference preview beyond "now" that ``step`` reads (MPC only).
    preview_steps: int = 0
    #: Log columns of the controller's own (``StepInfo.log_values``); none for most kinds.
    log_columns: tuple[str, ...] = ()

    @abstractmethod
    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        """Clear integrators and warm starts; ``u_trim`` (N, 4) is the trim command."""

    @abstractmethod
    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        """Return the command (N, 4) for state ``x`` (N, 12) and reference ``ref``."""

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:  # noqa: B027 - an optional hook, not abstract
        """Compile (or load from disk) the compiled kernels :meth:`step` calls, changing no state.

        Called once before the run loop, so that the first tick does not carry a compilation
        (:mod:`uav_jsbsim.kernels`); controllers without kernels need not override it.
        """
