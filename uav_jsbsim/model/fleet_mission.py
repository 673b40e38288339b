"""What a mission may ask of a table-driven aircraft (JSBSim's fleet), checked before anything flies.

A table-driven aircraft has no parametric model: no twin of it exists, the DI kinds have no
onboard model to invert, and its perturbation fields (``aircraft.*_overrides``) name nothing. It
flies on JSBSim with the model-free kinds of the registry (``model_free``: INDI with the control
effectiveness identified on the flown FDM).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uav_jsbsim.errors import UserError, prefixed
from uav_jsbsim.model.aircraft_source import AircraftRefused, AircraftSource, resolve_aircraft, static_refusal

if TYPE_CHECKING:
    from uav_jsbsim.mission import Mission

__all__ = ["check_member_aircraft", "check_table_driven_mission", "member_sources", "model_free_kinds"]


def model_free_kinds() -> tuple[str, ...]:
    """The controller kinds that fly a table-driven aircraft (the registry's ``model_free`` entries)."""
    from uav_jsbsim.control.registry import CONTROLLERS

    return tuple(k for k, e in CONTROLLERS.items() if e.model_free)


def member_sources(mission: Mission) -> list[AircraftSource]:
    """Each member's aircraft file (``members[i].aircraft``, else ``aircraft.name``), resolved."""
    return [resolve_aircraft(a) for a in mission.member_aircraft()]


def _member_source(mission: Mission, i: int) -> AircraftSource:
    """Member ``i``'s own aircraft resolved, a refusal naming ``members[i].aircraft`` otherwise."""
    name = mission.members[i].aircraft
    with prefixed(f"members[{i}].aircraft = {name!r}: ", AircraftRefused):
        return resolve_aircraft(name)


def check_member_aircraft(mission: Mission) -> None:
    """Refuse per-member aircraft (``members[i].aircraft``) that cannot fly together, one line each.

    Several aircraft files fly one formation on JSBSim only (the twin flies one parametric model),
    and only table-driven ones (each with its own FCS limits and identified control
    effectiveness; the DI's onboard model and the project's trim take one parametric aircraft).
    Every aircraft flown passes :func:`check_table_driven_mission`'s checks, named by its field.
    """
    own = [i for i, m in enumerate(mission.members) if m.aircraft is not None]
    sources = {i: _member_source(mission, i) for i in own}
    base = resolve_aircraft(mission.aircraft.name) if len(own) < mission.n_members else None
    paths = {s.path for s in sources.values()} | ({base.path} if base is not None else set())
    if len(paths) > 1:
        first = base.path if base is not None else sources[own[0]].path
        i = next(i for i in own if sources[i].path != first)  # the first member that differs
        field = f"members[{i}].aircraft = {mission.members[i].aircraft!r}"
        if mission.sim.backend != "jsbsim":
            raise UserError(
                f"{field}: per-member aircraft fly on JSBSim only (the twin flies one parametric model "
                "for every member); set sim.backend = 'jsbsim', or remove members[i].aircraft"
            )
        flown = [(f"members[{j}].aircraft = {mission.members[j].aircraft!r}", s) for j, s in sources.items()]
        if base is not None:
            flown.append((f"aircraft.name = {mission.aircraft.name!r}", base))
        parametric = next((f for f, s in flown if s.parametric), None)
        if parametric is not None:
            what = (
                f"{field} is the project's parametric aircraft, and another member flies another aircraft"
                if parametric == field
                else f"{field} differs from another member's aircraft, and {parametric} is the project's "
                "parametric aircraft"
            )
            raise UserError(
                f"{what}: different aircraft fly one formation only when every one is table-driven (JSBSim's "
                "fleet; the DI's onboard model and the project's trim take one parametric aircraft for "
                "all members); fly one aircraft for every member, or table-driven aircraft only"
            )
    from uav_jsbsim.model.aircraft_source import check_flaps
    from uav_jsbsim.model.params import check_overrides

    for i, source in sources.items():
        if base is None or source.path != base.path:
            field = f"members[{i}].aircraft = {mission.members[i].aircraft!r}"
            check_table_driven_mission(mission, source, field)
            with prefixed(f"{field}: ", ValueError):  # aircraft.flaps_norm is every member's
                check_flaps(mission.members[i].aircraft, mission.aircraft.flaps_norm, "aircraft.flaps_norm")
            for table in ("truth_overrides", "onboard_overrides"):
                with prefixed(f"{field}: "):
                    check_overrides(
                        mission.members[i].aircraft, getattr(mission.aircraft, table), f"aircraft.{table}"
                    )


def check_table_driven_mission(
    mission: Mission, source: AircraftSource | None = None, name: str | None = None
) -> None:
    """Refuse what a table-driven aircraft cannot honour (one line naming the field and the fix).

    ``source``, ``name``: the aircraft and the field that names it; default ``aircraft.name``.
    """
    if source is None:
        source = resolve_aircraft(mission.aircraft.name)
        name = f"aircraft.name = {mission.aircraft.name!r}"
    if source.parametric:
        return
    why = static_refusal(source)  # what the file alone refuses comes first, whatever the controller
    if why is not None:
        field = name.split(" = ")[0]  # as the loaded model's refusals read: "<field>: aircraft 'x' ..."
        raise AircraftRefused(f"{field}: aircraft {source.name!r} cannot be flown: {why}")
    if mission.sim.backend != "jsbsim":
        raise UserError(
            f"{name} is table-driven (JSBSim's own tables): there is no twin of it; "
            "set sim.backend = 'jsbsim'"
        )
    kinds = model_free_kinds()
    kind = mission.controller.kind
    if kind not in kinds:
        raise UserError(
            f"controller.kind = {kind!r} needs a parametric onboard model, and {name} is table-driven "
            f"(JSBSim's own tables); use one of {', '.join(kinds)} (INDI, its control effectiveness "
            "identified on the FDM; the classical baseline, its gains from the identified modes)"
        )
    if mission.controller.gains.get("effectiveness", "identified") != "identified":
        raise UserError(
            f"controller.gains.effectiveness = {mission.controller.gains['effectiveness']!r}: {name} has no "
            "onboard model to take G from; use 'identified' (the default for a table-driven aircraft)"
        )
    if not mission.wind.is_still:
        raise UserError(
            f"[wind] on {name}: the air is not flown on table-driven aircraft yet (JSBSim's trim there is "
            "FGTrim in still air); remove [wind], or fly a parametric aircraft"
        )
    if not mission.aircraft.actuators.ideal:
        raise UserError(
            f"aircraft.actuators.model = {mission.aircraft.actuators.model!r} on {name}: servos are written "
            "into the project's own FCS; a table-driven aircraft flies the actuators its file has. Remove "
            "[aircraft.actuators], or fly a parametric aircraft"
        )
