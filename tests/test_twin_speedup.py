"""Invariants of the twin's fast paths (no JSBSim, no frozen reference numbers).

The twin evaluates its equations on (N,) arrays, or member by member on numpy
scalars for a few members; the onboard model's affine decomposition uses a
basis evaluated once on N rows; the atmosphere has a single-layer fast path.
All of them perform the same floating-point operations in the same order, so
the tests below demand exact equality between paths, not closeness. Agreement
with JSBSim itself is tested in test_aircraft_model.py and test_crosscheck.py.
"""

import gc

import numpy as np
import pytest

from uav_jsbsim.control.onboard import OnboardModel
from uav_jsbsim.model import twin
from uav_jsbsim.model.atmosphere import R_AIR_J_KG_K, StandardAtmosphere, geopotential_altitude_m
from uav_jsbsim.model.twin import (
    Environment,
    aero_forces_moments,
    angular_acceleration_basis,
    clip_command,
    derivatives,
    rate_dynamics,
)
from uav_jsbsim.state import (
    ALPHA,
    BETA,
    PHI,
    PSI,
    THETA,
    VT,
    P,
    Q,
    R,
    Z,
    body_velocity_m_s,
    dcm_body_to_ned,
    velocity_ned_m_s,
)

ENVS = [Environment(), Environment(h_ref_m=500.0, temperature_offset_K=15.0)]


def _conditions(n, seed):
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 12))
    x[:, 0:2] = rng.uniform(-2000, 2000, (n, 2))
    x[:, Z] = rng.uniform(-500, 500, n)
    x[:, VT] = rng.uniform(12, 40, n)
    x[:, ALPHA] = rng.uniform(-0.3, 0.6, n)  # includes the stall region
    x[:, BETA] = rng.uniform(-0.3, 0.3, n)
    x[:, PHI] = rng.uniform(-1.2, 1.2, n)
    x[:, THETA] = rng.uniform(-0.8, 0.8, n)
    x[:, PSI] = rng.uniform(-3, 3, n)
    x[:, P : R + 1] = rng.uniform(-2, 2, (n, 3))
    u = np.column_stack([rng.uniform(-0.7, 0.7, (n, 3)), rng.uniform(-0.2, 1.2, n)])  # some beyond limits
    return x, u


def _per_member(params, n, seed):
    rng = np.random.default_rng(seed)
    return params.replace(
        Cl_da=params.Cl_da * rng.uniform(0.8, 1.2, n),
        Jx_kg_m2=params.Jx_kg_m2 * rng.uniform(0.9, 1.1, n),
        mass_kg=params.mass_kg * rng.uniform(0.9, 1.1, n),
        Cm_de=params.Cm_de * rng.uniform(0.8, 1.2, n),
    )


@pytest.mark.parametrize("env", ENVS)
@pytest.mark.parametrize("n", [2, 3, 4, 5, 9, 50])
def test_derivatives_of_a_batch_equal_each_member_alone(params, env, n):
    # Up to 4 members run member by member on numpy scalars, more on arrays: the same bits.
    x, u = _conditions(n, seed=n)
    batch = derivatives(x, u, params, env)
    assert batch.shape == (n, 12) and batch.flags.c_contiguous
    for i in range(n):
        np.testing.assert_array_equal(derivatives(x[i : i + 1], u[i : i + 1], params, env)[0], batch[i])
    # The array path on a single member (a per-member parameter forces it) agrees too.
    one = params.replace(Cl_da=np.array([params.Cl_da]))
    np.testing.assert_array_equal(derivatives(x[:1], u[:1], one, env)[0], batch[0])


