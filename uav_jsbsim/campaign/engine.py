"""Run a campaign: plan, preflight, fly on an executor, record, aggregate, report.

Before anything flies: the spec is checked (:mod:`.spec`), every run's
mission is built and validated (:func:`.draws.plan`), the criteria are
checked against the metrics the missions produce, and a *preflight* flies one
step of each distinct configuration (backend, aircraft, controller, reference)
with every dispersed field at its central value, so that a field the backend
cannot honour (say, a truth-model override JSBSim has no property for) stops
the campaign at once instead of failing every run.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_jsbsim.campaign.aggregate import aggregate, read_runs
from uav_jsbsim.campaign.draws import Plan, plan
from uav_jsbsim.campaign.executors import RunExecutor, make_executor
from uav_jsbsim.campaign.rows import (
    FINAL_STATUSES,
    ID_COLUMNS,
    Metric,
    campaign_metrics,
    default_criteria,
    is_result,
)
from uav_jsbsim.campaign.spec import CampaignSpec, CampaignSpecError, Criterion
from uav_jsbsim.campaign.store import RunStore
from uav_jsbsim.campaign.worker import Job, Outcome, fault_from_env, unpack
from uav_jsbsim.mission import Mission
from uav_jsbsim.sim.loop import deferred_signals, sigterm_interrupts


@dataclass
class CampaignResult:
    """What a campaign did (also in ``DIR/campaign.json``)."""

    out_dir: Path
    planned: int
    recorded: int
    by_status: dict[str, int]
    criteria: list[dict]
    report: Path | None
    interrupted: bool = False
    executor: str = ""
    flown_now: int = 0
    campaign: dict[str, Any] = field(default_factory=dict, repr=False)


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign: the finished runs are kept (``.result``); ``--resume`` carries on."""

    def __init__(self, result: CampaignResult) -> None:
        super().__init__("campaign interrupted")
        self.result = result


@dataclass(frozen=True)
class Prepared:
    """A checked campaign, ready to fly."""

    spec: CampaignSpec
    plan: Plan
    metrics: tuple[Metric, ...]
    criteria: tuple[Criterion, ...]
    columns: tuple[str, ...]


def prepare(spec: CampaignSpec, *, preflight: bool = True) -> Prepared:
    """Plan every run, fix the columns and criteria, and preflight (see the module docstring)."""
    p = plan(spec)
    missions = [r.mission for r in p.runs]
    metrics = campaign_metrics(missions)
    criteria = spec.criteria or tuple(default_criteria(missions))
    names = [m.name for m in metrics]
    numeric_inputs = [c for c in p.input_columns if _numeric_input(p, c)]
    for i, c in enumerate(spec.criteria):
        if c.metric not in names and c.metric not in numeric_inputs:
            raise CampaignSpecError(
                f"{spec.source.name}: criterion[{i}].metric = {c.metric!r} is not a metric of this campaign; "
                f"its metrics: {', '.join(n for n in names if n not in ('run_time_s',))}"
            )
    if spec.report.heatmap is not None and spec.report.heatmap not in names:
        raise CampaignSpecError(
            f"{spec.source.name}: report.heatmap = {spec.report.heatmap!r} is not a metric of this campaign; "
            f"its metrics: {', '.join(names)}"
        )
    if any(c.name in ("completed", "all") for c in criteria):
        raise CampaignSpecError(
            f"{spec.source.name}: the criterion names 'completed' and 'all' are the report's own"
        )
    columns = (*ID_COLUMNS, *p.input_columns, *names, "worker")
    prepared = Prepared(spec, p, tuple(metrics), tuple(criteria), columns)
    if preflight:
        _preflight(prepared)
    return prepared


def _numeric_input(p: Plan, col: str) -> bool:
    vals = [r.inputs.get(col) for r in p.runs[:200]]
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)


def _one_step(m: Mission) -> Mission:
    sim = dataclasses.replace(m.sim, duration_s=m.sim.dt_s, linger_s=0.0)
    return dataclasses.replace(m, sim=sim)


def _preflight(prep: Prepared) -> None:
    from uav_jsbsim.campaign.batch import run_with_comparisons

    seen: dict[tuple, int] = {}
    for p, m in enumerate(prep.plan.central_missions):
        key = (
            m.sim.backend,
            m.sim.earth,
            m.aircraft.name,
            m.member_aircraft(),
            m.controller.kind,
            m.reference.kind,
            m.compare.controllers,
        )
        seen.setdefault(key, p)
    dispersed = [d.field for d in prep.spec.dispersions]
    for key, p in seen.items():
        mission = _one_step(prep.plan.central_missions[p])
        with tempfile.TemporaryDirectory(prefix="uav-campaign-preflight-") as tmp:
            try:
                run_with_comparisons(mission, Path(tmp) / "flight", progress=False, plots=False)
            except Exception as exc:
                text = f"{type(exc).__name__}: {exc}"
                named = [f for f in dispersed if f.rsplit(".", 1)[-1] in text]
                culprit = f" (it names the dispersed field {', '.join(named)})" if named else ""
                raise CampaignSpecError(
                    f"{prep.spec.source.name}: preflight: the mission at sweep point {p} ({key[0]} backend, "
                    f"controller {key[3]}) with every dispersed field at its central value does not fly: "
                    f"{text}{culprit}. Nothing was run"
                ) from exc


def _row(prep: Prepared, out: Outcome) -> dict[str, Any]:
    r = prep.plan.runs[out.run]
    row = {"run": r.run, "seed": r.seed, "point": r.point, "draw": r.draw, "status": out.status}
    row |= {"detail": out.detail, **r.inputs, **out.metrics}
    return row | {"run_time_s": out.run_time_s, "worker": out.worker}


