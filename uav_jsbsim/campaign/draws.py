"""Seeds, random draws and the list of runs of a campaign.

Run ``i`` (``i = point x runs + draw``) gets the child ``i`` of
``numpy.random.SeedSequence(campaign_seed)`` -- the same as
``SeedSequence(campaign_seed).spawn(n)[i]`` for any ``n > i`` -- so its seed
and its draws depend only on the campaign seed and ``i``, never on the worker
count, the executor or the order runs finish in. From that child come

* the mission's ``seed`` (one 32-bit word of its state), for the seeded parts of
  the mission (turbulence), and
* a generator (its first spawned child) for the dispersions, drawn in file order.

Every run's mission is built and validated here, in the parent process, before
any run starts: a draw that the mission refuses stops the campaign with the
run, the field and the value.
"""

from __future__ import annotations

import copy
import itertools
import json
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from uav_jsbsim.campaign.spec import CampaignSpec, CampaignSpecError, Dispersion
from uav_jsbsim.config import ConfigError, apply_override, to_dict
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission, mission_from_dict

#: Aircraft override tables whose nominal values come from the aircraft file when the mission leaves them out.
OVERRIDE_TABLES = ("aircraft.truth_overrides", "aircraft.onboard_overrides")


def run_seed_sequence(campaign_seed: int, run: int) -> np.random.SeedSequence:
    """Child ``run`` of ``SeedSequence(campaign_seed)`` (built directly, without spawning the others)."""
    return np.random.SeedSequence(campaign_seed, spawn_key=(run,))


def run_seed(campaign_seed: int, run: int) -> int:
    """The mission seed of run ``run``: a 32-bit integer."""
    return int(run_seed_sequence(campaign_seed, run).generate_state(1, np.uint32)[0])


def run_rng(campaign_seed: int, run: int) -> np.random.Generator:
    """The generator of run ``run``'s dispersions (independent of its mission seed)."""
    return np.random.default_rng(run_seed_sequence(campaign_seed, run).spawn(1)[0])


# ----------------------------------------------------------------------------- one draw


@dataclass(frozen=True)
class ResolvedDispersion:
    """A dispersion at one sweep point: its nominal value and whether the field holds integers."""

    spec: Dispersion
    nominal: Any
    integer: bool

    def centre(self) -> Any:
        """A central value (the preflight flies it): nominal, mean, mid-range or the first choice."""
        d = self.spec
        if d.distribution == "choice":
            return d.values[0]
        if d.relative:
            return self._cast(self.nominal)  # d = 0 lies in every relative [low, high]
        if d.distribution == "uniform":
            return self._cast(0.5 * (d.low + d.high))
        mean = self.nominal if d.mean is None else d.mean
        if d.distribution == "truncnormal":
            mean = min(max(mean, d.low), d.high)
        return self._cast(mean)

    def _cast(self, v: float) -> Any:
        return round(v) if self.integer else float(v)

    def draw(self, rng: np.random.Generator) -> Any:
        """One value. Always consumes exactly one uniform (or one integer for choice) from ``rng``."""
        d = self.spec
        if d.distribution == "choice":
            return copy.deepcopy(d.values[int(rng.integers(len(d.values)))])
        u = float(rng.random())
        if d.relative:
            dev = _unit_draw(d.distribution, u, 0.0, d.sigma, d.low, d.high)
            return self._cast(self.nominal * (1.0 + dev))
        mean = self.nominal if d.mean is None else d.mean
        return self._cast(_unit_draw(d.distribution, u, mean, d.sigma, d.low, d.high))


def _unit_draw(dist: str, u: float, mean: float | None, sigma: float | None, low, high) -> float:
    """Inverse-CDF transform of one uniform ``u`` in [0, 1)."""
    from scipy.special import ndtr, ndtri

    if dist == "uniform":
        return low + (high - low) * u
    # The normal's inverse CDF at u = 0 is -inf: move u into the open interval.
    u = min(max(u, 1e-300), 1.0 - 2**-53)
    if dist == "normal":
        return mean + sigma * float(ndtri(u))
    lo, hi = ndtr((low - mean) / sigma), ndtr((high - mean) / sigma)
    x = mean + sigma * float(ndtri(lo + (hi - lo) * u))
    return min(max(x, low), high)  # the last ulp of the tails


# ----------------------------------------------------------------------------- fields in a mission dict


