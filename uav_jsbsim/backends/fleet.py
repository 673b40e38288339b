"""The adapter of a table-driven aircraft (JSBSim's fleet, or a user's JSBSim file): flown through its FCS.

The harness' command vector is physical (aileron, elevator, rudder in rad; throttle 0..1). A
table-driven aircraft takes JSBSim's normalised pilot inputs instead (``fcs/aileron-cmd-norm``,
``fcs/elevator-cmd-norm``, ``fcs/rudder-cmd-norm``, ``fcs/throttle-cmd-norm[i]`` of every engine;
JSBSim reference manual, "Flight Control System"). The adapter reads, once per file, which
surface each input moves and how far: the surface position (``fcs/*-pos-rad``) at the input's
ends -1 and +1, measured on the loaded model (its ``aerosurface_scale`` ranges, piecewise linear
about 0), and maps a command in rad back to the input through the same two lines. The surface
positions are read back from the same properties (INDI needs them), and their ranges are the
command limits.

It also starts the engines (``propulsion/set-running``: magnetos, mixture and steady state of
each engine, JSBSim's ``FGPropulsion::InitRunning``), raises the gear where it retracts, sets
the flaps, and trims with JSBSim's own FGTrim (``simulation/do_simple_trim = 1``, full trim),
which finds the propellers' and turbines' steady state that a ``run_ic`` evaluation cannot.
Everything here takes an already loaded executive (:func:`uav_jsbsim.backends.jsbsim_backend.create_fdm`).
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uav_jsbsim.errors import TrimError
from uav_jsbsim.model.aircraft_source import AircraftRefused, AircraftSource, engine_types, static_refusal
from uav_jsbsim.model.params import AircraftParams

__all__ = [
    "AXES",
    "FleetAircraft",
    "FleetTrim",
    "SurfaceMap",
    "engine_types",
    "member_rows_params",
    "probe_fleet_aircraft",
    "trim_in_place",
]

FT_M = 0.3048
#: the three surface channels, in command-vector order
AXES = ("aileron", "elevator", "rudder")
#: where each channel's position may be reported, first match wins (rad)
_POSITIONS = {
    "aileron": ("fcs/aileron-pos-rad", "fcs/left-aileron-pos-rad"),
    "elevator": ("fcs/elevator-pos-rad",),
    "rudder": ("fcs/rudder-pos-rad",),
}
#: a surface counts as moved by its input when it travels at least this far (rad) each way
_MIN_TRAVEL_RAD = math.radians(1.0)


@dataclass(frozen=True)
class SurfaceMap:
    """One channel: the input it is commanded through and the position it reports (rad).

    ``rad_at_plus`` and ``rad_at_minus`` are the positions at inputs +1 and -1; in between
    JSBSim's ``aerosurface_scale`` is linear on each side of 0, and so is :meth:`norm`.
    """

    axis: str
    cmd_property: str
    pos_property: str
    rad_at_plus: float
    rad_at_minus: float

    @property
    def limits_rad(self) -> tuple[float, float]:
        """(min, max) position (rad)."""
        return (min(self.rad_at_plus, self.rad_at_minus), max(self.rad_at_plus, self.rad_at_minus))

    def norm(self, rad: float) -> float:
        """The input in [-1, 1] that puts the surface at ``rad``."""
        if rad * self.rad_at_plus >= 0.0:
            n = rad / self.rad_at_plus
        else:
            n = -rad / self.rad_at_minus
        return -1.0 if n < -1.0 else (1.0 if n > 1.0 else n)


class _SurfaceCommand:
    """A command node in rad for :mod:`~uav_jsbsim.backends.jsbsim_backend` (``set_double_value``)."""

    __slots__ = ("_norm", "_set")

    def __init__(self, node, surface: SurfaceMap) -> None:
        self._set, self._norm = node.set_double_value, surface.norm

    def set_double_value(self, rad: float) -> None:
        self._set(self._norm(rad))


class _ThrottleCommand:
    """The throttle (0..1) written to every engine's ``fcs/throttle-cmd-norm[i]``."""

    __slots__ = ("_sets",)

    def __init__(self, nodes: list) -> None:
        self._sets = tuple(n.set_double_value for n in nodes)

    def set_double_value(self, value: float) -> None:
        for s in self._sets:
            s(value)


