"""One mission with its ``[compare]`` controllers: the building block of ``run``, ``reproduce`` and campaigns.

Sweeps, Monte Carlo dispersions, fault tolerance, aggregates and reports live in
the rest of :mod:`uav_jsbsim.campaign` (the ``uav-jsbsim campaign`` command).
"""

from __future__ import annotations

from pathlib import Path

from uav_jsbsim.mission import Mission
from uav_jsbsim.sim.jsonio import write_json_atomic
from uav_jsbsim.sim.runner import RunResult, run_mission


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


__all__ = ["run_with_comparisons"]
