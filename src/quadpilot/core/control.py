"""The cascade PD controller and the saturating mixer, compiled (docs/control.md).

Outer loop: position and altitude errors → desired roll and pitch (through the current yaw) and
total thrust u1.  Inner loop: attitude errors → torques u2, u3, u4.  Every derivative term acts on
the measured state (velocity or body rate), never on the error, so a set-point jump gives no
derivative kick.  Then the mixer (:mod:`quadpilot.core.mixer`) inverts eqs. 11–13 and
saturates with a fixed priority.

A gain vector whose ``LAW`` entry is another law's is flown by that law instead, through the
same mixer: the geometric tracking law (:mod:`quadpilot.core.geometric`), the flight stacks' PID
cascade (:mod:`quadpilot.core.pid`) or incremental nonlinear dynamic inversion
(:mod:`quadpilot.core.indi`).
"""

import math

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core._jit import jit, jit_inline
from quadpilot.core.dynamics import attitude_trigonometry, density_ratio, ned_velocity
from quadpilot.core.geometric import NO_DISTURBANCE, geometric_law
from quadpilot.core.indi import indi_law
from quadpilot.core.mixer import saturating_rotor_speeds, squared_speeds_from_inputs
from quadpilot.core.pid import pid_law
from quadpilot.core.trajectory import LEG_SIZE

# Set-point layouts, one row of SETPOINT_SIZE numbers per step.
POSITION_MODE = 0  # [x, y, z (NED), yaw, velocity (3), acceleration (3), jerk (3)], NED:
#                    the position reference with its motion, fed forward
ATTITUDE_MODE = 1  # [roll, pitch, yaw, u1, p, q, r, unused...]: the inner loop alone, thrust
#                    given, with the rate at which the desired attitude turns (body axes)
LEG_MODE = 2  # one row describing a leg (quadpilot.core.trajectory), evaluated each step
SETPOINT_SIZE = max(13, LEG_SIZE)  # wide enough for every layout


@jit
def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to (−π, π]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@jit
def attitude_torques(
    state: np.ndarray, roll_ref: float, pitch_ref: float, yaw_ref: float, roll_rate_ref: float,
    pitch_rate_ref: float, gains: np.ndarray,
) -> tuple[float, float, float]:
    """Inner loop: τ = Kp·(ref − angle) + Kd·(rate_ff − rate) for roll, pitch and yaw (u2..u4).

    The derivative acts on the measured body rate; ``rate_ff`` is the reference's own rate when it
    is known in advance (a moving set-point), zero otherwise, never a differentiated error.
    """
    u2 = gains[G.ROLL_KP] * (roll_ref - state[9]) + gains[G.ROLL_KD] * (roll_rate_ref - state[6])
    u3 = gains[G.PITCH_KP] * (pitch_ref - state[10]) + gains[G.PITCH_KD] * (
        pitch_rate_ref - state[7])
    u4 = gains[G.YAW_KP] * wrap_angle(yaw_ref - state[11]) - gains[G.YAW_KD] * state[8]
    return u2, u3, u4


