"""Per-member aircraft (issue 20): ``members[i].aircraft``, two fleet aircraft in one formation.

Oracles are JSBSim itself: each member's trim against FGTrim run by hand on a lone executive of
that aircraft, its mass against JSBSim's ``inertia/mass-slugs``, its control effectiveness against
JSBSim's own angular-acceleration response of a lone executive; the defaults against a log flown
without the new field (byte-identical); the mission against issue 20's margins.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend, create_fdm, fleet_adapter
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.aircraft_source import resolve_aircraft
from uav_jsbsim.state import N_CMD, VT

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
MIXED = MISSIONS / "mixed_formation.toml"
C172P = MISSIONS / "formation_c172p.toml"
FT_M, SLUG_KG, LB_KG = 0.3048, 14.59390294, 0.45359237


@pytest.fixture(scope="module")
def mixed():
    """The mixed mission's backend, trims and controller, reset at the start (c172p, c182)."""
    from uav_jsbsim.sim.assemble import build_backend, build_mission_controller, initial_conditions

    m = load_mission(MIXED)
    backend = build_backend(m)
    x0, u0, trims = initial_conditions(m, backend)
    backend.reset(x0, u0)
    controller = build_mission_controller(m, backend)
    controller.reset(x0, u0)
    return m, backend, x0, u0, trims, controller


def _fgtrim_alone(name: str, airspeed_m_s: float, altitude_m: float) -> tuple[float, float, float, float]:
    """(throttle, alpha rad, mass kg, fuel kg) of a lone executive of ``name`` trimmed by JSBSim's
    FGTrim, set up by hand with JSBSim's properties (the flat planet the backend flies)."""
    fdm = create_fdm(name, 0.005, EarthOptions(h_ref_m=1000.0))
    fdm["ic/h-sl-ft"] = altitude_m / FT_M
    fdm["ic/vt-fps"] = airspeed_m_s / FT_M
    fdm["ic/psi-true-rad"] = math.pi / 4
    fdm.run_ic()
    fdm["fcs/mixture-cmd-norm"] = 1.0
    fdm["propulsion/set-running"] = -1
    fdm["simulation/do_simple_trim"] = 1  # FGTrim, full
    mass_kg, fuel_kg = fdm["inertia/mass-slugs"] * SLUG_KG, fdm["propulsion/total-fuel-lbs"] * LB_KG
    return float(fdm["fcs/throttle-cmd-norm"]), float(fdm["aero/alpha-rad"]), mass_kg, fuel_kg


def test_each_member_trims_and_weighs_as_its_own_aircraft_alone(mixed):
    m, backend, _, _, trims, controller = mixed
    assert m.member_aircraft() == ("c172p", "c182") and backend.mixed
    for i, name in enumerate(("c172p", "c182")):
        h_m = m.sim.h_ref_m - m.members[i].initial_position_m[2]
        throttle, alpha, mass, fuel = _fgtrim_alone(name, m.members[i].airspeed_m_s, h_m)
        assert trims[i].throttle == pytest.approx(throttle, abs=0.005), name
        assert trims[i].alpha_rad == pytest.approx(alpha, abs=math.radians(0.2)), name
        # the member's own executive weighs what a lone one does (fuel included) ...
        assert backend.read_property(i, "inertia/mass-slugs") * SLUG_KG == pytest.approx(mass, rel=1e-9)
        # ... and the controller's rows hold its mass without the fuel (empty weight + point masses)
        assert controller.params.mass_kg[i] == pytest.approx(mass - fuel, rel=1e-5), name
    # the two differ by more than the tolerances: member 1 is not member 0's copy
    assert abs(trims[0].throttle - trims[1].throttle) > 0.02
    assert abs(trims[0].alpha_rad - trims[1].alpha_rad) > math.radians(0.5)
    assert controller.params.mass_kg[1] - controller.params.mass_kg[0] > 50.0


