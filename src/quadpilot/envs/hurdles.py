"""``quadpilot/Hurdles-v0``: reach a goal past hurdles, seen by a horizontal range sensor, on
the compiled kernel.

The vehicle starts at rest and level within ``start_spread`` metres (per axis) of ``start``;
the goal is ``goal``.  The hurdles are the given ``hurdles`` (each a
:class:`~quadpilot.scenario.Hurdle` or its mapping: a polygon and an optional height, as in a
scenario), or, without them, ``hurdle_count`` sky-tall rectangles drawn afresh every episode:
sides drawn uniformly within ``hurdle_size`` m, turned by an angle drawn uniformly, centred a
fraction drawn from ``between`` of the way from start to goal and up to ``hurdle_spread`` m to
either side of that line; one that would come within ``keep_clear`` m of the start or the goal
is drawn again (20 tries, then left out).

The observation is Hover's (the error to the goal first) followed by ``range_beams`` readings
of a horizontal range sensor of reach ``range_max`` m, beam k pointing at the heading plus
2πk/``range_beams`` (clockwise from above; beam 0 straight ahead): the distance to the
nearest hurdle side at the vehicle's altitude (a hurdle lower than the vehicle is not seen),
``range_max`` when none is nearer.  The readings are of the true pose, even when the rest of
the observation is an estimate.

Reaching the goal (within ``radius``) ends the episode a success (``info["is_success"]``).
Terminated early as Hover, and when the body (its ``contact_radius``) touches a hurdle
(``info["status"]`` 4); truncated after ``episode_time``.  Reward as Waypoints-v0's
(:data:`DEFAULT_REWARD`: progress toward the goal and a bonus on reaching it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import shapely
from pydantic import ValidationError

from quadpilot.envs._base import (
    COMMON_OPTIONS_DOC,
    Episode,
    Hurdles,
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
from quadpilot.envs.waypoints import DEFAULT_REWARD
from quadpilot.errors import problem_words
from quadpilot.guidance.avoidance import pack_hurdles
from quadpilot.scenario import Hurdle

TRIES = 20  # draws of a hurdle that keeps clear of the start and goal before it is left out


def _hurdles(given: Sequence[Hurdle | Mapping[str, Any]]) -> list[Hurdle]:
    hurdles = []
    for i, each in enumerate(given):
        try:
            hurdles.append(each if isinstance(each, Hurdle) else Hurdle.model_validate(each))
        except ValidationError as error:
            item = error.errors()[0]
            where = "".join(f".{part}" for part in item["loc"])
            raise ValueError(f"hurdles[{i}]{where}: {problem_words(item)}") from None
    return hurdles


class HurdlesTask(Task):
    """Reach ``goal`` from ``start`` past hurdles: the given ones, or drawn per episode."""

    name = "Hurdles-v0"
    default_reward = DEFAULT_REWARD

    def __init__(self, start: tuple[float, float, float] = (0.0, 0.0, 5.0),
                 goal: tuple[float, float, float] = (12.0, 0.0, 5.0),
                 hurdles: Sequence[Hurdle | Mapping[str, Any]] | None = None,
                 hurdle_count: int | None = None,
                 hurdle_size: tuple[float, float] | None = None,
                 between: tuple[float, float] | None = None, hurdle_spread: float | None = None,
                 keep_clear: float | None = None, radius: float = 0.5, range_beams: int = 16,
                 range_max: float = 8.0, start_spread: float = 0.5, arena: float = 20.0
                 ) -> None:
        self.start = check_point("start", start)
        self.goal = check_point("goal", goal)
        self.radius = check_finite("radius", radius)
        check_start("start", self.start, start_spread, arena, self.goal, "the goal")
        self.start_spread = start_spread
        self.beams = check_count("range_beams", range_beams, 0)
        self.reach = check_finite("range_max", range_max)
        self.fixed: list[Hurdle] | None = None
        self.drawn = False
        if hurdles is not None:
            check_unused("hurdles", {"hurdle_count": hurdle_count, "hurdle_size": hurdle_size,
                                     "between": between, "hurdle_spread": hurdle_spread,
                                     "keep_clear": keep_clear}, "they shape drawn hurdles")
            if isinstance(hurdles, str | Mapping):
                raise ValueError(f"hurdles must be a list of hurdles (or None), not {hurdles!r}")
            self.fixed = _hurdles(hurdles)
            if self.fixed:
                packed = pack_hurdles(tuple((tuple(h.vertices), h.height) for h in self.fixed),
                                      [0.0] * len(self.fixed))
                self.hurdles = Hurdles(packed.rings, packed.sizes, packed.tops, packed.boxes)
            return
        self.count = check_count("hurdle_count", 3 if hurdle_count is None else hurdle_count, 0)
        self.size = check_pair("hurdle_size", (0.5, 2.0) if hurdle_size is None else hurdle_size)
        self.between = check_pair("between", (0.3, 0.7) if between is None else between,
                                  upper=1.0)
        self.spread = check_finite("hurdle_spread", 3.0 if hurdle_spread is None
                                   else hurdle_spread, positive=False)
        self.keep_clear = check_finite("keep_clear", 1.5 if keep_clear is None else keep_clear,
                                       positive=False)
        self.hurdles = Hurdles.empty(self.count, 5)
        self.drawn = True

    def check_vehicle(self, contact_radius: float) -> None:
        """That no start within the spread, nor the goal, touches a hurdle; ValueError else."""
        near = contact_radius + math.sqrt(3.0) * self.start_spread
        if self.fixed is None:
            if self.count and self.keep_clear <= near:
                raise ValueError(f"keep_clear ({self.keep_clear} m) must exceed the vehicle's "
                                 f"contact radius and the start's spread ({near:.3g} m)")
            return
        for i, hurdle in enumerate(self.fixed):
            top = math.inf if hurdle.height is None else hurdle.height
            footprint = hurdle.polygon()
            for what, point, margin in (("start", self.start, near),
                                        ("goal", self.goal, contact_radius + self.radius)):
                if (point[2] - top < margin
                        and footprint.distance(shapely.Point(point[:2])) <= margin):
                    raise ValueError(f"hurdles[{i}] comes within {margin:.3g} m of the {what} "
                                     f"{point.tolist()}: the episode could not be flown")

    def altitude(self) -> float:
        return float(self.start[2])

    def draw(self, rng: np.random.Generator) -> Episode:
        goal = self.goal[None, :]
        if not self.drawn:
            return Episode(self.start, 0.0, goal)
        hurdles = Hurdles.empty(self.count, 5)
        along = self.goal[:2] - self.start[:2]
        length = float(np.linalg.norm(along))
        unit = along / length if length > 0.0 else np.array([1.0, 0.0])
        side = np.array([-unit[1], unit[0]])
        ends = (shapely.Point(self.start[:2]), shapely.Point(self.goal[:2]))
        for h in range(self.count):
            for _ in range(TRIES):
                centre = (self.start[:2] + rng.uniform(*self.between) * along
                          + rng.uniform(-self.spread, self.spread) * side)
                half = 0.5 * rng.uniform(*self.size, 2)
                angle = rng.uniform(0.0, math.pi)
                turn = np.array([[math.cos(angle), -math.sin(angle)],
                                 [math.sin(angle), math.cos(angle)]])
                corners = centre + (np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
                                    ) @ turn.T
                footprint = shapely.Polygon(corners)
                if all(footprint.distance(end) > self.keep_clear for end in ends):
                    hurdles.rings[h] = np.vstack([corners, corners[:1]])
                    hurdles.sizes[h] = 5
                    hurdles.tops[h] = math.inf
                    hurdles.boxes[h] = (*corners.min(axis=0), *corners.max(axis=0))
                    break
        return Episode(self.start, 0.0, goal, hurdles)


_OPTIONS_DOC = f"""Options (all keyword): ``start`` ([0, 0, 5] m), ``goal`` ([12, 0, 5] m),
    ``hurdles`` (a list of :class:`~quadpilot.scenario.Hurdle` or mappings; default None:
    drawn per episode), ``hurdle_count`` (3), ``hurdle_size`` ([0.5, 2] m), ``between``
    ([0.3, 0.7]), ``hurdle_spread`` (3 m), ``keep_clear`` (1.5 m), ``radius`` (0.5 m),
    ``range_beams`` (16), ``range_max`` (8 m), and {COMMON_OPTIONS_DOC}  Here
    ``start_spread`` is 0.5 m, ``episode_time`` 20 s and ``arena`` 20 m by default."""

DEFAULTS = {"start_spread": 0.5, "episode_time": 20.0, "arena": 20.0}


class HurdlesEnv(QuadpilotEnv):
    __doc__ = f"""Reach a goal past hurdles (``quadpilot/Hurdles-v0``; see
    :mod:`quadpilot.envs.hurdles`).

    {_OPTIONS_DOC}"""

    name = "Hurdles-v0"
    make_task = HurdlesTask
    defaults = DEFAULTS


class HurdlesVectorEnv(QuadpilotVectorEnv):
    __doc__ = f"""``num_envs`` Hurdles environments in one parallel compiled call (as
    :class:`~quadpilot.envs.hover.HoverVectorEnv`).

    {_OPTIONS_DOC}"""

    single = HurdlesEnv
