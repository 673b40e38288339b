"""The twin's air source compiled (``uav_jsbsim/model/_jit_air.py``) against its numpy code.

:meth:`WindField.sample` and :meth:`DrydenTurbulence.step` dispatch to one kernel when
:data:`uav_jsbsim._jit.ENABLED`; clearing the switch runs the numpy reference. Both fly the same
state traces (airspeeds and altitudes that move beyond the coefficients' tolerances, a change of
step, a reset half-way) for every turbulence model and severity, with and without shear and gusts,
N = 1, 2, 8, 64 and several seeds; compared to :data:`uav_jsbsim._jit.RTOL` (bit-identical where
numpy's transcendentals are the C library's). The random numbers are numpy's in both: the
generators must end in the same state.
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.model.environment import (
    DrydenTurbulence,
    GustSpec,
    ShearSpec,
    TurbulenceSection,
    WindField,
    WindSection,
    air_config,
)

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba kernels not in use (UAV_JSBSIM_JIT=off)")

STEPS = 2000
DT = 0.005


def close(fast, ref):
    np.testing.assert_allclose(fast, ref, rtol=_jit.RTOL, atol=1e-15)


GUSTS = (
    GustSpec(start_s=2.0, rise_s=1.0, hold_s=1.5, decay_s=1.0, speed_m_s=5.0, from_deg=315.0),
    GustSpec(start_s=6.3, rise_s=0.5, hold_s=0.0, decay_s=2.0, ned_m_s=(1.0, -2.0, 3.0)),
)
SHEARS = {"none": None, "power": ShearSpec(), "power_n": ShearSpec(exponent=0.3), "log": ShearSpec(law="log")}


def _wind(model: str, severity: str | None, shear: str, gusts: bool, steady: bool = True) -> WindSection:
    tb = TurbulenceSection(model, severity) if model != "none" else TurbulenceSection()
    return WindSection(
        speed_m_s=8.0 if steady else None,
        from_deg=300.0 if steady else None,
        shear=SHEARS[shear],
        turbulence=tb,
        gusts=GUSTS if gusts else (),
    )


def _trace(n: int, seed: int) -> list[np.ndarray]:
    """States (N, 12): random walks in airspeed, height (some members below the ground) and attitude."""
    rng = np.random.default_rng(seed + 1000)
    x = np.zeros((n, 12))
    x[:, 2] = rng.uniform(-1500.0, 985.0, n)  # 15 m to 2500 m MSL: some members below the 20 m ground
    x[:, 3] = rng.uniform(12.0, 35.0, n)
    x[:, 6:9] = rng.normal(0.0, 0.6, (n, 3))
    out = []
    for _ in range(STEPS):
        x = x.copy()
        x[:, 2] += rng.normal(0.0, 0.3, n)
        x[:, 3] += rng.normal(0.0, 0.08, n)
        x[:, 6:9] += rng.normal(0.0, 0.02, (n, 3))
        out.append(x)
    return out


def _fly(monkeypatch, enabled: bool, wind: WindSection, n: int, seed: int, h_ref_m: float = 1000.0):
    monkeypatch.setattr(_jit, "ENABLED", enabled)
    field = WindField(air_config(wind, seed, n, 20.0), wingspan_m=2.9, h_ref_m=h_ref_m, dt_s=DT)
    xs = _trace(n, seed)
    samples = [field.reset(xs[0])]
    for k in range(1, STEPS):
        t = k * DT if k < 1500 else k * DT + 0.5 * DT  # a change of step: the coefficients go stale
        samples.append(field.sample(k, t, xs[k]))
        if k == STEPS // 2:
            samples.append(field.reset(xs[k]))  # the generators restart
    monkeypatch.setattr(_jit, "ENABLED", True)
    wind_ned = np.array([s.wind_ned_m_s for s in samples])
    pqr = np.array([s.turbulence_pqr_rad_s for s in samples])
    turb = field.turbulence
    rng_state = None if turb is None else [g.bit_generator.state["state"] for g in turb._rngs]
    return wind_ned, pqr, rng_state, None if turb is None else turb._i


CASES = [
    # (model, severity, shear, gusts, n, seed)
    ("milspec", "moderate", "none", True, 2, 0),
    ("milspec", "light", "power", False, 1, 3),
    ("milspec", "severe", "log", True, 8, 5),
    ("tustin", "moderate", "power_n", True, 1, 7),
    ("tustin", "severe", "none", False, 2, 11),
    ("tustin", "light", "log", True, 64, 2),
    ("milspec", "moderate", "power", True, 64, 9),
    ("none", None, "none", True, 2, 0),
    ("none", None, "power", True, 8, 1),
    ("none", None, "log", False, 64, 4),
]


@pytest.mark.parametrize(("model", "severity", "shear", "gusts", "n", "seed"), CASES)
def test_wind_field_samples_match_numpy(monkeypatch, model, severity, shear, gusts, n, seed):
    wind = _wind(model, severity, shear, gusts)
    ref = _fly(monkeypatch, False, wind, n, seed)
    fast = _fly(monkeypatch, True, wind, n, seed)
    close(fast[0], ref[0])
    close(fast[1], ref[1])
    assert fast[2] == ref[2] and fast[3] == ref[3]  # the same numbers drawn, no more
    if model != "none":
        assert np.any(ref[1] != 0.0)


def test_gust_only_field_matches_numpy(monkeypatch):
    """No steady wind (so no shear), no turbulence: gusts alone."""
    wind = _wind("none", None, "none", True, steady=False)
    ref = _fly(monkeypatch, False, wind, 2, 0)
    fast = _fly(monkeypatch, True, wind, 2, 0)
    close(fast[0], ref[0])
    assert np.all(fast[1] == 0.0)
    assert np.any(ref[0] != 0.0)


def _turbulence(n: int, seed: int) -> DrydenTurbulence:
    return DrydenTurbulence(4, 15.0, 2.9, tuple(range(seed, seed + n)))


@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_dryden_step_stale_coefficients_match_numpy(monkeypatch, n):
    """Airspeed and altitude jumps beyond the tolerances, the step changed, the numpy and compiled steps
    interleaved on one generator (the numpy attributes and the packed arrays stay the same numbers)."""
    rng = np.random.default_rng(n)
    v0, h0 = rng.uniform(15.0, 30.0, n), rng.uniform(5.0, 3000.0, n)
    out = {}
    for mode in ("numpy", "fast", "mixed"):
        turb = _turbulence(n, 17)
        monkeypatch.setattr(_jit, "ENABLED", mode != "numpy")
        rows = [turb.reset(v0, h0)]
        for k in range(STEPS):
            if mode == "mixed":
                monkeypatch.setattr(_jit, "ENABLED", (k // 7) % 2 == 0)
            v = v0 * (1.0 + 0.03 * np.sin(0.01 * k))  # past rtol_airspeed every few steps
            h = h0 + 2.0 * np.sin(0.003 * k) * (1 + np.arange(n))  # past atol_altitude_m
            dt = 0.005 if k < 1200 else 0.01
            rows.append(turb.step(dt, v, h))
        monkeypatch.setattr(_jit, "ENABLED", True)
        out[mode] = (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), turb._i)
    for mode in ("fast", "mixed"):
        close(out[mode][0], out["numpy"][0])
        close(out[mode][1], out["numpy"][1])
        assert out[mode][2] == out["numpy"][2]


def test_dryden_parameters_over_the_altitude_bands(monkeypatch):
    """Every band of dryden_parameters (low, blended, Fig. 7 curve, beyond its table), each severity."""
    h = np.concatenate([np.linspace(-10.0, 26000.0, 64), [304.8, 609.6, 152.4, 0.0]])
    v = np.linspace(0.5, 60.0, h.shape[0])
    for index in (3, 4, 6):
        out = []
        for enabled in (False, True):
            monkeypatch.setattr(_jit, "ENABLED", enabled)
            turb = DrydenTurbulence(index, 12.0, 3.1, tuple(range(h.shape[0])))
            turb.reset(v, h)
            out.append([turb.step(0.005, v * s, h + 10.0 * s) for s in (1.0, 1.5, 1.0)])
        monkeypatch.setattr(_jit, "ENABLED", True)
        for (ru, rp), (fu, fp) in zip(out[0], out[1], strict=True):
            close(fu, ru)
            close(fp, rp)


def test_warm_up_leaves_the_field_untouched(monkeypatch):
    wind = _wind("milspec", "moderate", "power", True)
    xs = _trace(2, 0)
    a = WindField(air_config(wind, 0, 2), wingspan_m=2.9, h_ref_m=1000.0, dt_s=DT)
    b = WindField(air_config(wind, 0, 2), wingspan_m=2.9, h_ref_m=1000.0, dt_s=DT)
    a.reset(xs[0])
    b.reset(xs[0])
    b.warm_up()
    for k in range(1, 300):
        sa, sb = a.sample(k, k * DT, xs[k]), b.sample(k, k * DT, xs[k])
        assert np.array_equal(sa.wind_ned_m_s, sb.wind_ned_m_s)
        assert np.array_equal(sa.turbulence_pqr_rad_s, sb.turbulence_pqr_rad_s)


def test_unusual_states_fall_back_to_numpy(monkeypatch):
    """A non-contiguous or float32 state runs the numpy code (the same numbers)."""
    wind = _wind("tustin", "moderate", "log", True)
    xs = _trace(2, 1)
    fields = [WindField(air_config(wind, 1, 2), wingspan_m=2.9, h_ref_m=1000.0, dt_s=DT) for _ in range(2)]
    for f in fields:
        f.reset(xs[0])
    for k in range(1, 200):
        wide = np.zeros((2, 24))
        wide[:, ::2] = xs[k]
        sa = fields[0].sample(k, k * DT, xs[k])
        sb = fields[1].sample(k, k * DT, wide[:, ::2] if k % 2 else xs[k])
        close(sb.wind_ned_m_s, sa.wind_ned_m_s)
        close(sb.turbulence_pqr_rad_s, sa.turbulence_pqr_rad_s)
