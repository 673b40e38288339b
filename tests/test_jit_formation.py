"""The compiled formation kernel (uav_jsbsim.guidance._jit_formation) against the numpy pipeline.

``formation_commands`` dispatches to the kernel when numba is in use; the
numpy code is the reference. Every option of :class:`FormationParams` the laws
read, the four avoidance modes, both slot frames and correction modes, leaders
by index / per member / chains / forests, with and without slots, obstacles
and ground velocities, the coordinated and the pure form, diagnostics on and
off, for N = 1, 2, 8 and 64. Floats are compared to ``_jit.RTOL`` (the kernel
is bit-identical on the reference machine; other CPUs may differ in the last
bit), ints and bools exactly, and the diagnostics must have the same keys,
dtypes and shapes.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.guidance import _jit_formation as jf
from uav_jsbsim.guidance import pipeline as pl
from uav_jsbsim.guidance.avoidance import AVOIDERS, clear_course
from uav_jsbsim.guidance.los import LOSParams, los_command
from uav_jsbsim.guidance.pipeline import FormationParams, formation_commands, leader_tree
from uav_jsbsim.state import velocity_ned_m_s

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba kernels not in use (UAV_JSBSIM_JIT=off)")

SIZES = (1, 2, 8, 64)


def numpy_commands(*args, **kwargs) -> pl.FormationOutput:
    """The numpy pipeline (the dispatch switch off for the call)."""
    enabled = _jit.ENABLED
    _jit.ENABLED = False
    try:
        return formation_commands(*args, **kwargs)
    finally:
        _jit.ENABLED = enabled


def assert_same(fast: pl.FormationOutput, ref: pl.FormationOutput) -> None:
    np.testing.assert_allclose(fast.rates_rad_s, ref.rates_rad_s, rtol=_jit.RTOL, atol=1e-15)
    np.testing.assert_allclose(fast.airspeed_m_s, ref.airspeed_m_s, rtol=_jit.RTOL, atol=1e-15)
    assert (
        fast.rates_rad_s.shape == ref.rates_rad_s.shape and fast.airspeed_m_s.shape == ref.airspeed_m_s.shape
    )
    assert list(fast.diagnostics) == list(ref.diagnostics)
    for key, want in ref.diagnostics.items():
        got = fast.diagnostics[key]
        assert got.dtype == want.dtype and got.shape == want.shape, key
        if want.dtype.kind == "f":
            np.testing.assert_allclose(got, want, rtol=_jit.RTOL, atol=1e-15, err_msg=key)
        else:
            np.testing.assert_array_equal(got, want, err_msg=key)


def compare(x, los, fp, lp, **kw) -> pl.FormationOutput:
    """Kernel (must be taken) vs numpy for one call; returns the numpy output."""
    fast = jf.formation_commands_jit(x, los, fp, lp, **{**DEFAULT_KW, **kw})
    assert fast is not None, "the kernel should cover this call"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's 0/0 in log laws of coincident members
        ref = numpy_commands(x, los, fp, lp, **kw)
    assert_same(fast, ref)
    # and through the public function's dispatch
    assert_same(formation_commands(x, los, fp, lp, **kw), ref)
    return ref


DEFAULT_KW = dict(
    leaders=None,
    slots_m=None,
    obstacles_ned_m=None,
    obstacle_radius_m=None,
    v_ground_ned_m_s=None,
    v_air_ned_m_s=None,
    diagnostics=True,
)


def states(rng: np.random.Generator, n: int, spread: float = 150.0) -> np.ndarray:
    x = np.zeros((n, 12))
    x[:, :2] = rng.uniform(-spread, spread, (n, 2))
    x[:, 2] = -50.0 + rng.uniform(-10, 10, n)
    x[:, 3] = rng.uniform(16, 30, n)
    x[:, 4] = rng.uniform(-0.05, 0.1, n)
    x[:, 5] = rng.uniform(-0.05, 0.05, n)
    x[:, 6] = rng.uniform(-0.6, 0.6, n)
    x[:, 7] = rng.uniform(-0.2, 0.2, n)
    x[:, 8] = rng.uniform(-0.4, 0.4, n) + rng.choice([0.0, math.pi / 2, math.pi], n)
    x[:, 9:] = rng.normal(0, 0.1, (n, 3))
    return x


def random_case(rng: np.random.Generator, n: int):
    """One random call: every option drawn, geometry tight enough that the laws act."""
    x = states(rng, n, float(rng.choice([25.0, 90.0, 300.0])))
    if n > 1 and rng.random() < 0.15:
        x[1, :3] = x[0, :3]  # coincident members
    fpkw = dict(
        repulsion_channel=str(rng.choice(["throttle", "yaw_rate"])),
        enable_repulsion=bool(rng.random() < 0.8),
        enable_attraction=bool(rng.random() < 0.8),
        enable_alignment=bool(rng.random() < 0.8),
        enable_obstacles=bool(rng.random() < 0.85),
        obstacle_avoiders=str(rng.choice(AVOIDERS)),
        slot_frame=str(rng.choice(["ned", "heading"])),
        follower_correction=str(rng.choice(["rate", "waypoint"])),
        follow_leader_speed=bool(rng.random() < 0.5),
        d0_m=float(rng.uniform(20, 60)),
        d_max_m=float(rng.uniform(70, 200)),
        align_radius_m=float(rng.uniform(30, 300)),
        k_th_m_s=float(rng.choice([0.0, 5.0, 20.0])),
        max_repulsion_m_s=float(rng.uniform(1, 10)),
        k_along_1_s=float(rng.choice([0.1, 2.0])),
        max_along_m_s=float(rng.uniform(1, 8)),
        k_cross_rad_s_m=float(rng.choice([2e-3, 0.05])),
        max_cross_rad_s=float(rng.uniform(0.05, 0.3)),
        obstacle_trigger_m=float(rng.uniform(100, 400)),
        rigid_margin_m=float(rng.uniform(0, 40)),
        follower_obstacle_trigger_m=float(rng.uniform(30, 150)),
        airspeed_min_m_s=float(rng.choice([18.0, 24.0])),  # 24: the clip saturates often
        airspeed_max_m_s=float(rng.choice([26.0, 32.0])),
    )
    kind = rng.choice(["none", "index", "chain", "forest"])
    leaders = None
    if kind == "index":
        fpkw["leader_index"] = int(rng.integers(0, n))
    elif kind == "chain":
        leaders = [None, *range(n - 1)]
    elif kind == "forest":
        leaders = [None] + [None if rng.random() < 0.2 else int(rng.integers(0, i)) for i in range(1, n)]
    fp = FormationParams(**fpkw)
    lp = LOSParams(coordinated=bool(rng.random() < 0.7))
    slots = None
    if rng.random() < 0.8:
        slots = rng.uniform(-100, 100, (n, 3)) * [1, 1, 0.1]
        if rng.random() < 0.3:
            slots[rng.random(n) < 0.3] = np.nan  # members that keep no slot
    obstacles = radius = None
    draw = rng.random()
    if draw < 0.75:
        m = int(rng.choice([1, 2, 3, 9, 20]))  # >= 8: numpy's pairwise sum of the turns
        obstacles = np.column_stack([rng.uniform(-400, 400, (m, 2)), -50 + rng.uniform(-60, 60, m)])
        draw_r = rng.random()
        if draw_r < 0.2:
            radius = None
        elif draw_r < 0.5:
            radius = float(rng.uniform(10, 80))
        elif draw_r < 0.8:
            radius = rng.uniform(10, 80, m)
        else:
            radius = list(rng.uniform(10, 80, m))
    elif draw < 0.8:
        obstacles = np.zeros((0, 3))  # empty: as no obstacles
    v_air = velocity_ned_m_s(x)
    v_ground = v_air + rng.normal(0, 5, (n, 3)) * [1, 1, 0.1] if rng.random() < 0.3 else None
    wp = x[:, :3] + np.column_stack([rng.uniform(-1000, 1000, (n, 2)), rng.uniform(-30, 30, n)])
    if rng.random() < 0.2:
        wp[rng.random(n) < 0.3] = np.nan  # no target
    full = not lp.coordinated or bool(rng.random() < 0.5)
    los = los_command(x, wp, lp, airspeed_m_s=25.0, v_ground_ned_m_s=v_ground, v_air_ned_m_s=v_air, full=full)
    tree = leader_tree(n, fp, slots, leaders)
    kw = dict(
        leaders=tree if rng.random() < 0.5 else leaders,
        slots_m=slots,
        obstacles_ned_m=obstacles,
        obstacle_radius_m=radius,
        v_ground_ned_m_s=v_ground,
        v_air_ned_m_s=v_air if rng.random() < 0.7 else None,
        diagnostics=bool(rng.random() < 0.7),
    )
    return x, los, fp, lp, kw


@pytest.mark.parametrize("n", SIZES)
def test_random_calls_match_numpy(n: int) -> None:
    rng = np.random.default_rng(1000 + n)
    laws = 0
    for _ in range(250 if n < 64 else 60):
        x, los, fp, lp, kw = random_case(rng, n)
        ref = compare(x, los, fp, lp, **kw)
        if ref.diagnostics:
            laws |= int(np.bitwise_or.reduce(ref.diagnostics["active_laws"]))
    if n > 1:  # every law acted somewhere (the comparisons above were not all trivial)
        assert laws == pl.LAW_REPULSION | pl.LAW_ATTRACTION | pl.LAW_ALIGNMENT | pl.LAW_OBSTACLE | pl.LAW_SLOT


def formation_scene(n: int, *, heading: float = 0.0):
    """A leader and n - 1 followers in a grid behind it, flying ``heading``, an obstacle ahead."""
    cols = max(1, math.ceil(math.sqrt(n - 1)))
    slots = np.zeros((n, 3))
    for j in range(1, n):
        row, col = divmod(j - 1, cols)
        slots[j] = [-50.0 * (row + 1), 50.0 * (col - (cols - 1) / 2), 0.0]
    c, s = math.cos(heading), math.sin(heading)
    x = np.zeros((n, 12))
    x[:, 0] = slots[:, 0] * c - slots[:, 1] * s
    x[:, 1] = slots[:, 0] * s + slots[:, 1] * c
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    x[:, 8] = heading
    x[1:, :2] += np.random.default_rng(n).normal(0, 3, (n - 1, 2))  # a little off the slots
    ahead = np.array([[180.0 * c - 10.0 * s, 180.0 * s + 10.0 * c, -50.0]])
    wp = x[:, :3] + 2000.0 * np.array([c, s, 0.0])
    return x, slots, ahead, wp


@pytest.mark.parametrize("avoiders", AVOIDERS)
@pytest.mark.parametrize("frame", ["ned", "heading"])
@pytest.mark.parametrize("correction", ["rate", "waypoint"])
@pytest.mark.parametrize("n", SIZES)
def test_formation_near_an_obstacle(avoiders: str, frame: str, correction: str, n: int) -> None:
    """The shipped missions' situation: a leader with followers and an obstacle inside the trigger."""
    x, slots, obstacle, wp = formation_scene(n, heading=0.7)
    fp = FormationParams(
        obstacle_avoiders=avoiders, slot_frame=frame, follower_correction=correction, leader_index=0
    )
    lp = LOSParams()
    for coordinated in (True, False):
        lp = LOSParams(coordinated=coordinated)
        los = los_command(x, wp, lp, airspeed_m_s=25.0, full=not coordinated)
        tree = leader_tree(n, fp, slots)
        for diagnostics in (True, False):
            ref = compare(
                x, los, fp, lp, leaders=tree, slots_m=slots, obstacles_ned_m=obstacle, obstacle_radius_m=40.0,
                diagnostics=diagnostics,
            )  # fmt: skip
    assert ref.diagnostics == {}
    ref = compare(
        x, los, fp, lp, leaders=tree, slots_m=slots, obstacles_ned_m=obstacle, obstacle_radius_m=40.0
    )
    if n > 1:
        assert ref.diagnostics["law_slot"][1:].all()
        assert ref.diagnostics["law_obstacle"][0]  # the leader reacts in every mode here


