"""Fly every case of the hurdle suite (scenarios/suite/) with both avoiders and print a table.

    python benchmarks/avoidance_suite.py

The geometric avoider must reach every waypoint, keep at least 0.8 × the clearance and fly a
path within 5 % of the shortest safe route (the tests assert it); the paper's method is flown
as written, and the table shows where it fails and why.  The path ratio is the horizontal track
flown between the first and the last waypoint over the exact shortest route round the hurdles
grown by true circular buffers (quadpilot.guidance.reference), which is computed independently
of the avoider's planner.
"""

from __future__ import annotations

from pathlib import Path

import quadpilot as qp

SUITE = Path(__file__).resolve().parent.parent / "scenarios" / "suite"


def describe(summary: dict[str, object], clearance: float) -> str:
    """Why a flight passes or fails the suite's bar."""
    if summary["status"] != "completed":
        return f"{summary['status']}: {summary['reason']}"
    if summary["collided"]:
        return "enters the hurdle"
    if float(summary["min_clearance_m"]) < 0.8 * clearance:  # type: ignore[arg-type]
        return "too close"
    if float(summary["path_ratio"]) > 1.05:  # type: ignore[arg-type]
        return "detour over 5 % longer than the shortest"
    return "passes"


def main() -> None:
    print("| case | method | waypoints | min clearance | reference | path ratio | detections "
          "| verdict |")
    print("|---|---|---|---|---|---|---|---|")
    for path in sorted(SUITE.glob("*.yaml")):
        scenario = qp.load_scenario(path)
        for method in ("geometric", "paper"):
            plan = scenario.model_copy(
                update={"avoidance": scenario.avoidance.model_copy(update={"method": method})})
            summary = qp.fly(plan).summary()
            clearance = plan.avoidance.clearance
            print(f"| {scenario.name} | {method} | {summary['waypoints_reached']}/"
                  f"{summary['waypoints']} | {summary['min_clearance_m']:.3f} m | "
                  f"{summary['reference_length_m']:.2f} m | "
                  f"{summary['path_ratio']:.4f} | {summary['detections']} | "
                  f"{describe(summary, clearance)} |")


if __name__ == "__main__":
    main()
