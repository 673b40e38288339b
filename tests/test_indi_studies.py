"""The INDI comparisons' plumbing: the paired campaign sweep and the model-error table (nothing flown)."""

from dataclasses import replace

import numpy as np
import pytest

from uav_jsbsim.campaign import CampaignSpecError, load_campaign, prepare


def test_paired_sweep_gives_both_controllers_the_same_draws():
    spec = load_campaign("formation_monte_carlo.toml", ["sim.backend=twin"])
    assert spec.paired and spec.n_points == 2 and spec.runs == 200
    runs = prepare(replace(spec, runs=8), preflight=False).plan.runs  # the first 8 draws of each
    by = {(r.point, r.draw): r for r in runs}
    kinds = {r.mission.controller.kind for r in runs}
    assert kinds == {"di_mpc", "indi_mpc"}
    for j in range(8):
        a, b = by[(0, j)], by[(1, j)]
        assert a.seed == b.seed and a.run != b.run
        assert a.mission.aircraft.truth_overrides == b.mission.aircraft.truth_overrides
        assert a.mission.wind == b.mission.wind
        assert a.mission.members == b.mission.members
        assert {a.mission.controller.kind, b.mission.controller.kind} == kinds
    assert by[(0, 0)].mission.aircraft.truth_overrides != by[(0, 1)].mission.aircraft.truth_overrides


def test_unpaired_sweep_draws_afresh_at_each_point(tmp_path):
    src = tmp_path / "c.toml"
    mission = (load_campaign("formation_monte_carlo.toml").mission_path).as_posix()
    body = (
        f'name = "c"\nmission = "{mission}"\nruns = 3\nseed = 1\n{{paired}}\n[set]\n"sim.backend" = "twin"\n'
        '[[sweep]]\nfield = "controller.kind"\nvalues = ["di_mpc", "indi_mpc"]\n'
        '[[dispersion]]\nfield = "aircraft.truth_overrides.Cm_alpha"\ndistribution = "uniform"\n'
        "relative = true\nlow = -0.2\nhigh = 0.2\n"
    )
    src.write_text(body.replace("{paired}", ""))
    runs = prepare(load_campaign(src), preflight=False).plan.runs
    values = np.array([r.mission.aircraft.truth_overrides["Cm_alpha"] for r in runs]).reshape(2, 3)
    assert not np.allclose(values[0], values[1])
    src.write_text(body.replace("{paired}", "paired = true"))
    runs = prepare(load_campaign(src), preflight=False).plan.runs
    values = np.array([r.mission.aircraft.truth_overrides["Cm_alpha"] for r in runs]).reshape(2, 3)
    np.testing.assert_array_equal(values[0], values[1])
    from uav_jsbsim.campaign.engine import _todo

    order = [(r.draw, r.point) for r in _todo(prepare(load_campaign(src), preflight=False), {0})]
    assert order == [(0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]  # draw by draw; run 0 done
    src.write_text(body.replace("{paired}", 'paired = "yes"'))
    with pytest.raises(CampaignSpecError, match="paired = 'yes'; use true or false"):
        load_campaign(src)


def _row(controller, case, **over):
    row = {"controller": controller, "case": case, "status": "completed", "clearance_m": 75.0,
           "separation_m": 44.9, "slot_avoid_m": 10.7, "slot_final_m": 0.01, "wp_miss_m": 0.2}  # fmt: skip
    return {**row, **over}


def test_controllers_table_marks_the_missed_margins(tmp_path):
    from scripts import model_error_study as mes

    rows = [
        _row("DI-MPC", "nominal"),
        _row("INDI-MPC", "nominal"),
        _row("DI-MPC", "Cm_de -30%", clearance_m=237.0, slot_final_m=35.0, wp_miss_m=300.0),
        _row("INDI-MPC", "Cm_de -30%"),
    ]
    text = mes.controllers_markdown(rows, "jsbsim")
    lines = text.splitlines()
    assert "| aircraft off by | DI-MPC | INDI-MPC |" in lines
    broken = next(line for line in lines if line.startswith("| Cm_de -30%"))
    assert "**237 m, 44.9 m, 10.7 / 35.00 m, 300.0 m: final slot error, waypoint miss**" in broken
    assert lines[-1] == "| every margin held | 1 of 2 | 2 of 2 |"
    page = tmp_path / "controllers.md"
    page.write_text(f"head\n{mes.DOCS_BEGIN}\nold\n{mes.DOCS_END}\ntail\n")
    mes.write_docs_table(text, page)
    assert page.read_text() == f"head\n{mes.DOCS_BEGIN}\n{text}{mes.DOCS_END}\ntail\n"
    page.write_text("no markers\n")
    with pytest.raises(SystemExit, match="has no"):
        mes.write_docs_table(text, page)


def test_controller_cases_are_the_issues():
    from scripts import model_error_study as mes

    labels = [c.label for c in mes.controller_cases()]
    assert labels[0] == "nominal" and labels[-1] == "mass +20%" and len(labels) == 16
    assert "Cn_r -30%" in labels and "Cm_alpha +30%" in labels
