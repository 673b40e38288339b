"""Fuzz the mission classes of bad input through the real CLI, in process.

Bad TOML, bad values, bad ``--set``, bad ``--out``: every case must end in
exit code 2 with exactly one line on stderr that names the field, no
traceback, no hang (refused before anything flies), and no accepted value
that cannot be honoured.
"""

from __future__ import annotations

import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_jsbsim.cli import main
from uav_jsbsim.paths import missions_dir

BAD_VALUES = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e300",
    "-1e300",
    '"x"',
    "true",
    "[1, 2]",
    "{a = 1}",
    "1e-300",
]

# (field, bad values that must all be refused) for fields of every section
FIELDS = {
    "sim.dt_s": BAD_VALUES,
    "sim.duration_s": BAD_VALUES,
    "sim.guidance_every": ["0", "-1", "1.5", "1e9", '"4"'],
    "sim.h_ref_m": ["nan", "1e7", "-1e4", '"x"'],
    "sim.temperature_offset_K": ["-300", "1e4", "nan"],
    "sim.backend": ['"jsbsimm"', "1"],
    "sim.earth": ['"round"'],
    "sim.max_solver_failures": ["0", "-5", "1e12"],
    "mpc.horizon": ["0", "-1", "2000", "1.5", '"20"'],
    "mpc.ts_s": ["0", "-0.005", "0.0075", "nan", "10"],
    "mpc.solver": ['"nope"', "1"],
    "mpc.w_rate": ["0", "-1", "[1, 2]", "nan"],
    "controller.kind": ['"nope"', '"classical"', "3"],
    "controller.every": ["0", "1000"],
    "controller.gains.k_rate_1_s": ['"x"', "1e6", "-1", "[20, 20, 1e9]", "true"],
    "controller.gains.kp_airspeed_s_m": ["1e12", "-1", "nan", "inf", '"x"', "true"],
    "controller.gains.ki_airspeed_1_m": ["1e3", "-0.1"],
    "formation.airspeed_min_m_s": ["5", "0", "-1", "nan", "1e12", '"x"', "100"],
    "formation.airspeed_max_m_s": ["5", "100", "nan"],
    "controller.gains.horizon": ["20"],
    "controller.gains.input_delay_s": ["1e9"],
    "guidance.k_n_1_s": ["0", "-1", "nan", '"a"'],
    "guidance.switching": ['"radial"'],
    "guidance.acceptance_radius_m": ["0", "-3", "1e9"],
    "formation.obstacle_avoiders": ['"leeder"'],
    "formation.slot_frame": ['"body"'],
    "formation.d0_m": ["0", "-1", "nan"],
    "members.0.airspeed_m_s": ["0", "5", "1e300", "nan"],
    "members.0.initial_position_m": ["[0, 0]", "[0, 0, 1e9]", '["a", 0, 0]'],
    "members.0.waypoints_m": ["[[0, 0, 1e7]]", "[[1, 2]]", "5"],
    "members.1.leader": ["1", "5", "-1", '"master"'],
    "members.1.slot_offset_m": ["[0, 0, 0]"],
    "obstacles.0.safety_radius_m": ["-1", "1e9", "nan"],
    "logging.every_n_steps": ["0", "-2"],
    "reference.kind": ['"circles"'],
    "seed": ["-1", "1.5", '"x"'],
    "nosuchsection.x": ["1"],
    "sim.no_such_key": ["1"],
}
CASES = [(f, v) for f, vs in FIELDS.items() for v in vs]


def run_cli(capsys, argv):
    t0 = time.perf_counter()
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err, time.perf_counter() - t0


def assert_one_clean_line(code, err, needle=None):
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err
    if needle:
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize(("field", "value"), CASES, ids=[f"{f}={v}" for f, v in CASES])
def test_bad_set_is_refused_naming_the_field(capsys, tmp_path, field, value):
    argv = [
        "run",
        "formation_obstacle.toml",
        "--out",
        str(tmp_path / "o"),
        "--quiet",
        "--set",
        f"{field}={value}",
    ]
    code, _, err, _ = run_cli(capsys, argv)
    assert_one_clean_line(code, err)
    assert _names(err, field), err
    assert not (tmp_path / "o" / "log.csv").exists()  # nothing flew


#: fields that do not exist: the message names the first part that is unknown
_UNKNOWN = {"nosuchsection.x": "unknown key nosuchsection;", "sim.no_such_key": "unknown key sim.no_such_key"}


def _names(err: str, field: str) -> bool:
    """The message names the whole dotted field (list items as ``members.0`` or ``members[0]``)."""
    if field in _UNKNOWN:
        return _UNKNOWN[field] in err
    bracketed = field.replace(".0.", "[0].").replace(".1.", "[1].")
    return field in err or bracketed in err


