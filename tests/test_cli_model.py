"""Command line of issue 2: trim, modes, crosscheck, and their errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.cli import main

TRIM_KEYS = {"alpha_rad", "theta_rad", "elevator_rad", "aileron_rad", "rudder_rad", "throttle", "residual"}


def run_cli(*args, cwd=None):
    """Run the installed console entry point the way a user would."""
    env = dict(os.environ)
    env.pop("JSBSIM_DEBUG", None)  # the CLI must keep JSBSim quiet by itself
    return subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


@pytest.mark.parametrize("backend", ["jsbsim", "twin"])
def test_trim_json_is_clean_and_complete(backend, tmp_path):
    r = run_cli("trim", "--backend", backend, "--airspeed", "25", "--altitude", "1000",
                "--temperature-offset", "0", "--json", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)  # the whole stdout is one JSON object: no JSBSim banner
    assert TRIM_KEYS <= set(d)
    assert d["residual"] < 1e-8
    assert 0 < d["throttle"] < 1 and 0 < d["alpha_rad"] < 0.2
    assert d["elevator_rad"] < 0  # Cm0 > 0 and Cm_alpha alpha: needs nose-up, i.e. negative elevator
    assert "JSBSim" not in r.stderr and "Flight Dynamics Model" not in r.stdout


def test_trim_backends_agree_through_cli(capsys):
    out = {}
    for b in ("jsbsim", "twin"):
        assert main(["trim", "--backend", b, "--airspeed", "22", "--altitude", "500",
                     "--temperature-offset", "10", "--json"]) == 0  # fmt: skip
        out[b] = json.loads(capsys.readouterr().out)
    for k in TRIM_KEYS - {"residual"}:
        assert out["jsbsim"][k] == pytest.approx(out["twin"][k], abs=1e-7)


def test_modes_json(capsys):
    assert main(["modes", "--backend", "twin", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    names = [m["name"] for m in d["modes"]]
    assert names == ["short_period", "phugoid", "roll", "dutch_roll", "spiral"]
    for m in d["modes"]:
        assert set(m) >= {"name", "real", "imag", "wn_rad_s", "zeta"}
        assert m["wn_rad_s"] == pytest.approx(np.hypot(m["real"], m["imag"]))


def test_crosscheck_writes_outputs_and_exits_zero(tmp_path, capsys):
    out = tmp_path / "xc"
    code = main(
        [
            "crosscheck",
            "--airspeed",
            "25",
            "--altitude",
            "1000",
            "--duration",
            "5",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary == json.loads(capsys.readouterr().out)
    for key in ("x_m", "vt_m_s", "alpha_rad", "p_rad_s"):
        assert key in summary["max_error"] and key in summary["rms_error"]
    df = pd.read_csv(out / "crosscheck.csv")
    assert set(df.source) == {"jsbsim", "twin", "difference"}
    assert {"t_s", "x_m", "vt_m_s", "p_rad_s", "aileron_rad", "throttle"} <= set(df.columns)
    assert (out / "crosscheck.png").stat().st_size > 10_000


def test_crosscheck_exits_one_when_a_tolerance_is_missed(tmp_path):
    code = main(["crosscheck", "--duration", "2", "--out", str(tmp_path), "--tol-position", "1e-12"])
    assert code == 1
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["passed"] is False
    failed = set(s["failed_columns"])
    # only the position tolerance was tightened: the columns that fail are position columns, each
    # beyond it, and every other column is within its tolerance
    assert failed and failed <= {"x_m", "y_m", "z_m"}
    for column, err in s["max_error"].items():
        assert (column in failed) == (err > s["tolerance"][column]), column


def test_crosscheck_with_user_inputs_file(tmp_path):
    f = tmp_path / "in.csv"
    pd.DataFrame({"t_s": [0.0, 1.0, 1.5], "aileron_rad": [0.002, 0.05, 0.002],
                  "elevator_rad": [-0.16, -0.2, -0.16], "rudder_rad": [0.0, 0.0, 0.0],
                  "throttle": [0.68, 0.8, 0.68]}).to_csv(f, index=False)  # fmt: skip
    assert main(["crosscheck", "--inputs", str(f), "--duration", "3", "--out", str(tmp_path / "o")]) == 0
    df = pd.read_csv(tmp_path / "o" / "crosscheck.csv")
    j = df[df.source == "jsbsim"]
    # ZOH: at 1.2 s the commands are the row at 1.0 s.
    row = j[np.isclose(j.t_s, 1.2)].iloc[0]
    assert row.elevator_rad == pytest.approx(-0.2) and row.throttle == pytest.approx(0.8)


BAD_INPUTS = {
    "missing column": ("t_s,aileron_rad,elevator_rad,throttle\n0,0,0,0.5\n", "rudder_rad"),
    "time not increasing": (
        "t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0,0,0,0.5\n1,0,0,0,0.5\n1,0,0,0,0.5\n",
        "strictly increasing",
    ),
    "nan": ("t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0,nan,0,0.5\n", "NaN"),
    "text": ("t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0,abc,0,0.5\n", "elevator_rad"),
    "deflection beyond limits": (
        "t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0.9,0,0,0.5\n",
        "limits",
    ),
    "throttle beyond limits": ("t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0,0,0,1.5\n", "throttle"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_inputs_file_is_refused_clearly(case, tmp_path, capsys):
    text, needle = BAD_INPUTS[case]
    f = tmp_path / "bad.csv"
    f.write_text(text)
    code = main(["crosscheck", "--inputs", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_unknown_aircraft_and_untrimmable_airspeed_are_one_line_errors(tmp_path):
    r = run_cli("trim", "--aircraft", "cessna999", cwd=tmp_path)
    assert r.returncode == 2 and "unknown aircraft 'cessna999'" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("trim", "--backend", "twin", "--airspeed", "12", cwd=tmp_path)  # in range, below stall
    assert r.returncode == 2 and "did not converge" in r.stderr and "residual" in r.stderr
    assert "12 m/s, 1000 m above MSL" in r.stderr and "Traceback" not in r.stderr
    r = run_cli("trim", "--airspeed", "-3", cwd=tmp_path)
    assert r.returncode == 2 and "--airspeed" in r.stderr


# --- issue 7: every option honoured or refused before anything flies ---------------------


def _one_error_line(err: str, *fragments: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


def test_version_is_the_package_metadata(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"uav-jsbsim {version('uav-jsbsim')}"


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        ("trim", ["--airspeed AIRSPEED", "(default: 25.0)", "(default: aerosonde)", "(default: jsbsim)"]),
        ("modes", ["(default: 1000.0)", "(default: 0.0)"]),
        ("crosscheck", ["(default: 20.0)", "(default: 0.005)", "(default: 0.5)", "(default: 0.01)"]),
        ("reproduce", ["default: jsbsim"]),
    ],
)
def test_help_shows_defaults(command, expected, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for e in expected:
        assert e in out
    assert "(default: None)" not in out


def test_crosscheck_has_no_backend_option(tmp_path, capsys):
    # It flies both models: a --backend could only be ignored, so argparse refuses it.
    with pytest.raises(SystemExit) as info:
        main(["crosscheck", "--backend", "twin", "--out", str(tmp_path / "o")])
    assert info.value.code == 2
    _one_error_line(capsys.readouterr().err, "unrecognized arguments: --backend twin")
    assert not (tmp_path / "o").exists()


def test_earth_is_refused_for_the_twin(capsys):
    assert main(["trim", "--backend", "twin", "--earth", "wgs84"]) == 2
    _one_error_line(capsys.readouterr().err, "--earth applies to the JSBSim backend only")


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--temperature-offset", "-300"], "--temperature-offset: must be within [-100, 60] K"),
        (["--temperature-offset", "nan"], "--temperature-offset: must be within [-100, 60] K"),
        (["--altitude", "1e6"], "--altitude: must be within [-5000, 86000] m"),
        (["--altitude", "1e7"], "--altitude: must be within [-5000, 86000] m"),
        (["--altitude=-inf"], "--altitude: must be within"),
        (["--airspeed", "1e-300"], "--airspeed: must be within [10, 60] m/s"),
        (["--airspeed", "0"], "--airspeed: must be within [10, 60] m/s"),
        (["--airspeed", "fast"], "--airspeed: must be a number, got 'fast'"),
    ],
)
@pytest.mark.parametrize("command", ["trim", "modes", "crosscheck"])
def test_flight_condition_out_of_range_is_refused(command, args, fragment, tmp_path, capsys):
    argv = [command, *args, "--json"] + (["--out", str(tmp_path / "o")] if command == "crosscheck" else [])
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    _one_error_line(err, fragment)


def test_jsbsim_would_cap_a_colder_offset_but_honours_the_accepted_range(capfd):
    # Why the range: JSBSim 1.3 keeps its coldest layer (186.946 K) above 1 K, i.e. caps the
    # offset at -185.946 K, and says so in its log (FGStandardAtmosphere::SetTemperatureBias),
    # whose default goes to stdout.
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend, jsbsim_log
    from uav_jsbsim.model.atmosphere import TEMPERATURE_OFFSET_RANGE_K

    fdm = JSBSimBackend(1, earth=EarthOptions(temperature_offset_K=TEMPERATURE_OFFSET_RANGE_K[0]))._fdms[0]
    assert fdm["atmosphere/delta-T"] == pytest.approx(1.8 * TEMPERATURE_OFFSET_RANGE_K[0], abs=1e-9)
    capfd.readouterr()
    fdm["atmosphere/delta-T"] = -300 * 1.8
    assert fdm["atmosphere/delta-T"] / 1.8 == pytest.approx(1.0 - 186.946, abs=1e-3)
    assert "capped" in jsbsim_log().last()
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # JSBSim's warning never reached the process's stdout/stderr


def test_temperature_offset_outside_the_range_is_refused_by_the_models_too():
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
    from uav_jsbsim.errors import UserError
    from uav_jsbsim.model.twin import Environment

    with pytest.raises(UserError, match=r"temperature_offset_K = -300 K is outside \[-100, 60\] K"):
        Environment(temperature_offset_K=-300)
    with pytest.raises(UserError, match=r"temperature_offset_K = -300 K is outside"):
        JSBSimBackend(1, earth=EarthOptions(temperature_offset_K=-300))


def test_json_stdout_stays_clean_even_with_jsbsim_debug_output(tmp_path):
    env = dict(os.environ, JSBSIM_DEBUG="1")  # JSBSim prints its banner and load log at this level
    r = subprocess.run([sys.executable, "-m", "uav_jsbsim", "trim", "--json"], capture_output=True,
                       text=True, env=env, cwd=tmp_path, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1
    assert json.loads(r.stdout)["residual"] < 1e-8
    assert "JSBSim Flight Dynamics Model" in r.stderr  # asked for, so shown: on stderr


@pytest.mark.parametrize("backend", ["twin", "jsbsim"])
def test_trim_in_thin_air_is_one_line_with_the_condition(backend, capsys):
    assert main(["trim", "--backend", backend, "--altitude", "30000", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    _one_error_line(err, "trim did not converge at 25 m/s, 30000 m above MSL, temperature offset 0 K",
                    "lower altitude")  # fmt: skip


def test_trim_envelope_hint_matches_the_model():
    # The hint quotes 16-37 m/s at sea level (1 m/s steps): check both ends on the twin.
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.errors import TrimError
    from uav_jsbsim.model.twin import Environment

    b = TwinBackend(1, env=Environment(h_ref_m=0.0))
    for v in (16.0, 37.0):
        assert trim(b, v).residual < 1e-8
    for v in (15.0, 38.0):
        with pytest.raises(TrimError):
            trim(b, v)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--duration", "0.001"], "--duration 0.001 s is shorter than one --dt step (0.005 s)"),
        (["--duration", "1e9"], "is 2e+11 steps, more than the 500,000 a cross-check holds"),
        (["--duration", "2501"], "more than the 500,000"),
        (["--duration", "1", "--dt", "0.003"], "not a whole number of --dt 0.003 s steps"),
    ],
)
def test_crosscheck_step_count_is_bounded_before_flying(args, fragment, tmp_path, capsys):
    assert main(["crosscheck", *args, "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, fragment)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("dt", ["0", "1e-5", "0.1", "inf", "-0.005"])
def test_crosscheck_dt_is_bounded(dt, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["crosscheck", "--dt", dt, "--out", str(tmp_path / "o")])
    assert info.value.code == 2
    _one_error_line(capsys.readouterr().err, "--dt: must be within [0.0001, 0.05] s")


@pytest.fixture(scope="module")
def heavy_root(tmp_path_factory):
    """A JSBSim root with 'heavysonde': the aerosonde 30 % heavier, elevator limited to +-0.3 rad."""
    from uav_jsbsim.model.params import load_params, write_aircraft_copy

    root = tmp_path_factory.mktemp("heavy_root")
    p = load_params("aerosonde").replace(mass_kg=14.3)
    path = write_aircraft_copy(p, root / "aircraft" / "heavysonde" / "heavysonde.xml")
    path.write_text(path.read_text().replace("-0.5236", "-0.3", 2).replace("0.5236", "0.3", 2))
    return root


def test_crosscheck_flies_the_requested_aircraft_on_both_models(heavy_root, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("UAV_JSBSIM_ROOT", str(heavy_root))
    out = str(tmp_path / "xc")
    assert main(["crosscheck", "--aircraft", "heavysonde", "--duration", "1", "--out", out, "--json"]) == 0
    heavy = json.loads(capsys.readouterr().out)
    monkeypatch.delenv("UAV_JSBSIM_ROOT")
    assert main(["trim", "--json"]) == 0
    nominal = json.loads(capsys.readouterr().out)
    assert heavy["settings"]["aircraft"] == "heavysonde" and heavy["passed"]
    # 30 % more weight at the same airspeed: more lift, so a larger trim angle of attack and throttle.
    assert heavy["trim"]["alpha_rad"] > nominal["alpha_rad"] + 0.01
    assert heavy["trim"]["throttle"] > nominal["throttle"]
    # Had the twin flown the 11 kg aerosonde from this trim, 0.3 g of excess lift would have
    # lifted it about 1.5 m above JSBSim's within the 1 s.
    assert heavy["max_error"]["z_m"] < 0.01


def test_crosscheck_inputs_are_checked_against_the_requested_aircraft(
    heavy_root, tmp_path, monkeypatch, capsys
):
    f = tmp_path / "in.csv"
    f.write_text("t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n0,0,-0.4,0,0.7\n")
    monkeypatch.setenv("UAV_JSBSIM_ROOT", str(heavy_root))
    assert (
        main(["crosscheck", "--aircraft", "heavysonde", "--inputs", str(f), "--out", str(tmp_path / "o")])
        == 2
    )
    _one_error_line(
        capsys.readouterr().err,
        "elevator_rad=-0.4 at data row 1 is outside the aircraft's limits [-0.3, 0.3]",
    )


HEADER = "t_s,aileron_rad,elevator_rad,rudder_rad,throttle\n"
MORE_BAD_INPUTS = {
    "empty": (b"", "is empty"),
    "header only": (HEADER.encode(), "has a header but no rows"),
    "not UTF-8": ((HEADER + "0,0,0,0,0.5 \xe9\n").encode("latin-1"), "is not UTF-8 text (byte 0xe9"),
    "extra column": (
        b"t_s,aileron_rad,elevator_rad,rudder_rad,throttle,flaps\n0,0,0,0,0.5,1\n",
        "has unknown column(s) ['flaps']",
    ),
    "duplicate column": (
        b"t_s,aileron_rad,elevator_rad,rudder_rad,throttle,t_s\n0,0,0,0,0.5,0\n",
        "has unknown column(s) ['t_s.1']",
    ),
    "negative time": ((HEADER + "-1,0,0,0,0.5\n").encode(), "t_s starts at -1 s"),
    "infinite value": (
        (HEADER + "0,0,inf,0,0.5\n").encode(),
        "column elevator_rad has a missing, NaN, infinite",
    ),
    "huge value": ((HEADER + "0,0,1e300,0,0.5\n").encode(), "elevator_rad=1e+300 at data row 1 is outside"),
    "empty cell": ((HEADER + "0,0,,0,0.5\n").encode(), "column elevator_rad has a missing"),
    "starts after the run": (
        (HEADER + "30,0,0,0,0.5\n").encode(),
        "first row is at t_s=30 s, after the run ends",
    ),
    "garbage": (b"\x00\x01\x02,\x03\n\x04", "lacks column(s)"),
}


@pytest.mark.parametrize("case", sorted(MORE_BAD_INPUTS))
def test_more_bad_inputs_files_are_refused_clearly(case, tmp_path, capsys):
    content, needle = MORE_BAD_INPUTS[case]
    f = tmp_path / "bad.csv"
    f.write_bytes(content)
    assert main(["crosscheck", "--inputs", str(f), "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys.readouterr().err, needle, "bad.csv")
    assert not (tmp_path / "o").exists()


def test_inputs_file_with_byte_order_mark_and_spaces_is_read(params, tmp_path):
    from uav_jsbsim.analysis.crosscheck import read_inputs

    f = tmp_path / "bom.csv"
    f.write_bytes(
        ("\ufeff" + "t_s, aileron_rad,elevator_rad,rudder_rad,throttle\n0, 0.01,-0.1,0,0.6\n").encode()
    )
    df = read_inputs(f, params, duration_s=1.0)
    assert list(df.columns) == ["t_s", "aileron_rad", "elevator_rad", "rudder_rad", "throttle"]
    assert df.iloc[0].tolist() == [0.0, 0.01, -0.1, 0.0, 0.6]


def test_trim_on_a_model_without_finite_accelerations_is_a_trim_error(params):
    # A backend whose model has no usable air: NaN accelerations everywhere (injected, no patching).
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.errors import TrimError

    class NoAir:
        def __init__(self, p):
            self.params = p

        def derivatives(self, x, u):
            return np.full((1, 12), np.nan)

    with pytest.raises(TrimError, match=r"trim failed at 25 m/s, 90000 m above MSL.*not finite") as info:
        trim(NoAir(params), 25.0, altitude_m=90000.0)
    assert info.value.residual == float("inf")
