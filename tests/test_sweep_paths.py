"""Sweep paths reach every field of the scenario: the wind (turbulence, gusts, shear), the sensors
and the estimator, the controller's presets and gains, the vehicle, guidance, avoidance and the
simulation; from a base scenario that has the section and from one that does not."""

from __future__ import annotations

import copy
import csv
import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

import quadpilot as qp
from quadpilot.aerodynamics import Aerodynamics
from quadpilot.control import (
    Controller,
    GeometricController,
    PIDController,
    RobustController,
)
from quadpilot.sweep import Sweep, draw_run, load_sweep
from quadpilot.wind import Turbulence, run_seed

# a scenario in still air, on the default vehicle, sensors, estimator and controller
CALM: dict[str, Any] = {"name": "tiny", "waypoints": [[0, 0, 2]],
                        "guidance": {"final_hover": 0.5}, "simulation": {"time_limit": 6}}
TURBULENCE = {"sigma": [1.0, 1.0, 0.5], "scale": [200.0, 200.0, 50.0]}
GUST = {"start": 1.0, "duration": 0.5, "velocity": [1.0, 0.0, 0.0]}
WINDY: dict[str, Any] = {**CALM, "environment": {"wind": {
    "speed": 2.0, "from_direction": 90.0, "turbulence": TURBULENCE, "gusts": [GUST]}}}
DRAG_FREE: dict[str, Any] = {**CALM, "vehicle": {"preset": "luukkonen2011", "aerodynamics": None}}
LAWS = {"paper": Controller, "geometric": GeometricController, "pid": PIDController,
        "robust": RobustController}


def loaded(data: dict[str, Any]) -> dict[str, Any]:
    """The base data as load_sweep gives it to draw_run: the scenario validated and written out
    (a preset name kept as it is, the sensors as their preset and what differs from it)."""
    written: dict[str, Any] = qp.Scenario.model_validate(data).model_dump(mode="json")
    return written


def flown(base: dict[str, Any], *, grid: dict[str, list[Any]] | None = None,
          vary: dict[str, Any] | None = None, runs: int = 1, index: int = 0,
          seed: int = 0) -> tuple[qp.Scenario, dict[str, Any], dict[str, Any]]:
    """Run ``index`` of a sweep over ``base``: its validated scenario, its data and its values;
    checking on the way that the base is left as it was."""
    sweep = Sweep.model_validate({"scenario": "tiny", "runs": runs, "seed": seed,
                                  "grid": grid or {}, "vary": vary or {}})
    before = copy.deepcopy(base)
    data, values = draw_run(sweep, base, index)
    assert base == before
    return qp.Scenario.model_validate(data), data, values


def both_forms(**bases: dict[str, Any]) -> list[Any]:
    """Each base as written in a file and as load_sweep hands it on."""
    return [pytest.param(form(base), id=f"{name}-{form.__name__}")
            for name, base in bases.items() for form in (raw, loaded)]


