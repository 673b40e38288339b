"""campaign.json and report.md say what runs.csv holds (recomputed here with pandas and scipy)."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from campaign_util import ATTITUDE, FORMATION, spec_dict
from scipy.stats import binomtest

from uav_jsbsim.campaign import campaign_from_dict, run_campaign
from uav_jsbsim.campaign.aggregate import read_runs, wilson_interval
from uav_jsbsim.campaign.report import heatmap_grid, margins_ecdf, sweep_heatmap

#: Campaigns of real (short) flights in worker processes: end-to-end, so slow (still in CI).
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def formation(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rep") / "formation"
    spec = campaign_from_dict(spec_dict(FORMATION, keep_logs="all"), folder.parent / "formation.toml")
    res = run_campaign(spec, folder, workers=2, progress=False)
    return spec, res, folder


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rep") / "grid"
    d = spec_dict(ATTITUDE, runs=1, dispersion=[], sweep=[
        {"field": "sim.h_ref_m", "values": [500.0, 2500.0]},
        {"field": "members.0.airspeed_m_s", "values": [20.0, 25.0, 31.0]}],
        report={"heatmap": "ise_ratio_classical"})  # fmt: skip
    spec = campaign_from_dict(d, folder.parent / "grid.toml")
    res = run_campaign(spec, folder, workers=2, progress=False)
    return spec, res, folder


def _oracle_pass(df: pd.DataFrame, c: dict) -> pd.Series:
    v = df[c["metric"]]
    ok = (df.status == "completed") & v.notna()
    if c["min"] is not None:
        ok &= v >= c["min"]
    if c["max"] is not None:
        ok &= v <= c["max"]
    return ok


def test_wilson_interval_matches_scipy():
    for k, n in [(0, 1), (0, 20), (3, 10), (17, 32), (199, 200), (200, 200)]:
        for conf in (0.9, 0.95, 0.99):
            ci = binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
            lo, hi = wilson_interval(k, n, conf)
            assert lo == pytest.approx(ci.low, abs=1e-12) and hi == pytest.approx(ci.high, abs=1e-12)
    assert wilson_interval(0, 0) is None


@pytest.mark.slow
def test_campaign_json_and_report_match_runs_csv(formation):
    spec, _, folder = formation
    df = pd.read_csv(folder / "runs.csv")
    camp = json.loads((folder / "campaign.json").read_text())
    agg = camp["aggregates"]
    assert len(df) == 6 and agg["runs"]["recorded"] == 6
    counts = df.status.value_counts().to_dict()
    assert {k: v for k, v in agg["runs"]["by_status"].items() if v} == counts
    done = df.status == "completed"
    passes = {"completed": done}
    for c in camp["criteria"]:
        passes[c["name"]] = _oracle_pass(df, c)
    passes["all"] = done & np.logical_and.reduce([passes[c["name"]] for c in camp["criteria"]])
    # The dispersions make some runs fail and some pass (else the check could not tell much).
    assert 0 < passes["all"].sum() < len(df)
    assert [c["name"] for c in agg["criteria"]] == list(passes)
    for c in agg["criteria"]:
        k, n = int(passes[c["name"]].sum()), len(df)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert (c["passed"], c["n"]) == (k, n) and c["rate"] == pytest.approx(k / n)
        assert c["interval"] == pytest.approx([ci.low, ci.high], abs=1e-12)
    for name, st in agg["metrics"].items():
        vals = df.loc[done, name].dropna()
        assert st["n"] == len(vals), name
        if len(vals):
            assert st["mean"] == pytest.approx(vals.mean(), rel=1e-12)
            assert st["min"] == vals.min() and st["max"] == vals.max()
            for p in spec.report.percentiles:
                assert st["percentiles"][f"p{p:g}"] == pytest.approx(vals.quantile(p / 100), rel=1e-12)
    # report.md: the criteria table and the metrics table hold the same numbers.
    text = (folder / "report.md").read_text()
    for c in agg["criteria"]:
        k, n = int(passes[c["name"]].sum()), len(df)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        row = f"| {c['name']} | `{c['condition']}` | {k} / {n} | {100 * k / n:.1f} % | " \
              f"[{100 * ci.low:.1f} %, {100 * ci.high:.1f} %] |"  # fmt: skip
        assert row in text, row
    for name in ("separation_min_m", "slot_error_max_m", "obstacle_margin_min_m", "wp_missed"):
        m = re.search(
            rf"^\| `{name}` \|[^|]*\| (\d+) \| ([^|]+) \| ([^|]+) \| [^|]+ \| ([^|]+) \|", text, re.M
        )
        assert m, name
        vals = df.loc[done, name].dropna()
        assert int(m.group(1)) == len(vals)
        assert float(m.group(2)) == pytest.approx(vals.mean(), rel=5e-4)
        assert float(m.group(3)) == pytest.approx(vals.quantile(0.05), rel=5e-4)
        assert float(m.group(4)) == pytest.approx(vals.median(), rel=5e-4)


@pytest.mark.slow
def test_kept_logs_are_the_runs_that_made_the_rows(formation):
    _, _, folder = formation
    rows = read_runs(folder / "runs.csv")
    for r in rows:
        run_dir = folder / "runs" / f"run_{int(r['run']):05d}"
        s = json.loads((run_dir / "summary.json").read_text())
        assert (run_dir / "log.csv").is_file()
        assert s["mission_resolved"]["seed"] == int(r["seed"])  # the run's seed reached the mission
        met = s["metrics"]
        assert met["separation"]["min_distance_m"] == float(r["separation_min_m"])
        assert float(r["separation_violated"]) == float(met["separation"]["violated"])
        assert float(r["slot_error_max_m"]) == max(f["max_m"] for f in met["formation"].values())
        margins = [o["margin_m"] for rows_ in met["obstacles"]["per_member"].values() for o in rows_]
        assert float(r["obstacle_margin_min_m"]) == min(margins)
        misses = [w["miss_distance_m"] for rows_ in met["waypoints"].values() for w in rows_]
        assert float(r["wp_missed"]) == sum(d is None or d > 30.0 for d in misses)  # default radius 30 m
        start = s["mission_resolved"]["members"][1]["initial_position_m"][1]
        assert start == float(r["members.1.initial_position_m.1"])


@pytest.mark.slow
def test_margin_ecdf_is_the_sorted_metric(formation):
    spec, _, folder = formation
    rows = read_runs(folder / "runs.csv")
    crit = spec.criteria
    fig = margins_ecdf(rows, crit)
    assert len(fig.axes) == len(crit)
    for ax, c in zip(fig.axes, crit, strict=True):
        vals = sorted(float(r[c.metric]) for r in rows if r["status"] == "completed" and r[c.metric])
        assert list(ax.lines[0].get_xdata()) == vals
        assert list(ax.lines[0].get_ydata()) == pytest.approx(np.arange(1, len(vals) + 1) / len(vals))
        bounds = [ln.get_xdata()[0] for ln in ax.lines[1:]]
        assert bounds == [b for b in (c.min, c.max) if b is not None]
    assert (folder / "figures" / "margins_ecdf.png").stat().st_size > 1000


@pytest.mark.slow
def test_two_axis_sweep_heatmap_holds_the_per_point_medians(grid):
    spec, res, folder = grid
    df = pd.read_csv(folder / "runs.csv")
    assert len(df) == 6 and (df.status == "completed").all()
    agg = res.campaign["aggregates"]
    # Oracle: pivot of runs.csv by the two swept fields (rows: first axis; columns: second).
    pivot = df.pivot_table(
        index="sim.h_ref_m", columns="members.0.airspeed_m_s", values="ise_ratio_classical", aggfunc="median"
    )
    g = heatmap_grid(agg["points"], spec, ("median", "ise_ratio_classical"))
    assert g == pytest.approx(pivot.to_numpy(), rel=1e-15)
    fig = sweep_heatmap(agg["points"], spec, ("median", "ise_ratio_classical"), "t")
    assert np.asarray(fig.axes[0].images[0].get_array()) == pytest.approx(pivot.to_numpy(), rel=1e-15)
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert labels == [f"{v:.4g}" for v in pivot.to_numpy().ravel()]
    for stem in ("heatmap", "heatmap_pass"):
        assert (folder / "figures" / f"{stem}.png").stat().st_size > 1000
    text = (folder / "report.md").read_text()
    assert "![Median of ise_ratio_classical at each sweep point](figures/heatmap.png)" in text
    # Per point: the pass rate of each criterion is the share of runs at that point that pass.
    for pt in agg["points"]:
        sel = df[df.point == pt["point"]]
        for c in res.campaign["criteria"]:
            k = int(_oracle_pass(sel, c).sum())
            assert pt["criteria"][c["name"]]["passed"] == k
    assert not np.isnan(g).any()


def _check_campaign():
    from scripts.check_campaign import main

    return main


@pytest.mark.parametrize("which", ["formation", "grid"])
def test_check_campaign_script_agrees_and_catches_a_tampered_number(request, tmp_path, capsys, which):
    import shutil

    _, _, folder = request.getfixturevalue(which)
    check = _check_campaign()
    assert check([str(folder)]) == 0
    assert "campaign.json matches runs.csv" in capsys.readouterr().out
    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    camp = json.loads((bad / "campaign.json").read_text())
    camp["aggregates"]["criteria"][-1]["passed"] += 1  # one more run "passing every criterion"
    (bad / "campaign.json").write_text(json.dumps(camp))
    assert check([str(bad)]) == 1
    assert "MISMATCH" in capsys.readouterr().out
