"""The physics of reinforcement-learning environments (:mod:`quadpilot.envs`): each environment's
vehicle flown for a number of physics steps with its action held (rotor speeds, or thrust and
body rates or attitude and thrust flown by a controller's inner loop every physics step), what
it observes afterwards and how the step is judged, in one compiled call for one environment or,
spread over the cores, for many.  A vector of environments runs the very function a single one
does, so the two agree bit for bit by construction.

Every environment has a sequence of targets (one for Hover) and the index of the current one;
a target counts reached when the vehicle comes within ``SETTING_RADIUS`` of it at any physics
step (never, with radius 0), and reaching the last ends the episode a success.  Hurdles
(prisms on polygons, as the guidance's arrays hold them: none for Hover and Waypoints) end it
when the body touches one, and a horizontal range sensor reads the distance to them along
beams spread evenly around the vehicle's heading.  Why an episode ended is kept too
(``ENDING_*``).
With sensors (``SETTING_SENSED``), the sensors are sampled and the estimate advanced every
physics step (:func:`quadpilot.core.estimation.sense_and_estimate`): the observation and the
attitude and rate actions read the estimate, while the reward, the endings and the range sensor
are of the true state (but an estimate that stops being finite ends the episode too).

Observation layout (:func:`observation_size`): with the rotation-matrix attitude
  0–2   the current target's position minus the vehicle's, m, as [north, east, up]
  3–5   the vehicle's velocity, m/s, as [north, east, up]
  6–14  the attitude: the rotation matrix from body FRD to NED, row by row (or 6–9 its
        quaternion [w, x, y, z], everything after then 5 entries earlier)
  15–17 the body rates p, q, r, rad/s
  18–21 the last action (4 entries, as clipped)
  then  for each of the ``SETTING_LOOKAHEAD`` targets after the current one (the last one
        repeated past the end), its position minus the vehicle's, m, [north, east, up]
  then  ``SETTING_BEAMS`` range readings, m: beam k at the heading plus 2πk/beams
        (clockwise seen from above, as headings are), the distance to the nearest hurdle
        side the beam meets at the vehicle's altitude, ``SETTING_RANGE`` if none within it
"""

import math

import numba
import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_parallel
from quadpilot.core.control import ATTITUDE_MODE, SETPOINT_SIZE, actuate, control
from quadpilot.core.dynamics import attitude_matrix, density_ratio, state_ned_velocity
from quadpilot.core.estimation import sense_and_estimate
from quadpilot.core.guidance import hurdle_touched
from quadpilot.core.loop import (
    AGG_ON_GROUND,
    AGG_TOUCHDOWNS,
    clip_rotor_command,
    step,
    tilt_cosine,
)

ACTION_SIZE = 4
BASE_OBSERVATION_SIZE = 3 + 3 + 9 + 3 + ACTION_SIZE  # before the further targets and ranges
QUATERNION_SHORTER = 5  # the quaternion's 4 entries in place of the matrix's 9

# The reward's weights, in this order in the ``weights`` array
REWARD_TERMS = ("alive", "position", "velocity", "rates", "action", "termination", "progress",
                "waypoint")
# The options of :func:`step_one`, in this order in the ``settings`` array
SETTING_HOVER = 0  # the hover rotor speed, rad/s (action 0)
SETTING_SPEED_UP = 1  # rotor speed added at action 1, rad/s
SETTING_SPEED_DOWN = 2  # rotor speed taken away at action −1, rad/s
SETTING_ARENA = 3  # the largest distance from the current target, m
SETTING_TILT_COSINE = 4  # cos of the largest tilt
SETTING_MAX_STEPS = 5  # steps before truncation
SETTING_HOVER_THRUST = 6  # the collective thrust at thrust action 0 (the weight), N
SETTING_THRUST_UP = 7  # thrust added at thrust action 1, N
SETTING_MAX_ANGLE = 8  # roll and pitch at attitude action ±1, rad
SETTING_MAX_RATE = 9  # body rate at rate action ±1, rad/s
SETTING_RADIUS = 10  # a target is reached within this distance, m (0: never)
SETTING_LOOKAHEAD = 11  # targets after the current one in the observation
SETTING_BEAMS = 12  # range readings in the observation
SETTING_RANGE = 13  # the range sensor's reach, m
SETTING_SENSED = 14  # 1: the sensors are sampled and the estimate observed
SETTING_SIZE = 15

