"""What the vehicle can measure, inside compiled code: IMU, GPS, barometer, magnetometer.

Everything reads the ``SENSING .. GPS_OUTAGES`` entries of the parameter vector
(:mod:`quadpilot.core.params`) and keeps its state in the per-vehicle array ``memory``
(:data:`MEMORY_SIZE` float64 values, all zeros for a flight that has sensed nothing yet), which
the estimator (:mod:`quadpilot.core.estimation`) shares: its part starts at :data:`ESTIMATE`.

**When a sensor samples.**  Step ``k`` (time ``k·dt``) takes a sample of a sensor of rate ``f``
when ``floor(k·dt·f) + 1`` samples are due and fewer were taken (rate 0: every step), so a rate
that does not divide the loop's gives samples on the next step after each tick.  The GPS, the
barometer and the magnetometer are read with the IMU (on the next IMU sample after their tick),
so that what they measure and the estimate they are compared with are of the same instant.
The interval ``T`` of a sample is the time since the sensor's previous one.

**IMU** (body FRD).  Each sample is what a strapdown IMU integrates over its interval: the
gyroscope reports the rotation vector of ``q_previous⁻¹ ⊗ q_now`` divided by ``T`` and the
accelerometer the specific force ``R_previousᵀ(v_now − v_previous − g·e3·T)/T`` (NED velocity),
each plus its bias and white noise of standard deviation ``N/√T`` (``N`` the noise density, so
that the Allan deviation at τ is ``N/√τ``).  The biases start at ``initial_bias·ε`` and walk by
``K·√T·ε`` per sample (Allan deviation ``K·√(τ/3)``).  With no noise, an estimator that
integrates these samples (rotation by ``exp(ω·T)``, velocity by ``R·f·T + g·e3·T``) reproduces
the true attitude and velocity to rounding.

**GPS** (NED position and velocity).  The position error is a first-order Gauss–Markov process
``e ← a·e + σ·√(1 − a²)·ε`` with ``a = exp(−T/τ)`` (white for τ = 0), drawn from its stationary
distribution at the start; the velocity error is white.  A fix taken at step ``k`` reaches the
estimator ``round(delay/dt)`` steps later (a queue of :data:`MAX_QUEUE` fixes); during an outage
``[start, end)`` no fix is taken.

**Barometer**: the pressure altitude (geopotential metres above mean sea level) of the pressure
that the 1976 standard atmosphere gives at the vehicle's geometric altitude
``origin_elevation + altitude`` (with ``atmosphere: none``, that altitude itself), plus a drift
that walks by ``drift·√T·ε`` and white noise.  **Magnetometer**: the heading ``atan2(r10, r00)``
plus white noise, in (−π, π].

**Random numbers**: the counter-based generator of :mod:`quadpilot.core.wind`, one stream per
sensor keyed by the sensors' seed, sample ``n`` of a sensor using a fixed block of its stream, so
that a sample depends only on (seed, sensor, sample number) and the path flown.
"""

import math

import numpy as np

from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.atmosphere import (
    EARTH_RADIUS,
    GAS_CONSTANT,
    LAYER_BASE_HEIGHT,
    LAYER_BASE_PRESSURE,
    LAYER_BASE_TEMPERATURE,
    LAYER_COUNT,
    LAYER_LAPSE_RATE,
    MOLAR_MASS,
    STANDARD_GRAVITY,
    temperature_pressure_density,
)
from quadpilot.core.dynamics import quaternion_rotation, rotate_back, state_ned_velocity
from quadpilot.core.wind import UNIFORMS_PER_PAIR, _key, _mix, gaussian_pair

