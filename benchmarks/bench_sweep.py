"""Sweep throughput against the kernel: how near a sweep of whole missions comes to the rate at
which the compiled kernel alone could fly them.

    python benchmarks/bench_sweep.py                  # 500 runs on 2 workers, then the CLI
    python benchmarks/bench_sweep.py --runs 100 --cli-runs 0 --dask

Everything flies paper-hurdle (the paper's square with its wall, the geometric avoider) in
moderate turbulence, each run from its own start.  Printed, in one run:

- the **kernel-bound rate**: the batched kernel (:func:`quadpilot.batch.fly_batch`, one parallel
  compiled call, the same vehicle, controller and air hovering at the route's altitude) in
  vehicle-steps per second, divided by the steps of one mission of the sweep (its run 0 flown
  alone): missions per second if nothing but the kernel cost anything;
- the sweep's missions per second, end to end (:func:`quadpilot.sweep.run_sweep`, worker start-up,
  drawing, validation, planning, guidance, summaries and the fsynced results included), and its
  ratio to the kernel-bound rate;
- with ``--cli-runs``, the wall time of ``quadpilot sweep`` from the command line for that many
  runs (a new process: imports and the compiled kernels loaded from the cache included);
- with ``--dask``, the same sweep on a local Dask cluster of as many workers.

Targets (issue 14, this machine's two cores): at least 25 missions/s, at least 60 % of the
kernel-bound rate, 1000 runs in under a minute from the command line.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from quadpilot.batch import fly_batch
from quadpilot.mission import fly
from quadpilot.scenario import Scenario, load_scenario
from quadpilot.sweep import draw_run, load_sweep, read_results, run_sweep


def turbulent_hurdle() -> Scenario:
    data = load_scenario("paper-hurdle").model_dump(mode="json")
    data["name"] = "paper-hurdle-turbulent"
    data["environment"]["wind"] = {"speed": 0.0, "turbulence": "moderate"}
    return Scenario.model_validate(data)


def write_sweep(folder: Path, runs: int) -> Path:
    (folder / "paper-hurdle-turbulent.yaml").write_text(turbulent_hurdle().to_yaml(),
                                                        encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(textwrap.dedent(f"""\
        scenario: paper-hurdle-turbulent.yaml
        runs: {runs}
        seed: 1
        vary:
          start: {{uniform: {{low: [-1, -1, 0], high: [1, 1, 0]}}}}
        """), encoding="utf-8")
    return path


def kernel_bound(folder: Path, sweep_path: Path) -> tuple[float, float, int]:
    """(vehicle-steps per second of the batched kernel, missions per second it bounds, steps of
    one mission)."""
    sweep, base, _ = load_sweep(sweep_path)
    data, _ = draw_run(sweep, base.model_dump(mode="json"), 0)
    plan = Scenario.model_validate(data)
    steps = round(fly(plan).summary()["simulated_time_s"] / plan.simulation.dt)
    vehicle, controller = plan.build_vehicle(), plan.build_controller()
    count = 4 * (os.cpu_count() or 1)
    hover = np.tile([0.0, 0.0, 10.0, 0.0], (count, 1))
    start = np.zeros(12)
    start[2] = -10.0
    duration = steps * plan.simulation.dt
    environments = [plan.environment.model_copy()] * count
    fly_batch(vehicle, start, hover, 1.0, controllers=controller, environments=environments)
    best = 0.0
    for _ in range(3):
        began = time.perf_counter()
        fly_batch(vehicle, start, hover, duration, controllers=controller,
                  environments=environments, record_every=steps)
        best = max(best, count * steps / (time.perf_counter() - began))
    return best, best / steps, steps


def sweep_rate(folder: Path, sweep_path: Path, workers: int, dask: bool) -> tuple[float, int]:
    """(missions per second end to end, runs that completed)."""
    out = folder / ("dask" if dask else "local")
    began = time.perf_counter()
    results = run_sweep(sweep_path, out, workers=workers, dask=dask)
    wall = time.perf_counter() - began
    rows = read_results(results)
    return len(rows) / wall, sum(row["status"] == "completed" for row in rows)


def cli_time(folder: Path, runs: int, workers: int) -> float:
    sub = folder / "cli"
    sub.mkdir()
    path = write_sweep(sub, runs)
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "quadpilot", "sweep", str(path), "--out",
                    str(sub / "out"), "--workers", str(workers)], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cli-runs", type=int, default=1000)
    parser.add_argument("--dask", action="store_true")
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        sweep_path = write_sweep(folder, options.runs)
        vehicle_steps, bound, steps = kernel_bound(folder, sweep_path)
        print(f"batched kernel: {vehicle_steps / 1e6:.2f} M vehicle-steps/s; one mission is "
              f"{steps} steps: kernel-bound rate {bound:.1f} missions/s")
        rate, completed = sweep_rate(folder, sweep_path, options.workers, dask=False)
        print(f"sweep of {options.runs} runs, {options.workers} local workers: {rate:.1f} "
              f"missions/s end to end ({completed} completed), {100 * rate / bound:.0f} % of "
              "the kernel-bound rate")
        if options.dask:
            try:
                import dask.distributed  # noqa: F401
            except ImportError:
                print("Dask: not installed (pip install 'quadpilot[dask]')")
            else:
                on_dask, completed = sweep_rate(folder, sweep_path, options.workers, dask=True)
                print(f"the same on a local Dask cluster of {options.workers} workers: "
                      f"{on_dask:.1f} missions/s ({completed} completed), "
                      f"{100 * on_dask / bound:.0f} % of the kernel-bound rate")
        if options.cli_runs:
            wall = cli_time(folder, options.cli_runs, options.workers)
            print(f"quadpilot sweep, {options.cli_runs} runs, {options.workers} workers, from "
                  f"the command line: {wall:.1f} s ({options.cli_runs / wall:.1f} missions/s)")


if __name__ == "__main__":
    main()
