"""Backend that flies each member in its own JSBSim ``FGFDMExec``.

All traffic with JSBSim goes through property nodes looked up once at
construction (no string look-ups in :meth:`JSBSimBackend.step`). Units are
converted here, once: JSBSim works in ft, lbf, slug, degR; the rest of the
package in SI.

What JSBSim says (banners, warnings, load errors) never reaches the process's
stdout: its log goes to :func:`jsbsim_log` (quoted when loading fails, echoed
on stderr when ``JSBSIM_DEBUG`` is set), and anything its C++ code writes
directly while an executive is built is captured at the file-descriptor level
(:func:`native_output_captured`).
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import dataclasses
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from uav_jsbsim._jit_state import JSBSIM_AIR_VALUES_PER_MEMBER, JSBSIM_VALUES_PER_MEMBER, jsbsim_states_kernel
from uav_jsbsim.backends.base import Backend
from uav_jsbsim.backends.fleet import FleetAircraft, member_rows_params, probe_fleet_aircraft, trim_in_place
from uav_jsbsim.errors import TrimError, UserError
from uav_jsbsim.geodesy import WGS84_A_M, WGS84_B_M, Ellipsoid, MissionFrame
from uav_jsbsim.model._jit_air import F_H_REF, N_FIELD
from uav_jsbsim.model.actuators import ActuatorSection, rewrite_actuators
from uav_jsbsim.model.aircraft_source import AircraftRefused, AircraftSource, check_flaps, resolve_aircraft
from uav_jsbsim.model.atmosphere import check_temperature_offset
from uav_jsbsim.model.environment import AirConfig, field_advection_ned_m_s, shared_turbulence_field
from uav_jsbsim.model.params import (
    OVERRIDABLE_FIELDS,
    AircraftFileError,
    AircraftParams,
    load_params,
    write_aircraft_copy,
)
from uav_jsbsim.model.twin import flat_planet
from uav_jsbsim.paths import ROOT_ENV, jsbsim_root, planet_file
from uav_jsbsim.state import (
    ALPHA,
    BETA,
    N_CMD,
    N_STATE,
    PHI,
    PSI,
    THETA,
    VT,
    P,
    R,
    X,
    Z,
    as_members,
    dcm_body_to_ned,
)  # fmt: skip

FT_M = 0.3048
KELVIN_TO_RANKINE = 1.8

EarthModel = Literal["flat", "wgs84"]

#: JSBSim integrator codes (simulation/integrator/...): 1 rectangular Euler,
#: 2 trapezoidal, 3/4/5 Adams-Bashforth 2/3/4.
INTEGRATORS = {"euler": 1, "trapezoidal": 2, "ab2": 3, "ab3": 4, "ab4": 5}

_COMMAND_PROPS = ("fcs/aileron-cmd-rad", "fcs/elevator-cmd-rad", "fcs/rudder-cmd-rad", "fcs/throttle-cmd")
#: read on demand by the INDI controllers (through :class:`~uav_jsbsim.backends.base.PlantOutputs`)
_MEASURED_PROPS = (
    "accelerations/pdot-rad_sec2",
    "accelerations/qdot-rad_sec2",
    "accelerations/rdot-rad_sec2",
    "fcs/aileron-pos-rad",
    "fcs/elevator-pos-rad",
    "fcs/rudder-pos-rad",
)
# Read after every step, in the order of the conversion kernel (:data:`JSBSIM_VALUES_PER_MEMBER`):
# V_T (ft/s), alpha, beta, phi, theta, psi (rad), p, q, r (rad/s), then the ECEF position (ft).
_STATE_PROPS = (
    "velocities/vt-fps", "aero/alpha-rad", "aero/beta-rad", "attitude/phi-rad", "attitude/theta-rad",
    "attitude/psi-rad", "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
)  # fmt: skip
_ECEF_PROPS = ("position/ecef-x-ft", "position/ecef-y-ft", "position/ecef-z-ft")
# The air JSBSim applied (FGWinds): total wind NED (ft/s) and turbulence rates (body, rad/s).
_AIR_PROPS = (
    "atmosphere/total-wind-north-fps", "atmosphere/total-wind-east-fps", "atmosphere/total-wind-down-fps",
    "atmosphere/p-turb-rad_sec", "atmosphere/q-turb-rad_sec", "atmosphere/r-turb-rad_sec",
)  # fmt: skip
#: the shared field's rotational gusts (body axes, rad/s), written where the aircraft file declares
#: them: the project's Aerosonde subtracts them from velocities/[pqr]-aero-rad_sec in its damping
#: terms, since JSBSim's own atmosphere/[pqr]-turb-rad_sec are read-only
FIELD_RATE_PROPS = ("atmosphere/field-p-rad_sec", "atmosphere/field-q-rad_sec", "atmosphere/field-r-rad_sec")
#: atmosphere/turb-type codes of FGWinds
TURBULENCE_TYPES = {"none": 0, "milspec": 3, "tustin": 4}
#: atmosphere/cosine-gust/frame code of the local NED frame
_GUST_FRAME_LOCAL = 3
_NED_NAMES = ("north", "east", "down")
#: no discrete gusts in the shared field's sample (JSBSim flies its own cosine gusts)
_NO_GUSTS = np.zeros((0, 8))
_GUST_KEYS = (
    "startup-duration-sec", "steady-duration-sec", "end-duration-sec", "magnitude-ft_sec", "frame",
    "X-velocity-ft_sec", "Y-velocity-ft_sec", "Z-velocity-ft_sec", "start",
)  # fmt: skip


_LOG = threading.local()


def quiet_jsbsim() -> None:
    """Silence JSBSim's banner and debug text, and route its log to :func:`jsbsim_log`, in this thread."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    jsbsim.FGJSBBase().debug_lvl = 0
    jsbsim_log()


def jsbsim_log():
    """This thread's JSBSim log (a :class:`jsbsim.FGLogger`), installed on first use.

    JSBSim 1.3 sends every message (banner, load log, warnings such as a capped
    temperature) to a per-thread logger; its default prints on stdout, which a
    ``--json`` consumer must not see. This one keeps the last records for error
    messages, and echoes them on stderr when ``JSBSIM_DEBUG`` asks for output.
    """
    log = getattr(_LOG, "log", None)
    if log is None:
        import jsbsim

        class _Log(jsbsim.FGLogger):
            def __init__(self) -> None:
                super().__init__()
                #: (level, text) of the latest records, oldest first
                self.records: collections.deque = collections.deque(maxlen=200)
                self._level = jsbsim.LogLevel.INFO
                self._parts: list[str] = []

            def set_level(self, level) -> None:
                self._level, self._parts = level, []

            def file_location(self, filename: str, line: int) -> None:
                self._parts.append(f"{filename}:{line}: ")

            def message(self, message: str) -> None:
                self._parts.append(message)

            def format(self, format) -> None:  # colours: not for a log
                pass

            def flush(self) -> None:
                text = " ".join("".join(self._parts).split())
                self._parts = []
                if text:
                    self.records.append((int(self._level), text))
                    if os.environ.get("JSBSIM_DEBUG", "0").strip() not in ("", "0"):
                        print(f"JSBSim: {text}", file=sys.stderr)

            def last(self, min_level: int = 0) -> str:
                """The latest record at or above ``min_level`` ('' if none)."""
                return next((t for lvl, t in reversed(self.records) if lvl >= min_level), "")

        log = _LOG.log = _Log()
        jsbsim.set_logger(log)
    return log


