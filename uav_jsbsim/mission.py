"""Mission files: TOML read into frozen, validated, picklable dataclasses.

A mission says which aircraft, which backend and earth, the members (one or
many) with their initial states, waypoints and formation slots, obstacles,
the controller and its gains, the references, and what to log. See
``missions/*.toml`` for commented examples and ``docs/missions.md`` (the
reference, generated from these sections).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uav_jsbsim.config import ConfigError, apply_override, build, dumps_toml, parse_override, read_toml
from uav_jsbsim.errors import UserError, prefixed
from uav_jsbsim.guidance.link import CommsSection
from uav_jsbsim.guidance.settings import FormationSettings, GuidanceSettings, resolve_limits
from uav_jsbsim.model.actuators import ActuatorSection
from uav_jsbsim.model.atmosphere import TEMPERATURE_OFFSET_RANGE_K
from uav_jsbsim.model.environment import WindSection
from uav_jsbsim.sensing.settings import EstimationSection, SensorsSection, merge_member_sensors
from uav_jsbsim.signals import Signal
from uav_jsbsim.validate import require as _require
from uav_jsbsim.validate import within

#: the mission's refusals write the value as ``str`` does
_within = functools.partial(within, shown=str)

Vec3 = tuple[float, float, float]
#: A gain on the three axes at once, or one per axis [roll, pitch, yaw].
Gain = float | tuple[float, float, float]

# Bounds that keep a run sensible (refused beyond them, naming the bound).
#: Finest and coarsest simulation step (s): below 0.1 ms the run is hours long for nothing,
#: above 50 ms the fixed-step integrators lose the short-period mode (~10 rad/s).
DT_RANGE_S = (1e-4, 0.05)
#: Most simulation steps one run may take (2e6 = 10,000 s flown at 5 ms).
MAX_STEPS = 2_000_000
#: Altitudes above MSL the 1976 standard atmosphere and the airframe make sense in (m).
ALTITUDE_RANGE_M = (-400.0, 10_000.0)
#: Largest horizontal distance from the mission origin (m) for positions, waypoints, obstacles.
MAX_RANGE_M = 1_000_000.0
#: Longest MPC horizon (steps): the QP grows with n_h^2; the paper's longest is 200.
MAX_HORIZON = 400
#: Member names: they name log rows, plot legends and folders.
_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]{1,40}$")


@dataclass(frozen=True)
class AircraftSection:
    """``[aircraft]``: which airframe, and model perturbations for robustness studies."""

    #: the project's aircraft (``$UAV_JSBSIM_ROOT``'s first), JSBSim's shipped fleet (``c172p``, ``pa28``,
    #: ...; table-driven: INDI kinds, JSBSim backend, still air) or a path to ``<folder>/<name>/<name>.xml``
    name: str = "aerosonde"
    #: coefficient -> value for the truth model (JSBSim property aero/coef/<name>, or the twin)
    truth_overrides: dict[str, float] = field(default_factory=dict)
    #: coefficient -> value for the controller's onboard (DI) model only
    onboard_overrides: dict[str, float] = field(default_factory=dict)
    #: the surface actuators (lag and rate limit, on both backends); "ideal" by default
    actuators: ActuatorSection = field(default_factory=ActuatorSection)
    #: flaps of a table-driven aircraft, 0 (retracted) .. 1 (fully out), through ``fcs/flap-cmd-norm``:
    #: held for the trim and the whole flight (a lower trimmable airspeed range)
    flaps_norm: float = 0.0

    def __post_init__(self) -> None:
        from uav_jsbsim.model.aircraft_source import check_flaps
        from uav_jsbsim.model.params import check_overrides

        check_flaps(self.name, self.flaps_norm, "aircraft.flaps_norm")
        # Both backends must honour every override (mass and inertias too), or it is refused here.
        check_overrides(self.name, self.truth_overrides, "aircraft.truth_overrides")
        check_overrides(self.name, self.onboard_overrides, "aircraft.onboard_overrides")


@dataclass(frozen=True)
class SimSection:
    """``[sim]``: backend, earth, time base (s), mission-frame origin."""

    duration_s: float = 30.0
    backend: Literal["jsbsim", "twin"] = "jsbsim"
    earth: Literal["flat", "wgs84"] = "flat"
    dt_s: float = 0.005
    #: guidance/formation laws run every this many steps (multi-rate)
    guidance_every: int = 4
    #: geodetic latitude of the mission-frame origin, deg: where JSBSim's WGS84 earth flies the
    #: mission; on the flat earth it only places the replay files (logging.export) on the globe
    lat0_deg: float = 0.0
    #: geodetic longitude of the mission-frame origin, deg (east positive; as lat0_deg)
    lon0_deg: float = 0.0
    #: altitude above MSL of the mission-frame origin (z = 0), m
    h_ref_m: float = 1000.0
    temperature_offset_K: float = 0.0
    #: terrain altitude above MSL; a member at or below it has crashed, m
    ground_altitude_m: float = 0.0
    #: end the run early when every member has passed its last waypoint ...
    stop_when_done: bool = True
    #: ... and then flown on for this long, so the log holds the closest approach, s
    linger_s: float = 5.0
    #: consecutive fallback (failed) MPC solves of one member that end the run
    max_solver_failures: int = 200
    twin_integrator: Literal["ab2", "rk4", "euler"] = "ab2"

    def __post_init__(self) -> None:
        _within("sim.dt_s", self.dt_s, *DT_RANGE_S, "s")
        _require(
            self.dt_s <= self.duration_s <= MAX_STEPS * self.dt_s,
            f"sim.duration_s must be within [sim.dt_s, {MAX_STEPS:,} x sim.dt_s] = "
            f"[{self.dt_s:g}, {MAX_STEPS * self.dt_s:g}] s, got {self.duration_s}",
        )
        _within("sim.guidance_every", self.guidance_every, 1, 1000, "steps")
        _within("sim.lat0_deg", self.lat0_deg, -90, 90)
        _within("sim.lon0_deg", self.lon0_deg, -180, 360)
        _within("sim.max_solver_failures", self.max_solver_failures, 1, MAX_STEPS)
        _within("sim.linger_s", self.linger_s, 0, 3600, "s")
        for name in ("h_ref_m", "ground_altitude_m"):
            _within(f"sim.{name}", getattr(self, name), *ALTITUDE_RANGE_M, "m above MSL")
        _within("sim.temperature_offset_K", self.temperature_offset_K, *TEMPERATURE_OFFSET_RANGE_K, "K")
        # Settings one backend or earth cannot honour are refused, not ignored.
        _require(
            self.earth == "flat" or self.backend == "jsbsim",
            "sim.earth = 'wgs84' needs sim.backend = 'jsbsim' (the twin flies the flat, non-rotating earth)",
        )
        _require(
            self.twin_integrator == "ab2" or self.backend == "twin",
            f"sim.twin_integrator = {self.twin_integrator!r} applies to sim.backend = 'twin' only "
            "(JSBSim integrates with its own Adams-Bashforth 2)",
        )
        _require(
            self.h_ref_m > self.ground_altitude_m,
            f"sim.h_ref_m ({self.h_ref_m} m) must be above "
            f"sim.ground_altitude_m ({self.ground_altitude_m} m)",
        )

    @property
    def n_steps(self) -> int:
        """Simulation steps of the whole duration."""
        return round(self.duration_s / self.dt_s)


#: Largest magnitude of each controller gain, its unit and why: beyond it a gain asks for more than
#: the airframe or the 5 ms loop can give (full surface or throttle travel on a tiny error, a loop
#: bandwidth past the sample rate's stability limit k dt < 2 at 5 ms). Gains marked signed take
#: either sign (the classical loops' sign conventions); the others are at least 0.
GAIN_LIMITS: dict[str, tuple[float, bool, str, str]] = {
    "k_rate_1_s": (200.0, False, "1/s", "the rate loop's bandwidth, 10x the default 20 1/s"),
    "ki_rate_1_s2": (1000.0, False, "1/s^2", "the rate loop's integral gain"),
    "k_att_1_s": (50.0, False, "1/s", "the attitude loop's bandwidth, below the rate loop's"),
    "ki_att_1_s2": (100.0, False, "1/s^2", "the attitude loop's integral gain"),
    "rate_cmd_max_rad_s": (10.0, False, "rad/s", "the attitude loop's rate command limit, 570 deg/s"),
    "kp_airspeed_s_m": (10.0, False, "s/m", "throttle per m/s: at 10 a 0.1 m/s error asks for full throttle"),
    "ki_airspeed_1_m": (10.0, False, "1/m", "throttle per m of integrated airspeed error"),
    "kp_phi": (20.0, True, "rad/rad", "aileron per rad of roll error: full travel on 1 deg"),
    "ki_phi": (100.0, True, "rad/(rad s)", "aileron per rad s of integrated roll error"),
    "kd_phi": (10.0, True, "rad/(rad/s)", "aileron per rad/s of roll rate"),
    "kp_theta": (20.0, True, "rad/rad", "elevator per rad of pitch error: full travel on 1 deg"),
    "ki_theta": (100.0, True, "rad/(rad s)", "elevator per rad s of integrated pitch error"),
    "kd_theta": (10.0, True, "rad/(rad/s)", "elevator per rad/s of pitch rate"),
    "kp_beta": (20.0, True, "rad/rad", "rudder per rad of sideslip: full travel on 1 deg"),
    "ki_beta": (100.0, True, "rad/(rad s)", "rudder per rad s of integrated sideslip"),
    "k_yaw_damper": (10.0, True, "rad/(rad/s)", "rudder per rad/s of yaw rate"),
    "kp_rate": (10.0, True, "rad/(rad/s)", "surface per rad/s of rate error"),
    "filter_cutoff_hz": (200.0, False, "Hz", "INDI's rate-derivative filter; 0.4 / dt caps it further"),
    "ki_rate": (100.0, True, "rad/rad", "surface per rad of integrated rate error"),
}


def _check_gain(name: str, value: Gain | str) -> None:
    """A gain within :data:`GAIN_LIMITS` (``path`` and other words are the controller's to check)."""
    if name not in GAIN_LIMITS or isinstance(value, str):
        return
    hi, signed, unit, why = GAIN_LIMITS[name]
    _within(f"controller.gains.{name}", value, -hi if signed else 0.0, hi, f"{unit} ({why})")


@dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: which controller (a kind of :data:`uav_jsbsim.control.registry.CONTROLLERS`),
    its control period and its gains (SI units; one number or three per-axis values).

    MPC settings are not gains: they live in ``[mpc]``.
    """

    kind: str = "di_mpc"
    #: control period as a multiple of sim.dt_s
    every: int = 1
    #: numbers, or a word for the settings that are words (:data:`~uav_jsbsim.control.registry.WORD_GAINS`)
    gains: dict[str, Gain | str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from uav_jsbsim.control.registry import MPC_SETTINGS, WORD_GAINS, controller_kind

        entry = controller_kind(self.kind)
        _within("controller.every", self.every, 1, 100, "steps")
        for name, value in self.gains.items():
            if isinstance(value, str) and name not in WORD_GAINS:
                raise ValueError(
                    f"controller.gains.{name} must be a number or a list of 3 numbers, got {value!r}"
                )
        for name in self.gains:
            if name in MPC_SETTINGS:
                raise ValueError(
                    f"controller.gains.{name}: MPC settings live in [mpc]; write mpc.{name} instead"
                )
            if name == "input_delay_s":
                raise ValueError(
                    "controller.gains.input_delay_s: the latency is the backend's own (one step); "
                    "it is not a gain"
                )
            if name not in entry.gain_names:
                raise ValueError(
                    f"controller.gains.{name} is not a gain of controller '{self.kind}'; "
                    f"its gains: {', '.join(sorted(entry.gain_names))}"
                )
            _check_gain(name, self.gains[name])


SolverOption = float | int | bool | str


@dataclass(frozen=True)
class MPCSection:
    """``[mpc]``: the model predictive controller on the DI-linearised rate dynamics.

    The one place for MPC settings. Weights and limits left out take the
    controller's documented defaults (:class:`uav_jsbsim.control.mpc.RateMPC`);
    each may be one number or three per-axis values [p, q, r]. Used by the
    kinds whose registry entry has ``uses_mpc``; refused for the others.
    """

    #: prediction step (s); a whole multiple of sim.dt_s
    ts_s: float = 0.005
    horizon: int = 20
    solver: str = "daqp"
    w_rate: Gain | None = None
    w_input: Gain | None = None
    w_dinput: Gain | None = None
    v_max_rad_s2: Gain | None = None
    rate_max_rad_s: Gain | None = None
    #: passed to the QP solver (DAQP/OSQP setting names); unknown names are refused
    solver_options: dict[str, SolverOption] = field(default_factory=dict)
    #: the future reference over the horizon: "path" = the signals' future values (rates missions) or the
    #: guidance rolled forward along the path (waypoint missions, see FormationGuidance.preview_rates);
    #: "hold" = the present command held over the whole horizon (no anticipation)
    preview: Literal["path", "hold"] = "path"

    def __post_init__(self) -> None:
        _within("mpc.ts_s", self.ts_s, 0, 1, "s", open_low=True)
        _within("mpc.horizon", self.horizon, 1, MAX_HORIZON, "steps")
        # Ranges that keep the condensed QP finite and well posed (weights are relative: only their
        # ratios matter, so 1e-6..1e6 spans every sensible tuning).
        for name, lo, hi, closed in (("w_rate", 1e-6, 1e6, False), ("w_input", 0.0, 1e6, True),
                                     ("w_dinput", 0.0, 1e6, True), ("v_max_rad_s2", 0.0, 1e4, False),
                                     ("rate_max_rad_s", 0.0, 100.0, False)):  # fmt: skip
            if getattr(self, name) is not None:
                _within(f"mpc.{name}", getattr(self, name), lo, hi, open_low=not closed)
        from uav_jsbsim.control.mpc import check_solver

        with prefixed("mpc.solver: ", ValueError, ValueError):
            check_solver(self.solver, self.solver_options)

    def controller_kwargs(self) -> dict[str, Any]:
        d: dict[str, Any] = {"ts_s": self.ts_s, "horizon": self.horizon, "solver": self.solver}
        names = ("w_rate", "w_input", "w_dinput", "v_max_rad_s2", "rate_max_rad_s")
        d.update((name, getattr(self, name)) for name in names if getattr(self, name) is not None)
        if self.solver_options:
            d["solver_options"] = dict(self.solver_options)
        return d


@dataclass(frozen=True)
class ReferenceSection:
    """``[reference]``: what is tracked.

    ``kind = "rates"``: body rates p, q, r (rad/s) from signals (the paper's
    rate experiment); ``"attitude"``: phi, theta, beta (rad); ``"waypoints"``:
    LOS guidance and the formation laws produce rate commands.
    """

    kind: Literal["rates", "attitude", "waypoints"] = "waypoints"
    p: Signal = field(default_factory=Signal)
    q: Signal = field(default_factory=Signal)
    r: Signal = field(default_factory=Signal)
    phi: Signal = field(default_factory=Signal)
    theta: Signal = field(default_factory=Signal)
    beta: Signal = field(default_factory=Signal)
    #: airspeed reference; if absent each member holds its own airspeed_m_s
    airspeed: Signal | None = None

    def __post_init__(self) -> None:
        for axis in (*REFERENCE_LIMITS, "airspeed"):
            sig = getattr(self, axis)
            if sig is None:
                continue
            default = Signal()
            for name, shapes in (("period_s", ("square", "sawtooth", "sine")), ("duty", ("square",))):
                _require(
                    sig.shape in shapes or getattr(sig, name) == getattr(default, name),
                    f"reference.{axis}.{name} applies to shape {' / '.join(shapes)} only; "
                    f"a {sig.shape!r} signal does not read it: remove it",
                )
        for axis, (hi, unit, why) in REFERENCE_LIMITS.items():
            sig = getattr(self, axis)
            lo_v, hi_v = signal_extremes(sig)
            _require(
                -hi <= lo_v and hi_v <= hi,  # also refuses NaN
                f"{_signal_fields(axis, sig)} takes reference.{axis} to [{lo_v:g}, {hi_v:g}] {unit}; "
                f"it must stay within [{-hi:g}, {hi:g}] {unit} ({why})",
            )


def _signal_fields(axis: str, sig: Signal) -> str:
    return f"reference.{axis}.amplitude = {sig.amplitude:g} with reference.{axis}.offset = {sig.offset:g}"


#: The reference signals each reference.kind follows (the others must be left out).
REFERENCE_AXES: dict[str, tuple[str, ...]] = {
    "rates": ("p", "q", "r"),
    "attitude": ("phi", "theta", "beta"),
    "waypoints": (),
}

#: Largest magnitude a reference signal may reach, its unit and why (physical limits of a small UAV).
REFERENCE_LIMITS: dict[str, tuple[float, str, str]] = {
    "p": (2 * math.pi, "rad/s", "one full roll per second"),
    "q": (2 * math.pi, "rad/s", "one full loop per second"),
    "r": (2 * math.pi, "rad/s", "one full turn per second"),
    "phi": (1.2, "rad", "69 deg of bank: a level turn there needs 2.9 g"),
    "theta": (1.0, "rad", "57 deg of pitch, clear of the Euler angles' singularity at 90 deg"),
    "beta": (0.35, "rad", "20 deg of sideslip: the fin stalls beyond it"),
}


def signal_extremes(sig: Signal) -> tuple[float, float]:
    """Lowest and highest value ``sig`` takes (the offset alone before ``start_s``, if that is > 0)."""
    amp = abs(sig.amplitude)
    values = (
        [sig.offset + sig.amplitude]
        if sig.shape in ("constant", "step")
        else [sig.offset - amp, sig.offset + amp]
    )
    if sig.start_s > 0:
        values.append(sig.offset)
    return min(values), max(values)


@dataclass(frozen=True)
class MemberSpec:
    """``[[members]]``: one aircraft. Positions in the mission NED frame (m), z down."""

    name: str = ""
    initial_position_m: Vec3 = (0.0, 0.0, 0.0)
    #: initial heading; default: toward the first waypoint (or north)
    initial_heading_rad: float | None = None
    #: trim airspeed and airspeed reference, m/s
    airspeed_m_s: float = 25.0
    waypoints_m: tuple[Vec3, ...] = ()
    #: formation slot: offset from member ``leader`` (index) in NED, m; None for a leader
    leader: int | None = None
    slot_offset_m: Vec3 | None = None
    #: this member's own [sensors]: the mission's with the keys given here replaced
    #: (``sensors = { gps = { rate_hz = 5.0 } }``); None: the mission's [sensors]
    sensors: SensorsSection | None = None
    #: this member's aircraft, resolved as ``aircraft.name`` is (a name or a path); None: the
    #: mission's ``aircraft.name``. Different table-driven aircraft fly one formation on JSBSim,
    #: each with its own FDM, trim, limits and identified control effectiveness
    aircraft: str | None = None

    def __post_init__(self) -> None:
        if self.aircraft is not None:
            _require(
                self.aircraft.strip() != "",
                "aircraft is empty; name an aircraft (e.g. 'c182'), or remove the key to fly the "
                "mission's aircraft.name",
            )
        _require(
            self.name == "" or bool(_NAME_RE.match(self.name)),
            f"name {self.name!r} must be 1-40 letters, digits, '_', '.' or '-' (it names log rows and plots)",
        )
        _within("airspeed_m_s", self.airspeed_m_s, 10, 60, "m/s")
        if self.initial_heading_rad is not None:
            _require(
                -2 * math.pi <= self.initial_heading_rad <= 2 * math.pi,
                f"initial_heading_rad must be within [-2 pi, 2 pi] rad, got {self.initial_heading_rad}; "
                "give it in radians",
            )
        _require(
            (self.leader is None) == (self.slot_offset_m is None),
            "leader and slot_offset_m go together: a follower needs both, a leader neither",
        )
        _require(
            len(self.waypoints_m) <= 1000, f"at most 1000 waypoints_m per member, got {len(self.waypoints_m)}"
        )


@dataclass(frozen=True)
class ObstacleSpec:
    """``[[obstacles]]``: a fixed obstacle (NED, m)."""

    position_m: Vec3
    #: no member may come closer than this to the obstacle's centre, m
    safety_radius_m: float = 50.0

    def __post_init__(self) -> None:
        _within("safety_radius_m", self.safety_radius_m, 0, 10_000, "m")


@dataclass(frozen=True)
class LoggingSection:
    """``[logging]``: how often to log and what to write."""

    every_n_steps: int = 4
    plots: bool = True
    #: log the MPC's wall-clock solve time (the one column that differs between identical runs)
    solve_time: bool = True
    #: replay files written at the end of the run, whatever its ending (:data:`EXPORT_FORMATS`:
    #: "acmi" Tacview text, "acmi-zip" the same zipped, "kml" Google Earth, placed on the globe
    #: through sim.lat0_deg / sim.lon0_deg / sim.h_ref_m; "html" an interactive 3-D plot, plotly)
    export: tuple[str, ...] = ()
    #: stream every member live to FlightGear: "[HOST:]PORT", member i on UDP port PORT + i
    #: (JSBSim's FLIGHTGEAR output, native-fdm protocol); "" streams nothing
    flightgear: str = ""
    #: packets per second and member of the FlightGear stream, Hz
    flightgear_rate_hz: float = 30.0

    def __post_init__(self) -> None:
        _within("logging.every_n_steps", self.every_n_steps, 1, MAX_STEPS)
        for i, fmt in enumerate(self.export):
            _require(
                fmt in EXPORT_FORMATS,
                f"logging.export[{i}] = {fmt!r} is not a replay format; use some of {list(EXPORT_FORMATS)}",
            )
        _require(len(set(self.export)) == len(self.export), "logging.export lists a format twice")
        if "html" in self.export:
            import importlib.util

            _require(
                importlib.util.find_spec("plotly") is not None,
                "logging.export = 'html' needs plotly: pip install 'uav-jsbsim[html]', or drop 'html'",
            )
        if self.flightgear:
            parse_flightgear_address(self.flightgear, "logging.flightgear")
        _within("logging.flightgear_rate_hz", self.flightgear_rate_hz, 0, 1000, "Hz", open_low=True)


#: Replay formats of ``logging.export`` (and ``uav-jsbsim export --format``).
EXPORT_FORMATS = ("acmi", "acmi-zip", "kml", "html")


def parse_flightgear_address(text: str, where: str = "--flightgear") -> tuple[str, int]:
    """``"[HOST:]PORT"`` -> ``(host, port)`` (host 127.0.0.1 when omitted); refusals name ``where``."""
    host, _, port_text = text.rpartition(":")
    host = host or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        msg = f"{where} = {text!r}: the port must be a whole number, as in 5500 or localhost:5500"
        raise ValueError(msg) from None
    _require(
        1024 <= port <= 65535,
        f"{where} = {text!r}: the port must be within [1024, 65535] (one port per member from it up)",
    )
    _require(
        re.fullmatch(r"[A-Za-z0-9.-]{1,253}", host) is not None,
        f"{where} = {text!r}: the host must be a name or an IPv4 address, as in 127.0.0.1:5500",
    )
    return host, port


@dataclass(frozen=True)
class CompareSection:
    """``[compare]``: other controller kinds flown on the same mission for the summary."""

    controllers: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from uav_jsbsim.control.registry import controller_kind

        for i, kind in enumerate(self.controllers):
            controller_kind(kind, where=f"compare.controllers[{i}]")
        _require(
            len(set(self.controllers)) == len(self.controllers), "compare.controllers lists a kind twice"
        )


@dataclass(frozen=True)
class Mission:
    """A whole mission. Frozen and picklable: the unit of work of a campaign."""

    name: str
    members: tuple[MemberSpec, ...]
    description: str = ""
    seed: int = 0
    aircraft: AircraftSection = field(default_factory=AircraftSection)
    sim: SimSection = field(default_factory=SimSection)
    controller: ControllerSection = field(default_factory=ControllerSection)
    mpc: MPCSection = field(default_factory=MPCSection)
    reference: ReferenceSection = field(default_factory=ReferenceSection)
    guidance: GuidanceSettings = field(default_factory=GuidanceSettings)
    #: the formation laws; their speeds left out come from the aircraft (the paper's for the Aerosonde)
    formation: FormationSettings = field(default_factory=FormationSettings)
    obstacles: tuple[ObstacleSpec, ...] = ()
    logging: LoggingSection = field(default_factory=LoggingSection)
    compare: CompareSection = field(default_factory=CompareSection)
    #: the air: steady wind, shear, gusts, turbulence (seeded from ``seed``); still air by default
    wind: WindSection = field(default_factory=WindSection)
    #: what each member measures (Beard & McLain ch. 7); the truth by default
    sensors: SensorsSection = field(default_factory=SensorsSection)
    #: how each member estimates its state from them (error-state EKF); the truth by default
    estimation: EstimationSection = field(default_factory=EstimationSection)
    #: the link between members (rate, latency, loss, range, outages); "ideal" by default
    comms: CommsSection = field(default_factory=CommsSection)

    def __post_init__(self) -> None:
        _require(
            1 <= len(self.members) <= 256, f"a mission needs 1 to 256 [[members]], got {len(self.members)}"
        )
        _require(0 <= self.seed < 2**63, f"seed must be within [0, 2^63), got {self.seed}")
        _require(len(self.obstacles) <= 1000, f"at most 1000 [[obstacles]], got {len(self.obstacles)}")
        self._check_controller()
        self.aircraft.actuators.check_step(self.sim.dt_s)
        self._check_members()
        self._check_geometry()
        from uav_jsbsim.model.fleet_mission import check_member_aircraft, check_table_driven_mission

        check_member_aircraft(self)  # members[i].aircraft: known, flyable together
        check_table_driven_mission(self)  # JSBSim's fleet: no twin, model-free controllers only
        self._check_airspeed_envelope()  # the speeds the mission sets
        # guidance limits and formation speeds left out: the Aerosonde's, or from the aircraft's performance
        guidance, formation = resolve_limits(self)
        object.__setattr__(self, "guidance", guidance)
        object.__setattr__(self, "formation", formation)
        from uav_jsbsim.control.pid import resolve_classical_gains

        gains = resolve_classical_gains(self)  # the classical kinds on a table-driven aircraft
        if gains is not None:
            object.__setattr__(self, "controller", dataclasses.replace(self.controller, gains=gains))
        from uav_jsbsim.sensing import check_sensing

        check_sensing(self)
        self._check_flightgear()
        self.comms.check_mission(self)

    def _check_flightgear(self) -> None:
        """The live stream is JSBSim's own output, placed by JSBSim's latitude and longitude."""
        if not self.logging.flightgear:
            return
        _require(
            self.sim.backend == "jsbsim",
            "logging.flightgear streams through JSBSim's FLIGHTGEAR output: it needs sim.backend = 'jsbsim'",
        )
        _require(
            self.sim.earth == "wgs84",
            "logging.flightgear: FlightGear places the aircraft by JSBSim's latitude and longitude, which "
            "on the flat-earth planet (radius 1e9 m) shrink every distance ~157x; fly the mission on "
            "sim.earth = 'wgs84' (--set sim.earth=wgs84, and sim.lat0_deg / sim.lon0_deg for where)",
        )
        _require(
            parse_flightgear_address(self.logging.flightgear)[1] + len(self.members) - 1 <= 65535,
            f"logging.flightgear = {self.logging.flightgear!r}: {len(self.members)} members need ports "
            "up to 65535; pick a lower port",
        )

    def _check_controller(self) -> None:
        from uav_jsbsim.control.registry import controller_kind

        ref = self.reference.kind
        entry = controller_kind(self.controller.kind)
        _require(
            ref in entry.references,
            f"controller.kind = {entry.name!r} cannot follow reference.kind = {ref!r} "
            f"(it follows {', '.join(entry.references)}); pick a kind for {ref!r}",
        )
        for i, kind in enumerate(self.compare.controllers):
            other = controller_kind(kind)
            _require(
                ref in other.references,
                f"compare.controllers[{i}] = {kind!r} cannot follow reference.kind = {ref!r} "
                f"(it follows {', '.join(other.references)})",
            )
        uses_mpc = entry.uses_mpc or any(controller_kind(k).uses_mpc for k in self.compare.controllers)
        if uses_mpc:
            ratio = self.mpc.ts_s / self.sim.dt_s
            _require(
                round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio),
                f"mpc.ts_s ({self.mpc.ts_s:g} s) must be a whole multiple of sim.dt_s ({self.sim.dt_s:g} s)",
            )
        _require(
            self.mpc.preview == "path" or self.reference.kind in ("rates", "waypoints"),
            "mpc.preview applies to rate references (reference.kind = 'rates' or 'waypoints'); an attitude "
            "mission's MPC tracks the outer loop's present rate command",
        )
        used = REFERENCE_AXES[self.reference.kind]
        for axis in REFERENCE_LIMITS:
            _require(
                axis in used or getattr(self.reference, axis) == Signal(),
                f"reference.{axis} is not followed on a reference.kind = {self.reference.kind!r} mission "
                f"(it follows {', '.join(used) or 'its guidance'}): remove reference.{axis}",
            )
        if self.reference.kind == "waypoints":
            _require(
                self.reference.airspeed is None,
                "reference.airspeed applies to rates/attitude missions; on a waypoint mission each member "
                "holds its members[i].airspeed_m_s (the formation laws adjust it): remove reference.airspeed",
            )

    def _check_members(self) -> None:
        n = len(self.members)
        _require(
            self.formation.leader_index is None,
            "formation.leader_index is the Python API's shorthand; in a mission give each follower "
            "members[i].leader and members[i].slot_offset_m",
        )
        names = self.member_names()
        seen: dict[str, int] = {}
        for i, name in enumerate(names):
            _require(
                name not in seen, f"members[{i}].name = {name!r} is also members[{seen.get(name)}]'s name"
            )
            seen[name] = i
        for i, m in enumerate(self.members):
            if m.leader is not None:
                _require(
                    0 <= m.leader < n and m.leader != i,
                    f"members[{i}].leader = {m.leader} is not another member's index (0..{n - 1})",
                )
                norm = math.dist(m.slot_offset_m, (0.0, 0.0, 0.0))
                _require(
                    norm >= self.formation.min_separation_m,
                    f"members[{i}].slot_offset_m is {norm:.2f} m long, closer to its leader than "
                    f"formation.min_separation_m = {self.formation.min_separation_m:g} m",
                )
        for i in range(n):  # follow the leader chain: it must end at a member without a leader
            chain, j = [i], self.members[i].leader
            while j is not None:
                _require(
                    j not in chain,
                    f"members[{i}]: the leaders form a cycle {' -> '.join(map(str, [*chain, j]))}",
                )
                chain.append(j)
                j = self.members[j].leader
        if self.reference.kind == "waypoints":
            for i, m in enumerate(self.members):
                _require(
                    len(m.waypoints_m) > 0 or m.leader is not None,
                    f"members[{i}] has no waypoints_m; reference.kind = 'waypoints' "
                    "needs them (or a leader to follow)",
                )
        for i in range(n):
            for j in range(i):
                d = math.dist(self.members[i].initial_position_m, self.members[j].initial_position_m)
                _require(
                    d >= self.formation.min_separation_m,
                    f"members[{i}] starts {d:.2f} m from members[{j}], closer than "
                    f"formation.min_separation_m = {self.formation.min_separation_m:g} m",
                )

    def _check_geometry(self) -> None:
        ground = self.sim.ground_altitude_m
        top = ALTITUDE_RANGE_M[1]

        def point(where: str, p: Vec3) -> None:
            _require(
                max(abs(p[0]), abs(p[1])) <= MAX_RANGE_M,
                f"{where} = {list(p)} is more than {MAX_RANGE_M:g} m from the mission origin",
            )
            h = self.sim.h_ref_m - p[2]
            _require(
                ground < h <= top,
                f"{where} = {list(p)} puts it {h:.1f} m above MSL; it must be above the ground "
                f"(sim.ground_altitude_m = {ground:g} m) and at most {top:g} m (z is down, from sim.h_ref_m)",
            )

        for i, m in enumerate(self.members):
            point(f"members[{i}].initial_position_m", m.initial_position_m)
            for k, wp in enumerate(m.waypoints_m):
                point(f"members[{i}].waypoints_m[{k}]", wp)
        for j, o in enumerate(self.obstacles):
            _require(
                max(abs(o.position_m[0]), abs(o.position_m[1])) <= MAX_RANGE_M,
                f"obstacles[{j}].position_m is more than {MAX_RANGE_M:g} m from the mission origin",
            )
            for i, m in enumerate(self.members):
                d = math.dist(m.initial_position_m, o.position_m)
                _require(
                    d > o.safety_radius_m,
                    f"members[{i}] starts {d:.1f} m from obstacles[{j}]'s centre, inside its "
                    f"safety_radius_m = {o.safety_radius_m:g} m",
                )

    def _check_airspeed_envelope(self) -> None:
        """The formation's airspeed envelope lies within the speeds the aircraft trims at.

        Checked at the mission's highest point (thinnest air, narrowest range), for the nominal
        aircraft, only where the formation laws run (waypoint missions).
        """
        speeds = {}  # field -> the airspeeds (m/s) it asks for
        if self.reference.kind == "waypoints":
            # the ends left out come from the aircraft, inside its range by construction
            ends = {
                f"formation.{n}": getattr(self.formation, n) for n in ("airspeed_min_m_s", "airspeed_max_m_s")
            }
            speeds = {k: v for k, v in ends.items() if v is not None}
        elif self.reference.airspeed is not None:
            sig = self.reference.airspeed
            what = _signal_fields("airspeed", sig)
            speeds = dict(
                zip((f"{what}: its lowest", f"{what}: its highest"), signal_extremes(sig), strict=True)
            )
        if speeds:
            for aircraft in dict.fromkeys(self.member_aircraft()):
                _check_trims_within(self, aircraft, speeds)

    @property
    def n_members(self) -> int:
        return len(self.members)

    def member_names(self) -> list[str]:
        return [m.name or f"uav{i + 1}" for i, m in enumerate(self.members)]

    def member_aircraft(self) -> tuple[str, ...]:
        """Each member's aircraft name: its ``members[i].aircraft``, else ``aircraft.name``."""
        return tuple(self.aircraft.name if m.aircraft is None else m.aircraft for m in self.members)

    @property
    def mixed_aircraft(self) -> bool:
        """True when the members fly more than one aircraft file (per-member ``aircraft``)."""
        from uav_jsbsim.model.fleet_mission import member_sources

        return len({s.path for s in member_sources(self)}) > 1

    @property
    def flown_aircraft(self) -> str:
        """The aircraft of member 0 (``aircraft.name`` unless the members name their own): the one
        the backend, the trim and the onboard model read when every member flies the same file."""
        return self.member_aircraft()[0]


def _check_trims_within(mission: Mission, aircraft: str, speeds: dict[str, float]) -> None:
    """Each of ``speeds`` (field -> m/s) within the airspeeds ``aircraft`` trims at, at the highest point
    of the members flying it, in the mission's air (temperature offset) with its ``aircraft.flaps_norm``."""
    from uav_jsbsim.analysis.envelope import trimmable_airspeed_range
    from uav_jsbsim.guidance.settings import aircraft_field, mission_condition

    h_m = mission_condition(mission, aircraft)[1]
    field_name = aircraft_field(mission, aircraft)
    try:
        found = trimmable_airspeed_range(
            aircraft, h_m, mission.sim.temperature_offset_K, mission.aircraft.flaps_norm
        )
    except UserError as exc:  # not flyable: say which member's field names it
        if not field_name:
            raise
        raise UserError(f"{field_name}{exc}") from None
    where = f"at {h_m:.0f} m above MSL (the mission's highest point)"
    _require(found is not None, f"{field_name}aircraft {aircraft!r} trims at no airspeed {where}")
    lo, hi = found
    for name, v in speeds.items():
        _require(
            lo <= v <= hi,
            f"{field_name}{name}, {v:g} m/s, is outside the airspeeds aircraft {aircraft!r} "
            f"trims at, [{lo:g}, {hi:g}] m/s {where}: below them it stalls, above them it cannot "
            "hold level flight",
        )


def mission_from_dict(data: dict) -> Mission:
    """Validate a parsed mission table into a :class:`Mission`."""
    return build(Mission, merge_member_sensors(data))


def load_mission(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Mission:
    """Read a mission TOML, apply ``key=value`` overrides, validate.

    Raises
    ------
    UserError
        Naming the file and the field for any problem.
    """
    path = Path(path)
    if not path.is_file():
        from uav_jsbsim.paths import missions_dir

        shipped = missions_dir() / path.name
        known = ", ".join(sorted(p.name for p in missions_dir().glob("*.toml")))
        if path.parent in (Path("."), Path("missions")) and shipped.is_file():
            path = shipped  # "waypoints.toml" or "missions/waypoints.toml": the shipped mission
        elif path.exists():
            raise UserError(f"mission file {path} is not a file")
        else:
            raise UserError(
                f"mission file {path} does not exist (shipped missions, by name or missions/<name>: {known})"
            )
    data = read_toml(path)
    for text in overrides:
        keys, value = parse_override(text)
        apply_override(data, keys, value)
    try:
        return mission_from_dict(data)
    except ConfigError as exc:
        raise UserError(f"{path}: {exc}") from exc


def dump_mission(m: Mission) -> str:
    """The mission as TOML text; ``load_mission`` of it gives back an equal mission (tested)."""
    return dumps_toml(mission_to_toml_dict(m))


def mission_to_toml_dict(m: Mission) -> dict:
    """The mission as a plain dict (for the run folder's resolved copy)."""
    from uav_jsbsim.config import to_dict

    d = to_dict(m)

    def strip_none(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: strip_none(v) for k, v in x.items() if v is not None}
        if isinstance(x, list):
            return [strip_none(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return str(x)
        return x

    return strip_none(d)
