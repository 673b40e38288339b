"""Model overrides (aircraft.truth_overrides, Monte Carlo dispersions): honoured by both backends or refused.

The twin is the independent oracle for JSBSim: the twin takes an override by
replacing a number in its equations, JSBSim by a property or by loading a
rewritten aircraft file. Where the physics gives the answer outright (a
specific force scales as 1/m, an angular acceleration at zero rates as 1/J),
that is checked against JSBSim alone.
"""

import math

import numpy as np
import pytest

from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.errors import UserError
from uav_jsbsim.model.params import (
    OVERRIDABLE_FIELDS,
    OverrideError,
    check_overrides,
    load_params,
)
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import ALPHA, BETA, PHI, THETA, VT, P, R

EARTH = EarthOptions(h_ref_m=1000.0)
ENV = Environment(h_ref_m=1000.0)


def _conditions(n, seed, rates=True):
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 12))
    x[:, 2] = rng.uniform(-300, 300, n)
    x[:, VT] = rng.uniform(14, 38, n)
    x[:, ALPHA] = rng.uniform(-0.3, 0.6, n)  # includes the stall region (alpha0 = 0.47)
    x[:, BETA] = rng.uniform(-0.3, 0.3, n)
    x[:, PHI] = rng.uniform(-1.0, 1.0, n)
    x[:, THETA] = rng.uniform(-0.6, 0.6, n)
    x[:, 8] = rng.uniform(-3, 3, n)
    if rates:
        x[:, P : R + 1] = rng.uniform(-2, 2, (n, 3))
    u = np.column_stack([rng.uniform(-0.4, 0.4, (n, 3)), rng.uniform(0.05, 1, n)])
    return x, u


def _agree(f_j, f_t):
    # The tolerance of tests/test_aircraft_model.py for the nominal model.
    return np.all(np.abs(f_j - f_t) <= 1e-6 * np.abs(f_j) + 1e-7)


@pytest.fixture(scope="module")
def nominal():
    return load_params("aerosonde")


@pytest.fixture(scope="module")
def jsb_nominal():
    return JSBSimBackend(1, earth=EARTH)


def test_mass_override_on_jsbsim_equals_the_twin_and_scales_specific_force(nominal, jsb_nominal):
    # The Monte Carlo campaign disperses the truth mass by +-10 %: this used to raise KeyError.
    m0 = nominal.mass_kg
    x, u = _conditions(40, seed=11, rates=False)
    f0 = jsb_nominal.derivatives(x, u)
    # V_T_dot = (thrust and aerodynamic force along the wind axis) / m + g1, and at zero body
    # rates no kinematic term: g1 from the attitude alone (the paper's eq. 3).
    ca, sa = np.cos(x[:, ALPHA]), np.sin(x[:, ALPHA])
    cb, sb = np.cos(x[:, BETA]), np.sin(x[:, BETA])
    cf, sf = np.cos(x[:, PHI]), np.sin(x[:, PHI])
    ct, st = np.cos(x[:, THETA]), np.sin(x[:, THETA])
    g = ENV.gravity_m_s2(ENV.altitude_m(x[:, 2]))
    g1 = g * (sb * sf * ct - ca * cb * st + sa * cb * cf * ct)
    for factor in (0.9, 1.1):
        jsb = JSBSimBackend(1, earth=EARTH, params_overrides={"mass_kg": factor * m0})
        assert jsb.read_property(0, "inertia/mass-slugs") * 14.593902937206364 == pytest.approx(
            factor * m0, rel=1e-7
        )
        assert jsb.params.mass_kg == factor * m0
        f = jsb.derivatives(x, u)
        twin = TwinBackend(1, env=ENV, params_overrides={"mass_kg": factor * m0})
        assert _agree(f, twin.derivatives(x, u))
        # Specific force along the wind axis: exactly 1/m.
        np.testing.assert_allclose(f[:, VT] - g1, (f0[:, VT] - g1) / factor, rtol=1e-6, atol=1e-8)
        # The moments do not depend on the mass: angular accelerations unchanged (to 1e-8: the copy
        # states the wing in ft, exactly; the file in m, which JSBSim converts with 3.2808399 ft/m).
        np.testing.assert_allclose(f[:, P : R + 1], f0[:, P : R + 1], rtol=1e-7, atol=1e-12)