def _progress_bar(total: int, initial: int, name: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="run", disable=not enabled, dynamic_ncols=True,
                smoothing=0.05)  # fmt: skip


def _todo(prep: Prepared, done) -> list:
    """The runs not yet done, in run order; draw by draw when paired (a stopped campaign holds pairs)."""
    todo = [r for r in prep.plan.runs if r.run not in done]
    if prep.spec.paired:
        todo.sort(key=lambda r: (r.draw, r.point))
    return todo


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    executor: str | RunExecutor = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool | None = None,
    echo: Callable[[str], None] | None = None,
    prepared: Prepared | None = None,
) -> CampaignResult:
    """Fly every run of ``spec`` not yet in ``out_dir/runs.csv``; write campaign.json and report.md.

    Parameters
    ----------
    spec : a checked campaign (:func:`~uav_jsbsim.campaign.spec.load_campaign`)
    out_dir : the campaign folder (created; must be empty unless ``resume``)
    executor : ``"local"`` (process pool), ``"dask"``, or an executor instance
    workers : worker processes (local pool or a new Dask LocalCluster); default: one per core
    scheduler : address of a running Dask scheduler (``executor="dask"`` only)
    resume : carry on with the campaign already in ``out_dir`` (same spec), skipping finished runs
    progress : progress bar over runs (default: when stderr is a terminal)
    echo : where to print status lines (default: nowhere)

    A ``KeyboardInterrupt`` (Ctrl-C) or SIGTERM stops the workers, keeps the
    finished runs, writes the (partial) aggregates and report, then raises
    :class:`CampaignInterrupted`.
    """
    say = echo or (lambda _s: None)
    prep = prepared or prepare(spec)
    out = Path(out_dir)
    ex = executor if isinstance(executor, RunExecutor) else make_executor(executor, workers=workers,
                                                                           scheduler=scheduler)  # fmt: skip
    store = RunStore(out, prep.columns, spec.resolved(), resume=resume)
    fault = fault_from_env()
    t0 = time.perf_counter()
    flown = 0
    interrupted = False
    description = ""
    try:
        todo = _todo(prep, store.done)
        jobs = [Job(r.run, r.mission, spec.keep_logs, fault) for r in todo]
        if progress is None:
            progress = sys.stderr.isatty()
        if resume:
            say(f"resuming: {len(store.done)} of {spec.n_runs} runs already done, {len(jobs)} to fly")
        bar = _progress_bar(spec.n_runs, len(store.done), spec.name, progress)
        counts = {**dict.fromkeys(FINAL_STATUSES, 0), **Counter(store.done.values())}

        def on_outcome(o: Outcome) -> None:
            nonlocal flown
            if not is_result(o.status):
                return  # "interrupted": not a result; a resume flies it again
            if not store.append(_row(prep, o)):
                return
            if o.files:
                unpack(o.files, out / "runs" / f"run_{o.run:05d}")
            flown += 1
            counts[o.status] = counts.get(o.status, 0) + 1
            bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in counts.items() if v), refresh=False)
            bar.update(1)

        try:
            if jobs:
                with ex:
                    description = ex.describe()
                    say(f"{spec.name}: {len(jobs)} runs on {description} -> {out}")
                    with sigterm_interrupts():  # SIGTERM (a scheduler, `kill`) stops like Ctrl-C
                        ex.run(jobs, on_outcome)
            else:
                description = "nothing left to fly"
        except KeyboardInterrupt:
            # (A Ctrl-C that lands while the workers shut down after the last run loses nothing.)
            interrupted = len(store.done) < spec.n_runs
        finally:
            bar.close()
        wall = time.perf_counter() - t0
        with deferred_signals():  # a second signal must not cut campaign.json or the report
            store.finish()
            execution = {
                "executor": description,
                "wall_time_s": wall,
                "runs_flown": flown,
                "runs_per_s": flown / wall if wall > 0 and flown else None,
                "worker_deaths": ex.worker_deaths,
                "resubmitted": ex.resubmitted,
                "interrupted": interrupted,
            }
            result = finalise(prep, out, execution)
    finally:
        store.close()
    result.interrupted = interrupted
    result.flown_now = flown
    if interrupted:
        raise CampaignInterrupted(result)
    return result


def finalise(prep: Prepared, out: Path, execution: dict[str, Any]) -> CampaignResult:
    """Aggregates from runs.csv -> campaign.json, then report.md."""
    from uav_jsbsim.campaign.report import write_report

    spec = prep.spec
    rows = read_runs(out / "runs.csv")
    agg = aggregate(
        rows, planned=spec.n_runs, criteria=prep.criteria, metrics=prep.metrics, points=prep.plan.points,
        confidence=spec.report.confidence, percentiles=spec.report.percentiles,
    )  # fmt: skip
    campaign = {
        "spec": spec.resolved(),
        "criteria": [dataclasses.asdict(c) for c in prep.criteria],
        "criteria_are_defaults": not spec.criteria,
        "columns": list(prep.columns),
        "aggregates": agg,
        "execution": execution,
    }
    path = out / "campaign.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(campaign, indent=2, default=str))
    tmp.replace(path)
    report = write_report(
        out, campaign, rows, spec=spec, criteria=prep.criteria, inputs=prep.plan.input_columns
    )
    return CampaignResult(
        out_dir=out, planned=spec.n_runs, recorded=len(rows), by_status=agg["runs"]["by_status"],
        criteria=agg["criteria"], report=report, executor=execution.get("executor", ""), campaign=campaign,
    )  # fmt: skip
