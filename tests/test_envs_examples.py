"""The random-policy rollout example and the environment benchmark, run small."""

import math

from benchmarks.bench_envs import measure_env, measure_pyflyt, table
from scripts.random_policy import follower_rollout, parallel_rollout


def test_the_random_policy_rollouts_run_whole_episodes():
    one = follower_rollout(seconds=1.0, seed=3)
    assert one["steps"] == 50 and one["t_s"] == 1.0 and math.isfinite(one["return"])
    both = parallel_rollout(seconds=1.0, seed=3)
    assert both["steps"] == 50 and set(both["returns"]) == {"master", "slave"}


def test_the_benchmark_measures_steps_per_second_and_says_why_pyflyt_is_missing():
    row = measure_env("twin", None, 0.4)
    assert row["agent_hz"] == 50.0 and row["steps"] == 20 and row["steps_per_s"] > 0
    other = measure_pyflyt(0.4)
    text = table([row, other])
    assert "FormationFollower-v0 (twin)" in text and "PyFlyt" in text
