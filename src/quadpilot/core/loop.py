"""Fixed-step RK4 and the compiled stepping loops.

The whole loop runs in compiled code: Python is entered once per flight (or, later, once per block
of guidance steps), never once per step.  The rotor command is held constant over each step.
"""

import math

import numpy as np

from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.dynamics import derivatives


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
    rotor_command: np.ndarray,
    dt: float,
    params: np.ndarray,
    out: np.ndarray,
    work: np.ndarray,
) -> None:
    """One classical RK4 step of :func:`derivatives` from ``state`` into ``out``.

    ``work`` is a preallocated (5, 16) scratch array.  With no motor lag the rotor entries of
    ``state`` are ignored by the dynamics and ``out`` records the applied command.
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    stage = work[4]
    n = state.shape[0]
    derivatives(state, rotor_command, params, k1)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k1[j]
    derivatives(stage, rotor_command, params, k2)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k2[j]
    derivatives(stage, rotor_command, params, k3)
    for j in range(n):
        stage[j] = state[j] + dt * k3[j]
    derivatives(stage, rotor_command, params, k4)
    sixth = dt / 6.0
    for j in range(n):
        out[j] = state[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    if params[P.MOTOR_TIME_CONSTANT] <= 0.0:
        for i in range(4):
            out[S.ROTOR + i] = rotor_command[i]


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
        rk4_step(states[i], command, dt, params, states[i + 1], work)
        status = check_state(states[i + 1])
        if status != S.STATUS_OK:
            return i + 1, status
    return n_steps, S.STATUS_OK
