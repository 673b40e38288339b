"""The [wind] table and the project's own air: validation, gust and shear shapes, seeds, Dryden spectra.

The Dryden expectations are written here from MIL-F-8785C section 3.7 (the
spectra, the low-altitude scale lengths and intensities, the Fig. 7 value
10.6 ft/s at 3750 ft for the 1e-3 curve), independently of the generator.
"""

import itertools
import math
import pickle

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.signal import welch

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model._jit_air import dryden_scales, gust_factor
from uav_jsbsim.model.environment import (
    DrydenTurbulence,
    GustSpec,
    ShearSpec,
    TurbulenceSection,
    WindSection,
    dryden_table,
    member_seeds,
)

FT = 0.3048
KT = 1852.0 / 3600.0

MISSION = """
name = "wind"
seed = 3
[reference]
kind = "rates"
[[members]]
airspeed_m_s = 25.0
[[members]]
airspeed_m_s = 25.0
initial_position_m = [0.0, 50.0, 0.0]
[wind]
speed_m_s = 3.0
from_deg = 315.0
[wind.turbulence]
model = "milspec"
severity = "moderate"
[[wind.gusts]]
start_s = 10.0
rise_s = 1.0
hold_s = 2.0
decay_s = 1.0
speed_m_s = 5.0
from_deg = 270.0
"""


@pytest.fixture
def mission_file(tmp_path):
    p = tmp_path / "wind.toml"
    p.write_text(MISSION)
    return p


# --- the table ---------------------------------------------------------------------------------


def test_wind_table_loads_and_set_overrides_reach_every_level(mission_file):
    m = load_mission(mission_file)
    assert m.wind.speed_m_s == 3.0 and m.wind.turbulence.severity == "moderate"
    assert m.wind.gusts[0].speed_m_s == 5.0
    m = load_mission(
        mission_file,
        ["wind.speed_m_s=8", "wind.turbulence.severity=severe", "wind.gusts.0.hold_s=3.5",
         "wind.shear.law=log", "wind.turbulence.seed=11"],
    )  # fmt: skip
    assert m.wind.speed_m_s == 8.0
    assert m.wind.turbulence.severity == "severe" and m.wind.turbulence.seed == 11
    assert m.wind.gusts[0].hold_s == 3.5 and m.wind.shear.law == "log"
    # 8 m/s from the north-west blows toward the south-east.
    n, e, d = m.wind.steady_ned_m_s
    assert n == pytest.approx(-8.0 / math.sqrt(2)) and e == pytest.approx(8.0 / math.sqrt(2)) and d == 0.0
    assert pickle.loads(pickle.dumps(m)) == m


