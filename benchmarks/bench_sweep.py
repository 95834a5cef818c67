"""Sweep throughput: flights of paper-hurdle per second with 1 and 2 local workers and with a
local Dask cluster of 2 workers, the scaling from 1 to 2, and the engine's overhead per flight.

    python benchmarks/bench_sweep.py [--runs N]

Each sweep varies the vehicle's mass and start; the overhead is the wall time per flight and
worker beyond the flight itself (as the flight measures it), pool start-up included.
"""

from __future__ import annotations

import argparse
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from quadpilot.sweep import read_results, run_sweep


def sweep_file(folder: Path, runs: int) -> Path:
    path = folder / "sweep.yaml"
    path.write_text(textwrap.dedent(f"""\
        scenario: paper-hurdle
        runs: {runs}
        seed: 1
        vary:
          vehicle.mass: {{normal: {{mean: 0.468, std: 0.02}}}}
          start: {{uniform: {{low: [-1, -1, 0], high: [1, 1, 0]}}}}
        """), encoding="utf-8")
    return path


def measure(runs: int, workers: int, dask: bool) -> tuple[float, float]:
    """(flights per second, overhead per flight in s)."""
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        path = sweep_file(folder, runs)
        started = time.perf_counter()
        results = run_sweep(path, folder / "out", workers=workers, dask=dask)
        wall = time.perf_counter() - started
        flights = np.array([float(row["wall_time_s"]) for row in read_results(results)])
    return runs / wall, wall * workers / runs - float(flights.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24)
    runs = parser.parse_args().runs
    one, overhead_one = measure(runs, 1, dask=False)
    print(f"local engine, 1 worker:  {one:6.2f} flights/s  (overhead {overhead_one:.2f} s/flight)")
    two, overhead_two = measure(runs, 2, dask=False)
    print(f"local engine, 2 workers: {two:6.2f} flights/s  (overhead {overhead_two:.2f} s/flight)"
          f"; scaling 1 → 2: {two / one:.2f}x")
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        print("Dask, 2 workers: not installed (pip install 'quadpilot[dask]')")
        return
    on_dask, overhead_dask = measure(runs, 2, dask=True)
    print(f"local Dask cluster, 2 workers: {on_dask:6.2f} flights/s  (overhead "
          f"{overhead_dask:.2f} s/flight)")


if __name__ == "__main__":
    main()
