"""Mission files: TOML read into frozen, validated, picklable dataclasses.

A mission says which aircraft, which backend and earth, the members (one or
many) with their initial states, waypoints and formation slots, obstacles,
the controller and its gains, the references, and what to log. See
``missions/*.toml`` for commented examples and README "Writing a mission".
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uav_jsbsim.config import ConfigError, apply_override, build, parse_override
from uav_jsbsim.errors import UserError
from uav_jsbsim.model.environment import WindSection
from uav_jsbsim.signals import Signal

Vec3 = tuple[float, float, float]


def _require(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


@dataclass(frozen=True)
class AircraftSection:
    """``[aircraft]``: which airframe, and model perturbations for robustness studies."""

    name: str = "aerosonde"
    #: coefficient -> value for the truth model (JSBSim property aero/coef/<name>, or the twin)
    truth_overrides: dict[str, float] = field(default_factory=dict)
    #: coefficient -> value for the controller's onboard (DI) model only
    onboard_overrides: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class SimSection:
    """``[sim]``: backend, earth, time base (s), mission-frame origin."""

    duration_s: float = 30.0
    backend: Literal["jsbsim", "twin"] = "jsbsim"
    earth: Literal["flat", "wgs84"] = "flat"
    dt_s: float = 0.005
    #: guidance/formation laws run every this many steps (multi-rate)
    guidance_every: int = 4
    lat0_deg: float = 0.0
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
        _require(self.duration_s > 0, f"sim.duration_s must be > 0 s, got {self.duration_s}")
        _require(self.dt_s > 0, f"sim.dt_s must be > 0 s, got {self.dt_s}")
        _require(self.dt_s <= 0.05, f"sim.dt_s = {self.dt_s} s is too coarse; use 0.05 s or less")
        _require(self.guidance_every >= 1, f"sim.guidance_every must be >= 1 step, got {self.guidance_every}")
        _require(-90 <= self.lat0_deg <= 90, f"sim.lat0_deg must be within [-90, 90], got {self.lat0_deg}")
        _require(self.max_solver_failures >= 1, "sim.max_solver_failures must be >= 1")
        _require(self.linger_s >= 0, f"sim.linger_s must be >= 0 s, got {self.linger_s}")
        _require(
            self.h_ref_m > self.ground_altitude_m,
            f"sim.h_ref_m ({self.h_ref_m} m) must be above "
            f"sim.ground_altitude_m ({self.ground_altitude_m} m)",
        )


@dataclass(frozen=True)
class ControllerSection:
    """``[controller]``: which controller, its gains (keyword arguments, SI units)."""

    kind: Literal["di_mpc", "di", "attitude_di", "attitude_di_mpc", "classical", "classical_rate"] = "di_mpc"
    #: control period as a multiple of sim.dt_s
    every: int = 1
    gains: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _require(self.every >= 1, f"controller.every must be >= 1 step, got {self.every}")


@dataclass(frozen=True)
class MPCSection:
    """``[mpc]``: the model predictive controller on the DI-linearised rate dynamics.

    Weights and limits left out take the controller's documented defaults
    (:class:`uav_jsbsim.control.mpc.RateMPC`). Used by the ``*_mpc`` kinds.
    """

    ts_s: float = 0.005
    horizon: int = 20
    solver: str = "daqp"
    w_rate: float | None = None
    w_input: float | None = None
    w_dinput: float | None = None
    v_max_rad_s2: float | None = None
    rate_max_rad_s: float | None = None

    def __post_init__(self) -> None:
        _require(self.ts_s > 0, f"mpc.ts_s must be > 0 s, got {self.ts_s}")
        _require(self.horizon >= 1, f"mpc.horizon must be a positive number of steps, got {self.horizon}")
        _require(self.horizon <= 2000, f"mpc.horizon = {self.horizon} is too long; use at most 2000 steps")
        for name in ("w_rate", "v_max_rad_s2", "rate_max_rad_s"):
            v = getattr(self, name)
            _require(v is None or v > 0, f"mpc.{name} must be > 0, got {v}")
        for name in ("w_input", "w_dinput"):
            v = getattr(self, name)
            _require(v is None or v >= 0, f"mpc.{name} must be >= 0, got {v}")

    def controller_kwargs(self) -> dict[str, Any]:
        d = {"ts_s": self.ts_s, "horizon": self.horizon, "solver": self.solver}
        for name in ("w_rate", "w_input", "w_dinput", "v_max_rad_s2", "rate_max_rad_s"):
            if getattr(self, name) is not None:
                d[name] = getattr(self, name)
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

    def __post_init__(self) -> None:
        _require(
            10.0 <= self.airspeed_m_s <= 60.0,
            f"airspeed_m_s must be within [10, 60] m/s, got {self.airspeed_m_s}",
        )


@dataclass(frozen=True)
class ObstacleSpec:
    """``[[obstacles]]``: a fixed obstacle (NED, m)."""

    position_m: Vec3
    #: no member may come closer than this to the obstacle's centre, m
    safety_radius_m: float = 50.0

    def __post_init__(self) -> None:
        _require(self.safety_radius_m >= 0, f"safety_radius_m must be >= 0 m, got {self.safety_radius_m}")


@dataclass(frozen=True)
class LoggingSection:
    """``[logging]``: how often to log and what to write."""

    every_n_steps: int = 4
    plots: bool = True
    #: log the MPC's wall-clock solve time (the one column that differs between identical runs)
    solve_time: bool = True

    def __post_init__(self) -> None:
        _require(self.every_n_steps >= 1, f"logging.every_n_steps must be >= 1, got {self.every_n_steps}")


@dataclass(frozen=True)
class CompareSection:
    """``[compare]``: other controller kinds flown on the same mission for the summary."""

    controllers: tuple[str, ...] = ()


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
    guidance: dict[str, Any] = field(default_factory=dict)
    formation: dict[str, Any] = field(default_factory=dict)
    obstacles: tuple[ObstacleSpec, ...] = ()
    logging: LoggingSection = field(default_factory=LoggingSection)
    compare: CompareSection = field(default_factory=CompareSection)
    #: the air: steady wind, shear, gusts, turbulence (seeded from ``seed``); still air by default
    wind: WindSection = field(default_factory=WindSection)

    def __post_init__(self) -> None:
        _require(len(self.members) >= 1, "a mission needs at least one [[members]] entry")
        _require(self.seed >= 0, f"seed must be a whole number >= 0, got {self.seed}")
        n = len(self.members)
        for i, m in enumerate(self.members):
            if m.leader is not None:
                _require(
                    0 <= m.leader < n and m.leader != i,
                    f"members[{i}].leader = {m.leader} is not another member's index (0..{n - 1})",
                )
        if self.reference.kind == "waypoints":
            for i, m in enumerate(self.members):
                _require(
                    len(m.waypoints_m) > 0 or m.leader is not None,
                    f"members[{i}] has no waypoints_m; reference.kind = 'waypoints' "
                    "needs them (or a leader to follow)",
                )
        for i, m in enumerate(self.members):
            h = self.sim.h_ref_m - m.initial_position_m[2]
            _require(
                h > self.sim.ground_altitude_m,
                f"members[{i}].initial_position_m puts it {h:.1f} m above MSL, at or below the ground "
                f"({self.sim.ground_altitude_m} m); raise sim.h_ref_m or the start altitude",
            )

    @property
    def n_members(self) -> int:
        return len(self.members)

    def member_names(self) -> list[str]:
        return [m.name or f"uav{i + 1}" for i, m in enumerate(self.members)]


def mission_from_dict(data: dict) -> Mission:
    """Validate a parsed mission table into a :class:`Mission`."""
    m = build(Mission, data)
    # Guidance and formation tables are validated against their laws' parameter classes.
    from uav_jsbsim.sim.laws import formation_params, guidance_params

    guidance_params(m.guidance)
    formation_params(m.formation)
    return m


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
        if shipped.is_file() and len(path.parts) <= 2:
            path = shipped  # "waypoints.toml" or "missions/waypoints.toml" from anywhere
        else:
            known = ", ".join(sorted(p.name for p in missions_dir().glob("*.toml")))
            raise UserError(f"mission file {path} does not exist (shipped missions: {known})")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML ({exc})") from exc
    for text in overrides:
        keys, value = parse_override(text)
        apply_override(data, keys, value)
    try:
        return mission_from_dict(data)
    except ConfigError as exc:
        raise UserError(f"{path}: {exc}") from exc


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
