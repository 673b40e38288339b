"""Formation, swarm and obstacle laws (paper eq. 9) and their lockstep purity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.los import LOSParams, los_command
from uav_jsbsim.guidance.pipeline import (
    LAW_OBSTACLE,
    LAW_REPULSION,
    FormationGuidance,
    FormationParams,
    formation_commands,
)
from uav_jsbsim.guidance.slots import slot_positions_ned_m
from uav_jsbsim.guidance.swarm import log_law
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.state import velocity_ned_m_s

QUIET = dict(enable_repulsion=False, enable_attraction=False, enable_alignment=False, enable_obstacles=False)


def make_x(pos, psi=0.0, *, vt=25.0, phi=0.0) -> np.ndarray:
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = vt
    x[:, 6] = phi
    x[:, 8] = psi
    return x


def kinematic_step(x: np.ndarray, rates: np.ndarray, v_ref: np.ndarray, dt: float) -> np.ndarray:
    """Perfect rate tracking (Euler kinematics) and a 2 s first-order airspeed response."""
    x = x.copy()
    p, q, r = rates.T
    phi, th = x[:, 6], x[:, 7]
    x[:, 6] += (p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th)) * dt
    x[:, 7] += (q * np.cos(phi) - r * np.sin(phi)) * dt
    x[:, 8] += (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th) * dt
    x[:, 3] += (v_ref - x[:, 3]) / 2.0 * dt
    x[:, :3] += velocity_ned_m_s(x) * dt
    return x


def commands(x, wp, fp, lp=None, **geometry):
    lp = lp or LOSParams()
    los = los_command(x, wp, lp, airspeed_m_s=25.0)  # the members' mission airspeed
    return los, formation_commands(x, los, fp, lp, **geometry)


# --- eq. (9) ---------------------------------------------------------------


def test_log_law_values_by_hand() -> None:
    d = np.array([50.0, 100.0 / math.e, 90.0, 100.0, 200.0])
    # K ln(d/d0) with K = 2, d0 = 100: 2 ln 0.5 = -1.3862944, 2 ln(1/e) = -2, 2 ln 0.9 = -0.2107210
    np.testing.assert_allclose(log_law(d, 100.0, 2.0), [-1.3862943611, -2.0, -0.2107210313, 0.0, 0.0])


def test_log_law_grows_toward_zero_and_is_clipped() -> None:
    d = np.linspace(99.0, 0.0, 200)
    out = log_law(d, 100.0, 1.0, max_abs=5.0)
    assert np.all(out <= 0) and np.all(np.diff(out) <= 0)  # magnitude grows as d -> 0
    assert out[-1] == -5.0 and np.isfinite(out).all()
    assert log_law(np.nan, 100.0, 1.0) == 0.0


# --- obstacles -----------------------------------------------------------


@pytest.mark.parametrize("coordinated", [True, False], ids=["coordinated", "pure"])
@pytest.mark.parametrize(
    "east, turn", [(20.0, -1.0), (-20.0, 1.0), (0.0, 1.0)], ids=["right", "left", "ahead"]
)
def test_obstacle_turns_away(coordinated: bool, east: float, turn: float) -> None:
    """Flying north; obstacle 150 m ahead, slightly right/left/dead ahead -> left/right/right."""
    lp = LOSParams(coordinated=coordinated)
    fp = FormationParams()
    x = make_x([0, 0, -50])
    obstacle = [[150.0, east, -50.0]]
    los, out = commands(x, [[1000, 0, -50]], fp, lp, obstacles_ned_m=obstacle, obstacle_radius_m=40)
    d = math.hypot(150, east)
    assert out.diagnostics["obstacle_clearance_m"][0] == pytest.approx(d)
    assert out.diagnostics["obstacle_margin_m"][0] == pytest.approx(d - 40)
    assert out.diagnostics["active_laws"][0] & LAW_OBSTACLE
    expected = turn * fp.k_obs_rad_s * abs(math.log(d / fp.obstacle_trigger_m))
    assert out.diagnostics["delta_obstacle_rad_s"][0] == pytest.approx(expected)
    if coordinated:
        assert turn * out.diagnostics["phi_cmd_rad"][0] > 0 and turn * out.rates_rad_s[0, 0] > 0
    else:
        assert out.rates_rad_s[0, 2] == pytest.approx(los.rates_rad_s[0, 2] + expected)


def test_obstacle_outside_trigger_changes_nothing() -> None:
    x = make_x([0, 0, -50])
    los, out = commands(x, [[1000, 30, -50]], FormationParams(), obstacles_ned_m=[[400, 10, -50]])
    np.testing.assert_allclose(out.rates_rad_s, los.rates_rad_s)
    assert out.diagnostics["active_laws"][0] == 0


def test_paper_obstacle_mission_closed_loop() -> None:
    """The paper's two-UAV mission: both clear the obstacle and reach the last waypoints."""
    wps = [
        [(1050, 1050, -50), (3050, 3050, -50), (4050, 4050, -50)],
        [(1050, 1100, -50), (3050, 3100, -50), (4050, 4100, -50)],
    ]
    guid = FormationGuidance(
        WaypointManager(wps),
        LOSParams(),
        FormationParams(leader_index=0),
        slots_m=[(0, 0, 0), (0, 50, 0)],
        obstacles_ned_m=[(2050, 2050, -50)],
        obstacle_radius_m=50.0,
    )
    x = make_x([(50, 50, -50), (50, 100, -50)], psi=math.pi / 4)
    dt, clearance, separation = 0.2, np.inf, np.inf
    for k in range(int(260 / dt)):
        out = guid.step(k * dt, x)
        clearance = min(clearance, out.diagnostics["obstacle_clearance_m"].min())
        separation = min(separation, out.diagnostics["nn_distance_m"].min())
        x = kinematic_step(x, out.rates_rad_s, out.airspeed_m_s, dt)
    assert guid.waypoints.finished.all()
    assert 60.0 < clearance < 250.0  # the law fired and kept a margin over the 50 m safety radius
    assert separation > 30.0