def test_still_air_is_the_default(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(MISSION.split("[wind]")[0])
    w = load_mission(p).wind
    assert w == WindSection() and w.is_still and w.steady_ned_m_s == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["wind.speed_m_s=nan"], "wind.speed_m_s must be finite"),
        (["wind.speed_m_s=-1"], "wind.speed_m_s must be within [0, 60"),
        (["wind.speed_m_s=61"], "wind.speed_m_s must be within [0, 60"),
        (["wind.speed_m_s='fast'"], "wind.speed_m_s must be a number"),
        (["wind.from_deg=400"], "wind.from_deg must be within [0, 360]"),
        (["wind.ned_m_s=[1.0, 2.0, 0.0]"], "either speed_m_s and from_deg, or ned_m_s"),
        (["wind.speed_m_s=inf"], "wind.speed_m_s must be finite"),
        (["wind.spead_m_s=3"], "unknown key wind.spead_m_s"),
        (["wind.turbulence.model=dryden"], "wind.turbulence.model = 'dryden' is not allowed"),
        (["wind.turbulence.severity=extreme"], "wind.turbulence.severity = 'extreme' is not allowed"),
        (["wind.turbulence.seed=-1"], "wind.turbulence.seed must be a whole number within [0"),
        (["wind.turbulence.seed=1.5"], "wind.turbulence.seed must be a whole number"),
        (["wind.turbulence.windspeed_at_20ft_m_s=99"], "windspeed_at_20ft_m_s must be within [0, 40"),
        (["wind.turbulence.turbulence=1"], "unknown key wind.turbulence.turbulence"),
        (["wind.gusts.0.rise_s=0"], "wind.gusts[0].rise_s must be > 0"),
        (["wind.gusts.0.decay_s=-1"], "wind.gusts[0].decay_s must be > 0"),
        (["wind.gusts.0.hold_s=-1"], "wind.gusts[0].hold_s must be >= 0"),
        (["wind.gusts.0.start_s=0"], "wind.gusts[0].start_s must be > 0"),
        (["wind.gusts.0.start_s=nan"], "wind.gusts[0].start_s must be finite"),
        (["wind.gusts.0.speed_m_s=41"], "wind.gusts[0].speed_m_s must be within (0, 40"),
        (["wind.gusts.0.speed_m_s=0"], "wind.gusts[0].speed_m_s must be within (0, 40"),
        (["wind.gusts.0.from_deg=-5"], "wind.gusts[0].from_deg must be within [0, 360]"),
        (["wind.gusts.0.ned_m_s=[0.0, 0.0, 3.0]"], "either speed_m_s and from_deg, or ned_m_s"),
        (["wind.gusts.0.gust=1"], "unknown key wind.gusts[0].gust"),
        (["wind.shear.law=cubic"], "wind.shear.law = 'cubic' is not allowed"),
        (["wind.shear.exponent=0"], "wind.shear.exponent must be within (0, 1]"),
        (["wind.shear.exponent=0.2", "wind.shear.law=log"], "wind.shear.exponent belongs to the power law"),
        (["wind.shear.roughness_m=0.1"], "wind.shear.roughness_m belongs to the log law"),
        (["wind.shear.law=log", "wind.shear.roughness_m=10"], "wind.shear.roughness_m must be within (0"),
        (["wind.shear.reference_height_m=0"], "wind.shear.reference_height_m must be within (0, 1000]"),
        (["seed=-2"], "seed must be within [0, 2^63)"),
    ],
)
def test_bad_wind_values_are_refused_naming_the_field(mission_file, overrides, message):
    with pytest.raises(UserError) as err:
        load_mission(mission_file, overrides)
    assert message in str(err.value)


