"""The twin backend's compiled AB2 step in moving air against its numpy step.

:meth:`TwinBackend.step` with an air source runs the derivatives with the held air and the
AB2 update in one kernel, samples the air source in numpy, then applies the wind's change
and psi's wrap in a second kernel (``uav_jsbsim/backends/_jit_twin_backend.py``). The numpy
step is selected by clearing the backend's ``_jit_air``. Compared over many steps with a
steady wind, shear, a cosine gust, each turbulence model, a source that gives the wind's
rate of change and a recorded replay, to :data:`uav_jsbsim._jit.RTOL` (bit-identical on
CPUs where numpy's transcendentals are the C library's).
"""

from __future__ import annotations

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.model.environment import (
    AirSample,
    GustSpec,
    RecordedAir,
    ShearSpec,
    TurbulenceSection,
    WindSection,
    air_config,
)
from uav_jsbsim.model.params import load_params
from uav_jsbsim.model.twin import shift_air_velocity

pytestmark = pytest.mark.skipif(not _jit.ENABLED, reason="numba kernels not in use (UAV_JSBSIM_JIT=off)")

NS = [1, 2, 8]


def close(fast, ref):
    np.testing.assert_allclose(fast, ref, rtol=_jit.RTOL, atol=1e-15)


def _gust(start_s: float) -> GustSpec:
    return GustSpec(start_s=start_s, rise_s=0.3, hold_s=0.2, decay_s=0.3, speed_m_s=5.0, from_deg=315.0)


WINDS = {
    "steady": WindSection(speed_m_s=8.0, from_deg=315.0),
    "shear_power": WindSection(speed_m_s=8.0, from_deg=300.0, shear=ShearSpec()),
    "shear_log": WindSection(speed_m_s=6.0, from_deg=20.0, shear=ShearSpec(law="log")),
    "gust": WindSection(speed_m_s=3.0, from_deg=10.0, gusts=(_gust(0.2),)),
    "gust_only": WindSection(gusts=(_gust(0.1),)),
    "milspec": WindSection(
        speed_m_s=8.0, from_deg=315.0, turbulence=TurbulenceSection(model="milspec", severity="moderate")
    ),
    "tustin_shear_gust": WindSection(
        speed_m_s=8.0,
        from_deg=315.0,
        shear=ShearSpec(),
        turbulence=TurbulenceSection(model="tustin", severity="severe"),
        gusts=(_gust(0.4),),
    ),
}


def _params(n, rng):
    params = load_params("aerosonde")
    if n == 8:  # per-member parameters
        params = params.replace(mass_kg=rng.uniform(10, 14, n), Cm_alpha=rng.uniform(-3, -2, n))
    return params


def _initial(n, rng):
    x0 = np.zeros((n, 12))
    x0[:, :2] = rng.uniform(-500, 500, (n, 2))
    x0[:, 2] = -rng.uniform(5, 80, n)  # low: the shear varies with height
    x0[:, 3] = rng.uniform(20, 30, n)
    x0[:, 4] = rng.uniform(-0.02, 0.08, n)
    x0[:, 5] = rng.uniform(-0.05, 0.05, n)
    x0[:, 6] = rng.uniform(-0.3, 0.3, n)
    x0[:, 7] = rng.uniform(-0.1, 0.2, n)
    x0[:, 8] = np.pi - 1e-3 * rng.uniform(0, 1, n)  # psi crosses pi: the wrap
    x0[:, 9:] = rng.uniform(-0.2, 0.2, (n, 3))
    x0[:, 11] = 0.4
    return x0


def _fly(fast, ref, rng, steps, nan_at=None):
    """Step both backends with the same noisy commands; returns the steps the wind changed in."""
    n = fast.n_members
    u0 = np.tile([0.0, -0.05, 0.0, 0.5], (1, 1))  # one start command for every member
    x0 = _initial(n, rng)
    fast.reset(x0, u0)
    ref.reset(x0, u0)
    assert fast._jit_air is not None, "the compiled step is not in use"
    ref._jit_air = None  # the numpy step
    changed = wrapped = 0
    for k in range(steps):
        u = np.tile([0.0, -0.05, 0.0, 0.5], (n, 1)) + 0.05 * rng.normal(size=(n, 4))
        u[:, 3] = rng.uniform(-0.3, 1.3, n)  # throttle beyond both limits: the clip
        if k == nan_at:
            u[0, 1] = np.nan  # a NaN command stays NaN, as numpy's clip keeps it
        before = fast.wind_ned_m_s
        xf, xr = fast.step(u), ref.step(u)
        close(xf, xr)
        close(fast._f_prev, ref._f_prev)
        close(fast._u_active, ref._u_active)
        close(fast.wind_ned_m_s, ref.wind_ned_m_s)
        close(fast.turbulence_pqr_rad_s, ref.turbulence_pqr_rad_s)
        changed += int(np.any(fast.wind_ned_m_s != before))
        wrapped += int(np.sum(xf[:, 8] < 0))
        if k == nan_at:
            assert np.isnan(xf[0]).any()
            break  # the NaN state propagates: stop comparing NaNs after one step
    assert wrapped > 0
    return changed


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("wind", sorted(WINDS))
def test_windy_step_compiled_equals_numpy(n, wind):
    rng = np.random.default_rng(10 * sorted(WINDS).index(wind) + n)
    params = _params(n, rng)
    delay = n % 2  # both input latencies over the N
    section = WINDS[wind]
    fast, ref = (
        TwinBackend(n, params=params, input_delay_steps=delay, air=air_config(section, 7, n))
        for _ in range(2)
    )
    changed = _fly(fast, ref, rng, 240)
    if wind == "steady":
        assert changed == 0  # no shift: the state is exactly the still-air one
    else:
        assert changed > 0, "the wind's change (the shift) was not exercised"


