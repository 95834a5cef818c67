"""Flying a scenario: the autopilot ties guidance, the compiled loop and the log together, and
the :class:`Mission` it returns owns the log and says how the mission went."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import shapely

from quadpilot.core import guidance as K
from quadpilot.core import state as S
from quadpilot.errors import InputError
from quadpilot.flight import Flight, FlightCrashed, FlightDiverged, thinned_track
from quadpilot.guidance import minimum_snap
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.guidance.minimum_snap import Trajectory
from quadpilot.guidance.waypoints import (
    Avoider,
    Detection,
    GeometricAvoider,
    PaperAvoider,
    TrajectoryPlanner,
    WaypointFollower,
)
from quadpilot.scenario import Scenario, load_scenario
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
    # the planned motion of every leg or trajectory started, and the holds, s
    planned_time: float | None = None
    trajectories: tuple[Trajectory, ...] = ()  # with guidance.trajectory minimum_snap, as planned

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
        aggregates = flight.aggregates or _logged_aggregates(flight)
        return summarize(self, flight.t, _track(flight), aggregates)


def _logged_aggregates(flight: Flight) -> dict[str, float]:
    """The largest tilt and the saturated fraction of a flight that carries no aggregates (not
    one flown here: a log read back), measured on its rows."""
    tilt = np.degrees(np.arccos(np.clip(np.cos(flight.states[:, S.ROLL])
                                        * np.cos(flight.states[:, S.PITCH]), -1.0, 1.0)))
    saturated = flight.channels.get("saturated")
    return {"max_tilt_deg": float(tilt.max()),
            "saturated_fraction": (float(np.mean(saturated > 0.5)) if saturated is not None
                                   else 0.0)}


def summarize(mission: Mission, t: np.ndarray, track: np.ndarray,
              aggregates: dict[str, float]) -> dict[str, Any]:
    """:meth:`Mission.summary` of a mission whose logged rows are at times ``t`` (s) with the
    positions ``track`` (``[x, y, altitude]``, m), its aggregates over every step being
    ``aggregates`` (:attr:`Flight.aggregates`): a mission flown in a batch, which keeps no log,
    is summed up from the same rows as when flown alone."""
    scenario = mission.scenario
    cross_track = mission.cross_track_m
    max_tilt = aggregates["max_tilt_deg"]
    saturated_fraction = aggregates["saturated_fraction"]
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "status": mission.status,
        "reason": mission.message or None,
        "reached_all_waypoints": len(mission.reached_times) == len(scenario.waypoints),
        "waypoints_reached": len(mission.reached_times),
        "waypoints": len(scenario.waypoints),
        "flight_time_s": float(mission.finished_at if mission.finished_at is not None
                               else t[-1]),
        "planned_time_s": mission.planned_time,
        "simulated_time_s": float(t[-1]),
        "path_length_m": K.path_length(track, 0, len(track), 3),
        "rms_cross_track_m": float(np.sqrt(np.mean(cross_track**2))),
        "max_cross_track_m": float(cross_track.max()),
        "max_tilt_deg": max_tilt,
        "saturated_fraction": saturated_fraction,
        "collided": mission.contact is not None and mission.contact.hurdle is not None,
        "crash": None if mission.contact is None else mission.contact.summary(),
        "landed": _landed(aggregates, mission.status),
        "touchdown_speed_mps": (_finite_or_none(aggregates.get("touchdown_speed_mps"))
                                if aggregates.get("on_ground") == 1.0 else None),
        "wind_speed_mean_mps": _finite_or_none(aggregates.get("wind_speed_mean_mps")),
        "wind_speed_max_mps": _finite_or_none(aggregates.get("wind_speed_max_mps")),
        **{name: _finite_or_none(aggregates.get(name)) for name in ESTIMATION_FIELDS},
        "min_clearance_m": None,
        "detections": len(mission.detections),
        "inserted_waypoints": len(mission.inserted),
        "reference_length_m": mission.reference_length_m,
        "path_ratio": None,
        "wall_time_s": mission.wall_time_s,
    }
    if mission.reference_length_m and mission.reached_times:
        # the horizontal track from reaching the first waypoint to reaching the last
        end = mission.reached_times[-1] if summary["reached_all_waypoints"] else t[-1]
        # the rows in the span (t is sorted): from the first at or after the first waypoint's
        # time to the last at or before the end
        first = int(np.searchsorted(t, mission.reached_times[0], side="left"))
        last = int(np.searchsorted(t, end, side="right"))
        flown = K.path_length(track, first, last, 2)
        summary["path_ratio"] = flown / mission.reference_length_m
    if scenario.hurdles:
        summary["min_clearance_m"] = mission.min_clearance_m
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


def _landed(aggregates: dict[str, float], status: MissionStatus) -> bool:
    """Whether the flight ended resting on the ground after a touchdown that was no crash."""
    if status in ("crashed", "diverged", "error"):
        return False
    return (aggregates.get("touchdowns", 0.0) > 0.0 and aggregates.get("on_ground", 0.0) == 1.0)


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


def _cross_track(track: np.ndarray, scenario: Scenario,
                 legs: Sequence[tuple[Point3, Point3]]) -> np.ndarray:
    """Per row of ``track`` (``[x, y, altitude]``), the 3-D distance (m) from the vehicle to the
    nearest of ``legs``, or to the route through the scenario's waypoints when no leg was
    flown."""
    if legs:
        segments = np.array(legs, dtype=np.float64).reshape(-1, 2, 3)
    else:
        route = np.array([scenario.start, *scenario.positions], dtype=np.float64)
        segments = np.stack([route[:-1], route[1:]], axis=1)
    return K.cross_track(np.ascontiguousarray(track), segments)


def _described(error: BaseException) -> str:
    """An unexpected error in one line: its type, message and where it was raised."""
    import traceback

    frames = traceback.extract_tb(error.__traceback__)
    where = f" ({Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(error).__name__}: {error}{where}"


def _judged(mission: Mission, t: np.ndarray) -> Mission:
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
               f"t = {t[worst]:.2f} s, more than guidance.max_cross_track "
               f"({plan.guidance.max_cross_track:g} m)")
    if mission.message:
        message += f"; {mission.message}"
    return dataclasses.replace(mission, status="off_track", message=message)


def _hurdle_crash(simulation: Simulation, radius: float, name: str) -> FlightCrashed:
    """The crash of a body of ``radius`` that touched hurdle ``name`` at the simulation's current
    state."""
    state = simulation.state
    position = (float(state[S.X]), float(state[S.Y]), float(-state[S.Z]) + 0.0)
    speed = float(np.linalg.norm(state[S.U : S.W + 1]))  # the rotation keeps the length
    message = (f"the body touched hurdle {name!r} at t = {simulation.time:.3f} s at "
               f"[{', '.join(f'{round(v, 3) + 0.0:.3f}' for v in position)}] m (x, y, altitude), "
               f"at {speed:.3g} m/s (body radius {radius:g} m)")
    return simulation.crash(FlightCrashed(message, simulation.flight(), simulation.time,
                                          position, speed, f"hurdle {name!r}"))


def check_route(plan: Scenario, hurdle_map: HurdleMap) -> None:
    """Refuse, before take-off, a route the geometric avoider cannot fly: a point inside a hurdle
    grown by the clearance, or a waypoint that no route keeping the clearance reaches."""
    points = [("start", plan.start), *((f"waypoint {i}", p) for i, p in enumerate(plan.positions))]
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


class _Run:
    """One mission under way: its plan, simulation and follower, and how it stands.

    The flight goes from decision to decision: :meth:`decide` lets the follower decide at the
    current tick and says how many steps may be flown before it must be asked again (0: the
    flight is over); the compiled guidance then flies on tick by tick until the follower acts
    (:meth:`Simulation.run_ticks`, or a batch of missions at once), and :meth:`took` takes the
    result in.  Whatever goes wrong is given to :meth:`failed`, which says how the mission ends.
    """

    def __init__(self, plan: Scenario, *, log_every: int | None = None,
                 block_time: float = 1.0, block_steps: int | None = None) -> None:
        self.plan = plan
        self.started = time.perf_counter()
        self.hurdle_map = HurdleMap(plan)
        self.guidance_map = self.hurdle_map  # the avoider's and the compiled guidance's
        self.avoider: Avoider | None = None
        if plan.hurdles and plan.avoidance.method == "geometric":
            check_route(plan, self.hurdle_map)
            self.guidance_map = planning_map(plan, self.hurdle_map)
            self.avoider = GeometricAvoider(self.guidance_map, plan.avoidance.lookahead)
        elif plan.hurdles and plan.avoidance.method == "paper":
            self.avoider = PaperAvoider(plan)
        self.reference = self.hurdle_map.reference_length()
        state0 = np.zeros(S.RIGID_BODY_SIZE)
        state0[S.X], state0[S.Y], state0[S.Z] = plan.start[0], plan.start[1], -plan.start[2]
        vehicle = plan.build_vehicle()
        self.simulation = Simulation(
            vehicle, state0, controller=plan.build_controller(), environment=plan.environment,
            dt=plan.simulation.dt, log_every=plan.log_steps() if log_every is None else log_every,
            attitude_model=plan.simulation.attitude, sensors=plan.sensors,
            estimator=plan.estimator)
        self.tick = plan.guidance_steps()
        count = len(plan.waypoints)
        self.follower = WaypointFollower(
            self.simulation, [plan.start, *plan.positions], plan.guidance, tick=self.tick,
            avoider=self.avoider, planner=trajectory_planner(plan, self.hurdle_map, self.tick,
                                                             self.avoider),
            holds=[0.0, *(plan.hold_at(i) for i in range(count))],
            headings=[None, *(plan.heading_at(i) for i in range(count))])
        self.limit = step_count(plan.simulation.time_limit, plan.simulation.dt)
        # at most block_time s (1 s: Ctrl-C is heard) and block_steps steps (a batch's scratch
        # track holds a block of each mission) between returns; the follower decides at the same
        # ticks whatever they are, since the compiled guidance returns at every tick where the
        # follower acts
        ticks = round(block_time / (self.tick * plan.simulation.dt))
        if block_steps is not None:
            ticks = min(ticks, block_steps // self.tick)
        self.block = self.tick * max(1, ticks)
        self.radius = vehicle.contact_radius
        self.guide = np.zeros(K.GUIDE_SIZE)
        self.guide[K.GUIDE_BODY_RADIUS] = self.radius if plan.hurdles else 0.0
        self.guide[K.GUIDE_NEAREST] = math.inf
        self.held = np.zeros(len(plan.hurdles))
        self.status: MissionStatus = "completed"
        self.message = ""
        self.flight: Flight | None = None  # the log, once a failure has fixed it
        self.contact: Contact | None = None
        self.over = False

    def decide(self) -> int:
        """The follower's decision at the current tick; returns the steps that may be flown
        before the next one (0: the flight is over, :attr:`status` says how)."""
        simulation = self.simulation
        position = simulation.estimate  # guidance sees what the estimator sees
        decision = self.follower.decide(simulation.time, (
            float(position[S.X]), float(position[S.Y]), float(-position[S.Z])))
        if decision is None:
            self.over = True
            return 0
        if simulation.steps >= self.limit:
            self.status = "time_limit"
            self.message = (f"the time limit of {self.plan.simulation.time_limit:g} s ran out "
                            f"with {len(self.follower.reached)} of {len(self.plan.waypoints)} "
                            "waypoints reached")
            self.over = True
            return 0
        self.follower.guide(self.guide, self.held)
        return min(self.limit - simulation.steps, self.block)

    def took(self, event: int, hurdle: int) -> None:
        """Take in what the compiled guidance flew (its ``EVENT_*`` and the hurdle touched)."""
        self.follower.absorb(self.guide)
        if event == K.EVENT_CONTACT:
            name = self.plan.hurdle_name(hurdle)
            error = _hurdle_crash(self.simulation, self.radius, name)
            self.failed(error, hurdle=name)

    def failed(self, error: BaseException, hurdle: str | None = None) -> None:
        """End the mission on ``error``: a crash (into ``hurdle``, or the ground), a numerical
        failure, Ctrl-C, or anything else that went wrong in flight."""
        self.over = True
        if isinstance(error, FlightCrashed):  # a hurdle, or the ground too fast or too tilted
            self.status = "crashed"
            self.message = str(error)
            self.flight = error.flight
            self.contact = Contact(time=error.time, speed=error.speed,
                                   position=(error.position[0], error.position[1],
                                             error.position[2]), hurdle=hurdle)
        elif isinstance(error, FlightDiverged):
            self.status = "diverged"
            self.message = str(error)
            self.flight = error.flight
        elif isinstance(error, KeyboardInterrupt):
            self.status = "interrupted"
            self.message = f"interrupted at t = {self.simulation.time:.3f} s"
        else:  # guidance, geometry...: keep what was flown, say what failed
            self.status = "error"
            self.message = (f"the flight stopped at t = {self.simulation.time:.3f} s: "
                            f"{_described(error)}")

    def ended(self) -> tuple[MissionStatus, str]:
        """The status and message the flight ended with, before it is judged off track."""
        if self.status == "completed" and self.follower.failure is not None:
            return "no_route", f"stopped hovering: {self.follower.failure}"
        return self.status, self.message

    def nearest(self) -> float | None:
        """The least clearance of the track to the hurdles over every step flown, m (None
        without a hurdle beside the track)."""
        nearest = float(self.guide[K.GUIDE_NEAREST])
        return nearest if math.isfinite(nearest) else None

    def mission(self, rows: tuple[np.ndarray, np.ndarray] | None = None) -> Mission:
        """The flown mission, with its log; judged on the log's rows, or on ``rows`` (the times
        and positions of the rows the log would hold) for a mission that kept no log."""
        status, message = self.ended()
        flight = self.flight if self.flight is not None else self.simulation.flight()
        t, track = rows if rows is not None else (flight.t, _track(flight))
        follower = self.follower
        return _judged(Mission(
            flight=flight, scenario=self.plan, status=status, message=message,
            reached_times=tuple(follower.reached), finished_at=follower.finished_at,
            wall_time_s=time.perf_counter() - self.started,
            detections=tuple(getattr(self.avoider, "detections", ())),
            inserted=tuple(follower.inserted), legs=tuple(follower.legs),
            reference_length_m=self.reference,
            cross_track_m=_cross_track(track, self.plan, follower.legs),
            min_clearance_m=self.nearest(), contact=self.contact,
            planned_time=follower.planned_time,
            trajectories=tuple(follower.trajectories)), t)


# How much farther than the clearance a trajectory's detour is planned, as a share of it
TRAJECTORY_MARGIN = 0.1
# How far a trajectory may stray from the straight chords between its points, as a share of
# guidance.max_cross_track (the rest is left for the vehicle's own error about the curve)
TRAJECTORY_CORRIDOR = 0.75


def planning_map(plan: Scenario, hurdle_map: HurdleMap) -> HurdleMap:
    """The map the geometric avoider plans on: ``hurdle_map`` itself, or with
    ``guidance.trajectory: minimum_snap`` the hurdles grown by TRAJECTORY_MARGIN more than the
    clearance, so that the smooth trajectory through the detour's corners (which lie on the
    grown outline) has room to curve without coming nearer than the clearance (kept only where
    the route can still be flown on it: a narrower gap keeps the plain map)."""
    if plan.guidance.trajectory != "minimum_snap":
        return hurdle_map
    clearance = plan.avoidance.clearance * (1.0 + TRAJECTORY_MARGIN)
    avoidance = plan.avoidance.model_copy(update={"clearance": clearance})
    wide = HurdleMap(plan.model_copy(update={"avoidance": avoidance}))
    try:
        check_route(plan, wide)
    except InputError:
        return hurdle_map
    return wide


def trajectory_planner(plan: Scenario, hurdle_map: HurdleMap, tick: int,
                       avoider: Avoider | None) -> TrajectoryPlanner | None:
    """The planner of smooth trajectories a ``minimum_snap`` scenario flies with (None with
    ``stop``): its segments last whole guidance ticks, and with the geometric avoider (whose
    detours keep the clearance, so that a trajectory can be drawn in toward them) every sample
    of a trajectory keeps the clearance from the hurdles.  Where the avoider planned on the
    wider map (:func:`planning_map`) the detour's corners are thinned first, within half that
    margin (an arc of a grown outline is many close corners, each a joint to pass), and the
    quicker trajectory of the two is kept.  No segment is planned longer than
    cruise_speed² / acceleration, the way to speed up to the cruise speed and slow down again."""
    if plan.guidance.trajectory != "minimum_snap":
        return None
    guidance = plan.guidance
    clear = hurdle_map.keeps_clearance if isinstance(avoider, GeometricAvoider) else None
    thinning = 0.0
    if isinstance(avoider, GeometricAvoider) and avoider.map is not hurdle_map:
        thinning = 0.5 * (avoider.map.clearance - hurdle_map.clearance)
    speed = float(guidance.cruise_speed)
    acceleration = float(guidance.acceleration)
    max_tilt = plan.trajectory_max_tilt()
    gravity = float(plan.environment.gravity)
    quantum = tick * plan.simulation.dt
    corridor = TRAJECTORY_CORRIDOR * float(guidance.max_cross_track)

    def planner(points: np.ndarray) -> Trajectory | None:
        if np.all(np.abs(points[1:, :3] - points[0, :3]) <= 1e-9):
            return None  # nowhere to go (a turn in place is a leg's)
        routes = [points]
        if thinning > 0.0:
            thin = minimum_snap.thinned(points, thinning)
            if len(thin) < len(points):
                routes.append(thin)

        def planned(route: np.ndarray, refine: bool) -> Trajectory | None:
            return minimum_snap.plan(route, speed=speed, acceleration=acceleration,
                                     max_tilt=max_tilt, gravity=gravity, quantum=quantum,
                                     clear=clear, corridor=corridor, refine=refine,
                                     longest=speed**2 / acceleration)

        if len(routes) == 1:
            return planned(points, refine=True)
        # The quicker of the two (the allocation is no global optimum), as first planned;
        # only that one is then refined (the optimiser takes most of the planning time).
        quicker: tuple[float, np.ndarray] | None = None
        for route in routes:
            found = planned(route, refine=False)
            if found is not None and (quicker is None or found.duration < quicker[0]):
                quicker = (found.duration, route)
        return None if quicker is None else planned(quicker[1], refine=True)

    return planner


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
    run = _Run(plan)
    simulation = run.simulation
    try:
        while True:
            budget = run.decide()
            if budget == 0:
                break
            run.took(*simulation.run_ticks(run.guide, run.held, run.guidance_map.arrays, budget))
            if run.over:
                break
            if progress is not None:
                progress(_route_fraction(run.follower, simulation.estimate))
    except (Exception, KeyboardInterrupt) as error:
        run.failed(error)
    mission = run.mission()
    if mission.status == "interrupted":
        raise FlightInterrupted(mission)
    return mission


# A batch keeps no log: one row every NO_LOG steps is never reached after the first
NO_LOG = 2**62
# A batch's missions return to Python at most this far apart, s (when their followers act), and
# at most this many steps apart (its scratch track holds a block of every mission)
BATCH_BLOCK_TIME = 10.0
BATCH_BLOCK_STEPS = 20_000
# One batched call at a time in a process: numba's parallel region is not to be entered from two
# threads at once (its workqueue threading layer aborts the process), as a Dask worker of several
# threads would
_BATCH_LOCK = threading.Lock()


class _Rows:
    """The times and positions of the rows a mission's log would hold (every ``every`` steps,
    the last good step before a failure, the final state), gathered from the positions of
    every step that the compiled guidance writes, for a mission flown without a log."""

    def __init__(self, every: int, dt: float) -> None:
        self.every = every
        self.dt = dt
        self.pieces: list[np.ndarray] = []

    def add(self, track: np.ndarray, first_step: int, steps: int) -> None:
        """Keep the rows of ``track`` (its row r the state at step ``first_step + r``) among
        its first ``steps`` that fall on the log's grid."""
        start = (-first_step) % self.every
        if start < steps:
            self.pieces.append(track[start:steps:self.every].copy())

    def finish(self, run: _Run, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t, positions) of the log rows, the mission over; ``last`` is the position at the
        start of the last step flown (one row), the log's last good row after a failure."""
        simulation = run.simulation
        total = simulation.steps
        pieces = list(self.pieces)
        ground = run.contact is not None and run.contact.hurdle is None  # a ground crash
        if run.status == "diverged":  # the last good step, off the grid or not, ends the log
            if total % self.every != 0:
                pieces.append(last)
        else:
            if ground and (total - 1) % self.every != 0:  # a ground crash: its step's start,
                pieces.append(last)  # then the contact
            current = simulation.state
            pieces.append(np.array([[current[S.X], current[S.Y], -current[S.Z]]]))
        positions = np.concatenate(pieces) if pieces else np.zeros((0, 3))
        positions[:, 2] += 0.0  # the ground at 0, not −0, as the log gives the altitude
        rows = len(positions)
        t = np.minimum(np.arange(rows) * self.every, max(total - 1, 0)) * self.dt
        t[-1] = total * self.dt
        if ground and run.flight is not None:
            t[-1] = run.flight.t[-1]  # the contact, between two steps
        return t, positions