def test_incompatible_wind_combinations_are_refused():
    with pytest.raises(ValueError, match=r"wind.from_deg is set but wind.speed_m_s is not"):
        WindSection(from_deg=10.0)
    with pytest.raises(ValueError, match=r"wind.speed_m_s is set but wind.from_deg is not"):
        WindSection(speed_m_s=5.0)
    with pytest.raises(ValueError, match="either speed_m_s and from_deg, or ned_m_s"):
        WindSection(speed_m_s=5.0, from_deg=0.0, ned_m_s=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"wind.ned_m_s\[2\] \(down\)"):
        WindSection(ned_m_s=(1.0, 0.0, 2.0))
    with pytest.raises(ValueError, match="horizontal speed of 70"):
        WindSection(ned_m_s=(70.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"wind.shear scales the steady wind, but there is none"):
        WindSection(shear=ShearSpec())
    # A model-free turbulence table may not carry settings that could not change the run.
    for key in ("severity", "seed", "windspeed_at_20ft_m_s"):
        value = {"severity": "light", "seed": 1, "windspeed_at_20ft_m_s": 5.0}[key]
        with pytest.raises(
            ValueError, match=f"wind.turbulence.{key} is set but wind.turbulence.model = 'none'"
        ):
            TurbulenceSection(**{key: value})
    with pytest.raises(ValueError, match="severity = None: with model 'tustin' it is required"):
        TurbulenceSection(model="tustin")
    g = {"rise_s": 1.0, "hold_s": 1.0, "decay_s": 1.0, "speed_m_s": 3.0, "from_deg": 0.0}
    with pytest.raises(
        ValueError, match=r"wind.gusts\[1\].start_s = 3.5 s is not after wind.gusts\[0\] ends"
    ):
        WindSection(gusts=(GustSpec(start_s=1.0, **g), GustSpec(start_s=3.5, **g)))
    with pytest.raises(ValueError, match="needs speed_m_s and from_deg"):
        GustSpec(start_s=1.0, speed_m_s=3.0)
    with pytest.raises(ValueError, match="ned_m_s has magnitude 50"):
        GustSpec(start_s=1.0, ned_m_s=(0.0, 30.0, 40.0))


def test_severity_maps_to_mil_f_8785c_curves_and_w20():
    light, moderate, severe = (
        TurbulenceSection(model="milspec", severity=s) for s in ("light", "moderate", "severe")
    )
    # Probability of exceedance 1e-2, 1e-3, 1e-5: rows 3, 4, 6 of Fig. 7; W20 = 15, 30, 45 kt.
    assert (light.exceedance_index, moderate.exceedance_index, severe.exceedance_index) == (3, 4, 6)
    assert light.w20_m_s == pytest.approx(15 * KT) and severe.w20_m_s == pytest.approx(45 * KT)
    assert TurbulenceSection(model="tustin", severity="light", windspeed_at_20ft_m_s=4.0).w20_m_s == 4.0
    assert TurbulenceSection().exceedance_index == 0


# --- gust and shear shapes ------------------------------------------------------------------------


def test_cosine_gust_is_one_minus_cosine_rise_hold_decay():
    rise, hold, decay = 2.0, 1.0, 4.0
    f = lambda t: gust_factor(rise, hold, decay, float(t))  # noqa: E731
    assert f(-0.1) == 0.0 and f(0.0) == 0.0
    assert f(0.5) == pytest.approx((1 - math.cos(math.pi / 4)) / 2, abs=1e-15)
    assert f(1.0) == pytest.approx(0.5, abs=1e-15)
    assert f(2.0) == pytest.approx(1.0) and f(2.5) == 1.0 and f(3.0) == 1.0
    assert f(3.0 + 2.0) == pytest.approx(0.5, abs=1e-15)  # half-way down
    assert f(3.0 + 1.0) == pytest.approx((1 + math.cos(math.pi / 4)) / 2, abs=1e-15)
    assert f(7.0) == pytest.approx(0.0, abs=1e-15) and f(7.01) == 0.0
    t = np.linspace(-1.0, 8.0, 9001)
    profile = np.vectorize(f)
    vals = profile(t)
    assert np.max(np.abs(np.diff(vals))) < 2e-3  # continuous


def test_gust_direction_is_where_it_blows_from():
    g = GustSpec(start_s=1.0, speed_m_s=5.0, from_deg=270.0)  # from the west: blows east
    np.testing.assert_allclose(g.peak_ned_m_s, (0.0, 5.0, 0.0), atol=1e-12)
    assert GustSpec(start_s=1.0, ned_m_s=(0.0, 0.0, -3.0)).peak_ned_m_s == (0.0, 0.0, -3.0)


def test_shear_laws():
    p = ShearSpec(reference_height_m=10.0)
    assert float(p.factor(10.0)) == pytest.approx(1.0)
    assert float(p.factor(20.0)) == pytest.approx(2 ** (1 / 7))
    assert float(p.factor(0.0)) == 0.0 and float(p.factor(-5.0)) == 0.0
    lg = ShearSpec(law="log", reference_height_m=20 * FT)
    z0 = 0.15 * FT
    assert float(lg.factor(20 * FT)) == pytest.approx(1.0)
    assert float(lg.factor(200 * FT)) == pytest.approx(math.log(200 / 0.15) / math.log(20 / 0.15))
    assert float(lg.factor(z0 / 2)) == 0.0
    w = WindSection(speed_m_s=10.0, from_deg=180.0, shear=p)  # from the south: blows north
    np.testing.assert_allclose(
        w.steady_wind_at(np.array([20.0]))[0], (10 * 2 ** (1 / 7), 0.0, 0.0), atol=1e-12
    )


# --- seeds -----------------------------------------------------------------------------------------


def test_member_seeds_are_reproducible_distinct_and_prefix_stable():
    a = member_seeds(5, 4)
    assert a == member_seeds(5, 4) and len(set(a)) == 4
    assert member_seeds(5, 2) == a[:2]  # a member's seed does not depend on the formation size
    assert set(member_seeds(6, 4)).isdisjoint(a)
    assert all(0 <= s < 2**31 for s in a)
    with pytest.raises(UserError, match="seed must be a whole number >= 0"):
        member_seeds(-1, 2)


# --- Dryden turbulence vs MIL-F-8785C ------------------------------------------------------------------

B_M = 2.8956  # the aerosonde's span
V_M_S = 25.0


def test_intensities_and_scale_lengths_follow_mil_f_8785c():
    # Above 2000 ft: L = 1750 ft and sigma from Fig. 7 (1e-3 curve, 10.6 ft/s at 3750 ft).
    table = dryden_table(4, 30 * KT, 1.0)
    s_u, s_w, l_u, l_w = dryden_scales(3750 * FT, table)
    assert float(s_u) == pytest.approx(10.6 * FT) and float(s_w) == pytest.approx(10.6 * FT)
    assert float(l_u) == pytest.approx(1750 * FT) and float(l_w) == pytest.approx(1750 * FT)
    # Below 1000 ft: L_w = h, L_u = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20 (ft, ft/s).
    h = 300.0
    s_u, s_w, l_u, l_w = dryden_scales(h * FT, table)
    assert float(l_w) == pytest.approx(h * FT)
    assert float(l_u) == pytest.approx(h / (0.177 + 0.000823 * h) ** 1.2 * FT)
    assert float(s_w) == pytest.approx(0.1 * 30 * KT)
    assert float(s_u) == pytest.approx(0.1 * 30 * KT / (0.177 + 0.000823 * h) ** 0.4)
    # In between, linear: half-way at 1500 ft.
    _, s_w, l_u, l_w = dryden_scales(1500 * FT, table)
    assert float(l_u) == pytest.approx(1375 * FT) and float(l_w) == pytest.approx(1375 * FT)
    poe_1500 = 8.6 + (9.6 - 8.6) * (1500 - 500) / (1750 - 500)
    assert float(s_w) == pytest.approx((0.1 * 30 * KT / FT + 0.5 * (poe_1500 - 0.1 * 30 * KT / FT)) * FT)


def _dryden_u(t, L):  # longitudinal autocorrelation, normalised (MIL-F-8785C Dryden form)
    s = V_M_S * t / L
    return np.exp(-s)


def _dryden_vw(t, L):  # lateral and vertical
    s = V_M_S * t / L
    return np.exp(-s) * (1 - s / 2)


def _phi_u(w, sigma, L):  # one-sided, per rad/s
    return sigma**2 * 2 * L / (math.pi * V_M_S) / (1 + (L * w / V_M_S) ** 2)


def _phi_vw(w, sigma, L):
    x = L * w / V_M_S
    return sigma**2 * L / (math.pi * V_M_S) * (1 + 3 * x**2) / (1 + x**2) ** 2


def _acf(x, maxlag):
    n = x.shape[1]
    f = np.fft.rfft(x, 2 * n, axis=1)
    r = np.fft.irfft(f * np.conj(f), axis=1)[:, : maxlag + 1].sum(0)
    r = r / (x.shape[0] * (n - np.arange(maxlag + 1)))
    return r / r[0], r[0]


@pytest.mark.parametrize(
    ("altitude_ft", "sigma_u_ft_s", "sigma_w_ft_s", "l_u_ft", "l_w_ft"),
    [
        (3750.0, 10.6, 10.6, 1750.0, 1750.0),  # medium altitude, moderate (1e-3)
        # low altitude: W20 = 30 kt (moderate) = 50.63 ft/s
        (
            500.0,
            5.0634 / (0.177 + 0.000823 * 500) ** 0.4,
            5.0634,
            500 / (0.177 + 0.000823 * 500) ** 1.2,
            500.0,
        ),
    ],
)
def test_dryden_generator_matches_the_spectra(altitude_ft, sigma_u_ft_s, sigma_w_ft_s, l_u_ft, l_w_ft):
    """Intensities, scale lengths and the spectra's shape, within 10 %, over 128 x 4000 s."""
    n, steps, dt = 128, 4000, 1.0  # the generator is exact at any step: 1 s keeps the sample long
    gen = DrydenTurbulence(4, 30 * KT, B_M, member_seeds(2024, n))
    v, h = np.full(n, V_M_S), np.full(n, altitude_ft * FT)
    uvw = np.empty((n, steps, 3))
    uvw[:, 0], _ = gen.reset(v, h, dt)
    for k in range(1, steps):
        uvw[:, k], _ = gen.step(dt, v, h)
    for col, sigma, scale, acf_model, phi in (
        (0, sigma_u_ft_s * FT, l_u_ft * FT, _dryden_u, _phi_u),
        (1, sigma_u_ft_s * FT, l_u_ft * FT, _dryden_vw, _phi_vw),  # sigma_v = sigma_u, L_v = L_u
        (2, sigma_w_ft_s * FT, l_w_ft * FT, _dryden_vw, _phi_vw),
    ):
        x = uvw[:, :, col]
        assert abs(x.mean()) < 0.05 * sigma
        maxlag = int(2.5 * scale / V_M_S / dt)
        rho, var = _acf(x, maxlag)
        lags = np.arange(maxlag + 1) * dt
        fit = minimize_scalar(lambda L: np.sum((rho - acf_model(lags, L)) ** 2), bounds=(1.0, 5000.0),  # noqa: B023
                              method="bounded")  # fmt: skip
        assert math.sqrt(var) == pytest.approx(sigma, rel=0.10), f"sigma of component {col}"
        assert fit.x == pytest.approx(scale, rel=0.10), f"scale length of component {col}"
        # The spectrum against Phi(omega) from 0.4 V/L to 4 V/L in three bands (well below aliasing).
        f_hz, p = welch(x, fs=1.0 / dt, nperseg=512, axis=1)
        omega, phi_hat = 2 * math.pi * f_hz, p.mean(0) / (2 * math.pi)
        edges = V_M_S / scale * np.array([0.4, 1.0, 2.0, 4.0])
        for lo, hi in itertools.pairwise(edges):
            band = (omega >= lo) & (omega < hi)
            ratio = phi_hat[band].mean() / phi(omega[band], sigma, scale).mean()
            assert ratio == pytest.approx(1.0, rel=0.10), (
                f"spectrum of component {col} in [{lo:.3f}, {hi:.3f}]"
            )


def test_dryden_angular_rates_match_the_spectra():
    """p, q, r intensities from MIL-F-8785C's Phi_p, Phi_q, Phi_r (numerically integrated), within 10 %."""
    n, steps, dt = 128, 2500, 0.005
    h_ft = 500.0
    s_w, l_w = 5.0634 * FT, h_ft * FT
    s_v, l_v = 5.0634 / (0.177 + 0.000823 * h_ft) ** 0.4 * FT, h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * FT
    gen = DrydenTurbulence(4, 30 * KT, B_M, member_seeds(99, n))
    v, h = np.full(n, V_M_S), np.full(n, h_ft * FT)
    gen.reset(v, h, dt)
    pqr = np.empty((n, steps, 3))
    for k in range(steps):
        _, pqr[:, k] = gen.step(dt, v, h)
    pqr = pqr[:, 200:]  # q and r start at rest: 1 s = 7 time constants 4b/(pi V)
    b, V = B_M, V_M_S

    def phi_p(w):
        return (
            s_w**2
            * 0.8
            / V
            * (math.pi / (4 * b)) ** (1 / 3)
            / l_w ** (2 / 3)
            / (1 + (4 * b * w / (math.pi * V)) ** 2)
        )

    def phi_q(w):
        return (w / V) ** 2 / (1 + (4 * b * w / (math.pi * V)) ** 2) * _phi_vw(w, s_w, l_w)

    def phi_r(w):
        return (w / V) ** 2 / (1 + (3 * b * w / (math.pi * V)) ** 2) * _phi_vw(w, s_v, l_v)

    for col, phi in ((0, phi_p), (1, phi_q), (2, phi_r)):
        expected = math.sqrt(quad(phi, 0, np.inf, limit=400)[0])
        assert pqr[:, :, col].std() == pytest.approx(expected, rel=0.10), f"rate {'pqr'[col]}"
    # p is first order with time constant 4b/(pi V).
    rho, _ = _acf(pqr[:, :, 0], 60)
    lags = np.arange(61) * dt
    tau = minimize_scalar(
        lambda t: np.sum((rho - np.exp(-lags / t)) ** 2), bounds=(1e-3, 2.0), method="bounded"
    ).x
    assert tau == pytest.approx(4 * b / (math.pi * V), rel=0.10)


def test_dryden_is_deterministic_per_seed():
    def run(seeds):
        g = DrydenTurbulence(4, 15.0, B_M, seeds)
        v, h = np.full(len(seeds), 25.0), np.full(len(seeds), 1050.0)
        out = [np.hstack(g.reset(v, h))]
        for _ in range(300):
            out.append(np.hstack(g.step(0.005, v, h)))
        return np.array(out)

    a = run(member_seeds(1, 2))
    np.testing.assert_array_equal(a, run(member_seeds(1, 2)))
    assert not np.allclose(a[:, 0], a[:, 1])  # two members, two different airs
    assert not np.allclose(a, run(member_seeds(2, 2)))
    np.testing.assert_array_equal(a[:, :1], run(member_seeds(1, 1))[:, :1])  # member 0 alone: same air


def test_resolved_mission_copy_round_trips_the_wind(mission_file):
    from uav_jsbsim.mission import mission_from_dict, mission_to_toml_dict

    m = load_mission(mission_file, ["wind.shear.law=log"])
    assert mission_from_dict(mission_to_toml_dict(m)) == m


def test_aircraft_damping_uses_the_air_relative_rates():
    """JSBSim's turbulence acts through velocities/[pqr]-aero-rad_sec (body rates minus the air's), the
    shared field's through atmosphere/field-[pqr]-rad_sec: every rate-derivative term of the aircraft
    file reads aero/[pqr]-air-rad_sec, the first minus the second, never the inertial rates."""
    import xml.etree.ElementTree as ET

    from uav_jsbsim.paths import aircraft_file

    aero = ET.parse(aircraft_file("aerosonde")).getroot().find("aerodynamics")
    terms = [
        [p.text.strip() for p in prod.findall("property")]
        for prod in aero.iter("product")
        if any(p.text and p.text.strip().endswith("-air-rad_sec") for p in prod.findall("property"))
    ]
    assert len(terms) == 9  # CL_q, CD_q, CY_p, CY_r, Cl_p, Cl_r, Cm_q, Cn_p, Cn_r
    for c in "pqr":
        (fn,) = [f for f in aero.findall("function") if f.get("name") == f"aero/{c}-air-rad_sec"]
        diff = fn.find("difference")
        assert [p.text.strip() for p in diff.findall("property")] == [
            f"velocities/{c}-aero-rad_sec",
            f"atmosphere/field-{c}-rad_sec",
        ]
    inertial = [p.text for p in aero.iter("property") if p.text and p.text.strip().endswith("-rad_sec")
                and p.text.strip().startswith("velocities/") and "-aero-" not in p.text]  # fmt: skip
    assert inertial == []
