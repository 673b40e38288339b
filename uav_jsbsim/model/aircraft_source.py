"""Where an aircraft comes from, and which kind it is: the project's parametric form or JSBSim's tables.

``aircraft.name`` is resolved in this order (the first that holds it wins):

1. a path to an XML file, laid out as JSBSim expects (``<folder>/<name>/<name>.xml``);
2. the project's aircraft (``aircraft/<name>/<name>.xml`` under the root that
   :func:`uav_jsbsim.paths.jsbsim_root` finds, ``$UAV_JSBSIM_ROOT`` first);
3. JSBSim's shipped fleet (``aircraft/<name>/<name>.xml`` under ``jsbsim.get_default_root_dir()``).

The kind is read from the file: an aircraft whose ``<aerodynamics>`` declares the coefficients of
the project's model (``<property value="...">aero/coef/CL0</property>`` ...) is *parametric* (the
twin, the DI's onboard model and the cross-check read it); any other is *table-driven*: JSBSim's
own functions and tables, flown through its flight control system (the adapter
:mod:`uav_jsbsim.backends.fleet`). Plain XML work here, no JSBSim executive.
"""

from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Literal

from uav_jsbsim.errors import UserError
from uav_jsbsim.paths import jsbsim_root

__all__ = [
    "AircraftRefused",
    "AircraftSource",
    "check_flaps",
    "engine_types",
    "fleet_names",
    "fleet_root",
    "is_parametric",
    "resolve_aircraft",
    "static_refusal",
]

AircraftKind = Literal["parametric", "table"]
#: the prefix of the coefficients the project's parametric files declare in <aerodynamics>
_COEF_PREFIX = "aero/coef/"
#: engine types the harness can hold an airspeed with (throttle to thrust); rockets cannot
THROTTLEABLE_ENGINES = ("piston_engine", "turbine_engine", "turboprop_engine", "electric_engine")


class AircraftRefused(UserError):
    """An aircraft the harness cannot fly, with the one-line reason."""


@dataclass(frozen=True)
class AircraftSource:
    """An aircraft file and the folders JSBSim loads it with.

    Attributes
    ----------
    name : the model name (the file's stem)
    path : the XML file
    root : the JSBSim root the executive is created on
    aircraft_dir, engine_dir, systems_dir : the folders ``load_model_with_paths`` takes
    origin : ``"project"``, ``"jsbsim"`` (the shipped fleet) or ``"file"`` (a path)
    kind : ``"parametric"`` or ``"table"``
    """

    name: str
    path: Path
    root: Path
    aircraft_dir: Path
    engine_dir: Path
    systems_dir: Path
    origin: str
    kind: AircraftKind

    @property
    def parametric(self) -> bool:
        return self.kind == "parametric"


def fleet_root() -> Path:
    """JSBSim's own root (the pip package's data: ``aircraft/``, ``engine/``, ``systems/``)."""
    import jsbsim

    return Path(jsbsim.get_default_root_dir()).resolve()


def _names_under(root: Path) -> list[str]:
    base = root / "aircraft"
    if not base.is_dir():
        return []
    return sorted(p.name for p in base.iterdir() if (p / f"{p.name}.xml").is_file())


def fleet_names() -> list[str]:
    """Names of the aircraft in JSBSim's shipped fleet."""
    return _names_under(fleet_root())


def _kind(path: Path) -> AircraftKind:
    """The file's kind; a file that is not a readable ``<fdm_config>`` counts as parametric, so that
    :func:`uav_jsbsim.model.params.load_params` refuses it with its own message (the markup, the
    root element)."""
    root = _parse(path)
    if root is None or root.tag != "fdm_config":
        return "parametric"
    return "parametric" if is_parametric(root) else "table"


def is_parametric(root: ET.Element) -> bool:
    """Whether an ``<fdm_config>`` declares the project's model coefficients (``aero/coef/*`` values)."""
    aero = root.find("aerodynamics")
    if aero is None:
        return False
    return any(
        p.get("value") is not None and (p.text or "").strip().startswith(_COEF_PREFIX)
        for p in aero.findall("property")
    )


def _source(path: Path, root: Path, origin: str) -> AircraftSource:
    path = path.resolve()
    engine = root / "engine"
    if not engine.is_dir():  # a user's own root without engines: JSBSim's shipped engines
        engine = fleet_root() / "engine"
    systems = root / "systems"
    return AircraftSource(
        name=path.stem, path=path, root=root, aircraft_dir=path.parent.parent, engine_dir=engine,
        systems_dir=systems if systems.is_dir() else path.parent / "Systems", origin=origin, kind=_kind(path),
    )  # fmt: skip


