"""The radio link between members (guidance/link.py): settings, message statistics, dead reckoning.

Oracles: the configuration itself (rate, latency, loss fraction, Gilbert-Elliott mean burst),
with tolerances of four standard errors computed from the sample size of a long seeded run;
hand-worked dead-reckoning cases (a straight line, a quarter circle); an outage window and a
range limit checked message by message.
"""

from __future__ import annotations

import math
import pickle
import tomllib
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim.config import ConfigError
from uav_jsbsim.errors import UserError
from uav_jsbsim.guidance.link import (
    CommsSection,
    IdealLink,
    LinkOverride,
    LossSection,
    OutageSpec,
    RadioLink,
    dead_reckon,
)
from uav_jsbsim.mission import dump_mission, load_mission, mission_from_dict
from uav_jsbsim.paths import missions_dir

DT_S = 0.005  # simulation tick of the shipped missions


def state(x=0.0, y=0.0, z=-50.0, vt=25.0, phi=0.0, theta=0.0, psi=0.0, p=0.0, q=0.0, r=0.0):
    """A (12,) state: alpha = beta = 0, so the velocity is along the body x axis."""
    return np.array([x, y, z, vt, 0.0, 0.0, phi, theta, psi, p, q, r], dtype=float)


def fly_link(
    comms: CommsSection, duration_s: float, *, seed: int = 1, n: int = 2, positions=None
) -> RadioLink:
    """Drive a link tick by tick (send every tick, receive every 4th as the guidance does)."""
    link = RadioLink(comms, n, seed)
    x = np.array([state(y=60.0 * i) for i in range(n)])
    for k in range(round(duration_s / DT_S) + 1):
        t = k * DT_S
        if positions is not None:
            x[:, 0:3] = positions(t)
        link.send(t, x)
        if k % 4 == 0:
            link.receive(t)
    return link


def radio(**kw) -> CommsSection:
    return CommsSection(model="radio", **kw)


# --- message statistics against the configuration --------------------------------------------------


def test_bernoulli_link_delivers_rate_latency_and_loss_of_its_configuration():
    p, rate, lat, jit = 0.2, 10.0, 0.1, 0.04
    link = fly_link(
        radio(rate_hz=rate, latency_s=lat, jitter_s=jit, loss=LossSection("bernoulli", p)), 1000.0
    )
    for key, st in link.stats.items():
        n = st.sent
        assert n == 10_001  # t = 0, 0.1, ..., 1000 s
        # loss fraction: binomial, sd sqrt(p (1 - p) / n)
        assert abs(st.lost / n - p) < 4 * math.sqrt(p * (1 - p) / n)
        in_flight = sum((s, r) == key for _, _, s, r, _ in link._in_flight)
        assert st.delivered + st.dropped + in_flight == n
        # delivered rate (per s) = rate (1 - p), the same binomial error scaled by the rate
        assert abs(st.delivered / 1000.0 - rate * (1 - p)) < 4 * rate * math.sqrt(p * (1 - p) / n)
        # latency: latency + jitter u, u ~ U(0, 1): mean lat + jit / 2, sd jit / sqrt(12)
        lat_s = np.asarray(st.latencies_s)
        assert abs(lat_s.mean() - (lat + jit / 2)) < 4 * jit / math.sqrt(12 * lat_s.size)
        assert lat_s.min() >= lat and lat_s.max() < lat + jit
        # 95th percentile of U(lat, lat + jit)
        assert abs(np.percentile(lat_s, 95) - (lat + 0.95 * jit)) < 0.01 * jit + 4 * jit * math.sqrt(
            0.95 * 0.05 / lat_s.size
        )
        # Bernoulli bursts are geometric: mean 1 / (1 - p)
        bursts = st.loss_bursts()
        b = 1 / (1 - p)
        assert abs(np.mean(bursts) - b) < 4 * math.sqrt(p / (1 - p) ** 2 / len(bursts))


