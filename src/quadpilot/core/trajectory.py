"""Moving set-points evaluated inside the compiled loop: a straight leg flown from rest to rest.

The speed profile speeds up, cruises and slows down to a stop at the leg's end.  Its ramps are
half cosines, ``v = V (1 − cos(π t/T))/2`` over ``T = πV/(2 a_max)``, so the acceleration is
continuous and peaks at ``a_max``: the controller is never asked for a sudden change of tilt,
which the slow inner loop could only follow late (a plain trapezoid overshoots each stop by about
20 cm with the paper's gains; this profile by a few centimetres).  A leg too short to reach the
cruise speed uses a lower top speed with the same ramps."""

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
LEG_KIND = 11  # 0 for a travel, KIND_STOP for a stop
LEG_SIZE = 12

# A leg is either a travel from rest to rest over LEG_LENGTH, or a stop: from speed LEG_SPEED and
# acceleration LEG_ACCELERATION (along LEG_DIRECTION, at LEG_START) to rest in LEG_LENGTH seconds,
# on a cubic velocity profile.  A stop lets guidance halt a moving set-point smoothly anywhere.
KIND_STOP = 1.0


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
def leg_setpoint(leg: np.ndarray, t: float, out: np.ndarray) -> None:
    """The position-mode set-point (see :mod:`quadpilot.core.control`) of ``leg`` at time ``t``
    since the leg started: the reference point with its velocity, acceleration and jerk."""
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
    out[3] = leg[LEG_YAW]
