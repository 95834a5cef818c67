"""Fly every case of the hurdle suite (scenarios/suite/) and paper-hurdle with straight legs
from rest to rest (``trajectory: stop``) and with one smooth minimum-snap trajectory
(``trajectory: minimum_snap``) at the same cruise speed and acceleration, and print a table.

    python benchmarks/trajectory_suite.py

Flight time is the time to reach the last waypoint; the clearance columns are the least
horizontal distance from the flown track to a hurdle, over the scenario's clearance (the target
is at least 0.8), and from the planned trajectory sampled every 5 ms (at least 1); the tilt is
the largest flown, against the tilt limit the trajectory was planned to (half the controller's
``max_tilt`` by default) and the controller's own.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import quadpilot as qp

SUITE = Path(__file__).resolve().parent.parent / "scenarios" / "suite"


def cases() -> list[qp.Scenario]:
    """The suite's scenarios and paper-hurdle."""
    return [*(qp.load_scenario(path) for path in sorted(SUITE.glob("*.yaml"))),
            qp.load_scenario("paper-hurdle")]


def with_trajectory(scenario: qp.Scenario, trajectory: str) -> qp.Scenario:
    guidance = scenario.guidance.model_copy(update={"trajectory": trajectory})
    return scenario.model_copy(update={"guidance": guidance})


def planned_clearance(mission: qp.Mission) -> float:
    """The least horizontal distance from the planned trajectories, sampled every 5 ms, to the
    hurdles they are not above (shapely's, independent of the planner's own check), m."""
    import shapely

    scenario = mission.scenario
    clearance = scenario.avoidance.clearance
    nearest = math.inf
    for trajectory in mission.trajectories:
        times = np.append(np.arange(0.0, trajectory.duration, 0.005), trajectory.duration)
        points = trajectory.evaluate(times)
        for hurdle in scenario.hurdles:
            top = math.inf if hurdle.height is None else hurdle.height + clearance
            below = points[points[:, 2] < top]
            if len(below):
                distances = shapely.distance(shapely.points(below[:, :2]), hurdle.polygon())
                nearest = min(nearest, float(np.min(distances)))
    return nearest


def compare(scenario: qp.Scenario) -> dict[str, Any]:
    """The two flights of ``scenario`` and their figures."""
    stop = qp.fly(with_trajectory(scenario, "stop")).summary()
    smooth_mission = qp.fly(with_trajectory(scenario, "minimum_snap"))
    smooth = smooth_mission.summary()
    clearance = scenario.avoidance.clearance
    return {
        "case": scenario.name, "stop": stop, "smooth": smooth,
        "ratio": smooth["flight_time_s"] / stop["flight_time_s"],
        "flown_clearance": smooth["min_clearance_m"] / clearance,
        "planned_clearance": planned_clearance(smooth_mission) / clearance,
        "tilt_limit_deg": math.degrees(scenario.trajectory_max_tilt()),
        "controller_tilt_deg": math.degrees(scenario.build_controller().position.max_tilt),
    }


def main() -> None:
    print("| case | stop [s] | minimum_snap [s] (planned) | shorter by | flown clearance "
          "/ clearance | planned clearance / clearance | max tilt (limit, controller's) "
          "| status |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario in cases():
        row = compare(scenario)
        stop, smooth = row["stop"], row["smooth"]
        print(f"| {row['case']} | {stop['flight_time_s']:.2f} | {smooth['flight_time_s']:.2f} "
              f"({smooth['planned_time_s']:.2f}) | {1.0 - row['ratio']:.1%} | "
              f"{row['flown_clearance']:.3f} | {row['planned_clearance']:.3f} | "
              f"{smooth['max_tilt_deg']:.1f}° ({row['tilt_limit_deg']:.1f}°, "
              f"{row['controller_tilt_deg']:.1f}°) | {smooth['status']} |")


if __name__ == "__main__":
    main()
