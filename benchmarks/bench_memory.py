"""How much memory a long flight needs with a bounded log.

    python benchmarks/bench_memory.py             # one hour of hover, logged at 10 Hz
    python benchmarks/bench_memory.py --minutes 10

Flies a hover at 10 m for the given time (default: one hour) with the paper's controller at
dt = 1 ms, keeping one log row every 100 steps (10 Hz) while flying, and prints the log's rows,
the peak of the memory Python allocated while flying (tracemalloc) and the peak resident size
of the whole process (ru_maxrss: the interpreter, numpy, numba and the compiled code included).
A number, never pass/fail; the bar is 400 MB for the hour.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc

import numpy as np

import quadpilot as qp

DT = 0.001
LOG_EVERY = 100  # 10 Hz at 1 ms
BLOCK = 60.0  # s flown per call, as a guidance loop or an experiment would


def peak_rss_mb() -> float:
    """The process's peak resident size so far, MB."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1e6 if sys.platform == "darwin" else peak / 1e3  # bytes on macOS, else KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="hover time (default 60)")
    args = parser.parse_args()
    seconds = args.minutes * 60.0
    vehicle = qp.Vehicle.preset("luukkonen2011")
    state0 = np.zeros(12)
    state0[2] = -10.0
    qp.fly_to(vehicle, state0, [0.0, 0.0, 10.0, 0.0], 0.01)  # compiled and warm
    before = peak_rss_mb()

    tracemalloc.start()
    started = time.perf_counter()
    simulation = qp.Simulation(vehicle, state0, dt=DT, log_every=LOG_EVERY)
    flown = 0.0
    while flown < seconds:
        block = min(BLOCK, seconds - flown)
        simulation.run([0.0, 0.0, 10.0, 0.0], block)
        flown += block
    flight = simulation.flight()
    wall = time.perf_counter() - started
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    steps = round(seconds / DT)
    print(f"hover of {seconds:g} s at dt = {DT * 1e3:g} ms, logged every {LOG_EVERY} steps: "
          f"{len(flight):,} rows for {steps:,} steps, {wall:.1f} s wall")
    print(f"peak allocated while flying (tracemalloc): {traced / 1e6:8.1f} MB")
    print(f"peak resident size of the process (ru_maxrss): {peak_rss_mb():8.1f} MB "
          f"({before:.1f} MB before the flight)")
    every_step = steps * (1 + 16 + 6 + 4 + 4 + 1) * 8 / 1e6
    print(f"the same flight logged at every step would hold {every_step:,.0f} MB of log")
    print(f"aggregates over every step: {flight.aggregates}")


if __name__ == "__main__":
    main()
