"""The estimator between the sensors and the controller, inside compiled code.

:func:`sense_and_estimate` runs at the start of every step of a flight that senses: it samples
the sensors from the true state (:mod:`quadpilot.core.sensors`), brings the estimate up to this
step and writes the state the controller, guidance and the avoider then see.  Its memory is the
sensors' array, from :data:`quadpilot.core.sensors.ESTIMATE` on.

**EKF** (``ESTIMATOR_EKF``): an error-state Kalman filter.  The nominal state is the NED position
p, NED velocity v, attitude q (body FRD → NED), gyro and accelerometer biases, the barometer's
drift and the GPS's Gauss–Markov position error.  The 19 errors are ``δp, δv, δθ`` (the attitude
error in NED: ``R_true = exp([δθ]×)·R̂``), ``δb_g, δb_a, δb_baro, δe_gps``.

- Prediction with every IMU sample (ω_m, f_m over T): ``ω = ω_m − b̂_g``, ``f = f_m − b̂_a``,
  ``v ← v + R̂f·T + g·e3·T``, ``p ← p + ½(v_before + v_after)·T``, ``q ← q ⊗ exp(ω·T)``.
- Covariance, every ``COVARIANCE_PERIOD`` (and before each update) over the time T since the
  last: ``P ← Φ P Φᵀ + Q`` with ``Φ = I + F·T`` and ``δṗ = δv``,
  ``δv̇ = −[R̂f]× δθ − R̂ δb_a``, ``δθ̇ = −R̂ δb_g``, biases and drift random walks, and
  the GPS error decaying exactly, ``exp(−T/τ)`` (its estimate with it).  Q holds the IMU's
  noise densities and walks, the barometer's drift and the GPS process's own noise: the filter
  is matched to the sensor model.
- Updates, one scalar at a time (``P ← P − PHᵀ(PHᵀ)ᵀ/S``, symmetric by construction):
  GPS position (``p + e`` when the error is correlated, else ``p``) and velocity, each against
  the estimate saved when the fix was *taken* (its delay: the innovation is the fix minus the
  estimate then, and the correction is applied now, and to the fixes still in the queue);
  the barometer's altitude (its pressure altitude made geometric through the same standard
  atmosphere, minus the origin's elevation) ``−p_z + b_baro``; the magnetometer's heading with
  ``∂ψ/∂δθ = [−r00·r20, −r10·r20, r00² + r10²]/(r00² + r10²)``.
- It starts as an autopilot does after aligning on the ground: from a GPS fix's position (with
  the GPS's error; taken before the flight, even when an outage covers its start), a velocity as
  good as the GPS's, and the true attitude turned by an alignment error drawn with the spread
  the accelerometer's initial bias gives (roll, pitch; drawn apart from the bias itself) and the
  magnetometer's noise (heading), plus any ``INITIAL_ATTITUDE_ERROR``; its covariance says
  exactly that.
- A fix's delay is taken into account in its innovation but not in its gain (the covariance of
  now, not of when it was taken): consistent at the delays receivers have (NEES 9.0 at 0.11 s,
  10.1 at 0.3 s), over-confident beyond, so longer delays are refused
  (:data:`quadpilot.sensors.MAX_GPS_DELAY`).

**Complementary** (``ESTIMATOR_COMPLEMENTARY``): the gyro integrated and pulled toward the
accelerometer's gravity direction (weakly, while the specific force is within 10 % of g), toward
the tilt that each GPS fix's velocity error shows, and toward the magnetometer's heading;
position and velocity integrated from the accelerometer and pulled toward each GPS fix and
barometer reading by fixed gains (:data:`COMPLEMENTARY_GAINS`).  It keeps
no covariance: its σ and NEES are NaN.

**NEES**: every covariance period (at the first IMU sample due), after that step's updates,
the true error of (p, v, θ)
against the filter's covariance of it, ``eᵀ P⁻¹ e`` (9 degrees of freedom: a consistent filter
averages 9).
"""

import math

import numpy as np

from quadpilot.core import params as P
from quadpilot.core import sensors as SN
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.dynamics import (
    euler_from_quaternion,
    quaternion_from_euler,
    quaternion_rotation,
    rotate,
    rotate_back,
    state_ned_velocity,
)
from quadpilot.core.sensors import (
    geometric_altitude,
    gps_sigma,
    heading,
    normals,
    quaternion_exp,
    quaternion_product,
    rotation_vector,
    stream,
    wrapped,
)

# The errors the EKF estimates, and its covariance's size
D_POSITION = 0
D_VELOCITY = 3
D_ATTITUDE = 6
D_GYRO_BIAS = 9
D_ACCEL_BIAS = 12
D_BARO_DRIFT = 15
D_GPS_ERROR = 16
ERRORS = 19
NEES_SIZE = 9  # position, velocity, attitude

