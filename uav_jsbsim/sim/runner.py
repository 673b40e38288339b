"""One run into one folder: claim it, assemble, fly, write the summary and plots.

:func:`run_mission` is the public entry point (the CLI, ``reproduce`` and
campaigns use it). The folder is owned by the run while it writes
(:mod:`uav_jsbsim.sim.outdir`); ``log.csv`` is written as the run flies;
``mission.toml`` (the mission as flown) and ``summary.json`` are written
whatever the ending, with signals held off while they are written.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from uav_jsbsim.backends.base import Backend
from uav_jsbsim.control.base import Controller
from uav_jsbsim.mission import Mission, dump_mission
from uav_jsbsim.sim.loop import RunOutcome, deferred_signals
from uav_jsbsim.sim.outdir import OutDir, claim_out_dir
from uav_jsbsim.sim.termination import ExitStatus

__all__ = ["ExitStatus", "RunResult", "replace_controller", "run_mission"]


@dataclass
class RunResult:
    status: ExitStatus
    summary: dict
    out_dir: Path
    steps: int
    wall_time_s: float


def _progress_bar(mission: Mission, progress: bool | None):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None, None
    from tqdm import tqdm

    fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}<{remaining}]"
    bar = tqdm(total=round(mission.sim.duration_s, 3), desc=mission.name, leave=False, bar_format=fmt)

    def update(t_s: float) -> None:
        bar.update(t_s - bar.n)

    return bar, update


def run_mission(
    mission: Mission,
    out_dir: str | Path | OutDir,
    *,
    progress: bool | None = None,
    plots: bool | None = None,
    overwrite: bool = False,
    backend: Backend | None = None,
    controller: Controller | None = None,
    log_stream: TextIO | None = None,
    kind: str | None = None,
) -> RunResult:
    """Fly a mission and write ``log.csv``, ``mission.toml``, ``summary.json`` and plots into ``out_dir``.

    Parameters
    ----------
    mission : the validated mission
    out_dir : output folder (created; refused if in use, or not empty without ``overwrite``)
    progress : show a progress bar (default: when stderr is a terminal)
    plots : write PNG plots (default: ``mission.logging.plots``)
    overwrite : clear an earlier run's folder first
    backend, controller, log_stream, kind : see :func:`uav_jsbsim.sim.assemble.assemble`

    Raises
    ------
    UserError
        Before anything flies, for a folder or a setting that cannot be used. Once
        flying, every ending (including an exception) is a status in the result.
    """
    from uav_jsbsim.sim.assemble import assemble
    from uav_jsbsim.sim.summary import write_outputs

    claimed = out_dir if isinstance(out_dir, OutDir) else claim_out_dir(
        out_dir, overwrite=overwrite, command=" ".join(sys.argv[:1] + sys.argv[1:])[:2000]
    )  # fmt: skip
    try:
        # SIGINT/SIGTERM only noted from here to the written summary: one that arrives while the run
        # is set up or flies ends it as "interrupted" at the next tick (Simulation.run reads them)
        with deferred_signals():
            out = claimed.path
            simulation, trims = assemble(mission, out, backend=backend, controller=controller,
                                         log_stream=log_stream, kind=kind)  # fmt: skip
            flown = mission if kind is None else replace_controller(mission, kind)
            (out / "mission.toml").write_text(dump_mission(flown))
            bar, update = _progress_bar(mission, progress)
            simulation.progress = update
            try:
                outcome: RunOutcome = simulation.run()
            finally:
                if bar is not None:
                    bar.close()
            summary = write_outputs(
                flown, out, outcome=outcome, trims=trims, references=simulation.references,
                plots=mission.logging.plots if plots is None else plots,
            )  # fmt: skip
        return RunResult(outcome.status, summary, out, outcome.steps, outcome.wall_time_s)
    finally:
        if claimed is not out_dir:
            claimed.release()


def replace_controller(mission: Mission, kind: str) -> Mission:
    """The same mission flown with another controller kind (gains back to that kind's defaults)."""
    ctrl = dataclasses.replace(mission.controller, kind=kind, gains={})
    return dataclasses.replace(
        mission, controller=ctrl, compare=dataclasses.replace(mission.compare, controllers=())
    )