def test_gilbert_elliott_link_has_the_configured_loss_fraction_and_mean_burst():
    p, b = 0.3, 4.0
    loss = LossSection("gilbert_elliott", p, b)
    link = fly_link(radio(loss=loss), 2000.0)
    r = 1 / b  # P(bad -> good)
    q = p * r / (1 - p)  # P(good -> bad)
    assert loss.p_good_to_bad == pytest.approx(q) and loss.p_bad_to_good == pytest.approx(r)
    lam = 1 - q - r  # the chain's second eigenvalue: the fraction's variance is inflated by (1+l)/(1-l)
    for st in link.stats.values():
        n = st.sent
        sd_fraction = math.sqrt(p * (1 - p) / n * (1 + lam) / (1 - lam))
        assert abs(st.lost / n - p) < 4 * sd_fraction
        bursts = st.loss_bursts()
        # burst lengths are geometric on {1, 2, ...} with success probability r: mean b, var (1 - r) / r^2
        assert abs(np.mean(bursts) - b) < 4 * math.sqrt((1 - r) / r**2 / len(bursts))
        # and much longer than Bernoulli's bursts at the same loss fraction (1 / (1 - p) = 1.43)
        assert np.mean(bursts) > 3.0


def test_an_overridden_link_flies_its_own_settings_and_the_others_the_missions():
    # three members; uav1 -> uav2 has its own rate, latency, jitter and loss, uav3 -> uav1 its own latency
    own = LinkOverride(
        "uav1", "uav2", rate_hz=4.0, latency_s=0.3, jitter_s=0.1, loss=LossSection("bernoulli", 0.5)
    )
    comms = radio(rate_hz=10.0, latency_s=0.1, links=(own, LinkOverride("uav3", "uav1", latency_s=0.02)))
    link = fly_link(comms, 200.0, n=3)
    for key, st in link.stats.items():
        rate, lat, jit, p = {(0, 1): (4.0, 0.3, 0.1, 0.5), (2, 0): (10.0, 0.02, 0.0, 0.0)}.get(
            key, (10.0, 0.1, 0.0, 0.0)
        )
        assert st.sent == round(200 * rate) + 1  # t = 0, 1/rate, ..., 200 s
        lat_s = np.asarray(st.latencies_s)
        if jit:  # U(lat, lat + jit): mean lat + jit / 2, sd jit / sqrt(12)
            assert abs(lat_s.mean() - (lat + jit / 2)) < 4 * jit / math.sqrt(12 * lat_s.size)
        else:
            np.testing.assert_allclose(lat_s, lat, atol=1e-12)
        n = st.sent  # delivered rate (1 - p) rate, binomial error
        assert abs(st.delivered / 200.0 - rate * (1 - p)) < 4 * rate * math.sqrt(p * (1 - p) / n) + 0.01
        assert (st.lost == 0) == (p == 0)
    # the overridden link's settings, the others' the mission's
    assert link.settings[(0, 1)].latency_s == 0.3 and link.settings[(1, 0)].latency_s == 0.1


def test_links_are_seeded_apart_and_reproducible():
    c = radio(jitter_s=0.05, loss=LossSection("bernoulli", 0.3))
    a, b, other = (
        fly_link(c, 50.0, seed=5, n=3),
        fly_link(c, 50.0, seed=5, n=3),
        fly_link(c, 50.0, seed=6, n=3),
    )
    seq = {k: v.loss_sequence for k, v in a.stats.items()}
    assert seq == {k: v.loss_sequence for k, v in b.stats.items()}
    assert a.summary() == b.summary()
    assert seq != {k: v.loss_sequence for k, v in other.stats.items()}
    # every directed link has its own stream
    assert len({tuple(s) for s in seq.values()}) == len(seq) == 6


def test_outage_window_is_honoured_exactly():
    start, dur, lat = 5.03, 10.0, 0.1
    link = fly_link(radio(latency_s=lat, outages=(OutageSpec(start, dur),)), 30.0)
    for st in link.stats.values():
        arrivals = np.asarray(st.arrivals_s)
        stamps = arrivals - np.asarray(st.latencies_s)
        # nothing is received during [start, start + dur); nothing sent in it gets through
        assert not np.any((arrivals >= start) & (arrivals < start + dur))
        assert not np.any((stamps >= start) & (stamps < start + dur))
        # the messages whose flight overlaps the window are lost: sent at 5.0 ... 15.0 s (101)
        assert st.in_outage == 101
        assert arrivals[arrivals < start].max() == pytest.approx(4.9 + lat)  # sent 4.9, in at 5.0
        assert arrivals[arrivals >= start].min() == pytest.approx(15.1 + lat)
        assert st.summary(30.0)["longest_gap_s"] == pytest.approx(15.2 - 5.0)


def test_outage_of_one_member_cuts_only_its_links():
    link = fly_link(radio(outages=(OutageSpec(2.0, 3.0, members=(2,)),)), 10.0, n=3)
    for (s, r), st in link.stats.items():
        assert (st.in_outage > 0) == (2 in (s, r))


