"""What the vehicle can measure, and the estimator that turns it into a state (docs/sensors.md).

:class:`Sensors` describes an IMU, a GPS, a barometer and a magnetometer, starting from a preset
(``ideal``: no noise; ``typical``: a consumer flight controller and GPS, each value's source in
:data:`TYPICAL_SOURCES`); :class:`Estimator` says what the controller flies on: the truth
(``ideal``, the default and the paper's), an error-state EKF or a complementary filter.  Both are
packed into the kernel's parameter vector (:func:`write_params`) and run compiled in every step
(:mod:`quadpilot.core.sensors`, :mod:`quadpilot.core.estimation`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
    model_validator,
)

from quadpilot._types import NonNegative, Number, Positive, sized
from quadpilot.core import params as P
from quadpilot.core import sensors as _sensors
from quadpilot.core import state as S
from quadpilot.core.atmosphere import STANDARD_GRAVITY
from quadpilot.errors import InputError, problem_words
from quadpilot.wind import SEED_LIMIT, Seed

SensorPreset = Literal["ideal", "typical"]
EstimatorType = Literal["ideal", "ekf", "complementary"]
ESTIMATOR_TYPES: tuple[EstimatorType, ...] = ("ideal", "ekf", "complementary")
DEGREE = math.pi / 180.0
MAX_GPS_DELAY_FIXES = _sensors.MAX_QUEUE - 2  # fixes that may wait in the queue at once
# The longest GPS delay the EKF fuses consistently: it takes a fix's delay into its innovation
# but not into its gain, which a review measured over 20 seeds to be right at 0.11 s (NEES 9.0,
# 9 for a consistent filter), nearly at 0.3 s (10.1), and over-confident beyond (13 at 0.5 s,
# divergent at 1 to 2 s)
MAX_GPS_DELAY = 0.3  # s


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class IMU(_Model):
    """Gyroscope and accelerometer (specific force), body FRD, sampled as a strapdown IMU
    integrates: each sample is the rotation and velocity change over its interval."""

    rate: Positive | None = Field(
        default=None, description="samples per second, Hz (null: every simulation step)")
    gyro_noise_density: NonNegative = Field(default=0.0,
                                            description="white rate noise N, rad/s/√Hz")
    accel_noise_density: NonNegative = Field(default=0.0, description="white noise, m/s²/√Hz")
    gyro_bias_random_walk: NonNegative = Field(
        default=0.0, description="rate random walk K, rad/s²/√Hz")
    accel_bias_random_walk: NonNegative = Field(
        default=0.0, description="bias random walk, m/s³/√Hz")
    gyro_initial_bias: NonNegative = Field(
        default=0.0, description="the bias at the start, rad/s, 1σ per axis (drawn from the seed)")
    accel_initial_bias: NonNegative = Field(
        default=0.0, description="the bias at the start, m/s², 1σ per axis (drawn from the seed)")


Outage = Annotated[tuple[NonNegative, NonNegative], sized(2, "[start, end] in seconds")]


class GPS(_Model):
    """Position and velocity fixes (NED), with a Gauss–Markov position error and a delay."""

    rate: Positive = Field(default=10.0, description="fixes per second, Hz")
    horizontal_noise: NonNegative = Field(default=0.0,
                                          description="position error, m, 1σ per axis")
    vertical_noise: NonNegative = Field(default=0.0, description="altitude error, m, 1σ")
    velocity_noise: NonNegative = Field(default=0.0,
                                        description="velocity error, m/s, 1σ per axis")
    correlation_time: NonNegative = Field(
        default=0.0,
        description="s: the position error is a first-order Gauss–Markov process (0 = white)")
    delay: Annotated[Number, Field(ge=0.0, le=MAX_GPS_DELAY)] = Field(
        default=0.0, description="s from taking a fix to the estimator receiving it, at most 0.3")
    outages: Annotated[list[Outage], Field(max_length=P.MAX_GPS_OUTAGES)] = Field(
        default_factory=list, description="[start, end] s: spans with no fix")

    @model_validator(mode="after")
    def _consistent(self) -> GPS:
        for index, (start, end) in enumerate(self.outages):
            if not end > start:
                raise ValueError(f"outages[{index}] = [{start:g}, {end:g}] ends before it "
                                 "starts: give [start, end] with end > start")
        return self


class Barometer(_Model):
    """Pressure altitude (the 1976 standard atmosphere's), with noise and a slow drift."""

    rate: Positive = Field(default=50.0, description="readings per second, Hz")
    noise: NonNegative = Field(default=0.0, description="m, 1σ")
    drift: NonNegative = Field(default=0.0, description="random walk of the reading, m/√s")


class Magnetometer(_Model):
    """Heading, as a compass gives it after calibration."""

    rate: Positive = Field(default=50.0, description="readings per second, Hz")
    noise: NonNegative = Field(default=0.0, description="degrees, 1σ")


SECTIONS: dict[str, type[_Model]] = {"imu": IMU, "gps": GPS, "baro": Barometer,
                                     "magnetometer": Magnetometer}
# the ideal preset: every section's defaults (no noise, no bias, no delay)
_IDEAL: dict[str, dict[str, Any]] = {
    name: {field: info.default for field, info in model.model_fields.items()
           if field != "outages"}
    for name, model in SECTIONS.items()}
_TYPICAL: dict[str, dict[str, Any]] = {
    "imu": {"rate": None,
            "gyro_noise_density": 0.0028 * DEGREE,  # 4.9e-5 rad/s/√Hz
            "accel_noise_density": 70e-6 * STANDARD_GRAVITY,  # 6.9e-4 m/s²/√Hz
            "gyro_bias_random_walk": 1e-5, "accel_bias_random_walk": 1e-4,
            "gyro_initial_bias": 0.1 * DEGREE, "accel_initial_bias": 0.05},
    "gps": {"rate": 10.0, "horizontal_noise": 0.5, "vertical_noise": 1.0,
            "velocity_noise": 0.05, "correlation_time": 0.0, "delay": 0.11},
    "baro": {"rate": 50.0, "noise": 0.1, "drift": 0.01},
    "magnetometer": {"rate": 50.0, "noise": 2.0},
}
PRESETS: dict[str, dict[str, dict[str, Any]]] = {"ideal": _IDEAL, "typical": _TYPICAL}
TYPICAL_SOURCES: dict[str, str] = {
    "imu.gyro_noise_density": "TDK InvenSense ICM-42688-P datasheet: 0.0028 °/s/√Hz",
    "imu.accel_noise_density": "ICM-42688-P datasheet: 70 µg/√Hz",
    "imu.gyro_bias_random_walk": "no datasheet figure; the order of Allan analyses of consumer "
                                 "MEMS gyros (1e-5 rad/s²/√Hz)",
    "imu.accel_bias_random_walk": "no datasheet figure; the order of Allan analyses of consumer "
                                  "MEMS accelerometers (1e-4 m/s³/√Hz)",
    "imu.gyro_initial_bias": "what the start-up gyro calibration of PX4 and ArduPilot leaves "
                             "(0.1 °/s); uncalibrated, the ICM-42688-P allows ±0.5 °/s",
    "imu.accel_initial_bias": "what an accelerometer calibration leaves (5 mg); uncalibrated, "
                              "the ICM-42688-P allows ±20 mg",
    "imu.rate": "every simulation step (the ICM-42688-P samples at up to 32 kHz)",
    "gps.rate": "u-blox NEO-M8N datasheet: 10 Hz navigation update with two constellations",
    "gps.horizontal_noise": "the fix noise PX4 (EKF2_GPS_P_NOISE) and ArduPilot "
                            "(EK3_POSNE_M_NSE) assume for u-blox M8/M9 receivers: 0.5 m. The "
                            "datasheet's 2.5 m CEP is a long-term figure whose slow part is not "
                            "in this preset (docs/sensors.md)",
    "gps.vertical_noise": "twice the horizontal, as satellite geometry gives (VDOP ≈ 2·HDOP)",
    "gps.velocity_noise": "u-blox NEO-M8N datasheet: velocity accuracy 0.05 m/s",
    "gps.correlation_time": "0: white, as the PX4 and ArduPilot filters assume",
    "gps.delay": "PX4's EKF2_GPS_DELAY default for u-blox receivers: 110 ms",
    "baro.noise": "TE MS5611-01BA03 datasheet: 0.012 mbar RMS at OSR 4096, about 0.1 m",
    "baro.rate": "MS5611 at OSR 4096: 8.2 ms a conversion, pressure and temperature in turn",
    "baro.drift": "no datasheet figure; our assumption: 0.3 m of wander in 15 minutes",
    "magnetometer.noise": "Honeywell HMC5883L datasheet: 1° to 2° heading accuracy",
    "magnetometer.rate": "HMC5883L: up to 75 Hz in continuous mode",
}


def _preset_name(data: dict[str, Any]) -> str:
    name = data.get("preset", "ideal")
    if name not in PRESETS:
        raise ValueError(f"unknown sensors preset {name!r}: {' or '.join(PRESETS)}")
    return str(name)


class Sensors(_Model):
    """The vehicle's sensors: ``preset`` gives every value, the sections override some of them.

    ``qp.Sensors()`` is the ideal set (no noise: a flight flown on the EKF then sees the truth
    to rounding); ``qp.Sensors(preset="typical", gps={"delay": 0.2})`` a consumer
    flight controller with a slower GPS.  ``seed`` picks the noise; without one a flight uses the
    seed it is given (a sweep gives every run its own), else 0.
    """

    preset: SensorPreset = Field(default="ideal", description="where unset values come from")
    imu: IMU = Field(default_factory=IMU)
    gps: GPS = Field(default_factory=GPS)
    baro: Barometer = Field(default_factory=Barometer)
    magnetometer: Magnetometer = Field(default_factory=Magnetometer)
    seed: Seed | None = Field(default=None, description="the noise's seed, 0 ≤ seed < 2^64")

    @model_validator(mode="before")
    @classmethod
    def _from_preset(cls, data: Any) -> Any:
        if isinstance(data, str):
            data = {"preset": data}
        if not isinstance(data, dict):
            return data
        name = _preset_name(data)
        merged = dict(data)
        for section, values in PRESETS[name].items():
            given = data.get(section)
            if isinstance(given, BaseModel):
                given = given.model_dump()
            if given is None or isinstance(given, dict):
                merged[section] = {**values, **(given or {})}
        return merged

    @model_serializer(mode="wrap")
    def _overrides_only(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Written as the preset and the values that differ from it, as a file would say it: so
        that the written form read back with another preset (a sweep's ``sensors.preset``) takes
        that preset's values, not this one's."""
        data: dict[str, Any] = handler(self)
        for section, values in PRESETS[self.preset].items():
            written = data.get(section)
            if not isinstance(written, dict):
                continue
            changed = {key: value for key, value in written.items()
                       if (key == "outages" and value) or (key != "outages"
                                                            and value != values.get(key))}
            if changed:
                data[section] = changed
            else:
                del data[section]
        return data

    @property
    def noiseless(self) -> bool:
        """Whether every noise, bias, drift and delay is zero."""
        imu, gps = self.imu, self.gps
        return not any((imu.gyro_noise_density, imu.accel_noise_density,
                        imu.gyro_bias_random_walk, imu.accel_bias_random_walk,
                        imu.gyro_initial_bias, imu.accel_initial_bias, gps.horizontal_noise,
                        gps.vertical_noise, gps.velocity_noise, gps.delay, gps.outages,
                        self.baro.noise, self.baro.drift, self.magnetometer.noise))



Angle = Annotated[Number, Field(ge=-90.0, le=90.0)]  # degrees: an alignment error, not a flip


class Estimator(_Model):
    """What the controller, guidance and the avoider fly on: the true state (``ideal``), an
    error-state EKF, or a complementary filter (docs/sensors.md).  A type name alone stands
    for ``{type: name}``."""

    type: EstimatorType = Field(default="ideal", description="ideal, ekf or complementary")
    initial_attitude_error: Annotated[
        tuple[Angle, Angle, Angle], sized(3, "[roll, pitch, yaw] in degrees"),
        Field(description="degrees: roll, pitch and yaw the estimate starts off by"),
    ] = (0.0, 0.0, 0.0)
    covariance_rate: Positive = Field(
        default=100.0, description="how often the EKF propagates its covariance, Hz")

    @model_validator(mode="before")
    @classmethod
    def _from_type(cls, data: Any) -> Any:
        return {"type": data} if isinstance(data, str) else data


def check_sensing(sensors: Sensors, estimator: Estimator, dt: float
                  ) -> list[tuple[tuple[str, ...], str, float]]:
    """What the loop step ``dt`` cannot fly with these: ``(path, message, value)`` for a rate
    above the loop's ``1/dt``, and for a GPS whose delay keeps more fixes waiting than the queue
    holds."""
    loop = 1.0 / dt
    problems: list[tuple[tuple[str, ...], str, float]] = []
    for name, rate in (("imu", sensors.imu.rate), ("gps", sensors.gps.rate),
                       ("baro", sensors.baro.rate), ("magnetometer", sensors.magnetometer.rate)):
        if rate is not None and rate > loop * (1.0 + 1e-9):
            problems.append((("sensors", name, "rate"), f"{rate:g} Hz is above the loop rate "
                             f"({loop:g} Hz, simulation.dt = {dt:g} s)", rate))
    if estimator.type == "ekf" and estimator.covariance_rate > loop * (1.0 + 1e-9):
        problems.append((("estimator", "covariance_rate"), f"{estimator.covariance_rate:g} Hz "
                         f"is above the loop rate ({loop:g} Hz)", estimator.covariance_rate))
    gps = sensors.gps
    waiting = gps.delay * min(gps.rate, loop)
    if not problems and waiting > MAX_GPS_DELAY_FIXES:
        problems.append((("sensors", "gps", "delay"), f"{gps.delay:g} s at {gps.rate:g} Hz "
                         f"keeps {waiting:g} fixes waiting; at most {MAX_GPS_DELAY_FIXES} may "
                         "be", gps.delay))
    return problems


def sensing_objects(sensors: Sensors | SensorPreset | None,
                    estimator: Estimator | EstimatorType | None
                    ) -> tuple[Sensors | None, Estimator | None]:
    """``sensors`` and ``estimator`` as objects: a preset name or an estimator type as such (a
    bad one is an :class:`~quadpilot.errors.InputError` naming it)."""
    try:
        if isinstance(sensors, str):
            sensors = Sensors.model_validate(sensors)
        if isinstance(estimator, str):
            estimator = Estimator.model_validate(estimator)
    except ValidationError as error:
        item = error.errors()[0]
        field = "sensors" if isinstance(sensors, str) else "estimator"
        where = "".join(f".{part}" for part in item["loc"])
        raise InputError(f"{field}{where}: {problem_words(item)}") from None
    return sensors, estimator


def checked_sensing(sensors: Sensors | SensorPreset | None,
                    estimator: Estimator | EstimatorType | None, dt: float
                    ) -> tuple[Sensors | None, Estimator | None]:
    """:func:`sensing_objects`, checked against the loop step ``dt`` (:func:`check_sensing`):
    the first problem is an :class:`~quadpilot.errors.InputError` naming its field."""
    sensors, estimator = sensing_objects(sensors, estimator)
    if sensors is not None or estimator is not None:
        problems = check_sensing(sensors or Sensors(), estimator or Estimator(), dt)
        if problems:
            path, message, _ = problems[0]
            raise InputError(f"{'.'.join(path)}: {message}")
    return sensors, estimator


def senses(sensors: Sensors | None, estimator: Estimator | None) -> bool:
    """Whether a flight with these samples its sensors (else the controller reads the truth and
    nothing is sampled, the paper's and the default)."""
    noisy = sensors is not None and (sensors.preset != "ideal" or not sensors.noiseless)
    return noisy or (estimator is not None and estimator.type != "ideal")


_ESTIMATOR_CODE = {"ideal": P.ESTIMATOR_IDEAL, "ekf": P.ESTIMATOR_EKF,
                   "complementary": P.ESTIMATOR_COMPLEMENTARY}


def write_params(params: np.ndarray, sensors: Sensors | None, estimator: Estimator | None,
                 seed: int | None = None) -> None:
    """Fill the ``SENSING .. GPS_OUTAGES`` entries of the kernel's ``params`` (``SENSING = 0``
    when nothing is sensed).  The noise's seed is ``sensors.seed``, else ``seed``, else 0."""
    params[P.SENSING : P.SIZE] = 0.0
    if not senses(sensors, estimator):
        return
    sensors = sensors if sensors is not None else Sensors()
    estimator = estimator if estimator is not None else Estimator()
    params[P.SENSING] = 1.0
    params[P.ESTIMATOR] = _ESTIMATOR_CODE[estimator.type]
    key = sensors.seed if sensors.seed is not None else (seed if seed is not None else 0)
    if not 0 <= key < SEED_LIMIT:
        raise InputError(f"seed must be a whole number from 0 to 2^64 − 1, not {key}")
    params[P.SENSOR_SEED_HIGH] = float(key >> 32)
    params[P.SENSOR_SEED_LOW] = float(key & 0xFFFFFFFF)
    imu, gps, baro, compass = sensors.imu, sensors.gps, sensors.baro, sensors.magnetometer
    params[P.IMU_RATE] = 0.0 if imu.rate is None else imu.rate
    params[P.GYRO_NOISE_DENSITY] = imu.gyro_noise_density
    params[P.ACCEL_NOISE_DENSITY] = imu.accel_noise_density
    params[P.GYRO_BIAS_RANDOM_WALK] = imu.gyro_bias_random_walk
    params[P.ACCEL_BIAS_RANDOM_WALK] = imu.accel_bias_random_walk
    params[P.GYRO_INITIAL_BIAS] = imu.gyro_initial_bias
    params[P.ACCEL_INITIAL_BIAS] = imu.accel_initial_bias
    params[P.GPS_RATE] = gps.rate
    params[P.GPS_HORIZONTAL_NOISE] = gps.horizontal_noise
    params[P.GPS_VERTICAL_NOISE] = gps.vertical_noise
    params[P.GPS_VELOCITY_NOISE] = gps.velocity_noise
    params[P.GPS_CORRELATION_TIME] = gps.correlation_time
    params[P.GPS_DELAY] = gps.delay
    params[P.BARO_RATE] = baro.rate
    params[P.BARO_NOISE] = baro.noise
    params[P.BARO_DRIFT] = baro.drift
    params[P.MAGNETOMETER_RATE] = compass.rate
    params[P.MAGNETOMETER_NOISE] = compass.noise * DEGREE
    params[P.COVARIANCE_PERIOD] = 1.0 / estimator.covariance_rate
    params[P.INITIAL_ATTITUDE_ERROR : P.INITIAL_ATTITUDE_ERROR + 3] = [
        angle * DEGREE for angle in estimator.initial_attitude_error]
    params[P.GPS_OUTAGE_COUNT] = len(gps.outages)
    for row, (start, end) in enumerate(gps.outages):
        params[P.GPS_OUTAGES + 2 * row] = start
        params[P.GPS_OUTAGES + 2 * row + 1] = end


def imu_at_rest(sensors: Sensors, duration: float, seed: int | None = None, *,
                dt: float = 0.001, gravity: float = STANDARD_GRAVITY
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the IMU of ``sensors`` reads at rest and level for ``duration`` s: ``(t, gyro,
    accel)``, t (n,) in s and the readings (n, 3) in rad/s and m/s² (FRD: at rest the
    accelerometer reads −g on z), by the same compiled model a flight uses.  ``seed`` overrides
    the sensors' own; ``dt`` is the loop step the IMU samples on when its rate is not set.

    For checking a noise model: the Allan deviation of the gyro is ``N/√τ`` from its white noise
    and ``K·√(τ/3)`` from its bias random walk.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive number of seconds, got {dt}")
    if seed is not None:
        sensors = sensors.model_copy(update={"seed": seed})
    params = np.zeros(P.SIZE)
    params[P.GRAVITY] = gravity
    write_params(params, sensors, Estimator(type="ekf"))
    interval = dt if sensors.imu.rate is None else 1.0 / sensors.imu.rate
    step = dt if sensors.imu.rate is None else min(dt, interval)
    samples = math.floor(duration / interval + 1e-9)
    if samples < 1:
        raise InputError(f"duration {duration:g} s holds no IMU sample "
                         f"(one every {interval:g} s)")
    state = np.zeros(S.SIZE)
    state[S.QW] = 1.0
    times = np.empty(samples)
    gyro = np.empty((samples, 3))
    accel = np.empty((samples, 3))
    _sensors.imu_series(params, state, step, samples, gyro, accel, times)
    return times, gyro, accel