# The estimator's part of the memory
E = SN.ESTIMATE
STARTED = E
POSITION = E + 1  # NED, m
VELOCITY = E + 4  # NED, m/s
QUATERNION = E + 7  # body FRD → NED
GYRO_BIAS = E + 11
ACCEL_BIAS = E + 14
BARO_DRIFT = E + 17
GPS_ERROR = E + 18
RATE = E + 21  # the bias-corrected body rate, rad/s
ACCUMULATED_TIME = E + 24  # s since the covariance was last propagated
ACCUMULATED_FORCE = E + 25  # ∫ R̂f dt over that time, NED m/s
NEES = E + 28  # the latest NEES (NaN: none yet)
ROLL_NEAR = E + 29  # the estimate's last roll and yaw, to continue them through turns
YAW_NEAR = E + 30
NEES_NEXT = E + 31  # s: when the NEES is measured next (every covariance period)
CORRECTION = E + 32  # δx of the updates under way
GAIN = CORRECTION + ERRORS  # P·Hᵀ of the scalar update under way
COVARIANCE = GAIN + ERRORS
WORK = COVARIANCE + ERRORS * ERRORS
MEMORY_SIZE = WORK + ERRORS * ERRORS

# The log's columns written by log_row
ESTIMATE_COLUMNS = (
    "x_est", "y_est", "altitude_est", "u_est", "v_est", "w_est", "p_est", "q_est", "r_est",
    "roll_est", "pitch_est", "yaw_est", "x_std", "y_std", "altitude_std", "nees",
)
SAMPLE_COLUMNS = (
    "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "gps_x", "gps_y",
    "gps_altitude", "gps_v_north", "gps_v_east", "gps_v_down", "baro_altitude",
    "magnetometer_heading",
)

# Floors under the filter's noise, so that a sensor with no noise gives a covariance that stays
# positive definite (and a filter that trusts it almost wholly)
FLOOR_POSITION = 1e-4  # m
FLOOR_VELOCITY = 1e-4  # m/s
FLOOR_ANGLE = 1e-6  # rad
FLOOR_ACCEL_DENSITY = 1e-6  # m/s²/√Hz
FLOOR_GYRO_DENSITY = 1e-8  # rad/s/√Hz
FLOOR_WALK = 1e-9  # per √s, for the biases and the barometer's drift

# The complementary filter's gains: the accelerometer's pull on the attitude (rad/s per unit
# of the gravity directions' cross product), the share per GPS fix of the tilt that its velocity
# error shows (δθ⊥ = f × δv/(T·|f|²), f the mean specific force since the last fix), the
# magnetometer's share of the heading error taken per reading, and per GPS fix or barometer
# reading the share of the error taken into position and velocity
COMPLEMENTARY_GAINS = {
    "attitude": 0.05, "gps_tilt": 0.05, "heading": 0.02, "gps_position": 0.2,
    "gps_velocity": 0.3, "gps_position_to_velocity": 0.1, "baro_position": 0.02,
    "baro_velocity": 0.005,
}
_ACCEL_GAIN = COMPLEMENTARY_GAINS["attitude"]
_GPS_TILT_GAIN = COMPLEMENTARY_GAINS["gps_tilt"]
_GPS_TILT_LIMIT = 0.02  # rad: the most one fix may turn the attitude
_HEADING_GAIN = COMPLEMENTARY_GAINS["heading"]
_GPS_POSITION_GAIN = COMPLEMENTARY_GAINS["gps_position"]
_GPS_VELOCITY_GAIN = COMPLEMENTARY_GAINS["gps_velocity"]
_GPS_CROSS_GAIN = COMPLEMENTARY_GAINS["gps_position_to_velocity"]
_BARO_POSITION_GAIN = COMPLEMENTARY_GAINS["baro_position"]
_BARO_VELOCITY_GAIN = COMPLEMENTARY_GAINS["baro_velocity"]


@jit
def _covariance(memory: np.ndarray) -> np.ndarray:
    return memory[COVARIANCE : COVARIANCE + ERRORS * ERRORS].reshape((ERRORS, ERRORS))


@jit
def _rotation(memory: np.ndarray
              ) -> tuple[float, float, float, float, float, float, float, float, float]:
    return quaternion_rotation(memory[QUATERNION], memory[QUATERNION + 1],
                               memory[QUATERNION + 2], memory[QUATERNION + 3])


@jit
def _store_attitude(memory: np.ndarray, qw: float, qx: float, qy: float, qz: float) -> None:
    """Make ``q`` the estimate's attitude, renormalised."""
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    memory[QUATERNION] = qw / norm
    memory[QUATERNION + 1] = qx / norm
    memory[QUATERNION + 2] = qy / norm
    memory[QUATERNION + 3] = qz / norm


