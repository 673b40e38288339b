"""The air the aircraft fly in: the mission's ``[wind]`` table and the wind field made from it.

Three layers:

* **Configuration** -- frozen, validated, picklable dataclasses for the
  ``[wind]`` table (:class:`WindSection` with :class:`ShearSpec`,
  :class:`TurbulenceSection` and a tuple of :class:`GustSpec`), and
  :class:`AirConfig`, what a backend needs to make the air (the table, one
  seed per member, the ground altitude); :func:`air_config` makes it from a
  mission's table and seed (``air=`` of either backend).
* **Instantaneous air** -- :class:`AirSample`: the wind (air velocity over
  ground, NED) each member feels, the turbulence's angular rates (body axes)
  and, for the continuous-time model, the wind's rate of change along the
  path. The twin's ``derivatives`` take it beside the static
  :class:`~uav_jsbsim.model.twin.Environment` (atmosphere, gravity).
* **Sources of air** (:class:`AirSource`): :class:`WindField`, the project's
  own field (steady wind, shear with height, one-minus-cosine gusts and a
  seeded Dryden turbulence generator, :class:`DrydenTurbulence`), and
  :class:`RecordedAir`, a replay of the air another backend (JSBSim) applied.

Conventions: SI units, the mission's NED frame, wind = velocity of the air
over the ground (the air-relative velocity is the ground velocity minus the
wind). Directions in the table are meteorological: ``from_deg`` is where the
wind blows FROM, clockwise from north (a wind from 315 deg blows toward the
south-east).

Sources: MIL-F-8785C, "Flying Qualities of Piloted Airplanes" (1980), section
3.7 (Dryden spectra, scale lengths and intensities, Fig. 7 probability of
exceedance, Fig. 11 low-altitude intensities); MIL-HDBK-1797 (log wind-shear
profile with z0 = 0.15 ft); JSBSim's FGWinds (one-minus-cosine gust profile,
the altitude bands and the Fig. 7 table as JSBSim applies them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.model import _jit_air
from uav_jsbsim.model._jit_air import C_GAIN1, C_GAIN2, C_SQ3TAU, C_TAU2, N_COEF, N_FIELD, N_STATE
from uav_jsbsim.model.turbulence_field import TurbulenceField, field_seed
from uav_jsbsim.validate import at_defaults, require

FT_M = 0.3048
KT_M_S = 1852.0 / 3600.0

#: Largest steady wind (and largest sheared wind at the reference height) accepted, m/s.
MAX_STEADY_WIND_M_S = 60.0
#: Largest gust accepted, m/s.
MAX_GUST_M_S = 40.0
#: Largest wind speed at 20 ft accepted for the low-altitude turbulence model, m/s.
MAX_W20_M_S = 40.0
#: Seeds go to JSBSim's ``atmosphere/randomseed`` (a C int): keep them in [0, 2^31).
SEED_LIMIT = 2**31

TurbulenceModel = Literal["none", "milspec", "tustin"]
TurbulenceFieldKind = Literal["shared", "independent"]
Severity = Literal["light", "moderate", "severe"]
ShearLaw = Literal["power", "log"]

#: Severity -> (probability-of-exceedance curve of MIL-F-8785C Fig. 7, as indexed in
#: JSBSim's table, and the wind speed at 20 ft of MIL-F-8785C Fig. 11, kt).
#: light: 1e-2, moderate: 1e-3, severe: 1e-5 probability of exceedance.
SEVERITY_TABLE: dict[str, tuple[int, float]] = {
    "light": (3, 15.0),
    "moderate": (4, 30.0),
    "severe": (6, 45.0),
}

# MIL-F-8785C Fig. 7: turbulence intensity sigma (ft/s) against altitude (ft) for the
# probability-of-exceedance curves 1..7 (2e-1, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6),
# the breakpoints JSBSim tabulates (FGWinds). Linear between breakpoints, constant beyond.
_POE_ALTITUDE_FT = np.array(
    [500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0]
)
_POE_SIGMA_FT_S = np.array(
    [
        [3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
        [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0],
        [11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1],
        [15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1],
        [18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2],
    ]
)


def _finite(name: str, value: float | None) -> None:
    require(value is None or math.isfinite(value), f"{name} must be a finite number, got {value}")


def _within(
    name: str, value: float | None, lo: float, hi: float, unit: str = "", open_lo: bool = False
) -> None:
    """Refuse ``value`` outside [lo, hi] (``open_lo``: (lo, hi]); None passes (not given)."""
    inside = value is None or (((lo < value) if open_lo else (lo <= value)) and value <= hi)
    require(inside, f"{name} must be within {'(' if open_lo else '['}{lo}, {hi}]{unit}, got {value}")


def _check_ned(key: str, ned_m_s: tuple, speed_m_s: float | None, from_deg: float | None) -> None:
    """An air velocity given as ``ned_m_s``: not beside a speed and direction, three finite numbers."""
    where = f"{key.rstrip('.')}: " if key else ""
    require(
        speed_m_s is None and from_deg is None,
        f"{where}give either speed_m_s and from_deg, or ned_m_s, not both",
    )
    require(len(ned_m_s) == 3, f"{key}ned_m_s must be [north, east, down] in m/s")
    for i, v in enumerate(ned_m_s):
        _finite(f"{key}ned_m_s[{i}]", v)


def _from_direction_ned(speed_m_s: float, from_deg: float) -> tuple[float, float, float]:
    """Air velocity (NED, m/s) of a horizontal wind of ``speed_m_s`` blowing from ``from_deg``."""
    a = math.radians(from_deg)
    return (-speed_m_s * math.cos(a), -speed_m_s * math.sin(a), 0.0)


# --- Configuration: the [wind] table --------------------------------------------------------


@dataclass(frozen=True)
class ShearSpec:
    """``[wind.shear]``: the steady wind's growth with height above the ground.

    The steady wind of ``[wind]`` is the wind at ``reference_height_m`` above
    the ground; at height h its horizontal part is scaled by
    ``(h / h_ref) ** exponent`` (power law) or ``ln(h / z0) / ln(h_ref / z0)``
    (log law, ``z0 = roughness_m``), and is zero at and below the ground (and,
    for the log law, below z0). Defaults: the 1/7 power law, MIL-HDBK-1797's
    z0 = 0.15 ft, and MIL-F-8785C's reference height of 20 ft.
    """

    law: ShearLaw = "power"
    #: height above the ground at which the [wind] speed holds, m
    reference_height_m: float = 20.0 * FT_M
    #: power-law exponent (power law only); default 1/7
    exponent: float | None = None
    #: surface roughness length z0 (log law only), m; default 0.15 ft
    roughness_m: float | None = None

    def __post_init__(self) -> None:
        require(self.law in ("power", "log"), f"wind.shear.law = {self.law!r}; use 'power' or 'log'")
        for name in ("reference_height_m", "exponent", "roughness_m"):
            _finite(f"wind.shear.{name}", getattr(self, name))
        _within("wind.shear.reference_height_m", self.reference_height_m, 0, 1000, " m", open_lo=True)
        if self.law == "power":
            require(
                self.roughness_m is None,
                "wind.shear.roughness_m belongs to the log law; remove it or set wind.shear.law = 'log'",
            )
            _within("wind.shear.exponent", self.exponent, 0, 1, open_lo=True)
        else:
            require(
                self.exponent is None,
                "wind.shear.exponent belongs to the power law; remove it or set wind.shear.law = 'power'",
            )
            z0 = self.roughness_m
            require(
                z0 is None or 0.0 < z0 < self.reference_height_m,
                f"wind.shear.roughness_m must be within (0, reference_height_m = "
                f"{self.reference_height_m} m), got {z0}",
            )

    @property
    def row(self) -> np.ndarray:
        """The shear entries of the wind field's kernel row (:mod:`uav_jsbsim.model._jit_air`), with the
        defaults: the exponent 1/7, the roughness 0.15 ft."""
        field = np.zeros(N_FIELD)
        if self.law == "power":
            n = 1.0 / 7.0 if self.exponent is None else self.exponent
            field[_jit_air.F_LAW], field[_jit_air.F_PARAM] = _jit_air.SHEAR_POWER, n
        else:
            z0 = 0.15 * FT_M if self.roughness_m is None else self.roughness_m
            field[_jit_air.F_LAW], field[_jit_air.F_PARAM] = _jit_air.SHEAR_LOG, z0
            field[_jit_air.F_LOG_REF] = math.log(self.reference_height_m / z0)
        field[_jit_air.F_REF] = self.reference_height_m
        return field

    def factor(self, height_agl_m: np.ndarray | float) -> np.ndarray:
        """Scale of the steady horizontal wind at ``height_agl_m`` (m above the ground)."""
        row = self.row
        h = np.asarray(height_agl_m, dtype=float)
        return np.array([_jit_air.shear_factor(float(v), row) for v in h.reshape(-1)]).reshape(h.shape)


@dataclass(frozen=True)
class TurbulenceSection:
    """``[wind.turbulence]``: Dryden turbulence to MIL-F-8785C.

    ``model``: ``"none"``; ``"milspec"`` or ``"tustin"`` -- on JSBSim its
    ``atmosphere/turb-type`` 3 or 4 (two discretisations of the same Dryden
    spectra); the project's own generator realises the continuous Dryden
    spectra exactly for both. ``severity`` picks the probability-of-exceedance
    curve of MIL-F-8785C Fig. 7 above 2000 ft (light 1e-2, moderate 1e-3,
    severe 1e-5) and the wind speed at 20 ft of Fig. 11 below 1000 ft (15, 30,
    45 kt) unless ``windspeed_at_20ft_m_s`` gives it. ``seed``: the root of the
    members' seeds (default: the mission's ``seed``).

    ``field``: ``"shared"``, one frozen field for the whole formation
    (:mod:`uav_jsbsim.model.turbulence_field`: the members feel the spatially
    correlated gusts of one air mass; JSBSim's own generator is then off and the
    field reaches it through ``atmosphere/gust-*-fps``), or ``"independent"``,
    one Dryden series per member (JSBSim's generator per FDM; the behaviour before
    the shared field). Default: shared with more than one member, independent
    for a single member.

    With ``model = "none"`` every other key is refused (it could not change
    the run); with a model, ``severity`` is required.
    """

    model: TurbulenceModel = "none"
    severity: Severity | None = None
    seed: int | None = None
    windspeed_at_20ft_m_s: float | None = None
    field: TurbulenceFieldKind | None = None

    def __post_init__(self) -> None:
        require(
            self.model in ("none", "milspec", "tustin"),
            f"wind.turbulence.model = {self.model!r}; use 'none', 'milspec' or 'tustin'",
        )
        require(
            self.field is None or self.field in ("shared", "independent"),
            f"wind.turbulence.field = {self.field!r}; use 'shared' (one frozen field for the formation) "
            "or 'independent' (one Dryden series per member)",
        )
        if self.model == "none":
            at_defaults(
                self,
                "model",
                "wind.turbulence.{name} is set but wind.turbulence.model = 'none'; "
                "set model to 'milspec' or 'tustin', or remove it",
            )
            return
        require(
            self.severity in SEVERITY_TABLE,
            f"wind.turbulence.severity = {self.severity!r}: with model '{self.model}' it is required; "
            "use 'light', 'moderate' or 'severe'",
        )
        require(
            self.seed is None or (not isinstance(self.seed, bool) and 0 <= self.seed < SEED_LIMIT),
            f"wind.turbulence.seed must be a whole number within [0, {SEED_LIMIT}), got {self.seed}",
        )
        w20 = self.windspeed_at_20ft_m_s
        _finite("wind.turbulence.windspeed_at_20ft_m_s", w20)
        _within("wind.turbulence.windspeed_at_20ft_m_s", w20, 0, MAX_W20_M_S, " m/s")

    @property
    def enabled(self) -> bool:
        return self.model != "none"

    @property
    def exceedance_index(self) -> int:
        """Row of the MIL-F-8785C Fig. 7 table (JSBSim's ``severity`` property); 0 = off."""
        return SEVERITY_TABLE[self.severity][0] if self.enabled else 0

    @property
    def w20_m_s(self) -> float:
        """Wind speed at 20 ft for the low-altitude intensities, m/s."""
        if not self.enabled:
            return 0.0
        if self.windspeed_at_20ft_m_s is not None:
            return self.windspeed_at_20ft_m_s
        return SEVERITY_TABLE[self.severity][1] * KT_M_S


@dataclass(frozen=True)
class GustSpec:
    """``[[wind.gusts]]``: a one-minus-cosine gust (JSBSim's ``atmosphere/cosine-gust``).

    It starts at ``start_s``, builds up over ``rise_s`` as (1 - cos(pi t/rise))/2,
    holds for ``hold_s``, and decays over ``decay_s`` with the mirrored shape.
    Its peak air velocity is either ``speed_m_s`` blowing from ``from_deg``
    (horizontal) or the NED vector ``ned_m_s`` (e.g. a vertical gust). Rise and
    decay must be > 0 (JSBSim divides by them).
    """

    start_s: float
    rise_s: float = 1.0
    hold_s: float = 0.0
    decay_s: float = 1.0
    speed_m_s: float | None = None
    from_deg: float | None = None
    ned_m_s: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        # Messages name the key only: the loader prefixes the entry ("wind.gusts[1]: ...").
        for name in ("start_s", "rise_s", "hold_s", "decay_s", "speed_m_s", "from_deg"):
            _finite(name, getattr(self, name))
        require(self.start_s > 0.0, f"start_s must be > 0 s (after the start of the run), got {self.start_s}")
        require(self.rise_s > 0.0, f"rise_s must be > 0 s, got {self.rise_s}")
        require(self.decay_s > 0.0, f"decay_s must be > 0 s, got {self.decay_s}")
        require(self.hold_s >= 0.0, f"hold_s must be >= 0 s, got {self.hold_s}")
        if self.ned_m_s is not None:
            _check_ned("", self.ned_m_s, self.speed_m_s, self.from_deg)
            mag = math.sqrt(sum(v * v for v in self.ned_m_s))
            require(0.0 < mag <= MAX_GUST_M_S, f"ned_m_s has magnitude {mag:g} m/s; use (0, {MAX_GUST_M_S}]")
        else:
            require(
                self.speed_m_s is not None and self.from_deg is not None,
                "a gust needs speed_m_s and from_deg (or ned_m_s = [north, east, down])",
            )
            _within("speed_m_s", self.speed_m_s, 0, MAX_GUST_M_S, " m/s", open_lo=True)
            _within("from_deg", self.from_deg, 0, 360)

    @property
    def end_s(self) -> float:
        return self.start_s + self.rise_s + self.hold_s + self.decay_s

    @property
    def peak_ned_m_s(self) -> tuple[float, float, float]:
        if self.ned_m_s is not None:
            return tuple(float(v) for v in self.ned_m_s)
        return _from_direction_ned(self.speed_m_s, self.from_deg)


@dataclass(frozen=True)
class WindSection:
    """``[wind]``: steady wind, its shear with height, turbulence and gusts.

    The steady wind is ``speed_m_s`` (m/s, within [0, 60]) blowing from
    ``from_deg`` (clockwise from north, within [0, 360]), or the air velocity
    ``ned_m_s = [north, east, down]``. The down component must be 0: JSBSim's
    initial condition takes only a horizontal wind (``ic/vw-mag-fps``,
    ``ic/vw-dir-deg``), so a steady vertical wind could not be honoured from
    the first step on; use a gust with ``ned_m_s`` for vertical air motion.
    Gusts are listed in time order and may not overlap (JSBSim runs one
    cosine gust at a time). Still air by default.
    """

    speed_m_s: float | None = None
    from_deg: float | None = None
    ned_m_s: tuple[float, float, float] | None = None
    shear: ShearSpec | None = None
    turbulence: TurbulenceSection = field(default_factory=TurbulenceSection)
    gusts: tuple[GustSpec, ...] = ()

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "from_deg"):
            _finite(f"wind.{name}", getattr(self, name))
        if self.ned_m_s is not None:
            _check_ned("wind.", self.ned_m_s, self.speed_m_s, self.from_deg)
            require(
                self.ned_m_s[2] == 0.0,
                f"wind.ned_m_s[2] (down) = {self.ned_m_s[2]} must be 0: JSBSim's initial condition takes "
                "only a horizontal wind; use a [[wind.gusts]] entry with ned_m_s for vertical air motion",
            )
            mag = math.hypot(self.ned_m_s[0], self.ned_m_s[1])
            require(
                mag <= MAX_STEADY_WIND_M_S,
                f"wind.ned_m_s has a horizontal speed of {mag:g} m/s; use at most {MAX_STEADY_WIND_M_S} m/s",
            )
        elif self.speed_m_s is not None or self.from_deg is not None:
            require(self.speed_m_s is not None, "wind.from_deg is set but wind.speed_m_s is not; give both")
            require(self.from_deg is not None, "wind.speed_m_s is set but wind.from_deg is not; give both")
            _within("wind.speed_m_s", self.speed_m_s, 0, MAX_STEADY_WIND_M_S, " m/s")
            _within("wind.from_deg", self.from_deg, 0, 360, " deg")
        if self.shear is not None:
            require(
                math.hypot(*self.steady_ned_m_s[:2]) > 0.0,
                "wind.shear scales the steady wind, but there is none; set wind.speed_m_s and wind.from_deg",
            )
        for i in range(1, len(self.gusts)):
            prev, g = self.gusts[i - 1], self.gusts[i]
            require(
                g.start_s > prev.end_s,
                f"wind.gusts[{i}].start_s = {g.start_s} s is not after wind.gusts[{i - 1}] ends "
                f"({prev.end_s:g} s); list gusts in time order without overlap (JSBSim runs one at a time)",
            )

    @property
    def steady_ned_m_s(self) -> tuple[float, float, float]:
        """The steady wind (at the shear's reference height), NED, m/s."""
        if self.ned_m_s is not None:
            return tuple(float(v) for v in self.ned_m_s)
        if self.speed_m_s is None:
            return (0.0, 0.0, 0.0)
        return _from_direction_ned(self.speed_m_s, self.from_deg)

    def steady_wind_at(self, height_agl_m: np.ndarray) -> np.ndarray:
        """(N, 3) steady wind, with its shear, at heights above the ground (N,), m/s NED."""
        h = np.atleast_1d(np.asarray(height_agl_m, dtype=float))
        out = np.tile(np.array(self.steady_ned_m_s, dtype=float), (h.shape[0], 1))
        if self.shear is not None:
            f = self.shear.factor(h)
            out[:, 0] *= f
            out[:, 1] *= f
        return out

    @property
    def is_still(self) -> bool:
        """True when nothing moves the air (the backends then skip all air handling)."""
        return self.steady_ned_m_s == (0.0, 0.0, 0.0) and not self.gusts and not self.turbulence.enabled

    @property
    def mean_heading_rad(self) -> float:
        """Direction the steady wind blows toward (rad from north): the turbulence's x axis."""
        n, e, _ = self.steady_ned_m_s
        return math.atan2(e, n) if (n != 0.0 or e != 0.0) else 0.0


