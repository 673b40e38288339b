"""The mission's ``[guidance]`` table as one frozen dataclass.

``[guidance]`` is flat in the mission file: the LOS law's gains and limits
(:class:`~uav_jsbsim.guidance.los.LOSParams`) plus the waypoint-switching
settings. :class:`GuidanceSettings` is both, so the typed loader refuses an
unknown or misspelt key with the list of the known ones, and the parts are
handed on to the laws by :meth:`GuidanceSettings.los_params`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance._choices import check_choices
from uav_jsbsim.guidance.los import LOSParams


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
    """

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
