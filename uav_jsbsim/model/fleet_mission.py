"""What a mission may ask of a table-driven aircraft (JSBSim's fleet), checked before anything flies.

A table-driven aircraft has no parametric model: no twin of it exists, the DI kinds have no
onboard model to invert, and its perturbation fields (``aircraft.*_overrides``) name nothing. It
flies on JSBSim with the model-free kinds of the registry (``model_free``: INDI with the control
effectiveness identified on the flown FDM).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uav_jsbsim.errors import UserError
from uav_jsbsim.model.aircraft_source import resolve_aircraft

if TYPE_CHECKING:
    from uav_jsbsim.mission import Mission

__all__ = ["check_table_driven_mission", "model_free_kinds"]


def model_free_kinds() -> tuple[str, ...]:
    """The controller kinds that fly a table-driven aircraft (the registry's ``model_free`` entries)."""
    from uav_jsbsim.control.registry import CONTROLLERS

    return tuple(k for k, e in CONTROLLERS.items() if e.model_free)


def check_table_driven_mission(mission: Mission) -> None:
    """Refuse what a table-driven ``aircraft.name`` cannot honour (one line naming the field and the fix)."""
    source = resolve_aircraft(mission.aircraft.name)
    if source.parametric:
        return
    name = f"aircraft.name = {mission.aircraft.name!r}"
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
