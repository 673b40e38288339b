"""JSBSim's own fleet (issue 20): choosing an aircraft, the FCS adapter, FGTrim, refusals, the list.

Oracles are JSBSim itself (the surface positions and accelerations it reports, its own
FGTrim) and the aircraft files' own numbers (the c172p's ``aerosurface_scale`` ranges in
degrees), never a second copy of the adapter's code.
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim.backends.fleet import SurfaceMap
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend, fleet_adapter
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.aircraft_source import AircraftRefused, fleet_root, resolve_aircraft
from uav_jsbsim.model.params import load_params
from uav_jsbsim.state import THETA, VT, Z

MISSION = Path(__file__).resolve().parent.parent / "missions" / "formation_c172p.toml"


@pytest.fixture(scope="module")
def c172p() -> JSBSimBackend:
    return JSBSimBackend(1, aircraft="c172p", earth=EarthOptions(h_ref_m=1000.0))


# --- choosing an aircraft -------------------------------------------------------------------


def test_names_resolve_to_the_project_the_fleet_or_a_path():
    own = resolve_aircraft("aerosonde")
    assert (own.origin, own.kind) == ("project", "parametric")
    shipped = resolve_aircraft("c172p")
    assert (shipped.origin, shipped.kind) == ("jsbsim", "table")
    assert shipped.path == fleet_root() / "aircraft" / "c172p" / "c172p.xml"
    by_path = resolve_aircraft(str(shipped.path))
    assert (by_path.origin, by_path.kind, by_path.name) == ("file", "table", "c172p")


def test_an_unknown_name_lists_close_matches():
    with pytest.raises(AircraftRefused, match=r"unknown aircraft 'c172'.*Did you mean .*c172p"):
        resolve_aircraft("c172")


def test_a_file_that_is_not_an_aircraft_is_refused():
    from uav_jsbsim.model.params import AircraftFileError

    engine = fleet_root() / "engine" / "eng_io320.xml"  # a JSBSim file, but an engine
    with pytest.raises(AircraftFileError, match="a JSBSim aircraft is <fdm_config>"):
        load_params(str(engine))


def test_table_driven_mass_and_geometry_are_the_files():
    p = load_params("c172p")
    assert p.table_driven and not load_params("aerosonde").table_driven
    # c172p.xml: wingarea 174 ft2, wingspan 35.8 ft, chord 4.9 ft, emptywt 1500 lbs (+ point masses)
    assert p.S_m2 == pytest.approx(174 * 0.3048**2)
    assert p.b_m == pytest.approx(35.8 * 0.3048)
    assert p.c_m == pytest.approx(4.9 * 0.3048)
    assert p.mass_kg > 1500 * 0.45359237


# --- refusals: one line, before anything flies -----------------------------------------------


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("ball", "no engine"),
        ("Shuttle", "no engine"),
        ("weather-balloon", "no engine"),
        ("ah1s", "rotorcraft"),
        ("paraglider", "lacks an aileron"),
        ("X15", "rocket_engine"),
    ],
)
def test_what_is_not_a_fixed_wing_airplane_is_refused(name, why):
    with pytest.raises(AircraftRefused, match=why) as info:
        fleet_adapter(resolve_aircraft(name))
    assert "\n" not in str(info.value) and f"'{name}' cannot be flown" in str(info.value)


def test_a_file_without_fcs_is_refused(tmp_path):
    src = fleet_root() / "aircraft" / "c172p"
    dst = tmp_path / "aircraft" / "nofcs"
    shutil.copytree(src, dst)
    tree = ET.parse(dst / "c172p.xml")
    root = tree.getroot()
    for block in root.findall("flight_control") + root.findall("system"):
        root.remove(block)
    tree.write(dst / "nofcs.xml")
    with pytest.raises(AircraftRefused, match="no flight control system"):
        fleet_adapter(resolve_aircraft(str(dst / "nofcs.xml")))


# --- the adapter --------------------------------------------------------------------------


def test_surface_ranges_are_the_files_aerosurface_scales(c172p):
    # c172p.xml: elevator -28..23 deg, left aileron -20..15 deg, rudder -16..16 deg
    ail, elev, rud = c172p.fleet.surfaces
    assert (elev.rad_at_minus, elev.rad_at_plus) == pytest.approx(
        (math.radians(-28), math.radians(23)), abs=1e-4
    )
    assert (ail.rad_at_minus, ail.rad_at_plus) == pytest.approx(
        (math.radians(-20), math.radians(15)), abs=1e-4
    )
    assert (rud.rad_at_minus, rud.rad_at_plus) == pytest.approx(
        (math.radians(-16), math.radians(16)), abs=1e-4
    )
    assert c172p.params.limits["elevator"] == pytest.approx((math.radians(-28), math.radians(23)), abs=1e-4)
    assert c172p.fleet.engines == ("piston_engine",)


def test_norm_is_piecewise_linear_about_zero():
    s = SurfaceMap("elevator", "fcs/elevator-cmd-norm", "fcs/elevator-pos-rad", 0.4, -0.5)
    assert [s.norm(v) for v in (0.4, 0.2, 0.0, -0.25, -0.5, -2.0, 9.0)] == pytest.approx(
        [1.0, 0.5, 0.0, -0.5, -1.0, -1.0, 1.0]
    )


def test_a_command_in_rad_puts_the_surface_there(c172p):
    """Through the FCS inputs, JSBSim's own surface positions equal the commanded radians."""
    fdm, cmd = c172p._evaluator()
    u = np.array([0.1, -0.3, 0.2, 0.7])
    for node, v in zip(cmd, u, strict=True):
        node.set_double_value(float(v))
    fdm.run_ic()
    got = [fdm[s.pos_property] for s in c172p.fleet.surfaces]
    assert got == pytest.approx(u[:3], abs=1e-9)
    assert fdm["fcs/throttle-cmd-norm"] == pytest.approx(0.7)