class CapturedOutput:
    """Text JSBSim wrote during a :func:`native_output_captured` block (filled when it ends)."""

    text: str = ""

    def last_line(self) -> str:
        """The last non-empty line, without terminal colour codes ('' if none)."""
        lines = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", self.text).splitlines()]
        lines = [ln for ln in lines if ln]
        return lines[-1] if lines else ""


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        pass


@contextlib.contextmanager
def native_output_captured() -> Iterator[CapturedOutput]:
    """Send what native code writes to file descriptors 1 and 2 into a buffer for the block.

    JSBSim prints from C++ (``std::cout``, ``std::cerr``), below Python's
    ``sys.stdout``; a ``--json`` consumer must see only the JSON. Not for hot
    loops (a few system calls per use); output of other threads during the
    block is captured too.
    """
    captured = CapturedOutput()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _flush_c_stdio()
    saved = (os.dup(1), os.dup(2))
    with tempfile.TemporaryFile() as buf:
        os.dup2(buf.fileno(), 1)
        os.dup2(buf.fileno(), 2)
        try:
            yield captured
        finally:
            _flush_c_stdio()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            buf.seek(0)
            captured.text = buf.read().decode("utf-8", errors="replace")


@dataclass(frozen=True)
class EarthOptions:
    """Which earth JSBSim flies on, and where the mission frame sits on it.

    ``flat``: non-rotating sphere of radius 1e9 m with point-mass gravity
    (``uav_jsbsim/data/flat_earth.xml``), the model the twin matches.
    ``wgs84``: JSBSim's own rotating WGS84 earth with J2 gravity.
    """

    model: EarthModel = "flat"
    lat0_rad: float = 0.0
    lon0_rad: float = 0.0
    h_ref_m: float = 1000.0
    temperature_offset_K: float = 0.0


def mission_frame(earth: EarthOptions) -> MissionFrame:
    """The local NED mission frame of an earth option (on its ellipsoid)."""
    if earth.model == "flat":
        radius_m = flat_planet()[0]
        ell = Ellipsoid(radius_m, radius_m)
    elif earth.model == "wgs84":
        ell = Ellipsoid(WGS84_A_M, WGS84_B_M)
    else:
        raise UserError(f"unknown earth model '{earth.model}'; use 'flat' or 'wgs84'")
    return MissionFrame(earth.lat0_rad, earth.lon0_rad, earth.h_ref_m, ell)


# Loads and flies one step of an aircraft file in a child process: JSBSim crashes (a
# segmentation fault, std::terminate) on some malformed files, e.g. a <function> whose only
# operation is unknown, or a property that does not exist.
_PROBE = """
import sys, jsbsim
root, aircraft_dir, name = sys.argv[1:4]
fdm = jsbsim.FGFDMExec(root, None)
fdm.set_debug_level(0)
if not fdm.load_model_with_paths(name, aircraft_dir, root + "/engine", root + "/systems", True):
    sys.exit(3)
fdm["ic/h-sl-ft"] = 3300.0
fdm["ic/vt-fps"] = 80.0
fdm.run_ic()
fdm.run()
"""
_PROBED: set[tuple[str, str]] = set()


