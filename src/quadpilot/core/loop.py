"""Fixed-step RK4 and the compiled stepping loops.

The whole loop runs in compiled code: Python is entered once per flight (or, later, once per block
of guidance steps), never once per step.  The rotor command is held constant over each step.
"""

import math

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.control import LEG_MODE, POSITION_MODE, SETPOINT_SIZE, control
from quadpilot.core.dynamics import derivatives
from quadpilot.core.trajectory import LEG_TIME, leg_setpoint


@jit
def clip_rotor_command(command: np.ndarray, params: np.ndarray, out: np.ndarray) -> None:
    """Clip commanded rotor speeds to the vehicle's limits into ``out``."""
    low = params[P.ROTOR_SPEED_MIN]
    high = params[P.ROTOR_SPEED_MAX]
    for i in range(4):
        out[i] = min(max(command[i], low), high)


@jit
def rk4_step(
    state: np.ndarray,
    command: np.ndarray,
    direct: bool,
    dt: float,
    params: np.ndarray,
    out: np.ndarray,
    work: np.ndarray,
) -> None:
    """One classical RK4 step of :func:`derivatives` from ``state`` into ``out``.

    ``command`` is held over the step: rotor speeds, or with ``direct`` the inputs u1..u4.
    ``work`` is a preallocated (5, 16) scratch array.  With no motor lag the rotor entries of
    ``state`` are ignored by the dynamics and ``out`` records the applied rotor command.
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    stage = work[4]
    n = state.shape[0]
    derivatives(state, command, direct, params, k1)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k1[j]
    derivatives(stage, command, direct, params, k2)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k2[j]
    derivatives(stage, command, direct, params, k3)
    for j in range(n):
        stage[j] = state[j] + dt * k3[j]
    derivatives(stage, command, direct, params, k4)
    sixth = dt / 6.0
    for j in range(n):
        out[j] = state[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    if not direct and params[P.MOTOR_TIME_CONSTANT] <= 0.0:
        for i in range(4):
            out[S.ROTOR + i] = command[i]


@jit
def check_state(state: np.ndarray) -> int:
    """``STATUS_OK``, or why the state cannot be integrated further."""
    for j in range(state.shape[0]):
        if not math.isfinite(state[j]):
            return S.STATUS_NON_FINITE
    if abs(state[S.PITCH]) >= S.PITCH_LIMIT:
        return S.STATUS_PITCH_SINGULAR
    return S.STATUS_OK


@jit
def fly_open_loop(
    state0: np.ndarray,
    rotor_commands: np.ndarray,
    dt: float,
    params: np.ndarray,
    states: np.ndarray,
) -> tuple[int, int]:
    """Integrate ``rotor_commands.shape[0]`` steps… or fewer, from ``state0`` (16 entries).

    ``rotor_commands`` is (n_steps, 4), or (1, 4) for a constant command; row i acts over step i.
    ``states`` is (n_steps + 1, 16) and receives the state at every step.  Returns
    ``(steps_done, status)``: on a status other than ``STATUS_OK`` the offending state sits in
    ``states[steps_done]`` and the flight is good up to ``states[steps_done - 1]``.
    """
    n_steps = states.shape[0] - 1
    constant = rotor_commands.shape[0] == 1
    work = np.empty((5, state0.shape[0]))
    command = np.empty(4)
    for j in range(state0.shape[0]):
        states[0, j] = state0[j]
    for i in range(n_steps):
        clip_rotor_command(rotor_commands[0] if constant else rotor_commands[i], params, command)
        rk4_step(states[i], command, False, dt, params, states[i + 1], work)
        status = check_state(states[i + 1])
        if status != S.STATUS_OK:
            return i + 1, status
    return n_steps, S.STATUS_OK


# Running aggregates of a closed-loop flight over every step, whatever is logged: a flat array
# carried from block to block (see :func:`note_sample`).
AGG_SAMPLES = 0  # states seen (each step's, and the final one)
AGG_SATURATED = 1  # of which the controller's output at that state saturated
AGG_MIN_TILT_COS = 2  # the smallest cos(roll)·cos(pitch): the largest tilt
AGG_MAX_SPEED2 = 3  # the largest squared speed, m²/s²
AGG_MAX_Z = 4  # the largest NED z: the lowest altitude, m below the origin
AGG_SIZE = 5


def new_aggregates() -> np.ndarray:
    """Aggregates of a flight that has seen no state yet."""
    aggregates = np.zeros(AGG_SIZE)
    aggregates[AGG_MIN_TILT_COS] = math.inf
    aggregates[AGG_MAX_SPEED2] = -math.inf
    aggregates[AGG_MAX_Z] = -math.inf
    return aggregates


@jit
def note_sample(state: np.ndarray, saturated: bool, aggregates: np.ndarray) -> None:
    """Count ``state`` (and whether the controller saturated there) into ``aggregates``."""
    aggregates[AGG_SAMPLES] += 1.0
    if saturated:
        aggregates[AGG_SATURATED] += 1.0
    tilt_cos = math.cos(state[S.ROLL]) * math.cos(state[S.PITCH])
    if tilt_cos < aggregates[AGG_MIN_TILT_COS]:
        aggregates[AGG_MIN_TILT_COS] = tilt_cos
    speed2 = state[S.U] * state[S.U] + state[S.V] * state[S.V] + state[S.W] * state[S.W]
    if speed2 > aggregates[AGG_MAX_SPEED2]:
        aggregates[AGG_MAX_SPEED2] = speed2
    if state[S.Z] > aggregates[AGG_MAX_Z]:
        aggregates[AGG_MAX_Z] = state[S.Z]


@jit
def fly_closed_loop(
    state0: np.ndarray,
    setpoints: np.ndarray,
    mode: int,
    dt: float,
    params: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    n_steps: int,
    every: int,
    phase: int,
    states: np.ndarray,
    references: np.ndarray,
    inputs: np.ndarray,
    rotor_commands: np.ndarray,
    saturated: np.ndarray,
    track: np.ndarray,
    aggregates: np.ndarray,
    final: np.ndarray,
) -> tuple[int, int, int]:
    """Fly ``n_steps`` steps of the cascade controller from ``state0`` (16 entries).

    ``setpoints`` is (n_steps, SETPOINT_SIZE), or one row for the whole block, laid out as
    ``mode`` says (see :mod:`quadpilot.core.control`); row i acts over step i.  In ``LEG_MODE``
    the one row describes a leg (:mod:`quadpilot.core.trajectory`) whose moving set-point is
    evaluated at every step.  The controller runs at the start of every step (the position loop
    every ``gains[OUTER_EVERY]`` steps, its output held between); ``memory`` carries its held
    output and phase between calls.

    The log is written while flying, one row every ``every`` steps: step i of the block is
    logged when ``(phase + i) % every == 0`` (``phase`` is the flight's step count at
    ``state0``, modulo ``every``), into the next row of ``states`` (rows, 16), ``references``
    (rows, 6), ``inputs`` (rows, 4), ``rotor_commands`` (rows, 4) and ``saturated`` (rows,):
    the state and what the controller did over that step.  The state after the last step goes
    to ``final`` and is left for the caller (the next block's first step, or :func:`control` at
    the end of the flight).  Every step, logged or not, is counted into ``aggregates``
    (:func:`note_sample`), and, unless ``track`` has no rows, its position ``[x, y, altitude]``
    written to ``track[i]`` (``n_steps + 1`` rows, the last one the final state's).

    Returns ``(steps_done, status, rows_logged)``.  On a status other than ``STATUS_OK`` the
    offending state is in ``final``, the flight is good up to step ``steps_done - 1``, and that
    last good step is logged even when ``every`` would skip it, so that the log ends where the
    flight did (the rows then hold at most ``ceil(n_steps / every) + 1``).
    """
    constant = setpoints.shape[0] == 1
    direct = gains[G.IDEAL] != 0.0
    tracking = track.shape[0] > 0
    size = state0.shape[0]
    work = np.empty((5, size))
    moving = np.empty(SETPOINT_SIZE)
    current = np.empty(size)
    following = np.empty(size)
    spare_reference = np.empty(6)
    spare_inputs = np.empty(4)
    spare_rotors = np.empty(4)
    counts = aggregates.copy()  # counted here, written back when the block ends
    for j in range(size):
        current[j] = state0[j]
    row = 0
    for i in range(n_steps):
        logged = phase == 0
        if logged:  # the controller writes straight into the log's row
            reference = references[row]
            command_inputs = inputs[row]
            command_rotors = rotor_commands[row]
        else:
            reference = spare_reference
            command_inputs = spare_inputs
            command_rotors = spare_rotors
        if mode == LEG_MODE:
            leg_setpoint(setpoints[0], setpoints[0, LEG_TIME] + i * dt, moving)
            flag = control(current, moving, POSITION_MODE, params, gains, memory, reference,
                           command_inputs, command_rotors)
        else:
            flag = control(current, setpoints[0] if constant else setpoints[i], mode, params,
                           gains, memory, reference, command_inputs, command_rotors)
        note_sample(current, flag, counts)
        if tracking:
            track[i, 0] = current[S.X]
            track[i, 1] = current[S.Y]
            track[i, 2] = -current[S.Z]
        if logged:
            for j in range(size):
                states[row, j] = current[j]
            saturated[row] = flag
            row += 1
        phase += 1
        if phase == every:
            phase = 0
        command = command_inputs if direct else command_rotors
        rk4_step(current, command, direct, dt, params, following, work)
        if direct:
            for k in range(4):
                following[S.ROTOR + k] = command_rotors[k]
        status = check_state(following)
        if status != S.STATUS_OK:
            for j in range(size):
                final[j] = following[j]
            if not logged:  # the last good step, so that the log ends where the flight did
                for j in range(size):
                    states[row, j] = current[j]
                for k in range(6):
                    references[row, k] = reference[k]
                for k in range(4):
                    inputs[row, k] = command_inputs[k]
                    rotor_commands[row, k] = command_rotors[k]
                saturated[row] = flag
                row += 1
            aggregates[:] = counts
            return i + 1, status, row
        current, following = following, current
    aggregates[:] = counts
    for j in range(size):
        final[j] = current[j]
    if tracking:
        track[n_steps, 0] = current[S.X]
        track[n_steps, 1] = current[S.Y]
        track[n_steps, 2] = -current[S.Z]
    return n_steps, S.STATUS_OK, row
