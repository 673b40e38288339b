import os

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("JSBSIM_DEBUG", "0")
os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS thread per process (set before numpy is imported; the workers and their children inherit
# it): two workers on two cores, each with a pool of BLAS threads, spent most of the QP tests' time
# contending for the cores (those tests: 43.5 -> 18.2 CPU s, 240 -> 35 s wall).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Property tests are derandomised (the same examples on every run, so CI is reproducible) and judged
# on their assertions, not on how fast a shared machine generates examples.
settings.register_profile(
    "uav_jsbsim", derandomize=True, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)  # fmt: skip
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "uav_jsbsim"))


@pytest.fixture(scope="session")
def params():
    from uav_jsbsim.model.params import load_params

    return load_params("aerosonde")


@pytest.fixture(scope="session")
def jsb():
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    return JSBSimBackend(1, earth=EarthOptions(h_ref_m=1000.0))


@pytest.fixture(scope="session")
def twin():
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.twin import Environment

    return TwinBackend(1, env=Environment(h_ref_m=1000.0))


# -- the suite on several workers (pytest -n 2) ------------------------------------------------------

#: what the workers fly first: the README's first mission on each backend and the attitude hold (the
#: campaign tests' mission), a few ticks each
_WARM_RUNS = (
    ("missions/formation_obstacle.toml", "sim.backend=jsbsim"),
    ("missions/formation_obstacle.toml", "sim.backend=twin"),
    ("missions/attitude_hold.toml", "sim.backend=twin"),
)


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """With ``-n N``, fill the compiled kernels' cache once, here, before the workers start.

    On a cold cache (a fresh clone) every worker would otherwise compile the same kernels at the
    same time, each on a share of the cores, and the tests that wait on a subprocess would wait on
    that too. The warm step flies a few ticks of the missions above in child processes, two at a
    time (which compile as a user's first run does, the guidance in a second process); the workers then load
    the kernels from the cache. Done once per version of the kernels' sources (a stamp in their
    cache folder). It only fills a cache: whatever it meets (a compile error, a hang) the tests
    meet again and report.
    """
    import subprocess
    import sys
    import tempfile
    import time
    from pathlib import Path

    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return  # a worker, or a run without workers
    try:
        from uav_jsbsim.kernels import CACHE_DIR, LOCATION_MARK
    except ImportError:  # a bad UAV_JSBSIM_JIT: the tests say so
        return
    if CACHE_DIR is None:
        return  # nothing compiles (UAV_JSBSIM_JIT=off)
    # the folder is keyed by the kernels' sources (a change warms again), the mark by this copy's location
    done = CACHE_DIR / f"suite-warm-{LOCATION_MARK}.done"
    if done.exists():
        return
    root = Path(__file__).resolve().parents[1]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="uav_jsbsim-warm-") as tmp:

        def start(k: int) -> subprocess.Popen:
            mission, backend = _WARM_RUNS[k]
            cmd = [sys.executable, "-m", "uav_jsbsim", "run", mission, "--quiet", "--out", f"{tmp}/{k}"]
            cmd += ["--set", backend, "--set", "sim.duration_s=0.05", "--set", "logging.plots=false"]
            return subprocess.Popen(cmd, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

        # two lanes on the two cores: the formation on JSBSim (the guidance, the DI + MPC) beside the
        # attitude hold on the twin (the twin's kernels, the attitude DI); then the formation on the twin,
        # which finds nearly all it needs in the cache
        for lane in ((0, 2), (1,)):
            procs = [start(k) for k in lane]
            try:
                for p in procs:
                    p.wait(timeout=1800)
            except subprocess.TimeoutExpired:
                for p in procs:
                    p.kill()
                break
    done.touch()
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        took_s = time.perf_counter() - t0
        reporter.write_line(f"the compiled kernels' cache filled before the workers start: {took_s:.0f} s")


#: Modules whose tests share an expensive module-scoped fixture (a flight, a campaign, a sampled field).
#: xdist computes such a fixture once per worker process, so with their tests spread over both workers
#: it would be flown twice; with ``--dist loadgroup`` each of these modules runs on one worker.
_ONE_WORKER_MODULES = frozenset(
    {
        "test_campaign_report",
        "test_campaign_run",
        "test_cli_model",
        "test_docs",
        "test_mixed_formation",
        "test_sensing_fields",
        "test_sensing_lag",
        "test_sensing_missions",
        "test_turbulence_field",
        "test_turbulence_field_backends",
        "test_wind_missions_e2e",
    }
)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Pin each of :data:`_ONE_WORKER_MODULES` to one worker (tests naming their own group keep it), and
    hand out the modules that hold ``slow`` tests first.

    The scheduler of ``--dist loadgroup`` sends the groups first, largest first, then the other tests in
    this order, one at a time to whichever worker is free: a minute-long test sent last would keep one
    worker busy while the other waits at the end. Modules move whole (a module fixture is set up once
    per run of a module's tests), in their order, and so do the tests within them.
    """
    for item in items:
        module = item.module.__name__ if item.module is not None else ""
        if module in _ONE_WORKER_MODULES and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(module))
    slow_modules = {item.module for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.module not in slow_modules)  # a stable sort: the order is kept
