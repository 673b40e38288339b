"""The twin in moving air: steady-wind drift, the wind-rate terms, turbulence on the damping, replay."""

import numpy as np
import pytest

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.model.environment import (
    AirSample,
    GustSpec,
    RecordedAir,
    TurbulenceSection,
    WindField,
    WindSection,
    air_config,
)
from uav_jsbsim.model.twin import Environment, aero_forces_moments, derivatives
from uav_jsbsim.state import VT, P, R, velocity_ned_m_s

ENV = Environment(h_ref_m=1000.0)
DT = 0.005


@pytest.fixture(scope="module")
def trimmed(params):
    tr = trim(TwinBackend(1, env=ENV, params=params), 25.0)
    return tr.state(psi_rad=0.4), tr.command()


def _doublets(u0, n):
    u = np.tile(u0, (n, 1))
    k = np.arange(n) * DT
    u[(k >= 0.5) & (k < 1.0), 0] += 0.05
    u[(k >= 1.0) & (k < 1.5), 0] -= 0.05
    u[(k >= 2.0) & (k < 2.5), 1] += 0.03
    return u


def _fly(backend, x0, u0, commands):
    out = [backend.reset(x0, u0)[0].copy()]
    winds = [backend.wind_ned_m_s[0]]
    for u in commands:
        out.append(backend.step(u[None])[0].copy())
        winds.append(backend.wind_ned_m_s[0])
    return np.array(out), np.array(winds)


def test_steady_wind_drifts_the_track_by_wind_times_time(params, trimmed):
    x0, u0 = trimmed
    commands = _doublets(u0, 800)
    wind = WindSection(speed_m_s=8.0, from_deg=315.0)
    still, _ = _fly(TwinBackend(1, DT, params=params, env=ENV), x0, u0, commands)
    moving, winds = _fly(
        TwinBackend(1, DT, params=params, env=ENV, air=air_config(wind, 0, 1)), x0, u0, commands
    )
    # The air-relative motion is that of still air, to the bit (Galilean invariance) ...
    np.testing.assert_array_equal(moving[:, 3:], still[:, 3:])
    # ... and the ground track drifts by the wind times the time.
    t = np.arange(len(still)) * DT
    w = np.array(wind.steady_ned_m_s)
    np.testing.assert_allclose(moving[:, :3] - still[:, :3], t[:, None] * w, atol=1e-9)
    np.testing.assert_allclose(winds, np.tile(w, (len(t), 1)))


def _ground_velocity(x, air):
    return velocity_ned_m_s(x) + air.wind_ned_m_s


def test_wind_rate_terms_keep_the_inertial_acceleration(params, trimmed):
    """d/dt (air-relative velocity over NED) + dW/dt is the still-air acceleration, whatever dW/dt."""
    x0, u0 = trimmed
    rng = np.random.default_rng(4)
    x = np.tile(x0, (3, 1))
    x[:, 3] += rng.uniform(-3, 3, 3)
    x[:, 4:9] += rng.uniform(-0.2, 0.2, (3, 5))
    x[:, 9:] = rng.uniform(-0.5, 0.5, (3, 3))
    u = np.tile(u0, (3, 1))
    still = AirSample.still(3)
    moving = AirSample(rng.normal(0, 5, (3, 3)), np.zeros((3, 3)), rng.normal(0, 3, (3, 3)))

    def velocity_rate(air):  # central differences of the NED air velocity along x_dot
        xd = derivatives(x, u, params, ENV, air=air)
        h = 1e-6
        return (velocity_ned_m_s(x + h * xd) - velocity_ned_m_s(x - h * xd)) / (2 * h), xd

    a_still, xd_still = velocity_rate(still)
    a_moving, xd_moving = velocity_rate(moving)
    np.testing.assert_allclose(a_moving + moving.wind_rate_ned_m_s2, a_still, atol=1e-6)
    # Only V_T, alpha, beta and the position rates change; the position by the wind.
    np.testing.assert_array_equal(xd_moving[:, 6:], xd_still[:, 6:])
    np.testing.assert_allclose(xd_moving[:, :3] - xd_still[:, :3], moving.wind_ned_m_s, atol=1e-12)
    # Also member by member (the few-member path) and on arrays (the many-member path) alike.
    many = np.tile(x, (3, 1))
    parts = (moving.wind_ned_m_s, moving.turbulence_pqr_rad_s, moving.wind_rate_ned_m_s2)
    air_many = AirSample(*(np.tile(a, (3, 1)) for a in parts))
    xd_many = derivatives(many, np.tile(u, (3, 1)), params, ENV, air=air_many)
    np.testing.assert_allclose(xd_many[:3], xd_moving, rtol=1e-12, atol=1e-12)