def _lookup(tree: Any, keys: list[str]) -> tuple[bool, Any]:
    node = tree
    for k in keys:
        if isinstance(node, dict) and k in node:
            node = node[k]
        elif isinstance(node, list) and k.isdigit() and int(k) < len(node):
            node = node[int(k)]
        else:
            return False, None
    return True, node


def assign(data: dict, field: str, value: Any, resolved: dict | None = None) -> None:
    """Set ``field`` in the mission dict like ``--set`` does.

    A list the path goes through but the file leaves out (``members.0.initial_position_m.1``
    with no ``initial_position_m`` in the file) is first copied from the validated
    mission ``resolved``, so one element of it can be set.
    """
    keys = field.split(".")
    if resolved is not None:
        node: Any = data
        for i, k in enumerate(keys[:-1]):
            if isinstance(node, dict) and k not in node:
                ok, full = _lookup(resolved, keys[: i + 1])
                if ok and isinstance(full, list):
                    node[k] = copy.deepcopy(full)
                else:
                    break
            ok, node = _lookup(node, [k])
            if not ok:
                break
    apply_override(data, keys, copy.deepcopy(value))


def _validate(data: dict, what: str) -> Mission:
    try:
        return mission_from_dict(data)
    # (ValueError, TypeError, KeyError: a law's own parameter check)
    except (ConfigError, UserError, ValueError, TypeError, KeyError) as exc:
        raise CampaignSpecError(f"{what}: the mission refuses it: {exc}") from exc


def _resolve_dispersion(d: Dispersion, resolved: dict, mission: Mission, where: str) -> ResolvedDispersion:
    keys = d.field.split(".")
    ok, nominal = _lookup(resolved, keys)
    table = ".".join(keys[:2])
    if table in OVERRIDE_TABLES and len(keys) == 3 and not ok:
        nominal = _aircraft_nominal(mission.aircraft.name, keys[2], where)
        ok = True
    if not ok:
        if d.distribution == "choice" or (not d.relative and d.distribution == "uniform"):
            return ResolvedDispersion(d, None, False)  # the mission's validation names a wrong field
        raise CampaignSpecError(
            f"{where}: the mission has no field {d.field} to take a nominal value from "
            "(check the spelling and list indices)"
        )
    if d.distribution == "choice":
        return ResolvedDispersion(d, nominal, False)
    if nominal is None:
        if d.relative or (d.distribution != "uniform" and d.mean is None):
            raise CampaignSpecError(
                f"{where}: {d.field} has no value in the mission (None: the mission works it out), "
                "so there is no nominal to centre on; give mean (normal/truncnormal) or use a uniform "
                "low/high, with relative = false"
            )
        return ResolvedDispersion(d, None, False)
    if isinstance(nominal, bool) or not isinstance(nominal, int | float):
        raise CampaignSpecError(
            f'{where}: {d.field} = {nominal!r} is not a number; only distribution = "choice" applies to it'
        )
    if d.relative and nominal == 0:
        raise CampaignSpecError(
            f"{where}: {d.field} is 0 in the mission, so a relative dispersion would never move it; "
            "use relative = false with an absolute sigma or low/high"
        )
    return ResolvedDispersion(d, nominal, isinstance(nominal, int))


def _aircraft_nominal(aircraft: str, name: str, where: str) -> float:
    from uav_jsbsim.model.params import load_params

    p = load_params(aircraft)
    if name in p.coef:
        return float(p.coef[name])
    numeric = {
        k: v for k, v in vars(p).items()
        if isinstance(v, int | float) and not isinstance(v, bool) and k not in p.coef
    }  # fmt: skip
    if name in numeric:
        return float(numeric[name])
    raise CampaignSpecError(
        f"{where}: {name} is not a parameter of aircraft '{aircraft}'; known: "
        f"{', '.join(sorted(numeric))}, and the coefficients {', '.join(sorted(p.coef))}"
    )


# ----------------------------------------------------------------------------- the runs


@dataclass(frozen=True)
class RunPlan:
    """One run: its index, seed, sweep point, the values it varies (column -> value) and its mission."""

    run: int
    seed: int
    point: int
    draw: int
    inputs: dict[str, Any]
    mission: Mission


