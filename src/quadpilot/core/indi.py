"""Incremental nonlinear dynamic inversion (INDI) on the geometric law, compiled: the ``robust``
controller.

E. J. J. Smeur, Q. P. Chu, G. C. H. E. de Croon, "Adaptive incremental nonlinear dynamic
inversion for attitude control of micro air vehicles", Journal of Guidance, Control, and
Dynamics 39(3), 2016 (the attitude loop); E. Tal, S. Karaman, "Accurate tracking of aggressive
quadrotor trajectories using incremental nonlinear dynamic inversion and differential flatness",
IEEE Transactions on Control Systems Technology 29(3), 2021 (the thrust loop on top of it).

INDI asks the rotors for the thrust and torque they give now, read from the rotor speeds, plus
the increment that turns the measured acceleration into the one wanted::

    T_cmd = T_f + m (a_ref − a_f)           τ_cmd = τ_f + J (α_ref − α_f)

with ``a_f`` and ``α_f`` the measured linear and angular accelerations and ``T_f``, ``τ_f`` the
rotors' thrust vector and torque (the torque less the gyroscopic term Ω × JΩ), all through the
same first-order low-pass (at ``filter_cutoff``) so that they are in step.  Whatever else
acts — drag, wind, gusts, a disturbance nobody modelled — is in the measured acceleration and so
is cancelled without being modelled.  Written out, the same law is the nominal inversion less
a measured disturbance::

    d_f = a_f − g e3 − T_f/m                (m/s², NED: what is not gravity or thrust)
    D_f = J α_f − (τ − Ω × JΩ)_f            (N·m, body: what is not the rotors' torque)

and that is how it is flown here: the geometric law of :mod:`quadpilot.core.geometric` gives
``a_ref`` (``−kx e_x − kv e_v + a_d``), R_d and its rate, and ``α_ref`` (``−kr e_R − komega
e_Ω`` with its feed-forward), and is handed ``d_f`` and ``D_f`` to take off
(:func:`quadpilot.core.geometric.geometric_law`).  With ``d_f = D_f = 0`` it is Lee's law.

Why it is robust: for a disturbance d that is constant, the filtered estimate converges to it at
the filter's rate, ``d − d_f = d e^{−t/T}`` with ``T = 1/(2π filter_cutoff)``, so the residual
disturbance the geometric loop feels decays to zero and the tracking error with it: no steady
offset in a steady wind, without an integrator to wind up.  The estimate does not need the
disturbance's shape, size or cause; what it needs is that the rotor speeds and the accelerations
are measured (here: from the state, the accelerations as differences of successive velocities
and rates over the step).  Its limit: a disturbance faster than the filter is met late.

At the first step, and at every step while the vehicle rests on the ground (the ground's
reaction is not a disturbance to fly against), the filters are set where the estimates are zero:
the velocity and rates as they are, the thrust balancing gravity, so that after a take-off the
estimate starts from zero, not from the push of the ground.  (The thrust is read with the
attitude and rotor speeds at the end of the step, the acceleration as the step's average: at
dt = 1 ms a mismatch of about 0.02 m/s² in a hard turn.)
"""

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.dynamics import attitude_matrix
from quadpilot.core.geometric import geometric_law
from quadpilot.core.mixer import inputs_from_squared_speeds
from quadpilot.core.pid import low_pass_share, on_ground


@jit
def _filtered(memory: np.ndarray, entry: int, value: float, share: float) -> float:
    """The low-passed measurement at ``memory[entry]`` updated with its new ``value``; returns
    the change of the filtered value over this step."""
    change = share * (value - memory[entry])
    memory[entry] += change
    return float(change)


