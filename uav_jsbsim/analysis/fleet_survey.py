"""Which aircraft the harness can fly: ``uav-jsbsim aircraft list``.

For each aircraft (the project's, ``$UAV_JSBSIM_ROOT``'s and JSBSim's shipped fleet): whether it
can be flown (a fixed-wing airplane with aileron, elevator, rudder and throttle; else the one-line
reason), its engines, and the airspeeds it trims at, at an altitude
(:func:`uav_jsbsim.analysis.envelope.trimmable_airspeed_range`: the twin for a parametric
aircraft, JSBSim's FGTrim for a table-driven one; cached on disk).

How the time is spent, cheapest first:

1. **From the files alone** (:func:`uav_jsbsim.model.aircraft_source.static_refusal`, no JSBSim):
   no flight control system, no engine, a rotor, only rockets. These rows never load JSBSim.
2. **In child processes**, ``workers`` at a time, one per aircraft, each forked from a process
   that imported JSBSim and the trim once (this one when it runs a single thread, else
   ``multiprocessing``'s ``forkserver``): loading the FDM, probing its surfaces, and FGTrim's
   search of the range. A child that crashes ends only itself; one whose single FGTrim call
   spends more than :data:`CALL_LIMIT_S` of CPU time, or whose aircraft more than the time limit
   (FGTrim needs minutes to give up on a few models such as the pc7), is ended and listed as
   "trim search timed out". CPU time, not wall time: the answer does not depend on how loaded
   the machine is (wall time where the system does not report it).

Rows are cached on disk per file digest and altitude cell, as the trim ranges are; a timed-out row
is surveyed again when a longer limit is asked for.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

from uav_jsbsim.errors import UserError

__all__ = ["TIME_LIMIT_S", "SurveyResult", "SurveyRow", "run_survey", "survey", "survey_one"]

#: CPU seconds an aircraft may take (load, probe, trim range) before it is listed as timed out
TIME_LIMIT_S = 6.0
#: CPU seconds one FGTrim call may take (at the default time limit; scaled with it): on the
#: shipped models that finish one takes 0.01-0.97 s (the J3Cub's, failing near its stall at
#: 17.7 m/s), on a few (pc7, B17, C130, L410, pogo-jsbsim) seconds to minutes. Twice
#: the longest that finishes: a loaded machine's CPU time for the same work runs 30-50 % longer
CALL_LIMIT_S = 2.0
_CACHE_VERSION = 2  # 2: XML-only refusals, timed-out rows keep their limit
#: the modules imported once before the children fork (JSBSim, the adapter, the trim, its kernels)
_PRELOAD = ["uav_jsbsim.analysis.envelope", "uav_jsbsim.backends.jsbsim_backend", "uav_jsbsim.analysis.trim"]
TIMED_OUT = "trim search timed out"


@dataclass(frozen=True)
class SurveyRow:
    """One aircraft of the list. Speeds in m/s; ``trim_range_m_s`` is None where it does not trim.

    ``time_limit_s``: the CPU limit a timed-out row ran out of (0 for every other row).
    """

    name: str
    origin: str
    kind: str
    flyable: bool
    reason: str
    engines: tuple[str, ...] = ()
    trim_range_m_s: tuple[float, float] | None = None
    time_limit_s: float = 0.0


class SurveyResult(NamedTuple):
    """The rows, in the order asked, and where the wall time went (s)."""

    rows: list[SurveyRow]
    #: stage -> wall seconds: "cache" (read back), "files" (XML-only), "jsbsim" (the children), "total"
    stages: dict[str, float]
    #: name -> CPU seconds of its child (aircraft surveyed in a child only)
    cpu_s: dict[str, float]
    #: name -> CPU seconds of its longest FGTrim call
    longest_call_s: dict[str, float]


def survey_one(name: str, altitude_m: float) -> SurveyRow:
    """Survey one aircraft in this process (its refusal from the files first, then JSBSim's)."""
    from uav_jsbsim.analysis.envelope import trimmable_airspeed_range

    source, static = _from_files(name)
    if static is not None:
        return static
    base = {"name": name, "origin": source.origin, "kind": source.kind}
    try:
        engines: tuple[str, ...] = ()
        if not source.parametric:
            from uav_jsbsim.backends.jsbsim_backend import fleet_adapter

            engines = fleet_adapter(source).engines
        found = trimmable_airspeed_range(name, altitude_m)
    except UserError as exc:
        return SurveyRow(**base, flyable=False, reason=str(exc).split(": ", 1)[-1], engines=engines)
    if found is None:
        return SurveyRow(
            **base, flyable=False, reason=f"trims at no airspeed at {altitude_m:g} m", engines=engines
        )
    return SurveyRow(
        **base, flyable=True, reason="", engines=engines or ("parametric motor",), trim_range_m_s=found
    )


def _from_files(name: str) -> tuple[Any, SurveyRow | None]:
    """The aircraft's source, and its row where it is not found or its files alone refuse it (a
    table-driven aircraft; no JSBSim), else None."""
    from uav_jsbsim.model.aircraft_source import engine_types, resolve_aircraft, static_refusal

    try:
        source = resolve_aircraft(name)
    except UserError as exc:
        return None, SurveyRow(name, "?", "?", False, str(exc))
    why = None if source.parametric else static_refusal(source)
    if why is None:
        return source, None
    engines = tuple(e for e in engine_types(source)[0] if e != "unknown")
    return source, SurveyRow(name, source.origin, source.kind, False, why, engines)


def _all_names() -> list[str]:
    from uav_jsbsim.model.aircraft_source import fleet_names
    from uav_jsbsim.paths import available_aircraft

    own = available_aircraft()
    return own + [n for n in fleet_names() if n not in own]


#: called with each row as it is found, how many are done and how many there are
OnRow = Callable[[SurveyRow, int, int], None]


def survey(
    names: Sequence[str] | None = None,
    altitude_m: float = 1000.0,
    workers: int = 2,
    time_limit_s: float = TIME_LIMIT_S,
    on_row: OnRow | None = None,
) -> list[SurveyRow]:
    """Survey ``names`` (default: every aircraft found) with ``workers`` processes, in the order given."""
    return run_survey(names, altitude_m, workers, time_limit_s, on_row).rows


def run_survey(
    names: Sequence[str] | None = None,
    altitude_m: float = 1000.0,
    workers: int = 2,
    time_limit_s: float = TIME_LIMIT_S,
    on_row: OnRow | None = None,
) -> SurveyResult:
    """:func:`survey`, with the wall time of each stage and each child's CPU time."""
    t0 = time.perf_counter()
    todo = list(dict.fromkeys(names if names is not None else _all_names()))
    rows: dict[str, SurveyRow] = {}

    def found(row: SurveyRow) -> None:
        rows[row.name] = row
        if on_row is not None:
            on_row(row, len(rows), len(todo))

    from uav_jsbsim.analysis.envelope import cache_file, read_cache, write_cache

    cache = cache_file("aircraft_survey.json")  # a read-only home: surveyed again next time
    stored, keys = read_cache(cache), {n: _row_key(n, altitude_m) for n in todo}
    for n in todo:
        row = _row(stored[keys[n]]) if keys[n] and keys[n] in stored else None
        if row is not None and not (row.time_limit_s and row.time_limit_s < time_limit_s):
            found(row)
    t_cache = time.perf_counter()
    pending = []
    for n in todo:
        if n in rows:
            continue
        static = _from_files(n)[1]
        if static is None:
            pending.append(n)
        else:
            found(static)
    t_files = time.perf_counter()
    cpu, longest = (
        _survey_in_children(pending, altitude_m, workers, time_limit_s, found) if pending else ({}, {})
    )
    t_end = time.perf_counter()
    write_cache(cache, stored | {keys[n]: asdict(r) for n, r in rows.items() if keys[n]})
    stages = {"cache": t_cache - t0, "files": t_files - t_cache, "jsbsim": t_end - t_files}
    stages["total"] = time.perf_counter() - t0
    return SurveyResult([rows[n] for n in todo], stages, cpu, longest)


def _context():
    """How the children start: forked from this process on Linux when it runs one thread (the CLI:
    JSBSim and the trim imported here once), else forked from a server that imported them once
    (``forkserver``: a thread of this process might hold a lock a fork would copy), else spawned."""
    import importlib
    import multiprocessing as mp
    import threading

    methods = mp.get_all_start_methods()
    if sys.platform == "linux" and threading.active_count() == 1 and "fork" in methods:
        for module in _PRELOAD:
            importlib.import_module(module)
        return mp.get_context("fork")
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return mp.get_context("spawn")  # pragma: no cover - Windows


def _cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system, s) of process ``pid`` (Linux ``/proc``), None where not reported."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class _Child:
    """A child surveying one aircraft: since when (wall, s), and its CPU time at its last FGTrim (s)."""

    proc: object
    name: str
    t0: float
    beat_cpu_s: float = 0.0
    longest_s: float = 0.0


