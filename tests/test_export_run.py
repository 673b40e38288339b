"""logging.export honoured at the end of a run, also of one interrupted by a signal."""

import os
import signal

from uav_jsbsim.mission import load_mission
from uav_jsbsim.post.acmi import read_acmi
from uav_jsbsim.sim.assemble import build_backend
from uav_jsbsim.sim.runner import ExitStatus, run_mission


class InterruptingBackend:
    """The mission's backend, with a SIGINT sent to this process after ``after`` steps."""

    def __init__(self, inner, after: int) -> None:
        self._inner, self._after, self._steps = inner, after, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def step(self, u):
        self._steps += 1
        if self._steps == self._after:
            os.kill(os.getpid(), signal.SIGINT)
        return self._inner.step(u)


def test_an_interrupted_run_still_writes_its_replay_files(tmp_path):
    m = load_mission("formation_obstacle.toml", [
        "sim.backend=twin", "sim.duration_s=5", "logging.plots=false", 'logging.export=["acmi", "kml"]',
        "sim.lat0_deg=46.0", "sim.lon0_deg=7.0",
    ])  # fmt: skip
    res = run_mission(m, tmp_path, backend=InterruptingBackend(build_backend(m), after=200))
    assert res.status is ExitStatus.INTERRUPTED
    assert res.summary["exports"] == ["replay.acmi", "replay.kml"]
    f = read_acmi(tmp_path / "replay.acmi")
    names = sorted(o["Name"] for o in f.objects.values() if o.get("Type") == "Air+FixedWing")
    assert names == ["master", "slave"]
    last_t = max(s[-1][0] for s in f.samples.values())
    assert 0.9 < last_t < 1.2  # the 200 steps of 5 ms flown, not the 5 s asked for
    assert (tmp_path / "replay.kml").stat().st_size > 0
