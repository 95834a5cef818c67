"""The geometric tracking controller on SE(3) of Lee, Leok & McClamroch (2010), compiled.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
49th IEEE Conference on Decision and Control, 2010.  Its frames are ours: the inertial e3 points
down (gravity is +g·e3, NED), the body b3 points down (FRD) and the thrust f acts along −b3.  The
attitude is read from the state's quaternion (never from the Euler angles, singular at ±90° of
pitch), so the law is defined for every attitude.

Position (``POSITION_MODE``), NED, with the set-point's velocity and acceleration fed forward::

    e_x = x − x_d,   e_v = v − v_d
    A   = m (−kx e_x − kv e_v − g e3 + a_d)            (Lee's k_x = m·kx, k_v = m·kv)
    f   = −A · R e3, and 0 where that is negative      (the mixer clips to the rotor range)
    b3d = −A/|A|,  b1d = (cos ψd, sin ψd, 0),  b2d = b3d × b1d / |b3d × b1d|
    R_d = [b2d × b3d, b2d, b3d]

A deviation from Lee for missions: the horizontal part of A is limited to ``|A_h| ≤ −A_z ·
tan(max_tilt)`` so that the desired thrust direction stays within ``max_tilt`` of vertical (as
the cascade limits its desired roll and pitch), and with ``A_z ≥ 0`` (a downward acceleration of
g or more asked for) ``b3d`` is level and f is 0, rather than asking the vehicle to turn upside
down.  With ``max_tilt`` ≤ 80° ``b3d`` is never horizontal, so ``b1d`` is never parallel to it;
a guard keeps ``b2d`` defined anyway.

Attitude (both modes; in ``ATTITUDE_MODE`` ``R_d`` is the set-point's Z-Y-X Euler angles, any
values, and f the set-point's thrust)::

    e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨,   e_Ω = Ω − Rᵀ R_d Ω_d
    M   = −kr·J e_R − komega·J e_Ω + Ω × JΩ − J (Ω̂ Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d)

In position mode Ω_d is derived (:func:`desired_rate`): the rate of Lee's R_d for the heading
held, from ``Ȧ = m (−kx e_v − kv ė_v + j_d)`` with the set-point's jerk j_d and the model's
acceleration for the thrust asked for, ``ė_v = g e3 − (f/m) R e3 − a_d`` (drag and wind left
out).  It is zero while either limit on A acts (there A is not Lee's, and the cascade likewise
drops its rate feed-forward at the tilt limit) and while A points up with less than a quarter of
the weight (A's direction, so Ω_d, turns as 1/|A|); in attitude mode it is the set-point's own
rate (columns 4–6, in R_d's body axes; zero unless given, ``Simulation.run(..., rates=)``).
Ω̇_d = 0 always: it would need the snap of the set-point and the measured jerk.  Measured on
``paper-square`` with the preset, the derived Ω_d takes the RMS cross-track error from 2.8 mm
(Ω_d = 0) to 0.24 mm, the largest from 22 mm to 0.92 mm.

The gains are per unit inertia, ``K_R = kr·J``, ``K_Ω = komega·J`` with the diagonal
``J = diag(Ixx, Iyy, Izz)``: every vehicle then has the same attitude bandwidth (linearised,
each axis is ``s² + komega s + kr``) from one set of numbers.  For equal moments of inertia this
is exactly Lee's law with scalar gains; with unequal ones the gains are diagonal matrices, which
Lee's proof (written for scalar gains) does not cover as it stands: for them we claim only what
the tests show.

**Beyond an attitude error of 90°.**  Lee's |e_R| is sin θ for an error rotation ``R_dᵀR`` of
angle θ about the axis k, so it vanishes again at θ = π (upside down with R_d level, or turned
half round about yaw): an unstable equilibrium that no continuous law on SO(3) escapes, and at
rest exactly there Lee's law gives no torque at all; near it, it gives little, and the vehicle
lingers upside down while it falls.  This law keeps Lee's e_R up to θ = 90° and beyond it uses
``e_R = k``, |e_R| = 1, the value at 90° (so e_R is continuous there): the vehicle turns back
the short way with the whole proportional torque ``kr·J`` from any attitude.  (e_R is then the
gradient of an error function Ψ(θ) with Ψ' = sin θ up to 90° and 1 beyond: increasing in θ, so
its only critical point is R = R_d; it has a corner at θ = π, where e_R changes direction.  The
torque pushes away from θ = π on both sides, so the jump cannot make the law chatter there.)
Lee's tracking result on SE(3) assumes an initial attitude error below 90° (Ψ < 1), where this
law is his.  The axis k is the direction of the skew part of ``R_dᵀR`` while that is well above
rounding; at θ = π exactly (within 1e-9 of it) it is read from the symmetric part,
``R_dᵀR + I = 2 k kᵀ``, with the sign that makes its largest component positive: a deterministic
choice (from upside down, a roll of π, the vehicle turns with p < 0, its roll falling from π to
0).  Measured on ``luukkonen2011`` (with its drag) and the preset, from upside down at rest:
this law has the vehicle within 30° of upright after 0.57 s, at worst 2.5 m lower than it
started; held at sin 10° only within 10° of π, e_R takes 1.10 s and 8.4 m; Lee's law itself,
from 178°, 1.45 s and 14.0 m, and from 180° exactly it leaves only through rounding (here after
2.4 s, 36 m lower).  Thrust is ``−A·R e3``,
zero while the body's b3 points up, so during a recovery the rotors turn the vehicle first; the
mixer also keeps roll and pitch torque ahead of thrust (:mod:`quadpilot.core.mixer`).
"""