# --- trim ------------------------------------------------------------------------------------


def test_fgtrim_holds_level_flight(c172p):
    """JSBSim's FGTrim, handed to the harness' commands: 5 s open loop stays level at the speed."""
    from uav_jsbsim.analysis.trim import trim

    tr = trim(c172p, 45.0, z_down_m=-150.0, altitude_m=1150.0)
    assert 0.2 < tr.throttle < 1.0 and abs(tr.alpha_rad) < math.radians(8)
    x = c172p.reset(tr.state((0.0, 0.0, -150.0), 0.7), tr.command())
    assert c172p.read_property(0, "propulsion/engine/set-running") == 1.0
    assert c172p.read_property(0, "propulsion/engine/engine-rpm") > 1500.0
    u = tr.command()[None]
    for _ in range(1000):
        x = c172p.step(u)
    assert x[0, Z] == pytest.approx(-150.0, abs=1.0)
    assert x[0, VT] == pytest.approx(45.0, abs=0.2)
    assert x[0, THETA] == pytest.approx(tr.theta_rad, abs=math.radians(0.5))
    assert np.abs(c172p.angular_acceleration_rad_s2).max() < 0.01


def test_no_trim_names_the_speeds_where_it_trims():
    """The refusal's range is FGTrim's: it trims at the lower end, not 2 m/s below it."""
    import re

    from uav_jsbsim.analysis.envelope import explain_trim_failure
    from uav_jsbsim.errors import TrimError

    with pytest.raises(
        UserError, match=r"outside the airspeeds aircraft 'c172p' trims at, \[\d+, 60\] m/s"
    ) as info:
        load_mission(MISSION, ["formation.airspeed_min_m_s=20"])
    lo = float(re.search(r"trims at, \[(\d+), 60\]", str(info.value)).group(1))
    b = JSBSimBackend(1, aircraft="c172p", earth=EarthOptions(h_ref_m=1500.0))  # the 1150 m cell's top
    assert b.fleet_trim(lo, 0.0).throttle <= 1.0
    with pytest.raises(TrimError, match=rf"at {lo - 2.0:g} m/s, 1500 m above MSL failed") as failed:
        b.fleet_trim(lo - 2.0, 0.0)
    explained = explain_trim_failure(b, failed.value, 1500.0, 0.0)
    assert f"it trims at {lo:g}-60 m/s there" in str(explained)


