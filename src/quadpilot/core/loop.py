"""Fixed-step RK4 and the compiled stepping loops.

The whole loop runs in compiled code: Python is entered once per flight or once per block of
guidance steps, never once per step.  Every loop (open, closed, batched) flies the same
per-vehicle :func:`step`: the air at the vehicle, RK4 of the dynamics with the rotor command and
the air held over the step, then the ground.  Where the next parts plug in (ARCHITECTURE §8):
sensors and an estimator sit between the true state and :func:`control` in
:func:`fly_closed_loop` (:mod:`quadpilot.core.estimation`: the controller then reads the
estimate, and their memory ``sensing`` travels beside ``memory`` and ``air``), and further
controllers are further compiled functions chosen there by
a code in the gain vector.
"""

import math
from collections.abc import Callable

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit, jit_inline
from quadpilot.core.control import LEG_MODE, POSITION_MODE, SETPOINT_SIZE, control
from quadpilot.core.dynamics import (
    derivatives,
    finish_attitude,
    quaternion_from_euler,
    state_ned_velocity,
)
from quadpilot.core.estimation import log_row, sense_and_estimate
from quadpilot.core.trajectory import LEG_TIME, leg_setpoint
from quadpilot.core.wind import air_velocity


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
    air_north: float,
    air_east: float,
    air_down: float,
    out: np.ndarray,
    work: np.ndarray,
) -> None:
    """One classical RK4 step of :func:`derivatives` from ``state`` into ``out``.

    ``command`` is held over the step: rotor speeds, or with ``direct`` the inputs u1..u4; so is
    the air's NED velocity ``(air_north, air_east, air_down)``.
    ``work`` is a preallocated (5, 20) scratch array.  With no motor lag the rotor entries of
    ``state`` are ignored by the dynamics and ``out`` records the applied rotor command.  The
    attitude's two forms agree again at the end (:func:`finish_attitude`: the quaternion
    renormalised, the Euler angles read from it, or the other way round with the Euler kernel).
    """
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    stage = work[4]
    n = state.shape[0]
    derivatives(state, command, direct, params, air_north, air_east, air_down, k1)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k1[j]
    derivatives(stage, command, direct, params, air_north, air_east, air_down,
                k2)
    for j in range(n):
        stage[j] = state[j] + 0.5 * dt * k2[j]
    derivatives(stage, command, direct, params, air_north, air_east, air_down,
                k3)
    for j in range(n):
        stage[j] = state[j] + dt * k3[j]
    derivatives(stage, command, direct, params, air_north, air_east, air_down,
                k4)
    sixth = dt / 6.0
    for j in range(n):
        out[j] = state[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    if not direct and params[P.MOTOR_TIME_CONSTANT] <= 0.0:
        for i in range(4):
            out[S.ROTOR + i] = command[i]
    finish_attitude(state, out, params)


@jit
def check_state(state: np.ndarray, params: np.ndarray) -> int:
    """``STATUS_OK``, or why the state cannot be integrated further: a non-finite entry, or with
    the paper's Euler-rate kernel a pitch at the edge of its singularity."""
    for j in range(state.shape[0]):
        if not math.isfinite(state[j]):
            return S.STATUS_NON_FINITE
    if params[P.ATTITUDE] == P.ATTITUDE_EULER and abs(state[S.PITCH]) >= S.PITCH_LIMIT:
        return S.STATUS_PITCH_SINGULAR
    return S.STATUS_OK


@jit
def tilt_cosine(state: np.ndarray) -> float:
    """cos of the angle between the body's z axis and the vertical, cos φ·cos θ: the rotation's
    entry r22, from the quaternion."""
    qx = float(state[S.QX])
    qy = float(state[S.QY])
    return 1.0 - 2.0 * (qx * qx + qy * qy)


# Running aggregates of a closed-loop flight over every step, whatever is logged: a flat array
# carried from block to block (see :func:`note_sample`).
AGG_SAMPLES = 0  # states seen (each step's, and the final one)
AGG_SATURATED = 1  # of which the controller's output at that state saturated
AGG_MIN_TILT_COS = 2  # the smallest cos(roll)·cos(pitch): the largest tilt
AGG_MAX_SPEED2 = 3  # the largest squared speed, m²/s²
AGG_MAX_Z = 4  # the largest NED z: the lowest altitude, m below the origin
AGG_WIND_SAMPLES = 5  # steps flown in moving air
AGG_WIND_SPEED_SUM = 6  # the sum over them of the air's speed at the vehicle, m/s
AGG_WIND_SPEED_MAX = 7  # the largest air speed met, m/s
AGG_TOUCHDOWNS = 8  # times the vehicle came down onto the ground from the air
AGG_TOUCHDOWN_SPEED = 9  # its speed at the last of them, m/s
AGG_TOUCHDOWN_STEP = 10  # when that was, in steps from the start (fractional)
AGG_ON_GROUND = 11  # 1 while the ground holds the vehicle, else 0
AGG_WIND_NORTH = 12  # the air's NED velocity over the last step, m/s
AGG_WIND_EAST = 13
AGG_WIND_DOWN = 14
AGG_ESTIMATE_SAMPLES = 15  # states seen through the estimator (0: the controller saw the truth)
AGG_ESTIMATE_POSITION2 = 16  # the sum over them of the estimate's squared position error, m²
AGG_ESTIMATE_HORIZONTAL2 = 17  # ... of its squared horizontal error, m²
AGG_ESTIMATE_ATTITUDE2 = 18  # ... of its squared attitude error, rad²
AGG_NEES_SUM = 19  # the sum of the EKF's NEES, at each covariance propagation
AGG_NEES_COUNT = 20
AGG_GPS_FIXES = 21  # GPS fixes taken
AGG_GPS_ERROR2 = 22  # the sum of their squared horizontal errors, m²
AGG_SIZE = 23


def new_aggregates() -> np.ndarray:
    """Aggregates of a flight that has seen no state yet."""
    aggregates = np.zeros(AGG_SIZE)
    aggregates[AGG_MIN_TILT_COS] = math.inf
    aggregates[AGG_MAX_SPEED2] = -math.inf
    aggregates[AGG_MAX_Z] = -math.inf
    aggregates[AGG_TOUCHDOWN_SPEED] = math.nan
    aggregates[AGG_TOUCHDOWN_STEP] = math.nan
    return aggregates


@jit
def note_sample(state: np.ndarray, saturated: bool, aggregates: np.ndarray) -> None:
    """Count ``state`` (and whether the controller saturated there) into ``aggregates``."""
    aggregates[AGG_SAMPLES] += 1.0
    if saturated:
        aggregates[AGG_SATURATED] += 1.0
    tilt_cos = tilt_cosine(state)
    if tilt_cos < aggregates[AGG_MIN_TILT_COS]:
        aggregates[AGG_MIN_TILT_COS] = tilt_cos
    speed2 = state[S.U] * state[S.U] + state[S.V] * state[S.V] + state[S.W] * state[S.W]
    if speed2 > aggregates[AGG_MAX_SPEED2]:
        aggregates[AGG_MAX_SPEED2] = speed2
    if state[S.Z] > aggregates[AGG_MAX_Z]:
        aggregates[AGG_MAX_Z] = state[S.Z]


@jit
def note_estimate(errors: tuple[float, float, float, float, float], params: np.ndarray,
                  aggregates: np.ndarray) -> None:
    """Count one step's estimation errors (from
    :func:`quadpilot.core.estimation.sense_and_estimate`) into ``aggregates``."""
    position2, horizontal2, attitude2, nees, gps_error2 = errors
    if params[P.ESTIMATOR] != P.ESTIMATOR_IDEAL:
        aggregates[AGG_ESTIMATE_SAMPLES] += 1.0
        aggregates[AGG_ESTIMATE_POSITION2] += position2
        aggregates[AGG_ESTIMATE_HORIZONTAL2] += horizontal2
        aggregates[AGG_ESTIMATE_ATTITUDE2] += attitude2
    if nees >= 0.0:
        aggregates[AGG_NEES_SUM] += nees
        aggregates[AGG_NEES_COUNT] += 1.0
    if gps_error2 >= 0.0:
        aggregates[AGG_GPS_FIXES] += 1.0
        aggregates[AGG_GPS_ERROR2] += gps_error2


@jit
def control_seen(state: np.ndarray, setpoint: np.ndarray, mode: int, params: np.ndarray,
                 gains: np.ndarray, memory: np.ndarray, sensing: np.ndarray, dt: float,
                 reference: np.ndarray, inputs: np.ndarray, rotors: np.ndarray,
                 estimate_row: np.ndarray, sample_row: np.ndarray,
                 aggregates: np.ndarray) -> bool:
    """What the controller does at the final ``state`` of a flight that senses, which ends the
    log: the sensors are sampled and the estimate brought up to it (in ``sensing``, a copy the
    caller may throw away), counted into ``aggregates`` and logged into ``estimate_row`` and
    ``sample_row``, and the controller flies on it; ``memory`` is the controller's (a copy too).
    A flight that senses nothing calls :func:`control` itself."""
    estimated = np.empty(state.shape[0])
    note_estimate(sense_and_estimate(state, params, sensing, dt, estimated), params, aggregates)
    if estimate_row.shape[0] > 0:
        log_row(estimated, params, sensing, estimate_row, sample_row)
    return control(estimated, setpoint, mode, params, gains, memory, reference, inputs, rotors)


@jit
def ground_contact(current: np.ndarray, following: np.ndarray, params: np.ndarray,
                   aggregates: np.ndarray) -> int:
    """Hold the vehicle on the flat ground at altitude 0 (NED z = 0) after a step from
    ``current`` to ``following``; returns ``STATUS_CRASHED`` for a touchdown faster than
    ``params[CRASH_SPEED]`` or more tilted than ``params[CRASH_TILT_COS]`` allows.

    The ground is a constraint, not a spring, so that a fixed-step integrator keeps a resting
    vehicle exactly at rest: a step that ends at or below the ground puts the vehicle back on it,
    level on its landing gear, with no velocity and no rate (the normal force takes the descent,
    static friction the sliding, the gear the tilt); a vehicle that was resting keeps its place
    and heading exactly, whatever the controller asks.  A vehicle whose thrust lifts it leaves the
    ground by itself.  A touchdown (the step started in the air) is counted with its speed,
    interpolated to the moment of contact; a crash leaves ``following`` at that moment.
    """
    if params[P.GROUND] == 0.0 or following[S.Z] < 0.0:
        aggregates[AGG_ON_GROUND] = 0.0
        return S.STATUS_OK
    if current[S.Z] < 0.0:  # it came down from the air during this step
        fraction = -current[S.Z] / (following[S.Z] - current[S.Z])
        before_n, before_e, before_d = state_ned_velocity(current)
        after_n, after_e, after_d = state_ned_velocity(following)
        north = before_n + fraction * (after_n - before_n)
        east = before_e + fraction * (after_e - before_e)
        down = before_d + fraction * (after_d - before_d)
        speed = math.sqrt(north * north + east * east + down * down)
        aggregates[AGG_TOUCHDOWNS] += 1.0
        aggregates[AGG_TOUCHDOWN_SPEED] = speed
        aggregates[AGG_TOUCHDOWN_STEP] = aggregates[AGG_SAMPLES] - 1.0 + fraction
        for j in range(S.ROLL):  # position, velocity, rates
            following[j] = current[j] + fraction * (following[j] - current[j])
        interpolate_attitude(current, following, fraction, params)
        following[S.Z] = 0.0
        if speed > params[P.CRASH_SPEED] or tilt_cosine(following) < params[P.CRASH_TILT_COS]:
            aggregates[AGG_ON_GROUND] = 1.0
            return S.STATUS_CRASHED
    else:  # it was resting and stays: static friction holds its place and its heading
        following[S.X] = current[S.X]
        following[S.Y] = current[S.Y]
        following[S.YAW] = current[S.YAW]
    following[S.Z] = 0.0
    for j in range(S.U, S.YAW):  # u, v, w, p, q, r, roll, pitch: at rest, level
        following[j] = 0.0
    following[S.QW], following[S.QX], following[S.QY], following[S.QZ] = quaternion_from_euler(
        0.0, 0.0, following[S.YAW])
    aggregates[AGG_ON_GROUND] = 1.0
    return S.STATUS_OK


@jit
def interpolate_attitude(current: np.ndarray, following: np.ndarray, fraction: float,
                         params: np.ndarray) -> None:
    """The attitude a ``fraction`` of the way from ``current`` to ``following`` into
    ``following``: the form the kernel integrates (the Euler angles, or the quaternion, one step
    apart and so in the same hemisphere, no sign to flip) interpolated, and the two forms made to
    agree again as at the end of a step (:func:`finish_attitude`)."""
    if params[P.ATTITUDE] == P.ATTITUDE_EULER:
        first, end = S.ROLL, S.YAW + 1
    else:
        first, end = S.QW, S.QZ + 1
    for j in range(first, end):
        following[j] = current[j] + fraction * (following[j] - current[j])
    finish_attitude(current, following, params)


@jit_inline
def step(
    current: np.ndarray, command: np.ndarray, direct: bool, dt: float, params: np.ndarray,
    air: np.ndarray, following: np.ndarray, work: np.ndarray, aggregates: np.ndarray,
) -> tuple[int, float, float, float]:
    """The one per-vehicle step every loop flies: the world, then the vehicle.

    The air's NED velocity at the vehicle is drawn for this step (:mod:`quadpilot.core.wind`,
    advancing its turbulence memory ``air``) and held over the step; RK4 integrates the dynamics
    from ``current`` into ``following`` with ``command`` held; the ground then holds the vehicle
    (:func:`ground_contact`).  Returns the new state's status and the air's velocity met.
    """
    if params[P.WIND] != 0.0:
        v_north, v_east, v_down = state_ned_velocity(current)
        north, east, down = air_velocity(params, air, -current[S.Z], v_north, v_east, v_down,
                                         dt)
        speed = math.sqrt(north * north + east * east + down * down)
        aggregates[AGG_WIND_SAMPLES] += 1.0
        aggregates[AGG_WIND_SPEED_SUM] += speed
        if speed > aggregates[AGG_WIND_SPEED_MAX]:
            aggregates[AGG_WIND_SPEED_MAX] = speed
        aggregates[AGG_WIND_NORTH] = north
        aggregates[AGG_WIND_EAST] = east
        aggregates[AGG_WIND_DOWN] = down
    else:  # still air (the aggregates' last wind stays 0)
        north = 0.0
        east = 0.0
        down = 0.0
    rk4_step(current, command, direct, dt, params, north, east, down, following, work)
    status = check_state(following, params)
    if status == S.STATUS_OK and params[P.GROUND] != 0.0:
        status = ground_contact(current, following, params, aggregates)
    return status, north, east, down


@jit
def fly_open_loop(
    state0: np.ndarray,
    rotor_commands: np.ndarray,
    dt: float,
    params: np.ndarray,
    air: np.ndarray,
    states: np.ndarray,
    aggregates: np.ndarray,
) -> tuple[int, int]:
    """Integrate ``rotor_commands.shape[0]`` steps… or fewer, from ``state0`` (20 entries).

    ``rotor_commands`` is (n_steps, 4), or (1, 4) for a constant command; row i acts over step i.
    ``states`` is (n_steps + 1, 20) and receives the state at every step; ``air`` is the
    turbulence memory (:data:`quadpilot.core.wind.AIR_SIZE`) and ``aggregates`` counts every
    state, the wind and the ground contacts (:func:`note_sample`, :func:`step`).  Returns
    ``(steps_done, status)``: on a status other than ``STATUS_OK`` the offending state (for a
    crash: the contact) sits in ``states[steps_done]`` and the flight is good up to
    ``states[steps_done - 1]``.
    """
    n_steps = states.shape[0] - 1
    constant = rotor_commands.shape[0] == 1
    work = np.empty((5, state0.shape[0]))
    command = np.empty(4)
    for j in range(state0.shape[0]):
        states[0, j] = state0[j]
    for i in range(n_steps):
        clip_rotor_command(rotor_commands[0] if constant else rotor_commands[i], params, command)
        note_sample(states[i], False, aggregates)
        status = step(states[i], command, False, dt, params, air, states[i + 1], work,
                      aggregates)[0]
        if status != S.STATUS_OK:
            if status == S.STATUS_CRASHED:  # the contact is the flight's last state
                note_sample(states[i + 1], False, aggregates)
            return i + 1, status
    note_sample(states[n_steps], False, aggregates)
    return n_steps, S.STATUS_OK


def _closed_loop(sensing: bool) -> Callable[..., tuple[int, int, int]]:
    """The closed loop, compiled with the sensors and the estimator (``sensing``) or without
    them: ``sensing`` is a constant of the compiled function, so the loop of a flight that senses
    nothing holds none of their code (numba prunes the branch), and its compile and cache do not
    pay for them.  Both are cached; :data:`fly_closed_loop` and :data:`fly_closed_loop_sensing`
    are the two."""

    @jit
    def fly_closed_loop(
        state0: np.ndarray,
        setpoints: np.ndarray,
        mode: int,
        dt: float,
        params: np.ndarray,
        gains: np.ndarray,
        memory: np.ndarray,
        air: np.ndarray,
        memory_sensing: np.ndarray,
        n_steps: int,
        every: int,
        phase: int,
        states: np.ndarray,
        references: np.ndarray,
        inputs: np.ndarray,
        rotor_commands: np.ndarray,
        saturated: np.ndarray,
        winds: np.ndarray,
        estimates: np.ndarray,
        samples: np.ndarray,
        track: np.ndarray,
        aggregates: np.ndarray,
        final: np.ndarray,
    ) -> tuple[int, int, int]:
        """Fly ``n_steps`` steps of the controller from ``state0`` (20 entries).

        ``setpoints`` is (n_steps, SETPOINT_SIZE), or one row for the whole block, laid out as
        ``mode`` says (see :mod:`quadpilot.core.control`); row i acts over step i.  In ``LEG_MODE``
        the one row describes a leg (:mod:`quadpilot.core.trajectory`) whose moving set-point is
        evaluated at every step.  The controller runs at the start of every step (the position loop
        every ``gains[OUTER_EVERY]`` steps, its output held between); ``memory`` carries its held
        output and phase between calls, ``air`` the turbulence's (:func:`step`).

        The log is written while flying, one row every ``every`` steps: step i of the block is
        logged when ``(phase + i) % every == 0`` (``phase`` is the flight's step count at
        ``state0``, modulo ``every``), into the next row of ``states`` (rows, 20), ``references``
        (rows, 6), ``inputs`` (rows, 4), ``rotor_commands`` (rows, 4), ``saturated`` (rows,) and
        ``winds`` (rows, 3): the state, what the controller did over that step and the air's NED
        velocity met.  The state after the last step goes to ``final`` and is left for the caller
        (the next block's first step, or :func:`control` at the end of the flight).  Every step,
        logged or not, is counted into ``aggregates`` (:func:`note_sample`, :func:`step`), and,
        unless ``track`` has no rows, its position ``[x, y, altitude]`` written to ``track[i]``
        (``n_steps + 1`` rows, the last one the final state's).

        In :data:`fly_closed_loop_sensing` the sensors are sampled at the start of every step and
        the controller flies on the estimate (:func:`quadpilot.core.estimation.sense_and_estimate`,
        its memory ``memory_sensing``); a logged row then also gets the estimate and the latest
        samples in ``estimates`` (rows, 16) and ``samples`` (rows, 14), unless they have no
        columns.  :data:`fly_closed_loop` ignores those three arrays.

        Returns ``(steps_done, status, rows_logged)``.  On a status other than ``STATUS_OK`` the
        offending state (for a crash: the state at the contact) is in ``final``, the flight is good
        up to step ``steps_done - 1``, and that last good step is logged even when ``every`` would
        skip it, so that the log ends where the flight did (the rows then hold at most
        ``ceil(n_steps / every) + 1``).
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
        logging_estimate = estimates.shape[1] > 0
        estimated = np.empty(size)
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
            if sensing:
                note_estimate(sense_and_estimate(current, params, memory_sensing, dt, estimated),
                              params, counts)
                seen = estimated
            else:
                seen = current
            if mode == LEG_MODE:
                leg_setpoint(setpoints[0], setpoints[0, LEG_TIME] + i * dt, moving)
                flag = control(seen, moving, POSITION_MODE, params, gains, memory, reference,
                               command_inputs, command_rotors)
            else:
                flag = control(seen, setpoints[0] if constant else setpoints[i], mode, params,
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
                if sensing and logging_estimate:
                    log_row(estimated, params, memory_sensing, estimates[row], samples[row])
                row += 1
            phase += 1
            if phase == every:
                phase = 0
            command = command_inputs if direct else command_rotors
            status, north, east, down = step(current, command, direct, dt, params, air, following,
                                             work, counts)
            if logged:
                winds[row - 1, 0] = north
                winds[row - 1, 1] = east
                winds[row - 1, 2] = down
            if direct:
                for k in range(4):
                    following[S.ROTOR + k] = command_rotors[k]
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
                    winds[row, 0] = north
                    winds[row, 1] = east
                    winds[row, 2] = down
                    saturated[row] = flag
                    if sensing and logging_estimate:
                        log_row(estimated, params, memory_sensing, estimates[row],
                                samples[row])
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

    return fly_closed_loop


fly_closed_loop = _closed_loop(False)
fly_closed_loop_sensing = _closed_loop(True)
