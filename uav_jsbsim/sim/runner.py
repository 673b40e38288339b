"""The runner: owns time and steps every member in lockstep.

Each tick k (t = k dt):
  1. every member's state at tick k is read (one array, ``x``);
  2. references: signals, or guidance + formation laws (every ``guidance_every``
     ticks), computed from the states of tick k only;
  3. the controller maps (x, reference) to commands for all members
     (every ``controller.every`` ticks; commands are held in between);
  4. the row of tick k is logged (every ``logging.every_n_steps`` ticks);
  5. every FDM steps once with its command (JSBSim: one ``run()`` per member).
A member's command at tick k therefore never depends on another member's state
after tick k. The run ends with an :class:`ExitStatus`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from pathlib import Path

import numpy as np

from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.control.base import STATUS_FALLBACK, Reference, StepInfo
from uav_jsbsim.mission import Mission
from uav_jsbsim.model.params import load_params
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.sim.logger import CsvLogger
from uav_jsbsim.state import COMMAND_NAMES, N_CMD, STATE_NAMES, Z


class ExitStatus(StrEnum):
    """How a run ended (recorded in ``summary.json``)."""

    COMPLETED = "completed"
    CRASHED = "crashed"  # a member reached the terrain altitude
    DIVERGED = "diverged"  # NaN/inf state, or an absurd airspeed/attitude
    SOLVER_FAILURE = "solver_failure"  # MPC fell back for too many consecutive steps
    INTERRUPTED = "interrupted"  # Ctrl-C (the log keeps what was flown)


@dataclass
class RunResult:
    status: ExitStatus
    summary: dict
    out_dir: Path
    steps: int
    wall_time_s: float
    extra: dict = field(default_factory=dict)


def environment(mission: Mission) -> Environment:
    return Environment(h_ref_m=mission.sim.h_ref_m, temperature_offset_K=mission.sim.temperature_offset_K)


def build_backend(mission: Mission) -> Backend:
    """One backend instance for all members: JSBSim (one FGFDMExec each) or the twin."""
    sim = mission.sim
    truth = mission.aircraft.truth_overrides
    if sim.backend == "jsbsim":
        from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

        props = load_params(mission.aircraft.name).jsbsim_overrides(**truth)
        earth = EarthOptions(
            model=sim.earth, lat0_rad=math.radians(sim.lat0_deg), lon0_rad=math.radians(sim.lon0_deg),
            h_ref_m=sim.h_ref_m, temperature_offset_K=sim.temperature_offset_K,
        )  # fmt: skip
        return JSBSimBackend(
            mission.n_members, sim.dt_s, aircraft=mission.aircraft.name, earth=earth, overrides=props,
            **_air_kwargs(mission),
        )  # fmt: skip
    from uav_jsbsim.backends.twin_backend import TwinBackend

    params = load_params(mission.aircraft.name).replace(**truth)
    return TwinBackend(
        mission.n_members, sim.dt_s, params=params, env=environment(mission), integrator=sim.twin_integrator,
        **_air_kwargs(mission),
    )  # fmt: skip


def _air_kwargs(mission: Mission) -> dict:
    """The mission's [wind], seeded from its seed, for either backend."""
    from uav_jsbsim.model.environment import backend_air_kwargs

    return backend_air_kwargs(mission.wind, mission.seed, mission.n_members, mission.sim.ground_altitude_m)


def initial_conditions(mission: Mission, backend: Backend) -> tuple[np.ndarray, np.ndarray, list]:
    """Trimmed level flight for every member at its position, airspeed and heading."""
    n = mission.n_members
    x0 = np.zeros((n, 12))
    u0 = np.zeros((n, N_CMD))
    trims = []
    cache: dict[tuple[float, float], object] = {}
    for i, m in enumerate(mission.members):
        key = (m.airspeed_m_s, m.initial_position_m[2])
        if key not in cache:
            cache[key] = trim(backend, m.airspeed_m_s, z_down_m=m.initial_position_m[2],
                              altitude_m=mission.sim.h_ref_m - m.initial_position_m[2])  # fmt: skip
        tr = cache[key]
        psi = m.initial_heading_rad
        if psi is None:
            if m.waypoints_m:
                d = np.subtract(m.waypoints_m[0], m.initial_position_m)
                psi = math.atan2(d[1], d[0])
            else:
                psi = 0.0
        x0[i] = tr.state(m.initial_position_m, psi)
        u0[i] = tr.command()
        trims.append(tr)
    return x0, u0, trims


