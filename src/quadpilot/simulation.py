"""Flights: the friendly API that packs validated objects into arrays and calls the kernels."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from quadpilot.aerodynamics import write_aerodynamics_params
from quadpilot.control import ControlLaw, Controller
from quadpilot.core import estimation as _estimation
from quadpilot.core import gains as G
from quadpilot.core import guidance as _guidance
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core import trajectory as T
from quadpilot.core.control import ATTITUDE_MODE, LEG_MODE, POSITION_MODE, SETPOINT_SIZE, control
from quadpilot.core.dynamics import density_ratio, quaternion_from_euler
from quadpilot.core.guidance import HurdleArrays
from quadpilot.core.loop import (
    AGG_ESTIMATE_ATTITUDE2,
    AGG_ESTIMATE_HORIZONTAL2,
    AGG_ESTIMATE_POSITION2,
    AGG_ESTIMATE_SAMPLES,
    AGG_GPS_ERROR2,
    AGG_GPS_FIXES,
    AGG_MAX_SPEED2,
    AGG_MAX_Z,
    AGG_MIN_TILT_COS,
    AGG_NEES_COUNT,
    AGG_NEES_SUM,
    AGG_ON_GROUND,
    AGG_SAMPLES,
    AGG_SATURATED,
    AGG_TOUCHDOWN_SPEED,
    AGG_TOUCHDOWN_STEP,
    AGG_TOUCHDOWNS,
    AGG_WIND_NORTH,
    AGG_WIND_SAMPLES,
    AGG_WIND_SPEED_MAX,
    AGG_WIND_SPEED_SUM,
    control_seen,
    fly_closed_loop,
    fly_closed_loop_sensing,
    fly_open_loop,
    new_aggregates,
    note_sample,
)
from quadpilot.core.wind import AIR_SIZE
from quadpilot.environment import Environment
from quadpilot.errors import InputError
from quadpilot.flight import Flight, FlightCrashed, FlightDiverged, flight_diverged, ground_crash
from quadpilot.sensors import (
    Estimator,
    EstimatorType,
    SensorPreset,
    Sensors,
    checked_sensing,
    senses,
)
from quadpilot.sensors import write_params as write_sensor_params
from quadpilot.vehicle import Vehicle

Attitude = Literal["quaternion", "euler"]
"""How the kernel integrates the attitude: ``"quaternion"`` (the default: any attitude, no
singularity) or ``"euler"`` (the paper's Euler-rate equations, eq. 2, which stop a flight whose
pitch comes within 0.5° of ±90°)."""

ATTITUDES: tuple[Attitude, ...] = ("quaternion", "euler")


def pack_params(vehicle: Vehicle, environment: Environment, seed: int | None = None,
                attitude_model: Attitude = "quaternion", sensors: Sensors | None = None,
                estimator: Estimator | None = None) -> np.ndarray:
    """The flat parameter vector the kernels read (layout in :mod:`quadpilot.core.params`);
    ``seed`` keys the turbulence when the environment's wind does not set its own, and the
    sensors' noise when they do not; ``attitude_model`` chooses the attitude kernel
    (:data:`Attitude`); ``sensors`` and ``estimator`` what the controller flies on (none: the
    truth)."""
    if attitude_model not in ATTITUDES:
        raise InputError(
            f"attitude_model must be 'quaternion' or 'euler', got {attitude_model!r}")
    params = np.empty(P.SIZE)
    params[P.MASS] = vehicle.mass
    params[P.ARM_LENGTH] = vehicle.arm_length
    params[P.THRUST_COEFFICIENT] = vehicle.thrust_coefficient
    params[P.DRAG_COEFFICIENT] = vehicle.drag_coefficient
    params[P.IXX], params[P.IYY], params[P.IZZ] = vehicle.inertia
    params[P.ROTOR_SPEED_MIN] = vehicle.rotor_speed_min
    params[P.ROTOR_SPEED_MAX] = (
        math.inf if vehicle.rotor_speed_max is None else vehicle.rotor_speed_max
    )
    params[P.MOTOR_TIME_CONSTANT] = vehicle.motor_time_constant
    params[P.GRAVITY] = environment.gravity
    params[P.ATMOSPHERE] = (
        P.ATMOSPHERE_COESA76 if environment.atmosphere == "coesa76" else P.ATMOSPHERE_NONE
    )
    params[P.ORIGIN_ELEVATION] = environment.origin_elevation
    params[P.GROUND] = 1.0 if environment.ground else 0.0
    params[P.BODY_RADIUS] = vehicle.contact_radius
    params[P.CRASH_SPEED] = vehicle.crash_speed
    params[P.CRASH_TILT_COS] = math.cos(vehicle.crash_tilt)
    params[P.AERODYNAMICS : P.SIZE] = 0.0  # no drag, still air, no gusts
    params[P.ATTITUDE] = (P.ATTITUDE_EULER if attitude_model == "euler"
                          else P.ATTITUDE_QUATERNION)
    write_aerodynamics_params(vehicle.aerodynamics, params)
    if environment.wind is not None:
        environment.wind.write_params(params, seed)
    write_sensor_params(params, sensors, estimator, seed)
    return params


def step_count(duration: float, dt: float) -> int:
    """The number of steps of ``dt`` in ``duration``, which must be a whole multiple of it."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive number of seconds, got {dt}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise InputError(f"duration ({duration} s) must be a whole number of steps of dt ({dt} s)")
    return int(steps)


def _initial_state(state0: ArrayLike, environment: Environment,
                   attitude_model: Attitude = "quaternion") -> np.ndarray:
    state = np.asarray(state0, dtype=np.float64)
    if state.shape != (S.RIGID_BODY_SIZE,):
        raise InputError(
            f"state0 must have 12 entries [x, y, z, u, v, w, p, q, r, roll, pitch, yaw], "
            f"got shape {state.shape}"
        )
    if not np.all(np.isfinite(state)):
        bad = [S.RIGID_BODY_NAMES[i] for i in np.flatnonzero(~np.isfinite(state))]
        raise InputError(f"state0 has non-finite entries: {', '.join(bad)}")
    if attitude_model == "euler" and abs(state[S.PITCH]) >= S.PITCH_LIMIT:
        raise InputError(
            f"state0 pitch {state[S.PITCH]} rad is within {S.PITCH_MARGIN:.4f} rad of ±90°, "
            "where the Euler-rate equations (attitude_model 'euler') are singular: fly the "
            "default attitude_model 'quaternion'"
        )
    if environment.ground and state[S.Z] > 0.0:
        raise InputError(
            f"state0 z = {state[S.Z]} m puts the vehicle {state[S.Z]:g} m below the ground "
            "(altitude 0): start at or above it, or fly with Environment(ground=False)"
        )
    return state