def test_range_limit_drops_exactly_the_messages_sent_beyond_it():
    # member 1 flies away from member 0 at 25 m/s along north: beyond 400 m after t = 16 s
    def positions(t):
        return np.array([[0.0, 0.0, -50.0], [25.0 * t, 0.0, -50.0]])

    link = fly_link(radio(range_m=400.0), 30.0, positions=positions)
    for st in link.stats.values():
        stamps = np.asarray(st.arrivals_s) - np.asarray(st.latencies_s)
        assert stamps.max() == pytest.approx(16.0)  # 25 * 16 = 400 m: still within
        assert st.out_of_range == 140  # sent at 16.1 ... 30.0 s


def test_newest_message_wins_and_ages_grow_between_messages():
    link = RadioLink(radio(latency_s=0.1, jitter_s=0.5), 2, 3)
    x = np.array([state(), state(y=60.0)])
    for k in range(2001):
        t = k * DT_S
        x[:, 0] = 25.0 * t
        link.send(t, x)
        link.receive(t)
        age = link.ages(t)[1, 0]
        assert 0.0 <= age <= 0.1 + 0.5 + 0.1 + 1e-9 or t < 0.7  # latency + jitter + period
        # the held message is the newest sent of those that have arrived
        assert link.latest[1, 0, 0] == pytest.approx(25.0 * link.stamp_s[1, 0])


def test_ideal_link_is_the_truth():
    x = np.array([state(), state(y=60.0, psi=0.3)])
    views, ages = IdealLink(2).views(1.0, x)
    assert views.shape == (2, 2, 12) and np.array_equal(views[0], x) and np.array_equal(views[1], x)
    assert not ages.any()


# --- dead reckoning: hand-worked cases ---------------------------------------------------------------


def test_dead_reckoning_straight_line():
    out = dead_reckon(np.array([state(x=10.0, psi=0.0), state(psi=math.pi / 2)]), 2.0)
    np.testing.assert_allclose(out[0, 0:3], [10.0 + 50.0, 0.0, -50.0], atol=1e-9)
    np.testing.assert_allclose(out[1, 0:3], [0.0, 50.0, -50.0], atol=1e-9)
    # a climb at gamma = theta = 0.1 rad (alpha = 0): 25 sin(0.1) m/s up
    c = dead_reckon(state(theta=0.1), 2.0)[0]
    np.testing.assert_allclose(c[0:3], [50.0 * math.cos(0.1), 0.0, -50.0 - 50.0 * math.sin(0.1)], atol=1e-9)


def test_dead_reckoning_quarter_turn():
    # r = 0.1 rad/s wings level: radius 25 / 0.1 = 250 m; after pi/2 / 0.1 s a right turn from north
    # ends 250 m north and 250 m east, heading east
    age = (math.pi / 2) / 0.1
    out = dead_reckon(state(r=0.1), age)[0]
    np.testing.assert_allclose(out[0:3], [250.0, 250.0, -50.0], atol=1e-9)
    assert out[8] == pytest.approx(math.pi / 2)
    # banked 30 deg: psi_dot = q sin(phi) + r cos(phi) = 0.05 * 0.5 + 0.05 sqrt(3) * sqrt(3) / 2 = 0.1
    banked = state(phi=math.pi / 6, q=0.05, r=0.05 * math.sqrt(3))
    out = dead_reckon(banked, age)[0]
    np.testing.assert_allclose(out[0:3], [250.0, 250.0, -50.0], atol=1e-9)
    # a half turn left from east: 2 R south... from heading east (psi = pi/2), r < 0: centre to the north
    out = dead_reckon(state(psi=math.pi / 2, r=-0.1), 2 * age)[0]
    np.testing.assert_allclose(out[0:3], [500.0, 0.0, -50.0], atol=1e-9)
    assert out[8] == pytest.approx(-math.pi / 2)
    # age 0 and NaN: the message itself
    assert np.array_equal(dead_reckon(state(r=0.1), 0.0)[0], state(r=0.1))
    assert np.array_equal(dead_reckon(state(r=0.1), math.nan)[0], state(r=0.1))


# --- settings: every one tried wrong ---------------------------------------------------------------


def load(*overrides):
    return load_mission("formation_obstacle.toml", ["logging.plots=false", *overrides])


RADIO = 'comms.model="radio"'
LINK = '{sender="master", receiver="slave"'  # an entry of comms.links, its closing brace to come


