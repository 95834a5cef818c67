"""A scripted reactive policy that solves ``quadpilot/Hurdles-v0`` through the environment's API
alone: it reads the observation's range readings and steers the PD policy of
``examples/hover_pd.py`` past the hurdles.

    pip install "quadpilot[gym]"
    python examples/hurdles_reactive.py

Every step, in the style of a vector field histogram: each range reading nearer than the reach
is a point of a hurdle (its bearing the heading, from the observation's rotation matrix, plus
the beam's angle), widened by the body's contact radius, a margin and the gap to the next beams
at its range.  Of 72 directions round the vehicle (and the goal's own), those whose path stays
clear of every widened point for ``LOOK`` m (or to the goal, if nearer) are open; the one
chosen is the open direction nearest the goal's, with a cost for turning from the way the
vehicle is moving (so that it does not dither between two ways round a hurdle); with none open,
the one that goes furthest.  The PD policy is then given, in place of the error to the goal, a
horizontal error along the chosen direction of at most ``MAX_ERROR`` m (so that it cruises at
about 1.35 m/s against the preset vehicle's drag) and the goal's altitude error.  No memory: the
policy is a function of the observation alone.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import gymnasium
import numpy as np
from hover_pd import pd_policy  # examples/hover_pd.py, next to this script

import quadpilot.envs  # noqa: F401  (registers the ids)
from quadpilot.envs import QuadpilotEnv

ENV_ID = "quadpilot/Hurdles-v0"
MAX_ERROR = 2.7  # m: the commanded horizontal error's largest
MARGIN = 0.25  # m: kept between the body's contact radius and a reading
SPREAD = 0.25  # rad: a reading stands for the surface this far either side of its beam (the
# beams are 2π/16 apart: a little more than half the gap)
LOOK = 3.0  # m: how far a direction must be clear to be open (or to the goal, if nearer)
DIRECTIONS = 72  # candidate directions, evenly round
TURN_COST = 0.6  # the cost of a radian turned from the velocity, per radian off the goal's way
SLOWING = 1.0  # m of commanded error per metre the chosen direction is clear (with none open)


def reactive_policy(env: QuadpilotEnv) -> Callable[[np.ndarray], np.ndarray]:
    """The policy for ``env`` (a Hurdles-v0 with the rotation-matrix attitude)."""
    pd = pd_policy(env)
    body = env.vehicle.contact_radius + MARGIN  # m, kept from a reading (at least)
    beams = env.observation_slices["ranges"]
    beam_count = beams.stop - beams.start
    space = env.observation_space
    assert isinstance(space, gymnasium.spaces.Box)
    reach = float(space.high[beams.stop - 1])  # m, the reading of a beam that meets nothing
    offsets = 2.0 * math.pi * np.arange(beam_count) / beam_count  # rad, from the heading
    angles = 2.0 * math.pi * np.arange(DIRECTIONS) / DIRECTIONS
    candidates = np.column_stack((np.cos(angles), np.sin(angles)))  # [north, east]

    def act(observation: np.ndarray) -> np.ndarray:
        to_goal = observation[0:2]  # m, [north, east]
        distance = float(np.linalg.norm(to_goal))
        goal_direction = to_goal / max(distance, 1e-9)
        rotation = observation[6:15].reshape(3, 3)  # body → NED
        heading = math.atan2(rotation[1, 0], rotation[0, 0])  # rad, clockwise from north
        ranges = observation[beams]
        seen = ranges < reach
        bearings = heading + offsets[seen]
        hits = ranges[seen, None] * np.column_stack((np.cos(bearings), np.sin(bearings)))
        clearance = body + SPREAD * ranges[seen]  # m, the gap between beams covered
        directions = np.vstack((goal_direction, candidates))
        # how far the body goes along each direction before it comes within a hit's clearance
        along = directions @ hits.T
        across = np.abs(directions[:, :1] * hits[:, 1] - directions[:, 1:] * hits[:, 0])
        blocking = (along > 0.0) & (across < clearance)
        travel = np.where(blocking, np.maximum(
            along - np.sqrt(np.maximum(clearance**2 - across**2, 0.0)), 0.0), np.inf)
        free = travel.min(axis=1, initial=np.inf)
        velocity = observation[3:5]
        speed = float(np.linalg.norm(velocity))
        moving = velocity / speed if speed > 0.2 else goal_direction
        cost = (np.arccos(np.clip(directions @ goal_direction, -1.0, 1.0))
                + TURN_COST * np.arccos(np.clip(directions @ moving, -1.0, 1.0)))
        open_enough = free >= min(distance, LOOK)
        if open_enough.any():
            best = int(np.argmin(np.where(open_enough, cost, np.inf)))
        else:
            best = int(np.argmax(free))
        size = min(distance, MAX_ERROR, SLOWING * float(free[best]))
        steered = observation.copy()
        steered[0:2] = size * directions[best]
        return pd(steered)

    return act


def fly(seed: int) -> tuple[float, bool, str]:
    """One episode of the default Hurdles-v0: its return, whether it reached the goal and its
    final ``info["ending"]`` ("success", "hurdle", "time_limit", ...)."""
    env = gymnasium.make(ENV_ID)
    policy = reactive_policy(env.unwrapped)  # type: ignore[arg-type]
    observation, info = env.reset(seed=seed)
    total = 0.0
    while True:
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        total += float(reward)
        if terminated or truncated:
            return total, bool(info["is_success"]), str(info["ending"])


def main() -> None:
    started = time.perf_counter()
    successes = 0
    for seed in range(20):
        total, success, ending = fly(seed)
        successes += success
        outcome = "reached the goal" if success else f"failed: {ending}"
        print(f"seed {seed:2d}: return {total:7.1f}, {outcome}")
    print(f"{successes}/20 reached the goal in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
