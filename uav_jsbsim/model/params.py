"""Aircraft parameters parsed from the JSBSim aircraft XML (the single source of truth).

The twin never carries its own copy of a coefficient: :func:`load_params` reads
the same file that JSBSim loads. Coefficients are the ``<property value="...">``
declarations of the ``<aerodynamics>`` block (``aero/coef/*``,
``propulsion/prop/*``, ``propulsion/motor/*``); geometry and mass come from
``<metrics>`` and ``<mass_balance>``; control limits from the ``<clipto>`` of
the flight-control channel that drives each ``fcs/*-pos*`` property.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from uav_jsbsim.errors import UserError
from uav_jsbsim.paths import aircraft_file

# Exact SI factors. JSBSim's own conversions of these units are exact to ~1e-9.
_LENGTH_TO_M = {"M": 1.0, "FT": 0.3048, "IN": 0.0254}
_AREA_TO_M2 = {"M2": 1.0, "FT2": 0.3048**2}
_MASS_TO_KG = {"KG": 1.0, "LBS": 0.45359237, "SLUG": 14.593902937206364}
_INERTIA_TO_KG_M2 = {"KG*M2": 1.0, "SLUG*FT2": 1.3558179483314004}

#: Names of the command channels, in the order of a command vector.
CONTROL_NAMES = ("aileron", "elevator", "rudder", "throttle")
_POS_PROPERTY = {
    "aileron": "fcs/aileron-pos-rad",
    "elevator": "fcs/elevator-pos-rad",
    "rudder": "fcs/rudder-pos-rad",
    "throttle": "fcs/throttle-pos",
}


@dataclass(frozen=True)
class AircraftParams:
    """Mass, geometry, aerodynamic and propulsion parameters, SI units.

    Coefficients keep the names of the aircraft file (``CL_alpha``, ``Cm_de``,
    ...; rate derivatives per radian with b/(2Va) or c/(2Va) normalisation).
    Any field may be replaced by an array of shape ``(N,)`` (one value per
    member) for vectorised robustness studies, see :meth:`replace`.
    """

    name: str
    mass_kg: float
    Jx_kg_m2: float
    Jy_kg_m2: float
    Jz_kg_m2: float
    Jxz_kg_m2: float
    S_m2: float
    b_m: float
    c_m: float
    coef: dict[str, float] = field(repr=False)
    #: (min, max) of each control: rad for surfaces, 0..1 for throttle.
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: coefficient name -> JSBSim property it is declared as (e.g. aero/coef/CL0)
    coef_property: dict[str, str] = field(default_factory=dict, repr=False)
    source: str = ""

    def __post_init__(self) -> None:
        # Coefficients also read as plain attributes (params.CL_alpha): set once
        # here so the twin's hot path pays a normal attribute look-up.
        fields = {f.name for f in dataclasses.fields(self)}
        for k, v in self.coef.items():
            if k in fields:
                raise UserError(f"{self.source}: coefficient name '{k}' clashes with a parameter field")
            object.__setattr__(self, k, v)

    @property
    def AR(self) -> float:
        """Aspect ratio b^2/S."""
        return self.b_m**2 / self.S_m2

    def replace(self, **changes: float) -> AircraftParams:
        """Copy with some fields or coefficients changed (e.g. ``Cm_alpha=-2.5``)."""
        fields = {f.name for f in dataclasses.fields(self)}
        direct = {k: v for k, v in changes.items() if k in fields}
        coefs = {k: v for k, v in changes.items() if k not in fields}
        unknown = [k for k in coefs if k not in self.coef]
        if unknown:
            raise UserError(
                f"unknown aircraft parameter(s) {unknown}; known coefficients: {sorted(self.coef)}"
            )
        new_coef = dict(self.coef)
        new_coef.update(coefs)
        return dataclasses.replace(self, coef=new_coef, **direct)

    def jsbsim_overrides(self, **coefs: float) -> dict[str, float]:
        """JSBSim property assignments that set the given coefficients (validated names)."""
        self.replace(**coefs)
        return {self.coef_property[k]: float(v) for k, v in coefs.items()}

    def limit_arrays(self) -> tuple[list[float], list[float]]:
        """Lower and upper command limits in :data:`CONTROL_NAMES` order."""
        lo = [self.limits[n][0] for n in CONTROL_NAMES]
        hi = [self.limits[n][1] for n in CONTROL_NAMES]
        return lo, hi


def _number(el: ET.Element | None, what: str, table: dict[str, float], path: Path) -> float:
    if el is None or el.text is None:
        raise UserError(f"{path}: missing <{what}>; the aircraft file must define it")
    unit = el.get("unit", next(iter(table)))
    if unit not in table:
        raise UserError(f"{path}: <{what}> has unit '{unit}'; use one of {sorted(table)}")
    return float(el.text) * table[unit]


def load_params(aircraft: str | Path = "aerosonde") -> AircraftParams:
    """Parse an aircraft XML into :class:`AircraftParams`.

    Parameters
    ----------
    aircraft
        An aircraft name (resolved to ``aircraft/<name>/<name>.xml`` under the
        JSBSim root) or a path to an XML file.
    """
    path = Path(aircraft) if str(aircraft).endswith(".xml") else aircraft_file(str(aircraft))
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"{path}: not valid XML ({exc})") from exc
    metrics = root.find("metrics")
    mb = root.find("mass_balance")
    aero = root.find("aerodynamics")
    if metrics is None or mb is None or aero is None:
        raise UserError(f"{path}: needs <metrics>, <mass_balance> and <aerodynamics> blocks")
    # negated_crossproduct_inertia="false" means ixz has the textbook sign; JSBSim's
    # default (true) stores -Jxz. We convert to the textbook (Beard & McLain) Jxz.
    negated = mb.get("negated_crossproduct_inertia", "true").lower() == "true"
    ixz = _number(mb.find("ixz"), "ixz", _INERTIA_TO_KG_M2, path) if mb.find("ixz") is not None else 0.0
    coef: dict[str, float] = {}
    coef_property: dict[str, str] = {}
    for prop in aero.findall("property"):
        if prop.get("value") is None or prop.text is None:
            continue
        full = prop.text.strip()
        name = full.rsplit("/", 1)[-1]
        coef[name] = float(prop.get("value"))
        coef_property[name] = full
    limits: dict[str, tuple[float, float]] = {}
    for block in [*root.findall("flight_control"), *root.findall("system")]:
        for comp in block.iter():
            target = comp.get("name")
            for ctl, prop in _POS_PROPERTY.items():
                if target == prop:
                    clip = comp.find("clipto")
                    if clip is not None:
                        limits[ctl] = (float(clip.findtext("min")), float(clip.findtext("max")))
    for ctl in CONTROL_NAMES:
        limits.setdefault(ctl, (-math.inf, math.inf) if ctl != "throttle" else (0.0, 1.0))
    return AircraftParams(
        name=root.get("name", path.stem),
        mass_kg=_number(mb.find("emptywt"), "emptywt", _MASS_TO_KG, path),
        Jx_kg_m2=_number(mb.find("ixx"), "ixx", _INERTIA_TO_KG_M2, path),
        Jy_kg_m2=_number(mb.find("iyy"), "iyy", _INERTIA_TO_KG_M2, path),
        Jz_kg_m2=_number(mb.find("izz"), "izz", _INERTIA_TO_KG_M2, path),
        Jxz_kg_m2=-ixz if negated else ixz,
        S_m2=_number(metrics.find("wingarea"), "wingarea", _AREA_TO_M2, path),
        b_m=_number(metrics.find("wingspan"), "wingspan", _LENGTH_TO_M, path),
        c_m=_number(metrics.find("chord"), "chord", _LENGTH_TO_M, path),
        coef=coef,
        limits=limits,
        coef_property=coef_property,
        source=str(path),
    )
