"""Guidance limits, formation speeds and classical gains derived from one aircraft (issue 20).

Oracles: hand-worked numbers for the limit rules; Beard & McLain's analytic transfer-function
coefficients from the Aerosonde's own coefficients for the identified modes; JSBSim's FGTrim
for the full-throttle climb; the eigenvalues of the coupled linear model under the derived rate
loops; the paper's constants (typed here) for the parametric aircraft.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.analysis.identified import identify_modes
from uav_jsbsim.analysis.performance import (
    Performance,
    aircraft_performance,
    derived_limits,
    full_throttle_climb_rad,
)
from uav_jsbsim.control.pid import KI_RATE, KP_RATE, derived_gains
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.atmosphere import G0_M_S2, StandardAtmosphere
from uav_jsbsim.model.params import load_params

ROOT = Path(__file__).resolve().parent.parent
C172P = ROOT / "missions" / "formation_c172p.toml"
PAPER = ROOT / "missions" / "formation_obstacle.toml"


def _perf(v=45.0, lo=27.0, hi=60.0, climb_deg=8.0) -> Performance:
    return Performance("x", v, 1000.0, (lo, hi), math.radians(climb_deg))


# --- the limit rules, worked by hand ---------------------------------------------------------


def test_limits_of_a_light_aircraft_by_hand():
    d = derived_limits(_perf())
    # (1.1 * 27 / 45)^2 = 0.4356 -> 64.2 deg of bank the stall margin allows: capped at 30 deg
    assert d.max_bank_rad == pytest.approx(math.radians(30.0))
    assert d.max_climb_rad == pytest.approx(math.radians(4.0))  # half of 8 deg
    turn = 9.80665 * math.tan(math.radians(30.0)) / 45.0  # 0.12582 rad/s
    assert d.turn_rate_rad_s == pytest.approx(turn, rel=1e-6)
    assert d.rate_limit_rad_s == pytest.approx((4 * turn, 2.4 * turn, 2.4 * turn))
    # formation_c172p's hand-set values: 30 deg, [0.5, 0.3, 0.3] rad/s, 9 / 14 / 9 m/s, 35-55 m/s
    assert d.rate_limit_rad_s == pytest.approx((0.5, 0.3, 0.3), rel=0.01)
    assert (d.k_th_m_s, d.max_repulsion_m_s, d.max_along_m_s) == pytest.approx((9.0, 14.4, 9.0))
    assert (d.airspeed_min_m_s, d.airspeed_max_m_s) == pytest.approx((32.4, 57.6))


def test_bank_from_the_stall_margin_and_the_band_inside_the_trim_range():
    d = derived_limits(_perf(v=45.0, lo=38.0, hi=50.0, climb_deg=30.0))
    # cos(phi) = (1.1 * 38 / 45)^2 = 0.86289 -> 30.35 deg: just over the cap;
    # at lo = 39: (0.95333)^2 = 0.90884 -> 24.65 deg
    assert d.max_bank_rad == pytest.approx(math.radians(30.0))
    d = derived_limits(_perf(v=45.0, lo=39.0, hi=50.0, climb_deg=30.0))
    assert math.degrees(d.max_bank_rad) == pytest.approx(math.degrees(math.acos((1.1 * 39 / 45) ** 2)))
    assert math.degrees(d.max_bank_rad) == pytest.approx(24.65, abs=0.01)
    assert d.max_climb_rad == pytest.approx(math.radians(10.0))  # half of 30 deg, capped at 10
    assert (d.airspeed_min_m_s, d.airspeed_max_m_s) == pytest.approx((42.9, 50.0))  # 1.1 * 39, the top


@pytest.mark.parametrize(
    ("perf", "fragment"),
    [
        (_perf(v=45.0, lo=44.0), "fly its members at 49 m/s or more, or set guidance.max_bank_rad"),
        (_perf(climb_deg=1.5), "climbs only 1.50 deg at full throttle.*guidance.max_climb_rad"),
        (_perf(v=45.0, lo=36.0, hi=44.0), "no airspeed band.*formation.airspeed_min_m_s"),
    ],
)
def test_a_condition_without_margins_is_refused(perf, fragment):
    with pytest.raises(UserError, match=fragment):
        derived_limits(perf)


# --- missions: the paper's keep their numbers, a table-driven one derives them ----------------


def test_the_parametric_aircraft_keeps_the_papers_numbers():
    m = load_mission(PAPER)
    g, f = m.guidance, m.formation
    assert g.max_bank_rad == math.radians(35.0) and g.max_climb_rad == math.radians(10.0)
    assert g.rate_limit_rad_s == (1.0, 0.6, 0.6)
    assert (f.k_th_m_s, f.max_repulsion_m_s, f.max_along_m_s) == (5.0, 8.0, 5.0)
    assert (f.airspeed_min_m_s, f.airspeed_max_m_s) == (18.0, 32.0)
    assert m.controller.gains == load_mission(PAPER, ["controller.kind=di_mpc"]).controller.gains


def test_formation_c172p_derives_what_it_leaves_out_and_keeps_what_it_sets():
    m = load_mission(C172P)
    assert m.guidance.max_bank_rad == pytest.approx(math.radians(30.0))
    assert m.guidance.rate_limit_rad_s == pytest.approx((0.5, 0.3, 0.3), rel=0.01)
    assert m.formation.airspeed_min_m_s == pytest.approx(32.4)
    assert m.guidance.k_n_1_s == 0.3  # set by the file
    kept = load_mission(C172P, ["guidance.max_bank_rad=0.4", "formation.airspeed_max_m_s=50.0"])
    assert kept.guidance.max_bank_rad == 0.4 and kept.formation.airspeed_max_m_s == 50.0
    assert kept.formation.airspeed_min_m_s == pytest.approx(32.4)  # still derived
    # the resolved mission reloads to itself (the run folder's copy)
    import tomllib

    from uav_jsbsim.mission import dump_mission, mission_from_dict

    again = mission_from_dict(tomllib.loads(dump_mission(kept)))
    assert again.guidance == kept.guidance and again.formation == kept.formation


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("guidance.max_bank_rad='steep'", "max_bank_rad"),
        ("guidance.max_bank_rad=nan", "max_bank_rad must be finite"),
        ("guidance.max_bank_rad=-0.2", "max_bank_rad must be in"),
        ("guidance.max_bank_rad=0.0", "max_bank_rad must be in"),
        ("guidance.max_bank_rad=3.0", "max_bank_rad must be in"),
        ("guidance.max_climb_rad=1e9", "max_climb_rad must be in"),
        ("guidance.rate_limit_rad_s=[0.5, 0.3]", "rate_limit_rad_s must have 3 elements"),
        ("guidance.rate_limit_rad_s=[0.5, 0.0, 0.3]", "rate_limit_rad_s must be three positive"),
        ("guidance.max_bank_deg=30", "unknown key guidance.max_bank_deg"),
        ("formation.max_along_m_s=-1", "max_along_m_s must be a positive number"),
        ("formation.k_th_m_s=nan", "k_th_m_s must be finite"),
        ("formation.airspeed_min_m_s=0", "airspeed_min_m_s must be a positive number"),
        (
            "formation.airspeed_min_m_s=58",
            r"band \[58, 57.6\] m/s \(formation.airspeed_min_m_s from the mission",
        ),
        ("formation.airspeed_min_m_s=56;formation.airspeed_max_m_s=50", "airspeed_max_m_s must exceed"),
        ("formation.airspeed_max_m_s=1e6", "outside the airspeeds aircraft 'c172p' trims at"),
        ("members.0.airspeed_m_s=28", "at 28 m/s.*fly its members at 30 m/s or more"),
        ("aircraft.name=T37", "trims at 46-60 m/s, not at the members' 45 m/s"),
    ],
)
def test_derived_settings_tried_wrong_are_refused(override, fragment):
    with pytest.raises(UserError, match=fragment):
        load_mission(C172P, override.split(";"))


# --- performance measured on JSBSim ----------------------------------------------------------


def test_full_throttle_climb_is_where_fgtrim_runs_out_of_throttle():
    from uav_jsbsim.analysis.performance import _fleet_climb_trims

    source = load_params("c172p").source
    climb = full_throttle_climb_rad("c172p", 45.0, 1500.0)
    trims = _fleet_climb_trims(source, 45.0, 1500.0, 0.0)
    assert math.radians(3.0) < climb < math.radians(15.0)
    assert trims(climb - math.radians(0.3)) and not trims(climb + math.radians(0.3))
    perf = aircraft_performance("c172p", 45.0, 1150.0)
    assert perf.altitude_m == 1500.0 and perf.climb_full_throttle_rad == pytest.approx(climb)


# --- identified modes and the classical gains ------------------------------------------------


@pytest.fixture(scope="module")
def aerosonde_modes():
    return identify_modes("aerosonde", 25.0, 1000.0)


def test_identified_coefficients_match_beard_mclain_formulas_on_the_aerosonde(aerosonde_modes):
    """Beard & McLain (2012) eqs. 5.23-5.26 and sec. 5.4 from the file's coefficients at 25 m/s."""
    p = load_params("aerosonde")
    rho = StandardAtmosphere(0.0).density_kg_m3(1000.0)
    v = 25.0
    gam = p.Jx_kg_m2 * p.Jz_kg_m2 - p.Jxz_kg_m2**2
    c3, c4 = p.Jz_kg_m2 / gam, p.Jxz_kg_m2 / gam
    c = aerosonde_modes.coefficients
    assert c.a_phi1 == pytest.approx(
        -0.25 * rho * v * p.S_m2 * p.b_m**2 * (c3 * p.Cl_p + c4 * p.Cn_p), rel=0.02
    )
    assert c.a_phi2 == pytest.approx(
        0.5 * rho * v**2 * p.S_m2 * p.b_m * (c3 * p.Cl_da + c4 * p.Cn_da), rel=0.02
    )
    k = rho * v**2 * p.c_m * p.S_m2 / (2 * p.Jy_kg_m2)
    assert c.a_theta1 == pytest.approx(-k * p.Cm_q * p.c_m / (2 * v), rel=0.02)
    assert c.a_theta2 == pytest.approx(-k * p.Cm_alpha, rel=0.02)
    assert c.a_theta3 == pytest.approx(k * p.Cm_de, rel=0.02)
    # the published-style numbers of control/pid.py's table
    assert (c.a_phi1, c.a_phi2, c.a_theta3) == pytest.approx((19.8, 115.0, -31.7), rel=0.01)
    assert aerosonde_modes.qbar_pa == pytest.approx(0.5 * rho * v**2)
    roll = next(m for m in aerosonde_modes.modes if m.name == "roll")
    assert roll.real == pytest.approx(-c.a_phi1, rel=0.05)