@cache
def _resolve_cached(name: str, project_root: Path) -> AircraftSource:
    if name.endswith(".xml") or "/" in name:
        path = Path(name).expanduser()
        if not path.is_file():
            raise AircraftRefused(f"aircraft file {path} does not exist; check the path")
        return _source(path, path.parent.parent.parent, "file")
    own = project_root / "aircraft" / name / f"{name}.xml"
    if own.is_file():
        return _source(own, project_root, "project")
    fleet = fleet_root()
    shipped = fleet / "aircraft" / name / f"{name}.xml"
    if shipped.is_file():
        return _source(shipped, fleet, "jsbsim")
    own_names = _names_under(project_root)
    known = sorted(set(own_names) | set(fleet_names()))
    lower = {k.lower(): k for k in known}
    close = [lower[name.lower()]] if name.lower() in lower else difflib.get_close_matches(name, known, 4, 0.6)
    hint = f" Did you mean {', '.join(close)}?" if close else ""
    raise AircraftRefused(
        f"unknown aircraft '{name}': no file {own}. Known aircraft: {', '.join(own_names) or 'none'}; "
        f"JSBSim's fleet has {len(known) - len(own_names)} more (`uav-jsbsim aircraft list`).{hint} "
        "Check the aircraft name, or give a path to <folder>/<name>/<name>.xml."
    )


def resolve_aircraft(name: str | Path) -> AircraftSource:
    """The aircraft ``name`` stands for (see the module's order); :class:`AircraftRefused` if none."""
    name = str(name).strip()
    if not name:
        raise AircraftRefused("aircraft.name is empty; name an aircraft (e.g. 'aerosonde', 'c172p')")
    return _resolve_cached(name, jsbsim_root())


def _file_in(folders: list[Path], stem: str) -> Path | None:
    return next((d / f"{stem}.xml" for d in folders if (d / f"{stem}.xml").is_file()), None)


def _parse(path: Path) -> ET.Element | None:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, ValueError, OSError):
        return None


def engine_types(source: AircraftSource) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(engine types, thruster types) of the file's ``<propulsion>``, read from their files ("unknown"
    where a file is missing or unreadable)."""
    root = _parse(source.path)
    folders = [source.engine_dir, source.path.parent / "Engines", source.path.parent / "engine"]
    engines, thrusters = [], []
    for eng in root.iter("engine") if root is not None else ():
        f = _file_in(folders, eng.get("file", ""))
        e = _parse(f) if f else None
        engines.append(e.tag if e is not None else "unknown")
        th = eng.find("thruster")
        tf = _file_in(folders, th.get("file", "")) if th is not None else None
        t = _parse(tf) if tf else None
        thrusters.append(t.tag if t is not None else "unknown")
    return tuple(engines), tuple(thrusters)


def static_refusal(source: AircraftSource) -> str | None:
    """Why the harness cannot fly a table-driven aircraft, from its files alone (no JSBSim), or None.

    Refused: no flight control system, a rotor thruster, no engine, only engines without a throttle
    (rockets). The rest needs the loaded model: an input that moves no surface, a FlightGear
    property the FCS reads (which of the files' absolute ``/...`` paths standalone JSBSim lacks is
    known only once it has tied its own), a trim.
    """
    root = _parse(source.path)
    if root is None:
        return None  # the loader's own message says what is wrong with the markup
    if root.find("flight_control") is None and root.find("system") is None:
        return "it has no flight control system (<flight_control>), so no control inputs"
    engines, thrusters = engine_types(source)
    if "rotor" in thrusters:
        return "it is a rotorcraft (its thruster is a rotor), not a fixed-wing airplane"
    if not engines:
        return "it has no engine (a glider, balloon or ballistic body), so no throttle"
    if not any(e in THROTTLEABLE_ENGINES for e in engines):
        return f"its engines ({', '.join(sorted(set(engines)))}) give no throttle to hold an airspeed"
    return None


#: the pilot input of the flaps (JSBSim reference manual, "Flight Control System")
FLAP_INPUT = "fcs/flap-cmd-norm"


def has_flaps(source: AircraftSource) -> bool:
    """Whether a component of the file's flight control system reads :data:`FLAP_INPUT`."""
    root = _parse(source.path)
    if root is None or is_parametric(root):
        return False  # the project's parametric aircraft have no flaps
    blocks = [*root.findall("flight_control"), *root.findall("system")]
    folders = [source.path.parent / "Systems", source.path.parent, source.systems_dir]
    for sysel in root.findall("system"):  # a <system file="..."/> JSBSim reads from its folders
        stem = (sysel.get("file") or "").strip().removesuffix(".xml")
        f = _file_in(folders, stem) if stem else None
        sub = _parse(f) if f else None
        if sub is not None:
            blocks.append(sub)
    return any((el.text or "").strip() == FLAP_INPUT for block in blocks for el in block.iter("input"))


def check_flaps(name: str, flaps_norm: float, field: str) -> None:
    """Refuse a flap setting that cannot be honoured: outside [0, 1] (or NaN), or flaps on an aircraft
    whose FCS has no flap input (one line naming ``field``; ValueError, as the mission's checks)."""
    if not 0.0 <= flaps_norm <= 1.0:
        raise ValueError(
            f"{field} must be within [0, 1] (0 retracted, 1 fully out), got {flaps_norm}; "
            "set it to a fraction of the flaps' travel"
        )
    if flaps_norm == 0.0:
        return
    source = resolve_aircraft(name)
    if not has_flaps(source):
        raise ValueError(
            f"{field} = {flaps_norm:g}: aircraft {source.name!r} has no flaps (no component of its flight "
            f"control system reads {FLAP_INPUT}); remove {field} or fly an aircraft with flaps (e.g. c172p)"
        )
