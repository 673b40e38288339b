"""The compiled kernels switch (``UAV_JSBSIM_JIT``) and the preview/state kernels against their numpy code.

Every kernel of the package performs the floating-point operations of its numpy
version in the same order; the two are compared here to :data:`uav_jsbsim._jit.RTOL`
(bit-identical on CPUs where numpy's transcendentals are the C library's). The
numpy code is selected by switching ``_jit.ENABLED`` off for one call.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.state import velocity_ned_m_s

NS = [1, 2, 8, 64]


def numpy_path(monkeypatch, fn, *args, **kwargs):
    """``fn(*args)`` with the kernels switched off (the numpy reference)."""
    with monkeypatch.context() as m:
        m.setattr(_jit, "ENABLED", False)
        return fn(*args, **kwargs)


def close(fast, ref):
    np.testing.assert_allclose(fast, ref, rtol=_jit.RTOL, atol=1e-15)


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
    # numba is a dependency: CI must test the compiled path, not fall back to numpy silently
    if os.environ.get(_jit.JIT_ENV, "auto") == "off":
        pytest.fail("UAV_JSBSIM_JIT=off: the compiled kernels are not tested in this run")
    assert _jit.ENABLED, "numba did not import: the compiled kernels are not in use"


@pytest.mark.parametrize("n", NS)
def test_velocity_kernel_matches_numpy(monkeypatch, n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = _states(n, rng)
        close(velocity_ned_m_s(x), numpy_path(monkeypatch, velocity_ned_m_s, x))


def _run(code: str, **env) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k != _jit.JIT_ENV}
    e.update(env, JSBSIM_DEBUG="0")
    return subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=300)


BLOCK_NUMBA = "import sys; sys.modules['numba'] = None\n"
FLY = (
    "from uav_jsbsim import _jit\n"
    "from uav_jsbsim.mission import load_mission\n"
    "from uav_jsbsim.sim.runner import run_mission\n"
    "import tempfile, pathlib\n"
    "m = load_mission('formation_obstacle.toml', ['sim.duration_s=3', 'sim.backend=twin'])\n"
    "r = run_mission(m, pathlib.Path(tempfile.mkdtemp()) / 'run', progress=False)\n"
    "print(_jit.ENABLED, r.status.value, r.out_dir / 'log.csv')\n"
)


def test_the_package_flies_without_numba():
    # numba missing: the numpy code flies the same mission (the package runs, slower, without it)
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
    off = _run("from uav_jsbsim import _jit; print(_jit.ENABLED, _jit.MODE)", UAV_JSBSIM_JIT="off")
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


@pytest.mark.parametrize("n", NS)
def test_exit_checks_decide_as_numpy(monkeypatch, n):
    from uav_jsbsim.sim.termination import AIRSPEED_SANE_M_S, StateChecks, Tick, crashed, diverged

    rng = np.random.default_rng(n)
    lo, hi = AIRSPEED_SANE_M_S
    specials = [np.nan, np.inf, -np.inf, lo, np.nextafter(lo, 2.0), hi, np.nextafter(hi, 1e3), 0.0]
    for trial in range(60):
        x = _states(n, rng)
        x[:, 2] = rng.uniform(-50, 5, n)  # some members at or below a floor at z = 0
        if trial % 2:
            x[rng.integers(n), rng.integers(12)] = specials[trial % len(specials)]
        if trial % 3 == 0:
            x[rng.integers(n), 3] = specials[(trial // 3) % len(specials)]
        tick = Tick(1.0, x, np.zeros(n, dtype=int), [f"m{i}" for i in range(n)])
        # StateChecks: one kernel on the usual tick; its numpy path is diverged, then crashed
        for check in (diverged, lambda t: crashed(t, z_floor_m=0.0), StateChecks(0)):
            outcomes = []
            for run in (check, lambda t, c=check: numpy_path(monkeypatch, c, t)):
                try:
                    outcomes.append(run(tick))
                except IndexError:  # the crash check on a NaN z and nobody down: diverged ends it first
                    outcomes.append("IndexError")
            fast, ref = outcomes
            if "IndexError" in outcomes:
                assert fast == ref
                continue
            assert (fast is None) == (ref is None)
            if fast is not None:
                assert (fast.status, fast.reason) == (ref.status, ref.reason)


@pytest.mark.parametrize("n", [3, 12, 64])
def test_tick_stats_compiled_equal_numpy(monkeypatch, n):
    from uav_jsbsim.control.base import (
        STATUS_CLOSED_FORM,
        STATUS_FALLBACK,
        STATUS_NONE,
        STATUS_SOLVED,
        StepInfo,
    )
    from uav_jsbsim.sim.loop import TickStats

    rng = np.random.default_rng(n)
    fast, ref = TickStats(), TickStats()
    # past two buffer chunks of the compiled path (256 ticks), reading the figures in between too
    for k in range(600):
        if k in (1, 255, 300):
            assert fast.iterations_sum == ref.iterations_sum
            np.testing.assert_array_equal(fast.status_counts, ref.status_counts)
        status = rng.choice([STATUS_NONE, STATUS_CLOSED_FORM, STATUS_SOLVED, STATUS_FALLBACK], size=n)
        if rng.random() < 0.2:
            status[:] = STATUS_NONE
        # solve times on a binary grid (sums exact in any order), some on the histogram's bin edges
        times = rng.integers(1, 2**12, n) * 2.0**-24
        times[:2] = rng.choice(np.logspace(-7, 1, 321)[:200], size=2)
        info = StepInfo(times, rng.integers(0, 50, n), status)
        assert (
            fast.add(info) == numpy_path(monkeypatch, ref.add, info) == int((status == STATUS_FALLBACK).sum())
        )
    a, b = fast.as_dict(), ref.as_dict()
    # the solve-time sum is accumulated member by member (numpy sums pairwise beyond 8): last bits only
    assert a["solve_time_s"].pop("mean") == pytest.approx(b["solve_time_s"].pop("mean"), rel=1e-12)
    assert a == b
    np.testing.assert_array_equal(fast.solve_time_hist, ref.solve_time_hist)
    np.testing.assert_array_equal(fast.status_counts, ref.status_counts)
    assert type(fast.iterations_max) is int and fast.iterations_max == ref.iterations_max


def test_compare_jit_script_catches_a_difference():
    # scripts/compare_jit.py backs the README's "identical logs": its comparison must be able to fail
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "compare_jit", Path(__file__).parents[1] / "scripts/compare_jit.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    a = pd.DataFrame(
        {"t_s": [0.0, 0.1], "member": ["a", "b"], "x_m": [1.0, np.nan], "mpc_solve_time_s": [1, 2]}
    )
    b = a.copy()
    b["mpc_solve_time_s"] = [3, 4]  # wall clock: not compared
    assert mod.differences(a, b) == []
    b.loc[0, "x_m"] = np.nextafter(1.0, 2.0)  # one ulp
    assert mod.differences(a, b) == ["x_m (max 2.22e-16)"]
    b = a.copy()
    b.loc[1, "member"] = "c"
    assert mod.differences(a, b) == ["member"]


@pytest.mark.parametrize("n", [1, 3])
def test_jsbsim_still_air_step_compiled_equals_python(n):
    """The still-air JSBSim step: raw values converted by the kernel == the per-member Python rows."""
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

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
    fast, ref = JSBSimBackend(n, 0.01, earth=earth), JSBSimBackend(n, 0.01, earth=earth)
    fast.reset(x0, u)
    ref.reset(x0, u)
    wrapped = 0
    for k in range(60):
        uk = u + 0.02 * np.sin(0.1 * k + np.arange(n))[:, None]
        xf = fast.step(uk).copy()
        xr = ref._step_still_air_python(uk.tolist()).copy()
        np.testing.assert_array_equal(xf, xr)  # the same IEEE operations in the same order
        wrapped += int(np.sum(xf[:, 8] < 0))
    assert wrapped > 0, "no member crossed psi = pi: the wrap was not exercised"
    for row_fast, i in zip(fast._x, range(n), strict=True):  # and both match _row, the reference reader
        np.testing.assert_array_equal(row_fast, fast._row(i))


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

seen = {}
warm = L.Simulation._warm_up
def warm_up(self, x):
    out = warm(self, x)
    seen["after warm-up"] = overloads()
    return out
L.Simulation._warm_up = warm_up
for mission, backend, *more in (("formation_obstacle.toml", "jsbsim"), ("formation_obstacle.toml", "twin"),
                         ("attitude_hold.toml", "twin"), ("formation_wind.toml", "twin"),
                         ("formation_wind.toml", "jsbsim"),
                         ("rate_tracking.toml", "twin"),
                         ("attitude_hold.toml", "twin", "controller.kind=classical")):
    m = load_mission(mission, ["sim.duration_s=1.5", f"sim.backend={backend}", *more])
    sim, _ = assemble(m, None, log_stream=io.StringIO())
    out = sim.run()
    assert not out.traceback, out.traceback
    before, after = seen["after warm-up"], overloads()
    new = sorted(name for k, (name, count) in after.items() if count > before.get(k, ("", 0))[1])
    print(mission, backend, *more, "NEW:" + ",".join(new))
"""


def test_no_kernel_compiles_or_loads_inside_the_loop():
    """Every kernel a tick calls is compiled (or loaded) by the warm-up: none in the run's wall time."""
    if not _jit.ENABLED:
        pytest.skip("numba kernels not in use (UAV_JSBSIM_JIT=off)")
    r = _run(NO_KERNEL_IN_THE_LOOP)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [ln for ln in r.stdout.splitlines() if "NEW:" in ln]
    assert len(lines) == 7, r.stdout
    for line in lines:
        assert line.endswith("NEW:"), f"compiled or loaded inside the loop: {line}"
