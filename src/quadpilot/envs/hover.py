"""``quadpilot/Hover-v0``: reach and hold a point, on the compiled kernel.

The vehicle starts at rest, level, its rotors at the hover speed, at a point drawn uniformly
within ``start_spread`` metres (per axis) of the target, and its heading drawn within
``start_yaw`` rad of north.  Every step the action is held over ``substeps`` physics steps of
``dt`` (100 Hz control over a 1 kHz loop by default).

Action: four numbers in [−1, 1] (clipped; NaN taken as 0).  ``action="rotor_speeds"``: four
normalised rotor speeds, 0 the hover speed, 1 the vehicle's largest, −1 its smallest, linear in
between on either side.  ``"thrust_rates"``: [collective thrust, p, q, r], the thrust 0 at the
weight, 1 at the rotors' most, −1 none, the rates ±``max_rate``, flown by the cascade's rate
terms.  ``"attitude"``: [roll, pitch (±``max_angle``), yaw (±π), thrust], flown by the inner
loop of ``controller``.  The motors' lag is modelled (the vehicle's ``motor_time_constant``).

Observation: :mod:`quadpilot.core.envstep`'s layout (position error, velocity, attitude as a
rotation matrix or, with ``attitude="quaternion"``, a quaternion, body rates, last action).

Reward per step: ``alive − position·|e| − velocity·|v| − rates·|ω| − action·|a|²`` with the
weights of ``reward`` (:data:`DEFAULT_REWARD`; e the position error, m; v the velocity, m/s;
ω the body rates, rad/s; a the action); the step that terminates gets −``termination`` instead
(so that ending an episode early never pays).

Terminated when the vehicle crashes or the numbers fail (the kernel's status), touches the
ground, strays farther than ``arena`` metres from the target, or tilts beyond ``max_tilt``;
truncated after ``episode_time`` seconds.
"""

from __future__ import annotations

import numpy as np

from quadpilot.envs._base import (
    COMMON_OPTIONS_DOC,
    Episode,
    QuadpilotEnv,
    QuadpilotVectorEnv,
    Task,
    check_point,
    check_start,
)

DEFAULT_REWARD: dict[str, float] = {"alive": 1.0, "position": 0.5, "velocity": 0.05,
                                    "rates": 0.05, "action": 0.01, "termination": 100.0,
                                    "progress": 0.0, "waypoint": 0.0}


class HoverTask(Task):
    """Hold ``target`` ([x north, y east, altitude] m); the start drawn about it."""

    name = "Hover-v0"
    default_reward = DEFAULT_REWARD

    def __init__(self, target: tuple[float, float, float] = (0.0, 0.0, 10.0),
                 start_spread: float = 1.0, arena: float = 10.0) -> None:
        self.target = check_point("target", target)
        check_start("target", self.target, start_spread, arena, self.target, "the target")

    def altitude(self) -> float:
        return float(self.target[2])

    def draw(self, rng: np.random.Generator) -> Episode:
        return Episode(self.target, 0.0, self.target[None, :])


_OPTIONS_DOC = f"""Options (all keyword): ``target`` [x north, y east, altitude] m (default
    [0, 0, 10]), and {COMMON_OPTIONS_DOC}"""


class HoverEnv(QuadpilotEnv):
    __doc__ = f"""Reach and hold a point (``quadpilot/Hover-v0``; see :mod:`quadpilot.envs.hover`).

    {_OPTIONS_DOC}"""

    name = "Hover-v0"
    make_task = HoverTask


class HoverVectorEnv(QuadpilotVectorEnv):
    __doc__ = f"""``num_envs`` Hover environments stepped in one parallel compiled call, with
    autoreset on the next step (``gymnasium.make_vec("quadpilot/Hover-v0", num_envs=N,
    vectorization_mode="vector_entry_point")``).  ``reset(seed=s)`` seeds environment i with
    s + i, as Gymnasium's own vector environments do, so that each equals a single
    environment reset with that seed and given the same actions.

    {_OPTIONS_DOC}"""

    single = HoverEnv