# What an action is
ACTION_ROTOR_SPEEDS = 0  # four normalised rotor speeds
ACTION_THRUST_RATES = 1  # [collective thrust, p, q, r]
ACTION_ATTITUDE = 2  # [roll, pitch, yaw, collective thrust]

# Why an episode ended (``ENDINGS`` names them): still flying, every target reached, the time
# limit, a crash on the ground (the kernel's), a touch of the ground, a hurdle touched, beyond
# the arena, beyond the tilt limit, numbers (or the estimate) no longer finite
ENDING_FLYING = 0
ENDING_SUCCESS = 1
ENDING_TIME_LIMIT = 2
ENDING_CRASHED = 3
ENDING_GROUND = 4
ENDING_HURDLE = 5
ENDING_ARENA = 6
ENDING_TILT = 7
ENDING_FAILED = 8
ENDINGS = ("flying", "success", "time_limit", "crashed", "ground", "hurdle", "arena", "tilt",
           "failed")

# How far past its ends (a fraction of its length) a hurdle's side meets a range beam
CORNER_SLACK = 1e-9

# The status of a step whose body touched a hurdle (after the kernel's own STATUS_* codes)
STATUS_HURDLE = 4


def observation_size(quaternion: bool, lookahead: int, beams: int) -> int:
    """The observation's length (see the module's layout)."""
    return (BASE_OBSERVATION_SIZE - (QUATERNION_SHORTER if quaternion else 0) + 3 * lookahead
            + beams)


@jit
def fly_commanded(state: np.ndarray, seen: np.ndarray, action: np.ndarray, mode: int,
                  settings: np.ndarray, params: np.ndarray, gains: np.ndarray,
                  memory: np.ndarray, air: np.ndarray, aggregates: np.ndarray,
                  sensing: np.ndarray, rings: np.ndarray, sizes: np.ndarray, tops: np.ndarray,
                  boxes: np.ndarray, substeps: int, dt: float, target: np.ndarray
                  ) -> tuple[int, float]:
    """Fly ``state`` (20 entries, in place) for ``substeps`` steps of ``dt`` with the normalised
    ``action`` (each entry in [−1, 1]) held, as ``mode`` reads it (:data:`ACTION_ROTOR_SPEEDS`,
    :data:`ACTION_THRUST_RATES`, :data:`ACTION_ATTITUDE`); returns the status of the first step
    that is not ``STATUS_OK`` (the state is then the offending one, for a crash the contact;
    :data:`STATUS_HURDLE` for a body touching a hurdle) or ``STATUS_OK``, and the least true
    distance to ``target`` ([x north, y east, altitude] m) over the physics steps flown (∞ if
    targets are never reached, ``settings[SETTING_RADIUS]`` 0).  ``memory`` is the
    controller's, carried from step to step.  With ``settings[SETTING_SENSED]``, the sensors'
    and estimator's memory ``sensing`` is advanced at every new state and the estimate, which
    the controller reads, kept in ``seen``."""
    size = state.shape[0]
    sensed = settings[SETTING_SENSED] != 0.0
    view = seen if sensed else state
    radius = params[P.BODY_RADIUS]
    reaching = settings[SETTING_RADIUS] > 0.0
    closest = math.inf
    spare = np.empty(size)
    work = np.empty((5, size))
    command = np.empty(4)
    clipped = np.empty(4)
    inputs = np.empty(4)
    references = np.empty(6)
    setpoint = np.zeros(SETPOINT_SIZE)
    thrust = 0.0
    if mode == ACTION_ROTOR_SPEEDS:
        for k in range(4):
            clipped[k] = _scaled(action[k], settings[SETTING_HOVER],
                                 settings[SETTING_SPEED_UP], settings[SETTING_SPEED_DOWN])
        clip_rotor_command(clipped, params, command)
    elif mode == ACTION_ATTITUDE:  # [roll, pitch, yaw, thrust] through the controller's law
        setpoint[0] = action[0] * settings[SETTING_MAX_ANGLE]
        setpoint[1] = action[1] * settings[SETTING_MAX_ANGLE]
        setpoint[2] = action[2] * math.pi
        setpoint[3] = _thrust(action[3], settings)
    elif mode == ACTION_THRUST_RATES:  # [thrust, p, q, r]
        thrust = _thrust(action[0], settings)
    for _ in range(substeps):
        if mode == ACTION_ATTITUDE:
            control(view, setpoint, ATTITUDE_MODE, params, gains, memory, references, inputs,
                    command)
        elif mode == ACTION_THRUST_RATES:  # [thrust, p, q, r]: the inner loop's rate terms
            ratio = density_ratio(params, view[S.Z])
            rate = settings[SETTING_MAX_RATE]
            actuate(thrust, gains[G.ROLL_KD] * (action[1] * rate - view[6]),
                    gains[G.PITCH_KD] * (action[2] * rate - view[7]),
                    gains[G.YAW_KD] * (action[3] * rate - view[8]), False, params, gains,
                    params[P.THRUST_COEFFICIENT] * ratio, params[P.ARM_LENGTH],
                    params[P.DRAG_COEFFICIENT] * ratio, inputs, command)
        status = step(state, command, False, dt, params, air, spare, work, aggregates)[0]
        state[:] = spare
        if status != S.STATUS_OK:
            return status, closest
        if sizes.shape[0] > 0 and hurdle_touched(state[S.X], state[S.Y], -state[S.Z], radius,
                                                 rings, sizes, tops, boxes) >= 0:
            return STATUS_HURDLE, closest
        if reaching:
            closest = min(closest, _distance(state, target))
        if sensed:
            sense_and_estimate(state, params, sensing, dt, seen)
    return S.STATUS_OK, closest


