"""The simulation loop: owns time and steps every member in lockstep.

Each tick k (t = k dt):
  1. every member's state at tick k is read (one array, ``x``), and in a
     windy mission the wind each member felt (``backend.wind_ned_m_s``);
  2. references: signals, or guidance + formation laws (multi-rate, integer
     counters), computed from the states (and winds) of tick k only;
  3. the controller maps (x, reference) to commands for all members
     (every ``control_every`` ticks; commands are held in between);
  4. the row of tick k is logged (every ``log_every`` ticks, and the last);
  5. the pre-step checks (solver failure, mission done) may end the run;
  6. the backend steps every member once with its command; the post-step
     checks (diverged, crashed) may end it, with the offending state logged.
A member's command at tick k never depends on another member's state after
tick k. Every ending -- including an exception, Ctrl-C and SIGTERM -- gives
an :class:`~uav_jsbsim.sim.termination.ExitStatus` and a reason, and the log
keeps every row flown.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from uav_jsbsim import _jit_state
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.control.base import STATUS_FALLBACK, STATUS_NONE, Controller, StepInfo
from uav_jsbsim.kernels import COMPILED
from uav_jsbsim.kernels.aside import CompileAside, start_aside
from uav_jsbsim.sensing.estimator import Sensing, TruthSensing
from uav_jsbsim.sim import _jit_csv, _jit_loop
from uav_jsbsim.sim._jit_loop import count_equal, tick_stats_rows_kernel
from uav_jsbsim.sim.logger import CsvLogger, LogSchema
from uav_jsbsim.sim.references import GuidanceReferences, ReferenceSource
from uav_jsbsim.sim.termination import Check, Ending, ExitStatus, Tick, first_ending
from uav_jsbsim.state import COMMAND_NAMES, STATE_NAMES, velocity_ned_m_s

__all__ = [
    "AIR_COLUMNS",
    "RunOptions",
    "RunOutcome",
    "Simulation",
    "Terminated",
    "Timing",
    "deferred_signals",
    "sigterm_interrupts",
]

#: The ``air`` log group of a windy mission: the wind each member felt (NED, m/s), and its speed
#: over the ground (magnitude of air-relative velocity + wind, m/s) and ground course (rad from north).
AIR_COLUMNS: tuple[str, ...] = ("wind_n_m_s", "wind_e_m_s", "wind_d_m_s", "groundspeed_m_s", "course_rad")


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an interrupt so the run ends like on Ctrl-C."""


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` (a ``KeyboardInterrupt``) inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set in the main thread (e.g. Dask worker threads)
        return

    def handler(signum, frame):
        raise Terminated(f"signal {signal.Signals(signum).name}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: the signals held by the outermost open :func:`deferred_signals` block (None: none is open)
_held: list[int] | None = None


@contextlib.contextmanager
def deferred_signals() -> Iterator[list[int]]:
    """Hold SIGINT and SIGTERM inside the block: their handler only notes them (main thread only).

    Yields the list of signals that arrived meanwhile (in order). Nothing is ever raised
    asynchronously: the simulation loop reads the list between ticks and ends the run as
    ``interrupted`` (a handler that raised could do so inside a compiled kernel's call, which
    turns the interrupt into a ``SystemError``), and outputs are never left half-written.
    A nested block shares the outer block's list (a signal held during setup still ends the run).
    """
    global _held
    if threading.current_thread() is not threading.main_thread():
        yield []  # signal handlers can only be set in the main thread (e.g. Dask worker threads)
        return
    if _held is not None:
        yield _held
        return
    arrived: list[int] = []

    def hold(signum, frame):
        arrived.append(signum)

    old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    _held = arrived
    try:
        yield arrived
    finally:
        _held = None
        for s, h in old.items():
            signal.signal(s, h)


def _interrupted(arrived: list[int], t_s: float) -> Ending:
    """The ending of a run stopped by the first signal that arrived (SIGTERM or Ctrl-C)."""
    what = "SIGTERM" if arrived and arrived[0] == signal.SIGTERM else "Ctrl-C"
    return Ending(ExitStatus.INTERRUPTED, f"{what} at t = {t_s:.3f} s")


#: Log-spaced bins of the solve-time histogram (s): percentiles to ~5 % without keeping every sample.
_SOLVE_BINS_S = np.logspace(-7, 1, 321)


def _drained(attribute: str, doc: str | None = None) -> property:
    """A :class:`TickStats` figure, read after the buffered ticks are counted."""

    def get(self: TickStats):
        self._drain()
        return getattr(self, attribute)

    return property(get, doc=doc)


#: Control ticks buffered by the compiled :class:`TickStats` before they are counted in one call.
_STATS_CHUNK_TICKS = 256


class TickStats:
    """Controller statistics counted per member and control tick (not per logged row).

    :meth:`add` only copies the tick's three rows into a buffer and counts its fallbacks; every
    :data:`_STATS_CHUNK_TICKS` ticks (and before any figure is read) one kernel call
    (:mod:`uav_jsbsim.sim._jit_loop`) counts the buffered ticks in order, so the figures are
    those of counting tick by tick.
    """

    def __init__(self) -> None:
        self.control_steps = 0
        self._status_counts = np.zeros(4, dtype=np.int64)
        self._solve_time_hist = np.zeros(len(_SOLVE_BINS_S) + 1, np.int64)
        self._iterations_sum = 0.0
        self._iterations_max = 0
        self._solve_time_sum_s = 0.0
        self._solve_time_max_s = 0.0
        #: buffered ticks (status, iterations, solve time per member) and their count
        self._buffered = 0
        self._buf: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    # The figures, current whatever is still buffered.
    status_counts = _drained(
        "_status_counts", "(4,) member-steps per status ``STATUS_NONE`` .. ``STATUS_FALLBACK``."
    )
    solve_time_hist = _drained(
        "_solve_time_hist", "Member-steps per solve-time bin (``np.searchsorted`` of the log-spaced bins, s)."
    )
    iterations_sum = _drained("_iterations_sum")
    iterations_max = _drained("_iterations_max")
    solve_time_sum_s = _drained("_solve_time_sum_s")
    solve_time_max_s = _drained("_solve_time_max_s")

    def add(self, info: StepInfo) -> int:
        """Count one control step; returns how many members fell back (``STATUS_FALLBACK``).

        The tick's three rows are copied into a buffer; every :data:`_STATS_CHUNK_TICKS` ticks (and
        before any figure is read) one kernel call counts the buffered ticks in order.
        """
        self.control_steps += 1
        status = np.asarray(info.status)
        buf = self._buf
        n = status.shape[0]
        if buf is None or buf[0].shape[1] != n or self._buffered == _STATS_CHUNK_TICKS:
            self._drain()
            if buf is None or buf[0].shape[1] != n:
                shape = (_STATS_CHUNK_TICKS, n)
                buf = self._buf = (np.empty(shape, np.int64), np.empty(shape, np.int64), np.empty(shape))
        j = self._buffered
        buf[0][j] = status  # numpy casts and checks the shapes as the counting kernel would
        buf[1][j] = info.iterations
        buf[2][j] = info.solve_time_s
        self._buffered = j + 1
        return count_equal(buf[0][j], STATUS_FALLBACK)

    def _drain(self) -> None:
        """Count the buffered ticks, in the order they came (one kernel call)."""
        k = self._buffered
        if k == 0:
            return
        self._buffered = 0
        status, iterations, times = self._buf
        acc = np.array(
            [self._iterations_sum, self._iterations_max, self._solve_time_sum_s, self._solve_time_max_s]
        )
        tick_stats_rows_kernel(
            status[:k],
            iterations[:k],
            times[:k],
            self._status_counts,
            self._solve_time_hist,
            _SOLVE_BINS_S,
            acc,
            STATUS_NONE,
            STATUS_FALLBACK,
        )
        it_sum, it_max, self._solve_time_sum_s, self._solve_time_max_s = acc.tolist()
        self._iterations_sum, self._iterations_max = it_sum, int(it_max)

    def as_dict(self) -> dict:
        from uav_jsbsim.sim.metrics import STATUS_NAMES

        counts = {STATUS_NAMES.get(i + STATUS_NONE, str(i + STATUS_NONE)): int(c)
                  for i, c in enumerate(self.status_counts) if c}  # fmt: skip
        ran = int(self.status_counts[1:].sum())
        out: dict = {"member_steps": int(self.status_counts.sum()), "status_counts": counts}
        if ran:
            cdf = np.cumsum(self.solve_time_hist) / ran

            def pct(q: float) -> float:
                i = int(np.searchsorted(cdf, q))
                return float(_SOLVE_BINS_S[min(i, len(_SOLVE_BINS_S) - 1)])

            out["solve_time_s"] = {
                "mean": self.solve_time_sum_s / ran, "max": self.solve_time_max_s,
                "p50": pct(0.50), "p95": pct(0.95), "p99": pct(0.99),
            }  # fmt: skip
            out["iterations"] = {"mean": self.iterations_sum / ran, "max": self.iterations_max}
            out["fallback_fraction"] = float(self.status_counts[STATUS_FALLBACK - STATUS_NONE]) / ran
        return out


@dataclass
class RunOutcome:
    """What :meth:`Simulation.run` returns."""

    status: ExitStatus
    reason: str
    steps: int
    wall_time_s: float
    stats: TickStats
    rows_logged: int
    traceback: str = ""
    #: wall time spent compiling or loading the kernels before the first tick (s),
    #: not in ``wall_time_s`` (:mod:`uav_jsbsim.kernels`; once per machine, then read from disk)
    kernel_warmup_s: float = 0.0


@dataclass(frozen=True)
class Timing:
    """The run's clock: the step (s), the steps of the whole duration, and the multi-rate counters."""

    dt_s: float
    n_steps: int
    #: the controller runs every ``control_every`` ticks (commands held in between)
    control_every: int = 1
    #: a row is logged every ``log_every`` ticks (and the last)
    log_every: int = 1


@dataclass(frozen=True)
class RunOptions:
    """How a run ends and what it logs besides the state.

    ``pre_checks`` run before each step on the tick just logged (solver failure, mission done);
    ``post_checks`` after each step on the new state (diverged, crashed); ``end_of_duration`` gives
    the ending when the duration runs out (completed or timed out). ``uses_mpc``,
    ``log_solve_time``: which controller columns exist. ``windy``: the backend moves the air, so
    every tick the wind each member felt is read from the backend, handed to the references and
    logged (group ``air``, :data:`AIR_COLUMNS`); False (still air): nothing is read and the
    references get None. ``sensing``: the references and the controller read the states (and
    winds) it returns each tick (sensors + estimator; the exit checks and the state columns keep
    the truth); None is the truth (:class:`~uav_jsbsim.sensing.estimator.TruthSensing`).
    """

    pre_checks: Sequence[Check] = ()
    post_checks: Sequence[Check] = ()
    end_of_duration: Callable[[], Ending] | None = None
    uses_mpc: bool = False
    log_solve_time: bool = True
    windy: bool = False
    #: between the true state and the laws (:mod:`uav_jsbsim.sensing`); None: the truth
    sensing: Sensing | None = None


def _compile_guidance(references: GuidanceReferences, x: np.ndarray, wind: np.ndarray | None) -> None:
    """The part of the warm-up compiled in a second process: the guidance laws and the path preview."""
    references.warm_up(x, wind)


class Simulation:
    """All members, stepped in lockstep at a fixed rate.

    Parameters
    ----------
    backend : the physics (its ``reset`` is called by :meth:`run`)
    controller : the control law, vectorised over members
    references : the source of references (:class:`~uav_jsbsim.sim.references.ReferenceSource`)
    x0, u0 : initial states (N, 12) and trim commands (N, 4)
    names : member names (log rows, reasons)
    timing : the step, the duration in steps and the multi-rate counters
    logger_factory : ``schema -> CsvLogger`` (the run folder's log; tests inject streams)
    options : the checks, the ending at the end of the duration, the optional log groups
    progress : a callable ``(t_s) -> None`` called about every second of simulated time, or None
    """

    def __init__(
        self,
        *,
        backend: Backend,
        controller: Controller,
        references: ReferenceSource,
        x0: np.ndarray,
        u0: np.ndarray,
        names: Sequence[str],
        timing: Timing,
        logger_factory: Callable[[LogSchema], CsvLogger],
        options: RunOptions = RunOptions(),
        progress: Callable[[float], None] | None = None,
    ) -> None:
        self.backend = backend
        self.controller = controller
        self.references = references
        self.x0 = np.array(x0, dtype=float)
        self.u0 = np.array(u0, dtype=float)
        self.names = list(names)
        self.dt_s = float(timing.dt_s)
        self.n_steps = int(timing.n_steps)
        self.logger_factory = logger_factory
        self.control_every = int(timing.control_every)
        self.log_every = int(timing.log_every)
        self.pre_checks = tuple(options.pre_checks)
        self.post_checks = tuple(options.post_checks)
        self.uses_mpc = options.uses_mpc
        self.log_solve_time = options.log_solve_time
        self.end_of_duration = options.end_of_duration or (
            lambda: Ending(ExitStatus.COMPLETED, "flew the whole duration")
        )
        self.progress = progress
        self.windy = bool(options.windy)
        self.sensing: Sensing = options.sensing if options.sensing is not None else TruthSensing()
        self.logger: CsvLogger | None = None

    # -- log schema -----------------------------------------------------------------
    def _schema(self, ref, info: StepInfo) -> LogSchema:
        s = LogSchema()
        s.add("state", STATE_NAMES)
        s.add("command", COMMAND_NAMES)
        self._rate_ref_from_info = info.rate_cmd_rad_s is not None
        if self._rate_ref_from_info or ref.rates_rad_s is not None:
            s.add("rate_ref", ["p_ref_rad_s", "q_ref_rad_s", "r_ref_rad_s"])
        s.add("airspeed_ref", ["vt_ref_m_s"])
        if self.windy:
            s.add("air", AIR_COLUMNS)
        for group, names in self.references.log_groups().items():
            if names:
                s.add(group, names)
        for group, names in self.sensing.log_groups().items():
            s.add(group, names)
        controller_columns = tuple(getattr(self.controller, "log_columns", ()))
        if controller_columns:  # a kind's own columns (INDI: the acceleration estimate, the increment)
            s.add("controller", controller_columns)
        if self.uses_mpc:
            s.add(
                "mpc",
                ["mpc_iterations", "mpc_status"] + (["mpc_solve_time_s"] if self.log_solve_time else []),
            )
        return s

    def _log(
        self, t_s: float, x: np.ndarray, u: np.ndarray, ref, info: StepInfo, wind: np.ndarray | None
    ) -> None:
        lg = self.logger
        sc = lg.schema
        n = x.shape[0]
        rows = lg.block(n)
        rows[:, 0] = t_s
        rows[:, 1] = self._member_index
        rows[:, sc.slice("state")] = x
        rows[:, sc.slice("command")] = u
        if sc.has("rate_ref"):
            rows[:, sc.slice("rate_ref")] = (
                info.rate_cmd_rad_s if self._rate_ref_from_info else ref.rates_rad_s[:, 0, :]
            )
        rows[:, sc.slice("airspeed_ref")] = ref.airspeed_m_s[:, None]
        if sc.has("attitude_ref"):
            rows[:, sc.slice("attitude_ref")] = ref.attitude_rad
        if sc.has("air"):
            c = sc.slice("air").start
            v_ground = velocity_ned_m_s(x) + wind
            rows[:, c : c + 3] = wind
            rows[:, c + 3] = np.linalg.norm(v_ground, axis=1)
            rows[:, c + 4] = np.arctan2(v_ground[:, 1], v_ground[:, 0])
        if sc.has("guidance"):
            diag = self.references.diagnostics
            keys = sc.groups["guidance"]
            cols = sc.slice("guidance")
            missing = np.full(n, np.nan)
            try:  # one assignment of the (columns, N) stack: some forty column writes cost more
                rows[:, cols] = np.array([diag.get(key, missing) for key in keys], dtype=float).T
            except ValueError:  # a value that is not an (N,) array: column by column, broadcast
                for j, key in enumerate(keys):
                    rows[:, cols.start + j] = diag.get(key, np.nan)
        for group, values in self.sensing.log_values().items():
            rows[:, sc.slice(group)] = values
        if sc.has("controller"):
            rows[:, sc.slice("controller")] = info.log_values
        if sc.has("mpc"):
            c = sc.slice("mpc").start
            rows[:, c] = info.iterations
            rows[:, c + 1] = info.status
            if self.log_solve_time:
                rows[:, c + 2] = info.solve_time_s

    def _warm_up_backend(self) -> float:
        """Compile or load the backend's kernels before its reset (which calls them); returns its wall time.

        Without it the first kernel call (and numba's own start-up) lands in ``backend.reset``,
        inside the run's wall time.
        """
        if not COMPILED:
            return 0.0
        t0 = time.perf_counter()
        backend_warm = getattr(self.backend, "warm_up", None)
        if backend_warm is not None:
            backend_warm()
        return time.perf_counter() - t0

    def _start_aside(self) -> CompileAside | None:
        """On a cold cache, compile the guidance laws in a second process while this one compiles the rest."""
        refs = self.references
        if not COMPILED or not isinstance(refs, GuidanceReferences):
            return None
        n = self.x0.shape[0]
        wind = np.zeros((n, 3)) if self.windy else None  # the type backend.wind_ned_m_s has
        shape = "-".join(("wind" if self.windy else "still", *refs.compile_shape))
        return start_aside(partial(_compile_guidance, refs, self.x0, wind), f"guidance-{shape}")

    def _warm_up(self, x: np.ndarray, aside: CompileAside | None, arrived: list[int]) -> float:
        """Compile or load the kernels the first tick calls (no state changes); returns its wall time (s).

        With ``aside`` the guidance's laws are being compiled in a second process: they are loaded from
        the cache after everything else here is compiled (or compiled here if that process failed).
        """
        if not COMPILED:
            return 0.0
        t0 = time.perf_counter()
        wind = self.backend.wind_ned_m_s if self.windy else None
        ref = getattr(self.references, "reference", None)
        controller_warm = getattr(self.controller, "warm_up", None)  # duck-typed controllers may lack it
        if ref is not None and controller_warm is not None:
            controller_warm(x, ref)
        _jit_csv.warm_up()  # the log's row formatter
        _jit_state.warm_up(x)  # the exit checks
        if self.windy:
            velocity_ned_m_s(x)  # the log's ground speed and course
        _jit_loop.warm_up(x.shape[0], len(_SOLVE_BINS_S))  # TickStats
        if aside is not None:
            aside.finish(stop=lambda: bool(arrived))
        warm = getattr(self.references, "warm_up", None)
        if warm is not None and not arrived:
            warm(x, wind)
        self.sensing.warm_up(x)  # nothing unless sensors are on
        return time.perf_counter() - t0

    # -- the loop -------------------------------------------------------------------
    def run(self) -> RunOutcome:
        """Fly from ``x0`` for ``n_steps`` (or until a check ends it); the log is closed on every ending.

        SIGINT and SIGTERM are held for the whole run (:func:`deferred_signals`): one that arrives
        ends the run as ``interrupted`` at the next tick, after that tick's row is logged.
        """
        stats = TickStats()
        wall0 = time.perf_counter()
        warmup_s = 0.0
        ending: Ending | None = None
        k, t, tb = 0, 0.0, ""
        with deferred_signals() as arrived:
            try:
                t_aside = time.perf_counter()
                aside = self._start_aside()
                warmup_s = time.perf_counter() - t_aside + self._warm_up_backend()
                x = self.backend.reset(self.x0, self.u0)
                self.sensing.reset(x)
                self.controller.reset(x.copy(), self.u0)
                warmup_s += self._warm_up(x, aside, arrived)
                ending, k, t, tb = self._fly(x, stats, arrived)
            except KeyboardInterrupt:  # raised by a component itself (the signals only set a flag)
                ending = Ending(ExitStatus.INTERRUPTED, f"Ctrl-C at t = {t:.3f} s")
            except Exception as exc:
                ending = Ending(ExitStatus.ERROR, f"{type(exc).__name__} at t = {t:.3f} s: {exc}")
                tb = traceback.format_exc()
            finally:
                ending = self._close(ending)
        wall = time.perf_counter() - wall0 - warmup_s
        return RunOutcome(
            status=ending.status,
            reason=ending.reason,
            steps=k,
            wall_time_s=wall,
            stats=stats,
            rows_logged=self.logger.rows_written if self.logger is not None else 0,
            traceback=tb,
            kernel_warmup_s=warmup_s,
        )

    def _close(self, ending: Ending | None) -> Ending | None:
        """Close the log and the backend; a failed log write is the ending unless an error already is."""
        try:
            if self.logger is not None:
                self.logger.close()
        except OSError as exc:
            if ending is None or ending.status is not ExitStatus.ERROR:
                ending = Ending(ExitStatus.ERROR, f"writing the log failed: {exc}")
        finally:
            self.backend.close()
        return ending

    def _fly(self, x: np.ndarray, stats: TickStats, arrived: list[int]) -> tuple[Ending, int, float, str]:
        """The ticks from ``x``: returns the ending, the last tick k, its time (s) and a traceback ('')."""
        n = x.shape[0]
        self._member_index = np.arange(n)
        fallback_run = np.zeros(n, dtype=np.int64)
        fallback_counting = False  # True while some member's fallback_run is not zero
        k, t = 0, 0.0
        u = self.u0.copy()
        info = StepInfo.empty(n)
        # The hot loop: bound methods and settings looked up once (a tick costs tens of
        # microseconds; each attribute look-up inside it is a measurable share).
        backend, backend_step = self.backend, self.backend.step
        update_references, controller_step = self.references.update, self.controller.step
        sense = self.sensing.update
        count_tick = stats.add
        pre_checks, post_checks = self.pre_checks, self.post_checks
        names, dt_s, n_steps = self.names, self.dt_s, self.n_steps
        control_every, log_every = self.control_every, self.log_every
        windy, progress = self.windy, self.progress
        next_progress = 1.0
        try:
            for k in range(n_steps + 1):
                t = k * dt_s
                wind = backend.wind_ned_m_s if windy else None
                x_seen, wind_seen = sense(k, x, wind)  # the truth unless sensors and a filter are on
                ref = update_references(k, t, x_seen, wind_seen)
                if k % control_every == 0:
                    u, info = controller_step(t, x_seen, ref)
                    fallbacks = count_tick(info)
                    if fallbacks or fallback_counting:  # else it stays all zeros
                        fallback_run = np.where(info.status == STATUS_FALLBACK, fallback_run + 1, 0)
                        fallback_counting = fallbacks > 0
                if self.logger is None:
                    self.logger = self.logger_factory(self._schema(ref, info))
                logged = k % log_every == 0 or k == n_steps
                if logged:
                    self._log(t, x, u, ref, info, wind)
                ending = first_ending(pre_checks, Tick(t, x, fallback_run, names))
                if ending is not None:
                    return ending, k, t, ""
                if arrived:  # a signal: end here, with this tick's row in the log
                    if not logged:
                        self._log(t, x, u, ref, info, wind)
                    return _interrupted(arrived, t), k, t, ""
                if k == n_steps:
                    return self.end_of_duration(), k, t, ""
                x = backend_step(u)
                ending = first_ending(post_checks, Tick(t + dt_s, x, fallback_run, names))
                if ending is not None:
                    t += dt_s
                    self._log(t, x, u, ref, info, backend.wind_ned_m_s if windy else None)  # what went wrong
                    return ending, k, t, ""
                if progress is not None and t >= next_progress:
                    progress(t)
                    next_progress = t + 1.0
        except KeyboardInterrupt:  # raised by a component itself (the signals only set a flag)
            return Ending(ExitStatus.INTERRUPTED, f"Ctrl-C at t = {t:.3f} s"), k, t, ""
        except Exception as exc:
            reason = f"{type(exc).__name__} at t = {t:.3f} s: {exc}"
            return Ending(ExitStatus.ERROR, reason), k, t, traceback.format_exc()
        raise AssertionError("unreachable: the last tick returns")  # pragma: no cover