def test_shipped_default_is_ideal_and_formation_link_is_radio():
    assert load().comms == CommsSection()
    m = load_mission("formation_link.toml")
    c = m.comms
    assert (c.model, c.rate_hz, c.latency_s, c.loss.model, c.loss.probability) == (
        "radio",
        10.0,
        0.1,
        "bernoulli",
        0.2,
    )


@pytest.mark.parametrize(
    ("overrides", "words"),
    [
        (['comms.model="radios"'], "comms.model"),
        (["comms.latency_s=0.2"], "applies to comms.model = 'radio'"),  # set on the ideal link
        ([RADIO, 'comms.rate_hz="fast"'], "comms.rate_hz must be a number"),
        ([RADIO, "comms.rate_hz=nan"], "comms.rate_hz must be finite"),
        ([RADIO, "comms.rate_hz=0"], "comms.rate_hz must be within"),
        ([RADIO, "comms.rate_hz=-5"], "comms.rate_hz must be within"),
        ([RADIO, "comms.rate_hz=1e9"], "comms.rate_hz must be within"),
        ([RADIO, "comms.rate_hz=500"], "faster than one broadcast per simulation tick"),
        ([RADIO, "comms.latency_s=-0.1"], "comms.latency_s must be within"),
        ([RADIO, "comms.latency_s=1e6"], "comms.latency_s must be within"),
        ([RADIO, "comms.jitter_s=nan"], "comms.jitter_s must be finite"),
        ([RADIO, "comms.jitter_s=-1"], "comms.jitter_s must be within"),
        ([RADIO, "comms.range_m=0"], "comms.range_m must be within"),
        ([RADIO, "comms.range_m=-10"], "comms.range_m must be within"),
        ([RADIO, "comms.range_m=1e12"], "comms.range_m must be within"),
        ([RADIO, "comms.timeout_s=0"], "comms.timeout_s must be within"),
        ([RADIO, "comms.timeout_s=0.15"], "cannot tell a silent leader"),  # < latency + 1/rate
        ([RADIO, "comms.latency_s=2.0"], "cannot tell a silent leader"),  # latency > timeout
        ([RADIO, "comms.timeout_s=1e9"], "comms.timeout_s must be within"),
        ([RADIO, 'comms.fallback="panic"'], "comms.fallback"),
        ([RADIO, 'comms.fallback_avoidance="none"'], "comms.fallback_avoidance"),
        ([RADIO, "comms.fallback_avoidance=1"], "comms.fallback_avoidance"),
        ([RADIO, 'comms.fallback_prediction="oracle"'], "comms.fallback_prediction"),
        ([RADIO, 'comms.fallback_avoidance="own"'], "cannot go with comms.fallback_prediction = 'laws'"),
        ([RADIO, 'comms.fallback_avoidance="formation"'], "cannot go with comms.fallback_prediction"),
        ([RADIO, "comms.fallback_slot_scale=0.5"], "comms.fallback_slot_scale must be within"),
        ([RADIO, "comms.fallback_slot_scale=nan"], "comms.fallback_slot_scale must be finite"),
        ([RADIO, "comms.age_margin_m_s=-1"], "comms.age_margin_m_s must be within"),
        ([RADIO, "comms.age_margin_m_s=1e5"], "comms.age_margin_m_s must be within"),
        ([RADIO, "comms.latency=0.1"], "unknown key comms.latency"),
        ([RADIO, 'comms.links=[{sender="master", receiver="master"}]'], "does not send to itself"),
        (
            [RADIO, 'comms.links=[{sender="master", receiver="slav"}]'],
            "comms.links[0].receiver = 'slav' is not",
        ),
        (
            [RADIO, 'comms.links=[{sender="leader", receiver="slave"}]'],
            "comms.links[0].sender = 'leader' is not",
        ),
        (
            [RADIO, f"comms.links=[{LINK}}}, {LINK}}}]"],
            "comms.links[1] is the link 'master' -> 'slave' again",
        ),
        ([RADIO, f"comms.links=[{LINK}, latncy_s=0.3}}]"], "unknown key comms.links[0].latncy_s"),
        ([RADIO, 'comms.links=[{sender="master"}]'], "missing required key comms.links[0].receiver"),
        ([RADIO, f"comms.links=[{LINK}, latency_s=nan}}]"], "comms.links[0].latency_s must be finite"),
        ([RADIO, f"comms.links=[{LINK}, latency_s=-0.1}}]"], "comms.links[0].latency_s must be within"),
        ([RADIO, f"comms.links=[{LINK}, jitter_s=1e9}}]"], "comms.links[0].jitter_s must be within"),
        ([RADIO, f"comms.links=[{LINK}, rate_hz=0.0}}]"], "comms.links[0].rate_hz must be within"),
        ([RADIO, f"comms.links=[{LINK}, rate_hz=500.0}}]"], "faster than one broadcast per simulation"),
        ([RADIO, f"comms.links=[{LINK}, range_m=-5.0}}]"], "comms.links[0].range_m must be within"),
        ([RADIO, f'comms.links=[{LINK}, latency_s="slow"}}]'], "comms.links[0].latency_s must be a number"),
        (
            [RADIO, f"comms.links=[{LINK}, latency_s=0.95}}]"],
            "comms.links[0] ('master' -> 'slave'): its newest",
        ),
        (
            [RADIO, f'comms.links=[{LINK}, loss={{model="bernoulli", probability=nan}}}}]'],
            "comms.links[0].loss.probability must be finite",
        ),
        (
            [RADIO, f'comms.links=[{LINK}, loss={{model="bernoulli", probability=1.5}}}}]'],
            "comms.links[0].loss.probability must be within",
        ),
        ([f"comms.links=[{LINK}}}]"], "comms.links applies to comms.model = 'radio'"),
        # an entry the mission does not define: named as missing, not as "must be a list"
        ([RADIO, "comms.links.0.latency_s=-1"], "comms.links has no entry 0"),
        ([RADIO, 'comms.loss.model="bernouli"'], "comms.loss.model"),
        ([RADIO, "comms.loss.probabilty=0.1"], "unknown key comms.loss.probabilty"),
        ([RADIO, "comms.loss.probability=0.2"], "with 'none' nothing is lost"),
        ([RADIO, 'comms.loss.model="bernoulli"', "comms.loss.probability=1.0"], "within [0, 0.95]"),
        ([RADIO, 'comms.loss.model="bernoulli"', "comms.loss.probability=-0.1"], "within [0, 0.95]"),
        ([RADIO, 'comms.loss.model="bernoulli"', "comms.loss.probability=nan"], "must be finite"),
        (
            [RADIO, 'comms.loss.model="bernoulli"', "comms.loss.probability=0.2", "comms.loss.mean_burst=3"],
            "mean_burst applies to model = 'gilbert_elliott'",
        ),
        (
            [RADIO, 'comms.loss.model="gilbert_elliott"', "comms.loss.probability=0.2"],
            "comms.loss.model = 'gilbert_elliott' needs loss.mean_burst",
        ),
        (
            [
                RADIO,
                'comms.loss.model="gilbert_elliott"',
                "comms.loss.probability=0.2",
                "comms.loss.mean_burst=0.5",
            ],
            "comms.loss.mean_burst must be within",
        ),
        (
            [
                RADIO,
                'comms.loss.model="gilbert_elliott"',
                "comms.loss.probability=0.9",
                "comms.loss.mean_burst=2",
            ],
            "P(good -> bad)",
        ),
        (
            [
                RADIO,
                'comms.loss.model="gilbert_elliott"',
                "comms.loss.probability=0.2",
                "comms.loss.mean_burst=1e9",
            ],
            "comms.loss.mean_burst must be within",
        ),
        ([RADIO, "comms.outages=[{start_s=-1.0, duration_s=5.0}]"], "start_s must be >= 0"),
        ([RADIO, "comms.outages=[{start_s=10.0, duration_s=0.0}]"], "duration_s must be within"),
        ([RADIO, "comms.outages=[{start_s=10.0, duration_s=nan}]"], "duration_s must be finite"),
        ([RADIO, "comms.outages=[{start_s=10.0, duration_s=5.0, members=[7]}]"], "names a member beyond"),
        ([RADIO, "comms.outages=[{start_s=10.0, duration_s=5.0, members=[1, 1]}]"], "lists a member twice"),
        ([RADIO, "comms.outages=[{start_s=1e5, duration_s=5.0}]"], "after the end of the run"),
        ([RADIO, "comms.outages=[{start_s=10.0, duration_s=5.0, member=[1]}]"], "unknown key"),
    ],
)
def test_every_comms_setting_tried_wrong_is_refused_naming_it(overrides, words):
    with pytest.raises((UserError, ConfigError)) as err:
        load(*overrides)
    assert words in str(err.value)


