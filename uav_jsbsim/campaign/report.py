"""campaign.json's numbers as ``report.md`` with figures (PNG under ``figures/``).

Figures (each function returns a :class:`matplotlib.figure.Figure` that tests can inspect):

* :func:`margins_ecdf` -- empirical CDF of each criterion's metric over the completed runs,
  with the criterion's bound(s) drawn: the share of runs left of a lower bound fails it;
* :func:`metric_histograms` -- histograms of the metrics;
* :func:`input_scatter` -- each criterion metric against each swept or dispersed input,
  passing runs and failing runs apart;
* :func:`sweep_heatmap` -- a metric's median (or a pass rate) over a two-axis sweep;
* :func:`sweep_lines` -- the same along a one-axis sweep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from uav_jsbsim.campaign.aggregate import cell_float, column_values, completed, passes
from uav_jsbsim.campaign.spec import CampaignSpec, Criterion
from uav_jsbsim.sim.plots import new_figure

_MAX_PANELS = 12


def fmt(v: Any) -> str:
    """Numbers in the report: 4 significant digits; missing values as an en dash."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "–"
    return str(v)


def pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f} %"


def _grid(n: int, ncols: int = 3, size: tuple[float, float] = (4.0, 3.0)) -> tuple[Figure, list]:
    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig = new_figure(size=(size[0] * ncols, size[1] * nrows))
    axes = [fig.add_subplot(nrows, ncols, k + 1) for k in range(n)]
    return fig, axes


def _bounds(line, c: Criterion | None, lw: float = 1) -> None:
    """A criterion's bound(s) as dashed red lines (``line``: the axes' axvline or axhline); none for None."""
    for bound in (c.min, c.max) if c is not None else ():
        if bound is not None:
            line(bound, color="C3", ls="--", lw=lw)


def margins_ecdf(rows: list[dict[str, str]], criteria: Sequence[Criterion]) -> Figure | None:
    """ECDF of each criterion metric (completed runs), bounds as vertical lines."""
    done = completed(rows)
    panels = [(c, sorted(vals)) for c in criteria if (vals := column_values(done, c.metric))]
    if not panels:
        return None
    fig, axes = _grid(len(panels[:_MAX_PANELS]))
    for ax, (c, vals) in zip(axes, panels, strict=False):
        y = np.arange(1, len(vals) + 1) / len(vals)
        ax.step(vals, y, where="post", color="C0")
        _bounds(ax.axvline, c)
        k = sum(passes(r, c) for r in rows)
        ax.set_title(f"{c.name}: {k}/{len(rows)} pass", fontsize=9)
        ax.set_xlabel(c.metric, fontsize=8)
        ax.set_ylabel("fraction of completed runs", fontsize=8)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    return fig


