"""Compile one part of the kernels in a second process while this one compiles the rest.

Numba compiles one function at a time under a process-wide lock, and the
first run on a machine spends most of its start-up there (the guidance laws'
tree alone is about half of it). A second process compiling that tree into
the shared on-disk cache, while this process compiles the controller and the
log formatter, roughly halves the wait on a two-core machine; this process
then loads the part from the cache instead of compiling it.

It starts only where it can pay off and cannot hurt: kernels compiled (not
``UAV_JSBSIM_JIT=off``), at least two CPUs available, not inside a daemonic
worker (campaign pools cannot have children), and the part not yet compiled
on this machine (a stamp file in the cache folder, written when the second
process finished, for this copy of the package). Anything that goes wrong in the second process only means
this one compiles the part itself: the results never depend on it.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable
from pathlib import Path

from uav_jsbsim.kernels import CACHE_DIR, COMPILED, LOCATION_MARK

__all__ = ["CompileAside", "start_aside"]

#: how often the waiting process looks for a signal that asks it to stop (s)
_POLL_S = 0.1


def _stamp(name: str) -> Path | None:
    """The file that says ``name``'s kernels are in the cache for this copy of the package (None when
    nothing is cached): numba keeps each copy's machine code apart (:func:`.location_mark`)."""
    if CACHE_DIR is None:
        return None
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return CACHE_DIR / f"aside-{safe}-{LOCATION_MARK}.done"


def _child(task: Callable[[], object], stamp: str) -> None:
    """The second process: compile by running ``task``, then write the stamp (exit 1 on any failure)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop it
    try:
        task()
        Path(stamp).touch()
    except BaseException:  # the parent compiles the part itself
        os._exit(1)


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without affinity
        return os.cpu_count() or 1


class CompileAside:
    """A second process compiling one part of the kernels (see :func:`start_aside`)."""

    def __init__(self, process: multiprocessing.process.BaseProcess) -> None:
        self._process = process

    def finish(self, stop: Callable[[], bool] = lambda: False) -> bool:
        """Wait for the second process; end it early when ``stop()`` turns true. True if it compiled."""
        p = self._process
        while p.is_alive():
            if stop():
                p.terminate()
                p.join()
                return False
            p.join(_POLL_S)
        return p.exitcode == 0


def start_aside(task: Callable[[], object], name: str) -> CompileAside | None:
    """Start compiling ``task``'s kernels in a second process, or None where that cannot pay off.

    ``task`` must pickle (the process is spawned, not forked: numba's and
    JSBSim's state does not survive a fork) and calls the kernels with the
    very argument types the run will use. ``name`` names the part in its stamp.
    """
    stamp = _stamp(name)
    if not COMPILED or stamp is None or stamp.exists():
        return None
    if _cpus() < 2 or multiprocessing.current_process().daemon:
        return None
    try:
        process = multiprocessing.get_context("spawn").Process(
            target=_child, args=(task, str(stamp)), name=f"uav_jsbsim-compile-{name}", daemon=True
        )
        process.start()
    except Exception:  # e.g. no semaphores in a sandbox: compile here instead
        return None
    return CompileAside(process)