def check_aircraft_loads(aircraft: str, source: str | Path) -> None:
    """Refuse an aircraft file that JSBSim cannot load or fly without crashing the process.

    Tried once per file content and process, in a child process (about 0.2 s), so
    that a file JSBSim would crash on ends in an :class:`AircraftFileError` quoting
    JSBSim's message rather than in a dead interpreter.
    """
    path = Path(source)
    key = (str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest())
    if key in _PROBED:
        return
    root = resolve_aircraft(str(path)).root  # the root the file sits under (its engines)
    env = dict(os.environ, JSBSIM_DEBUG="0")
    try:
        r = subprocess.run(
            [sys.executable, "-c", _PROBE, str(root), str(path.parent.parent), aircraft],
            capture_output=True, text=True, env=env, timeout=120,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        raise AircraftFileError(f"{path}: JSBSim did not finish loading it within 120 s") from None
    if r.returncode != 0:
        out = CapturedOutput()
        out.text = r.stdout + "\n" + r.stderr
        said = out.last_line() or "no message"
        how = f"crashed (signal {-r.returncode})" if r.returncode < 0 else "could not load or fly it"
        raise AircraftFileError(
            f"{path}: JSBSim {how} (JSBSim said: {said}); fix the file (every <function> needs a "
            f"known operation, every property it reads must exist) or point ${ROOT_ENV} at a working root"
        )
    _PROBED.add(key)


def create_fdm(
    aircraft: str,
    dt_s: float,
    earth: EarthOptions,
    integrator: str = "ab2",
    overrides: Mapping[str, float] | None = None,
    aircraft_dir: Path | None = None,
    dt_before_load: bool = False,
):
    """One configured ``FGFDMExec``: planet, aircraft, step, integrators, atmosphere, overrides.

    ``aircraft_dir``: load ``<aircraft_dir>/<aircraft>/<aircraft>.xml`` instead of
    the JSBSim root's (a rewritten copy, see :class:`JSBSimBackend`). ``dt_before_load``: set the
    step before loading too, for flight-control components that keep the step they were built
    with (an ``<actuator>``'s lag and rate limit; JSBSim's default step is 1/120 s). Nothing
    JSBSim prints reaches stdout/stderr; a load failure is a :class:`UserError`
    quoting JSBSim's last message.
    """
    quiet_jsbsim()
    import jsbsim

    if integrator not in INTEGRATORS:
        raise UserError(f"unknown JSBSim integrator '{integrator}'; use one of {sorted(INTEGRATORS)}")
    check_temperature_offset(earth.temperature_offset_K, "temperature_offset_K")
    root = jsbsim_root()
    source = resolve_aircraft(aircraft)
    if source.origin != "project":  # JSBSim's fleet or a file: loaded with its own folders
        root, aircraft = source.root, source.name
        aircraft_dir = aircraft_dir or source.aircraft_dir
    with native_output_captured() as out:
        try:
            fdm = jsbsim.FGFDMExec(str(root), None)
            fdm.set_debug_level(0)
            if dt_before_load:
                fdm.set_dt(dt_s)
            if earth.model == "flat" and not fdm.load_planet(str(planet_file("flat_earth")), False):
                raise RuntimeError("JSBSim could not load the flat-earth planet file")  # pragma: no cover
            if aircraft_dir is None:
                loaded = fdm.load_model(aircraft)
            else:
                engine, systems = (
                    (source.engine_dir, source.systems_dir) if source.origin != "project"
                    else (root / "engine", root / "systems")
                )  # fmt: skip
                loaded = fdm.load_model_with_paths(
                    aircraft, str(aircraft_dir), str(engine), str(systems), True
                )
        except jsbsim.BaseError as exc:  # JSBSim throws for some malformed files
            loaded, error = False, str(exc)
        else:
            error = ""
    if out.text and os.environ.get("JSBSIM_DEBUG", "0").strip() not in ("", "0"):
        sys.stderr.write(out.text)  # asked for: JSBSim's own text, on stderr (stdout stays clean)
    if not loaded:
        said = error or jsbsim_log().last(int(jsbsim.LogLevel.ERROR)) or out.last_line() or "no message"
        raise AircraftFileError(
            f"JSBSim could not load aircraft '{aircraft}' from {root / 'aircraft' / aircraft} "
            f"(JSBSim said: {said}); fix that file or point ${ROOT_ENV} at a working JSBSim root"
        )
    fdm.set_dt(dt_s)
    if earth.model == "flat":
        fdm["simulation/gravity-model"] = 0  # point mass GM/r^2 (the planet has J2 = 0)
    code = INTEGRATORS[integrator]
    for kind in ("rate/rotational", "rate/translational", "position/rotational", "position/translational"):
        fdm[f"simulation/integrator/{kind}"] = code
    fdm["atmosphere/delta-T"] = earth.temperature_offset_K * KELVIN_TO_RANKINE
    for name, value in (overrides or {}).items():
        fdm[name] = float(value)
    return fdm


def fleet_adapter(source: AircraftSource, earth: EarthOptions | None = None) -> FleetAircraft:
    """The adapter of a table-driven aircraft, read once per file on a scratch executive (cached)."""
    key = (str(source.path), hashlib.sha256(source.path.read_bytes()).hexdigest())
    if key not in _FLEET:
        from uav_jsbsim.backends.fleet import _check_static

        _check_static(source)  # refusals the file alone gives, before JSBSim loads it
        import jsbsim

        fdm = create_fdm(str(source.path), 0.005, earth or EarthOptions())
        try:
            with native_output_captured():
                _FLEET[key] = probe_fleet_aircraft(fdm, source)
        except jsbsim.BaseError as exc:  # e.g. a FlightGear property that standalone JSBSim lacks
            said = " ".join(str(exc).split())
            raise AircraftRefused(
                f"aircraft {source.name!r} cannot be flown: JSBSim cannot initialise it ({said})"
            ) from None
    return _FLEET[key]


_FLEET: dict[tuple[str, str], FleetAircraft] = {}


def command_nodes(fdm) -> list:
    """Cached property nodes of the four commands, in command-vector order."""
    pm = fdm.get_property_manager()
    return [pm.get_node(n) for n in _COMMAND_PROPS]


def set_initial_condition(
    fdm, frame: MissionFrame, x: np.ndarray, u: np.ndarray, cmd_nodes: list, wind_ned_m_s=None
) -> None:
    """Initialise one executive at state ``x`` (12,) with command ``u`` (4,) and run ``run_ic``.

    ``wind_ned_m_s``: a horizontal wind (3,) to start in (m/s, NED; its down
    component must be 0), or None to leave the initial-condition wind alone.
    The state's V_T, alpha, beta are then relative to that air.
    """
    lat, lon, h = frame.geodetic_from_ned(x[X : Z + 1])
    vt, a, b = x[VT], x[ALPHA], x[BETA]
    fdm["ic/lat-geod-rad"] = lat
    fdm["ic/long-gc-rad"] = lon
    fdm["ic/h-sl-ft"] = h / FT_M
    # Attitude first, then body velocities: JSBSim keeps the body-axis
    # velocity when it is set last.
    for name, value in zip(("phi", "theta", "psi-true"), x[PHI : PSI + 1], strict=True):
        fdm[f"ic/{name}-rad"] = value
    u_b, v_b, w_b = vt * math.cos(a) * math.cos(b), vt * math.sin(b), vt * math.sin(a) * math.cos(b)
    if wind_ned_m_s is not None:
        # JSBSim's initial-condition wind is horizontal only (ic/vw-north-fps etc. are
        # read-only): set its magnitude and the direction it blows toward. The ic/u,v,w
        # set next are then velocities over ground: the air-relative ones plus the wind.
        wn, we, wd = (float(v) for v in wind_ned_m_s)
        if wd != 0.0:
            raise ValueError("JSBSim's initial condition takes only a horizontal wind")
        fdm["ic/vw-mag-fps"] = math.hypot(wn, we) / FT_M
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn))
        r = dcm_body_to_ned(np.array([x[PHI]]), np.array([x[THETA]]), np.array([x[PSI]]))[0]
        wb = r.T @ np.array([wn, we, wd])
        u_b, v_b, w_b = u_b + wb[0], v_b + wb[1], w_b + wb[2]
    for name, value in zip("uvw", (u_b, v_b, w_b), strict=True):
        fdm[f"ic/{name}-fps"] = value / FT_M
    for name, value in zip("pqr", x[P : R + 1], strict=True):
        fdm[f"ic/{name}-rad_sec"] = value
    for node, value in zip(cmd_nodes, u, strict=True):
        node.set_double_value(float(value))
    if not fdm.run_ic():
        raise RuntimeError("JSBSim run_ic failed")  # pragma: no cover


@dataclass(frozen=True)
class FlightGearStream:
    """Live view in FlightGear: JSBSim's own ``<output type="FLIGHTGEAR">`` on every member.

    Member i sends FlightGear's native-fdm packets (FGNetFDM, version 24, 408 bytes) by UDP to
    ``host:port + i`` at ``rate_hz`` (JSBSim's output directives, "Output" in JSBSim's reference
    manual). Packets to a port nobody listens on are dropped: the flight is the same.
    """

    host: str = "127.0.0.1"
    port: int = 5500
    rate_hz: float = 30.0


