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


# --- bounds from physics, refused before flying (issue 18) -------------------------------------------


def _refused(mission: str, *overrides: str) -> str:
    from uav_jsbsim.errors import UserError
    from uav_jsbsim.mission import load_mission

    with pytest.raises(UserError) as exc:
        load_mission(mission, list(overrides))
    return str(exc.value)


def test_trimmable_airspeed_range_brackets_a_trim_and_ends_where_trim_fails():
    """The edges are where the aerosonde stops trimming (checked with the trim itself, on the twin)."""
    from uav_jsbsim.analysis.envelope import RESOLUTION_M_S, trimmable_airspeed_range
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.errors import TrimError
    from uav_jsbsim.model.params import load_params
    from uav_jsbsim.model.twin import Environment

    lo, hi = trimmable_airspeed_range("aerosonde", 1000.0)
    assert 15.0 < lo < 20.0 and 35.0 < hi < 40.0  # the documented 17-37 m/s at 1000 m
    twin = TwinBackend(1, params=load_params("aerosonde"), env=Environment(h_ref_m=1000.0))
    for v in (lo, hi):
        trim(twin, v)  # the edges trim ...
    for v in (lo - 2 * RESOLUTION_M_S, hi + 2 * RESOLUTION_M_S):
        with pytest.raises(TrimError):  # ... and just beyond them the airframe cannot hold level flight
            trim(twin, v)
    lo_hi, hi_hi = trimmable_airspeed_range("aerosonde", 5000.0)
    assert lo_hi > lo and hi_hi <= hi  # thinner air: a narrower range
    assert trimmable_airspeed_range("aerosonde", 901.0) == (lo, hi)  # the same 500 m cell


@pytest.mark.parametrize(
    "override",
    [
        "formation.airspeed_min_m_s=5",
        "formation.airspeed_min_m_s=17",
        "formation.airspeed_min_m_s=0.5",
        "formation.airspeed_max_m_s=38",
        "formation.airspeed_max_m_s=1e12",
    ],
)
def test_formation_airspeeds_outside_the_trimmable_range_are_refused(override):
    msg = _refused("formation_obstacle.toml", override)
    field, value = override.split("=")
    assert msg.startswith(f"{_path('formation_obstacle.toml')}: {field}, {float(value):g} m/s, is outside")
    assert "trims at, [17.5, 37.25] m/s at 1050 m above MSL" in msg


def _path(name: str) -> str:
    from uav_jsbsim.paths import missions_dir

    return str(missions_dir() / name)


@pytest.mark.parametrize("value", ["nan", "-1", "0", '"fast"', "true", "[18, 19]"])
def test_formation_airspeed_min_of_the_wrong_kind_is_refused(value):
    assert "formation.airspeed_min_m_s" in _refused(
        "formation_obstacle.toml", f"formation.airspeed_min_m_s={value}"
    )


def test_an_airspeed_reference_below_the_stall_is_refused():
    msg = _refused(
        "rate_tracking.toml", 'reference.airspeed={shape = "sine", offset = 25.0, amplitude = 9.0}'
    )
    assert "reference.airspeed.amplitude = 9 with reference.airspeed.offset = 25" in msg and "16 m/s" in msg


@pytest.mark.parametrize(
    ("gain", "value"),
    [
        ("kp_airspeed_s_m", "1e12"),
        ("kp_airspeed_s_m", "-1"),
        ("kp_airspeed_s_m", "10.5"),
        ("ki_airspeed_1_m", "11"),
        ("k_rate_1_s", "1e6"),
        ("k_rate_1_s", "[20, 20, 201]"),
        ("k_rate_1_s", "-20"),
    ],
)
def test_controller_gains_beyond_their_physical_bound_are_refused(gain, value):
    from uav_jsbsim.mission import GAIN_LIMITS

    msg = _refused("formation_obstacle.toml", "controller.kind=di", f"controller.gains.{gain}={value}")
    hi, _, unit, _ = GAIN_LIMITS[gain]
    assert f"controller.gains.{gain} must be within [0, {hi:g}] {unit}" in msg


@pytest.mark.parametrize("value", ["nan", "inf", '"x"', "true"])
def test_controller_gains_of_the_wrong_kind_are_refused(value):
    assert "controller.gains.kp_airspeed_s_m" in _refused(
        "formation_obstacle.toml", f"controller.gains.kp_airspeed_s_m={value}"
    )


def test_every_numeric_gain_of_every_controller_has_a_bound():
    from uav_jsbsim.control.registry import CONTROLLERS, gain_defaults
    from uav_jsbsim.mission import GAIN_LIMITS

    for entry in CONTROLLERS.values():
        for cls in entry.classes:
            for name, default in gain_defaults(cls).items():
                if name in entry.gain_names and not isinstance(default, str):
                    assert name in GAIN_LIMITS, f"{entry.name}: {name} has no upper bound"


def test_a_gain_at_its_bound_is_accepted_and_a_signed_classical_gain_takes_either_sign():
    from uav_jsbsim.mission import load_mission

    classical = ["controller.kind=classical", "controller.gains.kp_theta=-20"]
    assert load_mission("attitude_hold.toml", classical).controller.gains["kp_theta"] == -20
    msg = _refused("attitude_hold.toml", "controller.kind=classical", "controller.gains.kp_theta=-21")
    assert "controller.gains.kp_theta must be within [-20, 20] rad/rad" in msg


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("reference.p.amplitude=1e6", "reference.p.amplitude = 1e+06"),
        ("reference.p.amplitude=-7", "within [-6.28319, 6.28319] rad/s"),
        ("reference.q.offset=6.2", "reference.q.offset = 6.2"),
        ('reference.r={shape = "sine", amplitude = 3.5, offset = 3.0}', "takes reference.r to [-0.5, 6.5]"),
        ("reference.phi.amplitude=0.2", "reference.phi is not followed"),
    ],
)
def test_reference_signals_beyond_physical_limits_are_refused(override, needle):
    assert needle in _refused("rate_tracking.toml", override)


def test_signal_extremes_by_hand():
    from uav_jsbsim.mission import signal_extremes
    from uav_jsbsim.signals import Signal

    assert signal_extremes(Signal("step", amplitude=0.3, offset=0.1, start_s=1.0)) == (0.1, 0.4)
    assert signal_extremes(Signal("step", amplitude=-0.3, start_s=0.0)) == (-0.3, -0.3)
    assert signal_extremes(Signal("square", amplitude=-0.2, offset=0.5)) == (0.3, 0.7)
    assert signal_extremes(Signal("sine", amplitude=1.0, offset=-1.0, start_s=2.0)) == (-2.0, 0.0)