def raw(data: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(data)


def write_files(folder: Path, scenario: dict[str, Any], sweep: str) -> Path:
    (folder / "tiny.yaml").write_text(json.dumps(scenario), encoding="utf-8")  # JSON is YAML
    path = folder / "sweep.yaml"
    path.write_text("scenario: tiny.yaml\n" + textwrap.dedent(sweep), encoding="utf-8")
    return path


# -- the wind --------------------------------------------------------------------------------


@pytest.mark.parametrize("base", both_forms(calm=CALM, windy=WINDY))
def test_wind_speed_makes_a_wind_or_changes_one(base: dict[str, Any]) -> None:
    windy = base.get("environment", {}).get("wind") is not None
    for index, speed in enumerate([0.0, 3.0]):
        plan, _, values = flown(base, grid={"environment.wind.speed": [0.0, 3.0]},
                                index=index, seed=4)
        wind = plan.environment.wind
        assert wind is not None and wind.speed == speed == values["environment.wind.speed"]
        assert math.hypot(*wind.mean_velocity) == pytest.approx(speed)
        assert wind.seed == run_seed(4, 0)  # replicate 0 of its cell
        if windy:  # the base's other wind fields stay
            assert wind.from_direction == 90.0
            assert wind.turbulence == Turbulence.model_validate(TURBULENCE)
            assert len(wind.gusts) == 1
        else:
            assert wind.turbulence is None and wind.gusts == []


@pytest.mark.parametrize("base", both_forms(calm=CALM, windy=WINDY))
def test_wind_direction_with_a_speed(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.speed": [4.0]},
                       vary={"environment.wind.from_direction": {"choice": [270.0]}})
    assert plan.environment.wind is not None
    assert plan.environment.wind.from_direction == 270.0
    north, east, down = plan.environment.wind.mean_velocity
    assert (north, east, down) == pytest.approx((0.0, 4.0, 0.0))  # from the west, blowing east


def test_wind_direction_alone_in_still_air_is_refused_in_one_line(tmp_path: Path) -> None:
    plan, _, _ = flown(WINDY, grid={"environment.wind.from_direction": [180.0]})
    assert plan.environment.wind is not None and plan.environment.wind.from_direction == 180.0
    path = write_files(tmp_path, CALM, """\
        runs: 2
        grid: {environment.wind.from_direction: [180]}
        """)
    with pytest.raises(qp.InputError) as error:
        load_sweep(path)
    message = str(error.value)
    assert "environment.wind.from_direction: describes a mean wind given by speed" in message
    assert "\n" not in message


@pytest.mark.parametrize("base", both_forms(calm=CALM, windy=WINDY))
@pytest.mark.parametrize("turbulence", ["light", "moderate", "severe", TURBULENCE,
                                        {"sigma": [0.0, 0.0, 0.0], "scale": [1.0, 1.0, 1.0]}])
def test_turbulence_by_its_intensity_or_as_a_mapping(base: dict[str, Any],
                                                     turbulence: Any) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.turbulence": [turbulence]}, seed=2)
    wind = plan.environment.wind
    assert wind is not None and wind.seed == run_seed(2, 0)
    if isinstance(turbulence, str):
        assert wind.turbulence == turbulence and wind.w20 is not None
    else:
        assert wind.turbulence == Turbulence.model_validate(turbulence)


@pytest.mark.parametrize("base", both_forms(windy=WINDY))
def test_turbulence_fields_one_by_one(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, vary={"environment.wind.turbulence.sigma": {
        "uniform": {"low": [0.5, 0.5, 0.2], "high": [0.5, 0.5, 0.2]}}})
    assert plan.environment.wind is not None
    assert plan.environment.wind.turbulence == Turbulence(sigma=(0.5, 0.5, 0.2),
                                                          scale=(200.0, 200.0, 50.0))
    plan, _, _ = flown(base, grid={"environment.wind.turbulence.scale.2": [80.0]})
    assert plan.environment.wind is not None
    assert isinstance(plan.environment.wind.turbulence, Turbulence)
    assert plan.environment.wind.turbulence.scale == (200.0, 200.0, 80.0)


@pytest.mark.parametrize("base", both_forms(calm=CALM))
def test_turbulence_fields_make_the_turbulence_in_still_air(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.turbulence.sigma": [[1.0, 1.0, 1.0]],
                                   "environment.wind.turbulence.scale": [[100.0, 100.0, 30.0]]})
    assert plan.environment.wind is not None
    assert plan.environment.wind.turbulence == Turbulence(sigma=(1.0, 1.0, 1.0),
                                                          scale=(100.0, 100.0, 30.0))


def test_a_turbulence_field_needs_the_turbulence_as_a_mapping(tmp_path: Path) -> None:
    # alone in still air: the mapping lacks its scale, and the check says so
    path = write_files(tmp_path, CALM, """\
        runs: 1
        grid: {environment.wind.turbulence.sigma: [[1, 1, 1]]}
        """)
    with pytest.raises(qp.InputError, match=r"environment\.wind\.turbulence\.scale: required"):
        load_sweep(path)
    # on an intensity word there is no sigma to set
    words = {**CALM, "environment": {"wind": {"speed": 2.0, "turbulence": "light"}}}
    path = write_files(tmp_path, words, """\
        runs: 1
        grid: {environment.wind.turbulence.sigma: [[1, 1, 1]]}
        """)
    with pytest.raises(qp.InputError) as error:
        load_sweep(path)
    message = str(error.value)
    assert "path 'environment.wind.turbulence.sigma'" in message and "'light'" in message
    assert "\n" not in message