def test_derived_gains_give_the_aerosonde_its_own_gains_back(aerosonde_modes):
    rate = derived_gains("classical_rate", aerosonde_modes)
    assert rate["kp_rate"] == pytest.approx(KP_RATE, rel=0.01)
    assert rate["ki_rate"] == pytest.approx(KI_RATE, rel=0.01)
    att = derived_gains("classical", aerosonde_modes)
    assert att["kp_phi"] == pytest.approx(1.5, rel=0.01) and att["kd_phi"] == pytest.approx(0.035, rel=0.05)
    assert att["kp_theta"] == pytest.approx(-1.0, rel=0.01) and att["kd_theta"] == pytest.approx(
        -0.33, rel=0.05
    )
    assert att["ki_theta"] == pytest.approx(-2.0, rel=0.02) and att["kp_beta"] == pytest.approx(2.0, rel=0.01)
    with pytest.raises(ValueError, match="no derived gains for controller kind 'di'"):
        derived_gains("di", aerosonde_modes)


def test_c172p_rate_loops_close_as_designed_on_the_coupled_linear_model():
    """The derived PI rate loops on JSBSim's 8-state Jacobian (all couplings): a damped, stable loop
    whose roll-rate pair sits near the design's omega_n, zeta (the 1-DOF plant it was placed on)."""
    from uav_jsbsim.analysis.modes import linearise
    from uav_jsbsim.analysis.trim import trim
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    m = identify_modes("c172p", 45.0, 1150.0)
    g = derived_gains("classical_rate", m)
    kp, ki = np.array(g["kp_rate"]), np.array(g["ki_rate"])
    b = JSBSimBackend(1, aircraft="c172p", earth=EarthOptions(h_ref_m=1150.0))
    a, bm = linearise(b, trim(b, 45.0, altitude_m=1150.0))
    # states [x8, int p, int q, int r]; delta = -kp omega - ki int(omega) (zero reference)
    rates = [5, 6, 7]
    acl = np.zeros((11, 11))
    acl[:8, :8] = a
    for j, row in enumerate(rates):
        acl[:8, row] -= bm[:, j] * kp[j]
        acl[:8, 8 + j] -= bm[:, j] * ki[j]
        acl[8 + j, row] = 1.0
    eig = np.linalg.eigvals(acl)
    assert np.max(eig.real) < 0.02  # stable (the spiral may sit near 0)
    c = m.coefficients
    wn = (c.a_phi1 + abs(c.a_phi2 * kp[0])) / (2 * 0.716)
    near = min(eig, key=lambda e: abs(e - complex(-0.716 * wn, wn * math.sqrt(1 - 0.716**2))))
    assert abs(near) == pytest.approx(wn, rel=0.25)
    assert -near.real / abs(near) == pytest.approx(0.716, abs=0.2)


