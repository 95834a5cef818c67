"""Hurdle detection and avoidance: the paper's triangular maneuver and the geometric planner.

Both work in the x-y plane (x north, y east).  A hurdle matters to a leg unless the leg stays
above its top (plus the clearance).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from quadpilot.core.guidance import HurdleArrays, segment_distance
from quadpilot.guidance.reference import reference_length
from quadpilot.scenario import Scenario

# Each convex corner of a grown hurdle is a circular arc of radius = clearance, drawn as at most
# QUADRANT_SEGMENTS straight pieces per quarter turn (so a corner turning θ gets
# ceil(θ / quarter × QUADRANT_SEGMENTS) pieces of equal angle δ).  The pieces are tangent to the
# arc (their corners are at radius clearance / cos(δ/2)), so the polygon contains the true grown
# hurdle and a route along its edges keeps at least the clearance.  (Shapely's own buffer rounds
# the number of pieces to the nearest and puts the corners on the arc: neither is safe.)
QUADRANT_SEGMENTS = 8
_QUANTUM = 0.5 * math.pi / QUADRANT_SEGMENTS
# Segments may run along the edges of a grown hurdle: they are tested against the grown hurdles
# shrunk by this much, so that rounding cannot make a touching segment look blocked.
_TOUCH = 1e-6
# A vehicle pushed inside a grown hurdle first flies straight out to this far beyond its outline.
_ESCAPE = 1e-3

Point = tuple[float, float]


@dataclass(frozen=True)
class Obstacles:
    """The grown hurdles that matter at one altitude band, merged where they touch or overlap."""

    merged: list[shapely.Polygon]
    test: shapely.Geometry  # merged, shrunk by _TOUCH, prepared
    members: list[list[int]]  # which hurdles make up each merged polygon


class HurdleMap:
    """The scenario's hurdles, grown by the clearance, with segment tests and shortest routes."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.clearance = scenario.avoidance.clearance
        self.footprints = [hurdle.polygon() for hurdle in scenario.hurdles]
        self._bounds = [footprint.bounds for footprint in self.footprints]
        self.grown = [grow(footprint, self.clearance) for footprint in self.footprints]
        self.tops = [math.inf if hurdle.height is None else hurdle.height + self.clearance
                     for hurdle in scenario.hurdles]
        self._cache: dict[tuple[int, ...], Obstacles] = {}
        self.arrays = pack_hurdles(scenario, self.tops)

    def relevant(self, lowest_altitude: float) -> tuple[int, ...]:
        """The hurdles that reach above ``lowest_altitude`` (top plus clearance): a leg whose
        lowest point is there must keep clear of them."""
        return tuple(i for i, top in enumerate(self.tops) if top > lowest_altitude)

    def obstacles(self, hurdles: tuple[int, ...]) -> Obstacles:
        """The merged grown hurdles ``hurdles`` (cached)."""
        if hurdles not in self._cache:
            union = shapely.unary_union([self.grown[i] for i in hurdles]) if hurdles else (
                shapely.Polygon())
            merged = [union] if isinstance(union, shapely.Polygon) else list(
                getattr(union, "geoms", []))
            merged = [polygon for polygon in merged if not polygon.is_empty]
            members = [[i for i in hurdles if polygon.intersects(self.grown[i])]
                       for polygon in merged]
            test = shapely.unary_union([polygon.buffer(-_TOUCH) for polygon in merged]) if (
                merged) else shapely.Polygon()
            shapely.prepare(test)
            self._cache[hurdles] = Obstacles(merged, test, members)
        return self._cache[hurdles]

    def blocked(self, start: Point, end: Point, hurdles: tuple[int, ...]) -> bool:
        """Whether the straight segment from ``start`` to ``end`` enters a grown hurdle."""
        obstacles = self.obstacles(hurdles)
        if not obstacles.merged:
            return False
        if start == end:
            return bool(obstacles.test.intersects(shapely.Point(start)))
        return bool(obstacles.test.intersects(shapely.LineString([start, end])))

    def blocking_hurdles(self, start: Point, end: Point, hurdles: tuple[int, ...]) -> list[int]:
        """Which of ``hurdles`` (grown) the segment enters."""
        line = shapely.LineString([start, end]) if start != end else shapely.Point(start)
        return [i for i in hurdles if self.grown[i].buffer(-_TOUCH).intersects(line)]

    def clearance_ahead(self, start: Point, end: Point, hurdles: tuple[int, ...]
                        ) -> tuple[float, list[int]]:
        """The least distance from the segment ``start``–``end`` to the footprints of
        ``hurdles`` that come within the clearance of it (∞ if none does), and which of them
        come within 1 mm of that least distance."""
        # a footprint whose bounding box is a clearance or more from the segment's is no nearer:
        # the guidance tick asks this every 20 ms, and most of the time no hurdle is near
        low_x, high_x = min(start[0], end[0]), max(start[0], end[0])
        low_y, high_y = min(start[1], end[1]), max(start[1], end[1])
        reach = self.clearance
        hurdles = tuple(i for i in hurdles if (
            self._bounds[i][0] - high_x < reach and low_x - self._bounds[i][2] < reach
            and self._bounds[i][1] - high_y < reach and low_y - self._bounds[i][3] < reach))
        if not hurdles:
            return math.inf, []
        # measured as the compiled guidance measures (quadpilot.core.guidance.segment_distance)
        distances = [float(segment_distance(start[0], start[1], end[0], end[1],
                                            self.arrays.rings[i], int(self.arrays.sizes[i])))
                     for i in hurdles]
        least = min(distances)
        return least, [i for i, d in zip(hurdles, distances, strict=True) if d <= least + 1e-3]

    def escape(self, point: Point, hurdles: tuple[int, ...]) -> Point | None:
        """The nearest point just outside the grown ``hurdles`` to ``point``: ``point`` itself
        if it is outside them, None if the way out ends in another grown hurdle."""
        location = shapely.Point(point)
        for polygon in self.obstacles(hurdles).merged:
            if not polygon.buffer(-_TOUCH).contains(location):
                continue
            nearest = shapely.ops.nearest_points(polygon.boundary, location)[0]
            out = np.array([nearest.x - point[0], nearest.y - point[1]])
            norm = float(np.linalg.norm(out))
            step = out / norm if norm > 0.0 else np.zeros(2)
            candidate = (float(nearest.x + _ESCAPE * step[0]),
                         float(nearest.y + _ESCAPE * step[1]))
            return candidate if self.inside(candidate, hurdles) is None else None
        return point

    def inside(self, point: Point, hurdles: tuple[int, ...]) -> int | None:
        """The first of ``hurdles`` whose grown outline contains ``point``, if any."""
        location = shapely.Point(point)
        for i in hurdles:
            if self.grown[i].buffer(-_TOUCH).contains(location):
                return i
        return None

    def shortest_route(self, start: Point, end: Point, hurdles: tuple[int, ...]
                       ) -> list[Point] | None:
        """The shortest route from ``start`` to ``end`` that stays out of the grown ``hurdles``:
        the shortest path on their visibility graph (its nodes are the corners of the merged
        grown hurdles and the two ends).  None if there is no way through."""
        if not self.blocked(start, end, hurdles):
            return [start, end]
        obstacles = self.obstacles(hurdles)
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

    def reference_length(self) -> float | None:
        """The reference of ``path_ratio``: the exact shortest route through the waypoints around
        the hurdles grown by true circular buffers, computed independently of this planner (see
        :func:`quadpilot.guidance.reference.reference_length`)."""
        return reference_length(self.scenario)


