"""The PID cascade of the flight stacks (PX4, ArduPilot), compiled.

Its structure is theirs; the numbers are ours, per unit mass and inertia so that one set of gains
gives every vehicle the same bandwidth (:class:`quadpilot.control.PIDController`).  Position
mode, NED, with the set-point's velocity ``v_d`` and acceleration ``a_d`` fed forward::

    v_sp = v_d + Kp_pos (x_d − x)                               position P (per axis: horizontal,
                                                                vertical)
    a_sp = a_d + Kp_vel (v_sp − v) + I − Kd_vel a_meas          velocity PID, the derivative on
    I   += Ki_vel (v_sp − v) dt,  |I| ≤ integral_limit          the measured acceleration
    T    = m (a_sp − g e3),  its horizontal part limited so that −T is within max_tilt of up
    f    = −T · R e3                                           thrust with tilt compensation
    R_d  = [b2 × b3, b2, b3],  b3 = −T/|T|, heading ψ_d        (as the geometric law builds it)
    ω_sp = −Kp_att e_R + Rᵀ R_d Ω_d                             attitude P (Ω_d: attitude mode)
    α    = Kp_rate (ω_sp − ω) + I_ω − Kd_rate α_meas           body-rate PID
    I_ω += Ki_rate (ω_sp − ω) dt,  |I_ω| ≤ rate integral_limit
    M    = J α

``e_R`` is the geometric law's attitude error (Lee's below 90°, the unit axis beyond:
:func:`quadpilot.core.geometric.attitude_error`).  The measured accelerations are the
differences of successive velocities and rates over the step, through a first-order low-pass
at ``derivative_cutoff``; no derivative ever acts on an error, so a set-point jump gives no kick.

Anti-windup: neither integral grows while the vehicle rests on the ground, while the output of
the step before could not be given (the mixer saturated or the thrust was cut to the rotor
range: ``MEMORY_SATURATED``), or, for the velocity integral, while the tilt or thrust limit acts
on this step's command; each is also clamped to its ``integral_limit``.  In a steady wind the
velocity integral comes to hold the drag, so the position error goes to zero.
"""

import math

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.dynamics import attitude_matrix
from quadpilot.core.geometric import (
    attitude_error,
    attitude_setpoint,
    desired_rate_in_body,
    desired_rotation,
    limit_tilt,
    rotation_euler_angles,
)


@jit
def low_pass_share(cutoff: float, dt: float) -> float:
    """The share of a new sample a first-order low-pass at ``cutoff`` (Hz) takes at each step of
    ``dt``: ``dt/(T + dt)`` with ``T = 1/(2π cutoff)``; 1 (no filter) for a zero cutoff."""
    if cutoff <= 0.0:
        return 1.0
    return dt / (1.0 / (2.0 * math.pi * cutoff) + dt)


@jit
def on_ground(state: np.ndarray, params: np.ndarray) -> bool:
    """Whether the ground holds the vehicle: it rests exactly at altitude 0
    (:func:`quadpilot.core.loop.ground_contact` puts a resting vehicle there)."""
    return bool(params[P.GROUND] != 0.0 and state[S.Z] >= 0.0)


@jit
def _measured_derivative(memory: np.ndarray, last: int, filtered: int, index: int, value: float,
                         dt: float, share: float, started: bool) -> float:
    """The filtered derivative of a measurement kept at ``memory[last + index]``, updated with
    its new ``value``; zero at the first step."""
    if started:
        raw = (value - memory[last + index]) / dt
        memory[filtered + index] += share * (raw - memory[filtered + index])
    else:
        memory[filtered + index] = 0.0
    memory[last + index] = value
    return float(memory[filtered + index])


@jit
def _integrate(memory: np.ndarray, entry: int, gain: float, error: float, dt: float,
               limit: float, frozen: bool) -> float:
    """The integral term at ``memory[entry]``, advanced by ``gain·error·dt`` unless ``frozen``,
    and clamped to ±``limit``."""
    if not frozen:
        memory[entry] = min(max(memory[entry] + gain * error * dt, -limit), limit)
    return float(memory[entry])


