"""What a worker process does with one run: fly it in a scratch folder, send back one row.

Workers (local processes or Dask workers) build their own backends -- an
``FGFDMExec`` cannot be pickled -- from the picklable :class:`Job`. They write
the run's log into a private temporary folder and return an :class:`Outcome`:
the status, the metrics and, only when the campaign keeps this run's logs, the
folder's files (compressed), which the parent writes under ``DIR/runs/``. So a
cluster needs no shared file system.

A run that raises is an outcome too (status ``error`` with the exception's
message); the campaign goes on.

Fault injection (for the fault-tolerance tests): ``UAV_JSBSIM_CAMPAIGN_FAULT =
"kill:<run>:<marker file>[:<delay s>]"`` makes the worker flying run ``<run>``
SIGKILL itself after ``delay`` seconds (or as soon as the run ends, if that is
sooner, before its result is sent), once: the marker file it creates stops the
fault from firing again on the re-submitted run. ``"raise:<run>:<marker>"``
makes that run raise instead. The parent reads the variable and passes the
plan with the job, so it works on any executor.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import tempfile
import threading
import time
import traceback
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission

FAULT_ENV = "UAV_JSBSIM_CAMPAIGN_FAULT"


@dataclass(frozen=True)
class FaultPlan:
    """Test-only: ``kill`` the worker flying ``run`` (or make the run ``raise``), once (``marker``)."""

    kind: Literal["kill", "raise"]
    run: int
    marker: str
    delay_s: float = 0.2


def fault_from_env(environ: dict[str, str] | None = None) -> FaultPlan | None:
    """Parse :data:`FAULT_ENV` (None when unset)."""
    text = (os.environ if environ is None else environ).get(FAULT_ENV, "").strip()
    if not text:
        return None
    parts = text.split(":")
    try:
        kind, run, marker = parts[0], int(parts[1]), parts[2]
        delay = float(parts[3]) if len(parts) > 3 else 0.2
    except (IndexError, ValueError):
        raise UserError(
            f"${FAULT_ENV}={text!r}: write kill:<run>:<marker file>[:<delay s>] or raise:<run>:<marker>"
        ) from None
    if kind not in ("kill", "raise") or not marker:
        raise UserError(f"${FAULT_ENV}={text!r}: the kind must be kill or raise, and a marker file is needed")
    return FaultPlan(kind, run, marker, delay)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Job:
    """One run to fly: picklable (a frozen mission and plain values)."""

    run: int
    mission: Mission
    keep_logs: Literal["none", "failures", "all"] = "none"
    fault: FaultPlan | None = None


@dataclass
class Outcome:
    """What a worker sends back for one run."""

    run: int
    status: str
    detail: str
    metrics: dict[str, float | None]
    run_time_s: float
    worker: str
    #: relative path -> zlib-compressed bytes, when this run's logs are kept
    files: dict[str, bytes] | None = field(default=None, repr=False)


def _arm(fault: FaultPlan | None, run: int) -> FaultPlan | None:
    """Create the marker (exclusively) if this run's fault should fire now."""
    if fault is None or fault.run != run:
        return None
    try:
        with open(fault.marker, "x") as f:  # created exclusively: one worker arms it
            f.write(f"{os.getpid()}\n")
    except FileExistsError:
        return None
    return fault


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _pack(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): zlib.compress(p.read_bytes(), 1)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def unpack(files: dict[str, bytes], folder: Path) -> None:
    """Write the files of :attr:`Outcome.files` under ``folder``."""
    for rel, blob in files.items():
        dest = folder / rel
        if ".." in Path(rel).parts or Path(rel).is_absolute():
            raise ValueError(f"refusing to write {rel!r} outside {folder}")  # pragma: no cover
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(zlib.decompress(blob))


def run_job(job: Job) -> Outcome:
    """Fly one run (with the mission's ``[compare]`` controllers) and return its outcome."""
    from uav_jsbsim.campaign.batch import run_with_comparisons
    from uav_jsbsim.campaign.rows import UNTRIMMABLE, row_metrics
    from uav_jsbsim.errors import TrimError

    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    tmp = Path(tempfile.mkdtemp(prefix=f"uav-campaign-run{job.run}-"))
    fault = _arm(job.fault, job.run)
    timer = None
    if fault is not None and fault.kind == "kill":
        timer = threading.Timer(fault.delay_s, _die)
        timer.daemon = True
        timer.start()
    try:
        try:
            if fault is not None and fault.kind == "raise":
                raise RuntimeError(f"fault injected into run {job.run} (${FAULT_ENV})")
            result = run_with_comparisons(job.mission, tmp / "flight", progress=False, plots=False)
            summary = result.summary
            status, detail = str(summary.get("status", "error")), str(summary.get("detail", ""))
            metrics = row_metrics(summary, job.mission)
        except TrimError as exc:  # outside the airframe's envelope: recorded, not a fault
            status, detail, metrics = UNTRIMMABLE, f"{type(exc).__name__}: {exc}", {}
        except Exception as exc:  # a run that raises is a result; the campaign goes on
            status, detail, metrics = "error", f"{type(exc).__name__}: {exc}", {}
            (tmp / "flight").mkdir(parents=True, exist_ok=True)
            (tmp / "flight" / "error.txt").write_text(traceback.format_exc())
        if timer is not None:
            # The run ended before the timer: die now, before the result leaves this process.
            _die()
        keep = job.keep_logs == "all" or (job.keep_logs == "failures" and status != "completed")
        files = _pack(tmp / "flight") if keep and (tmp / "flight").is_dir() else None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return Outcome(job.run, status, detail, metrics, time.perf_counter() - t0, worker, files)


def ignore_sigint() -> None:
    """Pool-worker initializer: Ctrl-C is the parent's to handle (it stops the workers itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