@jit
def _initialise(state: np.ndarray, params: np.ndarray, memory: np.ndarray) -> None:
    key = stream(params, SN.STREAM_INITIAL)
    fix_sigma = gps_sigma(params)
    speed = max(params[P.GPS_VELOCITY_NOISE], FLOOR_VELOCITY)
    correlated = params[P.GPS_CORRELATION_TIME] > 0.0
    sigma = (max(fix_sigma[0], FLOOR_POSITION), max(fix_sigma[1], FLOOR_POSITION),
             max(fix_sigma[2], FLOOR_POSITION))
    n0, n1 = normals(key, 0.0, 4, 0)
    n2, n3 = normals(key, 0.0, 4, 1)
    n4, n5 = normals(key, 0.0, 4, 2)
    n6, n7 = normals(key, 0.0, 4, 3)
    position_noise = (n0, n1, n2)
    velocity = state_ned_velocity(state)
    velocity_noise = (n3, n4, n5)
    for axis in range(3):  # the first fix's error: the GPS's own when it is correlated
        error = (memory[SN.GPS_ERROR + axis] if correlated
                 else fix_sigma[axis] * position_noise[axis])
        memory[POSITION + axis] = state[S.X + axis] + error
        memory[VELOCITY + axis] = (velocity[axis]
                                   + params[P.GPS_VELOCITY_NOISE] * velocity_noise[axis])
        memory[GYRO_BIAS + axis] = 0.0
        memory[ACCEL_BIAS + axis] = 0.0
        memory[GPS_ERROR + axis] = 0.0
        memory[RATE + axis] = 0.0
        memory[ACCUMULATED_FORCE + axis] = 0.0
    memory[BARO_DRIFT] = 0.0
    memory[ACCUMULATED_TIME] = 0.0
    # the attitude: the truth, off by the initial error, then by an alignment error drawn
    gravity = params[P.GRAVITY]
    level = params[P.ACCEL_INITIAL_BIAS] / gravity if gravity > 0.0 else 0.0
    heading_sigma = params[P.MAGNETOMETER_NOISE]
    error_roll = params[P.INITIAL_ATTITUDE_ERROR]
    error_pitch = params[P.INITIAL_ATTITUDE_ERROR + 1]
    error_yaw = params[P.INITIAL_ATTITUDE_ERROR + 2]
    qw, qx, qy, qz = quaternion_from_euler(state[S.ROLL] + error_roll,
                                           state[S.PITCH] + error_pitch,
                                           state[S.YAW] + error_yaw)
    yaw_draw = normals(key, 0.0, 5, 4)[0]  # a pair of its own (block 4 of the first sample)
    aw, ax, ay, az = quaternion_exp(-level * n6, -level * n7, -heading_sigma * yaw_draw)
    qw, qx, qy, qz = quaternion_product(aw, ax, ay, az, qw, qx, qy, qz)
    _store_attitude(memory, qw, qx, qy, qz)
    memory[ROLL_NEAR] = state[S.ROLL] + error_roll
    memory[YAW_NEAR] = state[S.YAW] + error_yaw
    covariance = _covariance(memory)
    covariance[:, :] = 0.0
    tilt_error = error_roll * error_roll + error_pitch * error_pitch  # whatever the heading
    for axis in range(3):
        covariance[D_POSITION + axis, D_POSITION + axis] = sigma[axis] ** 2
        covariance[D_VELOCITY + axis, D_VELOCITY + axis] = speed ** 2
        covariance[D_GYRO_BIAS + axis, D_GYRO_BIAS + axis] = max(
            params[P.GYRO_INITIAL_BIAS], FLOOR_GYRO_DENSITY) ** 2
        covariance[D_ACCEL_BIAS + axis, D_ACCEL_BIAS + axis] = max(
            params[P.ACCEL_INITIAL_BIAS], FLOOR_ACCEL_DENSITY) ** 2
        if correlated:  # p̂ = p + e: the position's error is minus the GPS error's
            covariance[D_GPS_ERROR + axis, D_GPS_ERROR + axis] = (
                sigma[axis] ** 2 + FLOOR_POSITION ** 2)
            covariance[D_POSITION + axis, D_GPS_ERROR + axis] = -sigma[axis] ** 2
            covariance[D_GPS_ERROR + axis, D_POSITION + axis] = -sigma[axis] ** 2
            covariance[D_POSITION + axis, D_POSITION + axis] += FLOOR_POSITION ** 2
    level = max(level, FLOOR_ANGLE)  # the covariance's floor under the draws' spread
    heading_sigma = max(heading_sigma, FLOOR_ANGLE)
    covariance[D_ATTITUDE, D_ATTITUDE] = level * level + tilt_error
    covariance[D_ATTITUDE + 1, D_ATTITUDE + 1] = level * level + tilt_error
    covariance[D_ATTITUDE + 2, D_ATTITUDE + 2] = heading_sigma ** 2 + error_yaw * error_yaw
    covariance[D_BARO_DRIFT, D_BARO_DRIFT] = FLOOR_POSITION ** 2
    memory[NEES] = math.nan
    memory[NEES_NEXT] = params[P.COVARIANCE_PERIOD]
    memory[STARTED] = 1.0


