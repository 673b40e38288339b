"""The composition root: a validated :class:`~uav_jsbsim.mission.Mission` -> a :class:`Simulation`.

Everything a run is made of is built here and nowhere else: the backend (the
truth model, with ``aircraft.truth_overrides``), the trimmed initial states,
the controller (from the registry, with the onboard model and
``aircraft.onboard_overrides``, the latency the backend advertises and the
``[mpc]`` settings), the references (signals or guidance), the exit checks
and the log. Tests inject a fake backend, controller or log stream through
:func:`assemble`'s keywords instead of monkeypatching.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TextIO

import numpy as np

from uav_jsbsim.analysis.envelope import explain_trim_failure
from uav_jsbsim.analysis.trim import trim
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.config import ConfigError
from uav_jsbsim.control.base import Controller
from uav_jsbsim.control.registry import build_controller, controller_kind, preview_steps
from uav_jsbsim.errors import TrimError
from uav_jsbsim.mission import Mission
from uav_jsbsim.model.environment import air_config
from uav_jsbsim.model.params import OVERRIDABLE_FIELDS, load_params
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.sensing import build_sensing
from uav_jsbsim.sim import termination as term
from uav_jsbsim.sim.logger import CsvLogger, LogSchema
from uav_jsbsim.sim.loop import RunOptions, Simulation, Timing
from uav_jsbsim.sim.references import GuidanceLaws, SignalReferences, guidance_references
from uav_jsbsim.state import N_CMD


@dataclass(frozen=True)
class LoggerFactory:
    """Opens the run's log once the first tick has said which columns exist."""

    path: Path | None
    names: list[str]
    stream: TextIO | None = None

    def __call__(self, schema: LogSchema) -> CsvLogger:
        return CsvLogger(self.path or Path("log.csv"), schema, self.names, stream=self.stream)


__all__ = [
    "LoggerFactory",
    "assemble",
    "build_backend",
    "build_mission_controller",
    "environment",
    "initial_conditions",
]


def environment(mission: Mission) -> Environment:
    """The onboard model's atmosphere (the mission frame's reference altitude and temperature offset)."""
    return Environment(h_ref_m=mission.sim.h_ref_m, temperature_offset_K=mission.sim.temperature_offset_K)


def build_backend(mission: Mission) -> Backend:
    """One backend instance for all members: JSBSim (one FGFDMExec each) or the twin."""
    sim = mission.sim
    # The air (steady wind, shear, gusts, turbulence), one seed per member from the mission seed.
    air = air_config(mission.wind, mission.seed, mission.n_members, sim.ground_altitude_m)
    truth = dict(mission.aircraft.truth_overrides)
    try:
        params = load_params(mission.flown_aircraft)
        if sim.backend == "jsbsim":
            # Mass, inertia and geometry go into a rewritten copy of the aircraft file; coefficients
            # are JSBSim properties set at run time.
            fields = {k: v for k, v in truth.items() if k in OVERRIDABLE_FIELDS}
            props = params.jsbsim_overrides(**{k: v for k, v in truth.items() if k not in fields})
        else:
            params = params.replace(**truth)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"aircraft.truth_overrides: {exc}") from None
    if sim.backend == "jsbsim":
        from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

        # On the flat earth the origin only places replay files (logging.export): JSBSim flies the flat
        # planet at (0, 0) whatever it is, so the log does not depend on it.
        wgs84 = sim.earth == "wgs84"
        earth = EarthOptions(
            model=sim.earth, lat0_rad=math.radians(sim.lat0_deg) if wgs84 else 0.0,
            lon0_rad=math.radians(sim.lon0_deg) if wgs84 else 0.0,
            h_ref_m=sim.h_ref_m, temperature_offset_K=sim.temperature_offset_K,
        )  # fmt: skip
        # One aircraft for all members, or each member's own where they fly different files.
        aircraft = mission.member_aircraft() if mission.mixed_aircraft else mission.flown_aircraft
        return JSBSimBackend(
            mission.n_members, sim.dt_s, aircraft=aircraft, earth=earth, overrides=props,
            params_overrides=fields, air=air, flightgear=flightgear_stream(mission),
            actuators=mission.aircraft.actuators,
        ).with_flaps(mission.aircraft.flaps_norm)  # fmt: skip
    from uav_jsbsim.backends.twin_backend import TwinBackend

    return TwinBackend(
        mission.n_members,
        sim.dt_s,
        params=params,
        env=environment(mission),
        integrator=sim.twin_integrator,
        air=air,
    ).fit_actuators(mission.aircraft.actuators)


