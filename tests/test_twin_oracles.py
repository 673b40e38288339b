"""The twin, its atmosphere and its air against independent numbers.

Published tables (U.S. Standard Atmosphere 1976), hand-worked cases from the equations,
invariants (energy of a drag-free glide, angle ranges), the wind's meteorological direction
as JSBSim itself reports it, and the turbulence axes' rotation worked by hand.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.model.atmosphere import StandardAtmosphere
from uav_jsbsim.model.environment import (
    DrydenTurbulence,
    TurbulenceSection,
    WindField,
    WindSection,
    air_config,
)
from uav_jsbsim.model.twin import Environment, aero_forces_moments, derivatives

FT = 0.3048


# --- the atmosphere: U.S. Standard Atmosphere 1976, Table I (geometric altitude) -----------------


@pytest.mark.parametrize(
    ("h_m", "t_k", "p_pa", "rho"),
    [
        (0.0, 288.150, 101325.0, 1.2250),
        (1000.0, 281.651, 89876.0, 1.1117),
        (5000.0, 255.676, 54048.0, 0.73643),
        (11000.0, 216.774, 22700.0, 0.36480),
        (20000.0, 216.650, 5529.3, 0.088910),
        (32000.0, 228.490, 889.06, 0.013555),
    ],
)
def test_atmosphere_is_the_1976_standard_table(h_m, t_k, p_pa, rho):
    t, p, d = StandardAtmosphere().temperature_pressure_density(h_m)
    assert float(t) == pytest.approx(t_k, abs=2e-3)
    assert float(p) == pytest.approx(p_pa, rel=2e-4)  # the table's 5 digits (JSBSim's p0 is +0.5 Pa)
    assert float(d) == pytest.approx(rho, rel=2e-4)


def test_atmosphere_offset_moves_the_temperature_and_keeps_the_sea_level_pressure():
    warm = StandardAtmosphere(15.0)
    assert float(warm.temperature_K(0.0)) == pytest.approx(303.15)
    assert float(warm.pressure_Pa(0.0)) == pytest.approx(101325.0, rel=1e-5)
    assert float(warm.density_kg_m3(0.0)) == pytest.approx(101325.0 / (287.0531 * 303.15), rel=1e-4)


# --- forces at a hand-computed state ---------------------------------------------------------


def test_forces_at_zero_incidence_are_the_hand_worked_lift_and_drag(params):
    """alpha = beta = 0, no rates, no deflection: body fx = -qS CD, fz = -qS CL (Beard & McLain 4.19)."""
    c = params.coef
    vt, rho = 25.0, 1.1
    x = np.zeros((1, 12))
    x[0, 3] = vt
    _, f_b, m_b = aero_forces_moments(x, np.array([[0.0, 0.0, 0.0, 0.0]]), params, np.array([rho]))
    qs = 0.5 * rho * vt * vt * params.S_m2
    m, a0 = c["M_stall"], c["alpha0_stall_rad"]
    sigma = (1 + 2 * math.exp(m * a0)) / (1 + math.exp(m * a0)) ** 2  # eq. 4.10 at alpha = 0
    cl = (1 - sigma) * c["CL0"]  # the flat-plate term vanishes with sin(0)
    cd = c["CD_p"] + c["CL0"] ** 2 / (math.pi * c["e_oswald"] * params.b_m**2 / params.S_m2)
    np.testing.assert_allclose(f_b[0], [-qs * cd, qs * c["CY0"], -qs * cl], rtol=1e-12, atol=1e-12)
    assert m_b[0, 1] == pytest.approx(qs * params.c_m * c["Cm0"], rel=1e-12, abs=1e-12)


def test_trimmed_twin_flies_level_and_straight():
    twin = TwinBackend(1, env=Environment(h_ref_m=1000.0))
    tr = trim(twin, 22.0, altitude_m=1000.0)
    x0 = tr.state(psi_rad=0.7)
    twin.reset(x0, tr.command())
    for _ in range(1000):  # 5 s
        x = twin.step(tr.command())
    assert x[0, 2] == pytest.approx(x0[2], abs=1e-3)  # altitude held
    assert x[0, 3] == pytest.approx(22.0, abs=1e-5)
    assert x[0, 8] == pytest.approx(0.7, abs=1e-6)  # heading held
    ground = math.hypot(x[0, 0] - x0[0], x[0, 1] - x0[1])
    assert ground == pytest.approx(22.0 * 5.0 * math.cos(tr.state()[4] - tr.state()[7]), rel=1e-4)


# --- invariants (hypothesis) ------------------------------------------------------------------


_state = st.tuples(
    st.floats(15.0, 30.0),  # V_T
    st.floats(-0.15, 0.15),  # alpha
    st.floats(-0.1, 0.1),  # beta
    st.floats(-0.6, 0.6),  # phi
    st.floats(-0.3, 0.3),  # theta
    st.floats(-3.1, 3.1),  # psi
    st.floats(-0.3, 0.3),  # p
    st.floats(-0.3, 0.3),  # q
    st.floats(-0.3, 0.3),  # r
)


def _x(s):
    x = np.zeros((1, 12))
    x[0, 2] = -100.0
    x[0, 3:12] = s
    return x


def _glider(params):
    """No drag, no side force (the body y force works along V when beta != 0) and no thrust:
    the aerodynamic force is the lift, perpendicular to the air velocity."""
    names = (
        "CD_p",
        "CD_q",
        "CD_de",
        "C_T0",
        "C_T1",
        "C_T2",
        "CY0",
        "CY_beta",
        "CY_p",
        "CY_r",
        "CY_da",
        "CY_dr",
    )
    zero = dict.fromkeys(names, 0.0)
    return params.replace(**zero, e_oswald=1e300)


@settings(max_examples=12, deadline=None)
@given(s=_state, de=st.floats(-0.2, 0.2))
def test_drag_free_glide_keeps_its_energy(params, s, de):
    """Kinetic + potential energy (point-mass gravity -GM/(R + h)) constant to RK4's error."""
    env = Environment(h_ref_m=1000.0)
    twin = TwinBackend(1, 0.005, params=_glider(params), env=env, integrator="rk4")
    u = np.array([[0.0, de, 0.0, 0.0]])
    x = twin.reset(_x(s), u)

    r0 = env.planet_radius_m + env.h_ref_m - x[0, 2]
    v0 = x[0, 3]
    for _ in range(400):  # 2 s
        x = twin.step(u)
    r = env.planet_radius_m + env.h_ref_m - x[0, 2]
    # the change of 1/2 V^2 - GM / r, written without cancelling two large potentials
    d_energy = 0.5 * (x[0, 3] - v0) * (x[0, 3] + v0) + env.gm_m3_s2 * (r - r0) / (r * r0)
    assert abs(d_energy) < 1e-7 * 0.5 * v0**2
    assert abs(x[0, 3] - s[0]) > 1e-6 or abs(x[0, 2] + 100.0) < 1e-6  # (it did move: energy was traded)