def test_classical_kinds_fly_a_table_driven_aircraft_with_derived_gains():
    m = load_mission(C172P, ["controller.kind=classical_rate"])
    derived = derived_gains("classical_rate", identify_modes("c172p", 45.0, 1150.0))
    assert m.controller.gains["kp_rate"] == pytest.approx(derived["kp_rate"])
    assert abs(m.controller.gains["kp_rate"][0]) < KP_RATE[0]  # less aileron travel, less gain
    set_ = load_mission(
        C172P, ["controller.kind=classical_rate", "controller.gains.kp_rate=[0.1, -0.4, -0.4]"]
    )
    assert set_.controller.gains["kp_rate"] == (0.1, -0.4, -0.4)
    assert set_.controller.gains["ki_rate"] == pytest.approx(derived["ki_rate"])
    # the parametric aircraft: nothing derived, today's defaults
    assert load_mission(PAPER, ["controller.kind=classical_rate"]).controller.gains == {}
    with pytest.raises(UserError, match="not a gain of controller 'classical_rate'"):
        load_mission(C172P, ["controller.kind=classical_rate", "controller.gains.kp_rat=[1, 1, 1]"])
    with pytest.raises(UserError, match="kp_rate must be a number or a list of 3 numbers"):
        load_mission(C172P, ["controller.kind=classical_rate", "controller.gains.kp_rate=[nan, 1, 1]"])


