"""Property-based tests (hypothesis) of the override parser and the mission TOML round trip."""

from __future__ import annotations

import math
import tomllib

from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.config import apply_override, dumps_toml, parse_override
from uav_jsbsim.mission import dump_mission, load_mission, mission_from_dict

_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)
_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**62), max_value=2**62),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=10),
)
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=3), max_leaves=6)
_tables = st.recursive(
    st.dictionaries(_names, _values, max_size=4),
    lambda inner: st.dictionaries(_names, st.one_of(_values, inner, st.lists(inner, min_size=1, max_size=2)),
                                  max_size=3),
    max_leaves=10,
)  # fmt: skip


@given(_tables)
def test_dumps_toml_round_trips(table):
    assert tomllib.loads(dumps_toml(table)) == table


@given(keys=st.lists(_names, min_size=1, max_size=4), value=_values)
def test_override_parses_what_toml_writes(keys, value):
    from uav_jsbsim.config import _toml_value

    text = ".".join(keys) + "=" + _toml_value(value)
    k, v = parse_override(text)
    assert k == keys and v == value
    data: dict = {}
    apply_override(data, k, v)
    node = data
    for key in keys[:-1]:
        node = node[key]
    assert node[keys[-1]] == value


@given(st.text(alphabet="abc_.= 1[]\"'", max_size=20))
def test_override_parser_never_crashes(text):
    from uav_jsbsim.config import ConfigError

    try:
        keys, _ = parse_override(text)
    except ConfigError as exc:
        assert "\n" not in str(exc)
    else:
        assert keys and all(keys)


@settings(max_examples=40, deadline=None)
@given(
    airspeed=st.floats(min_value=18.0, max_value=32.0),
    horizon=st.integers(min_value=1, max_value=50),
    heading=st.one_of(st.none(), st.floats(min_value=-3.0, max_value=3.0)),
    k_n=st.floats(min_value=0.05, max_value=2.0),
    mission=st.sampled_from(["formation_obstacle.toml", "waypoints.toml", "rate_tracking.toml",
                             "attitude_hold.toml", "swarm.toml"]),
)  # fmt: skip
def test_load_of_dump_gives_the_same_mission(tmp_path_factory, airspeed, horizon, heading, k_n, mission):
    over = [f"members.0.airspeed_m_s={airspeed!r}", f"mpc.horizon={horizon}", f"guidance.k_n_1_s={k_n!r}"]
    if heading is not None:
        over.append(f"members.0.initial_heading_rad={heading!r}")
    m = load_mission(mission, over)
    p = tmp_path_factory.mktemp("rt") / "m.toml"
    p.write_text(dump_mission(m))
    again = load_mission(p)
    assert again == m
    assert mission_from_dict(tomllib.loads(dump_mission(again))) == m
    assert math.isfinite(again.members[0].airspeed_m_s)