@dataclass(frozen=True)
class Plan:
    """Every run of a campaign, the input columns and, per sweep point, the point's values."""

    runs: tuple[RunPlan, ...]
    input_columns: tuple[str, ...]
    #: per point: column -> swept value
    points: tuple[dict[str, Any], ...]
    #: per point: the dispersions resolved there (nominals)
    dispersions: tuple[tuple[ResolvedDispersion, ...], ...]
    #: per point: the mission with every dispersed field at its central value (the preflight flies these)
    central_missions: tuple[Mission, ...]


def sweep_column(spec: CampaignSpec, field: str) -> str:
    """Column name of a swept field (``nominal:<field>`` when the same field is also dispersed)."""
    dispersed = {d.field for d in spec.dispersions}
    return f"nominal:{field}" if field in dispersed else field


def input_columns(spec: CampaignSpec) -> tuple[str, ...]:
    cols = [sweep_column(spec, f) for ax in spec.sweeps for f in ax.fields]
    return tuple(cols + [d.field for d in spec.dispersions])


def _grid(spec: CampaignSpec) -> Iterable[dict[str, Any]]:
    """Sweep points in order: the last axis varies fastest."""
    for combo in itertools.product(*(ax.values for ax in spec.sweeps)):
        point: dict[str, Any] = {}
        for ax, values in zip(spec.sweeps, combo, strict=True):
            point.update(zip(ax.fields, values, strict=True))
        yield point


def _base_data(spec: CampaignSpec) -> dict:
    data = copy.deepcopy(spec.mission_data)
    data.pop("seed", None)  # the run's seed replaces it
    for fld, value in spec.fixed:
        try:
            assign(data, fld, value)
        except ConfigError as exc:
            raise CampaignSpecError(f"{spec.source.name}: set.{fld}: {exc}") from exc
    _validate(data, f"{spec.source.name}: the mission with [set]")
    return data


def plan(spec: CampaignSpec) -> Plan:
    """Build and validate every run's mission (see the module docstring).

    Raises
    ------
    CampaignSpecError
        For a field the mission does not have, a dispersion on a non-numeric
        field, a sweep value or a draw the mission refuses, naming it.
    """
    src = spec.source.name
    base = _base_data(spec)
    runs: list[RunPlan] = []
    points: list[dict[str, Any]] = []
    resolved_all: list[tuple[ResolvedDispersion, ...]] = []
    centrals: list[Mission] = []
    for p, point in enumerate(_grid(spec)):
        data_p = copy.deepcopy(base)
        for fld, value in point.items():
            try:
                assign(data_p, fld, value)
            except ConfigError as exc:
                raise CampaignSpecError(f"{src}: sweep field {fld}: {exc}") from exc
        what = f"{src}: sweep point {p} ({_describe(point)})" if point else f"{src}: the mission"
        mission_p = _validate(data_p, what)
        tree = to_dict(mission_p)
        rds = tuple(
            _resolve_dispersion(d, tree, mission_p, f"{src}: dispersion[{i}] at sweep point {p}")
            for i, d in enumerate(spec.dispersions)
        )
        central = copy.deepcopy(data_p)
        for rd in rds:
            assign(central, rd.spec.field, rd.centre(), tree)
        centrals.append(_validate(central, f"{what}, dispersed fields at their central values"))
        points.append({sweep_column(spec, f): v for f, v in point.items()})
        resolved_all.append(rds)
        for j in range(spec.runs):
            i = p * spec.runs + j
            k = j if spec.paired else i  # paired: draw j's numbers at every sweep point
            seed = run_seed(spec.seed, k)
            rng = run_rng(spec.seed, k)
            data = copy.deepcopy(data_p)
            inputs = dict(points[-1])
            for rd in rds:
                value = rd.draw(rng)
                assign(data, rd.spec.field, value, tree)
                inputs[rd.spec.field] = value
            data["seed"] = seed
            try:
                mission = mission_from_dict(data)
            except (ConfigError, UserError, ValueError, TypeError) as exc:
                drawn = ", ".join(f"{rd.spec.field} = {inputs[rd.spec.field]!r}" for rd in rds)
                raise CampaignSpecError(
                    f"{src}: run {i} (sweep point {p}, draw {j}) drew {drawn}, "
                    f"which the mission refuses: {exc}. "
                    "Bound the distribution (uniform or truncnormal) to values the mission accepts"
                ) from exc
            runs.append(RunPlan(i, seed, p, j, inputs, mission))
    return Plan(tuple(runs), input_columns(spec), tuple(points), tuple(resolved_all), tuple(centrals))


def _describe(point: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in point.items())
