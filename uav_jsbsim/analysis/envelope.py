"""The airspeeds an aircraft can trim at: wings-level, straight and level flight.

Found with :func:`uav_jsbsim.analysis.trim.trim` on the twin (which reads the
aircraft file JSBSim flies), by bisection on each edge from a speed that trims,
to :data:`RESOLUTION_M_S`. The answer is cached per aircraft file (a digest of
its bytes), in memory and in a small JSON file in the user's cache folder, so
each condition costs its few trims once per machine.

Conditions are gridded conservatively: the altitude is rounded up to
:data:`ALTITUDE_GRID_M` and the temperature offset up to
:data:`TEMPERATURE_GRID_K` (thinner air: a narrower range), so a range found
for a cell holds for every condition in it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from functools import cache
from pathlib import Path

from uav_jsbsim.errors import TrimError

__all__ = [
    "ALTITUDE_GRID_M", "RESOLUTION_M_S", "TEMPERATURE_GRID_K", "explain_trim_failure",
    "trimmable_airspeed_range",
]  # fmt: skip

#: altitude cell (m): a condition is looked up at the top of its cell
ALTITUDE_GRID_M = 500.0
#: temperature-offset cell (K): looked up at the warm end of its cell
TEMPERATURE_GRID_K = 10.0
#: how finely each edge of the range is found (m/s); the range is rounded inward to it
RESOLUTION_M_S = 0.25
#: speeds tried, in order, for one that trims (the edges are bisected from it)
_SEEDS_M_S = (25.0, 20.0, 30.0, 35.0, 15.0, 40.0, 45.0, 50.0, 55.0)
_CACHE_VERSION = 2  # 2: table-driven aircraft (FGTrim), seeds widened
_CACHE_NAME = "trimmable_airspeeds.json"


def cache_file(name: str) -> Path:
    """``name`` in the user's cache folder (``$XDG_CACHE_HOME/uav_jsbsim``, else ``~/.cache/uav_jsbsim``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "uav_jsbsim" / name


def read_cache(path: Path) -> dict:
    """The JSON cache file at ``path`` ({} when it is missing or unreadable)."""
    with contextlib.suppress(OSError, ValueError):
        return json.loads(path.read_text())
    return {}


def write_cache(path: Path, stored: dict) -> None:
    """Write the JSON cache file through a temporary file (a read-only home: recomputed next time)."""
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(stored, indent=0, sort_keys=True))
        tmp.replace(path)


def _file_digest(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _cell(altitude_m: float, temperature_offset_K: float) -> tuple[float, float]:
    h = math.ceil(altitude_m / ALTITUDE_GRID_M) * ALTITUDE_GRID_M
    dt = math.ceil(temperature_offset_K / TEMPERATURE_GRID_K) * TEMPERATURE_GRID_K
    return float(h), float(dt)


def trimmable_airspeed_range(
    aircraft: str = "aerosonde",
    altitude_m: float = 1000.0,
    temperature_offset_K: float = 0.0,
    flaps_norm: float = 0.0,
) -> tuple[float, float] | None:
    """``(lowest, highest)`` true airspeed (m/s) the aircraft trims at, or None if it trims nowhere.

    Parameters
    ----------
    aircraft : an aircraft name or XML path, as :func:`uav_jsbsim.model.params.load_params` takes
    altitude_m : altitude above MSL (m); looked up at the top of its :data:`ALTITUDE_GRID_M` cell
    temperature_offset_K : offset to the standard atmosphere (K), at the warm end of its cell
    flaps_norm : a table-driven aircraft's flaps (0 retracted .. 1 out, ``fcs/flap-cmd-norm``)
    """
    from uav_jsbsim.model.params import load_params

    source = load_params(aircraft).source
    h, dt = _cell(altitude_m, temperature_offset_K)
    return _cached_range(source, _file_digest(source), h, dt, float(flaps_norm))


@cache
def _cached_range(source: str, digest: str, altitude_m: float, temperature_offset_K: float, flaps: float):
    key = f"v{_CACHE_VERSION}:{digest}:{altitude_m:g}:{temperature_offset_K:g}" + (
        f":flaps{flaps:g}" if flaps else ""
    )  # fmt: skip
    stored = read_cache(cache_file(_CACHE_NAME))
    if key in stored:
        v = stored[key]
        return None if v is None else (float(v[0]), float(v[1]))
    found = _find_range(source, altitude_m, temperature_offset_K, flaps)
    _store(key, None if found is None else list(found))
    return found


def _store(key: str, value) -> None:
    """Add one entry to the cache file, read again under a lock: the list's children write it at once."""
    path = cache_file(_CACHE_NAME)
    with contextlib.suppress(OSError):  # a read-only home: recomputed next time, still correct
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path.with_suffix(".lock"), "w") as lock:
            with contextlib.suppress(ImportError):  # no fcntl (Windows): last writer wins
                import fcntl

                fcntl.flock(lock, fcntl.LOCK_EX)
            stored = read_cache(path)
            stored[key] = value
            write_cache(path, stored)


