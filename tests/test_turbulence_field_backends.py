"""The shared field on both backends: the setting, the seeds, JSBSim fed through its gust
properties, the twin sampling the same field, the two against each other, the cross-check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_jsbsim.analysis.crosscheck import CrosscheckSettings, run_crosscheck
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend
from uav_jsbsim.backends.twin_backend import TwinBackend
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.environment import (
    TurbulenceSection,
    WindSection,
    air_config,
    field_advection_ned_m_s,
    shared_turbulence_field,
    turbulence_field_kind,
)
from uav_jsbsim.model.turbulence_field import FADE_IN_S, field_seed
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.paths import missions_dir

DT = 0.005
H_REF = 1000.0
EARTH = EarthOptions(h_ref_m=H_REF)
FT = 0.3048
STEPS = round((FADE_IN_S + 1.0) / DT)  # through the fade-in into the full field

WIND = WindSection(
    speed_m_s=8.0,
    from_deg=315.0,
    turbulence=TurbulenceSection(model="milspec", severity="moderate", field="shared"),
)

MISSION = """
name = "two"
seed = 4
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
"""


@pytest.fixture
def mission_file(tmp_path):
    p = tmp_path / "two.toml"
    p.write_text(MISSION)
    return p


@pytest.fixture(scope="module")
def trimmed(jsb):
    tr = trim(jsb, 25.0, altitude_m=H_REF)
    x0 = np.tile(tr.state(psi_rad=0.3), (2, 1))
    x0[1, 1] += 50.0
    return x0, np.tile(tr.command(), (2, 1))


# --- the setting --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["wind.turbulence.field=Shared"], "wind.turbulence.field = 'Shared' is not allowed"),
        (["wind.turbulence.field=one"], "wind.turbulence.field = 'one' is not allowed"),
        (["wind.turbulence.field=1"], "wind.turbulence.field"),
        (["wind.turbulence.field=nan"], "wind.turbulence.field"),
        (["wind.turbulence.field=''"], "wind.turbulence.field"),
        (["wind.turbulence.feild=shared"], "unknown key wind.turbulence.feild"),
    ],
)
def test_a_wrong_field_setting_is_refused_naming_the_field(mission_file, overrides, message):
    with pytest.raises(UserError) as err:
        load_mission(mission_file, overrides)
    assert message in str(err.value)


def test_a_field_without_turbulence_is_refused():
    with pytest.raises(ValueError, match=r"wind.turbulence.field is set but wind.turbulence.model = 'none'"):
        TurbulenceSection(field="shared")
    with pytest.raises(ValueError, match=r"a shared field needs turbulence"):
        air_config(WindSection(speed_m_s=3.0, from_deg=0.0), 0, 2).__class__(WindSection(), (1, 2), 0.0, 5)


def test_shared_by_default_with_several_members_independent_for_one(mission_file):
    m = load_mission(mission_file)
    assert turbulence_field_kind(m.wind.turbulence, 2) == "shared"
    assert air_config(m.wind, m.seed, 2).field_seed == field_seed(m.seed)
    assert air_config(m.wind, m.seed, 1).field_seed is None  # a single member flies as before
    independent = load_mission(mission_file, ['wind.turbulence.field="independent"'])
    assert air_config(independent.wind, 4, 2).field_seed is None
    one = load_mission(mission_file, ['wind.turbulence.field="shared"'])
    assert air_config(one.wind, 4, 1).field_seed == field_seed(4)  # asked for: honoured
    assert turbulence_field_kind(WindSection().turbulence, 2) is None


def test_the_field_seed_is_its_own_branch_of_the_mission_seed():
    seeds = [field_seed(s) for s in range(50)]
    assert len(set(seeds)) == 50 and all(0 <= s < 2**31 for s in seeds)
    cfg = air_config(WIND, 7, 3)
    assert cfg.field_seed not in cfg.member_seeds
    assert air_config(WIND, 7, 9).field_seed == cfg.field_seed  # whatever the number of members
    with_root = WindSection(
        turbulence=TurbulenceSection(model="milspec", severity="light", seed=11, field="shared")
    )
    assert air_config(with_root, 7, 2).field_seed == field_seed(11)  # wind.turbulence.seed wins


def test_the_papers_missions_without_turbulence_fly_no_field():
    for path in sorted(missions_dir().glob("*.toml")):
        m = load_mission(path)
        cfg = air_config(m.wind, m.seed, m.n_members, m.sim.ground_altitude_m)
        if not m.wind.turbulence.enabled:
            assert cfg.field_seed is None, path.name
        elif m.n_members > 1:
            assert cfg.shared_field, path.name  # formation_wind: the shared field by default


# --- JSBSim fed through its gust properties -----------------------------------------------------


def _fly(backend, x0, u0, n=STEPS):
    xs, winds, pqrs = [backend.reset(x0, u0).copy()], [backend.wind_ned_m_s], [backend.turbulence_pqr_rad_s]
    for _ in range(n):
        xs.append(backend.step(u0).copy())
        winds.append(backend.wind_ned_m_s)
        pqrs.append(backend.turbulence_pqr_rad_s)
    return np.array(xs), np.array(winds), np.array(pqrs)


def _field(cfg, x0, b_m):
    """The mission's field made and reset apart from any backend."""
    f = shared_turbulence_field(cfg, wingspan_m=b_m, h_ref_m=H_REF)
    f.reset(x0, field_advection_ned_m_s(cfg, x0, H_REF))
    return f


