"""Many runs of picklable missions over a ``concurrent.futures`` executor.

Sweeps, Monte Carlo dispersions, fault tolerance, aggregates and reports live in
the rest of :mod:`uav_jsbsim.campaign` (the ``uav-jsbsim campaign`` command);
this module keeps the two building blocks it, ``run`` and ``reproduce`` share.

A :class:`~uav_jsbsim.mission.Mission` is the unit of work. Workers build
their own backends (``FGFDMExec`` cannot be pickled), write their logs to
their own folders, and send back only the small summary dict. The default
executor is a local process pool; a Dask cluster plugs in through
``distributed.Client(...).get_executor()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path

from uav_jsbsim.mission import Mission
from uav_jsbsim.sim.jsonio import write_json_atomic
from uav_jsbsim.sim.runner import RunResult, run_mission


def _run_one(mission: Mission, out_dir: str) -> dict:
    return run_mission(mission, out_dir, progress=False).summary


def run_many(
    missions: Sequence[Mission],
    out_root: str | Path,
    *,
    executor: Executor | None = None,
    max_workers: int | None = None,
) -> list[dict]:
    """Fly ``missions`` (each into ``out_root/<index>_<name>``) and return their summaries in order."""
    out_root = Path(out_root)
    out_root.mkdir(parents=True, exist_ok=True)
    dirs = [str(out_root / f"{i:04d}_{m.name}") for i, m in enumerate(missions)]
    own = executor is None
    ex = executor or ProcessPoolExecutor(max_workers=max_workers)
    try:
        futures = [ex.submit(_run_one, m, d) for m, d in zip(missions, dirs, strict=False)]
        return [f.result() for f in futures]
    finally:
        if own:
            ex.shutdown()


def run_with_comparisons(
    mission: Mission,
    out_dir: str | Path,
    *,
    progress: bool | None = None,
    plots: bool | None = None,
    overwrite: bool = False,
) -> RunResult:
    """Run a mission, then the same mission with each ``[compare]`` controller; add the comparison.

    The comparison runs go into ``out_dir/compare_<kind>`` (each its own run folder);
    ``plots`` as for :func:`~uav_jsbsim.sim.runner.run_mission` (default: ``mission.logging.plots``).
    """
    from uav_jsbsim.sim.outdir import claim_out_dir
    from uav_jsbsim.sim.summary import comparison_table

    with claim_out_dir(out_dir, overwrite=overwrite) as claimed:
        result = run_mission(mission, claimed, progress=progress, plots=plots)
        if mission.compare.controllers and result.status.ok:
            others = {}
            for kind in mission.compare.controllers:
                sub = run_mission(
                    mission, claimed.path / f"compare_{kind}", progress=progress, plots=plots, kind=kind
                )
                others[kind] = sub.summary
            table = comparison_table(mission.controller.kind, result.summary, others)
            result.summary["comparison"] = table
            result.summary.setdefault("headline", []).extend(table.get("headline", []))
            write_json_atomic(claimed.path / "summary.json", result.summary)
    return result


__all__ = ["run_many", "run_with_comparisons"]
