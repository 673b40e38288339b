"""The flight under the environments: a mission's backend, controller and guidance, stepped by agents.

:class:`FlightCore` is built once from a mission by the same composition root
as a run (:func:`uav_jsbsim.sim.assemble.assemble`), so an environment flies
exactly what ``uav-jsbsim run`` flies: the mission's backend (JSBSim or the
twin), its DI + MPC inner loop, its guidance for the members no agent drives,
its exit checks. Each agent step holds the agents' actions for ``agent_every``
simulation ticks (default ``sim.guidance_every``: the guidance rate, 50 Hz on the
paper's 5 ms step) and runs the mission's tick in between: references, the
controller every ``controller.every`` ticks, the backend step, the checks.

**Action** of a member (:data:`ACTION_SCALE`, a normalised Box [-1, 1]^4): body-rate
references ``[p, q, r]`` for the inner loop (``a * (1.0, 0.5, 0.3)`` rad/s, held
over the MPC's preview) and the airspeed reference ``25 m/s + a * 5 m/s`` of the
throttle loop. They replace the guidance's references of that member; the DI + MPC
inner loop turns them into surface and throttle commands.

**Observation** of a member (:data:`OBSERVATION_NAMES`, float32, each clipped to
[-10, 10]): its own air data, attitude and rates; the relative position (m / 100)
and velocity (m/s / 10) of its *target* (a follower's commanded slot and its
leader's velocity; a member without leader: its guidance's line-of-sight target,
at rest); the nearest obstacle's relative position (m / 100; 10 when there is
none) and a flag; the nearest other member's relative position (m / 100; 10 alone).

**Reward** of a member per step (see :func:`member_rewards`): minus the target
distance (slot tracking: ``-min(d / 50 m, 4)``; a waypoint member: its progress
towards the target in units of 25 m/s x the step, +1 when it passes a waypoint),
minus ``1 - margin / 50 m`` when an obstacle's safety sphere is nearer than 50 m,
minus 1 below ``formation.min_separation_m`` from another member, minus 0.01 |a|^2;
-10 on the step that ends the episode by a crash, divergence, consecutive solver failures, a
collision (separation below ``formation.min_separation_m``) or an obstacle violation. Passing
every waypoint (and lingering ``sim.linger_s``) ends it too, as a success without penalty.
"""

from __future__ import annotations

import dataclasses
import io
import math
import warnings
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np

from uav_jsbsim.control.base import STATUS_FALLBACK, Reference
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission, load_mission
from uav_jsbsim.sim import termination as term
from uav_jsbsim.sim.termination import Ending, ExitStatus, Tick
from uav_jsbsim.state import ALPHA, BETA, PHI, PSI, THETA, VT, P, R, Z, velocity_ned_m_s

__all__ = ["ACTION_SCALE", "OBSERVATION_NAMES", "EpisodeOptions", "FlightCore", "StepResult"]

#: action [-1, 1] -> [p (rad/s), q (rad/s), r (rad/s), airspeed offset (m/s)]
ACTION_SCALE = np.array([1.0, 0.5, 0.3, 5.0])
#: the airspeed an action of 0 asks for, m/s
AIRSPEED_MID_M_S = 25.0
OBSERVATION_NAMES = (
    "vt_err_10m_s", "alpha_0.5rad", "beta_0.5rad", "phi_pi", "theta_halfpi", "sin_psi", "cos_psi",
    "p_2rad_s", "q_2rad_s", "r_2rad_s",
    "target_dx_100m", "target_dy_100m", "target_dz_100m",
    "target_dvx_10m_s", "target_dvy_10m_s", "target_dvz_10m_s",
    "obstacle_dx_100m", "obstacle_dy_100m", "obstacle_dz_100m", "has_obstacle",
    "neighbour_dx_100m", "neighbour_dy_100m", "neighbour_dz_100m",
)  # fmt: skip
N_OBS = len(OBSERVATION_NAMES)
OBS_LIMIT = 10.0
#: reward on the step that ends an episode badly
FAILURE_REWARD = -10.0


