"""Compiling one part of the kernels in a second process (uav_jsbsim.kernels.aside)."""

from __future__ import annotations

import io
import os
import pickle
import subprocess
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import pytest

from uav_jsbsim.kernels import aside, location_mark
from uav_jsbsim.kernels.scalar import wrap_pi
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim import loop
from uav_jsbsim.sim.assemble import assemble

MISSIONS = Path(__file__).resolve().parent.parent / "missions"

# A fresh process with an empty cache folder: the second process compiles wrap_pi, this one must
# then LOAD it from the cache (numba's own counters: a hit, no miss), not compile it again.
_CHILD_COMPILES_PARENT_LOADS = textwrap.dedent(
    """
    import math
    from uav_jsbsim.kernels.aside import _stamp, start_aside
    from uav_jsbsim.kernels.scalar import wrap_pi
    from aside_task import task
    job = start_aside(task, "test-wrap")
    assert job is not None, "no second process was started"
    assert job.finish(), "the second process failed"
    assert _stamp("test-wrap").exists()
    assert abs(wrap_pi(4.0) - (4.0 - 2 * math.pi)) < 1e-15
    hits, misses = sum(wrap_pi.stats.cache_hits.values()), sum(wrap_pi.stats.cache_misses.values())
    print(hits, misses)
    assert (hits, misses) == (1, 0), (hits, misses)
    assert start_aside(task, "test-wrap") is None, "a stamped part started again"
    """
)


def test_the_second_process_compiles_and_this_one_loads_from_the_cache(tmp_path):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.fail("this test needs two CPUs (the CI machines have two)")
    # the task: a plain module function (what the loop hands over), calling a kernel of the package
    (tmp_path / "aside_task.py").write_text(
        "def task():\n    from uav_jsbsim.kernels.scalar import wrap_pi\n    wrap_pi(4.0)\n"
    )
    path = os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH", "")) if p)
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
        "UAV_JSBSIM_JIT": "on",
        "PYTHONPATH": path,
    }
    out = subprocess.run(
        [sys.executable, "-c", _CHILD_COMPILES_PARENT_LOADS],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "0"]


def test_nothing_starts_where_it_cannot_pay_off(tmp_path, monkeypatch):
    monkeypatch.setattr(aside, "CACHE_DIR", tmp_path)
    task = partial(wrap_pi, 1.0)
    aside._stamp("done-part").touch()
    assert aside.start_aside(task, "done-part") is None  # already compiled on this machine
    monkeypatch.setattr(aside, "_cpus", lambda: 1)
    assert aside.start_aside(task, "fresh") is None  # one CPU: no second process to gain from
    monkeypatch.setattr(aside, "COMPILED", False)
    monkeypatch.setattr(aside, "_cpus", lambda: 2)
    assert aside.start_aside(task, "fresh") is None  # UAV_JSBSIM_JIT=off: nothing to compile
    monkeypatch.setattr(aside, "CACHE_DIR", None)
    assert aside._stamp("x") is None


def _fails() -> None:
    raise RuntimeError("a compile error in the second process")


def _sleeps() -> None:
    time.sleep(60)


def test_a_failing_or_stopped_second_process_only_means_compiling_here(tmp_path, monkeypatch):
    monkeypatch.setattr(aside, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(aside, "COMPILED", True)
    monkeypatch.setattr(aside, "_cpus", lambda: 2)
    failing = aside.start_aside(_fails, "fails")
    assert failing is not None and failing.finish() is False
    assert not aside._stamp("fails").exists()  # the part is compiled again next time
    sleeping = aside.start_aside(_sleeps, "sleeps")
    assert sleeping is not None
    assert sleeping.finish(stop=lambda: True) is False  # a signal arrived: stop waiting, end it
    assert not sleeping._process.is_alive()
    assert sleeping._process.exitcode == -15  # ended by SIGTERM, not by finishing its minute of sleep
    assert not aside._stamp("sleeps").exists()


def _quick() -> None:
    pass


def test_each_copy_of_the_package_has_its_own_stamp(tmp_path, monkeypatch):
    """numba files machine code under the source files' folder: a second install of the same sources
    shares the cache folder but compiles on its own, so another copy's stamp must not stop its second
    process (it did: a second clone compiled everything in one process, 54 s instead of 33-39 s)."""
    copy_a, copy_b = tmp_path / "venv-a" / "uav_jsbsim", tmp_path / "venv-b" / "uav_jsbsim"
    assert location_mark(copy_a) == location_mark(copy_a) != location_mark(copy_b)
    monkeypatch.setattr(aside, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(aside, "COMPILED", True)
    monkeypatch.setattr(aside, "_cpus", lambda: 2)
    monkeypatch.setattr(aside, "LOCATION_MARK", location_mark(copy_a))
    aside._stamp("part").touch()  # copy a compiled the part
    assert aside.start_aside(_quick, "part") is None
    monkeypatch.setattr(aside, "LOCATION_MARK", location_mark(copy_b))
    job = aside.start_aside(_quick, "part")  # copy b has not
    assert job is not None and job.finish() is True
    assert aside._stamp("part").exists()


@pytest.mark.parametrize("mission_file", ["formation_obstacle.toml", "formation_wind.toml"])
def test_the_guidance_part_of_a_mission_travels_to_the_second_process(mission_file, monkeypatch):
    """What the loop hands over pickles (the second process is spawned), and runs there as here."""
    handed: list[tuple] = []
    monkeypatch.setattr(loop, "COMPILED", True)
    monkeypatch.setattr(loop, "start_aside", lambda task, name: handed.append((task, name)))
    mission = load_mission(MISSIONS / mission_file)
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    try:
        sim._start_aside()
        ((task, name),) = handed
        # the air and the one call a guidance tick makes with the path preview (all laws present)
        assert name == ("guidance-wind" if "wind" in mission_file else "guidance-still") + "-combined"
        pickle.loads(pickle.dumps(task))()  # the guidance's evaluation, on the run's state and wind types
        assert sim.references.diagnostics == {}  # the warm-up left the guidance as it was
    finally:
        sim.backend.close()