def add_flightgear_output(fdm, stream: FlightGearStream, member: int) -> None:
    """Load a FLIGHTGEAR output directive into ``fdm`` (after its aircraft), member ``member``'s port."""
    xml = (
        '<?xml version="1.0"?>\n'
        f'<output name="{stream.host}" type="FLIGHTGEAR" protocol="UDP" port="{stream.port + member}" '
        f'rate="{stream.rate_hz:g}"/>\n'
    )
    with tempfile.TemporaryDirectory(prefix="uav_jsbsim_fg_") as tmp:
        path = Path(tmp) / "flightgear.xml"
        path.write_text(xml)
        with native_output_captured():
            loaded = fdm.set_output_directive(str(path))
    if not loaded:
        raise UserError(f"JSBSim refused the FlightGear output to {stream.host}:{stream.port + member}")


class JSBSimBackend(Backend):
    """One JSBSim executive per member, stepped in lockstep.

    Parameters
    ----------
    n_members : number of aircraft
    dt_s : JSBSim step (s)
    aircraft : the aircraft (a name or path, :func:`~uav_jsbsim.model.aircraft_source.resolve_aircraft`),
        or one per member: then members may fly different table-driven files, each with its own
        FCS adapter, FGTrim, limits and derivatives (:meth:`member_derivatives`); :attr:`params`
        holds one row per member (mass, inertia, geometry, surface limits) where they differ
    earth : earth model and mission-frame origin
    integrator : JSBSim integrator for rates and positions (see :data:`INTEGRATORS`)
    params_overrides : model perturbations by :class:`AircraftParams` name
        (``{"mass_kg": 12.1, "Cm_alpha": -2.5}``), validated by
        :func:`~uav_jsbsim.model.params.validate_overrides`. Coefficients are set
        as JSBSim properties after loading; mass, inertias and geometry are read
        by JSBSim only when it loads a file, so they are written into a copy of
        the aircraft file (in a temporary folder, removed once loaded).
        :attr:`params` holds the perturbed parameters.
    overrides : raw JSBSim properties to set on every member after loading
        (e.g. ``{"aero/coef/Cm_alpha": -2.5}``); prefer ``params_overrides``,
        which the twin honours as well
    air : the mission's air (``[wind]`` table, one seed per member, ground
        altitude), flown with JSBSim's own models (see below); None: still air
    flightgear : stream every member live to FlightGear (:class:`FlightGearStream`); None: no stream
    actuators : the surface actuators (:class:`~uav_jsbsim.model.actuators.ActuatorSection`);
        ``first_order`` flies each surface as an FCS ``<actuator>`` with ``<lag>`` and
        ``<rate_limit>`` in a copy of the aircraft file (the derivatives' evaluator keeps ideal
        surfaces: trim and identification see the surfaces where they are put); None or
        ``ideal``: the shipped file's pass-through surfaces

    The air, through FGWinds' properties: the steady wind as the initial
    condition's wind (``ic/vw-mag-fps``, ``ic/vw-dir-deg``) and, with shear,
    ``atmosphere/wind-north-fps``/``-east-`` from each member's height before
    every step; each gust as ``atmosphere/cosine-gust/*`` (local frame), started
    on the step that ends at or after its ``start_s``; turbulence as
    ``atmosphere/turb-type`` (3 Milspec, 4 Tustin),
    ``atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps`` and ``/severity``,
    with each member's seed in ``atmosphere/randomseed`` (set at every reset,
    so a reset restarts the same turbulence), and its axes on the steady wind
    (``atmosphere/psiw-rad``). Turbulence is switched on after ``run_ic`` and
    starts from zero (JSBSim's filters start at rest). In the shared field
    (``AirConfig.field_seed``, :mod:`uav_jsbsim.model.turbulence_field`) JSBSim's
    generator stays off (``atmosphere/turb-type`` 0) and the field's gust at each
    member's position is written to ``atmosphere/gust-{north,east,down}-fps``
    before every step; its rotational terms cannot reach JSBSim (its
    ``atmosphere/[pqr]-turb-rad_sec`` are read-only). What each member felt is
    read back after every step (:attr:`wind_ned_m_s`, :attr:`turbulence_pqr_rad_s`).
    """

    def __init__(
        self,
        n_members: int = 1,
        dt_s: float = 0.005,
        *,
        aircraft: str | Sequence[str] = "aerosonde",
        earth: EarthOptions | None = None,
        integrator: str = "ab2",
        params_overrides: Mapping[str, float] | None = None,
        overrides: Mapping[str, float] | None = None,
        air: AirConfig | None = None,
        flightgear: FlightGearStream | None = None,
        actuators: ActuatorSection | None = None,
    ) -> None:
        #: the live FlightGear stream, or None (nothing sent)
        self.flightgear = flightgear
        #: the surface actuators flown in the FCS (a rewritten file), or None: ideal (the shipped file)
        self.actuators = None if actuators is None or actuators.ideal else actuators
        member_aircraft = None if isinstance(aircraft, str | Path) else [str(a) for a in aircraft]
        aircraft = str(aircraft) if member_aircraft is None else member_aircraft[0]
        #: where (member 0's) aircraft file is, and its kind (clear error for an unknown one before
        #: JSBSim prints)
        self.source: AircraftSource = resolve_aircraft(aircraft)
        self.n_members = int(n_members)
        self.dt_s = float(dt_s)
        self.aircraft = aircraft
        self.earth = earth or EarthOptions()
        self.integrator = integrator
        nominal = load_params(aircraft)
        if self.source.origin != "jsbsim":  # JSBSim's shipped files are not probed in a child
            check_aircraft_loads(self.source.name, nominal.source)
        #: the adapter of a table-driven aircraft (flown through its FCS), None for a parametric one;
        #: member 0's with per-member aircraft (:attr:`member_fleets` has every member's)
        self.fleet: FleetAircraft | None = None
        if not self.source.parametric:
            self.fleet = fleet_adapter(self.source, self.earth)
            nominal = dataclasses.replace(nominal, limits=self.fleet.limits)
        po = dict(params_overrides or {})
        self.params: AircraftParams = nominal.with_overrides(po, "params_overrides")
        self._member_aircraft(member_aircraft, bool(po or overrides), actuators)
        props = {nominal.coef_property[k]: float(v) for k, v in po.items() if k in nominal.coef}
        props.update(overrides or {})
        self.overrides = props
        self._rewrite_file = any(k in OVERRIDABLE_FIELDS for k in po)
        self.frame = mission_frame(self.earth)
        if air is not None and air.n_members != self.n_members:
            raise ValueError(f"air has seeds for {air.n_members} members, backend has {self.n_members}")
        #: the air, or None in still air (then nothing of the air is touched in the hot path)
        self.air: AirConfig | None = None if air is None or air.is_still else air
        if any(f is not None for f in self.member_fleets) and self.air is not None:
            raise UserError(
                f"aircraft {aircraft!r} is table-driven: wind, gusts and turbulence are not flown on "
                "JSBSim's fleet yet (its trim is JSBSim's FGTrim in still air); remove [wind] or fly a "
                "parametric aircraft"
            )
        self._fleet_trims: dict[tuple[str, float, float], object] = {}
        self._gust_steps = self._schedule_gusts()
        #: the shared turbulence field, fed through atmosphere/gust-*-fps (JSBSim's generator off)
        self._field = shared_turbulence_field(
            self.air, wingspan_m=float(np.max(self.params.b_m)), h_ref_m=self.earth.h_ref_m
        )
        self._field_gust = np.zeros((self.n_members, 3))
        #: the still-air executives of :meth:`derivatives`, one per aircraft file (path -> (fdm, nodes))
        self._eval_fdms: dict[str, tuple] = {}
        self._build()
        self._x = np.zeros((self.n_members, N_STATE))
        #: the air each member felt at the last step: total wind NED (m/s), turbulence rates (rad/s)
        self._air_felt = np.zeros((self.n_members, 6))
        self._wind, self._pqr_turb = self._air_felt[:, :3], self._air_felt[:, 3:]
        # The mission frame for the conversion kernel: the ECEF origin, then R (row-major),
        # NED = R (ECEF - origin).
        self._frame = np.concatenate([np.ravel(self.frame.origin_ecef_m), np.ravel(self.frame.R_ecef2ned)])
        self._steps = 0
        self._air_dirty = False
        self._fcs_dirty = False

    def _build(self) -> None:
        """Create the executives and cache their property nodes (bound methods of the hot path)."""
        self._fdms, self._cmd_nodes, self._plan, self._air_getters = [], [], [], []
        self._shear_nodes, self._gust_nodes, self._field_nodes = [], [], []
        with self._aircraft_dir(self._rewrite_file, self.actuators) as aircraft_dir:
            for i in range(self.n_members):
                fdm = create_fdm(
                    self.member_names[i], self.dt_s, self.earth, self.integrator, self.overrides,
                    aircraft_dir, dt_before_load=self.actuators is not None,
                )  # fmt: skip
                if self.flightgear is not None:
                    add_flightgear_output(fdm, self.flightgear, len(self._fdms))
                pm = fdm.get_property_manager()
                self._cmd_nodes.append(self._command_nodes(fdm, self.member_fleets[i]))
                #: still air: one flat tuple per member (run, 4 command setters, 9 state and 3 ECEF getters)
                setters = (n.set_double_value for n in self._cmd_nodes[i])
                getters = (pm.get_node(n).get_double_value for n in (*_STATE_PROPS, *_ECEF_PROPS))
                self._plan.append((fdm.run, *setters, *getters))
                if self.air is not None:
                    #: in moving air: the 6 getters of the air each member felt, after its 12 state getters
                    self._air_getters.append(tuple(pm.get_node(n).get_double_value for n in _AIR_PROPS))
                    self._shear_nodes.append(
                        [pm.get_node(f"atmosphere/wind-{c}-fps") for c in ("north", "east")]
                    )
                    self._gust_nodes.append(
                        tuple(pm.get_node(f"atmosphere/cosine-gust/{k}").set_double_value for k in _GUST_KEYS)
                    )
                    self._field_nodes.append(
                        tuple(pm.get_node(f"atmosphere/gust-{c}-fps").set_double_value for c in _NED_NAMES)
                    )
                self._fdms.append(fdm)
        self._bind_field_rates()
        #: read on demand only (INDI): the getters of every member's angular accelerations and
        #: surface positions, flat (member-major), as the two reads take them
        measured = [
            _MEASURED_PROPS if fleet is None else (*_MEASURED_PROPS[:3], *fleet.measured_properties)
            for fleet in self.member_fleets
        ]
        getters = [
            fdm.get_property_manager().get_node(n).get_double_value
            for fdm, props in zip(self._fdms, measured, strict=True)
            for n in props
        ]
        self._accel_getters = [g for k, g in enumerate(getters) if k % 6 < 3]
        self._surface_getters = [g for k, g in enumerate(getters) if k % 6 >= 3]

    def _schedule_gusts(self) -> dict[int, object]:
        """Step number j (the step ending at t_j = j dt) at whose start each gust is triggered."""
        if self.air is None:
            return {}
        steps: dict[int, object] = {}
        last_busy = -1
        for i, g in enumerate(self.air.wind.gusts):
            j = max(1, math.ceil(g.start_s / self.dt_s - 1e-9))
            if j <= last_busy:
                raise UserError(
                    f"wind.gusts[{i}] starts at step {j}, while wind.gusts[{i - 1}] still runs on JSBSim's "
                    f"step grid (dt = {self.dt_s:g} s); leave at least one step between gusts"
                )
            steps[j] = g
            # FGWinds evaluates the profile at elapsed 0, dt, ... and stops once elapsed > duration.
            last_busy = j + math.floor((g.end_s - g.start_s) / self.dt_s + 1e-9)
        return steps

    @contextlib.contextmanager
    def _aircraft_dir(self, rewrite: bool, actuators: ActuatorSection | None = None) -> Iterator[Path | None]:
        """None (the root's file), or a temporary aircraft folder with the file rewritten to ``params``
        (``rewrite``) and its surfaces to ``actuators``' (not None)."""
        if not rewrite and actuators is None:
            yield None
            return
        src = Path(self.params.source).parent
        with tempfile.TemporaryDirectory(prefix="uav_jsbsim_aircraft_") as tmp:
            dst = Path(tmp) / self.aircraft
            shutil.copytree(src, dst)  # with any files the aircraft includes
            if rewrite:
                write_aircraft_copy(self.params, dst / f"{self.aircraft}.xml")
            if actuators is not None:
                rewrite_actuators(dst / f"{self.aircraft}.xml", actuators)
            yield Path(tmp)

    # --- initial conditions -------------------------------------------------
    def _member_aircraft(
        self, names: Sequence[str] | None, overridden: bool, actuators: ActuatorSection | None
    ) -> None:
        """Each member's aircraft (``member_aircraft``, else ``aircraft`` for all): names, adapters.

        Different files fly together only when each is table-driven (its own FCS adapter, trim and
        limits; :attr:`params` then holds one row per member) without overrides or actuators.
        """
        n = self.n_members
        names = [self.aircraft] * n if names is None else [str(a) for a in names]
        if len(names) != n:
            raise ValueError(f"member_aircraft names {len(names)} aircraft, backend has {n} members")
        sources = [resolve_aircraft(a) for a in names]
        #: True when the members fly more than one aircraft file
        self.mixed = len({s.path for s in sources}) > 1
        if not self.mixed:
            names = [self.aircraft] * n
        elif (
            any(s.parametric for s in sources)
            or overridden
            or (actuators is not None and not actuators.ideal)
        ):
            raise UserError(
                "member_aircraft: different aircraft fly together only when every one is table-driven "
                "(JSBSim's fleet), without overrides or actuators"
            )
        #: each member's aircraft name, source and adapter (None: parametric)
        self.member_names: list[str] = names
        self.member_sources: list[AircraftSource] = sources if self.mixed else [self.source] * n
        self.member_fleets: list[FleetAircraft | None] = (
            [fleet_adapter(s, self.earth) for s in sources] if self.mixed else [self.fleet] * n
        )
        if self.mixed:
            rows = [
                dataclasses.replace(load_params(a), limits=f.limits)
                for a, f in zip(names, self.member_fleets, strict=True)
            ]
            self.params = member_rows_params(rows)

    def _command_nodes(self, fdm, fleet: FleetAircraft | None) -> list:
        """The four command nodes: JSBSim's properties, or a table-driven aircraft's FCS inputs."""
        return command_nodes(fdm) if fleet is None else fleet.command_nodes(fdm)

    def _set_ic(self, fdm, x: np.ndarray, u: np.ndarray) -> None:
        i = self._fdms.index(fdm)
        set_initial_condition(fdm, self.frame, x, u, self._cmd_nodes[i])
        fleet = self.member_fleets[i]
        if fleet is not None:
            # A table-driven member starts from JSBSim's own trim at x's airspeed, altitude and heading,
            # engines running at their steady state (a run_ic leaves the propeller's speed where it was).
            fleet.start(fdm)
            trim_in_place(fdm, fleet)

    def with_flaps(self, flaps_norm: float) -> JSBSimBackend:
        """This backend with its table-driven aircraft's flaps at ``flaps_norm`` (0 retracted .. 1 out,
        ``aircraft.flaps_norm``; every member's) for every trim and reset from now on; 0 changes nothing."""
        if flaps_norm:
            for name in dict.fromkeys(self.member_names):  # every member's aircraft has flaps
                check_flaps(name, flaps_norm, "flaps_norm")
            self.member_fleets = [
                dataclasses.replace(f, flaps_norm=float(flaps_norm)) for f in self.member_fleets
            ]
            self.fleet = self.member_fleets[0]
            self._fleet_trims.clear()
        return self

    def fleet_trim(self, airspeed_m_s: float, z_down_m: float, altitude_m: float | None = None,
                   temperature_offset_K: float = 0.0, name: str = "", member: int = 0):  # fmt: skip
        """FGTrim of member ``member``'s table-driven aircraft, wings level at ``airspeed_m_s`` and
        ``z_down_m`` (cached per aircraft file).

        Returns a :class:`uav_jsbsim.analysis.trim.Trim`; :class:`TrimError` where FGTrim finds none
        (:func:`uav_jsbsim.analysis.envelope.explain_trim_failure` adds where it does trim).
        """
        from uav_jsbsim.analysis.trim import Trim

        key = (str(self.member_sources[member].path), float(airspeed_m_s), float(z_down_m))
        if key not in self._fleet_trims:
            try:
                ft = self.fgtrim(airspeed_m_s, z_down_m, member=member)
            except TrimError as exc:
                h_m = self.earth.h_ref_m - z_down_m
                raise TrimError(
                    f"trim of aircraft {self.member_names[member]!r} at {airspeed_m_s:g} m/s, {h_m:g} m "
                    f"above MSL failed ({exc})", residual=math.inf,
                ) from None  # fmt: skip
            h_m = float("nan") if altitude_m is None else float(altitude_m)
            self._fleet_trims[key] = Trim(
                airspeed_m_s=float(airspeed_m_s), altitude_m=h_m,
                temperature_offset_K=float(temperature_offset_K), backend=name, **dataclasses.asdict(ft),
            )  # fmt: skip
        return self._fleet_trims[key]

    def fgtrim(self, airspeed_m_s: float, z_down_m: float, gamma_rad: float = 0.0, member: int = 0):
        """FGTrim (:func:`~uav_jsbsim.backends.fleet.trim_in_place`: a
        :class:`~uav_jsbsim.backends.fleet.FleetTrim`) of member ``member``'s table-driven aircraft on
        its still-air executive, from wings level at ``airspeed_m_s``, ``z_down_m`` and the flight
        path ``gamma_rad`` (engines started, flaps set); :class:`TrimError` where it finds none."""
        fdm, cmd = self._evaluator(member)
        x = np.zeros(N_STATE)
        # the flight path: gamma = theta - alpha
        x[Z], x[VT], x[ALPHA], x[THETA] = z_down_m, airspeed_m_s, 0.05, 0.05 + gamma_rad
        set_initial_condition(fdm, self.frame, x, np.array([0.0, 0.0, 0.0, 0.6]), cmd)
        self.member_fleets[member].start(fdm)
        return trim_in_place(fdm, self.member_fleets[member])

    def reset(self, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
        x0 = as_members(x0, N_STATE)
        u0 = as_members(u0, N_CMD)
        if x0.shape[0] != self.n_members:
            raise ValueError(f"x0 has {x0.shape[0]} members, backend has {self.n_members}")
        if (self.air is not None and self._air_dirty) or (self.actuators is not None and self._fcs_dirty):
            # FGWinds keeps its turbulence filters and a running gust across run_ic, and its
            # InitModel is reachable only through a reset that also resets the atmosphere
            # (an <actuator> keeps its lag's memory too): fresh executives make a second reset
            # reproduce the first.
            self._build()
        for i, fdm in enumerate(self._fdms):
            if self.air is None:
                self._set_ic(fdm, x0[i], u0[min(i, len(u0) - 1)])
            else:
                self._reset_in_air(i, x0[i], u0[min(i, len(u0) - 1)])
        if self._field is not None:  # fades in from 0 at t = 0: nothing to write yet
            self._field.reset(x0, field_advection_ned_m_s(self.air, x0, self.earth.h_ref_m))
        jsbsim_states_kernel(self._read_values(), self._frame, self._x, self._air_felt)
        self._steps = 0
        self._air_dirty = False
        self._fcs_dirty = True  # the actuators' memories hold this reset's commands
        return self._x

    def _reset_in_air(self, i: int, x: np.ndarray, u: np.ndarray) -> None:
        air, fdm = self.air, self._fdms[i]
        wind = air.wind
        height = self.earth.h_ref_m - x[Z] - air.ground_altitude_m
        w0 = wind.steady_wind_at(np.array([height]))[0]
        # No turbulence during run_ic: it runs FGWinds with a zero step (Tustin's filter
        # coefficients are then undefined), and JSBSim's turbulence starts at rest anyway.
        fdm["atmosphere/turb-type"] = 0
        fdm["atmosphere/turbulence/milspec/severity"] = 0
        set_initial_condition(fdm, self.frame, x, u, self._cmd_nodes[i], wind_ned_m_s=w0)
        # Turbulence axes along the steady wind (FGWinds keeps psiw while the north wind is 0).
        fdm["atmosphere/psiw-rad"] = wind.mean_heading_rad % (2.0 * math.pi)
        tb = wind.turbulence
        if tb.enabled and not air.shared_field:  # the shared field replaces JSBSim's generator
            fdm["atmosphere/randomseed"] = air.member_seeds[i]
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = tb.w20_m_s / FT_M
            fdm["atmosphere/turbulence/milspec/severity"] = tb.exceedance_index
            fdm["atmosphere/turb-type"] = TURBULENCE_TYPES[tb.model]

    # --- stepping -------------------------------------------------------------
    def _read_values(self) -> np.ndarray:
        """The raw property values of every member (12 each, 18 in moving air), as the step reads them."""
        values: list[float] = []
        for i, plan in enumerate(self._plan):
            values.extend(get() for get in plan[5:])
            if self.air is not None:
                values.extend(get() for get in self._air_getters[i])
        return np.array(values)

    def _air_before_step(self, i: int) -> None:
        """Shear at the member's height and a gust due on this step, written before ``run``."""
        wind = self.air.wind
        if wind.shear is not None:
            height = self.earth.h_ref_m - self._x[i, Z] - self.air.ground_altitude_m
            f = float(wind.shear.factor(height))
            n, e = self._shear_nodes[i]
            sn, se, _ = wind.steady_ned_m_s
            n.set_double_value(sn * f / FT_M)
            e.set_double_value(se * f / FT_M)
        g = self._gust_steps.get(self._steps + 1)
        if g is not None:
            peak = g.peak_ned_m_s
            magnitude_ft_s = math.sqrt(sum(v * v for v in peak)) / FT_M
            values = (g.rise_s, g.hold_s, g.decay_s, magnitude_ft_s, _GUST_FRAME_LOCAL, *peak, 1.0)
            for set_value, value in zip(self._gust_nodes[i], values, strict=True):  # in _GUST_KEYS' order
                set_value(value)

    def _bind_field_rates(self) -> None:
        """Where the aircraft file declares :data:`FIELD_RATE_PROPS`, the shared field's rotational
        gusts are written there, and what each member felt is read back from them (instead of
        JSBSim's own turbulence rates, which stay 0 with its generator off)."""
        #: per member, the setters of the field's p, q, r; empty: the file cannot take them
        self._field_rate_setters: list[tuple] = []
        if self._field is None:
            return
        pms = [fdm.get_property_manager() for fdm in self._fdms]
        if not all(pm.hasNode(name) for pm in pms for name in FIELD_RATE_PROPS):
            return
        for i, pm in enumerate(pms):
            nodes = [pm.get_node(name) for name in FIELD_RATE_PROPS]
            self._field_rate_setters.append(tuple(n.set_double_value for n in nodes))
            self._air_getters[i] = (*self._air_getters[i][:3], *(n.get_double_value for n in nodes))
        #: the field's sample: no mean wind (JSBSim flies it itself), no gusts
        self._field_row = np.zeros(N_FIELD)
        self._field_row[F_H_REF] = self.earth.h_ref_m
        self._field_air = np.zeros((2, self.n_members, 3))

    @property
    def feeds_field_rates(self) -> bool:
        """True when the shared field's rotational gusts reach JSBSim's aerodynamics (see
        :data:`FIELD_RATE_PROPS`); False without a shared field or for a file that cannot take them."""
        return bool(self._field_rate_setters)

    def _feed_field(self) -> None:
        """The shared field's gust at each member's position now (t_k, x_k), written to
        ``atmosphere/gust-{north,east,down}-fps`` and held over the step (as the twin holds its air),
        with its rotational gusts where the file takes them (:meth:`_bind_field_rates`)."""
        t_s = self._steps * self.dt_s
        if self._field_rate_setters:
            air = self._field_air  # the twin's own sample: the gust and the span's p, q, r filters
            self._field.sample(t_s, self._x, self._field_row, _NO_GUSTS, air)
            gust, rates = air[0], air[1]
            for (sp, sq, sr), (p, q, r) in zip(self._field_rate_setters, rates.tolist(), strict=True):
                sp(p)
                sq(q)
                sr(r)
        else:
            gust = self._field.gusts_ned(t_s, self._x, self._field_gust)
        gust /= FT_M  # in place: ft/s
        for (n, e, d), (gn, ge, gd) in zip(self._field_nodes, gust.tolist(), strict=True):
            n(gn)
            e(ge)
            d(gd)

    def step(self, u: np.ndarray) -> np.ndarray:
        ul = np.asarray(u, dtype=float).tolist()
        if self.air is None:
            return self._step_still_air(ul)
        return self._step_in_air(ul)

    def _step_in_air(self, ul: list[list[float]]) -> np.ndarray:
        """:meth:`step` in moving air: as the still-air step, with the air read too.

        The shear and a gust due on this step are written before each member's ``run()`` as
        :meth:`_air_before_step` does (skipped when there is neither); the 12 state values and the
        6 of the air each member felt go into one flat list that one kernel call converts.
        """
        busy = self.air.wind.shear is not None or (self._steps + 1) in self._gust_steps
        if self._field is not None:
            self._feed_field()
        values: list[float] = []
        add = values.extend
        members = zip(self._plan, self._air_getters, ul, strict=True)
        for i, (plan, air, (c0, c1, c2, c3)) in enumerate(members):
            run, s0, s1, s2, s3, vt, alpha, beta, phi, theta, psi, p, q, r, ex, ey, ez = plan
            s0(c0)
            s1(c1)
            s2(c2)
            s3(c3)
            if busy:
                self._air_before_step(i)  # reads this member's height before the step
            run()
            wn, we, wd, pt, qt, rt = air
            add((vt(), alpha(), beta(), phi(), theta(), psi(), p(), q(), r(), ex(), ey(), ez()))
            add((wn(), we(), wd(), pt(), qt(), rt()))
        raw = np.fromiter(values, float, JSBSIM_AIR_VALUES_PER_MEMBER * self.n_members)
        jsbsim_states_kernel(raw, self._frame, self._x, self._air_felt)
        self._steps += 1
        self._air_dirty = True
        return self._x

    def _step_still_air(self, ul: list[list[float]]) -> np.ndarray:
        """:meth:`step` without wind: the hot loop of a large swarm.

        Its Python cost per member is what the closed loop adds to JSBSim's own ``run()``: four
        command writes, ``run()``, twelve reads through bound methods of cached nodes into one flat
        list, which one kernel call converts (:func:`uav_jsbsim._jit_state.jsbsim_states_kernel`).
        """
        values: list[float] = []
        add = values.extend
        for plan, (c0, c1, c2, c3) in zip(self._plan, ul, strict=True):
            run, s0, s1, s2, s3, vt, alpha, beta, phi, theta, psi, p, q, r, ex, ey, ez = plan
            s0(c0)
            s1(c1)
            s2(c2)
            s3(c3)
            run()
            add((vt(), alpha(), beta(), phi(), theta(), psi(), p(), q(), r(), ex(), ey(), ez()))
        raw = np.fromiter(values, float, JSBSIM_VALUES_PER_MEMBER * self.n_members)
        jsbsim_states_kernel(raw, self._frame, self._x, self._air_felt)
        self._steps += 1
        return self._x

    def warm_up(self) -> None:
        """Compile (or load) the step's conversion kernel (still or moving air), on scratch arrays."""
        n = self.n_members
        per_member = JSBSIM_VALUES_PER_MEMBER if self.air is None else JSBSIM_AIR_VALUES_PER_MEMBER
        values, scratch = np.zeros(per_member * n), np.empty((n, N_STATE))
        jsbsim_states_kernel(values, self._frame, scratch, np.empty((n, 6)))
        if self._field is not None:  # the shared field's kernels
            self._field.warm_up(scratch, *((self._field_row, _NO_GUSTS) if self._field_rate_setters else ()))

    @property
    def angular_acceleration_rad_s2(self) -> np.ndarray:
        """(N, 3) JSBSim's ``accelerations/[pqr]dot-rad_sec2`` after the last step (rad/s^2)."""
        return np.array([get() for get in self._accel_getters]).reshape(self.n_members, 3)

    @property
    def surface_positions_rad(self) -> np.ndarray:
        """(N, 3) JSBSim's ``fcs/{aileron,elevator,rudder}-pos-rad`` after the last step (rad)."""
        return np.array([get() for get in self._surface_getters]).reshape(self.n_members, 3)

    def surface_positions_into(self, out: np.ndarray) -> np.ndarray:
        """:attr:`surface_positions_rad` into ``out`` (N, 3) float64 C order: one list of the getters'
        values assigned in place (the INDI kinds' read of every tick)."""
        out.reshape(-1)[:] = [get() for get in self._surface_getters]
        return out

    @property
    def wind_ned_m_s(self) -> np.ndarray:
        """(N, 3) total wind JSBSim applied at the last step (``atmosphere/total-wind-*``), m/s."""
        return self._wind.copy()

    @property
    def specific_force_body_m_s2(self) -> np.ndarray:
        """(N, 3) specific force at the CG (body axes, m/s^2) of the last step: JSBSim's total
        non-gravitational force (``forces/fb[xyz]-total-lbs``: aero, propulsion, ground) over the mass
        (``inertia/mass-slugs``). Read on demand (nodes looked up at the first call), off the step's path."""
        getters = getattr(self, "_force_getters", None)
        if getters is None or len(getters) != len(self._fdms):
            props = (*(f"forces/fb{c}-total-lbs" for c in "xyz"), "inertia/mass-slugs")
            getters = self._force_getters = [
                tuple(fdm.get_property_manager().get_node(n).get_double_value for n in props)
                for fdm in self._fdms
            ]
        out = np.empty((self.n_members, 3))
        for i, (fx, fy, fz, mass) in enumerate(getters):
            m = mass()
            out[i] = fx() / m * FT_M, fy() / m * FT_M, fz() / m * FT_M  # lbf / slug = ft/s^2
        return out

    @property
    def turbulence_pqr_rad_s(self) -> np.ndarray:
        """(N, 3) turbulence rates JSBSim applied at the last step (``atmosphere/[pqr]-turb-rad_sec``)."""
        return self._pqr_turb.copy()

    # --- model evaluation -------------------------------------------------------
    def _evaluator(self, member: int = 0):
        """A separate still-air executive of member ``member``'s aircraft for :meth:`derivatives` (the
        members keep their air), one per aircraft file."""
        key = str(self.member_sources[member].path)
        if key not in self._eval_fdms:
            with self._aircraft_dir(self._rewrite_file) as aircraft_dir:  # the same (perturbed) aircraft
                fdm = create_fdm(
                    self.member_names[member], self.dt_s, self.earth, self.integrator, self.overrides,
                    aircraft_dir,
                )  # fmt: skip
            self._eval_fdms[key] = (fdm, self._command_nodes(fdm, self.member_fleets[member]))
        return self._eval_fdms[key]

    def member_derivatives(self, member: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`derivatives` on member ``member``'s own aircraft (every row is that aircraft)."""
        return self._derivatives_on(self._evaluator(member), x, u)

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """JSBSim's own state derivative, evaluated with ``run_ic`` at each ``(x, u)``, in still air.

        V_T, alpha and beta rates come from JSBSim's body accelerations
        (``accelerations/[uvw]dot``), angular accelerations from
        ``accelerations/[pqr]dot``, Euler rates from ``velocities/*dot``.
        Evaluated on an executive of its own: the members' states are untouched. Every row is
        member 0's aircraft; where members fly different files, :meth:`member_derivatives` evaluates
        another member's.
        """
        return self._derivatives_on(self._evaluator(0), x, u)

    def _derivatives_on(self, evaluator: tuple, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        x = as_members(x, N_STATE)
        u = as_members(u, N_CMD)
        out = np.empty_like(x)
        fdm, cmd = evaluator
        for k in range(x.shape[0]):
            set_initial_condition(fdm, self.frame, x[k], u[k], cmd)
            uu, vv, ww = fdm["velocities/u-fps"], fdm["velocities/v-fps"], fdm["velocities/w-fps"]
            ud, vd, wd = (fdm[f"accelerations/{c}dot-ft_sec2"] for c in "uvw")
            vt = math.sqrt(uu * uu + vv * vv + ww * ww)
            vtd = (uu * ud + vv * vd + ww * wd) / vt
            out[k, VT] = vtd * FT_M
            out[k, ALPHA] = (uu * wd - ww * ud) / (uu * uu + ww * ww)
            out[k, BETA] = (vt * vd - vv * vtd) / (vt * math.sqrt(uu * uu + ww * ww))
            out[k, PHI : PSI + 1] = [fdm[f"velocities/{c}dot-rad_sec"] for c in ("phi", "theta", "psi")]
            out[k, P : R + 1] = [fdm[f"accelerations/{c}dot-rad_sec2"] for c in "pqr"]
            out[k, X : Z + 1] = [fdm[f"velocities/v-{c}-fps"] * FT_M for c in _NED_NAMES]
        return out

    def read_property(self, member: int, name: str) -> float:
        """Read any JSBSim property of one member (slow string look-up; not for loops)."""
        return float(self._fdms[member][name])

    def close(self) -> None:
        held = (self._fdms, self._plan, self._cmd_nodes, self._air_getters, self._shear_nodes)
        for cached in (*held, self._gust_nodes, self._accel_getters, self._surface_getters, self._eval_fdms):
            cached.clear()
