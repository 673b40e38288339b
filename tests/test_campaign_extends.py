"""A campaign variant (``extends``): what it inherits, what it replaces, and its refusals."""

from __future__ import annotations

import pytest

from uav_jsbsim.campaign import load_campaign
from uav_jsbsim.campaign.spec import CampaignSpecError

BASE = """
name = "base"
description = "the base"
mission = "{mission}"
runs = 7
seed = 3
paired = true
[set]
"sim.duration_s" = 5.0
"logging.plots" = false
[[sweep]]
field = "controller.kind"
values = ["di_mpc", "indi_mpc"]
[[dispersion]]
field = "wind.speed_m_s"
distribution = "uniform"
low = 0.0
high = 6.0
[[criterion]]
name = "clearance"
metric = "obstacle_margin_min_m"
min = 0.0
"""


@pytest.fixture
def base(tmp_path):
    from uav_jsbsim.paths import missions_dir

    sub = tmp_path / "base"
    sub.mkdir()
    # the base names its mission relative to itself: a copy next to it, not next to the variant
    (sub / "m.toml").write_text((missions_dir() / "formation_obstacle.toml").read_text())
    p = sub / "base.toml"
    p.write_text(BASE.format(mission="m.toml"))
    return p


def test_a_variant_inherits_replaces_and_merges(base, tmp_path):
    v = tmp_path / "variant.toml"
    v.write_text(
        'extends = "base/base.toml"\nruns = 2\n[set]\n"sim.duration_s" = 3.0\n'
        '"controller.kind" = "indi_mpc"\n'
        '[[sweep]]\nfield = "wind.turbulence.field"\nvalues = ["shared", "independent"]\n'
    )
    spec = load_campaign(v)
    assert spec.name == "variant"  # its own file's name, not the base's
    assert spec.description == "the base"
    assert (spec.runs, spec.seed, spec.paired) == (2, 3, True)
    assert spec.mission_path == (base.parent / "m.toml").resolve()
    assert dict(spec.fixed) == {"sim.duration_s": 3.0, "logging.plots": False, "controller.kind": "indi_mpc"}
    assert [a.fields for a in spec.sweeps] == [("wind.turbulence.field",)]
    assert [d.field for d in spec.dispersions] == ["wind.speed_m_s"]
    assert [c.name for c in spec.criteria] == ["clearance"]
    assert spec.n_runs == 4


def test_a_kept_base_sweep_still_refuses_a_set_on_its_field(base, tmp_path):
    v = tmp_path / "v.toml"
    v.write_text('extends = "base/base.toml"\n[set]\n"controller.kind" = "indi_mpc"\n')
    with pytest.raises(CampaignSpecError, match="also swept"):
        load_campaign(v)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('extends = "nowhere.toml"\n', "no such campaign file"),
        ("extends = 3\n", "extends = 3; name a campaign file"),
        ('extends = ""\n', "name a campaign file"),
        ('extends = "loop.toml"\n', "extends makes a loop"),
        ('extends = "base/base.toml"\nruns = 0\n', "runs"),
        ('extends = "base/base.toml"\nrnus = 2\n', "rnus"),
    ],
)
def test_a_bad_variant_is_refused_naming_why(base, tmp_path, text, words):
    v = tmp_path / "loop.toml"
    v.write_text(text)
    with pytest.raises(CampaignSpecError, match=words):
        load_campaign(v)


def test_the_shipped_fields_variant_flies_the_monte_carlo_draws_in_both_fields():
    mc = load_campaign("formation_monte_carlo.toml")
    fields = load_campaign("formation_monte_carlo_fields.toml")
    assert fields.mission_path == mc.mission_path
    assert fields.dispersions == mc.dispersions and fields.criteria == mc.criteria
    assert (fields.runs, fields.seed, fields.paired) == (mc.runs, mc.seed, True)
    assert dict(fields.fixed)["controller.kind"] == "indi_mpc"
    assert [a.values for a in fields.sweeps] == [(("shared",), ("independent",))]