@jit
def pid_law(
    state: np.ndarray, setpoint: np.ndarray, attitude_mode: bool, params: np.ndarray,
    gains: np.ndarray, thrust_coefficient: float, memory: np.ndarray, references: np.ndarray,
) -> tuple[float, float, float, float, bool]:
    """The law for one step: ``(u1, u2, u3, u4, thrust_limited)``, with the references for the
    log (x, y, z of the set-point or NaN in attitude mode, then the Euler angles of R_d), its
    integrals and measured derivatives advanced in ``memory``.  ``thrust_limited`` as for
    :func:`quadpilot.core.geometric.geometric_law`."""
    dt = gains[G.TIME_STEP]
    share = low_pass_share(gains[G.PID_DERIVATIVE_CUTOFF], dt)
    started = memory[G.MEMORY_STARTED] != 0.0
    frozen = on_ground(state, params) or memory[G.MEMORY_SATURATED] != 0.0
    rotation = attitude_matrix(state)
    u = state[S.U]
    v = state[S.V]
    w = state[S.W]
    velocity = (rotation[0] * u + rotation[1] * v + rotation[2] * w,
                rotation[3] * u + rotation[4] * v + rotation[5] * w,
                rotation[6] * u + rotation[7] * v + rotation[8] * w)
    measured = (
        _measured_derivative(memory, G.MEMORY_VELOCITY, G.MEMORY_ACCELERATION, 0, velocity[0],
                             dt, share, started),
        _measured_derivative(memory, G.MEMORY_VELOCITY, G.MEMORY_ACCELERATION, 1, velocity[1],
                             dt, share, started),
        _measured_derivative(memory, G.MEMORY_VELOCITY, G.MEMORY_ACCELERATION, 2, velocity[2],
                             dt, share, started))
    angular = (
        _measured_derivative(memory, G.MEMORY_RATE, G.MEMORY_ANGULAR_ACCELERATION, 0,
                             state[S.P], dt, share, started),
        _measured_derivative(memory, G.MEMORY_RATE, G.MEMORY_ANGULAR_ACCELERATION, 1,
                             state[S.Q], dt, share, started),
        _measured_derivative(memory, G.MEMORY_RATE, G.MEMORY_ANGULAR_ACCELERATION, 2,
                             state[S.R], dt, share, started))
    memory[G.MEMORY_STARTED] = 1.0
    rate_x = 0.0  # the desired attitude's own rate, fed forward in attitude mode
    rate_y = 0.0
    rate_z = 0.0
    limited = False
    if attitude_mode:
        desired, thrust, rate_x, rate_y, rate_z = attitude_setpoint(setpoint, references)
    else:
        references[0] = setpoint[0]
        references[1] = setpoint[1]
        references[2] = setpoint[2]
        mass = params[P.MASS]
        limit = gains[G.PID_VELOCITY_INTEGRAL_LIMIT]
        # position P: the velocity wanted, with the set-point's own fed forward
        wanted_north = setpoint[4] + gains[G.PID_POSITION_KP] * (setpoint[0] - state[S.X])
        wanted_east = setpoint[5] + gains[G.PID_POSITION_KP] * (setpoint[1] - state[S.Y])
        wanted_down = setpoint[6] + gains[G.PID_POSITION_KP_VERTICAL] * (setpoint[2] - state[S.Z])
        error_north = wanted_north - velocity[0]
        error_east = wanted_east - velocity[1]
        error_down = wanted_down - velocity[2]
        # velocity PID with the integrals as they stand, to see whether a limit acts
        kp = gains[G.PID_VELOCITY_KP]
        kd = gains[G.PID_VELOCITY_KD]
        kp_vertical = gains[G.PID_VELOCITY_KP_VERTICAL]
        kd_vertical = gains[G.PID_VELOCITY_KD_VERTICAL]
        integral = G.MEMORY_VELOCITY_INTEGRAL
        force_north = mass * (setpoint[7] + kp * error_north + memory[integral] - kd * measured[0])
        force_east = mass * (setpoint[8] + kp * error_east + memory[integral + 1]
                             - kd * measured[1])
        force_down = mass * (setpoint[9] + kp_vertical * error_down + memory[integral + 2]
                             - kd_vertical * measured[2] - params[P.GRAVITY])
        force_north, force_east, tilted = limit_tilt(force_north, force_east, force_down,
                                                     gains[G.MAX_TILT])
        thrust = -(force_north * rotation[2] + force_east * rotation[5]
                   + force_down * rotation[8])
        if gains[G.IDEAL] == 0.0:
            limited = (thrust < 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MIN] ** 2
                       or thrust > 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MAX] ** 2)
        thrust = max(thrust, 0.0)
        stop = frozen or tilted or limited
        ki = gains[G.PID_VELOCITY_KI]
        ki_vertical = gains[G.PID_VELOCITY_KI_VERTICAL]
        _integrate(memory, integral, ki, error_north, dt, limit, stop)
        _integrate(memory, integral + 1, ki, error_east, dt, limit, stop)
        _integrate(memory, integral + 2, ki_vertical, error_down, dt, limit, stop)
        desired = desired_rotation(force_north, force_east, force_down, setpoint[3])
    roll_ref, pitch_ref, yaw_ref = rotation_euler_angles(desired)
    references[3] = roll_ref
    references[4] = pitch_ref
    references[5] = yaw_ref
    # attitude P → rate set-point (body), with R_d's own rate fed forward through Rᵀ R_d
    error_x, error_y, error_z = attitude_error(rotation, desired)
    fed_p, fed_q, fed_r = desired_rate_in_body(rotation, desired, rate_x, rate_y, rate_z)
    kp_attitude = gains[G.PID_ATTITUDE_KP]
    wanted_p = -kp_attitude * error_x + fed_p
    wanted_q = -kp_attitude * error_y + fed_q
    wanted_r = -gains[G.PID_ATTITUDE_KP_YAW] * error_z + fed_r
    # body-rate PID → angular acceleration → torque
    rate_limit = gains[G.PID_RATE_INTEGRAL_LIMIT]
    error_p = wanted_p - state[S.P]
    error_q = wanted_q - state[S.Q]
    error_r = wanted_r - state[S.R]
    integral = G.MEMORY_RATE_INTEGRAL
    ki = gains[G.PID_RATE_KI]
    accel_p = (gains[G.PID_RATE_KP] * error_p
               + _integrate(memory, integral, ki, error_p, dt, rate_limit, frozen)
               - gains[G.PID_RATE_KD] * angular[0])
    accel_q = (gains[G.PID_RATE_KP] * error_q
               + _integrate(memory, integral + 1, ki, error_q, dt, rate_limit, frozen)
               - gains[G.PID_RATE_KD] * angular[1])
    accel_r = (gains[G.PID_RATE_KP_YAW] * error_r
               + _integrate(memory, integral + 2, gains[G.PID_RATE_KI_YAW], error_r, dt,
                            rate_limit, frozen)
               - gains[G.PID_RATE_KD_YAW] * angular[2])
    return (thrust, params[P.IXX] * accel_p, params[P.IYY] * accel_q, params[P.IZZ] * accel_r,
            limited)