# --- What a backend needs ------------------------------------------------------------------------


@dataclass(frozen=True)
class AirConfig:
    """What a backend needs to make the air: the table, a seed per member, the ground altitude (m MSL)."""

    wind: WindSection
    member_seeds: tuple[int, ...]
    ground_altitude_m: float = 0.0
    #: the shared turbulence field's seed; None: each member's own Dryden series (or no turbulence)
    field_seed: int | None = None

    def __post_init__(self) -> None:
        for s in self.member_seeds:
            require(0 <= s < SEED_LIMIT, f"member seeds must be within [0, {SEED_LIMIT}), got {s}")
        require(
            self.field_seed is None or (self.wind.turbulence.enabled and 0 <= self.field_seed < SEED_LIMIT),
            f"a shared field needs turbulence and a seed within [0, {SEED_LIMIT}), got {self.field_seed}",
        )

    @property
    def shared_field(self) -> bool:
        """True when the members fly through one shared turbulence field."""
        return self.field_seed is not None

    @property
    def n_members(self) -> int:
        return len(self.member_seeds)

    @property
    def is_still(self) -> bool:
        return self.wind.is_still


def member_seeds(root_seed: int, n_members: int) -> tuple[int, ...]:
    """One independent seed per member from a root seed (numpy SeedSequence spawning).

    Member i's seed depends only on the root and i, not on how many members
    there are, and fits JSBSim's ``atmosphere/randomseed`` (a C int).
    """
    if isinstance(root_seed, bool) or not isinstance(root_seed, int | np.integer) or root_seed < 0:
        raise UserError(f"seed must be a whole number >= 0, got {root_seed!r}")
    children = np.random.SeedSequence(int(root_seed)).spawn(n_members)
    return tuple(int(c.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF) for c in children)