# --- swarm rules --------------------------------------------------------


def test_repulsion_on_throttle_slows_the_follower_down() -> None:
    fp = FormationParams(**{**QUIET, "enable_repulsion": True})
    x = make_x([[0, 0, -50], [20, 0, -50]])  # member 1 is 20 m ahead of member 0
    _, out = commands(x, [[1000, 0, -50]] * 2, fp)
    dv = fp.k_th_m_s * math.log(20 / fp.d0_m)
    np.testing.assert_allclose(out.airspeed_m_s, [25 + dv, 25 - dv])
    assert np.all(out.diagnostics["active_laws"] == LAW_REPULSION)
    np.testing.assert_array_equal(out.diagnostics["nn_index"], [1, 0])


def test_repulsion_abeam_tie_rule() -> None:
    fp = FormationParams(**{**QUIET, "enable_repulsion": True})
    x = make_x([[0, 0, -50], [0, 15, -50]])
    _, out = commands(x, [[1000, 0, -50], [1000, 15, -50]], fp)
    assert out.airspeed_m_s[0] > 25 > out.airspeed_m_s[1]  # lower index counts as in front


def test_repulsion_on_yaw_rate_head_on_both_turn_right() -> None:
    fp = FormationParams(**{**QUIET, "enable_repulsion": True}, repulsion_channel="yaw_rate")
    x = make_x([[0, 0, -50], [20, 0, -50]], psi=np.array([0.0, math.pi]))
    _, out = commands(x, [[1000, 0, -50], [-1000, 0, -50]], fp)
    expected = -fp.k_rep_rad_s * math.log(20 / fp.d0_m)
    np.testing.assert_allclose(out.diagnostics["delta_psi_dot_rad_s"], [expected, expected])
    assert np.all(out.diagnostics["phi_cmd_rad"] > 0)


def test_attraction_toward_nearest_when_too_far() -> None:
    fp = FormationParams(**{**QUIET, "enable_attraction": True})
    x = make_x([[0, 0, -50], [0, 400, -50]])  # 400 m > d_max, member 1 east of member 0
    _, out = commands(x, [[1000, 0, -50], [1000, 400, -50]], fp)
    np.testing.assert_allclose(
        out.diagnostics["delta_psi_dot_rad_s"], [0.3 * math.pi / 2, -0.3 * math.pi / 2]
    )
    # the leader is exempt
    fp = FormationParams(**{**QUIET, "enable_attraction": True}, leader_index=0)
    _, out = commands(x, [[1000, 0, -50], [1000, 400, -50]], fp)
    assert out.diagnostics["delta_psi_dot_rad_s"][0] == 0.0 and not out.diagnostics["law_attraction"][0]


