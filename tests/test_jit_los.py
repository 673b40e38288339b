"""The compiled LOS guidance and waypoint kernels give the numpy code's results.

``uav_jsbsim.guidance._jit_los`` (``los_command``, ``coordinated_body_rates``,
``AltitudeHold.step``) and ``uav_jsbsim.guidance._jit_waypoints``
(``WaypointManager.update``) redo the numpy/Python code member by member with
the same floating-point operations in the same order. Each test runs the public
function twice, once with the kernels (``_jit.ENABLED`` forced on: without
numba the kernels run as plain Python, the same code) and once on the numpy
path (forced off), over random inputs and the degenerate cases of the law
(target not finite, on the member, dead ahead, dead behind, straight above;
zero speed, vertical velocity, upset attitudes; limits saturated), for
N = 1, 2, 8, 64. Floats agree to ``_jit.RTOL`` (bit for bit on the machine the
kernels were written on; other CPUs may differ in the last bit of a
transcendental), bools and integers exactly.
"""

from __future__ import annotations

import contextlib
import itertools
import math

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.guidance import _jit_los, _jit_waypoints
from uav_jsbsim.guidance.los import (
    AltitudeHold,
    LOSCommand,
    LOSParams,
    coordinated_body_rates,
    los_command,
)
from uav_jsbsim.guidance.waypoints import SWITCH_RULES, WaypointManager
from uav_jsbsim.state import POS, velocity_ned_m_s

NS = [1, 2, 8, 64]
FIELDS = [
    "rates_rad_s",
    "airspeed_m_s",
    "eps_rad",
    "n_ned",
    "omega_ned_rad_s",
    "distance_m",
    "chi_err_rad",
    "psi_dot_cmd_rad_s",
    "gamma_cmd_rad",
    "gamma_dot_cmd_rad_s",
    "phi_cmd_rad",
    "valid",
]


@contextlib.contextmanager
def _kernels(on: bool):
    """Force the dispatch of the public functions: kernels (True) or numpy (False)."""
    saved = _jit.ENABLED
    _jit.ENABLED = on
    try:
        yield
    finally:
        _jit.ENABLED = saved


def _both(fn):
    """``fn()`` on the kernels and on the numpy path."""
    with _kernels(True):
        fast = fn()
    with _kernels(False):
        ref = fn()
    return fast, ref


def _same(fast, ref, what: str) -> None:
    """Same type, shape, dtype; floats to RTOL (NaN where NaN), others exactly."""
    if ref is None:
        assert fast is None, what
        return
    assert type(fast) is type(ref), what
    fast, ref = np.asarray(fast), np.asarray(ref)
    assert fast.shape == ref.shape and fast.dtype == ref.dtype, (what, fast.shape, ref.shape)
    if ref.dtype.kind == "f":
        np.testing.assert_allclose(fast, ref, rtol=_jit.RTOL, atol=1e-15, err_msg=what)
    else:
        np.testing.assert_array_equal(fast, ref, err_msg=what)


def _same_command(fast: LOSCommand, ref: LOSCommand, what: str) -> None:
    assert type(fast) is LOSCommand
    for name in FIELDS:
        _same(getattr(fast, name), getattr(ref, name), f"{what}: {name}")
    if ref.phi_cmd_rad is not None:
        cols_f, cols_r = fast.log_columns(), ref.log_columns()
        assert list(cols_f) == list(cols_r)
        for key in cols_r:
            _same(cols_f[key], cols_r[key], f"{what}: log {key}")


