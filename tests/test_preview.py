"""Path preview: the guidance rolled forward on a kinematic model (FormationGuidance.preview_rates)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_jsbsim.guidance.los import LOSParams
from uav_jsbsim.guidance.pipeline import FormationGuidance, FormationParams, kinematic_step
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.state import PHI, POS, PSI, THETA, velocity_ned_m_s

QUIET = dict(enable_repulsion=False, enable_attraction=False, enable_alignment=False)


def north(pos, psi=0.0) -> np.ndarray:
    x = np.zeros((len(pos), 12))
    x[:, :3] = pos
    x[:, 3] = 25.0
    x[:, 8] = psi
    return x


def turn_east(east_m: float = 1000.0, **kw) -> FormationGuidance:
    """Flying north to (200, 0), then east: the switch comes 30 m before the waypoint."""
    return FormationGuidance(
        WaypointManager([[(200.0, 0.0, -50.0), (200.0, east_m, -50.0)]]),
        LOSParams(**kw),
        FormationParams(),
        airspeed_m_s=25.0,
    )


def test_known_turn_enters_the_horizon_before_the_switch() -> None:
    guid = turn_east()
    x = north([(120.0, 0.0, -50.0)])
    now = guid.step(0.0, x)
    ts, h = 0.01, 300
    preview = guid.preview_rates(0.0, x, h, ts)
    assert preview.shape == (1, h + 1, 3)
    np.testing.assert_array_equal(preview[:, 0], now.rates_rad_s)
    # straight and level at 25 m/s: the 30 m acceptance sphere is reached after 50 m, at t = 2.0 s
    t = np.arange(h + 1) * ts
    before, after = t < 2.0 - ts, t > 2.0 + ts
    assert np.abs(preview[0, before]).max() < 1e-9  # wings level until then
    assert preview[0, after, 0][0] > 0.95 * LOSParams().rate_limit_rad_s[0]  # a full right roll
    assert np.all(preview[0, after & (t < 2.3), 0] > 0.5)


def test_preview_does_not_change_the_flight() -> None:
    """Interleaving previews (with switches in them) changes neither the commands nor the records."""
    a, b = turn_east(400.0, altitude_hold=True), turn_east(400.0, altitude_hold=True)
    xa = north([(0.0, 0.0, -40.0)])
    xb = xa.copy()
    dt = 0.1
    for k in range(int(25 / dt)):
        oa, ob = a.step(k * dt, xa), b.step(k * dt, xb)
        np.testing.assert_array_equal(oa.rates_rad_s, ob.rates_rad_s)
        np.testing.assert_array_equal(oa.airspeed_m_s, ob.airspeed_m_s)
        if k % 3 == 0:
            b.preview_rates(k * dt, xb, 200, 0.01)
        xa = kinematic_step(xa, oa.rates_rad_s, dt)
        xb = kinematic_step(xb, ob.rates_rad_s, dt)
    assert a.waypoints.index[0] == 2  # both waypoints were passed
    for name in ("reached_time_s", "miss_distance_m", "closest_time_s"):
        np.testing.assert_array_equal(getattr(a.waypoints, name), getattr(b.waypoints, name))
    np.testing.assert_array_equal(a.altitude_hold.integral_m_s, b.altitude_hold.integral_m_s)


def test_column_zero_without_a_step_first() -> None:
    guid, ref = turn_east(), turn_east()
    x = north([(100.0, 3.0, -52.0)], psi=0.1)
    preview = guid.preview_rates(0.0, x, 10, 0.005)
    np.testing.assert_array_equal(preview[:, 0], ref.step(0.0, x).rates_rad_s)
    np.testing.assert_array_equal(guid.preview_rates(0.0, x, 0, 0.005), preview[:, :1])
    assert guid.waypoints.index[0] == 0 and guid._last_t is None


def reference_flight(guid: FormationGuidance, x: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Independent closed loop: guidance every 20 ms, RK4 Euler kinematics at 2 ms, rates tracked."""

    def deriv(xx: np.ndarray, w: np.ndarray) -> np.ndarray:
        p, q, r = w.T
        phi, th = xx[:, PHI], xx[:, THETA]
        d = np.zeros_like(xx)
        d[:, PHI] = p + (q * np.sin(phi) + r * np.cos(phi)) * np.tan(th)
        d[:, THETA] = q * np.cos(phi) - r * np.sin(phi)
        d[:, PSI] = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th)
        d[:, POS] = velocity_ned_m_s(xx)
        return d

    times, cmds = [], []
    t, h = 0.0, 0.002
    while t <= t_end + 1e-9:
        w = guid.step(t, x).rates_rad_s
        times.append(t)
        cmds.append(w)
        for _ in range(10):
            k1 = deriv(x, w)
            k2 = deriv(x + 0.5 * h * k1, w)
            k3 = deriv(x + 0.5 * h * k2, w)
            k4 = deriv(x + h * k3, w)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = round(t + 0.02, 9)
    return np.asarray(times), np.asarray(cmds)


