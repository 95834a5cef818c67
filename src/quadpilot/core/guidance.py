"""Guidance between its decisions, inside compiled code: a mission flown tick by tick until the
waypoint follower has something to decide.

The follower (:class:`quadpilot.guidance.waypoints.WaypointFollower`) decides at guidance ticks,
every ``tick`` steps.  At most ticks nothing changes: the set-point goes on along the same leg,
the avoider sees nothing, the vehicle is not yet where it is going.  :func:`fly_ticks` flies those
ticks without returning to Python: before each tick it asks :func:`follower_acts` whether the
follower would do anything at that tick other than fly on, and returns at the first tick where it
would (or at the end of its budget of steps).  The follower then decides in Python at exactly the
tick it would have decided at, with exactly the state it would have had, so that the flight is the
one Python would fly deciding at every tick.

The follower's state that matters between decisions travels in a vector, the *guide*
(``GUIDE_*``), and the hurdles in a packed *map* (:data:`MAP_*` arrays, from
:func:`quadpilot.mission` ``pack_map``): the footprint rings, their tops, and their bounding
boxes.  The same geometry tells, at every step, whether the body touched a hurdle (the block is
then flown again up to that step: the flight ends at the contact) and how near the track came to
the hurdles; both are counted in the guide.

:func:`fly_ticks_batch` flies many missions in one parallel call, each by :func:`fly_ticks`: a
mission flown in a batch is bit for bit the mission flown alone.
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np

from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_parallel
from quadpilot.core.control import LEG_MODE, SETPOINT_SIZE
from quadpilot.core.estimation import POSITION, STARTED
from quadpilot.core.loop import AGG_ON_GROUND, fly_closed_loop, fly_closed_loop_sensing
from quadpilot.core.trajectory import LEG_TIME, segment_position

# The guide: the follower's state between decisions (see WaypointFollower.guide)
GUIDE_LEG = 0  # the leg being flown (SETPOINT_SIZE entries; its LEG_TIME is set per tick)
GUIDE_LEG_STARTED = SETPOINT_SIZE  # when its set-point started moving, s
GUIDE_ARRIVAL = GUIDE_LEG_STARTED + 1  # when the set-point arrives at the leg's end, s
GUIDE_FINISHED = GUIDE_ARRIVAL + 1  # 1: done or failed, hovering until GUIDE_END
GUIDE_END = GUIDE_FINISHED + 1  # when it finished or failed, s
GUIDE_FINAL_HOVER = GUIDE_END + 1  # s
GUIDE_LANDING = GUIDE_FINAL_HOVER + 1  # 1: descending until the ground holds the vehicle
GUIDE_STOPPING = GUIDE_LANDING + 1  # 1: stopping at the avoider's request
GUIDE_HOLD_UNTIL = GUIDE_STOPPING + 1  # s, NaN: not holding
GUIDE_LEG_END = GUIDE_HOLD_UNTIL + 1  # [x, y, altitude] of the leg's end, m
GUIDE_ACCEPTANCE = GUIDE_LEG_END + 3  # the acceptance radius, m
GUIDE_MONITOR = GUIDE_ACCEPTANCE + 1  # MONITOR_*: which avoider watches (with none stopping)
GUIDE_UNTIL_REACHED = GUIDE_MONITOR + 1  # 1: it watches until the vehicle is at the leg's end
GUIDE_LOOKAHEAD = GUIDE_UNTIL_REACHED + 1  # m
GUIDE_CLEARANCE = GUIDE_LOOKAHEAD + 1  # m
GUIDE_BAND = GUIDE_CLEARANCE + 1  # the geometric avoider's band, m
GUIDE_FIRE_BELOW = GUIDE_BAND + 1  # its disarmed threshold, m (NaN: armed at the band)
GUIDE_PREVIOUS = GUIDE_FIRE_BELOW + 1  # the position at the last tick, [x, y, altitude]
GUIDE_HAS_PREVIOUS = GUIDE_PREVIOUS + 3  # 1 once there is one
GUIDE_TICK = GUIDE_HAS_PREVIOUS + 1  # steps per tick
GUIDE_BODY_RADIUS = GUIDE_TICK + 1  # the body's radius for hurdle contacts, m (0: no check)
GUIDE_NEAREST = GUIDE_BODY_RADIUS + 1  # the least clearance to a hurdle so far, m (inf: none)
GUIDE_LAST_TIME = GUIDE_NEAREST + 1  # the leg's time after the last step flown, s
GUIDE_PASSING = GUIDE_LAST_TIME + 1  # 1: a trajectory's segment flown on through its end
GUIDE_ALONG = GUIDE_PASSING + 1  # 1: a trajectory's segment, watched toward its set-point
GUIDE_SIZE = GUIDE_ALONG + 1



class HurdleArrays(NamedTuple):
    """A scenario's hurdles packed for the kernels: ``rings`` (H, V, 2) the footprints' closed
    rings (``sizes[h]`` rows used), ``tops`` (H,) their heights (∞ without one, −∞ for a padding
    entry), ``grown_tops`` (H,) the heights plus the clearance, ``boxes`` (H, 4) the footprints'
    bounds ``(min x, min y, max x, max y)``."""

    rings: np.ndarray
    sizes: np.ndarray
    tops: np.ndarray
    grown_tops: np.ndarray
    boxes: np.ndarray


MONITOR_NONE = 0.0
MONITOR_GEOMETRIC = 1.0
MONITOR_PAPER = 2.0
MONITOR_PYTHON = 3.0  # an avoider of the caller's own: the follower decides at every tick

# The follower's constants (quadpilot.guidance.waypoints has the same ones, from here)
SETTLED_SPEED = 0.1  # m/s
SETTLE_TIME = 3.0  # s
PAPER_THRESHOLD = 3.0  # the paper's eq. 18 band, m

# Why fly_ticks returned
EVENT_BUDGET = 0  # its steps are flown: nothing to decide yet
EVENT_DECIDE = 1  # the follower acts at this tick
EVENT_CONTACT = 2  # the body touched a hurdle (result[RESULT_HURDLE] says which)
EVENT_FAILED = 3  # the kernel stopped the flight (a ground crash or a numerical failure)

RESULT_STEPS = 0  # steps flown
RESULT_STATUS = 1  # the kernel's status (S.STATUS_*)
RESULT_ROWS = 2  # log rows written
RESULT_EVENT = 3
RESULT_HURDLE = 4  # the hurdle touched, or -1
RESULT_TRACK = 5  # rows of the track written (steps + 1 when all went well)
RESULT_SIZE = 6


@jit
def point_segment_squared(px: float, py: float, ax: float, ay: float, bx: float, by: float
                          ) -> float:
    """The squared distance from (px, py) to the segment (ax, ay)–(bx, by)."""
    along_x = bx - ax
    along_y = by - ay
    length2 = along_x * along_x + along_y * along_y
    gap_x = px - ax
    gap_y = py - ay
    if length2 > 0.0:
        fraction = min(max((gap_x * along_x + gap_y * along_y) / length2, 0.0), 1.0)
        gap_x -= fraction * along_x
        gap_y -= fraction * along_y
    return gap_x * gap_x + gap_y * gap_y


@jit
def inside_ring(px: float, py: float, ring: np.ndarray, points: int) -> bool:
    """Whether (px, py) is inside the closed ring (``points`` rows, the last equal to the first),
    by the even-odd rule; a point on the boundary may count either way (its distance is 0)."""
    inside = False
    for k in range(points - 1):
        ax = ring[k, 0]
        ay = ring[k, 1]
        bx = ring[k + 1, 0]
        by = ring[k + 1, 1]
        if (ay > py) != (by > py):
            crossing = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < crossing:
                inside = not inside
    return inside


@jit
def footprint_distance(px: float, py: float, ring: np.ndarray, points: int) -> float:
    """The horizontal distance from (px, py) to a footprint (its closed ring), negative inside."""
    best = math.inf
    for k in range(points - 1):
        best = min(best, point_segment_squared(px, py, ring[k, 0], ring[k, 1], ring[k + 1, 0],
                                               ring[k + 1, 1]))
    distance = math.sqrt(best)
    return -distance if inside_ring(px, py, ring, points) else distance


@jit
def body_distance(x: float, y: float, altitude: float, ring: np.ndarray, points: int,
                  top: float) -> float:
    """The distance from a point to a hurdle's prism (ground to ``top``, ∞ for no top): to the
    footprint beside it (negative inside), to the top's edge or face above it."""
    signed = footprint_distance(x, y, ring, points)
    above = altitude - top
    if above > 0.0:
        return math.hypot(max(signed, 0.0), max(above, 0.0))
    return signed