def _rotor_schedule(rotor_speeds: ArrayLike, n_steps: int) -> np.ndarray:
    speeds = np.asarray(rotor_speeds, dtype=np.float64)
    if speeds.shape == (4,):
        speeds = speeds.reshape(1, 4)
    elif speeds.shape != (n_steps, 4):
        raise InputError(
            f"rotor_speeds must be (4,) or (n_steps, 4) = ({n_steps}, 4), got shape {speeds.shape}"
        )
    bad = ~np.isfinite(speeds) | (speeds < 0.0)
    if np.any(bad):
        row, rotor = np.argwhere(bad)[0]
        raise InputError(
            f"rotor_speeds[{row}, {rotor}] = {speeds[row, rotor]}: rotor speeds must be finite "
            "and non-negative (rad/s)"
        )
    return np.ascontiguousarray(speeds)


def open_loop(
    vehicle: Vehicle,
    state0: ArrayLike,
    rotor_speeds: ArrayLike,
    duration: float,
    dt: float = 0.001,
    environment: Environment | None = None,
    *,
    rotor_speeds0: ArrayLike | None = None,
    attitude_model: Attitude = "quaternion",
) -> Flight:
    """Fly with given rotor speeds and no controller: the paper's "validation through inputs".

    ``state0`` is the 12-entry state ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]`` (NED m, FRD
    m/s and rad/s, rad).  ``rotor_speeds`` (rad/s) is a constant (4,) or an (n_steps, 4) schedule
    whose row i acts over step i; commands outside the vehicle's rotor limits are clipped to them.
    ``duration`` must be a whole number of steps ``dt``.  With a motor time constant the rotors
    start at ``rotor_speeds0`` (default: the first command) and lag behind the command.

    ``attitude_model`` chooses the attitude kernel (:data:`Attitude`): the quaternion flies any
    attitude, the paper's Euler rates stop within 0.5° of pitch ±90°.

    Raises :class:`~quadpilot.flight.FlightDiverged` if the state becomes non-finite (or, with
    ``attitude_model="euler"``, the pitch reaches the singularity); its ``flight`` holds the log
    up to the failure.  Raises :class:`~quadpilot.flight.FlightCrashed` if it touches the
    ground too fast or too tilted; its ``flight`` ends at the contact.
    """
    env = environment if environment is not None else Environment()
    n_steps = step_count(duration, dt)
    params = pack_params(vehicle, env, attitude_model=attitude_model)
    rigid_body = _initial_state(state0, env, attitude_model)
    schedule = _rotor_schedule(rotor_speeds, n_steps)

    start = full_state(rigid_body)
    rotors0 = schedule[0] if rotor_speeds0 is None else _rotor_schedule(rotor_speeds0, 1)[0]
    start[S.ROTOR : S.ROTOR_END] = np.clip(rotors0, params[P.ROTOR_SPEED_MIN],
                                           params[P.ROTOR_SPEED_MAX])

    states = np.empty((n_steps + 1, S.SIZE))
    aggregates = new_aggregates()
    done, status = fly_open_loop(start, schedule, dt, params, np.zeros(AIR_SIZE), states,
                                 aggregates)
    good = done + 1 if status in (S.STATUS_OK, S.STATUS_CRASHED) else done
    flight = Flight(
        t=np.arange(good) * dt,
        states=states[:good, : S.RIGID_BODY_SIZE].copy(),
        rotor_speeds=states[:good, S.ROTOR : S.ROTOR_END].copy(),
        quaternion=states[:good, S.QUATERNION :].copy(),
        vehicle=vehicle,
        environment=env,
        dt=dt,
        aggregates=flight_aggregates(aggregates, dt),
    )
    if status == S.STATUS_CRASHED:
        raise ground_crash(vehicle, aggregates, dt, states[done], flight)
    if status != S.STATUS_OK:
        raise flight_diverged(status, done * dt, states[done], flight)
    return flight


SetpointMode = Literal["position", "attitude"]


