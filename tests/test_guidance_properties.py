"""Property-based tests (hypothesis) of wrap_pi and the log law of eq. (9)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.guidance.swarm import log_law

# derandomised: the same examples on every run (deterministic CI), a few hundred each
PROPERTY = settings(derandomize=True, max_examples=300, deadline=None)

angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
turns = st.integers(min_value=-1000, max_value=1000)


def angular_distance(a: float, b: float) -> float:
    """|a - b| modulo a full turn, computed with math.remainder (an independent wrap)."""
    return abs(math.remainder(a - b, 2 * math.pi))


@PROPERTY
@given(angles)
def test_wrap_pi_range(a: float) -> None:
    w = float(wrap_pi(a))
    assert -math.pi < w <= math.pi


@PROPERTY
@given(angles)
def test_wrap_pi_same_direction(a: float) -> None:
    # differs from the input by whole turns, up to the rounding of a (|a| ulp)
    assert angular_distance(float(wrap_pi(a)), a) <= 4 * math.ulp(max(abs(a), math.pi))


@PROPERTY
@given(angles, turns)
def test_wrap_pi_periodic(a: float, k: int) -> None:
    shifted = a + 2 * math.pi * k
    tol = 8 * math.ulp(max(abs(a), abs(shifted), math.pi))
    assert angular_distance(float(wrap_pi(shifted)), float(wrap_pi(a))) <= tol


@PROPERTY
@given(angles)
def test_wrap_pi_idempotent(a: float) -> None:
    w = wrap_pi(a)
    assert wrap_pi(w) == w


@PROPERTY
@given(st.floats(min_value=-math.pi, max_value=math.pi, exclude_min=True))
def test_wrap_pi_identity_inside(a: float) -> None:
    assert wrap_pi(a) == a


def test_wrap_pi_half_turn_and_arrays() -> None:
    np.testing.assert_array_equal(wrap_pi([-math.pi, math.pi, 3 * math.pi]), [math.pi] * 3)
    assert wrap_pi(np.nextafter(math.pi, 4.0)) == math.pi  # np.mod rounds up to a full turn here
    assert np.isnan(wrap_pi(np.inf)) and np.isnan(wrap_pi(np.nan))
    a = np.array([0.1, 7.0])
    w = wrap_pi(a)
    w[0] = 5.0
    assert a[0] == 0.1  # never aliases its input


distances = st.floats(min_value=-10.0, max_value=1e4, allow_nan=False)
thresholds = st.floats(min_value=1e-3, max_value=1e3)
gains = st.floats(min_value=1e-3, max_value=1e2)
clips = st.floats(min_value=1e-3, max_value=1e3)


@PROPERTY
@given(distances, thresholds, gains, clips)
def test_log_law_zero_outside_threshold(d: float, d0: float, k: float, clip: float) -> None:
    if d >= d0:
        assert log_law(d, d0, k, clip) == 0.0


@PROPERTY
@given(distances, thresholds, gains, clips)
def test_log_law_sign_and_clip(d: float, d0: float, k: float, clip: float) -> None:
    out = float(log_law(d, d0, k, clip))
    assert -clip <= out <= 0.0  # K > 0: never positive (turns away / slows down), clipped
    if 0 < d < d0:
        assert math.isclose(out, max(k * math.log(d / d0), -clip), rel_tol=1e-12, abs_tol=1e-300)
    if d <= 0:
        assert out == -clip
    # a negative gain mirrors the law
    assert float(log_law(d, d0, -k, clip)) == -out


@PROPERTY
@given(st.lists(distances, min_size=2, max_size=30), thresholds, gains, clips)
def test_log_law_monotone(ds: list[float], d0: float, k: float, clip: float) -> None:
    d = np.sort(np.asarray(ds))
    out = log_law(d, d0, k, clip)
    assert np.all(np.diff(out) >= 0)  # closer never gives a weaker reaction
    assert out.shape == d.shape


@PROPERTY
@given(thresholds, gains)
def test_log_law_continuous_at_threshold(d0: float, k: float) -> None:
    below = float(log_law(d0 * (1 - 1e-9), d0, k))
    assert -k * 2e-9 <= below <= 0.0
