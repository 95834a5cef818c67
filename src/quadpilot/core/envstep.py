"""The physics of reinforcement-learning environments (:mod:`quadpilot.envs`): each environment's
vehicle flown for a number of physics steps with its rotor-speed command held, and what it
observes afterwards, in one compiled call for one environment or, spread over the cores, for
many.  A vector of environments runs the very function a single one does, so the two agree bit
for bit by construction.

Observation layout (world frame x north, y east, z UP; :data:`OBSERVATION_SIZE` entries with the
rotation-matrix attitude, :data:`OBSERVATION_SIZE_QUATERNION` with the quaternion):
  0–2   the target's position minus the vehicle's, m
  3–5   the vehicle's velocity, m/s
  6–14  the attitude, the body-to-world rotation matrix row by row (or 6–9 the quaternion
        [w, x, y, z] of the body FRD to NED rotation)
  then  the body rates p, q, r, rad/s, and the last action (4 entries, as given)
"""

import math

import numba
import numpy as np

from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_parallel
from quadpilot.core.dynamics import attitude_matrix, state_ned_velocity
from quadpilot.core.loop import (
    AGG_ON_GROUND,
    AGG_TOUCHDOWNS,
    clip_rotor_command,
    step,
    tilt_cosine,
)

OBSERVATION_SIZE = 3 + 3 + 9 + 3 + 4
OBSERVATION_SIZE_QUATERNION = 3 + 3 + 4 + 3 + 4


@jit
def fly_held(state: np.ndarray, command: np.ndarray, params: np.ndarray, air: np.ndarray,
             aggregates: np.ndarray, substeps: int, dt: float, spare: np.ndarray,
             work: np.ndarray) -> int:
    """Fly ``state`` (20 entries, in place) for ``substeps`` steps of ``dt`` with the rotor-speed
    command ``command`` (rad/s, clipped to the vehicle's limits) held; returns the status of the
    first step that is not ``STATUS_OK`` (the state is then the offending one, for a crash the
    contact) or ``STATUS_OK``.  ``spare`` (20) and ``work`` (5, 20) are scratch."""
    clipped = np.empty(4)
    clip_rotor_command(command, params, clipped)
    for _ in range(substeps):
        status = step(state, clipped, False, dt, params, air, spare, work, aggregates)[0]
        state[:] = spare
        if status != S.STATUS_OK:
            return status
    return S.STATUS_OK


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
        # body FRD → world (x north, y east, z up): the NED rotation with its last row negated
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = attitude_matrix(state)
        out[6] = r00
        out[7] = r01
        out[8] = r02
        out[9] = r10
        out[10] = r11
        out[11] = r12
        out[12] = -r20
        out[13] = -r21
        out[14] = -r22
        rates = 15
    out[rates] = state[6]
    out[rates + 1] = state[7]
    out[rates + 2] = state[8]
    for k in range(4):
        out[rates + 3 + k] = last_action[k]


# The reward's weights, in this order in the ``weights`` array
REWARD_TERMS = ("alive", "position", "velocity", "rates", "action")
# The options of :func:`step_one`, in this order in the ``settings`` array
SETTING_HOVER = 0  # the hover rotor speed, rad/s (action 0)
SETTING_SPEED_UP = 1  # rotor speed added at action 1, rad/s
SETTING_SPEED_DOWN = 2  # rotor speed taken away at action −1, rad/s
SETTING_ARENA = 3  # the largest distance from the target, m
SETTING_TILT_COSINE = 4  # cos of the largest tilt
SETTING_MAX_STEPS = 5  # steps before truncation
SETTING_SIZE = 6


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
    if terminated:
        return 0.0, True, False
    reward = (weights[0] - weights[1] * error - weights[2] * speed - weights[3] * rates
              - weights[4] * effort)
    return reward, False, steps >= settings[SETTING_MAX_STEPS]


@jit
def step_one(state: np.ndarray, action: np.ndarray, params: np.ndarray, air: np.ndarray,
             aggregates: np.ndarray, substeps: int, dt: float, target: np.ndarray,
             quaternion: bool, weights: np.ndarray, settings: np.ndarray, steps: int,
             observation: np.ndarray) -> tuple[int, float, bool, bool]:
    """One environment's step: ``action`` (four normalised rotor speeds, clipped to [−1, 1] in
    place) as rotor speeds, :func:`fly_held`, :func:`observe` and :func:`judge`; ``steps`` is
    the episode's step count after this one.  Returns the status, reward, terminated and
    truncated."""
    command = np.empty(4)
    for k in range(4):
        value = min(max(action[k], -1.0), 1.0)
        action[k] = value
        if value >= 0.0:
            command[k] = settings[SETTING_HOVER] + value * settings[SETTING_SPEED_UP]
        else:
            command[k] = settings[SETTING_HOVER] + value * settings[SETTING_SPEED_DOWN]
    spare = np.empty(state.shape[0])
    work = np.empty((5, state.shape[0]))
    status = fly_held(state, command, params, air, aggregates, substeps, dt, spare, work)
    observe(state, target, action, quaternion, observation)
    reward, terminated, truncated = judge(state, observation, action, aggregates, status,
                                          steps, quaternion, weights, settings)
    return status, reward, terminated, truncated


@jit_parallel
def step_many(states: np.ndarray, actions: np.ndarray, params: np.ndarray, air: np.ndarray,
              aggregates: np.ndarray, substeps: int, dt: float, targets: np.ndarray,
              quaternion: bool, weights: np.ndarray, settings: np.ndarray,
              steps: np.ndarray, active: np.ndarray, observations: np.ndarray,
              status: np.ndarray, rewards: np.ndarray, terminated: np.ndarray,
              truncated: np.ndarray) -> None:
    """:func:`step_one` for every environment j with ``active[j]`` (its step count
    ``steps[j]`` advanced first), over the cores: row j of each array is environment j's; an
    inactive one gets reward 0, not terminated, not truncated."""
    for j in numba.prange(states.shape[0]):
        if active[j]:
            steps[j] += 1
            result = step_one(states[j], actions[j], params[j], air[j], aggregates[j],
                              substeps, dt, targets[j], quaternion, weights, settings,
                              steps[j], observations[j])
            status[j] = result[0]
            rewards[j] = result[1]
            terminated[j] = result[2]
            truncated[j] = result[3]
        else:
            rewards[j] = 0.0
            terminated[j] = False
            truncated[j] = False