@settings(max_examples=12, deadline=None)
@given(s=_state, u=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 2)))
def test_heading_stays_in_range_and_commands_are_clipped(params, s, u):
    twin = TwinBackend(1, params=params)
    lo, hi = params.limit_arrays()
    twin.reset(_x(s), np.array(u))
    for _ in range(50):
        x = twin.step(np.array(u))
        assert -math.pi < x[0, 8] <= math.pi
    assert np.all(twin._commands[0, 0] >= lo) and np.all(twin._commands[0, 0] <= hi)


# --- the wind's direction: meteorological, as JSBSim reports it -------------------------------


def test_a_wind_from_north_blows_south_in_the_twin(params):
    wind = WindSection(speed_m_s=10.0, from_deg=0.0)
    assert wind.steady_ned_m_s[0] == pytest.approx(-10.0) and wind.steady_ned_m_s[1] == pytest.approx(0.0)
    twin = TwinBackend(1, env=Environment(h_ref_m=1000.0), air=air_config(wind, 0, 1))
    still = TwinBackend(1, env=Environment(h_ref_m=1000.0))
    tr = trim(still, 25.0, altitude_m=1000.0)
    x0, u0 = tr.state(psi_rad=1.2), tr.command()
    twin.reset(x0, u0)
    still.reset(x0, u0)
    for _ in range(400):
        xw, xs = twin.step(u0), still.step(u0)
    assert twin.wind_ned_m_s[0, 0] == pytest.approx(-10.0)
    np.testing.assert_allclose(xw[0, :2] - xs[0, :2], [-10.0 * 2.0, 0.0], atol=1e-6)  # 2 s drift south


