"""Classical baseline autopilots and the shared airspeed loop, on the twin."""

import numpy as np
import pytest

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.control import AirspeedPI, ClassicalAttitude, ClassicalRate, Reference, make_controller
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import BETA, PHI, THETA, VT

ENV = Environment(h_ref_m=1000.0)
DT = 0.005


@pytest.fixture(scope="module")
def trim25(params):
    return trim(TwinBackend(1, env=ENV, params=params), 25.0)


def _fly(ctrl, params, trim25, ref, n_steps, n_members=1):
    backend = TwinBackend(n_members, DT, env=ENV, params=params)  # AB2, one-step latency
    x0, u0 = np.tile(trim25.state(), (n_members, 1)), np.tile(trim25.command(), (n_members, 1))
    x = backend.reset(x0, u0).copy()
    ctrl.reset(x0, u0)
    xs, us = [x.copy()], []
    for k in range(n_steps):
        u, _ = ctrl.step(k * DT, x, ref)
        x = backend.step(u).copy()
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us)


def test_at_trim_the_command_is_the_trim_command(params, trim25):
    ref_att = Reference(
        airspeed_m_s=np.array([25.0]), attitude_rad=np.array([[0.0, trim25.theta_rad, trim25.beta_rad]])
    )
    ref_rate = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.zeros((1, 1, 3)))
    for ctrl, ref in ((ClassicalAttitude(params=params), ref_att), (ClassicalRate(params=params), ref_rate)):
        ctrl.reset(trim25.state(), trim25.command())
        u, info = ctrl.step(0.0, trim25.state(), ref)
        assert np.allclose(u[0], trim25.command(), rtol=0, atol=1e-15)
        assert np.all(info.status == -1)


def test_classical_attitude_holds_the_paper_set_point(params, trim25):
    target = np.array([0.2, 0.1, 0.0])
    ctrl = make_controller("classical", params=params, env=ENV, dt_s=DT, n_members=1)
    ref = Reference(airspeed_m_s=np.array([25.0]), attitude_rad=target[None, :])
    xs, us = _fly(ctrl, params, trim25, ref, 1600)
    err = xs[:, 0, [PHI, THETA, BETA]] - target
    assert np.max(np.abs(err[int(6.0 / DT) :])) < 0.01
    assert np.abs(xs[-1, 0, VT] - 25.0) < 0.5
    lo, hi = params.limit_arrays()
    assert np.all(us >= np.array(lo)) and np.all(us <= np.array(hi))


def test_classical_rate_tracks_steps_on_each_axis(params, trim25):
    """Member i steps axis i; the PI loops rise like a 0.05 s lag and settle within 8 % in a second.

    (A constant q or r makes the aircraft loop or turn, so the static pitch and
    yaw stiffness build up a ramp disturbance that a PI loop follows with a lag.)
    """
    amp = np.array([0.2, 0.1, 0.1])
    ctrl = make_controller("classical_rate", params=params, env=ENV, dt_s=DT, n_members=3)
    ref = Reference(airspeed_m_s=np.full(3, 25.0), rates_rad_s=np.diag(amp)[:, None, :])
    xs, _ = _fly(ctrl, params, trim25, ref, 300, n_members=3)
    t = np.arange(xs.shape[0]) * DT
    for i in range(3):
        y = xs[:, i, 9 + i] / amp[i]
        assert t[np.argmax(y > 0.63)] < 0.08  # fast, like a 0.05 s lag
        assert np.all(np.abs(y[t >= 0.3] - 1.0) < 0.2)
        assert np.all(np.abs(y[t >= 1.0] - 1.0) < 0.08)


def test_surfaces_stay_in_limits_and_integrators_do_not_wind_up(params, trim25):
    ctrl = ClassicalRate(params=params)
    ctrl.reset(trim25.state(), trim25.command())
    x = trim25.state()
    big = Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.array([[[50.0, 50.0, 50.0]]]))
    for k in range(400):  # hold a huge error on a frozen state: surfaces pinned at the limits
        u, _ = ctrl.step(k * DT, x, big)
    lo, hi = params.limit_arrays()
    assert np.allclose(u[0, :3], [hi[0], lo[1], lo[2]])  # elevator and rudder gains are negative
    # Once the error vanishes, the surfaces leave the limits at once (no stored windup).
    u, _ = ctrl.step(2.0, x, Reference(airspeed_m_s=np.array([25.0]), rates_rad_s=np.zeros((1, 1, 3))))
    assert np.all(np.abs(u[0, :3]) < 0.6 * hi[0])


def test_airspeed_pi_matches_hand_computed_values():
    pi = AirspeedPI(dt_s=0.01, n_members=2, kp_s_m=0.1, ki_1_m=0.05)
    pi.reset(np.array([0.5, 0.95]))
    vt = np.array([24.0, 20.0])
    ref = np.array([25.0, 25.0])
    for _ in range(10):
        thr = pi.step(vt, ref)
    # Member 0: 0.5 + 0.1 * 1 + 0.05 * (10 * 0.01 * 1) after 10 steps.
    assert thr[0] == pytest.approx(0.5 + 0.1 + 0.05 * 0.1, abs=1e-15)
    # Member 1 is saturated at full throttle from the first step: its integrator stays empty.
    assert thr[1] == 1.0
    thr = pi.step(np.array([25.0, 25.0]), ref)
    assert thr[1] == pytest.approx(0.95, abs=1e-15)


@pytest.mark.parametrize("bad", [{"dt_s": 0.0}, {"kp_s_m": float("nan")}, {"ki_1_m": -1.0}])
def test_airspeed_pi_rejects_bad_settings(bad):
    kw = {"dt_s": 0.01} | bad
    with pytest.raises(ValueError):
        AirspeedPI(**kw)
