"""The guidance's compiled evaluation (one kernel for the chain of laws) against the laws one by one.

Each shipped formation/swarm mission, under overrides that switch every law option the chain
encodes, is flown on a kinematic closed loop (the members follow their commanded body rates,
:func:`~uav_jsbsim.guidance.pipeline.kinematic_step`, in a steady wind where the mission tracks
the ground course) through waypoint switches and the obstacle, three times: with the compiled
evaluation, with the per-law kernels, and with the numpy code. Commands, diagnostics, targets, the
waypoint manager's records and the path preview must agree (to :data:`uav_jsbsim._jit.RTOL`).
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np
import pytest

from uav_jsbsim import _jit
from uav_jsbsim.guidance import _jit_evaluate, _jit_los, _jit_preview
from uav_jsbsim.guidance.pipeline import FormationGuidance, kinematic_step
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.assemble import assemble
from uav_jsbsim.sim.references import GuidanceLaws

CASES = [
    ("formation_obstacle.toml", []),
    ("formation_obstacle.toml", ["formation.obstacle_avoiders=leader", "guidance.switching=radius"]),
    ("formation_obstacle.toml", ["formation.obstacle_avoiders=all", "formation.follower_correction=rate"]),
    ("formation_obstacle.toml", ["formation.obstacle_avoiders=formation", "guidance.altitude_hold=true"]),
    ("formation_obstacle.toml", ["guidance.coordinated=false", "formation.slot_frame=heading"]),
    ("formation_wind.toml", []),
    ("formation_wind.toml", ["guidance.track=heading", "guidance.switching=plane"]),
    ("swarm.toml", []),
    ("swarm.toml", ["formation.repulsion_channel=throttle", "guidance.altitude_hold=true"]),
    ("waypoints.toml", []),
]


def _fly(mission, mode: str, steps: int = 160, dt_s: float = 1.0):
    """Guidance outputs along a kinematic closed loop; ``mode`` compiled | per_law | numpy."""
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    x = sim.x0.copy()
    laws = GuidanceLaws(mission)
    g = laws.guidance
    windy = g.los_params.track == "course" and not mission.wind.is_still
    wind = np.tile([2.5, -3.0, 0.2], (x.shape[0], 1)) if windy else None
    outputs = []
    saved = _jit.ENABLED
    try:
        _jit.ENABLED = mode != "numpy"
        if mode == "per_law":
            g._compiled = ((), None)
            g._compiled_evaluation = lambda: None
        for k in range(steps):
            t = k * dt_s
            out = g.step(t, x, wind)
            preview = g.preview_rates(t, x, 12, 0.02)
            outputs.append((out, preview, g.waypoints.snapshot(), g.altitude_hold.integral_m_s.copy()))
            x = kinematic_step(x, out.rates_rad_s, dt_s)
            if wind is not None:
                x[:, :3] += dt_s * wind
    finally:
        _jit.ENABLED = saved
    return outputs


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, what
    if a.dtype.kind == "f":
        np.testing.assert_allclose(a, b, rtol=_jit.RTOL, atol=1e-12, err_msg=what)
    else:
        np.testing.assert_array_equal(a, b, err_msg=what)


@pytest.mark.parametrize(("name", "overrides"), CASES, ids=[f"{n}:{','.join(o)}" for n, o in CASES])
def test_compiled_evaluation_equals_the_laws_one_by_one(name, overrides):
    mission = load_mission(name, overrides)
    runs = {mode: _fly(mission, mode) for mode in ("compiled", "per_law", "numpy")}
    switches = 0
    for k, ((oc, pc, wc, ic), (ol, pl, wl, il), (on, pn, wn, inn)) in enumerate(
        zip(*runs.values(), strict=True)
    ):
        for other, label in (((ol, pl, wl, il), "per-law kernels"), ((on, pn, wn, inn), "numpy")):
            o, p, w, integ = other
            _same(oc.rates_rad_s, o.rates_rad_s, f"rates, tick {k}, vs {label}")
            _same(oc.airspeed_m_s, o.airspeed_m_s, f"airspeed, tick {k}, vs {label}")
            _same(oc.target_ned_m, o.target_ned_m, f"target, tick {k}, vs {label}")
            _same(pc, p, f"preview, tick {k}, vs {label}")
            assert oc.diagnostics.keys() == o.diagnostics.keys()
            for key in oc.diagnostics:
                _same(oc.diagnostics[key], o.diagnostics[key], f"{key}, tick {k}, vs {label}")
            for field in ("index", "reached_time_s", "miss_distance_m", "closest_time_s", "leg_start"):
                _same(getattr(wc, field), getattr(w, field), f"waypoints.{field}, tick {k}, vs {label}")
            _same(ic, integ, f"altitude integrators, tick {k}, vs {label}")
        switches += int(np.any(wc.index != runs["compiled"][max(k - 1, 0)][2].index))
    assert switches > 0, "the flight passed no waypoint: the comparison covers too little"


def test_the_compiled_evaluation_is_used_for_the_shipped_missions():
    for name in ("formation_obstacle.toml", "formation_wind.toml", "swarm.toml", "waypoints.toml"):
        g = GuidanceLaws(load_mission(name)).guidance
        assert isinstance(g, FormationGuidance)
        assert g._compiled_evaluation() is not None, name


@pytest.mark.parametrize("module", [_jit_evaluate, _jit_preview, _jit_los], ids=lambda m: m.__name__)
def test_dependency_digest_is_current(module):
    # numba's cache watches only the file a kernel is defined in: these modules compile in the kernels
    # of others, so a change there must change DEPENDENCY_SHA256 (and with it the module's file)
    digest = hashlib.sha256()
    for dep in module.DEPENDENCIES:
        digest.update(Path(dep.__file__).read_bytes().replace(b"\r\n", b"\n"))
    want = digest.hexdigest()[:16]
    assert want == module.DEPENDENCY_SHA256, f"set {module.__name__}.DEPENDENCY_SHA256 = {want!r}"


def test_warm_up_changes_no_state():
    # Simulation.run warms the kernels up before the first tick: the flight must be the one without it
    from uav_jsbsim.sim.assemble import build_mission_controller

    mission = load_mission("formation_obstacle.toml", ["sim.backend=twin"])
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    x = sim.x0.copy()
    warm, cold = GuidanceLaws(mission).guidance, GuidanceLaws(mission).guidance
    warm.warm_up(0.0, x, None, 14, 0.02)
    backend = sim.backend
    c_warm, c_cold = build_mission_controller(mission, backend), build_mission_controller(mission, backend)
    for c in (c_warm, c_cold):
        c.reset(x.copy(), sim.u0)
    for k in range(60):
        t = 0.25 * k
        a, b = warm.step(t, x), cold.step(t, x)
        _same(a.rates_rad_s, b.rates_rad_s, f"rates after warm-up, tick {k}")
        _same(warm.preview_rates(t, x, 14, 0.02), cold.preview_rates(t, x, 14, 0.02), f"preview, tick {k}")
        ref = sim.references.reference
        ref.rates_rad_s[:] = warm.preview_rates(t, x, ref.rates_rad_s.shape[1] - 1, 0.02)
        ref.airspeed_m_s[:] = a.airspeed_m_s
        if k == 0:
            c_warm.warm_up(x, ref)
        (u_w, _), (u_c, _) = c_warm.step(t, x, ref), c_cold.step(t, x, ref)
        _same(u_w, u_c, f"command after warm-up, tick {k}")
        x = kinematic_step(x, a.rates_rad_s, 0.25)