def test_alignment_toward_mean_heading() -> None:
    fp = FormationParams(**{**QUIET, "enable_alignment": True})
    x = make_x([[0, 0, -50], [0, 60, -50], [0, 120, -50]], psi=np.array([0.0, 0.0, math.pi / 2]))
    _, out = commands(x, [[1000, 0, -50], [1000, 60, -50], [60, 1120, -50]], fp)
    # member 0's neighbours within 150 m: member 1 (course 0) and member 2 (pi/2): mean pi/4
    assert out.diagnostics["delta_psi_dot_rad_s"][0] == pytest.approx(fp.k_align_1_s * math.pi / 4)
    assert out.diagnostics["delta_psi_dot_rad_s"][2] == pytest.approx(fp.k_align_1_s * (0.0 - math.pi / 2))


# --- leader / follower -------------------------------------------------


def test_slot_positions_ned_and_heading_frames() -> None:
    slots = np.array([[0, 0, 0], [-50, 30, -5]])
    np.testing.assert_allclose(slot_positions_ned_m([100, 200, -50], 0.7, slots, "ned")[1], [50, 230, -55])
    # leader flying east: forward = east, right = south
    np.testing.assert_allclose(
        slot_positions_ned_m([100, 200, -50], math.pi / 2, slots, "heading")[1], [100 - 30, 200 - 50, -55]
    )
    assert slot_positions_ned_m(np.zeros((7, 3)), np.zeros(7), slots, "heading").shape == (7, 2, 3)


def test_slot_keeping_corrections() -> None:
    fp = FormationParams(**QUIET, leader_index=0)
    lp = LOSParams()
    # follower 10 m behind and 20 m left of its slot (50 m east of the leader), leader at 24 m/s
    x = make_x([[0, 0, -50], [-10, 30, -50]])
    x[0, 3] = 24.0
    _, out = commands(x, [[1000, 0, -50], [1000, 50, -50]], fp, lp, slots_m=[[0, 0, 0], [0, 50, 0]])
    d = out.diagnostics
    assert d["slot_err_along_m"][1] == pytest.approx(10.0) and d["slot_err_cross_m"][1] == pytest.approx(20.0)
    assert out.airspeed_m_s[1] == pytest.approx(24.0 + fp.k_along_1_s * 10.0)
    assert out.airspeed_m_s[0] == pytest.approx(25.0)  # the leader keeps the mission airspeed
    assert d["delta_psi_dot_rad_s"][1] == pytest.approx(fp.k_cross_rad_s_m * 20.0)
    assert np.isnan(d["slot_err_m"][0]) and d["law_slot"].tolist() == [False, True]


def test_follower_targets_lead_the_slot() -> None:
    fp = FormationParams(leader_index=0, slot_frame="heading", follower_correction="waypoint")
    x = make_x([[0, 0, -50], [0, 0, -50]], psi=math.pi / 2)
    slots = np.array([[0, 0, 0], [-40, 40, 0]], dtype=float)
    guid = FormationGuidance(WaypointManager([[(4000, 0, -50)], []]), LOSParams(), fp, slots_m=slots)
    t = guid.step(0.0, x).target_ned_m
    np.testing.assert_allclose(t[0], [4000, 0, -50])  # the leader flies its waypoint
    np.testing.assert_allclose(t[1], [-40, -40 + fp.slot_lookahead_m, -50])


def test_waypoint_mode_follower_converges_to_heading_slot() -> None:
    fp = FormationParams(leader_index=0, slot_frame="heading", follower_correction="waypoint")
    guid = FormationGuidance(
        WaypointManager([[(4000, 0, -50)], []]), LOSParams(), fp, slots_m=[[0, 0, 0], [-40, 40, 0]]
    )
    x = make_x([[0, 0, -50], [-150, 120, -60]])
    dt = 0.1
    for k in range(int(150 / dt)):
        out = guid.step(k * dt, x)
        x = kinematic_step(x, out.rates_rad_s, out.airspeed_m_s, dt)
    assert out.diagnostics["slot_err_m"][1] < 2.0


# --- purity / lockstep ------------------------------------------------


def _scene():
    rng = np.random.default_rng(7)
    pos = np.array([[0, 0, -50], [20, 10, -50], [40, -25, -55], [3000, 3000, -50]], dtype=float)
    x = make_x(pos, psi=rng.uniform(-0.3, 0.3, 4))
    wp = pos + np.array([1000.0, 0, 0])
    geometry = dict(
        slots_m=np.array([[0, 0, 0], [0, 30, 0], [0, -30, 0], [np.nan] * 3]),
        obstacles_ned_m=[[150, 0, -50]],
        obstacle_radius_m=30.0,
    )
    return x, wp, FormationParams(leader_index=0), geometry