@jit
def track_clearance(x: float, y: float, altitude: float, rings: np.ndarray, sizes: np.ndarray,
                    tops: np.ndarray, boxes: np.ndarray, nearest: float) -> float:
    """The least of ``nearest`` and the horizontal distances from a point to the hurdles it is
    not above (negative inside one; ∞ with none beside it and ``nearest`` ∞).  A footprint whose
    bounding box is no nearer than ``nearest`` is no nearer itself and is not measured."""
    for h in range(sizes.shape[0]):
        if not altitude < tops[h]:
            continue
        gap_x = max(boxes[h, 0] - x, x - boxes[h, 2], 0.0)
        gap_y = max(boxes[h, 1] - y, y - boxes[h, 3], 0.0)
        if nearest <= 0.0 or gap_x * gap_x + gap_y * gap_y < nearest * nearest:
            nearest = min(nearest, footprint_distance(x, y, rings[h], sizes[h]))
    return nearest


@jit
def sample_clearances(points: np.ndarray, rings: np.ndarray, sizes: np.ndarray,
                      tops: np.ndarray, boxes: np.ndarray, limit: float) -> np.ndarray:
    """For each of ``points`` (n, 3: ``[x, y, altitude]``), the least of ``limit`` and its
    horizontal distance to the hurdles whose ``tops`` it is not above (:func:`track_clearance`)."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = track_clearance(points[i, 0], points[i, 1], points[i, 2], rings, sizes, tops,
                                 boxes, limit)
    return out


@jit
def _segments_cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float,
                    dx: float, dy: float) -> bool:
    """Whether segments a–b and c–d share a point (touching counts)."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
            (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)):
        return True
    # collinear or touching: a point of one on the other
    return (point_segment_squared(cx, cy, ax, ay, bx, by) == 0.0
            or point_segment_squared(dx, dy, ax, ay, bx, by) == 0.0
            or point_segment_squared(ax, ay, cx, cy, dx, dy) == 0.0
            or point_segment_squared(bx, by, cx, cy, dx, dy) == 0.0)


