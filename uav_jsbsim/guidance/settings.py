"""The mission's ``[guidance]`` and ``[formation]`` tables, and their limits derived from the aircraft.

``[guidance]`` is flat in the mission file: the LOS law's gains and limits
(:class:`~uav_jsbsim.guidance.los.LOSParams`) plus the waypoint-switching
settings. :class:`GuidanceSettings` is both, so the typed loader refuses an
unknown or misspelt key with the list of the known ones, and the parts are
handed on to the laws by :meth:`GuidanceSettings.los_params`.

The guidance's limits (bank, flight path, body-rate commands) and the formation laws'
speeds default to None in a mission: "from the aircraft". :func:`resolve_limits` fills them
in once, when the mission is read: for the project's parametric aircraft (the Aerosonde) with
the laws' own defaults (the paper's numbers, unchanged), for a table-driven aircraft with
:func:`uav_jsbsim.analysis.performance.derived_limits` of its measured performance at the
members' airspeed and the mission's highest point. A value the mission sets is kept.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from uav_jsbsim.errors import UserError, prefixed
from uav_jsbsim.guidance._choices import check_choices
from uav_jsbsim.guidance.formation_types import FormationParams
from uav_jsbsim.guidance.los import LOSParams
from uav_jsbsim.model.atmosphere import G0_M_S2

if TYPE_CHECKING:
    from uav_jsbsim.analysis.performance import DerivedLimits, Performance
    from uav_jsbsim.mission import Mission

__all__ = [
    "DERIVED_ATTRIBUTE", "DERIVED_FIELDS", "FormationSettings", "GuidanceSettings", "derived_for",
    "limits_headline", "limits_report", "resolve_limits",
]  # fmt: skip


@dataclass(frozen=True)
class GuidanceSettings(LOSParams):
    """``[guidance]``: LOS gains (see :class:`LOSParams`) and waypoint switching.

    Attributes (besides LOSParams')
    -------------------------------
    acceptance_radius_m : a waypoint counts as reached inside this distance (m).
    switching : ``"radius"``, ``"plane"`` (the plane through the waypoint normal
        to the leg is crossed) or ``"radius_or_plane"``.
    lookahead_m : after the last waypoint, the LOS target is this far along the
        last leg's direction (m), so the member flies on straight.

    ``max_bank_rad``, ``max_climb_rad`` and ``rate_limit_rad_s`` left out (None) come from the
    aircraft (:func:`resolve_limits`): the Aerosonde's 35 deg, 10 deg and [1.0, 0.6, 0.6] rad/s
    for the project's parametric aircraft, its performance for a table-driven one.
    """

    max_bank_rad: float | None = None
    max_climb_rad: float | None = None
    rate_limit_rad_s: tuple[float, float, float] | None = None
    acceptance_radius_m: float = 30.0
    switching: Literal["radius", "plane", "radius_or_plane"] = "radius_or_plane"
    lookahead_m: float = 500.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choices(self, "guidance")
        if not 0 < self.acceptance_radius_m <= 1e4:
            raise UserError(
                f"guidance.acceptance_radius_m must be in (0, 10000] m, got {self.acceptance_radius_m!r}"
            )
        if not 0 < self.lookahead_m <= 1e5:
            raise UserError(f"guidance.lookahead_m must be in (0, 100000] m, got {self.lookahead_m!r}")

    def los_params(self) -> LOSParams:
        """The LOS-law part alone."""
        names = {f.name for f in dataclasses.fields(LOSParams)}
        return LOSParams(**{n: getattr(self, n) for n in names})


@dataclass(frozen=True)
class FormationSettings(FormationParams):
    """Gains and distances of the formation, swarm and avoidance laws (SI units): ``[formation]``.

    Defaults are for an Aerosonde-class UAV (2.9 m span, 25 m/s, ~90 m turn radius at 35 deg
    bank) flying the paper's 50 m spacing (see :class:`FormationParams`), but for its speeds:

    ``k_th_m_s``, ``max_repulsion_m_s``, ``max_along_m_s``, ``airspeed_min_m_s`` and
    ``airspeed_max_m_s`` left out (None) come from the aircraft (:func:`resolve_limits`): the
    paper's 5, 8, 5, 18 and 32 m/s for the project's parametric aircraft, in proportion to the
    members' airspeed and inside the trimmable range for a table-driven one.
    """

    k_th_m_s: float | None = None
    max_repulsion_m_s: float | None = None
    max_along_m_s: float | None = None
    airspeed_min_m_s: float | None = None
    airspeed_max_m_s: float | None = None


#: section -> the fields that come from the aircraft when a mission leaves them out
DERIVED_FIELDS = {
    "guidance": ("max_bank_rad", "max_climb_rad", "rate_limit_rad_s"),
    "formation": ("k_th_m_s", "max_repulsion_m_s", "max_along_m_s", "airspeed_min_m_s", "airspeed_max_m_s"),
}
_LAW_DEFAULTS = {"guidance": LOSParams(), "formation": FormationParams()}


def mission_condition(mission: Mission, aircraft: str | None = None) -> tuple[float, float]:
    """The lowest airspeed (m/s) of the members flying ``aircraft`` (all members: None) and the
    highest point above MSL (m) they fly: the condition the limits are derived at (the tightest
    bank margin, the thinnest air)."""
    names = mission.member_aircraft()
    flying = [m for m, a in zip(mission.members, names, strict=True) if aircraft is None or a == aircraft]
    points = [m.initial_position_m for m in flying] + [w for m in flying for w in m.waypoints_m]
    h_m = mission.sim.h_ref_m - min(p[2] for p in points)
    return min(m.airspeed_m_s for m in flying), h_m


def derived_for(mission: Mission, given: dict | None = None) -> tuple[Performance, DerivedLimits] | None:
    """The performance and derived limits of the mission's aircraft (None: the parametric one);
    ``given``: the values the mission sets (field -> value), taken as they are. Members of
    different aircraft: each aircraft's, and the most restrictive of them (the smallest limits,
    the common airspeed band); the performance returned is the first aircraft's."""
    from uav_jsbsim.analysis.performance import combine_limits, derived_limits

    perfs = _performances(mission)
    if not perfs:
        return None
    return perfs[0], combine_limits([derived_limits(p, given) for p in perfs])


