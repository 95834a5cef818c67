"""The detour planner's corner graph, built once per map, against the planner it replaced.

``full_graph_route`` is the planner as it was before (commit fb38fac): on every query it built
the visibility graph of the two ends and every corner of the merged grown hurdles, testing every
pair, and ran Dijkstra on it.  The planner now keeps the corners' graph per map and adds only
the ends' segments; it must give the same routes, point for point, including which way round a
symmetric hurdle it goes when both ways are exactly as long.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

import quadpilot as qp
from quadpilot.guidance import reference
from quadpilot.guidance.avoidance import (
    MAP_CACHE_SIZE,
    HurdleMap,
    hurdle_geometry,
    route_length,
)
from quadpilot.scenario import Avoidance, Hurdle, Scenario

Point = tuple[float, float]
ROOT = Path(__file__).resolve().parent.parent
SUITE = sorted((ROOT / "scenarios" / "suite").glob("*.yaml"))
BUILT_IN = [path for path in sorted((ROOT / "src" / "quadpilot" / "scenarios").glob("*.yaml"))
            if qp.load_scenario(path).hurdles]
MAPS = SUITE + BUILT_IN


def full_graph_route(hurdle_map: HurdleMap, start: Point, end: Point, hurdles: tuple[int, ...]
                     ) -> list[Point] | None:
    """The planner before the corner graph, as it was (HurdleMap.shortest_route at fb38fac)."""
    if not hurdle_map.blocked(start, end, hurdles):
        return [start, end]
    obstacles = hurdle_map.obstacles(hurdles)
    corners: list[Point] = []
    for polygon in obstacles.merged:
        for ring in (polygon.exterior, *polygon.interiors):
            corners.extend((float(x), float(y)) for x, y in list(ring.coords)[:-1])
    nodes = np.array([start, end, *corners], dtype=np.float64)
    count = len(nodes)
    first, second = np.triu_indices(count, k=1)
    segments = shapely.linestrings(np.stack([nodes[first], nodes[second]], axis=1))
    free = ~shapely.intersects(obstacles.test, segments)
    first, second = first[free], second[free]
    lengths = np.linalg.norm(nodes[first] - nodes[second], axis=1)
    graph = csr_matrix((np.concatenate([lengths, lengths]),
                        (np.concatenate([first, second]), np.concatenate([second, first]))),
                       shape=(count, count))
    distances, previous = dijkstra(graph, indices=0, return_predecessors=True)
    if not math.isfinite(distances[1]):
        return None
    path = [1]
    while path[-1] != 0:
        path.append(int(previous[path[-1]]))
    return [(float(nodes[i][0]), float(nodes[i][1])) for i in reversed(path)]


def assert_same_route(hurdle_map: HurdleMap, start: Point, end: Point,
                      hurdles: tuple[int, ...]) -> list[Point] | None:
    planned = hurdle_map.shortest_route(start, end, hurdles)
    before = full_graph_route(hurdle_map, start, end, hurdles)
    assert (planned is None) == (before is None), (start, end)
    if planned is not None and before is not None:
        assert route_length(planned) == pytest.approx(route_length(before), rel=0, abs=1e-9)
        assert planned == before, (start, end)
    return planned


def outside_points(hurdle_map: HurdleMap, hurdles: tuple[int, ...], count: int,
                   rng: np.random.Generator) -> list[Point]:
    """``count`` points around the grown hurdles and outside them."""
    low_x, low_y, high_x, high_y = shapely.unary_union(
        [hurdle_map.grown[i] for i in hurdles]).bounds
    points: list[Point] = []
    while len(points) < count:
        point = (float(rng.uniform(low_x - 4.0, high_x + 4.0)),
                 float(rng.uniform(low_y - 4.0, high_y + 4.0)))
        if hurdle_map.inside(point, hurdles) is None:
            points.append(point)
    return points


@pytest.mark.parametrize("path", MAPS, ids=[path.stem for path in MAPS])
def test_routes_are_the_full_graphs_on_every_map(path: Path) -> None:
    scenario = qp.load_scenario(path)
    hurdle_map = HurdleMap(scenario)
    points = [scenario.start, *scenario.positions]
    detours = 0
    for here, there in itertools.pairwise(points):  # the legs, as check_route plans them
        hurdles = hurdle_map.relevant(min(here[2], there[2]))
        route = assert_same_route(hurdle_map, (here[0], here[1]), (there[0], there[1]), hurdles)
        detours += route is not None and len(route) > 2
    assert detours >= 1  # every map has a leg to go round a hurdle
    everything = hurdle_map.relevant(0.0)
    rng = np.random.default_rng(sum(map(ord, path.stem)))
    ends = outside_points(hurdle_map, everything, 50, rng)
    for start, end in itertools.pairwise(ends):
        assert_same_route(hurdle_map, start, end, everything)


coordinate = st.one_of(st.integers(-8, 8).map(float), st.integers(-16, 16).map(lambda v: v / 2),
                       st.floats(-8.0, 8.0, allow_nan=False))


@st.composite
def rectangles(draw: st.DrawFn) -> list[list[Point]]:
    """One to four rectangles, often on a grid (so that corners line up, outlines touch and
    routes round either side tie), sometimes rotated."""
    layout = []
    for _ in range(draw(st.integers(1, 4))):
        x, y = draw(coordinate), draw(coordinate)
        width, height = draw(st.sampled_from([0.5, 1.0, 2.0, 3.0])), draw(
            st.sampled_from([0.5, 1.0, 2.0, 4.0]))
        turn = draw(st.sampled_from([0.0, 0.0, math.pi / 4, 0.3]))
        cos, sin = math.cos(turn), math.sin(turn)
        layout.append([(x + cos * u - sin * v, y + sin * u + cos * v)
                       for u, v in ((0.0, 0.0), (width, 0.0), (width, height), (0.0, height))])
    return layout


def _map(layout: list[list[Point]], clearance: float) -> HurdleMap:
    hurdles = [Hurdle(vertices=vertices) for vertices in layout]
    far = (100.0, 100.0, 10.0)  # the scenario's own route stays away: only the map is used
    return HurdleMap(Scenario(name="rectangles", start=(100.0, 90.0, 0.0), waypoints=[far],
                              hurdles=hurdles, avoidance=Avoidance(clearance=clearance)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rectangles(), st.sampled_from([0.25, 0.5, 1.0, 1.5]),
       st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=8))
def test_routes_are_the_full_graphs_round_random_rectangles(
        layout: list[list[Point]], clearance: float, points: list[Point]) -> None:
    hurdle_map = _map(layout, clearance)
    everything = tuple(range(len(layout)))
    for start, end in itertools.pairwise([(float(x), float(y)) for x, y in points]):
        assert_same_route(hurdle_map, start, end, everything)  # inside a hurdle too: None


@pytest.mark.parametrize("path", MAPS[:3] + BUILT_IN, ids=[p.stem for p in MAPS[:3] + BUILT_IN])
def test_ends_on_the_grown_outline_or_at_one_point(path: Path) -> None:
    scenario = qp.load_scenario(path)
    hurdle_map = HurdleMap(scenario)
    everything = hurdle_map.relevant(0.0)
    outline = np.asarray(hurdle_map.obstacles(everything).merged[0].exterior.coords)
    corners = [(float(x), float(y)) for x, y in outline[:-1]]
    middles = [(float(x), float(y)) for x, y in 0.5 * (outline[:-1] + outline[1:])]
    rng = np.random.default_rng(3)
    away = outside_points(hurdle_map, everything, 6, rng)
    on_outline = corners[:: max(1, len(corners) // 6)] + middles[:: max(1, len(middles) // 6)]
    for start in on_outline:
        for end in [*away, *on_outline[:4]]:
            assert_same_route(hurdle_map, start, end, everything)
            assert_same_route(hurdle_map, end, start, everything)
    # an end equal to the other: outside, on the outline, inside
    footprint = hurdle_map.footprints[everything[0]].representative_point()
    for point in [away[0], corners[0], middles[0], (float(footprint.x), float(footprint.y))]:
        assert_same_route(hurdle_map, point, point, everything)
    # no hurdles to keep out of: the straight line
    assert hurdle_map.shortest_route(away[0], away[1], ()) == [away[0], away[1]]


def test_a_map_without_hurdles_flies_straight() -> None:
    scenario = qp.load_scenario("paper-square")
    hurdle_map = HurdleMap(scenario)
    assert hurdle_map.relevant(0.0) == ()
    assert hurdle_map.shortest_route((0.0, 0.0), (20.0, 0.0), ()) == [(0.0, 0.0), (20.0, 0.0)]
    assert hurdle_map.reference_length() == pytest.approx(80.0)


def test_a_map_is_grown_merged_and_connected_once_for_every_run_of_it() -> None:
    scenario = qp.load_scenario(SUITE[0])
    first = HurdleMap(scenario)
    everything = first.relevant(0.0)
    first.shortest_route((0.0, 0.0), (20.0, 0.0), everything)  # builds the corner graph
    graph = first.geometry.corner_graph(everything)
    # another run of the sweep: another scenario, another name and route, the same hurdles
    run = scenario.model_copy(update={"name": "run-7", "waypoints": [(0.0, 1.0, 10.0),
                                                                     (20.0, -1.0, 12.0)]})
    second = HurdleMap(run)
    assert second.scenario is run and second.scenario.name == "run-7"
    assert second.geometry is first.geometry
    assert second.grown is first.grown and second.footprints is first.footprints
    assert second.obstacles(everything) is first.obstacles(everything)
    assert second.geometry.corner_graph(everything) is graph
    # a hurdle equal in value, though a different object, is the same map
    copied = scenario.model_copy(update={"hurdles": [Hurdle(vertices=list(h.vertices),
                                                            height=h.height, name="other")
                                                     for h in scenario.hurdles]})
    assert HurdleMap(copied).geometry is first.geometry
    # another clearance, vertex or height is another map
    wider = scenario.model_copy(update={"avoidance": scenario.avoidance.model_copy(
        update={"clearance": 1.5})})
    moved = scenario.model_copy(update={"hurdles": [Hurdle(vertices=[
        (x + (0.25 if k == 0 else 0.0), y) for k, (x, y) in enumerate(scenario.hurdles[0].vertices)
    ])]})
    lower = scenario.model_copy(update={"hurdles": [Hurdle(vertices=list(
        scenario.hurdles[0].vertices), height=20.0)]})
    others = [HurdleMap(variant).geometry for variant in (wider, moved, lower)]
    assert all(other is not first.geometry for other in others)
    assert len({id(other) for other in others}) == 3
    assert others[0].clearance == 1.5 and HurdleMap(wider).clearance == 1.5
    assert HurdleMap(wider).grown[0].area > first.grown[0].area
    assert hurdle_geometry.cache_info().maxsize == MAP_CACHE_SIZE


def test_the_cache_is_bounded_and_a_forgotten_map_is_rebuilt_the_same() -> None:
    scenario = qp.load_scenario(SUITE[0])
    original = HurdleMap(scenario)
    before = original.shortest_route((0.0, 0.0), (20.0, 0.0), (0,))
    for k in range(MAP_CACHE_SIZE + 1):  # as many other maps: the first is forgotten
        HurdleMap(scenario.model_copy(update={"avoidance": scenario.avoidance.model_copy(
            update={"clearance": 0.5 + 0.01 * k})}))
    assert hurdle_geometry.cache_info().currsize <= MAP_CACHE_SIZE
    again = HurdleMap(scenario)
    assert again.geometry is not original.geometry
    assert again.shortest_route((0.0, 0.0), (20.0, 0.0), (0,)) == before
    assert original.shortest_route((0.0, 0.0), (20.0, 0.0), (0,)) == before  # still usable


def test_the_reference_length_is_kept_per_map_and_waypoints() -> None:
    scenario = qp.load_scenario(SUITE[0])
    reference._reference_length.cache_clear()
    exact = reference.reference_length(scenario)
    assert exact is not None
    hits = reference._reference_length.cache_info().hits
    run = scenario.model_copy(update={"name": "another-run", "start": (0.0, -1.0, 0.0)})
    assert HurdleMap(run).reference_length() == exact  # the start is not part of it
    assert reference._reference_length.cache_info().hits == hits + 1
    # computed afresh, it is the same number
    shapes = reference.hurdle_shapes(scenario)
    waypoints = tuple(tuple(map(float, point)) for point in scenario.positions)
    assert reference._reference_length.__wrapped__(
        shapes, scenario.avoidance.clearance, waypoints) == exact
    # other waypoints, clearance or hurdles: computed for them
    farther = scenario.model_copy(update={"waypoints": [*scenario.waypoints, (30.0, 0.0, 10.0)]})
    assert reference.reference_length(farther) == pytest.approx(
        exact + math.dist(scenario.positions[-1][:2], (30.0, 0.0)))  # a clear last leg
    wider = scenario.model_copy(update={"avoidance": scenario.avoidance.model_copy(
        update={"clearance": 2.0})})
    assert reference.reference_length(wider) > exact  # type: ignore[operator]
    assert reference._reference_length.cache_info().hits == hits + 1