def test_rigid_plan_with_chains_and_two_formations() -> None:
    """Two roots with their own (chained) followers near several obstacles, wind, heading-frame slots."""
    rng = np.random.default_rng(11)
    n = 9
    leaders = [None, 0, 1, 1, None, 4, 5, 5, None]
    x = states(rng, n, 60.0)
    x[:, 8] = 0.3
    slots = rng.uniform(-60, 60, (n, 3)) * [1, 1, 0.05]
    obstacles = [[150.0, 40.0, -50.0], [120.0, -60.0, -45.0], [260.0, 10.0, -80.0]]
    v_air = velocity_ned_m_s(x)
    v_ground = v_air + np.array([3.0, -4.0, 0.0])
    for frame in ("ned", "heading"):
        fp = FormationParams(obstacle_avoiders="rigid", slot_frame=frame, rigid_margin_m=25.0)
        lp = LOSParams()
        los = los_command(
            x, x[:, :3] + [2000.0, 600.0, 0.0], lp, airspeed_m_s=25.0, v_ground_ned_m_s=v_ground
        )
        for ground in (None, v_ground):
            ref = compare(
                x, los, fp, lp, leaders=leaders, slots_m=slots, obstacles_ned_m=obstacles,
                obstacle_radius_m=[40.0, 30.0, 50.0], v_ground_ned_m_s=ground, v_air_ned_m_s=v_air,
            )  # fmt: skip
            assert ref.diagnostics["law_obstacle"][[0, 4]].any()  # a leader plans around the obstacles


