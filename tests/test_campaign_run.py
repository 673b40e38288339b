"""Campaigns flown: determinism across worker counts, a killed worker, a run that raises, Ctrl-C, resume."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from campaign_util import ATTITUDE, attitude_on_two_workers, read_rows, spec_dict, without, write_spec

from uav_jsbsim.campaign import CampaignSpecError, campaign_from_dict, run_campaign
from uav_jsbsim.campaign.batch import run_with_comparisons
from uav_jsbsim.campaign.draws import run_seed
from uav_jsbsim.campaign.rows import TIMING_COLUMNS
from uav_jsbsim.campaign.store import RunStore
from uav_jsbsim.campaign.worker import FAULT_ENV
from uav_jsbsim.cli import main
from uav_jsbsim.mission import load_mission

#: Campaigns of real (short) flights in worker processes: end-to-end, so slow (still in CI). One worker of
#: the suite runs these and tests/test_campaign_dask.py, which share the reference campaign.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("campaign_pool")]

TIMING = (*TIMING_COLUMNS, "run_time_s")


def fly(folder: Path, d: dict, **kw):
    spec = campaign_from_dict(d, folder.parent / f"{folder.name}.toml")
    res = run_campaign(spec, folder, progress=False, **kw)
    return res, read_rows(folder / "runs.csv")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny attitude campaign flown on two local workers (flown once for this module and the Dask one)."""
    return attitude_on_two_workers(tmp_path_factory)


@pytest.fixture(scope="module")
def straight_eight(tmp_path_factory):
    """The ctrl-c tests' campaign (4 runs at each of 2 points) flown uninterrupted on two local workers:
    what each interrupted-then-resumed campaign must give back (flown once for both signals)."""
    folder = tmp_path_factory.mktemp("straight") / "straight"
    return fly(folder, spec_dict(ATTITUDE, runs=4), workers=2)[1]


def test_one_worker_and_two_give_the_same_runs_and_match_a_direct_flight(reference, tmp_path):
    _, res, rows = reference
    assert res.recorded == res.planned == 4 and res.by_status["completed"] == 4
    assert [int(r["run"]) for r in rows] == [0, 1, 2, 3]
    # The runs really differ (else a mix-up of rows could not show).
    assert len({r["attitude_ise_rad2_s"] for r in rows}) == 4
    _, rows1 = fly(tmp_path / "one_worker", ATTITUDE, workers=1)
    assert without(rows1, TIMING) == without(rows, TIMING)
    # Oracle: run 3 flown by hand from its recorded inputs, outside the campaign machinery.
    r = rows[3]
    assert int(r["seed"]) == run_seed(7, 3)
    overrides = [f"{k}={v}" for k, v in ATTITUDE["set"].items()] + [
        f"members.0.airspeed_m_s={r['members.0.airspeed_m_s']}",
        f"aircraft.truth_overrides.Cm_alpha={r['aircraft.truth_overrides.Cm_alpha']}",
        f"aircraft.truth_overrides.mass_kg={r['aircraft.truth_overrides.mass_kg']}",
        f"seed={r['seed']}",
    ]
    mission = load_mission("attitude_hold.toml", overrides)
    s = run_with_comparisons(mission, tmp_path / "by_hand", progress=False, plots=False).summary
    ise = sum(s["attitude"][a]["ise_rad2_s"] for a in ("phi", "theta", "beta"))
    assert float(r["attitude_ise_rad2_s"]) == ise
    tot = s["comparison"]["total_ise_rad2_s"]
    assert float(r["ise_ratio_classical"]) == tot["classical"] / tot["attitude_di"]
    assert r["status"] == s["status"]