@jit
def _predict(params: np.ndarray, memory: np.ndarray, complementary: bool) -> None:
    """Bring the nominal state forward over the IMU sample just taken."""
    interval = memory[SN.IMU_INTERVAL]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(memory)
    wx = memory[SN.GYRO] - memory[GYRO_BIAS]
    wy = memory[SN.GYRO + 1] - memory[GYRO_BIAS + 1]
    wz = memory[SN.GYRO + 2] - memory[GYRO_BIAS + 2]
    fx = memory[SN.ACCEL] - memory[ACCEL_BIAS]
    fy = memory[SN.ACCEL + 1] - memory[ACCEL_BIAS + 1]
    fz = memory[SN.ACCEL + 2] - memory[ACCEL_BIAS + 2]
    memory[RATE] = wx
    memory[RATE + 1] = wy
    memory[RATE + 2] = wz
    gravity = params[P.GRAVITY]
    if complementary and gravity > 0.0:  # pull the attitude toward the measured gravity
        force = math.sqrt(fx * fx + fy * fy + fz * fz)
        if abs(force - gravity) < 0.1 * gravity:
            mx = -fx / force
            my = -fy / force
            mz = -fz / force  # gravity's direction, measured, and as estimated (r20, r21, r22)
            wx += _ACCEL_GAIN * (my * r22 - mz * r21)
            wy += _ACCEL_GAIN * (mz * r20 - mx * r22)
            wz += _ACCEL_GAIN * (mx * r21 - my * r20)
    north, east, down = rotate(r00, r01, r02, r10, r11, r12, r20, r21, r22, fx, fy, fz)
    for axis, change in enumerate((north * interval, east * interval,
                                   (down + gravity) * interval)):
        before = memory[VELOCITY + axis]
        memory[VELOCITY + axis] = before + change
        memory[POSITION + axis] += 0.5 * (before + memory[VELOCITY + axis]) * interval
    memory[ACCUMULATED_TIME] += interval
    memory[ACCUMULATED_FORCE] += north * interval
    memory[ACCUMULATED_FORCE + 1] += east * interval
    memory[ACCUMULATED_FORCE + 2] += down * interval
    dw, dx, dy, dz = quaternion_exp(wx * interval, wy * interval, wz * interval)
    qw, qx, qy, qz = quaternion_product(memory[QUATERNION], memory[QUATERNION + 1],
                                        memory[QUATERNION + 2], memory[QUATERNION + 3],
                                        dw, dx, dy, dz)
    _store_attitude(memory, qw, qx, qy, qz)


@jit
def _apply_transition(source: np.ndarray, transposed: bool, target: np.ndarray,
                      interval: float, rotation: np.ndarray, force: np.ndarray,
                      decay: float) -> None:
    """``target = Φ·source`` (or ``Φ·sourceᵀ``) with ``Φ = I + F·T`` of the error dynamics, by
    its blocks (F is sparse: most of the product is copying)."""
    fn = force[0]
    fe = force[1]
    fd = force[2]
    for c in range(ERRORS):
        column = source[c] if transposed else source[:, c]
        for i in range(3):
            target[D_POSITION + i, c] = (column[D_POSITION + i]
                                         + interval * column[D_VELOCITY + i])
        # −[f]× δθ: rows (0, f_d, −f_e), (−f_d, 0, f_n), (f_e, −f_n, 0)
        t0 = column[D_ATTITUDE]
        t1 = column[D_ATTITUDE + 1]
        t2 = column[D_ATTITUDE + 2]
        skew = (fd * t1 - fe * t2, -fd * t0 + fn * t2, fe * t0 - fn * t1)
        for i in range(3):
            accel = 0.0
            gyro = 0.0
            for j in range(3):
                accel += rotation[i, j] * column[D_ACCEL_BIAS + j]
                gyro += rotation[i, j] * column[D_GYRO_BIAS + j]
            target[D_VELOCITY + i, c] = column[D_VELOCITY + i] + interval * (skew[i] - accel)
            target[D_ATTITUDE + i, c] = column[D_ATTITUDE + i] - interval * gyro
        for r in range(D_GYRO_BIAS, D_GPS_ERROR):
            target[r, c] = column[r]
        for i in range(3):
            target[D_GPS_ERROR + i, c] = decay * column[D_GPS_ERROR + i]