def test_radio_link_is_refused_where_no_formation_laws_run():
    with pytest.raises(UserError) as err:
        load_mission("waypoints.toml", [RADIO])
    assert "needs reference.kind = 'waypoints' and at least two members" in str(err.value)


def test_comms_settings_reach_the_mission_by_override():
    m = load(RADIO, "comms.rate_hz=5", "comms.latency_s=0.3", "comms.jitter_s=0.05", "comms.range_m=2000",
             'comms.loss.model="gilbert_elliott"', "comms.loss.probability=0.2", "comms.loss.mean_burst=3",
             "comms.outages=[{start_s=100.0, duration_s=10.0, members=[1]}]", "comms.timeout_s=2",
             'comms.fallback="waypoints"', "comms.fallback_slot_scale=2", 'comms.fallback_avoidance="own"',
             'comms.fallback_prediction="dead_reckoning"', "comms.age_margin_m_s=3")  # fmt: skip
    c = m.comms
    assert (c.rate_hz, c.latency_s, c.jitter_s, c.range_m, c.timeout_s) == (5.0, 0.3, 0.05, 2000.0, 2.0)
    assert c.loss == LossSection("gilbert_elliott", 0.2, 3.0)
    assert c.outages == (OutageSpec(100.0, 10.0, (1,)),)
    assert (c.fallback, c.fallback_slot_scale, c.age_margin_m_s) == ("waypoints", 2.0, 3.0)
    assert (c.fallback_avoidance, c.fallback_prediction) == ("own", "dead_reckoning")


