"""Hurdle avoidance: the paper's method as written, and the geometric avoider's guarantees."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import quadpilot as qp
from quadpilot.core import trajectory as T
from quadpilot.guidance import reference
from quadpilot.guidance.avoidance import (
    QUADRANT_SEGMENTS,
    HurdleMap,
    paper_detect,
    paper_lookahead,
    paper_new_waypoint,
    route_length,
)
from quadpilot.guidance.waypoints import (
    Detection,
    GeometricAvoider,
    GiveUp,
    WaypointFollower,
)
from quadpilot.plots import mission_figures
from quadpilot.scenario import Avoidance, Hurdle, Scenario, WaypointEntry, parse_scenario

SUITE = sorted((Path(__file__).resolve().parent.parent / "scenarios" / "suite").glob("*.yaml"))


def with_method(scenario: Scenario, method: str) -> Scenario:
    return scenario.model_copy(
        update={"avoidance": scenario.avoidance.model_copy(update={"method": method})})


def test_the_suite_has_the_cases_the_issue_names() -> None:
    assert [path.stem for path in SUITE] == [
        "01-block-across-leg", "02-rotated-block-diagonal", "03-leg-due-east",
        "04-two-in-series", "05-l-shape", "06-u-shape", "07-pillar-field", "08-wall-with-gap",
        "09-hurdle-after-turn", "10-square-with-hurdles", "11-touching-hurdles"]
    counts = [len(qp.load_scenario(path).hurdles) for path in SUITE]
    assert counts == [1, 1, 1, 2, 1, 1, 9, 2, 1, 3, 3]


@pytest.mark.parametrize("path", SUITE, ids=[path.stem for path in SUITE])
def test_geometric_avoider_flies_every_suite_case_safely_and_short(path: Path) -> None:
    scenario = qp.load_scenario(path)
    assert scenario.avoidance.method == "geometric"
    summary = qp.fly(scenario).summary()
    assert summary["status"] == "completed" and summary["reached_all_waypoints"]
    assert not summary["collided"]
    assert summary["min_clearance_m"] >= 0.8 * scenario.avoidance.clearance
    assert summary["path_ratio"] <= 1.05
    assert summary["detections"] >= 1 and summary["inserted_waypoints"] >= 1


def test_paper_method_clips_the_corner_of_the_paper_hurdle() -> None:
    """Its detour cuts the wall's corner (9.5, -3) closer than the body radius (the track
    alone would pass 0.25 m from it): the body touches the corner and the flight crashes."""
    flight = qp.fly(with_method(qp.load_scenario("paper-hurdle"), "paper"))
    summary = flight.summary()
    assert summary["status"] == "crashed" and summary["collided"]
    assert flight.contact is not None and flight.contact.hurdle == "wall"
    x, y, _ = flight.contact.position
    radius = flight.flight.vehicle.contact_radius
    assert x < 9.5 and y < -3.0  # off the corner, beyond both faces
    assert math.hypot(9.5 - x, -3.0 - y) < radius
    assert 0.0 < summary["min_clearance_m"] < radius
    assert summary["detections"] >= 1
    first = flight.detections[0]
    assert first.hurdles == (0,) and first.lookahead is not None


def test_paper_method_fails_where_the_paper_says_nothing() -> None:
    # the 4 m block: the straight line to the far vertex cuts the near corner
    flight = qp.fly(with_method(qp.load_scenario(SUITE[0]), "paper"))
    assert flight.summary()["collided"]


def test_paper_lookahead_follows_eqs_16_and_17() -> None:
    # moving along y = 2x + 1 toward +x: d/√(m²+1) ahead in x
    point = paper_lookahead((1.0, 3.0), (0.0, 1.0), 5.0)
    assert point is not None
    assert point[0] == pytest.approx(1.0 + 5.0 / math.sqrt(5.0))
    assert point[1] == pytest.approx(2.0 * point[0] + 1.0)
    assert math.dist(point, (1.0, 3.0)) == pytest.approx(5.0)
    backwards = paper_lookahead((0.0, 1.0), (1.0, 3.0), 5.0)  # the sign follows the motion
    assert backwards is not None and backwards[0] < 0.0
    # a path parallel to the y axis: eq. 16 is undefined, the point is taken along the motion
    assert paper_lookahead((2.0, 5.0), (2.0, 4.0), 5.0) == (2.0, 10.0)
    assert paper_lookahead((2.0, 5.0), (2.0, 5.0), 5.0) is None


def test_paper_detection_uses_infinite_edge_lines() -> None:
    scenario = parse_scenario(
        "waypoints: [[0, 0, 10], [50, 0, 10]]\n"
        "hurdles: [{vertices: [[10, 10], [12, 10], [12, 12], [10, 12]]}]\n", "x")
    # |yn − m·xn − c| < 3 for the edge y = 10, however far along the line
    detection = paper_detect((100.0, 8.0), scenario, set())
    assert detection is not None and detection.hurdle == 0
    assert paper_detect((100.0, 6.0), scenario, set()) is None
    # the edges x = 10 and x = 12 are parallel to the y axis: |xn − c| < 3
    assert paper_detect((7.5, -50.0), scenario, set()) is not None
    assert paper_detect((6.5, -50.0), scenario, set()) is None
    assert paper_detect((100.0, 8.0), scenario, {0}) is None  # a held hurdle is not tested


def test_paper_new_waypoint_is_the_vertex_nearest_the_goal_pushed_out() -> None:
    scenario = qp.load_scenario(SUITE[0])  # block [8, 12] × [−2, 2], clearance 1
    x, y = paper_new_waypoint(scenario, 0, (20.0, 1.0))
    assert (x, y) == pytest.approx((12.0 + 1 / math.sqrt(2), 2.0 + 1 / math.sqrt(2)))


def _tangent_and_arc(start: float, end: float, near: float, side: float, radius: float) -> float:
    """Exact shortest length from (start, 0) to (end, 0) around the square [near, near + side] ×
    [−side/2, side/2] grown by ``radius`` (rounded corners), the goal mirroring the start."""
    half = side / 2
    centre = np.array([near, half])  # the corner the route turns round first
    to_start = np.array([start, 0.0]) - centre
    distance = float(np.linalg.norm(to_start))
    tangent = math.sqrt(distance**2 - radius**2)
    start_angle = math.atan2(to_start[1], to_start[0]) % (2 * math.pi)
    touch = (start_angle - math.acos(radius / distance)) % (2 * math.pi)  # the upper tangent
    arc = touch - math.pi / 2
    assert 0 < arc < math.pi / 2 and math.isclose(end - (near + side), near - start)
    return 2 * (tangent + radius * arc) + side


def _square(side: float, radius: float) -> Scenario:
    near = 10.0 - side / 2
    text = (f"waypoints: [[0, 0, 10], [20, 0, 10]]\navoidance: {{clearance: {radius}}}\n"
            f"hurdles: [{{vertices: [[{near}, {-side / 2}], [{near + side}, {-side / 2}], "
            f"[{near + side}, {side / 2}], [{near}, {side / 2}]]}}]\n")
    return parse_scenario(text, "square")


@pytest.mark.parametrize(("side", "radius"), [(4.0, 1.0), (2.0, 0.5), (6.0, 2.0)])
def test_reference_length_is_the_exact_tangent_and_arc_detour(side: float, radius: float) -> None:
    scenario = _square(side, radius)
    exact = _tangent_and_arc(0.0, 20.0, 10.0 - side / 2, side, radius)
    assert reference.reference_length(scenario) == pytest.approx(exact, rel=1e-12)
    assert HurdleMap(scenario).reference_length() == pytest.approx(exact, rel=1e-12)
    # the planner flies round the circumscribed polygon: a little longer, never shorter
    planned = HurdleMap(scenario).shortest_route((0.0, 0.0), (20.0, 0.0), (0,))
    assert planned is not None
    assert exact < route_length(planned) < exact / math.cos(math.pi / (4 * QUADRANT_SEGMENTS))


def _tangent(point: tuple[float, float], centre: tuple[float, float], radius: float,
             side: float) -> tuple[float, float]:
    """The tangent from ``point`` to the circle: its length and the angle of its touch point
    (``side`` −1 or +1 picks one of the two)."""
    distance = math.dist(point, centre)
    facing = math.atan2(point[1] - centre[1], point[0] - centre[0])
    return math.sqrt(distance**2 - radius**2), facing + side * math.acos(radius / distance)


def test_a_detour_round_one_corner_is_two_tangents_and_an_arc() -> None:
    apex, radius = (10.0, 1.0), 2.0
    start, goal = (0.0, 0.0), (20.0, 3.0)
    from_start, touch_start = _tangent(start, apex, radius, -1.0)  # over the top
    to_goal, touch_goal = _tangent(goal, apex, radius, +1.0)
    turn = (touch_start - touch_goal) % (2 * math.pi)  # clockwise round the apex
    exact = from_start + to_goal + radius * turn
    route = reference.shortest_route(start, goal, [[apex, (7.0, -8.0), (13.0, -8.0)]], radius)
    assert route is not None and route.length == pytest.approx(exact, rel=1e-12)
    assert [piece.centre for piece in route.pieces] == [None, apex, None]
    assert route.pieces[1].sweep == pytest.approx(-turn, rel=1e-12)
    assert route.pieces[0].length == pytest.approx(from_start, rel=1e-12)


def test_a_route_may_start_and_end_on_a_corners_circle() -> None:
    # from a point at exactly the clearance from the apex, round it, to another such point
    apex, radius = (10.0, 1.0), 2.0
    start = (apex[0] + radius * math.cos(2.0), apex[1] + radius * math.sin(2.0))
    goal = (apex[0] + radius * math.cos(1.0), apex[1] + radius * math.sin(1.0))
    route = reference.shortest_route(start, goal, [[apex, (7.0, -8.0), (13.0, -8.0)]], radius)
    assert route is not None and route.length == pytest.approx(radius * 1.0, rel=1e-9)


def test_overlapping_hurdles_are_passed_as_their_union() -> None:
    # three blocks that touch and overlap (suite case 11); the route hugs the lower two corners
    blocks = [[(8.0, -3.0), (11.0, -3.0), (11.0, 0.0), (8.0, 0.0)],
              [(8.0, 0.0), (11.0, 0.0), (11.0, 3.0), (8.0, 3.0)],
              [(10.0, -1.0), (14.0, -1.0), (14.0, 5.0), (10.0, 5.0)]]
    union = shapely.unary_union([shapely.Polygon(block) for block in blocks])
    outline = [(float(x), float(y)) for x, y in list(union.exterior.coords)[:-1]]
    start, goal, radius = (0.0, 0.0), (25.0, 0.0), 1.0
    merged = reference.shortest_route(start, goal, blocks, radius)
    single = reference.shortest_route(start, goal, [outline], radius)
    first, last = (8.0, -3.0), (11.0, -3.0)  # counter-clockwise round both, then to the goal
    from_start, _ = _tangent(start, first, radius, 0.0)
    to_goal, _ = _tangent(goal, last, radius, 0.0)
    heading_in = math.atan2(first[1], first[0]) - math.asin(radius / math.dist(start, first))
    heading_out = (math.atan2(goal[1] - last[1], goal[0] - last[0])
                   + math.asin(radius / math.dist(goal, last)))
    exact = from_start + 3.0 + to_goal + radius * (heading_out - heading_in)
    assert merged is not None and single is not None
    assert merged.length == pytest.approx(exact, rel=1e-12)
    assert single.length == pytest.approx(exact, rel=1e-12)


def test_a_worse_route_scores_above_one(monkeypatch: pytest.MonkeyPatch) -> None:
    # a planner that keeps three times the clearance flies a safe but longer route: path_ratio must
    # show it (a reference from the planner's own graph would say 1.000)
    scenario = qp.load_scenario(SUITE[0])
    wide = scenario.model_copy(update={"avoidance": scenario.avoidance.model_copy(
        update={"clearance": 3.0 * scenario.avoidance.clearance})})
    planner = HurdleMap.shortest_route
    wide_map = HurdleMap(wide)

    def longer(self: HurdleMap, start: tuple[float, float], end: tuple[float, float],
               hurdles: tuple[int, ...]) -> list[tuple[float, float]] | None:
        return planner(wide_map, start, end, hurdles)

    exact = reference.reference_length(scenario)
    assert exact is not None
    worse = wide_map.shortest_route((0.0, 0.0), (20.0, 0.0), (0,))
    assert worse is not None and route_length(worse) / exact > 1.05
    monkeypatch.setattr(HurdleMap, "shortest_route", longer)
    summary = qp.fly(scenario).summary()
    assert summary["reached_all_waypoints"] and not summary["collided"]
    assert summary["reference_length_m"] == pytest.approx(exact)
    assert summary["path_ratio"] > 1.05


@pytest.mark.parametrize("path", SUITE, ids=[path.stem for path in SUITE])
def test_the_grown_hurdles_contain_the_true_circular_buffer(path: Path) -> None:
    scenario = qp.load_scenario(path)
    hurdle_map = HurdleMap(scenario)
    clearance = scenario.avoidance.clearance
    for footprint, grown in zip(hurdle_map.footprints, hurdle_map.grown, strict=True):
        true_buffer = footprint.buffer(clearance * (1 - 1e-9), quad_segs=256)
        assert grown.contains(true_buffer)
        # exactly: no point of the grown outline is nearer the footprint than the clearance
        assert shapely.distance(grown.exterior, footprint) >= clearance * (1 - 1e-12)
        # the test has teeth: shapely's own (inscribed) buffer would fail it
        assert not footprint.buffer(clearance, quad_segs=QUADRANT_SEGMENTS).contains(true_buffer)


@pytest.mark.parametrize("clearance", [0.3, 1.0, 2.5])
def test_a_corner_whose_arc_shapely_draws_too_coarse_is_still_contained(clearance: float) -> None:
    # shapely's buffer rounds the number of pieces of a corner's arc to the nearest, so at the
    # acute corner here each piece turns more than a quarter turn / 8: even pushed out by
    # 1 / cos(π/32), its chords cut 0.03 % into the true buffer
    footprint = shapely.Polygon([(9.0, 0.0), (7.5, 0.866), (7.562, -0.758)])
    grown = HurdleMap(_one_hurdle(footprint, clearance)).grown[0]
    assert grown.contains(footprint.buffer(clearance * (1 - 1e-9), quad_segs=256))
    assert shapely.distance(grown.exterior, footprint) >= clearance * (1 - 1e-12)
    # and it stays within the circumscribed radius
    outer = clearance / math.cos(math.pi / (4 * QUADRANT_SEGMENTS))
    assert footprint.buffer(outer * (1 + 1e-9), quad_segs=256).contains(grown)


def _one_hurdle(footprint: shapely.Polygon, clearance: float) -> Scenario:
    vertices = [(float(x), float(y)) for x, y in list(footprint.exterior.coords)[:-1]]
    return Scenario(name="one", waypoints=[(0.0, 0.0, 10.0), (30.0, 0.0, 10.0)],
                    hurdles=[Hurdle(vertices=vertices)],
                    avoidance=Avoidance(clearance=clearance))


def test_a_clear_route_has_the_straight_reference() -> None:
    scenario = qp.load_scenario("paper-square")
    assert HurdleMap(scenario).reference_length() == pytest.approx(80.0)


def test_the_reference_ignores_hurdles_the_leg_flies_over() -> None:
    text = ("waypoints: [[0, 0, 10], [20, 0, 10]]\n"
            "hurdles: [{vertices: [[8, -2], [12, -2], [12, 2], [8, 2]], height: %s}]\n")
    low = parse_scenario(text % "8.5", "low")  # top 8.5 + clearance 1 < 10: flown over
    assert reference.reference_length(low) == pytest.approx(20.0)
    high = parse_scenario(text % "9.5", "high")
    assert reference.reference_length(high) == pytest.approx(_tangent_and_arc(0, 20, 8, 4, 1))


def test_waypoint_within_the_clearance_is_refused_before_take_off() -> None:
    scenario = parse_scenario(
        "waypoints: [[0, 0, 10], [11.5, 0, 10]]\n"
        "hurdles: [{name: block, vertices: [[8, -2], [11, -2], [11, 2], [8, 2]]}]\n", "near")
    with pytest.raises(qp.InputError, match=r"waypoint 1 \[11.5, 0.0, 10.0\] is within the "
                                            r"clearance \(1 m\) of hurdle 'block'"):
        qp.fly(scenario)


def test_an_enclosed_waypoint_is_refused_naming_the_hurdles() -> None:
    ring = ("hurdles:\n"
            "  - {name: north, vertices: [[14, 6], [16, 6], [16, 14], [14, 14]]}\n"
            "  - {name: south, vertices: [[4, 6], [6, 6], [6, 14], [4, 14]]}\n"
            "  - {name: east, vertices: [[4, 14], [16, 14], [16, 16], [4, 16]]}\n"
            "  - {name: west, vertices: [[4, 4], [16, 4], [16, 6], [4, 6]]}\n")
    scenario = parse_scenario("waypoints: [[0, 0, 10], [10, 10, 10]]\n" + ring, "ring")
    with pytest.raises(qp.InputError) as error:
        qp.fly(scenario)
    message = str(error.value)
    assert "no route keeping the clearance reaches waypoint 1" in message
    for name in ("north", "south", "east", "west"):
        assert repr(name) in message


def test_a_route_lost_in_flight_ends_hovering_with_the_reason() -> None:
    scenario = parse_scenario("waypoints: [[0, 0, 5], [6, 0, 5], [6, 6, 5]]\n", "lost")

    class Blocked:
        watches_until_reached: ClassVar[bool] = False

        def plan(self, start: tuple[float, float, float], target: tuple[float, float, float],
                 now: float) -> list[tuple[float, float, float]] | None:
            return None if target == (6.0, 6.0, 5.0) else [target]

        def monitor(self, *args: object) -> None:
            return None

        def reached(self, waypoint: int) -> None:
            return None

    # drag-free, so that the vehicle is hovering at waypoint 1 when it is reached
    simulation = qp.Simulation(qp.Vehicle.preset("luukkonen2011", aerodynamics=None),
                               np.zeros(12))
    follower = WaypointFollower(simulation, [scenario.start, *scenario.positions],
                                scenario.guidance, tick=20, avoider=Blocked())
    while True:
        state = simulation.state
        decision = follower.decide(simulation.time, (state[0], state[1], -state[2]))
        if decision is None:
            break
        simulation.run_leg(decision.leg, decision.since_start, decision.steps)
    assert follower.failure is not None and "no way to waypoint 2" in follower.failure
    assert len(follower.reached) == 2
    final = simulation.state
    assert math.dist((final[0], final[1], -final[2]), (6.0, 0.0, 5.0)) < 0.05  # hovering there


def test_fly_reports_detections_and_draws_figure_10(tmp_path: Path) -> None:
    flight = qp.fly("paper-hurdle")
    summary = flight.summary()
    assert summary["detections"] == 1 and summary["inserted_waypoints"] > 0
    assert summary["reference_length_m"] > 80.0 and summary["path_ratio"] <= 1.05
    names = sorted(path.name for path in mission_figures(flight, tmp_path))
    assert names == ["avoidance.png", "time.png", "track.png", "track3d.png"]


Layout = list[list[tuple[float, float]]]
Waypoints = list[tuple[float, float, float]]


@st.composite
def layouts(draw: st.DrawFn, most: int = 5) -> Layout:
    """Up to ``most`` random hurdles in [6, 24] × [−6, 6]: convex or concave (star-shaped with
    3 to 8 corners), free to touch or overlap one another."""
    polygons: Layout = []
    for _ in range(draw(st.integers(1, most))):
        cx = draw(st.floats(8.0, 22.0))
        cy = draw(st.floats(-4.0, 4.0))
        size = draw(st.floats(0.6, 2.5))
        count = draw(st.integers(3, 8))
        turn = draw(st.floats(0.0, 2 * math.pi))
        radii = draw(st.lists(st.floats(0.35, 1.0), min_size=count, max_size=count))
        points = [(round(cx + size * r * math.cos(turn + 2 * math.pi * k / count), 3),
                   round(cy + size * r * math.sin(turn + 2 * math.pi * k / count), 3))
                  for k, r in enumerate(radii)]
        if draw(st.booleans()):  # convex
            hull = shapely.MultiPoint(points).convex_hull
            points = [(float(x), float(y)) for x, y in list(hull.exterior.coords)[:-1]]
        polygon = shapely.Polygon(points)
        if polygon.is_valid and polygon.area > 0.05:
            polygons.append(points)
    assume(polygons)
    return polygons


@st.composite
def crossings(draw: st.DrawFn) -> Waypoints:
    """Two to four waypoints, each leg crossing the hurdle field from one side to the other."""
    count = draw(st.integers(2, 4))
    return [(0.0 if k % 2 == 0 else 30.0, draw(st.floats(-8.0, 8.0)), 10.0)
            for k in range(count)]


def _scenario(layout: Layout, waypoints: Waypoints) -> Scenario:
    hurdles = [Hurdle(name=f"h{i}", vertices=vertices) for i, vertices in enumerate(layout)]
    # the paper's drag-free model: these check the avoider's geometry, and drag makes the vehicle
    # lag its set-point and cut a corner inside the acceptance radius (1 % of the path)
    return Scenario(name="random", waypoints=list[WaypointEntry](waypoints), hurdles=hurdles,
                    vehicle={"preset": "luukkonen2011", "aerodynamics": None})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts(), crossings())
def test_planned_routes_keep_the_clearance_and_match_the_exact_reference(
        layout: Layout, waypoints: Waypoints) -> None:
    # the planner's route, checked geometrically for many layouts: it keeps the clearance from
    # every footprint, and lies between the exact shortest routes round the true buffers of the
    # clearance and of the circumscribed radius (its grown polygons lie between those two)
    scenario = _scenario(layout, waypoints)
    hurdle_map = HurdleMap(scenario)
    clearance = scenario.avoidance.clearance
    outer = clearance / math.cos(math.pi / (4 * QUADRANT_SEGMENTS))
    everything = tuple(range(len(layout)))
    for here, there in itertools.pairwise(waypoints):
        start, end = (here[0], here[1]), (there[0], there[1])
        planned = hurdle_map.shortest_route(start, end, everything)
        inner_route = reference.shortest_route(start, end, layout, clearance)
        outer_route = reference.shortest_route(start, end, layout, outer)
        if planned is None:
            assert outer_route is None
            continue
        line = shapely.LineString(planned)
        for footprint in hurdle_map.footprints:
            assert shapely.distance(line, footprint) >= clearance * (1 - 1e-9)
        assert inner_route is not None
        assert inner_route.length <= route_length(planned) * (1 + 1e-12)
        if outer_route is not None:
            assert route_length(planned) <= outer_route.length + 1e-5


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts(most=3), crossings())
def test_random_hurdles_are_never_entered_in_flight(layout: Layout, waypoints: Waypoints
                                                    ) -> None:
    scenario = _scenario(layout, waypoints[:3])
    try:
        summary = qp.fly(scenario).summary()
    except qp.InputError:
        # refused before take-off: then there must really be no safe route
        assert reference.reference_length(scenario) is None or any(
            HurdleMap(scenario).shortest_route(a[:2], b[:2], tuple(range(len(layout)))) is None
            for a, b in itertools.pairwise(scenario.positions))
        return
    assert summary["reached_all_waypoints"]
    assert not summary["collided"]
    assert summary["min_clearance_m"] >= 0.8
    assert 0.999 <= summary["path_ratio"] <= 1.05  # the track may shave a corner a little


def test_route_length() -> None:
    assert route_length([(0, 0), (3, 4), (3, 10)]) == pytest.approx(11.0)


def test_no_way_to_the_first_waypoint_hovers_at_the_start() -> None:
    class Nowhere:
        watches_until_reached: ClassVar[bool] = False

        def plan(self, *args: object) -> None:
            return None

        def monitor(self, *args: object) -> None:
            return None

        def reached(self, waypoint: int) -> None:
            return None

    start = (0.0, 0.0, 5.0)
    state0 = np.array([0, 0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    simulation = qp.Simulation(qp.Vehicle.preset("luukkonen2011"), state0)
    guidance = qp.load_scenario("paper-square").guidance
    follower = WaypointFollower(simulation, [start, (5.0, 0.0, 5.0)], guidance, tick=20,
                                avoider=Nowhere())
    steps = 0
    while (decision := follower.decide(simulation.time, start)) is not None:
        simulation.run_leg(decision.leg, decision.since_start, decision.steps)
        steps += decision.steps
    assert follower.failure is not None and follower.reached == []
    assert steps == round(guidance.final_hover / simulation.dt)
    assert np.abs(simulation.state[:3] - state0[:3]).max() < 1e-9


class Pushed(qp.Simulation):
    """A simulation whose controller has a deliberate offset: the set-point it flies is
    ``push(t, position)`` (metres north, east) off the one guidance asked for, so the vehicle is
    pushed off the route while guidance believes it on it."""

    def __init__(self, *args: Any,
                 push: Callable[[float, np.ndarray], tuple[float, float]], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.push = push

    def run_leg(self, leg: np.ndarray, since_start: float, steps: int) -> None:
        north, east = self.push(self.time, self.state[:2])
        if north or east:
            leg = leg.copy()
            leg[T.LEG_START] += north
            leg[T.LEG_START + 1] += east
        super().run_leg(leg, since_start, steps)


def east(distance: float, since: float, until: float
         ) -> Callable[[float, np.ndarray], tuple[float, float]]:
    return lambda t, _: (0.0, distance if since <= t < until else 0.0)


@dataclass
class PushedFlight:
    follower: WaypointFollower
    avoider: GeometricAvoider
    positions: dict[float, tuple[float, float, float]]  # at every guidance decision
    min_clearance: float
    time: float


def fly_pushed(scenario: Scenario, push: Callable[[float, np.ndarray], tuple[float, float]],
               limit: float = 120.0
               ) -> PushedFlight:
    hurdle_map = HurdleMap(scenario)
    avoider = GeometricAvoider(hurdle_map, scenario.avoidance.lookahead)
    state0 = np.zeros(12)
    state0[:3] = scenario.start[0], scenario.start[1], -scenario.start[2]
    # the pushes are sized for the paper's drag-free model (drag damps them below the band)
    vehicle = scenario.build_vehicle().model_copy(update={"aerodynamics": None})
    simulation = Pushed(vehicle, state0, controller=scenario.build_controller(),
                        dt=scenario.simulation.dt, push=push)
    follower = WaypointFollower(simulation, [scenario.start, *scenario.positions],
                                scenario.guidance, tick=scenario.guidance_steps(),
                                avoider=avoider)
    positions: dict[float, tuple[float, float, float]] = {}
    while simulation.time < limit:
        state = simulation.state
        position = (float(state[0]), float(state[1]), float(-state[2]))
        positions[simulation.time] = position
        decision = follower.decide(simulation.time, position)
        if decision is None:
            break
        simulation.run_leg(decision.leg, decision.since_start, decision.steps)
    track = shapely.points(np.array(list(positions.values()))[:, :2])
    clearance = min(float(shapely.distance(track, footprint).min())
                    for footprint in hurdle_map.footprints)
    return PushedFlight(follower, avoider, positions, clearance, simulation.time)


def _in_flight(avoider: GeometricAvoider) -> list[Detection]:
    return [d for d in avoider.detections if d.lookahead is not None]  # the monitor's


def test_a_push_into_the_clearance_band_is_recovered_from_the_vehicles_position() -> None:
    scenario = qp.load_scenario(SUITE[0])  # the route passes the block's south side at 1 m
    flight = fly_pushed(scenario, east(0.6, 12.0, 14.0))  # 0.6 m toward the block
    fired = _in_flight(flight.avoider)
    assert len(fired) == 1 and fired[0].hurdles == (0,)
    assert flight.follower.failure is None and len(flight.follower.reached) == 2
    assert flight.min_clearance < 0.75  # it really was pushed into the band
    assert flight.min_clearance > 0.5
    # the new plan starts where the vehicle came to rest, not at the stopped set-point
    replanned = [start for start, _ in flight.follower.legs
                 if start not in [end for _, end in flight.follower.legs]]
    assert len(replanned) == 2  # the take-off and the replan
    assert replanned[1] in flight.positions.values()
    assert flight.time < 45.0


@pytest.mark.parametrize("push", [0.35, 0.6, 0.9])
def test_a_steady_push_does_not_make_the_avoider_stop_at_every_tick(push: float) -> None:
    scenario = qp.load_scenario(SUITE[0])
    flight = fly_pushed(scenario, east(push, 12.0, 40.0))
    fired = _in_flight(flight.avoider)
    assert 1 <= len(fired) <= 2
    assert flight.follower.failure is None and len(flight.follower.reached) == 2
    assert flight.min_clearance > 0.0
    assert flight.time < 75.0


def test_a_push_that_keeps_winning_ends_no_route_with_the_reason() -> None:
    # pushed ever nearer, faster than the vehicle gets on: the avoider gives up, it never loops
    scenario = qp.load_scenario(SUITE[0])

    def toward_the_block(t: float, position: np.ndarray) -> tuple[float, float]:
        toward = np.array([10.0, 0.0]) - position
        distance = min(max(0.0, 0.2 * (t - 12.0)), 2.0)
        north, east = toward / np.linalg.norm(toward) * distance
        return float(north), float(east)

    flight = fly_pushed(scenario, toward_the_block)
    follower, avoider = flight.follower, flight.avoider
    assert follower.failure is not None
    assert "pushed onto 'block'" in follower.failure  # it was pushed into it in the end
    assert "without getting nearer waypoint [20.0, 0.0, 10.0]" in follower.failure
    assert avoider.stalls == avoider.max_stalls + 1
    assert len(_in_flight(avoider)) == avoider.replans <= avoider.max_stalls + 3
    assert flight.time < 60.0  # then it hovers final_hover and is done


BESIDE_THE_BLOCK_TARGET = (20.0, 0.0, 10.0)


def _watch_beside_the_block() -> tuple[GeometricAvoider, Callable[[float], object]]:
    """An avoider flying a leg along the south side of suite case 1's block ([8, 12] × [−2, 2],
    clearance 1), and its monitor for the vehicle at x = 8 m, y = the argument."""
    scenario = qp.load_scenario(SUITE[0])
    avoider = GeometricAvoider(HurdleMap(scenario), 5.0)
    leg_end = (12.0, -3.0, 10.0)

    def at(y: float) -> object:
        return avoider.monitor(0.0, (8.0, y, 10.0), (7.9, y, 10.0), leg_end,
                               BESIDE_THE_BLOCK_TARGET)

    return avoider, at


def test_the_monitor_fires_once_per_entry_into_the_band() -> None:
    avoider, at = _watch_beside_the_block()
    target = BESIDE_THE_BLOCK_TARGET
    assert at(-3.0) is None  # on the route: 1 m clear
    assert at(-2.8) is None  # within the clearance, outside the band (0.75 m)
    assert at(-2.7) == [target]  # into the band: stop and plan again
    assert at(-2.7) is None and at(-2.6) is None  # the same push does not fire every tick
    assert at(-2.4) == [target]  # a quarter of the clearance deeper: it does
    assert at(-2.9) is None and at(-2.7) is None  # not yet back beyond the clearance
    assert at(-3.05) is None
    assert at(-2.7) == [target]  # a new entry
    assert at(-2.4) == [target]
    assert avoider.stalls == 3  # none of them got nearer the waypoint
    assert at(-3.05) is None
    result = at(-2.7)
    assert isinstance(result, GiveUp) and "4 times without getting nearer" in result.reason
    assert avoider.replans == 5
    avoider.reached(1)
    assert avoider.stalls == 0


def test_a_plan_from_inside_the_grown_hurdle_first_flies_straight_out() -> None:
    scenario = qp.load_scenario(SUITE[0])
    avoider = GeometricAvoider(HurdleMap(scenario), 5.0)
    points = avoider.plan((10.0, -2.6, 10.0), (20.0, 0.0, 10.0), 0.0)
    assert points is not None
    out = points[0]
    assert out[0] == pytest.approx(10.0) and -3.01 < out[1] < -3.0  # just outside, due south
    route = shapely.LineString([(10.0, -2.6), *[(p[0], p[1]) for p in points]])
    assert shapely.distance(shapely.LineString([p[:2] for p in points]),
                            scenario.hurdles[0].polygon()) >= 1.0 - 1e-9
    assert route.length < 12.0


def test_a_new_leg_is_watched_at_the_band_again() -> None:
    """A replan lowers the firing threshold for the push that caused it; the next leg, after a
    waypoint, must be watched at the band again, even if the vehicle never got back beyond the
    full clearance (a route that follows the grown outline stays just inside it)."""
    avoider, at = _watch_beside_the_block()
    target = BESIDE_THE_BLOCK_TARGET
    assert at(-2.4) == [target]  # pushed 0.4 m from the block: fires, threshold now 0.15 m
    assert at(-2.7) is None and at(-2.95) is None  # still inside the clearance
    avoider.reached(0)
    assert at(-2.7) == [target]  # the new leg's watch fires at the band (0.75 m) again
