"""Where the controller's references come from, tick by tick.

* :class:`SignalReferences`: the mission's signals (``reference.kind`` =
  ``"rates"`` or ``"attitude"``), with the rate preview the MPC reads sampled
  at ``mpc.ts_s``.
* :class:`GuidanceReferences`: LOS guidance and the formation laws
  (``reference.kind = "waypoints"``), run every ``sim.guidance_every`` ticks
  on the states of that tick only (lockstep).

Both fill one :class:`~uav_jsbsim.control.base.Reference` in place and name the
log columns they can fill (:meth:`log_groups`), so no column is written for a
value that was never computed. Both follow :class:`ReferenceSource`, the
interface :class:`~uav_jsbsim.sim.loop.Simulation` drives: each tick it hands
in the states and, in a windy mission, the wind each member felt (guidance
steers the ground track from it; signals ignore it).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from uav_jsbsim.control.base import Reference
from uav_jsbsim.guidance.formation_types import AVOIDER_CODES, LazyDiagnostics
from uav_jsbsim.guidance.link import RadioLink, make_link
from uav_jsbsim.guidance.pipeline import FormationGuidance, kinematic_step
from uav_jsbsim.guidance.waypoints import WaypointManager
from uav_jsbsim.mission import Mission

__all__ = [
    "GuidanceLaws", "GuidanceReferences", "LinkedGuidanceReferences", "ReferenceSource", "SignalReferences",
    "guidance_references",
]  # fmt: skip


class ReferenceSource(Protocol):
    """What the simulation loop needs from a source of references."""

    #: name of the reference kind ("rates", "attitude", "waypoints")
    kind: str
    #: (N,) arrays of the last update, logged by name (see :meth:`log_groups`)
    diagnostics: dict[str, np.ndarray]

    @property
    def done(self) -> bool:
        """The mission's references are exhausted (every waypoint passed)."""
        ...

    def update(self, k: int, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> Reference:
        """References of tick ``k`` at ``t_s`` (s) from the states ``x`` (N, 12).

        ``wind_ned_m_s``: (N, 3) wind each member felt (m/s, NED), or None in still air.
        """
        ...

    def log_groups(self) -> dict[str, list[str]]:
        """Log column groups this source fills (group -> column names)."""
        ...

    def summary(self) -> dict:
        """What goes into summary.json after the run."""
        ...


class SignalReferences:
    """Rates or attitude from the mission's signals; airspeed from ``reference.airspeed`` or each member's.

    Parameters
    ----------
    mission : the mission (``reference.kind`` "rates" or "attitude")
    preview_steps : rate-preview columns beyond "now" the controller reads
    ts_s : spacing of the preview columns (s), the MPC's step
    preview : "path" (the signals' future values) or "hold" (the present value only)
    """

    done = False

    def __init__(self, mission: Mission, preview_steps: int, ts_s: float, *, preview: str = "path") -> None:
        ref = mission.reference
        self._ref = ref
        self.kind = ref.kind
        n = mission.n_members
        # "hold": the present value over the whole horizon (the MPC holds the last column)
        self.offsets_s = np.arange((preview_steps if preview == "path" else 0) + 1) * ts_s
        airspeed = np.array([m.airspeed_m_s for m in mission.members], dtype=float)
        self.reference = Reference(airspeed_m_s=airspeed)
        if self.kind == "rates":
            self.reference.rates_rad_s = np.zeros((n, len(self.offsets_s), 3))
        else:
            self.reference.attitude_rad = np.zeros((n, 3))
        self.diagnostics: dict[str, np.ndarray] = {}

    def update(self, k: int, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> Reference:
        """Signals at ``t_s`` (and the preview); the states and the wind do not enter."""
        ref, out = self._ref, self.reference
        if ref.airspeed is not None:
            out.airspeed_m_s[:] = ref.airspeed(t_s)
        if self.kind == "rates":
            times = t_s + self.offsets_s
            out.rates_rad_s[:, :, 0] = ref.p(times)
            out.rates_rad_s[:, :, 1] = ref.q(times)
            out.rates_rad_s[:, :, 2] = ref.r(times)
        else:
            out.attitude_rad[:, 0] = ref.phi(t_s)
            out.attitude_rad[:, 1] = ref.theta(t_s)
            out.attitude_rad[:, 2] = ref.beta(t_s)
        return out

    def log_groups(self) -> dict[str, list[str]]:
        if self.kind == "attitude":
            return {"attitude_ref": ["phi_ref_rad", "theta_ref_rad", "beta_ref_rad"]}
        return {}

    def summary(self) -> dict:
        return {}


class GuidanceLaws:
    """LOS guidance + formation/avoidance laws for every member of a mission."""

    def __init__(self, mission: Mission) -> None:
        g = mission.guidance
        # Each follower keeps its slot on its own leader (chains allowed; cycles are refused by the mission).
        leaders = tuple(m.leader for m in mission.members)
        slots = None
        if any(m.slot_offset_m is not None for m in mission.members):
            slots = np.array([m.slot_offset_m or (0.0, 0.0, 0.0) for m in mission.members], dtype=float)
        self.manager = WaypointManager(
            [np.asarray(m.waypoints_m, dtype=float).reshape(-1, 3) for m in mission.members],
            acceptance_radius_m=g.acceptance_radius_m, switching=g.switching, lookahead_m=g.lookahead_m,
        )  # fmt: skip
        obs = np.array([o.position_m for o in mission.obstacles], dtype=float).reshape(-1, 3)
        radii = np.array([o.safety_radius_m for o in mission.obstacles], dtype=float)
        self.guidance = FormationGuidance(
            self.manager, g.los_params(), mission.formation,
            leaders=leaders if any(x is not None for x in leaders) else None,
            slots_m=slots,
            obstacles_ned_m=obs if len(obs) else None, obstacle_radius_m=radii if len(radii) else None,
            airspeed_m_s=np.array([m.airspeed_m_s for m in mission.members]),
        )  # fmt: skip
        self.guidance.reset()
        self._with_waypoints: list[int] | None = None
        #: the link between members (``[comms]``): the null object when "ideal"
        self.link = make_link(mission)
        self.leaders = leaders

    def update(
        self, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Rates (N, 3), airspeeds (N,) and diagnostics; ``wind_ned_m_s`` (N, 3) or None (still air)."""
        out = self.guidance.step(t_s, x, wind_ned_m_s)
        return out.rates_rad_s, out.airspeed_m_s, out.diagnostics

    @property
    def done(self) -> bool:
        """Every member that has waypoints has passed its last one."""
        if self._with_waypoints is None:  # the members that have waypoints: fixed for the mission
            self._with_waypoints = np.flatnonzero(np.asarray(self.manager.counts) > 0).tolist()
        if not self._with_waypoints:
            return False
        finished = self.manager.finished.tolist()
        return all(finished[i] for i in self._with_waypoints)


class GuidanceReferences:
    """Rate and airspeed references from the guidance laws, every ``every`` ticks.

    The rate preview the MPC reads (``mpc.preview``):

    * ``"path"``: at every guidance tick the guidance is rolled forward along
      the path (:meth:`~uav_jsbsim.guidance.pipeline.FormationGuidance.preview_rates`)
      far enough to cover the horizon from every tick until the next guidance
      tick; each tick reads its window of that prediction.
    * ``"hold"``: the present command (one column; the MPC holds the last
      column it is given over its horizon).
    """

    kind = "waypoints"

    def __init__(
        self,
        laws: GuidanceLaws,
        n_members: int,
        every: int,
        *,
        preview_steps: int = 0,
        ts_s: float = 0.005,
        dt_s: float = 0.005,
        preview: str = "hold",
    ) -> None:
        self.laws = laws
        self.every = every
        self.preview_steps = preview_steps if preview == "path" else 0
        self.ts_s = ts_s
        #: simulation ticks per preview sample (mpc.ts_s is a whole multiple of sim.dt_s)
        self._ticks_per_sample = ts_s / dt_s
        # Columns needed so that the tick just before the next guidance tick still sees a full horizon.
        self._n_predicted = self.preview_steps + math.ceil((every - 1) / self._ticks_per_sample)
        self._predicted = np.zeros((n_members, self._n_predicted + 1, 3))
        self._k_guidance = 0
        self.reference = Reference(
            airspeed_m_s=np.zeros(n_members), rates_rad_s=np.zeros((n_members, self.preview_steps + 1, 3))
        )
        self.diagnostics: dict[str, np.ndarray] = {}
        self._done = False
        g = laws.guidance
        # Diagnostics of laws that cannot act in this mission are never computed: no columns for them.
        self._absent: tuple[str, ...] = ()
        if g.obstacles_ned_m is None:
            self._absent += ("obstacle_", "law_obstacle", "delta_obstacle")
        if n_members == 1:
            self._absent += ("nn_", "separation_", "law_repulsion", "law_attraction", "law_alignment")
        if g.slots_m is None:
            self._absent += ("slot_", "law_slot")

    def update(self, k: int, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> Reference:
        """Guidance on the ticks ``k`` that are multiples of ``every`` (held in between)."""
        if k % self.every == 0:
            g = self.laws.guidance
            if self.preview_steps:  # the step and the preview from it: one compiled call
                out, self._predicted = g.step_and_preview(t_s, x, self._n_predicted, self.ts_s, wind_ned_m_s)
                self._k_guidance = k
            else:
                out = g.step(t_s, x, wind_ned_m_s)
                self.reference.rates_rad_s[:, 0, :] = out.rates_rad_s
            self.reference.airspeed_m_s[:] = out.airspeed_m_s
            self.diagnostics = out.diagnostics
            self._done = self.laws.done  # waypoints only switch here: checked once, not every tick
        if self.preview_steps:
            s = round((k - self._k_guidance) / self._ticks_per_sample)
            self.reference.rates_rad_s[:] = self._predicted[:, s : s + self.preview_steps + 1, :]
        return self.reference

    @property
    def done(self) -> bool:
        return self._done

    #: the guidance ticks call :meth:`~uav_jsbsim.guidance.pipeline.FormationGuidance.step_and_preview`
    #: (not ``step`` and ``preview_rates``) when the preview is on
    combined_preview = True

    def warm_up(self, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> None:
        """Compile (or load) the guidance's kernels before the run; its state is left as it was."""
        n_preview = self._n_predicted if self.preview_steps else 0
        self.laws.guidance.warm_up(0.0, x, wind_ned_m_s, n_preview, self.ts_s, combined=self.combined_preview)

    @property
    def compile_shape(self) -> tuple[str, ...]:
        """Besides the air, what decides which guidance kernels compile: the calls, the laws absent."""
        calls = ("combined" if self.combined_preview else "separate") if self.preview_steps else "step"
        return (calls, *self._absent)

    def log_groups(self) -> dict[str, list[str]]:
        return {"guidance": sorted(k for k in self.diagnostics if not k.startswith(self._absent))}

    def summary(self) -> dict:
        return {"waypoint_manager": self.laws.manager.summary()}

    def progress(self) -> str:
        """Where each member is on its waypoint list (for a timed-out run's reason)."""
        m = self.laws.manager
        parts = [
            f"{i}: {int(idx)}/{int(c)}" for i, (idx, c) in enumerate(zip(m.index, m.counts, strict=True)) if c
        ]
        return "waypoints passed " + ", ".join(parts)


#: ``comms.fallback_avoidance`` -> the follower's own obstacle mode in its fallback (-1: the mission's)
_FALLBACK_AVOIDERS = {"own": AVOIDER_CODES["all"], "formation": AVOIDER_CODES["formation"], "leader": -1}


class LinkedGuidanceReferences(GuidanceReferences):
    """:class:`GuidanceReferences` when the members know each other through a radio link.

    Every tick the states the references are given (the truth, or estimates) are offered to the
    link (:class:`~uav_jsbsim.guidance.link.RadioLink`, which broadcasts at its rate); at each
    guidance tick the messages that have arrived are read, and each member's laws run on its own
    view: its own state and its neighbours' newest messages, dead-reckoned to the present. The
    laws learn the age of that information: member i's repulsion distance is
    ``d0_m + comms.age_margin_m_s * (oldest neighbour age)``; a follower whose leader's newest
    message is older than ``comms.timeout_s`` falls back (``comms.fallback``) and re-joins when a
    message arrives. In the fallback it predicts its leader by the mission's laws
    (``comms.fallback_prediction = "laws"``, :meth:`_predict_leaders`: the leader's obstacle plan
    included) or by dead reckoning; with the latter, ``comms.fallback_avoidance = "own"`` makes it
    avoid obstacles on its own, its leader's plan being unknown. Log columns
    ``leader_link_age_s`` (NaN without a leader) and ``link_fallback``; the fallback episodes and
    the per-link statistics go to summary.json.
    """

    combined_preview = False  # each member previews on its own view (:meth:`update`)

    def __init__(self, laws: GuidanceLaws, n_members: int, every: int, **kwargs) -> None:
        super().__init__(laws, n_members, every, **kwargs)
        link = laws.link
        assert isinstance(link, RadioLink), "LinkedGuidanceReferences needs comms.model = 'radio'"
        self.link = link
        c = link.comms
        self._leader = np.array([-1 if j is None else j for j in laws.leaders], dtype=np.int64)
        self._d0_m = float(laws.guidance.formation_params.d0_m)
        self._fallback = np.zeros(n_members, dtype=bool)
        self._scale_on = c.fallback_slot_scale if c.fallback == "widen" else 1.0
        #: (time s, member, "fallback" | "rejoin")
        self.events: list[tuple[float, int, str]] = []
        self._t_s = 0.0
        #: fallback_prediction = "laws": each follower's prediction of its silent leader (N, 12), and the
        #: leader's rate commands (N, 3) in the follower's own evaluation, which fly it to the next tick
        self._by_laws = c.fallback_prediction == "laws"
        self._pred = np.zeros((n_members, 12))
        self._pred_rates = np.zeros((n_members, 3))
        self._pred_on = np.zeros(n_members, dtype=bool)

    def _member_constants(self, t_s: float, ages: np.ndarray) -> tuple[list[tuple], np.ndarray]:
        """Each member's constants from the ages (N, N) of its information; the leaders' ages (N,)."""
        c, n = self.link.comms, self._leader.size
        has = self._leader >= 0
        leader_age = np.full(n, np.nan)
        leader_age[has] = ages[np.flatnonzero(has), self._leader[has]]
        fallback = has & (leader_age > c.timeout_s)
        for i in np.flatnonzero(fallback != self._fallback):
            self.events.append((float(t_s), int(i), "fallback" if fallback[i] else "rejoin"))
        self._fallback = fallback
        d0 = self._d0_m + c.age_margin_m_s * ages.max(axis=1)
        scale = np.where(fallback, self._scale_on, 1.0)
        keep = ~(fallback & (c.fallback == "waypoints"))
        code = _FALLBACK_AVOIDERS[c.fallback_avoidance]
        avoiders = np.where(fallback & (code >= 0), code, -1)
        return self.laws.guidance.member_constants(d0, scale, keep, avoiders), leader_age

    def _predict_leaders(self, t_s: float, views: np.ndarray) -> None:
        """``fallback_prediction = "laws"``: each falling-back follower's leader, flown by the laws.

        At the first tick of a fallback the prediction starts from the dead-reckoned message; then it
        is advanced over each guidance interval by the preview's kinematic model
        (:func:`~uav_jsbsim.guidance.pipeline.kinematic_step`) under the rate commands the mission's
        laws gave the leader in the follower's own evaluation (its plan for the obstacles included).
        ``views`` is updated in place.
        """
        fb = self._fallback
        for i in np.flatnonzero(fb):
            j = self._leader[i]
            if self._pred_on[i]:
                step = kinematic_step(self._pred[i : i + 1], self._pred_rates[i : i + 1], t_s - self._t_s)
                self._pred[i] = step[0]
            else:
                self._pred[i] = views[i, j]
            views[i, j] = self._pred[i]
        self._pred_on[:] = fb

    def update(self, k: int, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None = None) -> Reference:
        """Offer the states to the link every tick; the laws on each member's view every ``every`` ticks."""
        link = self.link
        link.send(t_s, x)
        if k % self.every == 0:
            link.receive(t_s)
            views, ages = link.views(t_s, x)
            constants, leader_age = self._member_constants(t_s, ages)
            if self._by_laws:
                self._predict_leaders(t_s, views)
            g = self.laws.guidance
            out = g.step_views(t_s, views, wind_ned_m_s, constants)
            if self._by_laws:
                on = np.flatnonzero(self._pred_on)
                self._pred_rates[on] = g.view_rates_rad_s[on, self._leader[on]]
            self._t_s = t_s
            self.reference.airspeed_m_s[:] = out.airspeed_m_s
            base, fallback = out.diagnostics, self._fallback.copy()
            self.diagnostics = LazyDiagnostics(
                lambda: {**base, "leader_link_age_s": leader_age, "link_fallback": fallback}
            )
            self._done = self.laws.done
            if self.preview_steps:
                for i in range(views.shape[0]):  # each member previews on its own view
                    self._predicted[i] = g.preview_rates(
                        t_s, views[i], self._n_predicted, self.ts_s, constants=constants[i],
                        rates_rad_s=g.view_rates_rad_s[i],
                    )[i]  # fmt: skip
                self._k_guidance = k
            else:
                self.reference.rates_rad_s[:, 0, :] = out.rates_rad_s
        if self.preview_steps:
            s = round((k - self._k_guidance) / self._ticks_per_sample)
            self.reference.rates_rad_s[:] = self._predicted[:, s : s + self.preview_steps + 1, :]
        return self.reference

    def summary(self) -> dict:
        return {
            **super().summary(),
            "link": self.link.summary(),
            "link_fallback_events": [{"t_s": t, "member": i, "event": e} for t, i, e in self.events],
        }


def guidance_references(laws: GuidanceLaws, n_members: int, every: int, **kwargs) -> GuidanceReferences:
    """:class:`GuidanceReferences`, or :class:`LinkedGuidanceReferences` on a radio link."""
    if laws.link.ideal:
        return GuidanceReferences(laws, n_members, every, **kwargs)
    return LinkedGuidanceReferences(laws, n_members, every, **kwargs)