def metric_histograms(rows: list[dict[str, str]], metrics: Sequence[str]) -> Figure | None:
    done = completed(rows)
    panels = [(name, vals) for name in metrics if (vals := column_values(done, name))][:_MAX_PANELS]
    if not panels:
        return None
    fig, axes = _grid(len(panels))
    for ax, (name, vals) in zip(axes, panels, strict=True):
        ax.hist(vals, bins=min(30, max(5, int(math.sqrt(len(vals))) + 1)), color="C0", alpha=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("runs", fontsize=8)
        ax.grid(alpha=0.3)
    return fig


def _numeric_column(rows: list[dict[str, str]], col: str) -> bool:
    vals = [r.get(col, "") for r in rows]
    return any(v != "" for v in vals) and all(v == "" or cell_float(v) is not None for v in vals)


#: At most this many inputs in the scatter figure: the most influential (:func:`input_sensitivity`).
_MAX_SCATTER_INPUTS = 6


def _input_codes(rows: list[dict[str, str]], col: str) -> tuple[list[float | None], list[str] | None]:
    """An input column as numbers; a categorical one (e.g. a turbulence severity) as the index of its
    value among the sorted distinct values, its levels (None for a numeric column)."""
    if _numeric_column(rows, col):
        return [cell_float(r.get(col, "")) for r in rows], None
    levels = sorted({r.get(col, "") for r in rows} - {""})
    return [float(levels.index(r[col])) if r.get(col, "") in levels else None for r in rows], levels


def input_sensitivity(
    rows: list[dict[str, str]], inputs: Sequence[str], metrics: Sequence[str]
) -> list[dict[str, Any]]:
    """Spearman rank correlation of every input with every metric over the completed runs.

    Returns one entry per input that varies, most influential first (largest
    |rho| over the metrics): ``{"input", "levels" (categorical inputs: the
    values in code order, else None), "rho": {metric: rho or None}, "max_abs"}``.
    A rank correlation sees monotone effects of any shape; with n runs, |rho|
    below about 2 / sqrt(n) is within sampling noise.
    """
    from scipy.stats import spearmanr

    done = completed(rows)
    out = []
    for col in inputs:
        x, levels = _input_codes(done, col)
        if len({v for v in x if v is not None}) < 2:
            continue
        rho: dict[str, float | None] = {}
        for m in metrics:
            pairs = [(a, b) for a, b in zip(x, (cell_float(r.get(m)) for r in done), strict=True)
                     if a is not None and b is not None]  # fmt: skip
            if len(pairs) < 3 or len({b for _, b in pairs}) < 2:
                rho[m] = None
                continue
            r = float(spearmanr(*zip(*pairs, strict=True)).statistic)
            rho[m] = r if math.isfinite(r) else None
        finite = [abs(v) for v in rho.values() if v is not None]
        out.append({"input": col, "levels": levels, "rho": rho, "max_abs": max(finite) if finite else 0.0})
    # stable: ties keep the spec's order
    return sorted(out, key=lambda e: -e["max_abs"])


def input_scatter(
    rows: list[dict[str, str]],
    inputs: Sequence[str],
    criteria: Sequence[Criterion],
    extra: Sequence[str] = (),
) -> Figure | None:
    """Each criterion metric (and ``extra`` metrics) against the inputs; pass vs fail coloured.

    With more inputs than fit (:data:`_MAX_SCATTER_INPUTS`), the most influential ones
    (largest |Spearman rho| with a criterion metric, :func:`input_sensitivity`); categorical
    inputs are plotted at the index of their value.
    """
    targets: list[tuple[str, Criterion | None]] = [(c.metric, c) for c in criteria]
    targets += [(m, None) for m in extra if m not in {t for t, _ in targets}]
    targets = [(m, c) for m, c in targets if _numeric_column(completed(rows), m)][:4]
    ranked = input_sensitivity(rows, inputs, [m for m, _ in targets])
    xs = [e["input"] for e in ranked][:_MAX_SCATTER_INPUTS]
    xs = [c for c in inputs if c in xs]  # in the spec's order
    levels = {e["input"]: e["levels"] for e in ranked}
    if not xs or not targets:
        return None
    fig = new_figure(size=(3.2 * len(xs), 2.8 * len(targets)))
    for i, (metric, crit) in enumerate(targets):
        for j, col in enumerate(xs):
            ax = fig.add_subplot(len(targets), len(xs), i * len(xs) + j + 1)
            done = completed(rows)
            pts = [(xv, cell_float(r.get(metric)), crit is None or passes(r, crit))
                   for xv, r in zip(_input_codes(done, col)[0], done, strict=True)]  # fmt: skip
            pts = [p for p in pts if p[0] is not None and p[1] is not None]
            for ok, colour, label in ((True, "C2", "pass"), (False, "C3", "fail")):
                sel = [(x, y) for x, y, o in pts if o == ok]
                if sel:
                    ax.scatter(*zip(*sel, strict=True), s=10, color=colour, label=label, alpha=0.8)
            _bounds(ax.axhline, crit, lw=0.8)
            if levels.get(col):
                ax.set_xticks(range(len(levels[col])), levels[col])
            if i == len(targets) - 1:
                ax.set_xlabel(col, fontsize=7)
            if j == 0:
                ax.set_ylabel(metric, fontsize=7)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    return fig


def _axis_labels(values: Sequence[Any]) -> list[str]:
    return [fmt(v) if isinstance(v, int | float) else str(v) for v in values]


def heatmap_grid(points: Sequence[dict], spec: CampaignSpec, key: tuple[str, str]) -> np.ndarray:
    """(n0, n1) array of ``points[p][key[0]][key[1]]`` (point p = i0 * n1 + i1), NaN when missing."""
    n0, n1 = len(spec.sweeps[0].values), len(spec.sweeps[1].values)
    grid = np.full((n0, n1), np.nan)
    for p, pt in enumerate(points):
        v = pt[key[0]].get(key[1])
        if isinstance(v, dict):
            v = v.get("rate")
        grid[p // n1, p % n1] = np.nan if v is None else float(v)
    return grid


def sweep_heatmap(points: Sequence[dict], spec: CampaignSpec, key: tuple[str, str], title: str) -> Figure:
    """A value per point of a two-axis sweep: rows = first axis, columns = second; cells annotated."""
    from matplotlib.colors import TwoSlopeNorm

    grid = heatmap_grid(points, spec, key)
    fig = new_figure(size=(1.1 * grid.shape[1] + 3.0, 0.7 * grid.shape[0] + 2.0))
    ax = fig.add_subplot()
    finite = grid[np.isfinite(grid)]
    norm = None
    cmap = "viridis"
    if key[0] == "median" and "ratio" in key[1] and finite.size and finite.min() < 1 < finite.max():
        norm, cmap = TwoSlopeNorm(vcenter=1.0, vmin=finite.min(), vmax=finite.max()), "RdBu"
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, norm=norm)
    fig.colorbar(im, ax=ax, label=key[1] if key[0] == "median" else f"pass rate: {key[1]}")
    ax.set_yticks(range(grid.shape[0]), _axis_labels([v[0] for v in spec.sweeps[0].values]))
    ax.set_xticks(range(grid.shape[1]), _axis_labels([v[0] for v in spec.sweeps[1].values]))
    ax.set_ylabel(spec.sweeps[0].label)
    ax.set_xlabel(spec.sweeps[1].label)
    for (i, j), v in np.ndenumerate(grid):
        r, g, b, _ = im.cmap(im.norm(v)) if np.isfinite(v) else (1.0, 1.0, 1.0, 1.0)
        dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5  # relative luminance of the cell
        ax.text(j, i, fmt(float(v)) if np.isfinite(v) else "–", ha="center", va="center", fontsize=8,
                color="white" if dark else "black")  # fmt: skip
    ax.set_title(title, fontsize=10)
    return fig


def sweep_lines(points: Sequence[dict], spec: CampaignSpec, criteria: Sequence[Criterion]) -> Figure | None:
    """One-axis sweep: the pass rate of each criterion and the median of its metric along the axis."""
    ax0 = spec.sweeps[0]
    xs = [v[0] for v in ax0.values]
    numeric = all(isinstance(x, int | float) and not isinstance(x, bool) for x in xs)
    xpos = xs if numeric else list(range(len(xs)))
    fig, axes = _grid(1 + len(criteria[: _MAX_PANELS - 1]))
    names = ["all", *[c.name for c in criteria]]
    rate = [[pt["criteria"][n]["rate"] for pt in points] for n in names]
    for n, r in zip(names, rate, strict=True):
        axes[0].plot(xpos, [np.nan if v is None else v for v in r], marker="o", label=n)
    axes[0].set_ylabel("pass rate")
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7)
    for ax, c in zip(axes[1:], criteria, strict=False):
        med = [pt["median"].get(c.metric) for pt in points]
        ax.plot(xpos, [np.nan if v is None else v for v in med], marker="o", color="C1")
        _bounds(ax.axhline, c)
        ax.set_ylabel(f"median {c.metric}", fontsize=8)
    for ax in axes:
        ax.set_xlabel(ax0.label, fontsize=8)
        if not numeric:
            ax.set_xticks(xpos, _axis_labels(xs))
        ax.grid(alpha=0.3)
    return fig