def test_each_member_has_the_effectiveness_of_its_own_aircraft(mixed):
    """The identified G / qbar at the member's trim is JSBSim's own pitch and roll response of a lone
    executive of the member's aircraft, trimmed there (central differences of accelerations/[pqr]dot)."""
    m, _, x0, u0, _, controller = mixed
    step = 0.01
    g_per_qbar = controller.loop.g_per_qbar  # (N, K, 3, 3) at the airspeed factors
    k = list(np.sort([0.7, 0.85, 1.0, 1.2, 1.4])).index(1.0)
    columns = []
    for i, name in enumerate(m.member_aircraft()):
        lone = JSBSimBackend(1, aircraft=name, earth=EarthOptions(h_ref_m=m.sim.h_ref_m))
        lone.fleet_trim(m.members[i].airspeed_m_s, m.members[i].initial_position_m[2])  # engine running
        u = np.repeat(u0[i : i + 1], 4, axis=0)
        u[0, 0] += step
        u[1, 0] -= step
        u[2, 1] += step
        u[3, 1] -= step
        wdot = lone.derivatives(np.repeat(x0[i : i + 1], 4, axis=0), u)[:, 9:12]
        qbar = float(controller.loop.qbar_pa[i, k])
        g_aileron = (wdot[0] - wdot[1]) / (2 * step) / qbar
        g_elevator = (wdot[2] - wdot[3]) / (2 * step) / qbar
        # within 0.5 % of the column's largest term (run_ic evaluations carry a little of the
        # executive's history: the propeller's state, the FCS filters)
        for got, want in ((g_per_qbar[i, k, :, 0], g_aileron), (g_per_qbar[i, k, :, 1], g_elevator)):
            np.testing.assert_allclose(got, want, rtol=1e-3, atol=5e-3 * np.abs(want).max())
        # the schedule's dynamic pressure is JSBSim's at that state (its atmosphere, the onboard model's)
        assert qbar == pytest.approx(lone._evaluator()[0]["aero/qbar-psf"] * 47.880259, rel=2e-3)
        columns.append(g_elevator[1] * qbar)
    # the c182's pitch effectiveness is not the c172p's (heavier, its own tail)
    assert abs(columns[1] - columns[0]) > 0.05 * abs(columns[0])


def test_each_member_has_its_own_fcs_limits():
    """A c172p and a J3Cub: each member's surface limits in the controller's rows are its own file's."""
    from uav_jsbsim.control.onboard import OnboardModel
    from uav_jsbsim.model import _jit_twin
    from uav_jsbsim.model.twin import Environment

    b = JSBSimBackend(2, aircraft=["c172p", "J3Cub"], earth=EarthOptions(h_ref_m=1000.0))
    consts = OnboardModel(b.params, Environment()).record(2).consts
    for i, name in enumerate(("c172p", "J3Cub")):
        own = fleet_adapter(resolve_aircraft(name)).limits
        for a, axis in enumerate(("aileron", "elevator", "rudder")):
            assert (
                consts[i, _jit_twin.U_LO0 + a] == own[axis][0]
                and consts[i, _jit_twin.U_HI0 + a] == own[axis][1]
            )
    assert not np.array_equal(
        consts[0, _jit_twin.U_LO0 : _jit_twin.U_LO0 + 3], consts[1, _jit_twin.U_LO0 : _jit_twin.U_LO0 + 3]
    )
    # member 1 is commanded through the J3Cub's own inputs: +0.1 rad of elevator puts it at +0.1 rad
    x = np.zeros((2, 12))
    x[:, VT], x[:, 2] = 35.0, -150.0
    u = np.zeros((2, N_CMD))
    u[:, 1], u[:, 3] = 0.1, 0.6
    b.reset(x, u)
    b.step(u)
    assert b.surface_positions_rad[:, 1] == pytest.approx([0.1, 0.1], abs=1e-6)


# --- refusals ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        (
            ["members.1.aircraft=c18"],
            r"^members\[1\]\.aircraft = 'c18': unknown aircraft .*Did you mean c182",
        ),
        (
            ["members.1.aircraft=ball"],
            r"^members\[1\]\.aircraft: aircraft 'ball' cannot be flown: it has no engine",
        ),
        (
            ["members.1.aircraft=aerosonde"],
            r"members\[1\]\.aircraft = 'aerosonde' is the project's parametric",
        ),
        (["sim.backend=twin"], r"members\[1\]\.aircraft = 'c182': per-member aircraft fly on JSBSim only"),
        (
            ["aircraft.name=aerosonde", "controller.kind=di_mpc"],
            r"needs a parametric onboard model, and members\[0\]",
        ),
        (
            ["aircraft.name=aerosonde", "controller.kind=classical_rate"],
            r"classical_rate' flies one set of gains, and the members fly c172p, c182",
        ),
        (["aircraft.name=aerosonde", "wind.speed_m_s=3", "wind.from_deg=90"], r"\[wind\] on members\[0\]"),
        (["aircraft.name=aerosonde", "aircraft.actuators.model=first_order"], r"on members\[0\]\.aircraft"),
        (
            ["aircraft.name=aerosonde", "aircraft.truth_overrides.mass_kg=12"],
            r"^members\[0\]\.aircraft = 'c172p': .*table-driven",
        ),
        (
            ["aircraft.name=aerosonde", "controller.gains.effectiveness=onboard"],
            r"members\[0\]\.aircraft = 'c172p' has no onboard",
        ),
        (["members.1.aircraft=3"], r"members\[1\]\.aircraft must be a string, got 3"),
        (["members.1.aircraft=nan"], r"members\[1\]\.aircraft must be a string, got nan"),
        (["members.1.aircraft=true"], r"members\[1\]\.aircraft must be a string"),
        (["members.1.aircraft= "], r"members\[1\]\.aircraft is empty"),
        (["members.1.aircrafts=c182"], r"unknown key members\[1\]\.aircrafts"),
        (
            ["formation.airspeed_max_m_s=59", "members.1.aircraft=J3Cub"],
            r"^members\[1\]\.aircraft: formation\.airspeed_max_m_s, 59 m/s, is outside .* 'J3Cub'",
        ),
    ],
)
def test_per_member_aircraft_refusals(overrides, fragment):
    with pytest.raises(UserError) as info:
        load_mission(MIXED, overrides)
    text = str(info.value).removeprefix(f"{MIXED}: ")
    assert len(text.splitlines()) == 1
    import re

    assert re.search(fragment, text), text