def flightgear_stream(mission: Mission):
    """The live FlightGear stream ``logging.flightgear`` asks for, or None."""
    lg = mission.logging
    if not lg.flightgear:
        return None
    from uav_jsbsim.backends.jsbsim_backend import FlightGearStream
    from uav_jsbsim.mission import parse_flightgear_address

    host, port = parse_flightgear_address(lg.flightgear, "logging.flightgear")
    return FlightGearStream(host, port, lg.flightgear_rate_hz)


def initial_conditions(mission: Mission, backend: Backend) -> tuple[np.ndarray, np.ndarray, list]:
    """Trimmed level flight for every member at its position, airspeed and heading."""
    n = mission.n_members
    x0 = np.zeros((n, 12))
    u0 = np.zeros((n, N_CMD))
    trims = []
    cache: dict[tuple[str, float, float], object] = {}
    # Each member at its own airspeed and altitude, on its own aircraft where members fly different
    # files (then member i's trim is that aircraft's, found on its own executive).
    mixed = getattr(backend, "mixed", False)
    for i, (m, aircraft) in enumerate(zip(mission.members, mission.member_aircraft(), strict=True)):
        key = (aircraft if mixed else "", m.airspeed_m_s, m.initial_position_m[2])
        if key not in cache:
            h_m = mission.sim.h_ref_m - m.initial_position_m[2]
            member = {"member": i} if mixed else {}
            try:
                cache[key] = trim(
                    backend, m.airspeed_m_s, z_down_m=m.initial_position_m[2], altitude_m=h_m, **member
                )
            except TrimError as exc:  # a table-driven aircraft: where it does trim
                raise explain_trim_failure(
                    backend, exc, h_m, mission.sim.temperature_offset_K, **member
                ) from None
        tr = cache[key]
        psi = m.initial_heading_rad
        if psi is None and m.waypoints_m:  # towards the first waypoint (else north)
            d = np.subtract(m.waypoints_m[0], m.initial_position_m)
            psi = math.atan2(d[1], d[0])
        x0[i] = tr.state(m.initial_position_m, 0.0 if psi is None else psi)
        u0[i] = tr.command()
        trims.append(tr)
    return x0, u0, trims


def build_mission_controller(mission: Mission, backend: Backend, kind: str | None = None) -> Controller:
    """The mission's controller (or another ``kind`` for comparisons), from the registry.

    The onboard (DI) model is the aircraft file's nominal model with
    ``aircraft.onboard_overrides``: it does not see ``aircraft.truth_overrides``.
    """
    ctrl = mission.controller
    kind = kind or ctrl.kind
    gains = dict(ctrl.gains) if kind == ctrl.kind else {}
    if kind != ctrl.kind:  # a compared classical kind on a table-driven aircraft: its derived gains
        from uav_jsbsim.control.pid import resolve_classical_gains

        gains = resolve_classical_gains(mission, kind) or gains
    try:
        params = load_params(mission.flown_aircraft).replace(**mission.aircraft.onboard_overrides)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"aircraft.onboard_overrides: {exc}") from None
    if getattr(backend, "mixed", False):  # members of different aircraft: each its own row
        params = backend.params  # (mass, inertia, geometry and FCS limits per member)
    if params.table_driven:  # JSBSim's fleet: the FCS's limits, G identified on the flown FDM
        params = params.replace(limits=dict(backend.params.limits))
        if "effectiveness" in controller_kind(kind).gain_names:  # INDI's; the classical kinds have none
            gains.setdefault("effectiveness", "identified")
    dt_control = mission.sim.dt_s * ctrl.every
    try:
        return build_controller(
            kind, params=params, env=environment(mission), n_members=mission.n_members, dt_s=dt_control,
            input_delay_s=backend.input_delay_steps * backend.dt_s, mpc=mission.mpc.controller_kwargs(),
            gains={k: list(v) if isinstance(v, tuple) else v for k, v in gains.items()},
            outputs=backend.outputs(),
        )  # fmt: skip
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"controller: {exc} (check [controller.gains] and [mpc])") from None