def pack_hurdles(scenario: Scenario, grown_tops: Sequence[float]) -> HurdleArrays:
    """The scenario's hurdles packed for the compiled guidance (:class:`HurdleArrays`), with
    ``grown_tops`` their heights plus the clearance."""
    hurdles = scenario.hurdles
    most = max((len(hurdle.vertices) for hurdle in hurdles), default=0) + 1
    rings = np.zeros((len(hurdles), most, 2))
    sizes = np.zeros(len(hurdles), dtype=np.int64)
    boxes = np.zeros((len(hurdles), 4))
    for index, hurdle in enumerate(hurdles):
        ring = np.array([*hurdle.vertices, hurdle.vertices[0]], dtype=np.float64)
        rings[index, : len(ring)] = ring
        sizes[index] = len(ring)
        boxes[index] = hurdle.polygon().bounds
    tops = np.array([math.inf if hurdle.height is None else hurdle.height for hurdle in hurdles],
                    dtype=np.float64)
    return HurdleArrays(rings, sizes, tops, np.asarray(grown_tops, dtype=np.float64), boxes)


def grow(footprint: shapely.Polygon, distance: float) -> shapely.Polygon:
    """``footprint`` grown by ``distance``: a polygon that contains every point within
    ``distance`` of it, and lies within ``distance / cos(π / (4 QUADRANT_SEGMENTS))`` of it.

    It is the union of the footprint, each edge swept ``distance`` to both sides, and at each
    convex corner a fan whose outer edges are tangent to the corner's circle over the corner's
    turn; a point within ``distance`` of the footprint is nearest to an edge (then in its swept
    band) or to a convex corner (then in its fan), never to a reflex one."""
    if distance <= 0.0:
        return footprint
    ring = np.asarray(footprint.exterior.coords)[:-1]
    ring = ring[np.any(ring != np.roll(ring, -1, axis=0), axis=1)]  # no zero-length edges
    if not footprint.exterior.is_ccw:
        ring = ring[::-1]
    pieces: list[shapely.Polygon] = [footprint]
    following = np.roll(ring, -1, axis=0)
    edges = following - ring
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward: to the right of a ccw ring
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    for a, b, n in zip(ring, following, normals, strict=True):
        pieces.append(shapely.Polygon([a + distance * n, b + distance * n,
                                       b - distance * n, a - distance * n]))
    for k, corner in enumerate(ring):
        n_in, n_out = normals[k - 1], normals[k]
        turn = math.atan2(float(n_in[0] * n_out[1] - n_in[1] * n_out[0]), float(n_in @ n_out))
        if turn <= 1e-12:  # a reflex or straight corner: the swept edges cover it
            continue
        count = max(1, math.ceil(turn / _QUANTUM - 1e-9))
        step = turn / count
        first = math.atan2(float(n_in[1]), float(n_in[0]))
        reach = distance / math.cos(0.5 * step)
        # the fan's apex is put half the distance back inside the corner, so that the fan
        # overlaps both swept edges (a shared side alone may not join them once rounded)
        inward = -(n_in + n_out)
        if float(np.linalg.norm(inward)) < 0.5:  # a sharp corner: along its two edges instead
            inward = edges[k] / np.linalg.norm(edges[k]) - edges[k - 1] / np.linalg.norm(
                edges[k - 1])
        inward = inward / float(np.linalg.norm(inward))
        fan = [corner + 0.5 * distance * inward, corner + distance * n_in]
        fan.extend(corner + reach * np.array([math.cos(first + (i + 0.5) * step),
                                              math.sin(first + (i + 0.5) * step)])
                   for i in range(count))
        fan.append(corner + distance * n_out)
        pieces.append(shapely.Polygon(fan))
    grown = shapely.unary_union(pieces)
    if not isinstance(grown, shapely.Polygon):  # cannot happen: every piece touches the footprint
        raise ValueError("growing a hurdle gave more than one polygon")
    return grown


