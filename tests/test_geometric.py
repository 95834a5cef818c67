"""The geometric controller on SE(3) (Lee, Leok & McClamroch 2010) against rotation algebra done
independently (scipy's Rotation, numpy's cross products), against hover physics, and in flight:
recovery from upside down and from a tumble, the paper's missions, the ideal actuator, a batch."""

from __future__ import annotations

import math
from typing import cast

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

import quadpilot as qp
from quadpilot.batch import fly_batch
from quadpilot.control import GeometricController
from quadpilot.core import gains as G
from quadpilot.core import state as S
from quadpilot.core.control import ATTITUDE_MODE, POSITION_MODE, SETPOINT_SIZE, control
from quadpilot.core.dynamics import euler_rotation, quaternion_rotation
from quadpilot.core.geometric import Rotation as Matrix
from quadpilot.core.geometric import attitude_error, rotation_euler_angles
from quadpilot.core.mixer import inputs_from_squared_speeds
from quadpilot.simulation import pack_params

angles = st.floats(-10.0, 10.0, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)


def _matrix(rotation: tuple[float, ...]) -> np.ndarray:
    return np.array(rotation).reshape(3, 3)


def _flat(matrix: np.ndarray) -> Matrix:
    return cast(Matrix, tuple(float(value) for value in matrix.ravel()))


def _zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw)·Ry(pitch)·Rx(roll) by scipy (intrinsic z-y'-x'')."""
    return np.asarray(Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix())


def _vee_error(rotation: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """½ (R_dᵀR − RᵀR_d)^∨, written out with numpy."""
    skew = 0.5 * (desired.T @ rotation - rotation.T @ desired)
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


# --- rotations -------------------------------------------------------------------------------


@given(st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 1e-3),
       st.floats(0.1, 10.0))
def test_quaternion_rotation_is_scipys_for_any_quaternion_of_any_norm(
        q: tuple[float, float, float, float], scale: float) -> None:
    qw, qx, qy, qz = q
    expected = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()  # scipy: scalar last
    got = _matrix(quaternion_rotation(qw * scale, qx * scale, qy * scale, qz * scale))
    np.testing.assert_allclose(got, expected, atol=1e-13)


@given(angles, angles, angles)
def test_euler_rotation_is_zyx_for_any_angles(roll: float, pitch: float, yaw: float) -> None:
    np.testing.assert_allclose(_matrix(euler_rotation(roll, pitch, yaw)), _zyx(roll, pitch, yaw),
                               atol=1e-13)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_angles_come_back_from_the_rotation(roll: float, pitch: float, yaw: float) -> None:
    back = rotation_euler_angles(_flat(_zyx(roll, pitch, yaw)))
    np.testing.assert_allclose(back, (roll, pitch, yaw), atol=1e-9)


# --- the attitude error ----------------------------------------------------------------------


@given(st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 1e-3))
def test_attitude_error_is_zero_at_the_desired_attitude(q: tuple[float, ...]) -> None:
    rotation = _flat(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix())
    assert np.abs(attitude_error(rotation, rotation)).max() < 1e-15


@settings(max_examples=200)
@given(st.tuples(unit, unit, unit).filter(lambda k: sum(c * c for c in k) > 1e-2),
       st.floats(1e-3, math.pi / 2), angles, angles, angles)
def test_attitude_error_below_90_degrees_is_lees_sin_theta_along_the_axis(
        axis: tuple[float, float, float], angle: float, roll: float, pitch: float, yaw: float,
) -> None:
    k = np.array(axis) / np.linalg.norm(axis)
    desired = _zyx(roll, pitch, yaw)
    rotation = desired @ Rotation.from_rotvec(angle * k).as_matrix()  # turned by +angle about k
    error = np.array(attitude_error(_flat(rotation), _flat(desired)))
    np.testing.assert_allclose(error, math.sin(angle) * k, atol=1e-12)
    np.testing.assert_allclose(error, _vee_error(rotation, desired), atol=1e-12)


@given(st.tuples(unit, unit, unit).filter(lambda k: sum(c * c for c in k) > 1e-2),
       st.floats(math.pi / 2 + 1e-6, math.pi - 1e-6), angles, angles, angles)