def test_surrounded_leader_takes_the_widest_cone_exit() -> None:
    """Cones that close the whole circle: the leader turns away from the widest cone's obstacle."""
    ring = [[100 * math.cos(a), 100 * math.sin(a), -50.0] for a in np.linspace(0, 2 * math.pi, 7)[:-1]]
    x = np.zeros((2, 12))
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    x[1, 0] = -30.0
    fp = FormationParams(obstacle_avoiders="rigid", leader_index=0)
    lp = LOSParams()
    los = los_command(x, [[1000.0, 0.0, -50.0], [1000.0, 0.0, -50.0]], lp, airspeed_m_s=25.0)
    radii = [60.0, 70.0, 60.0, 60.0, 60.0, 60.0]
    ref = compare(
        x, los, fp, lp, slots_m=[[0, 0, 0], [-30, 0, 0]], obstacles_ned_m=ring, obstacle_radius_m=radii
    )
    assert ref.diagnostics["law_obstacle"][0]


@pytest.mark.parametrize("channel", ["throttle", "yaw_rate"])
def test_edge_geometry(channel: str) -> None:
    """Coincident members, exactly abeam (the repulsion's tie rule), dead ahead, saturated clips."""
    x = np.zeros((4, 12))
    x[:, 2] = -50.0
    x[:, 3] = 25.0
    x[1, :3] = x[0, :3]  # coincident: ln(0) -> the clipped limit
    x[2, 1] = 20.0  # abeam of 0 (rel . v == 0)
    x[3, 0] = 25.0  # dead ahead of 0 and 1
    fp = FormationParams(
        repulsion_channel=channel, k_th_m_s=50.0, max_repulsion_m_s=15.0, airspeed_min_m_s=24.0,
        airspeed_max_m_s=26.0, obstacle_avoiders="all",
    )  # fmt: skip
    for coordinated in (True, False):
        lp = LOSParams(coordinated=coordinated)
        los = los_command(x, x[:, :3] + [500.0, 0.0, 0.0], lp, airspeed_m_s=25.0)
        ref = compare(x, los, fp, lp, obstacles_ned_m=[[40.0, 0.0, -50.0]], obstacle_radius_m=5.0)
        assert ref.diagnostics["law_repulsion"].all()
        assert ref.diagnostics["separation_violation"][:2].all()


