"""The run's solve-time and status bookkeeping (TickStats): sums over members scale with the member count."""

import numpy as np

from uav_jsbsim.control.base import STATUS_CLOSED_FORM, STATUS_FALLBACK, STATUS_NONE, STATUS_SOLVED, StepInfo
from uav_jsbsim.sim.loop import TickStats


def test_tick_stats_few_members_equal_many():
    rng = np.random.default_rng(5)
    few, many = TickStats(), TickStats()
    for _ in range(200):
        status = rng.choice([STATUS_NONE, STATUS_CLOSED_FORM, STATUS_SOLVED, STATUS_FALLBACK], size=3)
        if rng.random() < 0.2:
            status[:] = STATUS_NONE
        # solve times on a binary grid: their sums are exact in any order
        info = StepInfo(rng.integers(1, 2**12, 3) * 2.0**-24, rng.integers(0, 50, 3), status)
        big = StepInfo(np.tile(info.solve_time_s, 4), np.tile(info.iterations, 4), np.tile(status, 4))
        n_few, n_many = few.add(info), many.add(big)
        assert n_few == int((status == STATUS_FALLBACK).sum()) and n_many == 4 * n_few
    a, b = few.as_dict(), many.as_dict()
    assert a["solve_time_s"] == b["solve_time_s"] and a["iterations"] == b["iterations"]
    assert {k: 4 * v for k, v in a["status_counts"].items()} == b["status_counts"]
    np.testing.assert_array_equal(4 * few.solve_time_hist, many.solve_time_hist)