def test_a_wind_from_east_is_what_jsbsim_reports_in_its_own_properties(jsb):
    """JSBSim's own read-back (atmosphere/total-wind-*-fps of the FGFDMExec): from east = toward west."""
    tr = trim(jsb, 25.0, altitude_m=1000.0)
    for from_deg, north, east in (
        (0.0, -8.0, 0.0),
        (90.0, 0.0, -8.0),
        (225.0, 8.0 / math.sqrt(2), 8.0 / math.sqrt(2)),
    ):
        wind = WindSection(speed_m_s=8.0, from_deg=from_deg)
        backend = JSBSimBackend(1, 0.005, earth=EarthOptions(h_ref_m=1000.0), air=air_config(wind, 0, 1))
        backend.reset(tr.state(), tr.command())
        backend.step(np.atleast_2d(tr.command()))
        fdm = backend._fdms[0]
        assert fdm["atmosphere/total-wind-north-fps"] * FT == pytest.approx(north, abs=1e-6)
        assert fdm["atmosphere/total-wind-east-fps"] * FT == pytest.approx(east, abs=1e-6)


# --- the turbulence axes: x along the mean wind (MIL-F-8785C), turned into NED and body axes ----


def test_turbulence_axes_follow_the_wind_heading(params):
    """Wind from 240 deg blows toward psi_w = 60 deg: NED = R_z(+psi_w) (u, v, w); a member flying
    along psi_w with wings level has its body axes on the turbulence axes (body rates = p, q, r)."""
    n = 2
    wind = WindSection(
        speed_m_s=6.0,
        from_deg=240.0,
        turbulence=TurbulenceSection(model="milspec", severity="moderate", field="independent"),
    )
    cfg = air_config(wind, 5, n)
    field = WindField(cfg, wingspan_m=params.b_m, h_ref_m=1000.0, dt_s=0.005)
    dryden = DrydenTurbulence(
        wind.turbulence.exceedance_index, wind.turbulence.w20_m_s, params.b_m, cfg.member_seeds
    )
    psi_w = math.radians(60.0)
    c, s = math.cos(psi_w), math.sin(psi_w)
    x = np.zeros((n, 12))
    x[:, 2], x[:, 3], x[:, 8] = -200.0, 25.0, psi_w
    steady = np.array([6.0 * c, 6.0 * s, 0.0])
    air = field.reset(x)
    uvw, pqr = dryden.reset(x[:, 3], 1200.0, 0.005)
    for k in range(1, 60):
        turb_ned = air.wind_ned_m_s - steady
        np.testing.assert_allclose(turb_ned[:, 0], c * uvw[:, 0] - s * uvw[:, 1], atol=1e-12)
        np.testing.assert_allclose(turb_ned[:, 1], s * uvw[:, 0] + c * uvw[:, 1], atol=1e-12)
        np.testing.assert_allclose(turb_ned[:, 2], uvw[:, 2], atol=1e-12)
        np.testing.assert_allclose(air.turbulence_pqr_rad_s, pqr, atol=1e-12)
        air = field.sample(k, k * 0.005, x)
        uvw, pqr = dryden.step(0.005, x[:, 3], 1200.0)
    assert np.abs(uvw).max() > 0.1 and np.abs(pqr).max() > 1e-3  # it blew


