"""The waypoint follower: straight legs flown from rest to rest, or smooth minimum-snap
trajectories, with hurdle avoidance."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np

from quadpilot.core import guidance as K
from quadpilot.core import trajectory as T
from quadpilot.core.control import SETPOINT_SIZE, wrap_angle
from quadpilot.guidance.avoidance import (
    HurdleMap,
    paper_detect,
    paper_lookahead,
    paper_new_waypoint,
    route_length,
)
from quadpilot.guidance.minimum_snap import Trajectory
from quadpilot.scenario import Guidance, Scenario
from quadpilot.simulation import Simulation

Point3 = tuple[float, float, float]

# After a stop the avoider asked for, the follower waits until the vehicle moves slower than
# SETTLED_SPEED (m/s), or SETTLE_TIME seconds have passed, before it plans from where it is.
SETTLED_SPEED = K.SETTLED_SPEED
SETTLE_TIME = K.SETTLE_TIME
# A replan in flight counts as progress when the way left to the waypoint is this much shorter
# than at the last one that did, m.
PROGRESS = 1.0
# A landing's set-point goes on down at the landing speed for this long past the ground, s, so
# that it is still moving down steadily when the vehicle, a little behind it, touches down.
LANDING_OVERRUN = 5.0


@dataclass(frozen=True)
class Decision:
    """What to fly until the next guidance decision: ``steps`` steps along ``leg``, whose set-point
    started moving ``since_start`` seconds before."""

    leg: np.ndarray
    since_start: float
    steps: int


@dataclass(frozen=True)
class Segment:
    """One segment of a smooth trajectory, as the follower flies it: its ``leg``
    (:meth:`Simulation.segment`), the point it ends at, the route index of the waypoint there
    (None: a detour corner or a point of the trajectory's own), whether the trajectory flies on
    through that point (False: it ends there at rest), and the chords of its sampled curve (the
    planned legs for the cross-track)."""

    leg: np.ndarray
    end: Point3
    waypoint: int | None
    passing: bool
    chords: tuple[tuple[Point3, Point3], ...]


# A planner of smooth trajectories: the points to pass through (N+1, 4: x, y, altitude, yaw, the
# yaw NaN where it is free), from rest to rest; None when it finds none that keeps the limits
# and the clearance (the follower then flies those points stop by stop).
TrajectoryPlanner = Callable[[np.ndarray], Trajectory | None]
# The cross-track is measured against the trajectory's curve sampled this often, s.
CHORD_TIME = 0.25


@dataclass(frozen=True)
class Detection:
    """A hurdle seen ahead: when, where the vehicle was, which hurdles, and what was looked at."""

    time: float
    position: Point3
    hurdles: tuple[int, ...]
    lookahead: tuple[float, float] | None = None


class Avoider(Protocol):
    """How a follower deals with hurdles.  With ``watches_until_reached`` the follower calls
    :meth:`monitor` until the vehicle is at its leg's end, not only while the set-point moves."""

    watches_until_reached: ClassVar[bool]

    def plan(self, start: Point3, target: Point3, now: float) -> list[Point3] | None:
        """The points to fly through from ``start`` (at rest) to ``target``, ending with it;
        None if there is no way."""

    def monitor(self, now: float, position: Point3, previous: Point3, leg_end: Point3,
                target: Point3) -> list[Point3] | GiveUp | None:
        """Called every guidance tick in flight: None to fly on, or the points to fly through
        (ending with ``target``) after the follower has brought the vehicle to rest; a single
        point (``[target]``) asks for a new plan from where the vehicle is then; ``GiveUp`` ends
        the flight hovering where the vehicle comes to rest."""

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


def _distance(a: Point3, b: Point3) -> float:
    """The distance between two points, m, computed as the compiled guidance computes it
    (:func:`quadpilot.core.guidance.distance3`), so that both take the same decisions."""
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@dataclass(frozen=True)
class GiveUp:
    """What an avoider's ``monitor`` returns to end the flight: stop, hover, and report
    ``reason`` (the mission ends ``no_route``)."""

    reason: str


@dataclass
class GeometricAvoider:
    """Shortest detours on the visibility graph of the hurdles grown by the clearance.

    When a leg starts (at rest) the straight segment to its waypoint is tested against the grown
    hurdles; if it enters one, the shortest route that keeps the clearance is flown instead, its
    corners inserted as waypoints.  A leg that starts inside a grown hurdle (the vehicle was
    pushed there) first flies straight out of it, to the nearest point outside.

    In flight, every guidance tick until the vehicle reaches its leg's end measures how near
    the segment from the vehicle to the look-ahead point (or the leg's end if nearer) comes to
    the hurdles.  Should it come within ``band`` (three quarters of the clearance) the vehicle
    has strayed: the follower stops, lets it come to rest and plans again from where it is.
    Progress is guaranteed, whatever pushes the vehicle: the watch is then disarmed (it fires
    again only once the vehicle has been back beyond the clearance and entered the band anew,
    or has been pushed a further quarter of the clearance nearer, or onto the hurdle), and each
    replan must find the way left to the waypoint at least ``PROGRESS`` metres shorter than at
    the last replan that did; after ``max_stalls`` replans that did not, the avoider gives up
    and the flight ends ``no_route`` with the reason.  The way left shrinks by a step at every
    replan that counts, so the number of replans is bounded.
    """

    watches_until_reached: ClassVar[bool] = True

    map: HurdleMap
    lookahead: float
    max_stalls: int = 3
    detections: list[Detection] = field(default_factory=list)
    replans: int = field(init=False, default=0)  # in flight, in all
    stalls: int = field(init=False, default=0)  # replans without progress, this waypoint
    _way_left: float = field(init=False, default=math.inf)  # at the last replan with progress
    fire_below: float | None = field(init=False, default=None)  # None: armed at the band

    @property
    def band(self) -> float:
        """How near a hurdle the vehicle may come before the avoider replans, m."""
        return 0.75 * self.map.clearance

    def plan(self, start: Point3, target: Point3, now: float) -> list[Point3] | None:
        hurdles = self.map.relevant(min(start[2], target[2]))
        here = (start[0], start[1])
        out = self.map.escape(here, hurdles)
        if out is None:
            return None
        route = self.map.shortest_route(out, (target[0], target[1]), hurdles)
        if route is None:
            return None
        if out != here:
            route = [here, *route]
        if len(route) > 2:
            blocking = self.map.blocking_hurdles(here, (target[0], target[1]), hurdles)
            self.detections.append(Detection(now, start, tuple(blocking)))
        return _along(start, route, target[2])

    def monitor(self, now: float, position: Point3, previous: Point3, leg_end: Point3,
                target: Point3) -> list[Point3] | GiveUp | None:
        here = (position[0], position[1])
        # the compiled guidance's own look-ahead, so that both see the same point
        point = K.geometric_lookahead(position[0], position[1], leg_end[0], leg_end[1],
                                      self.lookahead)
        hurdles = self.map.relevant(min(position[2], leg_end[2]))
        nearest, near = self.map.clearance_ahead(here, point, hurdles)
        if nearest >= self.map.clearance:
            self.fire_below = None  # back beyond the clearance: watch again
            return None
        if nearest >= (self.band if self.fire_below is None else self.fire_below):
            return None
        self.fire_below = max(nearest - 0.25 * self.map.clearance, 1e-6)
        self.detections.append(Detection(now, position, tuple(near), point))
        self.replans += 1
        way_left = self._way_left_from(here, (target[0], target[1]), hurdles)
        if way_left <= self._way_left - PROGRESS:
            self._way_left = way_left
            self.stalls = 0
        else:
            self.stalls += 1
        if self.stalls > self.max_stalls:
            names = ", ".join(repr(self.map.scenario.hurdle_name(i)) for i in near)
            where = f"onto {names}" if nearest <= 0.0 else f"within {nearest:.2f} m of {names}"
            return GiveUp(f"pushed {where} {self.stalls} times "
                          f"without getting nearer waypoint {list(target)} (the clearance is "
                          f"{self.map.clearance:g} m)")
        return [target]  # plan again from rest

    def _way_left_from(self, here: tuple[float, float], target: tuple[float, float],
                       hurdles: tuple[int, ...]) -> float:
        out = self.map.escape(here, hurdles)
        route = None if out is None else self.map.shortest_route(out, target, hurdles)
        if out is None or route is None:
            return math.inf
        return math.dist(here, out) + route_length(route)

    def reached(self, waypoint: int) -> None:
        self.stalls = 0
        self._way_left = math.inf
        self.fire_below = None  # a new leg is watched at the band again


@dataclass
class PaperAvoider:
    """The paper's method: look-ahead detection (eqs. 16–18) and the three-step maneuver.

    Every guidance tick the look-ahead point is taken ``lookahead`` metres ahead along the line
    through the previous and the current position, and tested against every hurdle edge as an
    infinite line.  On a detection the signal is held (that hurdle is not tested again until the
    waypoint is reached), the vertex closest to the next waypoint is pushed outward by the
    clearance and inserted as a waypoint; the vehicle stops, flies to it, then to the waypoint.
    """

    watches_until_reached: ClassVar[bool] = False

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
        detection = paper_detect(point, self.scenario, self.held, K.PAPER_THRESHOLD)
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
    waypoint it hovers there for ``final_hover`` seconds and is done; with ``guidance.land`` it
    descends instead, its set-point moving straight down at ``guidance.landing_speed`` through
    the ground (so that the vehicle meets the ground at that speed, not slowing down for it),
    until the simulation reports the vehicle on the ground; the set-point then comes smoothly to
    rest below the ground under the vehicle, which rests pressed onto it for ``final_hover``
    seconds, and the follower is done (``landed_at`` and ``finished_at`` say when it touched
    down; no avoider watches the descent).  An ``avoider`` plans each
    leg and watches every tick in flight; when it asks to, the follower stops the set-point
    smoothly where it is heading, lets the vehicle come to rest, and flies the points it returns
    (or plans again from the vehicle's position, or ends hovering with the avoider's reason).

    Decisions are taken every ``tick`` steps.  With no avoider watching, no decision can change
    anything while a leg's set-point is still moving, so those ticks are passed over in one block:
    the result is the same as deciding at every tick, with far fewer returns to Python.

    With a ``planner`` (``guidance.trajectory: minimum_snap``) the follower flies smooth
    trajectories instead: from each point where it is at rest (the start, a held waypoint, the
    end of an avoider's stop) it plans one trajectory through every waypoint up to the next one
    where it must be at rest (held, or the last), through the avoider's detour corners on each
    leg, and flies it segment by segment, passing the waypoints on the way without stopping (each
    counts as reached when the set-point passes it).  Should the planner find none, that
    stretch is flown stop by stop.  Each waypoint has its own ``holds`` entry and heading
    (``headings``, rad; None: keep the heading); along a straight leg the heading turns with the
    distance covered, along a trajectory with its yaw polynomial.
    """

    simulation: Simulation
    route: list[Point3]
    guidance: Guidance
    tick: int
    avoider: Avoider | None = None
    yaw: float = 0.0
    planner: TrajectoryPlanner | None = None
    holds: list[float] | None = None  # per route point (the first unused): default guidance.hold
    headings: list[float | None] | None = None  # per route point, rad: None keeps the heading
    reached: list[float] = field(default_factory=list)
    inserted: list[Point3] = field(default_factory=list)
    legs: list[tuple[Point3, Point3]] = field(default_factory=list)
    finished_at: float | None = None
    landed_at: float | None = None  # with guidance.land: when the vehicle touched down, s
    failure: str | None = None
    # the planned time: the planned motion of every leg or trajectory started, and the holds, s
    planned_time: float = 0.0
    trajectories: list[Trajectory] = field(default_factory=list)  # as planned, in order
    _target_index: int = field(init=False, default=1)
    _segments: list[Segment] = field(init=False, default_factory=list)  # still to fly
    _segment: Segment | None = field(init=False, default=None)  # the one flown
    _queue: list[Point3] = field(init=False, default_factory=list)
    _leg: np.ndarray = field(init=False)
    _leg_end: Point3 = field(init=False)
    _leg_started: float = field(init=False, default=0.0)
    _arrival: float = field(init=False, default=0.0)
    _hold_until: float | None = field(init=False, default=None)
    _stopping: list[Point3] | GiveUp | None = field(init=False, default=None)
    _previous: Point3 | None = field(init=False, default=None)
    _failed_at: float = field(init=False, default=0.0)
    _landing: bool = field(init=False, default=False)  # descending to land

    def __post_init__(self) -> None:
        if len(self.route) < 2:
            raise ValueError("a route needs a start and at least one waypoint")
        self._leg = self.simulation.leg(self.route[0], self.route[0], speed=1.0,
                                        acceleration=1.0, yaw=self.yaw)
        self._plan_to_target(self.route[0], 0.0)
        if self._queue or self._segments:
            self._start_next(self.route[0], 0.0)
        else:  # no way to the first waypoint: hover where the flight starts
            self._start_leg(self.route[0], self.route[0], 0.0)

    @property
    def target(self) -> Point3:
        """The (real) waypoint being flown to."""
        return self.route[self._target_index]

    def _hold(self, index: int) -> float:
        return self.guidance.hold if self.holds is None else self.holds[index]

    def _heading(self, index: int) -> float | None:
        return None if self.headings is None else self.headings[index]

    def _points_to(self, start: Point3, index: int, now: float) -> list[Point3] | None:
        """The points to fly through from ``start`` (at rest) to waypoint ``index``, ending with
        it (the avoider's plan), or None (with :attr:`failure` set) if there is no way."""
        target = self.route[index]
        points = [target] if self.avoider is None else self.avoider.plan(start, target, now)
        if points is None:
            self.failure = (f"no way to waypoint {index - 1} {list(target)} from "
                            f"{[round(v, 3) for v in start]} that keeps the clearance")
        return points

    def _plan_to_target(self, start: Point3, now: float, points: list[Point3] | None = None
                        ) -> None:
        """Plan from ``start`` (at rest) to the target: through ``points`` if given (an
        avoider's), else the avoider's plan; with a planner on through the waypoints after it up
        to the next one where the vehicle must be at rest."""
        self._queue = []
        self._segments = []
        if points is None:
            points = self._points_to(start, self._target_index, now)
            if points is None:
                return
        self.inserted.extend(points[:-1])
        if self.planner is not None and self._plan_trajectory(start, points, now):
            return
        self._queue = list(points)

    def _plan_trajectory(self, start: Point3, points: list[Point3], now: float) -> bool:
        """Plan one smooth trajectory from ``start`` through ``points`` (to the target) and on
        through the waypoints up to the next rest; False if the planner found none (nothing is
        then changed but the avoider's inserted points of the later legs)."""
        assert self.planner is not None
        heading = self._yaw_now(now)
        joints: list[tuple[Point3, float, int | None]] = [(start, heading, None)]
        index = self._target_index
        inserted = len(self.inserted)
        while True:
            wanted = self._heading(index)
            if wanted is not None:
                heading += wrap_angle(wanted - heading)  # the shorter way round
            joints.extend((point, math.nan, None) for point in points[:-1])
            joints.append((points[-1], heading, index))
            if index == len(self.route) - 1 or self._hold(index) > 0.0:
                break
            index += 1
            later = self._points_to(self.route[index - 1], index, now)
            if later is None:  # no way on from that waypoint: the trajectory ends there
                self.failure = None
                break
            self.inserted.extend(later[:-1])
            points = later
        rows = np.array([(*point, yaw) for point, yaw, _ in joints], dtype=np.float64)
        trajectory = self.planner(rows)
        if trajectory is None:
            del self.inserted[inserted:]
            return False
        self.trajectories.append(trajectory)
        self.planned_time += trajectory.duration
        self._segments = self._segments_of(trajectory, joints)
        return True

    def _segments_of(self, trajectory: Trajectory,
                     joints: list[tuple[Point3, float, int | None]]) -> list[Segment]:
        """The segments of ``trajectory``, each with the route index of the waypoint it ends at
        (the trajectory's joints are some of ``joints`` in order, every waypoint among them,
        with points of its own between)."""
        segments: list[Segment] = []
        following = 1  # the next of joints to meet
        count = len(trajectory.durations)
        for i in range(count):
            end = tuple(float(v) for v in trajectory.points[i + 1, :3])
            waypoint = None
            # the next of joints at this point: the planner may have thinned corners away
            # (never a waypoint) and put points of its own between them
            ahead = following
            while ahead < len(joints) and joints[ahead][0] != end:
                ahead += 1
            while ahead < len(joints) and joints[ahead][0] == end:
                waypoint = joints[ahead][2] if joints[ahead][2] is not None else waypoint
                ahead += 1
                following = ahead
            start_time = float(trajectory.starts[i])
            duration = float(trajectory.durations[i])
            pieces = max(2, math.ceil(duration / CHORD_TIME))
            times = start_time + duration * np.arange(pieces + 1) / pieces
            sampled = trajectory.evaluate(times)[:, :3]
            chords = tuple(((float(a[0]), float(a[1]), float(a[2])),
                            (float(b[0]), float(b[1]), float(b[2])))
                           for a, b in itertools.pairwise(sampled))
            leg = self.simulation.segment(trajectory.coefficients[i], duration)
            segments.append(Segment(leg, (end[0], end[1], end[2]), waypoint, i < count - 1,
                                    chords))
        return segments

    def _yaw_now(self, now: float) -> float:
        """The heading of the set-point now, rad."""
        values = np.zeros(SETPOINT_SIZE)
        T.leg_setpoint(self._leg, now - self._leg_started, values)
        return float(values[3])

    def _start_next(self, start: Point3, now: float) -> None:
        """Start flying what was planned next: a segment of the trajectory, or a straight leg
        from ``start`` to the next point."""
        if self._segments:
            self._start_segment(self._segments.pop(0), now)
            return
        self._start_leg(start, self._queue.pop(0), now)

    def _start_segment(self, segment: Segment, now: float) -> None:
        self._segment = segment
        self._leg = segment.leg
        self._leg_end = segment.end
        self._leg_started = now
        self._arrival = now + self.simulation.leg_duration(self._leg)
        self._hold_until = None
        self.legs.extend(segment.chords)

    def _start_leg(self, start: Point3, end: Point3, now: float) -> None:
        yaw = self._yaw_now(now)
        wanted = self._heading(self._target_index) if not self._queue else None
        turn = 0.0 if wanted is None else wrap_angle(wanted - yaw)
        self._leg = self.simulation.leg(start, end, speed=self.guidance.cruise_speed,
                                        acceleration=self.guidance.acceleration, yaw=yaw,
                                        yaw_change=turn)
        self._segment = None
        self._leg_end = end
        self._leg_started = now
        self._arrival = now + self.simulation.leg_duration(self._leg)
        self.planned_time += self._arrival - now
        self._hold_until = None
        self.legs.append((start, end))

    def _pass(self, now: float) -> None:
        """The set-point has reached the end of a segment the trajectory flies on through: count
        the waypoint there as reached, and fly the next segment."""
        assert self._segment is not None
        waypoint = self._segment.waypoint
        if waypoint is not None:
            self.reached.append(now)
            if self.avoider is not None:
                self.avoider.reached(waypoint)
            self._target_index = waypoint + 1
        self._start_segment(self._segments.pop(0), now)

    def _watched(self, now: float) -> Point3:
        """The point the avoider looks toward: the leg's end, or along a trajectory's segment
        where its set-point is now (the vehicle's way back to the curve that was planned to keep
        the clearance; the compiled guidance computes the same point)."""
        if self._segment is None:
            return self._leg_end
        x, y, z = T.segment_position(self._leg, now - self._leg_started)
        return (x, y, -z)

    def _hover(self, now: float) -> Decision:
        return Decision(self._leg, now - self._leg_started, self.tick)

    def _start_descent(self, now: float) -> None:
        """A leg straight down from the last waypoint at the landing speed, whose set-point goes
        on down past the ground for LANDING_OVERRUN seconds (the leg recorded for the cross-track
        ends on the ground)."""
        speed = self.guidance.landing_speed
        x, y, altitude = self._leg_end
        # the profile's slow-down covers speed·ramp/2 with ramp = π·speed/(2·acceleration)
        slow_down = math.pi * speed * speed / (4.0 * self.guidance.acceleration)
        below = speed * LANDING_OVERRUN + slow_down
        self._leg = self.simulation.leg(self._leg_end, (x, y, -below), speed=speed,
                                        acceleration=self.guidance.acceleration,
                                        yaw=self._yaw_now(now))
        self._segment = None
        self._leg_end = (x, y, -below)
        self._leg_started = now
        self._arrival = now + self.simulation.leg_duration(self._leg)
        self._hold_until = None
        self.legs.append(((x, y, altitude), (x, y, min(altitude, 0.0))))
        self._landing = True

    def _descend(self, now: float, position: Point3) -> Decision | None:
        """The next block of a landing: on down until the simulation reports the vehicle on the
        ground, then the set-point brought to rest below the ground, right under the vehicle
        where it rests (``position``), so that the controller asks for no tilt there."""
        if not self.simulation.on_ground:
            return self._hover(now)
        self._landing = False
        self.landed_at = now
        self.finished_at = now
        self._leg = self.simulation.stop(self._leg, now - self._leg_started,
                                         self.guidance.acceleration)
        self._leg[T.LEG_START] = position[0]  # the stop moves straight down from there
        self._leg[T.LEG_START + 1] = position[1]
        self._leg_started = now
        if self.guidance.final_hover <= 0.0:
            return None
        return self._hover(now)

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
        if self._landing:  # straight down over the last waypoint: no avoider watches
            return self._descend(now, position)
        arrived = now >= self._arrival - 0.5 * dt
        # an avoider watches while the set-point moves; the geometric one also while the vehicle
        # has not come to its leg's end (a push may hold it off the end, in the clearance band)
        watching = not arrived or (
            self.avoider is not None and self.avoider.watches_until_reached
            and _distance(position, self._leg_end) > self.guidance.acceptance_radius)
        if (self._segment is not None and self._segment.passing and arrived
                and self._stopping is None):  # on into the trajectory's next segment
            self._pass(now)
            arrived = False
            watching = True
        if self.avoider is not None and self._stopping is None and watching:
            points = self.avoider.monitor(now, position, previous, self._watched(now),
                                          self.target)
            if points is not None:
                self._stopping = points
                self._segment = None
                self._leg = self.simulation.stop(self._leg, now - self._leg_started,
                                                 self.guidance.acceleration)
                stop_point = self.simulation.leg_reference(self._leg, math.inf)
                self._leg_end = (float(stop_point[0]), float(stop_point[1]), float(stop_point[2]))
                self._leg_started = now
                self._arrival = now + self.simulation.leg_duration(self._leg)
                return self._hover(now)
        if arrived:
            if self._stopping is not None:
                speed = _distance(position, previous) / (self.tick * dt)
                if speed > SETTLED_SPEED and now < self._arrival + SETTLE_TIME - 0.5 * dt:
                    return self._hover(now)  # let the vehicle come to rest first
                # at rest after a stop: fly what the avoider asked for
                points = self._stopping
                self._stopping = None
                if isinstance(points, GiveUp):
                    self.failure = points.reason
                    self._failed_at = now
                    return self._hover(now)
                if len(points) == 1:  # plan again, from where the vehicle is
                    self._plan_to_target(position, now)
                    if self.failure is not None:
                        self._failed_at = now
                        return self._hover(now)
                    self._start_next(position, now)
                else:
                    self._plan_to_target(self._leg_end, now, points)
                    self._start_next(self._leg_end, now)
            elif _distance(position, self._leg_end) <= self.guidance.acceptance_radius:
                if self._hold_until is None:
                    hold = self._hold(self._target_index) if not self._queue else 0.0
                    self._hold_until = now + hold
                    self.planned_time += hold
                    if not self._queue:
                        self.reached.append(now)
                        if self.avoider is not None:
                            self.avoider.reached(self._target_index)
                if now >= self._hold_until - 0.5 * dt:
                    if self._queue:
                        self._start_next(self._leg_end, now)
                    elif self._target_index == len(self.route) - 1:
                        if self.guidance.land:
                            self._start_descent(now)
                            return self._descend(now, position)
                        self.finished_at = now
                        if self.guidance.final_hover <= 0.0:
                            return None
                    else:
                        self._target_index += 1
                        self._plan_to_target(self._leg_end, now)
                        if self.failure is not None:
                            self._failed_at = now
                            return self._hover(now)
                        self._start_next(self._leg_end, now)
            if now >= self._arrival - 0.5 * dt or self.avoider is not None:
                return self._hover(now)
        if self.avoider is not None:
            return self._hover(now)
        # the set-point is still moving: fly on to the first tick at or after its arrival
        tick_time = self.tick * dt
        ticks = max(1, math.ceil((self._arrival - now) / tick_time - 1e-9))
        return Decision(self._leg, now - self._leg_started, ticks * self.tick)

    def guide(self, guide: np.ndarray, held: np.ndarray) -> None:
        """Write the follower's state between decisions into ``guide`` (``GUIDE_*`` of
        :mod:`quadpilot.core.guidance`, the mission's own entries left as they are) and the
        paper avoider's held hurdles into ``held``, for the compiled guidance to fly on until the
        follower acts again."""
        guide[K.GUIDE_LEG : K.GUIDE_LEG + SETPOINT_SIZE] = self._leg
        guide[K.GUIDE_LEG_STARTED] = self._leg_started
        guide[K.GUIDE_ARRIVAL] = self._arrival
        over = self.finished_at is not None or self.failure is not None
        guide[K.GUIDE_FINISHED] = 1.0 if over else 0.0
        guide[K.GUIDE_END] = (self.finished_at if self.finished_at is not None
                              else self._failed_at)
        guide[K.GUIDE_FINAL_HOVER] = self.guidance.final_hover
        guide[K.GUIDE_LANDING] = 1.0 if self._landing else 0.0
        guide[K.GUIDE_STOPPING] = 0.0 if self._stopping is None else 1.0
        guide[K.GUIDE_HOLD_UNTIL] = math.nan if self._hold_until is None else self._hold_until
        guide[K.GUIDE_LEG_END : K.GUIDE_LEG_END + 3] = self._leg_end
        guide[K.GUIDE_ACCEPTANCE] = self.guidance.acceptance_radius
        guide[K.GUIDE_TICK] = self.tick
        segment = self._segment
        guide[K.GUIDE_PASSING] = 1.0 if segment is not None and segment.passing else 0.0
        guide[K.GUIDE_ALONG] = 0.0 if segment is None else 1.0
        if self._previous is None:
            guide[K.GUIDE_HAS_PREVIOUS] = 0.0
        else:
            guide[K.GUIDE_PREVIOUS : K.GUIDE_PREVIOUS + 3] = self._previous
            guide[K.GUIDE_HAS_PREVIOUS] = 1.0
        held[:] = 0.0
        avoider = self.avoider
        guide[K.GUIDE_UNTIL_REACHED] = 1.0 if (avoider is not None
                                               and avoider.watches_until_reached) else 0.0
        if avoider is None:
            guide[K.GUIDE_MONITOR] = K.MONITOR_NONE
        elif isinstance(avoider, GeometricAvoider):
            guide[K.GUIDE_MONITOR] = K.MONITOR_GEOMETRIC
            guide[K.GUIDE_LOOKAHEAD] = avoider.lookahead
            guide[K.GUIDE_CLEARANCE] = avoider.map.clearance
            guide[K.GUIDE_BAND] = avoider.band
            guide[K.GUIDE_FIRE_BELOW] = (math.nan if avoider.fire_below is None
                                         else avoider.fire_below)
        elif isinstance(avoider, PaperAvoider):
            guide[K.GUIDE_MONITOR] = K.MONITOR_PAPER
            guide[K.GUIDE_LOOKAHEAD] = avoider.scenario.avoidance.lookahead
            for index in avoider.held:
                held[index] = 1.0
        else:  # an avoider of the caller's own: it is asked in Python at every tick
            guide[K.GUIDE_MONITOR] = K.MONITOR_PYTHON

    def absorb(self, guide: np.ndarray) -> None:
        """Take back what the compiled guidance changed while flying on (:meth:`guide`): the
        position at the last tick, and the geometric avoider's threshold."""
        if guide[K.GUIDE_HAS_PREVIOUS] != 0.0:
            self._previous = (float(guide[K.GUIDE_PREVIOUS]), float(guide[K.GUIDE_PREVIOUS + 1]),
                              float(guide[K.GUIDE_PREVIOUS + 2]))
        if isinstance(self.avoider, GeometricAvoider):
            below = float(guide[K.GUIDE_FIRE_BELOW])
            self.avoider.fire_below = None if math.isnan(below) else below
