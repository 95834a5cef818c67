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


@jit
def fly_closed_loop(
    state0: np.ndarray,
    setpoints: np.ndarray,
    mode: int,
    dt: float,
    params: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    states: np.ndarray,
    references: np.ndarray,
    inputs: np.ndarray,
    rotor_commands: np.ndarray,
    saturated: np.ndarray,
) -> tuple[int, int]:
    """Fly ``states.shape[0] - 1`` steps of the cascade controller from ``state0`` (16 entries).

    ``setpoints`` is (n_steps, SETPOINT_SIZE), or one row for the whole block, laid out as
    ``mode`` says (see :mod:`quadpilot.core.control`); row i acts over step i.  In ``LEG_MODE``
    the one row describes a leg (:mod:`quadpilot.core.trajectory`) whose moving set-point is
    evaluated at every step.  The controller runs at the start
    of every step (the position loop every ``gains[OUTER_EVERY]`` steps, its output held between),
    and row i of ``references`` (n+1, 6), ``inputs`` (n+1, 4), ``rotor_commands`` (n+1, 4) and
    ``saturated`` (n+1,) records what it did over step i.  The last row of those is left for the
    caller (the next block's first step, or :func:`control` at the end of the flight).
    ``memory`` carries the outer loop's held output and phase between calls.

    Returns ``(steps_done, status)`` as :func:`fly_open_loop` does.
    """
    n_steps = states.shape[0] - 1
    constant = setpoints.shape[0] == 1
    direct = gains[G.IDEAL] != 0.0
    work = np.empty((5, state0.shape[0]))
    moving = np.empty(SETPOINT_SIZE)
    for j in range(state0.shape[0]):
        states[0, j] = state0[j]
    for i in range(n_steps):
        if mode == LEG_MODE:
            leg_setpoint(setpoints[0], setpoints[0, LEG_TIME] + i * dt, moving)
            saturated[i] = control(states[i], moving, POSITION_MODE, params, gains, memory,
                                   references[i], inputs[i], rotor_commands[i])
        else:
            saturated[i] = control(
                states[i], setpoints[0] if constant else setpoints[i], mode, params, gains,
                memory, references[i], inputs[i], rotor_commands[i],
            )
        command = inputs[i] if direct else rotor_commands[i]
        rk4_step(states[i], command, direct, dt, params, states[i + 1], work)
        if direct:
            for k in range(4):
                states[i + 1, S.ROTOR + k] = rotor_commands[i, k]
        status = check_state(states[i + 1])
        if status != S.STATUS_OK:
            return i + 1, status
    return n_steps, S.STATUS_OK
