"""The reference for ``path_ratio``: the exact shortest route around the hurdles, found
independently of the avoider's planner.

The avoider flies a polygon visibility graph over the hurdles grown by a circumscribed polygon;
scoring it against the same graph would give 1.000 to any route that graph picks.  Here each
hurdle's footprint is grown by a TRUE circular buffer of radius ``clearance`` (its Minkowski sum
with a disc), whose boundary is straight offset edges and circular arcs of that radius around the
convex corners.  A shortest route in the plane outside such shapes is taut: it is made of
straight segments tangent to the corner circles (start to circle, circle to circle, circle to
goal, or start to goal) and arcs along those circles between the tangent points.  It never bends
anywhere else: where grown shapes overlap, the concave notches between them are bridged by a
tangent.  So the exact shortest route is the shortest path on the graph whose nodes are the
tangent points (each with the sense, clockwise or counter-clockwise, in which the route turns
round its circle) and whose edges are the free tangent segments and the free arcs between
successive tangent points of one sense.

A segment is free when its distance to every footprint is at least the clearance; an arc when
the exact minimum over the arc of the distance to every footprint edge is (the candidates for
that minimum are the arc's ends and the circle's points aimed at or away from each edge's ends
and along its normal, and where the circle crosses the edge).  The only tolerance is a relative
``1e-9`` of the clearance, for rounding.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from quadpilot.scenario import Scenario

Point = tuple[float, float]
# Each hurdle as what the planners read of it: its footprint's vertices and its height (None: as
# tall as the sky).  Hashable, so that what is computed from it can be kept.
HurdleShapes = tuple[tuple[tuple[Point, ...], float | None], ...]
_TOLERANCE = 1e-9  # relative to the clearance: a tangent touches its circle at exactly r
_TAU = 2.0 * math.pi


@dataclass(frozen=True)
class Piece:
    """One piece of a reference route: a straight segment (``centre`` None) from ``start`` to
    ``end``, or an arc round ``centre`` of ``sweep`` radians (positive counter-clockwise)."""

    start: Point
    end: Point
    length: float
    centre: Point | None = None
    sweep: float = 0.0


@dataclass(frozen=True)
class ReferenceRoute:
    """The exact shortest route: its pieces, in order, and its length, m."""

    pieces: tuple[Piece, ...]
    length: float


def _convex_corners(footprint: np.ndarray) -> np.ndarray:
    """The strictly convex corners of a simple polygon (vertices in either order, repeats
    allowed)."""
    repeated = np.all(footprint == np.roll(footprint, -1, axis=0), axis=1)
    footprint = footprint[~repeated]
    previous = np.roll(footprint, 1, axis=0)
    following = np.roll(footprint, -1, axis=0)
    a, b = footprint - previous, following - footprint
    turn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = 0.5 * float(np.sum(footprint[:, 0] * following[:, 1]
                              - following[:, 0] * footprint[:, 1]))
    scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    return np.asarray(footprint[turn * math.copysign(1.0, area) > 1e-12 * scale])


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each of ``points`` (..., 2) to the segments a-b (broadcast)."""
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    t = np.clip(np.sum((points - a) * ab, axis=-1) / length2, 0.0, 1.0)
    nearest = a + t[..., None] * ab
    return np.asarray(np.linalg.norm(points - nearest, axis=-1))


