"""Flying a scenario: the autopilot ties guidance, the compiled loop and the log together."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

import numpy as np

from quadpilot.core import state as S
from quadpilot.errors import FlightDiverged, InputError
from quadpilot.flight import Flight, MissionRecord, Status
from quadpilot.guidance.waypoints import WaypointFollower
from quadpilot.scenario import Scenario, load_scenario
from quadpilot.simulation import Simulation, step_count

Progress = Callable[[float], None]


def fly(scenario: Scenario | str | os.PathLike[str], *,
        progress: Progress | None = None) -> Flight:
    """Fly ``scenario`` (a :class:`Scenario`, a built-in name or a YAML path) from its start
    through its waypoints and return the log, whose :meth:`~quadpilot.Flight.summary` gives the
    mission's figures.

    The flight ends hovering at the last waypoint (status ``"completed"``), at the scenario's time
    limit (``"time_limit"``) or when the numbers fail (``"diverged"``); in every case the log up
    to the end is returned and ``message`` says why it ended.  ``progress`` is called now and then
    with the simulated time.
    """
    plan = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if plan.hurdles and plan.avoidance.method != "off":
        raise InputError(
            f"{plan.name}: avoidance.method {plan.avoidance.method!r} is not available yet "
            "(hurdle avoidance comes in a later release); set avoidance.method: off to fly "
            "the route straight"
        )
    started = time.perf_counter()
    state0 = np.zeros(S.RIGID_BODY_SIZE)
    state0[S.X], state0[S.Y], state0[S.Z] = plan.start[0], plan.start[1], -plan.start[2]
    simulation = Simulation(plan.build_vehicle(), state0, controller=plan.build_controller(),
                            environment=plan.environment, dt=plan.simulation.dt)
    follower = WaypointFollower(simulation, [plan.start, *plan.waypoints], plan.guidance,
                                tick=plan.guidance_steps())
    limit = step_count(plan.simulation.time_limit, plan.simulation.dt)
    done = 0
    status: Status = "completed"
    message = ""
    flight: Flight | None = None
    try:
        while True:
            position = simulation.state
            decision = follower.decide(simulation.time, np.array(
                [position[S.X], position[S.Y], -position[S.Z]]))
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
                progress(simulation.time)
    except FlightDiverged as error:
        status = "diverged"
        message = str(error)
        flight = error.flight
    if flight is None:
        flight = simulation.flight()
    record = MissionRecord(scenario=plan, reached_times=tuple(follower.reached),
                           finished_at=follower.finished_at,
                           wall_time_s=time.perf_counter() - started)
    return dataclasses.replace(flight, status=status, message=message, mission=record)