@pytest.mark.slow
def test_worker_killed_mid_run_is_flown_again_exactly_once(reference, tmp_path, monkeypatch):
    _, _, ref_rows = reference
    marker = tmp_path / "killed"
    monkeypatch.setenv(FAULT_ENV, f"kill:1:{marker}:0.05")
    res, rows = fly(tmp_path / "killed_run", ATTITUDE, workers=2)
    killed_pid = int(marker.read_text())
    assert killed_pid != os.getpid()  # a worker died, not this process
    assert res.campaign["execution"]["worker_deaths"] >= 1 and res.campaign["execution"]["resubmitted"] >= 1
    assert [int(r["run"]) for r in rows] == [0, 1, 2, 3]  # none lost, none twice
    assert without(rows, TIMING) == without(ref_rows, TIMING)
    assert int(rows[1]["worker"].rsplit(":", 1)[1]) != killed_pid  # run 1 was finished by another worker


def test_untrimmable_point_is_recorded_and_left_out_of_the_rates(tmp_path, capsys):
    # 10 m/s is a valid mission value but the airframe cannot trim there: outside its envelope, not a fault.
    sweep = [{"field": "members.0.airspeed_m_s", "values": [25.0, 10.0]}]
    d = spec_dict(
        ATTITUDE, keep_logs="failures", sweep=sweep, set={**ATTITUDE["set"], "compare.controllers": []}
    )
    spec = write_spec(tmp_path, d)
    rc = main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--quiet"])
    assert rc == 0  # nothing went wrong: two runs asked for a flight condition that does not exist
    rows = read_rows(tmp_path / "out" / "runs.csv")
    assert [r["status"] for r in rows] == ["completed", "completed", "untrimmable", "untrimmable"]
    assert all(r["detail"].startswith("TrimError: trim did not converge at 10 m/s") for r in rows[2:])
    assert rows[2]["attitude_ise_rad2_s"] == ""
    agg = json.loads((tmp_path / "out" / "campaign.json").read_text())["aggregates"]
    assert agg["runs"]["by_status"]["untrimmable"] == 2
    rates = {c["name"]: c for c in agg["criteria"]}
    assert rates["completed"]["n"] == 2 and rates["completed"]["rate"] == 1.0  # the flown runs only
    assert (
        agg["points"][1]["criteria"]["all"]["n"] == 0 and agg["points"][1]["criteria"]["all"]["rate"] is None
    )
    assert "untrimmable" in (tmp_path / "out" / "report.md").read_text()
    out = capsys.readouterr().out
    assert "4 of 4 runs recorded (completed 2, untrimmable 2)" in out and "could not be trimmed" in out


