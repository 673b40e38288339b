"""Obstacle avoidance geometry: collision cones, the clear course, and the rigid formation mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_jsbsim.guidance.avoidance import blocked_courses, clear_course, closest_approach_m
from uav_jsbsim.guidance.los import LOSParams, los_command
from uav_jsbsim.guidance.pipeline import FormationParams, formation_commands

RIGID = FormationParams(
    obstacle_avoiders="rigid", enable_repulsion=False, enable_attraction=False, enable_alignment=False
)


def test_cone_edges_are_tangent_courses() -> None:
    """On a cone's edge the straight line passes at exactly the clearance (checked independently)."""
    rng = np.random.default_rng(3)
    starts = rng.uniform(-300, 300, (40, 3)) * [1, 1, 0.05]
    obstacles = rng.uniform(-300, 300, (3, 3)) * [1, 1, 0.05]
    clearance = np.array([40.0, 60.0, 75.0])
    bearing, half = blocked_courses(starts, obstacles, clearance)
    for k in range(len(starts)):
        for m in range(len(obstacles)):
            dz = obstacles[m, 2] - starts[k, 2]
            d = np.linalg.norm(obstacles[m] - starts[k])
            if half[k, m] < 0 or half[k, m] >= np.pi / 2 - 1e-12 or d < clearance[m]:
                continue
            for edge in (-1.0, 1.0):
                chi = bearing[k, m] + edge * half[k, m]
                ca = closest_approach_m(starts[k], chi, obstacles[m])[0, 0]
                assert ca == pytest.approx(clearance[m], rel=1e-9), (k, m, dz)
                inside = closest_approach_m(starts[k], chi - edge * 1e-3, obstacles[m])[0, 0]
                outside = closest_approach_m(starts[k], chi + edge * 1e-3, obstacles[m])[0, 0]
                assert inside < clearance[m] < outside


def test_cone_special_cases() -> None:
    # inside the clearance: every course toward the obstacle is blocked; far above: nothing
    _, half = blocked_courses([[0, 0, 0], [0, 0, -200]], [[30, 0, 0]], 50.0)
    assert half[0, 0] == pytest.approx(np.pi / 2) and half[1, 0] < 0


def test_clear_course_on_synthetic_cones() -> None:
    assert clear_course(0.0, [0.0], [0.3]) == (pytest.approx(0.3), True)  # dead centre: turn right
    assert clear_course(0.1, [0.0], [0.3]) == (pytest.approx(0.3), True)
    assert clear_course(-0.1, [0.0], [0.3]) == (pytest.approx(-0.3), True)
    assert clear_course(0.5, [0.0], [0.3]) == (0.5, False)  # outside: unchanged
    # two overlapping cones make one interval [-0.1 - 0.3, 0.35 + 0.2]
    chi, blocked = clear_course(0.15, [-0.1, 0.35], [0.3, 0.2])
    assert blocked and chi == pytest.approx(0.55)
    chi, _ = clear_course(-0.05, [-0.1, 0.35], [0.3, 0.2])
    assert chi == pytest.approx(-0.4)
    # across +-pi: the cone [pi - 0.2, pi + 0.4] seen from pi - 0.05: the left edge is nearer
    chi, blocked = clear_course(math.pi - 0.05, [-math.pi + 0.1], [0.3])
    assert blocked and chi == pytest.approx(math.pi - 0.2)
    chi, blocked = clear_course(math.pi + 0.2, [-math.pi + 0.1], [0.3])
    assert blocked and chi == pytest.approx(-math.pi + 0.4)  # right edge, wrapped
    # a disjoint cone elsewhere does not matter; cones that close the circle: away from the widest
    assert clear_course(0.0, [0.0, 2.0], [0.3, 0.1])[0] == pytest.approx(0.3)
    chi, blocked = clear_course(0.0, [0.0, 2.0, -2.0, math.pi], [1.2, 1.0, 1.0, 1.0])
    assert blocked and chi == pytest.approx(math.pi)


def paper_pair(master_ned):
    """The paper's pair on its diagonal (course 45 deg), the slave 50 m east of the master."""
    x = np.zeros((2, 12))
    x[0, :3] = master_ned
    x[1, :3] = np.add(master_ned, [0.0, 50.0, 0.0])
    x[:, 3] = 25.0
    x[:, 8] = math.pi / 4
    return x