@jit
def _scaled(value: float, middle: float, up: float, down: float) -> float:
    """``middle`` at 0, ``middle + up`` at 1, ``middle − down`` at −1, linear either side."""
    return middle + value * up if value >= 0.0 else middle + value * down


@jit
def _thrust(value: float, settings: np.ndarray) -> float:
    """The collective thrust (N) a normalised thrust action asks for: the nominal vehicle's
    weight at 0, its rotors' most at 1, none at −1."""
    hover = settings[SETTING_HOVER_THRUST]
    return _scaled(value, hover, settings[SETTING_THRUST_UP], hover)


@jit
def beam_range(x: float, y: float, direction_x: float, direction_y: float, altitude: float,
               reach: float, rings: np.ndarray, sizes: np.ndarray, tops: np.ndarray,
               boxes: np.ndarray) -> float:
    """The distance from (x, y) along the unit direction to the nearest side of a hurdle whose
    top is above ``altitude``, ``reach`` if none is nearer (from inside a footprint, to where
    the beam leaves it).  A beam through a corner meets both sides there: each side is taken
    to reach :data:`CORNER_SLACK` of its length past its ends, so that rounding cannot let a
    beam slip between them."""
    best = reach
    for h in range(sizes.shape[0]):
        if not altitude < tops[h]:
            continue
        # the box farther than the best so far: so is every side in it
        gap_x = max(boxes[h, 0] - x, x - boxes[h, 2], 0.0)
        gap_y = max(boxes[h, 1] - y, y - boxes[h, 3], 0.0)
        if gap_x * gap_x + gap_y * gap_y >= best * best:
            continue
        ring = rings[h]
        for k in range(sizes[h] - 1):
            ax = ring[k, 0]
            ay = ring[k, 1]
            side_x = ring[k + 1, 0] - ax
            side_y = ring[k + 1, 1] - ay
            # x + t·d = a + s·side: t and s by Cramer's rule
            denominator = direction_x * side_y - direction_y * side_x
            if denominator == 0.0:  # parallel: its ends are met by the sides beside it
                continue
            gap_ax = ax - x
            gap_ay = ay - y
            t = (gap_ax * side_y - gap_ay * side_x) / denominator
            s = (gap_ax * direction_y - gap_ay * direction_x) / denominator
            if 0.0 <= t < best and -CORNER_SLACK <= s <= 1.0 + CORNER_SLACK:
                best = t
    return best