@jit
def segment_distance(ax: float, ay: float, bx: float, by: float, ring: np.ndarray,
                     points: int) -> float:
    """The least distance from the segment a–b (a point when a = b) to a footprint: 0 when they
    meet (the segment crosses the outline or lies inside)."""
    if inside_ring(ax, ay, ring, points) or inside_ring(bx, by, ring, points):
        return 0.0
    best = math.inf
    for k in range(points - 1):
        cx = ring[k, 0]
        cy = ring[k, 1]
        dx = ring[k + 1, 0]
        dy = ring[k + 1, 1]
        if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
            return 0.0
        best = min(best, point_segment_squared(ax, ay, cx, cy, dx, dy),
                   point_segment_squared(bx, by, cx, cy, dx, dy),
                   point_segment_squared(cx, cy, ax, ay, bx, by),
                   point_segment_squared(dx, dy, ax, ay, bx, by))
    return math.sqrt(best)


@jit
def clearance_ahead(ax: float, ay: float, bx: float, by: float, lowest: float,
                    clearance: float, rings: np.ndarray, sizes: np.ndarray,
                    grown_tops: np.ndarray, boxes: np.ndarray) -> float:
    """The least distance from the segment a–b to the footprints of the hurdles that reach above
    ``lowest`` (their top plus the clearance) and whose bounding box comes within the clearance
    of the segment's; ∞ if there is none."""
    low_x = min(ax, bx)
    high_x = max(ax, bx)
    low_y = min(ay, by)
    high_y = max(ay, by)
    best = math.inf
    for h in range(sizes.shape[0]):
        if not grown_tops[h] > lowest:
            continue
        if (boxes[h, 0] - high_x < clearance and low_x - boxes[h, 2] < clearance
                and boxes[h, 1] - high_y < clearance and low_y - boxes[h, 3] < clearance):
            best = min(best, segment_distance(ax, ay, bx, by, rings[h], sizes[h]))
    return best