def test_attitude_error_beyond_90_degrees_is_the_unit_axis(
        axis: tuple[float, float, float], angle: float, roll: float, pitch: float, yaw: float,
) -> None:
    k = np.array(axis) / np.linalg.norm(axis)
    desired = _zyx(roll, pitch, yaw)
    rotation = desired @ Rotation.from_rotvec(angle * k).as_matrix()
    error = np.array(attitude_error(_flat(rotation), _flat(desired)))
    np.testing.assert_allclose(error, k, atol=1e-9)


def test_attitude_error_is_continuous_at_90_degrees() -> None:
    desired = _flat(np.eye(3))
    below = attitude_error(_flat(Rotation.from_rotvec([0, 0, math.pi / 2 - 1e-9]).as_matrix()),
                           desired)
    above = attitude_error(_flat(Rotation.from_rotvec([0, 0, math.pi / 2 + 1e-9]).as_matrix()),
                           desired)
    np.testing.assert_allclose(below, above, atol=1e-8)
    np.testing.assert_allclose(above, (0.0, 0.0, 1.0), atol=1e-8)


def test_upside_down_exactly_pushes_along_the_roll_axis_and_178_degrees_too() -> None:
    level = _flat(np.eye(3))
    # exactly upside down, as the kernel sees it: the quaternion of roll = π
    upside_down = quaternion_rotation(math.cos(math.pi / 2), math.sin(math.pi / 2), 0.0, 0.0)
    assert attitude_error(upside_down, level) == pytest.approx((1.0, 0.0, 0.0), abs=1e-15)
    # Lee's own error is nothing there: the equilibrium this law must leave
    assert np.abs(_vee_error(_matrix(upside_down), np.eye(3))).max() < 1e-15
    for degrees, sign in ((178.0, 1.0), (-178.0, -1.0)):
        rolled = euler_rotation(math.radians(degrees), 0.0, 0.0)
        np.testing.assert_allclose(attitude_error(rolled, level), (sign, 0.0, 0.0), atol=1e-12)
        # Lee's: sin 178° = 0.035 along the same axis
        np.testing.assert_allclose(_vee_error(_matrix(rolled), np.eye(3)),
                                   (sign * math.sin(math.radians(178.0)), 0.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                                  (0.3, -0.5, 0.8), (-0.6, 0.7, 0.2), (0.1, 0.2, -0.9)])
def test_a_half_turn_exactly_pushes_along_its_own_axis_with_the_largest_component_positive(
        axis: tuple[float, float, float]) -> None:
    k = np.array(axis) / np.linalg.norm(axis)
    desired = _zyx(0.4, -0.2, 1.0)
    half_turn = 2.0 * np.outer(k, k) - np.eye(3)  # a rotation by π about k, built exactly
    error = np.array(attitude_error(_flat(desired @ half_turn), _flat(desired)))
    expected = k if k[np.argmax(np.abs(k))] > 0 else -k
    np.testing.assert_allclose(error, expected, atol=1e-9)


# --- the law's outputs -----------------------------------------------------------------------


def _kernel_state(position: tuple[float, float, float], rotation: Rotation,
                  velocity_body: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  rates: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    state = np.zeros(S.SIZE)
    state[S.X : S.Z + 1] = position
    state[S.U : S.W + 1] = velocity_body
    state[S.P : S.R + 1] = rates
    yaw, pitch, roll = rotation.as_euler("ZYX")
    state[S.ROLL], state[S.PITCH], state[S.YAW] = roll, pitch, yaw
    qx, qy, qz, qw = rotation.as_quat()
    state[S.QW : S.QZ + 1] = (qw, qx, qy, qz)
    return state


def _run_law(state: np.ndarray, setpoint: np.ndarray, mode: int = POSITION_MODE,
             controller: GeometricController | None = None, ideal: bool = False,
             vehicle: qp.Vehicle | None = None,
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    law = controller if controller is not None else GeometricController.preset("geometric")
    craft = vehicle if vehicle is not None else qp.Vehicle.preset("luukkonen2011")
    params = pack_params(craft, qp.Environment(atmosphere="none"))
    references, inputs, rotors = np.empty(6), np.empty(4), np.empty(4)
    row = np.zeros(SETPOINT_SIZE)
    row[: setpoint.shape[0]] = setpoint
    flag = control(state, row, mode, params, law.pack(0.001, ideal), np.zeros(G.MEMORY_SIZE),
                   references, inputs, rotors)
    return references, inputs, rotors, bool(flag)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi])
