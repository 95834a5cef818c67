"""``quadpilot/Waypoints-v0``: visit a sequence of waypoints in order, on the compiled kernel.

An episode's waypoints are the given ``waypoints`` ([x north, y east, altitude] m each), or,
without them, ``waypoint_count`` drawn afresh every episode: each ``spacing`` metres (a
distance drawn uniformly between the two given) from the one before in a direction drawn
uniformly in the horizontal plane, its altitude up to ``climb`` metres above or below (never
below ``lowest``), the first from ``start``.  The vehicle starts at rest and level, within
``start_spread`` metres (per axis) of ``start``.

A waypoint is reached when the vehicle comes within ``radius`` metres of it: the next becomes
the current target.  Reaching the last ends the episode (terminated, a success:
``info["is_success"]``).  The observation is Hover's (the error to the current waypoint first)
followed by the ``lookahead`` waypoints after it, each as its position minus the vehicle's
(the last repeated past the end).

Reward per step: Hover's terms plus ``progress·(d_before − d_after)`` (the distance to the
current waypoint closed in the step, m) and ``waypoint`` for each waypoint reached, with the
weights of :data:`DEFAULT_REWARD` (progress and the bonus, no alive reward: the sooner done the
better); the step that terminates early gets −``termination`` instead.  Terminated as Hover
(``arena`` is the distance from the current waypoint); truncated after ``episode_time``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from quadpilot.envs._base import (
    COMMON_OPTIONS_DOC,
    Episode,
    FloatArray,
    QuadpilotEnv,
    QuadpilotVectorEnv,
    Task,
    check_finite,
    check_point,
    check_start,
)

DEFAULT_REWARD: dict[str, float] = {"alive": 0.0, "position": 0.0, "velocity": 0.0,
                                    "rates": 0.01, "action": 0.01, "termination": 100.0,
                                    "progress": 10.0, "waypoint": 10.0}


class WaypointsTask(Task):
    """Visit waypoints in order: the given ones, or ``waypoint_count`` drawn per episode."""

    name = "Waypoints-v0"
    default_reward = DEFAULT_REWARD

    def __init__(self, waypoints: Sequence[Sequence[float]] | None = None,
                 waypoint_count: int = 4, spacing: tuple[float, float] = (2.0, 5.0),
                 climb: float = 1.0, lowest: float = 2.0,
                 start: tuple[float, float, float] = (0.0, 0.0, 10.0), radius: float = 0.5,
                 lookahead: int = 2, start_spread: float = 0.5, arena: float = 10.0) -> None:
        self.start = check_point("start", start)
        self.radius = check_finite("radius", radius)
        if isinstance(lookahead, bool) or not isinstance(lookahead, int) or lookahead < 0:
            raise ValueError(f"lookahead must be a whole number >= 0, not {lookahead!r}")
        self.lookahead = lookahead
        self.fixed: FloatArray | None = None
        if waypoints is not None:
            if len(waypoints) == 0:
                raise ValueError("waypoints must hold at least one waypoint (or be None)")
            self.fixed = np.array([check_point(f"waypoints[{i}]", point)
                                   for i, point in enumerate(waypoints)])
            self.target_count = len(self.fixed)
            route = np.vstack([self.start, self.fixed])
            gaps = np.linalg.norm(np.diff(route, axis=0), axis=1)
            for i, gap in enumerate(gaps[1:], start=1):
                if gap >= arena:
                    raise ValueError(f"waypoints[{i}] is {gap:.3g} m from the one before: "
                                     f"beyond the arena ({arena} m), so reaching that one "
                                     f"would end the episode")
            check_start("start", self.start, start_spread, arena, self.fixed[0])
            return
        if (isinstance(waypoint_count, bool) or not isinstance(waypoint_count, int)
                or waypoint_count < 1):
            raise ValueError(f"waypoint_count must be a whole number >= 1, not "
                             f"{waypoint_count!r}")
        self.target_count = waypoint_count
        if len(spacing) != 2:
            raise ValueError(f"spacing must be [shortest, longest] m, not {spacing!r}")
        self.spacing = (check_finite("spacing[0]", spacing[0], positive=False),
                        check_finite("spacing[1]", spacing[1]))
        if self.spacing[0] > self.spacing[1]:
            raise ValueError(f"spacing must be [shortest, longest] m, not {spacing!r}")
        self.climb = check_finite("climb", climb, positive=False)
        self.lowest = check_finite("lowest", lowest)
        if self.start[2] < self.lowest:
            raise ValueError(f"start's altitude ({self.start[2]} m) must be at least lowest "
                             f"({self.lowest} m)")
        farthest = math.hypot(self.spacing[1], self.climb)
        if farthest >= arena:
            raise ValueError(f"spacing and climb put a waypoint up to {farthest:.3g} m from "
                             f"the one before: it must be within the arena ({arena} m)")
        check_start("start", self.start, start_spread, arena,
                    self.start + np.array([farthest, 0.0, 0.0]))

    def altitude(self) -> float:
        return float(self.start[2])

    def draw(self, rng: np.random.Generator) -> Episode:
        if self.fixed is not None:
            return Episode(self.start, 0.0, self.fixed)
        targets = np.empty((self.target_count, 3))
        previous = self.start
        for i in range(self.target_count):
            distance = rng.uniform(*self.spacing)
            heading = rng.uniform(0.0, 2.0 * math.pi)
            climb = rng.uniform(-self.climb, self.climb)
            horizontal = math.sqrt(max(distance**2 - climb**2, 0.0))
            altitude = max(previous[2] + climb, self.lowest)
            targets[i] = (previous[0] + horizontal * math.cos(heading),
                          previous[1] + horizontal * math.sin(heading), altitude)
            previous = targets[i]
        return Episode(self.start, 0.0, targets)


_OPTIONS_DOC = f"""Options (all keyword): ``waypoints`` (a list of [x north, y east, altitude] m;
    default None: drawn per episode), ``waypoint_count`` (4), ``spacing`` ([2, 5] m), ``climb``
    (1 m), ``lowest`` (2 m), ``start`` ([0, 0, 10] m), ``radius`` (0.5 m), ``lookahead`` (2),
    and {COMMON_OPTIONS_DOC}  Here ``start_spread`` is 0.5 m and ``episode_time`` 30 s by
    default."""

DEFAULTS = {"start_spread": 0.5, "episode_time": 30.0}


class WaypointsEnv(QuadpilotEnv):
    __doc__ = f"""Visit waypoints in order (``quadpilot/Waypoints-v0``; see
    :mod:`quadpilot.envs.waypoints`).

    {_OPTIONS_DOC}"""

    name = "Waypoints-v0"
    make_task = WaypointsTask
    defaults = DEFAULTS


class WaypointsVectorEnv(QuadpilotVectorEnv):
    __doc__ = f"""``num_envs`` Waypoints environments in one parallel compiled call (as
    :class:`~quadpilot.envs.hover.HoverVectorEnv`).

    {_OPTIONS_DOC}"""

    name = "Waypoints-v0"
    make_task = WaypointsTask
    defaults = DEFAULTS