# The sensors' part of the memory
STEP = 0  # steps sensed so far
IMU_COUNT = 1  # samples taken so far, per sensor
GPS_COUNT = 2
BARO_COUNT = 3
MAGNETOMETER_COUNT = 4
IMU_LAST_STEP = 5  # the step of each sensor's last sample
GPS_LAST_STEP = 6
BARO_LAST_STEP = 7
GYRO_BIAS = 8  # the true biases, x y z (FRD)
ACCEL_BIAS = 11
GPS_ERROR = 14  # the GPS position's Gauss–Markov error, north east down
BARO_DRIFT_NOW = 17  # the barometer's drift, m
IMU_QUATERNION = 18  # the true attitude and NED velocity at the IMU's last sample
IMU_VELOCITY = 22
GYRO = 25  # the latest samples: gyro rad/s and accelerometer m/s² (FRD)
ACCEL = 28
GPS = 31  # the latest fix delivered: x, y, altitude (m), v north, east, down (m/s)
BARO = 37  # the latest pressure altitude, m
MAGNETOMETER = 38  # the latest heading, rad
NEW_IMU = 39  # 1 when this step took a sample of the sensor
IMU_INTERVAL = 40  # s, that sample's interval
NEW_BARO = 41
NEW_MAGNETOMETER = 42
GPS_TAKEN = 43  # 1 when this step took a GPS fix (now queued at the tail)
GPS_FIX_ERROR2 = 44  # that fix's squared horizontal error, m²
QUEUE_HEAD = 45  # the oldest queued fix
QUEUE_COUNT = 46
QUEUE = 48  # MAX_QUEUE rows of QUEUE_ROW
QUEUE_ROW = 16  # [deliver step, NED position 3, NED velocity 3, the estimate when taken: 9]
QUEUE_DELIVER = 0
QUEUE_POSITION = 1
QUEUE_VELOCITY = 4
QUEUE_SNAPSHOT = 7  # the estimator's position, velocity and GPS error when the fix was taken
MAX_QUEUE = 32
ESTIMATE = QUEUE + MAX_QUEUE * QUEUE_ROW  # where the estimator's part begins

# The salts that give each sensor its own stream of the sensors' key
STREAM_IMU = 1
STREAM_GPS = 2
STREAM_BARO = 3
STREAM_MAGNETOMETER = 4
STREAM_INITIAL = 5  # the estimator's initial error
_STREAM_STRIDE = np.uint64(0xD1B54A32D192ED03)
_PER_PAIR = np.uint64(UNIFORMS_PER_PAIR)
_DUE_SLACK = 1e-9  # a sample due at k·dt·f = n is not lost to rounding


@jit
def stream(params: np.ndarray, salt: int) -> np.uint64:
    """The key of the sensor stream ``salt`` (one of the ``STREAM_*``)."""
    base = _key(params[P.SENSOR_SEED_HIGH], params[P.SENSOR_SEED_LOW])
    return _mix(base + np.uint64(salt) * _STREAM_STRIDE)


@jit
def normals(key: np.uint64, sample: float, pairs: int, index: int) -> tuple[float, float]:
    """The pair ``index`` of the ``pairs`` pairs of standard normal numbers of ``sample``."""
    block = np.uint64(sample) * np.uint64(pairs) + np.uint64(index)
    return gaussian_pair(key, block * _PER_PAIR)


@jit
def due(step: float, dt: float, rate: float, taken: float) -> bool:
    """Whether a sensor of ``rate`` Hz (0: every step) that took ``taken`` samples takes one at
    ``step``."""
    if rate <= 0.0:
        return True
    return math.floor(step * dt * rate + _DUE_SLACK) + 1.0 > taken


@jit
def rotation_vector(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """The rotation vector (axis·angle, rad) of a unit quaternion, the shorter way round."""
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    norm = math.sqrt(qx * qx + qy * qy + qz * qz)
    if norm < 1e-300:
        return 2.0 * qx, 2.0 * qy, 2.0 * qz
    scale = 2.0 * math.atan2(norm, qw) / norm
    return scale * qx, scale * qy, scale * qz


@jit
def quaternion_product(aw: float, ax: float, ay: float, az: float, bw: float, bx: float,
                       by: float, bz: float) -> tuple[float, float, float, float]:
    """The Hamilton product ``a ⊗ b``."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@jit
def quaternion_exp(x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """The unit quaternion of the rotation vector ``(x, y, z)`` (rad)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return 1.0, 0.5 * x, 0.5 * y, 0.5 * z
    half = 0.5 * angle
    scale = math.sin(half) / angle
    return math.cos(half), scale * x, scale * y, scale * z


@jit
def heading(qw: float, qx: float, qy: float, qz: float) -> float:
    """The heading (yaw) of the attitude ``q``: atan2(r10, r00), in (−π, π]."""
    return math.atan2(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))