@jit
def position_loop(
    state: np.ndarray, setpoint: np.ndarray, params: np.ndarray, gains: np.ndarray,
    thrust_coefficient: float,
) -> tuple[float, float, float, float, float, bool]:
    """Outer loop: desired roll and pitch (rad), total thrust u1 (N), the desired roll and
    pitch rates fed forward to the inner loop (rad/s), and whether u1 had to be limited, from the
    position errors.

    The horizontal PD asks for an acceleration
    ``a = a_ff + kp·(ref − position) + kd·(v_ff − velocity)``: the derivative acts on the measured
    NED velocity, not on a differentiated error, and the reference's own velocity and acceleration
    (zero for a set-point, the motion of a moving one) are fed forward.  It is rotated into the
    heading frame; the tilt that gives it is ``pitch = atan(−a_forward/g)``,
    ``roll = atan(a_right·cos(pitch)/g)``, limited to ``max_tilt``.  The reference's jerk gives
    the rate at which that tilt must change, fed forward so that the slow inner loop does not lag
    behind a moving set-point (zero for a fixed one, so a set-point jump still gives no
    derivative kick).  The altitude PD asks for a vertical acceleration; u1 adds gravity
    feed-forward, divides by cos φ cos θ so that the vertical component is what was asked, and is
    limited to what the rotors can give (``thrust_coefficient`` is b at the current air
    density); the flag says it was, since the mixer then sees a thrust it can give and would not
    know that the vehicle falls short of what the controller asked.
    """
    sin_roll, cos_roll, sin_pitch, cos_pitch, sin_yaw, cos_yaw = attitude_trigonometry(state)
    north, east, down = ned_velocity(sin_roll, cos_roll, sin_pitch, cos_pitch, sin_yaw, cos_yaw,
                                     state[3], state[4], state[5])

    gravity = params[P.GRAVITY]
    mass = params[P.MASS]
    kp = gains[G.POSITION_KP]
    kd = gains[G.POSITION_KD]
    accel_north = setpoint[7] + kp * (setpoint[0] - state[0]) + kd * (setpoint[4] - north)
    accel_east = setpoint[8] + kp * (setpoint[1] - state[1]) + kd * (setpoint[5] - east)
    accel_forward = accel_north * cos_yaw + accel_east * sin_yaw
    accel_right = -accel_north * sin_yaw + accel_east * cos_yaw

    jerk_forward = setpoint[10] * cos_yaw + setpoint[11] * sin_yaw
    jerk_right = -setpoint[10] * sin_yaw + setpoint[11] * cos_yaw

    max_tilt = gains[G.MAX_TILT]
    reference_gravity = gravity if gravity > 0.0 else 1.0
    # pitch = atan(−a_fwd/g), so d(pitch)/dt = −j_fwd/g / (1 + (a_fwd/g)²)
    forward = -accel_forward / reference_gravity
    pitch_des = math.atan(forward)
    pitch_rate = -jerk_forward / reference_gravity / (1.0 + forward * forward)
    # cos and sin of atan(forward), without calling them
    cos_pitch_des = 1.0 / math.sqrt(1.0 + forward * forward)
    sin_pitch_des = forward * cos_pitch_des
    if abs(pitch_des) > max_tilt:
        pitch_des = math.copysign(max_tilt, pitch_des)
        pitch_rate = 0.0
        cos_pitch_des = math.cos(pitch_des)
        sin_pitch_des = math.sin(pitch_des)
    # roll = atan(a_right·cos(pitch)/g)
    right = accel_right * cos_pitch_des / reference_gravity
    roll_des = math.atan(right)
    right_rate = (jerk_right * cos_pitch_des
                  - accel_right * sin_pitch_des * pitch_rate) / reference_gravity
    roll_rate = right_rate / (1.0 + right * right)
    if abs(roll_des) > max_tilt:
        roll_des = math.copysign(max_tilt, roll_des)
        roll_rate = 0.0

    # altitude = −z, climb rate = −down
    accel_up = (-setpoint[9] + gains[G.ALTITUDE_KP] * (state[2] - setpoint[2])
                + gains[G.ALTITUDE_KD] * (down - setpoint[6]))
    tilt = max(cos_roll * cos_pitch, 0.1)  # past ~84° of tilt thrust cannot hold altitude anyway
    thrust = mass * (gravity + accel_up) / tilt
    lowest = 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MIN] ** 2
    highest = 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MAX] ** 2
    if gains[G.IDEAL] != 0.0:
        lowest = 0.0
        highest = math.inf
    limited = thrust < lowest or thrust > highest
    thrust = min(max(thrust, lowest), highest)
    return roll_des, pitch_des, thrust, roll_rate, pitch_rate, limited


@jit
def _signed_sqrt(value: float) -> float:
    return math.sqrt(value) if value >= 0.0 else -math.sqrt(-value)


@jit_inline
def actuate(
    thrust: float, u2: float, u3: float, u4: float, thrust_limited: bool, params: np.ndarray,
    gains: np.ndarray, thrust_coefficient: float, arm: float, drag: float, inputs: np.ndarray,
    rotor_command: np.ndarray,
) -> bool:
    """Every law's tail: writes u1..u4 into ``inputs`` and the rotor command (the mixer's, or
    with ``gains[IDEAL]`` the signed speeds the inputs would need), and returns whether the
    vehicle could not give what the law asked (the mixer saturated, or ``thrust_limited``)."""
    inputs[0] = thrust
    inputs[1] = u2
    inputs[2] = u3
    inputs[3] = u4
    if gains[G.IDEAL] != 0.0:
        # no rotors: log the rotor speeds the inputs would need, negative where Ω² would be
        s1, s2, s3, s4 = squared_speeds_from_inputs(thrust, u2, u3, u4, thrust_coefficient, arm,
                                                    drag)
        rotor_command[0] = _signed_sqrt(s1)
        rotor_command[1] = _signed_sqrt(s2)
        rotor_command[2] = _signed_sqrt(s3)
        rotor_command[3] = _signed_sqrt(s4)
        return False
    mixer_saturated = saturating_rotor_speeds(thrust, u2, u3, u4, thrust_coefficient, arm, drag,
                                              params[P.ROTOR_SPEED_MIN],
                                              params[P.ROTOR_SPEED_MAX], rotor_command)
    return mixer_saturated or thrust_limited