@jit
def _propagate_covariance(params: np.ndarray, memory: np.ndarray) -> None:
    """``P ← Φ P Φᵀ + Q`` over the time the IMU has been integrated since the last time."""
    interval = memory[ACCUMULATED_TIME]
    if interval <= 0.0:
        return
    covariance = _covariance(memory)
    work = memory[WORK : WORK + ERRORS * ERRORS].reshape((ERRORS, ERRORS))
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(memory)
    rotation = np.empty((3, 3))
    rotation[0, 0], rotation[0, 1], rotation[0, 2] = r00, r01, r02
    rotation[1, 0], rotation[1, 1], rotation[1, 2] = r10, r11, r12
    rotation[2, 0], rotation[2, 1], rotation[2, 2] = r20, r21, r22
    force = np.empty(3)
    for axis in range(3):
        force[axis] = memory[ACCUMULATED_FORCE + axis] / interval
    correlation = params[P.GPS_CORRELATION_TIME]
    decay = math.exp(-interval / correlation) if correlation > 0.0 else 0.0
    for axis in range(3):  # the GPS error's mean decays with it
        memory[GPS_ERROR + axis] *= decay
    _apply_transition(covariance, False, work, interval, rotation, force, decay)
    _apply_transition(work, True, covariance, interval, rotation, force, decay)
    accel = max(params[P.ACCEL_NOISE_DENSITY], FLOOR_ACCEL_DENSITY) ** 2
    gyro = max(params[P.GYRO_NOISE_DENSITY], FLOOR_GYRO_DENSITY) ** 2
    gyro_walk = max(params[P.GYRO_BIAS_RANDOM_WALK], FLOOR_WALK) ** 2
    accel_walk = max(params[P.ACCEL_BIAS_RANDOM_WALK], FLOOR_WALK) ** 2
    gps = gps_sigma(params)
    for i in range(3):
        covariance[D_POSITION + i, D_POSITION + i] += accel * interval ** 3 / 3.0
        covariance[D_POSITION + i, D_VELOCITY + i] += accel * interval ** 2 / 2.0
        covariance[D_VELOCITY + i, D_POSITION + i] += accel * interval ** 2 / 2.0
        covariance[D_VELOCITY + i, D_VELOCITY + i] += accel * interval
        covariance[D_ATTITUDE + i, D_ATTITUDE + i] += gyro * interval
        covariance[D_GYRO_BIAS + i, D_GYRO_BIAS + i] += gyro_walk * interval
        covariance[D_ACCEL_BIAS + i, D_ACCEL_BIAS + i] += accel_walk * interval
        if correlation > 0.0:
            covariance[D_GPS_ERROR + i, D_GPS_ERROR + i] += (
                gps[i] ** 2 * (1.0 - decay * decay) + FLOOR_POSITION ** 2 * interval)
    covariance[D_BARO_DRIFT, D_BARO_DRIFT] += max(params[P.BARO_DRIFT], FLOOR_WALK) ** 2 * interval
    for i in range(ERRORS):  # symmetric to the last bit
        for j in range(i + 1, ERRORS):
            mean = 0.5 * (covariance[i, j] + covariance[j, i])
            covariance[i, j] = mean
            covariance[j, i] = mean
    memory[ACCUMULATED_TIME] = 0.0
    for axis in range(3):
        memory[ACCUMULATED_FORCE + axis] = 0.0


@jit
def _scalar_update(memory: np.ndarray, i0: int, c0: float, i1: int, c1: float, i2: int,
                   c2: float, innovation: float, variance: float) -> None:
    """One scalar measurement ``z = h(x) + n``, ``H = c0·e_i0 + c1·e_i1 + c2·e_i2`` (an index
    < 0 is left out), ``innovation = z − h(x̂)`` before the corrections under way, Var n =
    ``variance``: the correction and the covariance updated."""
    covariance = _covariance(memory)
    gain = memory[GAIN : GAIN + ERRORS]
    correction = memory[CORRECTION : CORRECTION + ERRORS]
    predicted = 0.0
    for r in range(ERRORS):
        value = c0 * covariance[r, i0]
        if i1 >= 0:
            value += c1 * covariance[r, i1]
        if i2 >= 0:
            value += c2 * covariance[r, i2]
        gain[r] = value
    total = c0 * gain[i0] + variance
    predicted = c0 * correction[i0]
    if i1 >= 0:
        total += c1 * gain[i1]
        predicted += c1 * correction[i1]
    if i2 >= 0:
        total += c2 * gain[i2]
        predicted += c2 * correction[i2]
    if not total > 0.0:
        return
    residual = (innovation - predicted) / total
    for r in range(ERRORS):
        correction[r] += gain[r] * residual
    for r in range(ERRORS):
        share = gain[r] / total
        for c in range(ERRORS):
            covariance[r, c] -= share * gain[c]


@jit
def _begin(memory: np.ndarray) -> None:
    for r in range(ERRORS):
        memory[CORRECTION + r] = 0.0


@jit
def _inject(memory: np.ndarray) -> None:
    """Move the corrections into the nominal state (and into the estimates saved with the fixes
    still queued, which the same corrections concern)."""
    correction = memory[CORRECTION : CORRECTION + ERRORS]
    for axis in range(3):
        memory[POSITION + axis] += correction[D_POSITION + axis]
        memory[VELOCITY + axis] += correction[D_VELOCITY + axis]
        memory[GYRO_BIAS + axis] += correction[D_GYRO_BIAS + axis]
        memory[ACCEL_BIAS + axis] += correction[D_ACCEL_BIAS + axis]
        memory[GPS_ERROR + axis] += correction[D_GPS_ERROR + axis]
    memory[BARO_DRIFT] += correction[D_BARO_DRIFT]
    dw, dx, dy, dz = quaternion_exp(correction[D_ATTITUDE], correction[D_ATTITUDE + 1],
                                    correction[D_ATTITUDE + 2])
    qw, qx, qy, qz = quaternion_product(dw, dx, dy, dz, memory[QUATERNION],
                                        memory[QUATERNION + 1], memory[QUATERNION + 2],
                                        memory[QUATERNION + 3])
    _store_attitude(memory, qw, qx, qy, qz)
    head = int(memory[SN.QUEUE_HEAD])
    for k in range(int(memory[SN.QUEUE_COUNT])):
        slot = SN.QUEUE + ((head + k) % SN.MAX_QUEUE) * SN.QUEUE_ROW + SN.QUEUE_SNAPSHOT
        for axis in range(3):
            memory[slot + axis] += correction[D_POSITION + axis]
            memory[slot + 3 + axis] += correction[D_VELOCITY + axis]
            memory[slot + 6 + axis] += correction[D_GPS_ERROR + axis]
        # the attitude and biases are not saved with a fix: its innovation does not need them