REFERENCE_CASES = [
    ("rate_tracking.toml", "reference.p.amplitude", "1e6"),
    ("rate_tracking.toml", "reference.p.amplitude", "-1e6"),
    ("rate_tracking.toml", "reference.p.amplitude", "nan"),
    ("rate_tracking.toml", "reference.p.amplitude", '"x"'),
    ("rate_tracking.toml", "reference.q.offset", "7"),
    ("rate_tracking.toml", "reference.phi.amplitude", "0.1"),  # not followed by a rates mission
    ("attitude_hold.toml", "reference.phi.amplitude", "2"),
    ("attitude_hold.toml", "reference.beta.offset", "-1"),
    ("attitude_hold.toml", "reference.p.amplitude", "0.1"),  # not followed by an attitude mission
    ("formation_obstacle.toml", "reference.r.amplitude", "0.1"),  # nor by a waypoint mission
]


@pytest.mark.parametrize(("mission", "field", "value"), REFERENCE_CASES)
def test_bad_reference_is_refused_naming_the_signal(capsys, tmp_path, mission, field, value):
    argv = ["run", mission, "--out", str(tmp_path / "o"), "--quiet", "--set", f"{field}={value}"]
    code, _, err, _ = run_cli(capsys, argv)
    assert_one_clean_line(code, err)
    assert field.rsplit(".", 1)[0] in err, err  # the signal (reference.p), and the field where it is at fault
    assert field in err or "is not followed" in err, err
    assert not (tmp_path / "o" / "log.csv").exists()


def test_a_non_utf8_set_is_refused_naming_the_field(capsys, tmp_path):
    """The shell hands a byte that is not UTF-8 over as a lone surrogate: refused, not an internal error."""
    for text in ("name=\udcff", "name=caf\udce9", "na\udcfeme=1"):
        argv = ["run", "formation_obstacle.toml", "--out", str(tmp_path / "o"), "--quiet", "--set", text]
        code, _, err, _ = run_cli(capsys, argv)
        assert_one_clean_line(code, err, "not UTF-8")
        assert ("--set name:" in err) or ("--set na\\xfeme:" in err), err
        assert not (tmp_path / "o").exists()


BROKEN_FILES = {
    "unterminated": b'name = "x\n',
    "not a table": b"name = 1\n[[members]]\ninitial_position_m = 1\n",
    "binary": bytes(range(256)),
    "empty": b"",
    "members missing": b'name = "x"\n',
    "latin-1": 'name = "caf\u00e9"\n'.encode("latin-1"),
    "deep": b"a = " + b"[" * 3000 + b"]" * 3000,
    "wrong type table": b'name = "x"\nsim = 3\n[[members]]\n',
    "duplicate key": b'name = "x"\nname = "y"\n',
}


@pytest.mark.parametrize("content", list(BROKEN_FILES.values()), ids=list(BROKEN_FILES))
def test_broken_mission_files(capsys, tmp_path, content):
    p = tmp_path / "m.toml"
    p.write_bytes(content)
    code, _, err, _ = run_cli(capsys, ["run", str(p), "--out", str(tmp_path / "o"), "--quiet"])
    assert_one_clean_line(code, err, "m.toml")


def test_bad_out_folders(capsys, tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    for out, needle in ((str(f), "is a file"), (str(f / "x"), "is a file"), ("", "--out is empty")):
        code, _, err, _ = run_cli(capsys, ["run", "waypoints.toml", "--out", out, "--quiet"])
        assert_one_clean_line(code, err, needle)


def test_bad_set_syntax(capsys, tmp_path):
    for s in ("novalue", "=3", "a..b=1", ".a=1", "members.9.airspeed_m_s=20", "members.x.name=1",
              "sim.dt_s.x=1"):  # fmt: skip
        code, _, err, _ = run_cli(capsys, ["run", "waypoints.toml", "--out", str(tmp_path / "o"), "--set", s])
        assert_one_clean_line(code, err)


_key = st.sampled_from(sorted(FIELDS))
_value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(lambda v: repr(v) if math.isfinite(v) else str(v)),
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12),
    st.lists(st.floats(allow_nan=False, width=32), max_size=4).map(str),
)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow while building = an unhonourable value
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=_key, value=_value)
def test_random_set_values_never_crash(capsys, tmp_path, key, value):
    # A random value is either refused in one line (exit 2) or accepted; accepted ones are then
    # checked again by building the run (assemble), which must not raise anything but a UserError.
    from uav_jsbsim.errors import UserError
    from uav_jsbsim.mission import load_mission

    try:
        m = load_mission(missions_dir() / "formation_obstacle.toml", [f"{key}={value}", "sim.backend=twin"])
    except UserError as exc:
        assert "\n" not in str(exc)
        return
    from uav_jsbsim.sim.assemble import assemble

    try:
        assemble(m, None, log_stream=None)
    except UserError:
        pass