@pytest.mark.parametrize("base", both_forms(windy=WINDY))
def test_gust_items(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.gusts.0.start": [2.5],
                                   "environment.wind.gusts.0.velocity": [[0.0, -2.0, 0.5]]},
                       vary={"environment.wind.gusts.0.duration": {"choice": [0.25]}})
    assert plan.environment.wind is not None
    gust = plan.environment.wind.gusts[0]
    assert (gust.start, gust.duration, gust.velocity) == (2.5, 0.25, (0.0, -2.0, 0.5))


@pytest.mark.parametrize("base", both_forms(calm=CALM))
def test_gusts_in_still_air_as_a_list(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.gusts": [[GUST, {**GUST, "start": 3.0}]]})
    assert plan.environment.wind is not None
    assert [gust.start for gust in plan.environment.wind.gusts] == [1.0, 3.0]
    assert plan.environment.wind.speed is None  # gusts alone
    with pytest.raises(qp.InputError, match=r"^path 'environment\.wind\.gusts\.0\.start': "
                                            r"there is no 0 there"):
        flown(base, grid={"environment.wind.gusts.0.start": [2.0]})


@pytest.mark.parametrize("base", both_forms(calm=CALM, windy=WINDY))
def test_shear_fields(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"environment.wind.speed": [3.0],
                                   "environment.wind.shear": ["log", "none"],
                                   "environment.wind.reference_height": [10.0],
                                   "environment.wind.roughness": [0.1]}, index=1)
    wind = plan.environment.wind
    assert wind is not None
    assert (wind.shear, wind.reference_height, wind.roughness) == ("none", 10.0, 0.1)
    assert math.hypot(*wind.mean_at(2.0)) == pytest.approx(3.0)  # no shear: 3 m/s at 2 m
    plan, _, _ = flown(base, grid={"environment.wind.speed": [3.0],
                                   "environment.wind.reference_height": [10.0],
                                   "environment.wind.roughness": [0.1]})
    wind = plan.environment.wind
    assert wind is not None and wind.shear == "log"
    assert math.hypot(*wind.mean_at(2.0)) == pytest.approx(3.0 * math.log(20) / math.log(100))


# -- the sensors and the estimator -----------------------------------------------------------


TYPICAL = {**CALM, "sensors": "typical"}


@pytest.mark.parametrize("base", both_forms(calm=CALM, typical=TYPICAL))
def test_a_grid_of_sensor_presets(base: dict[str, Any]) -> None:
    for index, preset in enumerate(["ideal", "typical"]):
        plan, _, _ = flown(base, grid={"sensors": ["ideal", "typical"]}, index=index, seed=6)
        assert plan.sensors.preset == preset
        assert plan.sensors.gps.horizontal_noise == (0.5 if preset == "typical" else 0.0)
        # the noisy sensors get the replicate's seed, the ideal ones (no noise) none
        assert plan.sensors.seed == (run_seed(6, 0) if preset == "typical" else None)
    for index, preset in enumerate(["ideal", "typical"]):
        plan, _, _ = flown(base, grid={"sensors.preset": ["ideal", "typical"]}, index=index)
        assert plan.sensors.preset == preset


@pytest.mark.parametrize("base", both_forms(calm=CALM, typical=TYPICAL))
@pytest.mark.parametrize(("path", "value"), [("sensors.gps.horizontal_noise", 0.8),
                                             ("sensors.imu.gyro_noise_density", 1e-4),
                                             ("sensors.baro.noise", 0.3),
                                             ("sensors.magnetometer.noise", 3.0),
                                             ("sensors.gps.outages", [[1.0, 2.0]])])
def test_a_sensor_value_on_the_ideal_default_or_a_preset(base: dict[str, Any], path: str,
                                                         value: Any) -> None:
    plan, _, _ = flown(base, grid={path: [value]}, seed=1)
    section, name = path.split(".")[1:]
    got = getattr(getattr(plan.sensors, section), name)
    assert (got if name != "outages" else [list(item) for item in got]) == value
    typical = base.get("sensors") in ("typical", {"preset": "typical", "seed": None})
    assert plan.sensors.preset == ("typical" if typical else "ideal")
    # the preset's other values stay
    assert plan.sensors.gps.vertical_noise == (1.0 if typical else 0.0)
    assert plan.sensors.seed == run_seed(1, 0)  # noise: a seed