def air_config(wind: WindSection, seed: int, n_members: int, ground_altitude_m: float = 0.0) -> AirConfig:
    """The :class:`AirConfig` of a mission: its ``[wind]`` table, ``seed`` and ground altitude.

    The members' seeds (and the shared field's, :func:`turbulence_field_kind`)
    derive from ``wind.turbulence.seed`` when given, else from the mission ``seed``.
    """
    root = wind.turbulence.seed if wind.turbulence.seed is not None else seed
    seeds = member_seeds(root, n_members)
    shared = turbulence_field_kind(wind.turbulence, n_members) == "shared"
    return AirConfig(wind, seeds, float(ground_altitude_m), field_seed(root) if shared else None)


def turbulence_field_kind(turbulence: TurbulenceSection, n_members: int) -> str | None:
    """``"shared"`` or ``"independent"`` as flown (None without turbulence): the setting, or by
    default shared with more than one member and independent for one."""
    if not turbulence.enabled:
        return None
    if turbulence.field is not None:
        return turbulence.field
    return "shared" if n_members > 1 else "independent"


# --- Instantaneous air ---------------------------------------------------------------------------


@dataclass
class AirSample:
    """The air each of N members feels at one instant.

    ``wind_ned_m_s``: (N, 3) air velocity over ground, NED, m/s (steady +
    shear + gusts + turbulence). ``turbulence_pqr_rad_s``: (N, 3) angular
    velocity of the air, body axes, rad/s (JSBSim's ``atmosphere/[pqr]-turb``;
    the aerodynamic damping sees body rates minus these). ``wind_rate_ned_m_s2``:
    (N, 3) rate of change of the wind along each member's path, m/s^2, for the
    continuous-time model; ``None`` when the air is held over a step and its
    changes are applied between steps (the JSBSim way, see the twin backend).
    """

    wind_ned_m_s: np.ndarray
    turbulence_pqr_rad_s: np.ndarray
    wind_rate_ned_m_s2: np.ndarray | None = None

    @classmethod
    def still(cls, n_members: int) -> AirSample:
        return cls(np.zeros((n_members, 3)), np.zeros((n_members, 3)))