def _performances(mission: Mission) -> list[Performance]:
    """The performance of each aircraft the members fly ([] when all fly the parametric one)."""
    from uav_jsbsim.analysis.performance import aircraft_performance
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    names = tuple(dict.fromkeys(mission.member_aircraft()))
    if all(resolve_aircraft(n).parametric for n in names):
        return []
    out = []
    for name in names:
        v, h_m = mission_condition(mission, name)
        # a member's own aircraft is named by its field, as the envelope check names it
        with prefixed(aircraft_field(mission, name)):
            out.append(aircraft_performance(name, v, h_m, mission.sim.temperature_offset_K))
    return out


def aircraft_field(mission: Mission, name: str) -> str:
    """``"members[i].aircraft: "`` of the first member whose own aircraft is ``name``, else ``""``."""
    return next((f"members[{i}].aircraft: " for i, m in enumerate(mission.members) if m.aircraft == name), "")


#: the attribute of a read mission naming the ``section.field`` :func:`resolve_limits` derived
DERIVED_ATTRIBUTE = "_derived_limits"


def resolve_limits(mission: Mission) -> tuple[GuidanceSettings, FormationParams]:
    """``mission.guidance`` and ``mission.formation`` with every None of :data:`DERIVED_FIELDS` filled.

    Nothing to fill: the sections themselves (no aircraft is trimmed). The parametric aircraft:
    the laws' defaults (the paper's numbers). A table-driven one: :func:`derived_for`.
    """
    sections = {"guidance": mission.guidance, "formation": mission.formation}
    unset = {
        k: [n for n in names if getattr(sections[k], n, 0) is None] for k, names in DERIVED_FIELDS.items()
    }
    if not any(unset.values()):
        return mission.guidance, mission.formation
    given = {n: getattr(sections[k], n) for k, names in DERIVED_FIELDS.items() for n in names}
    found = derived_for(mission, {n: v for n, v in given.items() if v is not None})
    out = {}
    for key, section in sections.items():
        source = _LAW_DEFAULTS[key] if found is None else found[1]
        values = {n: getattr(source, n) for n in unset[key]}
        out[key] = dataclasses.replace(section, **values) if values else section
    if found is not None:  # the summary says which (a plain attribute: not a field, not compared)
        names = tuple(f"{k}.{n}" for k in DERIVED_FIELDS for n in unset[k])
        object.__setattr__(mission, DERIVED_ATTRIBUTE, names)
    return out["guidance"], out["formation"]