def figures(
    rows: list[dict[str, str]],
    *,
    spec: CampaignSpec,
    criteria: Sequence[Criterion],
    metrics: Sequence[str],
    inputs: Sequence[str],
    points: Sequence[dict],
) -> dict[str, tuple[Figure, str]]:
    """Every figure of the report: file stem -> (figure, caption)."""
    out: dict[str, tuple[Figure, str]] = {}
    f = margins_ecdf(rows, criteria)
    if f is not None:
        out["margins_ecdf"] = (f, "Empirical CDF of each pass criterion's metric over the completed runs; "
                                  "dashed: the criterion's bound")  # fmt: skip
    f = metric_histograms(rows, metrics)
    if f is not None:
        out["metrics_hist"] = (f, "Histograms of the metrics (completed runs)")
    extra = [spec.report.heatmap] if spec.report.heatmap else []
    f = input_scatter(rows, inputs, criteria, extra)
    if f is not None:
        out["inputs_scatter"] = (f, "Criterion metrics against the swept and dispersed inputs (the most "
                                    "influential ones, by |Spearman rho|; green: passes that criterion, "
                                    "red: fails)")  # fmt: skip
    if len(spec.sweeps) == 2 and points:
        if spec.report.heatmap:
            m = spec.report.heatmap
            out["heatmap"] = (sweep_heatmap(points, spec, ("median", m), f"median {m} per sweep point"),
                              f"Median of {m} at each sweep point")  # fmt: skip
        out["heatmap_pass"] = (
            sweep_heatmap(points, spec, ("criteria", "all"), "pass rate (every criterion)"),
            "Share of runs at each sweep point that pass every criterion",
        )
    elif len(spec.sweeps) == 1 and points:
        f = sweep_lines(points, spec, criteria)
        if f is not None:
            out["sweep"] = (f, "Pass rates and criterion metrics along the sweep")
    return out


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _interval(c: dict) -> str:
    return "–" if c["interval"] is None else f"[{pct(c['interval'][0])}, {pct(c['interval'][1])}]"


