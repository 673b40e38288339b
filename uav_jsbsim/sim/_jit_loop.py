"""The run loop's per-tick bookkeeping (:class:`uav_jsbsim.sim.loop.TickStats`), as kernels.

Status counts, iteration and solve-time sums and maxima, and the solve-time
histogram, counted member by member and tick by tick (compiled by
:func:`uav_jsbsim.kernels.kernel`, or plain Python with ``UAV_JSBSIM_JIT=off``).
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim.kernels import kernel

__all__ = ["count_equal", "tick_stats_rows_kernel", "warm_up"]


@kernel
def tick_stats_rows_kernel(
    status: np.ndarray,
    iterations: np.ndarray,
    times_s: np.ndarray,
    counts: np.ndarray,
    hist: np.ndarray,
    bins_s: np.ndarray,
    acc: np.ndarray,
    status_none: int,
    status_fallback: int,
) -> int:
    """Count the control steps of the (ticks, N) arrays, row by row in order, into ``counts`` (4,),
    ``hist`` and ``acc`` = [iterations sum, iterations max, solve-time sum (s), solve-time max (s)];
    returns how many member-steps fell back."""
    fallbacks = 0
    n_bins = bins_s.shape[0]
    for k in range(status.shape[0]):
        for i in range(status.shape[1]):
            s = status[k, i]
            c = s - status_none
            if 0 <= c < counts.shape[0]:
                counts[c] += 1
            if s == status_none:
                continue
            if s == status_fallback:
                fallbacks += 1
            it = float(iterations[k, i])
            acc[0] += it
            if it > acc[1]:
                acc[1] = it
            st = times_s[k, i]
            acc[2] += st
            if st > acc[3]:
                acc[3] = st
            lo, hi = 0, n_bins  # bisection: the first bin edge >= st (np.searchsorted, side "left")
            while lo < hi:
                mid = (lo + hi) // 2
                if bins_s[mid] < st:
                    lo = mid + 1
                else:
                    hi = mid
            hist[lo] += 1
    return fallbacks


@kernel
def count_equal(a: np.ndarray, value: int) -> int:
    """``int((a == value).sum())`` of a 1-D int64 array."""
    c = 0
    for i in range(a.shape[0]):
        if a[i] == value:
            c += 1
    return c


def warm_up(n_members: int, n_bins: int) -> None:
    """Compile (or load) the bookkeeping kernels on scratch arrays of N members (nothing is counted)."""
    status = np.zeros((1, n_members), dtype=np.int64)
    counts, hist = np.zeros(4, dtype=np.int64), np.zeros(n_bins + 1, dtype=np.int64)
    bins = np.linspace(0.0, 1.0, n_bins)
    tick_stats_rows_kernel(status, status, np.zeros((1, n_members)), counts, hist, bins, np.zeros(4), -1, 2)
    count_equal(status[0], 2)