import math

import numpy as np

from quadpilot.core import gains as G
from quadpilot.core import params as P
from quadpilot.core import state as S
from quadpilot.core._jit import jit
from quadpilot.core.dynamics import attitude_matrix, euler_rotation, rotate, rotate_back

Rotation = tuple[float, float, float, float, float, float, float, float, float]
"""A rotation matrix, row-major, ``(r00, r01, r02, r10, r11, r12, r20, r21, r22)``."""
Vector = tuple[float, float, float]
"""Three components: NED, or body x, y, z."""
NO_DISTURBANCE: Vector = (0.0, 0.0, 0.0)

_AXIS_FROM_SKEW = 1e-9  # below this |skew part| (θ = π to rounding) the axis is read otherwise


@jit
def rotation_euler_angles(rotation: Rotation) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of ``rotation``: roll and yaw in (−π, π], pitch in
    [−π/2, π/2]."""
    pitch = math.atan2(-rotation[6], math.sqrt(rotation[7] * rotation[7]
                                               + rotation[8] * rotation[8]))
    return math.atan2(rotation[7], rotation[8]), pitch, math.atan2(rotation[3], rotation[0])


@jit
def attitude_error(rotation: Rotation, desired: Rotation) -> tuple[float, float, float]:
    """The attitude error (body frame) between ``rotation`` R and ``desired`` R_d.

    For an error rotation ``R_dᵀR`` of angle θ ≤ 90° about the unit axis k this is Lee's
    ``e_R = ½ (R_dᵀR − RᵀR_d)^∨ = sin θ·k``; beyond 90° it is ``k`` itself, |e_R| = 1 (see
    the module's docstring), and at θ = π exactly (to rounding) k is the axis of ``R_dᵀR``
    whose largest component is positive."""
    # E = R_dᵀ R, E[i][j] = Σ_k R_d[k][i] R[k][j]
    d = desired
    e00 = d[0] * rotation[0] + d[3] * rotation[3] + d[6] * rotation[6]
    e01 = d[0] * rotation[1] + d[3] * rotation[4] + d[6] * rotation[7]
    e02 = d[0] * rotation[2] + d[3] * rotation[5] + d[6] * rotation[8]
    e10 = d[1] * rotation[0] + d[4] * rotation[3] + d[7] * rotation[6]
    e11 = d[1] * rotation[1] + d[4] * rotation[4] + d[7] * rotation[7]
    e12 = d[1] * rotation[2] + d[4] * rotation[5] + d[7] * rotation[8]
    e20 = d[2] * rotation[0] + d[5] * rotation[3] + d[8] * rotation[6]
    e21 = d[2] * rotation[1] + d[5] * rotation[4] + d[8] * rotation[7]
    e22 = d[2] * rotation[2] + d[5] * rotation[5] + d[8] * rotation[8]
    error_x = 0.5 * (e21 - e12)
    error_y = 0.5 * (e02 - e20)
    error_z = 0.5 * (e10 - e01)
    if e00 + e11 + e22 >= 1.0:  # cos θ = (tr E − 1)/2 ≥ 0: Lee's error
        return error_x, error_y, error_z
    size = math.sqrt(error_x * error_x + error_y * error_y + error_z * error_z)
    if size > _AXIS_FROM_SKEW:
        return error_x / size, error_y / size, error_z / size
    # θ = π to rounding: E + I = 2 k kᵀ.  Its column c of the largest diagonal entry is
    # 2 k_c k with k_c² the largest: the axis with its largest component positive.
    if e00 >= e11 and e00 >= e22:
        axis_x, axis_y, axis_z = e00 + 1.0, e10, e20
    elif e11 >= e22:
        axis_x, axis_y, axis_z = e01, e11 + 1.0, e21
    else:
        axis_x, axis_y, axis_z = e02, e12, e22 + 1.0
    size = math.sqrt(axis_x * axis_x + axis_y * axis_y + axis_z * axis_z)
    return axis_x / size, axis_y / size, axis_z / size


@jit
def desired_rate_in_body(rotation: Rotation, desired: Rotation, rate_x: float, rate_y: float,
                         rate_z: float) -> Vector:
    """``Ω_r = Rᵀ R_d Ω_d``: the desired attitude's rate ``Ω_d`` (in R_d's body axes) in the
    body frame of ``rotation``."""
    d = desired
    north, east, down = rotate(d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], rate_x,
                               rate_y, rate_z)
    r = rotation
    return rotate_back(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], north, east, down)


@jit
def attitude_torques(
    state: np.ndarray, desired: Rotation, rotation: Rotation, desired_rate_x: float,
    desired_rate_y: float, desired_rate_z: float, params: np.ndarray, gains: np.ndarray,
) -> tuple[float, float, float]:
    """Lee's ``M = −kr·J e_R − komega·J e_Ω + Ω × JΩ − J (Ω̂ RᵀR_d Ω_d − RᵀR_d Ω̇_d)`` (N·m
    about body x, y, z) with ``e_Ω = Ω − RᵀR_d Ω_d``, for the desired rate Ω_d (body of R_d)
    and Ω̇_d = 0."""
    error_x, error_y, error_z = attitude_error(rotation, desired)
    wanted_p, wanted_q, wanted_r = desired_rate_in_body(rotation, desired, desired_rate_x,
                                                        desired_rate_y, desired_rate_z)
    ixx = params[P.IXX]
    iyy = params[P.IYY]
    izz = params[P.IZZ]
    p = state[S.P]
    q = state[S.Q]
    r = state[S.R]
    kr = gains[G.GEOMETRIC_KR]
    komega = gains[G.GEOMETRIC_KOMEGA]
    # Ω × JΩ = ((Izz − Iyy) q r, (Ixx − Izz) r p, (Iyy − Ixx) p q); Ω̂ Ω_r = Ω × Ω_r
    u2 = (-ixx * (kr * error_x + komega * (p - wanted_p)) + (izz - iyy) * q * r
          - ixx * (q * wanted_r - r * wanted_q))
    u3 = (-iyy * (kr * error_y + komega * (q - wanted_q)) + (ixx - izz) * r * p
          - iyy * (r * wanted_p - p * wanted_r))
    u4 = (-izz * (kr * error_z + komega * (r - wanted_r)) + (iyy - ixx) * p * q
          - izz * (p * wanted_q - q * wanted_p))
    return u2, u3, u4


RATE_FEED_FORWARD_SHARE = 0.25
"""The least upward share of the weight in A at which its rate Ω_d is fed forward."""


@jit
def limit_tilt(force_north: float, force_east: float, force_down: float, max_tilt: float
               ) -> tuple[float, float, bool]:
    """The horizontal part of a desired force (NED) limited so that its upward direction stays
    within ``max_tilt`` of vertical, and zero when it does not point up at all; with whether the
    limit acted."""
    up = -force_down
    horizontal = math.sqrt(force_north * force_north + force_east * force_east)
    allowed = up * math.tan(max_tilt) if up > 0.0 else 0.0
    if horizontal > allowed:
        scale = allowed / horizontal
        return force_north * scale, force_east * scale, True
    return force_north, force_east, False


@jit
def desired_force(
    state: np.ndarray, setpoint: np.ndarray, rotation: Rotation, params: np.ndarray,
    gains: np.ndarray, disturbance: Vector,
) -> tuple[float, float, float, float, float, float, bool]:
    """Lee's ``A = m (−kx e_x − kv e_v − g e3 + a_d − d)`` (N, NED), its horizontal part limited
    so that −A stays within ``max_tilt`` of vertical, and zero horizontally when A does not point
    up at all; with the velocity error e_v (m/s, NED) and whether A is Lee's own (neither
    limit acted, and A points up with at least :data:`RATE_FEED_FORWARD_SHARE` of the weight:
    the condition for feeding its rate forward).  ``disturbance`` d is the acceleration (m/s²,
    NED) that acts besides gravity and the thrust: zero for Lee's law, the INDI law's estimate
    (:mod:`quadpilot.core.indi`)."""
    u = state[S.U]
    v = state[S.V]
    w = state[S.W]
    error_north = rotation[0] * u + rotation[1] * v + rotation[2] * w - setpoint[4]
    error_east = rotation[3] * u + rotation[4] * v + rotation[5] * w - setpoint[5]
    error_down = rotation[6] * u + rotation[7] * v + rotation[8] * w - setpoint[6]
    mass = params[P.MASS]
    kx = gains[G.GEOMETRIC_KX]
    kv = gains[G.GEOMETRIC_KV]
    force_north = mass * (setpoint[7] - kx * (state[S.X] - setpoint[0]) - kv * error_north
                          - disturbance[0])
    force_east = mass * (setpoint[8] - kx * (state[S.Y] - setpoint[1]) - kv * error_east
                         - disturbance[1])
    force_down = mass * (setpoint[9] - kx * (state[S.Z] - setpoint[2]) - kv * error_down
                         - params[P.GRAVITY] - disturbance[2])
    up = -force_down
    # Ω_d is the rate of A's direction, which turns ever faster as A shrinks (as 1/|A|): below a
    # quarter of the weight upward it is not fed forward (nor where a limit on A acts)
    free = up > RATE_FEED_FORWARD_SHARE * mass * params[P.GRAVITY] and up > 0.0
    force_north, force_east, limited = limit_tilt(force_north, force_east, force_down,
                                                  gains[G.MAX_TILT])
    return (force_north, force_east, force_down, error_north, error_east, error_down,
            free and not limited)


@jit
def desired_rate(
    setpoint: np.ndarray, rotation: Rotation, desired: Rotation, force_north: float,
    force_east: float, force_down: float, error_north: float, error_east: float,
    error_down: float, thrust: float, params: np.ndarray, gains: np.ndarray,
    disturbance: Vector,
) -> tuple[float, float, float]:
    """The desired attitude's angular velocity Ω_d (rad/s, in R_d's body frame), from
    ``Ω̂_d = R_dᵀ Ṙ_d`` with Ṙ_d the derivative of Lee's construction for the heading held.

    ``Ȧ = m (−kx e_v − kv ė_v + j_d)`` with the set-point's jerk j_d and
    ``ė_v = g e3 − (f/m) R e3 + d − a_d``: the acceleration the model gives with the thrust f
    asked for now and the ``disturbance`` d of :func:`desired_force` (for Lee's law zero: drag
    and wind left out); d is taken as constant.  Then, with u = −A, b3d = u/|u|,
    ``ḃ3d = (u̇ − b3d (b3d·u̇))/|u|``; with C = b3d × b1d, ``Ċ = ḃ3d × b1d`` and
    ``ḃ2d = (Ċ − b2d (b2d·Ċ))/|C|``; ``ḃ1d = ḃ2d × b3d + b2d × ḃ3d``; and
    ``Ω_d = (b3d·ḃ2d, b1d·ḃ3d, b2d·ḃ1d)``."""
    mass = params[P.MASS]
    kx = gains[G.GEOMETRIC_KX]
    kv = gains[G.GEOMETRIC_KV]
    share = thrust / mass
    # ė_v = g e3 − (f/m) R e3 − a_d
    rate_north = -share * rotation[2] + disturbance[0] - setpoint[7]
    rate_east = -share * rotation[5] + disturbance[1] - setpoint[8]
    rate_down = params[P.GRAVITY] - share * rotation[8] + disturbance[2] - setpoint[9]
    # u̇ = −Ȧ
    du_north = -mass * (setpoint[10] - kx * error_north - kv * rate_north)
    du_east = -mass * (setpoint[11] - kx * error_east - kv * rate_east)
    du_down = -mass * (setpoint[12] - kx * error_down - kv * rate_down)
    size = math.sqrt(force_north * force_north + force_east * force_east
                     + force_down * force_down)
    b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z = desired
    along = b3x * du_north + b3y * du_east + b3z * du_down
    d3x = (du_north - b3x * along) / size
    d3y = (du_east - b3y * along) / size
    d3z = (du_down - b3z * along) / size
    heading_x = math.cos(setpoint[3])
    heading_y = math.sin(setpoint[3])
    # C = b3d × b1d and its derivative ḃ3d × b1d (b1d has no z, and is held)
    cx = -b3z * heading_y
    cy = b3z * heading_x
    cz = b3x * heading_y - b3y * heading_x
    c_size = math.sqrt(cx * cx + cy * cy + cz * cz)
    dcx = -d3z * heading_y
    dcy = d3z * heading_x
    dcz = d3x * heading_y - d3y * heading_x
    along = b2x * dcx + b2y * dcy + b2z * dcz
    d2x = (dcx - b2x * along) / c_size
    d2y = (dcy - b2y * along) / c_size
    d2z = (dcz - b2z * along) / c_size
    # ḃ1d = ḃ2d × b3d + b2d × ḃ3d
    d1x = d2y * b3z - d2z * b3y + b2y * d3z - b2z * d3y
    d1y = d2z * b3x - d2x * b3z + b2z * d3x - b2x * d3z
    d1z = d2x * b3y - d2y * b3x + b2x * d3y - b2y * d3x
    return (b3x * d2x + b3y * d2y + b3z * d2z,
            b1x * d3x + b1y * d3y + b1z * d3z,
            b2x * d1x + b2y * d1y + b2z * d1z)


@jit
def desired_rotation(force_north: float, force_east: float, force_down: float, yaw: float
                     ) -> Rotation:
    """Lee's ``R_d = [b2d × b3d, b2d, b3d]`` with ``b3d = −A/|A|`` (level when A does not point
    up) and the heading ``b1d = (cos yaw, sin yaw, 0)``."""
    if force_down < 0.0:
        size = math.sqrt(force_north * force_north + force_east * force_east
                         + force_down * force_down)
        b3x = -force_north / size
        b3y = -force_east / size
        b3z = -force_down / size
    else:
        b3x = 0.0
        b3y = 0.0
        b3z = 1.0
    b1x = math.cos(yaw)
    b1y = math.sin(yaw)
    # b2d = b3d × b1d (b1d has no z)
    b2x = -b3z * b1y
    b2y = b3z * b1x
    b2z = b3x * b1y - b3y * b1x
    size = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    if size < 1e-9:  # b1d along b3d (b3d horizontal): take the heading's right as b2d
        b2x, b2y, b2z = -b1y, b1x, 0.0
        size = 1.0
    b2x /= size
    b2y /= size
    b2z /= size
    # b1 = b2d × b3d
    c1x = b2y * b3z - b2z * b3y
    c1y = b2z * b3x - b2x * b3z
    c1z = b2x * b3y - b2y * b3x
    return (c1x, b2x, b3x,
            c1y, b2y, b3y,
            c1z, b2z, b3z)


@jit
def attitude_setpoint(setpoint: np.ndarray, references: np.ndarray
                      ) -> tuple[Rotation, float, float, float, float]:
    """An attitude-mode set-point read for a law on SO(3): ``(R_d, thrust, Ω_d)`` from its
    Z-Y-X Euler angles (any values), its thrust and its own turning rate (columns 4–6, in R_d's
    body axes), with the log's position references NaN."""
    references[0] = math.nan
    references[1] = math.nan
    references[2] = math.nan
    return (euler_rotation(setpoint[0], setpoint[1], setpoint[2]), setpoint[3], setpoint[4],
            setpoint[5], setpoint[6])