def test_per_member_parameters_equal_separate_parameter_sets(params):
    n = 6
    x, u = _conditions(n, seed=1)
    varied = _per_member(params, n, seed=2)
    batch = derivatives(x, u, varied, ENVS[0])
    for i in range(n):
        single = params.replace(
            Cl_da=float(varied.Cl_da[i]),
            Jx_kg_m2=float(varied.Jx_kg_m2[i]),
            mass_kg=float(varied.mass_kg[i]),
            Cm_de=float(varied.Cm_de[i]),
        )
        np.testing.assert_array_equal(derivatives(x[i : i + 1], u[i : i + 1], single, ENVS[0])[0], batch[i])


@pytest.mark.parametrize("n", [1, 3, 20])
def test_derivatives_are_the_public_building_blocks_composed(params, n):
    env = ENVS[1]
    x, u = _conditions(n, seed=3)
    uc = clip_command(u, params)
    np.testing.assert_array_equal(uc, np.clip(u, *params.limit_arrays()))
    rho = env.atmosphere.density_kg_m3(env.altitude_m(x[:, Z]))
    xdot = derivatives(x, u, params, env)
    np.testing.assert_array_equal(derivatives(x, u, params, env, rho=rho), xdot)
    np.testing.assert_array_equal(derivatives(x, uc, params, env), xdot)  # clipping is idempotent
    thrust, _, m_b = aero_forces_moments(x, uc, params, rho)
    np.testing.assert_array_equal(rate_dynamics(x, m_b, params), xdot[:, 9:12])
    # Navigation equation: the body velocity rotated by the DCM, as einsum computes it.
    v_ned = np.einsum("nij,nj->ni", dcm_body_to_ned(x[:, PHI], x[:, THETA], x[:, PSI]), body_velocity_m_s(x))
    np.testing.assert_array_equal(xdot[:, 0:3], v_ned)
    np.testing.assert_array_equal(velocity_ned_m_s(x), v_ned)
    # Euler kinematics, independent of the force model.
    phi, q, r = x[:, PHI], x[:, Q], x[:, R]
    np.testing.assert_array_equal(xdot[:, THETA], q * np.cos(phi) - r * np.sin(phi))
    # Thrust: the propeller model at the airspeed and throttle.
    np.testing.assert_array_equal(thrust, twin.propeller(x[:, VT], uc[:, 3], rho, params)[0])


@pytest.mark.parametrize("n", [1, 2, 8])
@pytest.mark.parametrize("per_member", [False, True])
def test_angular_acceleration_basis_equals_four_evaluations(params, n, per_member):
    p = _per_member(params, n, seed=4) if per_member else params
    x, u = _conditions(n, seed=5)
    throttle = np.clip(u[:, 3], 0.0, 1.0)
    rho = ENVS[0].atmosphere.density_kg_m3(ENVS[0].altitude_m(x[:, Z]))
    basis = angular_acceleration_basis(x, throttle, p, rho)
    assert basis.shape == (4, n, 3)
    for case in range(4):
        cmd = np.zeros((n, 4))
        cmd[:, 3] = throttle
        if case:
            cmd[:, case - 1] = 1.0
        _, _, moments = aero_forces_moments(x, cmd, p, rho)
        np.testing.assert_array_equal(basis[case], rate_dynamics(x, moments, p))


def test_rate_affine_reproduces_the_rate_dynamics(params):
    x, u = _conditions(5, seed=6)
    om = OnboardModel(params, ENVS[0])
    uc = clip_command(u, params)
    f, g = om.rate_affine(x, uc[:, 3])
    wdot = derivatives(x, uc, params, ENVS[0])[:, 9:12]
    # Linear in the deflections: exact up to rounding of the sum.
    np.testing.assert_allclose(f + np.einsum("nij,nj->ni", g, uc[:, :3]), wdot, rtol=1e-12, atol=1e-12)
    assert np.all(g[:, 1, [0, 2]] == 0.0) and np.all(g[:, [0, 2], 1] == 0.0)  # pitch vs lateral surfaces


