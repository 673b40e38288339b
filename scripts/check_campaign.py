"""Recompute a campaign's aggregates from its runs.csv, independently, and compare with campaign.json.

An audit of a finished (or interrupted) campaign folder: pandas reads
``runs.csv``, scipy gives the Wilson intervals (``binomtest(...).proportion_ci``),
and every pass count, rate, interval and metric statistic of
``campaign.json`` -- the numbers ``report.md`` prints -- is checked against
them, overall and per sweep point. Runs recorded as ``untrimmable`` are not
trials and are left out of the rates (as the campaign does). Nothing of the
package's aggregation code is used.

Usage::

    python scripts/check_campaign.py runs/formation_mc
    python scripts/check_campaign.py runs/envelope_attitude

Prints one line per check group and exits 1 on any mismatch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import binomtest

NOT_TRIALS = ("untrimmable",)


def _passes(df: pd.DataFrame, criteria: list[dict]) -> dict[str, pd.Series]:
    done = df.status == "completed"
    out = {"completed": done}
    for c in criteria:
        v = pd.to_numeric(df[c["metric"]], errors="coerce")
        ok = done & v.notna()
        if c.get("min") is not None:
            ok &= v >= c["min"]
        if c.get("max") is not None:
            ok &= v <= c["max"]
        out[c["name"]] = ok
    out["all"] = done & np.logical_and.reduce([out[c["name"]] for c in criteria]) if criteria else done
    return out


def _close(a: float | None, b: float | None, rel: float = 1e-9) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-12)


def check_rates(df: pd.DataFrame, criteria: list[dict], stored: list[dict], conf: float) -> list[str]:
    trials = df[~df.status.isin(NOT_TRIALS)]
    passes = _passes(trials, criteria)
    bad = []
    for c in stored:
        k, n = int(passes[c["name"]].sum()), len(trials)
        if (c["passed"], c["n"]) != (k, n):
            bad.append(f"{c['name']}: {c['passed']}/{c['n']} stored, {k}/{n} recomputed")
            continue
        if n:
            ci = binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
            if not (
                _close(c["rate"], k / n)
                and _close(c["interval"][0], ci.low)
                and _close(c["interval"][1], ci.high)
            ):
                bad.append(
                    f"{c['name']}: rate/interval {c['rate']} {c['interval']} vs {k / n} [{ci.low}, {ci.high}]"
                )
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="a campaign folder (runs.csv, campaign.json)")
    args = ap.parse_args(argv)
    df = pd.read_csv(args.folder / "runs.csv")
    camp = json.loads((args.folder / "campaign.json").read_text())
    agg, criteria = camp["aggregates"], camp["criteria"]
    conf = float(agg.get("confidence", 0.95))
    problems: list[str] = []

    counts = df.status.value_counts().to_dict()
    stored_counts = {k: v for k, v in agg["runs"]["by_status"].items() if v}
    ok = stored_counts == counts and agg["runs"]["recorded"] == len(df)
    print(f"runs: {len(df)} recorded, by status {counts}: {'ok' if ok else 'MISMATCH ' + str(stored_counts)}")
    problems += [] if ok else ["status counts"]

    bad = check_rates(df, criteria, agg["criteria"], conf)
    n_crit = len(agg["criteria"])
    print(f"pass rates and {100 * conf:g} % Wilson intervals ({n_crit}): {'ok' if not bad else bad}")
    problems += bad

    done = df[df.status == "completed"]
    bad = []
    pct = [float(p[1:]) for p in next(iter(agg["metrics"].values()))["percentiles"]] if agg["metrics"] else []
    for name, st in agg["metrics"].items():
        vals = pd.to_numeric(done[name], errors="coerce").dropna()
        if st["n"] != len(vals):
            bad.append(f"{name}: n {st['n']} vs {len(vals)}")
        elif len(vals) and not (
            _close(st["mean"], vals.mean()) and st["min"] == vals.min() and st["max"] == vals.max()
            and all(_close(st["percentiles"][f"p{p:g}"], vals.quantile(p / 100)) for p in pct)
        ):  # fmt: skip
            bad.append(f"{name}: mean/min/max/percentiles differ")
    print(f"metric statistics over completed runs ({len(agg['metrics'])}): {'ok' if not bad else bad}")
    problems += bad

    bad = []
    for pt in agg.get("points") or []:
        rows = df[df.point == pt["point"]]
        bad += [
            f"point {pt['point']}: {b}" for b in check_rates(rows, criteria, _as_list(pt["criteria"]), conf)
        ]
        rdone = rows[rows.status == "completed"]
        for name, med in pt["median"].items():
            vals = pd.to_numeric(rdone[name], errors="coerce").dropna()
            if not _close(med, float(vals.median()) if len(vals) else None):
                bad.append(f"point {pt['point']}: median {name} {med} vs {vals.median()}")
    if agg.get("points"):
        print(f"sweep points ({len(agg['points'])}): rates and medians {'ok' if not bad else bad}")
    problems += bad
    print("campaign.json matches runs.csv" if not problems else f"{len(problems)} MISMATCH(ES)")
    return 1 if problems else 0


def _as_list(per_point: dict[str, dict]) -> list[dict]:
    return [{"name": k, **v} for k, v in per_point.items()]


if __name__ == "__main__":
    sys.exit(main())