def fly_many(plans: Iterable[Scenario | str | os.PathLike[str]], *, slots: int = 16,
             track_points: int = 0) -> Iterator[tuple[int, dict[str, Any] | BaseException]]:
    """Fly many missions in lock-step and yield ``(index, summary)`` for each as it finishes
    (``index`` its place in ``plans``, each a :class:`Scenario`, a built-in name or a YAML path
    as for :func:`fly`; ``summary`` as :meth:`Mission.summary` gives it), or ``(index, error)``
    for a plan that cannot be read or was refused before take-off (the error :func:`fly` would
    raise).

    Up to ``slots`` missions fly at once: at each guidance decision the followers of all of them
    decide in turn, then one parallel compiled call flies every one of them on until its own
    follower acts again (:func:`quadpilot.core.guidance.fly_ticks_batch`); a finished mission's
    slot takes the next plan.  No log is kept: each mission's summary is made from the same rows
    and figures as when it is flown alone by :func:`fly`, so that it is the same, bit for bit
    (all but ``wall_time_s``, the batch's wall time shared among the missions it flew at
    once).

    With ``track_points``, each summary also holds ``"track"``: the rows the log would hold,
    thinned to about that many (:func:`quadpilot.flight.thinned_track`, float32 [t, x, y,
    altitude]), as :func:`track_of` gives it of the mission flown alone."""
    pending = iter(enumerate(plans))
    flying: list[_Slot] = []
    exhausted = False
    while True:
        while not exhausted and len(flying) < slots:
            try:
                index, plan = next(pending)
            except StopIteration:
                exhausted = True
                break
            try:
                flying.append(_Slot(index, plan if isinstance(plan, Scenario)
                                    else load_scenario(plan)))
            except Exception as error:  # refused before take-off, as fly() would refuse it
                yield index, error
        if not flying:
            return
        started = time.perf_counter()
        ready: list[_Slot] = []
        for slot in flying:
            slot.budget = 0
            if not slot.run.over:
                try:
                    slot.budget = slot.run.decide()
                except Exception as error:
                    slot.run.failed(error)
            if slot.budget > 0:
                ready.append(slot)
        for sensed in (False, True):
            group = [slot for slot in ready if slot.run.simulation.senses == sensed]
            if group:
                _fly_group(group, sensed)
        share = (time.perf_counter() - started) / len(flying)
        kept: list[_Slot] = []
        for slot in flying:
            slot.wall_time += share
            if slot.budget == 0 or slot.run.over:
                try:
                    summary = slot.summary()
                    if track_points:
                        summary["track"] = thinned_track(*slot.logged, track_points)
                    outcome: dict[str, Any] | BaseException = summary
                except FlightInterrupted:
                    raise
                except Exception as error:  # this mission's alone: the others fly on
                    outcome = error
                yield slot.index, outcome
            else:
                kept.append(slot)
        flying = kept