def test_a_link_override_reaches_the_mission_by_override_and_by_its_index():
    # --set of the whole list, then of one entry's field by its index (how sweeps and dispersions set it)
    m = load(RADIO, f'comms.links=[{LINK}, loss={{model="bernoulli", probability=0.3}}}}]',
             "comms.links.0.latency_s=0.25", "comms.links.0.range_m=800")  # fmt: skip
    (o,) = m.comms.links
    assert (o.sender, o.receiver, o.latency_s, o.range_m, o.rate_hz) == ("master", "slave", 0.25, 800.0, None)
    assert o.loss == LossSection("bernoulli", 0.3)
    s = m.comms.settings(o)
    assert (s.latency_s, s.rate_hz, s.range_m, s.loss.probability) == (0.25, 10.0, 800.0, 0.3)
    # the run folder's copy of the mission gives it back; the mission stays picklable
    assert mission_from_dict(tomllib.loads(dump_mission(m))).comms == m.comms
    assert pickle.loads(pickle.dumps(m)).comms == m.comms


def test_a_link_override_is_swept_and_dispersed_by_a_campaign(tmp_path):
    from uav_jsbsim.campaign.draws import plan
    from uav_jsbsim.campaign.spec import campaign_from_dict

    # the mission file has the link's entry; the campaign varies its fields by their dotted names
    text = (missions_dir() / "formation_link.toml").read_text()
    mission = tmp_path / "links.toml"
    mission.write_text(f'{text}\n[[comms.links]]\nsender = "slave"\nreceiver = "master"\nlatency_s = 0.1\n')
    spec = campaign_from_dict(
        {
            "mission": str(mission),
            "runs": 3,
            "seed": 5,
            "sweep": [{"field": "comms.links.0.latency_s", "values": [0.0, 0.4]}],
            "dispersion": [
                {"field": "comms.links.0.jitter_s", "distribution": "uniform", "low": 0.0, "high": 0.2}
            ],
        },
        tmp_path / "campaign.toml",
    )
    runs = plan(spec).runs
    assert len(runs) == 6
    for r in runs:
        (o,) = r.mission.comms.links
        assert (o.sender, o.receiver) == ("slave", "master")
        assert o.latency_s == r.inputs["comms.links.0.latency_s"] and 0.0 <= o.jitter_s <= 0.2
        assert r.mission.comms.latency_s == 0.1  # the mission's, for the other link
    assert {r.mission.comms.links[0].latency_s for r in runs} == {0.0, 0.4}
    assert len({r.mission.comms.links[0].jitter_s for r in runs}) == 6  # one draw per run


def test_the_comms_page_example_is_a_valid_comms_table():
    import re

    from uav_jsbsim.config import read_toml

    page = (Path(__file__).resolve().parents[1] / "docs" / "comms.md").read_text(encoding="utf-8")
    example = tomllib.loads(re.search(r"```toml\n(.*?)```", page, re.S).group(1))
    data = read_toml(missions_dir() / "formation_link.toml")
    data["comms"] = example["comms"]
    c = mission_from_dict(data).comms
    assert c.links[0].key == ("master", "slave") and c.outages[0].start_s == 102.0