def test_rigid_plan_clears_every_slot_on_the_cheaper_side() -> None:
    """The paper's pair 255 m before the obstacle (slave 222 m: inside the trigger), clearance 60 + 15 m."""
    x = paper_pair([1870.0, 1870.0, -50.0])
    obstacle = np.array([[2050.0, 2050.0, -50.0]])
    slots = x[:, :3]
    bearing, half = blocked_courses(slots, obstacle, 75.0)
    # master: bearing 45 deg, half-angle asin(75 / |(180, 180)|);
    # slave: bearing atan2(130, 180), half-angle asin(75 / |(180, 130)|)
    a_master = math.asin(75.0 / math.hypot(180.0, 180.0))
    a_slave = math.asin(75.0 / math.hypot(180.0, 130.0))
    b_slave = math.atan2(130.0, 180.0)
    np.testing.assert_allclose(bearing[:, 0], [math.pi / 4, b_slave], atol=1e-12)
    np.testing.assert_allclose(half[:, 0], [a_master, a_slave], atol=1e-12)
    chi, blocked = clear_course(math.pi / 4, bearing.ravel(), half.ravel())
    # right edge: 17.1 deg away (the master's cone); left edge: 29.2 deg (the slave's)
    assert a_master < math.pi / 4 - (b_slave - a_slave)
    assert blocked and chi == pytest.approx(math.pi / 4 + a_master, abs=1e-12)
    ca = closest_approach_m(slots, chi, obstacle)[:, 0]
    assert ca[0] == pytest.approx(75.0) and ca[1] > 75.0  # every slot clears
    # the pipeline turns the master right toward that course and leaves the slave to its slot
    wp = [[3050.0, 3050.0, -50.0], [3050.0, 3100.0, -50.0]]
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    out = formation_commands(
        x,
        los,
        RIGID,
        LOSParams(),
        leaders=(None, 0),
        slots_m=[[0, 0, 0], [0, 50, 0]],
        obstacles_ned_m=obstacle,
        obstacle_radius_m=60.0,
    )
    d = out.diagnostics
    assert d["psi_dot_cmd_rad_s"][0] == pytest.approx(LOSParams().k_n_1_s * a_master, rel=1e-9)
    assert d["law_obstacle"].tolist() == [True, False] and d["delta_obstacle_rad_s"][1] == 0.0
    # 30 m farther back nobody is inside the trigger: no correction
    x[:, 0:2] -= 30.0
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    out = formation_commands(
        x,
        los,
        RIGID,
        LOSParams(),
        leaders=(None, 0),
        slots_m=[[0, 0, 0], [0, 50, 0]],
        obstacles_ned_m=obstacle,
        obstacle_radius_m=60.0,
    )
    assert not out.diagnostics["law_obstacle"].any()


def test_rigid_plan_goes_left_when_the_slave_is_on_the_left() -> None:
    """Mirror image: slave 50 m north (left of a north-east course), obstacle 30 m right of the master."""
    x = paper_pair([1870.0, 1870.0, -50.0])
    x[1, :3] = [1920.0, 1870.0, -50.0]
    # obstacle 30 m to the right of the master's track: alone the master would pass left
    right = np.array([math.cos(3 * math.pi / 4), math.sin(3 * math.pi / 4), 0.0])
    obstacle = np.array([[2050.0, 2050.0, -50.0]]) + 30.0 * right
    wp = [[3050.0, 3050.0, -50.0], [3100.0, 3050.0, -50.0]]
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    out = formation_commands(
        x,
        los,
        RIGID,
        LOSParams(),
        leaders=(None, 0),
        slots_m=[[0, 0, 0], [50, 0, 0]],
        obstacles_ned_m=obstacle,
        obstacle_radius_m=60.0,
    )
    assert out.diagnostics["psi_dot_cmd_rad_s"][0] < 0  # turns left, the slave is outside the turn
    slots = x[:, :3]
    chi = x[0, 8] + out.diagnostics["psi_dot_cmd_rad_s"][0] / LOSParams().k_n_1_s
    assert closest_approach_m(slots, chi, obstacle).min() >= 75.0 - 1e-6


def test_rigid_followers_react_only_inside_the_safety_radius() -> None:
    x = paper_pair([1850.0, 1850.0, -50.0])
    x[1, :3] = [2000.0, 2090.0, -50.0]  # 64 m from the obstacle: outside its 60 m radius, no net
    obstacle = [[2050.0, 2050.0, -50.0]]
    wp = [[3050.0, 3050.0, -50.0], [3050.0, 3100.0, -50.0]]
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    kw = dict(
        leaders=(None, 0), slots_m=[[0, 0, 0], [0, 50, 0]], obstacles_ned_m=obstacle, obstacle_radius_m=60.0
    )
    out = formation_commands(x, los, RIGID, LOSParams(), **kw)
    assert out.diagnostics["delta_obstacle_rad_s"][1] == 0.0
    x[1, :3] = [2000.0, 2080.0, -50.0]  # 58 m: inside, the log law pushes it away
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    out = formation_commands(x, los, RIGID, LOSParams(), **kw)
    assert out.diagnostics["delta_obstacle_rad_s"][1] != 0.0 and out.diagnostics["law_obstacle"][1]


def test_rigid_plan_includes_the_whole_chain() -> None:
    """Member 2 follows 1 follows 0, 50 m apart to the east: only member 2's slot is on a collision line."""
    x = np.zeros((3, 12))
    x[:, 1] = [0.0, 50.0, 100.0]
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    obstacle = np.array([[200.0, 130.0, -50.0]])  # 30 m right of member 2's line, 80 m of member 1's
    wp = [[3000.0, 0.0, -50.0], [3000.0, 50.0, -50.0], [3000.0, 100.0, -50.0]]
    los = los_command(x, wp, LOSParams(), airspeed_m_s=25.0)
    out = formation_commands(
        x,
        los,
        RIGID,
        LOSParams(),
        leaders=(None, 0, 1),
        slots_m=[[0, 0, 0], [0, 50, 0], [0, 50, 0]],
        obstacles_ned_m=obstacle,
        obstacle_radius_m=60.0,
    )
    # member 2's cone: bearing atan2(30, 200), half-angle asin(75 / |(200, 30)|); the union of the three
    # cones reaches from its left edge to the leader's right edge: the left edge is nearer
    left = math.atan2(30.0, 200.0) - math.asin(75.0 / math.hypot(200.0, 30.0))
    right = math.atan2(130.0, 200.0) + math.asin(75.0 / math.hypot(200.0, 130.0))
    assert -left < right
    psi_dot = out.diagnostics["psi_dot_cmd_rad_s"][0]
    assert psi_dot == pytest.approx(LOSParams().k_n_1_s * left, rel=1e-9)
    assert closest_approach_m(x[:, :3], left, obstacle).min() == pytest.approx(75.0)
