"""Env-steps per second of ``quadpilot/Hover-v0`` at 100 Hz control (10 physics steps of 1 ms
each), for one environment through ``gymnasium.make`` and for the native vector environment at
N = 1024 through ``gymnasium.make_vec``, in one run; then the same for ``Waypoints-v0`` and
``Hurdles-v0`` (16 range beams against 3 hurdles), and for Hover observed through the typical
sensors and the EKF:

    python benchmarks/bench_envs.py [--seconds S] [--envs N] [--hover-only]

Random actions (drawn before timing); episodes end and reset as they come.  Targets (issue 16,
for Hover): single ≥ 20 000 env-steps/s, vector ≥ 200 000 on a two-core machine;
gym-pybullet-drones was measured here at about 1 000.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np


def single(seconds: float, name: str = "quadpilot/Hover-v0", **options: Any) -> float:
    import gymnasium

    import quadpilot.envs  # noqa: F401  (registers the ids)

    env = gymnasium.make(name, **options)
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


def vector(seconds: float, count: int, name: str = "quadpilot/Hover-v0", **options: Any
           ) -> float:
    import gymnasium

    import quadpilot.envs  # noqa: F401

    envs = gymnasium.make_vec(name, num_envs=count, vectorization_mode="vector_entry_point",
                              **options)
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
    parser.add_argument("--hover-only", action="store_true", help="Hover-v0 alone")
    args = parser.parse_args()
    one = single(args.seconds)
    many = vector(args.seconds, args.envs)
    print("Hover-v0, 100 Hz control over a 1 kHz loop (10 physics steps an env-step)")
    print(f"single env (gymnasium.make):          {one:12,.0f} env-steps/s  (target 20 000)")
    print(f"vector env, N = {args.envs} (make_vec):    {many:12,.0f} env-steps/s  "
          f"(target 200 000)")
    print(f"vector / single:                      {many / one:12.1f}×")
    if args.hover_only:
        return
    print()
    print(f"{'':31s}{'single':>12s}  {'vector N = ' + str(args.envs):>16s}  (env-steps/s)")
    for label, name, options in (
            ("Waypoints-v0", "quadpilot/Waypoints-v0", {}),
            ("Hurdles-v0 (16 beams)", "quadpilot/Hurdles-v0", {}),
            ("Hover-v0, typical sensors + EKF", "quadpilot/Hover-v0", {"sensors": "typical"})):
        print(f"{label:31s}{single(args.seconds, name, **options):12,.0f}  "
              f"{vector(args.seconds, args.envs, name, **options):16,.0f}")


if __name__ == "__main__":
    main()