def _states(n: int, rng: np.random.Generator) -> np.ndarray:
    """Random states, with the degenerate rows of the law mixed in for n > 1."""
    x = np.zeros((n, 12))
    x[:, :2] = rng.uniform(-800, 800, (n, 2))
    x[:, 2] = rng.uniform(-200, 0, n)
    x[:, 3] = rng.uniform(15, 35, n)
    x[:, 4] = rng.uniform(-0.1, 0.3, n)
    x[:, 5] = rng.uniform(-0.1, 0.1, n)
    x[:, 6] = rng.uniform(-1.2, 1.2, n)  # beyond the bank limit too
    x[:, 7] = rng.uniform(-0.6, 0.6, n)
    x[:, 8] = rng.uniform(-4.0, 4.0, n)  # beyond +-pi: course errors to wrap
    x[:, 9:] = rng.uniform(-0.5, 0.5, (n, 3))
    if n > 2:
        x[1, 3] = 0.0  # no speed: the speed floor, eps = 0
        x[2, 4:8] = (0.0, 0.0, 0.0, math.pi / 2)  # velocity straight down
    return x


def _targets(x: np.ndarray, rng: np.random.Generator, v_ned: np.ndarray) -> np.ndarray:
    n = x.shape[0]
    wp = x[:, POS] + rng.normal(size=(n, 3)) * rng.choice([1.0, 80.0, 600.0], size=(n, 1))
    special = [
        np.nan,  # no target
        "on",  # on the member
        "ahead",
        "behind",
        "above",
    ]
    for i in range(n):
        kind = special[i % 7] if i % 7 < len(special) and n > 1 else None
        if kind is None:
            continue
        if kind == "on":
            wp[i] = x[i, POS]
        elif kind == "ahead":
            wp[i] = x[i, POS] + 150.0 * v_ned[i]
        elif kind == "behind":
            wp[i] = x[i, POS] - 150.0 * v_ned[i]
        elif kind == "above":
            wp[i] = x[i, POS] - (0.0, 0.0, 70.0)
        else:
            wp[i, rng.integers(0, 3)] = kind
    return wp


PARAMS = {
    "default": LOSParams(),
    "saturating": LOSParams(rate_limit_rad_s=(0.02, 0.01, 0.01), max_bank_rad=0.1, max_climb_rad=0.02),
    "wide": LOSParams(k_n_1_s=3.0, rate_limit_rad_s=(50.0, 50.0, 50.0), max_bank_rad=math.radians(80.0)),
    "slow_floor": LOSParams(min_speed_m_s=30.0, k_gamma_1_s=2.0, k_phi_1_s=5.0),
    "altitude_hold": LOSParams(altitude_hold=True, kp_alt_rad_m=0.05, ki_alt_rad_m_s=0.01),
    "heading": LOSParams(track="heading"),
}


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("coordinated", [True, False], ids=["coordinated", "pure"])
@pytest.mark.parametrize("name", list(PARAMS))
def test_los_command_matches_numpy(n: int, coordinated: bool, name: str) -> None:
    from dataclasses import replace

    p = replace(PARAMS[name], coordinated=coordinated)
    rng = np.random.default_rng([n, coordinated, len(name)])
    x = _states(n, rng)
    v_air = velocity_ned_m_s(x)
    wind = rng.normal(size=(n, 3)) * 6.0
    # the pipeline's ground velocity: only with track = "course" (heading steers the air velocity)
    ground = [None] if p.track == "heading" else [None, v_air + wind]
    if p.altitude_hold:
        hold = AltitudeHold(n, p)
        gammas = [hold.step(0.05, x[:, 2], x[:, 2] + rng.normal(size=n) * 40) for _ in range(3)]
    else:
        gammas = [None, rng.uniform(-0.4, 0.4, n), 0.05]
    wp = _targets(x, rng, v_air)
    for v_ground, gamma_cmd, v_given, full, airspeed in itertools.product(
        ground, gammas, [False, True], [True, False], [None, 25.0, rng.uniform(18, 30, n)]
    ):
        kwargs = dict(
            gamma_cmd_rad=gamma_cmd,
            airspeed_m_s=airspeed,
            v_ground_ned_m_s=v_ground,
            v_air_ned_m_s=v_air if v_given else None,
            full=full,
        )
        what = (
            f"{name} coordinated={coordinated} N={n} wind={v_ground is not None} "
            f"gamma_cmd={type(gamma_cmd).__name__} v_air={v_given} full={full} airspeed={airspeed!r}"
        )
        # the kernel serves the call (a silent fallback would compare numpy with itself)
        assert _jit_los.los_command_arrays(
            x, wp, p, gamma_cmd, airspeed, v_ground, kwargs["v_air_ned_m_s"], full
        ), what
        fast, ref = _both(lambda kw=kwargs: los_command(x, wp, p, **kw))
        _same_command(fast, ref, what)


