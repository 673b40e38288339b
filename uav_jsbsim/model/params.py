"""Aircraft parameters parsed from the JSBSim aircraft XML (the single source of truth).

The twin never carries its own copy of a coefficient: :func:`load_params` reads
the same file that JSBSim loads. Coefficients are the ``<property value="...">``
declarations of the ``<aerodynamics>`` block (``aero/coef/*``,
``propulsion/prop/*``, ``propulsion/motor/*``); geometry and mass come from
``<metrics>`` and ``<mass_balance>``; control limits from the ``<clipto>`` of
the flight-control channel that drives each ``fcs/*-pos*`` property.

A file that cannot be read into the model is refused with one
:class:`AircraftFileError` naming the file, the element and the fix.
Perturbations of the model (robustness studies, Monte Carlo) are validated by
:func:`validate_overrides` / :func:`check_overrides`: a name is accepted only if
both backends honour it (the twin through :meth:`AircraftParams.replace`,
JSBSim through a property or a rewritten copy of the aircraft file, see
:func:`write_aircraft_copy`).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from uav_jsbsim.errors import UserError
from uav_jsbsim.model.aircraft_source import is_parametric, resolve_aircraft


class AircraftFileError(UserError):
    """An aircraft XML that cannot be read into the model (names the file, the element and the fix)."""


class OverrideError(UserError):
    """A model override (``aircraft.truth_overrides`` ...) that no backend could honour."""


# Exact SI factors. JSBSim's own conversions of these units are exact to ~1e-9.
_LENGTH_TO_M = {"M": 1.0, "FT": 0.3048, "IN": 0.0254}
_AREA_TO_M2 = {"M2": 1.0, "FT2": 0.3048**2}
_MASS_TO_KG = {"KG": 1.0, "LBS": 0.45359237, "SLUG": 14.593902937206364}
_INERTIA_TO_KG_M2 = {"KG*M2": 1.0, "SLUG*FT2": 1.3558179483314004}

#: Names of the command channels, in the order of a command vector.
CONTROL_NAMES = ("aileron", "elevator", "rudder", "throttle")
#: Mass, inertia and geometry fields an override may set. Both backends honour them: the twin
#: reads them from the params, JSBSim from a rewritten copy of the aircraft file.
OVERRIDABLE_FIELDS = ("mass_kg", "Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2", "Jxz_kg_m2", "S_m2", "b_m", "c_m")
#: An overridden mass, principal inertia or size must stay within this factor of the file's value
#: (a robustness study perturbs by tens of percent; a factor of 10 is another aircraft).
FIELD_OVERRIDE_FACTOR = 10.0
#: An overridden coefficient must satisfy |value| <= this * max(1, |file's value|).
COEF_OVERRIDE_FACTOR = 100.0
#: The coefficients the twin's equations read (Beard & McLain 2012, ch. 4, and McLain's
#: motor/propeller model). An aircraft file must declare each of them.
MODEL_COEFFICIENTS = (
    "CL0", "CL_alpha", "CL_q", "CL_de", "CD_q", "CD_de", "CD_p", "Cm0", "Cm_alpha", "Cm_q", "Cm_de",
    "M_stall", "alpha0_stall_rad", "e_oswald", "CY0", "CY_beta", "CY_p", "CY_r", "CY_da", "CY_dr",
    "Cl0", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cl_dr", "Cn0", "Cn_beta", "Cn_p", "Cn_r", "Cn_da", "Cn_dr",
    "D_m", "KV_V_s_rad", "KQ_N_m_A", "R_ohm", "i0_A", "V_max_V",
    "C_Q2", "C_Q1", "C_Q0", "C_T2", "C_T1", "C_T0",
)  # fmt: skip
#: Coefficients that are physical magnitudes (the twin divides by or takes roots of them).
_POSITIVE_COEFFICIENTS = frozenset(
    ("M_stall", "alpha0_stall_rad", "e_oswald", "D_m", "KV_V_s_rad", "KQ_N_m_A", "R_ohm", "V_max_V")
)
_NON_NEGATIVE_COEFFICIENTS = frozenset(("i0_A",))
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
    #: coefficients the file declares but no equation reads (neither JSBSim's nor the twin's)
    unused_coef: frozenset[str] = field(default_factory=frozenset, repr=False)
    #: True for a table-driven aircraft (JSBSim's fleet): mass and geometry only, no model
    #: coefficients (``coef`` holds neutral placeholders no law may read; see :func:`load_params`)
    table_driven: bool = False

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
        return dataclasses.replace(self, coef=self.coef | coefs, **direct)

    def override_names(self) -> tuple[str, ...]:
        """Names an override may set: :data:`OVERRIDABLE_FIELDS`, then the coefficients both models read."""
        return OVERRIDABLE_FIELDS + tuple(sorted(k for k in self.coef if k not in self.unused_coef))

    def with_overrides(self, overrides: Mapping[str, float], where: str = "overrides") -> AircraftParams:
        """Copy with validated overrides applied (see :func:`validate_overrides`)."""
        if isinstance(overrides, Mapping) and not overrides:
            return self
        validate_overrides(self, overrides, where)
        return self.replace(**{k: float(v) for k, v in overrides.items()})

    def jsbsim_overrides(self, **coefs: float) -> dict[str, float]:
        """JSBSim property assignments that set the given coefficients (validated names).

        Mass, inertia and geometry are not JSBSim run-time properties: pass them to
        ``JSBSimBackend(params_overrides=...)``, which writes them into a copy of the file.
        """
        fields = [k for k in coefs if k in OVERRIDABLE_FIELDS]
        if fields:
            raise OverrideError(
                f"{', '.join(fields)}: not a JSBSim property; pass mass, inertia and geometry "
                "overrides as JSBSimBackend(params_overrides=...), which rewrites the aircraft file"
            )
        validate_overrides(self, coefs, "overrides")
        return {self.coef_property[k]: float(v) for k, v in coefs.items()}

    def limit_arrays(self) -> tuple[list[float], list[float]]:
        """Lower and upper command limits in :data:`CONTROL_NAMES` order."""
        lo = [self.limits[n][0] for n in CONTROL_NAMES]
        hi = [self.limits[n][1] for n in CONTROL_NAMES]
        return lo, hi


# --- overrides -----------------------------------------------------------------------------


def _override_value(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise OverrideError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise OverrideError(f"{name} must be a finite number, got {value!r}")
    return v


def validate_overrides(params: AircraftParams, overrides: Mapping[str, float], where: str) -> None:
    """Refuse overrides that a backend could not honour, naming ``<where>.<key>``.

    Accepted: :data:`OVERRIDABLE_FIELDS` (mass, inertias, wing area, span, chord) and
    the coefficients that both the aircraft file's equations and the twin read
    (:meth:`AircraftParams.override_names`). Values must be finite numbers; mass,
    principal inertias and sizes within a factor :data:`FIELD_OVERRIDE_FACTOR` of the
    file's, the inertia tensor positive definite (Jxz^2 < Jx Jz); coefficients within
    :data:`COEF_OVERRIDE_FACTOR` times max(1, |file's value|), physical magnitudes
    (propeller diameter, motor constants, ...) positive.
    """
    if not isinstance(overrides, Mapping):
        raise OverrideError(f"{where} must be a table of name = number, got {overrides!r}")
    allowed = params.override_names()
    merged = {f: getattr(params, f) for f in OVERRIDABLE_FIELDS}
    for key, value in overrides.items():
        name = f"{where}.{key}"
        if key not in allowed:
            if key in params.unused_coef:
                why = (
                    f"{key} is declared in {Path(params.source).name} but no equation of the model "
                    "reads it, so changing it would change nothing"
                )
            else:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                why = f"unknown aircraft parameter{f' (did you mean {close[0]}?)' if close else ''}"
            raise OverrideError(f"{name}: {why}; overridable names: {', '.join(allowed)}")
        v = _override_value(name, value)
        if key in OVERRIDABLE_FIELDS:
            nominal = float(getattr(params, key))
            if key != "Jxz_kg_m2":
                lo, hi = nominal / FIELD_OVERRIDE_FACTOR, nominal * FIELD_OVERRIDE_FACTOR
                if not lo <= v <= hi:
                    raise OverrideError(
                        f"{name} = {v:g} is outside [{lo:.6g}, {hi:.6g}] (the file's {nominal:.6g} "
                        f"within a factor of {FIELD_OVERRIDE_FACTOR:g})"
                    )
            merged[key] = v
            continue
        nominal = float(params.coef[key])
        bound = COEF_OVERRIDE_FACTOR * max(1.0, abs(nominal))
        if key in _POSITIVE_COEFFICIENTS and not v > 0:
            raise OverrideError(f"{name} must be > 0 (a physical magnitude), got {v:g}")
        if key in _NON_NEGATIVE_COEFFICIENTS and not v >= 0:
            raise OverrideError(f"{name} must be >= 0, got {v:g}")
        if abs(v) > bound:
            raise OverrideError(
                f"{name} = {v:g} is outside [{-bound:.6g}, {bound:.6g}] "
                f"({COEF_OVERRIDE_FACTOR:g} x max(1, |file's {nominal:g}|))"
            )
    jx, jz, jxz = (merged[k] for k in ("Jx_kg_m2", "Jz_kg_m2", "Jxz_kg_m2"))
    # The equations need a positive-definite tensor (Gamma = Jx Jz - Jxz^2 > 0 divides the
    # moment equations). The triangle inequalities of a physical body (Jz <= Jx + Jy, ...) are
    # not required: the aerosonde's own Jz is within 10 % of Jx + Jy, and robustness studies
    # disperse the moments independently.
    if not jxz * jxz < jx * jz:
        raise OverrideError(
            f"{where}: Jxz = {jxz:g} kg m^2 with Jx = {jx:g} and Jz = {jz:g} kg m^2 is not a "
            "positive-definite inertia tensor; it needs Jxz^2 < Jx Jz"
        )


def check_overrides(aircraft_name: str, overrides: Mapping[str, float], where: str) -> None:
    """Validate model overrides for an aircraft at mission-validation time (nothing flies).

    Raises :class:`OverrideError` (a :class:`UserError`) naming ``<where>.<key>`` and the
    valid names or range; see :func:`validate_overrides`.
    """
    params = load_params(aircraft_name)
    if params.table_driven and overrides:
        raise OverrideError(
            f"{where}: aircraft {aircraft_name!r} is table-driven (JSBSim's own tables): it has no named "
            "coefficients or mass fields to override; remove the table, or fly a parametric aircraft"
        )
    validate_overrides(params, overrides, where)


# --- the aircraft file -----------------------------------------------------------------------


def _text_number(text: str | None, path: Path, what: str, fix: str) -> float:
    raw = (text or "").strip()
    try:
        v = float(raw)
    except ValueError:
        raise AircraftFileError(f"{path}: {what} is {raw!r}, not a number; {fix}") from None
    if not math.isfinite(v):
        raise AircraftFileError(f"{path}: {what} is {raw!r}; {fix}")
    return v


def _number(
    el: ET.Element | None, what: str, table: dict[str, float], path: Path, *, positive: bool = True
) -> float:
    if el is None or not (el.text or "").strip():
        raise AircraftFileError(f"{path}: missing <{what}>; the aircraft file must define it")
    unit = el.get("unit", next(iter(table)))
    if unit not in table:
        raise AircraftFileError(f"{path}: <{what}> has unit '{unit}'; use one of {sorted(table)}")
    v = _text_number(el.text, path, f"<{what}>", f"write a finite number (unit {unit})")
    if positive and v <= 0:
        raise AircraftFileError(f"{path}: <{what}> is {v:g}; it must be > 0")
    return v * table[unit]


def _aircraft_path(aircraft: str | Path) -> Path:
    if not str(aircraft).endswith(".xml"):
        # the project's aircraft, $UAV_JSBSIM_ROOT's, then JSBSim's shipped fleet
        return resolve_aircraft(str(aircraft)).path
    path = Path(aircraft)
    if not path.is_file():
        raise AircraftFileError(f"aircraft file {path} does not exist; check the path")
    return path


def _read_xml(path: Path, data: bytes | None = None) -> ET.Element:
    try:
        root = ET.fromstring(data) if data is not None else ET.parse(path).getroot()
    except (ET.ParseError, ValueError) as exc:
        raise AircraftFileError(
            f"{path}: not well-formed XML ({exc}); fix the markup there (UTF-8 text, closed tags)"
        ) from None
    except OSError as exc:
        raise AircraftFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if root.tag != "fdm_config":
        raise AircraftFileError(
            f"{path}: the root element is <{root.tag}>; a JSBSim aircraft is <fdm_config>"
        )
    return root


def _limits(root: ET.Element, path: Path) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for block in [*root.findall("flight_control"), *root.findall("system")]:
        for comp in block.iter():
            target = comp.get("name")
            for ctl, prop in _POS_PROPERTY.items():
                if target != prop:
                    continue
                clip = comp.find("clipto")
                if clip is None:
                    continue
                unit = "0..1" if ctl == "throttle" else "rad"
                bounds = []
                for tag in ("min", "max"):
                    el = clip.find(tag)
                    if el is None:
                        raise AircraftFileError(
                            f"{path}: the <clipto> of {prop} has no <{tag}>; "
                            f"give both <min> and <max> ({unit})"
                        )
                    fix = f"the twin needs a numeric limit ({unit}), not a property"
                    bounds.append(_text_number(el.text, path, f"<clipto><{tag}> of {prop}", fix))
                if not bounds[0] < bounds[1]:
                    raise AircraftFileError(
                        f"{path}: the <clipto> of {prop} has <min> {bounds[0]:g} "
                        f"not below <max> {bounds[1]:g}"
                    )
                limits[ctl] = (bounds[0], bounds[1])
    return limits


def load_params(aircraft: str | Path = "aerosonde") -> AircraftParams:
    """Parse an aircraft XML into :class:`AircraftParams`.

    Parameters
    ----------
    aircraft
        An aircraft name (resolved to ``aircraft/<name>/<name>.xml`` under the
        JSBSim root) or a path to an XML file.

    Raises
    ------
    AircraftFileError
        The file is missing, not XML, lacks a block, element or coefficient the
        model needs, or holds a value that is not a finite number.
    """
    path = _aircraft_path(aircraft)
    try:
        data = path.read_bytes()
    except OSError:
        return _parse_params(path, None)  # says why it cannot be read
    # fresh dicts: one caller's change to them must not reach the next (the values are immutable)
    p = _parse_params(path, data)
    return dataclasses.replace(
        p, coef=dict(p.coef), limits=dict(p.limits), coef_property=dict(p.coef_property)
    )


@functools.lru_cache(maxsize=32)
def _parse_params(path: Path, data: bytes | None) -> AircraftParams:
    """:func:`load_params` of the file ``path`` holding ``data``, parsed once per content (a campaign
    builds hundreds of missions, each reading its aircraft file a few times)."""
    root = _read_xml(path, data)
    names = ("metrics", "mass_balance", "aerodynamics")
    metrics, mb, aero = blocks = [root.find(n) for n in names]
    missing = [n for n, el in zip(names, blocks, strict=True) if el is None]
    if missing:
        raise AircraftFileError(
            f"{path}: lacks <{'>, <'.join(missing)}>; "
            "it needs <metrics>, <mass_balance> and <aerodynamics> blocks"
        )
    if not is_parametric(root):  # JSBSim's own tables (its fleet): no model coefficients
        return _table_params(path, metrics, mb)
    inertia_geometry = _inertia_geometry(metrics, mb, path)
    coef: dict[str, float] = {}
    coef_property: dict[str, str] = {}
    declarations = set()
    for prop in aero.findall("property"):
        value = prop.get("value")
        if value is None:
            continue
        full = (prop.text or "").strip()
        if not full:
            raise AircraftFileError(
                f"{path}: a <property value={value!r}> in <aerodynamics> names no property; "
                "write the property path as its text, e.g. aero/coef/CL0"
            )
        name = full.rsplit("/", 1)[-1]
        if name in coef:
            raise AircraftFileError(
                f"{path}: coefficient '{name}' is declared twice ({coef_property[name]} and {full}); "
                "coefficient names (the last path element) must be unique"
            )
        coef[name] = _text_number(
            value, path, f"the value of <property>{full}</property>", 'write a finite number in value="..."'
        )
        coef_property[name] = full
        declarations.add(id(prop))
    missing_coef = [n for n in MODEL_COEFFICIENTS if n not in coef]
    if missing_coef:
        raise AircraftFileError(
            f"{path}: lacks coefficient(s) {', '.join(missing_coef)}; the model needs each declared in "
            '<aerodynamics> as <property value="...">aero/coef/NAME</property>'
        )
    # A coefficient counts as used if some element of the file (a function) reads its
    # property, and the twin's equations read it too.
    read = {
        (el.text or "").strip().lstrip("-")
        for el in root.iter()
        if id(el) not in declarations and el.text and el.text.strip()
    }
    unused = frozenset(
        n for n, full in coef_property.items() if full not in read or n not in MODEL_COEFFICIENTS
    )
    limits = _limits(root, path)
    for ctl in CONTROL_NAMES:
        limits.setdefault(ctl, (-math.inf, math.inf) if ctl != "throttle" else (0.0, 1.0))
    return AircraftParams(
        name=root.get("name", path.stem),
        mass_kg=_number(mb.find("emptywt"), "emptywt", _MASS_TO_KG, path),
        **inertia_geometry,
        coef=coef,
        limits=limits,
        coef_property=coef_property,
        source=str(path),
        unused_coef=unused,
    )


#: neutral stand-ins of the model coefficients of a table-driven aircraft (no law reads them: the
#: kinds that need a parametric model refuse such an aircraft); positive where the model needs it
_NEUTRAL_COEF = {n: (1.0 if n in _POSITIVE_COEFFICIENTS else 0.0) for n in MODEL_COEFFICIENTS}


def _inertia_geometry(metrics: ET.Element, mb: ET.Element, path: Path) -> dict[str, float]:
    """The inertias (kg m^2, textbook Jxz) and the wing's area, span and chord (m^2, m) of a file."""
    # negated_crossproduct_inertia="false" means ixz has the textbook sign; JSBSim's
    # default (true) stores -Jxz. We convert to the textbook (Beard & McLain) Jxz.
    negated = mb.get("negated_crossproduct_inertia", "true").lower() == "true"
    ixz_el = mb.find("ixz")
    ixz = _number(ixz_el, "ixz", _INERTIA_TO_KG_M2, path, positive=False) if ixz_el is not None else 0.0
    return {
        "Jx_kg_m2": _number(mb.find("ixx"), "ixx", _INERTIA_TO_KG_M2, path),
        "Jy_kg_m2": _number(mb.find("iyy"), "iyy", _INERTIA_TO_KG_M2, path),
        "Jz_kg_m2": _number(mb.find("izz"), "izz", _INERTIA_TO_KG_M2, path),
        "Jxz_kg_m2": -ixz if negated else ixz,
        "S_m2": _number(metrics.find("wingarea"), "wingarea", _AREA_TO_M2, path),
        "b_m": _number(metrics.find("wingspan"), "wingspan", _LENGTH_TO_M, path),
        "c_m": _number(metrics.find("chord"), "chord", _LENGTH_TO_M, path),
    }


def _table_params(path: Path, metrics: ET.Element, mb: ET.Element) -> AircraftParams:
    """Mass, inertia and geometry of a table-driven aircraft (JSBSim's fleet), from its file.

    The mass is the empty weight plus the point masses (crew, payload; fuel excluded); the
    control limits are placeholders until the JSBSim adapter has read the FCS
    (:mod:`uav_jsbsim.backends.fleet`).
    """
    mass = _number(mb.find("emptywt"), "emptywt", _MASS_TO_KG, path)
    for pm in mb.findall("pointmass"):
        mass += _number(pm.find("weight"), "pointmass/weight", _MASS_TO_KG, path, positive=False)
    limits = {c: (-math.inf, math.inf) for c in CONTROL_NAMES[:3]}
    limits["throttle"] = (0.0, 1.0)
    return AircraftParams(
        name=path.stem, mass_kg=mass, **_inertia_geometry(metrics, mb, path),
        coef=dict(_NEUTRAL_COEF), limits=limits, source=str(path),
        unused_coef=frozenset(MODEL_COEFFICIENTS), table_driven=True,
    )  # fmt: skip


# JSBSim's own units: a value written in them is not converted (JSBSim's M -> FT and
# KG*M2 -> SLUG*FT2 factors are rounded, e.g. 3.2808399 ft/m), so the copy is exact.
_JSBSIM_UNITS = {
    "emptywt": ("mass_balance", "LBS", _MASS_TO_KG["LBS"]),
    "ixx": ("mass_balance", "SLUG*FT2", _INERTIA_TO_KG_M2["SLUG*FT2"]),
    "iyy": ("mass_balance", "SLUG*FT2", _INERTIA_TO_KG_M2["SLUG*FT2"]),
    "izz": ("mass_balance", "SLUG*FT2", _INERTIA_TO_KG_M2["SLUG*FT2"]),
    "ixz": ("mass_balance", "SLUG*FT2", _INERTIA_TO_KG_M2["SLUG*FT2"]),
    "wingarea": ("metrics", "FT2", _AREA_TO_M2["FT2"]),
    "wingspan": ("metrics", "FT", _LENGTH_TO_M["FT"]),
    "chord": ("metrics", "FT", _LENGTH_TO_M["FT"]),
}


def write_aircraft_copy(params: AircraftParams, dst: Path) -> Path:
    """Write ``params.source`` to ``dst`` with its mass, inertias and geometry set to ``params``'.

    JSBSim reads mass properties only when it loads a file, so overriding them
    needs a copy of the file (the rest of the file is unchanged; the CG and the
    reference points stay where they are). Values are written in JSBSim's own
    units with round-trip precision.
    """
    tree = ET.parse(params.source)
    root = tree.getroot()
    mb = root.find("mass_balance")
    negated = mb.get("negated_crossproduct_inertia", "true").lower() == "true"
    si = {
        "emptywt": params.mass_kg, "ixx": params.Jx_kg_m2, "iyy": params.Jy_kg_m2, "izz": params.Jz_kg_m2,
        "ixz": -params.Jxz_kg_m2 if negated else params.Jxz_kg_m2,
        "wingarea": params.S_m2, "wingspan": params.b_m, "chord": params.c_m,
    }  # fmt: skip
    for tag, (block, unit, factor) in _JSBSIM_UNITS.items():
        parent = root.find(block)
        el = parent.find(tag)
        if el is None:
            el = ET.SubElement(parent, tag)
        el.set("unit", unit)
        el.text = f" {float(si[tag]) / factor!r} "
    dst.parent.mkdir(parents=True, exist_ok=True)
    tree.write(dst, encoding="utf-8", xml_declaration=True)
    return dst
