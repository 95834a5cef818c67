"""A scripted PD policy that solves ``quadpilot/Hover-v0`` through the environment's API alone:
it reads the observation, and asks for rotor speeds through the normalised action.

    pip install "quadpilot[gym]"
    python examples/hover_pd.py

Outer loop: a PD law on the position error gives the acceleration wanted, hence the collective
thrust and the roll and pitch that point it (small angles, about the current heading).  Inner
loop: a PD law on roll, pitch and yaw gives the torques; the plus-configuration mixer, inverted,
gives the rotor speeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium
import numpy as np

import quadpilot.envs  # noqa: F401  (registers the ids)
from quadpilot.envs import QuadpilotEnv

POSITION_GAIN = 1.0  # 1/s²
VELOCITY_GAIN = 1.5  # 1/s
ATTITUDE_GAIN = 36.0  # 1/s²
RATE_GAIN = 10.0  # 1/s
MAX_TILT = 0.35  # rad


def pd_policy(env: QuadpilotEnv, gravity: float = 9.80665
              ) -> Callable[[np.ndarray], np.ndarray]:
    """The policy for ``env`` (any of the ids: the observation begins with the error to the
    current target; the rotation-matrix attitude)."""
    vehicle = env.vehicle
    mass = vehicle.mass
    ixx, iyy, izz = vehicle.inertia
    b, d, arm = vehicle.thrust_coefficient, vehicle.drag_coefficient, vehicle.arm_length

    def act(observation: np.ndarray) -> np.ndarray:
        # position error and velocity [north, east, up] → NED; the attitude is body → NED
        error = observation[0:3] * (1.0, 1.0, -1.0)
        velocity = observation[3:6] * (1.0, 1.0, -1.0)
        rotation = observation[6:15].reshape(3, 3)
        p, q, r = observation[15:18]
        roll = math.atan2(rotation[2, 1], rotation[2, 2])
        pitch = -math.asin(max(-1.0, min(1.0, rotation[2, 0])))
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        north, east, down = POSITION_GAIN * error - VELOCITY_GAIN * velocity
        pitch_wanted = -(north * math.cos(yaw) + east * math.sin(yaw)) / gravity
        roll_wanted = (-north * math.sin(yaw) + east * math.cos(yaw)) / gravity
        pitch_wanted = max(-MAX_TILT, min(MAX_TILT, pitch_wanted))
        roll_wanted = max(-MAX_TILT, min(MAX_TILT, roll_wanted))
        thrust = mass * (gravity - down) / (math.cos(roll) * math.cos(pitch))
        roll_torque = ixx * (ATTITUDE_GAIN * (roll_wanted - roll) - RATE_GAIN * p)
        pitch_torque = iyy * (ATTITUDE_GAIN * (pitch_wanted - pitch) - RATE_GAIN * q)
        yaw_torque = izz * (ATTITUDE_GAIN * (0.0 - yaw) - RATE_GAIN * r)
        # the plus mixer inverted (quadpilot.core.mixer): squared rotor speeds
        common, yaw_part = thrust / (4.0 * b), yaw_torque / (4.0 * d)
        squares = np.array([
            common + pitch_torque / (2.0 * b * arm) - yaw_part,
            common - roll_torque / (2.0 * b * arm) + yaw_part,
            common - pitch_torque / (2.0 * b * arm) - yaw_part,
            common + roll_torque / (2.0 * b * arm) + yaw_part,
        ])
        return env.action_from_rotor_speeds(np.sqrt(np.maximum(squares, 0.0)))

    return act


def fly(seed: int = 0) -> tuple[float, float, bool]:
    """One episode: its return, the final distance to the target (m) and whether it ended
    early (terminated)."""
    env = gymnasium.make("quadpilot/Hover-v0")
    policy = pd_policy(env.unwrapped)  # type: ignore[arg-type]
    observation, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        observation, reward, terminated, truncated, _ = env.step(policy(observation))
        total += float(reward)
        if terminated or truncated:
            return total, float(np.linalg.norm(observation[0:3])), bool(terminated)


def main() -> None:
    for seed in range(5):
        total, distance, terminated = fly(seed)
        print(f"seed {seed}: return {total:7.1f}, final distance {distance * 1000:6.1f} mm"
              f"{', terminated' if terminated else ''}")


if __name__ == "__main__":
    main()