def test_at_hover_on_the_set_point_the_law_asks_for_the_weight_and_no_torque(yaw: float) -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    state = _kernel_state((1.0, -2.0, -10.0), Rotation.from_euler("ZYX", [yaw, 0.0, 0.0]))
    references, inputs, rotors, flag = _run_law(state, np.array([1.0, -2.0, -10.0, yaw]))
    assert inputs[0] == pytest.approx(vehicle.mass * 9.80665, rel=1e-14)
    assert np.abs(inputs[1:]).max() < 1e-15
    np.testing.assert_allclose(rotors, vehicle.hover_rotor_speed(qp.Environment(
        atmosphere="none")), rtol=1e-14)
    np.testing.assert_array_equal(references[:3], [1.0, -2.0, -10.0])
    np.testing.assert_allclose(references[3:5], 0.0, atol=1e-15)
    assert math.cos(references[5] - yaw) == pytest.approx(1.0, abs=1e-15)
    assert not flag


@given(st.floats(0.0, 1.4), st.floats(-3.1, 3.1))
def test_thrust_is_the_weight_projected_on_the_body_axis(tilt: float, heading: float) -> None:
    """Lee's f = −A·R e3: at the set-point at rest, A = −m g e3 and f = m g cos(tilt)."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    rotation = Rotation.from_euler("ZYX", [heading, 0.0, 0.0]) * Rotation.from_rotvec(
        [tilt, 0.0, 0.0])
    state = _kernel_state((0.0, 0.0, -10.0), rotation)
    _, inputs, _, _ = _run_law(state, np.array([0.0, 0.0, -10.0, heading]), ideal=True)
    assert inputs[0] == pytest.approx(vehicle.mass * 9.80665 * math.cos(tilt), rel=1e-12)


@given(st.tuples(unit, unit, unit).map(lambda r: tuple(5.0 * c for c in r)))
def test_at_the_desired_attitude_the_torque_is_the_rate_damping_and_the_gyroscopic_term(
        rates: tuple[float, float, float]) -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    inertia = np.diag(vehicle.inertia)
    omega = np.array(rates)
    state = _kernel_state((0.0, 0.0, -10.0), Rotation.identity(), rates=rates)
    _, inputs, _, _ = _run_law(state, np.array([0.0, 0.0, -10.0, 0.0]), ideal=True)
    expected = -20.0 * inertia @ omega + np.cross(omega, inertia @ omega)
    np.testing.assert_allclose(inputs[1:], expected, rtol=1e-12, atol=1e-15)


def test_the_torque_turns_the_body_back_toward_the_desired_attitude() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    for axis in range(3):
        rotvec = np.zeros(3)
        rotvec[axis] = 0.3  # turned by +0.3 rad about body axis `axis`
        state = _kernel_state((0.0, 0.0, -10.0), Rotation.from_rotvec(rotvec))
        _, inputs, _, _ = _run_law(state, np.array([0.0, 0.0, 0.0, 4.0]), mode=ATTITUDE_MODE)
        torque = np.zeros(3)
        torque[axis] = -100.0 * vehicle.inertia[axis] * math.sin(0.3)  # −kr J e_R
        np.testing.assert_allclose(inputs[1:], torque, rtol=1e-12, atol=1e-15)


@given(st.floats(-500.0, 500.0), st.floats(-500.0, 500.0), st.floats(-3.1, 3.1))
def test_the_desired_thrust_direction_stays_within_max_tilt(north: float, east: float,
                                                            yaw: float) -> None:
    state = _kernel_state((north, east, -10.0), Rotation.identity())
    controller = GeometricController.preset("geometric", {"position": {"max_tilt": 0.4}})
    references, _, _, _ = _run_law(state, np.array([0.0, 0.0, -10.0, yaw]), controller=controller,
                                   ideal=True)
    desired = _zyx(*references[3:6])
    tilt = math.acos(min(desired[2, 2], 1.0))
    assert tilt <= 0.4 + 1e-12
    if math.hypot(north, east) * 4.0 > 9.80665 * math.tan(0.4) * 1.001:  # the limit acts
        assert tilt == pytest.approx(0.4, abs=1e-12)
        # and the thrust leans toward the set-point
        lean = -desired[:2, 2]
        assert lean @ np.array([-north, -east]) > 0.0
    # Lee's heading: the desired body x is b1d = (cos yaw, sin yaw, 0) projected on the plane
    # normal to b3d, so it lies in the plane of b1d and b3d, on b1d's side
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    assert abs(desired[:, 0] @ np.cross(heading, desired[:, 2])) < 1e-12
    assert desired[:, 0] @ heading > 0.0


def _lee_desired(force: np.ndarray, yaw: float) -> np.ndarray:
    """Lee's R_d = [b2 × b3, b2, b3], b3 = −A/|A|, b2 ∥ b3 × (cos yaw, sin yaw, 0), by numpy."""
    b3 = -force / np.linalg.norm(force)
    b2 = np.cross(b3, [math.cos(yaw), math.sin(yaw), 0.0])
    b2 /= np.linalg.norm(b2)
    return np.column_stack([np.cross(b2, b3), b2, b3])