@dataclass(frozen=True)
class EpisodeOptions:
    """``reset(options=...)``: the dispersions of the initial states (0: the mission's own)."""

    #: standard deviation of each member's initial north and east position, m
    position_sigma_m: float = 0.0
    #: standard deviation of each member's initial heading, rad
    heading_sigma_rad: float = 0.0

    @classmethod
    def from_dict(cls, options: dict | None, *, unknown_warns: bool = False) -> EpisodeOptions:
        """Options from ``reset(options=...)``; an unknown key is refused (``unknown_warns``: a warning,
        for PettingZoo, whose API test resets with an arbitrary ``{"options": 1}``)."""
        options = dict(options or {})
        known = {"position_sigma_m", "heading_sigma_rad"}
        unknown = sorted(set(options) - known)
        if unknown:
            message = f"reset options {unknown} are unknown; use position_sigma_m, heading_sigma_rad"
            if not unknown_warns:
                raise ValueError(message)
            warnings.warn(message + " (ignored)", UserWarning, stacklevel=3)
        out = cls(**{k: v for k, v in options.items() if k in known})
        for name, hi in (("position_sigma_m", 100.0), ("heading_sigma_rad", 0.5)):
            v = getattr(out, name)
            if not (isinstance(v, int | float) and 0.0 <= v <= hi):  # also refuses NaN
                raise ValueError(f"reset option {name} must be within [0, {hi:g}], got {v!r}")
        return out


class Scene(NamedTuple):
    """Each member's relative geometry (N rows; NED, m and m/s), computed once per agent step."""

    target_m: np.ndarray
    target_m_s: np.ndarray
    target_distance_m: np.ndarray
    #: nearest obstacle centre minus own position (inf without obstacles)
    obstacle_m: np.ndarray
    #: distance to the nearest obstacle's safety sphere (inf without obstacles)
    margin_m: np.ndarray
    #: nearest other member minus own position (inf alone)
    neighbour_m: np.ndarray
    neighbour_distance_m: np.ndarray


@dataclass
class StepResult:
    """One agent step of every member: observations (N, N_OBS), rewards (N,), the ending."""

    observations: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    info: dict = field(default_factory=dict)

    def member_info(self, i: int, *per_member: str) -> dict:
        """Member i's info: the time, the ending, and its entries of the ``per_member`` arrays (floats)."""
        info = self.info
        return {"t_s": info["t_s"], "ending": info["ending"], **{k: float(info[k][i]) for k in per_member}}


def resolve_mission(
    mission: str | Path | Mission, backend: str | None, overrides: tuple[str, ...]
) -> Mission:
    """A mission object from a file or shipped name, with ``sim.backend`` and other overrides."""
    if backend is not None and backend not in ("jsbsim", "twin"):
        raise UserError(f"backend must be 'jsbsim' or 'twin', got {backend!r}")
    if isinstance(mission, Mission):
        if overrides:
            raise UserError(
                "overrides apply to a mission file; change a Mission object with dataclasses.replace"
            )
        m = mission
        if backend is not None:
            m = dataclasses.replace(m, sim=dataclasses.replace(m.sim, backend=backend))
    else:
        m = load_mission(mission, [*overrides, *([f"sim.backend={backend}"] if backend else [])])
    if m.reference.kind != "waypoints":
        raise UserError(
            f"the environments fly guidance missions: reference.kind must be 'waypoints', got "
            f"{m.reference.kind!r} (e.g. waypoints.toml or formation_obstacle.toml)"
        )
    if m.sensors.model != "truth" or m.estimation.kind != "truth":
        # the environments step the references and the controller themselves, on the true state
        raise UserError(
            f"the environments fly on the true state: sensors.model = {m.sensors.model!r} and "
            f"estimation.kind = {m.estimation.kind!r} cannot be honoured there; set both to 'truth' "
            "(--set sensors.model=truth --set estimation.kind=truth) or fly the mission with uav-jsbsim run"
        )
    return m