def test_inertia_override_scales_angular_acceleration_at_zero_rates(nominal, jsb_nominal):
    x, u = _conditions(30, seed=12, rates=False)
    f0 = jsb_nominal.derivatives(x, u)
    k = 1.1
    inertia = {f: k * getattr(nominal, f) for f in ("Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2", "Jxz_kg_m2")}
    jsb = JSBSimBackend(1, earth=EARTH, params_overrides=inertia)
    f = jsb.derivatives(x, u)
    assert _agree(f, TwinBackend(1, env=ENV, params_overrides=inertia).derivatives(x, u))
    # p = q = r = 0: no gyroscopic term, so [pdot qdot rdot] = J^-1 M scales as 1/k.
    np.testing.assert_allclose(f[:, P : R + 1], f0[:, P : R + 1] / k, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(f[:, VT], f0[:, VT], rtol=1e-7, atol=1e-10)


def _perturbed(params, name):
    v = float(getattr(params, name))
    return 1.2 * v if v != 0.0 else 0.05


@pytest.mark.parametrize("name", load_params("aerosonde").override_names())
def test_every_overridable_name_is_honoured_alike_by_both_backends(name, nominal, jsb_nominal):
    # The meta-test: a name is accepted only if it changes the flown model, identically on both.
    x, u = _conditions(25, seed=13)
    value = _perturbed(nominal, name)
    jsb = JSBSimBackend(1, earth=EARTH, params_overrides={name: value})
    twin = TwinBackend(1, env=ENV, params_overrides={name: value})
    f_j = jsb.derivatives(x, u)
    assert _agree(f_j, twin.derivatives(x, u)), name
    change = np.max(np.abs(f_j - jsb_nominal.derivatives(x, u)))
    assert change > 1e-5, f"{name}: override changed JSBSim's accelerations by only {change:g}"


def test_unused_coefficient_is_refused_not_ignored(nominal):
    # CD0, CD_alpha and epsilon_stall are declared in the file but no equation reads them.
    assert {"CD0", "CD_alpha", "epsilon_stall"} <= nominal.unused_coef
    with pytest.raises(OverrideError, match=r"aircraft\.truth_overrides\.CD0: .*would change nothing"):
        check_overrides("aerosonde", {"CD0": 0.05}, "aircraft.truth_overrides")


BAD = {
    "unknown name": ({"mass": 11.0}, r"truth\.mass: unknown aircraft parameter \(did you mean mass_kg\?\)"),
    "not a field": ({"name": 1.0}, r"truth\.name: unknown"),
    "string": ({"mass_kg": "heavy"}, r"truth\.mass_kg must be a number"),
    "bool": ({"Cm0": True}, r"truth\.Cm0 must be a number"),
    "nan": ({"Cm0": math.nan}, r"truth\.Cm0 must be a finite number"),
    "inf": ({"mass_kg": math.inf}, r"truth\.mass_kg must be a finite number"),
    "zero mass": ({"mass_kg": 0.0}, r"truth\.mass_kg = 0 is outside \[1\.1, 110\]"),
    "negative mass": ({"mass_kg": -11.0}, r"truth\.mass_kg = -11 is outside"),
    "huge inertia": ({"Jy_kg_m2": 1e9}, r"truth\.Jy_kg_m2 = 1e\+09 is outside"),
    "Jxz too large": ({"Jxz_kg_m2": 1.3}, r"truth: Jxz = 1.3 .* not a positive-definite .* Jxz\^2 < Jx Jz"),
    "negative propeller": ({"D_m": -0.5}, r"truth\.D_m must be > 0"),
    "huge coefficient": ({"Cm_alpha": -1e6}, r"truth\.Cm_alpha = -1e\+06 is outside \[-274, 274\]"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_overrides_are_refused_naming_the_field(case):
    overrides, pattern = BAD[case]
    with pytest.raises(UserError, match=pattern) as info:
        check_overrides("aerosonde", overrides, "truth")
    msg = str(info.value)
    if "unknown" in msg:
        assert "overridable names: mass_kg, Jx_kg_m2" in msg  # lists what is allowed


def test_overrides_must_be_a_table():
    with pytest.raises(OverrideError, match="truth must be a table"):
        check_overrides("aerosonde", [("mass_kg", 11.0)], "truth")


def test_backends_refuse_what_validation_refuses():
    for make in (
        lambda: JSBSimBackend(1, params_overrides={"mass": 12.0}),
        lambda: TwinBackend(1, params_overrides={"mass": 12.0}),
    ):
        with pytest.raises(OverrideError, match=r"params_overrides\.mass: unknown"):
            make()


def test_jsbsim_property_overrides_refuse_fields_instead_of_keyerror(nominal):
    # The old path (params.jsbsim_overrides) raised KeyError for mass_kg.
    with pytest.raises(OverrideError, match="mass_kg: not a JSBSim property"):
        nominal.jsbsim_overrides(mass_kg=12.0)
    assert nominal.jsbsim_overrides(Cm0=0.02) == {"aero/coef/Cm0": 0.02}


def test_geometry_and_mass_fields_are_all_overridable():
    assert set(OVERRIDABLE_FIELDS) == {"mass_kg", "Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2", "Jxz_kg_m2", "S_m2",
                                       "b_m", "c_m"}  # fmt: skip


def test_rewritten_aircraft_copy_reads_back_as_the_overridden_params(nominal, tmp_path):
    from uav_jsbsim.model.params import write_aircraft_copy

    changed = nominal.replace(mass_kg=12.345, Jx_kg_m2=0.9, Jxz_kg_m2=-0.05, S_m2=0.6, b_m=3.0, c_m=0.2)
    back = load_params(write_aircraft_copy(changed, tmp_path / "a" / "a.xml"))
    for f in OVERRIDABLE_FIELDS:
        assert getattr(back, f) == pytest.approx(getattr(changed, f), rel=1e-15), f
    assert back.coef == nominal.coef and back.limits == nominal.limits
