"""Campaign specs: what a user gets wrong is refused before any run, naming the field; seeds and draws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from campaign_util import ATTITUDE, FORMATION, spec_dict, write_spec
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from uav_jsbsim.campaign import CampaignSpecError, campaign_from_dict, prepare
from uav_jsbsim.campaign.draws import ResolvedDispersion, plan, run_rng, run_seed, run_seed_sequence
from uav_jsbsim.campaign.spec import MAX_TOTAL_RUNS, Dispersion
from uav_jsbsim.cli import main
from uav_jsbsim.model.params import load_params

MASS_KG = load_params("aerosonde").mass_kg


def _spec(tmp_path, d):
    return campaign_from_dict(d, tmp_path / "c.toml")


def _disp(**kw):
    return {"dispersion": [{"field": "aircraft.truth_overrides.Cm_alpha", **kw}]}


# Each case: changes to the tiny attitude campaign, and words the refusal must contain.
SPEC_ERRORS = [
    ({"runz": 3}, "unknown key runz"),
    ({"mission": None}, "mission is missing"),
    ({"mission": "nope.toml"}, "mission = 'nope.toml'"),
    ({"runs": 0}, "runs must be within [1,"),
    ({"runs": 2.5}, "runs must be a whole number"),
    ({"runs": True}, "runs must be a whole number"),
    ({"seed": -1}, "seed must be within"),
    ({"keep_logs": "some"}, "keep_logs = 'some'"),
    ({"sweep": [{"field": "members.0.airspeed_m_s"}]}, "sweep[0].values is missing"),
    (
        {"sweep": [{"field": "members.0.airspeed_m_s", "values": []}]},
        "sweep[0].values must be a non-empty list",
    ),
    ({"sweep": [{"field": "sim.h_ref_m", "fields": ["a.b"], "values": [1.0]}]}, "either field"),
    (
        {"sweep": [{"fields": ["sim.h_ref_m", "sim.dt_s"], "values": [[1000.0]]}]},
        "must be a list of 2 values",
    ),
    ({"sweep": [{"field": "sim.h_ref_m", "values": [1000.0, 1000.0]}]}, "repeats an earlier value"),
    ({"sweep": [{"field": "sim.h_ref_m", "valeus": [1.0]}]}, "unknown key sweep[0].valeus"),
    ({"sweep": {"field": "sim.h_ref_m", "values": [1.0]}}, "must be written as [[sweep]]"),
    (_disp(distribution="gauss", sigma=0.1), "dispersion[0].distribution = 'gauss'"),
    (_disp(distribution="normal", sigma=0.0), "dispersion[0].sigma must be > 0"),
    (_disp(distribution="normal", sigma=-0.1), "dispersion[0].sigma must be > 0"),
    (_disp(distribution="normal", sigma=math.nan), "dispersion[0].sigma must be finite"),
    (_disp(distribution="normal", sigma="0.1"), "dispersion[0].sigma must be a number"),
    (_disp(distribution="normal"), "dispersion[0].sigma is missing"),
    (_disp(distribution="uniform", low=0.2, high=-0.2, relative=True), "low (0.2) must be below high (-0.2)"),
    (_disp(distribution="uniform", low=0.1, high=0.1, relative=True), "must be below high"),
    (_disp(distribution="uniform", low=-2.0), "dispersion[0].high is missing"),
    (_disp(distribution="uniform", low=0.9, high=1.1, relative=True), "-1 < low <= 0 <= high"),
    (_disp(distribution="choice", values=[1.0], relative=True), "cannot be relative"),
    (_disp(distribution="choice", values=[]), "dispersion[0].values must be a non-empty list"),
    (_disp(distribution="normal", sigma=0.1, low=-1.0), "dispersion[0].low does not apply to a normal"),
    (_disp(distribution="normal", sigma=0.1, mean=-2.0, relative=True), "mean does not apply"),
    (_disp(distribution="truncnormal", sigma=0.01, mean=0.0, low=5.0, high=6.0), "almost none"),
    (_disp(distribution="normal", sigma=0.1, relative="yes"), "relative must be true or false"),
    ({"dispersion": [{"distribution": "normal", "sigma": 1.0}]}, "dispersion[0].field is missing"),
    (
        {"dispersion": [{"field": "seed", "distribution": "normal", "sigma": 1.0}]},
        "campaign's top-level seed",
    ),
    (
        {"dispersion": [{"field": "sim..dt_s", "distribution": "normal", "sigma": 1.0}]},
        "dotted mission field",
    ),
    ({"criterion": [{"name": "x", "metric": "sim_time_s"}]}, "criterion[0] needs min, max or both"),
    (
        {"criterion": [{"name": "x", "metric": "sim_time_s", "min": 2.0, "max": 1.0}]},
        "min (2) must be below max",
    ),
    (
        {"criterion": [{"name": "x", "metric": "a", "min": 0.0}, {"name": "x", "metric": "b", "min": 0.0}]},
        "two criteria are named 'x'",
    ),
    ({"criterion": [{"name": "x y", "metric": "a", "min": 0.0}]}, "criterion[0].name"),
    ({"runs": MAX_TOTAL_RUNS}, f"2 = {2 * MAX_TOTAL_RUNS} runs; at most {MAX_TOTAL_RUNS}"),
    ({"report": {"heatmap": "attitude_ise_rad2_s"}}, "report.heatmap draws a two-axis sweep"),
    ({"report": {"confidence": 1.5}}, "report.confidence must be within"),
    ({"report": {"percentiles": [50.0, 5.0]}}, "report.percentiles must rise"),
    ({"set": {"members.0.airspeed_m_s": 20.0}}, "set.members.0.airspeed_m_s is also swept"),
    ({"set": {"seed": 3}}, "campaign's top-level seed"),
    (
        {
            "dispersion": [
                {
                    "field": "aircraft.truth_overrides.Cm_q",
                    "distribution": "normal",
                    "sigma": 0.1,
                    "relative": True,
                },
                {
                    "field": "aircraft.truth_overrides.Cm_q",
                    "distribution": "normal",
                    "sigma": 0.2,
                    "relative": True,
                },
            ]
        },
        "overlaps dispersion[0]",
    ),
    ({"name": "my campaign"}, "name = 'my campaign'"),
]


@pytest.mark.parametrize(("changes", "words"), SPEC_ERRORS, ids=[w for _, w in SPEC_ERRORS])
def test_bad_spec_is_refused_naming_the_field(tmp_path, changes, words):
    with pytest.raises(CampaignSpecError) as err:
        _spec(tmp_path, spec_dict(ATTITUDE, **changes))
    assert words in str(err.value)


# Errors found against the mission itself (prepare: plan + metrics + criteria), before any run.
MISSION_ERRORS = [
    ({"set": {"sim.backend": "twin", "sim.duratoin_s": 1.0}}, "unknown key sim.duratoin_s"),
    ({"sweep": [{"field": "members.3.airspeed_m_s", "values": [20.0]}]}, "members.3 is not an index"),
    (
        {"sweep": [{"field": "members.0.airspeed_m_s", "values": [25.0, 5.0]}]},
        "sweep point 1 (members.0.airspeed_m_s = 5.0)",
    ),
    (
        {"dispersion": [{"field": "sim.durations_s", "distribution": "normal", "sigma": 1.0}]},
        "no field sim.durations_s",
    ),
    (
        {"dispersion": [{"field": "sim.foo", "distribution": "uniform", "low": 0.0, "high": 1.0}]},
        "unknown key sim.foo",
    ),
    (
        {"dispersion": [{"field": "controller.kind", "distribution": "normal", "sigma": 1.0}]},
        "'attitude_di' is not a number; only distribution = \"choice\"",
    ),
    (
        {
            "dispersion": [
                {
                    "field": "aircraft.truth_overrides.Cm_alfa",
                    "distribution": "normal",
                    "sigma": 0.1,
                    "relative": True,
                }
            ]
        },
        "Cm_alfa is not a parameter of aircraft 'aerosonde'",
    ),
    (
        {
            "dispersion": [
                {
                    "field": "aircraft.onboard_overrides.Cm_alfa",
                    "distribution": "uniform",
                    "low": -1.0,
                    "high": 1.0,
                }
            ]
        },
        "Cm_alfa is not a parameter",
    ),
    (
        {"dispersion": [{"field": "members.0.airspeed_m_s", "distribution": "normal", "sigma": 40.0}]},
        "which the mission refuses: members[0].airspeed_m_s must be within [10, 60]",
    ),
    (
        {
            "dispersion": [
                {
                    "field": "members.0.initial_position_m.0",
                    "distribution": "normal",
                    "sigma": 0.1,
                    "relative": True,
                }
            ]
        },
        "is 0 in the mission, so a relative dispersion would never move it",
    ),
    (
        {"criterion": [{"name": "c", "metric": "clearance_m", "min": 0.0}]},
        "criterion[0].metric = 'clearance_m' is not a metric of this campaign",
    ),
    ({"criterion": [{"name": "all", "metric": "sim_time_s", "min": 0.0}]}, "'completed' and 'all'"),
]


@pytest.mark.parametrize(("changes", "words"), MISSION_ERRORS, ids=[w for _, w in MISSION_ERRORS])
def test_spec_the_mission_cannot_take_is_refused(tmp_path, changes, words):
    with pytest.raises(CampaignSpecError) as err:
        prepare(_spec(tmp_path, spec_dict(ATTITUDE, **changes)), preflight=False)
    assert words in str(err.value)


def test_relative_dispersion_of_an_unset_heading_is_refused(tmp_path):
    d = spec_dict(
        FORMATION,
        dispersion=[{"field": "members.0.initial_heading_rad", "distribution": "normal", "sigma": 0.1}],
    )
    with pytest.raises(CampaignSpecError, match="initial_heading_rad has no value in the mission"):
        prepare(_spec(tmp_path, d), preflight=False)
    # ... a uniform over absolute values needs no nominal, and is honoured
    d["dispersion"][0] = {
        "field": "members.0.initial_heading_rad",
        "distribution": "uniform",
        "low": 0.5,
        "high": 1.0,
    }
    p = prepare(_spec(tmp_path, d), preflight=False).plan
    headings = [r.mission.members[0].initial_heading_rad for r in p.runs]
    assert all(0.5 <= h <= 1.0 for h in headings) and len(set(headings)) == len(headings)


def test_heatmap_metric_must_exist(tmp_path):
    d = spec_dict(
        ATTITUDE,
        sweep=[
            {"field": "members.0.airspeed_m_s", "values": [22.0, 28.0]},
            {"field": "sim.h_ref_m", "values": [500.0, 1500.0]},
        ],
        report={"heatmap": "ise_ratio_clasical"},
    )
    with pytest.raises(CampaignSpecError, match=r"report\.heatmap = 'ise_ratio_clasical' is not a metric"):
        prepare(_spec(tmp_path, d), preflight=False)


def test_preflight_refuses_what_the_backend_cannot_honour(tmp_path, monkeypatch):
    """A backend that raises on an override stops the campaign before any run (mechanism, any backend)."""
    import uav_jsbsim.campaign.batch as sim_campaign

    real = sim_campaign.run_with_comparisons
    calls = []

    def picky(mission, out, **kw):
        calls.append(mission.sim.duration_s)
        if "Cm_q" in mission.aircraft.truth_overrides:
            raise KeyError("Cm_q")
        return real(mission, out, **kw)

    monkeypatch.setattr(sim_campaign, "run_with_comparisons", picky)
    d = spec_dict(
        ATTITUDE,
        dispersion=[
            {
                "field": "aircraft.truth_overrides.Cm_q",
                "distribution": "normal",
                "sigma": 0.1,
                "relative": True,
            }
        ],
    )
    with pytest.raises(CampaignSpecError) as err:
        prepare(_spec(tmp_path, d))
    assert "preflight" in str(err.value) and "aircraft.truth_overrides.Cm_q" in str(err.value)
    assert calls == [0.005]  # one step of one configuration, nothing more
    # Without the dispersion the same preflight flies.
    prepare(_spec(tmp_path, spec_dict(ATTITUDE, dispersion=[])))


def test_jsbsim_mass_override_is_refused_or_honoured(tmp_path):
    """JSBSim and a truth mass dispersion: refused before any run while JSBSim cannot set it; once it can,
    a heavier aircraft must trim differently (it is honoured, not ignored)."""
    d = spec_dict(
        ATTITUDE,
        set={"sim.backend": "jsbsim", "sim.duration_s": 0.5, "sim.linger_s": 0.0, "compare.controllers": []},
        dispersion=[
            {
                "field": "aircraft.truth_overrides.mass_kg",
                "distribution": "uniform",
                "low": 1.3 * MASS_KG,
                "high": 1.4 * MASS_KG,
            }
        ],
        sweep=[],
    )
    try:
        prep = prepare(_spec(tmp_path, d))
    except CampaignSpecError as exc:
        assert "preflight" in str(exc) and "mass_kg" in str(exc)
        return
    import dataclasses

    from uav_jsbsim.sim.runner import run_mission

    m = prep.plan.runs[0].mission
    light = dataclasses.replace(m, aircraft=dataclasses.replace(m.aircraft, truth_overrides={}))
    heavy = run_mission(m, tmp_path / "heavy", progress=False, plots=False)
    nominal = run_mission(light, tmp_path / "nominal", progress=False, plots=False)
    assert heavy.summary["trim"][0]["alpha_rad"] > nominal.summary["trim"][0]["alpha_rad"] + 1e-3


# ----------------------------------------------------------------------------- seeds and draws


def test_run_seed_is_the_spawned_child_whatever_the_run_count():
    for n in (5, 50):
        children = np.random.SeedSequence(1234).spawn(n)
        for i in (0, 3, n - 1):
            assert np.array_equal(children[i].generate_state(4), run_seed_sequence(1234, i).generate_state(4))
    assert run_seed(1234, 3) == int(np.random.SeedSequence(1234).spawn(4)[3].generate_state(1, np.uint32)[0])
    assert len({run_seed(7, i) for i in range(1000)}) == 1000
    assert run_seed(7, 0) != run_seed(8, 0)


def _rd(dist, nominal=2.0, integer=False, **kw):
    return ResolvedDispersion(Dispersion("x.y", dist, **kw), nominal, integer)


def _draws(rd, n=4000, seed=11):
    return np.array([rd.draw(run_rng(seed, i)) for i in range(n)])


def test_draws_follow_their_distributions():
    """Kolmogorov-Smirnov against scipy's distributions (fixed seeds: the verdict is deterministic)."""
    x = _draws(_rd("normal", sigma=0.5))  # absolute, centred on the nominal 2.0
    assert stats.kstest(x, stats.norm(2.0, 0.5).cdf).pvalue > 1e-3
    x = _draws(_rd("normal", sigma=0.5, mean=-1.0))
    assert stats.kstest(x, stats.norm(-1.0, 0.5).cdf).pvalue > 1e-3
    x = _draws(_rd("normal", nominal=-3.0, sigma=0.1, relative=True))  # -3 (1 + 0.1 N)
    assert stats.kstest(x, stats.norm(-3.0, 0.3).cdf).pvalue > 1e-3
    x = _draws(_rd("uniform", low=-1.0, high=4.0))
    assert stats.kstest(x, stats.uniform(-1.0, 5.0).cdf).pvalue > 1e-3 and x.min() >= -1 and x.max() <= 4
    x = _draws(_rd("uniform", nominal=10.0, low=-0.1, high=0.2, relative=True))
    assert stats.kstest(x, stats.uniform(9.0, 3.0).cdf).pvalue > 1e-3
    tn = stats.truncnorm((0.0 - 1.0) / 2.0, (3.0 - 1.0) / 2.0, loc=1.0, scale=2.0)
    x = _draws(_rd("truncnormal", sigma=2.0, mean=1.0, low=0.0, high=3.0))
    assert stats.kstest(x, tn.cdf).pvalue > 1e-3
    x = _draws(_rd("choice", values=("a", "b", "c")), n=3000)
    counts = [int(np.sum(x == v)) for v in "abc"]
    assert stats.chisquare(counts).pvalue > 1e-3


