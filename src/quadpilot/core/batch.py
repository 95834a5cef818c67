"""Many vehicles in one compiled call: set-point flights, each with its own parameters, gains,
set-point and air, spread over the cores.  Each vehicle is flown by the very loop a single flight
uses, :func:`quadpilot.core.loop.fly_closed_loop`, so a batch agrees with single flights bit for
bit by construction, wind and all.
"""

import numba
import numpy as np

from quadpilot.core import state as S
from quadpilot.core._jit import jit_parallel
from quadpilot.core.control import SETPOINT_SIZE, control
from quadpilot.core.loop import AGG_WIND_NORTH, fly_closed_loop, note_sample


@jit_parallel
def fly_batch(
    states0: np.ndarray, setpoints: np.ndarray, mode: int, dt: float, params: np.ndarray,
    gains: np.ndarray, memory: np.ndarray, air: np.ndarray, n_steps: int, every: int,
    states: np.ndarray, references: np.ndarray, inputs: np.ndarray, rotor_commands: np.ndarray,
    saturated: np.ndarray, winds: np.ndarray, aggregates: np.ndarray, final: np.ndarray,
    result: np.ndarray,
) -> None:
    """Fly vehicle j from ``states0[j]`` (20 entries) toward the constant ``setpoints[j]``
    (``SETPOINT_SIZE`` entries, laid out as ``mode`` says) with ``params[j]``, ``gains[j]``,
    controller memory ``memory[j]`` and turbulence memory ``air[j]``, for ``n_steps`` steps.

    Every ``every`` steps the state and what the controller did are recorded, and the final state
    with the controller's output for it after them: ``states`` is (N, rows, 20) with
    ``rows = ceil(n_steps / every) + 1``, ``references`` (N, rows, 6), ``inputs`` and
    ``rotor_commands`` (N, rows, 4), ``saturated`` (N, rows), ``winds`` (N, rows, 3).  Every step,
    recorded or not, is counted into ``aggregates[j]`` (from
    :func:`quadpilot.core.loop.new_aggregates`).  ``result[j]`` is ``(steps_done, status,
    rows)``; a vehicle that fails stops there, its rows end with the last good step and
    ``final[j]`` holds the offending state (for a crash, the contact).
    """
    assert setpoints.shape[1] == SETPOINT_SIZE
    no_track = np.empty((0, 3))
    no_sensing = np.empty(0)  # a batch flies on the truth: the loop without sensors
    no_log = np.empty((0, 0))
    for vehicle in numba.prange(states0.shape[0]):
        done, status, rows = fly_closed_loop(
            states0[vehicle], setpoints[vehicle : vehicle + 1], mode, dt, params[vehicle],
            gains[vehicle], memory[vehicle], air[vehicle], no_sensing, n_steps, every, 0,
            states[vehicle], references[vehicle], inputs[vehicle], rotor_commands[vehicle],
            saturated[vehicle], winds[vehicle], no_log, no_log, no_track, aggregates[vehicle],
            final[vehicle])
        if status == S.STATUS_OK or status == S.STATUS_CRASHED:
            # the final state (or the contact), with what the controller would do there
            for k in range(states0.shape[1]):
                states[vehicle, rows, k] = final[vehicle, k]
            flag = control(final[vehicle], setpoints[vehicle], mode, params[vehicle],
                           gains[vehicle], memory[vehicle].copy(), references[vehicle, rows],
                           inputs[vehicle, rows], rotor_commands[vehicle, rows])
            saturated[vehicle, rows] = flag
            for k in range(3):  # the air held over the last step
                winds[vehicle, rows, k] = aggregates[vehicle, AGG_WIND_NORTH + k]
            note_sample(final[vehicle], flag, aggregates[vehicle])
            rows += 1
        result[vehicle, 0] = done
        result[vehicle, 1] = status
        result[vehicle, 2] = rows