def test_onboard_reuses_an_evaluation_only_for_equal_inputs(params):
    om = OnboardModel(params, ENVS[0])
    x, u = _conditions(3, seed=7)
    first = om.derivatives(x, u)
    first[:] = 0.0  # the caller owns what it gets
    np.testing.assert_array_equal(om.derivatives(x, u), derivatives(x, u, params, ENVS[0]))
    x[:, VT] += 1.0  # changed in place: evaluated anew
    np.testing.assert_array_equal(om.derivatives(x, u), derivatives(x, u, params, ENVS[0]))
    u2 = u.copy()
    u2[:, 1] += 0.01
    np.testing.assert_array_equal(om.derivatives(x, u2), derivatives(x, u2, params, ENVS[0]))
    np.testing.assert_array_equal(om.predict(x, u2, 0.01), x + 0.01 * derivatives(x, u2, params, ENVS[0]))


@pytest.mark.parametrize("dT", [0.0, 15.0, -20.0])
def test_atmosphere_paths_agree(dT):
    atm = StandardAtmosphere(dT)
    # Spans every layer, below sea level and the layer bases themselves.
    h = np.concatenate([np.linspace(-1500.0, 86000.0, 901), [11019.1, 20063.1, 32161.9, 47350.1]])
    t, p, rho = atm.temperature_pressure_density(h)  # several layers: the general path
    np.testing.assert_array_equal(atm.temperature_K(h), t)
    np.testing.assert_array_equal(atm.pressure_Pa(h), p)
    np.testing.assert_array_equal(atm.density_kg_m3(h), rho)
    np.testing.assert_array_equal(rho, p / (R_AIR_J_KG_K * t))
    for i in range(0, len(h), 7):
        one = atm.temperature_pressure_density(h[i : i + 1])  # one layer: the fast path
        scalar = atm.temperature_pressure_density(float(h[i]))
        for got, want in zip(one, (t, p, rho), strict=True):
            assert got.shape == (1,)
            assert got[0] == want[i]
        for got, want in zip(scalar, (t, p, rho), strict=True):
            assert np.ndim(got) == 0 and got == want[i]
    # Pressure falls with height; the troposphere's lapse rate is 6.5 K/km (geopotential).
    assert np.all(np.diff(p[:901]) < 0)
    low = (h > 0) & (h < 10000)
    hg = geopotential_altitude_m(h[low])
    assert np.allclose(np.diff(t[low]) / np.diff(hg), -0.0065, rtol=1e-9)


def test_atmosphere_nan_member_does_not_spoil_the_others():
    atm = StandardAtmosphere(0.0)
    rho = atm.density_kg_m3(np.array([1000.0, np.nan, 1200.0]))
    assert np.isnan(rho[1])
    assert rho[0] == atm.density_kg_m3(np.array([1000.0]))[0]
    assert rho[2] == atm.density_kg_m3(np.array([1200.0]))[0]
    assert atm.density_kg_m3(np.array([])).shape == (0,)


def test_environment_scalars_and_arrays_agree():
    env = ENVS[1]
    z = np.array([-120.0, 35.5])
    for i in range(2):
        h = env.altitude_m(z[i : i + 1])
        assert env.altitude_m(np.float64(z[i])) == h[0]
        assert env.gravity_m_s2(np.float64(h[0])) == env.gravity_m_s2(h)[0]
    assert 9.7 < env.gravity_m_s2(0.0) < 9.9


def test_constants_cache_follows_the_params_objects(params):
    x, u = _conditions(2, seed=8)
    changed = params.replace(Cm0=params.Cm0 + 0.01)
    a = derivatives(x, u, params, ENVS[0])
    b = derivatives(x, u, changed, ENVS[0])
    assert np.all(a[:, 10] != b[:, 10])  # q_dot sees the new Cm0, nothing else does
    others = [i for i in range(12) if i != 10]
    np.testing.assert_array_equal(a[:, others], b[:, others])
    key = id(changed)
    assert key in twin._CONSTANTS
    del changed
    gc.collect()
    assert key not in twin._CONSTANTS  # the entry went with its params object
