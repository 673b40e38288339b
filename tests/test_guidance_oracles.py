"""The guidance laws against numbers computed by hand from their equations, and their invariants.

Every expected value below is written from the equation (LOS eqs. 4-8, the
coordinated turn, eq. 9's log law, the waypoint acceptance test) with the
published defaults typed in as literals, never read back from the parameters:
a changed default or a flipped sign fails here. The file runs compiled and
with ``UAV_JSBSIM_JIT=off`` (the same functions, uncompiled).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.guidance.avoidance import clear_course
from uav_jsbsim.guidance.los import LOSParams, coordinated_rates, los_command
from uav_jsbsim.guidance.pipeline import FormationParams, formation_commands
from uav_jsbsim.guidance.swarm import log_law, log_law_scalar, side_toward
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.kernels.scalar import wrap_pi

G = 9.80665  # standard gravity (m/s^2)
K_N = 0.5  # LOSParams.k_n_1_s default (1/s)
BANK = math.radians(35.0)  # LOSParams.max_bank_rad default
K_PHI = 2.0  # LOSParams.k_phi_1_s default (1/s)
V = 25.0  # airspeed of the test members (m/s)
QUIET = dict(enable_repulsion=False, enable_attraction=False, enable_alignment=False, enable_obstacles=False)


def state(pos, psi_rad=0.0, *, vt=V, phi_rad=0.0) -> np.ndarray:
    """(N, 12) level states at ``pos`` flying at yaw ``psi`` (alpha = beta = theta = 0: course = yaw)."""
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = vt
    x[:, 6] = phi_rad
    x[:, 8] = psi_rad
    return x


# --- LOS guidance (eqs. 4-8, coordinated turn) ------------------------------------------------------


@pytest.mark.parametrize("cross_track_m", [5.0, 20.0, 60.0])
def test_los_straight_leg_right_of_track_turns_left(cross_track_m: float) -> None:
    # flying north 1 km short of a waypoint on the x axis, ``cross_track_m`` east (right) of the track
    x = state([0.0, cross_track_m, -50.0])
    cmd = los_command(x, [[1000.0, 0.0, -50.0]])
    chi_err = math.atan2(-cross_track_m, 1000.0)  # bearing of the waypoint minus the course (0)
    assert cmd.chi_err_rad[0] == pytest.approx(chi_err, rel=1e-12)
    assert cmd.chi_err_rad[0] < 0.0  # right of the track: turn left
    psi_dot = K_N * chi_err  # below the bank-limited turn rate for these errors
    assert cmd.psi_dot_cmd_rad_s[0] == pytest.approx(psi_dot, rel=1e-12)
    phi_c = math.atan(V * psi_dot / G)
    assert cmd.phi_cmd_rad[0] == pytest.approx(phi_c, rel=1e-12)
    # wings level, theta = 0: p = k_phi phi_c, q = gamma_dot = 0 (level waypoint), r = g tan(0) / V = 0
    np.testing.assert_allclose(cmd.rates_rad_s[0], [K_PHI * phi_c, 0.0, 0.0], atol=1e-15)
    # eq. (6): eps is the angle between V and the line of sight; eq. (8) |omega| = K_N eps
    assert cmd.eps_rad[0] == pytest.approx(math.atan2(cross_track_m, 1000.0), rel=1e-12)
    assert np.linalg.norm(cmd.omega_ned_rad_s[0]) == pytest.approx(K_N * cmd.eps_rad[0], rel=1e-12)
    # the rotation axis LOS x V points up (-z, NED) for a left turn
    np.testing.assert_allclose(cmd.n_ned[0], [0.0, 0.0, -1.0], atol=1e-12)


def test_los_left_of_track_turns_right_by_the_same_amount() -> None:
    right = los_command(state([0.0, 20.0, -50.0]), [[1000.0, 0.0, -50.0]])
    left = los_command(state([0.0, -20.0, -50.0]), [[1000.0, 0.0, -50.0]])
    assert left.psi_dot_cmd_rad_s[0] == pytest.approx(-right.psi_dot_cmd_rad_s[0], rel=1e-14)
    assert left.psi_dot_cmd_rad_s[0] > 0.0


def test_los_turning_leg_commands_the_bank_limit() -> None:
    # at the corner of a leg turning 90 deg right: flying north, the next waypoint due east
    x = state([0.0, 0.0, -50.0])
    cmd = los_command(x, [[0.0, 500.0, -50.0]])
    assert cmd.chi_err_rad[0] == pytest.approx(math.pi / 2, rel=1e-14)
    psi_dot_max = G * math.tan(BANK) / V  # the bank-limited turn rate, 0.2747 rad/s < K_N pi / 2
    assert psi_dot_max == pytest.approx(0.274668, abs=1e-6)
    assert cmd.psi_dot_cmd_rad_s[0] == pytest.approx(psi_dot_max, rel=1e-12)
    assert cmd.phi_cmd_rad[0] == pytest.approx(BANK, rel=1e-12)  # atan(V psi_dot_max / g) = phi_max
    # p = k_phi phi_max = 1.22 rad/s, limited to rate_limit_rad_s[0] = 1.0 rad/s; wings level: q = r = 0
    np.testing.assert_allclose(cmd.rates_rad_s[0], [1.0, 0.0, 0.0], atol=1e-15)


def test_los_turning_leg_limits_roll_rate_and_turns_coordinated() -> None:
    # already banked 30 deg in the turn: r and q are those of a coordinated turn at that bank
    phi = math.radians(30.0)
    x = state([0.0, 0.0, -50.0], phi_rad=phi)
    cmd = los_command(x, [[0.0, 500.0, -50.0]])
    psi_dot = G * math.tan(phi) / V
    p = min(K_PHI * (BANK - phi), 1.0)
    np.testing.assert_allclose(
        cmd.rates_rad_s[0], [p, psi_dot * math.sin(phi), psi_dot * math.cos(phi)], rtol=1e-12, atol=1e-15
    )


def test_los_waypoint_behind_turns_right() -> None:
    cmd = los_command(state([0.0, 0.0, -50.0]), [[-500.0, 0.0, -50.0]])
    assert cmd.eps_rad[0] == pytest.approx(math.pi)
    assert cmd.chi_err_rad[0] == pytest.approx(math.pi)  # +pi: in (-pi, pi], a right turn
    assert cmd.psi_dot_cmd_rad_s[0] > 0.0


def test_coordinated_rates_by_hand() -> None:
    # level, wings level: p = k_phi atan(V psi_dot_c / g), q = gamma_dot_c, r = 0 (no bank yet)
    *rates, phi_c = coordinated_rates(V, 0.0, 0.0, 0.0, 0.1, 0.02, LOSParams().gains)
    assert phi_c == pytest.approx(math.atan(V * 0.1 / G), rel=1e-12)
    np.testing.assert_allclose(rates, [K_PHI * phi_c, 0.02, 0.0], rtol=1e-12, atol=1e-15)


# --- eq. (9), the log law --------------------------------------------------------------------------


def test_log_law_values() -> None:
    d0, k = 30.0, 5.0
    assert log_law_scalar(d0, d0, k, 8.0) == 0.0  # the threshold: outside
    assert log_law_scalar(math.e * d0, d0, k, 8.0) == 0.0
    assert log_law_scalar(d0 / math.e, d0, k, 8.0) == pytest.approx(-k, rel=1e-12)
    assert log_law_scalar(d0 / math.e**1.5, d0, k, 8.0) == pytest.approx(-1.5 * k, rel=1e-12)
    assert log_law_scalar(d0 / math.e**2, d0, k, 8.0) == -8.0  # -10 clipped at max_abs
    assert log_law_scalar(0.0, d0, k, 8.0) == -8.0  # d = 0: the limit, no log(0)
    assert log_law_scalar(-1.0, d0, k, 8.0) == -8.0
    assert log_law_scalar(math.nan, d0, k, 8.0) == 0.0
    assert log_law_scalar(0.0, d0, 0.0, 8.0) == 0.0
    assert log_law_scalar(d0 / math.e, d0, -k, 8.0) == pytest.approx(k, rel=1e-12)
    np.testing.assert_allclose(
        log_law([0.0, d0 / math.e, d0, 2 * d0], d0, k, 8.0), [-8.0, -k, 0.0, 0.0], rtol=1e-12
    )
    assert log_law(0.0, d0, k) == -math.inf  # no clip by default


def test_repulsion_on_the_throttle_by_the_defaults() -> None:
    # two members on one line north, 30/e m apart; defaults d0 = 30 m, K_th = 5 m/s, clip 8 m/s
    d = 30.0 / math.e
    x = state([[0.0, 0.0, -50.0], [d, 0.0, -50.0]])
    los = los_command(x, [[5000.0, 0.0, -50.0], [5000.0, 0.0, -50.0]], airspeed_m_s=V)
    out = formation_commands(x, los, FormationParams(enable_alignment=False))
    # the member behind (0) slows by 5 ln(e) = 5 m/s, the one ahead speeds up as much
    np.testing.assert_allclose(out.airspeed_m_s, [V - 5.0, V + 5.0], rtol=1e-12)


def test_repulsion_on_the_course_rate_turns_away() -> None:
    # side by side flying north, member 1 d = 20 m east (right) of member 0; K_rep 0.3 rad/s, d0 30 m
    fp = FormationParams(repulsion_channel="yaw_rate", enable_alignment=False)
    x = state([[0.0, 0.0, -50.0], [0.0, 20.0, -50.0]])
    los = los_command(x, [[5000.0, 0.0, -50.0], [5000.0, 20.0, -50.0]], airspeed_m_s=V)
    out = formation_commands(x, los, fp)
    delta = 0.3 * math.log(20.0 / 30.0)  # -0.1216 rad/s
    np.testing.assert_allclose(out.diagnostics["delta_psi_dot_rad_s"], [delta, -delta], rtol=1e-12)
    assert out.diagnostics["delta_psi_dot_rad_s"][0] < 0  # the neighbour on the right: turn left


def test_attraction_and_alignment_by_hand() -> None:
    # 200 m apart (beyond d_max = 150 m): attraction 0.3 (bearing - chi); member 1 to the east
    x = state([[0.0, 0.0, -50.0], [0.0, 200.0, -50.0]])
    los = los_command(x, [[5000.0, 0.0, -50.0], [5000.0, 200.0, -50.0]], airspeed_m_s=V)
    out = formation_commands(x, los, FormationParams(enable_alignment=False))
    np.testing.assert_allclose(
        out.diagnostics["delta_psi_dot_rad_s"], [0.3 * math.pi / 2, -0.3 * math.pi / 2], rtol=1e-12
    )
    # 100 m apart, courses 0 and 0.2 rad: alignment 0.1 (mean of the others - chi), no attraction
    x = state([[0.0, 0.0, -50.0], [0.0, 100.0, -50.0]], psi_rad=np.array([0.0, 0.2]))
    los = los_command(x, [[5000.0, 0.0, -50.0], [5000.0, 100.0, -50.0]], airspeed_m_s=V)
    out = formation_commands(x, los, FormationParams())
    np.testing.assert_allclose(out.diagnostics["delta_psi_dot_rad_s"], [0.02, -0.02], rtol=1e-12)


def test_obstacle_log_law_pins_the_published_defaults() -> None:
    # one member flying north, an obstacle ahead and to the right at d = 250 exp(-0.5) = 151.6 m;
    # the paper's trigger 250 m and k_obs = 1 rad/s: delta = 1.0 ln(d / 250) = -0.5 rad/s (inside the
    # 1 rad/s clip), applied to the left (away from an obstacle on the right)
    d = 250.0 * math.exp(-0.5)
    bearing = math.radians(10.0)
    obstacle = [[d * math.cos(bearing), d * math.sin(bearing), -50.0]]
    x = state([0.0, 0.0, -50.0])
    los = los_command(x, [[5000.0, 0.0, -50.0]], airspeed_m_s=V)
    out = formation_commands(x, los, FormationParams(), obstacles_ned_m=obstacle, obstacle_radius_m=20.0)
    expected = 1.0 * math.log(d / 250.0)
    assert expected == pytest.approx(-0.5, rel=1e-12)
    assert out.diagnostics["delta_obstacle_rad_s"][0] == pytest.approx(expected, rel=1e-12)
    assert out.diagnostics["obstacle_clearance_m"][0] == pytest.approx(d, rel=1e-12)
    assert out.diagnostics["obstacle_margin_m"][0] == pytest.approx(d - 20.0, rel=1e-12)


# --- waypoint switching ----------------------------------------------------------------------------


@pytest.mark.parametrize("rule", ["radius", "radius_or_plane"])
def test_waypoint_accepted_exactly_at_the_acceptance_radius(rule: str) -> None:
    # the segment flown passes the waypoint (100, 0, 0) abeam at exactly 30 m (its midpoint)
    mgr = WaypointManager(
        [[[100.0, 0.0, 0.0], [100.0, 900.0, 0.0]]], acceptance_radius_m=30.0, switching=rule
    )
    mgr.update(0.0, [[0.0, 30.0, 0.0]])
    target = mgr.update(2.0, [[200.0, 30.0, 0.0]])
    assert mgr.index[0] == 1
    assert mgr.miss_distance_m[0, 0] == 30.0
    assert mgr.closest_time_s[0, 0] == 1.0
    assert mgr.reached_time_s[0, 0] == 2.0
    np.testing.assert_array_equal(target[0], [100.0, 900.0, 0.0])


def test_waypoint_not_accepted_just_outside_the_radius() -> None:
    mgr = WaypointManager([[[100.0, 0.0, 0.0]]], acceptance_radius_m=30.0, switching="radius")
    mgr.update(0.0, [[0.0, 30.001, 0.0]])
    mgr.update(2.0, [[200.0, 30.001, 0.0]])
    assert mgr.index[0] == 0
    assert mgr.miss_distance_m[0, 0] == pytest.approx(30.001, rel=1e-12)
    assert math.isnan(mgr.reached_time_s[0, 0])


def test_waypoint_plane_rule_accepts_a_wide_pass() -> None:
    mgr = WaypointManager([[[100.0, 0.0, 0.0]]], acceptance_radius_m=30.0, switching="plane")
    mgr.update(0.0, [[0.0, 0.0, 0.0]])  # the leg starts here: its plane is x = 100
    mgr.update(1.0, [[99.0, 80.0, 0.0]])
    assert mgr.index[0] == 0
    mgr.update(2.0, [[100.0, 80.0, 0.0]])  # on the plane: passed
    assert mgr.index[0] == 1
    # then the target is 500 m (lookahead) ahead on the extended last leg, from the projection
    np.testing.assert_allclose(mgr.update(3.0, [[150.0, 80.0, 0.0]])[0], [650.0, 0.0, 0.0])


# --- invariants (hypothesis) -----------------------------------------------------------------------

finite = dict(allow_nan=False, allow_infinity=False)
angles = st.floats(-math.pi, math.pi, **finite)
coords = st.floats(-3000.0, 3000.0, **finite)


@settings(max_examples=60, deadline=None)
@given(
    pos=st.lists(st.tuples(coords, coords, st.floats(-300.0, 0.0, **finite)), min_size=1, max_size=5),
    wp=st.tuples(coords, coords, st.floats(-300.0, 0.0, **finite)),
    psi=angles,
    phi=st.floats(-1.5, 1.5, **finite),
    theta=st.floats(-0.5, 0.5, **finite),
    vt=st.floats(0.0, 40.0, **finite),
)
def test_commands_stay_within_their_limits(pos, wp, psi, phi, theta, vt) -> None:
    x = state(pos, psi, vt=vt, phi_rad=phi)
    x[:, 7] = theta
    n = x.shape[0]
    fp, lp = FormationParams(), LOSParams()
    los = los_command(x, np.tile(wp, (n, 1)), lp, airspeed_m_s=V)
    assert np.all((los.chi_err_rad > -math.pi) & (los.chi_err_rad <= math.pi))
    assert np.all((los.eps_rad >= 0.0) & (los.eps_rad <= math.pi))
    assert np.all(np.abs(los.phi_cmd_rad) <= BANK + 1e-15)
    out = formation_commands(x, los, fp, lp, obstacles_ned_m=[[0.0, 0.0, -100.0]], obstacle_radius_m=30.0)
    assert np.all(np.abs(out.rates_rad_s) <= np.array([1.0, 0.6, 0.6]) + 1e-15)
    assert np.all((out.airspeed_m_s >= 18.0) & (out.airspeed_m_s <= 32.0))
    assert np.all(np.abs(out.diagnostics["delta_obstacle_rad_s"]) <= 1.0 + 1e-15)


@settings(max_examples=60, deadline=None)
@given(
    heading=angles,
    d=st.floats(0.5, 29.5, **finite),
    bearing=st.floats(0.05, math.pi - 0.05, **finite),
    channel=st.sampled_from(["throttle", "yaw_rate"]),
)
def test_repulsion_between_two_members_is_equal_and_opposite(heading, d, bearing, channel) -> None:
    # parallel flight, the second member at distance d and a relative bearing off the common axis
    rel = d * np.array([math.cos(heading + bearing), math.sin(heading + bearing), 0.0])
    x = state([[0.0, 0.0, -50.0], [rel[0], rel[1], -50.0]], heading)
    # a wide airspeed envelope: the clip of the reference does not cut the law's 8 m/s
    fp = FormationParams(
        repulsion_channel=channel, enable_alignment=False, airspeed_min_m_s=10.0, airspeed_max_m_s=40.0
    )
    los = los_command(
        x, x[:, :3] + 1e4 * np.array([math.cos(heading), math.sin(heading), 0.0]), airspeed_m_s=V
    )
    out = formation_commands(x, los, fp)
    if channel == "throttle":
        delta = out.diagnostics["delta_airspeed_m_s"]
        size = min(5.0 * abs(math.log(d / 30.0)), 8.0)
    else:
        delta = out.diagnostics["delta_psi_dot_rad_s"]
        size = min(0.3 * abs(math.log(d / 30.0)), 0.5)
    assert delta[0] == pytest.approx(-delta[1], rel=1e-9, abs=1e-12)
    assert abs(delta[0]) == pytest.approx(size, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(a=st.floats(-1e4, 1e4, **finite))
def test_wrap_pi_lands_in_the_half_open_interval(a) -> None:
    w = wrap_pi(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(v=st.tuples(coords, coords, coords), r=st.tuples(coords, coords, coords))
def test_side_toward_is_antisymmetric(v, r) -> None:
    v, r = np.array(v), np.array(r)
    cz = v[0] * r[1] - v[1] * r[0]
    if abs(cz) > 1e-6 * np.hypot(*v[:2]) * np.hypot(*r[:2]) + 1e-9:
        assert side_toward(v, r) == (1.0 if cz > 0 else -1.0)
        assert side_toward(v, -r) == -side_toward(v, r)


def test_clear_course_edges_by_hand() -> None:
    # one cone of half-angle 0.3 rad dead ahead: the nearer edge is +0.3 (a tie turns right)
    assert clear_course(0.0, [0.0], [0.3]) == (pytest.approx(0.3), True)
    assert clear_course(-0.1, [0.0], [0.3]) == (pytest.approx(-0.3), True)
    assert clear_course(0.5, [0.0], [0.3]) == (0.5, False)


def test_log_law_of_a_ratio_that_underflows_is_the_limit_not_an_error():
    # 5e-324 / 100 underflows to 0: ln(0) must be the guarded limit (-max_abs), compiled or not
    from uav_jsbsim.guidance.swarm import log_law_scalar

    assert log_law_scalar(5e-324, 100.0, 2.0, 7.0) == -7.0
    assert log_law_scalar(5e-324, 100.0, -2.0, 7.0) == 7.0
