"""Aggregates of a campaign, computed from runs.csv itself (so the report says what the file holds).

* **Pass criteria**: a run passes a criterion when it completed and its metric
  lies within the criterion's bounds (a missing value fails). ``completed``
  (status == completed) comes first and ``all`` (every criterion at once)
  last. Each gets the pass count, the rate and its Wilson score interval
  (Wilson 1927, "Probable inference, the law of succession, and statistical
  inference", JASA 22(158)), which keeps its coverage near the nominal level
  for small samples and rates near 0 or 1, where the normal approximation fails.
* **Metrics**: count, mean, standard deviation, min, max and percentiles
  (linear interpolation between order statistics) over the completed runs.
* **Sweep points**: the same per point (pass rates, medians), for the heatmaps.
"""

from __future__ import annotations

import csv
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uav_jsbsim.campaign.rows import FINAL_STATUSES, NOT_FLOWN, Metric
from uav_jsbsim.campaign.spec import Criterion


def wilson_interval(passed: int, n: int, confidence: float = 0.95) -> tuple[float, float] | None:
    """Wilson score interval of a binomial proportion ``passed / n`` (None when n = 0)."""
    if n <= 0:
        return None
    from scipy.special import ndtri

    z = float(ndtri(0.5 + confidence / 2.0))
    p = passed / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    return max(0.0, centre - half), min(1.0, centre + half)


def read_runs(path: str | Path) -> list[dict[str, str]]:
    """runs.csv as a list of rows (column -> cell text)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def cell_float(text: str | None) -> float | None:
    """A numeric cell, or None when empty / not a number."""
    if text is None or text == "":
        return None
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def completed(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """The rows of the runs that completed."""
    return [r for r in rows if r.get("status") == "completed"]


def column_values(rows: list[dict[str, str]], name: str) -> list[float]:
    """The finite numbers of column ``name`` (empty and non-numeric cells left out)."""
    return [v for v in (cell_float(r.get(name)) for r in rows) if v is not None]


def passes(row: dict[str, str], c: Criterion) -> bool:
    return row.get("status") == "completed" and c.passes(cell_float(row.get(c.metric)))


def _rate(flags: Sequence[bool], confidence: float) -> dict[str, Any]:
    n, k = len(flags), int(sum(flags))
    ci = wilson_interval(k, n, confidence)
    return {"passed": k, "n": n, "rate": k / n if n else None, "interval": list(ci) if ci else None}


def criteria_rates(
    rows: list[dict[str, str]], criteria: Sequence[Criterion], confidence: float
) -> list[dict]:
    """``completed``, each criterion, then ``all``: pass counts, rates, Wilson intervals.

    The denominators are the runs that flew: ``untrimmable`` runs (:data:`NOT_FLOWN`) are not trials.
    """
    rows = [r for r in rows if r.get("status") not in NOT_FLOWN]
    done = [r.get("status") == "completed" for r in rows]
    every = [ok and all(passes(r, c) for c in criteria) for ok, r in zip(done, rows, strict=True)]
    entries = [
        ("completed", "status == completed", "the run ended normally", done),
        *((c.name, c.text(), c.description, [passes(r, c) for r in rows]) for c in criteria),
        ("all", "completed and every criterion", "", every),
    ]
    return [
        {"name": name, "condition": cond, "description": desc, **_rate(flags, confidence)}
        for name, cond, desc, flags in entries
    ]


def _stats(values: list[float], percentiles: Sequence[float]) -> dict[str, Any]:
    if not values:
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None,
                "percentiles": {f"p{p:g}": None for p in percentiles}}  # fmt: skip
    a = np.asarray(values, dtype=float)
    q = np.percentile(a, list(percentiles))
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else None,
        "min": float(a.min()),
        "max": float(a.max()),
        "percentiles": {f"p{p:g}": float(v) for p, v in zip(percentiles, q, strict=True)},
    }


def metric_stats(rows: list[dict[str, str]], metrics: Sequence[Metric], percentiles: Sequence[float]) -> dict:
    done = completed(rows)
    return {
        m.name: {
            "unit": m.unit,
            "description": m.description,
            "timing": m.timing,
            **_stats(column_values(done, m.name), percentiles),
        }
        for m in metrics
    }


def _counts(rows: list[dict[str, str]]) -> dict[str, int]:
    return {**dict.fromkeys(FINAL_STATUSES, 0), **Counter(r["status"] for r in rows)}


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def point_stats(
    rows: list[dict[str, str]],
    points: Sequence[dict[str, Any]],
    criteria: Sequence[Criterion],
    metrics: Sequence[Metric],
    confidence: float,
) -> list[dict]:
    """Per sweep point: counts, pass rates (with intervals) and the median of every metric."""
    by_point: dict[int, list[dict[str, str]]] = {}
    for r in rows:
        by_point.setdefault(int(r["point"]), []).append(r)
    out = []
    for p, values in enumerate(points):
        rs = by_point.get(p, [])
        done = completed(rs)
        med = {m.name: _median(column_values(done, m.name)) for m in metrics}
        crit = {c["name"]: {k: c[k] for k in ("passed", "n", "rate", "interval")}
                for c in criteria_rates(rs, criteria, confidence)}  # fmt: skip
        out.append({"point": p, "values": values, "runs": len(rs), "by_status": _counts(rs),
                    "criteria": crit, "median": med})  # fmt: skip
    return out


def aggregate(
    rows: list[dict[str, str]],
    *,
    planned: int,
    criteria: Sequence[Criterion],
    metrics: Sequence[Metric],
    points: Sequence[dict[str, Any]],
    confidence: float,
    percentiles: Sequence[float],
) -> dict[str, Any]:
    """Everything campaign.json's ``aggregates`` holds."""
    return {
        "runs": {"planned": planned, "recorded": len(rows), "by_status": _counts(rows)},
        "confidence": confidence,
        "criteria": criteria_rates(rows, criteria, confidence),
        "metrics": metric_stats(rows, metrics, percentiles),
        "points": point_stats(rows, points, criteria, metrics, confidence) if len(points) > 1 else [],
    }
