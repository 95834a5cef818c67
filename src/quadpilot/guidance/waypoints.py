"""The waypoint follower: straight legs flown from rest to rest, with hurdle avoidance."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from quadpilot.guidance.avoidance import (
    HurdleMap,
    paper_detect,
    paper_lookahead,
    paper_new_waypoint,
)
from quadpilot.scenario import Guidance, Scenario
from quadpilot.simulation import Simulation

Point3 = tuple[float, float, float]


@dataclass(frozen=True)
class Decision:
    """What to fly until the next guidance decision: ``steps`` steps along ``leg``, whose set-point
    started moving ``since_start`` seconds before."""

    leg: np.ndarray
    since_start: float
    steps: int


@dataclass(frozen=True)
class Detection:
    """A hurdle seen ahead: when, where the vehicle was, which hurdles, and what was looked at."""

    time: float
    position: Point3
    hurdles: tuple[int, ...]
    lookahead: tuple[float, float] | None = None


class Avoider(Protocol):
    """How a follower deals with hurdles."""

    def plan(self, start: Point3, target: Point3, now: float) -> list[Point3] | None:
        """The points to fly through from ``start`` (at rest) to ``target``, ending with it;
        None if there is no way."""

    def monitor(self, now: float, position: Point3, previous: Point3, leg_end: Point3,
                target: Point3) -> list[Point3] | None:
        """Called every guidance tick in flight: None to fly on, or the points to fly through
        (ending with ``target``) after the follower has brought the vehicle to rest."""

    def reached(self, waypoint: int) -> None:
        """The follower reached real waypoint ``waypoint``."""


def _along(start: Point3, route: list[tuple[float, float]], end_altitude: float) -> list[Point3]:
    """A 2-D route from ``start`` given altitudes that change evenly with distance to
    ``end_altitude``; the first point (``start`` itself) is left out."""
    total = sum(math.dist(a, b) for a, b in itertools.pairwise(route))
    points: list[Point3] = []
    covered = 0.0
    for a, b in itertools.pairwise(route):
        covered += math.dist(a, b)
        fraction = covered / total if total > 0.0 else 1.0
        points.append((b[0], b[1], start[2] + fraction * (end_altitude - start[2])))
    return points


@dataclass
class GeometricAvoider:
    """Shortest detours on the visibility graph of the hurdles grown by the clearance.

    When a leg starts (at rest) the straight segment to its waypoint is tested against the grown
    hurdles; if it enters one, the shortest route that keeps the clearance is flown instead, its
    corners inserted as waypoints.  In flight, every guidance tick tests the segment from the
    vehicle to the look-ahead point (or the leg's end if nearer) against the grown hurdles less a
    quarter of the clearance; should it enter one (the vehicle has strayed), the follower stops and
    plans again from where it came to rest.
    """

    map: HurdleMap
    lookahead: float
    detections: list[Detection] = field(default_factory=list)

    def plan(self, start: Point3, target: Point3, now: float) -> list[Point3] | None:
        hurdles = self.map.relevant(min(start[2], target[2]))
        route = self.map.shortest_route((start[0], start[1]), (target[0], target[1]), hurdles)
        if route is None:
            return None
        if len(route) > 2:
            blocking = self.map.blocking_hurdles((start[0], start[1]), (target[0], target[1]),
                                                 hurdles)
            self.detections.append(Detection(now, start, tuple(blocking)))
        return _along(start, route, target[2])

    def monitor(self, now: float, position: Point3, previous: Point3, leg_end: Point3,
                target: Point3) -> list[Point3] | None:
        ahead = np.array(leg_end[:2]) - np.array(position[:2])
        distance = float(np.linalg.norm(ahead))
        if distance < 1e-6:
            return None
        reach = min(self.lookahead, distance)
        point = (position[0] + ahead[0] / distance * reach,
                 position[1] + ahead[1] / distance * reach)
        hurdles = self.map.relevant(min(position[2], leg_end[2]))
        strayed = self.map.strayed((position[0], position[1]), point, hurdles)
        if not strayed:
            return None
        self.detections.append(Detection(now, position, tuple(strayed), point))
        return [target]  # plan again from rest

    def reached(self, waypoint: int) -> None:
        return None


@dataclass
class PaperAvoider:
    """The paper's method: look-ahead detection (eqs. 16–18) and the three-step maneuver.

    Every guidance tick the look-ahead point is taken ``lookahead`` metres ahead along the line
    through the previous and the current position, and tested against every hurdle edge as an
    infinite line.  On a detection the signal is held (that hurdle is not tested again until the
    waypoint is reached), the vertex closest to the next waypoint is pushed outward by the
    clearance and inserted as a waypoint; the vehicle stops, flies to it, then to the waypoint.
    """

    scenario: Scenario
    detections: list[Detection] = field(default_factory=list)
    held: set[int] = field(default_factory=set)

    def plan(self, start: Point3, target: Point3, now: float) -> list[Point3] | None:
        return [target]

    def monitor(self, now: float, position: Point3, previous: Point3, leg_end: Point3,
                target: Point3) -> list[Point3] | None:
        point = paper_lookahead((position[0], position[1]), (previous[0], previous[1]),
                                self.scenario.avoidance.lookahead)
        if point is None:
            return None
        detection = paper_detect(point, self.scenario, self.held)
        if detection is None:
            return None
        self.held.add(detection.hurdle)
        self.detections.append(Detection(now, position, (detection.hurdle,), point))
        x, y = paper_new_waypoint(self.scenario, detection.hurdle, (target[0], target[1]))
        return [(x, y, target[2]), target]

    def reached(self, waypoint: int) -> None:
        self.held.clear()


@dataclass
class WaypointFollower:
    """Flies ``route[0] → route[1] → …`` (each ``[x, y, altitude]``), one straight leg at a time.

    Each leg's set-point moves from the leg's start to its end at the cruise speed and stops there
    (so the position loop never sees a 20 m step, and no corner is cut, inserted ones included).
    A waypoint is reached when the set-point has arrived and the vehicle is within the acceptance
    radius; the follower then holds for ``hold`` seconds and starts the next leg.  After the last
    waypoint it hovers there for ``final_hover`` seconds and is done.  An ``avoider`` plans each
    leg and watches every tick in flight; when it asks to, the follower stops the set-point
    smoothly where it is heading and flies the points it returns.

    Decisions are taken every ``tick`` steps.  With no avoider watching, no decision can change
    anything while a leg's set-point is still moving, so those ticks are passed over in one block:
    the result is the same as deciding at every tick, with far fewer returns to Python.
    """

    simulation: Simulation
    route: list[Point3]
    guidance: Guidance
    tick: int
    avoider: Avoider | None = None
    yaw: float = 0.0
    reached: list[float] = field(default_factory=list)
    inserted: list[Point3] = field(default_factory=list)
    legs: list[tuple[Point3, Point3]] = field(default_factory=list)
    finished_at: float | None = None
    failure: str | None = None
    _target_index: int = field(init=False, default=1)
    _queue: list[Point3] = field(init=False, default_factory=list)
    _leg: np.ndarray = field(init=False)
    _leg_end: Point3 = field(init=False)
    _leg_started: float = field(init=False, default=0.0)
    _arrival: float = field(init=False, default=0.0)
    _hold_until: float | None = field(init=False, default=None)
    _stopping: list[Point3] | None = field(init=False, default=None)
    _previous: Point3 | None = field(init=False, default=None)
    _failed_at: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if len(self.route) < 2:
            raise ValueError("a route needs a start and at least one waypoint")
        self._plan_to_target(self.route[0], 0.0)
        if self._queue:
            self._start_leg(self.route[0], self._queue.pop(0), 0.0)
        else:  # no way to the first waypoint: hover where the flight starts
            self._start_leg(self.route[0], self.route[0], 0.0)

    @property
    def target(self) -> Point3:
        """The (real) waypoint being flown to."""
        return self.route[self._target_index]

    def _plan_to_target(self, start: Point3, now: float) -> None:
        points = [self.target] if self.avoider is None else self.avoider.plan(start, self.target,
                                                                                now)
        if points is None:
            self.failure = (f"no way to waypoint {self._target_index - 1} "
                            f"{list(self.target)} from {[round(v, 3) for v in start]} that "
                            "keeps the clearance")
            self._queue = []
            return
        self.inserted.extend(points[:-1])
        self._queue = list(points)

    def _start_leg(self, start: Point3, end: Point3, now: float) -> None:
        self._leg = self.simulation.leg(start, end, speed=self.guidance.cruise_speed,
                                        acceleration=self.guidance.acceleration, yaw=self.yaw)
        self._leg_end = end
        self._leg_started = now
        self._arrival = now + self.simulation.leg_duration(self._leg)
        self._hold_until = None
        self.legs.append((start, end))

    def _hover(self, now: float) -> Decision:
        return Decision(self._leg, now - self._leg_started, self.tick)

    def decide(self, now: float, position: Point3) -> Decision | None:
        """The next block to fly, or None when the flight is over.  ``position`` is
        ``[x, y, altitude]``, the vehicle's now."""
        dt = self.simulation.dt
        previous = self._previous if self._previous is not None else position
        self._previous = position
        if self.finished_at is not None or self.failure is not None:
            end = self.finished_at if self.finished_at is not None else self._failed_at
            if now >= end + self.guidance.final_hover - 0.5 * dt:
                return None
            return self._hover(now)
        arrived = now >= self._arrival - 0.5 * dt
        if self.avoider is not None and self._stopping is None and not arrived:
            points = self.avoider.monitor(now, position, previous, self._leg_end, self.target)
            if points is not None:
                self._stopping = points
                self._leg = self.simulation.stop(self._leg, now - self._leg_started,
                                                 self.guidance.acceleration)
                stop_point = self.simulation.leg_reference(self._leg, math.inf)
                self._leg_end = (float(stop_point[0]), float(stop_point[1]), float(stop_point[2]))
                self._leg_started = now
                self._arrival = now + self.simulation.leg_duration(self._leg)
                return self._hover(now)
        if arrived:
            if self._stopping is not None:
                # at rest after a stop: fly what the avoider asked for, planned from here
                points = self._stopping
                self._stopping = None
                if len(points) == 1:
                    self._plan_to_target(self._leg_end, now)
                    if self.failure is not None:
                        self._failed_at = now
                        return self._hover(now)
                else:
                    self.inserted.extend(points[:-1])
                    self._queue = list(points)
                self._start_leg(self._leg_end, self._queue.pop(0), now)
            elif math.dist(position, self._leg_end) <= self.guidance.acceptance_radius:
                if self._hold_until is None:
                    self._hold_until = now + (self.guidance.hold if not self._queue else 0.0)
                    if not self._queue:
                        self.reached.append(now)
                        if self.avoider is not None:
                            self.avoider.reached(self._target_index)
                if now >= self._hold_until - 0.5 * dt:
                    if self._queue:
                        self._start_leg(self._leg_end, self._queue.pop(0), now)
                    elif self._target_index == len(self.route) - 1:
                        self.finished_at = now
                        if self.guidance.final_hover <= 0.0:
                            return None
                    else:
                        self._target_index += 1
                        self._plan_to_target(self._leg_end, now)
                        if self.failure is not None:
                            self._failed_at = now
                            return self._hover(now)
                        self._start_leg(self._leg_end, self._queue.pop(0), now)
            if now >= self._arrival - 0.5 * dt or self.avoider is not None:
                return self._hover(now)
        if self.avoider is not None:
            return self._hover(now)
        # the set-point is still moving: fly on to the first tick at or after its arrival
        tick_time = self.tick * dt
        ticks = max(1, math.ceil((self._arrival - now) / tick_time - 1e-9))
        return Decision(self._leg, now - self._leg_started, ticks * self.tick)
