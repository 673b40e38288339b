"""A PettingZoo ``ParallelEnv``: every member of a mission is an agent (named as in the mission).

All agents act at once; the simulation steps them in lockstep, so an episode ends for all
together (a crash, collision or obstacle violation of any member terminates every agent;
the mission's duration truncates every agent). Spaces, reward and endings:
:mod:`uav_jsbsim.envs.core`.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from uav_jsbsim.envs.core import N_OBS, OBS_LIMIT, EpisodeOptions, FlightCore
from uav_jsbsim.mission import Mission

__all__ = ["FormationParallelEnv", "parallel_env"]


class FormationParallelEnv(ParallelEnv):
    """Every member of ``mission`` an agent; keywords as :class:`~uav_jsbsim.envs.single.MemberEnv`."""

    metadata: ClassVar[dict] = {"render_modes": [], "name": "uav_jsbsim_formation_v0"}

    def __init__(
        self,
        mission: str | Path | Mission = "formation_obstacle.toml",
        *,
        backend: str | None = None,
        overrides: tuple[str, ...] = (),
        agent_every: int | None = None,
        render_mode: None = None,
    ) -> None:
        self.core = FlightCore.open(mission, backend, overrides, agent_every, render_mode)
        self.possible_agents = list(self.core.names)
        self.agents: list[str] = []
        self.render_mode = None
        self._all = np.arange(self.core.n)
        self._rng = np.random.default_rng()

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, shape=(N_OBS,), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs = self.core.reset(self._rng, EpisodeOptions.from_dict(options, unknown_warns=True))
        self.agents = list(self.possible_agents)
        return {a: obs[i] for i, a in enumerate(self.agents)}, {a: {"t_s": 0.0} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset()")
        missing = sorted(set(self.agents) - set(actions))
        if missing:
            raise ValueError(f"actions missing for agents {missing}")
        a = np.stack([np.asarray(actions[name], dtype=float) for name in self.possible_agents])
        r = self.core.step(a, self._all)
        names = self.possible_agents
        obs = {n: r.observations[i] for i, n in enumerate(names)}
        rewards = {n: float(r.rewards[i]) for i, n in enumerate(names)}
        terms = dict.fromkeys(names, r.terminated)
        truncs = dict.fromkeys(names, r.truncated)
        infos = {n: r.member_info(i, "target_distance_m") for i, n in enumerate(names)}
        if r.terminated or r.truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def close(self) -> None:
        self.core.close()


def parallel_env(
    mission: str | Path | Mission = "formation_obstacle.toml", **options
) -> FormationParallelEnv:
    """PettingZoo's constructor convention: ``parallel_env(mission=..., backend="twin", ...)``."""
    return FormationParallelEnv(mission, **options)
