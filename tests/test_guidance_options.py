"""Every enumerated guidance/formation option is checked once, and dispatch has no silent default."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal, get_args, get_origin, get_type_hints

import numpy as np
import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.avoidance import AVOIDER_CODES, AVOIDERS
from uav_jsbsim.guidance.los import LOSParams, los_command
from uav_jsbsim.guidance.pipeline import FormationParams, formation_commands
from uav_jsbsim.guidance.settings import GuidanceSettings
from uav_jsbsim.mission import load_mission

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def literal_fields(cls: type) -> dict[str, tuple]:
    hints = get_type_hints(cls)
    return {
        f.name: get_args(hints[f.name])
        for f in dataclasses.fields(cls)
        if get_origin(hints[f.name]) is Literal
    }


#: an option that works only beside another setting (refused with the default, tested there)
NEEDS = {("slot_altitude", "plan"): {"follower_correction": "waypoint"}}


@pytest.mark.parametrize("cls, section", [(FormationParams, "formation"), (GuidanceSettings, "guidance")])
def test_every_enumerated_field_refuses_a_misspelling(cls: type, section: str) -> None:
    fields = literal_fields(cls)
    assert fields, "no enumerated fields found"
    for name, options in fields.items():
        for option in options:  # every option is accepted (with the settings it needs)
            kwargs = {name: option, **NEEDS.get((name, option), {})}
            assert getattr(cls(**kwargs), name) == option
        with pytest.raises(UserError, match=rf"{section}\.{name}.*{options[-1]!r}"):
            cls(**{name: options[0] + "x"})  # e.g. 'allx', 'nedx'


def test_leeder_is_refused_everywhere() -> None:
    with pytest.raises(
        UserError, match=r"formation\.obstacle_avoiders = 'leeder'.*'all', 'leader', 'formation', 'rigid'"
    ):
        FormationParams(obstacle_avoiders="leeder")  # type: ignore[arg-type]
    with pytest.raises(UserError, match="obstacle_avoiders"):
        dataclasses.replace(FormationParams(), obstacle_avoiders="leeder")  # type: ignore[arg-type]
    with pytest.raises(UserError, match="obstacle_avoiders"):
        load_mission(MISSIONS / "formation_obstacle.toml", ["formation.obstacle_avoiders=leeder"])


def test_dispatch_covers_exactly_the_options_and_each_changes_the_commands() -> None:
    hint = get_args(get_type_hints(FormationParams)["obstacle_avoiders"])
    assert set(AVOIDER_CODES) == set(AVOIDERS) == set(hint)
    assert sorted(AVOIDER_CODES.values()) == list(range(len(AVOIDERS)))  # one code each
    # A pair flying north, an obstacle 200 m ahead between them: every mode reacts differently.
    x = np.zeros((2, 12))
    x[:, 2] = -50.0
    x[1, 1] = 60.0
    x[:, 3] = 25.0
    wp = [[3000.0, 0.0, -50.0], [3000.0, 60.0, -50.0]]
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    results = {}
    for mode in AVOIDERS:
        out = formation_commands(
            x,
            los,
            FormationParams(obstacle_avoiders=mode),
            LOSParams(),
            leaders=(None, 0),
            slots_m=[[0, 0, 0], [0, 60, 0]],
            obstacles_ned_m=[[200.0, 30.0, -50.0]],
            obstacle_radius_m=20.0,
        )
        results[mode] = tuple(np.round(out.diagnostics["delta_obstacle_rad_s"], 12))
    assert len(set(results.values())) == len(AVOIDERS), results


@pytest.mark.parametrize("key", ["airspeed_m_s", "g_m_s2"])
def test_removed_guidance_fields_are_refused(key: str) -> None:
    """[guidance] airspeed_m_s was ignored (the members' airspeeds are flown), g_m_s2 is standard gravity."""
    assert key not in {f.name for f in dataclasses.fields(LOSParams)}
    with pytest.raises(UserError, match=key):
        load_mission(MISSIONS / "waypoints.toml", [f"guidance.{key}=30.0"])
