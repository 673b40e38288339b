"""The shared field's spectra along a flight path are MIL-F-8785C's (Dryden forms), through the
sampling ``uav-jsbsim air`` does (:func:`uav_jsbsim.analysis.air.sample_air`).

100 realisations (seeds 0..99, so not flaky) of four 8 km lines (along the mean wind, across
it, and back) sampled every 4 m, in two bands of Omega L (0.6-3 and 3-30: wavelengths 112 m to
5.6 km, where the energy is; the Nyquist wavelength is 8 m, clear of the aliased energy the field
holds down to 0.5 m); each band within 10 % of the specification's power, and two standard
errors of the estimate (from the realisations' spread) inside that 10 %, so that the test
resolves it. The tail (wavelengths down
to 11 m), at 200 realisations: ``python -m benchmarks.air_spectra`` (table in docs/wind.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import air_spectra as spectra

EDGES_OMEGA_L = np.array([0.6, 3.0, 30.0])


def test_along_the_path_and_across_it_the_reference_spectra_differ():
    """Dryden's u spectrum is twice v's at low wavenumber and the same at Omega L = 1."""
    omega = np.array([1e-6, 1.0]) / spectra.L_M
    assert spectra.dryden_u(omega) / spectra.dryden_v(omega) == pytest.approx([2.0, 1.0], rel=1e-6)


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    mission = spectra._mission(tmp_path_factory.mktemp("spectra") / "air.toml")
    headings = [spectra.HEADING_RAD + i * np.pi / 2.0 for i in range(4)]
    omega, periodograms = spectra.periodograms(mission, 100, 4.0, 2048, headings)
    return omega, periodograms


def test_the_reference_spectra_integrate_to_the_variance():
    omega = np.linspace(0.0, 2000.0 / spectra.L_M, 2_000_001)
    for ref in (spectra.dryden_u, spectra.dryden_v):
        assert np.trapezoid(ref(omega), omega) == pytest.approx(spectra.SIGMA_M_S**2, rel=2e-3)


def test_each_component_has_mil_f_8785c_power_in_every_band(measured):
    omega, periodograms = measured
    ratio, se = spectra.band_ratios(omega, periodograms, EDGES_OMEGA_L)
    print(spectra.table(EDGES_OMEGA_L, ratio, se))
    assert np.all(2.0 * se <= 0.10), se  # the 95 % interval of each band's estimate fits in the 10 %
    np.testing.assert_array_less(np.abs(ratio - 1.0), 0.10)