@jit
def indi_law(
    state: np.ndarray, setpoint: np.ndarray, attitude_mode: bool, params: np.ndarray,
    gains: np.ndarray, thrust_coefficient: float, arm: float, drag: float, memory: np.ndarray,
    references: np.ndarray,
) -> tuple[float, float, float, float, bool]:
    """The law for one step: ``(u1, u2, u3, u4, thrust_limited)`` as
    :func:`quadpilot.core.geometric.geometric_law` gives them for the disturbances measured now,
    with the filters advanced in ``memory``.  ``thrust_coefficient`` and ``drag`` are b and d at
    the current air density, ``arm`` the arm length."""
    dt = gains[G.TIME_STEP]
    share = low_pass_share(gains[G.INDI_FILTER_CUTOFF], dt)
    started = memory[G.MEMORY_STARTED] != 0.0
    rotation = attitude_matrix(state)
    # what the rotors give now: their speeds (an ideal vehicle: the inputs asked for last step)
    if gains[G.IDEAL] != 0.0:
        thrust = memory[G.MEMORY_INPUTS]
        torque_x = memory[G.MEMORY_INPUTS + 1]
        torque_y = memory[G.MEMORY_INPUTS + 2]
        torque_z = memory[G.MEMORY_INPUTS + 3]
    else:
        s1 = state[S.ROTOR] ** 2
        s2 = state[S.ROTOR + 1] ** 2
        s3 = state[S.ROTOR + 2] ** 2
        s4 = state[S.ROTOR + 3] ** 2
        thrust, torque_x, torque_y, torque_z = inputs_from_squared_speeds(
            s1, s2, s3, s4, thrust_coefficient, arm, drag)
    share_of_mass = thrust / params[P.MASS]  # T/m along −b3, b3 = R e3
    u = state[S.U]
    v = state[S.V]
    w = state[S.W]
    rates = (state[S.P], state[S.Q], state[S.R])
    inertia = (params[P.IXX], params[P.IYY], params[P.IZZ])
    p, q, r = rates
    ixx, iyy, izz = inertia
    # the rotors' torque less the gyroscopic Ω × JΩ, filtered as one, so that J α_f − LP(τ − Ω ×
    # JΩ) is the filtered disturbance torque
    net_torque = (torque_x - (izz - iyy) * q * r, torque_y - (ixx - izz) * r * p,
                  torque_z - (iyy - ixx) * p * q)
    force = G.MEMORY_FORCE_DISTURBANCE
    torque = G.MEMORY_TORQUE_DISTURBANCE
    seed = not started or on_ground(state, params)
    for axis in range(3):
        velocity = (rotation[3 * axis] * u + rotation[3 * axis + 1] * v
                    + rotation[3 * axis + 2] * w)
        gravity = params[P.GRAVITY] if axis == 2 else 0.0
        if seed:
            # start (or restart) every filter where the estimate is zero: the velocity and rate
            # as they are (no acceleration measured yet), the thrust balancing gravity
            memory[G.MEMORY_FILTERED_VELOCITY + axis] = velocity
            memory[G.MEMORY_FILTERED_RATE + axis] = rates[axis]
            memory[G.MEMORY_FILTERED_THRUST + axis] = -gravity
            memory[G.MEMORY_FILTERED_TORQUE + axis] = 0.0
            memory[force + axis] = 0.0
            memory[torque + axis] = 0.0
            continue
        acceleration = _filtered(memory, G.MEMORY_FILTERED_VELOCITY + axis, velocity,
                                 share) / dt
        _filtered(memory, G.MEMORY_FILTERED_THRUST + axis,
                  -share_of_mass * rotation[3 * axis + 2], share)
        memory[force + axis] = (acceleration - gravity
                                - memory[G.MEMORY_FILTERED_THRUST + axis])
        angular = _filtered(memory, G.MEMORY_FILTERED_RATE + axis, rates[axis], share) / dt
        _filtered(memory, G.MEMORY_FILTERED_TORQUE + axis, net_torque[axis], share)
        memory[torque + axis] = (inertia[axis] * angular
                                 - memory[G.MEMORY_FILTERED_TORQUE + axis])
    memory[G.MEMORY_STARTED] = 1.0
    return geometric_law(
        state, setpoint, attitude_mode, params, gains, thrust_coefficient, references,
        (memory[force], memory[force + 1], memory[force + 2]),
        (memory[torque], memory[torque + 1], memory[torque + 2]))