def test_the_desired_rate_is_the_rate_of_lees_desired_attitude_along_a_moving_set_point() -> None:
    """On the reference exactly (e_x = e_v = 0, R = R_d, thrust |A|), A moves only with the jerk:
    A(t) = m (a_d + t j_d − g e3).  The law's Ω_d, read from the torque at Ω = 0
    (M = komega·J·Ω_d there), must be R_dᵀṘ_d by central differences of Lee's construction."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    mass, gravity, yaw = vehicle.mass, 9.80665, 0.6
    acceleration = np.array([1.5, -0.8, -0.5])
    jerk = np.array([0.7, 0.4, -0.3])
    velocity = np.array([2.0, 1.0, -0.5])

    def force(t: float) -> np.ndarray:
        value: np.ndarray = mass * (acceleration + t * jerk - np.array([0.0, 0.0, gravity]))
        return value

    desired = _lee_desired(force(0.0), yaw)
    step = 1e-5
    derivative = (_lee_desired(force(step), yaw) - _lee_desired(force(-step), yaw)) / (2 * step)
    skew = desired.T @ derivative
    expected = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    assert np.linalg.norm(expected) > 0.05  # a rate worth testing
    state = _kernel_state((3.0, -4.0, -10.0), Rotation.from_matrix(desired),
                          velocity_body=tuple(desired.T @ velocity))
    setpoint = np.concatenate([[3.0, -4.0, -10.0, yaw], velocity, acceleration, jerk])
    _, inputs, _, _ = _run_law(state, setpoint, ideal=True)
    assert inputs[0] == pytest.approx(np.linalg.norm(force(0.0)), rel=1e-12)
    rate = inputs[1:] / (20.0 * np.array(vehicle.inertia))
    np.testing.assert_allclose(rate, expected, atol=1e-8)


def test_asked_to_fall_faster_than_gravity_the_law_stays_level_and_cuts_the_thrust() -> None:
    state = _kernel_state((0.0, 0.0, -10.0), Rotation.identity())
    setpoint = np.zeros(10)
    setpoint[:4] = (0.0, 0.0, -10.0, 0.0)
    setpoint[7:10] = (3.0, 0.0, 15.0)  # 15 m/s² down (NED), more than g, and some north
    references, inputs, _, flag = _run_law(state, setpoint)
    np.testing.assert_allclose(references[3:6], 0.0, atol=1e-15)
    assert inputs[0] == 0.0
    assert flag  # it asked for a negative thrust: more than the rotors can give


def test_attitude_mode_flies_any_euler_set_point_with_the_given_thrust() -> None:
    state = _kernel_state((0.0, 0.0, -10.0), Rotation.identity())
    # half way through a flip about pitch: the Euler angles of R_d need not be in range
    references, inputs, _, flag = _run_law(state, np.array([0.0, math.pi, 0.0, 3.0]),
                                           mode=ATTITUDE_MODE, ideal=True)
    assert np.isnan(references[:3]).all()
    np.testing.assert_allclose(_zyx(*references[3:6]), _zyx(0.0, math.pi, 0.0), atol=1e-12)
    assert inputs[0] == 3.0
    # a half turn about y exactly: e_R is the unit y axis
    vehicle = qp.Vehicle.preset("luukkonen2011")
    np.testing.assert_allclose(inputs[1:], [0.0, -100.0 * vehicle.inertia[1], 0.0], atol=1e-15)
    assert not flag


def test_the_ideal_actuator_logs_the_signed_rotor_speeds_of_the_inputs() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    state = _kernel_state((0.0, 0.0, -10.0), Rotation.from_rotvec([2.0, 0.5, 0.0]))
    _, inputs, rotors, flag = _run_law(state, np.array([0.0, 0.0, -10.0, 0.0]), ideal=True)
    squares = np.sign(rotors) * rotors**2
    back = inputs_from_squared_speeds(squares[0], squares[1], squares[2], squares[3],
                                      vehicle.thrust_coefficient, vehicle.arm_length,
                                      vehicle.drag_coefficient)
    np.testing.assert_allclose(back, inputs, rtol=1e-9, atol=1e-12)
    assert not flag


# --- the Python side -------------------------------------------------------------------------


def test_the_preset_is_a_geometric_controller_and_overrides_merge() -> None:
    controller = qp.Controller.preset("geometric", {"attitude": {"kr": 150.0}})
    assert isinstance(controller, qp.GeometricController)
    assert controller.attitude.kr == 150.0 and controller.attitude.komega == 20.0
    assert controller.position.kx == 4.0 and controller.position.kv == 4.0
    assert controller.position.max_tilt == pytest.approx(math.radians(30.0))
    assert "geometric" in qp.Controller.presets() and "paper" in qp.Controller.presets()
    assert GeometricController.presets() == ["geometric"]
    assert controller.outer_loop_every(0.001) == 1
    gains = controller.pack(0.001, ideal=True)
    assert gains.shape == (G.SIZE,) and gains[G.LAW] == G.LAW_GEOMETRIC and gains[G.IDEAL] == 1
    assert qp.Controller.preset("paper").pack(0.001)[G.LAW] == G.LAW_CASCADE
    with pytest.raises(ValidationError, match="greater than 0"):
        qp.Controller.preset("geometric", {"attitude": {"kr": -1.0}})
    with pytest.raises(ValidationError, match="Extra inputs"):
        qp.Controller.preset("geometric", {"attitude": {"roll": {"kp": 1.0}}})
    with pytest.raises(ValueError, match="unknown controller preset 'lee'"):
        qp.Controller.preset("lee")


def test_the_preset_fits_both_vehicles_and_a_weak_one_is_refused() -> None:
    controller = GeometricController.preset("geometric")
    for name in qp.Vehicle.presets():
        assert controller.misfit(qp.Vehicle.preset(name)) is None
    # roll and pitch: the proportional term never asks for more than the rotors give about hover
    luukkonen = qp.Vehicle.preset("luukkonen2011")
    angles = controller.saturation_angle(luukkonen)
    assert angles[0] == angles[1] == math.inf
    assert math.degrees(angles[2]) == pytest.approx(11.5, abs=0.1)  # yaw, the weak axis
    greedy = GeometricController.preset("geometric", {"attitude": {"kr": 1.0e5}})
    problem = greedy.misfit(luukkonen)
    assert problem is not None and "kr = 100000" in problem and "body z" in problem


def test_a_scenario_flies_the_geometric_preset_with_overrides() -> None:
    scenario = qp.Scenario.model_validate({
        "waypoints": [[0, 0, 10]],
        "controller": {"preset": "geometric", "attitude": {"kr": 150}}})
    controller = scenario.build_controller()
    assert isinstance(controller, qp.GeometricController) and controller.attitude.kr == 150.0
    with pytest.raises(ValidationError, match="kr = 100000"):
        qp.Scenario.model_validate({"waypoints": [[0, 0, 10]], "controller": {
            "preset": "geometric", "attitude": {"kr": 1.0e5}}})
    with pytest.raises(ValidationError, match="at most g·tan"):
        qp.Scenario.model_validate({"waypoints": [[10, 0, 10]], "guidance": {"acceleration": 3},
                                    "controller": {"preset": "geometric",
                                                   "position": {"max_tilt": 0.2}}})


# --- in flight -------------------------------------------------------------------------------

UPSIDE_DOWN_AT_30M = np.array([0, 0, -30.0, 0, 0, 0, 0, 0, 0, math.pi, 0, 0])
TUMBLE_AXIS = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])  # oblique, yaw in it
TUMBLING_AT_30M = np.array([0, 0, -30.0, 0, 0, 0, *(10.0 * TUMBLE_AXIS), 0, 0, 0])
FREE_SPACE = qp.Environment(ground=False)


def _settling_time(flight: qp.Flight, target: tuple[float, float, float], yaw: float = 0.0
                   ) -> float:
    """When the vehicle is, from then on, hovering at ``target`` ([x, y, altitude]) with the
    heading ``yaw``: position error < 5 cm, body rates < 0.01 rad/s and attitude within 0.5° of
    level at that heading (infinite if it never is)."""
    position = np.column_stack([flight.states[:, 0], flight.states[:, 1], flight.altitude])
    error = np.linalg.norm(position - np.asarray(target), axis=1)
    rates = np.linalg.norm(flight.states[:, 6:9], axis=1)
    assert flight.quaternion is not None
    attitude = Rotation.from_quat(flight.quaternion[:, [1, 2, 3, 0]])
    off = (Rotation.from_euler("ZYX", [yaw, 0.0, 0.0]).inv() * attitude).magnitude()
    bad = np.flatnonzero((error >= 0.05) | (rates >= 0.01) | (off >= math.radians(0.5)))
    if bad.size == 0:
        return 0.0
    return math.inf if bad[-1] == len(error) - 1 else float(flight.t[bad[-1] + 1])


def _tilt(flight: qp.Flight) -> np.ndarray:
    """The angle between body z and down, rad, at every row."""
    assert flight.quaternion is not None
    qx, qy = flight.quaternion[:, 1], flight.quaternion[:, 2]
    tilt: np.ndarray = np.arccos(np.clip(1.0 - 2.0 * (qx * qx + qy * qy), -1.0, 1.0))
    return tilt


@pytest.mark.parametrize(("preset", "within"), [("luukkonen2011", 5.5), ("crazyflie2", 5.0)])
@pytest.mark.parametrize("roll_degrees", [180.0, 178.0])
def test_it_recovers_from_upside_down_at_rest_to_a_hover(preset: str, within: float,
                                                         roll_degrees: float) -> None:
    """Measured: luukkonen2011 4.80 s (180°) and 4.78 s (178°), 2.5 m below the start at the
    lowest; crazyflie2 4.12 s and 4.10 s, 2.2 m."""
    start = UPSIDE_DOWN_AT_30M.copy()
    start[S.ROLL] = math.radians(roll_degrees)
    flight = qp.fly_to(qp.Vehicle.preset(preset), start, [0.0, 0.0, 30.0, 0.0], 10.0,
                       controller=qp.Controller.preset("geometric"), environment=FREE_SPACE)
    assert flight.status == "completed"
    assert _tilt(flight)[0] == pytest.approx(math.radians(roll_degrees), abs=1e-12)
    assert _settling_time(flight, (0.0, 0.0, 30.0)) <= within
    assert flight.altitude.min() > 27.0
    # the deterministic choice at 180° (and the short way at 178°): it rolls back with p < 0
    assert flight.states[100, S.P] < -0.1
    # upright (within 30°) well inside the first second
    assert flight.t[np.argmax(_tilt(flight) < math.radians(30.0))] < 0.7


@pytest.mark.parametrize(("preset", "within"), [("luukkonen2011", 3.0), ("crazyflie2", 3.0)])
def test_it_recovers_from_a_10_rad_s_tumble_to_a_hover(preset: str, within: float) -> None:
    """Measured: luukkonen2011 2.38 s, crazyflie2 2.02 s, within 4 cm of the start altitude."""
    flight = qp.fly_to(qp.Vehicle.preset(preset), TUMBLING_AT_30M, [0.0, 0.0, 30.0, 0.0], 10.0,
                       controller=qp.Controller.preset("geometric"), environment=FREE_SPACE)
    assert np.linalg.norm(flight.states[0, 6:9]) == pytest.approx(10.0)
    assert _settling_time(flight, (0.0, 0.0, 30.0)) <= within
    assert abs(flight.altitude - 30.0).max() < 0.1


def test_the_ideal_actuator_recovers_from_upside_down_and_never_saturates() -> None:
    """With no rotors, u1..u4 are applied exactly: no thrust while b3 points up, no torque
    limit.  Measured 3.88 s."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    flight = qp.fly_to(vehicle, UPSIDE_DOWN_AT_30M, [0.0, 0.0, 30.0, 0.0], 10.0,
                       controller=qp.Controller.preset("geometric"),
                       environment=qp.Environment(ground=False, atmosphere="none"), ideal=True)
    assert _settling_time(flight, (0.0, 0.0, 30.0)) <= 5.0
    assert not flight.column("saturated").any()
    assert flight.column("u1")[0] == 0.0  # b3 points up: Lee's −A·R e3 is negative
    torque = flight.column("u2")[0]
    assert torque == pytest.approx(-100.0 * vehicle.inertia[0])  # the whole kr·J, not zero
    # the rotor speeds logged are the ones the inputs would need (signed)
    squares = np.sign(flight.column("omega1_cmd")) * flight.column("omega1_cmd") ** 2
    collective = flight.column("u1") / (4 * vehicle.thrust_coefficient)
    pitch = flight.column("u3") / (2 * vehicle.thrust_coefficient * vehicle.arm_length)
    yaw = flight.column("u4") / (4 * vehicle.drag_coefficient)
    np.testing.assert_allclose(squares, collective + pitch - yaw, rtol=1e-9, atol=1e-6)


