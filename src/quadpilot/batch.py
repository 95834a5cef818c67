"""Many set-point flights in one compiled call (gain sweeps, step experiments, spreads of
vehicles): each vehicle with its own parameters, gains, start and set-point."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from quadpilot.control import ControlLaw, Controller
from quadpilot.core import batch as kernel
from quadpilot.core import gains as G
from quadpilot.core import state as S
from quadpilot.core.control import SETPOINT_SIZE
from quadpilot.core.loop import AGG_TOUCHDOWN_STEP, new_aggregates
from quadpilot.core.wind import AIR_SIZE
from quadpilot.environment import Environment
from quadpilot.errors import InputError
from quadpilot.flight import (
    Flight,
    FlightCrashed,
    FlightDiverged,
    Status,
    describe_crash,
    describe_failure,
    flight_diverged,
    ground_crash,
)
from quadpilot.simulation import (
    Attitude,
    SetpointMode,
    flight_aggregates,
    flight_channels,
    kernel_setpoints,
    kernel_state,
    pack_params,
    step_count,
)
from quadpilot.vehicle import Vehicle

STATUS_NAMES = {S.STATUS_OK: "completed", S.STATUS_NON_FINITE: "diverged",
                S.STATUS_PITCH_SINGULAR: "diverged", S.STATUS_CRASHED: "crashed"}
_FLIGHT_STATUS: dict[str, Status] = {"completed": "completed", "diverged": "diverged",
                                     "crashed": "crashed"}


@dataclass(frozen=True)
class BatchResult:
    """What a batch flew: for vehicle j, ``states[j]`` (rows, 12) at the times ``t`` (rows,),
    and so on; ``status[j]`` is ``"completed"``, ``"diverged"`` or ``"crashed"`` with
    ``messages[j]``, and ``codes[j]`` the kernel's status code (``STATUS_*`` of
    :mod:`quadpilot.core.state`) that says why.  ``aggregates[j]`` are the kernel's running
    aggregates over every step, recorded or not (as :meth:`flight` gives them,
    :func:`~quadpilot.simulation.flight_aggregates`); ``winds[j]`` the air met (rows, 3);
    ``rows[j]`` how many rows vehicle j recorded (rows after them are NaN: a vehicle that crashed
    in the last, partial recording interval records one row more than the others) and
    ``final_states[j]`` its last state (the offending one if it failed, the contact if it
    crashed)."""

    t: np.ndarray
    states: np.ndarray
    rotor_speeds: np.ndarray
    quaternion: np.ndarray
    references: np.ndarray
    inputs: np.ndarray
    rotor_commands: np.ndarray
    saturated: np.ndarray
    winds: np.ndarray
    aggregates: np.ndarray
    final_states: np.ndarray
    rows: np.ndarray
    steps_done: np.ndarray
    codes: np.ndarray
    status: tuple[str, ...]
    messages: tuple[str, ...]
    vehicles: tuple[Vehicle, ...]
    environments: tuple[Environment, ...]
    dt: float
    every: int

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def failure(self, index: int) -> FlightDiverged | FlightCrashed | None:
        """The error for vehicle ``index`` if it failed numerically or crashed (with its log up
        to the failure or the contact)."""
        if self.status[index] == "completed":
            return None
        if self.status[index] == "crashed":
            return ground_crash(self.vehicles[index], self.aggregates[index], self.dt,
                                self.final_states[index], self.flight(index))
        return flight_diverged(int(self.codes[index]), float(self.steps_done[index]) * self.dt,
                               self.final_states[index], self.flight(index))

    def flight(self, index: int) -> Flight:
        """Vehicle ``index``'s recorded rows as a :class:`Flight` (up to a failure, if any)."""
        rows = int(self.rows[index])
        t = self.t[:rows].copy()
        done = int(self.steps_done[index])
        if self.status[index] != "completed":
            # steps 0, every, 2·every, ... before the failing one, and the last good step; then
            # for a crash the contact
            t = np.minimum(np.arange(rows) * self.every, done - 1) * self.dt
            if self.status[index] == "crashed":  # the contact, between two steps
                t[-1] = float(self.aggregates[index, AGG_TOUCHDOWN_STEP]) * self.dt
        references = self.references[index, :rows]
        channels = flight_channels(references, self.inputs[index, :rows],
                                   self.rotor_commands[index, :rows],
                                   self.saturated[index, :rows], self.winds[index, :rows])
        return Flight(t=t, states=self.states[index, :rows].copy(),
                      rotor_speeds=self.rotor_speeds[index, :rows].copy(),
                      quaternion=self.quaternion[index, :rows].copy(),
                      vehicle=self.vehicles[index], environment=self.environments[index],
                      dt=self.dt * self.every,
                      status=_FLIGHT_STATUS[self.status[index]],
                      message=self.messages[index],
                      channels={name: values.copy() for name, values in channels.items()},
                      aggregates=flight_aggregates(self.aggregates[index], self.dt))


def _message(code: int, vehicle: Vehicle, aggregates: np.ndarray, done: int, dt: float,
             final: np.ndarray) -> str:
    """Why vehicle's flight stopped ("" if it did not)."""
    if code == S.STATUS_OK:
        return ""
    if code == S.STATUS_CRASHED:
        return describe_crash(vehicle, aggregates, dt, final)[0]
    return describe_failure(code, done * dt, final)


def _each(value: object, count: int, name: str) -> list[object]:
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != count:
            raise InputError(f"{name}: {len(value)} given for {count} vehicles")
        return list(value)
    return [value] * count


