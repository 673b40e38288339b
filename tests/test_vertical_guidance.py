"""Vertical guidance in long vertical gusts: the altitude hold's airspeed term, the follower's
planned slot altitude, and the airspeed loop's integral action (hand-worked cases)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uav_jsbsim.campaign import load_campaign, prepare
from uav_jsbsim.control import AirspeedPI
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.los import AltitudeHold, LOSParams
from uav_jsbsim.guidance.pipeline import FormationGuidance, FormationParams
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.mission import load_mission

QUIET = dict(enable_repulsion=False, enable_attraction=False, enable_alignment=False, enable_obstacles=False)
HOLD = dict(altitude_hold=True, kp_alt_rad_m=0.01, ki_alt_rad_m_s=2e-4, max_climb_rad=0.25)


def make_x(pos, *, vt=25.0) -> np.ndarray:
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = vt
    return x


# --- the altitude hold's airspeed term -----------------------------------------------------------


def test_airspeed_term_hand_worked() -> None:
    """kp 0.01 rad/m, k_v 0.1 rad per m/s, dead zone 1 m/s; dt 0.1 s."""
    hold = AltitudeHold(3, LOSParams(**HOLD, k_speed_gamma_s_m=0.1, speed_deadband_m_s=1.0))
    # member 0: 10 m too low, on speed: 0.1 rad + ki (10 m * 0.1 s) = 0.1002 rad, integrator advances
    # member 1: on altitude, 3 m/s fast: the term 0.1 * (3 - 1) = 0.2 rad (climb), integrator frozen
    # member 2: 10 m too high and 2.5 m/s slow: -0.1 - 0.15 = -0.25 rad (the limit), frozen
    gamma = hold.step(0.1, [-40.0, -50.0, -60.0], [-50.0, -50.0, -50.0], [0.0, 3.0, -2.5])
    np.testing.assert_allclose(gamma, [0.1 + 2e-4 * 1.0, 0.2, -0.25], rtol=0, atol=1e-12)
    np.testing.assert_allclose(hold.integral_m_s, [1.0, 0.0, 0.0], rtol=0, atol=1e-12)
    # within the dead zone the hold is the plain PI, to the last bit
    plain = AltitudeHold(1, LOSParams(**HOLD))
    term = AltitudeHold(1, LOSParams(**HOLD, k_speed_gamma_s_m=0.1, speed_deadband_m_s=1.0))
    for k in range(50):
        z = [-50.0 + 5.0 * math.sin(0.3 * k)]
        assert plain.step(0.1, z, [-50.0])[0] == term.step(0.1, z, [-50.0], [0.99 * math.cos(k)])[0]
    assert plain.integral_m_s[0] == term.integral_m_s[0] != 0.0


def test_airspeed_term_reads_the_final_reference_slot_corrections_included() -> None:
    """A follower 10 m behind its slot is told to fly 25 + 0.2 * 10 = 27 m/s: at 27 m/s it is on
    speed (no term), at 25 m/s it is 2 m/s slow (the term descends it 0.1 * (2 - 1) = 0.1 rad)."""
    fp = FormationParams(**QUIET, leader_index=0, follower_correction="waypoint", k_along_1_s=0.2)
    lp = LOSParams(**HOLD, k_speed_gamma_s_m=0.1, speed_deadband_m_s=1.0)
    gammas = []
    for vt_follower in (27.0, 25.0):
        guid = FormationGuidance(
            WaypointManager([[(4000, 0, -50)], [(4000, 50, -50)]]), lp, fp,
            slots_m=[[0, 0, 0], [0, 50, 0]], airspeed_m_s=25.0,
        )  # fmt: skip
        x = make_x([[0, 0, -50], [-10, 50, -50]])
        x[1, 3] = vt_follower
        out = guid.step(0.0, x)
        assert out.airspeed_m_s[1] == pytest.approx(27.0)
        gammas.append(out.los.gamma_cmd_rad[1])
    assert gammas[0] == pytest.approx(0.0, abs=1e-12)
    assert gammas[1] == pytest.approx(-0.1, abs=1e-12)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(k_speed_gamma_s_m=-0.1), "k_speed_gamma_s_m"),
        (dict(k_speed_gamma_s_m=math.nan), "k_speed_gamma_s_m"),
        (dict(k_speed_gamma_s_m=5.0), "k_speed_gamma_s_m"),
        (dict(speed_deadband_m_s=-1.0), "speed_deadband_m_s"),
        (dict(speed_deadband_m_s=math.inf), "speed_deadband_m_s"),
        (dict(speed_deadband_m_s=50.0), "speed_deadband_m_s"),
    ],
)
def test_airspeed_term_refuses_bad_values(kw, match) -> None:
    with pytest.raises(UserError, match=match):
        LOSParams(altitude_hold=True, **kw)


def test_descent_limit_apart_from_the_climb_limit() -> None:
    """Climb to 0.35 rad, descend to 0.2618: 40 m too low asks 0.6 rad (-> 0.35), 40 m too high
    -0.6 (-> -0.2618); the integrator holds in both (saturated toward the error). Default: the
    climb limit both ways."""
    lp = LOSParams(**{**HOLD, "max_climb_rad": 0.35}, max_descent_rad=0.2618)
    hold = AltitudeHold(2, lp)
    gamma = hold.step(0.1, [-10.0, -90.0], [-50.0, -50.0])
    np.testing.assert_allclose(gamma, [0.35, -0.2618], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(hold.integral_m_s, [0.0, 0.0])
    assert LOSParams(max_climb_rad=0.3).gains.max_descent_rad == 0.3
    for bad in (0.0, -0.1, 1.0, math.nan, "0.2"):
        with pytest.raises(UserError, match="max_descent_rad"):
            LOSParams(max_descent_rad=bad)


def test_airspeed_term_needs_the_altitude_hold() -> None:
    with pytest.raises(UserError, match="altitude_hold"):
        LOSParams(k_speed_gamma_s_m=0.1)


# --- the follower's planned slot altitude --------------------------------------------------------


@pytest.mark.parametrize(("mode", "expected_z"), [("leader", -80.0 + 5.0), ("plan", -50.0 + 5.0)])
def test_follower_target_altitude_from_the_leaders_plan(mode, expected_z) -> None:
    """The leader 30 m above its waypoint (z = -80 against -50); the slot 5 m below it."""
    fp = FormationParams(**QUIET, leader_index=0, follower_correction="waypoint", slot_altitude=mode)
    guid = FormationGuidance(
        WaypointManager([[(4000, 0, -50)], [(4000, 50, -45)]]), LOSParams(), fp,
        slots_m=[[0, 0, 0], [0, 50, 5]],
    )  # fmt: skip
    out = guid.step(0.0, make_x([[0, 0, -80], [0, 50, -60]]))
    assert out.target_ned_m[1, 2] == pytest.approx(expected_z)
    assert out.target_ned_m[1, 0] == pytest.approx(fp.slot_lookahead_m)  # horizontal: on the leader
    # the logged slot (and the slot-error metrics) stay on the leader's actual position
    assert out.diagnostics["slot_z_m"][1] == pytest.approx(-75.0)


def test_chain_follower_inherits_the_roots_plan() -> None:
    """0 <- 1 <- 2, each slot 50 m east and 5 m below: member 2's target altitude is the root's
    waypoint + 10 m, whatever altitudes members 0 and 1 fly at."""
    fp = FormationParams(**QUIET, follower_correction="waypoint", slot_altitude="plan")
    guid = FormationGuidance(
        WaypointManager([[(4000, 0, -50)], [], []]), LOSParams(), fp, leaders=[None, 0, 1],
        slots_m=[[0, 0, 0], [0, 50, 5], [0, 50, 5]],
    )  # fmt: skip
    out = guid.step(0.0, make_x([[0, 0, -90], [0, 50, -20], [0, 100, -50]]))
    np.testing.assert_allclose(out.target_ned_m[1:, 2], [-45.0, -40.0])


def test_slot_altitude_refused_wrong() -> None:
    with pytest.raises(UserError, match="slot_altitude"):
        FormationParams(slot_altitude="planned")
    with pytest.raises(UserError, match="follower_correction"):
        FormationParams(slot_altitude="plan", follower_correction="rate")
    with pytest.raises(UserError, match="slot_altitude"):
        load_mission("formation_wind.toml", ['formation.slot_altitude="leaders"'])


# --- the airspeed loop's integral action (issue: a speed loop with integral action) -------------


def test_airspeed_integral_removes_a_throttle_offset_at_the_rate_ki_gives() -> None:
    """Plant VT_dot = b (throttle - 0.6) with b = 7.3 m/s^2 (the Aerosonde at 25 m/s), the loop's
    trim 0.5: 0.1 of throttle missing. A constant 1 m/s error ramps the throttle by ki * 1 m/s per
    second; closed loop, the airspeed returns to the reference and the integral ends at
    0.1 / ki = 3.33 m (the offset it had to supply)."""
    dt, kp, ki = 0.01, 0.1, 0.03
    pi = AirspeedPI(dt_s=dt, n_members=1, kp_s_m=kp, ki_1_m=ki)
    pi.reset(np.array([0.5]))
    t0 = pi.step(np.array([24.0]), np.array([25.0]))[0]
    t1 = pi.step(np.array([24.0]), np.array([25.0]))[0]
    assert t0 == pytest.approx(0.5 + kp * 1.0 + ki * 1.0 * dt, abs=1e-12)
    assert (t1 - t0) / dt == pytest.approx(ki * 1.0, abs=1e-9)  # the ramp rate: ki * e per second
    pi.reset(np.array([0.5]))
    vt = 25.0
    for _ in range(int(120 / dt)):
        thr = pi.step(np.array([vt]), np.array([25.0]))[0]
        vt += dt * 7.3 * (thr - 0.6)
    assert vt == pytest.approx(25.0, abs=1e-3)
    assert pi.integral_m[0] == pytest.approx(0.1 / ki, rel=1e-3)


def test_airspeed_integral_does_not_wind_up_at_the_throttle_limit() -> None:
    """A 10 m/s error for 60 s saturates the throttle at 1; the integral stops where the output
    first reached the limit (trim + kp e + ki I = 1 -> I = 0 for kp e = 0.5, trim 0.5), so the
    throttle leaves the limit at the first tick the error changes sign."""
    dt = 0.01
    pi = AirspeedPI(dt_s=dt, n_members=1, kp_s_m=0.05, ki_1_m=0.03)
    pi.reset(np.array([0.5]))
    for _ in range(int(60 / dt)):
        thr = pi.step(np.array([15.0]), np.array([25.0]))[0]
        assert thr <= 1.0
    assert thr == 1.0
    assert 0.0 <= pi.integral_m[0] <= 10.0 * dt  # bounded: at most one step past the limit
    thr = pi.step(np.array([25.5]), np.array([25.0]))[0]
    assert thr < 0.5  # no stored windup: 0.5 - 0.025 + ki * I < 0.5


def test_the_monte_carlo_gives_both_controllers_the_same_vertical_guidance() -> None:
    spec = load_campaign("formation_monte_carlo.toml", ["sim.backend=twin"])
    runs = prepare(replace(spec, runs=2), preflight=False).plan.runs
    by = {(r.point, r.draw): r.mission for r in runs}
    for j in range(2):
        a, b = by[(0, j)], by[(1, j)]
        assert {a.controller.kind, b.controller.kind} == {"di_mpc", "indi_mpc"}
        assert a.guidance == b.guidance and a.formation == b.formation and a.sim == b.sim
        assert a.guidance.altitude_hold and a.formation.slot_altitude == "plan"
        assert a.sim.duration_s == 320.0