def test_integer_fields_get_whole_draws(tmp_path):
    d = spec_dict(
        ATTITUDE,
        set={"sim.backend": "twin", "sim.duration_s": 1.0, "sim.linger_s": 0.0},
        dispersion=[{"field": "sim.guidance_every", "distribution": "uniform", "low": 1.0, "high": 9.0}],
    )
    p = prepare(_spec(tmp_path, d), preflight=False).plan
    vals = [r.mission.sim.guidance_every for r in p.runs]
    assert all(isinstance(v, int) for v in vals) and len(set(vals)) > 1


@settings(max_examples=40, deadline=None)
@given(
    low=st.floats(-0.95, 0.0),
    width=st.floats(1e-3, 2.0),
    sigma=st.floats(1e-3, 1.0),
    nominal=st.floats(-100.0, 100.0).filter(lambda v: abs(v) > 1e-3),
    dist=st.sampled_from(["uniform", "truncnormal"]),
)
def test_relative_bounded_draws_stay_within_bounds(low, width, sigma, nominal, dist):
    high = max(low + width, 0.0)
    kw = {"low": low, "high": high} | ({"sigma": sigma} if dist == "truncnormal" else {})
    rd = _rd(dist, nominal=nominal, relative=True, **kw)
    x = _draws(rd, n=50, seed=5)
    dev = x / nominal - 1.0
    assert np.all(dev >= low - 1e-9) and np.all(dev <= high + 1e-9)


