"""The controllers for moving air: the flight stacks' PID cascade and the INDI ``robust`` law.

Against physics: a steady wind held with no offset (the paper's PD and Lee's law cannot), a step
of force rejected within a stated time, the INDI estimate equal to the force the hover balances,
the integrals' protection against wind-up on the ground and at the tilt limit; and against the
house: presets, validation, a batch that mixes every law, the command line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydantic import ValidationError

import quadpilot as qp
from quadpilot.batch import fly_batch
from quadpilot.core import gains as G
from quadpilot.core import state as S

VEHICLE = qp.Vehicle.preset("luukkonen2011")  # with its aerodynamics: the wind pushes it
HOVER_10M = [0.0, 0.0, -10.0] + [0.0] * 9
EAST_WIND = qp.Environment(wind=qp.Wind(velocity=(0.0, 5.0, 0.0)))  # a steady 5 m/s


def _position_error(flight: qp.Flight, target: tuple[float, float, float]) -> np.ndarray:
    """Distance (m) of every logged state from ``target`` = (x, y, altitude)."""
    north, east, altitude = target
    return np.asarray(np.sqrt((flight.states[:, S.X] - north) ** 2
                              + (flight.states[:, S.Y] - east) ** 2
                              + (-flight.states[:, S.Z] - altitude) ** 2))


def _hover_in_wind(preset: str, seconds: float) -> tuple[qp.Simulation, qp.Flight]:
    """Hover at 10 m from rest, level, in the steady wind that starts with the flight: for the
    vehicle a step of drag force at t = 0."""
    simulation = qp.Simulation(VEHICLE, HOVER_10M, controller=qp.Controller.preset(preset),
                               environment=EAST_WIND)
    simulation.run([0.0, 0.0, 10.0, 0.0], seconds, mode="position")
    return simulation, simulation.flight()


@pytest.mark.parametrize("preset", ["pid", "robust"])
def test_a_steady_wind_leaves_no_hover_offset_after_10_s(preset: str) -> None:
    """The issue's target: in a steady 5 m/s wind with aerodynamics on, ≤ 1 cm after 10 s."""
    _, flight = _hover_in_wind(preset, 15.0)
    error = _position_error(flight, (0.0, 0.0, 10.0))
    assert error[flight.t >= 10.0].max() <= 0.01
    assert error.max() > 0.05  # the wind did push it: the test is not of a vehicle in calm air


@pytest.mark.parametrize("preset", ["paper", "geometric"])
def test_the_laws_without_integral_action_hold_off_downwind(preset: str) -> None:
    _, flight = _hover_in_wind(preset, 15.0)
    assert flight.states[-1, S.Y] > 0.5  # held downwind (east), more than half a metre


def test_robust_rejects_a_step_of_force_to_a_millimetre_within_4_s() -> None:
    """The property that makes INDI robust: the wind's drag, a step of 1.27 N (2.7 m/s² on
    0.468 kg) at t = 0, is measured and cancelled without being modelled.  Measured: the error
    peaks at 0.10 m at 0.67 s and stays under 1 cm from 2.7 s, under 1 mm from 3.9 s on; at
    15 s it is 6e-12 m."""
    _, flight = _hover_in_wind("robust", 15.0)
    error = _position_error(flight, (0.0, 0.0, 10.0))
    assert error.max() < 0.12
    assert error[flight.t >= 4.0].max() < 1e-3
    assert error[-1] < 1e-9


def test_the_indi_estimate_is_the_force_the_hover_balances() -> None:
    """At rest in the steady wind the drag is exactly what the thrust leans against:
    d = −g e3 − (u1/m) R e3 (NED, per unit mass).  The law's estimate must be it."""
    simulation, flight = _hover_in_wind("robust", 15.0)
    memory = simulation.checkpoint().memory
    estimate = memory[G.MEMORY_FORCE_DISTURBANCE:G.MEMORY_FORCE_DISTURBANCE + 3]
    assert flight.quaternion is not None
    qw, qx, qy, qz = flight.quaternion[-1]
    body_down = np.array([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx),
                          1 - 2 * (qx * qx + qy * qy)])  # R e3
    thrust = flight.column("u1")[-1]
    balance = -np.array([0.0, 0.0, 9.80665]) + thrust / VEHICLE.mass * body_down
    np.testing.assert_allclose(estimate, balance, atol=1e-6)
    assert estimate[1] > 2.0  # the drag pushes east, about 2.7 m/s²


def _force_estimate(simulation: qp.Simulation) -> np.ndarray:
    memory = simulation.checkpoint().memory
    return memory[G.MEMORY_FORCE_DISTURBANCE:G.MEMORY_FORCE_DISTURBANCE + 3]


