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
    assert (not s["passed"] and "x_m" in s["failed_columns"]) or "y_m" in s["failed_columns"]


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
    r = run_cli("trim", "--backend", "twin", "--airspeed", "6", cwd=tmp_path)  # out of range: refused
    assert r.returncode == 2 and "--airspeed: must be within [10, 60] m/s" in r.stderr
    r = run_cli("trim", "--airspeed", "-3", cwd=tmp_path)
    assert r.returncode == 2 and "--airspeed" in r.stderr
