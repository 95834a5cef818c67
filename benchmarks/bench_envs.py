"""Env-steps per second of ``quadpilot/Hover-v0`` at 100 Hz control (10 physics steps of 1 ms
each), for one environment through ``gymnasium.make`` and for the native vector environment at
N = 1024 through ``gymnasium.make_vec``, in one run:

    python benchmarks/bench_envs.py [--seconds S] [--envs N]

Random actions (drawn before timing); episodes end and reset as they come.  Targets (issue 16):
single ≥ 20 000 env-steps/s, vector ≥ 200 000 on a two-core machine; gym-pybullet-drones was
measured here at about 1 000.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def single(seconds: float) -> float:
    import gymnasium

    import quadpilot.envs  # noqa: F401  (registers the ids)

    env = gymnasium.make("quadpilot/Hover-v0")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (4096, 4))
    for action in actions[:100]:  # compiled and warm
        env.step(action)
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    return steps / (time.perf_counter() - start)


def vector(seconds: float, count: int) -> float:
    import gymnasium

    import quadpilot.envs  # noqa: F401

    envs = gymnasium.make_vec("quadpilot/Hover-v0", num_envs=count,
                              vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.05, 0.05, (64, count, 4))
    for batch in actions[:5]:
        envs.step(batch)
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for batch in actions:
            envs.step(batch)
        steps += count * len(actions)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing per measurement, s")
    parser.add_argument("--envs", type=int, default=1024, help="vector environments")
    args = parser.parse_args()
    one = single(args.seconds)
    many = vector(args.seconds, args.envs)
    print("Hover-v0, 100 Hz control over a 1 kHz loop (10 physics steps an env-step)")
    print(f"single env (gymnasium.make):          {one:12,.0f} env-steps/s  (target 20 000)")
    print(f"vector env, N = {args.envs} (make_vec):    {many:12,.0f} env-steps/s  "
          f"(target 200 000)")
    print(f"vector / single:                      {many / one:12.1f}×")


if __name__ == "__main__":
    main()