def _survey_in_children(
    pending: list[str], altitude_m: float, workers: int, time_limit_s: float, found
) -> tuple[dict[str, float], dict[str, float]]:
    call_limit_s = min(CALL_LIMIT_S, time_limit_s) * time_limit_s / TIME_LIMIT_S
    """Each name in a child of its own, ``workers`` at a time; rows handed to ``found``."""
    from multiprocessing.connection import wait

    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    ctx = _context()
    cache_home = os.environ.get("XDG_CACHE_HOME")  # the server's may be older: the caches the parent reads
    parametric = {n for n in pending if resolve_aircraft(n).parametric}
    queue = list(reversed(pending))
    running: dict = {}  # connection -> _Child
    cpu: dict[str, float] = {}
    longest: dict[str, float] = {}

    def end(conn, row: SurveyRow) -> None:
        child = running.pop(conn)
        cpu.setdefault(child.name, _cpu_seconds(child.proc.pid) or 0.0)
        if row.reason.startswith(TIMED_OUT):
            child.proc.kill()
        child.proc.join()
        conn.close()
        found(row)

    while queue or running:
        while queue and len(running) < max(1, workers):
            name = queue.pop()
            here, there = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(there, name, altitude_m, cache_home), daemon=True)
            proc.start()
            there.close()
            running[here] = _Child(proc, name, time.monotonic())
        for conn in wait(list(running), timeout=0.05):
            child = running[conn]
            # every message sent so far is read before the limits are judged: on a loaded machine beats
            # queue up, and a stale last beat would make the FGTrim under way look too long
            while conn in running:
                try:
                    what, data = conn.recv()
                except (EOFError, OSError):
                    src = resolve_aircraft(child.name)
                    crashed = "JSBSim crashed loading or trimming it"
                    end(conn, SurveyRow(child.name, src.origin, src.kind, False, crashed))
                    break
                if what == "beat":
                    child.longest_s = max(child.longest_s, data - child.beat_cpu_s)
                    child.beat_cpu_s = data
                else:
                    cpu[child.name] = data[1]
                    longest[child.name] = max(child.longest_s, data[1] - child.beat_cpu_s)
                    end(conn, _row(data[0]))
                if conn in running and not conn.poll():
                    break
        for conn, child in list(running.items()):
            if child.name in parametric:  # the twin's trim always ends (and may compile its kernels first)
                continue
            used = _cpu_seconds(child.proc.pid)
            if used is None:  # no /proc: wall time
                used = time.monotonic() - child.t0
            why = ""
            if used > time_limit_s:
                why = f"FGTrim took over {time_limit_s:g} s of CPU in all"
            elif used - child.beat_cpu_s > call_limit_s:
                why = f"one FGTrim took over {call_limit_s:g} s of CPU"
            if why:
                src = resolve_aircraft(child.name)
                why = f"{TIMED_OUT}: {why} (`--time-limit` gives it more)"
                end(conn, SurveyRow(child.name, src.origin, src.kind, False, why, time_limit_s=time_limit_s))
    return cpu, longest


