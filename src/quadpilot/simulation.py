"""Flights: the friendly API that packs validated objects into arrays and calls the kernels."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core.loop import fly_open_loop
from quadpilot.environment import Environment
from quadpilot.errors import FlightDiverged, InputError
from quadpilot.flight import Flight
from quadpilot.vehicle import Vehicle


def pack_params(vehicle: Vehicle, environment: Environment) -> np.ndarray:
    """The flat parameter vector the kernels read (layout in :mod:`quadpilot.core.params`)."""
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


def _initial_state(state0: ArrayLike) -> np.ndarray:
    state = np.asarray(state0, dtype=np.float64)
    if state.shape != (S.RIGID_BODY_SIZE,):
        raise InputError(
            f"state0 must have 12 entries [x, y, z, u, v, w, p, q, r, roll, pitch, yaw], "
            f"got shape {state.shape}"
        )
    if not np.all(np.isfinite(state)):
        bad = [S.RIGID_BODY_NAMES[i] for i in np.flatnonzero(~np.isfinite(state))]
        raise InputError(f"state0 has non-finite entries: {', '.join(bad)}")
    if abs(state[S.PITCH]) >= S.PITCH_LIMIT:
        raise InputError(
            f"state0 pitch {state[S.PITCH]} rad is within {S.PITCH_MARGIN:.4f} rad of ±90°, "
            "where the Euler angles are singular"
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


def _describe_failure(status: int, time: float, state: np.ndarray) -> str:
    values = ", ".join(f"{name}={value:.6g}" for name, value in zip(S.RIGID_BODY_NAMES, state,
                                                                     strict=False))
    rotors = ", ".join(f"omega{i + 1}={state[S.ROTOR + i]:.6g}" for i in range(4))
    if status == S.STATUS_NON_FINITE:
        reason = "the state became non-finite"
    else:
        reason = (f"pitch reached {math.degrees(state[S.PITCH]):.3f}°, within "
                  f"{math.degrees(S.PITCH_MARGIN):.2f}° of the Euler-angle singularity at ±90°")
    return f"flight diverged at t = {time:.6g} s: {reason} [{values}, {rotors}]"


def open_loop(
    vehicle: Vehicle,
    state0: ArrayLike,
    rotor_speeds: ArrayLike,
    duration: float,
    dt: float = 0.001,
    environment: Environment | None = None,
    *,
    rotor_speeds0: ArrayLike | None = None,
) -> Flight:
    """Fly with given rotor speeds and no controller: the paper's "validation through inputs".

    ``state0`` is the 12-entry state ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]`` (NED m, FRD
    m/s and rad/s, rad).  ``rotor_speeds`` (rad/s) is a constant (4,) or an (n_steps, 4) schedule
    whose row i acts over step i; commands outside the vehicle's rotor limits are clipped to them.
    ``duration`` must be a whole number of steps ``dt``.  With a motor time constant the rotors
    start at ``rotor_speeds0`` (default: the first command) and lag behind the command.

    Raises :class:`~quadpilot.errors.FlightDiverged` if the state becomes non-finite or the pitch
    reaches ±90°; its ``flight`` holds the log up to the failure.
    """
    env = environment if environment is not None else Environment()
    n_steps = step_count(duration, dt)
    rigid_body = _initial_state(state0)
    schedule = _rotor_schedule(rotor_speeds, n_steps)
    params = pack_params(vehicle, env)

    start = np.empty(S.SIZE)
    start[: S.RIGID_BODY_SIZE] = rigid_body
    rotors0 = schedule[0] if rotor_speeds0 is None else _rotor_schedule(rotor_speeds0, 1)[0]
    start[S.ROTOR :] = np.clip(rotors0, params[P.ROTOR_SPEED_MIN], params[P.ROTOR_SPEED_MAX])

    states = np.empty((n_steps + 1, S.SIZE))
    done, status = fly_open_loop(start, schedule, dt, params, states)
    good = done + 1 if status == S.STATUS_OK else done
    flight = Flight(
        t=np.arange(good) * dt,
        states=states[:good, : S.RIGID_BODY_SIZE].copy(),
        rotor_speeds=states[:good, S.ROTOR :].copy(),
        vehicle=vehicle,
        environment=env,
        dt=dt,
    )
    if status != S.STATUS_OK:
        time = done * dt
        message = _describe_failure(status, time, states[done])
        flight = Flight(t=flight.t, states=flight.states, rotor_speeds=flight.rotor_speeds,
                        vehicle=vehicle, environment=env, dt=dt, status="diverged",
                        message=message)
        state = dict(zip([*S.RIGID_BODY_NAMES, "omega1", "omega2", "omega3", "omega4"],
                         (float(value) for value in states[done]), strict=True))
        raise FlightDiverged(message, flight, time, state)
    return flight
