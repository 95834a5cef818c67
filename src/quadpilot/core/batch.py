"""Many vehicles in one compiled call: set-point flights, each with its own parameters, gains
and set-point, spread over the cores.  Each vehicle runs the very same step as
:func:`quadpilot.core.loop.fly_closed_loop`, so a batch agrees with single flights bit for bit.
"""

import numba
import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_parallel
from quadpilot.core.control import SETPOINT_SIZE, control
from quadpilot.core.loop import check_state, note_sample, rk4_step


@jit
def _fly_one(
    vehicle: int, state0: np.ndarray, setpoint: np.ndarray, mode: int, dt: float,
    params: np.ndarray, gains: np.ndarray, n_steps: int, every: int,
    states: np.ndarray, references: np.ndarray, inputs: np.ndarray, rotor_commands: np.ndarray,
    saturated: np.ndarray, aggregates: np.ndarray, result: np.ndarray,
) -> None:
    direct = gains[G.IDEAL] != 0.0
    size = state0.shape[0]
    current = np.empty(size)
    following = np.empty(size)
    work = np.empty((5, size))
    memory = np.zeros(G.MEMORY_SIZE)
    reference = np.empty(6)
    command_inputs = np.empty(4)
    command_rotors = np.empty(4)
    counts = aggregates[vehicle].copy()  # a vehicle's own, off the shared array while flying
    for k in range(size):
        current[k] = state0[k]
    done = 0
    status = S.STATUS_OK
    for i in range(n_steps + 1):
        # the controller runs at every step; its output is recorded with the state it saw
        last = i == n_steps
        flag = control(current, setpoint, mode, params, gains,
                       memory.copy() if last else memory, reference, command_inputs,
                       command_rotors)
        note_sample(current, flag, counts)
        if i % every == 0 or last:
            row = i // every if not last else states.shape[1] - 1
            for k in range(size):
                states[vehicle, row, k] = current[k]
            for k in range(6):
                references[vehicle, row, k] = reference[k]
            for k in range(4):
                inputs[vehicle, row, k] = command_inputs[k]
                rotor_commands[vehicle, row, k] = command_rotors[k]
            saturated[vehicle, row] = 1.0 if flag else 0.0
        if last:
            break
        command = command_inputs if direct else command_rotors
        rk4_step(current, command, direct, dt, params, following, work)
        if direct:
            for k in range(4):
                following[S.ROTOR + k] = command_rotors[k]
        status = check_state(following)
        if status != S.STATUS_OK:
            done = i + 1
            for k in range(size):  # the offending state, for the message
                states[vehicle, states.shape[1] - 1, k] = following[k]
            break
        for k in range(size):
            current[k] = following[k]
        done = i + 1
    for k in range(counts.shape[0]):
        aggregates[vehicle, k] = counts[k]
    result[vehicle, 0] = done
    result[vehicle, 1] = status


@jit_parallel
def fly_batch(
    states0: np.ndarray, setpoints: np.ndarray, mode: int, dt: float, params: np.ndarray,
    gains: np.ndarray, n_steps: int, every: int, states: np.ndarray, references: np.ndarray,
    inputs: np.ndarray, rotor_commands: np.ndarray, saturated: np.ndarray,
    aggregates: np.ndarray, result: np.ndarray,
) -> None:
    """Fly vehicle j from ``states0[j]`` (16 entries) toward the constant ``setpoints[j]``
    (``SETPOINT_SIZE`` entries, laid out as ``mode`` says) with ``params[j]`` and ``gains[j]``,
    for ``n_steps`` steps.  Every ``every`` steps, and at the end, the state and what the
    controller did are recorded: ``states`` is (N, rows, 16) with
    ``rows = ceil(n_steps / every) + 1`` (the last row is the final state), ``references``
    (N, rows, 6), ``inputs`` and ``rotor_commands`` (N, rows, 4), ``saturated`` (N, rows).
    Every step, recorded or not, is counted into ``aggregates[j]`` (``AGG_SIZE`` entries from
    :func:`quadpilot.core.loop.new_aggregates`; see :func:`quadpilot.core.loop.note_sample`).
    ``result[j]`` is ``(steps_done, status)``; a vehicle that fails stops there and its last row
    holds the offending state.
    """
    assert setpoints.shape[1] == SETPOINT_SIZE
    for vehicle in numba.prange(states0.shape[0]):
        _fly_one(vehicle, states0[vehicle], setpoints[vehicle], mode, dt, params[vehicle],
                 gains[vehicle], n_steps, every, states, references, inputs, rotor_commands,
                 saturated, aggregates, result)