def _arc_clearance(centre: np.ndarray, radius: float, first: np.ndarray, sweep: np.ndarray,
                   edges: np.ndarray) -> np.ndarray:
    """The exact minimum, over each arc, of the distance to the nearest of ``edges`` (E, 2, 2).

    Arc k runs counter-clockwise round ``centre[k]`` from angle ``first[k]`` through
    ``sweep[k]`` radians.  The minimum of the distance to a segment along a circle is at an end
    of the arc, where the circle is aimed at (or away from) one of the segment's ends or along
    its normal, or where the circle crosses it: those candidates are evaluated exactly."""
    a, b = edges[:, 0], edges[:, 1]  # (E, 2)
    c = centre[:, None, :]  # (K, 1, 2)
    normal = np.stack([-(b - a)[:, 1], (b - a)[:, 0]], axis=-1)
    toward_a = np.arctan2(a[None, :, 1] - c[..., 1], a[None, :, 0] - c[..., 0])
    toward_b = np.arctan2(b[None, :, 1] - c[..., 1], b[None, :, 0] - c[..., 0])
    along = np.broadcast_to(np.arctan2(normal[:, 1], normal[:, 0])[None, :], toward_a.shape)
    candidates = [toward_a, toward_a + math.pi, toward_b, toward_b + math.pi, along,
                  along + math.pi]
    # where the circle crosses the edge's line: |c + r u - a| on the line p = a + t (b - a)
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    ac = a[None] - c  # (K, E, 2)
    half_b = np.sum(ac * ab, axis=-1)
    cc = np.sum(ac * ac, axis=-1) - radius * radius
    disc = half_b * half_b - length2 * cc
    root = np.sqrt(np.maximum(disc, 0.0))
    for sign in (-1.0, 1.0):
        t = np.clip((-half_b + sign * root) / length2, 0.0, 1.0)
        p = a[None] + t[..., None] * ab - c
        candidates.append(np.arctan2(p[..., 1], p[..., 0]))
    angles = np.stack(candidates, axis=-1)  # (K, E, C)
    offset = np.mod(angles - first[:, None, None], _TAU)
    inside = offset <= sweep[:, None, None]
    ends = np.stack([first, first + sweep], axis=-1)  # the arc's own ends, for every edge
    angles = np.concatenate([np.where(inside, angles, first[:, None, None]),
                             np.broadcast_to(ends[:, None, :], (*angles.shape[:2], 2))],
                            axis=-1)
    points = c[..., None, :] + radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    distance = _segment_distance(points, a[None, :, None, :], b[None, :, None, :])
    return np.asarray(distance.min(axis=(1, 2)))


class _Graph:
    """A directed graph built edge by edge, solved with Dijkstra."""

    def __init__(self) -> None:
        self.points: list[Point] = []
        self.circle: list[int] = []  # -1 for the two ends
        self.sense: list[float] = []
        self.tails: list[int] = []
        self.heads: list[int] = []
        self.lengths: list[float] = []
        self.pieces: list[Piece] = []

    def node(self, point: Point, circle: int = -1, sense: float = 0.0) -> int:
        self.points.append(point)
        self.circle.append(circle)
        self.sense.append(sense)
        return len(self.points) - 1

    def edge(self, tail: int, head: int, piece: Piece) -> None:
        self.tails.append(tail)
        self.heads.append(head)
        self.lengths.append(max(piece.length, 1e-12))  # csgraph drops zero-length edges
        self.pieces.append(piece)

    def shortest(self, source: int, target: int) -> ReferenceRoute | None:
        count = len(self.points)
        # keep the shortest of parallel edges (csr_matrix would add them up)
        best: dict[tuple[int, int], int] = {}
        for index, pair in enumerate(zip(self.tails, self.heads, strict=True)):
            if pair not in best or self.lengths[index] < self.lengths[best[pair]]:
                best[pair] = index
        keys = list(best)
        graph = csr_matrix((np.array([self.lengths[best[k]] for k in keys]),
                            (np.array([k[0] for k in keys], dtype=np.int64),
                             np.array([k[1] for k in keys], dtype=np.int64))),
                           shape=(count, count))
        distances, previous = dijkstra(graph, directed=True, indices=source,
                                       return_predecessors=True)
        if not math.isfinite(distances[target]):
            return None
        nodes = [target]
        while nodes[-1] != source:
            nodes.append(int(previous[nodes[-1]]))
        nodes.reverse()
        pieces = tuple(self.pieces[best[(u, v)]] for u, v in itertools.pairwise(nodes))
        return ReferenceRoute(pieces, float(sum(piece.length for piece in pieces)))