@pytest.mark.parametrize("step_s, tol", [(0.02, 0.01), (0.25, 0.12)])
def test_preview_follows_the_closed_loop_through_the_turn(step_s: float, tol: float) -> None:
    """The 1.5 s preview matches a finely integrated flight of the same laws, switch included.

    Evaluated at the guidance rate (20 ms) the roll-out is the flight itself; at
    the default 0.25 s the roll-in after the switch (p decays as exp(-2 t)) is
    resolved coarsely, the lead-up to the switch still exactly.
    """
    x = north([(150.0, -5.0, -50.0)], psi=0.05)
    t_ref, w_ref = reference_flight(turn_east(), x.copy(), 1.5)
    preview = turn_east().preview_rates(0.0, x, 75, 0.02, step_s=step_s)[0]
    np.testing.assert_allclose(t_ref, np.arange(76) * 0.02)
    t_switch = t_ref[np.flatnonzero(np.abs(w_ref[:, 0, 0]) > 0.5)[0]]
    assert 0.5 < t_switch < 1.2  # the switch is inside the horizon
    near = np.abs(t_ref - t_switch) <= 0.03  # the step itself is resolved to a sample either way
    err = np.abs(preview - w_ref[:, 0])[~near]
    assert err.max() < tol, err.max()  # rad/s, against commands of up to 1 rad/s
    before = t_ref < t_switch - 0.03
    assert np.abs(preview[before] - w_ref[before, 0]).max() < 0.01


def test_obstacle_turn_enters_the_horizon_before_the_trigger() -> None:
    """A formation law event (the 250 m obstacle trigger, rigid avoidance) is previewed too."""
    fp = FormationParams(**QUIET, obstacle_avoiders="rigid", follower_correction="waypoint")
    guid = FormationGuidance(
        WaypointManager([[(3000.0, 0.0, -50.0)], [(3000.0, 50.0, -50.0)]]),
        LOSParams(),
        fp,
        leaders=(None, 0),
        slots_m=[[0, 0, 0], [0, 50, 0]],
        obstacles_ned_m=[[530.0, 0.0, -50.0]],
        obstacle_radius_m=60.0,
        airspeed_m_s=25.0,
    )
    x = north([(0.0, 0.0, -50.0), (0.0, 50.0, -50.0)])
    now = guid.step(0.0, x)
    preview = guid.preview_rates(0.0, x, 200, 0.01)
    assert np.abs(now.rates_rad_s).max() < 1e-9  # 530 m away: nothing yet
    t = np.arange(201) * 0.01
    # the leader comes within 250 m of the obstacle after 280 m = 11.2 s: beyond this horizon
    assert np.abs(preview[:, t < 2.0]).max() < 1e-9
    x[:, 0] += 250.0  # now 30 m (1.2 s) before the trigger
    now = guid.step(10.0, x)
    preview = guid.preview_rates(10.0, x, 200, 0.01)
    assert np.abs(now.rates_rad_s).max() < 1e-9
    # the leader rolls at 1.2 s (toward the side that clears both slots); a law's trigger, unlike a
    # waypoint switch, is resolved to the roll-out's 0.25 s grid (linear between its points)
    p_lead = preview[0, :, 0]
    assert np.abs(p_lead[t < 1.2 - 0.25 - 0.01]).max() < 1e-9
    assert np.abs(p_lead[(t > 1.2) & (t < 1.6)]).max() > 0.3