@pytest.mark.parametrize("base", both_forms(calm=CALM, typical=TYPICAL))
def test_the_sensors_seed(base: dict[str, Any]) -> None:
    plan, _, values = flown(base, grid={"sensors.gps.horizontal_noise": [0.5]},
                            vary={"sensors.seed": {"choice": [12345]}}, runs=2, index=1)
    assert plan.sensors.seed == 12345 == values["sensors.seed"]  # a seed given is flown


@pytest.mark.parametrize("base", both_forms(calm=CALM, typical=TYPICAL))
def test_a_sensor_value_after_a_grid_of_presets(base: dict[str, Any]) -> None:
    for grid_path in ("sensors", "sensors.preset"):
        for index, preset in enumerate(["ideal", "typical"]):
            plan, _, _ = flown(base, grid={grid_path: ["ideal", "typical"]},
                               vary={"sensors.gps.horizontal_noise": {"choice": [0.9]}},
                               index=index)
            assert plan.sensors.preset == preset and plan.sensors.gps.horizontal_noise == 0.9
            assert plan.sensors.gps.vertical_noise == (1.0 if preset == "typical" else 0.0)


EKF = {**TYPICAL, "estimator": "ekf"}


@pytest.mark.parametrize("base", both_forms(calm=CALM, ekf=EKF))
def test_the_estimator_by_type(base: dict[str, Any]) -> None:
    types = ["ideal", "ekf", "complementary"]
    for path in ("estimator", "estimator.type"):
        for index, kind in enumerate(types):
            plan, _, _ = flown(base, grid={path: types}, index=index)
            assert plan.estimator.type == kind
    plan, _, _ = flown(base, grid={"estimator": ["ekf", "complementary"]},
                       vary={"estimator.initial_attitude_error": {"choice": [[1.0, 2.0, 3.0]]},
                             "estimator.covariance_rate": {"choice": [50.0]}}, index=1)
    assert plan.estimator.type == "complementary"
    assert plan.estimator.initial_attitude_error == (1.0, 2.0, 3.0)
    assert plan.estimator.covariance_rate == 50.0


# -- the controller --------------------------------------------------------------------------


PAPER = {**CALM, "controller": {"preset": "paper"}}


@pytest.mark.parametrize("base", both_forms(calm=CALM, paper=PAPER))
def test_a_grid_of_every_controller_preset(base: dict[str, Any]) -> None:
    presets = Controller.presets()
    assert set(presets) == set(LAWS)
    for index, preset in enumerate(presets):
        plan, _, _ = flown(base, grid={"controller.preset": presets}, index=index)
        assert plan.controller["preset"] == preset
        assert type(plan.build_controller()) is LAWS[preset]


@pytest.mark.parametrize("base", both_forms(calm=CALM, paper=PAPER))
def test_a_gain_on_the_default_controller_or_a_preset(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"controller.position.kp": [0.5]},
                       vary={"controller.attitude.roll.kd": {"choice": [0.45]}})
    controller = plan.build_controller()
    assert isinstance(controller, Controller)
    assert controller.position.kp == 0.5 and controller.attitude.roll.kd == 0.45
    assert plan.controller.get("preset") == base.get("controller", {}).get("preset")
    own = qp.Scenario.model_validate(base).build_controller()
    assert isinstance(own, Controller)
    assert controller.position.kd == own.position.kd  # the other gains are the base's


