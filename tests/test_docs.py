"""The README and docs/: short, linked, and the mission-file reference in step with the code."""

from __future__ import annotations

import dataclasses
import re
import shutil
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from uav_jsbsim import mission_reference
from uav_jsbsim.mission_reference import reference_text, sections, unit_of

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.glob("*.md"))]
REGENERATE = "python -m uav_jsbsim.mission_reference > docs/missions.md"

# [text](target): the target up to the closing parenthesis (no spaces in our targets)
_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _links(page: Path) -> list[str]:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))  # code blocks hold no links
    return _LINK.findall(text)


def _anchors(page: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation but '-' and '_' dropped, spaces to '-'."""
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    heads = re.findall(r"^#{1,6} (.+)$", text, re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in heads}


def test_readme_fits_on_a_screen():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines; move detail to docs/"


def test_readme_starts_with_the_two_commands():
    blocks = re.findall(r"^```bash\n(.*?)\n```", README.read_text(encoding="utf-8"), re.S | re.M)
    assert blocks[:2] == [
        "python3.11 -m venv .venv && .venv/bin/pip install . && "
        ".venv/bin/uav-jsbsim run missions/formation_obstacle.toml --out runs/formation_obstacle",
        "python3.11 -m venv .venv && .venv/bin/pip install --no-compile '.[dev]' && "
        ".venv/bin/python -m compileall -qj0 .venv/lib && .venv/bin/pytest -n 2 --dist loadgroup",
    ]


def test_ci_runs_exactly_the_readmes_test_command():
    blocks = re.findall(r"^```bash\n(.*?)\n```", README.read_text(encoding="utf-8"), re.S | re.M)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()
    assert ci[-1] == blocks[1], ".ci/run and the README's second command differ: change both"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    broken = []
    for target in _links(page):
        if re.match(r"^[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(target)
    assert not broken, f"{page.name}: links to nothing: {broken}"


def test_the_link_check_sees_a_broken_link(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "# Title\n[a](missing.md) [b](#title) [c](#nope) [d](https://x.org)\n```\n[e](f.md)\n```\n"
    )
    assert _links(page) == ["missing.md", "#title", "#nope", "https://x.org"]
    assert _anchors(page) == {"title"}


def test_readme_links_every_docs_page():  # but the docs site's front page, which repeats its table
    linked = {Path(t.partition("#")[0]).name for t in _links(README)}
    missing = [p.name for p in DOCS.glob("*.md") if p.name not in linked and p.name != "index.md"]
    assert not missing, f"README.md links no page {missing}"


def test_mkdocs_nav_lists_every_page():
    nav = re.findall(r":\s*(\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(encoding="utf-8"), re.M)
    assert sorted(nav) == sorted(p.name for p in DOCS.glob("*.md"))


def test_performance_page_has_one_generated_table():
    text = (DOCS / "performance.md").read_text(encoding="utf-8")
    assert text.count("<!-- bench_runner:begin -->") == 1
    assert text.count("<!-- bench_runner:end -->") == 1
    inside = text.split("<!-- bench_runner:begin -->")[1].split("<!-- bench_runner:end -->")[0]
    assert inside.strip(), "the markers hold the benchmark table, begin before end"


# --- the examples the pages show are accepted as shown ---------------------------------------------


def _toml_blocks(page: Path) -> list[str]:
    return re.findall(r"^```toml\n(.*?)^```", page.read_text(encoding="utf-8"), re.S | re.M)


def test_readme_mission_example_is_a_valid_mission():
    from uav_jsbsim.mission import mission_from_dict

    (block,) = _toml_blocks(README)
    m = mission_from_dict(tomllib.loads(block))
    assert m.member_names() == ["lead", "wing"]
    assert m.members[1].leader == 0 and m.formation.obstacle_avoiders == "rigid"


def test_wind_page_example_is_a_valid_wind_table():
    from uav_jsbsim.mission import load_mission, mission_from_dict, mission_to_toml_dict

    (block,) = _toml_blocks(DOCS / "wind.md")
    data = mission_to_toml_dict(load_mission(ROOT / "missions" / "formation_obstacle.toml"))
    data["wind"] = tomllib.loads(block)["wind"]
    wind = mission_from_dict(data).wind
    assert wind.speed_m_s == 8.0 and wind.turbulence.severity == "moderate" and len(wind.gusts) == 1


def test_campaign_page_example_is_a_valid_campaign(tmp_path):
    from uav_jsbsim.campaign.spec import load_campaign

    block, variant = _toml_blocks(DOCS / "campaigns.md")
    (tmp_path / "variant.toml").write_text(variant, encoding="utf-8")
    v = load_campaign(tmp_path / "variant.toml")  # extends the shipped formation_monte_carlo.toml
    assert v.runs == 40 and [a.fields for a in v.sweeps] == [("wind.turbulence.field",)]
    (tmp_path / "campaigns").mkdir()
    (tmp_path / "missions").mkdir()
    shutil.copy(ROOT / "missions" / "waypoints.toml", tmp_path / "missions")
    (tmp_path / "campaigns" / "example.toml").write_text(block, encoding="utf-8")
    spec = load_campaign(tmp_path / "campaigns" / "example.toml")
    assert spec.runs == 20 and spec.seed == 7


# --- the mission-file reference ------------------------------------------------------------------


@pytest.fixture(scope="module")
def generated() -> str:
    return reference_text()


def test_committed_mission_reference_is_the_generated_one(generated):
    committed = (DOCS / "missions.md").read_text(encoding="utf-8")
    assert committed == generated, f"docs/missions.md is stale: run `{REGENERATE}`"


def test_reference_lists_every_key_of_every_section(generated):
    for section in sections():
        for f in dataclasses.fields(section.cls):
            assert f"| `{f.name}` |" in generated, f"{section.path}.{f.name} is missing"
        assert f"## {section.header}" in generated


def test_reference_quotes_the_validators_and_the_comments(generated):
    sim = generated.split("## `[sim]`")[1].split("\n## ")[0]
    dt_row = next(line for line in sim.splitlines() if line.startswith("| `dt_s` |"))
    assert "| number | `0.005` | s |" in dt_row
    assert "must be within [0.0001, 0.05] s" in dt_row  # the validator's own words
    assert "consecutive fallback (failed) MPC solves" in sim  # a #: comment
    formation = generated.split("## `[formation]`")[1].split("\n## ")[0]
    assert "repulsion threshold clearance d0 of eq. (9)" in formation  # an Attributes entry
    assert str(ROOT) not in generated and str(Path.home()) not in generated  # nothing of this machine


def test_reference_lists_every_controller_kind_and_gain(generated):
    from uav_jsbsim.control.registry import CONTROLLERS

    kinds = generated.split("## Controller kinds and their gains")[1]
    for entry in CONTROLLERS.values():
        block = kinds.split(f"### `{entry.name}`")[1].split("\n### ")[0]
        assert sorted(re.findall(r"^\| `(\w+)` \|", block, re.M)) == sorted(entry.gain_names)


def test_units_come_from_the_name():
    assert unit_of("airspeed_m_s") == "m/s"
    assert unit_of("k_n_1_s") == "1/s"
    assert unit_of("ki_alt_rad_m_s") == "rad/(m s)"
    assert unit_of("temperature_offset_K") == "K"
    assert unit_of("ki_airspeed_1_m") == "1/m"
    assert unit_of("horizon") == ""
    assert unit_of("_s") == ""  # a suffix alone is no unit


@dataclass(frozen=True)
class _Leg:
    """``[[route.legs]]``: one leg."""

    #: where it ends, m
    end_m: tuple[float, float, float]
    speed_m_s: float = 20.0
    alt_m: float = 100.0

    def __post_init__(self) -> None:
        if not 5.0 <= self.speed_m_s <= 40.0:
            raise ValueError(f"speed_m_s must be within [5, 40] m/s, got {self.speed_m_s}")
        if not 0.0 <= self.alt_m <= 1000.0:
            raise ValueError(f"alt_m = {self.alt_m:.1f} m is outside [0, 1000] m")


@dataclass(frozen=True)
class _Route:
    """``[route]``: a toy section.

    Attributes
    ----------
    turn_rad_s : largest turn rate
        (rad/s), two lines.
    """

    turn_rad_s: float = 0.3
    legs: tuple[_Leg, ...] = ()
    mode: str = "fly"


@dataclass(frozen=True)
class _Toy:
    """A toy mission."""

    route: _Route = field(default_factory=_Route)
    again: _Route | None = None


def test_generator_works_from_any_dataclass_tree():
    text = reference_text(_Toy, examples={_Leg: _Leg(end_m=(1.0, 2.0, 3.0))})
    assert [s.path for s in sections(_Toy)] == ["", "route", "route.legs"]
    assert "The same table: `[again]`." in text
    assert "## `[[route.legs]]`" in text
    assert "| `end_m` | [number, number, number] | required | m | where it ends, m |" in text
    assert "| `turn_rad_s` | number | `0.3` | rad/s | largest turn rate (rad/s), two lines. |" in text
    assert "*Checked:* speed_m_s must be within [5, 40] m/s |" in text
    assert "*Checked:* alt_m = … m is outside [0, 1000] m |" in text  # the probe's value taken out
    assert "[`[[route.legs]]`](#routelegs)" in text


def test_main_prints_the_reference(capsys, generated):
    assert mission_reference.main([]) == 0
    assert capsys.readouterr().out == generated
    assert mission_reference.main(["--bogus"]) == 2
