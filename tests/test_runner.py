"""The runner: lockstep order, exit statuses, incremental log, determinism."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.control.base import STATUS_FALLBACK
from uav_jsbsim.mission import load_mission, mission_from_dict
from uav_jsbsim.sim.runner import ExitStatus, run_mission

REQUIRED = [
    "t_s", "member", "x_m", "y_m", "z_m", "vt_m_s", "alpha_rad", "beta_rad", "phi_rad", "theta_rad",
    "psi_rad", "p_rad_s", "q_rad_s", "r_rad_s", "aileron_rad", "elevator_rad", "rudder_rad", "throttle",
    "p_ref_rad_s", "q_ref_rad_s", "r_ref_rad_s", "mpc_solve_time_s", "mpc_iterations", "mpc_status",
]  # fmt: skip


def two_member_mission(backend="twin", **sim):
    d = {
        "name": "pair",
        "sim": {"backend": backend, "duration_s": 3.0, **sim},
        "reference": {"kind": "waypoints"},
        "logging": {"every_n_steps": 1, "plots": False},
        "members": [
            {"initial_position_m": [0.0, 0.0, -50.0], "waypoints_m": [[2000.0, 300.0, -50.0]]},
            {"initial_position_m": [0.0, 60.0, -50.0], "waypoints_m": [[2000.0, 360.0, -80.0]]},
        ],
    }
    return mission_from_dict(d)


class Recorder:
    """Wraps a controller; remembers the states it was given at every tick."""

    def __init__(self, inner):
        self.inner = inner
        self.seen = []
        self.commands = []

    def reset(self, x0, u_trim):
        self.inner.reset(x0, u_trim)

    def step(self, t, x, ref):
        self.seen.append(x.copy())
        u, info = self.inner.step(t, x, ref)
        self.commands.append(u.copy())
        return u, info


class SpyBackend:
    """Wraps a backend; remembers every command it stepped with."""

    def __init__(self, inner):
        self.inner = inner
        self.stepped_with = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, u):
        self.stepped_with.append(np.array(u, copy=True))
        return self.inner.step(u)


def test_lockstep_every_member_sees_the_same_tick(tmp_path):
    from uav_jsbsim.sim.assemble import build_backend, build_mission_controller

    m = two_member_mission(duration_s=1.0)
    backend = SpyBackend(build_backend(m))
    ctrl = Recorder(build_mission_controller(m, backend))
    res = run_mission(m, tmp_path, backend=backend, controller=ctrl)
    assert res.status is ExitStatus.TIMED_OUT  # 1 s is too short for the waypoints: said so
    log = pd.read_csv(tmp_path / "log.csv")
    seen = np.array(ctrl.seen)  # (ticks, N, 12)
    # The controller at tick k saw exactly the logged states of tick k for *both* members ...
    for member, name in enumerate(m.member_names()):
        lm = log[log.member == name].sort_values("t_s")
        np.testing.assert_allclose(seen[:, member, 0], lm.x_m.to_numpy(), atol=1e-5)
        np.testing.assert_allclose(seen[:, member, 3], lm.vt_m_s.to_numpy(), atol=1e-8)
    # ... and the command of tick k is what the physics stepped with from tick k.
    cmds = np.array(ctrl.commands)[: len(backend.stepped_with)]
    np.testing.assert_array_equal(cmds, np.array(backend.stepped_with))


def test_member_coupling_goes_only_through_same_tick_states():
    # Member 0's command is a function of the tick's states: with the swarm rules
    # off, moving member 1 leaves it unchanged; with attraction on (d > d_max),
    # it changes, and only through member 1's state at this tick.
    import dataclasses

    from uav_jsbsim.sim.references import GuidanceLaws

    x = np.zeros((2, 12))
    x[:, 3] = 25.0
    x[1, 1] = 60.0
    x_far = x.copy()
    x_far[1, 0] += 500.0
    off = {"enable_attraction": False, "enable_alignment": False, "enable_repulsion": False}
    from uav_jsbsim.guidance.pipeline import FormationParams

    m_off = dataclasses.replace(two_member_mission(), formation=FormationParams(**off))
    r0, _, _ = GuidanceLaws(m_off).update(0.0, x)
    r1, _, _ = GuidanceLaws(m_off).update(0.0, x_far)
    np.testing.assert_array_equal(r0[0], r1[0])
    m_on = two_member_mission()
    a0, _, _d0 = GuidanceLaws(m_on).update(0.0, x)
    a1, _, d1 = GuidanceLaws(m_on).update(0.0, x_far)
    assert not np.allclose(a0[0], a1[0]) and bool(d1["law_attraction"][0])
    # Same states, fresh laws: same commands (no hidden dependence on anything else).
    np.testing.assert_array_equal(GuidanceLaws(m_on).update(0.0, x_far)[0], a1)


def test_log_has_the_issue_columns_and_summary(tmp_path):
    m = load_mission("waypoints.toml", ["sim.backend=twin", "sim.duration_s=2", "logging.plots=false"])
    res = run_mission(m, tmp_path)
    log = pd.read_csv(tmp_path / "log.csv")
    assert set(REQUIRED) <= set(log.columns)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "timed_out" and s["controller"] == "di_mpc"
    # statistics count every member and control tick (401 ticks), not the logged rows (every 4th)
    assert res.summary["metrics"]["mpc"]["member_steps"] == 401 and len(log) == 101


@pytest.mark.parametrize("backend", ["twin", "jsbsim"])
def test_same_mission_same_log(backend, tmp_path):
    m = load_mission(
        "formation_obstacle.toml",
        [f"sim.backend={backend}", "sim.duration_s=3", "logging.solve_time=false", "logging.plots=false",
         "logging.every_n_steps=1"],
    )  # fmt: skip
    run_mission(m, tmp_path / "a")
    run_mission(m, tmp_path / "b")
    a = (tmp_path / "a" / "log.csv").read_bytes()
    b = (tmp_path / "b" / "log.csv").read_bytes()
    assert a == b and len(a) > 10_000


def test_crash_into_terrain_is_reported(tmp_path):
    d = {
        "name": "dive",
        "sim": {"backend": "twin", "duration_s": 30.0, "h_ref_m": 1000.0, "ground_altitude_m": 980.0},
        "controller": {"kind": "di"},
        "reference": {"kind": "rates", "q": {"shape": "step", "amplitude": -0.3, "start_s": 0.5}},
        "logging": {"plots": False},
        "members": [{"initial_position_m": [0.0, 0.0, 0.0]}],
    }
    res = run_mission(mission_from_dict(d), tmp_path)
    assert res.status is ExitStatus.CRASHED and "ground" in res.summary["detail"]
    log = pd.read_csv(tmp_path / "log.csv")
    assert (1000.0 - log.z_m).min() <= 980.0 + 1e-6  # the last row is the impact
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "crashed"


class NaNAfter:
    """A backend whose member 0 goes NaN after t_nan_s."""

    def __init__(self, inner, t_nan_s):
        self.inner, self.t_nan_s = inner, t_nan_s

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, u):
        x = self.inner.step(u)
        if self.inner.time_s > self.t_nan_s:
            x[0, 4] = np.nan
        return x


def test_divergence_is_reported(tmp_path):
    from uav_jsbsim.sim.assemble import build_backend

    m = load_mission("waypoints.toml", ["sim.backend=twin", "sim.duration_s=2", "logging.plots=false"])
    res = run_mission(m, tmp_path, backend=NaNAfter(build_backend(m), 0.5))
    assert res.status is ExitStatus.DIVERGED
    assert pd.read_csv(tmp_path / "log.csv").t_s.max() == pytest.approx(0.505, abs=0.03)


class Wrapped:
    """A controller wrapper that edits what the inner one returns (or raises) from t_from_s on."""

    def __init__(self, inner, t_from_s, action):
        self.inner, self.t_from_s, self.action = inner, t_from_s, action
        self.dt_s = inner.dt_s
        self.preview_steps = inner.preview_steps

    def reset(self, x0, u_trim):
        self.inner.reset(x0, u_trim)

    def step(self, t, x, ref):
        u, info = self.inner.step(t, x, ref)
        if t >= self.t_from_s:
            self.action(info)
        return u, info


def _with_controller(m, action, t_from_s):
    from uav_jsbsim.sim.assemble import build_backend, build_mission_controller

    backend = build_backend(m)
    return backend, Wrapped(build_mission_controller(m, backend), t_from_s, action)


def test_solver_failure_ends_the_run_with_fallbacks_logged(tmp_path):
    m = load_mission("waypoints.toml", ["sim.backend=twin", "sim.duration_s=5", "sim.max_solver_failures=50",
                                        "logging.plots=false", "logging.every_n_steps=1"])  # fmt: skip

    def fail(info):
        info.status[:] = STATUS_FALLBACK

    backend, ctrl = _with_controller(m, fail, 0.2 + 1e-9)
    res = run_mission(m, tmp_path, backend=backend, controller=ctrl)
    assert res.status is ExitStatus.SOLVER_FAILURE and "50 consecutive" in res.summary["detail"]
    log = pd.read_csv(tmp_path / "log.csv")
    assert (log.mpc_status == STATUS_FALLBACK).sum() == 50


def test_interrupted_run_keeps_what_it_flew(tmp_path):
    m = load_mission("waypoints.toml", ["sim.backend=jsbsim", "sim.duration_s=10", "logging.plots=false",
                                        "logging.every_n_steps=1"])  # fmt: skip

    def interrupt(info):
        raise KeyboardInterrupt

    backend, ctrl = _with_controller(m, interrupt, 1.5 - 1e-9)
    res = run_mission(m, tmp_path, backend=backend, controller=ctrl)
    assert res.status is ExitStatus.INTERRUPTED
    log = pd.read_csv(tmp_path / "log.csv")
    assert log.t_s.max() == pytest.approx(1.495, abs=1e-9)  # every tick before the interrupt
    assert np.isfinite(log[[c for c in REQUIRED if c != "member"]].to_numpy(dtype=float)).all()
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "interrupted"


def test_an_exception_in_flight_is_status_error_with_the_log_kept(tmp_path):
    m = load_mission("waypoints.toml", ["sim.backend=twin", "sim.duration_s=3", "logging.plots=false",
                                        "logging.every_n_steps=1"])  # fmt: skip

    def boom(info):
        raise RuntimeError("controller blew up")

    backend, ctrl = _with_controller(m, boom, 1.0 - 1e-9)
    res = run_mission(m, tmp_path, backend=backend, controller=ctrl)
    assert res.status is ExitStatus.ERROR and "controller blew up" in res.summary["detail"]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "error" and "RuntimeError" in s["detail"]
    assert pd.read_csv(tmp_path / "log.csv").t_s.max() == pytest.approx(0.995, abs=1e-9)


@pytest.mark.slow  # the whole waypoint mission on the rotating earth
def test_waypoints_on_the_rotating_wgs84_earth(tmp_path):
    m = load_mission(
        "waypoints.toml",
        ['sim.earth="wgs84"', "sim.lat0_deg=47.0", "sim.lon0_deg=8.0", "logging.plots=false"],
    )
    res = run_mission(m, tmp_path)
    assert res.status is ExitStatus.COMPLETED
    rows = res.summary["metrics"]["waypoints"]["uav1"]
    assert all(r["reached"] for r in rows)
    log = pd.read_csv(tmp_path / "log.csv")
    assert log.x_m.iloc[0] == pytest.approx(100.0, abs=1e-3)  # mission frame held on the ellipsoid


def test_constrained_mpc_flies_the_qp_path_and_solvers_agree(tmp_path):
    # A tight virtual-input bound makes the unconstrained optimum infeasible at
    # every square-wave edge: the QP is solved in flight, and DAQP and OSQP fly
    # the same aircraft to within their tolerances.
    logs = {}
    for solver in ("daqp", "osqp"):
        m = load_mission(
            "rate_tracking.toml",
            ["sim.duration_s=6", "mpc.v_max_rad_s2=2.0", "mpc.rate_max_rad_s=0.31", f'mpc.solver="{solver}"',
             "logging.plots=false"],
        )  # fmt: skip
        res = run_mission(m, tmp_path / solver)
        assert res.status is ExitStatus.COMPLETED
        counts = res.summary["metrics"]["mpc"]["status_counts"]
        assert counts.get("solved", 0) > 20 and counts.get("fallback", 0) == 0
        logs[solver] = pd.read_csv(tmp_path / solver / "log.csv")
    for col in ("p_rad_s", "q_rad_s", "aileron_rad", "elevator_rad"):
        assert np.max(np.abs(logs["daqp"][col] - logs["osqp"][col])) < 1e-6
    assert logs["daqp"].p_rad_s.abs().max() <= 0.31 + 1e-3  # the rate bound holds in flight


# -- SIGTERM at 50 moments of a run (real processes) -----------------------------------------------

#: Forks one CLI run per moment from a process whose kernels are loaded (a child starts in
#: milliseconds), waits until the child's log exists (its first tick), then a delay, and sends
#: SIGTERM; prints one JSON line per run.
_SIGTERM_HARNESS = r"""
import json, os, signal, sys, time
from pathlib import Path
from uav_jsbsim.cli import main