@pytest.mark.parametrize("base", both_forms(calm=CALM, paper=PAPER))
def test_a_gain_after_a_grid_of_presets(base: dict[str, Any]) -> None:
    presets = Controller.presets()
    for index, preset in enumerate(presets):  # max_tilt: a gain of every law
        plan, _, _ = flown(base, grid={"controller.preset": presets},
                           vary={"controller.position.max_tilt": {"choice": [0.4]}}, index=index)
        controller = plan.build_controller()
        assert type(controller) is LAWS[preset] and controller.position.max_tilt == 0.4
    plan, _, _ = flown(base, grid={"controller.preset": ["paper"],
                                   "controller.position.kp": [0.45]})
    controller = plan.build_controller()
    assert isinstance(controller, Controller) and controller.position.kp == 0.45
    plan, _, _ = flown(base, grid={"controller.preset": ["geometric"],
                                   "controller.attitude.kr": [80.0]})
    controller = plan.build_controller()
    assert isinstance(controller, GeometricController) and controller.attitude.kr == 80.0


# -- the vehicle -----------------------------------------------------------------------------


@pytest.mark.parametrize("base", both_forms(calm=CALM, drag_free=DRAG_FREE,
                                            crazyflie={**CALM, "vehicle": "crazyflie2"}))
def test_the_vehicle_mass(base: dict[str, Any]) -> None:
    preset = qp.Scenario.model_validate(base).build_vehicle()
    plan, _, _ = flown(base, grid={"vehicle.mass": [preset.mass * 1.1]})
    vehicle = plan.build_vehicle()
    assert vehicle.mass == preset.mass * 1.1
    assert vehicle.thrust_coefficient == preset.thrust_coefficient
    assert vehicle.aerodynamics == preset.aerodynamics


@pytest.mark.parametrize("base", both_forms(calm=CALM, drag_free=DRAG_FREE))
def test_a_rotor_drag_on_a_drag_free_vehicle_or_the_preset(base: dict[str, Any]) -> None:
    plan, _, _ = flown(base, grid={"vehicle.aerodynamics.rotor_drag": [2e-4]})
    aerodynamics = plan.build_vehicle().aerodynamics
    if not isinstance(base.get("vehicle"), dict):  # the preset's drag: its other terms stay
        preset = qp.Vehicle.preset("luukkonen2011").aerodynamics
        assert preset is not None
        assert aerodynamics == preset.model_copy(update={"rotor_drag": 2e-4})
    else:  # drag-free: that term alone
        assert aerodynamics == Aerodynamics(rotor_drag=2e-4)


# -- guidance, avoidance, simulation, the rest of the environment ----------------------------


@pytest.mark.parametrize("base", both_forms(calm=CALM, windy=WINDY))
@pytest.mark.parametrize(("path", "value"), [
    ("guidance.cruise_speed", 1.5), ("guidance.final_hover", 1.0), ("guidance.land", True),
    ("guidance.landing_speed", 0.3), ("guidance.max_cross_track", 2.0),
    ("avoidance.method", "paper"), ("avoidance.clearance", 0.5), ("avoidance.lookahead", 3.0),
    ("simulation.dt", 0.002), ("simulation.time_limit", 5.0), ("simulation.log_rate", 100.0),
    ("simulation.attitude", "euler"), ("environment.atmosphere", "none"),
    ("environment.origin_elevation", 1500.0), ("environment.gravity", 9.7),
    ("start", [0.5, 0.0, 0.0]),
    ("waypoints.0", [1.0, 0.0, 2.0]), ("waypoints.0.2", 3.0),
])
def test_the_other_fields(base: dict[str, Any], path: str, value: Any) -> None:
    plan, _, _ = flown(base, grid={path: [value]})
    target: Any = plan
    for key in path.split("."):
        target = target[int(key)] if key.isdigit() else getattr(target, key)
    assert (list(target) if isinstance(target, tuple) else target) == value


# -- offsets: added to the value the base scenario flies, written out or not -----------------


