"""Detour planning time per query on the hurdle suite, against the full-graph planner it replaced.

    python benchmarks/bench_planning.py [--pairs 12] [--repeats 3]

For every case of the hurdle suite (scenarios/suite/) and every built-in scenario with hurdles,
the queries are the legs the route check plans (start → waypoint 0 → waypoint 1 ...) that have
to go round a hurdle, and ``--pairs`` seeded random pairs of points outside the grown hurdles
whose straight line is blocked.  The first query on a map builds its corner graph (the map's
caches are emptied first); the later ones reuse it.  The old planner (tests/test_planning.py
``full_graph_route``: the whole visibility graph built and tested on every query) plans the same
queries in the same run, and every route is checked to be the old one.  Each time is the best of
``--repeats`` runs of the query (µs), to keep the machine's other load out of it.  Also: what a
HurdleMap costs to build for a map already seen (another run of a sweep) and for a new one, and
the memoised reference length.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import shapely

import quadpilot as qp
from quadpilot.guidance import reference
from quadpilot.guidance.avoidance import CornerGraph, HurdleMap, hurdle_geometry
from quadpilot.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from test_planning import full_graph_route  # noqa: E402  (the old planner, kept with its tests)

Point = tuple[float, float]
Query = tuple[Point, Point, tuple[int, ...]]


def best_of(repeats: int, call: Callable[[], object]) -> tuple[float, object]:
    """The least wall time of ``repeats`` calls, µs, and the last call's result."""
    times = []
    result: object = None
    for _ in range(repeats):
        started = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - started)
    return min(times) * 1e6, result


def queries(scenario: Scenario, hurdle_map: HurdleMap, pairs: int) -> list[Query]:
    """The detours of the scenario's legs, then ``pairs`` random blocked pairs (seeded)."""
    found: list[Query] = []
    for here, there in itertools.pairwise([scenario.start, *scenario.positions]):
        hurdles = hurdle_map.relevant(min(here[2], there[2]))
        start, end = (here[0], here[1]), (there[0], there[1])
        if hurdle_map.blocked(start, end, hurdles):
            found.append((start, end, hurdles))
    everything = hurdle_map.relevant(0.0)
    low_x, low_y, high_x, high_y = shapely.unary_union(
        [hurdle_map.grown[i] for i in everything]).bounds
    rng = np.random.default_rng(sum(map(ord, scenario.name)))
    wanted = len(found) + pairs
    while len(found) < wanted:
        start, end = ((float(rng.uniform(low_x - 4.0, high_x + 4.0)),
                       float(rng.uniform(low_y - 4.0, high_y + 4.0))) for _ in range(2))
        if (hurdle_map.inside(start, everything) is None
                and hurdle_map.inside(end, everything) is None
                and hurdle_map.blocked(start, end, everything)):
            found.append((start, end, everything))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=12, help="random queries per map")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each query, best kept")
    args = parser.parse_args()
    paths = [*sorted((ROOT / "scenarios" / "suite").glob("*.yaml")),
             *(path for path in sorted((ROOT / "src" / "quadpilot" / "scenarios").glob("*.yaml"))
               if qp.load_scenario(path).hurdles)]
    full_graph_calls = [0]
    full_graph = CornerGraph._full_route

    def counted(self: CornerGraph, ends: np.ndarray, from_start: np.ndarray,
                from_end: np.ndarray) -> list[Point] | None:
        full_graph_calls[0] += 1
        return full_graph(self, ends, from_start, from_end)

    CornerGraph._full_route = counted  # type: ignore[method-assign]
    print("Detour planning per query, µs (best of "
          f"{args.repeats}); first = the map's first query, which builds its corner graph")
    print()
    print("| case | corners | queries | first | later median | later worst | old median "
          "| old worst | old / new (median) | on the full graph (ties) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    later_all: list[float] = []
    old_all: list[float] = []
    firsts: list[float] = []
    mismatches = 0
    started = time.perf_counter()
    for path in paths:
        scenario = qp.load_scenario(path)
        hurdle_geometry.cache_clear()
        hurdle_map = HurdleMap(scenario)
        cases = queries(scenario, hurdle_map, args.pairs)
        hurdle_geometry.cache_clear()  # the first query on a fresh map
        hurdle_map = HurdleMap(scenario)
        first = best_of(1, functools.partial(hurdle_map.shortest_route, *cases[0]))[0]
        full_graph_calls[0] = 0
        new_times, old_times = [], []
        for start, end, hurdles in cases:
            new_time, new_route = best_of(args.repeats, functools.partial(
                hurdle_map.shortest_route, start, end, hurdles))
            old_time, old_route = best_of(args.repeats, functools.partial(
                full_graph_route, hurdle_map, start, end, hurdles))
            new_times.append(new_time)
            old_times.append(old_time)
            mismatches += new_route != old_route
        ties = full_graph_calls[0] // args.repeats
        later, old = new_times, old_times
        corners = len(hurdle_map.geometry.corner_graph(hurdle_map.relevant(0.0)).corners)
        print(f"| {scenario.name} | {corners} | {len(cases)} | {first:.0f} | "
              f"{statistics.median(later):.0f} | {max(later):.0f} | "
              f"{statistics.median(old):.0f} | {max(old):.0f} | "
              f"{statistics.median(old) / statistics.median(later):.1f} | {ties} |")
        later_all.extend(later)
        old_all.extend(old)
        firsts.append(first)
    print()
    print(f"all maps, later queries: median {statistics.median(later_all):.0f} µs, worst "
          f"{max(later_all):.0f} µs over {len(later_all)}; the old planner: median "
          f"{statistics.median(old_all):.0f} µs, worst {max(old_all):.0f} µs "
          f"(old / new, medians: {statistics.median(old_all) / statistics.median(later_all):.0f}"
          f"×); first query (graph build): median {statistics.median(firsts):.0f} µs, worst "
          f"{max(firsts):.0f} µs")
    print(f"routes different from the old planner's: {mismatches}")

    # a sweep builds a HurdleMap per run: a map already seen costs a look-up
    scenario = qp.load_scenario(ROOT / "scenarios" / "suite" / "07-pillar-field.yaml")
    runs = [scenario.model_copy(update={"name": f"run-{k}"}) for k in range(200)]
    hurdle_geometry.cache_clear()
    fresh = best_of(1, lambda: HurdleMap(runs[0]))[0]
    seen = statistics.median(best_of(1, functools.partial(HurdleMap, run))[0]
                             for run in runs[1:])
    print(f"HurdleMap({scenario.name}, 9 hurdles): {fresh:.0f} µs for a new map, "
          f"{seen:.1f} µs for one already seen (median of {len(runs) - 1} runs)")
    reference._reference_length.cache_clear()
    cold = best_of(1, lambda: reference.reference_length(runs[0]))[0]
    warm = statistics.median(best_of(1, functools.partial(reference.reference_length, run))[0]
                             for run in runs[1:])
    print(f"reference_length({scenario.name}): {cold / 1e3:.1f} ms computed, {warm:.1f} µs "
          f"memoised")
    print(f"(benchmark wall time {time.perf_counter() - started:.1f} s)")


if __name__ == "__main__":
    main()
