"""LOS guidance (paper eqs. 4-8), altitude hold and waypoint manager."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.los import (
    AltitudeHold,
    LOSParams,
    coordinated_rates,
    los_angle_axis,
    los_command,
)
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.model.atmosphere import G0_M_S2
from uav_jsbsim.state import dcm_body_to_ned, velocity_ned_m_s

WIDE = (10.0, 10.0, 10.0)  # rate limits that never bind, to check the raw law


def make_x(pos, psi=0.0, *, vt=25.0, phi=0.0, theta=0.0) -> np.ndarray:
    """States with alpha = beta = 0 (velocity along the body x axis)."""
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = vt
    x[:, 6], x[:, 7], x[:, 8] = phi, theta, psi
    return x


def kinematic_step(x: np.ndarray, rates: np.ndarray, dt: float) -> np.ndarray:
    """Perfect rate tracking: Euler kinematics, velocity along the body x axis, constant speed."""
    x = x.copy()
    p, q, r = rates.T
    phi, th = x[:, 6], x[:, 7]
    x[:, 6] += (p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th)) * dt
    x[:, 7] += (q * np.cos(phi) - r * np.sin(phi)) * dt
    x[:, 8] += (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th) * dt
    x[:, :3] += velocity_ned_m_s(x) * dt
    return x


@pytest.fixture(params=[True, False], ids=["coordinated", "pure"])
def los_params(request) -> LOSParams:
    return LOSParams(coordinated=request.param)


def test_wrap_pi_half_open_interval() -> None:
    assert wrap_pi(np.pi) == pytest.approx(np.pi)
    assert wrap_pi(-np.pi) == pytest.approx(np.pi)
    assert wrap_pi(3 * np.pi / 2) == pytest.approx(-np.pi / 2)


def test_geometry_matches_paper_below_90_deg() -> None:
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(50, 3)) * 100
    v = rng.normal(size=(50, 3)) * 20
    wp = pos + v * rng.uniform(1, 5, size=(50, 1)) + rng.normal(size=(50, 3)) * 30
    los = pos - wp  # eq. (4)
    geometry = np.array([los_angle_axis(*row, *vel) for row, vel in zip(los, v, strict=True)])
    eps, n = geometry[:, 0], geometry[:, 1:]
    cross = np.cross(los, v)
    scale = np.linalg.norm(v, axis=1) * np.linalg.norm(los, axis=1)
    acute = np.einsum("ni,ni->n", wp - pos, v) > 0
    assert acute.sum() > 30
    # eq. (6) and eq. (7) (the paper's n has magnitude sin(eps); here it is unit)
    np.testing.assert_allclose(eps[acute], np.arcsin(np.linalg.norm(cross, axis=1) / scale)[acute])
    np.testing.assert_allclose(n * np.sin(eps)[:, None], cross / scale[:, None], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)


def test_waypoint_east_turns_right(los_params: LOSParams) -> None:
    cmd = los_command(make_x([0, 0, -50]), [[100, 400, -50]], los_params)
    p, q, r = cmd.rates_rad_s[0]
    assert cmd.n_ned[0, 2] == pytest.approx(1.0)  # rotation about NED down = right turn
    if los_params.coordinated:
        assert cmd.phi_cmd_rad[0] > 0 and p > 0  # bank right
        assert cmd.psi_dot_cmd_rad_s[0] > 0
    else:
        assert r == pytest.approx(
            min(los_params.k_n_1_s * math.atan2(400, 100), los_params.rate_limit_rad_s[2])
        )
        assert p == pytest.approx(0.0) and q == pytest.approx(0.0)


def test_waypoint_west_turns_left(los_params: LOSParams) -> None:
    cmd = los_command(make_x([0, 0, -50]), [[100, -400, -50]], los_params)
    if los_params.coordinated:
        assert cmd.phi_cmd_rad[0] < 0 and cmd.rates_rad_s[0, 0] < 0
    else:
        assert cmd.rates_rad_s[0, 2] < 0


@pytest.mark.parametrize("dz, sign", [(-40.0, 1.0), (40.0, -1.0)], ids=["above", "below"])
def test_waypoint_above_pitches_up(los_params: LOSParams, dz: float, sign: float) -> None:
    # negative z is up: a waypoint at z = -90 is above a UAV at z = -50
    cmd = los_command(make_x([0, 0, -50]), [[400, 0, -50 + dz]], los_params)
    p, q, r = cmd.rates_rad_s[0]
    assert sign * q > 0
    assert p == pytest.approx(0.0, abs=1e-12) and r == pytest.approx(0.0, abs=1e-12)
    assert sign * cmd.gamma_cmd_rad[0] > 0


def test_waypoint_straight_ahead_gives_zero(los_params: LOSParams) -> None:
    cmd = los_command(
        make_x([0, 0, -50], psi=0.3), [[400 * math.cos(0.3), 400 * math.sin(0.3), -50]], los_params
    )
    np.testing.assert_allclose(cmd.rates_rad_s, 0.0, atol=1e-12)
    assert cmd.eps_rad[0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(cmd.n_ned, 0.0)


def test_waypoint_behind_gives_full_turn() -> None:
    x = make_x([0, 0, -50])
    pure = LOSParams(coordinated=False, rate_limit_rad_s=WIDE)
    cmd = los_command(x, [[-300, 0, -50]], pure)
    assert cmd.eps_rad[0] == pytest.approx(math.pi)  # arcsin would give 0 here
    np.testing.assert_allclose(cmd.rates_rad_s[0], [0, 0, pure.k_n_1_s * math.pi], atol=1e-12)
    coord = LOSParams()
    cmd = los_command(x, [[-300, 0, -50]], coord)
    assert cmd.phi_cmd_rad[0] == pytest.approx(coord.max_bank_rad)  # right, at the bank limit
    # slightly to the left behind: full-strength turn to the left
    cmd = los_command(x, [[-300, -1, -50]], coord)
    assert cmd.phi_cmd_rad[0] == pytest.approx(-coord.max_bank_rad)


def test_behind_and_above_turns_rather_than_loops() -> None:
    # eq. (8) literally asks for a pure pitch-up loop here; the coordinated mode turns
    cmd = los_command(make_x([0, 0, -50]), [[-300, 0, -60]], LOSParams())
    assert abs(cmd.phi_cmd_rad[0]) == pytest.approx(LOSParams().max_bank_rad)


def test_pure_form_is_ned_rotation_in_body_axes() -> None:
    rng = np.random.default_rng(3)
    x = make_x(rng.normal(size=(20, 3)) * 50, rng.uniform(-3, 3, 20), phi=rng.uniform(-0.5, 0.5, 20))
    x[:, 7] = rng.uniform(-0.3, 0.3, 20)
    wp = rng.normal(size=(20, 3)) * 400
    p = LOSParams(coordinated=False, rate_limit_rad_s=WIDE)
    cmd = los_command(x, wp, p)
    r_b2n = dcm_body_to_ned(x[:, 6], x[:, 7], x[:, 8])
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", r_b2n, cmd.rates_rad_s), cmd.omega_ned_rad_s, atol=1e-12
    )
    np.testing.assert_allclose(cmd.omega_ned_rad_s, p.k_n_1_s * cmd.eps_rad[:, None] * cmd.n_ned)


def test_rate_limits_apply() -> None:
    p = LOSParams(coordinated=False, rate_limit_rad_s=(0.1, 0.2, 0.3))
    cmd = los_command(make_x([0, 0, -50]), [[0, 400, -50]], p)
    assert cmd.rates_rad_s[0, 2] == pytest.approx(0.3)


def test_coordinated_turn_rates_at_steady_bank() -> None:
    p = LOSParams()
    phi = math.radians(20)
    x = make_x([0, 0, -50], phi=phi, vt=25.0)
    psi_dot = G0_M_S2 * math.tan(phi) / 25.0  # the turn this bank produces
    *rates, phi_c = coordinated_rates(x[0, 3], phi, 0.0, 0.0, psi_dot, 0.0, p.gains)  # level: gamma = 0
    assert phi_c == pytest.approx(phi)
    np.testing.assert_allclose(rates, [0.0, psi_dot * math.sin(phi), psi_dot * math.cos(phi)], atol=1e-12)


def test_bank_command_clipped_and_roll_loop() -> None:
    p = LOSParams()
    p_c, _, _, phi_c = coordinated_rates(25.0, 0.0, 0.0, 0.0, 5.0, 0.0, p.gains)  # wings level, level flight
    assert phi_c == pytest.approx(p.max_bank_rad)
    assert p_c == pytest.approx(min(p.k_phi_1_s * p.max_bank_rad, p.rate_limit_rad_s[0]))


def test_climb_angle_limit() -> None:
    p = LOSParams()
    cmd = los_command(make_x([0, 0, -50]), [[300, 0, -350]], p)
    assert cmd.gamma_cmd_rad[0] == pytest.approx(p.max_climb_rad)
    # already at the limit: no further pitch up
    x = make_x([0, 0, -50], theta=p.max_climb_rad)
    cmd = los_command(x, [[300, 0, -350]], p)
    assert cmd.gamma_dot_cmd_rad_s[0] == pytest.approx(0.0, abs=1e-12)


def test_non_finite_target_means_no_command() -> None:
    x = make_x([[0, 0, -50], [0, 0, -50]], phi=0.2)
    wp = np.array([[np.nan, np.nan, np.nan], [0, 400, -50]])
    pure = los_command(x, wp, LOSParams(coordinated=False))
    np.testing.assert_allclose(pure.rates_rad_s[0], 0.0)
    coord = los_command(x, wp, LOSParams())
    assert coord.phi_cmd_rad[0] == 0.0 and coord.rates_rad_s[0, 0] < 0  # rolls wings level
    assert not coord.valid[0] and coord.valid[1]


def test_airspeed_reference_output() -> None:
    x = make_x([[0, 0, 0], [10, 0, 0]])
    assert np.all(los_command(x, [[100, 0, 0]] * 2).airspeed_m_s == 25.0)
    np.testing.assert_allclose(
        los_command(x, [[100, 0, 0]] * 2, airspeed_m_s=[20, 22]).airspeed_m_s, [20, 22]
    )


@pytest.mark.parametrize("coordinated", [True, False], ids=["coordinated", "pure"])
@pytest.mark.parametrize("psi0", [0.0, 2.0, math.pi])
def test_closed_loop_reaches_waypoints(coordinated: bool, psi0: float) -> None:
    """Rigid-body kinematics with perfect rate tracking flies the paper's first mission."""
    p = LOSParams(coordinated=coordinated)
    wpm = WaypointManager([[(500, 50, -50), (750, 60, -80)]], switching="radius")
    x = make_x([100, 0, 0], psi=psi0)
    dt = 0.05
    for k in range(int(120 / dt)):
        wp = wpm.update(k * dt, x[:, :3])
        if wpm.finished.all():
            break
        x = kinematic_step(x, los_command(x, wp, p).rates_rad_s, dt)
    assert wpm.finished.all()
    assert np.all(wpm.miss_distance_m <= wpm.acceptance_radius_m)


