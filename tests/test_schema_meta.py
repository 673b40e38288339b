"""Meta-test: every leaf field of :class:`Mission`, changed through ``--set``, changes the assembled
simulation or is refused (after python-control's keyword meta-tests).

The assembled :class:`~uav_jsbsim.sim.loop.Simulation` is fingerprinted by walking its object graph
(backend, controller, references, checks, logger factory; numbers, arrays, strings), so a setting that
is accepted and then ignored leaves the fingerprint unchanged and fails here.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import types
import typing
from typing import Any, Literal, get_args, get_origin, get_type_hints

import numpy as np
import pytest

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission, load_mission
from uav_jsbsim.sim.assemble import assemble

#: Fields that act after the flight (outputs), each with where that is shown.
POST_RUN = {
    "name": "summary.json 'mission' and the progress bar",
    "description": "documentation of the mission file (summary.json 'mission_resolved')",
    "logging.plots": "which PNG files are written (test_plots)",
    "compare.controllers": "the comparison runs of run_with_comparisons (test_missions_e2e attitude)",
    "formation.min_separation_m": "separation violations in metrics and plots, and start-point validation",
}


def _fingerprint(obj: Any) -> str:
    h = hashlib.sha256()
    seen: set[int] = set()
    alive: list[Any] = []  # keep walked objects alive, so no id is reused by a temporary

    def walk(o: Any, depth: int = 0) -> None:
        if depth > 40:
            return
        if o is None or isinstance(o, bool | int | float | str | bytes):
            h.update(repr(o).encode())
            return
        if isinstance(o, np.ndarray):
            h.update(str(o.dtype).encode() + str(o.shape).encode())
            h.update(np.ascontiguousarray(o).tobytes() if o.dtype != object else repr(o.tolist()).encode())
            return
        if isinstance(o, np.generic):
            h.update(repr(o.item()).encode())
            return
        if id(o) in seen:
            return
        seen.add(id(o))
        alive.append(o)
        if str(getattr(type(o), "__module__", "")).startswith("jsbsim"):
            h.update(type(o).__name__.encode())
            return
        if isinstance(o, types.ModuleType):
            # a module held as an attribute (the OSQP interface): its name; walking its globals would
            # reach sys.modules, i.e. whatever else is imported (numba's and llvmlite's internals)
            h.update(o.__name__.encode())
            return
        if isinstance(o, dict):
            for k in sorted(o, key=repr):
                h.update(repr(k).encode())
                walk(o[k], depth + 1)
            return
        if isinstance(o, list | tuple | set | frozenset):
            for v in o:
                walk(v, depth + 1)
            return
        if isinstance(o, functools.partial):
            walk(o.func, depth + 1)
            walk(o.keywords, depth + 1)
            return
        if isinstance(o, types.FunctionType | types.MethodType | types.BuiltinFunctionType | type):
            h.update(getattr(o, "__qualname__", repr(o)).encode())
            return
        h.update(type(o).__name__.encode())
        state = getattr(o, "__dict__", None)
        if state is None and hasattr(o, "__slots__"):
            state = {s: getattr(o, s, None) for s in o.__slots__}
        if isinstance(state, dict):
            walk({k: v for k, v in state.items() if k not in ("logger",)}, depth + 1)
            return
        # An extension object (a solver workspace): its type and its settings, never its address.
        h.update(type(o).__qualname__.encode())
        settings = getattr(o, "settings", None)
        if isinstance(settings, dict):
            walk(settings, depth + 1)

    walk(obj)
    return h.hexdigest()


def _leaves(cls: type, prefix: str, value: Any) -> list[tuple[str, Any, Any]]:
    """(dotted path, type, current value) of every leaf under ``value`` of dataclass ``cls``."""
    out = []
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp, v = hints[f.name], getattr(value, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            out += _leaves(tp, path + ".", v)
        elif get_origin(tp) is tuple and len(get_args(tp)) == 2 and dataclasses.is_dataclass(get_args(tp)[0]):
            for i, item in enumerate(v[:2]):
                out += _leaves(get_args(tp)[0], f"{path}.{i}.", item)
        elif get_origin(tp) in (typing.Union, types.UnionType) and any(
            dataclasses.is_dataclass(a) for a in get_args(tp)
        ):
            inner = next(a for a in get_args(tp) if dataclasses.is_dataclass(a))
            out.append((path, inner, v))
        else:
            out.append((path, tp, v))
    return out


def _perturb(path: str, tp: Any, v: Any) -> str | None:
    """A TOML literal for a changed, plausible value (None: nothing sensible to try)."""
    origin, args = get_origin(tp), get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None:
            non_none = [a for a in args if a is not type(None)]
            return _perturb(path, non_none[0], {float: 1.0, int: 1}.get(non_none[0], None))
        return _perturb(path, next(a for a in args if isinstance(v, get_origin(a) or a)), v)
    if dataclasses.is_dataclass(tp):  # a Signal
        return '{shape = "constant", amplitude = 21.0}'
    if origin is Literal:
        other = [a for a in args if a != v]
        return repr(other[0]).replace("'", '"') if other else None
    if tp is bool:
        return "false" if v else "true"
    if tp is int:
        return str((v or 0) + 1)
    if tp is float:
        return repr(v * 1.1 if v else 0.1)
    if tp is str:
        return {"mpc.solver": '"osqp"', "controller.kind": '"di"', "aircraft.name": '"nosuchplane"'}.get(
            path, f'"{v}x"'
        )
    if origin is tuple and args and args[-1] is not Ellipsis:
        return str([v[0] + 10.0, *v[1:]]) if v else None
    if origin is tuple:  # waypoints: move the first one
        return str([[w[0] + 10.0, *w[1:]] for w in v]) if v else None
    if origin is dict:
        return {
            "aircraft.truth_overrides": "{CL_alpha = 5.0}",
            "aircraft.onboard_overrides": "{CL_alpha = 5.0}",
            "controller.gains": None,
            "mpc.solver_options": "{iter_limit = 777}",
        }.get(path)
    return None


#: Fields that act only when something random is flown: tested on a turbulent mission below.
CONDITIONAL = {"seed": 'wind.turbulence={model = "milspec", severity = "moderate"}'}

BASES = {
    "formation": ("formation_obstacle.toml", ["sim.backend=twin", "logging.plots=false"]),
    "rates": ("rate_tracking.toml", ["sim.backend=twin"]),
    "attitude": ("attitude_hold.toml", ["sim.backend=twin", "controller.kind=attitude_di_mpc"]),
}


def _cases() -> list[tuple[str, str, str]]:
    cases = []
    for base, (file, over) in BASES.items():
        m = load_mission(file, over)
        for path, tp, v in _leaves(Mission, "", m):
            if base != "formation" and not path.startswith("reference."):
                continue
            if base == "formation" and path.startswith("reference."):
                continue
            lit = _perturb(path, tp, v)
            if lit is not None:
                cases.append((base, path, lit))
    return cases


CASES = _cases()


@pytest.fixture(scope="module")
def baselines(tmp_path_factory):
    out = {}
    for base, (file, over) in BASES.items():
        sim, _ = assemble(load_mission(file, over), tmp_path_factory.mktemp(base))
        out[base] = _fingerprint(sim)
    return out


def test_the_walk_covers_every_section():
    paths = {p for _, p, _ in CASES}
    for section in ("sim.", "controller.", "mpc.", "guidance.", "formation.", "members.1.", "obstacles.0.",
                    "logging.", "reference.p.", "reference.phi.", "aircraft."):  # fmt: skip
        assert any(p.startswith(section) for p in paths), section
    assert len(CASES) > 100


@pytest.mark.parametrize(("base", "path", "literal"), CASES, ids=[f"{b}:{p}" for b, p, _ in CASES])
def test_every_field_changes_the_simulation_or_is_refused(baselines, tmp_path, base, path, literal):
    file, over = BASES[base]
    try:
        m = load_mission(file, [*over, f"{path}={literal}"])
        sim, _ = assemble(m, tmp_path)
    except UserError:
        return  # refused, before anything flew
    if path in POST_RUN:
        return  # acts on the outputs; see POST_RUN for where
    if path in CONDITIONAL:
        extra = [CONDITIONAL[path]]
        a, _ = assemble(load_mission(file, [*over, *extra]), tmp_path / "a")
        b, _ = assemble(load_mission(file, [*over, *extra, f"{path}={literal}"]), tmp_path / "b")
        assert _fingerprint(a) != _fingerprint(b), f"{path} = {literal} changed nothing even with {extra}"
        return
    assert _fingerprint(sim) != baselines[base], f"{path} = {literal} was accepted but changed nothing"