@jit
def geometric_lookahead(x: float, y: float, end_x: float, end_y: float, lookahead: float
                        ) -> tuple[float, float]:
    """The geometric avoider's look-ahead point: ``lookahead`` toward the leg's end, or the end
    when nearer, or the vehicle's position when it is at the end."""
    ahead_x = end_x - x
    ahead_y = end_y - y
    distance = math.sqrt(ahead_x * ahead_x + ahead_y * ahead_y)
    if distance < 1e-6:
        return x, y
    reach = min(lookahead, distance)
    return x + ahead_x / distance * reach, y + ahead_y / distance * reach


@jit
def paper_lookahead(x: float, y: float, previous_x: float, previous_y: float, distance: float
                    ) -> tuple[bool, float, float]:
    """The paper's look-ahead point (eqs. 16–17), see
    :func:`quadpilot.guidance.avoidance.paper_lookahead`: (found, x, y)."""
    dx = x - previous_x
    dy = y - previous_y
    if math.sqrt(dx * dx + dy * dy) < 1e-9:
        return False, 0.0, 0.0
    if abs(dx) < 1e-12:
        return True, x, y + (distance if dy >= 0.0 else -distance)
    gradient = dy / dx
    step = distance / math.sqrt(gradient * gradient + 1.0)
    xn = x + (step if dx >= 0.0 else -step)
    return True, xn, gradient * (xn - x) + y


@jit
def paper_detect(x: float, y: float, rings: np.ndarray, sizes: np.ndarray, held: np.ndarray,
                 threshold: float) -> int:
    """The paper's eq. 18 for the hurdles not ``held``: the first flagged, or -1."""
    for h in range(sizes.shape[0]):
        if held[h] != 0.0:
            continue
        ring = rings[h]
        for k in range(sizes[h] - 1):
            x1 = ring[k, 0]
            y1 = ring[k, 1]
            x2 = ring[k + 1, 0]
            y2 = ring[k + 1, 1]
            if abs(x2 - x1) < 1e-12:
                residual = x - x1
            else:
                gradient = (y2 - y1) / (x2 - x1)
                intercept = y1 - gradient * x1
                residual = y - gradient * x - intercept
            if abs(residual) < threshold:
                return h
    return -1