def shortest_route(start: Point, end: Point, footprints: Sequence[Sequence[Point]],
                   clearance: float) -> ReferenceRoute | None:
    """The exact shortest route from ``start`` to ``end`` that keeps at least ``clearance`` from
    every polygon of ``footprints`` (their union may be anything: overlapping, touching,
    concave).  None if there is none, or if an end is closer than the clearance to a hurdle."""
    polygons = [shapely.Polygon(vertices) for vertices in footprints]
    arrays = [np.asarray(vertices, dtype=np.float64) for vertices in footprints]
    if clearance <= 0.0:
        return _shortest_without_clearance(start, end, polygons, arrays)
    radius = float(clearance)
    limit = radius * (1.0 - _TOLERANCE)

    def clear(points: np.ndarray) -> np.ndarray:
        ok = np.ones(len(points), dtype=bool)
        geometries = shapely.points(points)
        for polygon in polygons:
            ok &= shapely.distance(geometries, polygon) >= limit
        return ok

    def free(segments: np.ndarray) -> np.ndarray:
        ok = np.ones(len(segments), dtype=bool)
        if not len(segments):
            return ok
        lines = shapely.linestrings(segments)
        for polygon in polygons:
            ok &= shapely.distance(lines, polygon) >= limit
        return ok

    if not clear(np.array([start, end])).all():
        return None
    graph = _Graph()
    source, target = graph.node(start), graph.node(end)
    direct = np.array([[start, end]], dtype=np.float64)
    if start == end or free(direct)[0]:
        return ReferenceRoute((Piece(start, end, math.dist(start, end)),), math.dist(start, end))
    corners = np.unique(np.concatenate([_convex_corners(a) for a in arrays]), axis=0)
    # candidate segments: (tail point, head point, tail circle, head circle)
    tails: list[np.ndarray] = []
    heads: list[np.ndarray] = []
    tail_circles: list[np.ndarray] = []
    head_circles: list[np.ndarray] = []
    count = len(corners)
    for end_point, is_start in ((np.array(start), True), (np.array(end), False)):
        offset = end_point - corners
        distance = np.linalg.norm(offset, axis=1)
        usable = distance > radius * (1.0 + _TOLERANCE)
        towards = np.arctan2(-offset[:, 1], -offset[:, 0])  # from the point to the centre
        spread = np.arccos(np.clip(radius / np.maximum(distance, radius), -1.0, 1.0))
        facing = towards + math.pi  # direction from the centre to the point
        for sign in (-1.0, 1.0):
            angle = facing + sign * spread
            touch = corners + radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
            index = np.flatnonzero(usable)
            points = np.broadcast_to(end_point, touch.shape)
            if is_start:
                tails.append(points[index])
                heads.append(touch[index])
                tail_circles.append(np.full(len(index), -1))
                head_circles.append(index)
            else:
                tails.append(touch[index])
                heads.append(points[index])
                tail_circles.append(index)
                head_circles.append(np.full(len(index), -2))
    first, second = np.triu_indices(count, k=1)
    between = corners[second] - corners[first]
    span = np.linalg.norm(between, axis=1)
    keep = span > 1e-12
    first, second, between, span = first[keep], second[keep], between[keep], span[keep]
    direction = between / span[:, None]
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    for sign in (-1.0, 1.0):  # the outer tangents: both touch points on the same side
        tails.append(corners[first] + sign * radius * normal)
        heads.append(corners[second] + sign * radius * normal)
        tail_circles.append(first)
        head_circles.append(second)
    crossing = span > 2.0 * radius * (1.0 + _TOLERANCE)  # the inner tangents cross between
    beta = np.arccos(np.clip(2.0 * radius / span[crossing], -1.0, 1.0))
    base = np.arctan2(direction[crossing, 1], direction[crossing, 0])
    for sign in (-1.0, 1.0):
        u = np.stack([np.cos(base + sign * beta), np.sin(base + sign * beta)], axis=1)
        tails.append(corners[first[crossing]] + radius * u)
        heads.append(corners[second[crossing]] - radius * u)
        tail_circles.append(first[crossing])
        head_circles.append(second[crossing])
    tail = np.concatenate(tails)
    head = np.concatenate(heads)
    tail_circle = np.concatenate(tail_circles)
    head_circle = np.concatenate(head_circles)
    ok = free(np.stack([tail, head], axis=1))
    tail, head, tail_circle, head_circle = tail[ok], head[ok], tail_circle[ok], head_circle[ok]
    travel = head - tail
    # the sense in which the route turns round a circle it leaves or reaches along a segment
    tail_sense = np.sign(_cross(tail - corners[np.maximum(tail_circle, 0)], travel))
    head_sense = np.sign(_cross(head - corners[np.maximum(head_circle, 0)], travel))
    on_circle: dict[tuple[int, float], list[int]] = {}

    def at(point: np.ndarray, circle: int, sense: float) -> int:
        if circle == -1:
            return source
        if circle == -2:
            return target
        node = graph.node((float(point[0]), float(point[1])), circle, sense)
        on_circle.setdefault((circle, sense), []).append(node)
        return node

    for k in range(len(tail)):
        length = float(np.linalg.norm(travel[k]))
        p, q = (float(tail[k][0]), float(tail[k][1])), (float(head[k][0]), float(head[k][1]))
        forward = (at(tail[k], int(tail_circle[k]), float(tail_sense[k])),
                   at(head[k], int(head_circle[k]), float(head_sense[k])))
        graph.edge(*forward, Piece(p, q, length))
        if tail_circle[k] >= 0 and head_circle[k] >= 0:  # the same segment flown backwards
            backward = (at(head[k], int(head_circle[k]), -float(head_sense[k])),
                        at(tail[k], int(tail_circle[k]), -float(tail_sense[k])))
            graph.edge(*backward, Piece(q, p, length))
    # the other direction of the start's and the goal's segments is never on a shortest route
    for point, node in ((start, source), (end, target)):  # an end on a corner's circle
        gap = np.abs(np.linalg.norm(corners - np.array(point), axis=1) - radius)
        for circle in np.flatnonzero(gap <= radius * _TOLERANCE):
            for sense in (-1.0, 1.0):
                on = at(np.array(point), int(circle), sense)
                pair = (node, on) if node == source else (on, node)
                graph.edge(*pair, Piece(point, point, 0.0))
    _add_arcs(graph, on_circle, corners, radius, arrays, limit)
    return graph.shortest(source, target)