@jit
def _gps_fix(params: np.ndarray, memory: np.ndarray, slot: int, complementary: bool) -> None:
    """Correct the estimate with the queued fix at ``slot``."""
    fix = slot + SN.QUEUE_POSITION
    velocity = slot + SN.QUEUE_VELOCITY
    saved = slot + SN.QUEUE_SNAPSHOT
    _begin(memory)
    if complementary:
        correction = memory[CORRECTION : CORRECTION + ERRORS]
        for axis in range(3):
            position_error = memory[fix + axis] - memory[saved + axis]
            velocity_error = memory[velocity + axis] - memory[saved + 3 + axis]
            correction[D_POSITION + axis] = _GPS_POSITION_GAIN * position_error
            correction[D_VELOCITY + axis] = (_GPS_VELOCITY_GAIN * velocity_error
                                             + _GPS_CROSS_GAIN * position_error)
        interval = memory[ACCUMULATED_TIME]
        if interval > 0.0:  # the tilt that makes the velocity drift: δv = T·(δθ × f)
            fn = memory[ACCUMULATED_FORCE] / interval
            fe = memory[ACCUMULATED_FORCE + 1] / interval
            fd = memory[ACCUMULATED_FORCE + 2] / interval
            force2 = fn * fn + fe * fe + fd * fd
            gravity = params[P.GRAVITY]
            # only under a specific force of the order of g: a small one tells the tilt badly
            if gravity > 0.0 and force2 > (0.5 * gravity) ** 2:
                vn = memory[velocity] - memory[saved + 3]
                ve = memory[velocity + 1] - memory[saved + 4]
                vd = memory[velocity + 2] - memory[saved + 5]
                scale = _GPS_TILT_GAIN / (interval * force2)
                tx = scale * (fe * vd - fd * ve)
                ty = scale * (fd * vn - fn * vd)
                tz = scale * (fn * ve - fe * vn)
                size = math.sqrt(tx * tx + ty * ty + tz * tz)
                shrink = _GPS_TILT_LIMIT / size if size > _GPS_TILT_LIMIT else 1.0
                correction[D_ATTITUDE] = shrink * tx
                correction[D_ATTITUDE + 1] = shrink * ty
                correction[D_ATTITUDE + 2] = shrink * tz
            memory[ACCUMULATED_TIME] = 0.0
            for axis in range(3):
                memory[ACCUMULATED_FORCE + axis] = 0.0
        _inject(memory)
        return
    _propagate_covariance(params, memory)
    correlated = params[P.GPS_CORRELATION_TIME] > 0.0
    sigma = gps_sigma(params)
    for axis in range(3):
        if correlated:  # z = p + e, with only the floor of white noise beside e
            innovation = memory[fix + axis] - memory[saved + axis] - memory[saved + 6 + axis]
            _scalar_update(memory, D_POSITION + axis, 1.0, D_GPS_ERROR + axis, 1.0, -1, 0.0,
                           innovation, FLOOR_POSITION ** 2)
        else:
            innovation = memory[fix + axis] - memory[saved + axis]
            _scalar_update(memory, D_POSITION + axis, 1.0, -1, 0.0, -1, 0.0, innovation,
                           max(sigma[axis], FLOOR_POSITION) ** 2)
    speed = max(params[P.GPS_VELOCITY_NOISE], FLOOR_VELOCITY) ** 2
    for axis in range(3):
        innovation = memory[velocity + axis] - memory[saved + 3 + axis]
        _scalar_update(memory, D_VELOCITY + axis, 1.0, -1, 0.0, -1, 0.0, innovation, speed)
    _inject(memory)


@jit
def _barometer(params: np.ndarray, memory: np.ndarray, complementary: bool) -> None:
    reading = memory[SN.BARO]
    if params[P.ATMOSPHERE] != P.ATMOSPHERE_NONE:
        reading = geometric_altitude(reading)
    measured = reading - params[P.ORIGIN_ELEVATION]  # altitude above the origin, with drift
    _begin(memory)
    if complementary:
        error = measured - (-memory[POSITION + 2])
        correction = memory[CORRECTION : CORRECTION + ERRORS]
        correction[D_POSITION + 2] = -_BARO_POSITION_GAIN * error
        correction[D_VELOCITY + 2] = -_BARO_VELOCITY_GAIN * error
        _inject(memory)
        return
    _propagate_covariance(params, memory)
    innovation = measured - (-memory[POSITION + 2] + memory[BARO_DRIFT])
    _scalar_update(memory, D_POSITION + 2, -1.0, D_BARO_DRIFT, 1.0, -1, 0.0, innovation,
                   max(params[P.BARO_NOISE], FLOOR_POSITION) ** 2)
    _inject(memory)