class AirSource(Protocol):
    """Something that gives the air each step: :class:`WindField` or :class:`RecordedAir`.

    ``reset`` is called with the initial state (N, 12) at t = 0 and returns the
    air then; ``sample`` is called once per step, in order, with the step
    number k >= 1, its time t_k and the state at t_k.
    """

    def reset(self, x0: np.ndarray) -> AirSample: ...

    def sample(self, step: int, t_s: float, x: np.ndarray) -> AirSample: ...


# --- MIL-F-8785C Dryden turbulence -----------------------------------------------------------------


def dryden_table(
    exceedance_index: int,
    w20_m_s: float,
    wingspan_m: float,
    rtol_airspeed: float = 1e-2,
    atol_altitude_m: float = 0.5,
) -> np.ndarray:
    """The (3, 12) ``table`` of the Dryden kernels (:mod:`uav_jsbsim.model._jit_air`)."""
    table = np.zeros((3, _POE_ALTITUDE_FT.shape[0]))
    table[0] = _POE_ALTITUDE_FT
    table[1] = _POE_SIGMA_FT_S[exceedance_index - 1]
    b = float(wingspan_m)
    k_p = math.sqrt(0.1 * math.pi ** (7.0 / 3.0) * 4.0 ** (-1.0 / 3.0) * b ** (-4.0 / 3.0))
    table[2, :5] = (w20_m_s, b, k_p, rtol_airspeed, atol_altitude_m)
    return table