def test_the_summary_line_names_the_limits_and_their_source():
    from uav_jsbsim.guidance.settings import limits_headline, limits_report

    assert limits_report(load_mission(PAPER)) is None  # the paper's summaries stay as they were
    r = limits_report(load_mission(C172P))
    assert len(r["derived"]) == 8
    line = limits_headline(r)
    assert "from the aircraft" in line and "bank 30.0 deg" in line and "airspeed 32.4-57.6 m/s" in line
    assert r["turn_rate_rad_s"] == pytest.approx(G0_M_S2 * math.tan(math.radians(30.0)) / 45.0)


# --- end to end on JSBSim --------------------------------------------------------------------


def _log(path: Path) -> np.ndarray:
    return np.genfromtxt(path / "log.csv", delimiter=",", names=True, dtype=None, encoding=None)


@pytest.mark.slow
def test_classical_attitude_holds_the_steps_on_a_c172p(tmp_path):
    """The paper's attitude steps (phi 0.2, theta 0.1 rad at 1 s) on a c172p at 45 m/s, derived gains:
    within 0.01 rad (5 % and 10 % of the steps) over the last 4 s, sideslip within 0.01 rad."""
    from uav_jsbsim.sim.runner import run_mission

    sets = ["aircraft.name=c172p", "controller.kind=classical", "members.0.airspeed_m_s=45"]
    m = load_mission(
        ROOT / "missions" / "attitude_hold.toml", [*sets, "sim.duration_s=10", "compare.controllers=[]"]
    )
    res = run_mission(m, tmp_path, progress=False, plots=False)
    assert res.status.value == "completed", res.summary["detail"]
    log = _log(tmp_path)
    late = log["t_s"] > 6.0
    assert np.all(np.abs(log["phi_rad"][late] - 0.2) < 0.01)
    assert np.all(np.abs(log["theta_rad"][late] - 0.1) < 0.01)
    assert np.all(np.abs(log["beta_rad"][late]) < 0.01)


@pytest.mark.slow
def test_classical_rate_holds_a_short_c172p_formation(tmp_path):
    """4 s of formation_c172p on the derived PI rate loops: the trim, the altitude and the slot held."""
    from uav_jsbsim.sim.runner import run_mission

    m = load_mission(C172P, ["sim.duration_s=4", "controller.kind=classical_rate"])
    res = run_mission(m, tmp_path, progress=False, plots=False)
    assert res.status.value == "timed_out", res.summary["detail"]
    assert res.summary["metrics"]["formation"]["slave"]["max_m"] < 2.0
    assert "bank 30.0 deg" in " ".join(res.summary["headline"])
    log = _log(tmp_path)
    assert np.all(np.abs(log["z_m"] + 150.0) < 2.0) and np.all(np.abs(log["vt_m_s"] - 45.0) < 1.0)