class _References:
    """Builds the controller's :class:`Reference` at each tick."""

    def __init__(self, mission: Mission, horizon: int, laws) -> None:
        self.mission = mission
        ref = mission.reference
        self.kind = ref.kind
        self.n = mission.n_members
        self.horizon = horizon
        self.offsets_s = np.arange(horizon + 1) * mission.mpc.ts_s
        self.laws = laws
        self.airspeed = np.array([m.airspeed_m_s for m in mission.members])
        self.rates = np.zeros((self.n, horizon + 1 if self.kind == "rates" else 1, 3))
        self.attitude = np.zeros((self.n, 3)) if self.kind == "attitude" else None
        self.diag: dict[str, np.ndarray] = {}
        self.reference = Reference(
            airspeed_m_s=self.airspeed.copy(), rates_rad_s=self.rates, attitude_rad=self.attitude
        )

    def update(self, k: int, t: float, x: np.ndarray) -> Reference:
        ref = self.mission.reference
        if ref.airspeed is not None:
            self.reference.airspeed_m_s[:] = ref.airspeed(t)
        if self.kind == "rates":
            times = t + self.offsets_s
            self.rates[:, :, 0] = ref.p(times)
            self.rates[:, :, 1] = ref.q(times)
            self.rates[:, :, 2] = ref.r(times)
        elif self.kind == "attitude":
            self.attitude[:, 0] = ref.phi(t)
            self.attitude[:, 1] = ref.theta(t)
            self.attitude[:, 2] = ref.beta(t)
        elif k % self.mission.sim.guidance_every == 0:
            rates, airspeed, diag = self.laws.update(t, x)
            self.rates[:, 0, :] = rates
            self.reference.airspeed_m_s[:] = airspeed
            self.diag = diag
        return self.reference


def _columns(mission: Mission, ref: _References, info: StepInfo, diag_keys: list[str]) -> list[str]:
    cols = [
        "t_s",
        "member",
        *STATE_NAMES,
        *COMMAND_NAMES,
        "p_ref_rad_s",
        "q_ref_rad_s",
        "r_ref_rad_s",
        "vt_ref_m_s",
    ]
    if ref.kind == "attitude":
        cols += ["phi_ref_rad", "theta_ref_rad", "beta_ref_rad"]
    cols += ["mpc_iterations", "mpc_status"]
    if mission.logging.solve_time:
        cols.append("mpc_solve_time_s")
    cols += diag_keys
    return cols


