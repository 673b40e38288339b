"""Which inputs matter: the Spearman ranking behind the report's table and scatter figure."""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

from uav_jsbsim.campaign.report import input_scatter, input_sensitivity
from uav_jsbsim.campaign.spec import Criterion


def _rows(n: int = 60):
    rng = np.random.default_rng(4)
    a = rng.uniform(-1, 1, n)  # drives the metric (monotone, not linear)
    b = rng.uniform(-1, 1, n)  # noise
    sev = rng.choice(["light", "moderate"], n)
    metric = np.exp(3 * a) + 0.5 * (sev == "moderate")
    rows = [
        {"run": str(i), "status": "completed", "in.a": repr(float(a[i])), "in.b": repr(float(b[i])),
         "in.sev": sev[i], "in.const": "1.0", "m": repr(float(metric[i]))}
        for i in range(n)
    ]  # fmt: skip
    rows.append(
        {
            "run": "x",
            "status": "error",
            "in.a": "5.0",
            "in.b": "0.0",
            "in.sev": "light",
            "in.const": "1.0",
            "m": "",
        }
    )  # fmt: skip  (not a completed run: left out)
    return rows, a, b, sev, metric


def test_ranking_matches_scipy_and_puts_the_driver_first():
    rows, a, b, sev, metric = _rows()
    ranked = input_sensitivity(rows, ["in.b", "in.sev", "in.const", "in.a"], ["m"])
    assert ranked[0]["input"] == "in.a"
    assert "in.const" not in [e["input"] for e in ranked]  # does not vary: no correlation to report
    by = {e["input"]: e for e in ranked}
    assert by["in.a"]["rho"]["m"] == spearmanr(a, metric).statistic
    assert by["in.b"]["rho"]["m"] == spearmanr(b, metric).statistic
    codes = (sev == "moderate").astype(float)  # light = 0 < moderate = 1, the sorted values
    assert by["in.sev"]["levels"] == ["light", "moderate"]
    assert by["in.sev"]["rho"]["m"] == spearmanr(codes, metric).statistic
    assert abs(by["in.b"]["rho"]["m"]) < by["in.a"]["max_abs"]


def test_scatter_shows_the_most_influential_inputs_when_there_are_too_many():
    rows, *_ = _rows()
    noise = np.random.default_rng(9).uniform(size=(len(rows), 8))
    for r, nz in zip(rows, noise, strict=True):
        for k, v in enumerate(nz):
            r[f"in.noise{k}"] = repr(float(v))
    inputs = [f"in.noise{k}" for k in range(8)] + ["in.a"]  # the driver last in the spec
    crit = Criterion(name="c", metric="m", min=None, max=2.0, description="")
    fig = input_scatter(rows, inputs, [crit])
    labels = [ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()]
    assert len(labels) == 6 and "in.a" in labels