def test_a_compared_classical_kind_gets_derived_gains_on_a_table_driven_aircraft():
    from uav_jsbsim.control.pid import resolve_classical_gains

    m = load_mission(C172P)
    derived = derived_gains("classical_rate", identify_modes("c172p", 45.0, 1150.0))
    assert resolve_classical_gains(m, "classical_rate") == derived
    assert resolve_classical_gains(m, "indi") is None
    assert resolve_classical_gains(load_mission(PAPER), "classical_rate") is None


@given(
    v_lo=st.floats(10.0, 50.0),
    span=st.floats(1.0, 40.0),
    at=st.floats(0.0, 1.0),
    climb_deg=st.floats(0.0, 30.0),
)
@settings(max_examples=200, deadline=None)
def test_derived_limits_keep_their_invariants(v_lo, span, at, climb_deg):
    """Whatever the performance: refused, or a bank within [10, 30] deg whose loaded stall speed keeps
    the 10 % margin, a climb within half the full-throttle one, and a band holding V inside the range."""
    v_hi = v_lo + span
    v = v_lo + at * span
    perf = Performance("x", v, 1000.0, (v_lo, v_hi), math.radians(climb_deg))
    try:
        d = derived_limits(perf)
    except UserError:
        return
    assert math.radians(10.0) - 1e-12 <= d.max_bank_rad <= math.radians(30.0) + 1e-12
    assert 1.1 * v_lo * math.sqrt(1.0 / math.cos(d.max_bank_rad)) <= v * (1 + 1e-9)
    assert d.max_climb_rad <= 0.5 * math.radians(climb_deg) + 1e-12 and d.max_climb_rad <= math.radians(10.0)
    assert 1.1 * v_lo - 1e-9 <= d.airspeed_min_m_s < v <= d.airspeed_max_m_s <= v_hi
    assert d.turn_rate_rad_s == pytest.approx(G0_M_S2 * math.tan(d.max_bank_rad) / v)


def test_a_limit_the_mission_sets_is_taken_and_what_depends_on_it_follows():
    """The DHC6 at 45 m/s is refused a derived bank; with the bank set the rest derives from it."""
    with pytest.raises(UserError, match="fly its members at 50 m/s or more"):
        load_mission(C172P, ["aircraft.name=DHC6"])
    with pytest.raises(UserError, match=r"no airspeed band.*within 1\.1x its lowest trim speed"):
        load_mission(C172P, ["aircraft.name=DHC6", "guidance.max_bank_rad=0.3"])
    band = ["formation.airspeed_min_m_s=45", "formation.airspeed_max_m_s=58"]
    m = load_mission(C172P, ["aircraft.name=DHC6", "guidance.max_bank_rad=0.3", *band])
    turn = G0_M_S2 * math.tan(0.3) / 45.0
    assert m.guidance.max_bank_rad == 0.3
    assert m.guidance.rate_limit_rad_s == pytest.approx((4 * turn, 2.4 * turn, 2.4 * turn))
    d = derived_limits(_perf(v=45.0, lo=40.0), {"max_bank_rad": 0.3, "airspeed_max_m_s": 50.0})
    assert d.turn_rate_rad_s == pytest.approx(turn) and d.airspeed_max_m_s == 50.0
    from uav_jsbsim.guidance.settings import limits_headline, limits_report

    r = limits_report(m)
    assert "guidance.max_bank_rad" not in r["derived"] and len(r["derived"]) == 5
    assert "5 of 8 from the aircraft" in limits_headline(r) and "airspeed 45.0-58.0 m/s" in limits_headline(r)


def test_a_formation_of_different_aircraft_flies_the_most_restrictive_limits():
    """mixed_formation (c172p master, c182 slave): each aircraft's limits, the smaller taken."""
    mixed = ROOT / "missions" / "mixed_formation.toml"
    m = load_mission(mixed, ["guidance.max_climb_rad=0.1"])  # set: kept
    assert m.guidance.max_climb_rad == 0.1
    c172p = derived_limits(aircraft_performance("c172p", 45.0, 1150.0))
    c182 = derived_limits(aircraft_performance("c182", 45.0, 1150.0))
    both = load_mission(mixed)
    assert both.guidance.max_climb_rad == pytest.approx(min(c172p.max_climb_rad, c182.max_climb_rad))
    assert c182.max_climb_rad < c172p.max_climb_rad  # the c182 climbs less at full throttle
    with pytest.raises(UserError, match="flies one set of gains, and the members fly c172p, c182"):
        load_mission(mixed, ["controller.kind=classical_rate"])