@pytest.mark.parametrize("n", NS)
def test_los_command_single_vectors_and_lists(n: int) -> None:
    """A single member as 1-D vectors, lists for the targets and velocities: the same as numpy."""
    rng = np.random.default_rng(n)
    x = _states(n, rng)
    v = velocity_ned_m_s(x) + 3.0
    wp = x[:, POS] + 200.0
    for p in (LOSParams(), LOSParams(coordinated=False)):
        fast, ref = _both(lambda p=p: los_command(x[0], wp[0].tolist(), p, v_ground_ned_m_s=v[0].tolist()))
        _same_command(fast, ref, "1-D")
        fast, ref = _both(lambda p=p: los_command(x, wp.tolist(), p, v_ground_ned_m_s=v.tolist()))
        _same_command(fast, ref, "lists")
        fast, ref = _both(lambda p=p: los_command(x, wp))  # default params
        _same_command(fast, ref, "defaults")


def test_los_command_falls_back_where_numpy_sums_otherwise() -> None:
    """Velocities with non-contiguous rows, or rows numpy would broadcast: the numpy code runs."""
    rng = np.random.default_rng(3)
    x = _states(8, rng)
    wp = x[:, POS] + rng.normal(size=(8, 3)) * 300
    p = LOSParams(coordinated=False)
    v_f = np.asfortranarray(velocity_ned_m_s(x) + 2.0)
    assert _jit_los.los_command_arrays(x, wp, p, None, None, v_f, None, True) is None
    assert _jit_los.los_command_arrays(x, wp, p, None, None, None, v_f, True) is None
    assert _jit_los.los_command_arrays(x, wp, p, None, None, v_f[:1], None, True) is None
    # rows strided but contiguous inside (a column block of a wider array): served by the kernel
    wide = np.hstack([velocity_ned_m_s(x) + 2.0, np.zeros((8, 3))])
    assert _jit_los.los_command_arrays(x, wp, p, None, None, wide[:, :3], None, True) is not None
    for v in (v_f, wide[:, :3]):
        fast, ref = _both(lambda v=v: los_command(x, wp, p, v_ground_ned_m_s=v))
        _same_command(fast, ref, "layout")
        fast, ref = _both(lambda v=v: los_command(x, wp, p, v_air_ned_m_s=v))
        _same_command(fast, ref, "layout air")


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("name", ["default", "saturating", "wide", "slow_floor"])
def test_coordinated_body_rates_matches_numpy(n: int, name: str) -> None:
    p = PARAMS[name]
    rng = np.random.default_rng([n, len(name), 7])
    x = _states(n, rng)
    v_air = velocity_ned_m_s(x)
    psi = rng.normal(size=n) * 0.6
    gdot = rng.normal(size=n) * 0.3
    strided = np.zeros((n, 2))
    strided[:, 0] = psi
    for args, v in itertools.product(
        [(psi, gdot), (0.25, gdot), (psi, -0.1), (strided[:, 0], gdot), (psi.tolist(), gdot)], [None, v_air]
    ):
        assert _jit_los.coordinated_body_rates_fast(x, *args, p, v) is not None
        fast, ref = _both(lambda a=args, v=v: coordinated_body_rates(x, *a, p, v_air_ned_m_s=v))
        assert type(fast) is tuple and len(fast) == 2
        _same(fast[0], ref[0], f"{name} N={n} rates")
        _same(fast[1], ref[1], f"{name} N={n} phi_cmd")