@jit
def geometric_law(
    state: np.ndarray, setpoint: np.ndarray, attitude_mode: bool, params: np.ndarray,
    gains: np.ndarray, thrust_coefficient: float, references: np.ndarray,
    force_disturbance: Vector, torque_disturbance: Vector,
) -> tuple[float, float, float, float, bool]:
    """The law for one step: ``(u1, u2, u3, u4, thrust_limited)``, with the references for the
    log (x, y, z of the set-point or NaN in attitude mode, then the Euler angles of R_d).

    ``force_disturbance`` (m/s², NED) and ``torque_disturbance`` (N·m, body) are what acts on
    the vehicle besides gravity, the thrust, the rotors' torque and the gyroscopic term: the
    force is added to the model in :func:`desired_force` and :func:`desired_rate` and the torque
    taken off the moment asked for.  Lee's law is flown with :data:`NO_DISTURBANCE` for both;
    the INDI law (:mod:`quadpilot.core.indi`) gives its estimates.

    ``thrust_limited``: in position mode, f was outside what the rotors can give at the current
    air density (``thrust_coefficient`` is b there), ``[4b Ω_min², 4b Ω_max²]``; never with
    ``gains[IDEAL]`` or in attitude mode, where the thrust is the set-point's."""
    rotation = attitude_matrix(state)
    rate_x = 0.0  # Ω_d, zero unless derived below
    rate_y = 0.0
    rate_z = 0.0
    if attitude_mode:
        desired, thrust, rate_x, rate_y, rate_z = attitude_setpoint(setpoint, references)
        limited = False
    else:
        references[0] = setpoint[0]
        references[1] = setpoint[1]
        references[2] = setpoint[2]
        (force_north, force_east, force_down, error_north, error_east, error_down,
         free) = desired_force(state, setpoint, rotation, params, gains, force_disturbance)
        desired = desired_rotation(force_north, force_east, force_down, setpoint[3])
        # f = −A · R e3 (R e3 is the third column of R)
        thrust = -(force_north * rotation[2] + force_east * rotation[5]
                   + force_down * rotation[8])
        limited = False
        if gains[G.IDEAL] == 0.0:
            limited = (thrust < 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MIN] ** 2
                       or thrust > 4.0 * thrust_coefficient * params[P.ROTOR_SPEED_MAX] ** 2)
        thrust = max(thrust, 0.0)
        if free:  # A is Lee's own: its rate is known
            rate_x, rate_y, rate_z = desired_rate(
                setpoint, rotation, desired, force_north, force_east, force_down, error_north,
                error_east, error_down, thrust, params, gains, force_disturbance)
    roll_ref, pitch_ref, yaw_ref = rotation_euler_angles(desired)
    references[3] = roll_ref
    references[4] = pitch_ref
    references[5] = yaw_ref
    u2, u3, u4 = attitude_torques(state, desired, rotation, rate_x, rate_y, rate_z, params,
                                  gains)
    return (thrust, u2 - torque_disturbance[0], u3 - torque_disturbance[1],
            u4 - torque_disturbance[2], limited)
