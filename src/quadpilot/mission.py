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
from quadpilot.flight import Flight, FlightDiverged
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.guidance.waypoints import (
    Avoider,
    Detection,
    GeometricAvoider,
    PaperAvoider,
    WaypointFollower,
)
from quadpilot.metrics import distance_to_polyline, hurdle_clearance
from quadpilot.scenario import Hurdle, Scenario, load_scenario
from quadpilot.simulation import Simulation, step_count

Progress = Callable[[float], None]

MissionStatus = Literal["completed", "diverged", "time_limit", "no_route", "collided",
                        "off_track", "error", "interrupted"]

Point3 = tuple[float, float, float]


@dataclass(frozen=True)
class Mission:
    """A flown scenario: its log and what happened.

    ``status`` is ``"completed"`` (every waypoint reached), ``"time_limit"`` (the scenario's time
    ran out), ``"no_route"`` (no way on keeps the clearance: it ended hovering),
    ``"diverged"`` (the numbers failed), ``"error"`` (something else failed in flight, guidance
    or geometry: a bug to report) or ``"interrupted"`` (Ctrl-C), with the reason in ``message``;
    in every case ``flight`` holds the log up to the end.  A flight that ended otherwise well is
    ``"collided"`` when its track entered a hurdle, else ``"off_track"`` when it strayed farther
    than ``guidance.max_cross_track`` from the planned legs: neither is a success.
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
            "collided": False,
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
                summary["collided"] = nearest < 0.0
        return summary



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


def _judged(mission: Mission, watch: ClearanceWatch | None) -> Mission:
    """The mission with status ``"collided"`` if its track entered a hurdle, else
    ``"off_track"`` if it strayed beyond ``guidance.max_cross_track``, when it ended otherwise
    well (completed, out of time or out of routes); the earlier reason is kept in the message.
    ``watch`` has measured the clearance to the hurdles on every step (None: no hurdles)."""
    if mission.status not in ("completed", "time_limit", "no_route"):
        return mission
    plan = mission.scenario
    status: MissionStatus | None = None
    message = ""
    entries = [] if watch is None else [watch.entered(i) for i in range(len(plan.hurdles))]
    for index, entry in enumerate(entries):
        if entry is not None:
            status = "collided"
            message = (f"the track entered hurdle {plan.hurdle_name(index)!r} at t = "
                       f"{entry[0]:.2f} s, up to {entry[1]:.3g} m inside")
            break
    if status is None:
        cross_track = mission.cross_track_m
        worst = int(np.argmax(cross_track))
        if cross_track[worst] > plan.guidance.max_cross_track:
            status = "off_track"
            message = (f"the track strayed {cross_track[worst]:.3g} m from the planned legs at "
                       f"t = {mission.flight.t[worst]:.2f} s, more than guidance.max_cross_track "
                       f"({plan.guidance.max_cross_track:g} m)")
    if status is None:
        return mission
    if mission.message:
        message += f"; {mission.message}"
    return dataclasses.replace(mission, status=status, message=message)


class ClearanceWatch:
    """Each hurdle's clearance over every step flown, and when the track first entered it,
    measured in flight a chunk at a time from each block's positions, so that nothing between
    the rows of a sparse log is missed and the memory stays bounded."""

    CHUNK = 8192

    def __init__(self, hurdles: Sequence[Hurdle], dt: float) -> None:
        self._hurdles = hurdles
        self._dt = dt
        self._positions = np.empty((self.CHUNK, 3))
        self._steps = np.empty(self.CHUNK, dtype=np.int64)
        self._rows = 0
        self._seen = -1  # the last step counted
        self._nearest = [math.inf] * len(hurdles)
        self._entered: list[float | None] = [None] * len(hurdles)

    def add(self, positions: np.ndarray, first_step: int) -> None:
        """Count ``positions`` ((n, 3) rows of ``[x, y, altitude]``, m) of steps
        ``first_step``, ``first_step + 1``, ...; steps counted before are skipped."""
        skip = max(0, self._seen + 1 - first_step)
        positions = positions[skip:]
        step = first_step + skip
        while len(positions):
            take = min(len(positions), self.CHUNK - self._rows)
            self._positions[self._rows : self._rows + take] = positions[:take]
            self._steps[self._rows : self._rows + take] = np.arange(step, step + take)
            self._rows += take
            self._seen = step + take - 1
            positions = positions[take:]
            step += take
            if self._rows == self.CHUNK:
                self._measure()

    def _measure(self) -> None:
        points = self._positions[: self._rows]
        for index, hurdle in enumerate(self._hurdles):
            clearance = hurdle_clearance(points[:, 0], points[:, 1], points[:, 2], [hurdle])
            finite = clearance[np.isfinite(clearance)]
            if finite.size:
                self._nearest[index] = min(self._nearest[index], float(finite.min()))
            inside = np.flatnonzero(clearance < 0.0)
            if inside.size and self._entered[index] is None:
                self._entered[index] = float(self._steps[inside[0]] * self._dt)
        self._rows = 0

    def nearest(self) -> float | None:
        """The smallest clearance to any hurdle so far, m (None if none was ever beside the
        track)."""
        if self._rows:
            self._measure()
        nearest = min(self._nearest, default=math.inf)
        return nearest if math.isfinite(nearest) else None

    def entered(self, index: int) -> tuple[float, float] | None:
        """When the track first entered hurdle ``index`` (s) and how deep it went (m), or None."""
        if self._rows:
            self._measure()
        when = self._entered[index]
        return None if when is None else (when, -self._nearest[index])


def _watch_block(watch: ClearanceWatch, simulation: Simulation) -> None:
    """Count the positions of the block ``simulation`` flew last into ``watch``."""
    track = simulation.block_track
    watch.add(track, simulation.steps - (len(track) - 1))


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

    The flight ends hovering at the last waypoint (status ``"completed"``), at the scenario's time
    limit (``"time_limit"``), hovering where no route on keeps the clearance (``"no_route"``),
    when the numbers fail (``"diverged"``) or on any other error in flight (``"error"``); in every
    case the log up to the end is returned and ``message`` says why it ended (see
    :class:`Mission` for ``"collided"`` and ``"off_track"``).  Ctrl-C stops the flight and raises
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
    simulation = Simulation(plan.build_vehicle(), state0, controller=plan.build_controller(),
                            environment=plan.environment, dt=plan.simulation.dt,
                            log_every=plan.log_steps())
    # a sparse log skips steps: the clearance is measured on every step in flight
    watch = (ClearanceWatch(plan.hurdles, plan.simulation.dt)
             if plan.hurdles and plan.log_steps() > 1 else None)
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
            position = simulation.state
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
            simulation.run_leg(decision.leg, decision.since_start, steps)
            if watch is not None:
                _watch_block(watch, simulation)
            done += steps
            if progress is not None:
                progress(_route_fraction(follower, simulation.state))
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
        watch = ClearanceWatch(plan.hurdles, plan.simulation.dt)
        watch.add(_track(flight), 0)
    mission = _judged(Mission(
        flight=flight, scenario=plan, status=status, message=message,
        reached_times=tuple(follower.reached), finished_at=follower.finished_at,
        wall_time_s=time.perf_counter() - started, detections=detections,
        inserted=tuple(follower.inserted), legs=tuple(follower.legs),
        reference_length_m=reference,
        cross_track_m=_cross_track(flight, plan, follower.legs),
        min_clearance_m=None if watch is None else watch.nearest()), watch)
    if status == "interrupted":
        raise FlightInterrupted(mission)
    return mission
