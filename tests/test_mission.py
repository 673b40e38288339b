"""Mission files: shipped ones load; bad ones are refused naming the field."""

import pickle
from pathlib import Path

import pytest

from uav_jsbsim.cli import main
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.paths import missions_dir

SHIPPED = sorted(p.name for p in missions_dir().glob("*.toml"))

MINIMAL = """
name = "t"
[reference]
kind = "rates"
[[members]]
airspeed_m_s = 25.0
"""


def test_every_paper_mission_ships():
    assert {
        "rate_tracking.toml",
        "attitude_hold.toml",
        "waypoints.toml",
        "formation_obstacle.toml",
        "swarm.toml",
    } <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_mission_loads_and_pickles(name):
    m = load_mission(name)
    assert pickle.loads(pickle.dumps(m)) == m


def test_paper_geometry_is_in_the_files():
    wp = load_mission("waypoints.toml")
    assert wp.members[0].initial_position_m == (100.0, 0.0, 0.0)
    assert wp.members[0].waypoints_m == ((500.0, 50.0, -50.0), (750.0, 60.0, -80.0))
    assert wp.sim.dt_s == 0.005 and wp.mpc.horizon == 20
    fo = load_mission("formation_obstacle.toml")
    assert [m.initial_position_m for m in fo.members] == [(50.0, 50.0, -50.0), (50.0, 100.0, -50.0)]
    assert fo.members[0].waypoints_m == (
        (1050.0, 1050.0, -50.0),
        (3050.0, 3050.0, -50.0),
        (4050.0, 4050.0, -50.0),
    )
    assert fo.members[1].waypoints_m == (
        (1050.0, 1100.0, -50.0),
        (3050.0, 3100.0, -50.0),
        (4050.0, 4100.0, -50.0),
    )
    assert fo.obstacles[0].position_m == (2050.0, 2050.0, -50.0)
    assert fo.formation.obstacle_trigger_m == 250.0 and fo.mpc.horizon == 10
    assert load_mission("swarm.toml").n_members >= 6


def test_overrides_apply_dotted_keys():
    m = load_mission(
        "attitude_hold.toml", ["controller.kind=classical", "mpc.horizon=200", "members.0.airspeed_m_s=22"]
    )
    assert m.controller.kind == "classical" and m.mpc.horizon == 200 and m.members[0].airspeed_m_s == 22.0


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


BAD = {
    "wrong type": (MINIMAL + '[sim]\ndt_s = "fast"\n', "sim.dt_s must be a number"),
    "unknown key": (MINIMAL + "[mpc]\nhorizn = 20\n", "unknown key mpc.horizn"),
    "unknown top-level key": (MINIMAL.replace('name = "t"', 'name = "t"\ncolour = 3'), "unknown key colour"),
    "negative horizon": (MINIMAL + "[mpc]\nhorizon = -5\n", "mpc.horizon"),
    "zero Ts": (MINIMAL + "[mpc]\nts_s = 0.0\n", "mpc.ts_s must be within (0, 1] s"),
    "negative dt": (MINIMAL + "[sim]\ndt_s = -0.01\n", "sim.dt_s must be within [0.0001, 0.05] s"),
    "gain not a number": (
        MINIMAL + '[controller.gains]\nk_rate_1_s = "high"\n',
        "controller.gains.k_rate_1_s must be a number",
    ),
    "unknown gain": (MINIMAL + '[controller]\nkind = "di"\n[controller.gains]\nk_wobble = 1.0\n', "k_wobble"),
    "bad controller kind": (MINIMAL + '[controller]\nkind = "fuzzy"\n', "controller.kind"),
    "bad guidance field": (MINIMAL + '[guidance]\nk_n_1_s = "x"\n', "guidance.k_n_1_s"),
    "bad formation field": (MINIMAL + "[formation]\nd_max_m = -1.0\n", "formation.d_max_m"),
    "start underground": (
        MINIMAL.replace(
            "airspeed_m_s = 25.0", "airspeed_m_s = 25.0\ninitial_position_m = [0.0, 0.0, 2000.0]"
        ),
        "it must be above the ground",
    ),
    "no members": ('name = "t"\n', "members"),
    "waypoints missing": ('name = "t"\n[[members]]\nairspeed_m_s = 25.0\n', "waypoints_m"),
    "not toml": ("name = = 3", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_mission_is_refused_naming_the_field(case, tmp_path, capsys):
    text, needle = BAD[case]
    path = _write(tmp_path, text)
    if case == "unknown gain":  # validated when the controller is built, still before flying
        code = main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    else:
        with pytest.raises(UserError, match=None) as exc:
            load_mission(path)
        assert needle in str(exc.value), str(exc.value)
        code = main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_override_is_refused(tmp_path, capsys):
    code = main(["run", "waypoints.toml", "--out", str(tmp_path), "--set", "mpc.horizon=0", "--quiet"])
    assert code == 2 and "mpc.horizon" in capsys.readouterr().err
    code = main(["run", "waypoints.toml", "--out", str(tmp_path), "--set", "nonsense", "--quiet"])
    assert code == 2 and "key=value" in capsys.readouterr().err


def test_missing_mission_file_lists_shipped_ones(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "formation_obstacle.toml" in err