def limits_report(mission: Mission) -> dict | None:
    """For a table-driven aircraft: its performance, the limits flown and which came from it.

    None for the parametric aircraft (its runs' summaries stay as they were). The fields derived
    are those :func:`resolve_limits` filled in when the mission was read (a mission read back from
    a run folder's resolved copy sets them all).
    """
    perfs = _performances(mission)
    if not perfs:
        return None
    perf = perfs[0]
    sections = {"guidance": mission.guidance, "formation": mission.formation}
    values = {f"{k}.{n}": getattr(sections[k], n) for k, names in DERIVED_FIELDS.items() for n in names}
    flown = {key: list(v) if isinstance(v, tuple) else v for key, v in values.items()}
    derived = list(getattr(mission, DERIVED_ATTRIBUTE, ()))
    return {
        "aircraft": "+".join(p.aircraft for p in perfs), "airspeed_m_s": perf.airspeed_m_s,
        "altitude_m": perf.altitude_m,
        # several aircraft: the range they all trim in, the least climb
        "trim_range_m_s": [max(p.trim_range_m_s[0] for p in perfs), min(p.trim_range_m_s[1] for p in perfs)],
        "climb_full_throttle_rad": min(p.climb_full_throttle_rad for p in perfs),
        "turn_rate_rad_s": G0_M_S2 * math.tan(flown["guidance.max_bank_rad"]) / perf.airspeed_m_s,
        "flown": flown, "derived": derived,
    }  # fmt: skip


def limits_headline(report: dict) -> str:
    """One summary line of :func:`limits_report`'s answer."""
    f = report["flown"]
    p, q, r = f["guidance.rate_limit_rad_s"]
    told = "from the aircraft" if report["derived"] else "set by the mission"
    if report["derived"] and len(report["derived"]) < len(f):
        told = f"{len(report['derived'])} of {len(f)} from the aircraft"
    return (
        f"limits ({told}; {report['aircraft']} trims at {report['trim_range_m_s'][0]:g}-"
        f"{report['trim_range_m_s'][1]:g} m/s and climbs "
        f"{math.degrees(report['climb_full_throttle_rad']):.1f} deg at full throttle at "
        f"{report['airspeed_m_s']:g} m/s, {report['altitude_m']:g} m): bank "
        f"{math.degrees(f['guidance.max_bank_rad']):.1f} deg, flight path "
        f"{math.degrees(f['guidance.max_climb_rad']):.1f} deg, turn rate "
        f"{report['turn_rate_rad_s']:.3f} rad/s, "
        f"rates [{p:.2f}, {q:.2f}, {r:.2f}] rad/s; airspeed {f['formation.airspeed_min_m_s']:.1f}-"
        f"{f['formation.airspeed_max_m_s']:.1f} m/s, along {f['formation.max_along_m_s']:.1f}, "
        f"K_th {f['formation.k_th_m_s']:.1f}, repulsion {f['formation.max_repulsion_m_s']:.1f} m/s"
    )