@pytest.mark.parametrize("n", NS)
def test_altitude_hold_matches_numpy(n: int) -> None:
    """Sequences of steps: saturation and anti-windup, non-finite references, a scalar reference."""
    rng = np.random.default_rng(n + 100)
    p = LOSParams(altitude_hold=True, kp_alt_rad_m=0.01, ki_alt_rad_m_s=0.004)
    fast_hold, ref_hold = AltitudeHold(n, p), AltitudeHold(n, p)
    x = np.zeros((n, 12))
    saturated = False
    for step in range(40):
        x[:, 2] = rng.normal(size=n) * rng.choice([1.0, 30.0, 300.0])
        z_ref = rng.normal(size=n) * 50.0
        if step % 5 == 0:
            z_ref[0] = np.nan
        if step % 7 == 0:
            z_ref = float(z_ref[-1])
        dt = float(rng.choice([0.0, 0.02, 0.5]))
        with _kernels(True):
            g_fast = fast_hold.step(dt, x[:, 2], z_ref)
        with _kernels(False):
            g_ref = ref_hold.step(dt, x[:, 2], z_ref)
        _same(g_fast, g_ref, f"step {step} gamma")
        _same(fast_hold.integral_m_s, ref_hold.integral_m_s, f"step {step} integral")
        saturated |= bool(np.any(np.abs(g_ref) == p.max_climb_rad))
    assert saturated  # the limit (and the anti-windup) was exercised
    assert _jit_los.altitude_hold_step(p, fast_hold.integral_m_s, 0.1, x[:, 2], 0.0) is not None


def test_scalar_kernels_follow_numpy() -> None:
    angles = [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 1e6, -1e-300, 7.0, -7.0, np.nan, np.inf, 0.0]
    ref = wrap_pi(np.array(angles))
    with np.errstate(invalid="ignore"):  # without numba the kernel is Python: fmod(inf) warns
        fast = np.array([_jit_los._wrap_pi(a) for a in angles])
    np.testing.assert_array_equal(fast, ref)
    for a, lo, hi in itertools.product([np.nan, -2.0, 0.5, 3.0], [np.nan, -1.0], [np.nan, 1.0]):
        for clip in (_jit_los._clip_s, _jit_los._clip_a):
            np.testing.assert_array_equal(clip(a, lo, hi), np.clip(a, lo, hi))
    for a, b in itertools.product([np.nan, -1.0, 2.0], [np.nan, 1.0]):
        np.testing.assert_array_equal(_jit_los._maximum(a, b), np.maximum(a, b))


# --- waypoint manager -------------------------------------------------------------------------


def _manager_state(m: WaypointManager) -> tuple:
    return (
        m.index,
        m.finished,
        m.reached_time_s,
        m.miss_distance_m,
        m.closest_time_s,
        m._leg_start,
        m._last_dir,
        m._prev_pos,
    )


def _same_manager(a: WaypointManager, b: WaypointManager, what: str) -> None:
    for i, (u, v) in enumerate(zip(_manager_state(a), _manager_state(b), strict=True)):
        _same(u, v, f"{what}: state {i}")
    assert a._prev_t == b._prev_t, what