def test_unicycle_with_commanded_turn_rate_reaches_waypoint() -> None:
    """2D unicycle (chi_dot = commanded course rate) from a heading away from the waypoint."""
    p = LOSParams()
    pos = np.array([0.0, 0.0, -50.0])
    chi, v, dt = math.pi, 25.0, 0.05
    wp = np.array([[600.0, 200.0, -50.0]])
    d_min = np.inf
    for _ in range(int(100 / dt)):
        x = make_x(pos, psi=chi, vt=v)
        psi_dot = los_command(x, wp, p).psi_dot_cmd_rad_s[0]
        assert abs(psi_dot) <= G0_M_S2 * math.tan(p.max_bank_rad) / v + 1e-12
        chi += psi_dot * dt
        pos = pos + v * dt * np.array([math.cos(chi), math.sin(chi), 0.0])
        d_min = min(d_min, np.linalg.norm(pos - wp[0]))
    assert d_min < 5.0


def test_altitude_hold_closed_loop() -> None:
    p = LOSParams(altitude_hold=True)
    hold = AltitudeHold(1, p)
    x = make_x([0, 0, -20])
    dt = 0.05
    for _ in range(int(120 / dt)):
        gamma_c = hold.step(dt, x[:, 2], -80.0)
        cmd = los_command(x, [[x[0, 0] + 1000, 0, -80]], p, gamma_cmd_rad=gamma_c)
        x = kinematic_step(x, cmd.rates_rad_s, dt)
    assert x[0, 2] == pytest.approx(-80.0, abs=0.5)
    hold.reset()
    assert hold.integral_m_s[0] == 0.0