def test_run_that_raises_is_recorded_and_the_campaign_goes_on(tmp_path, capsys, monkeypatch):
    marker = tmp_path / "raised"
    monkeypatch.setenv(FAULT_ENV, f"raise:2:{marker}")
    d = spec_dict(ATTITUDE, keep_logs="failures", set={**ATTITUDE["set"], "compare.controllers": []})
    spec = write_spec(tmp_path, d)
    rc = main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--quiet"])
    assert rc == 1  # a run ended in error
    rows = read_rows(tmp_path / "out" / "runs.csv")
    assert [r["status"] for r in rows] == ["completed", "completed", "error", "completed"]
    assert rows[2]["detail"].startswith("RuntimeError: fault injected into run 2")
    assert rows[2]["attitude_ise_rad2_s"] == ""
    kept = sorted(p.name for p in (tmp_path / "out" / "runs").iterdir())
    assert kept == ["run_00002"]  # failures only
    assert "RuntimeError" in (tmp_path / "out" / "runs" / "run_00002" / "error.txt").read_text()
    rates = {
        c["name"]: c
        for c in json.loads((tmp_path / "out" / "campaign.json").read_text())["aggregates"]["criteria"]
    }
    assert rates["completed"]["n"] == 4 and rates["completed"]["passed"] == 3  # an error is a failed trial
    out = capsys.readouterr().out
    assert "4 of 4 runs recorded (completed 3, error 1)" in out


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_keeps_the_finished_runs_and_resume_completes(tmp_path, signum, straight_eight):
    d = spec_dict(ATTITUDE, runs=4)
    spec = write_spec(tmp_path, d)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "uav_jsbsim", "campaign", str(spec), "--out", str(out), "--workers", "1",
           "--quiet"]  # fmt: skip
    # As from a terminal: Ctrl-C acts on the campaign. (A process started with SIGINT ignored, like a
    # background job of a non-interactive shell, keeps ignoring it, as POSIX programs do.)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, JSBSIM_DEBUG="0"), preexec_fn=_sigint_default)  # fmt: skip
    runs_csv = out / "runs.csv"
    t0 = time.monotonic()
    while not (runs_csv.is_file() and len(runs_csv.read_text().splitlines()) >= 3):  # header + 2 runs
        # a guard against a hang, not a time limit: a cold kernel cache on a loaded machine takes minutes
        if proc.poll() is not None or time.monotonic() - t0 > 900:
            proc.kill()
            _, err = proc.communicate(timeout=60)
            pytest.fail(f"two runs were not recorded (exit code {proc.returncode}): {err}")
        time.sleep(0.05)
    proc.send_signal(signum)  # to the campaign's own process, as Ctrl-C or `kill` would
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "--resume" in err and "Traceback" not in err
    rows = read_rows(runs_csv)
    assert 2 <= len(rows) < 8
    assert [int(r["run"]) for r in rows] == sorted({int(r["run"]) for r in rows})
    assert all(r["status"] == "completed" for r in rows)
    partial = json.loads((out / "campaign.json").read_text())
    assert partial["execution"]["interrupted"] and partial["aggregates"]["runs"]["recorded"] == len(rows)
    assert "incomplete" in (out / "report.md").read_text()
    # Carry on: only the missing runs fly, and the result is what one uninterrupted campaign gives.
    res, rows_all = fly(out, d, workers=2, resume=True)
    assert res.flown_now == 8 - len(rows) and res.recorded == 8
    assert without(rows_all, TIMING) == without(straight_eight, TIMING)


@pytest.mark.slow
def test_resume_flies_only_missing_runs_and_drops_a_cut_row(reference, tmp_path):
    src, _, ref_rows = reference
    out = tmp_path / "resumed"
    shutil.copytree(src, out)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    # Runs 1 and 3 missing, and a row cut off in the middle (the process died while writing it).
    (out / "runs.csv").write_text(lines[0] + lines[1] + lines[3] + lines[4][:25])
    res, rows = fly(out, ATTITUDE, workers=2, resume=True)
    assert res.flown_now == 2
    assert without(rows, TIMING) == without(ref_rows, TIMING)


@pytest.mark.parametrize(
    ("changes", "words"),
    [({"seed": 8}, "differs at 'seed'"), ({"runs": 3}, "differs at 'runs'"),
     ({"set": {**ATTITUDE["set"], "mpc.horizon": 7}}, "differs at 'set.mpc.horizon'")],
)  # fmt: skip
def test_resume_with_another_spec_is_refused(reference, tmp_path, changes, words):
    src, _, _ = reference
    out = tmp_path / "other"
    shutil.copytree(src, out)
    before = (out / "runs.csv").read_text()
    with pytest.raises(CampaignSpecError, match="--resume") as err:
        fly(out, spec_dict(ATTITUDE, **changes), resume=True)
    assert words in str(err.value)
    assert (out / "runs.csv").read_text() == before


def test_out_folder_rules(reference, tmp_path):
    src, _, _ = reference
    with pytest.raises(CampaignSpecError, match="already holds a campaign; add --resume"):
        fly(src, ATTITUDE)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(CampaignSpecError, match="not empty and holds no campaign"):
        fly(busy, ATTITUDE)
    assert sorted(p.name for p in busy.iterdir()) == ["notes.txt"]
    # Two campaigns never write into one folder at once.
    spec = campaign_from_dict(ATTITUDE, tmp_path / "x.toml").resolved()
    first = RunStore(tmp_path / "locked", ["run", "status"], spec, resume=False)
    try:
        with pytest.raises(CampaignSpecError, match="another campaign is writing there now"):
            RunStore(tmp_path / "locked", ["run", "status"], spec, resume=True)
    finally:
        first.close()