root, delays = Path(sys.argv[1]), json.loads(sys.argv[2])

def argv(out, every):
    return ["run", "formation_obstacle.toml", "--out", str(out), "--quiet", "--backend", "twin",
            "--set", f"logging.every_n_steps={every}", "--set", "logging.plots=false"]

main([*argv(root / "warm", 1), "--set", "sim.duration_s=0.1"])  # loads every kernel in this process
for k, delay in enumerate(delays):
    out = root / f"run{k:02d}"
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            code = main(argv(out, 1 if k % 2 == 0 else 3))
        finally:
            os._exit(code)
    t0 = time.monotonic()
    while not (out / "log.csv").exists() and time.monotonic() - t0 < 60:
        time.sleep(0.0005)
    time.sleep(delay)
    os.kill(pid, signal.SIGTERM)
    _, status = os.waitpid(pid, 0)
    print(json.dumps({"run": k, "every": 1 if k % 2 == 0 else 3, "code": os.waitstatus_to_exitcode(status)}))
"""


def _check_interrupted_run(out, every: int, dt_s: float) -> float:
    """One SIGTERM-ed run: interrupted, every logged row kept; returns the time it ended at (s)."""
    from uav_jsbsim.sim.logger import read_log

    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIGTERM" in s["detail"], s["detail"]
    df, torn = read_log(out / "log.csv")
    assert torn == 0 and len(df) == s["rows_logged"] == 2 * df.t_s.nunique()
    ticks = np.unique(np.round(df.t_s.to_numpy() / dt_s).astype(int))
    # every n-th tick from 0, then the tick the signal ended (logged even if off the grid)
    assert (ticks[:-1] == every * np.arange(len(ticks) - 1)).all()
    if len(ticks) > 1:
        assert 0 < ticks[-1] - ticks[-2] <= every
    assert df.t_s.iloc[-1] == pytest.approx(s["sim_time_s"], abs=1e-9) and ticks[-1] == s["steps"]
    assert (df.groupby("t_s").member.apply(sorted).apply(tuple) == ("master", "slave")).all()
    return s["sim_time_s"]


@pytest.mark.slow  # 50 short runs in child processes (about a minute on 2 cores)
def test_sigterm_at_50_moments_always_ends_interrupted_with_every_row_kept(tmp_path):
    delays = np.linspace(0.0, 0.5, 50).tolist()  # from the first tick to ~5 s of flight
    env = {k: v for k, v in os.environ.items() if k != "UAV_JSBSIM_JIT"}
    cmd = [sys.executable, "-c", _SIGTERM_HARNESS, str(tmp_path), json.dumps(delays)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env={**env, "JSBSIM_DEBUG": "0"})
    assert r.returncode == 0, r.stderr[-3000:]
    runs = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    assert len(runs) == 50
    dt_s = load_mission("formation_obstacle.toml").sim.dt_s
    ended = []
    for run in runs:
        out = tmp_path / f"run{run['run']:02d}"
        assert run["code"] == 130, (run, (out / "summary.json").read_text() if out.exists() else "no folder")
        ended.append(_check_interrupted_run(out, run["every"], dt_s))
        (out / "log.csv").unlink()  # 50 logs: keep the disk use small
    assert min(ended) < 0.5 and max(ended) > 2.0, ended  # the moments spread over the flight


def test_compile_time_and_flight_time_are_each_counted_once(tmp_path):
    """kernel_warmup_s (start-up, compiling) and wall_time_s (the ticks) split the run: neither is negative
    and together they are no more than the wall time around the whole call (a 2 s run once reported -0.5 s
    of flight and crashed the CLI's line)."""
    import time

    m = load_mission("formation_obstacle.toml", ["sim.duration_s=0.5", "logging.plots=false"])
    t0 = time.perf_counter()
    res = run_mission(m, tmp_path)
    around_s = time.perf_counter() - t0
    s = res.summary
    assert s["wall_time_s"] > 0 and s["kernel_warmup_s"] >= 0 and s["realtime_factor"] > 0
    assert s["wall_time_s"] + s["kernel_warmup_s"] <= around_s
    out = subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", "run", "formation_obstacle.toml", "--out", str(tmp_path / "cli"),
         "--quiet", "--set", "sim.duration_s=0.05", "--set", "logging.plots=false"],
        capture_output=True, text=True, env={**os.environ, "JSBSIM_DEBUG": "0"},
    )  # fmt: skip
    assert "internal error" not in out.stderr, out.stderr
    assert "x real time)" in out.stdout or "(too short to time)" in out.stdout, out.stdout


def _parametric(path: Path) -> bool:
    """Whether a mission flies a parametric aircraft (the twin exists; tests/test_fleet.py flies the rest)."""
    import tomllib

    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    return resolve_aircraft(
        tomllib.loads(path.read_text()).get("aircraft", {}).get("name", "aerosonde")
    ).parametric


SHIPPED = sorted(
    p.name for p in (Path(__file__).resolve().parent.parent / "missions").glob("*.toml") if _parametric(p)
)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_mission_post_processes_without_error(name, tmp_path):
    """A short flight of each shipped mission on the twin: its summary has metrics and headlines and no
    post_error (rate_tracking's headline once looked its member up by index in name-keyed metrics)."""
    m = load_mission(name, ["sim.backend=twin", "sim.duration_s=1.5", "logging.plots=false"])
    s = run_mission(m, tmp_path).summary
    assert "post_error" not in s, s.get("post_error")
    assert s["metrics"] and s["headline"]