def test_altitude_hold_sign_and_antiwindup() -> None:
    p = LOSParams(altitude_hold=True)
    hold = AltitudeHold(2, p)
    # member 0 is 10 m too low (z larger than z_ref), member 1 1000 m too high
    gamma = hold.step(0.1, np.array([-40.0, -1050.0]), np.array([-50.0, -50.0]))
    assert gamma[0] == pytest.approx(p.kp_alt_rad_m * 10 + p.ki_alt_rad_m_s * 1.0)
    assert gamma[1] == pytest.approx(-p.max_climb_rad)
    assert hold.integral_m_s[1] == 0.0  # saturated: not integrated


def test_params_validation() -> None:
    with pytest.raises(UserError, match="k_n_1_s"):
        LOSParams(k_n_1_s=-1.0)
    with pytest.raises(UserError, match="max_bank_rad"):
        LOSParams(max_bank_rad=35.0)  # degrees by mistake
    with pytest.raises(UserError, match="switching"):
        WaypointManager([[(0, 0, 0)]], switching="sphere")


class TestWaypointManager:
    def test_radius_switching_records_times_and_miss(self) -> None:
        wpm = WaypointManager([[(100, 0, 0), (200, 0, 0)]], switching="radius", acceptance_radius_m=30)
        # straight line at 10 m/s, 5 m east of the waypoints, updates every second
        for t in range(0, 30):
            target = wpm.update(float(t), [[10.0 * t, 5.0, 0.0]])
            if t < 8:
                np.testing.assert_allclose(target[0], (100, 0, 0))
        # first waypoint: |(80,5)-(100,0)| = 20.6 <= 30 at t = 8 s
        assert wpm.reached_time_s[0, 0] == 8.0
        assert wpm.miss_distance_m[0, 0] == pytest.approx(math.hypot(20, 5))
        assert wpm.reached_time_s[0, 1] == 18.0
        assert wpm.finished[0]

    def test_fast_pass_between_updates_counts(self) -> None:
        wpm = WaypointManager([[(100, 0, 0)]], switching="radius", acceptance_radius_m=10)
        wpm.update(0.0, [[0.0, 3.0, 0.0]])
        wpm.update(1.0, [[200.0, 3.0, 0.0]])  # jumps over the sphere between ticks
        assert wpm.finished[0]
        assert wpm.miss_distance_m[0, 0] == pytest.approx(3.0)
        assert wpm.closest_time_s[0, 0] == pytest.approx(0.5)

    def test_plane_switching_and_extended_last_leg(self) -> None:
        wpm = WaypointManager([[(0, 0, 0), (100, 0, 0)]], switching="plane", lookahead_m=500)
        wpm.update(0.0, [[-100.0, 0.0, 0.0]])  # leg start: the leg of wp 0 points north
        wpm.update(1.0, [[-50.0, 80.0, 0.0]])
        wpm.update(2.0, [[1.0, 80.0, 0.0]])  # passed the plane of wp 0, 80 m from it
        assert wpm.index[0] == 1
        assert wpm.miss_distance_m[0, 0] == pytest.approx(80.0)
        target = wpm.update(3.0, [[101.0, 60.0, 0.0]])
        assert wpm.finished[0]
        # keeps flying along the last leg (north), on its extension
        np.testing.assert_allclose(target[0], (101 + 500, 0, 0))

    def test_default_rule_accepts_radius_or_plane(self) -> None:
        wpm = WaypointManager([[(100, 0, 0)], [(100, 0, 0)]])
        wpm.update(0.0, [[0.0, 0.0, 0.0], [0.0, 100.0, 0.0]])
        # member 0 inside the 30 m sphere before the plane; member 1 across the plane, 224 m away
        wpm.update(1.0, [[75.0, 0.0, 0.0], [300.0, 100.0, 0.0]])
        assert wpm.finished.all()

    def test_members_with_different_counts(self) -> None:
        wpm = WaypointManager([[(100, 0, 0), (200, 0, 0), (300, 0, 0)], [(0, 100, 0)], []])
        assert wpm.waypoints_ned_m.shape == (3, 3, 3)
        np.testing.assert_array_equal(wpm.counts, [3, 1, 0])
        target = wpm.update(0.0, np.zeros((3, 3)))
        np.testing.assert_allclose(target[:2], [(100, 0, 0), (0, 100, 0)])
        assert np.all(np.isnan(target[2])) and wpm.finished[2]
        summary = wpm.summary()
        json.dumps(summary, allow_nan=False)
        assert [len(v) for v in summary["miss_distance_m"]] == [3, 1, 0]

    def test_reset(self) -> None:
        wpm = WaypointManager([[(10, 0, 0)]])
        wpm.update(0.0, [[0.0, 0.0, 0.0]])
        wpm.update(1.0, [[20.0, 0.0, 0.0]])
        assert wpm.finished[0]
        wpm.reset()
        assert not wpm.finished[0] and np.isnan(wpm.reached_time_s[0, 0])


