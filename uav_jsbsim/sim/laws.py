"""Wiring of the mission's ``[guidance]`` and ``[formation]`` tables to the laws.

``[guidance]`` holds :class:`~uav_jsbsim.guidance.los.LOSParams` fields plus the
waypoint-switching settings of :class:`WaypointSettings`; ``[formation]`` holds
:class:`~uav_jsbsim.guidance.pipeline.FormationParams` fields. Both are
validated with the same typed loader as the rest of the mission, so an unknown
key or a wrong type is refused with the dotted field name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from uav_jsbsim.config import build
from uav_jsbsim.guidance.los import LOSParams
from uav_jsbsim.guidance.pipeline import FormationGuidance, FormationParams
from uav_jsbsim.guidance.waypoints import WaypointManager


@dataclass(frozen=True)
class WaypointSettings:
    """Waypoint switching: acceptance radius (m), rule, look-ahead after the last waypoint (m)."""

    acceptance_radius_m: float = 30.0
    switching: Literal["radius", "plane", "radius_or_plane"] = "radius_or_plane"
    lookahead_m: float = 500.0

    def __post_init__(self) -> None:
        if not self.acceptance_radius_m > 0:
            raise ValueError(f"guidance.acceptance_radius_m must be > 0 m, got {self.acceptance_radius_m}")


_WP_KEYS = {f.name for f in dataclasses.fields(WaypointSettings)}


def guidance_params(table: dict[str, Any]) -> tuple[LOSParams, WaypointSettings]:
    """Validate ``[guidance]`` into LOS parameters and waypoint settings."""
    los = {k: v for k, v in table.items() if k not in _WP_KEYS}
    wp = {k: v for k, v in table.items() if k in _WP_KEYS}
    return build(LOSParams, los, "guidance"), build(WaypointSettings, wp, "guidance")


def formation_params(table: dict[str, Any]) -> FormationParams:
    """Validate ``[formation]`` into :class:`FormationParams`."""
    return build(FormationParams, table, "formation")


class GuidanceLaws:
    """LOS guidance + formation/avoidance laws for every member of a mission."""

    def __init__(self, mission) -> None:
        los, wp = guidance_params(mission.guidance)
        fp = formation_params(mission.formation)
        n = mission.n_members
        leaders = {m.leader for m in mission.members if m.leader is not None}
        if fp.leader_index is None and len(leaders) == 1:
            fp = dataclasses.replace(fp, leader_index=next(iter(leaders)))
        slots = None
        if any(m.slot_offset_m is not None for m in mission.members):
            slots = np.array([m.slot_offset_m or (0.0, 0.0, 0.0) for m in mission.members], dtype=float)
        self.waypoint_settings = wp
        self.los_params = los
        self.formation_params = fp
        self.slots_m = slots
        self.manager = WaypointManager(
            [np.asarray(m.waypoints_m, dtype=float).reshape(-1, 3) for m in mission.members],
            acceptance_radius_m=wp.acceptance_radius_m, switching=wp.switching, lookahead_m=wp.lookahead_m,
        )  # fmt: skip
        obs = np.array([o.position_m for o in mission.obstacles], dtype=float).reshape(-1, 3)
        radii = np.array([o.safety_radius_m for o in mission.obstacles], dtype=float)
        self.guidance = FormationGuidance(
            self.manager, los, fp, slots_m=slots,
            obstacles_ned_m=obs if len(obs) else None, obstacle_radius_m=radii if len(radii) else None,
            airspeed_m_s=np.array([m.airspeed_m_s for m in mission.members]),
        )  # fmt: skip
        self.guidance.reset()
        self.n = n

    def update(self, t_s: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        out = self.guidance.step(t_s, x)
        return out.rates_rad_s, out.airspeed_m_s, out.diagnostics

    @property
    def done(self) -> bool:
        """Every member that has waypoints has passed its last one."""
        has = np.asarray(self.manager.counts) > 0
        return bool(np.all(np.asarray(self.manager.finished)[has])) if has.any() else False