def test_nan_member() -> None:
    """A member with a NaN position: NaN propagates the same way (numpy's argmin picks the NaN)."""
    rng = np.random.default_rng(3)
    x = states(rng, 5, 80.0)
    x[2, :3] = np.nan
    fp = FormationParams(leader_index=0, obstacle_avoiders="formation")
    lp = LOSParams()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        los = los_command(x, x[:, :3] + [800.0, 0.0, 0.0], lp, airspeed_m_s=25.0)
    compare(
        x, los, fp, lp, slots_m=rng.uniform(-50, 50, (5, 3)), obstacles_ned_m=[[100.0, 0.0, -50.0]],
        obstacle_radius_m=20.0,
    )  # fmt: skip


def test_missions_defaults_and_single_member() -> None:
    """Default parameter objects (None), a single member (no neighbours), a single (3,) ground velocity."""
    x = states(np.random.default_rng(4), 1)
    los = los_command(x, x[:, :3] + [300.0, 50.0, -5.0])
    compare(x, los, None, None)
    ref = compare(
        x, los, None, None, obstacles_ned_m=[[100.0, 20.0, -50.0]], v_ground_ned_m_s=[20.0, 3.0, 0.0]
    )
    assert ref.diagnostics["nn_index"].tolist() == [-1] and np.isinf(ref.diagnostics["nn_distance_m"]).all()


def test_unsupported_calls_fall_back() -> None:
    """What the kernel does not take returns None, and formation_commands runs the numpy code."""
    x = states(np.random.default_rng(5), 3)
    lp = LOSParams()
    los = los_command(x, x[:, :3] + [300.0, 0.0, 0.0], lp, airspeed_m_s=25.0)
    los.airspeed_m_s = 25.0  # a scalar LOS airspeed
    fp = FormationParams()
    assert jf.formation_commands_jit(x, los, fp, lp, **DEFAULT_KW) is None
    assert_same(formation_commands(x, los, fp, lp), numpy_commands(x, los, fp, lp))
    pure = LOSParams(coordinated=False)
    los = los_command(x, x[:, :3] + [300.0, 0.0, 0.0], pure, airspeed_m_s=25.0)
    los.rates_rad_s = None  # the pure form needs the LOS body rates
    assert jf.formation_commands_jit(x, los, fp, pure, **DEFAULT_KW) is None


