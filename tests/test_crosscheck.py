"""Cross-validation of twin and JSBSim in time (issue 2's acceptance figures)."""

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.analysis.crosscheck import CrosscheckSettings, run_crosscheck
from uav_jsbsim.state import STATE_NAMES


@pytest.fixture(scope="module")
def flat():
    return run_crosscheck(CrosscheckSettings(duration_s=20.0))


def test_flat_earth_doublets_and_multisines_within_tolerance(flat):
    # Issue 2: 0.5 m, 0.05 m/s, 2e-3 rad, 1e-2 rad/s.
    e = flat.max_error
    assert max(e["x_m"], e["y_m"], e["z_m"]) < 0.5
    assert e["vt_m_s"] < 0.05
    for c in ("alpha_rad", "beta_rad", "phi_rad", "theta_rad", "psi_rad"):
        assert e[c] < 2e-3
    for c in ("p_rad_s", "q_rad_s", "r_rad_s"):
        assert e[c] < 1e-2
    assert flat.passed


def test_inputs_excite_every_axis(flat):
    # The comparison means something only if the aircraft actually moved.
    j = flat.frame[flat.frame.source == "jsbsim"]
    assert np.ptp(j.p_rad_s) > 0.5 and np.ptp(j.q_rad_s) > 0.2 and np.ptp(j.r_rad_s) > 0.5
    assert np.ptp(j.vt_m_s) > 1.0 and np.ptp(j.beta_rad) > 0.1 and np.ptp(j.phi_rad) > 0.3


def test_crosscheck_is_bit_identical_when_repeated():
    a = run_crosscheck(CrosscheckSettings(duration_s=3.0)).frame
    b = run_crosscheck(CrosscheckSettings(duration_s=3.0)).frame
    pd.testing.assert_frame_equal(a, b, check_exact=True)


@pytest.mark.slow
def test_rotating_wgs84_earth_differs_measurably():
    r = run_crosscheck(CrosscheckSettings(duration_s=20.0, earth="wgs84"))
    # Earth rate (7.3e-5 rad/s) and J2 gravity: metres, not the flat case's 1e-4 m.
    assert r.max_error["y_m"] > 0.1
    assert r.max_error["alpha_rad"] < 5e-3
    assert set(r.max_error) == set(STATE_NAMES)


def test_crosscheck_figure_shows_both_models_and_their_difference(flat):
    from uav_jsbsim.analysis.crosscheck_plot import plot_crosscheck

    fig = plot_crosscheck(flat.frame, None, flat.tolerances)
    axes = fig.axes
    assert len(axes) == 24
    j = flat.frame[flat.frame.source == "jsbsim"]
    t = flat.frame[flat.frame.source == "twin"]
    d = flat.frame[flat.frame.source == "difference"]
    for i, col in enumerate(STATE_NAMES):
        top, bottom = axes[(i // 3) * 3 + i % 3], axes[(4 + i // 3) * 3 + i % 3]
        jl, tl = top.get_lines()
        np.testing.assert_array_equal(jl.get_ydata(), j[col])
        np.testing.assert_array_equal(tl.get_ydata(), t[col])
        assert tl.get_linestyle() == "--"
        (dl,) = bottom.get_lines()
        np.testing.assert_array_equal(dl.get_ydata(), d[col])
        assert f"tolerance {flat.tolerances[col]:.2g}" in bottom.get_title()