@settings(max_examples=12, deadline=None)
@given(name=st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12))
def test_any_text_as_a_members_aircraft_is_flown_or_refused_in_one_line(name):
    try:
        m = load_mission(MIXED, [f"members.1.aircraft={name}"])
    except UserError as exc:  # names the field (members[1].aircraft, or the --set that gives it)
        assert "\n" not in str(exc) and "members" in str(exc) and "aircraft" in str(exc), str(exc)
        return
    assert m.member_aircraft()[1] == name  # a name of the fleet (or the project's) that flies here


def test_cli_refuses_in_one_line_exit_2(tmp_path, capsys):
    from uav_jsbsim.cli import main

    for bad in ("members.1.aircraft=f16", "members.1.aircraft=ah1s", "sim.backend=twin"):
        assert main(["run", str(MIXED), "--out", str(tmp_path / "r"), "--set", bad]) == 2
        err = capsys.readouterr().err
        assert (
            "Traceback" not in err and len(err.strip().splitlines()) == 1 and "members[1].aircraft" in err
        ), err
    assert not (tmp_path / "r" / "log.csv").exists()


def test_a_sweep_over_a_members_aircraft_gives_each_run_its_aircraft():
    from uav_jsbsim.campaign.draws import plan
    from uav_jsbsim.campaign.spec import campaign_from_dict

    spec = campaign_from_dict(
        {"name": "mixed_sweep", "mission": str(MIXED), "runs": 1,
         "sweep": [{"field": "members.1.aircraft", "values": ["c182", "c172r"]}]},
        MIXED,
    )  # fmt: skip
    assert [r.mission.member_aircraft() for r in plan(spec).runs] == [("c172p", "c182"), ("c172p", "c172r")]
    choice = {"field": "members.1.aircraft", "distribution": "choice", "values": ["c182", "c172r"]}
    data = {"name": "mixed_choice", "mission": str(MIXED), "runs": 6, "seed": 3, "dispersion": [choice]}
    drawn = [r.mission.member_aircraft()[1] for r in plan(campaign_from_dict(data, MIXED)).runs]
    assert set(drawn) == {"c182", "c172r"}  # both drawn, and the same again from the same seed
    assert drawn == [r.mission.member_aircraft()[1] for r in plan(campaign_from_dict(data, MIXED)).runs]


# --- defaults unchanged ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mission", "aircraft", "backend"),
    [(C172P, "c172p", "jsbsim"), (MISSIONS / "formation_obstacle.toml", "aerosonde", "twin")],
)
def test_members_naming_the_missions_aircraft_fly_byte_identically(tmp_path, mission, aircraft, backend):
    """``members[i].aircraft = aircraft.name`` on every member: the same log as without the field
    (the c172p formation on JSBSim, the paper's formation with the obstacle on the twin)."""
    from uav_jsbsim.sim.runner import run_mission

    base = ["sim.duration_s=1.5", "logging.solve_time=false", f"sim.backend={backend}"]
    named = [f"members.{i}.aircraft={aircraft}" for i in (0, 1)]
    logs = []
    for label, extra in (("plain", []), ("named", named)):
        m = load_mission(mission, base + extra)
        assert not m.mixed_aircraft
        res = run_mission(m, tmp_path / label, progress=False, plots=False)
        assert res.status.value == "timed_out", res.summary["detail"]
        logs.append((tmp_path / label / "log.csv").read_bytes())
    assert logs[0] == logs[1] and len(logs[0]) > 1000


# --- the mission -------------------------------------------------------------------------------


@pytest.mark.slow
def test_mixed_formation_meets_issue_20s_margins(tmp_path):
    """c172p master, c182 slave: clearance >= safety radius + 10 m, separation >= 60 % of the slot,
    final slot error <= 2 m, every waypoint within the acceptance radius."""
    from uav_jsbsim.sim.runner import run_mission

    m = load_mission(MIXED)
    res = run_mission(m, tmp_path / "mixed", progress=False, plots=False)
    s = res.summary
    assert s["status"] == "completed", s["detail"]
    assert s["member_aircraft"] == ["c172p", "c182"]
    metrics = s["metrics"]
    assert metrics["obstacles"]["min_clearance_m"] >= m.obstacles[0].safety_radius_m + 10.0
    slot_m = math.dist(m.members[1].slot_offset_m, (0.0, 0.0, 0.0))
    assert metrics["separation"]["min_distance_m"] >= 0.6 * slot_m
    assert metrics["formation"]["slave"]["final_m"] <= 2.0
    assert all(w["reached"] for ws in metrics["waypoints"].values() for w in ws)
