"""Flying a scenario: the autopilot ties guidance, the compiled loop and the log together, and
the :class:`Mission` it returns owns the log and says how the mission went."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import shapely

from quadpilot.core import state as S
from quadpilot.errors import InputError
from quadpilot.flight import Flight, FlightCrashed, FlightDiverged
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.guidance.waypoints import (
    Avoider,
    Decision,
    Detection,
    GeometricAvoider,
    PaperAvoider,
    WaypointFollower,
)
from quadpilot.metrics import distance_to_polyline, footprint_distance, hurdle_clearance
from quadpilot.scenario import Hurdle, Scenario, load_scenario
from quadpilot.simulation import Simulation, step_count

Progress = Callable[[float], None]

MissionStatus = Literal["completed", "crashed", "diverged", "time_limit", "no_route",
                        "off_track", "error", "interrupted"]

Point3 = tuple[float, float, float]


@dataclass(frozen=True)
class Mission:
    """A flown scenario: its log and what happened.

    ``status`` is ``"completed"`` (every waypoint reached, and with ``guidance.land`` landed),
    ``"crashed"`` (the vehicle's ``body_radius`` sphere touched a hurdle, or it touched the
    ground faster than its ``crash_speed`` or tilted more than its ``crash_tilt``: ``contact``
    says what, where and how fast, and the log ends at the contact), ``"time_limit"`` (the
    scenario's time ran out), ``"no_route"`` (no way on keeps the clearance: it ended hovering),
    ``"diverged"`` (the numbers failed), ``"error"`` (something else failed in flight, guidance
    or geometry: a bug to report) or ``"interrupted"`` (Ctrl-C), with the reason in ``message``;
    in every case ``flight`` holds the log up to the end.  A flight that ended otherwise well is
    ``"off_track"`` when it strayed farther than ``guidance.max_cross_track`` from the planned
    legs: not a success.  (There is no ``"collided"`` any more: a track cannot enter a hurdle
    without the body touching it first, which ends the flight ``"crashed"``.)
    """

    flight: Flight
    scenario: Scenario
    status: MissionStatus
    message: str
    reached_times: tuple[float, ...]  # when each waypoint was reached, s
    finished_at: float | None  # when the last waypoint was reached, s
    wall_time_s: float
    detections: tuple[Detection, ...] = ()  # hurdles seen ahead
    inserted: tuple[Point3, ...] = ()  # waypoints the avoider added
    legs: tuple[tuple[Point3, Point3], ...] = ()  # the legs flown, with any detour
    reference_length_m: float | None = None  # shortest safe route through the waypoints
    # to the hurdles (m), over every step flown: measured in flight when the log skips steps,
    # on the log after the flight otherwise; None without a hurdle beside the track
    min_clearance_m: float | None = None
    # per logged row, the 3-D distance (m) from the vehicle to the planned legs (the start, then
    # each waypoint, with any detour the avoider inserted)
    cross_track_m: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0),
                                                  repr=False, compare=False)
    contact: Contact | None = None  # what a crashed flight hit, where and how fast

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as CSV (:meth:`Flight.to_csv`)."""
        return self.flight.to_csv(path)

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as Parquet (:meth:`Flight.to_parquet`; needs ``quadpilot[parquet]``)."""
        return self.flight.to_parquet(path)

    def to_pandas(self) -> Any:
        """The log as a pandas DataFrame indexed by time (:meth:`Flight.to_pandas`)."""
        return self.flight.to_pandas()

    def summary(self) -> dict[str, Any]:
        """The figures of the mission, as written to ``summary.json``.

        Cross-track distances are measured in 3-D from the flown track to the planned legs (from
        the start through every waypoint in order, with any detour the avoider inserted), over
        the whole flight.  ``min_clearance_m`` is the smallest horizontal distance from the track
        to a hurdle it is not above (negative if inside one), None without hurdles.  It, the
        largest tilt and the saturated fraction count every step flown, however sparse the log
        (``simulation.log_rate``); the other figures are measured on the logged rows.

        ``collided`` says that the body touched a hurdle (the flight then ``crashed``), and
        ``crash`` what a crashed flight hit (``{"what": "hurdle" or "ground", "hurdle": name or
        None, "time_s", "position_m": [x, y, altitude], "speed_mps"}``, None otherwise).
        ``landed`` is true when the flight ended resting on the ground after a touchdown that
        was not a crash, and ``touchdown_speed_mps`` is the speed of the touchdown that brought it
        down to rest there or crashed it (None if the flight did not end on the ground: a hop at
        take-off is not a landing); ``wind_speed_mean_mps`` and ``wind_speed_max_mps`` are
        the mean and the largest speed of the air met, over every step (0 in still air).

        With an estimator (``estimator.type`` ekf or complementary), over every step:
        ``estimation_rms_position_m``, ``estimation_rms_horizontal_m`` and
        ``estimation_rms_attitude_deg``, the RMS errors of what the controller flew on;
        ``estimation_nees_mean``, the EKF's mean NEES of position, velocity and attitude (9 for a
        consistent filter; None for the complementary filter); ``gps_rms_horizontal_m``, the RMS
        horizontal error of the GPS fixes themselves.  All None when the controller flew on the
        truth (``gps_rms_horizontal_m`` is still given when the sensors were simulated).
        """
        flight = self.flight
        scenario = self.scenario
        track = _track(flight)
        cross_track = self.cross_track_m
        steps = np.diff(track, axis=0)
        if flight.aggregates:  # over every step, not only the logged rows
            max_tilt = flight.aggregates["max_tilt_deg"]
            saturated_fraction = flight.aggregates["saturated_fraction"]
        else:
            max_tilt = float(np.degrees(np.arccos(np.clip(
                np.cos(flight.states[:, S.ROLL]) * np.cos(flight.states[:, S.PITCH]), -1.0,
                1.0))).max())
            saturated = flight.channels.get("saturated")
            saturated_fraction = (float(np.mean(saturated > 0.5)) if saturated is not None
                                  else 0.0)
        summary: dict[str, Any] = {
            "scenario": scenario.name,
            "status": self.status,
            "reason": self.message or None,
            "reached_all_waypoints": len(self.reached_times) == len(scenario.waypoints),
            "waypoints_reached": len(self.reached_times),
            "waypoints": len(scenario.waypoints),
            "flight_time_s": float(self.finished_at if self.finished_at is not None
                                   else flight.t[-1]),
            "simulated_time_s": float(flight.t[-1]),
            "path_length_m": float(np.sum(np.linalg.norm(steps, axis=1))),
            "rms_cross_track_m": float(np.sqrt(np.mean(cross_track**2))),
            "max_cross_track_m": float(cross_track.max()),
            "max_tilt_deg": max_tilt,
            "saturated_fraction": saturated_fraction,
            "collided": self.contact is not None and self.contact.hurdle is not None,
            "crash": None if self.contact is None else self.contact.summary(),
            "landed": _landed(flight, self.status),
            "touchdown_speed_mps": (_finite_or_none(flight.aggregates.get("touchdown_speed_mps"))
                                    if flight.aggregates.get("on_ground") == 1.0 else None),
            "wind_speed_mean_mps": _finite_or_none(flight.aggregates.get("wind_speed_mean_mps")),
            "wind_speed_max_mps": _finite_or_none(flight.aggregates.get("wind_speed_max_mps")),
            **{name: _finite_or_none(flight.aggregates.get(name)) for name in ESTIMATION_FIELDS},
            "min_clearance_m": None,
            "detections": len(self.detections),
            "inserted_waypoints": len(self.inserted),
            "reference_length_m": self.reference_length_m,
            "path_ratio": None,
            "wall_time_s": self.wall_time_s,
        }
        if self.reference_length_m and self.reached_times:
            # the horizontal track from reaching the first waypoint to reaching the last
            end = self.reached_times[-1] if summary["reached_all_waypoints"] else flight.t[-1]
            span = (flight.t >= self.reached_times[0]) & (flight.t <= end)
            horizontal = np.diff(track[span, :2], axis=0)
            flown = float(np.sum(np.linalg.norm(horizontal, axis=1)))
            summary["path_ratio"] = flown / self.reference_length_m
        if scenario.hurdles:
            nearest = self.min_clearance_m
            if nearest is None:  # not measured in flight: from the log
                clearance = hurdle_clearance(track[:, 0], track[:, 1], track[:, 2],
                                             scenario.hurdles)
                finite_clearance = clearance[np.isfinite(clearance)]
                nearest = float(finite_clearance.min()) if finite_clearance.size else None
            if nearest is not None:
                summary["min_clearance_m"] = nearest
        return summary


@dataclass(frozen=True)
class Contact:
    """What a crashed flight touched: a hurdle (``hurdle`` is its name, see
    :meth:`Scenario.hurdle_name`) or the ground (``hurdle`` None), when (s), where
    (``[x, y, altitude]``, m) and how fast (m/s, the vehicle's speed at the contact)."""

    time: float
    position: Point3
    speed: float
    hurdle: str | None = None

    def summary(self) -> dict[str, Any]:
        return {"what": "ground" if self.hurdle is None else "hurdle", "hurdle": self.hurdle,
                "time_s": self.time, "position_m": [value + 0.0 for value in self.position],
                "speed_mps": self.speed}


ESTIMATION_FIELDS = ("estimation_rms_position_m", "estimation_rms_horizontal_m",
                     "estimation_rms_attitude_deg", "estimation_nees_mean",
                     "gps_rms_horizontal_m")


def _finite_or_none(value: float | None) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _landed(flight: Flight, status: MissionStatus) -> bool:
    """Whether the flight ended resting on the ground after a touchdown that was no crash."""
    if status in ("crashed", "diverged", "error"):
        return False
    aggregates = flight.aggregates
    return (aggregates.get("touchdowns", 0.0) > 0.0 and aggregates.get("on_ground", 0.0) == 1.0)


class BodyGuard:
    """Finds the first step of a block at which the vehicle's body, a sphere of ``radius``
    about its centre, touches one of ``hurdles``: each a prism from the ground up to its
    ``height`` (or without end) over its footprint.

    The distance from the centre to a prism is the horizontal distance to the footprint (negative
    inside it) beside the prism, and the 3-D distance to its top above it; the body touches when
    that is below ``radius``.  A cheap test of bounding boxes first leaves out the hurdles the
    block came nowhere near."""

    def __init__(self, hurdles: Sequence[Hurdle], radius: float) -> None:
        self._hurdles = hurdles
        self.radius = radius
        self._rings = [np.array([*h.vertices, h.vertices[0]], dtype=np.float64) for h in hurdles]
        self._polygons = [h.polygon() for h in hurdles]
        boxes = np.array([[ring[:, 0].min(), ring[:, 0].max(), ring[:, 1].min(),
                           ring[:, 1].max()] for ring in self._rings]).reshape(-1, 4)
        self._tops = np.array([math.inf if h.height is None else h.height for h in hurdles])
        self._box_list = [(*box, top) for box, top in zip(boxes.tolist(), self._tops.tolist(),
                                                          strict=True)]

    def clearance(self, track: np.ndarray, index: int) -> np.ndarray:
        """Per row of ``track`` (``[x, y, altitude]``, m), the distance from the centre to hurdle
        ``index`` (negative inside it), m."""
        signed = footprint_distance(track[:, :2], self._rings[index], self._polygons[index])
        above = track[:, 2] - self._tops[index]
        over = above > 0.0
        if np.any(over):
            signed = np.where(over, np.hypot(np.maximum(signed, 0.0), np.maximum(above, 0.0)),
                              signed)
        return np.asarray(signed)

    def first_contact(self, track: np.ndarray) -> tuple[int, int, float] | None:
        """The first row of ``track`` at which the body touches a hurdle: (row, hurdle index,
        the centre's distance to it, m), or None."""
        if not self._box_list or not len(track):
            return None
        low_x, low_y, low_up = track.min(axis=0).tolist()
        high_x, high_y, _ = track.max(axis=0).tolist()
        reach = self.radius * self.radius
        near = []
        for index, (x0, x1, y0, y1, top) in enumerate(self._box_list):
            gap_x = max(x0 - high_x, low_x - x1, 0.0)
            gap_y = max(y0 - high_y, low_y - y1, 0.0)
            gap_up = max(low_up - top, 0.0)
            if gap_x * gap_x + gap_y * gap_y + gap_up * gap_up < reach:
                near.append(index)
        best: tuple[int, int, float] | None = None
        for index in near:
            clearance = self.clearance(track, int(index))
            touching = np.flatnonzero(clearance < self.radius)
            if touching.size and (best is None or touching[0] < best[0]):
                row = int(touching[0])
                best = (row, int(index), float(clearance[row]))
        return best


class FlightInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a flight; ``mission`` holds what was flown (status ``"interrupted"``).

    It is a :class:`KeyboardInterrupt`, so whatever stops on Ctrl-C still stops."""

    def __init__(self, mission: Mission):
        super().__init__(mission.message)
        self.mission = mission

    def __reduce__(self) -> tuple[type[KeyboardInterrupt], tuple[Any, ...]]:
        # sent from a worker process it arrives as a plain KeyboardInterrupt, without the log
        return KeyboardInterrupt, self.args


def _track(flight: Flight) -> np.ndarray:
    """The track as (n, 3) rows of [x, y, altitude], m."""
    return np.column_stack([flight.states[:, S.X], flight.states[:, S.Y], flight.altitude])


def _cross_track(flight: Flight, scenario: Scenario,
                 legs: Sequence[tuple[Point3, Point3]]) -> np.ndarray:
    """Per row of the log, the 3-D distance (m) from the vehicle to the nearest of ``legs``, or
    to the route through the scenario's waypoints when no leg was flown."""
    track = _track(flight)
    if legs:
        return np.asarray(np.min([distance_to_polyline(track, np.array(leg)) for leg in legs],
                                 axis=0))
    route = np.array([scenario.start, *scenario.waypoints], dtype=np.float64)
    return distance_to_polyline(track, route)


def _described(error: Exception) -> str:
    """An unexpected error in one line: its type, message and where it was raised."""
    import traceback

    frames = traceback.extract_tb(error.__traceback__)
    where = f" ({Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(error).__name__}: {error}{where}"


def _judged(mission: Mission) -> Mission:
    """The mission with status ``"off_track"`` if it strayed beyond ``guidance.max_cross_track``,
    when it ended otherwise well (completed, out of time or out of routes); the earlier reason is
    kept in the message."""
    if mission.status not in ("completed", "time_limit", "no_route"):
        return mission
    plan = mission.scenario
    cross_track = mission.cross_track_m
    worst = int(np.argmax(cross_track))
    if cross_track[worst] <= plan.guidance.max_cross_track:
        return mission
    message = (f"the track strayed {cross_track[worst]:.3g} m from the planned legs at "
               f"t = {mission.flight.t[worst]:.2f} s, more than guidance.max_cross_track "
               f"({plan.guidance.max_cross_track:g} m)")
    if mission.message:
        message += f"; {mission.message}"
    return dataclasses.replace(mission, status="off_track", message=message)


class ClearanceWatch:
    """The smallest clearance from the track to the hurdles over every step flown, measured in
    flight a chunk at a time from each block's positions, so that nothing between the rows of a
    sparse log is missed and the memory stays bounded."""

    CHUNK = 8192

    def __init__(self, hurdles: Sequence[Hurdle]) -> None:
        self._hurdles = hurdles
        self._positions = np.empty((self.CHUNK, 3))
        self._rows = 0
        self._seen = -1  # the last step counted
        self._nearest = math.inf

    def add(self, positions: np.ndarray, first_step: int) -> None:
        """Count ``positions`` ((n, 3) rows of ``[x, y, altitude]``, m) of steps
        ``first_step``, ``first_step + 1``, ...; steps counted before are skipped."""
        skip = max(0, self._seen + 1 - first_step)
        positions = positions[skip:]
        step = first_step + skip
        while len(positions):
            take = min(len(positions), self.CHUNK - self._rows)
            self._positions[self._rows : self._rows + take] = positions[:take]
            self._rows += take
            self._seen = step + take - 1
            positions = positions[take:]
            step += take
            if self._rows == self.CHUNK:
                self._measure()

    def _measure(self) -> None:
        points = self._positions[: self._rows]
        clearance = hurdle_clearance(points[:, 0], points[:, 1], points[:, 2], self._hurdles)
        finite = clearance[np.isfinite(clearance)]
        if finite.size:
            self._nearest = min(self._nearest, float(finite.min()))
        self._rows = 0

    def nearest(self) -> float | None:
        """The smallest clearance to any hurdle so far, m (None if none was ever beside the
        track)."""
        if self._rows:
            self._measure()
        return self._nearest if math.isfinite(self._nearest) else None


def _watch_block(watch: ClearanceWatch, simulation: Simulation) -> None:
    """Count the positions of the block ``simulation`` flew last into ``watch``."""
    track = simulation.block_track
    watch.add(track, simulation.steps - (len(track) - 1))


def _fly_guarded(simulation: Simulation, guard: BodyGuard, decision: Decision,
                 steps: int) -> int | None:
    """Fly ``steps`` steps of ``decision``; should the body touch a hurdle on one of them, fly
    the block again from a checkpoint up to that step only (the log then ends at the contact,
    the same flight bit for bit) and return the index of the hurdle, else None.  A ground crash
    in the block goes up as it is, unless the body touched a hurdle before it."""
    checkpoint = simulation.checkpoint()
    ground: FlightCrashed | None = None
    try:
        simulation.run_leg(decision.leg, decision.since_start, steps)
    except FlightCrashed as error:
        ground = error
    touched = guard.first_contact(simulation.block_track)
    if touched is None:
        if ground is not None:
            raise ground
        return None
    row, index, _ = touched
    simulation.restore(checkpoint)
    if row > 0:
        simulation.run_leg(decision.leg, decision.since_start, row)
    return index


def _hurdle_crash(simulation: Simulation, guard: BodyGuard, name: str) -> FlightCrashed:
    """The crash of a body that touched hurdle ``name`` at the simulation's current state."""
    state = simulation.state
    position = (float(state[S.X]), float(state[S.Y]), float(-state[S.Z]) + 0.0)
    speed = float(np.linalg.norm(state[S.U : S.W + 1]))  # the rotation keeps the length
    message = (f"the body touched hurdle {name!r} at t = {simulation.time:.3f} s at "
               f"[{', '.join(f'{round(v, 3) + 0.0:.3f}' for v in position)}] m (x, y, altitude), "
               f"at {speed:.3g} m/s (body radius {guard.radius:g} m)")
    return simulation.crash(FlightCrashed(message, simulation.flight(), simulation.time,
                                          position, speed, f"hurdle {name!r}"))


def check_route(plan: Scenario, hurdle_map: HurdleMap) -> None:
    """Refuse, before take-off, a route the geometric avoider cannot fly: a point inside a hurdle
    grown by the clearance, or a waypoint that no route keeping the clearance reaches."""
    points = [("start", plan.start), *((f"waypoint {i}", p) for i, p in enumerate(plan.waypoints))]
    for label, point in points:
        hurdle = hurdle_map.inside((point[0], point[1]), hurdle_map.relevant(point[2]))
        if hurdle is not None:
            raise InputError(
                f"{plan.name}: {label} {list(point)} is within the clearance "
                f"({plan.avoidance.clearance:g} m) of hurdle {plan.hurdle_name(hurdle)!r}")
    for (_, here), (label, there) in itertools.pairwise(points):
        hurdles = hurdle_map.relevant(min(here[2], there[2]))
        if hurdle_map.shortest_route((here[0], here[1]), (there[0], there[1]), hurdles) is None:
            obstacles = hurdle_map.obstacles(hurdles)
            around = sorted({i for polygon, members in zip(obstacles.merged, obstacles.members,
                                                           strict=True)
                             for i in members if polygon.convex_hull.covers(
                                 shapely.Point(there[0], there[1]))})
            names = ", ".join(repr(plan.hurdle_name(i)) for i in around) or "the hurdles"
            raise InputError(f"{plan.name}: no route keeping the clearance reaches {label} "
                             f"{list(there)}: it is closed in by {names}")


def _route_fraction(follower: WaypointFollower, state: np.ndarray) -> float:
    """How much of the route is flown, 0 to 1: the waypoints reached, and the way to the next
    one by the vehicle's straight-line distance to it."""
    legs = len(follower.route) - 1
    reached = len(follower.reached)
    if reached >= legs:
        return 1.0
    here = (float(state[S.X]), float(state[S.Y]), float(-state[S.Z]))
    start, target = follower.route[reached], follower.route[reached + 1]
    length = math.dist(start, target)
    along = 1.0 if length == 0.0 else min(1.0, max(0.0, 1.0 - math.dist(here, target) / length))
    return (reached + along) / legs


def fly(scenario: Scenario | str | os.PathLike[str], *,
        progress: Progress | None = None) -> Mission:
    """Fly ``scenario`` (a :class:`Scenario`, a built-in name or a YAML path) from its start
    through its waypoints and return the :class:`Mission`, which holds the log and whose
    :meth:`~Mission.summary` gives the mission's figures.

    The flight ends hovering at the last waypoint (status ``"completed"``; with
    ``guidance.land`` it then descends at ``guidance.landing_speed`` and ends resting on the
    ground), at the scenario's time limit (``"time_limit"``), hovering where no route on keeps
    the clearance (``"no_route"``), at the step the body touches a hurdle or the ground is hit
    too fast or too tilted (``"crashed"``), when the numbers fail (``"diverged"``) or on any
    other error in flight (``"error"``); in every case the log up to the end is returned and
    ``message`` says why it ended (see :class:`Mission` for ``"off_track"``).  A contact with a
    hurdle is found on every step of each block; the block is then flown again from a checkpoint
    up to that step only, so that the log ends at the contact, bit for bit the same flight.
    Ctrl-C stops the flight and raises
    :class:`FlightInterrupted`, which holds the mission flown so far.  ``progress`` is called now
    and then with the share of the route flown so far, 0 to 1.
    With the geometric avoider, a route that cannot be flown is refused before take-off
    (:class:`~quadpilot.errors.InputError`).
    """
    plan = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    started = time.perf_counter()
    hurdle_map = HurdleMap(plan)
    avoider: Avoider | None = None
    if plan.hurdles and plan.avoidance.method == "geometric":
        check_route(plan, hurdle_map)
        avoider = GeometricAvoider(hurdle_map, plan.avoidance.lookahead)
    elif plan.hurdles and plan.avoidance.method == "paper":
        avoider = PaperAvoider(plan)
    reference = hurdle_map.reference_length()
    state0 = np.zeros(S.RIGID_BODY_SIZE)
    state0[S.X], state0[S.Y], state0[S.Z] = plan.start[0], plan.start[1], -plan.start[2]
    vehicle = plan.build_vehicle()
    simulation = Simulation(vehicle, state0, controller=plan.build_controller(),
                            environment=plan.environment, dt=plan.simulation.dt,
                            log_every=plan.log_steps(), attitude_model=plan.simulation.attitude,
                            sensors=plan.sensors, estimator=plan.estimator)
    # a sparse log skips steps: the clearance is measured on every step in flight
    watch = (ClearanceWatch(plan.hurdles) if plan.hurdles and plan.log_steps() > 1 else None)
    guard = BodyGuard(plan.hurdles, vehicle.contact_radius) if plan.hurdles else None
    contact: Contact | None = None
    hit_hurdle: str | None = None  # the hurdle the body touched, if it did
    follower = WaypointFollower(simulation, [plan.start, *plan.waypoints], plan.guidance,
                                tick=plan.guidance_steps(), avoider=avoider)
    limit = step_count(plan.simulation.time_limit, plan.simulation.dt)
    tick = plan.guidance_steps()
    block = tick * max(1, round(1.0 / (tick * plan.simulation.dt)))  # about 1 s: Ctrl-C is heard
    done = 0
    status: MissionStatus = "completed"
    message = ""
    flight: Flight | None = None
    try:
        while True:
            position = simulation.estimate  # guidance sees what the estimator sees
            decision = follower.decide(simulation.time, (
                float(position[S.X]), float(position[S.Y]), float(-position[S.Z])))
            if decision is None:
                break
            if done >= limit:
                status = "time_limit"
                message = (f"the time limit of {plan.simulation.time_limit:g} s ran out with "
                           f"{len(follower.reached)} of {len(plan.waypoints)} waypoints reached")
                break
            steps = min(decision.steps, limit - done, block)
            if guard is None:
                simulation.run_leg(decision.leg, decision.since_start, steps)
            else:
                touched = _fly_guarded(simulation, guard, decision, steps)
                if touched is not None:
                    hit_hurdle = plan.hurdle_name(touched)
                    raise _hurdle_crash(simulation, guard, hit_hurdle)
            if watch is not None:
                _watch_block(watch, simulation)
            done += steps
            if progress is not None:
                progress(_route_fraction(follower, simulation.estimate))
    except FlightCrashed as error:  # a hurdle, or the ground too fast or too tilted
        status = "crashed"
        message = str(error)
        flight = error.flight
        contact = Contact(time=error.time, speed=error.speed,
                          position=(error.position[0], error.position[1], error.position[2]),
                          hurdle=hit_hurdle)
    except FlightDiverged as error:
        status = "diverged"
        message = str(error)
        flight = error.flight
    except KeyboardInterrupt:
        status = "interrupted"
        message = f"interrupted at t = {simulation.time:.3f} s"
    except Exception as error:  # guidance, geometry...: keep what was flown, say what failed
        status = "error"
        message = f"the flight stopped at t = {simulation.time:.3f} s: {_described(error)}"
    if status == "completed" and follower.failure is not None:
        status = "no_route"
        message = f"stopped hovering: {follower.failure}"
    if flight is None:
        flight = simulation.flight()
    detections = tuple(getattr(avoider, "detections", ()))
    if watch is not None:  # the block an error or Ctrl-C cut short, if not counted yet
        _watch_block(watch, simulation)
    elif plan.hurdles:  # a full log holds every step: measure the clearance on it, once
        watch = ClearanceWatch(plan.hurdles)
        watch.add(_track(flight), 0)
    mission = _judged(Mission(
        flight=flight, scenario=plan, status=status, message=message,
        reached_times=tuple(follower.reached), finished_at=follower.finished_at,
        wall_time_s=time.perf_counter() - started, detections=detections,
        inserted=tuple(follower.inserted), legs=tuple(follower.legs),
        reference_length_m=reference,
        cross_track_m=_cross_track(flight, plan, follower.legs),
        min_clearance_m=None if watch is None else watch.nearest(), contact=contact))
    if status == "interrupted":
        raise FlightInterrupted(mission)
    return mission
