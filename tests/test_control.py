"""The cascade PD controller against linear theory, the paper's claims, and its own rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

import quadpilot as qp
from quadpilot.control import place_horizontal_poles
from quadpilot.core.control import wrap_angle
from quadpilot.core.mixer import saturating_rotor_speeds, squared_speeds_from_inputs
from quadpilot.experiments import step_experiment

HOVER_AT_10M = np.array([0, 0, -10.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])


def _linear_step(t: np.ndarray, size: float, inertia: float, kp: float, kd: float) -> np.ndarray:
    """Analytic step response of J s² + Kd s + Kp (over-damped: two real poles)."""
    discriminant = kd**2 - 4 * inertia * kp
    assert discriminant > 0
    p1 = (-kd + math.sqrt(discriminant)) / (2 * inertia)
    p2 = (-kd - math.sqrt(discriminant)) / (2 * inertia)
    return np.asarray(size * (1 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2)))


@pytest.mark.parametrize("ideal", [True, False])
@pytest.mark.parametrize(("axis", "index"), [("roll", 0), ("pitch", 1), ("yaw", 2)])
def test_small_attitude_steps_match_the_linear_loop(axis: str, index: int, ideal: bool) -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    gains = getattr(qp.Controller.preset("paper").attitude, axis)
    result = step_experiment(axis, 0.1, ideal=ideal)  # type: ignore[arg-type]
    expected = _linear_step(result.flight.t, 0.1, vehicle.inertia[index], gains.kp, gains.kd)
    assert np.abs(result.response - expected).max() <= 0.02 * 0.1
    assert not np.any(result.flight.column("saturated"))


@pytest.mark.parametrize("axis", ["roll", "pitch", "yaw"])
def test_unit_attitude_steps_have_no_overshoot_and_settle(axis: str) -> None:
    info = step_experiment(axis, 1.0, ideal=True).info  # type: ignore[arg-type]
    assert info.overshoot_percent < 1.0
    assert info.settling_time < 2.5  # the paper: "a quick settling time"
    assert info.steady_state_error < 0.01


@pytest.mark.parametrize("axis", ["x", "y", "altitude"])
def test_unit_position_steps_meet_the_targets(axis: str) -> None:
    info = step_experiment(axis, 1.0).info  # type: ignore[arg-type]
    assert info.overshoot_percent <= 2.0
    assert info.settling_time <= 5.0
    assert info.steady_state_error < 0.01


def test_outer_gains_place_the_designed_poles() -> None:
    controller = qp.Controller.preset("paper")
    roll = controller.attitude.roll
    inertia = qp.Vehicle.preset("luukkonen2011").inertia[0]
    kp, kd = place_horizontal_poles(roll, inertia, 0.5, 1.25)
    assert controller.position.kp == pytest.approx(kp, rel=1e-3)
    assert controller.position.kd == pytest.approx(kd, rel=1e-3)
    # the quartic with the exact design has the pair −ζω ± jω√(1−ζ²)
    roots = np.roots([inertia, roll.kd, roll.kp, roll.kp * kd, roll.kp * kp])
    pair = -0.625 + 1.25 * math.sqrt(0.75) * 1j
    assert np.min(np.abs(roots - pair)) < 1e-9
    assert np.all(roots.real < 0)


def _jump_row(flight: qp.Flight, column: str) -> int:
    changes = np.flatnonzero(np.diff(flight.column(column)) != 0)
    return int(changes[0]) + 1


@pytest.mark.parametrize(("axis", "index", "torque"), [("roll", 0, "u2"), ("pitch", 1, "u3"),
                                                       ("yaw", 2, "u4")])
def test_no_derivative_kick_on_attitude_jumps(axis: str, index: int, torque: str) -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    gains = getattr(qp.Controller.preset("paper").attitude, axis)
    schedule = np.zeros((1000, 3))
    schedule[500:, index] = 0.3  # the reference jumps at t = 0.5 s
    flight = qp.hold_attitude(vehicle, HOVER_AT_10M, schedule, 1.0)
    row = _jump_row(flight, f"{axis}_ref")
    assert flight.t[row] == pytest.approx(0.5)
    kick = abs(flight.column(torque)[row] - flight.column(torque)[row - 1])
    assert kick <= gains.kp * 0.3 * (1 + 1e-9)
    assert kick >= gains.kp * 0.3 * (1 - 1e-9)  # and the P term does act at once


def test_no_derivative_kick_on_position_and_altitude_jumps() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    controller = qp.Controller.preset("paper")
    schedule = np.tile([0.0, 0.0, 10.0, 0.0], (1000, 1))
    schedule[500:, 0] = 2.0  # x jumps by 2 m
    schedule[500:, 2] = 12.0  # altitude jumps by 2 m
    flight = qp.fly_to(vehicle, HOVER_AT_10M, schedule, 1.0)
    row = _jump_row(flight, "x_ref")
    pitch_jump = abs(flight.column("pitch_ref")[row] - flight.column("pitch_ref")[row - 1])
    assert pitch_jump <= math.atan(controller.position.kp * 2.0 / 9.80665) * (1 + 1e-9)
    thrust_jump = abs(flight.column("u1")[row] - flight.column("u1")[row - 1])
    assert thrust_jump <= vehicle.mass * controller.altitude.kp * 2.0 * (1 + 1e-9)
    # the inner loop sees only the proportional change of its own reference
    torque_jump = abs(flight.column("u3")[row] - flight.column("u3")[row - 1])
    assert torque_jump <= controller.attitude.pitch.kp * pitch_jump * (1 + 1e-9)


def test_signs_of_the_steps() -> None:
    x = step_experiment("x", 1.0).flight
    first = np.flatnonzero(np.abs(x.column("pitch")) > 1e-4)[0]
    assert x.column("pitch")[first] < 0  # nose down first
    assert x.column("x")[-1] > 0.9  # and north

    y = step_experiment("y", 1.0).flight
    first = np.flatnonzero(np.abs(y.column("roll")) > 1e-4)[0]
    assert y.column("roll")[first] > 0  # right wing down first
    assert y.column("y")[-1] > 0.9  # and east

    yaw = step_experiment("yaw", 0.5).flight
    assert np.all(np.diff(yaw.column("yaw")[:1000]) >= 0)  # clockwise seen from above
    assert yaw.column("yaw")[-1] > 0.45

    climb = step_experiment("altitude", 1.0).flight
    assert climb.column("altitude")[-1] > 10.9
    assert climb.column("w")[1] < 0  # body z points down: climbing is w < 0


def test_yaw_turns_the_short_way_round() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    state0 = HOVER_AT_10M.copy()
    state0[11] = -math.pi + 0.1
    flight = qp.hold_attitude(vehicle, state0, [0.0, 0.0, math.pi - 0.1], 3.0)
    assert flight.column("yaw")[-1] == pytest.approx(-math.pi - 0.1, abs=1e-3)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_saturation_keeps_rotors_in_limits_and_is_flagged() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011", rotor_speed_min=100.0, aerodynamics=None)
    assert vehicle.rotor_speed_max is not None
    flight = qp.fly_to(vehicle, HOVER_AT_10M, [20.0, -15.0, 25.0, 2.0], 10.0)
    commands = np.column_stack([flight.column(f"omega{k}_cmd") for k in (1, 2, 3, 4)])
    tolerance = 1e-9 * vehicle.rotor_speed_max
    assert commands.min() >= 100.0 - tolerance
    assert commands.max() <= vehicle.rotor_speed_max + tolerance
    assert flight.rotor_speeds.max() <= vehicle.rotor_speed_max + tolerance
    # a sample is flagged exactly when the exact inverse of the controller's u1..u4 leaves the range
    env = flight.environment
    flagged = flight.column("saturated") > 0.5
    assert 0 < flagged.sum() < len(flight)
    for row in np.flatnonzero(flagged)[:50].tolist() + np.flatnonzero(~flagged)[::500].tolist():
        ratio = env.density(float(flight.altitude[row])) / env.density(0.0)
        u1, u2, u3, u4 = (float(flight.column(f"u{k}")[row]) for k in (1, 2, 3, 4))
        squares = squared_speeds_from_inputs(u1, u2, u3, u4, vehicle.thrust_coefficient * ratio,
                                             vehicle.arm_length, vehicle.drag_coefficient * ratio)
        outside = min(squares) < 100.0**2 * (1 - 1e-9) or max(squares) > (
            vehicle.rotor_speed_max**2 * (1 + 1e-9))
        assert outside == flagged[row]
    assert np.linalg.norm(flight.states[-1, 0:2] - [20.0, -15.0]) < 0.05


def _mixed(u1: float, u2: float, u3: float, u4: float) -> tuple[np.ndarray, bool]:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    assert vehicle.rotor_speed_max is not None
    out = np.empty(4)
    saturated = saturating_rotor_speeds(u1, u2, u3, u4, vehicle.thrust_coefficient,
                                        vehicle.arm_length, vehicle.drag_coefficient, 0.0,
                                        vehicle.rotor_speed_max, out)
    return out, saturated


def _inputs(speeds: np.ndarray) -> np.ndarray:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    b, arm, d = vehicle.thrust_coefficient, vehicle.arm_length, vehicle.drag_coefficient
    s = speeds**2
    return np.array([b * s.sum(), b * arm * (s[3] - s[1]), b * arm * (s[0] - s[2]),
                     d * (-s[0] + s[1] - s[2] + s[3])])


def test_mixer_gives_up_yaw_before_roll_pitch_and_thrust() -> None:
    weight = 0.468 * 9.80665
    speeds, saturated = _mixed(weight, 0.05, -0.03, 0.5)  # far more yaw than the rotors have
    assert saturated
    applied = _inputs(speeds)
    np.testing.assert_allclose(applied[:3], [weight, 0.05, -0.03], rtol=1e-9)
    assert 0 < applied[3] < 0.5


def test_mixer_scales_roll_and_pitch_together_when_they_cannot_fit() -> None:
    speeds, saturated = _mixed(4.6, 2.0, 1.0, 0.0)
    applied = _inputs(speeds)
    assert saturated
    assert applied[1] / applied[2] == pytest.approx(2.0, rel=1e-9)
    assert applied[1] < 2.0


@given(st.floats(-5, 20), st.floats(-3, 3), st.floats(-3, 3), st.floats(-0.5, 0.5))
def test_mixer_always_stays_in_limits_and_is_exact_when_it_can_be(
    u1: float, u2: float, u3: float, u4: float
) -> None:
    speeds, saturated = _mixed(u1, u2, u3, u4)
    top = qp.Vehicle.preset("luukkonen2011").rotor_speed_max
    assert top is not None
    assert np.all(speeds >= 0.0) and np.all(speeds <= top * (1 + 1e-12))
    if not saturated:
        np.testing.assert_allclose(_inputs(speeds), [u1, u2, u3, u4], rtol=1e-9, atol=1e-12)


def test_outer_loop_rate_holds_the_attitude_reference() -> None:
    controller = qp.Controller.preset("paper", {"outer_loop_rate": 100.0})
    vehicle = qp.Vehicle.preset("luukkonen2011")
    flight = qp.fly_to(vehicle, HOVER_AT_10M, [1.0, 0.0, 10.0, 0.0], 1.0, controller=controller)
    changes = np.flatnonzero(np.diff(flight.column("pitch_ref")) != 0) + 1
    assert len(changes) > 50
    assert np.all(changes % 10 == 0)
    fast = qp.fly_to(vehicle, HOVER_AT_10M, [1.0, 0.0, 10.0, 0.0], 1.0)
    # a 100 Hz position loop flies nearly the same as the 1 kHz one
    assert np.abs(flight.column("x") - fast.column("x")).max() < 0.01
    with pytest.raises(qp.InputError, match="faster than the simulation step"):
        qp.Simulation(vehicle, HOVER_AT_10M,
                      controller=qp.Controller.preset("paper", {"outer_loop_rate": 5000.0}))


def test_simulation_runs_in_blocks_like_one_flight() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    whole = qp.fly_to(vehicle, HOVER_AT_10M, [1.0, 2.0, 11.0, 0.5], 2.0)
    simulation = qp.Simulation(vehicle, HOVER_AT_10M)
    for _ in range(100):
        simulation.run([1.0, 2.0, 11.0, 0.5], 0.02)
    blocks = simulation.flight()
    assert simulation.time == pytest.approx(2.0)
    np.testing.assert_array_equal(blocks.states, whole.states)
    for column in whole.channels:
        np.testing.assert_array_equal(blocks.column(column), whole.column(column))


def test_controller_validation_and_overrides() -> None:
    tuned = qp.Controller.preset("paper", {"position": {"kp": 0.7}})
    assert tuned.position.kp == 0.7 and tuned.position.kd == 1.238
    assert qp.Controller.presets() == ["geometric", "paper", "pid", "robust"]
    with pytest.raises(ValidationError, match="greater than or equal to 0"):
        qp.Controller.preset("paper", {"attitude": {"roll": {"kp": -1.0}}})
    with pytest.raises(ValidationError, match="Extra inputs"):
        qp.Controller.preset("paper", {"position": {"ki": 0.1}})
    with pytest.raises(ValueError, match="unknown controller preset"):
        qp.Controller.preset("lqr")


def test_closed_loop_divergence_keeps_the_log() -> None:
    # an absurd roll gain drives the body rate past the largest float within a few steps
    controller = qp.Controller.preset("paper", {"attitude": {"roll": {"kp": 1e300, "kd": 0.0}}})
    vehicle = qp.Vehicle.preset("luukkonen2011", rotor_speed_max=None)
    with pytest.raises(qp.FlightDiverged) as caught:
        qp.fly_to(vehicle, HOVER_AT_10M, [0.0, 5.0, 10.0, 0.0], 20.0, controller=controller,
                  ideal=True)
    assert "non-finite" in str(caught.value)
    flight = caught.value.flight
    assert flight.status == "diverged"
    assert len(flight) == round(caught.value.time / flight.dt)
    assert np.all(np.isfinite(flight.states))
    assert "pitch_ref" in flight.columns()


@pytest.mark.parametrize("preset", qp.Vehicle.presets())
def test_derived_gains_give_every_preset_the_papers_closed_loop_poles(preset: str) -> None:
    vehicle = qp.Vehicle.preset(preset)
    reference = qp.Vehicle.preset("luukkonen2011")
    derived = qp.Controller.for_vehicle(vehicle)
    paper = qp.Controller.preset("paper")
    for index, axis in enumerate(("roll", "pitch", "yaw")):
        ours, theirs = getattr(derived.attitude, axis), getattr(paper.attitude, axis)
        np.testing.assert_allclose(
            np.sort(np.roots([vehicle.inertia[index], ours.kd, ours.kp])),
            np.sort(np.roots([reference.inertia[index], theirs.kd, theirs.kp])), rtol=1e-9)
    # the horizontal loop, placed on the roll axis of this vehicle, rounded as in Table 1's preset
    kp, kd = place_horizontal_poles(derived.attitude.roll, vehicle.inertia[0], 0.5, 1.25)
    assert (derived.position.kp, derived.position.kd) == (round(kp, 3), round(kd, 3))
    roll = derived.attitude.roll
    roots = np.roots([vehicle.inertia[0], roll.kd, roll.kp, roll.kp * derived.position.kd,
                      roll.kp * derived.position.kp])
    pair = -0.625 + 1.25 * math.sqrt(0.75) * 1j
    assert np.min(np.abs(roots - pair)) < 1e-3  # only the rounding moves it
    assert np.all(roots.real < 0)


def test_step_experiments_fly_the_vehicles_own_default_gains() -> None:
    crazyflie = qp.Vehicle.preset("crazyflie2")
    for axis in ("pitch", "x", "altitude"):
        result = step_experiment(axis, 1.0 if axis != "pitch" else 0.1, vehicle=crazyflie)
        assert not np.any(result.flight.column("saturated"))
        assert result.info.overshoot_percent <= 2.0 and result.info.steady_state_error < 0.01


@pytest.mark.parametrize("preset", ["paper", "geometric"])
def test_an_attitude_ramp_with_its_rate_fed_forward_lags_less(preset: str) -> None:
    # roll turning at 0.5 rad/s for 0.6 s: with the rate fed forward the inner loop keeps up
    vehicle = qp.Vehicle.preset("luukkonen2011", aerodynamics=None)
    steps = 600
    roll = 0.5 * 0.001 * np.arange(1, steps + 1)
    angles = np.column_stack([roll, np.zeros(steps), np.zeros(steps)])
    lags = []
    for rates in (None, [0.5, 0.0, 0.0]):
        simulation = qp.Simulation(vehicle, HOVER_AT_10M, controller=qp.Controller.preset(preset),
                                   environment=qp.Environment(ground=False))
        simulation.run(angles, 0.6, mode="attitude", rates=rates)
        lags.append(float(roll[-1] - simulation.state[9]))
    assert 0.0 < lags[1] < 0.5 * lags[0], lags


def test_rates_feed_forward_needs_attitude_mode() -> None:
    simulation = qp.Simulation(qp.Vehicle.preset("luukkonen2011"), HOVER_AT_10M)
    with pytest.raises(qp.InputError, match="rates feed-forward needs attitude mode"):
        simulation.run([0.0, 0.0, 10.0, 0.0], 0.1, rates=[0.1, 0.0, 0.0])