def _steers_courses(mission: Mission) -> bool:
    """A table-driven aircraft flies with the steady sideslip FGTrim trims it to (propeller torque and
    slipstream): its formation laws read the wind (zero in still air) so that they steer the members'
    courses and lay the slots along the leaders' courses, not their yaw angles."""
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    return mission.reference.kind == "waypoints" and not all(
        resolve_aircraft(a).parametric for a in mission.member_aircraft()
    )


def build_references(mission: Mission, controller: Controller):
    """Signals (rates/attitude) or guidance (waypoints), with the preview the controller reads."""
    if mission.reference.kind == "waypoints":
        return guidance_references(
            GuidanceLaws(mission), mission.n_members, mission.sim.guidance_every,
            preview_steps=preview_steps(controller), ts_s=mission.mpc.ts_s, dt_s=mission.sim.dt_s,
            preview=mission.mpc.preview,
        )  # fmt: skip
    return SignalReferences(mission, preview_steps(controller), mission.mpc.ts_s, preview=mission.mpc.preview)


def assemble(
    mission: Mission,
    out_dir: str | Path | None,
    *,
    backend: Backend | None = None,
    controller: Controller | None = None,
    log_stream: TextIO | None = None,
    progress: Callable[[float], None] | None = None,
    kind: str | None = None,
) -> tuple[Simulation, list]:
    """Build the :class:`Simulation` of ``mission``, logging into ``out_dir/log.csv``.

    Parameters
    ----------
    mission : the validated mission
    out_dir : the run folder (claimed by the caller), or None with ``log_stream``
    backend, controller : injected instead of the mission's own (tests, custom studies)
    log_stream : write the log here instead of ``out_dir/log.csv``
    progress : called about once per simulated second with the time (s)
    kind : fly another controller kind than ``controller.kind`` (comparison runs)

    Returns
    -------
    The simulation and the trim results (one per member).

    Raises
    ------
    UserError
        For anything the mission asks that cannot be honoured (before anything flies).
    """
    sim = mission.sim
    entry = controller_kind(kind or mission.controller.kind)
    backend = backend if backend is not None else build_backend(mission)
    x0, u0, trims = initial_conditions(mission, backend)
    controller = controller if controller is not None else build_mission_controller(mission, backend, kind)
    references = build_references(mission, controller)
    names = mission.member_names()
    logger_factory = LoggerFactory(
        Path(out_dir) / "log.csv" if out_dir is not None else None, names, log_stream
    )
    # Checks with their parameters bound explicitly (partial keywords), so what a run checks is visible.
    pre: list[term.Check] = [partial(term.solver_failure, max_consecutive=sim.max_solver_failures)]
    is_waypoints = mission.reference.kind == "waypoints"
    if is_waypoints and sim.stop_when_done:
        pre.append(term.mission_done(references, sim.linger_s))
    z_floor_m = sim.h_ref_m - sim.ground_altitude_m
    post: list[term.Check] = [term.StateChecks(z_floor_m)]  # diverged, then crashed
    end_of_duration = term.DurationEnd(sim.duration_s, references if is_waypoints else None)

    timing = Timing(sim.dt_s, sim.n_steps, mission.controller.every, mission.logging.every_n_steps)
    options = RunOptions(
        pre_checks=pre, post_checks=post, end_of_duration=end_of_duration, uses_mpc=entry.uses_mpc,
        log_solve_time=mission.logging.solve_time,
        windy=not mission.wind.is_still or _steers_courses(mission),
        sensing=build_sensing(mission, backend),
    )  # fmt: skip
    simulation = Simulation(
        backend=backend, controller=controller, references=references, x0=x0, u0=u0, names=names,
        timing=timing, logger_factory=logger_factory, options=options, progress=progress,
    )  # fmt: skip
    return simulation, trims