def _add_arcs(graph: _Graph, on_circle: dict[tuple[int, float], list[int]],
              corners: np.ndarray, radius: float, arrays: Sequence[np.ndarray],
              limit: float) -> None:
    """The free arcs between successive tangent points of one sense on each circle."""
    edges = np.concatenate([np.stack([a, np.roll(a, -1, axis=0)], axis=1) for a in arrays])
    arc_tails: list[int] = []
    arc_heads: list[int] = []
    arc_circles: list[int] = []
    arc_first: list[float] = []
    arc_sweep: list[float] = []
    for (circle, sense), nodes in on_circle.items():
        centre = corners[circle]
        angles = np.array([math.atan2(graph.points[n][1] - centre[1],
                                      graph.points[n][0] - centre[0]) for n in nodes])
        order = np.argsort(sense * angles, kind="stable")
        ordered = [nodes[i] for i in order]
        values = angles[order]
        for i, node in enumerate(ordered):
            j = (i + 1) % len(ordered)
            if j == i:
                continue
            turn = ((values[j] - values[i]) * sense) % _TAU  # the angle turned, ≥ 0
            arc_tails.append(node)
            arc_heads.append(ordered[j])
            arc_circles.append(circle)
            # as a counter-clockwise arc: from the tail going +, from the head going −
            arc_first.append(float(values[i] if sense > 0 else values[j]))
            arc_sweep.append(float(turn))
    if not arc_tails:
        return
    centres = corners[np.array(arc_circles)]
    first = np.array(arc_first)
    sweep = np.array(arc_sweep)
    ok = np.ones(len(arc_tails), dtype=bool)
    for chunk in range(0, len(arc_tails), 512):
        part = slice(chunk, chunk + 512)
        ok[part] = _arc_clearance(centres[part], radius, first[part], sweep[part],
                                  edges) >= limit
    for k in np.flatnonzero(ok):
        tail, head = arc_tails[k], arc_heads[k]
        sense = graph.sense[tail]
        centre = (float(centres[k][0]), float(centres[k][1]))
        graph.edge(tail, head, Piece(graph.points[tail], graph.points[head],
                                     radius * float(sweep[k]), centre,
                                     sense * float(sweep[k])))


