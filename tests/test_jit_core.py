"""The laws in the loop: the switch flies the same functions, the state and JSBSim kernels against
independent numbers (elementary rotations, hand cases, JSBSim's own properties), and no kernel
compiles inside a run's loop."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim import kernels
from uav_jsbsim.state import velocity_ned_m_s

NS = [1, 2, 8, 64]


def _states(n, rng):
    x = np.zeros((n, 12))
    x[:, :2] = rng.uniform(-2000, 2000, (n, 2))
    x[:, 2] = rng.uniform(-400, 0, n)
    x[:, 3] = rng.uniform(15, 38, n)
    x[:, 4] = rng.uniform(-0.2, 0.5, n)
    x[:, 5] = rng.uniform(-0.2, 0.2, n)
    x[:, 6] = rng.uniform(-1.2, 1.2, n)
    x[:, 7] = rng.uniform(-1.5, 1.5, n)
    x[:, 8] = rng.uniform(-3.1, 3.1, n)
    x[:, 9:] = rng.uniform(-1, 1, (n, 3))
    return x


def test_the_kernels_are_in_use():
    # numba is a dependency: CI must test the compiled laws, not run them uncompiled silently
    if os.environ.get(kernels.JIT_ENV, "auto") == "off":
        pytest.skip("UAV_JSBSIM_JIT=off: the laws run uncompiled in this run")
    assert kernels.COMPILED, "numba did not import: the kernels run uncompiled"


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_velocity_ned_hand_cases():
    # V_T = 20 m/s: level north, level east (psi = 90 deg), a 30 deg climb with alpha = 0,
    # a pure sideslip of 90 deg at psi = 0 (the air comes from the right: the aircraft moves east)
    x = np.zeros((4, 12))
    x[:, 3] = 20.0
    x[1, 8] = np.pi / 2
    x[2, 7] = np.radians(30.0)
    x[3, 5] = np.pi / 2
    want = [[20, 0, 0], [0, 20, 0], [20 * np.cos(np.radians(30)), 0, -10], [0, 20, 0]]
    np.testing.assert_allclose(velocity_ned_m_s(x), want, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.2, 3.2), min_size=5, max_size=5), st.floats(1.0, 60.0))
def test_velocity_ned_is_the_body_velocity_rotated_by_the_321_euler_angles(angles, vt):
    # oracle: the elementary rotations multiplied, R_b2n = Rz(psi) Ry(theta) Rx(phi) (Beard & McLain 2.7)
    alpha, beta, phi, theta, psi = angles
    x = np.zeros((1, 12))
    x[0, 3:9] = [vt, alpha, beta, phi, theta, psi]
    uvw = vt * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])
    want = _rot_z(psi) @ _rot_y(theta) @ _rot_x(phi) @ uvw
    got = velocity_ned_m_s(x)[0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * vt)
    assert np.linalg.norm(got) == pytest.approx(vt, rel=1e-14)  # a rotation keeps the speed


def _run(code: str, **env) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k != kernels.JIT_ENV}
    e.update(env, JSBSIM_DEBUG="0")
    return subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=300)


BLOCK_NUMBA = "import sys; sys.modules['numba'] = None\n"
FLY = (
    "from uav_jsbsim import kernels\n"
    "from uav_jsbsim.mission import load_mission\n"
    "from uav_jsbsim.sim.runner import run_mission\n"
    "import tempfile, pathlib\n"
    "m = load_mission('formation_obstacle.toml', ['sim.duration_s=3', 'sim.backend=twin'])\n"
    "r = run_mission(m, pathlib.Path(tempfile.mkdtemp()) / 'run', progress=False, plots=False)\n"
    "print(kernels.COMPILED, r.status.value, r.out_dir / 'log.csv')\n"
)


def test_the_package_flies_without_numba():
    # numba missing: the same laws fly uncompiled (the package runs, slower, without it)
    without = _run(BLOCK_NUMBA + FLY)
    assert without.returncode == 0, without.stderr
    with_jit = _run(FLY)
    assert with_jit.returncode == 0, with_jit.stderr
    enabled_off, status_off, log_off = without.stdout.split()
    enabled_on, status_on, log_on = with_jit.stdout.split()
    assert (enabled_off, enabled_on) == ("False", "True")
    assert status_off == status_on
    a, b = pd.read_csv(log_off), pd.read_csv(log_on)
    assert list(a.columns) == list(b.columns) and len(a) == len(b) > 10
    cols = [c for c in a.select_dtypes("number").columns if "solve_time" not in c]
    others = [c for c in a.columns if c not in cols and "solve_time" not in c]
    assert len(cols) > 50 and a[others].equals(b[others])
    np.testing.assert_allclose(b[cols].to_numpy(float), a[cols].to_numpy(float), rtol=1e-9, atol=1e-9)


def test_the_switch_is_checked():
    off = _run("from uav_jsbsim import kernels; print(kernels.COMPILED, kernels.MODE)", UAV_JSBSIM_JIT="off")
    assert off.stdout.split() == ["False", "off"]
    missing = _run(BLOCK_NUMBA + "import uav_jsbsim.state", UAV_JSBSIM_JIT="on")
    assert missing.returncode != 0 and "UAV_JSBSIM_JIT=on but numba cannot be imported" in missing.stderr
    cli = subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", "run", "waypoints.toml", "--out", "unused"],
        env={**os.environ, "UAV_JSBSIM_JIT": "fast", "JSBSIM_DEBUG": "0"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert cli.returncode == 2
    assert "UAV_JSBSIM_JIT='fast' is not one of auto, on, off" in cli.stderr
    assert "Traceback" not in cli.stderr


def _sane_states(n):
    x = np.zeros((n, 12))
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    return x


_LO, _HI = 1.0, 200.0  # AIRSPEED_SANE_M_S, written out: the test pins the band too
# (member, column, value, ending, named member); member 3 is made bad too when another is:
# the first bad member is the one named
_EXIT_CASES = [
    (None, 0, 0.0, None, None),
    (2, 7, np.nan, "diverged", 2),
    (1, 0, np.inf, "diverged", 1),
    (0, 11, -np.inf, "diverged", 0),
    (2, 3, _LO, "diverged", 2),  # the band is open below
    (2, 3, np.nextafter(_LO, 2.0), None, None),
    (2, 3, _HI, None, None),  # and closed above
    (2, 3, np.nextafter(_HI, 1e3), "diverged", 2),
    (1, 3, 0.0, "diverged", 1),
    (2, 2, 0.0, "crashed", 2),  # at the floor is on the ground
    (2, 2, np.nextafter(0.0, -1.0), None, None),
    (1, 2, 12.0, "crashed", 1),
    (1, 2, np.nan, "diverged", 1),  # a NaN height diverged, it did not crash
]


@pytest.mark.parametrize(("member", "col", "value", "ending", "named"), _EXIT_CASES)
def test_exit_checks_hand_cases(member, col, value, ending, named):
    from uav_jsbsim.sim.termination import AIRSPEED_SANE_M_S, StateChecks, Tick, crashed, diverged

    assert AIRSPEED_SANE_M_S == (_LO, _HI)
    x = _sane_states(4)
    if member is not None:
        x[member, col] = value
    if ending == "diverged":
        x[3, 3] = 500.0
    elif ending == "crashed":
        x[3, 2] = 3.0
    tick = Tick(2.5, x, np.zeros(4, dtype=np.int64), [f"m{i}" for i in range(4)])
    got = StateChecks(0.0)(tick)
    if ending is None:
        assert got is None and diverged(tick) is None and crashed(tick, z_floor_m=0.0) is None
        return
    assert got.status.value == ending and got.reason.startswith(f"member m{named}")
    assert "t = 2.500 s" in got.reason
    alone = diverged(tick) if ending == "diverged" else crashed(tick, z_floor_m=0.0)
    assert (alone.status, alone.reason) == (got.status, got.reason)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=24, max_size=24))
def test_exit_checks_pass_exactly_the_finite_sane_states_above_the_floor(values):
    from uav_jsbsim.sim.termination import StateChecks, Tick

    x = np.array(values).reshape(2, 12)
    tick = Tick(0.0, x, np.zeros(2, dtype=np.int64), ["a", "b"])
    ok = all(np.isfinite(row).all() and _LO < row[3] <= _HI and row[2] < -1.0 for row in x)
    assert (StateChecks(-1.0)(tick) is None) == ok


@pytest.mark.parametrize("n", [3, 12, 64])
def test_tick_stats_count_what_a_vectorised_tally_counts(n):
    # oracle: the whole record tallied at once with numpy (bincount, searchsorted), in the test
    from uav_jsbsim.control.base import (
        STATUS_CLOSED_FORM,
        STATUS_FALLBACK,
        STATUS_NONE,
        STATUS_SOLVED,
        StepInfo,
    )
    from uav_jsbsim.sim.loop import _SOLVE_BINS_S, TickStats

    rng = np.random.default_rng(n)
    stats = TickStats()
    record = []
    # past two buffer chunks (256 ticks), reading the figures in between too
    for k in range(600):
        if k in (1, 255, 300) and record:
            st_all = np.array([r[0] for r in record])
            assert (
                stats.status_counts.tolist()
                == np.bincount(st_all.ravel() - STATUS_NONE, minlength=4).tolist()
            )
        status = rng.choice([STATUS_NONE, STATUS_CLOSED_FORM, STATUS_SOLVED, STATUS_FALLBACK], size=n)
        if rng.random() < 0.2:
            status[:] = STATUS_NONE
        times = rng.integers(1, 2**12, n) * 2.0**-24  # on a binary grid: sums exact in any order
        times[:2] = rng.choice(_SOLVE_BINS_S[:200], size=2)  # some on the histogram's bin edges
        iterations = rng.integers(0, 50, n)
        assert stats.add(StepInfo(times, iterations, status)) == int((status == STATUS_FALLBACK).sum())
        record.append((status, iterations, times))
    status, iterations, times = (np.array([r[i] for r in record]).ravel() for i in range(3))
    ran = status != STATUS_NONE
    assert stats.control_steps == 600
    assert stats.status_counts.tolist() == np.bincount(status - STATUS_NONE, minlength=4).tolist()
    hist = np.bincount(np.searchsorted(_SOLVE_BINS_S, times[ran]), minlength=len(_SOLVE_BINS_S) + 1)
    assert stats.solve_time_hist.tolist() == hist.tolist()
    assert stats.iterations_sum == iterations[ran].sum() and stats.iterations_max == iterations[ran].max()
    assert type(stats.iterations_max) is int
    assert stats.solve_time_max_s == times[ran].max()
    assert stats.solve_time_sum_s == pytest.approx(times[ran].sum(), rel=1e-13)  # summed in another order
    d = stats.as_dict()
    assert d["member_steps"] == 600 * n and d["fallback_fraction"] == np.mean(status[ran] == STATUS_FALLBACK)


def test_tick_stats_hand_case():
    from uav_jsbsim.control.base import (
        STATUS_CLOSED_FORM,
        STATUS_FALLBACK,
        STATUS_NONE,
        STATUS_SOLVED,
        StepInfo,
    )
    from uav_jsbsim.sim.loop import TickStats

    stats = TickStats()
    assert stats.add(StepInfo(np.array([0.0, 0.0]), np.array([0, 0]), np.array([STATUS_NONE] * 2))) == 0
    s = np.array([STATUS_SOLVED, STATUS_FALLBACK])
    assert stats.add(StepInfo(np.array([1e-3, 3e-3]), np.array([4, 9]), s)) == 1
    s = np.array([STATUS_CLOSED_FORM, STATUS_FALLBACK])
    assert stats.add(StepInfo(np.array([2e-3, 2e-3]), np.array([1, 2]), s)) == 1
    assert stats.status_counts.tolist() == [2, 1, 1, 2]  # none, closed form, solved, fallback
    assert (stats.iterations_sum, stats.iterations_max) == (16, 9)
    assert stats.solve_time_sum_s == pytest.approx(8e-3) and stats.solve_time_max_s == 3e-3
    assert stats.as_dict()["fallback_fraction"] == 0.5 and stats.solve_time_hist.sum() == 4


@pytest.mark.parametrize("n", [1, 3])
def test_jsbsim_state_is_what_jsbsim_reports(n):
    """The backend's (N, 12) state against JSBSim's own properties, read by name: V_T in ft/s, the
    angles and rates, psi wrapped to (-pi, pi], and the position from JSBSim's geodetic latitude,
    longitude and height (not the ECEF position the backend converts) through the mission frame."""
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
    from uav_jsbsim.geodesy import geodetic_to_ecef

    rng = np.random.default_rng(n)
    # an origin away from 0/0 so that every ECEF -> NED term counts; psi near pi to cross the wrap
    earth = EarthOptions(model="wgs84", lat0_rad=0.7, lon0_rad=-1.9, h_ref_m=800.0)
    x0 = np.zeros((n, 12))
    x0[:, 0] = rng.uniform(-300, 300, n)
    x0[:, 1] = rng.uniform(-300, 300, n)
    x0[:, 2] = -100.0
    x0[:, 3] = 25.0
    x0[:, 4] = 0.05
    x0[:, 6] = rng.uniform(-0.3, 0.3, n)
    x0[:, 8] = np.pi - 1e-3 * rng.uniform(-1, 1, n)
    x0[:, 11] = 0.2
    u = np.tile([0.0, -0.05, 0.01, 0.6], (n, 1))
    backend = JSBSimBackend(n, 0.01, earth=earth)
    x = backend.reset(x0, u)
    # the initial condition, placed (through JSBSim's geodetic initial condition) and read back
    np.testing.assert_allclose(x[:, :3], x0[:, :3], atol=1e-2)
    wrapped = 0
    names = ["aero/alpha-rad", "aero/beta-rad", "attitude/phi-rad", "attitude/theta-rad"]
    names += ["attitude/psi-rad", "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec"]
    for k in range(60):
        x = backend.step(u + 0.02 * np.sin(0.1 * k + np.arange(n))[:, None])
        for i in range(n):
            read = backend.read_property
            assert x[i, 3] == pytest.approx(read(i, "velocities/vt-fps") * 0.3048, rel=1e-15)
            jsb = np.array([read(i, name) for name in names])
            assert 0.0 <= jsb[4] < 2 * np.pi and -np.pi < x[i, 8] <= np.pi
            jsb[4] = jsb[4] - 2 * np.pi if jsb[4] > np.pi else jsb[4]
            np.testing.assert_allclose(x[i, 4:12], jsb, rtol=1e-15, atol=1e-15)
            lat, lon = read(i, "position/lat-geod-rad"), read(i, "position/long-gc-rad")
            ecef = geodetic_to_ecef(lat, lon, read(i, "position/h-sl-ft") * 0.3048, backend.frame.ell)
            # JSBSim's own geodetic conversion and ours differ by ~5 mm here; a unit, sign or axis
            # error in the ECEF -> NED conversion would be metres
            np.testing.assert_allclose(x[i, :3], backend.frame.ned_from_ecef(ecef), atol=1e-2)
        wrapped += int(np.sum(x[:, 8] < 0))
    assert wrapped > 0, "no member crossed psi = pi: the wrap was not exercised"


def test_arrays_equal_is_numpys_array_equal():
    from uav_jsbsim._jit_state import arrays_equal

    rng = np.random.default_rng(3)
    a = rng.normal(size=(3, 12))
    cases = [a.copy(), a[:2].copy(), np.zeros((3, 11))]
    b = a.copy()
    b[1, 4] = np.nextafter(b[1, 4], 9.0)  # one ulp
    cases.append(b)
    z = a.copy()
    z[0, 0], a[0, 0] = -0.0, 0.0  # -0.0 == 0.0
    cases.append(z)
    nan = a.copy()
    nan[2, 2] = np.nan
    cases.append(nan)
    for other in cases:
        assert arrays_equal(a, other) == np.array_equal(a, other)
    assert not arrays_equal(nan, nan.copy()) and not np.array_equal(nan, nan.copy())  # NaN != NaN
    assert arrays_equal(a, a.copy())


def test_backend_warm_up_changes_no_state():
    from uav_jsbsim.backends.jsbsim_backend import JSBSimBackend
    from uav_jsbsim.backends.twin_backend import TwinBackend

    rng = np.random.default_rng(4)
    x0 = _states(2, rng)
    x0[:, 2] = -100.0
    x0[:, 3] = 25.0
    x0[:, 4:6] = 0.02
    u = np.tile([0.0, -0.05, 0.0, 0.5], (2, 1))
    for make in (lambda: TwinBackend(2), lambda: JSBSimBackend(2, 0.01)):
        warm, cold = make(), make()
        for b in (warm, cold):
            b.reset(x0, u)
        warm.step(u)
        cold.step(u)
        warm.warm_up()  # between steps: nothing of the flight may move
        np.testing.assert_array_equal(warm.step(u), cold.step(u))
        assert warm.time_s == cold.time_s


NO_KERNEL_IN_THE_LOOP = """
import gc, io, sys
from numba.core.registry import CPUDispatcher
import uav_jsbsim.sim.loop as L
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.assemble import assemble

