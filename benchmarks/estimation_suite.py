"""How well the EKF estimates, flown on every route: the README's and docs/sensors.md's figures.

    python benchmarks/estimation_suite.py              # every route, 20 seeds for the NEES
    python benchmarks/estimation_suite.py --seeds 5    # quicker

Flies each scenario of ``scenarios/suite/`` and the built-in routes on ``typical`` sensors with
the EKF (windy-square with the ``robust`` controller: the paper's cascade is blown off it on the
truth already) and prints, per route: the status, the estimate's horizontal RMS error against the
GPS fixes' own, their ratio (the target: well below 1), the attitude error, the mean NEES and the
smallest clearance to a hurdle.  Then the average NEES over seeds on paper-square against its
χ² interval, the same with the complementary filter's errors beside it, and what a GPS whose
error wanders slowly (a 2.1 m, 30 s Gauss–Markov process, the datasheet's 2.5 m CEP) does to the
estimate: no filter can take out an error that moves more slowly than the flight.  Measurements,
never pass/fail.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

import quadpilot as qp

SUITE = Path(__file__).resolve().parent.parent / "scenarios" / "suite"
TYPICAL = qp.Sensors(preset="typical")
EKF = qp.Estimator(type="ekf")


def routes() -> list[tuple[str, qp.Scenario]]:
    """Every route: the suite, then the built-in scenarios."""
    found = [(path.stem, qp.load_scenario(path)) for path in sorted(SUITE.glob("*.yaml"))]
    for name in ("paper-square", "paper-hurdle", "windy-square"):
        found.append((name, qp.load_scenario(name)))
    return found


def flown(scenario: qp.Scenario, **update: Any) -> dict[str, Any]:
    controller = ({"preset": "robust"} if scenario.environment.wind is not None
                  else scenario.controller)
    return qp.fly(scenario.model_copy(update={"controller": controller, **update})).summary()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds for the NEES average")
    args = parser.parse_args()

    print("| route | status | estimate, horizontal RMS | GPS fixes, horizontal RMS | ratio "
          "| attitude RMS | mean NEES | min clearance |")
    print("|---|---|---|---|---|---|---|---|")
    ratios = []
    for name, scenario in routes():
        summary = flown(scenario, sensors=TYPICAL, estimator=EKF)
        ratio = summary["estimation_rms_horizontal_m"] / summary["gps_rms_horizontal_m"]
        ratios.append(ratio)
        clearance = summary["min_clearance_m"]
        print(f"| {name} | {summary['status']} | {summary['estimation_rms_horizontal_m']:.3f} m "
              f"| {summary['gps_rms_horizontal_m']:.3f} m | {ratio:.2f} "
              f"| {summary['estimation_rms_attitude_deg']:.2f}° "
              f"| {summary['estimation_nees_mean']:.1f} "
              f"| {'–' if clearance is None else f'{clearance:.2f} m'} |")
    print(f"\nratio over the routes: {min(ratios):.2f} to {max(ratios):.2f}")

    square = qp.load_scenario("paper-square")
    tenth = square.simulation.model_copy(update={"log_rate": 10.0})
    nees = []
    complementary = []
    for seed in range(args.seeds):
        sensors = qp.Sensors(preset="typical", seed=seed)
        mission = qp.fly(square.model_copy(update={"sensors": sensors, "estimator": EKF,
                                                   "simulation": tenth}))
        nees.append(mission.flight.column("nees")[20:600])
        complementary.append(flown(square, sensors=sensors,
                                   estimator=qp.Estimator(type="complementary")))
    average = np.mean(nees, axis=0)
    low, high = stats.chi2.ppf([0.005, 0.995], 9 * args.seeds) / args.seeds
    inside = np.mean((average >= low) & (average <= high))
    print(f"\npaper-square, {args.seeds} seeds: average NEES {average.mean():.2f} over the flight "
          f"(99 % χ² interval of {9 * args.seeds} degrees of freedom: {low:.2f} to {high:.2f}); "
          f"inside it at {100 * inside:.0f} % of the 0.1 s samples from 2 s on")
    horizontal = np.mean([row["estimation_rms_horizontal_m"] for row in complementary])
    attitude = np.mean([row["estimation_rms_attitude_deg"] for row in complementary])
    print(f"the complementary filter on the same seeds: horizontal RMS {horizontal:.3f} m, "
          f"attitude RMS {attitude:.2f}°, "
          f"{sum(row['status'] == 'completed' for row in complementary)} of {args.seeds} "
          "completed")

    wander = qp.Sensors.model_validate({"preset": "typical", "gps": {
        "horizontal_noise": 2.1, "vertical_noise": 4.2, "correlation_time": 30.0}})
    slow = [flown(square, sensors=wander.model_copy(update={"seed": seed}), estimator=EKF)
            for seed in range(args.seeds)]
    estimate = np.mean([row["estimation_rms_horizontal_m"] for row in slow])
    gps = np.mean([row["gps_rms_horizontal_m"] for row in slow])
    print(f"a GPS wandering slowly (2.1 m, 30 s Gauss–Markov), {args.seeds} seeds on "
          f"paper-square: estimate {estimate:.2f} m against the fixes' {gps:.2f} m RMS "
          f"({estimate / gps:.2f} of it); "
          f"{sum(row['status'] == 'completed' for row in slow)} of {args.seeds} completed")


if __name__ == "__main__":
    main()