def test_lazy_diagnostics_is_a_read_only_dict_built_once():
    from uav_jsbsim.guidance.pipeline import LazyDiagnostics

    calls = []

    def build():
        calls.append(1)
        return {"a": np.array([1.0, 2.0]), "b": np.array([3, 4])}

    d = LazyDiagnostics(build)
    assert not calls  # nothing built until read
    assert d.get("missing", np.nan) is np.nan and d.get("missing") is None
    assert sorted(d) == ["a", "b"] and len(d) == 2 and "a" in d
    np.testing.assert_array_equal(d["b"], [3, 4])
    assert {**d}.keys() == {"a", "b"}
    with pytest.raises(KeyError):
        d["c"]
    assert len(calls) == 1  # built once
    assert d == {"a": d["a"], "b": d["b"]}
    import copy
    import pickle

    for twin in (pickle.loads(pickle.dumps(d)), copy.deepcopy(d)):
        assert type(twin) is dict and twin.keys() == d.keys()
        np.testing.assert_array_equal(twin["a"], d["a"])


def test_guidance_step_diagnostics_hold_the_values_of_their_tick():
    """Read after later steps, the lazily built log values are still those of the tick that made them."""
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.sim.references import GuidanceLaws

    laws = GuidanceLaws(load_mission("formation_obstacle.toml"))
    x = np.zeros((2, 12))
    x[:, 3] = 25.0
    x[:, 0:3] = [[50.0, 50.0, -50.0], [50.0, 100.0, -50.0]]
    g = laws.guidance
    first = g.step(0.0, x)
    wp_before = np.array(g.waypoints.index)
    x2 = x.copy()
    x2[:, 0:3] = [[1050.0, 1050.0, -50.0], [1050.0, 1100.0, -50.0]]  # on the first waypoints: switch
    second = g.step(1.0, x2)
    assert not np.array_equal(np.array(g.waypoints.index), wp_before)
    np.testing.assert_array_equal(first.diagnostics["wp_index"], wp_before)  # read only now
    assert not np.array_equal(first.diagnostics["target_x_m"], second.diagnostics["target_x_m"])
