"""Gymnasium environments: one member of a mission driven by the agent, the others by their guidance.

``FormationFollower-v0`` (:class:`FormationFollowerEnv`): the follower of the paper's
formation (``formation_obstacle.toml``): keep the slot 50 m east of the master, past the
obstacle. ``Waypoints-v0`` (:class:`WaypointsEnv`): the single aircraft of
``waypoints.toml``, flying its waypoints: the simplest start. Spaces, reward and
endings: :mod:`uav_jsbsim.envs.core`.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np

from uav_jsbsim.envs.core import N_OBS, OBS_LIMIT, EpisodeOptions, FlightCore
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission

__all__ = ["FormationFollowerEnv", "MemberEnv", "WaypointsEnv"]


class MemberEnv(gym.Env):
    """One member of ``mission`` (``member``: its name or index) as a Gymnasium environment.

    Parameters
    ----------
    mission : a mission file, a shipped mission's name, or a :class:`~uav_jsbsim.mission.Mission`
    member : the member the agent flies (default: the first follower, else member 0)
    backend : "jsbsim" or "twin" (default: the mission's ``sim.backend``)
    overrides : ``key=value`` mission overrides (for a mission file), e.g. ``("sim.duration_s=60",)``
    agent_every : simulation ticks per agent step (default ``sim.guidance_every``)
    """

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(
        self,
        mission: str | Path | Mission = "formation_obstacle.toml",
        *,
        member: str | int | None = None,
        backend: str | None = None,
        overrides: tuple[str, ...] = (),
        agent_every: int | None = None,
        render_mode: None = None,
    ) -> None:
        self.core = FlightCore.open(mission, backend, overrides, agent_every, render_mode)
        self.member = self._member_index(member)
        self.agent_name = self.core.names[self.member]
        self._agents = np.array([self.member])
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, shape=(N_OBS,), dtype=np.float32)
        self.render_mode = None

    def _member_index(self, member: str | int | None) -> int:
        names = self.core.names
        if member is None:
            followers = [i for i, ld in enumerate(self.core.leaders) if ld is not None]
            return followers[0] if followers else 0
        if isinstance(member, str):
            if member not in names:
                raise UserError(f"member {member!r} is not in the mission; its members are {names}")
            return names.index(member)
        if not 0 <= int(member) < len(names):
            raise UserError(f"member index {member} is outside [0, {len(names) - 1}]")
        return int(member)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.core.reset(self.np_random, EpisodeOptions.from_dict(options))
        return obs[self.member], {"t_s": 0.0, "member": self.agent_name}

    def step(self, action):
        r = self.core.step(np.asarray(action, dtype=float)[None, :], self._agents)
        i = self.member
        info = r.member_info(i, "target_distance_m", "obstacle_margin_m", "neighbour_distance_m")
        return r.observations[i], float(r.rewards[i]), r.terminated, r.truncated, info

    def close(self) -> None:
        self.core.close()


class FormationFollowerEnv(MemberEnv):
    """The follower ("slave") of the paper's formation with the obstacle (``formation_obstacle.toml``)."""

    def __init__(self, mission: str | Path | Mission = "formation_obstacle.toml", **kwargs) -> None:
        super().__init__(mission, **kwargs)
        if self.core.leaders[self.member] is None:
            raise UserError(f"FormationFollower needs a follower; member {self.agent_name!r} has no leader")


class WaypointsEnv(MemberEnv):
    """The single aircraft of ``waypoints.toml`` flying its waypoints (progress reward)."""

    def __init__(self, mission: str | Path | Mission = "waypoints.toml", **kwargs) -> None:
        super().__init__(mission, **kwargs)