@dataclass(frozen=True)
class FleetAircraft:
    """What the harness knows of a table-driven aircraft, read from its file and its loaded model.

    Attributes
    ----------
    source : where the file is
    surfaces : the aileron, elevator and rudder channels
    engines : each engine's type (``piston_engine``, ``turboprop_engine``, ...)
    gear_retracts : whether its landing gear retracts (raised in flight)
    flaps_norm : the flap setting it trims and flies with
    """

    source: AircraftSource
    surfaces: tuple[SurfaceMap, SurfaceMap, SurfaceMap]
    engines: tuple[str, ...]
    gear_retracts: bool
    #: the flaps held for the trim and the flight (``aircraft.flaps_norm``), 0 retracted .. 1 fully out
    flaps_norm: float = 0.0

    @property
    def limits(self) -> dict[str, tuple[float, float]]:
        """The command limits: the surfaces' travel (rad), throttle 0..1."""
        out = {s.axis: s.limits_rad for s in self.surfaces}
        out["throttle"] = (0.0, 1.0)
        return out

    @property
    def measured_properties(self) -> tuple[str, str, str]:
        """The surface positions (rad) INDI reads, aileron, elevator, rudder."""
        return tuple(s.pos_property for s in self.surfaces)  # type: ignore[return-value]

    def command_nodes(self, fdm) -> list:
        """Four command objects (aileron, elevator, rudder in rad; throttle 0..1) on ``fdm``'s inputs."""
        pm = fdm.get_property_manager()
        out: list = [_SurfaceCommand(pm.get_node(s.cmd_property), s) for s in self.surfaces]
        out.append(
            _ThrottleCommand(
                [pm.get_node(_indexed("fcs/throttle-cmd-norm", i)) for i in range(len(self.engines))]
            )
        )
        return out

    def start(self, fdm, flaps_norm: float | None = None) -> None:
        """Mixture rich, engines running at their steady state, gear up (where it retracts), flaps
        (``flaps_norm``, else :attr:`flaps_norm`)."""
        flaps_norm = self.flaps_norm if flaps_norm is None else flaps_norm
        for i in range(len(self.engines)):  # propeller pitch (advance) left as the file has it
            fdm[_indexed("fcs/mixture-cmd-norm", i)] = 1.0
        fdm["propulsion/set-running"] = -1
        if self.gear_retracts:
            fdm["gear/gear-cmd-norm"] = 0.0
        fdm["fcs/flap-cmd-norm"] = float(flaps_norm)


def _indexed(prop: str, i: int) -> str:
    return prop if i == 0 else f"{prop}[{i}]"


def _has(fdm, prop: str) -> bool:
    return bool(fdm.get_property_manager().hasNode(prop))


def _refuse(source: AircraftSource, why: str) -> AircraftRefused:
    return AircraftRefused(f"aircraft {source.name!r} cannot be flown: {why}")


def _check_static(source: AircraftSource) -> tuple[str, ...]:
    """The file's own refusals (:func:`~uav_jsbsim.model.aircraft_source.static_refusal`: no FCS, no
    engine, rotor, rocket); the engine types otherwise."""
    why = static_refusal(source)
    if why is not None:
        raise _refuse(source, why)
    return engine_types(source)[0]


def _surface(fdm, source: AircraftSource, axis: str) -> SurfaceMap:
    cmd = f"fcs/{axis}-cmd-norm"
    readings: dict[str, list[float]] = {p: [] for p in _POSITIONS[axis] if _has(fdm, p)}
    for value in (1.0, -1.0):
        fdm[cmd] = value
        fdm.run_ic()
        for p in readings:
            readings[p].append(float(fdm[p]))
    fdm[cmd] = 0.0
    fdm.run_ic()
    for p, (plus, minus) in readings.items():
        if abs(plus) >= _MIN_TRAVEL_RAD and abs(minus) >= _MIN_TRAVEL_RAD and plus * minus < 0.0:
            return SurfaceMap(axis, cmd, p, plus, minus)
    raise _refuse(
        source,
        f"it lacks an {axis}: {cmd} moves no {axis} surface ({', '.join(_POSITIONS[axis])}) within a step "
        "(no such control, or a fly-by-wire law or actuator the harness does not command through)",
    )


