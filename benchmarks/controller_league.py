"""The controller league: every controller on the same turbulence, the README's "Robust control"
table.

    python benchmarks/controller_league.py                  # 50 runs a cell, 2 workers (~10 min)
    python benchmarks/controller_league.py --runs 5         # quicker
    python benchmarks/controller_league.py --out DIR --workers 4
    python benchmarks/controller_league.py --league estimator   # only the estimator league

Runs the two sweeps of ``benchmarks/league/`` — paper-square and paper-hurdle with the preset's
drag in a 5 m/s mean wind from the west, controllers ``paper``, ``pid``, ``robust`` and
``geometric`` × turbulence none (calm), light, moderate and severe — with ``quadpilot.sweep``,
so each sweep folder holds ``results.csv`` and a ``report.md`` with one row per cell and box
plots.  Run k of every cell flies the same turbulence.  It prints the two cell tables, then
checks the issue's targets against what was measured:

* ``pid`` and ``robust`` hover in a steady 5 m/s wind with aerodynamics on: offset after 10 s
  at most 1 cm;
* ``robust`` at moderate turbulence on paper-hurdle: no crash, minimum clearance at least
  0.8 × the clearance in all runs but one per 50, and mean RMS cross-track at most half of
  ``paper``'s on the same seeds.

The estimator league (``league-estimator.yaml``) flies paper-hurdle at moderate turbulence on
typical sensors, ``pid`` and ``robust`` each on the truth, the EKF and the complementary filter (the
same sensor noise in run k of every cell), and prints its cell table and, per cell, the estimate's
horizontal RMS error against the GPS fixes' own.

These are measurements: the script prints whether each target holds and never hides a miss.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import yaml

import quadpilot as qp
from quadpilot.core import state as S
from quadpilot.sweep import read_results, run_sweep

LEAGUE = Path(__file__).resolve().parent / "league"
SCENARIOS = ("square", "hurdle", "estimator")


def sweep_file(name: str, runs: int | None, folder: Path) -> Path:
    """The league's sweep file for ``name``, or a copy of it with ``runs`` runs a cell."""
    path = LEAGUE / f"league-{name}.yaml"
    if runs is None:
        return path
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    data["runs"] = runs
    data["scenario"] = str(LEAGUE / data["scenario"])
    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / f"league-{name}-{runs}.yaml"
    copy.write_text(yaml.safe_dump(data), encoding="utf-8")
    return copy


def cell_table(report: Path) -> str:
    """The per-cell table of a sweep's report.md (the lines of the table after its heading)."""
    lines = report.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| controller.preset"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[start:end])


def hover_offsets() -> dict[str, float]:
    """The largest distance (m) from the set-point after 10 s of a hover at 10 m in a steady
    5 m/s wind with the preset's aerodynamics, per controller, over 15 s."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    environment = qp.Environment(wind=qp.Wind(velocity=(0.0, 5.0, 0.0)))
    offsets = {}
    for name in ("paper", "pid", "robust", "geometric"):
        flight = qp.fly_to(vehicle, [0.0, 0.0, -10.0] + [0.0] * 9, [0.0, 0.0, 10.0, 0.0], 15.0,
                           controller=qp.Controller.preset(name), environment=environment)
        error = np.sqrt(flight.states[:, S.X] ** 2 + flight.states[:, S.Y] ** 2
                        + (flight.states[:, S.Z] + 10.0) ** 2)
        offsets[name] = float(error[flight.t >= 10.0].max())
    return offsets


def cell(rows: list[dict[str, str]], preset: str, value: str,
         axis: str = "environment.wind.turbulence") -> list[dict[str, str]]:
    """The rows of one cell, sorted by run (so by replicate: the same seeds in every cell)."""
    return [row for row in rows if row["controller.preset"] == preset and row[axis] == value]


def check_estimators(rows: list[dict[str, str]]) -> None:
    """Print, per cell of the estimator league, the estimate's horizontal RMS error against the
    GPS fixes' own, and the mean NEES."""
    for preset in ("pid", "robust"):
        for estimator in ("ekf", "complementary"):
            runs = cell(rows, preset, estimator, "estimator.type")
            estimate = [float(row["estimation_rms_horizontal_m"]) for row in runs
                        if row["estimation_rms_horizontal_m"] != ""]
            gps = [float(row["gps_rms_horizontal_m"]) for row in runs
                   if row["gps_rms_horizontal_m"] != ""]
            nees = [float(row["estimation_nees_mean"]) for row in runs
                    if row["estimation_nees_mean"] != ""]
            completed = sum(row["status"] == "completed" for row in runs)
            shown = f", mean NEES {np.mean(nees):.2f} (9 if consistent)" if nees else ""
            print(f"- {preset} on the {estimator}: {completed} of {len(runs)} completed; "
                  f"horizontal estimate error {np.mean(estimate):.3f} m RMS against the GPS "
                  f"fixes' {np.mean(gps):.3f} m{shown}")


