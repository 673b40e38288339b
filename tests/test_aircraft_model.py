"""The twin against JSBSim itself and against the published airframe numbers."""

import math

import numpy as np
import pytest

from uav_jsbsim.analysis.modes import linearise, rigid_body_modes
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.state import ALPHA, BETA, PHI, PSI, THETA, VT, P, Q, R

SLUG_KG = 14.593902937206364
SLUG_FT2_KG_M2 = 1.3558179483314004

# Beard & McLain's Aerosonde (shared/reference/aerosonde.md), typed in by hand.
PUBLISHED = {
    "mass_kg": 11.0,
    "Jx": 0.8244,
    "Jy": 1.135,
    "Jz": 1.759,
    "Jxz": 0.1204,
    "S": 0.55,
    "b": 2.8956,
    "c": 0.18994,
}


def _initialised(jsb):
    x = np.zeros(12)
    x[VT] = 25.0
    jsb.reset(x, np.array([0.0, 0.0, 0.0, 0.5]))  # JSBSim computes mass properties in run_ic
    return jsb


def test_mass_and_inertia_read_back_from_jsbsim(jsb, params):
    _initialised(jsb)
    mass = jsb.read_property(0, "inertia/mass-slugs") * SLUG_KG
    jx = jsb.read_property(0, "inertia/ixx-slugs_ft2") * SLUG_FT2_KG_M2
    jy = jsb.read_property(0, "inertia/iyy-slugs_ft2") * SLUG_FT2_KG_M2
    jz = jsb.read_property(0, "inertia/izz-slugs_ft2") * SLUG_FT2_KG_M2
    J = np.asarray(jsb._fdms[0].get_mass_balance().get_J()) * SLUG_FT2_KG_M2
    for got, file_value, pub in (
        (mass, params.mass_kg, PUBLISHED["mass_kg"]),
        (jx, params.Jx_kg_m2, PUBLISHED["Jx"]),
        (jy, params.Jy_kg_m2, PUBLISHED["Jy"]),
        (jz, params.Jz_kg_m2, PUBLISHED["Jz"]),
    ):
        assert got == pytest.approx(file_value, rel=1e-7)
        assert file_value == pytest.approx(pub, rel=1e-12)
    # Textbook sign: the tensor is [[Jx, 0, -Jxz], [0, Jy, 0], [-Jxz, 0, Jz]].
    assert J[0, 2] == pytest.approx(-PUBLISHED["Jxz"], rel=1e-9)
    assert J[2, 0] == pytest.approx(-PUBLISHED["Jxz"], rel=1e-9)
    assert params.Jxz_kg_m2 == pytest.approx(PUBLISHED["Jxz"], rel=1e-12)


def test_geometry_read_back_from_jsbsim(jsb, params):
    _initialised(jsb)
    assert jsb.read_property(0, "metrics/Sw-sqft") * 0.3048**2 == pytest.approx(PUBLISHED["S"], rel=1e-6)
    assert jsb.read_property(0, "metrics/bw-ft") * 0.3048 == pytest.approx(PUBLISHED["b"], rel=1e-6)
    assert jsb.read_property(0, "metrics/cbarw-ft") * 0.3048 == pytest.approx(PUBLISHED["c"], rel=1e-6)
    assert (params.S_m2, params.b_m, params.c_m) == (PUBLISHED["S"], PUBLISHED["b"], PUBLISHED["c"])


def test_coefficients_in_jsbsim_are_the_files(jsb, params):
    for name, value in params.coef.items():
        prop = next(
            p
            for p in ("aero/coef/", "propulsion/prop/", "propulsion/motor/")
            if jsb._fdms[0].get_property_manager().hasNode(p + name)
        )
        assert jsb.read_property(0, prop + name) == pytest.approx(value, abs=1e-15)
    # A few spot values from the published parameter set.
    assert params.CL_alpha == 5.61 and params.Cm_de == -0.99 and params.Cn_dr == -0.069
    assert params.KV_V_s_rad == pytest.approx(60 / (2 * math.pi) / 145, rel=1e-12)


@pytest.mark.parametrize("dT", [0.0, 15.0, -20.0])
def test_atmosphere_equals_jsbsim(dT):
    b = JSBSimBackend(1, earth=EarthOptions(h_ref_m=0.0, temperature_offset_K=dT))
    atm = StandardAtmosphere(dT)
    fdm = b._fdms[0]
    for h in (0.0, 500.0, 1000.0, 3000.0, 11500.0, 25000.0):
        fdm["ic/h-sl-ft"] = h / 0.3048
        fdm["ic/vt-fps"] = 80.0
        fdm.run_ic()
        rho_j = fdm["atmosphere/rho-slugs_ft3"] * 515.3788183931961
        t_j = fdm["atmosphere/T-R"] / 1.8
        assert atm.density_kg_m3(h) == pytest.approx(rho_j, rel=1e-9)
        assert atm.temperature_K(h) == pytest.approx(t_j, abs=1e-6)


