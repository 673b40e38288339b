"""Gymnasium and PettingZoo environments: the API checkers, determinism, honest steps, refusals."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from uav_jsbsim.envs import FormationFollowerEnv, WaypointsEnv, parallel_env
from uav_jsbsim.envs.core import ACTION_SCALE, OBSERVATION_NAMES
from uav_jsbsim.errors import UserError
from uav_jsbsim.state import PHI, P

SHORT = ("sim.duration_s=2",)


@pytest.fixture(scope="module")
def follower():
    env = FormationFollowerEnv(backend="twin", overrides=SHORT)
    yield env
    env.close()


def rollout(env, seed, n=30, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(1)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_gymnasium_s_checker_passes_for_each_environment(follower):
    check_env(follower, skip_render_check=True)
    env = WaypointsEnv(backend="twin", overrides=SHORT)
    check_env(env, skip_render_check=True)
    env.close()


def test_pettingzoo_s_parallel_api_test_passes():
    env = parallel_env(mission="formation_obstacle.toml", backend="twin", overrides=SHORT)
    parallel_api_test(env, num_cycles=60)
    assert env.possible_agents == ["master", "slave"]
    env.close()


def test_the_same_seed_gives_the_same_episode(follower):
    opts = {"position_sigma_m": 5.0, "heading_sigma_rad": 0.05}
    a_obs, a_rew = rollout(follower, 7, options=opts)
    b_obs, b_rew = rollout(follower, 7, options=opts)
    c_obs, _ = rollout(follower, 8, options=opts)
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_rew, b_rew)
    assert not np.array_equal(a_obs[0], c_obs[0])  # another seed, other dispersed initial states
    d_obs, _ = rollout(follower, 7)  # no dispersion: the mission's own initial state
    e_obs, _ = rollout(follower, 99)
    np.testing.assert_array_equal(d_obs, e_obs)


def test_a_step_flies_the_real_simulation_at_the_agent_rate(follower):
    """A roll-rate action held: the inner loop tracks it and the bank angle integrates it (phi = p t)."""
    follower.reset(seed=0)
    a = np.array([0.4, 0.0, 0.0, 0.0], dtype=np.float32)
    p_cmd = 0.4 * ACTION_SCALE[0]
    t = []
    for _ in range(25):  # 25 x 4 ticks x 5 ms = 0.5 s
        _, _, term, _, info = follower.step(a)
        t.append(info["t_s"])
        assert not term
    np.testing.assert_allclose(np.diff(t), 4 * 0.005, atol=1e-12)
    x = follower.core.x[follower.member]
    assert x[P] == pytest.approx(p_cmd, abs=0.03)
    assert x[PHI] == pytest.approx(p_cmd * 0.5, abs=0.05)  # a few ticks of lag at the start
    # the leader is flown by its guidance, untouched: level
    assert abs(follower.core.x[0, PHI]) < 0.02


def test_observation_and_action_spaces_are_documented(follower):
    assert follower.observation_space.shape == (len(OBSERVATION_NAMES),)
    assert follower.action_space.shape == (4,)
    assert follower.action_space.low.min() == -1 and follower.action_space.high.max() == 1


def test_time_runs_out_as_truncation_and_a_crash_terminates():
    env = WaypointsEnv(backend="twin", overrides=("sim.duration_s=0.2",))
    env.reset(seed=0)
    ends = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(10)]
    assert ends[-1] == (False, True) and all(e == (False, False) for e in ends[:-1])
    env.close()
    env = WaypointsEnv(backend="twin", overrides=("sim.duration_s=30", "sim.ground_altitude_m=990"))
    env.reset(seed=0)
    for _ in range(1500):  # pushed nose down: the aircraft reaches the ground 60 m below
        _, r, term, trunc, info = env.step(np.array([0.0, -1.0, 0.0, 1.0], np.float32))
        if term or trunc:
            break
    assert term and not trunc and r == -10.0 and "crashed" in info["ending"]
    env.close()


def test_bad_options_are_refused(follower):
    with pytest.raises(ValueError, match="unknown"):
        follower.reset(seed=0, options={"position_sigma": 1.0})
    for bad in (-1.0, float("nan"), 1e6, "far"):
        with pytest.raises(ValueError, match="position_sigma_m must be within"):
            follower.reset(seed=0, options={"position_sigma_m": bad})
    with pytest.raises(UserError, match="not in the mission"):
        FormationFollowerEnv(backend="twin", member="wingman")
    with pytest.raises(UserError, match="has no leader"):
        FormationFollowerEnv(backend="twin", member="master")
    with pytest.raises(UserError, match=r"reference\.kind must be 'waypoints'"):
        WaypointsEnv("attitude_hold.toml", backend="twin")
    with pytest.raises(UserError, match="backend must be"):
        WaypointsEnv(backend="xplane")
    with pytest.raises(UserError, match="environments fly on the true state"):  # would fly the truth silently
        WaypointsEnv("formation_sensors.toml", backend="twin")
    with pytest.raises(ValueError, match="do not render"):
        WaypointsEnv(backend="twin", render_mode="human")
    with pytest.raises(ValueError, match="agent_every"):
        WaypointsEnv(backend="twin", agent_every=0)


def test_passing_every_waypoint_ends_the_episode_as_a_success():
    """Flying straight and level (action 0) onto a waypoint 150 m ahead: ``completed``, no penalty."""
    env = WaypointsEnv(backend="twin", overrides=(
        "members.0.waypoints_m=[[250.0, 0.0, 0.0]]", "sim.linger_s=0.5", "sim.duration_s=30",
    ))  # fmt: skip
    env.reset(seed=0)
    rewards = []
    for _ in range(500):  # level, straight ahead at 25 m/s: 150 m in 6 s
        _, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert term and not trunc and info["ending"].startswith("completed: every member passed")
    radius_m = env.unwrapped.core.mission.guidance.acceptance_radius_m
    # 150 m less the acceptance radius at 25 m/s, then 0.5 s lingering, to a tick of the agent
    assert info["t_s"] == pytest.approx((150.0 - radius_m) / 25.0 + 0.5, abs=0.05)
    assert rewards[-1] != -10.0 and 1.0 in rewards  # the waypoint's bonus, no failure penalty
    env.close()


def test_the_inner_loop_is_the_mission_s_own_indi_too():
    """``controller.kind = "indi_mpc"``: the agent's rate references go to the incremental inversion,
    which tracks a held roll-rate action as the DI does (phi = p t)."""
    from uav_jsbsim.control.indi import RateINDIMPC

    env = WaypointsEnv(backend="twin", overrides=("controller.kind=indi_mpc",))
    try:
        assert isinstance(env.core.simulation.controller, RateINDIMPC)
        env.reset(seed=0)
        a = np.array([0.4, 0.0, 0.0, 0.0], dtype=np.float32)
        p_cmd = 0.4 * ACTION_SCALE[0]
        for _ in range(25):  # 0.5 s at the agent rate
            _, _, term, _, _ = env.step(a)
            assert not term
        x = env.core.x[env.member]
        assert x[P] == pytest.approx(p_cmd, abs=0.03)
        assert x[PHI] == pytest.approx(p_cmd * 0.5, abs=0.05)
    finally:
        env.close()
