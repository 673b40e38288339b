"""Closed-loop cost of the c172p formation on JSBSim, as a multiple of raw JSBSim stepping of the c172p.

What is measured: the run loop (:meth:`uav_jsbsim.sim.loop.Simulation.run`, the log written to
memory) of ``missions/formation_c172p.toml``'s first ``--duration`` seconds (two of JSBSim's own
c172p, INDI + MPC with the control effectiveness identified on the FDM, guidance and the
formation laws), per member-step; and the baseline: raw stepping of two bare ``FGFDMExec`` of the
same c172p (loaded and trimmed by FGTrim as the backend does, four writes of the FCS inputs and
``run()`` per member-step, no read-back). Each repetition's closed loop is divided by the mean
of the raw stepping measured just before and just after it (a paired ratio: a slow spell of the
shared machine hits both), and the median over ``--reps`` repetitions is printed. CPU time of
this process (``time.process_time``). The c172p's JSBSim model (a piston engine, a propeller,
ground reactions, tables) costs more per step than the project's parametric Aerosonde, so the
same closed loop is a smaller multiple of it.

    python -m benchmarks.bench_fleet [--duration 20] [--reps 3]
"""

from __future__ import annotations

import argparse
import io
import statistics
import time
from pathlib import Path

MISSION = Path(__file__).resolve().parent.parent / "missions" / "formation_c172p.toml"
RAW_STEPS = 4000


def raw_fdms(n: int, dt_s: float):
    """``n`` trimmed c172p executives (the backend's configuration) and their FCS input nodes."""
    from uav_jsbsim.backends.fleet import trim_in_place
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, create_fdm, fleet_adapter
    from uav_jsbsim.model.aircraft_source import resolve_aircraft

    fleet = fleet_adapter(resolve_aircraft("c172p"))
    out = []
    for _ in range(n):
        fdm = create_fdm("c172p", dt_s, EarthOptions(h_ref_m=1150.0))
        fdm["ic/h-sl-ft"], fdm["ic/vt-fps"] = 1150.0 / 0.3048, 45.0 / 0.3048
        fdm.run_ic()
        fleet.start(fdm)
        trim_in_place(fdm, fleet)
        pm = fdm.get_property_manager()
        names = (
            "fcs/aileron-cmd-norm",
            "fcs/elevator-cmd-norm",
            "fcs/rudder-cmd-norm",
            "fcs/throttle-cmd-norm",
        )
        nodes = [pm.get_node(p) for p in names]
        out.append((fdm.run, [nd.set_double_value for nd in nodes], [nd.get_double_value() for nd in nodes]))
    return out


def raw_us_per_member_step(fdms, steps: int) -> float:
    t0 = time.process_time()
    for _ in range(steps):
        for run, setters, values in fdms:
            for s, v in zip(setters, values, strict=True):
                s(v)
            run()
    return (time.process_time() - t0) / (steps * len(fdms)) * 1e6


def closed_us_per_member_step(duration_s: float) -> tuple[float, float]:
    """(us per member-step of the run loop, real-time factor) of the mission's first ``duration_s``."""
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.sim.assemble import assemble

    mission = load_mission(MISSION, [f"sim.duration_s={duration_s:g}"])
    sim, _ = assemble(mission, None, log_stream=io.StringIO())
    t0 = time.process_time()
    outcome = sim.run()
    cpu = time.process_time() - t0
    return cpu / (outcome.steps * mission.n_members) * 1e6, outcome.steps * mission.sim.dt_s / cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    fdms = raw_fdms(2, 0.005)
    raw_us_per_member_step(fdms, 200)  # warm-up
    closed_us_per_member_step(1.0)  # warm-up: kernels loaded, G identified once
    ratios, closed, raws, rtf = [], [], [], []
    for _ in range(args.reps):
        before = raw_us_per_member_step(fdms, RAW_STEPS)
        c, f = closed_us_per_member_step(args.duration)
        after = raw_us_per_member_step(fdms, RAW_STEPS)
        ratios.append(c / (0.5 * (before + after)))
        closed.append(c)
        raws.append(0.5 * (before + after))
        rtf.append(f)
    print(f"c172p formation (2 members, {args.duration:g} s, {args.reps} reps, CPU time)")
    print(
        f"  closed loop  {statistics.median(closed):8.1f} us/member-step"
        f"  (real-time factor {statistics.median(rtf):.1f})"
    )
    print(f"  raw JSBSim   {statistics.median(raws):8.1f} us/member-step")
    print(
        f"  x raw        {statistics.median(ratios):8.2f}"
        f"  (paired; range {min(ratios):.2f}-{max(ratios):.2f}; target <= 10)"
    )


if __name__ == "__main__":
    main()