@pytest.mark.parametrize(("base", "path", "value"), [
    pytest.param(loaded(CALM), "vehicle.mass", 0.468, id="preset-vehicle"),  # by its name
    pytest.param(CALM, "vehicle.mass", 0.468, id="default-vehicle"),
    pytest.param(loaded({**CALM, "vehicle": "crazyflie2"}), "vehicle.mass", 0.027,
                 id="crazyflie"),
    pytest.param(loaded(PAPER), "controller.position.kp", 0.586, id="paper-gain"),
    pytest.param(loaded(CALM), "controller.position.kp", 0.586, id="default-gain"),
    pytest.param(loaded(TYPICAL), "sensors.gps.horizontal_noise", 0.5, id="typical-loaded"),
    pytest.param(TYPICAL, "sensors.gps.horizontal_noise", 0.5, id="typical-raw"),
    pytest.param(loaded(CALM), "sensors.gps.horizontal_noise", 0.0, id="ideal"),
    pytest.param(loaded(WINDY), "environment.wind.speed", 2.0, id="written-out"),
])
def test_an_offset_adds_to_the_value_the_base_flies(base: dict[str, Any], path: str,
                                                    value: float) -> None:
    plan, _, values = flown(base, vary={path: {"offset": {"uniform": {"low": 0.01,
                                                                      "high": 0.01}}}})
    assert values[path] == pytest.approx(value + 0.01)
    target: Any = plan.build_vehicle() if path.startswith("vehicle.") else (
        plan.build_controller() if path.startswith("controller.") else plan)
    for key in path.split(".")[1 if path.startswith(("vehicle.", "controller.")) else 0:]:
        target = getattr(target, key)
    assert target == pytest.approx(value + 0.01)


def test_an_offset_follows_the_preset_of_the_grid_cell() -> None:
    for index, noise in enumerate([0.0, 0.5]):
        _, _, values = flown(loaded(CALM), grid={"sensors.preset": ["ideal", "typical"]},
                             vary={"sensors.gps.horizontal_noise": {
                                 "offset": {"uniform": {"low": 0.1, "high": 0.1}}}},
                             index=index)
        assert values["sensors.gps.horizontal_noise"] == pytest.approx(noise + 0.1)


# -- a misspelt path: refused before anything runs -------------------------------------------


MISSPELT = [("environment.wind.sped", "[1.0]"), ("sensors.gps.horizontal_nois", "[0.5]")]


@pytest.mark.parametrize("scenario", [CALM, WINDY, TYPICAL], ids=["calm", "windy", "typical"])
@pytest.mark.parametrize(("path", "values"), MISSPELT)
def test_a_misspelt_nested_path_is_refused(tmp_path: Path, scenario: dict[str, Any], path: str,
                                           values: str) -> None:
    sweep = write_files(tmp_path, scenario, f"runs: 2\ngrid: {{{path}: {values}}}\n")
    with pytest.raises(qp.InputError) as error:
        load_sweep(sweep)
    assert str(error.value) == f"{sweep}: vary/grid path {path!r} is not a scenario field"


@pytest.mark.parametrize(("path", "values"), MISSPELT)
def test_the_command_refuses_a_misspelt_nested_path(tmp_path: Path, path: str,
                                                    values: str) -> None:
    sweep = write_files(tmp_path, CALM, f"runs: 2\nvary: {{{path}: {{choice: {values}}}}}\n")
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "quadpilot", "sweep", str(sweep), "--out",
                           str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1
    assert f"vary/grid path {path!r} is not a scenario field" in done.stderr
    assert not out.exists() or not any(out.iterdir())


# -- end to end ------------------------------------------------------------------------------


def test_a_grid_of_wind_speeds_over_still_air_end_to_end(tmp_path: Path) -> None:
    sweep = write_files(tmp_path, CALM, """\
        runs: 1
        seed: 9
        grid: {environment.wind.speed: [0, 3]}
        """)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "quadpilot", "sweep", str(sweep), "--out",
                           str(out), "--workers", "1"], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    with open(out / "results.csv", encoding="utf-8", newline="") as handle:
        rows = sorted(csv.DictReader(handle), key=lambda row: int(row["run"]))
    assert [row["environment.wind.speed"] for row in rows] == ["0", "3"]
    assert all(row["status"] not in ("invalid", "error") for row in rows), rows
    still, windy = rows
    assert float(still["wind_speed_mean_mps"]) == 0.0 == float(still["wind_speed_max_mps"])
    assert float(windy["wind_speed_mean_mps"]) > 1.0  # 3 m/s at 6.1 m, about 2.3 at 2 m
    # replicate 0 of each cell: the same turbulence seed (the still cell's has no turbulence)
    assert int(windy["wind_seed"]) == run_seed(9, 0) == int(still["wind_seed"])
    assert "wind_speed_mean_mps" in (out / "report.md").read_text(encoding="utf-8")
