"""One aircraft's performance at a flight condition, and the guidance limits it sets.

Everything here is a function of ONE aircraft (an aircraft name or file, an airspeed and an
altitude), so a formation of different aircraft can ask it per member.

Measured on the flown model (JSBSim's FGTrim for a table-driven aircraft, the project's trim
for the parametric one, both cached on disk):

* the airspeeds it trims at in wings-level, straight and level flight
  (:func:`uav_jsbsim.analysis.envelope.trimmable_airspeed_range`);
* the steepest steady climb at full throttle at the airspeed: FGTrim (full trim, which holds
  the initial condition's flight-path angle) bisected on the flight-path angle until the
  throttle saturates (the excess power ``sin(gamma) = (T - D) / W`` of Beard & McLain 2012,
  sec. 6.5, read off the model instead of estimated).

:func:`derived_limits` turns these into the guidance's limits and the formation laws' speeds,
each a rule that gives back the hand-set values of ``missions/formation_c172p.toml`` on the
c172p (within 10 %) and the paper's on the Aerosonde at 25 m/s (see the constants):

* bank: a level turn at bank phi loads the wing by ``n = 1 / cos(phi)`` and raises the lowest
  speed the aircraft flies at by ``sqrt(n)``; the bank keeps the airspeed
  :data:`STALL_SPEED_MARGIN` times above it, ``cos(phi_max) = (margin V_min / V)^2``, capped at
  :data:`BANK_CAP_RAD`;
* flight path: :data:`CLIMB_FRACTION` of the full-throttle climb (throttle left to the airspeed
  loop), capped at :data:`CLIMB_CAP_RAD`;
* turn rate ``g tan(phi_max) / V`` (the coordinated turn, Beard & McLain eq. 9.14), and from it
  the body-rate command limits;
* the formation laws' speeds in proportion to the airspeed (the paper's at 25 m/s), the
  airspeed band inside the trimmable range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import cache
from typing import Any

from uav_jsbsim.errors import TrimError, UserError
from uav_jsbsim.model.atmosphere import G0_M_S2

__all__ = [
    "BANK_CAP_RAD", "CLIMB_CAP_RAD", "DerivedLimits", "Performance", "aircraft_performance",
    "combine_limits", "derived_limits", "full_throttle_climb_rad",
]  # fmt: skip

#: bank cap (rad): a light aircraft's autopilot limit (formation_c172p's hand-set 30 deg)
BANK_CAP_RAD = math.radians(30.0)
#: the least bank worth flying (rad); below it the aircraft flies too close to its lowest speed
BANK_FLOOR_RAD = math.radians(10.0)
#: in the turn, the airspeed stays this factor above the lowest speed the aircraft trims at
STALL_SPEED_MARGIN = 1.1
#: flight-path cap (rad): the Aerosonde's guidance default
CLIMB_CAP_RAD = math.radians(10.0)
#: share of the full-throttle climb the guidance may ask for (the rest holds the airspeed)
CLIMB_FRACTION = 0.5
#: the least flight-path limit (rad): an aircraft that cannot climb this steeply is refused
CLIMB_FLOOR_RAD = math.radians(1.0)
#: body-rate command limits as multiples of the turn rate: [p, q, r] (the Aerosonde's
#: [1.0, 0.6, 0.6] rad/s at 0.27 rad/s, formation_c172p's [0.5, 0.3, 0.3] at 0.126 rad/s)
RATE_LIMITS_PER_TURN_RATE = (4.0, 2.4, 2.4)
#: the formation laws' speeds as fractions of the airspeed (the paper's at 25 m/s)
K_TH_PER_AIRSPEED = 5.0 / 25.0
MAX_REPULSION_PER_AIRSPEED = 8.0 / 25.0
MAX_ALONG_PER_AIRSPEED = 5.0 / 25.0
BAND_LOW_PER_AIRSPEED = 18.0 / 25.0
BAND_HIGH_PER_AIRSPEED = 32.0 / 25.0
#: the airspeed band's floor stays this factor above the lowest speed the aircraft trims at
BAND_FLOOR_MARGIN = 1.1
#: how finely the full-throttle climb is bisected (rad), and its search ceiling
_CLIMB_RESOLUTION_RAD = math.radians(0.25)
_CLIMB_SEARCH_MAX_RAD = math.radians(25.0)
_CACHE_VERSION = 1


@dataclass(frozen=True)
class Performance:
    """What one aircraft can do at one flight condition.

    Attributes
    ----------
    aircraft : the name or path asked for
    airspeed_m_s : the airspeed (m/s) it flies at
    altitude_m : altitude above MSL (m) of the condition (looked up at the top of its cell)
    trim_range_m_s : (lowest, highest) airspeed (m/s) it trims at there, level
    climb_full_throttle_rad : steepest steady climb at full throttle at ``airspeed_m_s`` (rad)
    """

    aircraft: str
    airspeed_m_s: float
    altitude_m: float
    trim_range_m_s: tuple[float, float]
    climb_full_throttle_rad: float


@dataclass(frozen=True)
class DerivedLimits:
    """The guidance limits and formation speeds :func:`derived_limits` sets (SI units, rad)."""

    max_bank_rad: float
    max_climb_rad: float
    turn_rate_rad_s: float
    rate_limit_rad_s: tuple[float, float, float]
    k_th_m_s: float
    max_repulsion_m_s: float
    max_along_m_s: float
    airspeed_min_m_s: float
    airspeed_max_m_s: float

    #: the ``[guidance]`` fields among them (the turn rate follows from the bank)
    GUIDANCE = ("max_bank_rad", "max_climb_rad", "rate_limit_rad_s")
    #: the ``[formation]`` fields among them
    FORMATION = ("k_th_m_s", "max_repulsion_m_s", "max_along_m_s", "airspeed_min_m_s", "airspeed_max_m_s")

    def as_dict(self) -> dict:
        return asdict(self)


def _where(perf: Performance) -> str:
    return f"aircraft {perf.aircraft!r} at {perf.airspeed_m_s:g} m/s, {perf.altitude_m:g} m above MSL"


def _bank_rad(perf: Performance) -> float:
    """The stall-margin bank (rad), capped; refused below :data:`BANK_FLOOR_RAD`."""
    v, v_lo = float(perf.airspeed_m_s), perf.trim_range_m_s[0]
    cos_bank = (STALL_SPEED_MARGIN * v_lo / v) ** 2
    bank = math.acos(cos_bank) if cos_bank < 1.0 else 0.0
    if bank < BANK_FLOOR_RAD:
        need = STALL_SPEED_MARGIN * v_lo / math.sqrt(math.cos(BANK_FLOOR_RAD))
        raise UserError(
            f"{_where(perf)} flies too close to the lowest speed it trims at, {v_lo:g} m/s, to bank "
            f"{math.degrees(BANK_FLOOR_RAD):g} deg with a {STALL_SPEED_MARGIN:g}x speed margin: fly its "
            f"members at {math.ceil(need):g} m/s or more, or set guidance.max_bank_rad"
        )
    return min(bank, BANK_CAP_RAD)


def _climb_rad(perf: Performance) -> float:
    """The flight-path limit (rad), capped; refused below :data:`CLIMB_FLOOR_RAD`."""
    climb = CLIMB_FRACTION * perf.climb_full_throttle_rad
    if climb < CLIMB_FLOOR_RAD:
        raise UserError(
            f"{_where(perf)} climbs only {math.degrees(perf.climb_full_throttle_rad):.2f} deg at full "
            "throttle: too little to hold the altitude by; fly it slower or lower, or set "
            "guidance.max_climb_rad"
        )
    return min(climb, CLIMB_CAP_RAD)


def derived_limits(perf: Performance, given: Mapping[str, Any] | None = None) -> DerivedLimits:
    """The guidance's limits and the formation laws' speeds for ``perf`` (see the module docstring).

    ``given``: values the mission sets (field name -> value); they are taken as they are, and what
    depends on them follows them (the turn rate and the body-rate limits follow a given bank).

    Raises
    ------
    UserError
        Where the airspeed is too close to the lowest trim speed to bank :data:`BANK_FLOOR_RAD`,
        the aircraft cannot climb :data:`CLIMB_FLOOR_RAD` at full throttle, or no airspeed band
        holds the airspeed, for a limit not given; the message names the airspeed that would do
        and the fields to set instead.
    """
    given = dict(given or {})
    v = float(perf.airspeed_m_s)
    v_lo, v_hi = perf.trim_range_m_s
    bank = float(given["max_bank_rad"]) if "max_bank_rad" in given else _bank_rad(perf)
    climb = float(given["max_climb_rad"]) if "max_climb_rad" in given else _climb_rad(perf)
    turn = G0_M_S2 * math.tan(bank) / v  # Beard & McLain eq. 9.14
    rates = tuple(float(k * turn) for k in RATE_LIMITS_PER_TURN_RATE)
    lo = float(given.get("airspeed_min_m_s", max(BAND_LOW_PER_AIRSPEED * v, BAND_FLOOR_MARGIN * v_lo)))
    hi = float(given.get("airspeed_max_m_s", min(BAND_HIGH_PER_AIRSPEED * v, v_hi)))
    both = "airspeed_min_m_s" in given and "airspeed_max_m_s" in given
    one = [f"formation.{n}" for n in ("airspeed_min_m_s", "airspeed_max_m_s") if n in given]
    if one and not both and not lo < v <= hi:
        raise UserError(
            f"{_where(perf)}: the formation's airspeed band [{lo:g}, {hi:g}] m/s ({one[0]} from the mission, "
            "the other end from the aircraft) does not hold the members' airspeed; set both "
            "formation.airspeed_min_m_s and formation.airspeed_max_m_s"
        )
    if not both and not lo < v <= hi:
        raise UserError(
            f"{_where(perf)}: no airspeed band for the formation laws within {BAND_FLOOR_MARGIN:g}x its "
            f"lowest trim speed and its highest, [{BAND_FLOOR_MARGIN * v_lo:g}, {v_hi:g}] m/s, holds "
            "the members' airspeed; fly them faster, or set formation.airspeed_min_m_s and "
            "formation.airspeed_max_m_s"
        )
    out = DerivedLimits(
        max_bank_rad=bank, max_climb_rad=climb, turn_rate_rad_s=turn, rate_limit_rad_s=rates,  # type: ignore[arg-type]
        k_th_m_s=K_TH_PER_AIRSPEED * v, max_repulsion_m_s=MAX_REPULSION_PER_AIRSPEED * v,
        max_along_m_s=MAX_ALONG_PER_AIRSPEED * v, airspeed_min_m_s=lo, airspeed_max_m_s=hi,
    )  # fmt: skip
    return dataclasses.replace(out, **{k: v for k, v in given.items() if k in _FIELDS})


_FIELDS = DerivedLimits.GUIDANCE + DerivedLimits.FORMATION


def combine_limits(limits: list[DerivedLimits]) -> DerivedLimits:
    """The most restrictive of several aircraft's limits, for a formation of them: the smallest
    bank, flight path, rates and speeds, the airspeed band common to all (refused where empty)."""
    if len(limits) == 1:
        return limits[0]
    lo = max(d.airspeed_min_m_s for d in limits)
    hi = min(d.airspeed_max_m_s for d in limits)
    if not lo < hi:
        raise UserError(
            f"the members' aircraft share no airspeed band for the formation laws (from the aircraft: "
            f"{', '.join(f'{d.airspeed_min_m_s:g}-{d.airspeed_max_m_s:g}' for d in limits)} m/s); set "
            "formation.airspeed_min_m_s and formation.airspeed_max_m_s"
        )
    smallest = "max_bank_rad max_climb_rad turn_rate_rad_s k_th_m_s max_repulsion_m_s max_along_m_s".split()
    low = {n: min(getattr(d, n) for d in limits) for n in smallest}
    rates = tuple(min(d.rate_limit_rad_s[k] for d in limits) for k in range(3))
    return DerivedLimits(**low, rate_limit_rad_s=rates, airspeed_min_m_s=lo, airspeed_max_m_s=hi)  # type: ignore[arg-type]


def aircraft_performance(
    aircraft: str, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float = 0.0
) -> Performance:
    """The :class:`Performance` of ``aircraft`` at ``airspeed_m_s`` and ``altitude_m`` (cached on disk).

    The altitude and temperature are looked up at the conservative end of their cells, as the
    trimmable range is (:mod:`uav_jsbsim.analysis.envelope`).

    Raises
    ------
    UserError
        Where the aircraft does not trim at the airspeed there (the message names where it does).
    """
    from uav_jsbsim.analysis.envelope import _cell, _file_digest, trimmable_airspeed_range
    from uav_jsbsim.model.params import load_params

    found = trimmable_airspeed_range(aircraft, altitude_m, temperature_offset_K)
    h, dt = _cell(altitude_m, temperature_offset_K)
    where = f"aircraft {aircraft!r} at {altitude_m:.0f} m above MSL"
    if found is None:
        raise UserError(f"{where} trims at no airspeed within 10-60 m/s")
    if not found[0] <= airspeed_m_s <= found[1]:
        raise UserError(
            f"{where} trims at {found[0]:g}-{found[1]:g} m/s, not at the members' {airspeed_m_s:g} m/s"
        )
    source = load_params(aircraft).source
    climb = _cached_climb(source, _file_digest(source), float(airspeed_m_s), h, dt)
    return Performance(aircraft, float(airspeed_m_s), h, found, climb)


@cache
def _cached_climb(source: str, digest: str, airspeed_m_s: float, altitude_m: float, dt_K: float) -> float:
    from uav_jsbsim.analysis.envelope import cache_file, read_cache, write_cache

    key = f"v{_CACHE_VERSION}:{digest}:{airspeed_m_s:g}:{altitude_m:g}:{dt_K:g}"
    path = cache_file("performance.json")
    stored = read_cache(path)
    if key in stored:
        return float(stored[key])
    climb = full_throttle_climb_rad(source, airspeed_m_s, altitude_m, dt_K)
    stored[key] = climb
    write_cache(path, stored)
    return climb


def full_throttle_climb_rad(
    aircraft: str, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float = 0.0
) -> float:
    """The steepest steady, wings-level climb (rad) at ``airspeed_m_s``: trims bisected on gamma.

    A table-driven aircraft: JSBSim's FGTrim, which holds the initial condition's flight-path
    angle and fails once the throttle it needs passes 1. The parametric one: the same search on
    the climb rate with :func:`uav_jsbsim.analysis.trim.trim` (which trims level only), by the
    excess power at full throttle, ``sin(gamma) = (T - D) / W`` at the level trim's state.
    """
    from uav_jsbsim.model.params import load_params

    params = load_params(aircraft)
    if not params.table_driven:
        return _parametric_climb_rad(params, airspeed_m_s, altitude_m, temperature_offset_K)
    trims = _fleet_climb_trims(params.source, airspeed_m_s, altitude_m, temperature_offset_K)
    if not trims(0.0):
        return 0.0
    good, bad = 0.0, _CLIMB_SEARCH_MAX_RAD
    if trims(bad):
        return bad
    while bad - good > _CLIMB_RESOLUTION_RAD:
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if trims(mid) else (good, mid)
    return good


def _fleet_climb_trims(source: str, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float):
    """``trims(gamma_rad) -> bool``: does FGTrim find a steady climb at ``gamma_rad`` with throttle <= 1."""
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    earth = EarthOptions(h_ref_m=altitude_m, temperature_offset_K=temperature_offset_K)
    backend = JSBSimBackend(1, aircraft=source, earth=earth)
    fdm = backend._evaluator()[0]  # a still-air executive of its own, where backend.fgtrim trims

    def trims(gamma_rad: float) -> bool:
        try:
            tr = backend.fgtrim(airspeed_m_s, 0.0, gamma_rad)
        except TrimError:
            return False
        return tr.throttle <= 1.0 and abs(float(fdm["flight-path/gamma-rad"]) - gamma_rad) < 1e-3

    return trims


def _parametric_climb_rad(
    params, airspeed_m_s: float, altitude_m: float, temperature_offset_K: float
) -> float:
    """Excess power at full throttle at the level trim, ``asin((T(1) - T(trim)) / W)`` (twin's forces)."""
    import numpy as np

    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.twin import Environment
    from uav_jsbsim.state import THR, VT

    env = Environment(h_ref_m=altitude_m, temperature_offset_K=temperature_offset_K)
    backend = TwinBackend(1, params=params, env=env)
    tr = trim(backend, airspeed_m_s)
    x, u = tr.state()[None, :], tr.command()[None, :]
    u_full = u.copy()
    u_full[0, THR] = 1.0
    # the airspeed's rate at full throttle, level: (T(1) - T(trim)) cos(alpha) / m = g sin(gamma) in a
    # steady climb at the same airspeed and alpha
    dv = float(backend.derivatives(x, u_full)[0, VT] - backend.derivatives(x, u)[0, VT])
    return float(math.asin(float(np.clip(dv / G0_M_S2, -1.0, 1.0))))
