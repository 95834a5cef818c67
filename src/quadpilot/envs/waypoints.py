"""``quadpilot/Waypoints-v0``: visit a sequence of waypoints in order, on the compiled kernel.

An episode's waypoints are the given ``waypoints`` ([x north, y east, altitude] m each), or,
without them, ``waypoint_count`` drawn afresh every episode: each ``spacing`` metres (a
distance drawn uniformly between the two given) from the one before in a direction drawn
uniformly in the horizontal plane, its altitude up to ``climb`` metres above or below (never
below ``lowest``), the first from ``start``.  The vehicle starts at rest and level, within
``start_spread`` metres (per axis) of ``start``.

A waypoint is reached when the vehicle comes within ``radius`` metres of it (at any physics
step): the next becomes the current target.  Reaching the last ends the episode (terminated,
a success: ``info["is_success"]``).  The observation is Hover's (the error to the current
waypoint first) followed by the ``lookahead`` waypoints after it, each as its position minus
the vehicle's (the last repeated past the end).

Reward per step: Hover's terms plus ``progress·(L_before − L_after)`` (L the route still to
fly: to the current waypoint, then on through the rest, m, so that over an episode progress
sums to the route's length at the start less at the end, however the waypoints were entered)
and ``waypoint`` for each waypoint reached, with the weights of :data:`DEFAULT_REWARD` (progress
and the bonus, no alive reward: nothing is paid for lingering); the step that terminates early
gets −``termination`` instead.  Terminated as Hover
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
    check_count,
    check_finite,
    check_pair,
    check_point,
    check_start,
    check_unused,
)

DEFAULT_REWARD: dict[str, float] = {"alive": 0.0, "position": 0.0, "velocity": 0.0,
                                    "rates": 0.01, "action": 0.01, "termination": 100.0,
                                    "progress": 10.0, "waypoint": 10.0}


class WaypointsTask(Task):
    """Visit waypoints in order: the given ones, or ``waypoint_count`` drawn per episode."""

    name = "Waypoints-v0"
    default_reward = DEFAULT_REWARD

    def __init__(self, waypoints: Sequence[Sequence[float]] | None = None,
                 waypoint_count: int | None = None, spacing: tuple[float, float] | None = None,
                 climb: float | None = None, lowest: float | None = None,
                 start: tuple[float, float, float] = (0.0, 0.0, 10.0), radius: float = 0.5,
                 lookahead: int = 2, start_spread: float = 0.5, arena: float = 10.0) -> None:
        self.start = check_point("start", start)
        self.radius = check_finite("radius", radius)
        self.lookahead = check_count("lookahead", lookahead, 0)
        self.fixed: FloatArray | None = None
        if waypoints is not None:
            check_unused("waypoints", {"waypoint_count": waypoint_count, "spacing": spacing,
                                       "climb": climb, "lowest": lowest},
                         "they shape drawn waypoints")
            if isinstance(waypoints, str) or len(waypoints) == 0:
                raise ValueError(f"waypoints must hold at least one waypoint [x north, y east, "
                                 f"altitude] m (or be None), not {waypoints!r}")
            self.fixed = np.array([check_point(f"waypoints[{i}]", point)
                                   for i, point in enumerate(waypoints)])
            self.target_count = len(self.fixed)
            gaps = np.linalg.norm(np.diff(self.fixed, axis=0), axis=1)
            for i, gap in enumerate(gaps, start=1):
                # reached up to a radius short, on the far side: still inside the arena
                if gap + self.radius >= arena:
                    raise ValueError(f"waypoints[{i}] is {gap:.3g} m from the one before: with "
                                     f"the radius ({self.radius} m) beyond the arena ({arena} "
                                     f"m), so reaching that one could end the episode")
            check_start("start", self.start, start_spread, arena, self.fixed[0],
                        "waypoints[0]")
            return
        self.target_count = check_count("waypoint_count",
                                        4 if waypoint_count is None else waypoint_count, 1)
        self.spacing = check_pair("spacing", (2.0, 5.0) if spacing is None else spacing)
        self.climb = check_finite("climb", 1.0 if climb is None else climb, positive=False)
        self.lowest = check_finite("lowest", 2.0 if lowest is None else lowest)
        if self.start[2] < self.lowest:
            raise ValueError(f"start's altitude ({self.start[2]} m) must be at least lowest "
                             f"({self.lowest} m)")
        farthest = math.hypot(self.spacing[1], self.climb)
        if farthest + self.radius >= arena:
            raise ValueError(f"spacing and climb put a waypoint up to {farthest:.3g} m from "
                             f"the one before: with the radius ({self.radius} m) it must be "
                             f"within the arena ({arena} m)")
        check_start("start", self.start, start_spread, arena,
                    self.start + np.array([farthest, 0.0, 0.0]), "the first waypoint")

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

    single = WaypointsEnv