class DrydenTurbulence:
    """Seeded Dryden turbulence of MIL-F-8785C for N members.

    Per member: u_g first order (time constant L_u/V), v_g and w_g the
    second-order Dryden forms sigma sqrt(tau/pi) (1 + sqrt(3) tau s)/(1 + tau s)^2
    (tau = L/V), each discretised exactly (the samples have the continuous
    process's statistics whatever the step); p_g first order with
    MIL-F-8785C's Phi_p (time constant 4b/(pi V), variance
    0.1 pi^(7/3) 4^(-1/3) sigma_w^2 b^(-4/3) L_w^(-2/3)); q_g = (s/V)/(1 + 4b s/(pi V)) w_g
    and r_g = (s/V)/(1 + 3b s/(pi V)) v_g, ramp-invariant discretisations
    (exact for a w_g, v_g linear over the step). The sign of q_g and r_g
    (MIL-F-8785C's +-) is JSBSim's. Components are in turbulence axes (x along
    the mean wind); :class:`WindField` rotates them. The processes start from
    their stationary distribution (no build-up transient; q_g, r_g from 0,
    they settle within 4b/(pi V), a fraction of a second).

    The coefficients follow each member's airspeed V and altitude h: they are
    recomputed when V has moved by more than ``rtol_airspeed`` (relative) or h by
    more than ``atol_altitude_m`` since they were last computed. The laws are the
    kernels of :mod:`uav_jsbsim.model._jit_air`.

    Each member draws from its own numpy ``Generator(PCG64(seed))``, in blocks
    of ``block`` steps, so its sequence depends only on its seed.
    """

    def __init__(
        self,
        exceedance_index: int,
        w20_m_s: float,
        wingspan_m: float,
        seeds: tuple[int, ...] | list[int],
        *,
        block: int = 256,
        rtol_airspeed: float = 1e-2,
        atol_altitude_m: float = 0.5,
    ) -> None:
        self.seeds = tuple(int(s) for s in seeds)
        self.n = len(self.seeds)
        self.block = int(block)
        self.table = dryden_table(int(exceedance_index), w20_m_s, wingspan_m, rtol_airspeed, atol_altitude_m)
        #: the kernels' coefficients, the (V, h, dt) they hold for, the filters' states
        self.coef = np.zeros((N_COEF, 2, self.n))
        self.at = np.zeros((3, self.n))
        self.state = np.zeros((N_STATE, 2, self.n))
        self._started = False
        self.reset_generators()

    def _rows(self, values: np.ndarray) -> np.ndarray:
        """(n,) float64, C-contiguous and writable (a broadcast view is read-only): the signature the
        warm-up compiled."""
        return np.require(np.broadcast_to(np.asarray(values, dtype=float), (self.n,)), None, ["C", "W"])

    def reset_generators(self) -> None:
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in self.seeds]
        self._noise = np.empty((0, 6, self.n))
        self._i = 0

    def next_noise(self) -> np.ndarray:
        """(6, n) standard normals for this step (u, p, v1, w1, v2, w2), drawn in blocks per member."""
        if self._i >= self._noise.shape[0]:
            self._noise = np.stack([g.standard_normal((self.block, 6)) for g in self._rngs], axis=2)
            self._i = 0
        out = self._noise[self._i]
        self._i += 1
        return out

    def reset(
        self, airspeed_m_s: np.ndarray, altitude_m: np.ndarray, dt_s: float = 0.005
    ) -> tuple[np.ndarray, np.ndarray]:
        """Restart the generators; start from the stationary distribution; return the first sample.

        Second-order states z1' = -a z1 + n, z2' = z1 - a z2 (noise intensity pi) have the
        stationary covariance [[pi/(2a), pi/(4a^2)], [pi/(4a^2), pi/(4a^3)]]; u_g and p_g unit
        variance; q_g, r_g start at 0. Returns (uvw (N, 3), pqr (N, 3)) in turbulence axes.
        """
        self.reset_generators()
        v, alt = self._rows(airspeed_m_s), self._rows(altitude_m)
        _jit_air.dryden_coefficients(float(dt_s), v, alt, self.table, self.coef, self.at)
        nz = self.next_noise()
        a = 1.0 / self.coef[C_TAU2]
        l11 = np.sqrt(math.pi / (2 * a))
        l21 = math.pi / (4 * a * a) / l11
        l22 = np.sqrt(np.maximum(math.pi / (4 * a**3) - l21 * l21, 0.0))
        state = self.state
        state[:] = 0.0
        state[_jit_air.S_G1] = nz[0:2]
        state[_jit_air.S_Z1] = l11 * nz[2:4]
        state[_jit_air.S_Z2] = l21 * nz[2:4] + l22 * nz[4:6]
        vw = self.coef[C_GAIN2] * (
            (1.0 - math.sqrt(3.0)) * state[_jit_air.S_Z2] + self.coef[C_SQ3TAU] * state[_jit_air.S_Z1]
        )
        state[_jit_air.S_VW] = vw
        first = self.coef[C_GAIN1] * state[_jit_air.S_G1]
        self._started = True
        uvw = np.stack([first[0], vw[0], vw[1]], axis=1)
        pqr = np.stack([first[1], np.zeros(self.n), np.zeros(self.n)], axis=1)
        return uvw, pqr

    def step(
        self, dt_s: float, airspeed_m_s: np.ndarray, altitude_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt_s`` with the members' airspeeds and altitudes; return (uvw (N,3), pqr (N,3))."""
        if not self._started:
            raise RuntimeError("DrydenTurbulence.step before reset")
        v, alt = self._rows(airspeed_m_s), self._rows(altitude_m)
        out = np.empty((self.n, 6))
        _jit_air.dryden_step(
            float(dt_s), v, alt, self.table, self.coef, self.at, self.state, self.next_noise(), out
        )
        return out[:, :3].copy(), out[:, 3:].copy()


# --- The shared frozen field ------------------------------------------------------------------------


def shared_turbulence_field(
    config: AirConfig | None, *, wingspan_m: float, h_ref_m: float
) -> TurbulenceField | None:
    """The mission's shared turbulence field (:mod:`uav_jsbsim.model.turbulence_field`), or None
    when the members fly independent series, no turbulence or still air (``config`` None)."""
    if config is None or not config.shared_field:
        return None
    tb = config.wind.turbulence
    table = dryden_table(tb.exceedance_index, tb.w20_m_s, wingspan_m)
    return TurbulenceField(table, config.field_seed, h_ref_m=h_ref_m)


def field_advection_ned_m_s(config: AirConfig, x0: np.ndarray, h_ref_m: float) -> np.ndarray:
    """The mean wind the shared field moves with (NED, m/s): the steady wind, with its shear, at
    the members' mean height at the start (Taylor's hypothesis takes one advection velocity)."""
    height = h_ref_m - float(np.mean(x0[:, 2])) - config.ground_altitude_m
    return config.wind.steady_wind_at(np.array([height]))[0]


# --- The project's wind field ----------------------------------------------------------------------


class WindField:
    """The project's own air for N members: steady + shear + gusts + Dryden turbulence.

    An :class:`AirSource` for the twin backend. Gusts start on the step grid,
    at the first step time at or after ``start_s`` (as the JSBSim backend
    triggers them), when ``dt_s`` is given; at ``start_s`` exactly otherwise.
    (JSBSim's FGWinds also drops the last sample of a gust's decay, within
    (pi dt / (2 decay))^2 of the peak from zero; this field ends smoothly.)
    Turbulence axes: x along the steady wind (north in calm air), z down; its
    angular rates are turned into body axes with each member's attitude. One
    compiled call per sample (:func:`uav_jsbsim.model._jit_air.windfield_sample`).

    Parameters
    ----------
    config : the table, the member seeds, the ground altitude (m MSL)
    wingspan_m : the aircraft's span b (turbulence angular rates)
    h_ref_m : altitude above MSL of the mission frame's origin (z = 0), m
    dt_s : the step on which gusts are triggered (None: no quantisation)
    """

    def __init__(self, config: AirConfig, *, wingspan_m: float, h_ref_m: float, dt_s: float | None = None):
        self.config = config
        self.wind = config.wind
        self.n = config.n_members
        self.h_ref_m = float(h_ref_m)
        self.ground_altitude_m = float(config.ground_altitude_m)
        tb = self.wind.turbulence
        #: the shared frozen field (``wind.turbulence.field = "shared"``), or None
        self.shared = shared_turbulence_field(config, wingspan_m=wingspan_m, h_ref_m=h_ref_m)
        self.turbulence = (
            DrydenTurbulence(tb.exceedance_index, tb.w20_m_s, wingspan_m, config.member_seeds)
            if tb.enabled and self.shared is None
            else None
        )
        self._dt_s = dt_s
        self.field = self._field_row()
        #: per gust: t0, the end of its window, rise, hold, decay (s), peak air velocity (NED, m/s)
        rows = []
        for g in self.wind.gusts:
            t0 = g.start_s if dt_s is None else math.ceil(g.start_s / dt_s - 1e-9) * dt_s
            rows.append([t0, t0 + g.end_s - g.start_s, g.rise_s, g.hold_s, g.decay_s, *g.peak_ned_m_s])
        self.gust_rows = np.array(rows, dtype=np.float64).reshape(len(rows), 8)
        n = self.n
        self._still = np.zeros((3, 12)), np.zeros((N_COEF, 2, n)), np.zeros((3, n)), np.zeros((N_STATE, 2, n))
        self._still_noise = np.zeros((6, n))

    def _field_row(self) -> np.ndarray:
        """The field's kernel row (:data:`uav_jsbsim.model._jit_air.N_FIELD` entries)."""
        shear = self.wind.shear
        field = shear.row if shear is not None else np.zeros(N_FIELD)
        psi = self.wind.mean_heading_rad  # the turbulence's x axis
        field[_jit_air.F_H_REF], field[_jit_air.F_GROUND] = self.h_ref_m, self.ground_altitude_m
        field[_jit_air.F_STEADY_N : _jit_air.F_STEADY_D + 1] = self.wind.steady_ned_m_s
        field[_jit_air.F_TURBULENT] = 1.0 if self.turbulence is not None else 0.0
        field[_jit_air.F_COS], field[_jit_air.F_SIN] = math.cos(psi), math.sin(psi)
        return field

    def _turbulence_args(self) -> tuple:
        turb = self.turbulence
        if turb is None:
            return (*self._still, self._still_noise)
        if not turb._started:
            raise RuntimeError("WindField.sample before reset")
        return turb.table, turb.coef, turb.at, turb.state, turb.next_noise()

    def warm_up(self) -> None:
        """Compile (or load) the sampling kernel on copies: the field's state is untouched."""
        x = np.zeros((self.n, 12))
        x[:, 3] = 20.0
        if self.shared is not None:  # only the shared field's kernels are called
            self.shared.warm_up(x, self.field, self.gust_rows)
            _jit_air.mean_wind_rows(0.0, x, self.field.copy(), self.gust_rows, np.zeros((self.n, 3)))
            return
        field = self.field.copy()
        field[_jit_air.F_TURBULENT] = 1.0
        table, coef, at, state = (a.copy() for a in self._still)
        table[2, 1] = 1.0
        turbulence = (table, coef, at, state, self._still_noise)  # as _turbulence_args() hands them
        _jit_air.windfield_sample(0.005, x, field, self.gust_rows, *turbulence, np.empty((2, self.n, 3)))
        # the reset's kernels, with the argument types the reset passes
        out = np.zeros((2, self.n, 3))
        _jit_air.mean_wind_rows(0.0, x, field, self.gust_rows, out[0])
        v = np.full(self.n, 20.0)
        _jit_air.dryden_coefficients(0.005, v, v.copy(), table, coef, at)
        _jit_air.turbulence_to_ned(x, field, np.zeros((self.n, 6)), out)

    def mean_wind_ned(self, t_s: float, x: np.ndarray) -> np.ndarray:
        """(N, 3) steady + shear + gust wind (no turbulence) at time ``t_s`` for states ``x``."""
        out = np.empty((x.shape[0], 3))
        _jit_air.mean_wind_rows(
            float(t_s), np.ascontiguousarray(x, dtype=np.float64), self.field, self.gust_rows, out
        )
        return out

    def reset(self, x0: np.ndarray) -> AirSample:
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        self.field[_jit_air.F_T_PREV] = 0.0
        out = np.zeros((2, self.n, 3))
        if self.shared is not None:
            self.shared.reset(x0, field_advection_ned_m_s(self.config, x0, self.h_ref_m))
            self.shared.sample(0.0, x0, self.field, self.gust_rows, out)
            return AirSample(out[0], out[1])
        _jit_air.mean_wind_rows(0.0, x0, self.field, self.gust_rows, out[0])
        if self.turbulence is not None:
            uvw, pqr = self.turbulence.reset(x0[:, 3], self.h_ref_m - x0[:, 2], self._dt_s or 0.005)
            _jit_air.turbulence_to_ned(x0, self.field, np.ascontiguousarray(np.hstack([uvw, pqr])), out)
        return AirSample(out[0], out[1])

    def sample(self, step: int, t_s: float, x: np.ndarray) -> AirSample:
        if type(x) is not np.ndarray or x.dtype != np.float64 or not x.flags.c_contiguous:
            x = np.ascontiguousarray(x, dtype=np.float64)
        out = np.empty((2, x.shape[0], 3))
        if self.shared is not None:
            self.shared.sample(t_s, x, self.field, self.gust_rows, out)
        else:
            _jit_air.windfield_sample(
                float(t_s), x, self.field, self.gust_rows, *self._turbulence_args(), out
            )
        return AirSample(out[0], out[1])


class RecordedAir:
    """Replay of recorded air: step k gives ``wind_ned_m_s[k]`` and ``turbulence_pqr_rad_s[k]``.

    Arrays of shape (K + 1, N, 3): index 0 is the air at t = 0 (after the
    reset), index k the air after step k. E.g. what a JSBSim backend reports
    in ``wind_ned_m_s`` / ``turbulence_pqr_rad_s`` after its reset and each step.
    """

    def __init__(self, wind_ned_m_s: np.ndarray, turbulence_pqr_rad_s: np.ndarray) -> None:
        self.wind = np.asarray(wind_ned_m_s, dtype=float)
        self.pqr = np.asarray(turbulence_pqr_rad_s, dtype=float)
        if self.wind.ndim != 3 or self.wind.shape[2] != 3 or self.wind.shape != self.pqr.shape:
            raise ValueError("recorded air needs two arrays of shape (steps + 1, members, 3)")
        self.n = self.wind.shape[1]

    def reset(self, x0: np.ndarray) -> AirSample:
        return self.sample(0, 0.0, x0)

    def sample(self, step: int, t_s: float, x: np.ndarray) -> AirSample:
        if step >= self.wind.shape[0]:
            raise IndexError(f"recorded air has {self.wind.shape[0] - 1} steps; step {step} asked")
        return AirSample(self.wind[step].copy(), self.pqr[step].copy())