def _shortest_without_clearance(start: Point, end: Point, polygons: list[shapely.Polygon],
                                arrays: Sequence[np.ndarray]) -> ReferenceRoute | None:
    """With no clearance: the visibility graph of the ends and the convex corners, a segment
    being free unless it runs through the inside of a footprint."""
    points = shapely.points(np.array([start, end]))
    for polygon in polygons:
        if shapely.contains_properly(polygon, points).any():
            return None
    corners = [(float(p[0]), float(p[1])) for a in arrays for p in _convex_corners(a)]
    nodes = [start, end, *dict.fromkeys(corners)]
    graph = _Graph()
    for point in nodes:
        graph.node(point)
    first, second = np.triu_indices(len(nodes), k=1)
    xy = np.array(nodes, dtype=np.float64)
    lines = shapely.linestrings(np.stack([xy[first], xy[second]], axis=1))
    ok = np.ones(len(lines), dtype=bool)
    for polygon in polygons:
        ok &= ~shapely.relate_pattern(lines, polygon, "T********")
    for i, j in zip(first[ok], second[ok], strict=True):
        length = math.dist(nodes[i], nodes[j])
        graph.edge(int(i), int(j), Piece(nodes[i], nodes[j], length))
        graph.edge(int(j), int(i), Piece(nodes[j], nodes[i], length))
    return graph.shortest(0, 1)


def hurdle_shapes(scenario: Scenario) -> HurdleShapes:
    """The footprints and heights of ``scenario``'s hurdles, in order, as floats."""
    return tuple((tuple((float(x), float(y)) for x, y in hurdle.vertices),
                  None if hurdle.height is None else float(hurdle.height))
                 for hurdle in scenario.hurdles)


def reference_route(scenario: Scenario, here: Sequence[float], there: Sequence[float]
                    ) -> ReferenceRoute | None:
    """The exact shortest route for one leg ``here → there`` (each ``[x, y, altitude]``): round
    the hurdles whose top, plus the clearance, is above the leg's lowest point."""
    return _leg_route(hurdle_shapes(scenario), scenario.avoidance.clearance, here, there)


def _leg_route(hurdles: HurdleShapes, clearance: float, here: Sequence[float],
               there: Sequence[float]) -> ReferenceRoute | None:
    lowest = min(here[2], there[2])
    footprints = [vertices for vertices, height in hurdles
                  if height is None or height + clearance > lowest]
    return shortest_route((float(here[0]), float(here[1])), (float(there[0]), float(there[1])),
                          footprints, clearance)


def reference_length(scenario: Scenario) -> float | None:
    """The horizontal length of the shortest route from the first waypoint through every other
    in order that keeps the clearance from the hurdles grown by true circular buffers (None if
    some leg has no way through): the reference of ``path_ratio``.

    It depends on the hurdles' footprints and heights, the clearance and the waypoints only (not
    on the start, which the reference leaves out), and is kept for the last
    ``REFERENCE_CACHE_SIZE`` of those: a sweep flies the same map many times."""
    waypoints = tuple((float(x), float(y), float(altitude))
                      for x, y, altitude in scenario.positions)
    return _reference_length(hurdle_shapes(scenario), float(scenario.avoidance.clearance),
                             waypoints)


REFERENCE_CACHE_SIZE = 128


@functools.lru_cache(maxsize=REFERENCE_CACHE_SIZE)
def _reference_length(hurdles: HurdleShapes, clearance: float,
                      waypoints: tuple[tuple[float, float, float], ...]) -> float | None:
    total = 0.0
    for here, there in itertools.pairwise(waypoints):
        route = _leg_route(hurdles, clearance, here, there)
        if route is None:
            return None
        total += route.length
    return total