# --- missions: what a table-driven aircraft cannot do ---------------------------------------


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("controller.kind=di_mpc", "needs a parametric onboard model.*use one of indi_mpc, indi"),
        ("controller.kind=di", "needs a parametric onboard model"),
        ("sim.backend=twin", "there is no twin of it"),
        ("controller.gains.effectiveness=onboard", "has no onboard model"),
        ("aircraft.truth_overrides.mass_kg=900", "table-driven.*nothing to override|no named"),
        ("wind.speed_m_s=3;wind.from_deg=90", r"\[wind\] on aircraft.name"),
        ("aircraft.actuators.model=first_order", "servos are written into the project's own FCS"),
    ],
)
def test_a_table_driven_mission_refuses(override, fragment):
    with pytest.raises(UserError, match=fragment):
        load_mission(MISSION, override.split(";"))


def test_cli_refusals_are_one_line_exit_2(tmp_path, capsys):
    from uav_jsbsim.cli import main

    for argv in (
        ["run", str(MISSION), "--out", str(tmp_path / "r"), "--set", "controller.kind=di_mpc"],
        ["run", str(MISSION), "--out", str(tmp_path / "r"), "--set", "aircraft.name=ball"],
        ["crosscheck", "--aircraft", "c172p", "--out", str(tmp_path / "c")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r" / "log.csv").exists() and not (tmp_path / "c").exists()


# --- the list --------------------------------------------------------------------------------


def test_list_says_flyable_or_why_and_flyable_ones_trim_at_their_range():
    from uav_jsbsim.analysis.fleet_survey import survey

    rows = {r.name: r for r in survey(["c172p", "ball", "aerosonde"], altitude_m=1000.0, workers=1)}
    assert not rows["ball"].flyable and "no engine" in rows["ball"].reason
    assert rows["aerosonde"].flyable and rows["aerosonde"].kind == "parametric"
    r = rows["c172p"]
    assert r.flyable and r.engines == ("piston_engine",), r
    lo, hi = r.trim_range_m_s
    b = JSBSimBackend(1, aircraft="c172p", earth=EarthOptions(h_ref_m=1000.0))
    for v in (lo, 0.5 * (lo + hi), hi):  # FGTrim itself, at the listed speeds
        assert b.fleet_trim(v, 0.0).throttle <= 1.0


# --- the controllers fly it ------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["indi_mpc", "indi"])
def test_a_short_c172p_formation_flies_on_jsbsim(kind, tmp_path):
    """Two c172p, G identified on the FDM: 4 s of the formation mission hold the trim and the slot."""
    from uav_jsbsim.sim.runner import run_mission

    m = load_mission(MISSION, ["sim.duration_s=4", f"controller.kind={kind}"])
    res = run_mission(m, tmp_path / kind, progress=False, plots=False)
    assert res.status.value == "timed_out", res.summary["detail"]
    assert "post_error" not in res.summary and res.summary["headline"]
    metrics = res.summary["metrics"]
    assert metrics["formation"]["slave"]["max_m"] < 2.0
    log = np.genfromtxt(tmp_path / kind / "log.csv", delimiter=",", names=True, dtype=None, encoding=None)
    assert np.all(np.abs(log["z_m"] + 150.0) < 2.0) and np.all(np.abs(log["vt_m_s"] - 45.0) < 1.0)