def test_formation_commands_are_pure() -> None:
    x, wp, fp, geometry = _scene()
    x0 = x.copy()
    _, a = commands(x, wp, fp, **geometry)
    _, b = commands(x, wp, fp, **geometry)
    np.testing.assert_array_equal(a.rates_rad_s, b.rates_rad_s)
    np.testing.assert_array_equal(a.airspeed_m_s, b.airspeed_m_s)
    np.testing.assert_array_equal(x, x0)  # inputs untouched


def test_lockstep_dependencies() -> None:
    """A member's command depends on another member only through the laws that couple them."""
    x, wp, fp, geometry = _scene()
    _, ref = commands(x, wp, fp, **geometry)
    # member 3 is kilometres away from everyone: moving it changes only member 3
    x3 = x.copy()
    x3[3, :3] += [50.0, -80.0, 10.0]
    x3[3, 8] += 0.5
    _, out = commands(x3, wp, fp, **geometry)
    np.testing.assert_array_equal(out.rates_rad_s[:3], ref.rates_rad_s[:3])
    np.testing.assert_array_equal(out.airspeed_m_s[:3], ref.airspeed_m_s[:3])
    assert not np.allclose(out.rates_rad_s[3], ref.rates_rad_s[3])
    # the leader's airspeed feeds its followers' airspeed references (slot keeping), not its own
    xl = x.copy()
    xl[0, 3] = 27.0
    _, out = commands(xl, wp, fp, **geometry)
    assert out.airspeed_m_s[0] == ref.airspeed_m_s[0]
    np.testing.assert_allclose(out.airspeed_m_s[1:3], ref.airspeed_m_s[1:3] + 2.0)


def test_permutation_equivariance_without_leader() -> None:
    x, wp, _, geometry = _scene()
    geometry.pop("slots_m")
    fp = FormationParams()
    _, ref = commands(x, wp, fp, **geometry)
    perm = np.array([2, 0, 3, 1])
    _, out = commands(x[perm], wp[perm], fp, **geometry)
    np.testing.assert_allclose(out.rates_rad_s, ref.rates_rad_s[perm], atol=1e-15)
    np.testing.assert_allclose(out.airspeed_m_s, ref.airspeed_m_s[perm])


def test_guidance_state_is_explicit_and_resettable() -> None:
    x, wp, fp, geometry = _scene()
    guid = FormationGuidance(
        WaypointManager([w[None] for w in wp]), LOSParams(altitude_hold=True), fp, **geometry
    )

    def run():
        xs, outs = x.copy(), []
        for k in range(20):
            o = guid.step(0.1 * k, xs)
            outs.append(o.rates_rad_s.copy())
            xs = kinematic_step(xs, o.rates_rad_s, o.airspeed_m_s, 0.1)
        return np.array(outs)

    first = run()
    guid.reset()
    np.testing.assert_array_equal(run(), first)


def test_single_member_diagnostics() -> None:
    x = make_x([0, 0, -50])
    los, out = commands(x, [[1000, 0, -50]], FormationParams())
    for key, value in out.diagnostics.items():
        assert np.shape(value) == (1,), key
    assert out.diagnostics["nn_distance_m"][0] == np.inf and out.diagnostics["nn_index"][0] == -1
    assert np.isnan(out.diagnostics["obstacle_clearance_m"][0])
    np.testing.assert_allclose(out.rates_rad_s, los.rates_rad_s)


def test_params_validation() -> None:
    with pytest.raises(UserError, match="d_max_m"):
        FormationParams(d0_m=100.0, d_max_m=50.0)
    with pytest.raises(UserError, match="repulsion_channel"):
        FormationParams(repulsion_channel="pitch")  # type: ignore[arg-type]
    with pytest.raises(UserError, match="leader_index"):
        formation_commands(
            make_x([0, 0, 0]), los_command(make_x([0, 0, 0]), [[9, 0, 0]]), FormationParams(leader_index=1)
        )
    with pytest.raises(UserError, match="leader_index"):
        formation_commands(
            make_x([0, 0, 0]),
            los_command(make_x([0, 0, 0]), [[9, 0, 0]]),
            FormationParams(leader_index=3),
            slots_m=[[0, 0, 0]],
        )


# --- leader chains ------------------------------------------------------


