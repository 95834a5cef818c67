"""Vehicle presets and validation."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

import quadpilot as qp
from quadpilot.errors import describe_validation_error
from quadpilot.vehicle import PRESETS


def test_luukkonen_preset(vehicle: qp.Vehicle) -> None:
    assert vehicle.mass == 0.468
    assert vehicle.inertia == (4.856e-3, 4.856e-3, 8.801e-3)
    # docs/model.md, "Vehicles": hover Ω ≈ 620.5 rad/s; thrust-to-weight 2 gives Ωmax ≈ 878 rad/s
    assert vehicle.hover_rotor_speed(qp.Environment(), 0.0) == pytest.approx(620.5, abs=0.1)
    assert vehicle.rotor_speed_max == pytest.approx(877.5, abs=0.1)
    assert vehicle.rotor_speed_max == pytest.approx(
        math.sqrt(2) * vehicle.hover_rotor_speed(qp.Environment(), 0.0), rel=1e-12
    )


def test_crazyflie_preset_converts_rpm_to_rad_per_second() -> None:
    crazyflie = qp.Vehicle.preset("crazyflie2")
    rpm = 2 * math.pi / 60
    assert crazyflie.thrust_coefficient == pytest.approx(3.16e-10 / rpm**2, rel=1e-12)
    assert crazyflie.drag_coefficient == pytest.approx(7.94e-12 / rpm**2, rel=1e-12)
    # thrust = kf · RPM² must be the same whichever unit the speed is in
    speed_rpm = 15000.0
    assert crazyflie.thrust_coefficient * (speed_rpm * rpm) ** 2 == pytest.approx(
        3.16e-10 * speed_rpm**2, rel=1e-12
    )
    # hover at about 16 000 RPM, as the Crazyflie does
    hover_rpm = crazyflie.hover_rotor_speed(qp.Environment(), 0.0) / rpm
    assert 14000 < hover_rpm < 16000


def test_every_preset_cites_its_source() -> None:
    assert set(qp.Vehicle.presets()) == {"luukkonen2011", "crazyflie2"}
    for entry in PRESETS.values():
        assert len(entry["source"]) > 40


def test_overrides_and_unknown_preset() -> None:
    heavy = qp.Vehicle.preset("luukkonen2011", mass=0.6)
    assert heavy.mass == 0.6
    with pytest.raises(ValueError, match="unknown vehicle preset 'x500'"):
        qp.Vehicle.preset("x500")


def test_hover_speed_rises_with_density_ratio_square_root(vehicle: qp.Vehicle) -> None:
    from fluids.atmosphere import ATMOSPHERE_1976

    env = qp.Environment(atmosphere="coesa76")
    ratio = ATMOSPHERE_1976(0.0).rho / ATMOSPHERE_1976(1000.0).rho
    assert vehicle.hover_rotor_speed(env, 1000.0) == pytest.approx(
        vehicle.hover_rotor_speed(env, 0.0) * math.sqrt(ratio), rel=1e-12
    )
    assert vehicle.hover_rotor_speed(env, 1000.0) > vehicle.hover_rotor_speed(env, 0.0) * 1.04


BAD_VEHICLES = [
    ({"mass": 0.0}, "mass", "greater than 0"),
    ({"mass": -1.0}, "mass", "greater than 0"),
    ({"mass": math.nan}, "mass", "finite"),
    ({"arm_length": math.inf}, "arm_length", "finite"),
    ({"thrust_coefficient": 0.0}, "thrust_coefficient", "greater than 0"),
    ({"inertia": (4.8e-3, -1.0, 8.8e-3)}, "inertia.1", "greater than 0"),
    ({"inertia": (1e-3, 1e-3, 8.8e-3)}, "inertia", "not a rigid body"),
    ({"inertia": (1e-3, 1e-3)}, "inertia", "required, but missing"),
    ({"rotor_speed_min": 900.0, "rotor_speed_max": 800.0}, "rotor_speed_min", "above"),
    ({"rotor_speed_min": -1.0}, "rotor_speed_min", "greater than or equal to 0"),
    ({"motor_time_constant": -0.01}, "motor_time_constant", "greater than or equal"),
    ({"wingspan": 1.0}, "wingspan", "unknown field"),
    ({"mass": "heavy"}, "mass", "must be a number"),
]


@pytest.mark.parametrize(("overrides", "field", "problem"), BAD_VEHICLES)
def test_impossible_vehicles_are_refused(
    overrides: dict[str, object], field: str, problem: str
) -> None:
    with pytest.raises(ValidationError) as error:
        qp.Vehicle.preset("luukkonen2011", **overrides)
    line = describe_validation_error(error.value, "vehicle")
    assert "\n" not in line
    assert line.startswith("vehicle: ")
    assert field in line
    assert problem in line


def test_vehicle_is_immutable(vehicle: qp.Vehicle) -> None:
    with pytest.raises(ValidationError):
        vehicle.mass = 1.0
