"""``uav-jsbsim campaign SPEC.toml --out DIR``: sweeps and Monte Carlo over a mission.

Exit codes: 0 every run recorded and none ended in ``error``; 1 some run
ended in ``error`` (its message is in runs.csv); 2 a bad spec or option
(one line, nothing flown); 130 Ctrl-C (the finished runs are kept; carry on
with ``--resume``).
"""

from __future__ import annotations

import argparse
import sys

from uav_jsbsim.cli.common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK


def _print_rates(criteria: list[dict]) -> None:
    for c in criteria:
        ci = c["interval"]
        rate = "–" if c["rate"] is None else f"{100 * c['rate']:.1f} %"
        iv = "" if ci is None else f" [{100 * ci[0]:.1f} %, {100 * ci[1]:.1f} %]"
        print(f"  {c['name']:22s} {c['passed']:5d} / {c['n']:<5d} {rate:>8s}{iv}   {c['condition']}")


def cmd_campaign(args: argparse.Namespace) -> int:
    from uav_jsbsim.campaign import CampaignInterrupted, load_campaign, prepare, run_campaign
    from uav_jsbsim.campaign.executors import check_workers

    spec = load_campaign(args.spec, tuple(args.set or ()))
    if args.workers is not None:
        check_workers(args.workers)
    if args.scheduler is not None and args.executor != "dask":
        from uav_jsbsim.campaign.executors import ExecutorError

        raise ExecutorError("--scheduler names a Dask scheduler; add --executor dask")
    prep = prepare(spec)
    print(
        f"campaign {spec.name}: {spec.n_points} sweep point(s) x {spec.runs} run(s) = {spec.n_runs} runs "
        f"of {spec.mission_path.name}; criteria: {', '.join(c.name for c in prep.criteria) or 'none'}"
    )
    if spec.runs > 1 and not spec.dispersions:
        print("  note: no [[dispersion]]: the runs at a sweep point differ only by their seed")
    if args.dry_run:
        print(f"  inputs: {', '.join(prep.plan.input_columns) or 'none'}")
        print(f"  metrics: {', '.join(m.name for m in prep.metrics)}")
        print("  preflight passed; nothing flown (--dry-run)")
        return EXIT_OK
    try:
        res = run_campaign(
            spec, args.out, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
            resume=args.resume, progress=None if not args.quiet else False, echo=print, prepared=prep,
        )  # fmt: skip
    except CampaignInterrupted as exc:
        r = exc.result
        print(f"interrupted: {r.recorded} of {r.planned} runs kept in {r.out_dir / 'runs.csv'}; "
              f"carry on with --resume", file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    counts = ", ".join(f"{k} {v}" for k, v in res.by_status.items() if v)
    print(f"{res.recorded} of {res.planned} runs recorded ({counts}); {res.flown_now} flown now")
    if res.by_status.get("untrimmable", 0):
        n_untrimmable = res.by_status["untrimmable"]
        print(f"  {n_untrimmable} run(s) could not be trimmed (outside the airframe's envelope): "
              "recorded as untrimmable, not counted in the rates")  # fmt: skip
    _print_rates(res.criteria)
    print(f"  runs: {res.out_dir / 'runs.csv'}; report: {res.report}")
    return EXIT_FAILED if res.by_status.get("error", 0) else EXIT_OK


def add_commands(sub) -> None:
    """Register ``campaign`` on the ``uav-jsbsim`` sub-command parser."""
    c = sub.add_parser(
        "campaign", help="sweeps and Monte Carlo over a mission; write DIR/runs.csv, campaign.json, report.md"
    )
    c.add_argument("spec", help="campaign TOML (see campaigns/*.toml)")
    c.add_argument("--out", required=True, help="campaign folder (new or empty; with --resume, the same one)")
    c.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    c.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or Dask")  # fmt: skip
    c.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786"
    )
    c.add_argument(
        "--resume", action="store_true", help="carry on with the campaign in --out, skipping finished runs"
    )
    c.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="an extra fixed override, like [set] (repeatable; part of the spec)")  # fmt: skip
    c.add_argument(
        "--dry-run", action="store_true", help="check the spec, plan every run and preflight; fly nothing"
    )
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_campaign)