@jit
def wrapped(angle: float) -> float:
    """``angle`` brought into (−π, π]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@jit
def pressure_altitude(pressure: float) -> float:
    """The pressure altitude of ``pressure`` (Pa): the geopotential height (m) at which the 1976
    standard atmosphere has that pressure (its layers' relation inverted exactly)."""
    index = 0
    for layer in range(1, LAYER_COUNT):
        if LAYER_BASE_PRESSURE[layer] >= pressure:
            index = layer
    base_temperature = LAYER_BASE_TEMPERATURE[index]
    lapse_rate = LAYER_LAPSE_RATE[index]
    ratio = pressure / LAYER_BASE_PRESSURE[index]
    if lapse_rate == 0.0:
        return float(LAYER_BASE_HEIGHT[index] - (GAS_CONSTANT * base_temperature
                                                 / (STANDARD_GRAVITY * MOLAR_MASS))
                     * math.log(ratio))
    exponent = -GAS_CONSTANT * lapse_rate / (STANDARD_GRAVITY * MOLAR_MASS)
    return float(LAYER_BASE_HEIGHT[index]
                 + (base_temperature / lapse_rate) * (ratio ** exponent - 1.0))


@jit
def geometric_altitude(geopotential: float) -> float:
    """The geometric altitude (m) of a geopotential height (m), the standard's r0."""
    return EARTH_RADIUS * geopotential / (EARTH_RADIUS - geopotential)


@jit
def barometer_reading(params: np.ndarray, altitude: float) -> float:
    """What a perfect barometer reads at ``altitude`` above the origin: the pressure altitude
    (m above mean sea level; with no atmosphere model, the altitude above mean sea level)."""
    above_sea = params[P.ORIGIN_ELEVATION] + altitude
    if params[P.ATMOSPHERE] == P.ATMOSPHERE_NONE:
        return float(above_sea)
    return float(pressure_altitude(temperature_pressure_density(above_sea)[1]))


@jit
def gps_sigma(params: np.ndarray) -> tuple[float, float, float]:
    """The GPS position error's 1σ, north, east and down, m."""
    horizontal = params[P.GPS_HORIZONTAL_NOISE]
    return horizontal, horizontal, params[P.GPS_VERTICAL_NOISE]


@jit
def in_outage(params: np.ndarray, time: float) -> bool:
    """Whether ``time`` (s) falls in one of the GPS outages ``[start, end)``."""
    for k in range(int(params[P.GPS_OUTAGE_COUNT])):
        start = params[P.GPS_OUTAGES + 2 * k]
        end = params[P.GPS_OUTAGES + 2 * k + 1]
        if start <= time < end:
            return True
    return False


@jit
def delay_steps(params: np.ndarray, dt: float) -> int:
    """The GPS's delay in whole steps."""
    return int(round(params[P.GPS_DELAY] / dt))  # noqa: RUF046 (numba's round is a float)


@jit
def _start(state: np.ndarray, params: np.ndarray, memory: np.ndarray) -> None:
    """The sensors' first step: the biases and the GPS error drawn, the IMU's reference set."""
    key = stream(params, STREAM_IMU)
    gyro_bias = params[P.GYRO_INITIAL_BIAS]
    accel_bias = params[P.ACCEL_INITIAL_BIAS]
    for pair in range(3):  # pair j: gyro and accelerometer bias of axis j
        a, b = normals(key, 0.0, 9, 6 + pair)
        memory[GYRO_BIAS + pair] = gyro_bias * a
        memory[ACCEL_BIAS + pair] = accel_bias * b
    key = stream(params, STREAM_GPS)
    a, b = normals(key, 0.0, 4, 3)
    c, _ = normals(key, 0.0, 4, 2)
    if params[P.GPS_CORRELATION_TIME] > 0.0:  # a process already under way
        sigma = gps_sigma(params)
        memory[GPS_ERROR] = sigma[0] * a
        memory[GPS_ERROR + 1] = sigma[1] * b
        memory[GPS_ERROR + 2] = sigma[2] * c
    for k in range(4):
        memory[IMU_QUATERNION + k] = state[S.QW + k]
    _reference_velocity(state, memory)
    for k in range(GYRO, MAGNETOMETER + 1):  # no sample, no fix, no reading yet
        memory[k] = math.nan
    memory[QUEUE_HEAD] = 0.0
    memory[QUEUE_COUNT] = 0.0


@jit
def _reference_velocity(state: np.ndarray, memory: np.ndarray) -> tuple[float, float, float]:
    """Store the state's NED velocity as the IMU's reference; returns the previous one."""
    north, east, down = state_ned_velocity(state)
    before = (memory[IMU_VELOCITY], memory[IMU_VELOCITY + 1], memory[IMU_VELOCITY + 2])
    memory[IMU_VELOCITY] = north
    memory[IMU_VELOCITY + 1] = east
    memory[IMU_VELOCITY + 2] = down
    return before


@jit
def _sample_imu(state: np.ndarray, params: np.ndarray, memory: np.ndarray, step: float,
                dt: float) -> None:
    interval = (step - memory[IMU_LAST_STEP]) * dt
    q0w = memory[IMU_QUATERNION]
    q0x = memory[IMU_QUATERNION + 1]
    q0y = memory[IMU_QUATERNION + 2]
    q0z = memory[IMU_QUATERNION + 3]
    # the rotation over the interval, in the body frame at its start: q_previous⁻¹ ⊗ q_now
    dw, dx, dy, dz = quaternion_product(q0w, -q0x, -q0y, -q0z, state[S.QW], state[S.QX],
                                        state[S.QY], state[S.QZ])
    turn_x, turn_y, turn_z = rotation_vector(dw, dx, dy, dz)
    v0n, v0e, v0d = _reference_velocity(state, memory)
    gravity = params[P.GRAVITY]
    dvn = memory[IMU_VELOCITY] - v0n
    dve = memory[IMU_VELOCITY + 1] - v0e
    dvd = memory[IMU_VELOCITY + 2] - v0d - gravity * interval
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quaternion_rotation(q0w, q0x, q0y, q0z)
    fx, fy, fz = rotate_back(r00, r01, r02, r10, r11, r12, r20, r21, r22, dvn, dve, dvd)
    for k in range(4):
        memory[IMU_QUATERNION + k] = state[S.QW + k]
    key = stream(params, STREAM_IMU)
    sample = memory[IMU_COUNT]
    walk_gyro = params[P.GYRO_BIAS_RANDOM_WALK] * math.sqrt(interval)
    walk_accel = params[P.ACCEL_BIAS_RANDOM_WALK] * math.sqrt(interval)
    white_gyro = params[P.GYRO_NOISE_DENSITY] / math.sqrt(interval)
    white_accel = params[P.ACCEL_NOISE_DENSITY] / math.sqrt(interval)
    rates = (turn_x / interval, turn_y / interval, turn_z / interval)
    forces = (fx / interval, fy / interval, fz / interval)
    for axis in range(3):  # pairs: (gyro walk, accel walk) and (gyro noise, accel noise)
        walk_g, walk_a = normals(key, sample + 1.0, 9, axis)
        noise_g, noise_a = normals(key, sample + 1.0, 9, 3 + axis)
        memory[GYRO_BIAS + axis] += walk_gyro * walk_g
        memory[ACCEL_BIAS + axis] += walk_accel * walk_a
        memory[GYRO + axis] = rates[axis] + memory[GYRO_BIAS + axis] + white_gyro * noise_g
        memory[ACCEL + axis] = forces[axis] + memory[ACCEL_BIAS + axis] + white_accel * noise_a
    memory[IMU_INTERVAL] = interval


@jit
def _sample_gps(state: np.ndarray, params: np.ndarray, memory: np.ndarray, step: float,
                dt: float) -> None:
    key = stream(params, STREAM_GPS)
    sample = memory[GPS_COUNT] + 1.0
    correlation = params[P.GPS_CORRELATION_TIME]
    sigma = gps_sigma(params)
    n0, n1 = normals(key, sample, 4, 0)
    n2, n3 = normals(key, sample, 4, 1)
    n4, n5 = normals(key, sample, 4, 2)
    position_noise = (n0, n1, n2)
    velocity_noise = (n3, n4, n5)
    if correlation > 0.0:
        decay = math.exp(-(step - memory[GPS_LAST_STEP]) * dt / correlation)
        spread = math.sqrt(max(1.0 - decay * decay, 0.0))
        for axis in range(3):
            memory[GPS_ERROR + axis] = (decay * memory[GPS_ERROR + axis]
                                        + sigma[axis] * spread * position_noise[axis])
    else:
        for axis in range(3):
            memory[GPS_ERROR + axis] = sigma[axis] * position_noise[axis]
    velocity = state_ned_velocity(state)
    count = int(memory[QUEUE_COUNT])
    if count == MAX_QUEUE:  # cannot happen within the validated delay; the oldest fix is lost
        memory[QUEUE_HEAD] = (memory[QUEUE_HEAD] + 1.0) % MAX_QUEUE
        count -= 1
    slot = QUEUE + ((int(memory[QUEUE_HEAD]) + count) % MAX_QUEUE) * QUEUE_ROW
    memory[slot + QUEUE_DELIVER] = step + delay_steps(params, dt)
    for axis in range(3):
        memory[slot + QUEUE_POSITION + axis] = state[S.X + axis] + memory[GPS_ERROR + axis]
        memory[slot + QUEUE_VELOCITY + axis] = (velocity[axis] + params[P.GPS_VELOCITY_NOISE]
                                                * velocity_noise[axis])
    memory[QUEUE_COUNT] = count + 1.0
    memory[GPS_TAKEN] = 1.0
    memory[GPS_FIX_ERROR2] = memory[GPS_ERROR] ** 2 + memory[GPS_ERROR + 1] ** 2


@jit
def _sample_baro(state: np.ndarray, params: np.ndarray, memory: np.ndarray, step: float,
                 dt: float) -> None:
    key = stream(params, STREAM_BARO)
    walk, noise = normals(key, memory[BARO_COUNT] + 1.0, 1, 0)
    interval = (step - memory[BARO_LAST_STEP]) * dt
    memory[BARO_DRIFT_NOW] += params[P.BARO_DRIFT] * math.sqrt(interval) * walk
    memory[BARO] = (barometer_reading(params, -state[S.Z]) + memory[BARO_DRIFT_NOW]
                    + params[P.BARO_NOISE] * noise)


@jit
def _sample_magnetometer(state: np.ndarray, params: np.ndarray, memory: np.ndarray) -> None:
    key = stream(params, STREAM_MAGNETOMETER)
    noise, _ = normals(key, memory[MAGNETOMETER_COUNT] + 1.0, 1, 0)
    memory[MAGNETOMETER] = wrapped(heading(state[S.QW], state[S.QX], state[S.QY], state[S.QZ])
                                   + params[P.MAGNETOMETER_NOISE] * noise)


@jit
def sense(state: np.ndarray, params: np.ndarray, memory: np.ndarray, dt: float) -> None:
    """Take this step's samples of the true ``state``: set the ``NEW_*`` and ``GPS_TAKEN`` flags
    and the latest readings; a GPS fix joins the queue (the estimator takes it off when it is
    delivered).  The first call only draws the biases and sets the IMU's reference."""
    step = memory[STEP]
    memory[NEW_IMU] = 0.0
    memory[NEW_BARO] = 0.0
    memory[NEW_MAGNETOMETER] = 0.0
    memory[GPS_TAKEN] = 0.0
    if step == 0.0:
        _start(state, params, memory)
    elif due(step, dt, params[P.IMU_RATE], memory[IMU_COUNT] + 1.0):
        _sample_imu(state, params, memory, step, dt)
        memory[IMU_COUNT] += 1.0
        memory[IMU_LAST_STEP] = step
        memory[NEW_IMU] = 1.0
    # the other sensors are read with the IMU, so that the estimate they are compared with (the
    # IMU's, up to date at its samples) is of the same instant: a sensor falls due on the next
    # IMU sample after its tick
    aligned = step == 0.0 or memory[NEW_IMU] == 1.0
    if aligned and due(step, dt, params[P.GPS_RATE], memory[GPS_COUNT]):
        # counted taken even in an outage, when no fix comes
        taken = math.floor(step * dt * params[P.GPS_RATE] + _DUE_SLACK) + 1.0
        if not in_outage(params, step * dt):
            _sample_gps(state, params, memory, step, dt)
            memory[GPS_LAST_STEP] = step
        memory[GPS_COUNT] = taken
    if aligned and due(step, dt, params[P.BARO_RATE], memory[BARO_COUNT]):
        _sample_baro(state, params, memory, step, dt)
        memory[BARO_COUNT] += 1.0
        memory[BARO_LAST_STEP] = step
        memory[NEW_BARO] = 1.0
    if aligned and due(step, dt, params[P.MAGNETOMETER_RATE], memory[MAGNETOMETER_COUNT]):
        _sample_magnetometer(state, params, memory)
        memory[MAGNETOMETER_COUNT] += 1.0
        memory[NEW_MAGNETOMETER] = 1.0
    memory[STEP] = step + 1.0


@jit
def imu_series(params: np.ndarray, state: np.ndarray, dt: float, samples: int,
               gyro: np.ndarray, accel: np.ndarray, times: np.ndarray) -> None:
    """The first ``samples`` IMU samples of a vehicle held at ``state`` (at rest), stepped by
    ``dt``: their times (s), gyro (rad/s) and accelerometer (m/s²) readings, (samples, 3)."""
    memory = np.zeros(ESTIMATE)
    taken = 0
    while taken < samples:
        sense(state, params, memory, dt)
        if memory[NEW_IMU] == 1.0:
            times[taken] = memory[IMU_LAST_STEP] * dt
            for axis in range(3):
                gyro[taken, axis] = memory[GYRO + axis]
                accel[taken, axis] = memory[ACCEL + axis]
            taken += 1
