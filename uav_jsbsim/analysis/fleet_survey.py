"""Which aircraft the harness can fly: ``uav-jsbsim aircraft list``.

For each aircraft (the project's, ``$UAV_JSBSIM_ROOT``'s and JSBSim's shipped fleet): whether it
can be flown (a fixed-wing airplane with aileron, elevator, rudder and throttle; else the one-line
reason), its engines, and the airspeeds it trims at, at an altitude
(:func:`uav_jsbsim.analysis.envelope.trimmable_airspeed_range`: the twin for a parametric
aircraft, JSBSim's FGTrim for a table-driven one; cached on disk). Each aircraft is surveyed in a
worker process of its own pool (JSBSim can take minutes to fail a trim on some models, or crash
on a broken file): a worker that takes longer than the time limit is ended and the aircraft
reported as such. Rows are cached on disk per file digest and altitude cell (a second list
is read back), as the trim ranges are.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import selectors
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from uav_jsbsim.errors import UserError

__all__ = ["SurveyRow", "survey", "survey_one"]

#: seconds an aircraft may take (load, probe, trim range) before it is reported as too slow
TIME_LIMIT_S = 12.0
_CACHE_VERSION = 1


@dataclass(frozen=True)
class SurveyRow:
    """One aircraft of the list. Speeds in m/s; ``trim_range_m_s`` is None where it does not trim."""

    name: str
    origin: str
    kind: str
    flyable: bool
    reason: str
    engines: tuple[str, ...] = ()
    trim_range_m_s: tuple[float, float] | None = None


def survey_one(name: str, altitude_m: float) -> SurveyRow:
    """Survey one aircraft in this process."""
    from uav_jsbsim.analysis.envelope import trimmable_airspeed_range
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    try:
        source = resolve_aircraft(name)
    except UserError as exc:
        return SurveyRow(name, "?", "?", False, str(exc))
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


def _all_names() -> list[str]:
    from uav_jsbsim.model.aircraft_source import fleet_names
    from uav_jsbsim.paths import available_aircraft

    own = available_aircraft()
    return own + [n for n in fleet_names() if n not in own]


def _start_worker(altitude_m: float) -> subprocess.Popen:
    env = dict(os.environ, JSBSIM_DEBUG="0")
    return subprocess.Popen(
        [sys.executable, "-m", "uav_jsbsim.analysis.fleet_survey", repr(float(altitude_m))],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env,
        bufsize=1,
    )  # fmt: skip


def survey(
    names: Sequence[str] | None = None,
    altitude_m: float = 1000.0,
    workers: int = 2,
    time_limit_s: float = TIME_LIMIT_S,
) -> list[SurveyRow]:
    """Survey ``names`` (default: every aircraft found) with ``workers`` processes, in name order."""
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    todo = list(names) if names is not None else _all_names()
    stored, keys = _load_cache(), {n: _row_key(n, altitude_m) for n in todo}
    rows: dict[str, SurveyRow] = {n: _row(stored[k]) for n, k in keys.items() if k and k in stored}
    for name in todo:  # the project's parametric aircraft: the twin in this process (no JSBSim)
        try:
            parametric = resolve_aircraft(name).parametric
        except UserError:
            parametric = True  # survey_one reports why
        if parametric and name not in rows:
            rows[name] = survey_one(name, altitude_m)
    pending = [n for n in reversed(todo) if n not in rows]
    sel = selectors.DefaultSelector()
    #: worker -> (the aircraft it surveys, since when); a worker not in it is still starting
    busy: dict[subprocess.Popen, tuple[str, float]] = {}
    live: set[subprocess.Popen] = set()

    def start() -> None:
        w = _start_worker(altitude_m)
        sel.register(w.stdout, selectors.EVENT_READ, w)
        live.add(w)

    def feed(w: subprocess.Popen) -> None:
        if not pending:
            retire(w)
            return
        name = pending.pop()
        busy[w] = (name, time.monotonic())  # the clock starts once the worker is ready
        w.stdin.write(name + "\n")
        w.stdin.flush()

    def retire(w: subprocess.Popen, kill: bool = False) -> None:
        sel.unregister(w.stdout)
        live.discard(w)
        if kill:
            w.kill()
        else:
            w.stdin.close()
        w.wait()

    for _ in range(min(max(1, workers), len(pending))):
        start()
    while live:
        for key, _ in sel.select(timeout=0.5):
            _answer(key.data, busy, rows, feed, retire, start)
        for w, (name, t0) in list(busy.items()):
            if time.monotonic() - t0 > time_limit_s:
                busy.pop(w)
                rows[name] = SurveyRow(
                    name, "?", "?", False, f"JSBSim took over {time_limit_s:g} s to load or trim it"
                )
                retire(w, kill=True)
                if pending:
                    start()
    _store_cache(stored, {keys[n]: asdict(r) for n, r in rows.items() if keys[n]})
    return [rows[n] for n in todo]


def _row(data: dict) -> SurveyRow:
    rng = data["trim_range_m_s"]
    return SurveyRow(
        **{**data, "engines": tuple(data["engines"]), "trim_range_m_s": tuple(rng) if rng else None}
    )


def _cache_file() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "uav_jsbsim" / "aircraft_survey.json"


def _row_key(name: str, altitude_m: float) -> str:
    """The cache key of an aircraft's row: its file's digest and the altitude cell ('' if unresolved)."""
    from uav_jsbsim.analysis.envelope import ALTITUDE_GRID_M
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    try:
        path = resolve_aircraft(name).path
    except UserError:
        return ""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    return f"v{_CACHE_VERSION}:{name}:{digest}:{math.ceil(altitude_m / ALTITUDE_GRID_M) * ALTITUDE_GRID_M:g}"


def _load_cache() -> dict:
    with contextlib.suppress(OSError, ValueError):
        return json.loads(_cache_file().read_text())
    return {}


def _store_cache(stored: dict, new: dict) -> None:
    stored.update(new)
    path = _cache_file()
    with contextlib.suppress(OSError):  # a read-only home: surveyed again next time
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(stored, indent=0, sort_keys=True))
        tmp.replace(path)


def _answer(w: subprocess.Popen, busy: dict, rows: dict, feed, retire, start) -> None:
    """Read one line of worker ``w``: its ready signal, an answer, or its end (it died)."""
    line = w.stdout.readline()
    if w not in busy:  # the ready signal (or a worker that died while starting)
        if line:
            feed(w)
        else:
            retire(w)
        return
    name, _ = busy.pop(w)
    if line:
        data = json.loads(line)
        rng = data["trim_range_m_s"]
        data.update(engines=tuple(data["engines"]), trim_range_m_s=tuple(rng) if rng else None)
        rows[name] = SurveyRow(**data)
        feed(w)
        return
    rows[name] = SurveyRow(name, "?", "?", False, "JSBSim crashed loading or trimming it")
    retire(w)
    start()


def _serve(altitude_m: float) -> None:  # pragma: no cover - runs in the worker processes
    from uav_jsbsim.analysis import envelope  # noqa: F401 - imported before the ready signal
    from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim

    quiet_jsbsim()
    out = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # JSBSim's C++ output must not mix with the answers
    out.write("ready\n")
    for line in sys.stdin:
        name = line.strip()
        try:
            row = survey_one(name, altitude_m)
        except Exception as exc:  # a bug or a JSBSim error on this file: reported, the survey goes on
            row = SurveyRow(name, "?", "?", False, f"internal error: {type(exc).__name__}: {exc}")
        out.write(json.dumps(asdict(row)) + "\n")


if __name__ == "__main__":  # pragma: no cover
    _serve(float(sys.argv[1]))