def _waypoint_lists(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    lists = []
    for i in range(n):
        count = 5 if i == n - 1 else int(rng.integers(0, 7))
        if i == 0 and n > 1:
            count = 0  # a member without waypoints
        pts = np.cumsum(rng.normal(size=(count, 3)) * (90.0, 90.0, 8.0), axis=0)
        if count >= 3:
            pts[2] = pts[1]  # coincident waypoints: accepted in one update
        lists.append(pts)
    return lists


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("switching", SWITCH_RULES)
def test_waypoint_manager_update_matches_python(n: int, switching: str) -> None:
    """Noisy walks after the targets: switching, finishing, the preview's snapshot/restore and bisection."""
    rng = np.random.default_rng([n, len(switching)])
    lists = _waypoint_lists(n, rng)
    kwargs = dict(acceptance_radius_m=float(rng.choice([10.0, 40.0])), switching=switching, lookahead_m=300.0)
    fast, ref = WaypointManager(lists, **kwargs), WaypointManager(lists, **kwargs)
    x = np.zeros((n, 12))  # positions are passed as the strided x[:, POS], as the pipeline does
    target = np.zeros((n, 3))
    t = 0.0
    saved = None
    switched = finished = 0
    for step in range(120):
        # up to 35 m toward the target, with noise: passes, misses and overshoots
        to_go = np.nan_to_num(target - x[:, POS])
        dist = np.maximum(np.linalg.norm(to_go, axis=1, keepdims=True), 1e-9)
        x[:, POS] += to_go * np.minimum(35.0 / dist, 1.2) + rng.normal(size=(n, 3)) * rng.choice(
            [0.0, 3.0, 20.0]
        )
        t += float(rng.choice([0.0, 0.05, 0.25]))
        t_arg = np.float64(t) if step % 3 == 0 else (int(t) if t == int(t) and step % 5 == 0 else t)
        with _kernels(True):
            assert _jit_waypoints.update(_clone(fast), t_arg, x[:, POS]) is not None
            tf = fast.update(t_arg, x[:, POS])
        with _kernels(False):
            tr = ref.update(t_arg, x[:, POS])
        what = f"{switching} N={n} step {step}"
        _same(tf, tr, f"{what}: targets")
        target = tr
        _same_manager(fast, ref, what)
        switched = max(switched, int(ref.index.sum()))
        finished = max(finished, int(np.sum(ref.finished & (ref.counts > 0))))
        if step == 30:
            saved = (fast.snapshot(), ref.snapshot())
        if step in (60, 90) and saved is not None:
            fast.restore(saved[0])
            ref.restore(saved[1])
        if step % 10 == 5:  # the preview: look ahead from a snapshot, bisect, put back
            snaps = (fast.snapshot(), ref.snapshot())
            for s in (1.0, 0.5, 0.25):
                ahead = x[:, POS] + s * 60.0
                with _kernels(True):
                    fast.restore(snaps[0])
                    fast.update(t + s, ahead)
                with _kernels(False):
                    ref.restore(snaps[1])
                    ref.update(t + s, ahead)
                _same_manager(fast, ref, f"{what} preview {s}")
            fast.restore(snaps[0])
            ref.restore(snaps[1])
        if step == 100:
            fast.reset()
            ref.reset()
    assert fast.summary() == ref.summary()
    assert switched >= 2 and finished >= 1  # the walk did switch, and some member ran out of waypoints


def _clone(m: WaypointManager) -> WaypointManager:
    """A copy of ``m`` (the same state), to probe the kernel without advancing ``m``."""
    c = WaypointManager.__new__(WaypointManager)
    c.__dict__.update(m.__dict__)
    c.restore(m.snapshot())
    return c


def test_waypoint_manager_falls_back_on_unusual_state() -> None:
    rng = np.random.default_rng(5)
    lists = _waypoint_lists(4, rng)
    fast, ref = WaypointManager(lists), WaypointManager(lists)
    for m in (fast, ref):
        m.reached_time_s = m.reached_time_s.astype(np.float32)  # not what reset builds
    pos = rng.normal(size=(4, 3))
    assert _jit_waypoints.update(_clone(fast), 0.0, pos) is None
    assert _jit_waypoints.update(_clone(fast), np.float32(0.0), pos) is None
    with _kernels(True):
        tf = fast.update(0.0, pos)
    with _kernels(False):
        tr = ref.update(0.0, pos)
    _same(tf, tr, "fallback")
    _same_manager(fast, ref, "fallback")
    # widths that do not fit the padding: the kernel changes nothing and declines
    bad = WaypointManager(lists)
    bad.counts = bad.counts + 10
    before = bad.snapshot()
    assert _jit_waypoints.update(bad, 0.0, pos) is None
    np.testing.assert_array_equal(bad.index, before.index)
