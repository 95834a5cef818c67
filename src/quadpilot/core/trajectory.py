"""Moving set-points evaluated inside the compiled loop: a straight leg flown from rest to rest,
a stop, or one segment of a smooth trajectory (a polynomial in time).

The speed profile speeds up, cruises and slows down to a stop at the leg's end.  Its ramps are
half cosines, ``v = V (1 − cos(π t/T))/2`` over ``T = πV/(2 a_max)``, so the acceleration is
continuous and peaks at ``a_max``: the controller is never asked for a sudden change of tilt,
which the slow inner loop could only follow late (a plain trapezoid overshoots each stop by about
20 cm with the paper's gains; this profile by a few centimetres).  A leg too short to reach the
cruise speed uses a lower top speed with the same ramps.  Along a straight leg the heading turns
from ``LEG_YAW`` by ``LEG_YAW_CHANGE`` in step with the distance covered.

A segment (``KIND_SEGMENT``) is one piece of a minimum-snap trajectory
(:mod:`quadpilot.guidance.minimum_snap`): x, y, z (NED) and yaw are each a polynomial of degree 7
in the normalised time τ = t / ``LEG_LENGTH``, its coefficients in ``LEG_COEFFICIENTS``."""

import math

import numpy as np

from quadpilot.core._jit import jit

# A leg, one row of LEG_SIZE numbers (NED):
LEG_START = 0  # x0, y0, z0: where the leg starts, m
LEG_YAW = 3  # heading held along the leg, rad
LEG_DIRECTION = 4  # unit vector along the leg (3 entries)
LEG_LENGTH = 7  # m
LEG_SPEED = 8  # cruise speed, m/s
LEG_ACCELERATION = 9  # m/s², for speeding up and slowing down
LEG_TIME = 10  # time since the leg started, at the first step of the block, s
LEG_KIND = 11  # 0 for a travel, KIND_STOP for a stop, KIND_SEGMENT for a trajectory's segment
LEG_YAW_CHANGE = 12  # how far the heading turns along a travel, rad
LEG_COEFFICIENTS = 13  # a segment's coefficients: x, y, z (NED), yaw, SEGMENT_ORDER each
SEGMENT_ORDER = 8  # coefficients per axis: a polynomial of degree 7
LEG_SIZE = LEG_COEFFICIENTS + 4 * SEGMENT_ORDER

# A leg is either a travel from rest to rest over LEG_LENGTH, or a stop: from speed LEG_SPEED and
# acceleration LEG_ACCELERATION (along LEG_DIRECTION, at LEG_START) to rest in LEG_LENGTH seconds,
# on a cubic velocity profile.  A stop lets guidance halt a moving set-point smoothly anywhere.
KIND_STOP = 1.0
# A segment runs for LEG_LENGTH seconds; past its end it holds its end point (at rest there, or
# moving on into the next segment, which guidance starts at that very step).
KIND_SEGMENT = 2.0
# A segment uses neither LEG_START nor LEG_DIRECTION: in their places it holds the vehicle's
# modelled drag per unit mass in still air, level at hover (see segment_drag_feedforward).
SEGMENT_DRAG_LINEAR = 0  # horizontal, 1/s: the rotors' H-force, 4·Ω_hover·kd / m
SEGMENT_DRAG_LINEAR_VERTICAL = 1  # 1/s: the induced drag, 4·Ω_hover·kz / m
SEGMENT_DRAG_QUADRATIC = 2  # horizontal, 1/m: the body's, (cx + cy) / (2 m)
SEGMENT_DRAG_QUADRATIC_VERTICAL = 4  # 1/m: cz / m


@jit
def _shape(length: float, speed: float, acceleration: float) -> tuple[float, float, float]:
    """(top speed, ramp time, cruise time) of the profile for a leg of ``length``."""
    # each ramp covers top·ramp/2 with ramp = π·top/(2·a)
    top = min(speed, math.sqrt(2.0 * acceleration * length / math.pi))
    ramp = 0.5 * math.pi * top / acceleration
    cruise = (length - top * ramp) / top
    return top, ramp, max(cruise, 0.0)


