"""Which aircraft the harness can fly: ``uav-jsbsim aircraft list``.

For each aircraft (the project's, ``$UAV_JSBSIM_ROOT``'s and JSBSim's shipped fleet): whether it
can be flown (a fixed-wing airplane with aileron, elevator, rudder and throttle; else the one-line
reason), its engines, and the airspeeds it trims at, at an altitude
(:func:`uav_jsbsim.analysis.envelope.trimmable_airspeed_range`: the twin for a parametric
aircraft, JSBSim's FGTrim for a table-driven one; cached on disk). Each aircraft is surveyed in a
worker process of its own pool (JSBSim can take minutes to fail a trim on some models, or crash
on a broken file): a worker that takes longer than the time limit is ended and the aircraft
reported as such.
"""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from uav_jsbsim.errors import UserError

__all__ = ["SurveyRow", "survey", "survey_one"]

#: seconds an aircraft may take (load, probe, trim range) before it is reported as too slow
TIME_LIMIT_S = 20.0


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
    todo = list(names) if names is not None else _all_names()
    pending, rows = list(reversed(todo)), {}
    sel = selectors.DefaultSelector()
    busy: dict[subprocess.Popen, tuple[str, float]] = {}

    def feed(w: subprocess.Popen) -> None:
        if not pending:
            w.stdin.close()
            sel.unregister(w.stdout)
            w.wait()
            return
        name = pending.pop()
        busy[w] = (name, time.monotonic())
        w.stdin.write(name + "\n")
        w.stdin.flush()

    for _ in range(min(max(1, workers), len(todo))):
        w = _start_worker(altitude_m)
        sel.register(w.stdout, selectors.EVENT_READ, w)
        feed(w)
    while busy:
        for key, _ in sel.select(timeout=0.5):
            w = key.data
            line = w.stdout.readline()
            name, _t0 = busy.pop(w)
            if line:
                data = json.loads(line)
                rng = data["trim_range_m_s"]
                data.update(engines=tuple(data["engines"]), trim_range_m_s=tuple(rng) if rng else None)
                rows[name] = SurveyRow(**data)
                feed(w)
            else:  # the worker died (JSBSim crashed on the file)
                rows[name] = SurveyRow(name, "?", "?", False, "JSBSim crashed loading or trimming it")
                sel.unregister(w.stdout)
                _replace(sel, w, altitude_m, feed)
        for w, (name, t0) in list(busy.items()):
            if time.monotonic() - t0 > time_limit_s:
                busy.pop(w)
                rows[name] = SurveyRow(
                    name, "?", "?", False, f"JSBSim took over {time_limit_s:g} s to load or trim it"
                )
                sel.unregister(w.stdout)
                w.kill()
                w.wait()
                _replace(sel, w, altitude_m, feed)
    return [rows[n] for n in todo]


def _replace(sel, dead: subprocess.Popen, altitude_m: float, feed) -> None:
    """A fresh worker in place of one that died or was ended (if work is left, ``feed`` gives it some)."""
    dead.wait()
    w = _start_worker(altitude_m)
    sel.register(w.stdout, selectors.EVENT_READ, w)
    feed(w)


def _serve(altitude_m: float) -> None:  # pragma: no cover - runs in the worker processes
    from uav_jsbsim.backends.jsbsim_backend import quiet_jsbsim

    quiet_jsbsim()
    out = os.fdopen(os.dup(1), "w", buffering=1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # JSBSim's C++ output must not mix with the answers
    for line in sys.stdin:
        row = survey_one(line.strip(), altitude_m)
        out.write(json.dumps(asdict(row)) + "\n")


if __name__ == "__main__":  # pragma: no cover
    _serve(float(sys.argv[1]))
