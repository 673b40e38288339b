"""Environment steps per second at the control rate, on the twin and on JSBSim.

FormationFollower-v0 with ``agent_every = controller.every`` (one agent step per control
step: 200 Hz on the paper's 5 ms step) and with the default ``agent_every =
sim.guidance_every`` (50 Hz), under uniform random actions, for ``--seconds`` of
simulated flight after one warm-up episode (the compiled kernels loaded). PyFlyt's
fixed-wing environment is measured beside it in the same run when PyFlyt installs
(``pip install PyFlyt``; it needs pybullet); otherwise its row says so.

Read the ratios between rows measured in one run (the machine is shared), not the
absolute numbers.

    python -m benchmarks.bench_envs             # 20 s of flight per row
    python -m benchmarks.bench_envs --quick     # 2 s per row
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("JSBSIM_DEBUG", "0")

import numpy as np


def measure_env(backend: str, agent_every: int | None, seconds: float) -> dict:
    """Steps per second (wall and CPU) of FormationFollower-v0 under random actions."""
    from uav_jsbsim.envs import FormationFollowerEnv

    env = FormationFollowerEnv(backend=backend, agent_every=agent_every,
                               overrides=(f"sim.duration_s={seconds}",))  # fmt: skip
    rng = np.random.default_rng(0)
    for episode in range(2):  # the first one loads the compiled kernels
        env.reset(seed=episode)
        steps, done = 0, False
        wall0, cpu0 = time.perf_counter(), time.process_time()
        while not done:
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            done = term or trunc
            steps += 1
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    hz = 1.0 / (env.core.agent_every * env.core.simulation.dt_s)
    env.close()
    cpu_rate = steps / cpu if cpu > 0 else float("nan")
    return {"env": f"FormationFollower-v0 ({backend})", "agent_hz": hz, "steps": steps,
            "steps_per_s": steps / wall, "cpu_steps_per_s": cpu_rate}  # fmt: skip


def measure_pyflyt(seconds: float) -> dict:
    """PyFlyt's fixed-wing waypoint environment under random actions, or why it was not measured."""
    row = {"env": "PyFlyt/Fixedwing-Waypoints", "agent_hz": float("nan"), "steps": 0,
           "steps_per_s": float("nan"), "cpu_steps_per_s": float("nan")}  # fmt: skip
    try:
        import gymnasium
        import PyFlyt.gym_envs  # noqa: F401
    except ImportError as exc:
        return {**row, "note": f"not installed ({exc.name}); pip install PyFlyt"}
    ids = sorted(i for i in gymnasium.registry if i.startswith("PyFlyt/Fixedwing-Waypoints"))
    env = gymnasium.make(ids[-1])
    hz = float(env.unwrapped.agent_hz) if hasattr(env.unwrapped, "agent_hz") else 30.0
    env.reset(seed=0)
    steps, wall0, cpu0 = 0, time.perf_counter(), time.process_time()
    while steps < int(seconds * hz):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        steps += 1
        if term or trunc:
            env.reset()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    env.close()
    return {**row, "env": ids[-1], "agent_hz": hz, "steps": steps, "steps_per_s": steps / wall,
            "cpu_steps_per_s": steps / cpu}  # fmt: skip


def table(rows: list[dict]) -> str:
    lines = ["| environment | agent rate (Hz) | steps | steps/s (wall) | steps/s (CPU) | x real time (CPU) |",
             "|---|---:|---:|---:|---:|---:|"]  # fmt: skip
    for r in rows:
        if r.get("note"):
            lines.append(f"| {r['env']} | | | {r['note']} | | |")
            continue
        cpu = r["cpu_steps_per_s"]
        lines.append(f"| {r['env']} | {r['agent_hz']:.0f} | {r['steps']} | {r['steps_per_s']:.0f} | "
                     f"{cpu:.0f} | {cpu / r['agent_hz']:.1f} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per row")
    p.add_argument("--quick", action="store_true", help="2 s per row")
    args = p.parse_args(argv)
    seconds = 2.0 if args.quick else args.seconds
    rows = [measure_env(b, every, seconds) for b in ("twin", "jsbsim") for every in (1, None)]
    rows.append(measure_pyflyt(seconds))
    out = table(rows)
    print(out)
    return out


if __name__ == "__main__":
    main()