def run_mission(
    mission: Mission,
    out_dir: str | Path,
    *,
    progress: bool | None = None,
    plots: bool | None = None,
) -> RunResult:
    """Fly a mission and write ``log.csv``, ``summary.json`` and plots into ``out_dir``.

    Parameters
    ----------
    mission : the validated mission
    out_dir : output folder (created)
    progress : show a progress bar (default: when stderr is a terminal)
    plots : write PNG plots (default: ``mission.logging.plots``)
    """
    from uav_jsbsim.sim.laws import GuidanceLaws
    from uav_jsbsim.sim.summary import write_outputs
    from uav_jsbsim.sim.wiring import controller_for_mission

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sim = mission.sim
    n = mission.n_members
    backend = build_backend(mission)
    x0, u0, trims = initial_conditions(mission, backend)
    controller, horizon = controller_for_mission(mission, trims)
    laws = GuidanceLaws(mission) if mission.reference.kind == "waypoints" else None
    refs = _References(mission, horizon, laws)

    x = backend.reset(x0, u0)
    controller.reset(x.copy(), u0)
    n_steps = round(sim.duration_s / sim.dt_s)
    u = u0.copy()
    info = StepInfo.empty(n)
    fallback_run = np.zeros(n, dtype=int)
    status = ExitStatus.COMPLETED
    detail = ""
    logger: CsvLogger | None = None
    log_every = mission.logging.every_n_steps
    solve_time = mission.logging.solve_time
    h_floor = sim.h_ref_m - sim.ground_altitude_m  # crash when z >= this
    bar = None
    if progress is None:
        import sys

        progress = sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]"
        bar = tqdm(total=round(sim.duration_s, 3), desc=mission.name, leave=False, bar_format=fmt)
    wall0 = time.perf_counter()
    k = 0
    t_done: float | None = None
    try:
        for k in range(n_steps + 1):
            t = k * sim.dt_s
            ref = refs.update(k, t, x)
            if k % mission.controller.every == 0:
                u, info = controller.step(t, x, ref)
                bad = info.status == STATUS_FALLBACK
                fallback_run = np.where(bad, fallback_run + 1, 0)
            if logger is None:
                logger = CsvLogger(out / "log.csv", _columns(mission, refs, info, sorted(refs.diag)))
                diag_keys = sorted(refs.diag)
                has_att = refs.kind == "attitude"
            if k % log_every == 0 or k == n_steps:
                _log(logger, t, x, u, ref, info, refs, diag_keys, has_att, solve_time)
            if np.any(fallback_run >= sim.max_solver_failures):
                status = ExitStatus.SOLVER_FAILURE
                worst = int(np.argmax(fallback_run))
                detail = (
                    f"member {worst}: {fallback_run[worst]} consecutive failed MPC solves at t = {t:.3f} s"
                )
                break
            if k == n_steps:
                break
            if laws is not None and sim.stop_when_done and laws.done:
                if t_done is None:
                    t_done = t
                if t >= t_done + sim.linger_s:
                    detail = f"every member passed its last waypoint at t = {t_done:.2f} s"
                    break
            x = backend.step(u)
            if not np.all(np.isfinite(x)) or np.any(x[:, 3] <= 1.0) or np.any(x[:, 3] > 200.0):
                status = ExitStatus.DIVERGED
                bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1) | (x[:, 3] <= 1.0) | (x[:, 3] > 200.0))
                detail = (
                    f"member {int(bad[0])} state not finite or airspeed out of range "
                    f"at t = {t + sim.dt_s:.3f} s"
                )
                # The row that shows what went wrong: state after the step, last command.
                _log(logger, t + sim.dt_s, x, u, ref, info, refs, diag_keys, has_att, solve_time)
                break
            if np.any(x[:, Z] >= h_floor):
                status = ExitStatus.CRASHED
                who = int(np.flatnonzero(x[:, Z] >= h_floor)[0])
                detail = f"member {who} reached the ground at t = {t + sim.dt_s:.3f} s"
                # The row that shows what went wrong: state after the step, last command.
                _log(logger, t + sim.dt_s, x, u, ref, info, refs, diag_keys, has_att, solve_time)
                break
            if bar is not None and k % 200 == 0 and k:
                bar.update(200 * sim.dt_s)
    except KeyboardInterrupt:
        status = ExitStatus.INTERRUPTED
        detail = f"interrupted at t = {k * sim.dt_s:.3f} s"
    finally:
        if logger is not None:
            logger.close()
        if bar is not None:
            bar.close()
        backend.close()
    wall = time.perf_counter() - wall0
    summary = write_outputs(
        mission, out, status=status.value, detail=detail, steps=k, wall_time_s=wall, trims=trims,
        laws=laws, plots=mission.logging.plots if plots is None else plots,
    )  # fmt: skip
    return RunResult(status, summary, out, k, wall)


def _log(
    logger, t, x, u, ref: Reference, info: StepInfo, refs: _References, diag_keys, has_att, solve_time
) -> None:
    n = x.shape[0]
    rows = logger.block(n)
    rows[:, 0] = t
    rows[:, 1] = np.arange(n)
    rows[:, 2:14] = x
    rows[:, 14:18] = u
    rc = (
        info.rate_cmd_rad_s
        if info.rate_cmd_rad_s is not None
        else ref.rates_rad_s[:, 0, :]
        if ref.rates_rad_s is not None
        else np.nan
    )
    rows[:, 18:21] = rc
    rows[:, 21] = ref.airspeed_m_s
    c = 22
    if has_att:
        rows[:, c : c + 3] = ref.attitude_rad
        c += 3
    rows[:, c] = info.iterations
    rows[:, c + 1] = info.status
    c += 2
    if solve_time:
        rows[:, c] = info.solve_time_s
        c += 1
    for key in diag_keys:
        rows[:, c] = refs.diag.get(key, np.nan)
        c += 1


def replace_controller(mission: Mission, kind: str) -> Mission:
    """The same mission flown with another controller kind (for comparisons)."""
    ctrl = dataclasses.replace(mission.controller, kind=kind, gains={})
    return dataclasses.replace(
        mission, controller=ctrl, compare=dataclasses.replace(mission.compare, controllers=())
    )


def write_json_atomic(path: Path, obj: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=_json_default))
    tmp.replace(path)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Enum):
        return o.value
    raise TypeError(f"not JSON serialisable: {type(o)}")