@jit
def observe(view: np.ndarray, state: np.ndarray, targets: np.ndarray, current: int,
            last_action: np.ndarray, quaternion: bool, settings: np.ndarray, rings: np.ndarray,
            sizes: np.ndarray, tops: np.ndarray, boxes: np.ndarray, out: np.ndarray) -> None:
    """The observation (see the module's layout) into ``out``: of the state ``view`` (the true
    ``state`` or its estimate), the range readings of the true ``state``; ``targets`` (n, 3)
    are [x north, y east, altitude] m, ``current`` the index of the current one (n, past
    the last, reads as the last)."""
    last = targets.shape[0] - 1
    index = min(current, last)
    out[0] = targets[index, 0] - view[S.X]
    out[1] = targets[index, 1] - view[S.Y]
    out[2] = targets[index, 2] + view[S.Z]
    north, east, down = state_ned_velocity(view)
    out[3] = north
    out[4] = east
    out[5] = -down
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = attitude_matrix(view)  # body → NED
    if quaternion:
        for k in range(4):
            out[6 + k] = view[S.QUATERNION + k]
        at = 10
    else:
        out[6] = r00
        out[7] = r01
        out[8] = r02
        out[9] = r10
        out[10] = r11
        out[11] = r12
        out[12] = r20
        out[13] = r21
        out[14] = r22
        at = 15
    out[at] = view[6]
    out[at + 1] = view[7]
    out[at + 2] = view[8]
    for k in range(ACTION_SIZE):
        out[at + 3 + k] = last_action[k]
    at += 3 + ACTION_SIZE
    for ahead in range(1, int(settings[SETTING_LOOKAHEAD]) + 1):
        later = min(index + ahead, last)
        out[at] = targets[later, 0] - view[S.X]
        out[at + 1] = targets[later, 1] - view[S.Y]
        out[at + 2] = targets[later, 2] + view[S.Z]
        at += 3
    beams = int(settings[SETTING_BEAMS])
    if beams > 0:  # of the true pose: the sensor sees the world, not the estimate
        t00, _, _, t10, _, _, _, _, _ = attitude_matrix(state)
        heading = math.atan2(t10, t00)
        for k in range(beams):
            angle = heading + 2.0 * math.pi * k / beams
            out[at + k] = beam_range(state[S.X], state[S.Y], math.cos(angle), math.sin(angle),
                                     -state[S.Z], settings[SETTING_RANGE], rings, sizes, tops,
                                     boxes)


@jit
def _distance(state: np.ndarray, target: np.ndarray) -> float:
    """The true distance from the vehicle to ``target`` ([x north, y east, altitude] m), m."""
    return math.sqrt((target[0] - state[S.X]) ** 2 + (target[1] - state[S.Y]) ** 2
                     + (target[2] + state[S.Z]) ** 2)


@jit
def target_distance(state: np.ndarray, targets: np.ndarray, current: int) -> float:
    """The true distance from the vehicle to target ``current`` (the last, past it), m."""
    return _distance(state, targets[min(current, targets.shape[0] - 1)])


@jit
def route_left(state: np.ndarray, targets: np.ndarray, current: int) -> float:
    """The length of the route still to fly: to target ``current``, then from target to target
    to the last (past the last: the distance to it), m.  The progress reward is its decrease,
    so that over an episode it sums to the route's length at the start less at the end,
    wherever the targets were reached from."""
    left = target_distance(state, targets, current)
    for k in range(current, targets.shape[0] - 1):
        left += math.sqrt((targets[k + 1, 0] - targets[k, 0]) ** 2
                          + (targets[k + 1, 1] - targets[k, 1]) ** 2
                          + (targets[k + 1, 2] - targets[k, 2]) ** 2)
    return left


@jit
def judge(state: np.ndarray, observation: np.ndarray, action: np.ndarray,
          aggregates: np.ndarray, status: int, steps: int, targets: np.ndarray, current: int,
          before: float, closest: float, weights: np.ndarray, settings: np.ndarray
          ) -> tuple[float, bool, bool, int, int]:
    """The reward, terminated and truncated of a step that ended in the true ``state``, the
    index of the current target after it (the number of targets once the last is reached: the
    episode then ends a success) and why the episode ended (``ENDING_*``).  ``before`` is
    :func:`route_left` before the step, and ``closest`` the least distance to the current
    target during it: within the radius, the target is reached."""
    error = target_distance(state, targets, current)
    north, east, down = state_ned_velocity(state)
    speed = math.sqrt(north * north + east * east + down * down)
    rates = math.sqrt(state[6] ** 2 + state[7] ** 2 + state[8] ** 2)
    effort = 0.0
    for k in range(action.shape[0]):
        effort += action[k] * action[k]
    finite = math.isfinite(error)
    for k in range(observation.shape[0]):
        if not math.isfinite(observation[k]):
            finite = False
    ending = ENDING_FLYING
    if status == S.STATUS_CRASHED:
        ending = ENDING_CRASHED
    elif status == STATUS_HURDLE:
        ending = ENDING_HURDLE
    elif status != S.STATUS_OK or not finite:
        ending = ENDING_FAILED
    elif aggregates[AGG_ON_GROUND] != 0.0 or aggregates[AGG_TOUCHDOWNS] != 0.0:
        ending = ENDING_GROUND
    elif error > settings[SETTING_ARENA]:
        ending = ENDING_ARENA
    elif tilt_cosine(state) < settings[SETTING_TILT_COSINE]:
        ending = ENDING_TILT
    if ending != ENDING_FLYING:  # the termination's penalty, in place of the step's reward
        return -weights[5], True, False, current, ending
    reward = (weights[0] - weights[1] * error - weights[2] * speed - weights[3] * rates
              - weights[4] * effort)
    if closest <= settings[SETTING_RADIUS]:  # reached: the next target is current
        reward += weights[7]
        current += 1
    if weights[6] != 0.0:
        reward += weights[6] * (before - route_left(state, targets, current))
    if current >= targets.shape[0]:
        return reward, True, False, current, ENDING_SUCCESS
    if steps >= settings[SETTING_MAX_STEPS]:
        return reward, False, True, current, ENDING_TIME_LIMIT
    return reward, False, False, current, ENDING_FLYING


