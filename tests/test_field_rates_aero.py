"""The shared field's rotational gusts reach the Aerosonde's aerodynamics on JSBSim.

JSBSim's ``atmosphere/[pqr]-turb-rad_sec`` are read-only, so the aircraft file declares
``atmosphere/field-[pqr]-rad_sec`` and its damping terms read the body rates relative to the air
minus them. The expected moments are worked by hand from the coefficients of the file:
``dl = qbar S b (Cl_p dp + Cl_r dr) b / (2 V)``, ``dm = qbar S c Cm_q dq c / (2 V)``,
``dn = qbar S b (Cn_p dp + Cn_r dr) b / (2 V)``, with ``d[pqr] = -gust`` (a gust rate p_g is the
aircraft rolling at -p_g through still air).
"""

from __future__ import annotations

import pytest

from uav_jsbsim.backends.jsbsim_backend import FIELD_RATE_PROPS, FT_M, EarthOptions, create_fdm
from uav_jsbsim.model.params import load_params

GUST_RAD_S = 0.05


@pytest.fixture(scope="module")
def fdm():
    f = create_fdm("aerosonde", 0.005, EarthOptions())
    f["ic/h-sl-ft"] = 3300.0
    f["ic/vt-fps"] = 82.0
    f["ic/alpha-rad"] = 0.05
    f["ic/p-rad_sec"] = 0.1  # the aircraft rolling: the rates relative to the air are not all 0
    f.run_ic()
    return f


def _moments(fdm) -> list[float]:
    return [fdm[f"moments/{c}-aero-lbsft"] for c in "lmn"]


def test_without_a_field_the_damping_terms_read_jsbsims_own_rates_bit_for_bit(fdm):
    for c in "pqr":
        assert fdm[f"atmosphere/field-{c}-rad_sec"] == 0.0
        assert fdm[f"aero/{c}-air-rad_sec"] == fdm[f"velocities/{c}-aero-rad_sec"]  # x - 0.0 is x
    assert fdm["aero/p-air-rad_sec"] == pytest.approx(0.1)


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["p", "q", "r"])
def test_a_field_rate_changes_the_aero_moments_as_the_coefficients_say(fdm, axis):
    k = load_params("aerosonde").coef
    # the geometry as JSBSim holds it (its own m -> ft factor differs from 1 / 0.3048 in the 9th digit)
    s_ft2, b_ft, c_ft = fdm["metrics/Sw-sqft"], fdm["metrics/bw-ft"], fdm["metrics/cbarw-ft"]
    p = load_params("aerosonde")
    assert (s_ft2, b_ft, c_ft) == pytest.approx((p.S_m2 / FT_M**2, p.b_m / FT_M, p.c_m / FT_M), rel=1e-8)
    before = _moments(fdm)
    fdm[FIELD_RATE_PROPS[axis]] = GUST_RAD_S
    fdm.run_ic()
    after = _moments(fdm)
    fdm[FIELD_RATE_PROPS[axis]] = 0.0
    fdm.run_ic()
    qbar_psf = fdm["aero/qbar-psf"]
    bi2vel, ci2vel = b_ft / (2.0 * fdm["velocities/vt-fps"]), c_ft / (2.0 * fdm["velocities/vt-fps"])
    d = [0.0, 0.0, 0.0]
    d[axis] = -GUST_RAD_S
    expected = [
        qbar_psf * s_ft2 * b_ft * bi2vel * (k["Cl_p"] * d[0] + k["Cl_r"] * d[2]),
        qbar_psf * s_ft2 * c_ft * ci2vel * k["Cm_q"] * d[1],
        qbar_psf * s_ft2 * b_ft * bi2vel * (k["Cn_p"] * d[0] + k["Cn_r"] * d[2]),
    ]
    change = [a - b for a, b in zip(after, before, strict=True)]
    assert change == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert abs(change[axis]) > 0.05  # lbf ft: a change one can see