def _point_text(pt: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {fmt(v)}" for k, v in pt["values"].items())


def _sweep_section(agg: dict[str, Any], spec: CampaignSpec, criteria: Sequence[Criterion]) -> list[str]:
    """The report's sweep points: a table per point, and where each criterion holds."""
    if not agg["points"]:
        return []
    L = ["", "## Sweep points", ""]
    cols = list(agg["points"][0]["values"])
    extra = [spec.report.heatmap] if spec.report.heatmap else []
    show = list(dict.fromkeys([c.metric for c in criteria] + extra))
    L += _table(
        ["point", *[f"`{c}`" for c in cols], "runs", "completed", "all criteria",
         *[f"median `{m}`" for m in show]],
        [[str(pt["point"]), *[fmt(pt["values"][c]) for c in cols], str(pt["runs"]),
          str(pt["by_status"].get("completed", 0)), pct(pt["criteria"]["all"]["rate"]),
          *[fmt(pt["median"].get(m)) for m in show]] for pt in agg["points"]],
    )  # fmt: skip
    L += ["", "### Where each criterion holds", ""]
    unflown = [pt for pt in agg["points"] if pt["runs"] and pt["criteria"]["all"]["n"] == 0]
    if unflown:
        where = "; ".join(_point_text(pt) for pt in unflown)
        L.append(f"- not flown (no trim, `untrimmable`): {where}.")
    for c in agg["criteria"]:
        if c["name"] == "all":
            continue
        bad = [pt for pt in agg["points"] if pt["criteria"][c["name"]]["rate"] not in (1.0, None)]
        if not bad:
            L.append(f"- `{c['name']}` holds at every {'flown ' if unflown else ''}sweep point.")
        else:
            where = "; ".join(f"{_point_text(pt)} ({pct(pt['criteria'][c['name']]['rate'])})" for pt in bad)
            L.append(f"- `{c['name']}` fails at {len(bad)} of {len(agg['points'])} points: {where}.")
    return L


def write_report(
    out_dir: Path,
    campaign: dict[str, Any],
    rows: list[dict[str, str]],
    *,
    spec: CampaignSpec,
    criteria: Sequence[Criterion],
    inputs: Sequence[str],
) -> Path:
    """Write ``report.md`` and ``figures/*.png`` from campaign.json's content and the rows of runs.csv."""
    agg = campaign["aggregates"]
    conf = agg["confidence"]
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    metric_names = [k for k, v in agg["metrics"].items() if not v["timing"]]
    figs = figures(
        rows, spec=spec, criteria=criteria, metrics=metric_names, inputs=inputs, points=agg["points"]
    )
    L: list[str] = [f"# Campaign {spec.name}", ""]
    if spec.description:
        L += [spec.description, ""]
    runs = agg["runs"]
    L += [
        f"- spec: `{spec.source}`; mission: `{spec.mission_path}`",
        f"- {spec.n_points} sweep point(s) x {spec.runs} run(s) = {runs['planned']} runs planned, "
        f"{runs['recorded']} recorded" + ("" if runs["recorded"] == runs["planned"] else " (**incomplete**: "
                                          "carry on with `--resume`)"),
        f"- campaign seed {spec.seed}; executed on {campaign.get('execution', {}).get('executor', '?')}",
        "",
        "## Runs by status",
        "",
    ]  # fmt: skip
    L += _table(["status", "runs"], [[k, str(v)] for k, v in runs["by_status"].items()])
    if runs["by_status"].get("untrimmable", 0):
        L += ["", "`untrimmable`: the airframe has no trim at that flight condition (outside its envelope; "
              "the reason is in runs.csv's `detail`). Such runs are not trials: they are left out of the "
              "pass rates below, and their heatmap cells are empty."]  # fmt: skip
    L += ["", f"## Pass criteria ({100 * conf:g} % Wilson intervals)", ""]
    L += _table(
        ["criterion", "condition", "passed / runs", "rate", "interval"],
        [[c["name"], f"`{c['condition']}`", f"{c['passed']} / {c['n']}", pct(c["rate"]), _interval(c)]
         for c in agg["criteria"]],
    )  # fmt: skip
    pnames = list(next(iter(agg["metrics"].values()))["percentiles"]) if agg["metrics"] else []
    L += ["", "## Metrics (completed runs)", ""]
    L += _table(
        ["metric", "unit", "n", "mean", *pnames, "min", "max"],
        [[f"`{k}`", v["unit"], str(v["n"]), fmt(v["mean"]), *[fmt(v["percentiles"][p]) for p in pnames],
          fmt(v["min"]), fmt(v["max"])] for k, v in agg["metrics"].items()],
    )  # fmt: skip
    L += _sweep_section(agg, spec, criteria)
    crit_metrics = list(dict.fromkeys(c.metric for c in criteria))
    n_done = len(completed(rows))
    ranked = input_sensitivity(rows, inputs, crit_metrics) if crit_metrics and n_done >= 3 else []
    if ranked:
        noise = 2.0 / math.sqrt(n_done)
        L += ["", "## Which inputs matter", "",
              f"Spearman rank correlation of each input with each criterion's metric over the {n_done} "
              f"completed runs, most influential first; |rho| below about {noise:.2f} (2 / sqrt(n)) is "
              "within sampling noise. Categorical inputs: the order of their values.", ""]  # fmt: skip
        L += _table(
            ["input", *[f"`{m}`" for m in crit_metrics]],
            [[f"`{e['input']}`" + (f" ({' < '.join(e['levels'])})" if e["levels"] else ""),
              *[fmt(e["rho"][m]) for m in crit_metrics]] for e in ranked],
        )  # fmt: skip
    if figs:
        L += ["", "## Figures", ""]
        for stem, (fig, caption) in figs.items():
            fig.savefig(fig_dir / f"{stem}.png", dpi=110)
            L += [f"![{caption}](figures/{stem}.png)", "", f"*{caption}.*", ""]
    ex = campaign.get("execution", {})
    if ex:
        L += ["## Execution", ""]
        L += [f"- {ex.get('executor', '')}; wall time {fmt(ex.get('wall_time_s'))} s for "
              f"{ex.get('runs_flown', 0)} runs flown now ({fmt(ex.get('runs_per_s'))} runs/s); worker deaths "
              f"{ex.get('worker_deaths', 0)}, runs flown again {ex.get('resubmitted', 0)}"]  # fmt: skip
    path = out_dir / "report.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(L) + "\n")
    tmp.replace(path)
    return path