def test_turbulence_rates_act_on_the_aerodynamic_damping_only(params, trimmed):
    x0, u0 = trimmed
    x = np.tile(x0, (2, 1))
    x[:, P:] = [[0.3, -0.1, 0.2], [-0.2, 0.15, -0.1]]
    u = np.tile(u0, (2, 1))
    pqr_t = np.array([[0.05, 0.02, -0.04], [-0.03, 0.06, 0.01]])
    air = AirSample(np.zeros((2, 3)), pqr_t)
    xd = derivatives(x, u, params, ENV, air=air)
    # Expected: aero forces and moments at the air-relative rates, rigid-body dynamics at the body rates.
    x_aero = x.copy()
    x_aero[:, P:] -= pqr_t
    rho = ENV.atmosphere.density_kg_m3(ENV.altitude_m(x[:, 2]))
    _, _, moments = aero_forces_moments(x_aero, u, params, rho)
    # Euler's equations J w' = M - w x J w, solved here with the inertia matrix itself
    jx, jy, jz, jxz = params.Jx_kg_m2, params.Jy_kg_m2, params.Jz_kg_m2, params.Jxz_kg_m2
    inertia = np.array([[jx, 0.0, -jxz], [0.0, jy, 0.0], [-jxz, 0.0, jz]])
    for i in range(2):
        w = x[i, P : R + 1]
        w_dot = np.linalg.solve(inertia, moments[i] - np.cross(w, inertia @ w))
        np.testing.assert_allclose(xd[i, P : R + 1], w_dot, rtol=1e-10, atol=1e-12)
    # The force equations see CL_q q_aero: V_T and alpha rates differ from still air, Euler rates do not.
    xd_still = derivatives(x, u, params, ENV)
    assert np.all(np.abs(xd[:, 4] - xd_still[:, 4]) > 1e-5)
    np.testing.assert_array_equal(xd[:, 6:9], xd_still[:, 6:9])


def _rk4_in_continuous_air(x0, u0, commands, params, field, dt):
    """RK4 with the air (wind and its rate along the path) evaluated at every stage."""

    def f(t, x, u):
        wind = field.mean_wind_ned(t, x)
        path = np.zeros_like(x)  # the position's rate: the ground velocity
        path[:, :3] = velocity_ned_m_s(x) + wind
        h = 1e-6  # the wind's rate along the path, central differences in time and position
        rate = (field.mean_wind_ned(t + h, x + h * path) - field.mean_wind_ned(t - h, x - h * path)) / (2 * h)
        return derivatives(x, u, params, ENV, air=AirSample(wind, np.zeros((1, 3)), rate))

    x = x0[None].copy()
    out = [x[0].copy()]
    u_active = u0[None]
    for k, u in enumerate(commands):
        t = k * dt
        k1 = f(t, x, u_active)
        k2 = f(t + dt / 2, x + dt / 2 * k1, u_active)
        k3 = f(t + dt / 2, x + dt / 2 * k2, u_active)
        k4 = f(t + dt, x + dt * k3, u_active)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        u_active = u[None]  # the backends' one-step input latency
        out.append(x[0].copy())
    return np.array(out)


