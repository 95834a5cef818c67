"""The physics of reinforcement-learning environments (:mod:`quadpilot.envs`): each environment's
vehicle flown for a number of physics steps with its action held (rotor speeds, or thrust and
body rates or attitude and thrust flown by a controller's inner loop every physics step), what
it observes afterwards and how the step is judged, in one compiled call for one environment or,
spread over the cores, for many.  A vector of environments runs the very function a single one
does, so the two agree bit for bit by construction.

Observation layout (:data:`OBSERVATION_SIZE` entries with the rotation-matrix attitude,
:data:`OBSERVATION_SIZE_QUATERNION` with the quaternion):
  0–2   the target's position minus the vehicle's, m, as [north, east, up]
  3–5   the vehicle's velocity, m/s, as [north, east, up]
  6–14  the attitude: the rotation matrix from body FRD to NED, row by row (or 6–9 its
        quaternion [w, x, y, z])
  then  the body rates p, q, r, rad/s, and the last action (4 entries, as clipped)
"""

import math

import numba
import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_parallel
from quadpilot.core.control import ATTITUDE_MODE, SETPOINT_SIZE, actuate, control
from quadpilot.core.dynamics import attitude_matrix, density_ratio, state_ned_velocity
from quadpilot.core.loop import (
    AGG_ON_GROUND,
    AGG_TOUCHDOWNS,
    clip_rotor_command,
    step,
    tilt_cosine,
)

OBSERVATION_SIZE = 3 + 3 + 9 + 3 + 4
OBSERVATION_SIZE_QUATERNION = 3 + 3 + 4 + 3 + 4

# The reward's weights, in this order in the ``weights`` array
REWARD_TERMS = ("alive", "position", "velocity", "rates", "action", "termination")
# The options of :func:`step_one`, in this order in the ``settings`` array
SETTING_HOVER = 0  # the hover rotor speed, rad/s (action 0)
SETTING_SPEED_UP = 1  # rotor speed added at action 1, rad/s
SETTING_SPEED_DOWN = 2  # rotor speed taken away at action −1, rad/s
SETTING_ARENA = 3  # the largest distance from the target, m
SETTING_TILT_COSINE = 4  # cos of the largest tilt
SETTING_MAX_STEPS = 5  # steps before truncation
SETTING_HOVER_THRUST = 6  # the collective thrust at thrust action 0 (the weight), N
SETTING_THRUST_UP = 7  # thrust added at thrust action 1, N
SETTING_MAX_ANGLE = 8  # roll and pitch at attitude action ±1, rad
SETTING_MAX_RATE = 9  # body rate at rate action ±1, rad/s
SETTING_SIZE = 10

# What an action is
ACTION_ROTOR_SPEEDS = 0  # four normalised rotor speeds
ACTION_THRUST_RATES = 1  # [collective thrust, p, q, r]
ACTION_ATTITUDE = 2  # [roll, pitch, yaw, collective thrust]


@jit
def fly_commanded(state: np.ndarray, action: np.ndarray, mode: int, settings: np.ndarray,
                  params: np.ndarray, gains: np.ndarray, memory: np.ndarray, air: np.ndarray,
                  aggregates: np.ndarray, substeps: int, dt: float) -> int:
    """Fly ``state`` (20 entries, in place) for ``substeps`` steps of ``dt`` with the normalised
    ``action`` (each entry in [−1, 1]) held, as ``mode`` reads it (:data:`ACTION_ROTOR_SPEEDS`,
    :data:`ACTION_THRUST_RATES`, :data:`ACTION_ATTITUDE`); returns the status of the first step
    that is not ``STATUS_OK`` (the state is then the offending one, for a crash the contact) or
    ``STATUS_OK``.  ``memory`` is the controller's, carried from step to step."""
    size = state.shape[0]
    spare = np.empty(size)
    work = np.empty((5, size))
    command = np.empty(4)
    clipped = np.empty(4)
    inputs = np.empty(4)
    references = np.empty(6)
    setpoint = np.zeros(SETPOINT_SIZE)
    thrust = 0.0
    if mode == ACTION_ROTOR_SPEEDS:
        for k in range(4):
            clipped[k] = _scaled(action[k], settings[SETTING_HOVER],
                                 settings[SETTING_SPEED_UP], settings[SETTING_SPEED_DOWN])
        clip_rotor_command(clipped, params, command)
    elif mode == ACTION_ATTITUDE:  # [roll, pitch, yaw, thrust] through the controller's law
        setpoint[0] = action[0] * settings[SETTING_MAX_ANGLE]
        setpoint[1] = action[1] * settings[SETTING_MAX_ANGLE]
        setpoint[2] = action[2] * math.pi
        setpoint[3] = _thrust(action[3], settings)
    elif mode == ACTION_THRUST_RATES:  # [thrust, p, q, r]
        thrust = _thrust(action[0], settings)
    for _ in range(substeps):
        if mode == ACTION_ATTITUDE:
            control(state, setpoint, ATTITUDE_MODE, params, gains, memory, references, inputs,
                    command)
        elif mode == ACTION_THRUST_RATES:  # [thrust, p, q, r]: the inner loop's rate terms
            ratio = density_ratio(params, state[S.Z])
            rate = settings[SETTING_MAX_RATE]
            actuate(thrust, gains[G.ROLL_KD] * (action[1] * rate - state[6]),
                    gains[G.PITCH_KD] * (action[2] * rate - state[7]),
                    gains[G.YAW_KD] * (action[3] * rate - state[8]), False, params, gains,
                    params[P.THRUST_COEFFICIENT] * ratio, params[P.ARM_LENGTH],
                    params[P.DRAG_COEFFICIENT] * ratio, inputs, command)
        status = step(state, command, False, dt, params, air, spare, work, aggregates)[0]
        state[:] = spare
        if status != S.STATUS_OK:
            return status
    return S.STATUS_OK