@jit
def _magnetometer(params: np.ndarray, memory: np.ndarray, complementary: bool) -> None:
    estimated = heading(memory[QUATERNION], memory[QUATERNION + 1], memory[QUATERNION + 2],
                        memory[QUATERNION + 3])
    innovation = wrapped(memory[SN.MAGNETOMETER] - estimated)
    _begin(memory)
    r00, _, _, r10, _, _, r20, _, _ = _rotation(memory)
    horizontal = r00 * r00 + r10 * r10
    if horizontal < 0.05:  # the heading is undefined near ±90° of pitch
        return
    if complementary:
        memory[CORRECTION + D_ATTITUDE + 2] = _HEADING_GAIN * innovation
        _inject(memory)
        return
    _propagate_covariance(params, memory)
    _scalar_update(memory, D_ATTITUDE, -r00 * r20 / horizontal, D_ATTITUDE + 1,
                   -r10 * r20 / horizontal, D_ATTITUDE + 2, 1.0, innovation,
                   max(params[P.MAGNETOMETER_NOISE], FLOOR_ANGLE) ** 2)
    _inject(memory)


@jit
def attitude_error(state: np.ndarray, memory: np.ndarray) -> tuple[float, float, float]:
    """The attitude error in NED, the rotation vector of ``q_true ⊗ q̂⁻¹`` (rad)."""
    qw, qx, qy, qz = quaternion_product(state[S.QW], state[S.QX], state[S.QY], state[S.QZ],
                                        memory[QUATERNION], -memory[QUATERNION + 1],
                                        -memory[QUATERNION + 2], -memory[QUATERNION + 3])
    return rotation_vector(qw, qx, qy, qz)