class _Slot:
    """A mission flown in a batch: its run, and the rows its log would hold."""

    def __init__(self, index: int, plan: Scenario) -> None:
        self.index = index
        self.run = _Run(plan, log_every=NO_LOG, block_time=BATCH_BLOCK_TIME,
                        block_steps=BATCH_BLOCK_STEPS)
        self.rows = _Rows(plan.log_steps(), plan.simulation.dt)
        self.budget = 0
        self.wall_time = 0.0
        self.last = np.zeros((1, 3))
        self.logged = (np.zeros(0), np.zeros((0, 3)))  # the log's times and positions, once over

    def summary(self) -> dict[str, Any]:
        times, positions = self.logged = self.rows.finish(self.run, self.last)
        mission = dataclasses.replace(self.run.mission((times, positions)),
                                      wall_time_s=self.wall_time)
        if mission.status == "interrupted":
            raise FlightInterrupted(mission)
        return summarize(mission, times, positions, mission.flight.aggregates)


def track_of(mission: Mission, points: int) -> np.ndarray:
    """``mission``'s track thinned to about ``points`` rows (float32 [t, x, y, altitude]; see
    :func:`quadpilot.flight.thinned_track`): of the rows of its log."""
    flight = mission.flight
    return thinned_track(flight.t, np.column_stack([flight.column(name) for name in
                                                    ("x", "y", "altitude")]), points)


