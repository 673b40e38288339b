"""Obstacle avoidance modes: each member on its own side, or the formation on the leader's side."""

import numpy as np
import pytest

from uav_jsbsim.mission import mission_from_dict
from uav_jsbsim.sim.references import GuidanceLaws


def laws(avoiders):
    return GuidanceLaws(
        mission_from_dict(
            {
                "name": "pair",
                "sim": {"backend": "twin"},
                "reference": {"kind": "waypoints"},
                "formation": {"obstacle_avoiders": avoiders},
                "members": [
                    {"initial_position_m": [0.0, 0.0, -50.0], "waypoints_m": [[3000.0, 0.0, -50.0]]},
                    {
                        "initial_position_m": [0.0, 60.0, -50.0],
                        "waypoints_m": [[3000.0, 60.0, -50.0]],
                        "leader": 0,
                        "slot_offset_m": [0.0, 60.0, 0.0],
                    },
                ],
                "obstacles": [{"position_m": [200.0, 30.0, -50.0], "safety_radius_m": 20.0}],
            }
        )
    )


def states():
    # Both flying north; the obstacle is 30 m right of the leader and 30 m left of the follower.
    x = np.zeros((2, 12))
    x[:, 2] = -50.0
    x[1, 1] = 60.0
    x[:, 3] = 25.0
    return x


@pytest.mark.parametrize("avoiders", ["all", "formation"])
def test_avoidance_side(avoiders):
    _, _, diag = laws(avoiders).update(0.0, states())
    d = diag["delta_obstacle_rad_s"]
    assert np.all(np.abs(d) > 0.1)  # both inside the 250 m trigger (~202 m away)
    assert d[0] < 0  # obstacle on the leader's right: it turns left (negative course rate)
    if avoiders == "all":
        assert d[1] > 0  # on its own, the follower turns away to the right
    else:
        assert d[1] < 0  # as a formation, it turns left with the leader
        assert d[1] == pytest.approx(d[0])  # same distance, same log-law magnitude


def test_leader_only_mode_spares_followers_until_close():
    _, _, diag = laws("leader").update(0.0, states())
    d = diag["delta_obstacle_rad_s"]
    assert d[0] < 0 and d[1] == 0.0  # follower 202 m away: outside its 100 m safety-net trigger