def test_turbulence_rates_turn_with_the_members_attitude(params):
    """A member banked by phi sees the air's rates (NED) in its body axes: q_b = cos(phi) q + sin(phi) r."""
    wind = WindSection(turbulence=TurbulenceSection(model="milspec", severity="severe"))  # psi_w = 0
    cfg = air_config(wind, 3, 1)
    field = WindField(cfg, wingspan_m=params.b_m, h_ref_m=1000.0, dt_s=0.005)
    dryden = DrydenTurbulence(6, wind.turbulence.w20_m_s, params.b_m, cfg.member_seeds)
    phi = 0.4
    x = np.zeros((1, 12))
    x[0, 2], x[0, 3], x[0, 6] = -200.0, 25.0, phi
    field.reset(x)
    dryden.reset(x[:, 3], 1200.0, 0.005)
    for k in range(1, 40):
        body = field.sample(k, k * 0.005, x).turbulence_pqr_rad_s[0]
        p, q, r = dryden.step(0.005, x[:, 3], 1200.0)[1][0]
        np.testing.assert_allclose(
            body,
            [p, math.cos(phi) * q + math.sin(phi) * r, -math.sin(phi) * q + math.cos(phi) * r],
            atol=1e-12,
        )


def test_plain_python_derivatives_match_compiled_to_1e12(params):
    """The very kernels run compiled or as plain Python (the decorator's __wrapped__ when compiled)."""
    from uav_jsbsim.model import _jit_twin

    rng = np.random.default_rng(3)
    env = Environment()
    x = np.zeros((8, 12))
    x[:, 2], x[:, 3] = -100.0, rng.uniform(15, 30, 8)
    x[:, 4:12] = rng.uniform(-0.3, 0.3, (8, 8))
    u = rng.uniform(-0.3, 1.0, (8, 4))
    compiled = derivatives(x, u, params, env)
    core = getattr(_jit_twin.derivatives_rows, "py_func", _jit_twin.derivatives_rows)
    plain = np.empty((8, 12))
    k = _jit_twin.constants_rows(params, 8)
    core(k, x, u, env.row, env.layers, np.zeros((8, 9)), plain)
    np.testing.assert_allclose(plain, compiled, rtol=1e-12, atol=1e-13)


_FLY_IN_AIR = """
import numpy as np, sys
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.model.environment import GustSpec, ShearSpec, TurbulenceSection, WindSection, air_config
out = []
for integrator, field in (("ab2", "shared"), ("rk4", "shared"), ("ab2", "independent")):
    wind = WindSection(speed_m_s=7.0, from_deg=200.0, shear=ShearSpec(),
                       turbulence=TurbulenceSection(model="milspec", severity="moderate", field=field),
                       gusts=(GustSpec(start_s=0.2, rise_s=0.2, decay_s=0.2, speed_m_s=4.0, from_deg=90.0),))
    b = TwinBackend(2, integrator=integrator, air=air_config(wind, 11, 2, ground_altitude_m=950.0))
    x0 = np.zeros((2, 12)); x0[:, 2] = -60.0; x0[:, 3] = 22.0; x0[:, 4] = 0.06; x0[1, 8] = 3.1
    b.reset(x0, np.array([0.0, -0.02, 0.0, 0.6]))
    for k in range(160):
        x = b.step(np.array([[0.02 * np.sin(0.1 * k), -0.02, 0.01, 0.6]]))
    out.append(np.hstack([x, b.wind_ned_m_s, b.turbulence_pqr_rad_s]))
np.save(sys.argv[1], np.array(out))
"""


def test_uncompiled_flight_in_moving_air_matches_the_compiled_one(tmp_path):
    """The same kernels as plain Python (UAV_JSBSIM_JIT=off): AB2 and RK4 through shear, a gust and
    turbulence agree with the compiled run to 1e-12 relative."""
    import os
    import subprocess
    import sys

    runs = {}
    for mode in ("auto", "off"):
        path = tmp_path / f"{mode}.npy"
        env = {**os.environ, "UAV_JSBSIM_JIT": mode}
        subprocess.run([sys.executable, "-c", _FLY_IN_AIR, str(path)], check=True, env=env, timeout=600)
        runs[mode] = np.load(path)
    assert np.abs(runs["auto"][:, :, 3]).min() > 15.0  # still flying
    np.testing.assert_allclose(runs["off"], runs["auto"], rtol=1e-12, atol=1e-12)