@jit
def _scaled(value: float, middle: float, up: float, down: float) -> float:
    """``middle`` at 0, ``middle + up`` at 1, ``middle − down`` at −1, linear either side."""
    return middle + value * up if value >= 0.0 else middle + value * down


@jit
def _thrust(value: float, settings: np.ndarray) -> float:
    """The collective thrust (N) a normalised thrust action asks for: the nominal vehicle's
    weight at 0, its rotors' most at 1, none at −1."""
    hover = settings[SETTING_HOVER_THRUST]
    return _scaled(value, hover, settings[SETTING_THRUST_UP], hover)


@jit
def observe(state: np.ndarray, target: np.ndarray, last_action: np.ndarray, quaternion: bool,
            out: np.ndarray) -> None:
    """The observation of ``state`` (see the module's layout) into ``out``; ``target`` is
    [x north, y east, altitude] m."""
    out[0] = target[0] - state[S.X]
    out[1] = target[1] - state[S.Y]
    out[2] = target[2] + state[S.Z]
    north, east, down = state_ned_velocity(state)
    out[3] = north
    out[4] = east
    out[5] = -down
    if quaternion:
        for k in range(4):
            out[6 + k] = state[S.QUATERNION + k]
        rates = 10
    else:
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = attitude_matrix(state)  # body → NED
        out[6] = r00
        out[7] = r01
        out[8] = r02
        out[9] = r10
        out[10] = r11
        out[11] = r12
        out[12] = r20
        out[13] = r21
        out[14] = r22
        rates = 15
    out[rates] = state[6]
    out[rates + 1] = state[7]
    out[rates + 2] = state[8]
    for k in range(4):
        out[rates + 3 + k] = last_action[k]


@jit
def judge(state: np.ndarray, observation: np.ndarray, action: np.ndarray,
          aggregates: np.ndarray, status: int, steps: int, quaternion: bool,
          weights: np.ndarray, settings: np.ndarray) -> tuple[float, bool, bool]:
    """The reward, terminated and truncated of a step that ended in ``state``."""
    error = math.sqrt(observation[0] ** 2 + observation[1] ** 2 + observation[2] ** 2)
    speed = math.sqrt(observation[3] ** 2 + observation[4] ** 2 + observation[5] ** 2)
    at = 10 if quaternion else 15
    rates = math.sqrt(observation[at] ** 2 + observation[at + 1] ** 2 + observation[at + 2] ** 2)
    effort = 0.0
    for k in range(4):
        effort += action[k] * action[k]
    finite = True
    for k in range(observation.shape[0]):
        if not math.isfinite(observation[k]):
            finite = False
    terminated = (status != S.STATUS_OK or not finite or error > settings[SETTING_ARENA]
                  or tilt_cosine(state) < settings[SETTING_TILT_COSINE]
                  or aggregates[AGG_ON_GROUND] != 0.0 or aggregates[AGG_TOUCHDOWNS] != 0.0)
    if terminated:  # the termination's penalty, in place of the step's reward
        return -weights[5], True, False
    reward = (weights[0] - weights[1] * error - weights[2] * speed - weights[3] * rates
              - weights[4] * effort)
    return reward, False, steps >= settings[SETTING_MAX_STEPS]


@jit
def step_one(state: np.ndarray, action: np.ndarray, mode: int, params: np.ndarray,
             gains: np.ndarray, memory: np.ndarray, air: np.ndarray, aggregates: np.ndarray,
             substeps: int, dt: float, target: np.ndarray, quaternion: bool,
             weights: np.ndarray, settings: np.ndarray, steps: int,
             observation: np.ndarray) -> tuple[int, float, bool, bool]:
    """One environment's step: ``action`` (clipped to [−1, 1] in place; NaN taken as 0) flown by
    :func:`fly_commanded`, then :func:`observe` and :func:`judge`; ``steps`` is the episode's
    step count after this one.  Returns the status, reward, terminated and truncated."""
    for k in range(4):
        value = action[k]
        action[k] = 0.0 if math.isnan(value) else min(max(value, -1.0), 1.0)
    status = fly_commanded(state, action, mode, settings, params, gains, memory, air,
                           aggregates, substeps, dt)
    observe(state, target, action, quaternion, observation)
    reward, terminated, truncated = judge(state, observation, action, aggregates, status,
                                          steps, quaternion, weights, settings)
    return status, reward, terminated, truncated


@jit_parallel
def step_many(states: np.ndarray, actions: np.ndarray, mode: int, params: np.ndarray,
              gains: np.ndarray, memory: np.ndarray, air: np.ndarray, aggregates: np.ndarray,
              substeps: int, dt: float, targets: np.ndarray, quaternion: bool,
              weights: np.ndarray, settings: np.ndarray, steps: np.ndarray,
              active: np.ndarray, observations: np.ndarray, status: np.ndarray,
              rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
    """:func:`step_one` for every environment j with ``active[j]`` (its step count
    ``steps[j]`` advanced first), over the cores: row j of each array is environment j's; an
    inactive one gets reward 0, not terminated, not truncated."""
    for j in numba.prange(states.shape[0]):
        if active[j]:
            steps[j] += 1
            result = step_one(states[j], actions[j], mode, params[j], gains, memory[j],
                              air[j], aggregates[j], substeps, dt, targets[j], quaternion,
                              weights, settings, steps[j], observations[j])
            status[j] = result[0]
            rewards[j] = result[1]
            terminated[j] = result[2]
            truncated[j] = result[3]
        else:
            rewards[j] = 0.0
            terminated[j] = False
            truncated[j] = False