@pytest.mark.parametrize(
    "kwargs, match", [({"n_steps": -1}, "n_steps"), ({"n_steps": 2.5}, "n_steps"), ({"ts_s": 0.0}, "ts_s")]
)
def test_preview_arguments_checked(kwargs: dict, match: str) -> None:
    args = {"n_steps": 10, "ts_s": 0.005} | kwargs
    with pytest.raises(ValueError, match=match):
        turn_east().preview_rates(0.0, north([(0.0, 0.0, -50.0)]), **args)
    guid = turn_east()
    with pytest.raises(ValueError, match=match):  # refused before the step: nothing advanced
        guid.step_and_preview(0.0, north([(190.0, 0.0, -50.0)]), **args)
    assert guid.waypoints.index[0] == 0 and guid._last_t is None


def test_step_and_preview_is_the_step_then_the_preview() -> None:
    """The one call the run makes per guidance tick gives the two calls' numbers, switches included.

    Through both waypoints with the altitude hold on: the same commands, diagnostics and previews,
    tick after tick, and the same waypoint records at the end (the state the step leaves is the
    one the preview starts from, and the preview writes none of it).
    """
    a, b = turn_east(400.0, altitude_hold=True), turn_east(400.0, altitude_hold=True)
    x, dt, h, ts = north([(0.0, 0.0, -40.0)]), 0.1, 150, 0.01
    switch_seen = False
    for k in range(int(25 / dt)):
        oa = a.step(k * dt, x)
        pa = a.preview_rates(k * dt, x, h, ts)
        ob, pb = b.step_and_preview(k * dt, x, h, ts)
        np.testing.assert_array_equal(pb, pa)
        np.testing.assert_array_equal(pb[:, 0], ob.rates_rad_s)
        np.testing.assert_array_equal(ob.rates_rad_s, oa.rates_rad_s)
        np.testing.assert_array_equal(ob.airspeed_m_s, oa.airspeed_m_s)
        da, db = dict(oa.diagnostics), dict(ob.diagnostics)
        assert da.keys() == db.keys()
        for name in da:
            np.testing.assert_array_equal(db[name], da[name], err_msg=name)
        switch_seen |= bool(np.abs(pb[0, :, 0] - pb[0, 0, 0]).max() > 0.5)  # a roll ahead in the horizon
        x = kinematic_step(x, ob.rates_rad_s, dt)
    assert switch_seen and b.waypoints.index[0] == 2
    for name in ("reached_time_s", "miss_distance_m", "closest_time_s"):
        np.testing.assert_array_equal(getattr(b.waypoints, name), getattr(a.waypoints, name))
    np.testing.assert_array_equal(b.altitude_hold.integral_m_s, a.altitude_hold.integral_m_s)


def test_kinematic_step_coordinated_turn() -> None:
    """Held coordinated-turn rates at 30 deg bank: heading rate g tan(phi) / V, altitude kept to 1 m."""
    from uav_jsbsim.model.atmosphere import G0_M_S2

    phi, v = math.radians(30.0), 25.0
    psi_dot = G0_M_S2 * math.tan(phi) / v
    x = north([(0.0, 0.0, -50.0)])
    x[0, PHI] = phi
    w = np.array([[0.0, psi_dot * math.sin(phi), psi_dot * math.cos(phi)]])
    for _ in range(100):
        x = kinematic_step(x, w, 0.1)
    assert x[0, PSI] == pytest.approx(10.0 * psi_dot, rel=1e-9)
    radius = v / psi_dot
    np.testing.assert_allclose(
        x[0, :2], [radius * math.sin(10 * psi_dot), radius * (1 - math.cos(10 * psi_dot))], rtol=1e-3
    )
    assert abs(x[0, 2] + 50.0) < 1.0