def _fly_group(group: list[_Slot], sensed: bool) -> None:
    """One parallel compiled call for ``group`` (all with sensors, or all without), each on
    until its follower acts; then each takes in what it flew."""
    count = len(group)
    simulations = [slot.run.simulation for slot in group]
    hurdles = [slot.run.guidance_map.arrays for slot in group]
    most_hurdles = max(len(arrays.sizes) for arrays in hurdles)
    most_points = max((arrays.rings.shape[1] for arrays in hurdles), default=1)
    rings = np.zeros((count, most_hurdles, max(most_points, 1), 2))
    sizes = np.zeros((count, most_hurdles), dtype=np.int64)
    tops = np.full((count, most_hurdles), -math.inf)  # a padding entry is below everything
    grown_tops = np.full((count, most_hurdles), -math.inf)
    boxes = np.zeros((count, most_hurdles, 4))
    held = np.zeros((count, most_hurdles))
    for j, (arrays, slot) in enumerate(zip(hurdles, group, strict=True)):
        used = len(arrays.sizes)
        rings[j, :used, : arrays.rings.shape[1]] = arrays.rings
        sizes[j, :used] = arrays.sizes
        tops[j, :used] = arrays.tops
        grown_tops[j, :used] = arrays.grown_tops
        boxes[j, :used] = arrays.boxes
        held[j, :used] = slot.run.held
    budgets = np.array([slot.budget for slot in group], dtype=np.int64)
    tracks = np.empty((count, int(budgets.max()) + 1, 3))
    kernel = simulations[0].kernel_arrays(simulations)
    scratch = [np.empty((count, 3, *shape)) for shape in kernel.log_shapes]
    guides = np.array([slot.run.guide for slot in group])
    final = np.empty((count, S.SIZE))
    result = np.zeros((count, K.RESULT_SIZE), dtype=np.int64)
    batch = K.fly_ticks_batch_sensing if sensed else K.fly_ticks_batch
    with _BATCH_LOCK:
        batch(kernel.states, kernel.steps, kernel.dts, kernel.params, kernel.gains, kernel.memory,
              kernel.air, kernel.sensing, budgets, NO_LOG, guides, held, rings, sizes, tops,
              grown_tops, boxes, *scratch, tracks, kernel.aggregates, final, result)
    for j, slot in enumerate(group):
        run = slot.run
        first_step = run.simulation.steps
        run.guide[:] = guides[j]
        steps = int(result[j, K.RESULT_STEPS])
        try:
            simulations[j].take_batch(kernel, j, scratch, result[j], final[j], guides[j])
            run.took(int(result[j, K.RESULT_EVENT]), int(result[j, K.RESULT_HURDLE]))
        except Exception as error:
            run.failed(error, hurdle=None)
        finally:
            slot.rows.add(tracks[j], first_step, min(steps, int(result[j, K.RESULT_TRACK])))
            # the last step's start: the last row of a log that ends in a failure
            slot.last = tracks[j, max(steps - 1, 0) : max(steps, 1)].copy()