@jit
def profile_duration(length: float, speed: float, acceleration: float) -> float:
    """How long the profile takes to cover ``length`` from rest to rest, s."""
    if length <= 0.0:
        return 0.0
    _, ramp, cruise = _shape(length, speed, acceleration)
    return 2.0 * ramp + cruise


@jit
def _ramp(t: float, top: float, ramp: float) -> tuple[float, float, float, float]:
    phase = math.pi * t / ramp
    rate = math.pi / ramp
    distance = 0.5 * top * (t - math.sin(phase) / rate)
    velocity = 0.5 * top * (1.0 - math.cos(phase))
    return distance, velocity, 0.5 * top * rate * math.sin(phase), (
        0.5 * top * rate * rate * math.cos(phase)
    )


@jit
def profile(t: float, length: float, speed: float, acceleration: float
            ) -> tuple[float, float, float, float]:
    """Distance along (m), speed (m/s), acceleration (m/s²) and jerk (m/s³) at ``t`` s after
    the start."""
    if length <= 0.0 or t <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    top, ramp, cruise = _shape(length, speed, acceleration)
    total = 2.0 * ramp + cruise
    if t >= total:
        return length, 0.0, 0.0, 0.0
    if t < ramp:
        return _ramp(t, top, ramp)
    if t < ramp + cruise:
        return 0.5 * top * ramp + top * (t - ramp), top, 0.0, 0.0
    distance, velocity, accel, jerk = _ramp(total - t, top, ramp)  # the stop mirrors the start
    return length - distance, velocity, -accel, jerk


@jit
def stop_profile(t: float, duration: float, speed: float, acceleration: float
                 ) -> tuple[float, float, float, float]:
    """Distance, speed, acceleration and jerk ``t`` s into a stop from ``speed`` and
    ``acceleration`` to rest in ``duration`` s: v(τ) = v0 (2τ³ − 3τ² + 1) + T a0 (τ³ − 2τ² + τ)."""
    if duration <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    tau = min(max(t / duration, 0.0), 1.0)
    tau2 = tau * tau
    tau3 = tau2 * tau
    push = duration * acceleration  # T·a0
    v = speed * (2.0 * tau3 - 3.0 * tau2 + 1.0) + push * (tau3 - 2.0 * tau2 + tau)
    s = duration * (speed * (0.5 * tau2 * tau2 - tau3 + tau)
                    + push * (0.25 * tau2 * tau2 - 2.0 * tau3 / 3.0 + 0.5 * tau2))
    if t >= duration:
        return s, 0.0, 0.0, 0.0
    a = (speed * (6.0 * tau2 - 6.0 * tau) + push * (3.0 * tau2 - 4.0 * tau + 1.0)) / duration
    j = (speed * (12.0 * tau - 6.0) + push * (6.0 * tau - 4.0)) / (duration * duration)
    return s, v, a, j


@jit
def segment_position(leg: np.ndarray, t: float) -> tuple[float, float, float]:
    """Where the set-point of a trajectory's segment is ``t`` s after it started (clamped to the
    segment): x, y, z (NED), m, by the same arithmetic as :func:`segment_setpoint`."""
    tau = min(max(t / leg[LEG_LENGTH], 0.0), 1.0)
    x = 0.0
    y = 0.0
    z = 0.0
    for j in range(SEGMENT_ORDER - 1, -1, -1):
        x = x * tau + leg[LEG_COEFFICIENTS + j]
        y = y * tau + leg[LEG_COEFFICIENTS + SEGMENT_ORDER + j]
        z = z * tau + leg[LEG_COEFFICIENTS + 2 * SEGMENT_ORDER + j]
    return x, y, z