def _validated_rows(values: ArrayLike | None, width: int, n_steps: int, name: str,
                    layout: str) -> np.ndarray | None:
    if values is None:
        return None
    array = np.asarray(values, dtype=np.float64)
    if array.shape == (width,):
        array = array.reshape(1, width)
    elif array.ndim != 2 or array.shape != (n_steps, width):
        raise InputError(
            f"{name} must be ({width},) or (n_steps, {width}) = ({n_steps}, {width}) rows of "
            f"{layout}, got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise InputError(f"{name} row {row} is not finite: {array[row].tolist()}")
    return array


def kernel_setpoints(
    setpoints: ArrayLike, mode: SetpointMode, n_steps: int, weight: float,
    thrust: float | None = None, velocity: ArrayLike | None = None,
    acceleration: ArrayLike | None = None, rates: ArrayLike | None = None,
) -> tuple[np.ndarray, int]:
    """Set-points as the compiled loop reads them (:mod:`quadpilot.core.control`), from the
    user's layout (see :class:`Simulation`); ``weight`` (N) is the default attitude-mode thrust."""
    if mode == "attitude":
        angles = _validated_rows(setpoints, 3, n_steps, "attitude set-points",
                                 "[roll, pitch, yaw]")
        assert angles is not None
        if velocity is not None or acceleration is not None:
            raise InputError("velocity and acceleration feed-forward need position mode")
        turning = _validated_rows(rates, 3, n_steps, "rates", "[p, q, r]")
        rows = max(angles.shape[0], 0 if turning is None else turning.shape[0])
        kernel = np.zeros((rows, SETPOINT_SIZE))
        kernel[:, :3] = angles
        kernel[:, 3] = weight if thrust is None else thrust
        if turning is not None:
            kernel[:, 4:7] = turning
        return kernel, ATTITUDE_MODE
    if mode != "position":
        raise InputError(f"unknown set-point mode {mode!r} (position or attitude)")
    if rates is not None:
        raise InputError("rates feed-forward needs attitude mode")
    position = _validated_rows(setpoints, 4, n_steps, "position set-points",
                               "[x, y, altitude, yaw]")
    moving = [_validated_rows(values, 3, n_steps, name, "[north, east, up]")
              for values, name in ((velocity, "velocity"), (acceleration, "acceleration"))]
    assert position is not None
    rows = max([position.shape[0]] + [m.shape[0] for m in moving if m is not None])
    kernel = np.zeros((rows, SETPOINT_SIZE))
    kernel[:, :4] = position
    kernel[:, 2] = -kernel[:, 2]  # altitude up → z down
    for first, values in zip((4, 7), moving, strict=True):
        if values is not None:
            kernel[:, first : first + 3] = values
            kernel[:, first + 2] = -kernel[:, first + 2]  # up → down
    return kernel, POSITION_MODE


def full_state(rigid_body: np.ndarray) -> np.ndarray:
    """The kernel's 20-entry state of a 12-entry one: the attitude's quaternion written from its
    Euler angles, the rotor speeds left for the caller (NaN)."""
    state = np.full(S.SIZE, math.nan)
    state[: S.RIGID_BODY_SIZE] = rigid_body
    state[S.QUATERNION :] = quaternion_from_euler(rigid_body[S.ROLL], rigid_body[S.PITCH],
                                                  rigid_body[S.YAW])
    return state


def kernel_state(vehicle: Vehicle, environment: Environment, state0: ArrayLike,
                 attitude_model: Attitude = "quaternion") -> np.ndarray:
    """The 20-entry state the loops integrate: ``state0`` (12 entries, validated), the rotors
    turning at the hover speed for the start altitude (within the rotor limits) and the
    attitude's quaternion."""
    state = full_state(_initial_state(state0, environment, attitude_model))
    hover = vehicle.hover_rotor_speed(environment, -state[S.Z])
    state[S.ROTOR : S.ROTOR_END] = min(max(hover, vehicle.rotor_speed_min),
                                       vehicle.rotor_speed_max or math.inf)
    return state


def flight_channels(references: np.ndarray, inputs: np.ndarray, rotor_commands: np.ndarray,
                    saturated: np.ndarray, winds: np.ndarray) -> dict[str, np.ndarray]:
    """The closed-loop log's channels, from the kernel's reference, input, command and air
    rows (``wind_north``, ``wind_east``, ``wind_down``: the air's NED velocity met, m/s)."""
    return {
        "x_ref": references[:, 0],
        "y_ref": references[:, 1],
        "altitude_ref": -references[:, 2],
        "roll_ref": references[:, 3],
        "pitch_ref": references[:, 4],
        "yaw_ref": references[:, 5],
        **{f"u{k + 1}": inputs[:, k] for k in range(4)},
        **{f"omega{k + 1}_cmd": rotor_commands[:, k] for k in range(4)},
        "saturated": saturated,
        "wind_north": winds[:, 0],
        "wind_east": winds[:, 1],
        "wind_down": winds[:, 2],
    }


def estimation_aggregates(aggregates: np.ndarray) -> dict[str, float]:
    """The estimator's figures over every step (NaN where there is none): the RMS of its
    position, horizontal and attitude errors, its mean NEES (position, velocity and attitude,
    9 degrees of freedom) and the RMS horizontal error of the GPS fixes themselves."""
    seen = float(aggregates[AGG_ESTIMATE_SAMPLES])
    nees = float(aggregates[AGG_NEES_COUNT])
    fixes = float(aggregates[AGG_GPS_FIXES])

    def rms(total: float, count: float) -> float:
        return math.sqrt(total / count) if count else math.nan

    return {
        "estimation_rms_position_m": rms(float(aggregates[AGG_ESTIMATE_POSITION2]), seen),
        "estimation_rms_horizontal_m": rms(float(aggregates[AGG_ESTIMATE_HORIZONTAL2]), seen),
        "estimation_rms_attitude_deg": math.degrees(
            rms(float(aggregates[AGG_ESTIMATE_ATTITUDE2]), seen)),
        "estimation_nees_mean": float(aggregates[AGG_NEES_SUM]) / nees if nees else math.nan,
        "gps_rms_horizontal_m": rms(float(aggregates[AGG_GPS_ERROR2]), fixes),
    }


def flight_aggregates(aggregates: np.ndarray, dt: float) -> dict[str, float]:
    """The kernel's running aggregates (:mod:`quadpilot.core.loop`) as figures over every step
    (of ``dt`` s) of a flight, logged or not: ``samples`` (states seen, the start and the end
    included), ``saturated_samples`` and ``saturated_fraction`` (of them, where the vehicle
    could not give what the controller asked), ``max_tilt_deg``, ``max_speed_m_s`` and
    ``min_altitude_m``;
    ``wind_speed_mean_mps`` and ``wind_speed_max_mps`` (the air's speed met, 0 in still air);
    ``touchdowns`` (times it came down onto the ground), ``touchdown_speed_mps`` (the speed of
    the last, NaN if none) and ``touchdown_time_s``; ``on_ground`` (1 if the ground holds it at
    the end, else 0); and the estimator's figures (:func:`estimation_aggregates`)."""
    samples = float(aggregates[AGG_SAMPLES])
    winds = float(aggregates[AGG_WIND_SAMPLES])
    world = {
        "wind_speed_mean_mps": float(aggregates[AGG_WIND_SPEED_SUM]) / winds if winds else 0.0,
        "wind_speed_max_mps": float(aggregates[AGG_WIND_SPEED_MAX]),
        "touchdowns": float(aggregates[AGG_TOUCHDOWNS]),
        "touchdown_speed_mps": float(aggregates[AGG_TOUCHDOWN_SPEED]),
        "touchdown_time_s": float(aggregates[AGG_TOUCHDOWN_STEP]) * dt,
        "on_ground": float(aggregates[AGG_ON_GROUND]),
        **estimation_aggregates(aggregates),
    }
    if samples == 0.0:
        return {"samples": 0.0, "saturated_samples": 0.0, "saturated_fraction": 0.0,
                "max_tilt_deg": math.nan, "max_speed_m_s": math.nan, "min_altitude_m": math.nan,
                **world}
    tilt_cos = min(max(float(aggregates[AGG_MIN_TILT_COS]), -1.0), 1.0)
    return {
        "samples": samples,
        "saturated_samples": float(aggregates[AGG_SATURATED]),
        "saturated_fraction": float(aggregates[AGG_SATURATED]) / samples,
        "max_tilt_deg": math.degrees(math.acos(tilt_cos)),
        "max_speed_m_s": math.sqrt(float(aggregates[AGG_MAX_SPEED2])),
        "min_altitude_m": 0.0 - float(aggregates[AGG_MAX_Z]),  # 0 on the ground, not -0
        **world,
    }


def _segment_stop(values: np.ndarray, acceleration: float) -> np.ndarray:
    """A trajectory segment that brings a set-point at ``values`` (position mode, NED) to rest:
    on every axis the velocity v0 (2τ³ − 3τ² + 1) + T a0 (τ³ − 2τ² + τ) of
    :func:`quadpilot.core.trajectory.stop_profile`, from the set-point's velocity v0 and
    acceleration a0, over T = 1.5 |v0| / ``acceleration`` (shorter if it is already slowing down,
    so that it does not turn back), the heading held."""
    velocity = values[4:7]
    accel = values[7:10]
    speed = float(np.linalg.norm(velocity))
    duration = 1.5 * speed / acceleration
    along = float(accel @ velocity) / speed if speed > 0.0 else 0.0
    if along < 0.0:
        duration = min(duration, 3.0 * speed / -along)
    duration = max(duration, 1e-6)
    row = np.zeros(SETPOINT_SIZE)
    order = T.SEGMENT_ORDER
    for axis in range(3):
        base = T.LEG_COEFFICIENTS + order * axis
        v0 = duration * velocity[axis]
        a0 = duration * duration * accel[axis]
        row[base : base + 5] = (values[axis], v0, 0.5 * a0, -v0 - 2.0 * a0 / 3.0,
                                0.5 * v0 + 0.25 * a0)
    row[T.LEG_COEFFICIENTS + 3 * order] = values[3]
    row[T.LEG_LENGTH] = duration
    row[T.LEG_KIND] = T.KIND_SEGMENT
    return row


@dataclass(frozen=True)
class KernelArrays:
    """Simulations stacked for a batched call (:meth:`Simulation.kernel_arrays`): one row each
    of the state, step count, step, parameters, gains and memories, and the shapes of a log
    row's arrays."""

    states: np.ndarray
    steps: np.ndarray
    dts: np.ndarray
    params: np.ndarray
    gains: np.ndarray
    memory: np.ndarray
    air: np.ndarray
    sensing: np.ndarray
    aggregates: np.ndarray
    log_shapes: tuple[tuple[int, ...], ...]


@dataclass(frozen=True)
class SimulationCheckpoint:
    """A :class:`Simulation`'s state between blocks (see :meth:`Simulation.checkpoint`)."""

    state: np.ndarray
    steps: int
    memory: np.ndarray
    air: np.ndarray
    sensing: np.ndarray
    aggregates: np.ndarray
    rows: int
    last: tuple[np.ndarray, int] | None


class Simulation:
    """A closed-loop flight that can be advanced block by block.

    The controller (the cascade PD, or :class:`~quadpilot.control.GeometricController`) and the
    dynamics run compiled for each block; between blocks the
    caller (a guidance loop, an experiment) may change the set-point.  The log grows as the flight
    goes and :meth:`flight` returns it.

    Set-points are, in ``"position"`` mode, ``[x, y, altitude, yaw]`` (m north, m east, m above
    the origin, rad), optionally with the reference's ``velocity`` (m/s) and ``acceleration``
    (m/s²) as ``[north, east, up]`` for the controller to feed forward (a moving set-point); in
    ``"attitude"`` mode ``[roll, pitch, yaw]`` (rad) with the thrust held at ``thrust`` (default:
    the weight, m·g), which exercises the inner loop alone.  Each is one row for the whole block
    or one row per step.  With ``ideal`` the controller's u1..u4 are applied
    exactly, with no rotor and no limit (not even Ω² ≥ 0), as the paper's figures imply.

    With ``log_every`` = k the log keeps one row every k steps (steps 0, k, 2k, ..., and the last
    one), written while flying, so that a long flight needs memory for its logged rows only;
    the default logs every step.  Whatever is logged, :attr:`aggregates` (and a flight's
    ``aggregates``) count every step, and after each :meth:`run_leg` the positions of every step
    of that block are in :attr:`block_track`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        state0: ArrayLike,
        *,
        controller: ControlLaw | None = None,
        environment: Environment | None = None,
        dt: float = 0.001,
        ideal: bool = False,
        log_every: int = 1,
        attitude_model: Attitude = "quaternion",
        sensors: Sensors | SensorPreset | None = None,
        estimator: Estimator | EstimatorType | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.environment = environment if environment is not None else Environment()
        self.controller = controller if controller is not None else Controller.for_vehicle(vehicle)
        if not (math.isfinite(dt) and dt > 0.0):
            raise InputError(f"dt must be a positive number of seconds, got {dt}")
        if isinstance(log_every, bool) or not (isinstance(log_every, int) and log_every >= 1):
            raise InputError(f"log_every must be a whole number of steps ≥ 1, got {log_every!r}")
        self.dt = dt
        self.ideal = ideal
        self.log_every = log_every
        try:
            self._gains = self.controller.pack(dt, ideal)
        except ValueError as error:
            raise InputError(str(error)) from None
        self.attitude_model = attitude_model
        sensors, estimator = checked_sensing(sensors, estimator, dt)
        self.sensors = sensors
        self.estimator = estimator
        self._params = pack_params(vehicle, self.environment, attitude_model=attitude_model,
                                   sensors=sensors, estimator=estimator)
        self._sensed = senses(sensors, estimator)
        # the sensors' and estimator's memory (nothing is sensed: no memory, no log columns)
        self._sensing = np.zeros(_estimation.MEMORY_SIZE if self._sensed else 0)
        self._estimate_columns = len(_estimation.ESTIMATE_COLUMNS) if self._sensed else 0
        self._sample_columns = len(_estimation.SAMPLE_COLUMNS) if self._sensed else 0
        self._current = kernel_state(vehicle, self.environment, state0,
                                     attitude_model)  # not logged yet
        self._steps = 0  # steps flown: self._current is the state at this step
        self._memory = np.zeros(G.MEMORY_SIZE)
        self._air = np.zeros(AIR_SIZE)  # the turbulence's memory: no sample drawn yet
        self._aggregates = new_aggregates()
        self._states: np.ndarray
        self._references: np.ndarray
        self._inputs: np.ndarray
        self._rotor_commands: np.ndarray
        self._saturated: np.ndarray
        self._winds: np.ndarray
        self._estimates: np.ndarray
        self._samples: np.ndarray
        self._capacity = 0
        self._rows = 0  # logged rows
        self._grow(1024)
        self._track = np.empty((0, 3))  # scratch for run_leg's positions, reused every block
        self._track_rows = 0
        self._last: tuple[np.ndarray, int] | None = None
        self._failure: FlightDiverged | FlightCrashed | None = None

    def _grow(self, rows: int) -> None:
        if rows <= self._capacity:
            return
        capacity = max(rows, 2 * self._capacity)
        previous = self._rows

        def grown(old: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
            new = np.empty(shape)  # rows are written by the kernel before they are read
            if old is not None:
                new[:previous] = old[:previous]
            return new

        first = self._capacity == 0
        self._states = grown(None if first else self._states, (capacity, S.SIZE))
        self._references = grown(None if first else self._references, (capacity, 6))
        self._inputs = grown(None if first else self._inputs, (capacity, 4))
        self._rotor_commands = grown(None if first else self._rotor_commands, (capacity, 4))
        self._saturated = grown(None if first else self._saturated, (capacity,))
        self._winds = grown(None if first else self._winds, (capacity, 3))
        self._estimates = grown(None if first else self._estimates,
                                (capacity, self._estimate_columns))
        self._samples = grown(None if first else self._samples, (capacity, self._sample_columns))
        self._capacity = capacity

    @property
    def capacity(self) -> int:
        """How many log rows the buffers hold before they must grow."""
        return self._capacity

    @property
    def steps(self) -> int:
        """Steps flown so far (the current state is this step's)."""
        return self._steps

    @property
    def time(self) -> float:
        """Simulated time so far, s."""
        return self._steps * self.dt

    @property
    def state(self) -> np.ndarray:
        """The current 12-entry state (a copy)."""
        return np.array(self._current[: S.RIGID_BODY_SIZE])

    @property
    def estimate(self) -> np.ndarray:
        """The 12-entry state the controller flies on (a copy): the estimator's latest estimate,
        or the true state when the estimator is ideal or nothing is sensed, and before the first
        step (the estimator starts at it).  Guidance and the avoider see this."""
        if not self._sensed or self._params[P.ESTIMATOR] == P.ESTIMATOR_IDEAL or not (
                self._sensing[_estimation.STARTED]):
            return self.state
        seen = np.empty(S.SIZE)
        _estimation.estimated_state(self._current, self._params, self._sensing.copy(), seen)
        return seen[: S.RIGID_BODY_SIZE]

    @property
    def on_ground(self) -> bool:
        """Whether the ground holds the vehicle at the current state."""
        return bool(self._aggregates[AGG_ON_GROUND])

    def checkpoint(self) -> SimulationCheckpoint:
        """Everything that the next blocks depend on, so that :meth:`restore` can fly them again
        exactly (bit for bit: the turbulence is keyed by the step, not drawn from a shared
        stream)."""
        return SimulationCheckpoint(self._current.copy(), self._steps, self._memory.copy(),
                                    self._air.copy(), self._sensing.copy(),
                                    self._aggregates.copy(), self._rows, self._last)

    def restore(self, checkpoint: SimulationCheckpoint) -> None:
        """Go back to ``checkpoint`` (taken from this simulation): the log loses the rows written
        since, and a failure since is forgotten."""
        self._current = checkpoint.state.copy()
        self._steps = checkpoint.steps
        self._memory = checkpoint.memory.copy()
        self._air = checkpoint.air.copy()
        self._sensing = checkpoint.sensing.copy()
        self._aggregates = checkpoint.aggregates.copy()
        self._rows = checkpoint.rows
        self._last = checkpoint.last
        self._track_rows = 0
        self._failure = None

    def crash(self, error: FlightCrashed) -> FlightCrashed:
        """Stop the simulation at its current state because the vehicle hit something that only
        the caller knows of (a hurdle); returns ``error`` with the log up to now attached."""
        crashed = FlightCrashed(str(error), dataclasses.replace(
            self._log(complete=True), status="crashed", message=str(error)), error.time,
            error.position, error.speed, error.what)
        self._failure = crashed
        return crashed

    @property
    def aggregates(self) -> dict[str, float]:
        """Figures over every step flown so far, logged or not (see :func:`flight_aggregates`);
        the current state counts once the controller has run on it."""
        return flight_aggregates(self._aggregates, self.dt)

    @property
    def block_track(self) -> np.ndarray:
        """``[x, y, altitude]`` (m) at every step of the last :meth:`run_leg` block, from its
        first state to its last (``steps + 1`` rows; up to the last good one if it failed).

        A read-only view of a scratch buffer that the next block overwrites: copy it to keep it.
        """
        view = self._track[: self._track_rows]
        view.flags.writeable = False
        return view

    def run(
        self,
        setpoints: ArrayLike,
        duration: float,
        *,
        mode: SetpointMode = "position",
        thrust: float | None = None,
        velocity: ArrayLike | None = None,
        acceleration: ArrayLike | None = None,
        rates: ArrayLike | None = None,
    ) -> None:
        """Fly ``duration`` seconds (a whole number of steps) toward ``setpoints``.

        In attitude mode ``rates`` (rad/s, ``[p, q, r]`` about the desired attitude's body axes,
        one row or one per step) is the rate at which the desired attitude turns, fed forward:
        the geometric controller follows a turning set-point with it (Lee's Ω_d), the cascade
        takes p and q as its roll and pitch rate references.  Default: none.

        Raises :class:`~quadpilot.flight.FlightDiverged` if the flight fails numerically, or
        :class:`~quadpilot.flight.FlightCrashed` if it hits the ground too hard; the simulation
        then refuses to go on, and :meth:`flight` still returns the log up to the failure (or
        the contact).
        """
        n_steps = step_count(duration, self.dt)
        weight = self.vehicle.mass * self.environment.gravity
        rows, kernel_mode = kernel_setpoints(setpoints, mode, n_steps, weight, thrust, velocity,
                                             acceleration, rates)
        self._advance(rows, kernel_mode, n_steps)

    def leg(self, start: ArrayLike, end: ArrayLike, *, speed: float, acceleration: float,
            yaw: float = 0.0, yaw_change: float = 0.0) -> np.ndarray:
        """The description of a straight leg from ``start`` to ``end`` (``[x, y, altitude]``, m),
        flown from rest to rest at ``speed`` (m/s) with ``acceleration`` (m/s²), for
        :meth:`run_leg`; its heading turns from ``yaw`` by ``yaw_change`` (rad) in step with the
        distance covered."""
        begin = np.asarray(start, dtype=np.float64)
        finish = np.asarray(end, dtype=np.float64)
        if begin.shape != (3,) or finish.shape != (3,) or not (
            np.all(np.isfinite(begin)) and np.all(np.isfinite(finish))
        ):
            raise InputError("a leg's start and end must be three finite numbers [x, y, altitude]")
        if not (speed > 0.0 and acceleration > 0.0 and math.isfinite(speed + acceleration)):
            raise InputError("a leg's speed and acceleration must be positive numbers")
        row = np.zeros(SETPOINT_SIZE)
        row[T.LEG_START : T.LEG_START + 3] = begin * [1.0, 1.0, -1.0]
        delta = (finish - begin) * [1.0, 1.0, -1.0]
        length = float(np.linalg.norm(delta))
        if length > 0.0:
            row[T.LEG_DIRECTION : T.LEG_DIRECTION + 3] = delta / length
        row[T.LEG_YAW] = yaw
        row[T.LEG_YAW_CHANGE] = yaw_change
        row[T.LEG_LENGTH] = length
        row[T.LEG_SPEED] = speed
        row[T.LEG_ACCELERATION] = acceleration
        return row

    def segment(self, coefficients: np.ndarray, duration: float) -> np.ndarray:
        """The description of one segment of a smooth trajectory, for :meth:`run_leg`:
        ``coefficients`` (4, 8) are those of x, y, altitude (m) and yaw (rad), each a polynomial
        of degree 7 in τ = t / ``duration`` (s) (:class:`quadpilot.guidance.minimum_snap.
        Trajectory`).  The set-point it gives feeds forward, besides the segment's own motion,
        the acceleration the vehicle's modelled drag takes away in still air
        (:func:`quadpilot.core.trajectory.segment_drag_feedforward`), with the drag of the air at
        the segment's start."""
        values = np.asarray(coefficients, dtype=np.float64)
        if values.shape != (4, T.SEGMENT_ORDER) or not np.all(np.isfinite(values)):
            raise InputError(f"a segment's coefficients must be (4, {T.SEGMENT_ORDER}) finite "
                             "numbers")
        if not (duration > 0.0 and math.isfinite(duration)):
            raise InputError("a segment's duration must be a positive number of seconds")
        row = np.zeros(SETPOINT_SIZE)
        ned = values * np.array([[1.0], [1.0], [-1.0], [1.0]])
        row[T.LEG_COEFFICIENTS : T.LEG_COEFFICIENTS + 4 * T.SEGMENT_ORDER] = ned.ravel()
        row[T.LEG_LENGTH] = duration
        row[T.LEG_KIND] = T.KIND_SEGMENT
        self._write_drag(row, -float(values[2, 0]))
        return row

    def _write_drag(self, row: np.ndarray, z: float) -> None:
        """The ``SEGMENT_DRAG_*`` entries of a segment's row: the vehicle's drag per unit mass,
        level at hover in still air at NED height ``z`` (none without its aerodynamics)."""
        params = self._params
        if params[P.AERODYNAMICS] == 0.0:
            return
        ratio = float(density_ratio(params, z))
        mass = params[P.MASS]
        if self._gains[G.IDEAL] == 0.0:  # rotors: their drag goes with the hover speed
            hover = math.sqrt(mass * params[P.GRAVITY]
                              / (4.0 * params[P.THRUST_COEFFICIENT] * ratio))
            rotors = 4.0 * hover * ratio / mass
            row[T.SEGMENT_DRAG_LINEAR] = rotors * params[P.ROTOR_DRAG]
            row[T.SEGMENT_DRAG_LINEAR_VERTICAL] = rotors * params[P.INDUCED_DRAG]
        row[T.SEGMENT_DRAG_QUADRATIC] = (ratio * 0.5 * (params[P.BODY_DRAG_X]
                                                        + params[P.BODY_DRAG_Y]) / mass)
        row[T.SEGMENT_DRAG_QUADRATIC_VERTICAL] = ratio * params[P.BODY_DRAG_Z] / mass

    @staticmethod
    def leg_duration(leg: np.ndarray) -> float:
        """How long the moving set-point of ``leg`` takes to reach its end, s."""
        if leg[T.LEG_KIND] == T.KIND_STOP or leg[T.LEG_KIND] == T.KIND_SEGMENT:
            return float(leg[T.LEG_LENGTH])
        return float(T.profile_duration(leg[T.LEG_LENGTH], leg[T.LEG_SPEED],
                                        leg[T.LEG_ACCELERATION]))

    @staticmethod
    def leg_reference(leg: np.ndarray, since_start: float) -> np.ndarray:
        """Where the set-point of ``leg`` is ``since_start`` s after it started:
        ``[x, y, altitude]`` (m)."""
        values = np.zeros(SETPOINT_SIZE)
        T.leg_setpoint(leg, since_start, values)
        return np.asarray(values[0:3] * np.array([1.0, 1.0, -1.0]))

    @staticmethod
    def stop(leg: np.ndarray, since_start: float, acceleration: float) -> np.ndarray:
        """A leg that brings the moving set-point of ``leg``, ``since_start`` s after it started,
        smoothly to rest where it is heading, decelerating at about ``acceleration`` m/s²."""
        values = np.zeros(SETPOINT_SIZE)
        if leg[T.LEG_KIND] == T.KIND_SEGMENT:  # from the motion alone, not its drag's share
            T.segment_setpoint(leg, since_start, values)
            return _segment_stop(values, acceleration)
        T.leg_setpoint(leg, since_start, values)
        direction = leg[T.LEG_DIRECTION : T.LEG_DIRECTION + 3]
        speed = max(float(values[4:7] @ direction), 0.0)
        accel = float(values[7:10] @ direction)
        duration = 1.5 * speed / acceleration
        if accel < 0.0 and speed > 0.0:  # already slowing: do not let the speed turn negative
            duration = min(duration, 3.0 * speed / -accel)
        row = np.zeros(SETPOINT_SIZE)
        row[T.LEG_START : T.LEG_START + 3] = values[0:3]
        row[T.LEG_DIRECTION : T.LEG_DIRECTION + 3] = direction
        row[T.LEG_YAW] = values[3]  # where the heading was
        row[T.LEG_LENGTH] = duration
        row[T.LEG_SPEED] = speed
        row[T.LEG_ACCELERATION] = accel
        row[T.LEG_KIND] = T.KIND_STOP
        return row

    def run_leg(self, leg: np.ndarray, since_start: float, steps: int) -> None:
        """Fly ``steps`` steps along ``leg`` (from :meth:`leg`), whose set-point started moving
        ``since_start`` seconds before this block.  The set-point moves at every step inside the
        compiled loop; this is the guidance loop's fast path.  Afterwards :attr:`block_track`
        holds the position of every step of this block, whatever the log keeps."""
        row = leg.copy()
        row[T.LEG_TIME] = since_start
        if self._track.shape[0] < steps + 1:
            self._track = np.empty((max(steps + 1, 2 * self._track.shape[0]), 3))
        self._advance(row.reshape(1, SETPOINT_SIZE), LEG_MODE, steps, self._track[: steps + 1])

    def _advance(self, rows: np.ndarray, kernel_mode: int, n_steps: int,
                 track: np.ndarray | None = None) -> None:
        if self._failure is not None:
            raise InputError(f"the simulation has stopped: {self._failure}")
        if n_steps == 0:
            if track is not None:
                track[0] = (self._current[S.X], self._current[S.Y], -self._current[S.Z])
                self._track_rows = 1
            return
        every = self.log_every
        first = self._rows
        # the rows this block may log: ceil(n_steps / every), and the last good step on failure
        self._grow(first + -(-n_steps // every) + 1)
        final = np.empty(S.SIZE)
        loop = fly_closed_loop_sensing if self._sensed else fly_closed_loop
        done, status, logged = loop(
            self._current, rows, kernel_mode, self.dt, self._params, self._gains, self._memory,
            self._air, self._sensing, n_steps, every, self._steps % every, self._states[first:],
            self._references[first:], self._inputs[first:], self._rotor_commands[first:],
            self._saturated[first:], self._winds[first:], self._estimates[first:],
            self._samples[first:], np.empty((0, 3)) if track is None else track,
            self._aggregates, final,
        )
        self._rows = first + logged
        if track is not None:
            self._track_rows = n_steps + 1 if status == S.STATUS_OK else done
        if kernel_mode == LEG_MODE:  # the final row's set-point: the leg where this block ended
            end = np.zeros(SETPOINT_SIZE)
            T.leg_setpoint(rows[0], rows[0, T.LEG_TIME] + n_steps * self.dt, end)
            self._last = (end, POSITION_MODE)
        else:
            self._last = (rows[-1].copy(), kernel_mode)
        if status == S.STATUS_CRASHED and track is not None:  # the contact ends the track
            track[done] = (final[S.X], final[S.Y], -final[S.Z])
            self._track_rows = done + 1
        self._settle(done, status, final)

    def _settle(self, done: int, status: int, final: np.ndarray) -> None:
        """Take in a block that flew ``done`` steps and ended with the kernel's ``status`` in
        ``final``: advance, or stop with the failure raised (the log up to it attached)."""
        if status == S.STATUS_OK:
            self._steps += done
            self._current = final
            return
        if status == S.STATUS_CRASHED:  # the contact is a state of the flight: it ends there
            self._steps += done
            self._current = final
            self._failure = ground_crash(self.vehicle, self._aggregates, self.dt, final,
                                         self._log(complete=True))
            raise self._failure
        failed_at = (self._steps + done) * self.dt
        self._steps += done - 1  # the last good step, the log's last row
        self._current = self._states[self._rows - 1].copy()
        self._failure = flight_diverged(status, failed_at, final, self._log(complete=False))
        raise self._failure

    def run_ticks(self, guide: np.ndarray, held: np.ndarray, hurdles: HurdleArrays,
                  budget: int) -> tuple[int, int]:
        """Fly up to ``budget`` steps of a mission tick by tick until its waypoint follower acts
        (:func:`quadpilot.core.guidance.fly_ticks`, with ``guide`` and ``held`` from the
        follower and the packed ``hurdles``); afterwards :attr:`block_track` holds the position
        of every step flown.  Returns (``EVENT_*``, the hurdle the body touched or -1); raises as
        :meth:`run` does when the flight fails."""
        if self._failure is not None:
            raise InputError(f"the simulation has stopped: {self._failure}")
        first = self._rows
        self._grow(first + -(-budget // self.log_every) + 1)
        if self._track.shape[0] < budget + 1:
            self._track = np.empty((max(budget + 1, 2 * self._track.shape[0]), 3))
        final = np.empty(S.SIZE)
        result = np.zeros(_guidance.RESULT_SIZE, dtype=np.int64)
        kernel = _guidance.fly_ticks_sensing if self._sensed else _guidance.fly_ticks
        kernel(self._current, self._steps, self.dt, self._params, self._gains, self._memory,
               self._air, self._sensing, budget, self.log_every, guide, held, *hurdles,
               self._states[first:], self._references[first:], self._inputs[first:],
               self._rotor_commands[first:], self._saturated[first:], self._winds[first:],
               self._estimates[first:], self._samples[first:], self._track, self._aggregates,
               final, result)
        return self.take_ticks(result, final, guide, first)

    @property
    def senses(self) -> bool:
        """Whether sensors are simulated (the loop then flies with them and an estimator)."""
        return self._sensed

    @staticmethod
    def kernel_arrays(simulations: Sequence[Simulation]) -> KernelArrays:
        """The state of each of ``simulations`` stacked for one batched call of the compiled
        guidance (:func:`quadpilot.core.guidance.fly_ticks_batch`); all sense or none does."""
        first = simulations[0]
        return KernelArrays(
            states=np.array([simulation._current for simulation in simulations]),
            steps=np.array([simulation._steps for simulation in simulations], dtype=np.int64),
            dts=np.array([simulation.dt for simulation in simulations]),
            params=np.array([simulation._params for simulation in simulations]),
            gains=np.array([simulation._gains for simulation in simulations]),
            memory=np.array([simulation._memory for simulation in simulations]),
            air=np.array([simulation._air for simulation in simulations]),
            sensing=np.array([simulation._sensing for simulation in simulations]).reshape(
                len(simulations), -1),
            aggregates=np.array([simulation._aggregates for simulation in simulations]),
            log_shapes=((S.SIZE,), (6,), (4,), (4,), (), (3,), (first._estimate_columns,),
                        (first._sample_columns,)))

    def take_batch(self, kernel: KernelArrays, index: int, logs: Sequence[np.ndarray],
                   result: np.ndarray, final: np.ndarray, guide: np.ndarray) -> tuple[int, int]:
        """Take in what row ``index`` of a batched call flew (:meth:`kernel_arrays`; ``logs``
        the call's scratch log, in the order of the log arrays): as :meth:`take_ticks`."""
        self._memory[:] = kernel.memory[index]
        self._air[:] = kernel.air[index]
        self._sensing[:] = kernel.sensing[index]
        self._aggregates[:] = kernel.aggregates[index]
        first = self._rows
        logged = int(result[_guidance.RESULT_ROWS])
        self._grow(first + logged + 1)
        for log, mine in zip(logs, (self._states, self._references, self._inputs,
                                    self._rotor_commands, self._saturated, self._winds,
                                    self._estimates, self._samples), strict=True):
            mine[first : first + logged] = log[index, :logged]
        return self.take_ticks(result, final, guide, first)

    def take_ticks(self, result: np.ndarray, final: np.ndarray, guide: np.ndarray, first: int
                   ) -> tuple[int, int]:
        """Take in what :func:`~quadpilot.core.guidance.fly_ticks` flew (its ``result`` and
        ``final``, from log row ``first``): see :meth:`run_ticks`."""
        self._rows = first + int(result[_guidance.RESULT_ROWS])
        self._track_rows = int(result[_guidance.RESULT_TRACK])
        end = np.zeros(SETPOINT_SIZE)
        T.leg_setpoint(guide[_guidance.GUIDE_LEG : _guidance.GUIDE_LEG + SETPOINT_SIZE],
                       float(guide[_guidance.GUIDE_LAST_TIME]), end)
        self._last = (end, POSITION_MODE)
        self._settle(int(result[_guidance.RESULT_STEPS]), int(result[_guidance.RESULT_STATUS]),
                     final.copy())
        return int(result[_guidance.RESULT_EVENT]), int(result[_guidance.RESULT_HURDLE])

    def _log(self, complete: bool) -> Flight:
        """The logged rows as a :class:`Flight`; with ``complete``, plus the current state with
        the controller's output for it (without advancing its memory) as the last row."""
        logged = self._rows
        rows = logged + 1 if complete else logged

        def kept(log: np.ndarray, columns: slice | None = None) -> np.ndarray:
            values = log[:, columns] if columns is not None else log
            out = np.empty((rows, *values.shape[1:]))
            out[:logged] = values[:logged]
            return out

        rigid_body = kept(self._states, slice(0, S.RIGID_BODY_SIZE))
        rotor_speeds = kept(self._states, slice(S.ROTOR, S.ROTOR_END))
        quaternion = kept(self._states, slice(S.QUATERNION, S.SIZE))
        references = kept(self._references)
        inputs = kept(self._inputs)
        rotor_commands = kept(self._rotor_commands)
        saturated = kept(self._saturated)
        winds = kept(self._winds)
        estimates = kept(self._estimates)
        samples = kept(self._samples)
        aggregates = self._aggregates.copy()
        if complete:
            rigid_body[-1] = self._current[: S.RIGID_BODY_SIZE]
            rotor_speeds[-1] = self._current[S.ROTOR : S.ROTOR_END]
            quaternion[-1] = self._current[S.QUATERNION :]
            if self._last is not None:
                setpoint, mode = self._last
                if self._sensed:
                    saturated[-1] = control_seen(
                        self._current, setpoint, mode, self._params, self._gains,
                        self._memory.copy(), self._sensing.copy(), self.dt, references[-1],
                        inputs[-1], rotor_commands[-1], estimates[-1], samples[-1], aggregates)
                else:
                    saturated[-1] = control(
                        self._current, setpoint, mode, self._params, self._gains,
                        self._memory.copy(), references[-1], inputs[-1], rotor_commands[-1])
            else:  # nothing has been commanded yet
                references[-1] = math.nan
                inputs[-1] = math.nan
                rotor_commands[-1] = math.nan
                saturated[-1] = 0.0
                estimates[-1] = math.nan
                samples[-1] = math.nan
            winds[-1] = aggregates[AGG_WIND_NORTH : AGG_WIND_NORTH + 3]  # held over the last step
            note_sample(self._current, bool(saturated[-1]), aggregates)
        # rows every log_every steps, and the last good step before a crash off that grid
        t = np.minimum(np.arange(rows) * self.log_every, max(self._steps - 1, 0)) * self.dt
        t[-1] = self._steps * self.dt  # the last row is the last step, on the grid or not
        channels = flight_channels(references, inputs, rotor_commands, saturated, winds)
        if self._sensed:
            channels.update({name: estimates[:, k]
                             for k, name in enumerate(_estimation.ESTIMATE_COLUMNS)})
            channels.update({name: samples[:, k]
                             for k, name in enumerate(_estimation.SAMPLE_COLUMNS)})
        return Flight(
            t=t,
            states=rigid_body,
            rotor_speeds=rotor_speeds,
            quaternion=quaternion,
            vehicle=self.vehicle,
            environment=self.environment,
            dt=self.dt * self.log_every,
            channels=channels,
            aggregates=flight_aggregates(aggregates, self.dt),
        )

    def flight(self) -> Flight:
        """The log so far: states, rotor speeds, references, u1..u4, rotor commands, saturation."""
        if self._failure is not None:
            return self._failure.flight
        return self._log(complete=True)


def fly_to(
    vehicle: Vehicle,
    state0: ArrayLike,
    setpoint: ArrayLike,
    duration: float,
    *,
    controller: ControlLaw | None = None,
    environment: Environment | None = None,
    dt: float = 0.001,
    ideal: bool = False,
    attitude_model: Attitude = "quaternion",
    sensors: Sensors | SensorPreset | None = None,
    estimator: Estimator | EstimatorType | None = None,
) -> Flight:
    """Fly ``controller`` (default: the vehicle's cascade) from ``state0`` toward ``setpoint`` =
    ``[x, y, altitude, yaw]`` (m, m, m above the origin, rad), or an (n_steps, 4) schedule of
    them, for ``duration`` s; with ``sensors`` and ``estimator``, on what they make of it.

    Raises :class:`~quadpilot.flight.FlightDiverged` (with the partial log) on numerical failure.
    """
    simulation = Simulation(vehicle, state0, controller=controller, environment=environment,
                            dt=dt, ideal=ideal, attitude_model=attitude_model, sensors=sensors,
                            estimator=estimator)
    simulation.run(setpoint, duration, mode="position")
    return simulation.flight()


def hold_attitude(
    vehicle: Vehicle,
    state0: ArrayLike,
    attitude: ArrayLike,
    duration: float,
    *,
    thrust: float | None = None,
    controller: ControlLaw | None = None,
    environment: Environment | None = None,
    dt: float = 0.001,
    ideal: bool = False,
    attitude_model: Attitude = "quaternion",
    sensors: Sensors | SensorPreset | None = None,
    estimator: Estimator | EstimatorType | None = None,
) -> Flight:
    """Fly the inner (attitude) loop alone toward ``attitude`` = ``[roll, pitch, yaw]`` (rad), or
    an (n_steps, 3) schedule, with the thrust held at ``thrust`` N (default: the weight); with
    ``sensors`` and ``estimator``, on what they make of the attitude."""
    simulation = Simulation(vehicle, state0, controller=controller, environment=environment,
                            dt=dt, ideal=ideal, attitude_model=attitude_model, sensors=sensors,
                            estimator=estimator)
    simulation.run(attitude, duration, mode="attitude", thrust=thrust)
    return simulation.flight()
