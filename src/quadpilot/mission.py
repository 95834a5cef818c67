"""Flying a scenario: the autopilot ties guidance, the compiled loop and the log together."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable

import numpy as np
import shapely

from quadpilot.core import state as S
from quadpilot.errors import FlightDiverged, InputError
from quadpilot.flight import Flight, MissionRecord, Status
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.guidance.waypoints import Avoider, GeometricAvoider, PaperAvoider, WaypointFollower
from quadpilot.scenario import Scenario, load_scenario
from quadpilot.simulation import Simulation, step_count

Progress = Callable[[float], None]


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
        progress: Progress | None = None) -> Flight:
    """Fly ``scenario`` (a :class:`Scenario`, a built-in name or a YAML path) from its start
    through its waypoints and return the log, whose :meth:`~quadpilot.Flight.summary` gives the
    mission's figures.

    The flight ends hovering at the last waypoint (status ``"completed"``), at the scenario's time
    limit (``"time_limit"``), hovering where no route on keeps the clearance (``"no_route"``) or
    when the numbers fail (``"diverged"``); in every case the log up to the end is returned and
    ``message`` says why it ended.  ``progress`` is called now and then with the share of the
    route flown so far, 0 to 1.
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
                            environment=plan.environment, dt=plan.simulation.dt)
    follower = WaypointFollower(simulation, [plan.start, *plan.waypoints], plan.guidance,
                                tick=plan.guidance_steps(), avoider=avoider)
    limit = step_count(plan.simulation.time_limit, plan.simulation.dt)
    done = 0
    status: Status = "completed"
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
            steps = min(decision.steps, limit - done)
            simulation.run_leg(decision.leg, decision.since_start, steps)
            done += steps
            if progress is not None:
                progress(_route_fraction(follower, simulation.state))
    except FlightDiverged as error:
        status = "diverged"
        message = str(error)
        flight = error.flight
    if status == "completed" and follower.failure is not None:
        status = "no_route"
        message = f"stopped hovering: {follower.failure}"
    if flight is None:
        flight = simulation.flight()
    detections = tuple(getattr(avoider, "detections", ()))
    record = MissionRecord(scenario=plan, reached_times=tuple(follower.reached),
                           finished_at=follower.finished_at,
                           wall_time_s=time.perf_counter() - started, detections=detections,
                           inserted=tuple(follower.inserted), legs=tuple(follower.legs),
                           reference_length_m=reference)
    return dataclasses.replace(flight, status=status, message=message, mission=record)
