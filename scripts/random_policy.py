"""A random-policy rollout of the environments: the smallest complete use of the Gymnasium and
PettingZoo APIs over the simulation (run in the tests).

    python -m scripts.random_policy                      # FormationFollower-v0 on the twin, 10 s
    python -m scripts.random_policy --backend jsbsim --parallel --seconds 5
"""

from __future__ import annotations

import argparse

import numpy as np


def follower_rollout(*, backend: str = "twin", seconds: float = 10.0, seed: int = 0) -> dict:
    """One episode of FormationFollower-v0 under uniform random actions; its length and return."""
    import gymnasium

    import uav_jsbsim.envs  # noqa: F401  (registers the environments)

    env = gymnasium.make(
        "uav_jsbsim/FormationFollower-v0", backend=backend, overrides=(f"sim.duration_s={seconds}",)
    )
    env.reset(seed=seed, options={"position_sigma_m": 5.0})
    env.action_space.seed(seed)
    total, steps, info = 0.0, 0, {}
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += reward
        steps += 1
    env.close()
    return {"steps": steps, "return": total, "t_s": info["t_s"], "ending": info["ending"] or "time"}


def parallel_rollout(*, backend: str = "twin", seconds: float = 10.0, seed: int = 0) -> dict:
    """One episode of the formation's ParallelEnv, every member under uniform random actions."""
    from uav_jsbsim.envs import parallel_env

    env = parallel_env(mission="formation_obstacle.toml", backend=backend,
                       overrides=(f"sim.duration_s={seconds}",))  # fmt: skip
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    steps = 0
    while env.agents:
        actions = {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        rewards = env.step(actions)[1]  # observations, rewards, terminations, truncations, infos
        for a, r in rewards.items():
            returns[a] += r
        steps += 1
    env.close()
    return {"steps": steps, "returns": returns}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=("twin", "jsbsim"), default="twin")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--parallel", action="store_true", help="the PettingZoo ParallelEnv (every member)")
    args = p.parse_args()
    run = parallel_rollout if args.parallel else follower_rollout
    print(run(backend=args.backend, seconds=args.seconds))


if __name__ == "__main__":
    main()