@jit
def segment_setpoint(leg: np.ndarray, t: float, out: np.ndarray) -> None:
    """The set-point of a trajectory's segment ``t`` s after it started (clamped to the segment):
    each axis and its first three time derivatives, by Horner's rule in τ."""
    duration = leg[LEG_LENGTH]
    tau = min(max(t / duration, 0.0), 1.0)
    rate = 1.0 / duration
    for axis in range(4):
        base = LEG_COEFFICIENTS + SEGMENT_ORDER * axis
        value = 0.0
        first = 0.0
        second = 0.0
        third = 0.0
        for j in range(SEGMENT_ORDER - 1, -1, -1):
            c = leg[base + j]
            third = third * tau + 3.0 * second
            second = second * tau + 2.0 * first
            first = first * tau + value
            value = value * tau + c
        if axis == 3:
            out[3] = value
        else:
            out[axis] = value
            out[4 + axis] = first * rate
            out[7 + axis] = second * rate * rate
            out[10 + axis] = third * rate * rate * rate


@jit
def segment_drag_feedforward(leg: np.ndarray, out: np.ndarray) -> None:
    """Add to the acceleration and jerk of a segment's set-point in ``out`` what the vehicle's
    modelled drag takes away at the set-point's velocity v in still air: the thrust must also
    give ``D(v) = (k + c·|v|)·v`` per unit mass on each axis (k and c from
    ``SEGMENT_DRAG_*``), and its rate ``k·a + c·(|v|·a + (v·a / |v|)·v)``.  A trajectory flown
    without it lags behind its set-point by about D(v) / kp, a metre and more at cruise speed
    with the paper's gains on its drag-modelled vehicle, and so cuts the corners the planner
    kept clear (a straight leg's lag stays on the leg: only segments are compensated)."""
    north = out[4]
    east = out[5]
    down = out[6]
    speed = math.sqrt(north * north + east * east + down * down)
    along = 0.0  # d|v|/dt
    if speed > 0.0:
        along = (north * out[7] + east * out[8] + down * out[9]) / speed
    for axis in range(3):
        if axis < 2:
            linear = leg[SEGMENT_DRAG_LINEAR]
            quadratic = leg[SEGMENT_DRAG_QUADRATIC]
        else:
            linear = leg[SEGMENT_DRAG_LINEAR_VERTICAL]
            quadratic = leg[SEGMENT_DRAG_QUADRATIC_VERTICAL]
        velocity = out[4 + axis]
        acceleration = out[7 + axis]
        out[7 + axis] = acceleration + (linear + quadratic * speed) * velocity
        out[10 + axis] += (linear * acceleration
                           + quadratic * (speed * acceleration + along * velocity))


@jit
def leg_setpoint(leg: np.ndarray, t: float, out: np.ndarray) -> None:
    """The position-mode set-point (see :mod:`quadpilot.core.control`) of ``leg`` at time ``t``
    since the leg started: the reference point with its velocity, acceleration and jerk."""
    if leg[LEG_KIND] == KIND_SEGMENT:
        segment_setpoint(leg, t, out)
        segment_drag_feedforward(leg, out)
        return
    if leg[LEG_KIND] == KIND_STOP:
        s, v, a, j = stop_profile(t, leg[LEG_LENGTH], leg[LEG_SPEED], leg[LEG_ACCELERATION])
    else:
        s, v, a, j = profile(t, leg[LEG_LENGTH], leg[LEG_SPEED], leg[LEG_ACCELERATION])
    for k in range(3):
        direction = leg[LEG_DIRECTION + k]
        out[k] = leg[LEG_START + k] + s * direction
        out[4 + k] = v * direction
        out[7 + k] = a * direction
        out[10 + k] = j * direction
    turn = leg[LEG_YAW_CHANGE]
    if turn == 0.0:
        out[3] = leg[LEG_YAW]
    else:  # turning with the distance covered (at once along a leg of no length)
        length = leg[LEG_LENGTH]
        out[3] = leg[LEG_YAW] + turn * (s / length if length > 0.0 else 1.0)