def _find_range(
    source: str, altitude_m: float, temperature_offset_K: float, flaps_norm: float = 0.0
) -> tuple[float, float] | None:
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.params import load_params
    from uav_jsbsim.model.twin import Environment

    params = load_params(source)
    if params.table_driven:  # JSBSim's fleet: FGTrim on JSBSim itself
        return _find_fleet_range(source, altitude_m, temperature_offset_K, flaps_norm)
    env = Environment(h_ref_m=altitude_m, temperature_offset_K=temperature_offset_K)
    backend = TwinBackend(1, params=params, env=env)

    return _range(lambda v: trim(backend, v), _SEEDS_M_S, RESOLUTION_M_S)


#: edge resolution of a table-driven aircraft's range (m/s): each FGTrim costs 0.05-1 s
FLEET_RESOLUTION_M_S = 1.0
#: speeds tried for a table-driven aircraft, light aircraft cruise first (m/s)
_FLEET_SEEDS_M_S = (45.0, 30.0, 60.0, 50.0, 40.0, 55.0, 35.0)


def _find_fleet_range(
    source: str, altitude_m: float, temperature_offset_K: float, flaps_norm: float = 0.0
) -> tuple[float, float] | None:
    """The range of a table-driven aircraft, each speed trimmed by FGTrim on one JSBSim executive."""
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    earth = EarthOptions(h_ref_m=altitude_m, temperature_offset_K=temperature_offset_K)
    backend = JSBSimBackend(1, aircraft=source, earth=earth).with_flaps(flaps_norm)

    def beat(v: float) -> None:
        for listener in FGTRIM_LISTENERS:
            listener(v)

    def trim_at(v: float):
        try:
            return backend.fleet_trim(v, 0.0)
        finally:
            beat(v)

    beat(math.nan)  # the model is loaded: from here on each call is FGTrim's own

    return _range(trim_at, _FLEET_SEEDS_M_S, FLEET_RESOLUTION_M_S)


#: called with the airspeed (m/s) after each FGTrim of the range search, and with NaN once the
#: model is loaded (the list's children report each, so that a model on which one FGTrim runs
#: away can be ended early)
FGTRIM_LISTENERS: list = []


def _range(trim_at, seeds: tuple[float, ...], resolution_m_s: float) -> tuple[float, float] | None:
    """The airspeeds (m/s) where ``trim_at(v)`` does not raise :class:`TrimError`: from the first seed
    that trims, each edge bisected within the harness' range to ``resolution_m_s``; None: no seed trims."""

    def trims(v: float) -> bool:
        try:
            trim_at(v)
        except TrimError:
            return False
        return True

    from uav_jsbsim.analysis.trim import TRIM_AIRSPEED_RANGE_M_S

    good = next((v for v in seeds if trims(v)), None)
    if good is None:
        return None
    lo_v, hi_v = TRIM_AIRSPEED_RANGE_M_S
    return _edge(trims, good, lo_v, resolution_m_s), _edge(trims, good, hi_v, resolution_m_s)


def _edge(trims, good: float, limit: float, resolution_m_s: float = RESOLUTION_M_S) -> float:
    """The speed between ``good`` (trims) and ``limit`` where trimming stops, rounded toward ``good``."""
    if trims(limit):
        return limit
    bad = limit
    while abs(bad - good) > resolution_m_s:
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if trims(mid) else (good, mid)
    step = resolution_m_s
    # rounded inward onto the resolution grid, so the range printed is one that trims
    return math.floor(good / step) * step if good < bad else math.ceil(good / step) * step


def explain_trim_failure(
    backend, exc: TrimError, altitude_m: float, temperature_offset_K: float, member: int = 0
) -> TrimError:
    """``exc`` of a table-driven aircraft's FGTrim with the airspeeds where it does trim there (cached);
    any other trim error unchanged (the project's trim already names its envelope). ``member``: whose
    aircraft, where members fly different files."""
    if getattr(backend, "fleet", None) is None:
        return exc
    sources = getattr(backend, "member_sources", None) or [backend.source]
    found = trimmable_airspeed_range(
        str(sources[member].path), altitude_m, temperature_offset_K, backend.fleet.flaps_norm
    )
    where = "it trims at no airspeed within 10-60 m/s there" if found is None else (
        f"it trims at {found[0]:g}-{found[1]:g} m/s there"
    )  # fmt: skip
    return TrimError(
        f"{exc}; {where} (`uav-jsbsim aircraft list --altitude {altitude_m:g}`)", residual=exc.residual
    )
