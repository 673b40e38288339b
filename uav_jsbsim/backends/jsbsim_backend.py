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
import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from uav_jsbsim.backends.base import Backend
from uav_jsbsim.errors import UserError
from uav_jsbsim.geodesy import WGS84_A_M, WGS84_B_M, Ellipsoid, MissionFrame
from uav_jsbsim.model.atmosphere import check_temperature_offset
from uav_jsbsim.model.params import (
    OVERRIDABLE_FIELDS,
    AircraftFileError,
    AircraftParams,
    load_params,
    write_aircraft_copy,
)
from uav_jsbsim.model.twin import flat_planet
from uav_jsbsim.paths import ROOT_ENV, aircraft_file, jsbsim_root, planet_file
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
    Q,
    R,
    X,
    Y,
    Z,
    as_members,
)  # fmt: skip

FT_M = 0.3048
KELVIN_TO_RANKINE = 1.8

EarthModel = Literal["flat", "wgs84"]

#: JSBSim integrator codes (simulation/integrator/...): 1 rectangular Euler,
#: 2 trapezoidal, 3/4/5 Adams-Bashforth 2/3/4.
INTEGRATORS = {"euler": 1, "trapezoidal": 2, "ab2": 3, "ab3": 4, "ab4": 5}

_COMMAND_PROPS = ("fcs/aileron-cmd-rad", "fcs/elevator-cmd-rad", "fcs/rudder-cmd-rad", "fcs/throttle-cmd")
# (property, scale to SI, state column); position comes from ECEF separately.
_STATE_PROPS = (
    ("velocities/vt-fps", FT_M, VT),
    ("aero/alpha-rad", 1.0, ALPHA),
    ("aero/beta-rad", 1.0, BETA),
    ("attitude/phi-rad", 1.0, PHI),
    ("attitude/theta-rad", 1.0, THETA),
    ("attitude/psi-rad", 1.0, PSI),
    ("velocities/p-rad_sec", 1.0, P),
    ("velocities/q-rad_sec", 1.0, Q),
    ("velocities/r-rad_sec", 1.0, R),
)
_ECEF_PROPS = ("position/ecef-x-ft", "position/ecef-y-ft", "position/ecef-z-ft")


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
    root = jsbsim_root()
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
):
    """One configured ``FGFDMExec``: planet, aircraft, step, integrators, atmosphere, overrides.

    ``aircraft_dir``: load ``<aircraft_dir>/<aircraft>/<aircraft>.xml`` instead of
    the JSBSim root's (a rewritten copy, see :class:`JSBSimBackend`). Nothing
    JSBSim prints reaches stdout/stderr; a load failure is a :class:`UserError`
    quoting JSBSim's last message.
    """
    quiet_jsbsim()
    import jsbsim

    if integrator not in INTEGRATORS:
        raise UserError(f"unknown JSBSim integrator '{integrator}'; use one of {sorted(INTEGRATORS)}")
    check_temperature_offset(earth.temperature_offset_K, "temperature_offset_K")
    root = jsbsim_root()
    with native_output_captured() as out:
        try:
            fdm = jsbsim.FGFDMExec(str(root), None)
            fdm.set_debug_level(0)
            if earth.model == "flat" and not fdm.load_planet(str(planet_file("flat_earth")), False):
                raise RuntimeError("JSBSim could not load the flat-earth planet file")  # pragma: no cover
            if aircraft_dir is None:
                loaded = fdm.load_model(aircraft)
            else:
                loaded = fdm.load_model_with_paths(
                    aircraft, str(aircraft_dir), str(root / "engine"), str(root / "systems"), True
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


def command_nodes(fdm) -> list:
    """Cached property nodes of the four commands, in command-vector order."""
    pm = fdm.get_property_manager()
    return [pm.get_node(n) for n in _COMMAND_PROPS]


def set_initial_condition(fdm, frame: MissionFrame, x: np.ndarray, u: np.ndarray, cmd_nodes: list) -> None:
    """Initialise one executive at state ``x`` (12,) with command ``u`` (4,) and run ``run_ic``."""
    lat, lon, h = frame.geodetic_from_ned(x[X : Z + 1])
    vt, a, b = x[VT], x[ALPHA], x[BETA]
    fdm["ic/lat-geod-rad"] = lat
    fdm["ic/long-gc-rad"] = lon
    fdm["ic/h-sl-ft"] = h / FT_M
    # Attitude first, then body velocities: JSBSim keeps the body-axis
    # velocity when it is set last.
    fdm["ic/phi-rad"] = x[PHI]
    fdm["ic/theta-rad"] = x[THETA]
    fdm["ic/psi-true-rad"] = x[PSI]
    fdm["ic/u-fps"] = vt * math.cos(a) * math.cos(b) / FT_M
    fdm["ic/v-fps"] = vt * math.sin(b) / FT_M
    fdm["ic/w-fps"] = vt * math.sin(a) * math.cos(b) / FT_M
    fdm["ic/p-rad_sec"] = x[P]
    fdm["ic/q-rad_sec"] = x[Q]
    fdm["ic/r-rad_sec"] = x[R]
    for node, value in zip(cmd_nodes, u, strict=True):
        node.set_double_value(float(value))
    if not fdm.run_ic():
        raise RuntimeError("JSBSim run_ic failed")  # pragma: no cover


class JSBSimBackend(Backend):
    """One JSBSim executive per member, stepped in lockstep.

    Parameters
    ----------
    n_members : number of aircraft
    dt_s : JSBSim step (s)
    aircraft : aircraft name under ``aircraft/``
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
    """

    def __init__(
        self,
        n_members: int = 1,
        dt_s: float = 0.005,
        *,
        aircraft: str = "aerosonde",
        earth: EarthOptions | None = None,
        integrator: str = "ab2",
        params_overrides: Mapping[str, float] | None = None,
        overrides: Mapping[str, float] | None = None,
    ) -> None:
        aircraft_file(aircraft)  # clear error for an unknown aircraft before JSBSim prints anything
        self.n_members = int(n_members)
        self.dt_s = float(dt_s)
        self.aircraft = aircraft
        self.earth = earth or EarthOptions()
        nominal = load_params(aircraft)
        check_aircraft_loads(aircraft, nominal.source)
        po = dict(params_overrides or {})
        self.params: AircraftParams = nominal.with_overrides(po, "params_overrides")
        props = {nominal.coef_property[k]: float(v) for k, v in po.items() if k in nominal.coef}
        props.update(overrides or {})
        self.frame = mission_frame(self.earth)
        self._fdms = []
        self._cmd_nodes = []
        self._state_nodes = []
        self._ecef_nodes = []
        with self._aircraft_dir(any(k in OVERRIDABLE_FIELDS for k in po)) as aircraft_dir:
            for _ in range(self.n_members):
                fdm = create_fdm(aircraft, self.dt_s, self.earth, integrator, props, aircraft_dir)
                pm = fdm.get_property_manager()
                self._cmd_nodes.append(command_nodes(fdm))
                self._state_nodes.append([(pm.get_node(n), s, c) for n, s, c in _STATE_PROPS])
                self._ecef_nodes.append([pm.get_node(n) for n in _ECEF_PROPS])
                self._fdms.append(fdm)
        self._x = np.zeros((self.n_members, N_STATE))
        self._o0, self._o1, self._o2 = (float(v) for v in self.frame.origin_ecef_m)
        self._r_ecef2ned = tuple(float(v) for v in self.frame.R_ecef2ned.ravel())
        self._steps = 0

    @contextlib.contextmanager
    def _aircraft_dir(self, rewrite: bool) -> Iterator[Path | None]:
        """None (the root's file), or a temporary aircraft folder with the file rewritten to ``params``."""
        if not rewrite:
            yield None
            return
        src = Path(self.params.source).parent
        with tempfile.TemporaryDirectory(prefix="uav_jsbsim_aircraft_") as tmp:
            dst = Path(tmp) / self.aircraft
            shutil.copytree(src, dst)  # with any files the aircraft includes
            write_aircraft_copy(self.params, dst / f"{self.aircraft}.xml")
            yield Path(tmp)

    # --- initial conditions -------------------------------------------------
    def _set_ic(self, fdm, x: np.ndarray, u: np.ndarray) -> None:
        set_initial_condition(fdm, self.frame, x, u, self._cmd_nodes[self._fdms.index(fdm)])

    def reset(self, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
        x0 = as_members(x0, N_STATE)
        u0 = as_members(u0, N_CMD)
        if x0.shape[0] != self.n_members:
            raise ValueError(f"x0 has {x0.shape[0]} members, backend has {self.n_members}")
        for i, fdm in enumerate(self._fdms):
            self._set_ic(fdm, x0[i], u0[min(i, len(u0) - 1)])
            self._read(i)
        self._steps = 0
        return self._x

    # --- stepping -------------------------------------------------------------
    def _read(self, i: int) -> None:
        # Hot path: cached nodes and scalar arithmetic only (no array temporaries).
        row = self._x[i]
        for node, scale, col in self._state_nodes[i]:
            row[col] = node.get_double_value() * scale
        e = self._ecef_nodes[i]
        dx = e[0].get_double_value() * FT_M - self._o0
        dy = e[1].get_double_value() * FT_M - self._o1
        dz = e[2].get_double_value() * FT_M - self._o2
        r = self._r_ecef2ned
        row[X] = r[0] * dx + r[1] * dy + r[2] * dz
        row[Y] = r[3] * dx + r[4] * dy + r[5] * dz
        row[Z] = r[6] * dx + r[7] * dy + r[8] * dz
        if row[PSI] > math.pi:  # JSBSim reports psi in [0, 2 pi)
            row[PSI] -= 2.0 * math.pi

    def step(self, u: np.ndarray) -> np.ndarray:
        for i, fdm in enumerate(self._fdms):
            ui = u[i]
            nodes = self._cmd_nodes[i]
            nodes[0].set_double_value(ui[0])
            nodes[1].set_double_value(ui[1])
            nodes[2].set_double_value(ui[2])
            nodes[3].set_double_value(ui[3])
            fdm.run()
            self._read(i)
        self._steps += 1
        return self._x

    # --- model evaluation -------------------------------------------------------
    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """JSBSim's own state derivative, evaluated with ``run_ic`` at each ``(x, u)``.

        V_T, alpha and beta rates come from JSBSim's body accelerations
        (``accelerations/[uvw]dot``), angular accelerations from
        ``accelerations/[pqr]dot``, Euler rates from ``velocities/*dot``.
        """
        x = as_members(x, N_STATE)
        u = as_members(u, N_CMD)
        out = np.empty_like(x)
        fdm = self._fdms[0]
        for k in range(x.shape[0]):
            self._set_ic(fdm, x[k], u[k])
            uu, vv, ww = fdm["velocities/u-fps"], fdm["velocities/v-fps"], fdm["velocities/w-fps"]
            ud, vd, wd = (fdm[f"accelerations/{c}dot-ft_sec2"] for c in "uvw")
            vt = math.sqrt(uu * uu + vv * vv + ww * ww)
            vtd = (uu * ud + vv * vd + ww * wd) / vt
            out[k, VT] = vtd * FT_M
            out[k, ALPHA] = (uu * wd - ww * ud) / (uu * uu + ww * ww)
            out[k, BETA] = (vt * vd - vv * vtd) / (vt * math.sqrt(uu * uu + ww * ww))
            out[k, PHI] = fdm["velocities/phidot-rad_sec"]
            out[k, THETA] = fdm["velocities/thetadot-rad_sec"]
            out[k, PSI] = fdm["velocities/psidot-rad_sec"]
            out[k, P] = fdm["accelerations/pdot-rad_sec2"]
            out[k, Q] = fdm["accelerations/qdot-rad_sec2"]
            out[k, R] = fdm["accelerations/rdot-rad_sec2"]
            out[k, X] = fdm["velocities/v-north-fps"] * FT_M
            out[k, Y] = fdm["velocities/v-east-fps"] * FT_M
            out[k, Z] = fdm["velocities/v-down-fps"] * FT_M
        return out

    def read_property(self, member: int, name: str) -> float:
        """Read any JSBSim property of one member (slow string look-up; not for loops)."""
        return float(self._fdms[member][name])

    @property
    def time_s(self) -> float:
        return self._steps * self.dt_s

    def close(self) -> None:
        self._fdms.clear()
        self._cmd_nodes.clear()
        self._state_nodes.clear()
        self._ecef_nodes.clear()
