"""Issue 7: every setting honoured or refused, no traceback, no lost log.

Each case here failed (silently accepted, crashed, or lost data) before the
composition root / registry / typed-section rework.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.cli import main
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.outdir import OutDirError, claim_out_dir
from uav_jsbsim.sim.runner import ExitStatus, run_mission

TWIN = ["sim.backend=twin", "logging.plots=false"]


def refused(mission: str, overrides: list[str], needle: str) -> str:
    with pytest.raises(UserError) as exc:
        load_mission(mission, overrides)
    msg = str(exc.value)
    assert needle in msg, msg
    assert "\n" not in msg
    return msg


# -- settings accepted and then ignored or half-honoured ---------------------------------------


def test_mpc_settings_live_in_mpc_only():
    refused("waypoints.toml", ["controller.gains.horizon=200"], "write mpc.horizon instead")
    refused("waypoints.toml", ["controller.gains.ts_s=0.01"], "MPC settings live in [mpc]")
    refused("waypoints.toml", ["mpc.ts_s=0.0075"], "whole multiple of sim.dt_s")
    refused("waypoints.toml", ["controller.gains.input_delay_s=1e9"], "backend's own")


def test_mpc_ts_is_the_preview_spacing(tmp_path):
    from uav_jsbsim.sim.assemble import assemble

    m = load_mission("rate_tracking.toml", [*TWIN, "mpc.ts_s=0.01", "mpc.horizon=30"])
    sim, _ = assemble(m, tmp_path)
    refs = sim.references
    # 30 planned steps + the latency shift (round(0.005 / 0.01) = 0 here) columns of preview, 10 ms apart
    assert sim.controller.preview_steps == refs.reference.rates_rad_s.shape[1] - 1
    np.testing.assert_allclose(np.diff(refs.offsets_s), 0.01)
    assert sim.controller.ts_s == 0.01 and sim.controller.horizon == 30


def test_per_axis_gains_and_solver_options_reach_the_controller(tmp_path):
    from uav_jsbsim.sim.assemble import assemble

    m = load_mission(
        "rate_tracking.toml",
        [*TWIN, "controller.kind=di", "controller.gains.k_rate_1_s=[20.0, 15.0, 10.0]"],
    )
    sim, _ = assemble(m, tmp_path / "a")
    np.testing.assert_array_equal(sim.controller.k_rate_1_s, [20.0, 15.0, 10.0])
    m = load_mission(
        "rate_tracking.toml", [*TWIN, "mpc.solver_options.iter_limit=123", "mpc.w_rate=[1.0, 2.0, 3.0]"]
    )
    sim, _ = assemble(m, tmp_path / "b")
    core = sim.controller.core
    assert core._axes[0].model.settings["iter_limit"] == 123
    np.testing.assert_array_equal(core.w_rate, [1.0, 2.0, 3.0])
    refused("rate_tracking.toml", ["mpc.solver_options.no_such_option=1"], "no setting(s) no_such_option")
    refused("rate_tracking.toml", ['mpc.solver="closed_form"', "mpc.solver_options.iter_limit=1"], "takes no")


def test_airspeed_reference_on_waypoints_is_refused_not_flickering():
    refused(
        "waypoints.toml",
        ['reference.airspeed={shape="constant", amplitude=20.0}'],
        "remove reference.airspeed",
    )


def test_controller_kind_must_fit_the_reference_kind():
    refused("waypoints.toml", ["controller.kind=classical"], "cannot follow reference.kind = 'waypoints'")
    refused("waypoints.toml", ["controller.kind=attitude_di"], "cannot follow")
    refused("rate_tracking.toml", ["controller.kind=classical"], "cannot follow reference.kind = 'rates'")
    refused("attitude_hold.toml", ['compare.controllers=["di"]'], "compare.controllers[0]")
    refused("waypoints.toml", ["controller.kind=nope"], "is not a controller kind; use one of di_mpc")


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["members.1.leader=1"], "is not another member's index"),
        (["members.0.leader=1", "members.0.slot_offset_m=[0.0, -50.0, 0.0]"], "form a cycle"),
        (['members.1.name="master"'], "also members[0]'s name"),
        (["members.1.slot_offset_m=[0.0, 0.0, 0.0]"], "closer to its leader"),
        (["members.1.initial_position_m=[50.0, 50.0, -50.0]"], "starts 0.00 m from members[0]"),
        (["members.0.waypoints_m=[[1050.0, 1050.0, 2000.0]]"], "above the ground"),
        (["members.0.waypoints_m=[[1050.0, 1050.0, -1e7]]"], "at most 10000 m"),
        (["obstacles.0.position_m=[50.0, 60.0, -50.0]"], "inside its safety_radius_m"),
        (['formation.obstacle_avoiders="leeder"'], "'leeder' is not allowed"),
        (["members.1.leader=-1"], "leader"),
        (["sim.dt_s=1e-9"], "sim.dt_s must be within"),
        (["sim.duration_s=1e-9"], "sim.duration_s must be within"),
        (["sim.duration_s=1e9"], "sim.duration_s must be within"),
        (["mpc.horizon=2000"], "mpc.horizon must be within [1, 400]"),
        (["sim.h_ref_m=1e6"], "sim.h_ref_m must be within"),
        (["members.0.initial_position_m=[0.0, 0.0, -1e7]"], "at most 10000 m"),
        (["members.0.airspeed_m_s=1e-300"], "airspeed_m_s must be within [10, 60]"),
        (["sim.temperature_offset_K=-300"], "sim.temperature_offset_K must be within"),
        (['sim.earth="wgs84"', "sim.backend=twin"], "needs sim.backend = 'jsbsim'"),
        (["sim.lat0_deg=91.0"], "sim.lat0_deg must be within [-90, 90]"),
        (['logging.flightgear="5500"'], "sim.earth = 'wgs84'"),
        (['logging.export=["tacview"]'], "logging.export[0] = 'tacview' is not a replay format"),
        (['sim.twin_integrator="rk4"'], "applies to sim.backend = 'twin'"),
        (["members.0.slot_offset_m=[1.0, 2.0, 3.0]"], "leader and slot_offset_m go together"),
        (["seed=-1"], "seed must be within"),
    ],
)
def test_geometry_and_bounds_are_refused_before_flying(overrides, needle):
    refused("formation_obstacle.toml", overrides, needle)


def test_a_mission_path_is_never_silently_replaced(tmp_path, capsys):
    assert main(["run", "nosuchdir/formation_obstacle.toml", "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", "waypoints.toml", "--out", "", "--quiet"]) == 2
    assert "--out is empty" in capsys.readouterr().err


def test_classical_attitude_logs_no_phantom_rate_references(tmp_path):
    m = load_mission("attitude_hold.toml", [*TWIN, "controller.kind=classical", "compare.controllers=[]",
                                            "sim.duration_s=1"])  # fmt: skip
    res = run_mission(m, tmp_path)
    log = pd.read_csv(tmp_path / "log.csv")
    assert "p_ref_rad_s" not in log and "mpc_status" not in log
    assert {"phi_ref_rad", "theta_ref_rad", "beta_ref_rad"} <= set(log.columns)
    assert set(res.summary["metrics"]["tracking"]) == {"phi_rad", "theta_rad", "beta_rad", "vt_m_s"}


def test_a_run_cut_short_says_timed_out_and_exits_1(tmp_path, capsys):
    code = main(["run", "waypoints.toml", "--out", str(tmp_path / "o"), "--quiet", "--backend", "twin",
                 "--set", "sim.duration_s=2", "--set", "logging.plots=false"])  # fmt: skip
    assert code == 1
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["status"] == "timed_out" and "waypoints passed 0: 0/2" in s["detail"]


def test_member_names_name_the_log_rows(tmp_path):
    m = load_mission("formation_obstacle.toml", [*TWIN, "sim.duration_s=0.5"])
    run_mission(m, tmp_path)
    log = pd.read_csv(tmp_path / "log.csv")
    assert list(pd.unique(log.member)) == ["master", "slave"]


# -- mission files --------------------------------------------------------------------------------


def _write(tmp_path: Path, data: bytes) -> Path:
    p = tmp_path / "m.toml"
    p.write_bytes(data)
    return p


def test_mission_file_encodings(tmp_path):
    from uav_jsbsim.paths import missions_dir

    text = (missions_dir() / "waypoints.toml").read_text()
    assert load_mission(_write(tmp_path, b"\xef\xbb\xbf" + text.encode())).name == "waypoints"  # BOM ok
    with pytest.raises(UserError, match="not UTF-8"):
        load_mission(_write(tmp_path, ("# caf\u00e9\n" + text).encode("latin-1")))
    with pytest.raises(UserError, match="nested too deeply"):
        load_mission(_write(tmp_path, b"x = " + b"[" * 5000 + b"]" * 5000))
    with pytest.raises(UserError, match="nested too deeply"):
        load_mission("waypoints.toml", ["sim.dt_s=" + "[" * 5000 + "]" * 5000])
    with pytest.raises(UserError, match="is not a file"):
        load_mission(tmp_path)


# -- output folders -------------------------------------------------------------------------------


def test_out_folder_rules(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutDirError, match="is a file"):
        claim_out_dir(f)
    with pytest.raises(OutDirError, match="is a file, so no folder"):
        claim_out_dir(f / "sub")
    with claim_out_dir(tmp_path / "run") as first:
        with pytest.raises(OutDirError, match="in use by another run"):
            claim_out_dir(tmp_path / "run", overwrite=True)
        (first.path / "log.csv").write_text("old")
    with pytest.raises(OutDirError, match="not empty"):
        claim_out_dir(tmp_path / "run")
    with claim_out_dir(tmp_path / "run", overwrite=True) as again:
        assert not (again.path / "log.csv").exists()  # old outputs never mixed with new
    foreign = tmp_path / "home"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(OutDirError, match="no uav-jsbsim run wrote"):
        claim_out_dir(foreign, overwrite=True)
    assert (foreign / "thesis.tex").read_text() == "precious"


def test_unwritable_out_folder():
    # CI runs as root, who may write almost anywhere; /proc refuses even root.
    with pytest.raises(OutDirError, match="cannot create the folder"):
        claim_out_dir("/proc/uav-jsbsim-test/run")


class FullDevice:
    """A text stream that fails like a full disk after ``n_ok`` writes."""

    def __init__(self, n_ok: int) -> None:
        self.n_ok, self.closed, self.data = n_ok, False, []

    def write(self, s: str) -> int:
        if self.n_ok <= 0:
            raise OSError(28, "No space left on device")
        self.n_ok -= 1
        self.data.append(s)
        return len(s)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True


def test_full_device_during_the_run_is_status_error_with_summary(tmp_path):
    m = load_mission("waypoints.toml", [*TWIN, "sim.duration_s=3", "logging.every_n_steps=1"])
    stream = FullDevice(n_ok=1)  # the header only
    res = run_mission(m, tmp_path, log_stream=stream)
    assert res.status is ExitStatus.ERROR and "No space left" in res.summary["detail"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "error"


def test_log_is_flushed_at_least_once_per_second(tmp_path, monkeypatch):
    from uav_jsbsim.sim import logger as logger_mod
    from uav_jsbsim.sim.logger import CsvLogger, LogSchema

    clock = [0.0]
    monkeypatch.setattr(logger_mod.time, "monotonic", lambda: clock[0])
    s = LogSchema()
    s.add("v", ["v"])
    lg = CsvLogger(tmp_path / "log.csv", s, ["a"], flush_rows=10_000)
    for k in range(5):
        lg.block(1)[:] = [k, 0, k]
        clock[0] += 0.3
    # 1.2 s of wall time passed with 5 rows: at least the first 4 are on disk, whole lines only
    lines = (tmp_path / "log.csv").read_text().splitlines()
    assert len(lines) - 1 >= 4 and all(line.count(",") == 2 for line in lines)
    lg.close()
    assert len((tmp_path / "log.csv").read_text().splitlines()) == 6


# -- signals (real processes) ---------------------------------------------------------------------


def _start(tmp_path: Path, *extra: str) -> subprocess.Popen:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "uav_jsbsim", "run", "formation_obstacle.toml", "--out", str(out), "--quiet",
           "--backend", "twin", "--set", "logging.every_n_steps=1", "--set", "logging.plots=false",
           *extra]  # fmt: skip
    env = {**os.environ, "JSBSIM_DEBUG": "0"}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _wait_for_rows(path: Path, proc: subprocess.Popen, n_lines: int, timeout_s: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if path.is_file() and path.read_text().count("\n") > n_lines:
            return
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.2)
    raise AssertionError("the run did not start logging")


@pytest.mark.slow  # a real run in a child process
def test_sigterm_writes_summary_interrupted_and_keeps_every_row(tmp_path):
    proc = _start(tmp_path)
    log = tmp_path / "out" / "log.csv"
    _wait_for_rows(log, proc, 200)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIGTERM" in s["detail"]
    df = pd.read_csv(log)
    # every tick flown is logged (every_n_steps = 1): two rows per tick up to the interrupt
    # (the tick being flown when the signal came is logged if its row was already written)
    assert len(df) == s["rows_logged"] and len(df) in (2 * s["steps"], 2 * (s["steps"] + 1))
    assert df.t_s.max() == pytest.approx(s["sim_time_s"])


@pytest.mark.slow  # a real run in a child process
def test_sigkill_loses_at_most_the_last_second_and_no_row_is_malformed(tmp_path):
    # logging every 20th tick, a block of rows fills in seconds: only the once-a-second flush puts
    # rows on disk in between, so the file must grow at least about once a second until the kill
    proc = _start(tmp_path, "--set", "logging.every_n_steps=20")
    log = tmp_path / "out" / "log.csv"
    _wait_for_rows(log, proc, 5)
    grew_at = [time.monotonic()]
    lines_seen = log.read_text().count("\n")
    while time.monotonic() - grew_at[0] < 3.5:
        n_lines = log.read_text().count("\n")
        if n_lines > lines_seen:
            grew_at.append(time.monotonic())
            lines_seen = n_lines
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before the kill"
    proc.kill()
    killed_at = time.monotonic()
    proc.communicate(timeout=60)
    # at most the last second of rows was only in memory (a margin of 0.6 s for a loaded machine)
    waits = np.diff([*grew_at, killed_at])
    assert len(grew_at) >= 3 and waits.max() < 1.6, waits
    text = log.read_text()
    lines = text.split("\n")
    complete, tail = lines[:-1], lines[-1]
    header = complete[0].split(",")
    assert all(len(line.split(",")) == len(header) for line in complete[1:])  # no malformed row
    assert tail == "" or len(tail.split(",")) <= len(header)  # at most one torn line, which read_log drops
    from uav_jsbsim.sim.logger import read_log

    df, torn = read_log(log)
    assert len(df) == len(complete) - 1 and torn == (tail != "")


def test_guidance_airspeed_is_not_a_setting_the_laws_ignore():
    # The member's airspeed_m_s is the reference; a [guidance] airspeed was accepted and ignored.
    refused("waypoints.toml", ["guidance.airspeed_m_s=30"], "unknown key guidance.airspeed_m_s")
    refused("waypoints.toml", ["guidance.g_m_s2=9.7"], "unknown key guidance.g_m_s2")


def test_signals_are_held_while_outputs_are_written():
    from uav_jsbsim.sim.loop import deferred_signals

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with deferred_signals() as arrived:
        assert signal.getsignal(signal.SIGINT) not in before  # held by the block's own handler
        os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C while summary and plots are written
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
    assert arrived == [signal.SIGINT, signal.SIGTERM]  # recorded, not raised mid-write
    # and the handlers restored to what they were (whatever the test process had)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


@pytest.mark.slow  # a real run in a child process
def test_two_runs_into_one_folder_the_second_is_refused(tmp_path, capsys):
    proc = _start(tmp_path)
    try:
        _wait_for_rows(tmp_path / "out" / "log.csv", proc, 10)
        code = main(["run", "waypoints.toml", "--out", str(tmp_path / "out"), "--overwrite", "--quiet"])
        assert code == 2 and "in use by another run" in capsys.readouterr().err
    finally:
        proc.kill()
        proc.communicate(timeout=60)


@pytest.mark.parametrize("backend", ["twin", "jsbsim"])
def test_truth_mass_override_is_flown_by_both_backends(backend):
    from uav_jsbsim.sim.assemble import build_backend
    from uav_jsbsim.state import N_STATE, VT

    nominal = build_backend(load_mission("waypoints.toml", [f"sim.backend={backend}"]))
    heavy = build_backend(
        load_mission("waypoints.toml", [f"sim.backend={backend}", "aircraft.truth_overrides.mass_kg=15.0"])
    )
    try:
        m0 = nominal.params.mass_kg
        assert m0 != 15.0
        if backend == "jsbsim":  # the mass JSBSim itself flies (it loads a rewritten copy of the file)
            assert heavy.read_property(0, "inertia/mass-slugs") * 14.593902937206364 == pytest.approx(15.0)
            assert nominal.read_property(0, "inertia/mass-slugs") * 14.593902937206364 == pytest.approx(m0)
        # Level, wings level, alpha = beta = theta = 0 and full throttle: gravity has no component along
        # the wind axis, so V_T_dot = (thrust - drag) / m (eq. 3) and the mass flown is m0 * f0 / f.
        x = np.zeros((1, N_STATE))
        x[0, VT], x[0, 2] = 25.0, -50.0
        u = np.array([[0.0, -0.05, 0.0, 1.0]])
        f0, f = nominal.derivatives(x, u)[0, VT], heavy.derivatives(x, u)[0, VT]
        assert abs(f0) > 0.1
        assert m0 * f0 / f == pytest.approx(15.0, rel=1e-6)
    finally:
        nominal.close()
        heavy.close()
    refused("waypoints.toml", ["aircraft.truth_overrides.mass_kg=-1"], "aircraft.truth_overrides.mass_kg")
    refused("waypoints.toml", ["aircraft.onboard_overrides.nope=1"], "aircraft.onboard_overrides.nope")


def test_mpc_settings_that_would_make_the_qp_singular_are_refused():
    refused("waypoints.toml", ["mpc.ts_s=1e-300"], "whole multiple of sim.dt_s")
    refused("waypoints.toml", ["mpc.w_rate=1e-300"], "mpc.w_rate must be within (1e-06, 1e+06]")
    refused("waypoints.toml", ["mpc.w_input=1e300"], "mpc.w_input must be within [0, 1e+06]")
