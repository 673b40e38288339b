"""Meta-test: every leaf field of :class:`Mission`, changed through ``--set``, changes the flight or
is refused (after python-control's keyword meta-tests).

Two nets. The assembled :class:`~uav_jsbsim.sim.loop.Simulation` is fingerprinted by walking its
object graph (backend, controller, references, checks, logger factory), so a setting accepted and
then dropped fails at once. But a field can be stored and never read by any law: so each accepted
change is also flown, a few seconds on the twin in a busy scenario (members off course and off their
slots, a waypoint and the obstacle close), and the flown trajectory (every state and command, all
64 bits) must differ. A field whose law cannot act in those seconds is listed in ACTS_ONLY_WHEN with
the condition it needs; nothing else may pass without changing the flight.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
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
    "sim.lat0_deg": "on the flat earth: where the replay files place the mission (test_export)",
    "sim.lon0_deg": "on the flat earth: where the replay files place the mission (test_export)",
    "logging.export": "the replay files written after the run (test_export_run)",
    "logging.flightgear_rate_hz": "the packet rate of logging.flightgear's stream (test_flightgear)",
    "sensors.model": "the log's meas_ columns (with estimation.kind = 'truth' the laws read the truth; "
    "test_sensing_fields flies every [sensors] and [estimation] field with the EKF on)",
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


#: Fields whose law does not act in the short busy flight below, each with the condition it needs
#: (reviewed by hand: a new field must change the flight or be added here with its reason).
ACTS_ONLY_WHEN = {
    "sim.duration_s": "the flight is cut to the busy scenario's own duration",
    "sim.ground_altitude_m": "a member at or below the ground (the crash check)",
    "sim.stop_when_done": "every member past its last waypoint",
    "sim.linger_s": "every member past its last waypoint",
    "sim.max_solver_failures": "that many consecutive failed MPC solves",
    "mpc.solver": "DAQP and OSQP agree to their tolerances on these well-posed QPs; the solver changes "
    "the controller's workspace (the fingerprint)",
    "mpc.solver_options": "a QP that needs the limit (the fingerprint shows the setting reaches OSQP/DAQP)",
    "mpc.rate_max_rad_s": "a predicted rate beyond the limit",
    "guidance.max_climb_rad": "an altitude error large enough to saturate the climb command",
    "guidance.kp_alt_rad_m": "an altitude error (the members fly level at their waypoints' height)",
    "guidance.ki_alt_rad_m_s": "a lasting altitude error",
    "guidance.min_speed_m_s": "a ground speed below it (strong head wind)",
    "guidance.track": "wind: heading and course differ only in wind",
    "guidance.lookahead_m": "switching = 'lookahead' (the waypoint manager's lookahead rule)",
    "formation.d0_m": "two members closer than d0 (repulsion)",
    "formation.d_max_m": "two members farther apart than d_max (attraction)",
    "formation.repulsion_channel": "repulsion acting (members closer than d0)",
    "formation.k_th_m_s": "repulsion acting (members closer than d0)",
    "formation.max_repulsion_m_s": "repulsion acting (members closer than d0)",
    "formation.k_rep_rad_s": "repulsion acting (members closer than d0)",
    "formation.max_repulsion_rad_s": "repulsion acting (members closer than d0)",
    "formation.enable_repulsion": "repulsion acting (members closer than d0)",
    "formation.k_attract_1_s": "attraction acting (members farther apart than d_max)",
    "formation.enable_attraction": "attraction acting (members farther apart than d_max)",
    "formation.align_radius_m": "a neighbour entering or leaving the radius",
    "formation.obstacle_trigger_m": "a member crossing the trigger distance",
    "formation.k_obs_rad_s": "a member within the obstacle trigger",
    "formation.max_obstacle_rad_s": "a member within the obstacle trigger",
    "formation.follower_obstacle_trigger_m": "a follower within it of the obstacle",
    "formation.max_along_m_s": "an along-track slot error that saturates the correction",
    "formation.k_cross_rad_s_m": "follower_correction = 'rate' (the base flies 'waypoint')",
    "formation.k_vert_rad_s_m": "follower_correction = 'rate' (the base flies 'waypoint')",
    "formation.max_cross_rad_s": "follower_correction = 'rate' (the base flies 'waypoint')",
    "formation.airspeed_min_m_s": "an airspeed command below it",
    "formation.airspeed_max_m_s": "an airspeed command above it",
    "reference.phi.shape": "never: 'constant' and 'step' are one signal (offset + amplitude from start_s)",
    "reference.theta.shape": "never: 'constant' and 'step' are one signal (offset + amplitude from start_s)",
    "reference.beta.shape": "a non-zero amplitude (the base holds beta = 0 whatever the shape)",
    "reference.beta.start_s": "a non-zero amplitude (the base holds beta = 0 from any start)",
    "members.0.name": "the log's member column and the plots' legends, not the flight",
    "members.1.name": "the log's member column and the plots' legends, not the flight",
    "logging.every_n_steps": "the log's rows (test_runner), not the flight",
    "logging.solve_time": "the log's columns (test_runner), not the flight",
}

#: The short, busy flight each accepted change is flown in (on the twin).
BUSY = {
    "formation": [
        "sim.duration_s=8.0",
        "obstacles.0.position_m=[330.0, 330.0, -50.0]",
        "members.0.initial_heading_rad=0.3",
        "members.1.initial_position_m=[20.0, 140.0, -40.0]",
        "members.1.initial_heading_rad=1.4",
        "members.0.waypoints_m=[[150.0, 150.0, -60.0], [3050.0, 3050.0, -50.0]]",
        "members.1.waypoints_m=[[150.0, 200.0, -50.0], [3050.0, 3100.0, -50.0]]",
    ],
    "rates": ["sim.duration_s=6.0"],
    "attitude": ["sim.duration_s=4.0"],
}

#: Fields that act only when something random is flown: tested on a turbulent mission below.
CONDITIONAL = {
    "seed": 'wind.turbulence={model = "milspec", severity = "moderate"}',
    # the servo's constants act with the servo only (the paper's surfaces are ideal)
    "aircraft.actuators.time_constant_s": "aircraft.actuators.model=first_order",
    "aircraft.actuators.rate_limit_deg_s": "aircraft.actuators.model=first_order",
}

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
def test_every_field_changes_the_flight_or_is_refused(baselines, flights, tmp_path, base, path, literal):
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
    if path in ACTS_ONLY_WHEN:
        return
    if path in ("members.0.waypoints_m", "members.1.waypoints_m", "obstacles.0.position_m") or any(
        p.startswith(f"{path}=") for p in BUSY[base]
    ):
        return  # the busy scenario sets these itself; the fingerprint above showed they are used
    flown = _flight(base, [f"{path}={literal}"])
    assert flown != flights[base], f"{path} = {literal} was accepted and stored but changed nothing flown"


def _flight(base: str, extra: list[str]) -> str:
    """Digest of every state and command of a short busy flight on the twin (all 64 bits)."""
    file, over = BASES[base]
    m = load_mission(file, [*over, *BUSY[base], "logging.solve_time=false", *extra])
    sim, _ = assemble(m, None, log_stream=io.StringIO())
    h = hashlib.sha256()
    step = sim.backend.step

    def recorded(u):
        x = step(u)
        h.update(np.ascontiguousarray(x).tobytes() + np.ascontiguousarray(u).tobytes())
        return x

    sim.backend.step = recorded
    out = sim.run()
    assert not out.traceback, out.traceback
    return f"{h.hexdigest()} {out.steps} {out.status.value}"


@pytest.fixture(scope="module")
def flights():
    return {base: _flight(base, []) for base in BASES}


def test_acts_only_when_lists_real_fields_only():
    paths = {p for _, p, _ in CASES}
    assert set(ACTS_ONLY_WHEN) <= paths


def test_the_busy_flight_sees_a_gain_change():
    """The net itself can catch: a law gain that acts in the busy seconds changes the digest."""
    a = _flight("formation", [])
    assert _flight("formation", ["guidance.k_n_1_s=0.55"]) != a
    assert _flight("formation", []) == a  # and the digest is deterministic
