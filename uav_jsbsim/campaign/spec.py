"""Campaign specification files (TOML): which mission, what to sweep, what to draw, what counts as a pass.

A campaign flies one mission many times. Its file says::

    name = "waypoints_mc"                  # default: the file's stem
    mission = "../missions/waypoints.toml" # relative to this file (or a shipped mission's name)
    runs = 20                              # random draws per sweep point
    seed = 7                               # campaign seed (run i's seed depends on it and i only)
    keep_logs = "failures"                 # none | failures | all

    [set]                                  # fixed overrides, exactly as ``--set``
    "sim.duration_s" = 60.0

    [[sweep]]                              # a grid axis over any dotted mission field
    field = "members.0.airspeed_m_s"
    values = [20.0, 25.0, 30.0]

    [[dispersion]]                         # one random draw per run of one field
    field = "aircraft.truth_overrides.Cm_alpha"
    distribution = "normal"                # normal | uniform | truncnormal | choice
    sigma = 0.1
    relative = true

    [[criterion]]                          # a pass criterion on a runs.csv column
    name = "clearance"
    metric = "obstacle_margin_min_m"
    min = 0.0

    [report]
    heatmap = "ise_ratio_classical"        # metric drawn as a heatmap over a 2-D sweep

A variant of another campaign names it and says only what differs::

    extends = "formation_monte_carlo.toml" # relative to this file (or a shipped campaign's name)
    runs = 40                              # every top-level key given replaces the base's ...
    [set]                                  # ... except [set], merged field by field over the base's
    "controller.kind" = "indi_mpc"

The base's ``name`` is not inherited (the variant is named by its own file), and its
``mission`` stays relative to the base's file.

Everything is checked here, before any run: unknown keys, types, impossible
numbers, and the bounds that keep a campaign finite. Whether each field exists
in the mission, and what its nominal value is, is checked by
:mod:`uav_jsbsim.campaign.draws` against the mission itself.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uav_jsbsim.config import parse_override
from uav_jsbsim.errors import UserError

#: Most runs one campaign may hold (runs x sweep points). Every run's mission is
#: built and validated before the first run starts (about 1.5 ms each), and
#: runs.csv is rewritten once at the end; split larger studies into several campaigns.
MAX_TOTAL_RUNS = 20_000
#: Most values one sweep axis may hold.
MAX_SWEEP_VALUES = 1_000
#: Campaign seeds are non-negative integers below this (numpy's SeedSequence takes any such int).
MAX_SEED = 2**63

Distribution = Literal["normal", "uniform", "truncnormal", "choice"]
DISTRIBUTIONS: tuple[str, ...] = ("normal", "uniform", "truncnormal", "choice")
KEEP_LOGS: tuple[str, ...] = ("none", "failures", "all")
#: Fields a campaign owns: the run's seed comes from the campaign seed.
RESERVED_FIELDS = ("seed",)


class CampaignSpecError(UserError):
    """A campaign file (or an option of the ``campaign`` command) that cannot be flown."""


@dataclass(frozen=True)
class SweepAxis:
    """One grid axis: ``fields`` take ``values[k]`` together (one field, or several zipped)."""

    fields: tuple[str, ...]
    #: one tuple per grid value, holding one value per field
    values: tuple[tuple[Any, ...], ...]

    @property
    def label(self) -> str:
        return ", ".join(self.fields)


@dataclass(frozen=True)
class Dispersion:
    """One random draw per run of a numeric mission field (or a pick among ``values``).

    With ``relative = false`` the draw is the value itself: ``normal`` has mean
    ``mean`` (default: the nominal value of the field at the run's sweep point)
    and standard deviation ``sigma``; ``uniform`` is uniform on ``[low, high]``;
    ``truncnormal`` is the normal truncated to ``[low, high]``; ``choice`` picks
    one of ``values`` with equal probability. With ``relative = true``,
    ``sigma``, ``low`` and ``high`` are fractions of the nominal value ``x0``
    and the draw is ``x0 (1 + d)`` with ``d`` normal(0, sigma), uniform on
    ``[low, high]`` or their truncation (so ``low = -0.1, high = 0.1`` is
    +-10 %).
    """

    field: str
    distribution: Distribution
    relative: bool = False
    sigma: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    values: tuple[Any, ...] | None = None


@dataclass(frozen=True)
class Criterion:
    """A run passes when it completed and ``min <= runs.csv[metric] <= max`` (each bound optional)."""

    name: str
    metric: str
    min: float | None = None
    max: float | None = None
    description: str = ""

    def passes(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)

    def text(self) -> str:
        """``0 <= obstacle_margin_min_m``-style condition."""
        if self.min is not None and self.max is not None:
            return f"{self.min:g} <= {self.metric} <= {self.max:g}"
        if self.min is not None:
            return f"{self.metric} >= {self.min:g}"
        return f"{self.metric} <= {self.max:g}"


@dataclass(frozen=True)
class ReportSettings:
    """``[report]``: what the report draws and how wide its intervals are."""

    #: metric drawn over the grid of a two-axis sweep (default: the pass rate of every criterion)
    heatmap: str | None = None
    #: confidence level of the Wilson intervals
    confidence: float = 0.95
    #: percentiles of each metric in campaign.json and report.md
    percentiles: tuple[float, ...] = (5.0, 25.0, 50.0, 75.0, 95.0)


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed, checked campaign file (the mission fields are checked by :func:`~.draws.plan`)."""

    name: str
    #: the spec file (absolute), for messages and relative paths
    source: Path
    mission_path: Path
    #: the mission file parsed (plain TOML dict), before any override
    mission_data: dict[str, Any]
    runs: int = 1
    seed: int = 0
    description: str = ""
    keep_logs: Literal["none", "failures", "all"] = "none"
    #: dotted field -> value, in file order, then the command line's --set
    fixed: tuple[tuple[str, Any], ...] = ()
    sweeps: tuple[SweepAxis, ...] = ()
    dispersions: tuple[Dispersion, ...] = ()
    #: explicit criteria; empty = the documented defaults for the mission (see rows.default_criteria)
    criteria: tuple[Criterion, ...] = ()
    report: ReportSettings = field(default_factory=ReportSettings)
    #: True: draw j is the same at every sweep point (the same dispersion and mission seed, a
    #: paired comparison), and the runs are flown draw by draw so a stopped campaign holds pairs
    paired: bool = False

    @property
    def n_points(self) -> int:
        return math.prod(len(ax.values) for ax in self.sweeps)

    @property
    def n_runs(self) -> int:
        return self.runs * self.n_points

    def resolved(self) -> dict[str, Any]:
        """Plain JSON-friendly form: what campaign.json records and ``--resume`` compares."""
        return {
            "name": self.name,
            "description": self.description,
            "source": str(self.source),
            "mission": str(self.mission_path),
            "mission_data": self.mission_data,
            "runs": self.runs,
            "seed": self.seed,
            "keep_logs": self.keep_logs,
            **({"paired": True} if self.paired else {}),
            "set": {k: v for k, v in self.fixed},
            "sweep": [{"fields": list(a.fields), "values": [list(v) for v in a.values]} for a in self.sweeps],
            "dispersion": [
                {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.__dict__.items() if v is not None}
                for d in self.dispersions
            ],
            "criterion": [
                {k: v for k, v in c.__dict__.items() if v not in (None, "")} for c in self.criteria
            ],
            "report": {**self.report.__dict__, "percentiles": list(self.report.percentiles)},
            "total_runs": self.n_runs,
        }


# ----------------------------------------------------------------------------- parsing helpers


def _err(src: Path, what: str) -> CampaignSpecError:
    """The error naming the campaign file ``src`` and what is wrong in it."""
    return CampaignSpecError(f"{src.name}: {what}")


def _check_keys(table: Any, known: tuple[str, ...], where: str, src: Path) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _err(src, f"{where} must be a table, got {table!r}")
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise _err(
            src, f"unknown key {where + '.' if where else ''}{unknown[0]}; known keys: {', '.join(known)}"
        )
    return table


def _number(value: Any, where: str, src: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _err(src, f"{where} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _err(src, f"{where} must be finite, got {value!r}")
    return v


def _whole(value: Any, where: str, src: Path, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _err(src, f"{where} must be a whole number, got {value!r}")
    if not lo <= value <= hi:
        raise _err(src, f"{where} must be within [{lo}, {hi}], got {value}")
    return value


def _string(value: Any, where: str, src: Path) -> str:
    if not isinstance(value, str):
        raise _err(src, f"{where} must be a string, got {value!r}")
    return value


def _one_of(value: Any, options: tuple[str, ...], where: str, src: Path) -> Any:
    if value not in options:
        raise _err(src, f"{where} = {value!r}; use one of {', '.join(options)}")
    return value


def _field_path(value: Any, where: str, src: Path) -> str:
    text = _string(value, where, src).strip()
    if not text or any(not part or part != part.strip() for part in text.split(".")):
        raise _err(src, f"{where} = {value!r} must be a dotted mission field, e.g. members.0.airspeed_m_s")
    if text.split(".")[0] in RESERVED_FIELDS:
        raise _err(
            src,
            f"{where} = {text!r}: each run's seed is derived from the campaign seed; "
            "set the campaign's top-level seed instead",
        )
    return text


def _flatten_set(table: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``[set]`` entries as (dotted field, value).

    A key holding a dot (``"sim.duration_s" = 1``) is one field and its value is
    used whole; a bare key whose value is a table (``sim.duration_s = 1`` in
    TOML is ``{"sim": {"duration_s": 1}}``) is walked into, so both spellings mean the same.
    """
    out = []
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and "." not in k and v:
            out.extend(_flatten_set(v, path + "."))
        else:
            out.append((path, v))
    return out


def _canon(v: Any) -> str:
    return json.dumps(v, sort_keys=True)


def _overlaps(a: str, b: str) -> bool:
    pa, pb = a.split("."), b.split(".")
    n = min(len(pa), len(pb))
    return pa[:n] == pb[:n]


# ----------------------------------------------------------------------------- sections

_TOP_KEYS = (
    "name", "description", "mission", "runs", "seed", "keep_logs", "paired",
    "set", "sweep", "dispersion", "criterion", "report",
)  # fmt: skip
_SWEEP_KEYS = ("field", "fields", "values")
_DISP_KEYS = ("field", "distribution", "relative", "sigma", "low", "high", "mean", "values")
_CRIT_KEYS = ("name", "metric", "min", "max", "description")
_REPORT_KEYS = ("heatmap", "confidence", "percentiles")
#: Which parameters each distribution takes (absolute form; relative never takes mean or values).
_DIST_PARAMS = {
    "normal": {"sigma", "mean"},
    "uniform": {"low", "high"},
    "truncnormal": {"sigma", "mean", "low", "high"},
    "choice": {"values"},
}


def _sweep(i: int, table: Any, src: Path) -> SweepAxis:
    where = f"sweep[{i}]"
    t = _check_keys(table, _SWEEP_KEYS, where, src)
    if ("field" in t) == ("fields" in t):
        raise _err(src, f'{where} needs either field = "..." or fields = [...] (not both)')
    if "field" in t:
        fields = (_field_path(t["field"], f"{where}.field", src),)
    else:
        raw = t["fields"]
        if not isinstance(raw, list) or not raw:
            raise _err(src, f"{where}.fields must be a non-empty list of dotted fields")
        fields = tuple(_field_path(f, f"{where}.fields[{k}]", src) for k, f in enumerate(raw))
    if "values" not in t:
        raise _err(src, f"{where}.values is missing; give the list of values to sweep")
    values = t["values"]
    if not isinstance(values, list) or not values:
        raise _err(src, f"{where}.values must be a non-empty list, got {values!r}")
    if len(values) > MAX_SWEEP_VALUES:
        raise _err(src, f"{where}.values has {len(values)} entries; at most {MAX_SWEEP_VALUES}")
    rows: list[tuple[Any, ...]] = []
    for k, v in enumerate(values):
        if len(fields) > 1 and (not isinstance(v, list) or len(v) != len(fields)):
            raise _err(
                src, f"{where}.values[{k}] must be a list of {len(fields)} values (one per field), got {v!r}"
            )
        rows.append(tuple(v) if len(fields) > 1 else (v,))
        if any(isinstance(x, float) and not math.isfinite(x) for x in rows[-1]):
            raise _err(src, f"{where}.values[{k}] must be finite, got {v!r}")
    canon = [_canon(list(row)) for row in rows]
    dup = next((k for k, c in enumerate(canon) if c in canon[:k]), None)
    if dup is not None:
        raise _err(src, f"{where}.values[{dup}] = {values[dup]!r} repeats an earlier value")
    return SweepAxis(fields, tuple(rows))


def _dispersion(i: int, table: Any, src: Path) -> Dispersion:
    where = f"dispersion[{i}]"
    t = _check_keys(table, _DISP_KEYS, where, src)
    if "field" not in t:
        raise _err(src, f"{where}.field is missing")
    fld = _field_path(t["field"], f"{where}.field", src)
    dist = _one_of(t.get("distribution"), DISTRIBUTIONS, f"{where}.distribution", src)
    relative = t.get("relative", False)
    if not isinstance(relative, bool):
        raise _err(src, f"{where}.relative must be true or false, got {relative!r}")
    allowed = _DIST_PARAMS[dist] - ({"mean"} if relative else set())
    given = set(t) - {"field", "distribution", "relative"}
    extra = sorted(given - allowed)
    if extra:
        hint = (
            " (a relative dispersion is centred on the nominal value)"
            if extra[0] == "mean" and relative
            else ""
        )
        raise _err(
            src,
            f"{where}.{extra[0]} does not apply to a {'relative ' if relative else ''}{dist} "
            f"distribution{hint}; it takes {', '.join(sorted(allowed))}",
        )
    if dist == "choice":
        if relative:
            raise _err(src, f"{where}: a choice picks values; it cannot be relative")
        vals = t.get("values")
        if not isinstance(vals, list) or not vals:
            raise _err(src, f"{where}.values must be a non-empty list of values to pick from")
        return Dispersion(fld, dist, values=tuple(vals))
    p: dict[str, float | None] = {k: None for k in ("sigma", "low", "high", "mean")}
    for k in allowed:
        if k in t:
            p[k] = _number(t[k], f"{where}.{k}", src)
    if dist in ("normal", "truncnormal"):
        if p["sigma"] is None:
            raise _err(src, f"{where}.sigma is missing; a {dist} distribution needs it")
        if p["sigma"] <= 0:
            raise _err(src, f"{where}.sigma must be > 0, got {p['sigma']:g}")
    if dist in ("uniform", "truncnormal"):
        for k in ("low", "high"):
            if p[k] is None:
                raise _err(src, f"{where}.{k} is missing; a {dist} distribution needs low and high")
        if not p["low"] < p["high"]:
            raise _err(src, f"{where}: low ({p['low']:g}) must be below high ({p['high']:g})")
        if relative and not (-1.0 < p["low"] <= 0.0 <= p["high"]):
            raise _err(
                src,
                f"{where}: relative low/high are fractions of the nominal value added to it "
                f"(value = nominal x (1 + d)); they must satisfy -1 < low <= 0 <= high, got "
                f"[{p['low']:g}, {p['high']:g}]. For +-10 % write low = -0.1, high = 0.1; "
                "for absolute values write relative = false",
            )
    if dist == "truncnormal":
        from scipy.special import ndtr

        centre = 0.0 if relative else p["mean"]
        if centre is not None:
            mass = ndtr((p["high"] - centre) / p["sigma"]) - ndtr((p["low"] - centre) / p["sigma"])
            if mass < 1e-9:
                raise _err(
                    src,
                    f"{where}: [low, high] holds almost none of the normal's probability "
                    f"({mass:.1e}); widen the bounds or move the mean",
                )
    return Dispersion(fld, dist, relative=relative, **p)


def _criterion(i: int, table: Any, src: Path) -> Criterion:
    where = f"criterion[{i}]"
    t = _check_keys(table, _CRIT_KEYS, where, src)
    for k in ("name", "metric"):
        if k not in t:
            raise _err(src, f"{where}.{k} is missing")
    name = _string(t["name"], f"{where}.name", src).strip()
    if not name or not all(c.isalnum() or c in "_-." for c in name):
        raise _err(src, f"{where}.name = {t['name']!r}: use letters, digits, '_', '-', '.'")
    metric = _string(t["metric"], f"{where}.metric", src)
    lo = _number(t["min"], f"{where}.min", src) if "min" in t else None
    hi = _number(t["max"], f"{where}.max", src) if "max" in t else None
    if lo is None and hi is None:
        raise _err(src, f"{where} needs min, max or both (pass when min <= {metric} <= max)")
    if lo is not None and hi is not None and not lo < hi:
        raise _err(src, f"{where}: min ({lo:g}) must be below max ({hi:g})")
    desc = _string(t.get("description", ""), f"{where}.description", src)
    return Criterion(name, metric, lo, hi, desc)


def _report(table: Any, src: Path) -> ReportSettings:
    t = _check_keys(table, _REPORT_KEYS, "report", src)
    heat = _string(t["heatmap"], "report.heatmap", src) if "heatmap" in t else None
    conf = _number(t.get("confidence", 0.95), "report.confidence", src)
    if not 0.5 <= conf <= 0.9999:
        raise _err(src, f"report.confidence must be within [0.5, 0.9999], got {conf:g}")
    pct = t.get("percentiles", [5.0, 25.0, 50.0, 75.0, 95.0])
    if not isinstance(pct, list) or not pct:
        raise _err(src, "report.percentiles must be a non-empty list of numbers in [0, 100]")
    pcts = tuple(_number(p, f"report.percentiles[{k}]", src) for k, p in enumerate(pct))
    if any(not 0 <= p <= 100 for p in pcts) or list(pcts) != sorted(set(pcts)):
        raise _err(src, f"report.percentiles must rise strictly within [0, 100], got {pct}")
    return ReportSettings(heat, conf, pcts)


def _resolve_mission_path(text: str, src: Path) -> Path:
    p = Path(text).expanduser()
    cand = p if p.is_absolute() else (src.parent / p)
    if cand.is_file():
        return cand.resolve()
    from uav_jsbsim.paths import missions_dir

    shipped = missions_dir() / p.name
    if shipped.is_file() and len(p.parts) <= 2:
        return shipped.resolve()
    known = ", ".join(sorted(q.name for q in missions_dir().glob("*.toml")))
    raise _err(
        src,
        f"mission = {text!r}: no file {cand} (paths are relative to the campaign file; "
        f"shipped missions: {known})",
    )


def campaign_from_dict(
    data: dict[str, Any], source: str | Path, overrides: tuple[str, ...] = ()
) -> CampaignSpec:
    """Check a parsed campaign table; ``overrides`` (``key=value``) are appended to ``[set]``.

    Raises
    ------
    CampaignSpecError
        Naming the file and the key, with what would be accepted.
    """
    src = Path(source).resolve()
    t = _check_keys(data, _TOP_KEYS, "", src)
    if "mission" not in t:
        raise _err(
            src, 'mission is missing; name the mission file, e.g. mission = "../missions/waypoints.toml"'
        )
    mission_path = _resolve_mission_path(_string(t["mission"], "mission", src), src)
    try:
        mission_data = tomllib.loads(mission_path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CampaignSpecError(f"{mission_path}: not valid TOML ({exc})") from exc
    name = _string(t.get("name", src.stem), "name", src)
    if not name or not all(c.isalnum() or c in "_-." for c in name):
        raise _err(src, f"name = {name!r}: use letters, digits, '_', '-', '.'")
    runs = _whole(t.get("runs", 1), "runs", src, 1, MAX_TOTAL_RUNS)
    seed = _whole(t.get("seed", 0), "seed", src, 0, MAX_SEED - 1)
    keep = _one_of(t.get("keep_logs", "none"), KEEP_LOGS, "keep_logs", src)
    fixed_table = t.get("set", {})
    if not isinstance(fixed_table, dict):
        raise _err(src, f"set must be a table of field = value, got {fixed_table!r}")
    fixed = [(_field_path(k, f"set.{k!s}", src), v) for k, v in _flatten_set(fixed_table)]
    for text in overrides:
        keys, value = parse_override(text)
        fixed.append((_field_path(".".join(keys), f"--set {text}", src), value))
    for key in ("sweep", "dispersion", "criterion"):
        if key in t and not (isinstance(t[key], list) and all(isinstance(x, dict) for x in t[key])):
            raise _err(src, f"{key} must be written as [[{key}]] tables")
    sweeps = tuple(_sweep(i, s, src) for i, s in enumerate(t.get("sweep", [])))
    disps = tuple(_dispersion(i, d, src) for i, d in enumerate(t.get("dispersion", [])))
    crits = tuple(_criterion(i, c, src) for i, c in enumerate(t.get("criterion", [])))
    names = [c.name for c in crits]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise _err(src, f"two criteria are named {dup!r}; names must be unique")
    report = _report(t.get("report", {}), src)
    paired = t.get("paired", False)
    if not isinstance(paired, bool):
        raise _err(src, f"paired = {paired!r}; use true or false")
    _check_overlaps(sweeps, disps, fixed, src)
    spec = CampaignSpec(
        name=name, source=src, mission_path=mission_path, mission_data=mission_data, runs=runs, seed=seed,
        description=_string(t.get("description", ""), "description", src), keep_logs=keep,
        fixed=tuple(fixed), sweeps=sweeps, dispersions=disps, criteria=crits, report=report, paired=paired,
    )  # fmt: skip
    if spec.n_runs > MAX_TOTAL_RUNS:
        raise _err(
            src,
            f"runs x sweep points = {runs} x {spec.n_points} = {spec.n_runs} runs; at most "
            f"{MAX_TOTAL_RUNS} per campaign (fewer runs or values, or split the study)",
        )
    if report.heatmap is not None and len(sweeps) != 2:
        raise _err(
            src, f"report.heatmap draws a two-axis sweep; this campaign has {len(sweeps)} [[sweep]] axes"
        )
    return spec


def _check_overlaps(
    sweeps: tuple[SweepAxis, ...], disps: tuple[Dispersion, ...], fixed: list[tuple[str, Any]], src: Path
) -> None:
    owners = [(f, f"sweep[{i}]") for i, ax in enumerate(sweeps) for f in ax.fields]
    owners += [(d.field, f"dispersion[{i}]") for i, d in enumerate(disps)]
    for (fa, wa), (fb, wb) in itertools.combinations(owners, 2):
        if _overlaps(fa, fb) and not (wa.startswith("sweep") and wb.startswith("dispersion")):
            raise _err(src, f"{wb} field {fb!r} overlaps {wa} field {fa!r}; each field may vary in one place")
    swept = {f for ax in sweeps for f in ax.fields}
    for k, _ in fixed:
        for f in swept:
            if _overlaps(k, f):
                raise _err(
                    src,
                    f"set.{k} is also swept ({f}); the sweep would override it, so remove it from [set]",
                )


def shipped_campaigns_dir() -> Path | None:
    """Folder of the shipped campaign files (installed package, or the source checkout's campaigns/)."""
    pkg = Path(__file__).resolve().parents[1]
    for d in (pkg / "campaigns", pkg.parent / "campaigns"):
        if d.is_dir():
            return d
    return None  # pragma: no cover - a broken install


def load_campaign(path: str | Path, overrides: tuple[str, ...] | list[str] = ()) -> CampaignSpec:
    """Read and check a campaign TOML file (see the module docstring for the format).

    A bare name such as ``envelope_attitude.toml`` that is not a file here is
    looked up among the shipped campaigns.
    """
    p = Path(path).expanduser()
    shipped = shipped_campaigns_dir()
    if not p.is_file() and shipped is not None and len(p.parts) <= 2 and (shipped / p.name).is_file():
        p = shipped / p.name
    if not p.is_file():
        known = ", ".join(sorted(q.name for q in shipped.glob("*.toml"))) if shipped else "none"
        raise CampaignSpecError(f"campaign file {p} does not exist (shipped campaigns: {known})")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CampaignSpecError(f"{p}: not valid TOML ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise CampaignSpecError(f"{p}: not a text file ({exc})") from exc
    return campaign_from_dict(_with_base(data, p, ()), p, tuple(overrides))


#: Deepest chain of ``extends`` followed (a variant of a variant of ...).
MAX_EXTENDS_DEPTH = 8


def _with_base(data: dict[str, Any], src: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """``data`` laid over the campaign its ``extends`` names (see the module docstring)."""
    if "extends" not in data:
        return data
    ref = data["extends"]
    if not isinstance(ref, str) or not ref:
        raise _err(src, f'extends = {ref!r}; name a campaign file, e.g. extends = "x.toml"')
    here = src.resolve()
    if here in chain or len(chain) >= MAX_EXTENDS_DEPTH:
        names = " -> ".join(q.name for q in (*chain, here))
        raise _err(src, f"extends makes a loop or a chain deeper than {MAX_EXTENDS_DEPTH}: {names}")
    base_path = Path(ref).expanduser()
    if not base_path.is_absolute():
        base_path = src.parent / base_path
    shipped = shipped_campaigns_dir()
    if not base_path.is_file() and shipped is not None and (shipped / Path(ref).name).is_file():
        base_path = shipped / Path(ref).name
    if not base_path.is_file():
        raise _err(src, f"extends = {ref!r}: no such campaign file next to this one or shipped")
    try:
        base = tomllib.loads(base_path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CampaignSpecError(f"{base_path}: not a valid campaign TOML ({exc})") from exc
    base = _with_base(base, base_path, (*chain, here))
    merged = {k: v for k, v in base.items() if k != "name"}
    if isinstance(base.get("mission"), str):
        # the base's mission is relative to the base's file, not to this one
        merged["mission"] = str(_resolve_mission_path(base["mission"], base_path.resolve()))
    for key, value in data.items():
        if key == "extends":
            continue
        if key == "set" and isinstance(value, dict) and isinstance(merged.get("set"), dict):
            merged["set"] = dict(_flatten_set(merged["set"])) | dict(_flatten_set(value))
        else:
            merged[key] = value
    return merged