@jit
def control(
    state: np.ndarray, setpoint: np.ndarray, mode: int, params: np.ndarray, gains: np.ndarray,
    memory: np.ndarray, references: np.ndarray, inputs: np.ndarray, rotor_command: np.ndarray,
) -> bool:
    """Run the controller once for ``state``: fills the references, the inputs u1..u4 and the
    rotor command, advances the outer loop's memory, and returns whether the vehicle could not
    give what the controller asked: the mixer saturated, or the outer loop's thrust (held since
    its last update) was limited to what the rotors can give.  With ``gains[IDEAL]`` there are
    no rotors and no limits, and nothing saturates.

    ``gains[LAW]`` chooses the law: the cascade below, the geometric law of
    :mod:`quadpilot.core.geometric` (which keeps no memory), or the PID or INDI law, which keep
    their integrals and filters in ``memory`` and are told there whether their last output
    could be given.  All but the cascade run whole every step."""
    ratio = density_ratio(params, state[2])
    thrust_coefficient = params[P.THRUST_COEFFICIENT] * ratio
    arm = params[P.ARM_LENGTH]
    drag = params[P.DRAG_COEFFICIENT] * ratio
    if gains[G.LAW] != G.LAW_CASCADE:  # the cascade pays this one branch
        attitude_mode = mode == ATTITUDE_MODE
        if gains[G.LAW] == G.LAW_GEOMETRIC:
            thrust, u2, u3, u4, thrust_limited = geometric_law(
                state, setpoint, attitude_mode, params, gains, thrust_coefficient, references,
                NO_DISTURBANCE, NO_DISTURBANCE)
            return actuate(thrust, u2, u3, u4, thrust_limited, params, gains, thrust_coefficient,
                           arm, drag, inputs, rotor_command)
        if gains[G.LAW] == G.LAW_PID:
            thrust, u2, u3, u4, thrust_limited = pid_law(
                state, setpoint, attitude_mode, params, gains, thrust_coefficient, memory,
                references)
        else:
            thrust, u2, u3, u4, thrust_limited = indi_law(
                state, setpoint, attitude_mode, params, gains, thrust_coefficient, arm, drag,
                memory, references)
        saturated = actuate(thrust, u2, u3, u4, thrust_limited, params, gains,
                            thrust_coefficient, arm, drag, inputs, rotor_command)
        memory[G.MEMORY_SATURATED] = 1.0 if saturated else 0.0
        for k in range(4):
            memory[G.MEMORY_INPUTS + k] = inputs[k]
        return saturated
    if mode == ATTITUDE_MODE:
        references[0] = math.nan
        references[1] = math.nan
        references[2] = math.nan
        roll_ref = setpoint[0]
        pitch_ref = setpoint[1]
        yaw_ref = setpoint[2]
        thrust = setpoint[3]
        roll_rate_ref = setpoint[4]
        pitch_rate_ref = setpoint[5]
        thrust_limited = False
    else:
        references[0] = setpoint[0]
        references[1] = setpoint[1]
        references[2] = setpoint[2]
        yaw_ref = setpoint[3]
        if memory[G.MEMORY_COUNTDOWN] <= 0.0:
            roll_des, pitch_des, thrust_des, roll_rate, pitch_rate, limited = position_loop(
                state, setpoint, params, gains, thrust_coefficient
            )
            memory[G.MEMORY_THRUST_LIMITED] = 1.0 if limited else 0.0
            memory[G.MEMORY_ROLL] = roll_des
            memory[G.MEMORY_PITCH] = pitch_des
            memory[G.MEMORY_THRUST] = thrust_des
            memory[G.MEMORY_ROLL_RATE] = roll_rate
            memory[G.MEMORY_PITCH_RATE] = pitch_rate
            memory[G.MEMORY_COUNTDOWN] = gains[G.OUTER_EVERY]
        memory[G.MEMORY_COUNTDOWN] -= 1.0
        roll_ref = memory[G.MEMORY_ROLL]
        pitch_ref = memory[G.MEMORY_PITCH]
        thrust = memory[G.MEMORY_THRUST]
        roll_rate_ref = memory[G.MEMORY_ROLL_RATE]
        pitch_rate_ref = memory[G.MEMORY_PITCH_RATE]
        thrust_limited = memory[G.MEMORY_THRUST_LIMITED] != 0.0
    references[3] = roll_ref
    references[4] = pitch_ref
    references[5] = yaw_ref
    u2, u3, u4 = attitude_torques(state, roll_ref, pitch_ref, yaw_ref, roll_rate_ref,
                                  pitch_rate_ref, gains)
    return actuate(thrust, u2, u3, u4, thrust_limited, params, gains, thrust_coefficient, arm,
                   drag, inputs, rotor_command)