def test_nan_command_propagates_as_in_numpy():
    rng = np.random.default_rng(5)
    section = WINDS["milspec"]
    # no input latency: the NaN acts in the step it is given
    fast, ref = (TwinBackend(2, input_delay_steps=0, air=air_config(section, 3, 2)) for _ in range(2))
    _fly(fast, ref, rng, 60, nan_at=50)


class _SmoothAir:
    """An air source with the wind's rate of change (the continuous-time terms) and a varying wind."""

    def __init__(self, n: int, with_rate: bool) -> None:
        self.n, self.with_rate = n, with_rate
        self.phase = np.linspace(0.0, 1.0, n)[:, None] + np.array([0.0, 0.7, 1.9])

    def _at(self, t_s: float) -> AirSample:
        w = np.array([4.0, -3.0, 0.5]) * np.sin(3.0 * t_s + self.phase)
        pqr = 0.02 * np.cos(5.0 * t_s + self.phase)
        rate = 3.0 * np.array([4.0, -3.0, 0.5]) * np.cos(3.0 * t_s + self.phase) if self.with_rate else None
        return AirSample(w, pqr, rate)

    def reset(self, x0: np.ndarray) -> AirSample:
        return self._at(0.0)

    def sample(self, step: int, t_s: float, x: np.ndarray) -> AirSample:
        return self._at(t_s)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("with_rate", [False, True])
def test_air_source_with_wind_rate(n, with_rate):
    rng = np.random.default_rng(40 + n)
    params = _params(n, rng)
    fast, ref = (TwinBackend(n, params=params, air=_SmoothAir(n, with_rate)) for _ in range(2))
    assert _fly(fast, ref, rng, 200) > 0


@pytest.mark.parametrize("n", [1, 2])
def test_recorded_air_replay(n):
    rng = np.random.default_rng(60 + n)
    steps = 150
    wind = rng.normal(0.0, 3.0, (steps + 1, n, 3))
    wind[40:60] = wind[40]  # held for a while: steps without a shift
    pqr = rng.normal(0.0, 0.03, (steps + 1, n, 3))
    fast, ref = (TwinBackend(n, air=RecordedAir(wind, pqr)) for _ in range(2))
    assert _fly(fast, ref, rng, steps) > 0


def test_fallbacks_step_with_numpy():
    air = air_config(WINDS["milspec"], 1, 2)
    assert TwinBackend(2, air=air)._jit_air is not None
    assert TwinBackend(2, air=air)._jit is None
    for integrator in ("rk4", "euler"):
        b = TwinBackend(2, air=air, integrator=integrator)
        assert b._jit_air is None and b._jit is None
    still = TwinBackend(2)
    assert still._jit is not None and still._jit_air is None


@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_shift_and_wrap_kernel_is_shift_air_velocity(n):
    from uav_jsbsim.backends._jit_twin_backend import twin_air_shift_wrap

    rng = np.random.default_rng(80 + n)
    x = _initial(n, rng)
    x[:, 6:9] = rng.uniform(-4.0, 4.0, (n, 3))  # psi out of (-pi, pi] too
    old = rng.normal(0.0, 5.0, (n, 3))
    for new in (old + rng.normal(0.0, 2.0, (n, 3)), old.copy(), np.where(rng.random((n, 3)) < 0.5, old, 0.0)):
        delta = new - old
        ref = shift_air_velocity(x, delta) if delta.any() else x.copy()
        ref[:, 8] = wrap_pi(ref[:, 8])
        got = x.copy()
        assert twin_air_shift_wrap(got, new, old) == bool(delta.any())
        close(got, ref)
        np.testing.assert_array_equal(got[:, [0, 1, 2, 6, 7, 9, 10, 11]], x[:, [0, 1, 2, 6, 7, 9, 10, 11]])


def test_warm_up_changes_no_state_in_wind():
    rng = np.random.default_rng(9)
    air = air_config(WINDS["tustin_shear_gust"], 2, 2)
    warm, cold = TwinBackend(2, air=air), TwinBackend(2, air=air_config(WINDS["tustin_shear_gust"], 2, 2))
    x0 = _initial(2, rng)
    u = np.tile([0.0, -0.05, 0.0, 0.5], (2, 1))
    for b in (warm, cold):
        b.reset(x0, u)
        b.step(u)
    warm.warm_up()  # between steps: nothing of the flight (nor the air's random numbers) may move
    np.testing.assert_array_equal(warm.step(u), cold.step(u))
    np.testing.assert_array_equal(warm.wind_ned_m_s, cold.wind_ned_m_s)