@pytest.fixture(scope="module")
def jsbsim_flight(trimmed):
    x0, u0 = trimmed
    backend = JSBSimBackend(2, DT, earth=EARTH, air=air_config(WIND, 3, 2))
    xs, winds, pqrs = _fly(backend, x0, u0)
    return backend, xs, winds, pqrs


def test_jsbsim_flies_the_field_through_its_gust_properties_with_its_generator_off(trimmed, jsbsim_flight):
    """After step k + 1 JSBSim reports the total wind it applied: the steady wind plus the field at
    each member's position x_k and time t_k (written before the step)."""
    x0, _ = trimmed
    backend, xs, winds, pqrs = jsbsim_flight
    field = _field(air_config(WIND, 3, 2), x0, float(np.max(backend.params.b_m)))
    steady = np.array(WIND.steady_ned_m_s)
    for k in range(0, STEPS, 7):
        expected = steady + field.gusts_ned(k * DT, xs[k])
        np.testing.assert_allclose(winds[k + 1], expected, atol=1e-9, err_msg=f"step {k + 1}")
    gust = winds[-200:] - steady
    assert np.abs(gust).max() > 0.3  # the field blew (moderate, sigma ~ 3.2 m/s)
    for fdm in backend._fdms:
        assert fdm["atmosphere/turb-type"] == 0  # JSBSim's own generator is off
        assert fdm["atmosphere/p-turb-rad_sec"] == 0.0  # read-only: the file's own properties carry p, q, r
    # The rotational gusts reach the Aerosonde's damping terms through atmosphere/field-[pqr]-rad_sec.
    assert backend.feeds_field_rates
    assert np.abs(pqrs[-200:]).max() > 1e-4


def test_jsbsim_same_seed_same_flight_other_seed_other_field(trimmed, jsbsim_flight):
    x0, u0 = trimmed
    _, xs, winds, _pqrs = jsbsim_flight
    again = _fly(JSBSimBackend(2, DT, earth=EARTH, air=air_config(WIND, 3, 2)), x0, u0, 400)
    np.testing.assert_array_equal(again[0], xs[:401])
    np.testing.assert_array_equal(again[1], winds[:401])
    other = _fly(JSBSimBackend(2, DT, earth=EARTH, air=air_config(WIND, 4, 2)), x0, u0, 400)
    assert np.abs(other[1][-1] - winds[400]).max() > 1e-3


# --- the twin samples the same field, and meets JSBSim ---------------------------------------------


@pytest.fixture(scope="module")
def twin_flight(trimmed, jsbsim_flight):
    x0, u0 = trimmed
    jsb = jsbsim_flight[0]
    twin = TwinBackend(2, DT, params=jsb.params, env=Environment(h_ref_m=H_REF), air=air_config(WIND, 3, 2))
    xs, winds, _pqrs = _fly(twin, x0, u0)
    return twin, xs, winds


def test_the_twin_samples_the_same_field_at_its_own_states(trimmed, twin_flight):
    x0, _ = trimmed
    twin, xs, winds = twin_flight
    field = _field(air_config(WIND, 3, 2), x0, float(np.max(twin.params.b_m)))
    steady = np.array(WIND.steady_ned_m_s)
    for k in range(0, STEPS + 1, 7):
        np.testing.assert_allclose(winds[k], steady + field.gusts_ned(k * DT, xs[k]), atol=1e-12)
    assert np.abs(twin.turbulence_pqr_rad_s).max() > 1e-4  # the twin has the rotational terms


def test_jsbsim_and_the_twin_see_the_same_gust_at_the_same_member_and_time(trimmed, jsbsim_flight):
    """The twin's own air (its WindField), sampled at JSBSim's states x_k and times t_k, is the wind
    JSBSim applied over step k + 1, member by member."""
    x0, u0 = trimmed
    _, xj, wj, pj = jsbsim_flight
    twin = TwinBackend(2, DT, env=Environment(h_ref_m=H_REF), air=air_config(WIND, 3, 2))
    twin.reset(x0, u0)
    air = twin.air_source
    for k in range(1, STEPS):
        sample = air.sample(k, k * DT, xj[k])
        np.testing.assert_allclose(sample.wind_ned_m_s, wj[k + 1], atol=1e-9)
        np.testing.assert_allclose(sample.turbulence_pqr_rad_s, pj[k + 1], atol=1e-12)  # and its p, q, r
    assert np.abs(wj[-200:] - np.array(WIND.steady_ned_m_s)).max() > 0.3  # not a comparison of calm air


def test_crosscheck_passes_in_the_shared_field():
    """The cross-check's twin replays the air JSBSim applied (the shared field's gusts)."""
    r = run_crosscheck(CrosscheckSettings(duration_s=FADE_IN_S + 3.0, wind=WIND, seed=5))
    assert r.passed, r.max_error
    j = r.frame[r.frame.source == "jsbsim"]
    assert np.ptp(j.wind_d_m_s) > 0.3  # in moving air
    assert math.isfinite(r.max_error["x_m"])


def test_the_fields_campaign_sweeps_both_fields_of_formation_wind():
    from uav_jsbsim.campaign import load_campaign

    spec = load_campaign("formation_turbulence_fields.toml")
    assert [s.values for s in spec.sweeps] == [(("shared",), ("independent",))]
    assert spec.mission_path.name == "formation_wind.toml"