def route_length(route: Sequence[Point]) -> float:
    """The length of a polyline in the plane, m."""
    return float(sum(math.dist(a, b) for a, b in itertools.pairwise(route)))


@dataclass(frozen=True)
class PaperDetection:
    """A detection by the paper's test: the look-ahead point and the hurdle it flagged."""

    lookahead: Point
    hurdle: int


def paper_lookahead(current: Point, previous: Point, distance: float) -> Point | None:
    """The paper's look-ahead point (eqs. 16–17): ``distance`` ahead of ``current`` along the line
    through ``previous`` and ``current``, on the side the vehicle is moving to.

    Where the path gradient is undefined (x does not change: the path is parallel to the y axis)
    the point is taken straight along the motion.  None when the vehicle has not moved."""
    # the same arithmetic as the compiled guidance's (quadpilot.core.guidance.paper_lookahead)
    dx = current[0] - previous[0]
    dy = current[1] - previous[1]
    if math.sqrt(dx * dx + dy * dy) < 1e-9:
        return None
    if abs(dx) < 1e-12:  # the path is parallel to the y axis: eq. 16 is undefined
        return current[0], current[1] + (distance if dy >= 0.0 else -distance)
    gradient = dy / dx  # m_path
    step = distance / math.sqrt(gradient * gradient + 1.0)
    xn = current[0] + (step if dx >= 0.0 else -step)
    return xn, gradient * (xn - current[0]) + current[1]


def paper_detect(point: Point, scenario: Scenario, skip: set[int], threshold: float = 3.0
                 ) -> PaperDetection | None:
    """The paper's eq. 18: a hurdle is flagged when ``|yn − m_h·xn − c_h| < 3`` for one of its
    edges, each edge taken as the infinite line through its two vertices (gradient m_h,
    intercept c_h).  An edge parallel to the y axis (m_h undefined) is the line x = c and is
    flagged when ``|xn − c| < 3``.  Hurdles in ``skip`` are not tested."""
    xn, yn = point
    for index, hurdle in enumerate(scenario.hurdles):
        if index in skip:
            continue
        vertices = hurdle.vertices
        for edge in range(len(vertices)):
            (x1, y1), (x2, y2) = vertices[edge], vertices[(edge + 1) % len(vertices)]
            if abs(x2 - x1) < 1e-12:
                residual = xn - x1
            else:
                gradient = (y2 - y1) / (x2 - x1)
                intercept = y1 - gradient * x1
                residual = yn - gradient * xn - intercept
            if abs(residual) < threshold:
                return PaperDetection((xn, yn), index)
    return None


def paper_new_waypoint(scenario: Scenario, hurdle: int, toward: Point) -> Point:
    """The paper's three-step maneuver, step 3: the vertex of ``hurdle`` closest to the next
    waypoint ``toward``, pushed outward (away from the hurdle's centroid) by the clearance."""
    polygon = scenario.hurdles[hurdle].polygon()
    centroid = polygon.centroid
    vertex = min(scenario.hurdles[hurdle].vertices, key=lambda v: math.dist(v, toward))
    away = np.array([vertex[0] - centroid.x, vertex[1] - centroid.y])
    norm = float(np.linalg.norm(away))
    push = scenario.avoidance.clearance * away / norm if norm > 0 else np.zeros(2)
    return float(vertex[0] + push[0]), float(vertex[1] + push[1])
