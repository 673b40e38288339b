"""Where runs fly: a local process pool, or a Dask cluster (local or at an address).

Both map :class:`~uav_jsbsim.campaign.worker.Job` to
:class:`~uav_jsbsim.campaign.worker.Outcome` and hand each outcome to a
callback as soon as it arrives, and both survive a worker process that dies
in the middle of a run (killed, out of memory, a crash in native code):

* **local pool** (:class:`LocalPool`, a :class:`concurrent.futures.ProcessPoolExecutor`):
  a dead worker breaks the whole pool, and every run in flight fails with it.
  The pool is rebuilt and those runs are flown again *one at a time*, so the
  run that kills its worker is told apart from the runs that happened to be
  in flight beside it; a run whose worker dies ``max_worker_deaths`` times
  while it flies alone is recorded as ``error``. At most ``workers`` runs are
  in flight, so a break costs at most that many partial runs.
* **Dask** (:class:`DaskExecutor`): the scheduler re-runs the tasks of a lost
  worker on another one by itself; a task on which more than
  ``distributed.scheduler.allowed-failures`` (default 3) workers died ends
  with ``KilledWorker`` and is recorded as ``error``.

An outcome is reported exactly once per run. Ctrl-C (``KeyboardInterrupt``)
stops the workers, drops the runs in flight and re-raises; the runs already
reported are kept by the caller.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import uuid
from abc import ABC, abstractmethod
from collections import Counter, deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from uav_jsbsim.campaign.worker import Job, Outcome, ignore_sigint, run_job
from uav_jsbsim.errors import UserError

EXECUTORS = ("local", "dask")
#: Deaths of a worker flying the same run alone before the run is recorded as ``error`` (Dask's default).
MAX_WORKER_DEATHS = 3


#: Thread-count variables of the BLAS/OpenMP libraries, set to 1 for local worker processes.
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ExecutorError(UserError):
    """An executor that cannot start (Dask missing, scheduler unreachable, bad worker count)."""


def _error_outcome(job: Job, message: str) -> Outcome:
    return Outcome(job.run, "error", message, {}, 0.0, "")


class RunExecutor(ABC):
    """Maps jobs to outcomes; use as a context manager (starts and stops the workers)."""

    #: how many worker processes died while flying (counted by the executor)
    worker_deaths: int = 0
    #: how many runs were flown again because a worker died
    resubmitted: int = 0

    def __enter__(self) -> RunExecutor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:  # noqa: B027 - optional hook
        """Start the workers (optional: :meth:`run` starts them if needed)."""

    @abstractmethod
    def run(self, jobs: Sequence[Job], on_outcome: Callable[[Outcome], None]) -> None:
        """Fly every job; call ``on_outcome`` once per job, as each finishes."""

    @abstractmethod
    def close(self) -> None:
        """Stop the workers."""

    @abstractmethod
    def describe(self) -> str:
        """One line: where the runs fly."""


def check_workers(workers: int) -> int:
    """A worker count within [1, 4 x cores] (more only queue up for the same cores)."""
    cores = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 4 * cores:
        raise ExecutorError(
            f"--workers must be a whole number within [1, {4 * cores}] (4 x {cores} cores), got {workers}"
        )
    return workers


class LocalPool(RunExecutor):
    """Worker processes on this machine (``forkserver`` start: workers never inherit the parent's threads)."""

    def __init__(self, workers: int, *, max_worker_deaths: int = MAX_WORKER_DEATHS) -> None:
        self.workers = check_workers(workers)
        self.max_worker_deaths = max_worker_deaths
        self._pool: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers > 1 else ''}"

    def _new_pool(self) -> ProcessPoolExecutor:
        # One BLAS thread per worker process, as Dask's nanny does for its workers: the processes are
        # the parallelism, and BLAS threads on top only compete for the same cores. Set (unless the user
        # set them) before the fork server starts, since numpy reads them when it is first imported.
        for var in _ONE_THREAD:
            os.environ.setdefault(var, "1")
        if "forkserver" in mp.get_all_start_methods():
            ctx = mp.get_context("forkserver")
            # The fork server imports these once; each worker forks from it warm.
            ctx.set_forkserver_preload(["uav_jsbsim.campaign.worker", "uav_jsbsim.campaign.batch"])
        else:  # pragma: no cover - platforms without fork (Windows)
            ctx = mp.get_context("spawn")
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=ignore_sigint)

    def start(self) -> None:
        if self._pool is None:
            self._pool = self._new_pool()

    def _kill_workers(self) -> None:
        """Stop the pool now, running work included (shutdown() alone waits for running calls)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # ProcessPoolExecutor has no public way to stop a running call; its worker processes are
        # in the private _processes dict (stable since Python 3.2).
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            with contextlib.suppress(Exception):
                p.kill()
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _submit(self, job: Job) -> Future:
        for _ in range(3):
            self.start()
            try:
                return self._pool.submit(run_job, job)
            except BrokenProcessPool:  # a worker died while idle
                self.worker_deaths += 1
                self._kill_workers()
        raise ExecutorError("the local process pool keeps breaking before any run starts")  # pragma: no cover

    def run(self, jobs: Sequence[Job], on_outcome: Callable[[Outcome], None]) -> None:
        pending = deque(jobs)
        suspects: deque[Job] = deque()  # flown alone after a break
        deaths: Counter[int] = Counter()
        inflight: dict[Future, tuple[Job, bool]] = {}
        try:
            while pending or suspects or inflight:
                if suspects:
                    if not inflight:
                        job = suspects.popleft()
                        inflight[self._submit(job)] = (job, True)
                else:
                    while pending and len(inflight) < self.workers:
                        job = pending.popleft()
                        inflight[self._submit(job)] = (job, False)
                done, _ = wait(list(inflight), timeout=1.0, return_when=FIRST_COMPLETED)
                if not done:
                    continue
                lost = self._collect(done, inflight, on_outcome)
                if not lost:
                    continue
                # The pool is broken: every other call in flight fails with it (its manager
                # thread sets them at once). Keep what did finish, fly the rest again.
                rest, _ = wait(list(inflight), timeout=60.0)
                lost += self._collect(rest, inflight, on_outcome)
                for fut, (job, alone) in list(inflight.items()):  # pragma: no cover - manager thread stuck
                    lost.append((job, alone))
                    del inflight[fut]
                self.worker_deaths += 1
                self._kill_workers()
                for job, alone in lost:
                    if alone:
                        deaths[job.run] += 1
                        if deaths[job.run] >= self.max_worker_deaths:
                            msg = (
                                f"the worker process died {deaths[job.run]} times while flying this run "
                                "alone (killed, out of memory, or a crash in native code)"
                            )
                            on_outcome(_error_outcome(job, msg))
                            continue
                        suspects.appendleft(job)
                    else:
                        suspects.append(job)
                    self.resubmitted += 1
        except BaseException:
            self._kill_workers()
            raise

    @staticmethod
    def _collect(done, inflight, on_outcome) -> list[tuple[Job, bool]]:
        lost = []
        for fut in sorted(done, key=lambda f: inflight[f][0].run):
            job, alone = inflight.pop(fut)
            try:
                out = fut.result()
            except BrokenProcessPool:
                lost.append((job, alone))
            except Exception as exc:  # e.g. an outcome that could not be pickled
                on_outcome(_error_outcome(job, f"{type(exc).__name__}: {exc}"))
            else:
                on_outcome(out)
        return lost


class DaskExecutor(RunExecutor):
    """A Dask ``distributed`` cluster: a new :class:`LocalCluster`, or an existing scheduler at an address.

    A LocalCluster gets ``workers`` single-threaded worker processes (the runs
    are CPU-bound Python, so one thread per process). Workers need the same
    ``uav_jsbsim`` installed; they build their own FDMs and send back one row.
    """

    def __init__(
        self, workers: int | None = None, scheduler: str | None = None, *, connect_timeout_s: float = 10.0
    ) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ExecutorError(
                "--executor dask needs the 'distributed' package: pip install 'uav-jsbsim[dask]'"
            ) from None
        if scheduler is not None and workers is not None:
            raise ExecutorError(
                "--workers sizes a new local Dask cluster; with --scheduler the cluster has its own workers"
            )
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s
        self.workers = check_workers(workers if workers is not None else (os.cpu_count() or 1))
        self.client = None
        self.cluster = None
        self._prefix = f"uav-campaign-{uuid.uuid4().hex[:8]}"
        self._dashboard = False

    def start(self) -> None:
        if self.client is not None:
            return
        from distributed import Client, LocalCluster

        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=f"{self.connect_timeout_s}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ExecutorError(
                    f"--scheduler {self.scheduler}: cannot reach the Dask scheduler ({exc})"
                ) from None
            return
        try:
            import bokeh  # noqa: F401  (the dashboard needs it)

            self._dashboard = True
        except ImportError:
            self._dashboard = False
        self.cluster = LocalCluster(
            n_workers=self.workers, threads_per_worker=1, processes=True,
            dashboard_address=":0" if self._dashboard else None, silence_logs=logging.ERROR,
        )  # fmt: skip
        self.client = Client(self.cluster)
        from uav_jsbsim.campaign.dask_plugin import IgnoreSigint

        self.client.register_plugin(IgnoreSigint())

    def describe(self) -> str:
        self.start()
        n = len(self.client.scheduler_info().get("workers", {}))
        where = f"Dask scheduler {self.client.scheduler.address}" if self.scheduler else "Dask LocalCluster"
        link = self.client.dashboard_link if self.scheduler or self._dashboard else None
        return f"{where}, {n} worker{'s' if n != 1 else ''}" + (f"; dashboard {link}" if link else "")

    def run(self, jobs: Sequence[Job], on_outcome: Callable[[Outcome], None]) -> None:
        from distributed import as_completed

        self.start()
        by_key = {f"{self._prefix}-run{job.run:06d}": job for job in jobs}
        futures = [self.client.submit(run_job, job, key=key, pure=False) for key, job in by_key.items()]
        try:
            for fut in as_completed(futures):
                job = by_key[fut.key]
                if fut.status == "error":
                    exc = fut.exception()
                    if type(exc).__name__ == "KilledWorker":
                        msg = (
                            f"Dask lost a worker each time it flew this run ({exc}); "
                            "killed, out of memory, or a crash in native code"
                        )
                    else:
                        msg = f"{type(exc).__name__}: {exc}"
                    on_outcome(_error_outcome(job, msg))
                elif fut.status == "cancelled":  # pragma: no cover - only if someone else cancels it
                    on_outcome(_error_outcome(job, "the Dask task was cancelled"))
                else:
                    on_outcome(fut.result())
                fut.release()
        except BaseException:
            with contextlib.suppress(Exception):
                self.client.cancel(futures)
            self.close()
            raise

    def close(self) -> None:
        for name in ("client", "cluster"):  # the client first, then the cluster it talks to
            part = getattr(self, name)
            if part is not None:
                with contextlib.suppress(Exception):
                    part.close()
                setattr(self, name, None)


def make_executor(kind: str, *, workers: int | None, scheduler: str | None) -> RunExecutor:
    """An executor by name (``local`` or ``dask``), refusing options that do not go with it."""
    if kind not in EXECUTORS:
        raise ExecutorError(f"--executor {kind!r}: use one of {', '.join(EXECUTORS)}")
    if kind == "local":
        if scheduler is not None:
            raise ExecutorError("--scheduler names a Dask scheduler; add --executor dask")
        return LocalPool(workers if workers is not None else (os.cpu_count() or 1))
    return DaskExecutor(workers, scheduler)