def test_tree_and_parameter_caches() -> None:
    """A kept LeaderTree and parameter objects are converted once; new objects are converted afresh."""
    x, slots, obstacle, wp = formation_scene(4)
    fp = FormationParams(leader_index=0)
    lp = LOSParams()
    los = los_command(x, wp, lp, airspeed_m_s=25.0)
    tree = leader_tree(4, fp, slots)
    kw = dict(slots_m=slots, obstacles_ned_m=obstacle)
    compare(x, los, fp, lp, leaders=tree, **kw)
    assert jf._TREES[id(tree)][0]() is tree
    compare(x, los, fp, lp, leaders=tree, **kw)  # from the cache
    other = leader_tree(4, FormationParams(), slots, [None, None, 0, 2])  # a different tree
    compare(x, los, fp, lp, leaders=other, **kw)
    fp2 = FormationParams(leader_index=0, obstacle_avoiders="leader", follower_obstacle_trigger_m=190.0)
    compare(x, los, fp2, lp, leaders=tree, **kw)
    assert jf._PARAMS[(id(fp2), id(lp))][0] is fp2


# --- the scalar helpers against the numpy functions they replace --------------------------------------


def test_wrap_pi_helper() -> None:
    rng = np.random.default_rng(6)
    vals = [
        0.0,
        -0.0,
        math.pi,
        -math.pi,
        3 * math.pi,
        -3 * math.pi,
        2 * math.pi,
        -2 * math.pi,
        1e300,
        math.inf,
    ]
    vals += [math.nan, float(np.nextafter(math.pi, 4.0)), float(np.nextafter(-math.pi, -4.0))]
    vals += list(rng.uniform(-50, 50, 2000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        want = wrap_pi(np.array(vals))
    got = np.array([jf._wrap_pi(v) for v in vals])
    np.testing.assert_array_equal(got, want)


def test_pairwise_sum_helper() -> None:
    """numpy's pairwise sum, also past its 128-term blocks (many obstacles)."""
    rng = np.random.default_rng(7)
    for n in [*range(0, 140), 255, 256, 257, 1000, 4099]:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n)
        np.testing.assert_allclose(0.0 + jf._pairwise_sum(a, 0, n), a.sum(), rtol=_jit.RTOL, atol=1e-15)


def test_alignment_sum_helper() -> None:
    """The alignment's ``near @ sin(chi)``: the BLAS blocking of every remainder of N mod 4."""
    rng = np.random.default_rng(8)
    for n in [*range(1, 20), 31, 64, 65, 66, 67]:
        for _ in range(5):
            dist = rng.uniform(0, 100, (n, n))
            u, v = rng.normal(size=n) * 10.0 ** rng.integers(-4, 4, size=n), rng.normal(size=n)
            near = dist < 60.0
            want_u, want_v = near @ u, near @ v
            for i in range(n):
                got_u, got_v = jf._gemv_rows(dist, i, 60.0, u, v)
                np.testing.assert_allclose([got_u, got_v], [want_u[i], want_v[i]], rtol=_jit.RTOL, atol=1e-15)


def test_clear_course_helper() -> None:
    # dead centre (a tie: turn right), overlapping cones, across +-pi
    for chi, bearing, half in [
        (0.0, [0.0], [0.3]),
        (0.25, [0.25], [0.5]),
        (0.15, [-0.1, 0.35], [0.3, 0.2]),
        (math.pi - 0.05, [-math.pi + 0.1], [0.3]),
    ]:
        b, h = np.array(bearing), np.array(half)
        assert jf._clear_course(chi, b, h, b.size, np.empty(b.size), np.empty(b.size)) == clear_course(
            chi, b, h
        )
    rng = np.random.default_rng(9)
    blocked = closed = 0
    for _ in range(3000):
        c = int(rng.integers(1, 12))
        bearing = rng.uniform(-4, 4, c)
        half = rng.uniform(-0.5, 1.6, c)
        half[rng.random(c) < 0.2] = -1.0  # empty cones
        chi = float(rng.uniform(-4, 4))
        want = clear_course(chi, bearing, half)
        got = jf._clear_course(chi, bearing, half, c, np.empty(c), np.empty(c))
        assert got[1] == want[1]
        np.testing.assert_allclose(got[0], want[0], rtol=_jit.RTOL, atol=1e-15)
        blocked += want[1]
        closed += any(abs(wrap_pi(want[0] - b - math.pi)) < 1e-12 for b in bearing)
    assert blocked > 1000 and closed > 50