def fly_batch(
    vehicles: Vehicle | Sequence[Vehicle],
    states0: ArrayLike,
    setpoints: ArrayLike,
    duration: float,
    *,
    mode: SetpointMode = "position",
    controllers: ControlLaw | Sequence[ControlLaw] | None = None,
    environments: Environment | Sequence[Environment] | None = None,
    dt: float = 0.001,
    ideal: bool = False,
    record_every: int = 1,
    attitude_model: Attitude = "quaternion",
) -> BatchResult:
    """Fly N vehicles, each toward its own constant set-point, in one compiled call spread over
    the cores.

    ``setpoints`` is (N, 4) rows of ``[x, y, altitude, yaw]`` in ``"position"`` mode or (N, 3)
    rows of ``[roll, pitch, yaw]`` in ``"attitude"`` mode (thrust held at each vehicle's weight);
    ``states0`` is (12,) for all or (N, 12); ``vehicles``, ``controllers`` and ``environments``
    are one for all or N (no controller: each vehicle's :meth:`~quadpilot.Controller.for_vehicle`).
    ``attitude_model`` chooses the attitude kernel for all (:data:`~quadpilot.simulation.Attitude`).
    Every ``record_every`` steps and at the end the states and the
    controller's outputs are recorded.  Vehicle j flies exactly as
    ``fly_to`` / ``hold_attitude`` would fly it alone: the same numbers, bit for bit.
    """
    points = np.asarray(setpoints, dtype=np.float64)
    if points.ndim != 2:
        raise InputError(f"setpoints must be (N, 4) or (N, 3) rows, got shape {points.shape}")
    count = points.shape[0]
    if count < 1:
        raise InputError("a batch needs at least one vehicle")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise InputError(f"record_every must be a whole number ≥ 1, got {record_every!r}")
    n_steps = step_count(duration, dt)
    fleet = [v for v in _each(vehicles, count, "vehicles") if isinstance(v, Vehicle)]
    worlds = [e if isinstance(e, Environment) else Environment()
              for e in _each(environments, count, "environments")]
    laws = [c if isinstance(c, ControlLaw) else Controller.for_vehicle(v)  # (fleet checked below)
            for c, v in zip(_each(controllers, count, "controllers"), fleet, strict=False)]
    if len(fleet) != count:
        raise InputError("vehicles must be Vehicle objects")
    starts = np.asarray(states0, dtype=np.float64)
    if starts.shape == (S.RIGID_BODY_SIZE,):
        starts = np.tile(starts, (count, 1))
    if starts.shape != (count, S.RIGID_BODY_SIZE):
        raise InputError(f"states0 must be (12,) or ({count}, 12), got shape {starts.shape}")
    kernel_mode = 0
    rows_setpoints = np.empty((count, SETPOINT_SIZE))
    for j in range(count):
        weight = fleet[j].mass * worlds[j].gravity
        row, kernel_mode = kernel_setpoints(points[j], mode, 1, weight)
        rows_setpoints[j] = row[0]
    params = np.array([pack_params(fleet[j], worlds[j], attitude_model=attitude_model)
                       for j in range(count)])
    states0_kernel = np.array([kernel_state(fleet[j], worlds[j], starts[j], attitude_model)
                               for j in range(count)])
    try:
        gains = np.array([laws[j].pack(dt, ideal) for j in range(count)])
    except ValueError as error:
        raise InputError(str(error)) from None
    # every record_every-th step and the final state; a vehicle that crashes in the last,
    # partial interval also records its last good step and then the contact: one row more
    rows = math.ceil(n_steps / record_every) + 2
    states = np.empty((count, rows, S.SIZE))
    references = np.empty((count, rows, 6))
    inputs = np.empty((count, rows, 4))
    rotor_commands = np.empty((count, rows, 4))
    saturated = np.empty((count, rows))
    winds = np.empty((count, rows, 3))
    aggregates = np.tile(new_aggregates(), (count, 1))
    final = np.empty((count, S.SIZE))
    result = np.zeros((count, 3), dtype=np.int64)
    kernel.fly_batch(states0_kernel, rows_setpoints, kernel_mode, dt, params, gains,
                     np.zeros((count, G.MEMORY_SIZE)), np.zeros((count, AIR_SIZE)), n_steps,
                     record_every, states, references, inputs, rotor_commands, saturated, winds,
                     aggregates, final, result)
    rows = max(rows - 1, int(result[:, 2].max()))  # the spare row only if a vehicle used it
    for array in (states, references, inputs, rotor_commands, saturated, winds):
        for j in range(count):  # rows a vehicle did not record are NaN, never left unwritten
            array[j, result[j, 2] :] = math.nan
    states, references, inputs, rotor_commands, saturated, winds = (
        array[:, :rows] for array in (states, references, inputs, rotor_commands, saturated,
                                      winds))
    t = np.minimum(np.arange(rows) * record_every, n_steps) * dt
    status = tuple(STATUS_NAMES[int(code)] for code in result[:, 1])
    messages = tuple(_message(int(result[j, 1]), fleet[j], aggregates[j], int(result[j, 0]), dt,
                              final[j]) for j in range(count))
    return BatchResult(t=t, states=states[:, :, : S.RIGID_BODY_SIZE],
                       rotor_speeds=states[:, :, S.ROTOR : S.ROTOR_END],
                       quaternion=states[:, :, S.QUATERNION :], references=references,
                       inputs=inputs, rotor_commands=rotor_commands, saturated=saturated,
                       winds=winds, aggregates=aggregates, final_states=final,
                       rows=result[:, 2].copy(), steps_done=result[:, 0].copy(),
                       codes=result[:, 1].copy(), status=status, messages=messages,
                       vehicles=tuple(fleet), environments=tuple(worlds), dt=dt,
                       every=record_every)