@jit
def distance3(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> float:
    """The distance between two points, m (the follower measures with this too)."""
    dx = ax - bx
    dy = ay - by
    dz = az - bz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@jit
def follower_acts(guide: np.ndarray, held: np.ndarray, now: float, dt: float, x: float,
                  y: float, altitude: float, on_ground: bool, rings: np.ndarray,
                  sizes: np.ndarray, grown_tops: np.ndarray, boxes: np.ndarray) -> bool:
    """Whether the follower, asked at ``now`` with the vehicle (as guidance sees it) at
    ``(x, y, altitude)``, would do anything but fly on along its leg: the mirror of
    ``WaypointFollower.decide``.  When it would not, the guide is brought to the state the
    follower would be in after the tick (its previous position, the geometric avoider's
    threshold); when it would, the guide is left as it was, for the follower to decide."""
    if guide[GUIDE_HAS_PREVIOUS] != 0.0:
        previous_x = guide[GUIDE_PREVIOUS]
        previous_y = guide[GUIDE_PREVIOUS + 1]
        previous_altitude = guide[GUIDE_PREVIOUS + 2]
    else:
        previous_x = x
        previous_y = y
        previous_altitude = altitude
    fire_below = guide[GUIDE_FIRE_BELOW]
    if guide[GUIDE_FINISHED] != 0.0:
        if now >= guide[GUIDE_END] + guide[GUIDE_FINAL_HOVER] - 0.5 * dt:
            return True
    elif guide[GUIDE_LANDING] != 0.0:
        if on_ground:
            return True
    else:
        end_x = guide[GUIDE_LEG_END]
        end_y = guide[GUIDE_LEG_END + 1]
        end_altitude = guide[GUIDE_LEG_END + 2]
        acceptance = guide[GUIDE_ACCEPTANCE]
        arrived = now >= guide[GUIDE_ARRIVAL] - 0.5 * dt
        if arrived and guide[GUIDE_PASSING] != 0.0 and guide[GUIDE_STOPPING] == 0.0:
            return True  # on into the next segment
        monitor = guide[GUIDE_MONITOR]
        away = distance3(x, y, altitude, end_x, end_y, end_altitude)
        watching = not arrived or (guide[GUIDE_UNTIL_REACHED] != 0.0 and away > acceptance)
        if monitor != MONITOR_NONE and guide[GUIDE_STOPPING] == 0.0 and watching:
            if monitor == MONITOR_PYTHON:
                return True
            if monitor == MONITOR_GEOMETRIC:
                toward_x = end_x
                toward_y = end_y
                toward_altitude = end_altitude
                if guide[GUIDE_ALONG] != 0.0:  # toward the segment's set-point now
                    toward_x, toward_y, toward_z = segment_position(
                        guide[GUIDE_LEG : GUIDE_LEG + SETPOINT_SIZE],
                        now - guide[GUIDE_LEG_STARTED])
                    toward_altitude = -toward_z
                point_x, point_y = geometric_lookahead(x, y, toward_x, toward_y,
                                                       guide[GUIDE_LOOKAHEAD])
                clearance = guide[GUIDE_CLEARANCE]
                nearest = clearance_ahead(x, y, point_x, point_y,
                                          min(altitude, toward_altitude), clearance, rings,
                                          sizes, grown_tops, boxes)
                if nearest >= clearance:
                    fire_below = math.nan
                elif nearest < (guide[GUIDE_BAND] if math.isnan(fire_below) else fire_below):
                    return True
            else:
                found, point_x, point_y = paper_lookahead(x, y, previous_x, previous_y,
                                                          guide[GUIDE_LOOKAHEAD])
                if found and paper_detect(point_x, point_y, rings, sizes, held,
                                          PAPER_THRESHOLD) >= 0:
                    return True
        if arrived:
            if guide[GUIDE_STOPPING] != 0.0:
                speed = distance3(x, y, altitude, previous_x, previous_y,
                                  previous_altitude) / (guide[GUIDE_TICK] * dt)
                if not (speed > SETTLED_SPEED
                        and now < guide[GUIDE_ARRIVAL] + SETTLE_TIME - 0.5 * dt):
                    return True
            elif away <= acceptance:
                hold_until = guide[GUIDE_HOLD_UNTIL]
                if math.isnan(hold_until) or now >= hold_until - 0.5 * dt:
                    return True
    guide[GUIDE_PREVIOUS] = x
    guide[GUIDE_PREVIOUS + 1] = y
    guide[GUIDE_PREVIOUS + 2] = altitude
    guide[GUIDE_HAS_PREVIOUS] = 1.0
    guide[GUIDE_FIRE_BELOW] = fire_below
    return False


@jit
def seen_position(state: np.ndarray, params: np.ndarray, sensing: np.ndarray
                  ) -> tuple[float, float, float]:
    """Where guidance sees the vehicle, ``[x, y, altitude]``: the estimator's position once it
    has started, else the true one (``Simulation.estimate``)."""
    if (sensing.shape[0] > 0 and params[P.ESTIMATOR] != P.ESTIMATOR_IDEAL
            and sensing[STARTED] != 0.0):
        return sensing[POSITION], sensing[POSITION + 1], -sensing[POSITION + 2]
    return state[S.X], state[S.Y], -state[S.Z]


@jit
def first_contact(track: np.ndarray, rows: int, radius: float, rings: np.ndarray,
                  sizes: np.ndarray, tops: np.ndarray, boxes: np.ndarray) -> tuple[int, int]:
    """The first row of ``track`` (``[x, y, altitude]``) at which a body of ``radius`` touches a
    hurdle's prism, and which hurdle: (row, hurdle), or (-1, -1)."""
    for row in range(rows):
        hurdle = hurdle_touched(track[row, 0], track[row, 1], track[row, 2], radius, rings,
                                sizes, tops, boxes)
        if hurdle >= 0:
            return row, hurdle
    return -1, -1


@jit
def hurdle_touched(x: float, y: float, altitude: float, radius: float, rings: np.ndarray,
                   sizes: np.ndarray, tops: np.ndarray, boxes: np.ndarray) -> int:
    """The first hurdle whose prism a body of ``radius`` at ``[x, y, altitude]`` touches, or
    -1."""
    for h in range(sizes.shape[0]):
        if (boxes[h, 0] - x >= radius or x - boxes[h, 2] >= radius
                or boxes[h, 1] - y >= radius or y - boxes[h, 3] >= radius
                or altitude - tops[h] >= radius):
            continue  # its box is a radius away or more: so is the prism
        if body_distance(x, y, altitude, rings[h], sizes[h], tops[h]) < radius:
            return h
    return -1


def _ticks(sensing: bool) -> Callable[..., None]:
    """:func:`fly_ticks`, compiled for the loop with sensors (``sensing``) or without.  Only the
    flag is captured, never a compiled function: numba keys its cache by the captured values,
    and a function's key changes from process to process."""

    @jit
    def fly_ticks(
        state: np.ndarray, steps: int, dt: float, params: np.ndarray, gains: np.ndarray,
        memory: np.ndarray, air: np.ndarray, memory_sensing: np.ndarray, budget: int,
        every: int, guide: np.ndarray, held: np.ndarray, rings: np.ndarray, sizes: np.ndarray,
        tops: np.ndarray, grown_tops: np.ndarray, boxes: np.ndarray, states: np.ndarray,
        references: np.ndarray, inputs: np.ndarray, rotor_commands: np.ndarray,
        saturated: np.ndarray, winds: np.ndarray, estimates: np.ndarray, samples: np.ndarray,
        track: np.ndarray, aggregates: np.ndarray, final: np.ndarray, result: np.ndarray,
    ) -> None:
        """Fly from ``state`` (20 entries, at step ``steps`` of the flight) along the guide's leg,
        one guidance tick (``guide[GUIDE_TICK]`` steps) at a time, for at most ``budget`` steps,
        stopping before the first tick at which the follower acts (:func:`follower_acts`; the
        first tick is the follower's own, decided already).  Each tick is one call of the closed
        loop (:func:`quadpilot.core.loop.fly_closed_loop`), with the leg's time
        ``steps·dt − leg_started`` at its first step, as a decision at that tick gives it.

        The log goes to ``states`` and the other log arrays from their first row (one row every
        ``every`` steps of the flight), ``track`` gets ``[x, y, altitude]`` at every step flown
        (``budget + 1`` rows at most).  After each tick the body is checked against the hurdles
        at every step (``guide[GUIDE_BODY_RADIUS]`` > 0): at a contact the tick is flown again
        from its start up to the contact only, and the flight stops there (``EVENT_CONTACT``).
        ``guide[GUIDE_NEAREST]`` keeps the least clearance of the track to the hurdles.

        The state after the last step flown is left in ``final``; ``result`` gets
        ``RESULT_*``.  The memories (``memory``, ``air``, ``memory_sensing``, ``aggregates``)
        are advanced in place.  On a kernel failure (``EVENT_FAILED``) ``final`` holds the
        offending state, as the closed loop leaves it."""
        closed_loop = fly_closed_loop_sensing if sensing else fly_closed_loop
        size = state.shape[0]
        tick = int(guide[GUIDE_TICK])
        radius = guide[GUIDE_BODY_RADIUS]
        setpoint = np.empty((1, SETPOINT_SIZE))
        for k in range(SETPOINT_SIZE):
            setpoint[0, k] = guide[GUIDE_LEG + k]
        current = state.copy()
        saved_memory = memory.copy()
        saved_air = air.copy()
        saved_sensing = memory_sensing.copy()
        saved_aggregates = aggregates.copy()
        block_final = np.empty(size)
        flown = 0
        rows = 0
        result[RESULT_EVENT] = EVENT_BUDGET
        result[RESULT_HURDLE] = -1
        result[RESULT_STATUS] = S.STATUS_OK
        while flown < budget:
            now = (steps + flown) * dt
            if flown > 0:
                x, y, altitude = seen_position(current, params, memory_sensing)
                if follower_acts(guide, held, now, dt, x, y, altitude,
                                 aggregates[AGG_ON_GROUND] != 0.0, rings, sizes, grown_tops,
                                 boxes):
                    result[RESULT_EVENT] = EVENT_DECIDE
                    break
            n = min(tick, budget - flown)
            setpoint[0, LEG_TIME] = now - guide[GUIDE_LEG_STARTED]
            if radius > 0.0:
                saved_memory[:] = memory
                saved_air[:] = air
                saved_sensing[:] = memory_sensing
                saved_aggregates[:] = aggregates
            phase = (steps + flown) % every
            done, status, logged = closed_loop(
                current, setpoint, LEG_MODE, dt, params, gains, memory, air, memory_sensing, n,
                every, phase, states[rows:], references[rows:], inputs[rows:],
                rotor_commands[rows:], saturated[rows:], winds[rows:], estimates[rows:],
                samples[rows:], track[flown:], aggregates, block_final)
            track_rows = n + 1 if status == S.STATUS_OK else done
            if status == S.STATUS_CRASHED:  # the contact with the ground is a row of the track
                track[flown + done, 0] = block_final[S.X]
                track[flown + done, 1] = block_final[S.Y]
                track[flown + done, 2] = -block_final[S.Z]
                track_rows = done + 1
            touched = -1
            hurdle = -1
            if radius > 0.0:
                touched, hurdle = first_contact(track[flown:], track_rows, radius, rings, sizes,
                                                tops, boxes)
            if touched >= 0:
                # fly the tick again from its start, up to the contact only
                memory[:] = saved_memory
                air[:] = saved_air
                memory_sensing[:] = saved_sensing
                aggregates[:] = saved_aggregates
                done = touched
                logged = 0
                status = S.STATUS_OK
                if touched > 0:
                    done, status, logged = closed_loop(
                        current, setpoint, LEG_MODE, dt, params, gains, memory, air,
                        memory_sensing, touched, every, phase, states[rows:], references[rows:],
                        inputs[rows:], rotor_commands[rows:], saturated[rows:], winds[rows:],
                        estimates[rows:], samples[rows:], track[flown:], aggregates,
                        block_final)
                else:
                    for j in range(size):
                        block_final[j] = current[j]
                track_rows = touched + 1
            for row in range(track_rows):
                guide[GUIDE_NEAREST] = track_clearance(
                    track[flown + row, 0], track[flown + row, 1], track[flown + row, 2], rings,
                    sizes, tops, boxes, guide[GUIDE_NEAREST])
            rows += logged
            guide[GUIDE_LAST_TIME] = setpoint[0, LEG_TIME] + done * dt
            if status != S.STATUS_OK:
                flown += done
                result[RESULT_STATUS] = status
                result[RESULT_EVENT] = EVENT_FAILED
                for j in range(size):
                    final[j] = block_final[j]
                result[RESULT_STEPS] = flown
                result[RESULT_ROWS] = rows
                result[RESULT_TRACK] = flown + 1 if status == S.STATUS_CRASHED else flown
                return
            flown += done
            for j in range(size):
                current[j] = block_final[j]
            if touched >= 0:
                result[RESULT_EVENT] = EVENT_CONTACT
                result[RESULT_HURDLE] = hurdle
                break
        for j in range(size):
            final[j] = current[j]
        result[RESULT_STEPS] = flown
        result[RESULT_ROWS] = rows
        result[RESULT_TRACK] = flown + 1

    return fly_ticks


fly_ticks = _ticks(False)
fly_ticks_sensing = _ticks(True)


def _ticks_batch(sensing: bool) -> Callable[..., None]:
    """:func:`fly_ticks_batch`, compiled for the loop with sensors (``sensing``) or without (only
    the flag is captured, as in :func:`_ticks`)."""

    @jit_parallel
    def fly_ticks_batch(
        states0: np.ndarray, steps: np.ndarray, dts: np.ndarray, params: np.ndarray,
        gains: np.ndarray, memory: np.ndarray, air: np.ndarray, memory_sensing: np.ndarray,
        budgets: np.ndarray, every: int, guides: np.ndarray, held: np.ndarray,
        rings: np.ndarray, sizes: np.ndarray, tops: np.ndarray, grown_tops: np.ndarray,
        boxes: np.ndarray, log_states: np.ndarray, log_references: np.ndarray,
        log_inputs: np.ndarray, log_rotors: np.ndarray, log_saturated: np.ndarray,
        log_winds: np.ndarray, log_estimates: np.ndarray, log_samples: np.ndarray,
        tracks: np.ndarray, aggregates: np.ndarray, final: np.ndarray, result: np.ndarray,
    ) -> None:
        """Mission j flown by :func:`fly_ticks` from row j of every argument, the missions spread
        over the cores (the log arrays are scratch: a batch keeps no log)."""
        ticks = fly_ticks_sensing if sensing else fly_ticks
        for j in numba.prange(states0.shape[0]):
            ticks(states0[j], steps[j], dts[j], params[j], gains[j], memory[j], air[j],
                  memory_sensing[j], budgets[j], every, guides[j], held[j], rings[j], sizes[j],
                  tops[j], grown_tops[j], boxes[j], log_states[j], log_references[j],
                  log_inputs[j], log_rotors[j], log_saturated[j], log_winds[j],
                  log_estimates[j], log_samples[j], tracks[j], aggregates[j], final[j],
                  result[j])

    return fly_ticks_batch


fly_ticks_batch = _ticks_batch(False)
fly_ticks_batch_sensing = _ticks_batch(True)


@jit
def _leg_squared(px: float, py: float, pz: float, legs: np.ndarray, leg: int) -> float:
    """The squared distance from a point to segment ``leg`` of ``legs`` ((n, 2, 3))."""
    ax: float = legs[leg, 0, 0]
    ay: float = legs[leg, 0, 1]
    az: float = legs[leg, 0, 2]
    along_x = legs[leg, 1, 0] - ax
    along_y = legs[leg, 1, 1] - ay
    along_z = legs[leg, 1, 2] - az
    length2 = along_x * along_x + along_y * along_y + along_z * along_z
    gap_x = px - ax
    gap_y = py - ay
    gap_z = pz - az
    if length2 > 0.0:
        fraction = min(max((gap_x * along_x + gap_y * along_y + gap_z * along_z) / length2,
                           0.0), 1.0)
        gap_x -= fraction * along_x
        gap_y -= fraction * along_y
        gap_z -= fraction * along_z
    return gap_x * gap_x + gap_y * gap_y + gap_z * gap_z


CROSS_TRACK_CHUNK = 64  # rows measured together against the legs that can be nearest


@jit
def cross_track(track: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """Per row of ``track`` (``[x, y, altitude]``), the 3-D distance to the nearest of ``legs``
    ((n, 2, 3): start and end, m).

    Rows are taken a chunk at a time: a leg whose distance from the chunk's bounding box centre,
    less the box's half diagonal, exceeds another leg's distance from the centre plus the half
    diagonal is nearer to none of the chunk's rows and is left out (the triangle inequality);
    the rows are measured exactly against the others."""
    rows = track.shape[0]
    count = legs.shape[0]
    out = np.empty(rows)
    lower = np.empty(count)
    for first in range(0, rows, CROSS_TRACK_CHUNK):
        last = min(first + CROSS_TRACK_CHUNK, rows)
        low_x = high_x = track[first, 0]
        low_y = high_y = track[first, 1]
        low_z = high_z = track[first, 2]
        for row in range(first + 1, last):
            low_x = min(low_x, track[row, 0])
            high_x = max(high_x, track[row, 0])
            low_y = min(low_y, track[row, 1])
            high_y = max(high_y, track[row, 1])
            low_z = min(low_z, track[row, 2])
            high_z = max(high_z, track[row, 2])
        centre_x = 0.5 * (low_x + high_x)
        centre_y = 0.5 * (low_y + high_y)
        centre_z = 0.5 * (low_z + high_z)
        # a margin over the half diagonal, so that rounding cannot leave out a nearest leg
        reach = 0.5 * math.sqrt((high_x - low_x) ** 2 + (high_y - low_y) ** 2
                                + (high_z - low_z) ** 2) * (1.0 + 1e-9) + 1e-9
        bound = math.inf
        for leg in range(count):
            distance = math.sqrt(_leg_squared(centre_x, centre_y, centre_z, legs, leg))
            lower[leg] = distance - reach
            bound = min(bound, distance + reach)
        for row in range(first, last):
            px = track[row, 0]
            py = track[row, 1]
            pz = track[row, 2]
            best = math.inf
            for leg in range(count):
                if lower[leg] <= bound:
                    best = min(best, _leg_squared(px, py, pz, legs, leg))
            out[row] = math.sqrt(best)
    return out


@jit
def path_length(track: np.ndarray, first: int, last: int, columns: int) -> float:
    """The length of the polyline through rows ``first .. last - 1`` of ``track``, in its first
    ``columns`` coordinates, m."""
    total = 0.0
    for row in range(first + 1, last):
        squared = 0.0
        for k in range(columns):
            step: float = track[row, k] - track[row - 1, k]
            squared += step * step
        total += math.sqrt(squared)
    return total