def test_attitude_mode_flies_a_full_flip_about_pitch_and_levels_out() -> None:
    """The set-point's pitch runs from 0 to 2π in 1.5 s (R_d through every pitch, 90° and
    upside down included), then stays at 2π: level."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    steps = 1500
    schedule = np.zeros((steps + 1500, 3))
    schedule[:steps, 1] = np.linspace(0.0, 2.0 * math.pi, steps)
    schedule[steps:, 1] = 2.0 * math.pi
    flight = qp.hold_attitude(vehicle, [0, 0, -30.0, 0, 0, 0, 0, 0, 0, 0, 0, 0], schedule, 3.0,
                              controller=qp.Controller.preset("geometric"),
                              environment=FREE_SPACE)
    assert flight.status == "completed"
    tilt = _tilt(flight)
    assert tilt.max() > math.radians(179.0)  # it went through upside down
    pitch_rate = flight.states[:, S.Q]
    # the whole turn about body y, the short way each step: ∫q dt = 2π, to the lag left
    turned = float(np.sum(pitch_rate[:-1]) * flight.dt)
    assert turned == pytest.approx(2.0 * math.pi, abs=0.01)
    assert tilt[-1] < math.radians(0.5) and np.abs(flight.states[-1, 6:9]).max() < 0.05


@pytest.mark.parametrize("name", ["paper-square", "paper-hurdle"])
def test_it_flies_the_papers_missions(name: str) -> None:
    """Measured: paper-square RMS 0.24 mm, largest 0.92 mm from the legs; paper-hurdle 0.61 mm
    and 2.6 mm, 0.9998 m from the wall at the closest."""
    base = qp.load_scenario(name)
    data = base.model_dump(mode="json")
    data["controller"] = {"preset": "geometric"}
    mission = qp.fly(qp.Scenario.model_validate(data))
    summary = mission.summary()
    assert mission.status == "completed"
    assert summary["waypoints_reached"] == len(base.waypoints)
    assert summary["rms_cross_track_m"] <= 0.001
    assert summary["max_cross_track_m"] <= 0.005
    assert summary["saturated_fraction"] == 0.0
    if base.hurdles:
        assert summary["min_clearance_m"] >= 0.99


def _one_batch_call(vehicles: list[qp.Vehicle], laws: list[qp.ControlLaw], starts: np.ndarray,
                    setpoints: np.ndarray, seconds: float) -> np.ndarray:
    """The final states of one compiled batch call (quadpilot.core.batch) over ``laws``."""
    from quadpilot.core import batch as kernel
    from quadpilot.core.loop import new_aggregates
    from quadpilot.core.wind import AIR_SIZE
    from quadpilot.simulation import kernel_setpoints, kernel_state

    count, dt = len(vehicles), 0.001
    n_steps = round(seconds / dt)
    environment = qp.Environment(ground=False)
    rows = np.array([kernel_setpoints(setpoints[j], "position", 1,
                                      vehicles[j].mass * environment.gravity)[0][0]
                     for j in range(count)])
    states0 = np.array([kernel_state(vehicles[j], environment, starts[j]) for j in range(count)])
    params = np.array([pack_params(vehicles[j], environment) for j in range(count)])
    gains = np.array([law.pack(dt) for law in laws])
    recorded = n_steps + 2
    final = np.empty((count, S.SIZE))
    kernel.fly_batch(states0, rows, POSITION_MODE, dt, params, gains,
                     np.zeros((count, G.MEMORY_SIZE)), np.zeros((count, AIR_SIZE)), n_steps,
                     n_steps, np.empty((count, recorded, S.SIZE)), np.empty((count, recorded, 6)),
                     np.empty((count, recorded, 4)), np.empty((count, recorded, 4)),
                     np.empty((count, recorded)), np.empty((count, recorded, 3)),
                     np.tile(new_aggregates(), (count, 1)), final,
                     np.zeros((count, 3), dtype=np.int64))
    return final


def test_a_batch_of_a_cascade_and_a_geometric_vehicle_flies_each_as_alone() -> None:
    vehicles = [qp.Vehicle.preset("luukkonen2011"), qp.Vehicle.preset("luukkonen2011")]
    laws: list[qp.ControlLaw] = [qp.Controller.preset("paper"),
                                 qp.Controller.preset("geometric")]
    starts = np.array([[0, 0, -10.0, 0, 0, 0, 0, 0, 0, 0.2, -0.1, 0],
                       [0, 0, -30.0, 0, 0, 0, 0, 0, 0, math.pi, 0, 0]])
    setpoints = np.array([[1.0, -1.0, 11.0, 0.3], [2.0, 1.0, 30.0, -0.5]])
    final = _one_batch_call(vehicles, laws, starts, setpoints, 3.0)
    for j in range(2):
        alone = qp.fly_to(vehicles[j], starts[j], setpoints[j], 3.0, controller=laws[j],
                          environment=FREE_SPACE)
        np.testing.assert_array_equal(final[j, : S.RIGID_BODY_SIZE], alone.states[-1])
        assert alone.quaternion is not None
        np.testing.assert_array_equal(final[j, S.QUATERNION :], alone.quaternion[-1])
    # and the two laws really differ: the geometric vehicle turned back from upside down
    assert abs(final[1, S.ROLL]) < 0.2


def test_fly_batch_flies_a_geometric_controller() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    laws: list[qp.ControlLaw] = [qp.Controller.preset("paper"), qp.Controller.preset("geometric")]
    setpoints = np.array([[1.0, -1.0, 11.0, 0.3], [2.0, 1.0, 30.0, -0.5]])
    starts = np.array([[0, 0, -10.0, 0, 0, 0, 0, 0, 0, 0.2, -0.1, 0],
                       [0, 0, -30.0, 0, 0, 0, 0, 0, 0, math.pi, 0, 0]])
    result = fly_batch(vehicle, starts, setpoints, 3.0, controllers=laws,
                       environments=FREE_SPACE)
    for j in range(2):
        alone = qp.fly_to(vehicle, starts[j], setpoints[j], 3.0, controller=laws[j],
                          environment=FREE_SPACE)
        np.testing.assert_array_equal(result.flight(j).states, alone.states)


@pytest.mark.parametrize("share", [0.1, 0.01, 0.001])
def test_a_vanishing_force_feeds_no_runaway_rate_forward(share: float) -> None:
    """With A pointing up at a small share of the weight, its direction (and so Lee's Ω_d)
    turns as 1/|A|; the law then feeds no rate forward, so the torque stays that of the errors
    (it grew as 1/share before: 388 N·m at 0.001 of the weight, against 0.5 N·m the rotors of
    luukkonen2011 can give about hover)."""
    vehicle = qp.Vehicle.preset("luukkonen2011")
    gravity = 9.80665
    # level, 0.3 m south of the set-point and moving north at 0.3 m/s: A = m (−kx e_x − kv e_v −
    # g e3 + a_d) has no horizontal part (kx = kv), but it is turning (Ȧ = −m kx e_v); the
    # set-point's downward acceleration leaves A_z = −m·g·share
    state = _kernel_state((-0.3, 0.0, -10.0), Rotation.identity(), velocity_body=(0.3, 0.0, 0.0))
    setpoint = np.zeros(10)
    setpoint[:4] = (0.0, 0.0, -10.0, 0.0)
    setpoint[9] = gravity * (1.0 - share)
    _, inputs, _, _ = _run_law(state, setpoint, ideal=True, vehicle=vehicle)
    assert inputs[0] == pytest.approx(vehicle.mass * gravity * share, rel=1e-6)
    assert np.all(np.abs(inputs[1:]) < 0.5), inputs