def _random_conditions(n, seed):
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 12))
    x[:, 0:3] = rng.uniform(-2000, 2000, (n, 3))
    x[:, 2] = rng.uniform(-500, 500, n)
    x[:, VT] = rng.uniform(12, 40, n)
    x[:, ALPHA] = rng.uniform(-0.3, 0.6, n)  # includes the stall region (alpha0 = 0.47)
    x[:, BETA] = rng.uniform(-0.3, 0.3, n)
    x[:, PHI] = rng.uniform(-1.2, 1.2, n)
    x[:, THETA] = rng.uniform(-0.8, 0.8, n)
    x[:, PSI] = rng.uniform(-3, 3, n)
    x[:, P : R + 1] = rng.uniform(-2, 2, (n, 3))
    u = np.column_stack([rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(0, 1, n)])
    return x, u


def test_twin_accelerations_equal_jsbsim_at_random_states(jsb, twin):
    x, u = _random_conditions(150, seed=1)
    x[:, 0:2] = np.clip(x[:, 0:2], -50.0, 50.0)
    f_j = jsb.derivatives(x, u)
    f_t = twin.derivatives(x, u)
    # VT_dot, alpha_dot, beta_dot, p/q/r_dot, Euler and position rates: SI units.
    assert np.all(np.abs(f_j - f_t) <= 1e-6 * np.abs(f_j) + 1e-7)


def test_twin_accelerations_far_from_origin(jsb, twin):
    # 2 km from the origin JSBSim's 1e9 m sphere tilts the local vertical by
    # 2e-6 rad against the twin's flat earth: g * 2e-6 = 2e-5 m/s^2 at most.
    x, u = _random_conditions(100, seed=4)
    f_j = jsb.derivatives(x, u)
    f_t = twin.derivatives(x, u)
    assert np.all(np.abs(f_j - f_t) <= 1e-6 * np.abs(f_j) + 3e-5)


def test_commands_beyond_limits_are_clipped_alike(jsb, twin, params):
    x, u = _random_conditions(20, seed=2)
    u[:, 0:3] = np.random.default_rng(3).choice([-2.0, 2.0], (20, 3))
    f_j = jsb.derivatives(x, u)
    f_t = twin.derivatives(x, u)
    assert np.allclose(f_j[:, P:], f_t[:, P:], rtol=1e-6, atol=1e-9)
    lo, hi = params.limits["elevator"]
    assert lo < 0 < hi


@pytest.mark.parametrize("airspeed", [18.0, 25.0, 32.0])
def test_trim_residuals_vanish_and_backends_agree(jsb, twin, airspeed):
    tj = trim(jsb, airspeed)
    tt = trim(twin, airspeed)
    assert tj.residual < 1e-8 and tt.residual < 1e-8
    for k in ("alpha_rad", "beta_rad", "theta_rad", "elevator_rad", "aileron_rad", "rudder_rad", "throttle"):
        assert getattr(tj, k) == pytest.approx(getattr(tt, k), abs=1e-7)
    # JSBSim's own accelerations at the trim: zero (independent of the residual function's algebra).
    f = jsb.derivatives(tj.state(), tj.command())[0]
    assert np.max(np.abs(f[[VT, ALPHA, BETA, P, Q, R]])) < 1e-7
    assert abs(f[2]) < 1e-6  # level: no climb rate


def test_modes_agree_between_backends_and_with_roll_approximation(jsb, twin, params):
    modes = {}
    for name, b in (("jsbsim", jsb), ("twin", twin)):
        tr = trim(b, 25.0)
        a, _ = linearise(b, tr)
        modes[name] = {m.name: m for m in rigid_body_modes(a)}
    assert set(modes["jsbsim"]) == {"short_period", "phugoid", "roll", "dutch_roll", "spiral"}
    for k, mj in modes["jsbsim"].items():
        mt = modes["twin"][k]
        assert mj.real == pytest.approx(mt.real, rel=1e-4, abs=1e-6)
        assert mj.imag == pytest.approx(mt.imag, rel=1e-4, abs=1e-6)
    # Roll-subsidence approximation lambda ~ (rho V S b^2 / 4)(c3 Cl_p + c4 Cn_p).
    rho = StandardAtmosphere(0.0).density_kg_m3(1000.0)
    gam = params.Jx_kg_m2 * params.Jz_kg_m2 - params.Jxz_kg_m2**2
    lam = (
        rho
        * 25.0
        * params.S_m2
        * params.b_m**2
        / 4
        * (params.Jz_kg_m2 / gam * params.Cl_p + params.Jxz_kg_m2 / gam * params.Cn_p)
    )
    assert modes["jsbsim"]["roll"].real == pytest.approx(lam, rel=0.03)
    # Short period faster than phugoid, Dutch roll oscillatory: the textbook picture.
    assert modes["jsbsim"]["short_period"].wn_rad_s > 10 * modes["jsbsim"]["phugoid"].wn_rad_s
    assert modes["jsbsim"]["dutch_roll"].imag > 0