def overloads():
    return {id(d): (d.py_func.__qualname__, len(d.overloads)) for d in gc.get_objects()
            if isinstance(d, CPUDispatcher)}

# the kernels compiled or loaded in run() outside its two warm-ups (the backend's before its reset,
# then the rest): run() -> [backend warm-up] -> reset -> [warm-up] -> the ticks -> close
outside = []
def growth(before, after):
    return [name for k, (name, count) in after.items() if count > before.get(k, ("", 0))[1]]

def watched(method):
    def wrapper(self, *args):
        outside.extend(growth(mark[0], overloads()))
        out = method(self, *args)
        mark[0] = overloads()
        return out
    return wrapper

mark = [{}]
run = L.Simulation.run
def run_watched(self):
    mark[0] = overloads()
    out = run(self)
    outside.extend(growth(mark[0], overloads()))
    return out
L.Simulation.run = run_watched
L.Simulation._warm_up_backend = watched(L.Simulation._warm_up_backend)
L.Simulation._warm_up = watched(L.Simulation._warm_up)
for mission, backend, *more in (("formation_obstacle.toml", "jsbsim"), ("formation_obstacle.toml", "twin"),
                         ("attitude_hold.toml", "twin"), ("formation_wind.toml", "twin"),
                         ("formation_wind.toml", "jsbsim"),
                         ("rate_tracking.toml", "twin"),
                         ("attitude_hold.toml", "twin", "controller.kind=classical")):
    m = load_mission(mission, ["sim.duration_s=1.5", f"sim.backend={backend}", *more])
    sim, _ = assemble(m, None, log_stream=io.StringIO())
    outside.clear()
    out = sim.run()
    assert not out.traceback, out.traceback
    print(mission, backend, *more, "NEW:" + ",".join(sorted(outside)))
"""


def test_no_kernel_compiles_or_loads_inside_the_loop():
    """Every kernel a run calls is compiled (or loaded) by the warm-ups: none in the run's wall time (reset
    and the ticks)."""
    if not kernels.COMPILED:
        pytest.skip("numba kernels not in use (UAV_JSBSIM_JIT=off)")
    r = _run(NO_KERNEL_IN_THE_LOOP)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [ln for ln in r.stdout.splitlines() if "NEW:" in ln]
    assert len(lines) == 7, r.stdout
    for line in lines:
        assert line.endswith("NEW:"), f"compiled or loaded inside the loop: {line}"