def _child(conn, name: str, altitude_m: float, cache_home: str | None) -> None:  # pragma: no cover
    from uav_jsbsim.analysis import envelope
    from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim

    if cache_home is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = cache_home
    quiet_jsbsim()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # JSBSim's C++ output goes nowhere
    os.dup2(devnull, 2)
    envelope.FGTRIM_LISTENERS.append(lambda v: conn.send(("beat", time.process_time())))
    try:
        row = survey_one(name, altitude_m)
    except Exception as exc:  # a bug or a JSBSim error on this file: reported, the survey goes on
        row = SurveyRow(name, "?", "?", False, f"internal error: {type(exc).__name__}: {exc}")
    conn.send(("row", (asdict(row), time.process_time())))
    conn.close()


def _row(data: dict) -> SurveyRow:
    rng = data["trim_range_m_s"]
    return SurveyRow(
        **{**data, "engines": tuple(data["engines"]), "trim_range_m_s": tuple(rng) if rng else None}
    )


def _row_key(name: str, altitude_m: float) -> str:
    """The cache key of an aircraft's row: its file's digest and the altitude cell ('' if unresolved)."""
    from uav_jsbsim.analysis.envelope import _cell, _file_digest
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    try:
        path = resolve_aircraft(name).path
    except UserError:
        return ""
    return f"v{_CACHE_VERSION}:{name}:{_file_digest(path)}:{_cell(altitude_m, 0.0)[0]:g}"


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps([asdict(r) for r in survey(sys.argv[1:] or None)]))