class FlightCore:
    """One mission, flown agent step by agent step (see the module doc)."""

    def __init__(self, mission: Mission, *, agent_every: int | None = None) -> None:
        from uav_jsbsim.sim.assemble import assemble, build_references

        self.mission = mission
        sim = mission.sim
        self.agent_every = sim.guidance_every if agent_every is None else agent_every
        if not (isinstance(self.agent_every, int) and 1 <= self.agent_every <= 1000):
            raise ValueError(f"agent_every must be within [1, 1000] ticks, got {agent_every}")
        # assemble's log goes to a stream nobody reads: an environment writes no files
        self.simulation, _ = assemble(mission, None, log_stream=io.StringIO())
        self._build_references = lambda: build_references(mission, self.simulation.controller)
        self.names = mission.member_names()
        self.n = mission.n_members
        self.leaders = [m.leader for m in mission.members]
        self._has_slot = np.array([ld is not None for ld in self.leaders])
        self.obstacles = (
            np.array([o.position_m for o in mission.obstacles], dtype=float).reshape(-1, 3),
            np.array([o.safety_radius_m for o in mission.obstacles], dtype=float),
        )
        self.min_separation_m = mission.formation.min_separation_m if self.n > 1 else -math.inf
        self.windy = not mission.wind.is_still
        self.max_steps = sim.n_steps
        self.x = self.simulation.x0.copy()
        self.k = 0

    @classmethod
    def open(
        cls,
        mission: str | Path | Mission,
        backend: str | None,
        overrides,
        agent_every: int | None,
        render_mode,
    ) -> FlightCore:
        """The core of an environment: :func:`resolve_mission`, refusing a ``render_mode`` (none exists)."""
        if render_mode is not None:
            raise ValueError(
                f"render_mode {render_mode!r}: these environments do not render (use the replay files)"
            )
        return cls(resolve_mission(mission, backend, tuple(overrides)), agent_every=agent_every)

    # -- episode ------------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, options: EpisodeOptions) -> np.ndarray:
        """Back to the mission's initial states (dispersed by ``options`` with ``rng``); observations."""
        s = self.simulation
        x0 = s.x0.copy()
        if options.position_sigma_m > 0:
            x0[:, 0:2] += rng.normal(0.0, options.position_sigma_m, size=(self.n, 2))
        if options.heading_sigma_rad > 0:
            x0[:, PSI] += rng.normal(0.0, options.heading_sigma_rad, size=self.n)
        s.references = self._build_references()  # fresh waypoint managers and laws
        sim = self.mission.sim
        self._pre_checks = [partial(term.solver_failure, max_consecutive=sim.max_solver_failures)]
        if sim.stop_when_done:
            self._pre_checks.append(term.mission_done(s.references, sim.linger_s))
        self._fallback = np.zeros(self.n, dtype=np.int64)
        self.x = s.backend.reset(x0, s.u0)
        s.controller.reset(self.x.copy(), s.u0)
        self.u = s.u0.copy()
        self.k = 0
        self.ref = s.references.update(0, 0.0, self.x, s.backend.wind_ned_m_s if self.windy else None)
        self._wp_index = np.array(s.references.diagnostics.get("wp_index", np.zeros(self.n)), dtype=float)
        scene = self._scene()
        self._target_distance = scene.target_distance_m
        return self.observations(scene)

    def step(self, actions: np.ndarray, agents: np.ndarray) -> StepResult:
        """Hold ``actions`` (len(agents), 4) in [-1, 1] for the members ``agents``; run agent_every ticks.

        Each tick as :meth:`uav_jsbsim.sim.loop.Simulation.run` flies it: the controller (every
        ``controller.every`` ticks) on the references of this tick, the backend step, the checks
        after the step (diverged, crashed), the references of the next tick, the checks on them
        (consecutive solver failures; every waypoint passed and ``sim.linger_s`` flown).
        """
        s = self.simulation
        a = np.clip(np.asarray(actions, dtype=float).reshape(len(agents), 4), -1.0, 1.0)
        ending: Ending | None = None
        ref = self.ref
        for _ in range(self.agent_every):
            if self.k % s.control_every == 0:
                self.u, step_info = s.controller.step(
                    self.k * s.dt_s, self.x, self._with_actions(ref, a, agents)
                )
                self._fallback = np.where(step_info.status == STATUS_FALLBACK, self._fallback + 1, 0)
            self.x = s.backend.step(self.u)
            self.k += 1
            ending = self._first_ending(s.post_checks)
            ref = s.references.update(
                self.k, self.k * s.dt_s, self.x, s.backend.wind_ned_m_s if self.windy else None
            )
            ending = ending or self._first_ending(self._pre_checks)
            if ending is not None or self.k >= self.max_steps:
                break
        self.ref = ref
        scene = self._scene()
        rewards, info = self.member_rewards(a, agents, scene)
        lost = bool(info["collision"].any() or info["obstacle_violation"].any())
        terminated = ending is not None or lost
        if lost or (ending is not None and ending.status is not ExitStatus.COMPLETED):
            rewards[:] = FAILURE_REWARD
        truncated = not terminated and self.k >= self.max_steps
        info["ending"] = (f"{ending.status.value}: {ending.reason}" if ending is not None
                          else "collision or obstacle violation" if lost else "")  # fmt: skip
        info["t_s"] = self.k * s.dt_s
        return StepResult(self.observations(scene), rewards, terminated, truncated, info)

    def _first_ending(self, checks) -> Ending | None:
        return term.first_ending(
            checks, Tick(self.k * self.simulation.dt_s, self.x, self._fallback, self.names)
        )

    def _with_actions(self, ref: Reference, a: np.ndarray, agents: np.ndarray) -> Reference:
        """The guidance's references with the agents' rates and airspeeds in their rows (a copy)."""
        rates = ref.rates_rad_s.copy()
        rates[agents, :, :] = (a[:, :3] * ACTION_SCALE[:3])[:, None, :]
        airspeed = ref.airspeed_m_s.copy()
        airspeed[agents] = AIRSPEED_MID_M_S + a[:, 3] * ACTION_SCALE[3]
        return Reference(airspeed_m_s=airspeed, rates_rad_s=rates, attitude_rad=ref.attitude_rad)

    # -- what members see -----------------------------------------------------------------------------
    def _scene(self) -> Scene:
        """What the members see and are rewarded on, once per agent step (see the module doc)."""
        x, n = self.x, self.n
        pos = x[:, 0:3]
        vel = velocity_ned_m_s(x)
        diag = self.simulation.references.diagnostics
        target = pos.copy()
        for key in ("target", "slot"):  # a follower's slot, else the line-of-sight target
            if f"{key}_x_m" in diag:
                cand = np.column_stack([diag[f"{key}_{c}_m"] for c in "xyz"])
                target = np.where(np.isfinite(cand), cand, target)
        v_target = np.zeros_like(vel)
        for i, leader in enumerate(self.leaders):
            if leader is not None:
                v_target[i] = vel[leader]
        d_pos = target - pos
        centres, radii = self.obstacles
        obstacle = np.full((n, 3), np.inf)
        margin = np.full(n, np.inf)
        if len(centres):
            rel = centres[None, :, :] - pos[:, None, :]
            dist = np.sqrt(np.einsum("ijk,ijk->ij", rel, rel))
            j = np.argmin(dist, axis=1)
            obstacle = rel[np.arange(n), j]
            margin = (dist - radii[None, :]).min(axis=1)
        neighbour = np.full((n, 3), np.inf)
        if n > 1:
            rel = pos[None, :, :] - pos[:, None, :]
            dist = np.sqrt(np.einsum("ijk,ijk->ij", rel, rel)) + np.diag(np.full(n, np.inf))
            neighbour = rel[np.arange(n), np.argmin(dist, axis=1)]
        nn = np.sqrt(np.einsum("ij,ij->i", neighbour, neighbour)) if n > 1 else np.full(n, np.inf)
        return Scene(d_pos, v_target - vel, np.sqrt(np.einsum("ij,ij->i", d_pos, d_pos)), obstacle, margin,
                     neighbour, nn)  # fmt: skip

    def observations(self, scene: Scene | None = None) -> np.ndarray:
        """(N, N_OBS) float32 observations of every member (see :data:`OBSERVATION_NAMES`)."""
        sc = self._scene() if scene is None else scene
        x = self.x
        obs = np.empty((self.n, N_OBS))
        obs[:, 0] = (x[:, VT] - AIRSPEED_MID_M_S) / 10.0
        obs[:, 1], obs[:, 2] = x[:, ALPHA] / 0.5, x[:, BETA] / 0.5
        obs[:, 3] = x[:, PHI] / math.pi
        obs[:, 4] = x[:, THETA] / (math.pi / 2)
        obs[:, 5], obs[:, 6] = np.sin(x[:, PSI]), np.cos(x[:, PSI])
        obs[:, 7:10] = x[:, P : R + 1] / 2.0
        obs[:, 10:13], obs[:, 13:16] = sc.target_m / 100.0, sc.target_m_s / 10.0
        obs[:, 16:19] = sc.obstacle_m / 100.0  # inf (none) is clipped to the limit
        obs[:, 19] = float(len(self.obstacles[0]) > 0)
        obs[:, 20:23] = sc.neighbour_m / 100.0
        return np.clip(np.nan_to_num(obs, nan=0.0), -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    # -- rewards --------------------------------------------------------------------------------------
    def member_rewards(self, a: np.ndarray, agents: np.ndarray, sc: Scene) -> tuple[np.ndarray, dict]:
        """Each member's reward for the step just flown (see the module doc) and what it was made of."""
        dist = sc.target_distance_m
        step_m = AIRSPEED_MID_M_S * self.agent_every * self.simulation.dt_s
        wp = self.simulation.references.diagnostics.get("wp_index", self._wp_index)
        passed = np.asarray(wp) != self._wp_index
        progress = np.where(passed, 1.0, (self._target_distance - dist) / step_m)
        self._wp_index, self._target_distance = np.array(wp, dtype=float), dist
        tracking = np.where(self._has_slot, -np.minimum(dist / 50.0, 4.0), progress)
        clearance = -np.clip(1.0 - sc.margin_m / 50.0, 0.0, 1.0)
        collision = sc.neighbour_distance_m < self.min_separation_m
        effort = np.zeros(self.n)
        effort[agents] = -0.01 * np.sum(a**2, axis=1)
        rewards = tracking + clearance - collision.astype(float) + effort
        info = {
            "target_distance_m": dist, "obstacle_margin_m": sc.margin_m,
            "neighbour_distance_m": sc.neighbour_distance_m, "collision": collision,
            "obstacle_violation": sc.margin_m < 0.0, "z_m": self.x[:, Z].copy(),
        }  # fmt: skip
        return rewards, info

    def close(self) -> None:
        self.simulation.backend.close()