def probe_fleet_aircraft(fdm, source: AircraftSource) -> FleetAircraft:
    """Read the adapter of ``source`` from its file and its loaded, initialised model ``fdm``.

    Raises
    ------
    AircraftRefused
        Not a fixed-wing airplane, or lacking an aileron, elevator, rudder or throttle (one line).
    """
    engines = _check_static(source)
    fdm["ic/h-sl-ft"] = 3000.0
    fdm["ic/vt-fps"] = 100.0
    fdm.run_ic()
    surfaces = tuple(_surface(fdm, source, a) for a in AXES)
    root = ET.parse(source.path).getroot()
    retracts = any((c.findtext("retractable") or "0").strip() == "1" for c in root.iter("contact")) and _has(
        fdm, "gear/gear-cmd-norm"
    )
    return FleetAircraft(source, surfaces, engines, retracts)  # type: ignore[arg-type]


@dataclass(frozen=True)
class FleetTrim:
    """What FGTrim found (angles rad; commands as the harness' vector: rad, throttle 0..1)."""

    alpha_rad: float
    beta_rad: float
    theta_rad: float
    aileron_rad: float
    elevator_rad: float
    rudder_rad: float
    throttle: float
    #: the largest acceleration FGTrim left: body u, v, w dots (m/s^2) and p, q, r dots (rad/s^2)
    residual: float


def trim_in_place(fdm, fleet: FleetAircraft) -> FleetTrim:
    """Trim ``fdm`` where its initial condition stands (FGTrim, full), and hand the trim to the inputs.

    FGTrim trims the pitch through ``fcs/pitch-trim-cmd-norm``; that is moved onto the elevator
    input (the harness commands the surface itself), so the surfaces do not move. Raises
    :class:`TrimError` where FGTrim finds no trim.
    """
    import jsbsim

    try:
        fdm["simulation/do_simple_trim"] = 1
    except jsbsim.BaseError as exc:  # TrimFailureError
        raise TrimError(f"JSBSim's trim (FGTrim) failed: {exc}", residual=math.inf) from None
    pos = [float(fdm[s.pos_property]) for s in fleet.surfaces]
    lin = [abs(float(fdm[f"accelerations/{c}dot-ft_sec2"])) * FT_M for c in "uvw"]
    residual = max(*lin, *(abs(float(fdm[f"accelerations/{c}dot-rad_sec2"])) for c in "pqr"))
    if _has(fdm, "fcs/pitch-trim-cmd-norm"):
        fdm["fcs/pitch-trim-cmd-norm"] = 0.0
    for s, rad in zip(fleet.surfaces, pos, strict=True):
        fdm[s.cmd_property] = s.norm(rad)
    return FleetTrim(
        alpha_rad=float(fdm["aero/alpha-rad"]), beta_rad=float(fdm["aero/beta-rad"]),
        theta_rad=float(fdm["attitude/theta-rad"]), aileron_rad=pos[0], elevator_rad=pos[1],
        rudder_rad=pos[2], throttle=float(fdm["fcs/throttle-cmd-norm"]), residual=residual,
    )  # fmt: skip


#: the fields of :class:`AircraftParams` that differ between the members' aircraft
_MEMBER_FIELDS = ("mass_kg", "Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2", "Jxz_kg_m2", "S_m2", "b_m", "c_m")


def member_rows_params(rows: Sequence[AircraftParams]) -> AircraftParams:
    """One :class:`AircraftParams` of N members flying different table-driven aircraft.

    Mass, inertias and geometry become (N,) arrays, one value per member (the form the onboard
    model's constants rows take, :func:`uav_jsbsim.model._jit_twin.constants_rows`), and so do
    the surfaces' limits (each member's FCS ranges); the throttle is 0..1 on every aircraft. The
    coefficients stay the table-driven placeholders no law reads.
    """
    if not all(r.table_driven for r in rows):
        raise ValueError("member_rows_params takes table-driven aircraft only")
    first = rows[0]
    arrays = {f: np.array([getattr(r, f) for r in rows], dtype=float) for f in _MEMBER_FIELDS}
    limits = {
        axis: (np.array([r.limits[axis][0] for r in rows]), np.array([r.limits[axis][1] for r in rows]))
        for axis in AXES
    }
    limits["throttle"] = (0.0, 1.0)
    names = "+".join(dict.fromkeys(r.name for r in rows))
    return dataclasses.replace(first, name=names, limits=limits, **arrays)