def test_plan_applies_draws_seed_and_aircraft_nominal(tmp_path):
    p = prepare(_spec(tmp_path, ATTITUDE), preflight=False).plan
    assert len(p.runs) == 4
    cm0 = load_params("aerosonde").coef["Cm_alpha"]
    m0 = load_params("aerosonde").mass_kg
    for r in p.runs:
        assert r.mission.seed == run_seed(7, r.run)
        assert r.mission.members[0].airspeed_m_s == [22.0, 28.0][r.point]
        ov = r.mission.aircraft.truth_overrides
        assert ov["Cm_alpha"] == r.inputs["aircraft.truth_overrides.Cm_alpha"]
        assert -0.2 <= ov["Cm_alpha"] / cm0 - 1 <= 0.2  # relative to the aircraft file's value
        assert ov["mass_kg"] == r.inputs["aircraft.truth_overrides.mass_kg"] and ov["mass_kg"] != m0
        assert r.run == r.point * 2 + r.draw
    # Same draws whatever else changes in the spec, as long as run i and the seed are the same.
    p2 = prepare(_spec(tmp_path, spec_dict(ATTITUDE, keep_logs="all")), preflight=False).plan
    assert [r.inputs for r in p2.runs] == [r.inputs for r in p.runs]


def test_list_element_the_mission_file_leaves_out(tmp_path):
    """``members.0.initial_position_m.1`` when the file has no initial_position_m: starts from the default."""
    (tmp_path / "m.toml").write_text(
        'name = "m"\n[sim]\nbackend = "twin"\nduration_s = 1.0\nlinger_s = 0.0\n'
        '[controller]\nkind = "attitude_di"\n'
        '[reference]\nkind = "attitude"\n[[members]]\nairspeed_m_s = 25.0\n'
    )
    d = {
        "mission": "m.toml",
        "runs": 3,
        "dispersion": [{"field": "members.0.initial_position_m.1", "distribution": "normal", "sigma": 5.0}],
    }
    p = prepare(_spec(tmp_path, d), preflight=False).plan
    for r in p.runs:
        pos = r.mission.members[0].initial_position_m
        assert pos[0] == 0.0 and pos[2] == 0.0 and pos[1] == r.inputs["members.0.initial_position_m.1"] != 0.0