def test_chain_slot_is_on_the_own_leader() -> None:
    """Member 2's slot is member 1's position + its offset, wherever member 1 is (not on member 0)."""
    x = make_x([[0, 0, -50], [-30, 70, -50], [-60, 90, -50]], psi=math.pi / 2)
    slots = [[0, 0, 0], [0, 50, 0], [-40, 40, 0]]
    wp = [[0, 1000, -50]] * 3
    _, out = commands(x, wp, FormationParams(**QUIET), leaders=(None, 0, 1), slots_m=slots)
    d = out.diagnostics
    slot = np.stack([d["slot_x_m"], d["slot_y_m"], d["slot_z_m"]], axis=1)
    np.testing.assert_allclose(slot[1], [0, 50, -50])  # on member 0
    np.testing.assert_allclose(slot[2], [-30 - 40, 70 + 40, -50])  # on member 1, not on member 0
    # heading frame: member 2's offset turns with member 1's yaw, member 1's with member 0's
    x[1, 8] = 0.0
    _, out = commands(
        x, wp, FormationParams(**QUIET, slot_frame="heading"), leaders=(None, 0, 1), slots_m=slots
    )
    d = out.diagnostics
    np.testing.assert_allclose(
        [d["slot_x_m"][1], d["slot_y_m"][1]], [-50, 0], atol=1e-12
    )  # 50 m right of east
    np.testing.assert_allclose([d["slot_x_m"][2], d["slot_y_m"][2]], [-30 - 40, 70 + 40], atol=1e-12)
    assert d["law_slot"].tolist() == [False, True, True]
    # followers take their own leader's airspeed as base
    x[1, 3] = 22.0
    _, out = commands(x, wp, FormationParams(**QUIET), leaders=(None, 0, 1), slots_m=slots)
    assert out.airspeed_m_s[2] - 22.0 == pytest.approx(
        FormationParams().k_along_1_s * out.diagnostics["slot_err_along_m"][2]
    )


@pytest.mark.parametrize(
    "frame, correction, slots",
    [
        ("ned", "waypoint", [[0, 0, 0], [0, 50, 0], [0, 50, 0]]),
        ("heading", "waypoint", [[0, 0, 0], [-40, 40, 0], [-40, 40, 0]]),
        ("ned", "rate", [[0, 0, 0], [0, 50, 0], [0, 50, 0]]),
    ],
)
def test_leader_chain_holds_its_slots(frame: str, correction: str, slots: list) -> None:
    """Member 2 follows 1 which follows 0, through a 90 deg turn: every follower holds its slot."""
    fp = FormationParams(slot_frame=frame, follower_correction=correction)
    wps = [[(2000, 0, -50), (2000, 4000, -50)]] + [[(2000, 50 * i, -50), (2000, 4000, -50)] for i in (1, 2)]
    guid = FormationGuidance(
        WaypointManager(wps), LOSParams(), fp, leaders=(None, 0, 1), slots_m=slots, airspeed_m_s=25.0
    )
    assert guid.tree.root.tolist() == [0, 0, 0] and guid.tree.depth.tolist() == [0, 1, 2]
    x = make_x([[0, 0, -50], [-60, 20, -45], [-120, 160, -55]])
    dt, errs = 0.2, []
    for k in range(int(180 / dt)):
        out = guid.step(k * dt, x)
        errs.append(out.diagnostics["slot_err_m"].copy())
        x = kinematic_step(x, out.rates_rad_s, out.airspeed_m_s, dt)
    errs = np.array(errs)
    assert guid.waypoints.index[0] == 1  # the leader turned at its first waypoint (t ~ 80 s)
    assert np.isnan(errs[:, 0]).all()  # the root keeps no slot
    assert errs[-1, 1:].max() < 1.0  # converged
    assert errs[-200:, 1:].max() < 5.0  # and held over the last 40 s, after the turn


def test_leader_tree_refuses_cycles_and_bad_leaders() -> None:
    from uav_jsbsim.guidance.pipeline import leader_tree
    from uav_jsbsim.guidance.slots import LeaderTree

    slots = np.tile([0.0, 50.0, 0.0], (3, 1))
    with pytest.raises(UserError, match="cycle"):
        LeaderTree.from_leaders((2, 0, 1), slots)
    with pytest.raises(UserError, match=r"members\[1\].leader"):
        LeaderTree.from_leaders((None, 1, 0), slots)
    with pytest.raises(UserError, match=r"members\[2\].leader"):
        LeaderTree.from_leaders((None, 0, 3), slots)
    with pytest.raises(UserError, match="not both"):
        leader_tree(3, FormationParams(leader_index=0), slots, (None, 0, 0))
    with pytest.raises(UserError, match="one entry per member"):
        leader_tree(3, FormationParams(), slots, (None, 0))
    # two formations: member 3 leads member 2; 0 leads 1
    tree = LeaderTree.from_leaders((None, 0, 3, None), np.tile([0.0, 50.0, 0.0], (4, 1)))
    assert tree.root.tolist() == [0, 0, 3, 3] and tree.exempt.tolist() == [True, False, False, True]