@pytest.mark.parametrize("gust", [
    GustSpec(start_s=0.5, rise_s=0.6, hold_s=0.4, decay_s=0.8, speed_m_s=6.0, from_deg=250.0),
    GustSpec(start_s=0.5, rise_s=0.5, hold_s=0.5, decay_s=0.5, ned_m_s=(0.0, 0.0, -3.0)),
])  # fmt: skip
def test_sampled_air_converges_to_the_continuous_wind_rate_model(params, trimmed, gust):
    """The backend's per-step air (JSBSim's way) and the continuous dW/dt terms fly the same gust."""
    x0, u0 = trimmed
    wind = WindSection(speed_m_s=5.0, from_deg=20.0, gusts=(gust,))
    errors = []
    for dt in (0.004, 0.002):
        n = round(3.0 / dt)
        commands = np.tile(u0, (n, 1))
        cfg = air_config(wind, 0, 1)
        backend = TwinBackend(1, dt, params=params, env=ENV, integrator="rk4", air=cfg)
        sampled, _ = _fly(backend, x0, u0, commands)
        field = WindField(cfg, wingspan_m=params.b_m, h_ref_m=ENV.h_ref_m, dt_s=dt)
        continuous = _rk4_in_continuous_air(x0, u0, commands, params, field, dt)
        errors.append(np.abs(sampled - continuous).max(axis=0))
    # The gust moved the aircraft: 6 m/s of crosswind or 3 m/s of updraft.
    assert np.ptp(sampled[:, VT]) > 0.5 or np.ptp(sampled[:, 4]) > 0.05
    e_coarse, e_fine = errors
    assert e_fine[VT] < 5e-3 and e_fine[4] < 1.5e-3 and e_fine[5] < 1.5e-3 and np.max(e_fine[:3]) < 5e-3
    # First order in the step: halving it halves the difference.
    assert e_fine[VT] / e_coarse[VT] == pytest.approx(0.5, abs=0.1)
    assert np.max(e_fine[:3]) / np.max(e_coarse[:3]) == pytest.approx(0.5, abs=0.1)


def test_twin_field_is_seeded_per_member_and_replay_reproduces_it(params, trimmed):
    x0, u0 = trimmed
    wind = WindSection(
        speed_m_s=6.0,
        from_deg=90.0,
        turbulence=TurbulenceSection(model="milspec", severity="light", field="independent"),
    )
    xs = np.tile(x0, (2, 1))
    xs[1, 1] = 50.0
    commands = np.tile(u0, (400, 2, 1))

    def fly(backend):
        states, winds, rates = [backend.reset(xs, np.tile(u0, (2, 1))).copy()], [backend.wind_ned_m_s], []
        rates.append(backend.turbulence_pqr_rad_s)
        for u in commands:
            states.append(backend.step(u).copy())
            winds.append(backend.wind_ned_m_s)
            rates.append(backend.turbulence_pqr_rad_s)
        return np.array(states), np.array(winds), np.array(rates)

    a = fly(TwinBackend(2, DT, params=params, env=ENV, air=air_config(wind, 7, 2)))
    b = fly(TwinBackend(2, DT, params=params, env=ENV, air=air_config(wind, 7, 2)))
    c = fly(TwinBackend(2, DT, params=params, env=ENV, air=air_config(wind, 8, 2)))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[1], c[1])
    assert not np.allclose(a[1][:, 0], a[1][:, 1])  # the two members feel different turbulence
    assert np.std(a[1][:, :, 2]) > 0.05 and np.std(a[2]) > 1e-3  # it moves
    # A replay of the recorded air flies the same trajectory.
    replay = fly(TwinBackend(2, DT, params=params, env=ENV, air=RecordedAir(a[1], a[2])))
    np.testing.assert_array_equal(replay[0], a[0])