def test_indi_sees_no_disturbance_where_there_is_none() -> None:
    """Drag-free, in still air, nothing acts but gravity and the rotors, so the estimates must
    stay near zero: through a take-off after two seconds at rest on the ground (the ground's
    push must not leak into the filters: it read −3.55 m/s² at lift-off before they were
    restarted on the ground), on an ideal vehicle from its first step (the inputs of a step
    before the first are unknown: it sank 14 mm before the filters started at the estimate
    zero), and through a hard attitude sweep (the gyroscopic term filtered with the rotors'
    torque: 2.6e-3 N·m of false torque before; measured now 2.2e-5, 7e-7 m/s² at take-off)."""
    vehicle = qp.Vehicle.preset("luukkonen2011", aerodynamics=None)
    robust = qp.Controller.preset("robust")
    simulation = qp.Simulation(vehicle, [0.0] * 12, controller=robust)
    simulation.run([0.0, 0.0, 0.0, 0.0], 2.0, mode="position")
    worst = 0.0
    for _ in range(60):
        simulation.run([0.0, 0.0, 2.0, 0.0], 0.005, mode="position")
        worst = max(worst, float(np.abs(_force_estimate(simulation)).max()))
    assert -simulation.flight().states[-1, S.Z] > 0.1  # it did take off
    assert worst < 1e-4
    ideal = qp.fly_to(vehicle, HOVER_10M, [0.0, 0.0, 10.0, 0.0], 2.0, controller=robust,
                      ideal=True, environment=qp.Environment(ground=False))
    assert np.abs(ideal.states[:, S.Z] + 10.0).max() < 1e-9
    sweep = qp.Simulation(vehicle, HOVER_10M, controller=robust,
                          environment=qp.Environment(ground=False))
    t = np.arange(0.0, 3.0, 0.001)
    attitudes = np.column_stack([0.5 * np.sin(3 * t), 0.5 * np.cos(2 * t), 2 * t])
    worst = 0.0
    for block in range(30):
        sweep.run(attitudes[block * 100:(block + 1) * 100], 0.1, mode="attitude")
        memory = sweep.checkpoint().memory
        torque = memory[G.MEMORY_TORQUE_DISTURBANCE:G.MEMORY_TORQUE_DISTURBANCE + 3]
        worst = max(worst, float(np.abs(torque).max()))
    assert worst < 2e-4


def test_pid_integrates_nothing_while_the_ground_holds_it() -> None:
    """Resting on the ground and asked for a point below it, the PID sees a velocity error
    forever; its integrals must stay zero, and on a later climb to 2 m it must not overshoot by
    what a wound-up integral would add (measured: it comes up to 1.9993 m in 8 s, no
    overshoot)."""
    start = [0.0] * 12  # on the ground
    simulation = qp.Simulation(VEHICLE, start, controller=qp.Controller.preset("pid"))
    simulation.run([0.0, 0.0, -1.0, 0.0], 5.0, mode="position")
    memory = simulation.checkpoint().memory
    assert np.all(memory[G.MEMORY_VELOCITY_INTEGRAL:G.MEMORY_VELOCITY_INTEGRAL + 3] == 0.0)
    assert np.all(memory[G.MEMORY_RATE_INTEGRAL:G.MEMORY_RATE_INTEGRAL + 3] == 0.0)
    assert simulation.flight().states[-1, S.Z] == 0.0  # it did stay down
    simulation.run([0.0, 0.0, 2.0, 0.0], 8.0, mode="position")
    altitude = -simulation.flight().states[:, S.Z]
    assert altitude.max() < 2.0 + 0.02
    assert abs(altitude[-1] - 2.0) < 0.01


def test_pid_velocity_integral_stays_clamped_and_frozen_at_the_tilt_limit() -> None:
    """A 60 m dash holds the tilt limit for seconds with a large velocity error; the integral
    must neither pass its limit nor grow while the limit acts, so the arrival does not overshoot.
    Measured: the integral is still 0 three seconds in, the overshoot 1e-6 m."""
    controller = qp.Controller.preset("pid")
    simulation = qp.Simulation(VEHICLE, HOVER_10M, controller=controller,
                               environment=qp.Environment(ground=False))
    simulation.run([60.0, 0.0, 10.0, 0.0], 3.0, mode="position")  # mid-dash, leaning hard
    integral = simulation.checkpoint().memory[G.MEMORY_VELOCITY_INTEGRAL]
    assert integral == 0.0 < controller.velocity.integral_limit  # frozen all along the dash
    simulation.run([60.0, 0.0, 10.0, 0.0], 27.0, mode="position")
    north = simulation.flight().states[:, S.X]
    assert north.max() - 60.0 < 0.05
    assert abs(north[-1] - 60.0) < 0.01


@pytest.mark.parametrize("preset", ["pid", "robust"])
def test_the_attitude_loop_alone_follows_a_step(preset: str) -> None:
    """Attitude mode (the paper's step experiments): a 0.3 rad roll step, thrust at the
    weight, settles within 2 % in a second."""
    flight = qp.hold_attitude(VEHICLE, HOVER_10M, [0.3, 0.0, 0.0], 2.0,
                              controller=qp.Controller.preset(preset),
                              environment=qp.Environment(ground=False))
    roll = flight.states[:, S.ROLL]
    assert abs(roll[-1] - 0.3) < 0.3 * 0.02
    assert np.all(np.abs(roll[flight.t >= 1.0] - 0.3) < 0.3 * 0.02)