def check_hurdle(rows: list[dict[str, str]]) -> None:
    """Print the robust-at-moderate-turbulence targets against the paper-hurdle results."""
    robust = cell(rows, "robust", "moderate")
    paper = cell(rows, "paper", "moderate")
    crashed = sum(row["status"] == "crashed" for row in robust)
    clearance = np.array([float(row["min_clearance_m"]) for row in robust
                          if row["min_clearance_m"] != ""])
    kept = int((clearance >= 0.8 * 1.0).sum())
    allowed_misses = math.floor(len(robust) / 50)
    robust_rms = np.mean([float(row["rms_cross_track_m"]) for row in robust])
    paper_rms = np.mean([float(row["rms_cross_track_m"]) for row in paper])
    print(f"- robust, moderate, paper-hurdle: {crashed} crashed of {len(robust)} "
          f"({'holds' if crashed == 0 else 'MISSED'}: none); clearance ≥ 0.8 m in {kept} of "
          f"{len(robust)} (smallest {clearance.min():.3f} m; "
          f"{'holds' if kept >= len(robust) - allowed_misses else 'MISSED'}: all but "
          f"{allowed_misses}); mean RMS cross-track {robust_rms:.3f} m against paper's "
          f"{paper_rms:.2f} m, {robust_rms / paper_rms:.3f} of it "
          f"({'holds' if robust_rms <= 0.5 * paper_rms else 'MISSED'}: ≤ 0.5)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=None, help="runs a cell (default: 50)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("quadpilot-out/league"))
    parser.add_argument("--league", choices=SCENARIOS, action="append",
                        help="run only this league (may be repeated; default: all three)")
    args = parser.parse_args()
    leagues = args.league or list(SCENARIOS)
    results = {}
    for name in leagues:
        folder = args.out / name
        run_sweep(sweep_file(name, args.runs, args.out), folder, workers=args.workers)
        results[name] = read_results(folder / "results.csv")
        title = ("paper-hurdle, 5 m/s mean wind, moderate turbulence, typical sensors"
                 if name == "estimator" else f"paper-{name}, 5 m/s mean wind")
        print(f"\n### {title} ({folder / 'report.md'})\n")
        print(cell_table(folder / "report.md"))
    print("\n### Targets\n")
    if "square" in results or "hurdle" in results:
        for name, offset in hover_offsets().items():
            target = " (target ≤ 0.01 m: " + ("holds)" if offset <= 0.01 else "MISSED)")
            print(f"- {name}: hover offset after 10 s in a steady 5 m/s wind {offset:.2e} m"
                  f"{target if name in ('pid', 'robust') else ''}")
    if "hurdle" in results:
        check_hurdle(results["hurdle"])
    if "estimator" in results:
        check_estimators(results["estimator"])


if __name__ == "__main__":
    main()