def test_sweep_grid_order_and_zipped_fields(tmp_path):
    d = spec_dict(
        FORMATION,
        runs=1,
        dispersion=[],
        criterion=[],
        sweep=[
            {
                "fields": ["members.0.airspeed_m_s", "members.1.airspeed_m_s"],
                "values": [[22.0, 22.0], [26.0, 26.0]],
            },
            {"field": "sim.h_ref_m", "values": [500.0, 900.0, 1300.0]},
        ],
    )
    p = plan(_spec(tmp_path, d))
    got = [(r.mission.members[1].airspeed_m_s, r.mission.sim.h_ref_m) for r in p.runs]
    assert got == [(v, h) for v in (22.0, 26.0) for h in (500.0, 900.0, 1300.0)]
    assert p.input_columns == ("members.0.airspeed_m_s", "members.1.airspeed_m_s", "sim.h_ref_m")


# ----------------------------------------------------------------------------- the command line


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler names a Dask scheduler; add --executor dask"),
        (["--workers", "0"], "--workers must be a whole number within [1,"),
        (["--workers", "100000"], "--workers must be a whole number within [1,"),
        (["--set", "seed=4"], "campaign's top-level seed"),
        (["--set", "sim.backend"], "write it as key=value"),
        (["--resume"], "holds no campaign"),
    ],
)
def test_cli_refuses_bad_options_with_one_line(tmp_path, capsys, extra, words):
    spec = write_spec(tmp_path, ATTITUDE)
    rc = main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--quiet", *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_refuses_bad_spec_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("mission = 'attitude_hold.toml'\nruns = [\n")
    assert main(["campaign", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["campaign", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_cli_dry_run_flies_nothing(tmp_path, capsys):
    spec = write_spec(tmp_path, ATTITUDE)
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "2 sweep point(s) x 2 run(s) = 4 runs" in out and "preflight passed" in out
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- the shipped campaigns


def test_shipped_envelope_campaign_plans_and_preflights():
    from uav_jsbsim.campaign import load_campaign

    spec = load_campaign("envelope_attitude.toml")  # found among the shipped campaigns
    prep = prepare(spec)
    assert spec.n_runs == 32 and len(spec.sweeps) == 2
    speeds = sorted({r.mission.members[0].airspeed_m_s for r in prep.plan.runs})
    alts = sorted({r.mission.sim.h_ref_m for r in prep.plan.runs})
    assert speeds[0] == 18.0 and speeds[-1] == 35.0 and alts == [0.0, 1000.0, 2000.0, 3000.0]
    for r in prep.plan.runs:
        m = r.mission
        assert m.sim.backend == "jsbsim" and m.controller.kind == "attitude_di"
        assert m.compare.controllers == ("classical",) and m.controller.gains == {}  # design-point defaults
    assert "ise_ratio_classical" in [m.name for m in prep.metrics]


def test_shipped_formation_campaign_plans_its_200_runs():
    from uav_jsbsim.campaign import load_campaign

    spec = load_campaign("formation_monte_carlo.toml", ["sim.backend=twin"])
    prep = prepare(spec)
    assert spec.n_runs >= 200
    p = load_params("aerosonde")
    mass = np.array([r.mission.aircraft.truth_overrides["mass_kg"] for r in prep.plan.runs]) / p.mass_kg - 1
    assert -0.1 <= mass.min() < -0.08 and 0.08 < mass.max() <= 0.1
    for coef in ("CL_alpha", "Cm_alpha", "Cm_q", "Cm_de", "Cl_p", "Cl_da", "Cn_beta", "Cn_r"):
        dev = np.array([r.mission.aircraft.truth_overrides[coef] for r in prep.plan.runs]) / p.coef[coef] - 1
        assert -0.2 <= dev.min() < -0.17 and 0.17 < dev.max() <= 0.2, coef
    for r in prep.plan.runs:
        assert r.mission.aircraft.onboard_overrides == {}  # the controller keeps the nominal model
    x0 = np.array([r.mission.members[0].initial_position_m[0] for r in prep.plan.runs])
    assert abs(x0.mean() - 50.0) < 3.0 and 7.0 < x0.std() < 13.0
    assert [c.name for c in prep.criteria] == [
        "obstacle_clearance",
        "separation",
        "waypoints_reached",
        "formation_reformed",
    ]


def test_waypoint_misses_count_against_the_acceptance_radius(tmp_path):
    """A waypoint passed by crossing its plane far from it is missed; the radius is the mission's."""
    from uav_jsbsim.campaign.rows import row_metrics
    from uav_jsbsim.mission import load_mission

    summary = {
        "metrics": {
            "waypoints": {
                "0": [
                    {"miss_distance_m": 10.0, "reached": True},
                    {"miss_distance_m": 40.0, "reached": True},
                    {"miss_distance_m": None, "reached": False},
                ]
            }
        }
    }
    m30 = load_mission("waypoints.toml")
    m50 = load_mission("waypoints.toml", ["guidance.acceptance_radius_m=50.0"])
    assert row_metrics(summary, m30)["wp_missed"] == 2.0
    assert row_metrics(summary, m50)["wp_missed"] == 1.0
    assert row_metrics(summary, m30)["wp_miss_max_m"] is None  # one was never approached