@pytest.mark.parametrize("preset", ["pid", "robust"])
def test_the_paper_square_in_still_air(preset: str) -> None:
    plan = qp.load_scenario("paper-square")
    data = plan.model_dump(mode="python")
    data["controller"] = {"preset": preset}
    summary = qp.fly(qp.Scenario.model_validate(data)).summary()
    assert summary["status"] == "completed"
    assert summary["rms_cross_track_m"] < 0.005


def test_a_batch_mixes_every_law_and_flies_each_as_alone() -> None:
    laws: list[qp.ControlLaw] = [qp.Controller.preset(name) for name in
                                 ("paper", "pid", "robust", "geometric")]
    starts = np.array([HOVER_10M] * 4)
    setpoints = np.array([[1.0, -1.0, 11.0, 0.3]] * 4)
    result = fly_batch(VEHICLE, starts, setpoints, 3.0, controllers=laws,
                       environments=EAST_WIND)
    finals = []
    for j, law in enumerate(laws):
        alone = qp.fly_to(VEHICLE, starts[j], setpoints[j], 3.0, controller=law,
                          environment=EAST_WIND)
        np.testing.assert_array_equal(result.flight(j).states, alone.states)
        finals.append(alone.states[-1, S.Y])
    assert len({round(value, 6) for value in finals}) == 4  # four different laws flew


def test_presets_and_overrides() -> None:
    pid = qp.Controller.preset("pid", {"velocity": {"horizontal": {"ki": 3.0}}})
    assert isinstance(pid, qp.PIDController)
    assert pid.velocity.horizontal.ki == 3.0 and pid.velocity.horizontal.kp == 5.0
    robust = qp.Controller.preset("robust", {"filter_cutoff": 10.0})
    assert isinstance(robust, qp.RobustController)
    assert robust.filter_cutoff == 10.0 and robust.attitude.kr == 100.0
    assert math.isclose(robust.position.max_tilt, math.radians(50.0))
    gains = robust.pack(0.002)
    assert gains[G.LAW] == G.LAW_INDI and gains[G.TIME_STEP] == 0.002
    assert gains[G.INDI_FILTER_CUTOFF] == 10.0 and gains[G.PID_RATE_KP] == 0.0
    assert pid.pack(0.001)[G.LAW] == G.LAW_PID
    names = [name for name, _ in qp.Controller.describe_presets()]
    assert sorted(names) == qp.Controller.presets() == ["geometric", "paper", "pid", "robust"]
    with pytest.raises(ValidationError, match="greater than 0"):
        qp.Controller.preset("pid", {"rate": {"roll_pitch": {"kp": -1.0}}})
    with pytest.raises(ValidationError, match="greater than 0"):
        qp.Controller.preset("robust", {"filter_cutoff": 0.0})
    with pytest.raises(ValidationError, match="Extra inputs"):
        qp.Controller.preset("robust", {"position": {"kp": 1.0}})
    with pytest.raises(ValueError, match=r"unknown controller preset 'lqr'.*robust"):
        qp.Controller.preset("lqr")


def test_a_preset_that_saturates_a_weak_vehicle_is_refused() -> None:
    greedy = qp.Controller.preset("pid", {"attitude": {"roll_pitch": 5000.0}})
    problem = greedy.misfit(VEHICLE)
    assert problem is not None and "saturate" in problem and "body x" in problem
    assert qp.Controller.preset("pid").misfit(VEHICLE) is None
    assert qp.Controller.preset("robust").misfit(qp.Vehicle.preset("crazyflie2")) is None


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "quadpilot", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_quadpilot_controllers_lists_every_preset_on_one_line_each(tmp_path: Path) -> None:
    done = _cli("controllers", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert [line.split(":")[0] for line in lines] == ["paper", "pid", "robust", "geometric"]


@pytest.mark.parametrize(("controller", "expected"), [
    ("{preset: robust, filter_cutoff: -5}", "controller.filter_cutoff"),
    ("{preset: pid, velocity: {horizontal: {kp: 0}}}", "controller.velocity.horizontal.kp"),
    ("{preset: lqr}", "unknown controller preset 'lqr'"),
])
def test_bad_gains_are_one_line_and_exit_2(tmp_path: Path, controller: str,
                                           expected: str) -> None:
    data = yaml.safe_load(qp.load_scenario("paper-square").to_yaml())
    data["controller"] = yaml.safe_load(controller)
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(data), encoding="utf-8")
    done = _cli("fly", str(scenario), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 2
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and expected in message and "Traceback" not in message
    assert not (tmp_path / "out").exists()

