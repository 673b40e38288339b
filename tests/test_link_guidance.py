"""The formation laws over a radio link (sim/references.py LinkedGuidanceReferences).

Oracles: on trajectories that dead reckoning predicts exactly (a straight line, a constant
turn), old and lossy information must give the same commands as the exact states; when the
leader changes its turn rate they must differ. The fallback episode of an outage is worked by
hand from the latency, the timeout and the guidance ticks; the widened slot from the offset.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.references import GuidanceLaws, LinkedGuidanceReferences, guidance_references
from uav_jsbsim.sim.runner import run_mission

DT_S, EVERY = 0.005, 4
V = 25.0


def references(*overrides):
    m = load_mission("formation_obstacle.toml", ["logging.plots=false", *overrides])
    refs = guidance_references(
        GuidanceLaws(m), m.n_members, EVERY, preview_steps=10, ts_s=DT_S, dt_s=DT_S, preview="path"
    )
    return m, refs


def states(t: float, w_leader) -> np.ndarray:
    """Leader: from (0, 0) heading north, turn rate w_leader(t) (rad/s), integrated exactly for a step at
    most; follower: straight north 60 m to the east. alpha = beta = phi = theta = 0."""
    w0, w1, t1 = w_leader
    x = np.zeros((2, 12))
    x[:, 2], x[:, 3] = -50.0, V

    def arc(p, chi, w, dt):
        if abs(w) < 1e-15:
            return p + V * dt * np.array([math.cos(chi), math.sin(chi)]), chi
        r = V / w
        q = p + r * np.array([math.sin(chi + w * dt) - math.sin(chi), math.cos(chi) - math.cos(chi + w * dt)])
        return q, chi + w * dt

    p, chi = arc(np.zeros(2), 0.0, w0, min(t, t1))
    w = w0
    if t > t1:
        p, chi = arc(p, chi, w1, t - t1)
        w = w1
    x[0, 0:2], x[0, 8], x[0, 11] = p, math.atan2(math.sin(chi), math.cos(chi)), w
    x[1, 0], x[1, 1] = V * t, 60.0
    return x


def fly(refs, w_leader, duration_s: float = 2.0):
    rates, airspeed, diags = [], [], []
    for k in range(round(duration_s / DT_S)):
        t = k * DT_S
        ref = refs.update(k, t, states(t, w_leader))
        rates.append(ref.rates_rad_s.copy())
        airspeed.append(ref.airspeed_m_s.copy())
        if k % EVERY == 0:
            diags.append((t, dict(refs.diagnostics)))
    return np.array(rates), np.array(airspeed), diags


LOSSY = ['comms.model="radio"', "comms.latency_s=0.3", "comms.jitter_s=0.1",
         'comms.loss.model="gilbert_elliott"', "comms.loss.probability=0.3", "comms.loss.mean_burst=3",
         "comms.timeout_s=3"]  # fmt: skip


@pytest.mark.parametrize("w_leader", [(0.0, 0.0, 9.0), (0.05, 0.05, 9.0)], ids=["straight", "turning"])
def test_old_lossy_information_gives_the_exact_commands_when_dead_reckoning_is_exact(w_leader):
    _, ideal = references()
    _, lossy = references(*LOSSY)
    assert isinstance(lossy, LinkedGuidanceReferences) and not isinstance(ideal, LinkedGuidanceReferences)
    r_i, v_i, d_i = fly(ideal, w_leader)
    r_l, v_l, d_l = fly(lossy, w_leader)
    np.testing.assert_allclose(r_l, r_i, atol=1e-9)
    np.testing.assert_allclose(v_l, v_i, atol=1e-9)
    ages = np.array([d["leader_link_age_s"][1] for _, d in d_l])
    assert ages.max() > 0.4  # the information was old (latency 0.3 + jitter + losses)
    assert np.isnan([d["leader_link_age_s"][0] for _, d in d_l]).all()  # the master has no leader
    assert "leader_link_age_s" not in d_i[-1][1] and "link_fallback" not in d_i[-1][1]
    s = lossy.summary()["link"]
    assert s["0->1"]["dropped_loss"] > 0 and s["1->0"]["delivered"] > 0


def test_a_change_of_the_leaders_turn_reaches_the_follower_late():
    w_leader = (0.0, 0.1, 0.5)  # the leader starts a 0.1 rad/s turn at 0.5 s
    _, ideal = references()
    _, lossy = references(*LOSSY)
    r_i = fly(ideal, w_leader)[0]
    r_l = fly(lossy, w_leader)[0]
    before = slice(0, round(0.5 / DT_S))
    np.testing.assert_allclose(r_l[before], r_i[before], atol=1e-9)
    assert np.abs(r_l[:, 1] - r_i[:, 1]).max() > 1e-4  # the follower reacts to a predicted leader


def test_outage_fallback_and_rejoin_times_and_the_widened_slot():
    # latency 0.1 s: the last message before the outage [2, 5) s is sent at 1.8 s (in at 1.9 s); its age
    # passes the 1.01 s timeout after 2.81 s: the first guidance tick after that is 2.82 s. The first
    # message after it is sent at 5.0 s, in at 5.1 s, a guidance tick: re-join at 5.10 s.
    _, refs = references(
        'comms.model="radio"',
        "comms.timeout_s=1.01",
        "comms.outages=[{start_s=2.0, duration_s=3.0}]",
        'comms.fallback_prediction="dead_reckoning"',
    )
    _, _, diags = fly(refs, (0.0, 0.0, 9.0), duration_s=6.0)
    events = refs.summary()["link_fallback_events"]
    assert [(e["member"], e["event"]) for e in events] == [(1, "fallback"), (1, "rejoin")]
    t_fall, t_back = (e["t_s"] for e in events)
    assert t_fall == pytest.approx(2.82, abs=1e-9) and t_back == pytest.approx(5.10, abs=1e-9)
    for t, d in diags:
        on = bool(d["link_fallback"][1])
        assert on == (t_fall - 1e-9 <= t < t_back - 1e-9)
        assert not d["link_fallback"][0]
        # "widen": the slot 1.5 x 50 m east of the (exactly predicted) leader during the fallback
        leader_y = states(t, (0.0, 0.0, 9.0))[0, 1]
        assert d["slot_y_m"][1] - leader_y == pytest.approx(75.0 if on else 50.0, abs=1e-6)
    s = refs.summary()
    assert s["link"]["0->1"]["dropped_outage"] == 31  # sent at 1.9 ... 4.9 s
    assert s["link"]["0->1"]["longest_gap_s"] == pytest.approx(5.1 - 1.9)


def test_waypoints_fallback_drops_the_slot():
    _, refs = references(
        'comms.model="radio"',
        "comms.outages=[{start_s=2.0, duration_s=3.0}]",
        'comms.fallback="waypoints"',
        'comms.fallback_prediction="dead_reckoning"',
    )
    _, _, diags = fly(refs, (0.0, 0.0, 9.0), duration_s=4.0)
    on = [d for _, d in diags if d["link_fallback"][1]]
    assert on and all(not d["law_slot"][1] for d in on)
    assert all(d["law_slot"][1] for t, d in diags if t < 2.8)


def test_separation_margin_grows_with_the_age():
    # members 35 m apart side by side, beyond d0 = 30 m: no repulsion on exact information; with 0.5 s
    # old information and a margin of 20 m per s of age the repulsion distance is 40 m
    _, refs = references(
        'comms.model="radio"', "comms.latency_s=0.5", "comms.timeout_s=5", "comms.age_margin_m_s=20"
    )
    x = states(0.0, (0.0, 0.0, 9.0))
    x[1, 1] = 35.0  # 35 m apart: beyond d0 = 30 m
    for k in range(0, 201):
        x_k = x.copy()
        x_k[:, 0] = V * k * DT_S
        refs.update(k, k * DT_S, x_k)
    d = refs.diagnostics  # at 1.0 s: the newest message is 0.5 s old: d0 = 30 + 20 x 0.5 = 40 m > 35 m
    assert d["law_repulsion"].all()
    _, ideal = references()
    for k in range(0, 201):
        x_k = x.copy()
        x_k[:, 0] = V * k * DT_S
        ideal.update(k, k * DT_S, x_k)
    assert not ideal.diagnostics["law_repulsion"].any()


@pytest.mark.slow
def test_same_seed_same_log_on_the_twin_and_the_columns(tmp_path):
    over = ["sim.backend=twin", "sim.duration_s=8", "logging.plots=false", "logging.solve_time=false"]
    m = load_mission("formation_link.toml", over)
    a = run_mission(m, tmp_path / "a", progress=False)
    b = run_mission(m, tmp_path / "b", progress=False)
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()
    log = pd.read_csv(tmp_path / "a" / "log.csv")
    slave = log[log.member == "slave"]
    assert slave.leader_link_age_s.between(0.0, 1.0).all() and slave.leader_link_age_s.max() >= 0.1
    assert log[log.member == "master"].leader_link_age_s.isna().all()
    assert not log.link_fallback.any()
    link = a.summary["link"]
    assert link == b.summary["link"] and link["0->1"]["sent"] == 81
    other = run_mission(
        load_mission("formation_link.toml", [*over, "seed=1"]), tmp_path / "c", progress=False
    )
    assert other.summary["link"] != link


@pytest.mark.parametrize("avoidance", ["own", "formation", "leader"])
def test_fallback_avoidance_gives_the_follower_its_own_obstacle_law(avoidance):
    from uav_jsbsim.guidance.formation_types import AVOIDER_CODES, FormationGains

    _, refs = references(
        'comms.model="radio"', "comms.outages=[{start_s=2.0, duration_s=3.0}]",
        f'comms.fallback_avoidance="{avoidance}"', 'comms.fallback_prediction="dead_reckoning"',
    )  # fmt: skip
    fly(refs, (0.0, 0.0, 9.0), duration_s=3.5)  # in the fallback since 2.82 s
    ages = refs.link.ages(3.5)
    constants, _ = refs._member_constants(3.5, ages)
    at = FormationGains._fields.index("avoiders")
    assert constants[0][2][at] == AVOIDER_CODES["rigid"]  # the master keeps the mission's mode
    expected = {"own": "all", "formation": "formation", "leader": "rigid"}[avoidance]
    assert constants[1][2][at] == AVOIDER_CODES[expected]


@pytest.mark.slow
def test_a_leader_predicted_by_its_laws_keeps_the_slave_clear_through_an_outage_and_it_rejoins(tmp_path):
    # formation_link on the twin, the obstacle moved to (450, 450) so that the formation reaches it as a
    # 10 s total outage starts (10 s, the slave falls back at 10.8 s): the master's "rigid" plan turns it
    # away, which a dead-reckoned master (straight on) does not show; flown that way the slave passes
    # 47.5 m from the centre, inside the 60 m safety radius. Predicted by the laws (the defaults) the
    # slave keeps the plan for its slot: outside the radius, and back within 5 m of its slot (from the
    # true states: the master's position + 50 m east) within 30 s of the link's return at 20 s.
    over = ["sim.backend=twin", "sim.duration_s=45", "logging.plots=false", "logging.solve_time=false",
            "obstacles.0.position_m=[450.0, 450.0, -50.0]",
            "comms.outages=[{start_s=10.0, duration_s=10.0}]"]  # fmt: skip
    m = load_mission("formation_link.toml", over)
    assert (m.comms.fallback_prediction, m.comms.fallback_avoidance) == ("laws", "leader")
    out = run_mission(m, tmp_path, progress=False)
    events = out.summary["link_fallback_events"]
    assert [(e["member"], e["event"]) for e in events] == [(1, "fallback"), (1, "rejoin")]
    log = pd.read_csv(tmp_path / "log.csv")
    a, b = (log[log.member == n].reset_index(drop=True) for n in ("master", "slave"))
    t = a.t_s.to_numpy()
    centre = np.array([450.0, 450.0])
    for member in (a, b):
        assert np.hypot(member.x_m - centre[0], member.y_m - centre[1]).min() > 60.0
    assert np.hypot(a.x_m - b.x_m, a.y_m - b.y_m).min() > m.formation.min_separation_m
    slot_err = np.hypot(a.x_m - b.x_m, a.y_m + 50.0 - b.y_m).to_numpy()
    late = np.flatnonzero((t > 20.0) & (slot_err > 5.0))
    assert late.size and t[late[-1]] - 20.0 < 30.0  # it was away, and it is back within 30 s