@jit
def _nees(state: np.ndarray, memory: np.ndarray) -> float:
    """``eᵀ P⁻¹ e`` of the true position, velocity and attitude error (Cholesky of P's 9×9
    block, in the work space)."""
    covariance = _covariance(memory)
    work = memory[WORK : WORK + NEES_SIZE * NEES_SIZE + NEES_SIZE]
    lower = work[: NEES_SIZE * NEES_SIZE].reshape((NEES_SIZE, NEES_SIZE))
    solved = work[NEES_SIZE * NEES_SIZE :]
    velocity = state_ned_velocity(state)
    turn = attitude_error(state, memory)
    for axis in range(3):
        solved[axis] = state[S.X + axis] - memory[POSITION + axis]
        solved[3 + axis] = velocity[axis] - memory[VELOCITY + axis]
        solved[6 + axis] = turn[axis]
    for i in range(NEES_SIZE):
        for j in range(i + 1):
            total = covariance[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            if i == j:
                if not total > 0.0:
                    return math.nan
                lower[i, i] = math.sqrt(total)
            else:
                lower[i, j] = total / lower[j, j]
    result = 0.0
    for i in range(NEES_SIZE):
        total = solved[i]
        for k in range(i):
            total -= lower[i, k] * solved[k]
        solved[i] = total / lower[i, i]
        result += solved[i] * solved[i]
    return result


@jit
def _deliver(params: np.ndarray, memory: np.ndarray, step: float, kind: float) -> None:
    """Take every queued fix whose delay has passed off the queue into the latest samples, and
    (unless the estimator is ideal) correct the estimate with it."""
    while memory[SN.QUEUE_COUNT] > 0.0:
        head = int(memory[SN.QUEUE_HEAD])
        slot = SN.QUEUE + head * SN.QUEUE_ROW
        if memory[slot + SN.QUEUE_DELIVER] > step:
            break
        memory[SN.QUEUE_HEAD] = (head + 1) % SN.MAX_QUEUE
        memory[SN.QUEUE_COUNT] -= 1.0
        if kind != P.ESTIMATOR_IDEAL:
            _gps_fix(params, memory, slot, kind == P.ESTIMATOR_COMPLEMENTARY)
        for k in range(3):
            memory[SN.GPS + k] = memory[slot + SN.QUEUE_POSITION + k]
            memory[SN.GPS + 3 + k] = memory[slot + SN.QUEUE_VELOCITY + k]
        memory[SN.GPS + 2] = -memory[SN.GPS + 2]  # altitude, not NED z


@jit
def estimated_state(state: np.ndarray, params: np.ndarray, memory: np.ndarray,
                    out: np.ndarray) -> None:
    """The state the controller flies on (20 entries, as the kernel's): the estimate's position,
    body velocity, bias-corrected rates and attitude; the rotor speeds are the true ones (the
    ESCs report them)."""
    if params[P.ESTIMATOR] == P.ESTIMATOR_IDEAL:
        for j in range(S.SIZE):
            out[j] = state[j]
        return
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(memory)
    u, v, w = rotate_back(r00, r01, r02, r10, r11, r12, r20, r21, r22, memory[VELOCITY],
                          memory[VELOCITY + 1], memory[VELOCITY + 2])
    for axis in range(3):
        out[S.X + axis] = memory[POSITION + axis]
        out[S.P + axis] = memory[RATE + axis]
    out[S.U] = u
    out[S.V] = v
    out[S.W] = w
    qw = memory[QUATERNION]
    qx = memory[QUATERNION + 1]
    qy = memory[QUATERNION + 2]
    qz = memory[QUATERNION + 3]
    roll, pitch, yaw = euler_from_quaternion(qw, qx, qy, qz, memory[ROLL_NEAR], memory[YAW_NEAR])
    memory[ROLL_NEAR] = roll
    memory[YAW_NEAR] = yaw
    out[S.ROLL] = roll
    out[S.PITCH] = pitch
    out[S.YAW] = yaw
    for k in range(4):
        out[S.ROTOR + k] = state[S.ROTOR + k]
    out[S.QW] = qw
    out[S.QX] = qx
    out[S.QY] = qy
    out[S.QZ] = qz


@jit
def sense_and_estimate(state: np.ndarray, params: np.ndarray, memory: np.ndarray, dt: float,
                       out: np.ndarray) -> tuple[float, float, float, float, float]:
    """Sample the sensors at the true ``state``, bring the estimate up to this step and write
    the state the controller sees into ``out``.

    Returns this step's squared position, horizontal and attitude errors of the estimate (m²,
    m², rad²), the NEES if it was measured at this step (every covariance period, after the
    step's updates; else −1) and the squared horizontal error of a GPS fix taken at this step
    (else −1).
    """
    step = memory[SN.STEP]
    SN.sense(state, params, memory, dt)
    kind = params[P.ESTIMATOR]
    gps_error2 = memory[SN.GPS_FIX_ERROR2] if memory[SN.GPS_TAKEN] == 1.0 else -1.0
    if kind == P.ESTIMATOR_IDEAL:  # the fixes are only logged as they arrive
        _deliver(params, memory, step, kind)
        estimated_state(state, params, memory, out)
        return 0.0, 0.0, 0.0, -1.0, gps_error2
    complementary = kind == P.ESTIMATOR_COMPLEMENTARY
    nees = -1.0
    if memory[STARTED] == 0.0:
        _initialise(state, params, memory)
    elif memory[SN.NEW_IMU] == 1.0:
        _predict(params, memory, complementary)
        if not complementary and (memory[ACCUMULATED_TIME]
                                  >= params[P.COVARIANCE_PERIOD] - 0.5 * dt):
            _propagate_covariance(params, memory)
    if memory[SN.GPS_TAKEN] == 1.0:  # save the estimate the fix will be compared with
        count = int(memory[SN.QUEUE_COUNT])
        slot = (SN.QUEUE + ((int(memory[SN.QUEUE_HEAD]) + count - 1) % SN.MAX_QUEUE)
                * SN.QUEUE_ROW + SN.QUEUE_SNAPSHOT)
        for axis in range(3):
            memory[slot + axis] = memory[POSITION + axis]
            memory[slot + 3 + axis] = memory[VELOCITY + axis]
            memory[slot + 6 + axis] = memory[GPS_ERROR + axis]
    _deliver(params, memory, step, kind)
    if memory[SN.NEW_BARO] == 1.0:
        _barometer(params, memory, complementary)
    if memory[SN.NEW_MAGNETOMETER] == 1.0:
        _magnetometer(params, memory, complementary)
    # measured where the estimate is of this instant: at an IMU sample (between them it is held)
    if (not complementary and memory[SN.NEW_IMU] == 1.0
            and step * dt >= memory[NEES_NEXT] - 0.5 * dt):
        _propagate_covariance(params, memory)  # (nothing to do if an update just did)
        nees = _nees(state, memory)
        memory[NEES] = nees
        memory[NEES_NEXT] += params[P.COVARIANCE_PERIOD]
    estimated_state(state, params, memory, out)
    horizontal2 = 0.0
    position2 = 0.0
    for axis in range(3):
        error = state[S.X + axis] - memory[POSITION + axis]
        position2 += error * error
        if axis < 2:
            horizontal2 += error * error
    tx, ty, tz = attitude_error(state, memory)
    return position2, horizontal2, tx * tx + ty * ty + tz * tz, nees, gps_error2


@jit
def log_row(estimated: np.ndarray, params: np.ndarray, memory: np.ndarray,
            estimate_row: np.ndarray, sample_row: np.ndarray) -> None:
    """One row of the estimate's columns (:data:`ESTIMATE_COLUMNS`, from ``estimated``, the
    state the controller saw) and of the latest samples (:data:`SAMPLE_COLUMNS`)."""
    for j in range(3):
        estimate_row[j] = estimated[S.X + j]
    estimate_row[2] = -estimated[S.Z]
    for j in range(3, 12):
        estimate_row[j] = estimated[j]
    if params[P.ESTIMATOR] == P.ESTIMATOR_EKF:
        covariance = _covariance(memory)
        for j in range(3):
            estimate_row[12 + j] = math.sqrt(max(covariance[j, j], 0.0))
        estimate_row[15] = memory[NEES]
    elif params[P.ESTIMATOR] == P.ESTIMATOR_IDEAL:
        for j in range(12, 15):
            estimate_row[j] = 0.0
        estimate_row[15] = math.nan
    else:
        for j in range(12, 16):
            estimate_row[j] = math.nan
    for j in range(14):
        sample_row[j] = memory[SN.GYRO + j]