@jit
def step_one(state: np.ndarray, seen: np.ndarray, action: np.ndarray, mode: int,
             params: np.ndarray, gains: np.ndarray, memory: np.ndarray, air: np.ndarray,
             aggregates: np.ndarray, sensing: np.ndarray, substeps: int, dt: float,
             targets: np.ndarray, current: int, rings: np.ndarray, sizes: np.ndarray,
             tops: np.ndarray, boxes: np.ndarray, quaternion: bool, weights: np.ndarray,
             settings: np.ndarray, steps: int, observation: np.ndarray
             ) -> tuple[int, float, bool, bool, int, int]:
    """One environment's step: ``action`` (clipped to [−1, 1] in place; NaN taken as 0) flown by
    :func:`fly_commanded`, then :func:`observe` and :func:`judge`; ``steps`` is the episode's
    step count after this one, ``current`` the index of the current target.  Returns the
    status, reward, terminated, truncated, the index of the current target after the step and
    why the episode ended (``ENDING_*``)."""
    for k in range(ACTION_SIZE):
        value = action[k]
        action[k] = 0.0 if math.isnan(value) else min(max(value, -1.0), 1.0)
    before = route_left(state, targets, current) if weights[6] != 0.0 else 0.0
    status, closest = fly_commanded(state, seen, action, mode, settings, params, gains, memory,
                                    air, aggregates, sensing, rings, sizes, tops, boxes,
                                    substeps, dt, targets[min(current, targets.shape[0] - 1)])
    view = seen if settings[SETTING_SENSED] != 0.0 else state
    observe(view, state, targets, current, action, quaternion, settings, rings, sizes, tops,
            boxes, observation)
    reward, terminated, truncated, after, ending = judge(
        state, observation, action, aggregates, status, steps, targets, current, before,
        closest, weights, settings)
    if after != current and after < targets.shape[0]:  # the next target observed
        observe(view, state, targets, after, action, quaternion, settings, rings, sizes, tops,
                boxes, observation)
    return status, reward, terminated, truncated, after, ending


@jit_parallel
def step_many(states: np.ndarray, seen: np.ndarray, actions: np.ndarray, mode: int,
              params: np.ndarray, gains: np.ndarray, memory: np.ndarray, air: np.ndarray,
              aggregates: np.ndarray, sensing: np.ndarray, substeps: int, dt: float,
              targets: np.ndarray, current: np.ndarray, rings: np.ndarray, sizes: np.ndarray,
              tops: np.ndarray, boxes: np.ndarray, quaternion: bool, weights: np.ndarray,
              settings: np.ndarray, steps: np.ndarray, active: np.ndarray,
              observations: np.ndarray, status: np.ndarray, rewards: np.ndarray,
              terminated: np.ndarray, truncated: np.ndarray, endings: np.ndarray) -> None:
    """:func:`step_one` for every environment j with ``active[j]`` (its step count
    ``steps[j]`` advanced first), over the cores: row j of each array is environment j's; an
    inactive one gets reward 0, not terminated, not truncated."""
    for j in numba.prange(states.shape[0]):
        if active[j]:
            steps[j] += 1
            result = step_one(states[j], seen[j], actions[j], mode, params[j], gains,
                              memory[j], air[j], aggregates[j], sensing[j], substeps, dt,
                              targets[j], current[j], rings[j], sizes[j], tops[j], boxes[j],
                              quaternion, weights, settings, steps[j], observations[j])
            status[j] = result[0]
            rewards[j] = result[1]
            terminated[j] = result[2]
            truncated[j] = result[3]
            current[j] = result[4]
            endings[j] = result[5]
        else:
            rewards[j] = 0.0
            terminated[j] = False
            truncated[j] = False
