"""Hurdle detection and avoidance: the paper's triangular maneuver and the geometric planner.

Both work in the x-y plane (x north, y east).  A hurdle matters to a leg unless the leg stays
above its top (plus the clearance).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from quadpilot.core.guidance import HurdleArrays, sample_clearances, segment_distance
from quadpilot.core.guidance import paper_detect as flagged_hurdle
from quadpilot.guidance.reference import HurdleShapes, hurdle_shapes, reference_length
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
# A segment that reaches a corner heading into the grown hurdle there, by more than this sine of
# the angle to both of the corner's edges, is never part of a shortest route (see CornerGraph).
_HEADING_IN = 1e-4
# A point of a segment this much deeper inside a grown hurdle than the segment test's outline
# (shrunk by _TOUCH) shows the segment blocked without the exact test.
_SURE = 1e-6
# How many hurdle maps (footprints, heights and clearance) are kept, with their grown hurdles,
# merged obstacles and corner graphs, for the next HurdleMap of the same map.
MAP_CACHE_SIZE = 32

Point = tuple[float, float]


@dataclass(frozen=True)
class Obstacles:
    """The grown hurdles that matter at one altitude band, merged where they touch or overlap."""

    merged: list[shapely.Polygon]
    test: shapely.Geometry  # merged, shrunk by _TOUCH, prepared
    members: list[list[int]]  # which hurdles make up each merged polygon
    shrunk: list[shapely.Polygon]  # each of merged, shrunk by _TOUCH as in test, prepared


class CornerGraph:
    """The visibility graph between the corners of one set of merged grown hurdles, built once;
    a query adds its two ends and solves it, with the same route as the full visibility graph
    of the ends and the corners (the planner before this one) would give.

    The nodes are every vertex of every ring of the merged polygons, in ring order.  An edge is
    a segment between two corners that does not enter ``Obstacles.test`` (the grown hurdles
    shrunk by ``_TOUCH``), except one that can be on no shortest route: a route that reaches a
    corner heading into the hurdle there (the segment, continued past the corner, enters the
    hurdle between the corner's two edges) must turn away from the hurdle, so cutting the
    corner shortens it.  Such a segment is left out when it heads in by more than
    ``_HEADING_IN`` (a sine) from both edges, at either end (a query's segment from its start
    to a corner, or from a corner to its end, likewise); and a segment that leaves a corner on
    the hurdle's side of both its edges is blocked without the exact test.

    Every shortest route keeps to the edges that are left, and Dijkstra finds one; which one,
    when two are exactly as long (a route round either side of a symmetric hurdle), depends on
    the order it settles the nodes, which the edges left out change.  So a route is taken only
    when no node on it has two predecessors giving it its distance; otherwise (on a tie) the
    query is solved on the full graph, as before, and gives the same route as before.  Where
    two corners are one point (grown hurdles that touch at a point), every query is: a route
    through that point could take either.
    """

    def __init__(self, obstacles: Obstacles):
        self.test = obstacles.test
        corners: list[np.ndarray] = [np.zeros((0, 2))]
        incoming: list[np.ndarray] = [np.zeros((0, 2))]
        outgoing: list[np.ndarray] = [np.zeros((0, 2))]
        room: list[np.ndarray] = [np.zeros(0)]
        for polygon in obstacles.merged:
            rings = [np.asarray(ring.coords, dtype=np.float64)[:-1]
                     for ring in (polygon.exterior, *polygon.interiors)]
            for k, (ring, points) in enumerate(zip((polygon.exterior, *polygon.interiors), rings,
                                                   strict=True)):
                into = points - np.roll(points, 1, axis=0)
                out = np.roll(points, -1, axis=0) - points
                if ring.is_ccw != (k == 0):  # the hurdle on the right: walk the ring backwards
                    into, out = -out, -into
                corners.append(points)
                incoming.append(into)
                outgoing.append(out)
            room.append(_room(rings))
        self.corners = np.concatenate(corners)
        into, out = np.concatenate(incoming), np.concatenate(outgoing)
        # unit edges, the hurdle on their left; a zero-length edge stays zero and decides nothing
        self._into = into / np.maximum(np.linalg.norm(into, axis=1), 1e-300)[:, None]
        self._out = out / np.maximum(np.linalg.norm(out, axis=1), 1e-300)[:, None]
        self._room = np.concatenate(room)  # how far each corner is from its polygon's other edges
        count = len(self.corners)
        first, second = np.triu_indices(count, k=1)
        heads_first, blocked_first = self._approach(first, self.corners[second])
        heads_second, blocked_second = self._approach(second, self.corners[first])
        useful = np.flatnonzero(~(heads_first | heads_second | blocked_first | blocked_second))
        useful = useful[self._free(self.corners[first[useful]], self.corners[second[useful]])]
        first, second = first[useful], second[useful]
        lengths = np.linalg.norm(self.corners[first] - self.corners[second], axis=1)
        matrix = csr_matrix((np.concatenate([lengths, lengths]),
                             (np.concatenate([first, second]), np.concatenate([second, first]))),
                            shape=(count, count))
        matrix.sort_indices()
        # in compressed rows, its node numbers one up: a query's start goes before them as node 0
        self._indptr = matrix.indptr.astype(np.int32)
        self._indices = (matrix.indices + 1).astype(np.int32)
        self._tails = np.repeat(np.arange(1, count + 1, dtype=np.int32), np.diff(matrix.indptr))
        self._lengths = matrix.data
        self._full: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._full_only = len(np.unique(self.corners, axis=0)) < count

    def _approach(self, corner: np.ndarray | slice, other: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """For the segments from the points ``other`` to the corners ``corner`` (indices, or a
        slice): whether each heads into the hurdle at the corner (by more than
        ``_HEADING_IN``), and whether it surely enters the hurdle there (it leaves the corner
        on the hurdle's side of both its edges, and is more than ``_TOUCH + _SURE`` deep
        somewhere on the way)."""
        back = other - self.corners[corner]  # from the corner to the segment's other end
        span = np.sqrt(back[:, 0] * back[:, 0] + back[:, 1] * back[:, 1])
        sine_in = _cross(self._into[corner], back)  # times span
        sine_out = _cross(self._out[corner], back)
        threshold = _HEADING_IN * span
        heads_in = (sine_in < -threshold) & (sine_out < -threshold)
        # within ``room`` of the corner its polygon's outline is its two edges: the point a
        # distance ρ back along the segment, on the hurdle's side of both, is ρ · sine deep
        depth = 0.5 * np.minimum(span, self._room[corner]) * np.minimum(sine_in, sine_out)
        blocked = depth > (_TOUCH + _SURE) * span
        return heads_in, blocked

    def _free(self, tails: np.ndarray, heads: np.ndarray) -> np.ndarray:
        """Whether each segment ``tails`` → ``heads`` keeps out of ``test`` (the exact test);
        ``tails`` may be one point for all."""
        if not len(heads):
            return np.zeros(0, dtype=bool)
        coordinates = np.empty((len(heads), 2, 2))
        coordinates[:, 0], coordinates[:, 1] = tails, heads
        return np.asarray(~shapely.intersects(self.test, shapely.linestrings(coordinates)))

    def _reach(self, ends: np.ndarray
               ) -> tuple[list[np.ndarray], Callable[[], list[np.ndarray]]]:
        """For each of the two ``ends``, the corners (indices, in order) its segment reaches
        without entering a hurdle, leaving out those it reaches heading in; and a function
        that gives them all, the exact test done only for those left out before."""
        count = len(self.corners)
        both = np.concatenate([np.arange(count), np.arange(count)])
        points = np.repeat(ends, count, axis=0)
        heads_in, blocked = self._approach(both, points)

        def reached(tried: np.ndarray) -> list[np.ndarray]:
            tried = tried[self._free(points[tried], self.corners[both[tried]])]
            split = np.searchsorted(tried, count)
            return [tried[:split], tried[split:] - count]

        useful = reached(np.flatnonzero(~blocked & ~heads_in))

        def every() -> list[np.ndarray]:
            rest = reached(np.flatnonzero(~blocked & heads_in))
            return [np.sort(np.concatenate(pair)) for pair in zip(useful, rest, strict=True)]

        return useful, every

    def route(self, start: Point, end: Point) -> list[Point] | None:
        """The shortest route from ``start`` to ``end`` on this graph with the two ends added;
        None if there is none."""
        count = len(self.corners)
        ends = np.array([start, end], dtype=np.float64)
        (from_start, to_end), every = self._reach(ends)
        if self._full_only or (
                start == end and not self.test.intersects(shapely.LineString([start, end]))):
            # a zero-length route, or one through a point of two corners: as before
            return self._full_route(ends, *every())
        start_lengths = np.linalg.norm(ends[0] - self.corners[from_start], axis=1)
        end_lengths = np.linalg.norm(ends[1] - self.corners[to_end], axis=1)
        heads = np.concatenate([from_start + 1, self._indices]).astype(np.int32)
        lengths = np.concatenate([start_lengths, self._lengths])
        graph = csr_matrix((lengths, heads, np.concatenate([[0], len(from_start) + self._indptr])
                            .astype(np.int32)), shape=(count + 1, count + 1))
        distances, previous = dijkstra(graph, indices=0, return_predecessors=True)
        arrivals = distances[to_end + 1] + end_lengths
        if not len(arrivals) or not math.isfinite(float(arrivals.min())):
            return None  # the full graph has no way either: it has a shortest one otherwise
        # Dijkstra gives each node the predecessor it settles first of those that give the node
        # its distance: the nearest to the start, unless two are as near (then the order it
        # settles them in decides, and that is the full graph's to say)
        node = _first_settled(to_end[arrivals == arrivals.min()] + 1, distances)
        if node < 0:
            return self._full_route(ends, *every())
        tails = np.concatenate([np.zeros(len(from_start), dtype=np.int32), self._tails])
        giving = distances[tails] + lengths == distances[heads]
        givers, given = distances[tails[giving]], heads[giving]
        nearest = np.full(count + 1, math.inf)
        np.minimum.at(nearest, given, givers)
        first_givers = np.bincount(given[givers == nearest[given]], minlength=count + 1)
        path: list[int] = []
        while node > 0 and first_givers[node] == 1 and len(path) <= count:
            path.append(node)
            node = int(previous[node])
        if node != 0:
            return self._full_route(ends, *every())
        points = [(float(ends[0][0]), float(ends[0][1]))]
        points.extend((float(self.corners[i - 1][0]), float(self.corners[i - 1][1]))
                      for i in reversed(path))
        points.append((float(ends[1][0]), float(ends[1][1])))
        return points

    def _full_route(self, ends: np.ndarray, from_start: np.ndarray, from_end: np.ndarray
                    ) -> list[Point] | None:
        """The route on the full visibility graph of the ``ends`` (nodes 0 and 1, reaching the
        corners ``from_start`` and ``from_end``) and the corners (2, 3, ...): every segment
        between them that keeps out of ``test``, the graph the planner before this one built
        for each query, edge for edge in the same compressed rows, so that Dijkstra settles its
        nodes in the same order and gives the same route."""
        count = len(self.corners)
        if self._full is None:  # the corners' part, built on the first query that needs it
            first, second = np.triu_indices(count, k=1)
            _, blocked_first = self._approach(first, self.corners[second])
            _, blocked_second = self._approach(second, self.corners[first])
            useful = np.flatnonzero(~(blocked_first | blocked_second))
            useful = useful[self._free(self.corners[first[useful]],
                                       self.corners[second[useful]])]
            first, second = first[useful], second[useful]
            lengths = np.linalg.norm(self.corners[first] - self.corners[second], axis=1)
            matrix = csr_matrix((np.concatenate([lengths, lengths]),
                                 (np.concatenate([first, second]),
                                  np.concatenate([second, first]))), shape=(count, count))
            matrix.sort_indices()
            self._full = (matrix.indptr.astype(np.int64), (matrix.indices + 2).astype(np.int32),
                          matrix.data)
        indptr, indices, lengths = self._full
        direct = not self.test.intersects(shapely.LineString(ends))
        direct_length = np.linalg.norm(ends[:1] - ends[1:], axis=1)[:int(direct)]
        reached = [from_start, from_end]
        reached_lengths = [np.linalg.norm(point - self.corners[near], axis=1)
                           for point, near in zip(ends, reached, strict=True)]
        # each corner's row: the start, the end (where it reaches them), then the corners
        flags = np.zeros((2, count), dtype=np.int64)
        flags[0, reached[0]] = 1
        flags[1, reached[1]] = 1
        head = len(direct_length) + len(reached[0]), len(direct_length) + len(reached[1])
        row_ends = head[0] + head[1] + np.cumsum(flags[0] + flags[1] + np.diff(indptr))
        row_starts = np.concatenate([[head[0] + head[1]], row_ends[:-1]])
        total = int(row_ends[-1]) if count else head[0] + head[1]
        columns = np.empty(total, dtype=np.int32)
        data = np.empty(total)
        columns[:head[0]] = np.concatenate([np.ones(len(direct_length)), reached[0] + 2])
        data[:head[0]] = np.concatenate([direct_length, reached_lengths[0]])
        columns[head[0]:head[0] + head[1]] = np.concatenate([np.zeros(len(direct_length)),
                                                             reached[1] + 2])
        data[head[0]:head[0] + head[1]] = np.concatenate([direct_length, reached_lengths[1]])
        at_start = row_starts[reached[0]]
        columns[at_start], data[at_start] = 0, reached_lengths[0]
        at_end = row_starts[reached[1]] + flags[0, reached[1]]
        columns[at_end], data[at_end] = 1, reached_lengths[1]
        corner_entries = (np.repeat(row_starts + flags[0] + flags[1] - indptr[:-1],
                                    np.diff(indptr)) + np.arange(len(indices)))
        columns[corner_entries], data[corner_entries] = indices, lengths
        row_pointers = np.concatenate([[0, head[0], head[0] + head[1]], row_ends])
        graph = csr_matrix((data, columns, row_pointers.astype(np.int32)),
                           shape=(count + 2, count + 2))
        distances, previous = dijkstra(graph, indices=0, return_predecessors=True)
        if not math.isfinite(distances[1]):
            return None
        path = [1]
        while path[-1] != 0:
            path.append(int(previous[path[-1]]))
        nodes = np.concatenate([ends, self.corners])
        return [(float(nodes[i][0]), float(nodes[i][1])) for i in reversed(path)]


def _first_settled(givers: np.ndarray, distances: np.ndarray) -> int:
    """Of the nodes ``givers``, the one Dijkstra settles first: the nearest to the source; -1
    when two are as near."""
    near = distances[givers]
    first = int(np.argmin(near))
    return -1 if np.count_nonzero(near == near[first]) > 1 else int(givers[first])


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def _room(rings: list[np.ndarray]) -> np.ndarray:
    """For each corner of a polygon's ``rings`` (in order), its distance to the nearest edge of
    the polygon other than its own two."""
    points = np.concatenate(rings)
    following = np.concatenate([np.roll(ring, -1, axis=0) for ring in rings])
    edges = np.arange(len(points))  # edge k runs from corner k to the next on its ring
    offsets = np.cumsum([0, *(len(ring) for ring in rings)])
    before = np.concatenate([np.roll(np.arange(a, b), 1) for a, b in itertools.pairwise(offsets)])
    room = np.empty(len(points))
    along = following - points
    length2 = np.maximum(np.sum(along * along, axis=1), 1e-300)
    for chunk in range(0, len(points), 256):  # corners × edges, a chunk of corners at a time
        part = slice(chunk, chunk + 256)
        to_corner = points[part, None, :] - points[None, :, :]
        t = np.clip(np.sum(to_corner * along[None], axis=2) / length2[None], 0.0, 1.0)
        distance = np.linalg.norm(to_corner - t[..., None] * along[None], axis=2)
        own = edges[part]
        distance[np.arange(len(own)), own] = np.inf
        distance[np.arange(len(own)), before[part]] = np.inf
        room[part] = distance.min(axis=1)
    return room


class HurdleGeometry:
    """What a map's hurdles and clearance fix, whatever the run: the footprints, the grown
    hurdles, their tops, and per set of hurdles the merged obstacles and their corner graph.
    One is kept per map (:func:`hurdle_geometry`) and shared by every HurdleMap of it."""

    def __init__(self, hurdles: HurdleShapes, clearance: float):
        self.hurdles = hurdles
        self.clearance = clearance
        self.footprints = tuple(shapely.Polygon(vertices) for vertices, _ in hurdles)
        self.bounds = tuple(footprint.bounds for footprint in self.footprints)
        # grown by a hair more than the clearance: segments are tested against the grown hurdles
        # shrunk by _TOUCH, so that a route along an outline still keeps the whole clearance
        self.grown = tuple(grow(footprint, clearance + _TOUCH) for footprint in self.footprints)
        self.grown_test = tuple(grown.buffer(-_TOUCH) for grown in self.grown)
        for polygon in self.grown_test:
            shapely.prepare(polygon)
        self.tops = tuple(math.inf if height is None else height + clearance
                          for _, height in hurdles)
        self.arrays = pack_hurdles(hurdles, self.tops)  # for the compiled guidance
        self._obstacles: dict[tuple[int, ...], Obstacles] = {}
        self._graphs: dict[tuple[int, ...], CornerGraph] = {}

    def obstacles(self, hurdles: tuple[int, ...]) -> Obstacles:
        """The merged grown hurdles ``hurdles`` (built once)."""
        if hurdles not in self._obstacles:
            union = shapely.unary_union([self.grown[i] for i in hurdles]) if hurdles else (
                shapely.Polygon())
            merged = [union] if isinstance(union, shapely.Polygon) else list(
                getattr(union, "geoms", []))
            merged = [polygon for polygon in merged if not polygon.is_empty]
            members = [[i for i in hurdles if polygon.intersects(self.grown[i])]
                       for polygon in merged]
            shrunk = [polygon.buffer(-_TOUCH) for polygon in merged]
            test = shapely.unary_union(shrunk) if merged else shapely.Polygon()
            shapely.prepare(test)
            for polygon in shrunk:
                shapely.prepare(polygon)
            self._obstacles[hurdles] = Obstacles(merged, test, members, shrunk)
        return self._obstacles[hurdles]

    def corner_graph(self, hurdles: tuple[int, ...]) -> CornerGraph:
        """The visibility graph between the corners of the merged ``hurdles`` (built once)."""
        if hurdles not in self._graphs:
            self._graphs[hurdles] = CornerGraph(self.obstacles(hurdles))
        return self._graphs[hurdles]


@functools.lru_cache(maxsize=MAP_CACHE_SIZE)
def hurdle_geometry(hurdles: HurdleShapes, clearance: float) -> HurdleGeometry:
    """The shared geometry of the map ``hurdles`` at ``clearance``: the same object for an equal
    map among the last ``MAP_CACHE_SIZE`` asked for."""
    return HurdleGeometry(hurdles, clearance)


class HurdleMap:
    """The scenario's hurdles, grown by the clearance, with segment tests and shortest routes.

    Everything that depends on the hurdles and the clearance only is shared with every other
    map of equal hurdles and clearance (:func:`hurdle_geometry`), so a sweep that flies one map
    many times grows, merges and connects its hurdles once."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.clearance = scenario.avoidance.clearance
        self.geometry = hurdle_geometry(hurdle_shapes(scenario), float(self.clearance))
        self.footprints = self.geometry.footprints
        self._bounds = self.geometry.bounds
        self.grown = self.geometry.grown
        self.tops = self.geometry.tops
        self.arrays = self.geometry.arrays

    def keeps_clearance(self, points: np.ndarray) -> np.ndarray:
        """Whether each of ``points`` (n, 3: ``[x, y, altitude]``) keeps the clearance from every
        hurdle whose top, plus the clearance, is above it."""
        arrays = self.arrays
        clearance = float(self.clearance)
        distances = sample_clearances(np.ascontiguousarray(points, dtype=np.float64),
                                        arrays.rings, arrays.sizes, arrays.grown_tops,
                                        arrays.boxes, clearance)
        return np.asarray(distances >= clearance)

    def relevant(self, lowest_altitude: float) -> tuple[int, ...]:
        """The hurdles that reach above ``lowest_altitude`` (top plus clearance): a leg whose
        lowest point is there must keep clear of them."""
        return tuple(i for i, top in enumerate(self.tops) if top > lowest_altitude)

    def obstacles(self, hurdles: tuple[int, ...]) -> Obstacles:
        """The merged grown hurdles ``hurdles`` (cached)."""
        return self.geometry.obstacles(hurdles)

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
        return [i for i in hurdles if self.geometry.grown_test[i].intersects(line)]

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
        obstacles = self.obstacles(hurdles)
        for polygon, shrunk in zip(obstacles.merged, obstacles.shrunk, strict=True):
            if not shrunk.contains(location):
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
            if self.geometry.grown_test[i].contains(location):
                return i
        return None

    def shortest_route(self, start: Point, end: Point, hurdles: tuple[int, ...]
                       ) -> list[Point] | None:
        """The shortest route from ``start`` to ``end`` that stays out of the grown ``hurdles``:
        the shortest path on their visibility graph (its nodes are the corners of the merged
        grown hurdles and the two ends).  None if there is no way through.

        The graph between the corners is built once per set of hurdles (:class:`CornerGraph`);
        a query adds the segments from its start and to its end."""
        if not self.blocked(start, end, hurdles):
            return [start, end]
        return self.geometry.corner_graph(hurdles).route(start, end)

    def reference_length(self) -> float | None:
        """The reference of ``path_ratio``: the exact shortest route through the waypoints around
        the hurdles grown by true circular buffers, computed independently of this planner (see
        :func:`quadpilot.guidance.reference.reference_length`, which keeps it per map and
        waypoints)."""
        return reference_length(self.scenario)


def pack_hurdles(hurdles: HurdleShapes, grown_tops: Sequence[float]) -> HurdleArrays:
    """The hurdles (their vertices and heights) packed for the compiled guidance
    (:class:`HurdleArrays`), with ``grown_tops`` their heights plus the clearance."""
    most = max((len(vertices) for vertices, _ in hurdles), default=0) + 1
    rings = np.zeros((len(hurdles), most, 2))
    sizes = np.zeros(len(hurdles), dtype=np.int64)
    boxes = np.zeros((len(hurdles), 4))
    for index, (vertices, _) in enumerate(hurdles):
        ring = np.array([*vertices, vertices[0]], dtype=np.float64)
        rings[index, : len(ring)] = ring
        sizes[index] = len(ring)
        boxes[index] = shapely.Polygon(vertices).bounds
    tops = np.array([math.inf if height is None else height for _, height in hurdles],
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
    arrays = HurdleMap(scenario).arrays  # the compiled guidance's own test
    held = np.zeros(len(scenario.hurdles))
    held[list(skip)] = 1.0
    index = flagged_hurdle(point[0], point[1], arrays.rings, arrays.sizes, held, threshold)
    return None if index < 0 else PaperDetection(point, int(index))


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
