"""Sensors and state estimation (issue 13): the noise models against their Allan deviations, the
barometer against the 1976 standard atmosphere, the EKF against the truth (exactly, with no noise;
consistently, over a Monte Carlo of seeds), its convergence from a wrong attitude, a GPS outage,
and what the controller and guidance fly on."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from fluids.atmosphere import ATMOSPHERE_1976
from scipy import stats

import quadpilot as qp
from quadpilot.core import params as P
from quadpilot.core import sensors as core_sensors
from quadpilot.core.atmosphere import EARTH_RADIUS
from quadpilot.sensors import Estimator, Sensors

SQUARE = qp.load_scenario("paper-square")
TENTH = SQUARE.simulation.model_copy(update={"log_rate": 10.0})
EKF = Estimator(type="ekf")


def sensed(preset: str = "typical", **fields: object) -> Sensors:
    """Sensors from ``preset`` with some fields set (sections as mappings, as in a file)."""
    return Sensors.model_validate({"preset": preset, **fields})


def flown(scenario: qp.Scenario = SQUARE, **update: object) -> qp.Mission:
    return qp.fly(scenario.model_copy(update=update))


def allan_deviation(rate: np.ndarray, interval: float, taus: np.ndarray) -> np.ndarray:
    """The overlapping Allan deviation of a rate sampled every ``interval`` s, at ``taus``."""
    angle = np.concatenate([[0.0], np.cumsum(rate) * interval])
    deviations = []
    for tau in taus:
        m = round(tau / interval)
        second = angle[2 * m :] - 2.0 * angle[m:-m] + angle[: -2 * m]
        deviations.append(math.sqrt(np.mean(second**2) / (2.0 * (m * interval) ** 2)))
    return np.array(deviations)


# --- the noise models ------------------------------------------------------------------------

def test_the_gyro_allan_deviation_at_one_second_is_its_noise_density() -> None:
    density = 4.9e-5
    sensors = sensed(imu={"gyro_bias_random_walk": 0.0})
    assert sensors.imu.gyro_noise_density == pytest.approx(density, rel=0.01)
    t, gyro, accel = qp.sensors.imu_at_rest(sensors, 600.0, seed=7)
    assert t.shape == (600_000,) and gyro.shape == accel.shape == (600_000, 3)
    for axis in range(3):
        deviation = allan_deviation(gyro[:, axis], 0.001, np.array([1.0]))[0]
        assert deviation == pytest.approx(sensors.imu.gyro_noise_density, rel=0.10)
    # at rest and level the accelerometer reads the reaction to gravity, up: −g on z (FRD)
    assert accel[:, 2].mean() == pytest.approx(-9.80665, abs=0.3)


def test_the_long_tau_slope_of_the_allan_deviation_shows_the_bias_random_walk() -> None:
    walk = 2e-4  # rad/s²/√Hz, with the white noise far below it at long τ
    sensors = sensed(imu={"rate": 50.0, "gyro_noise_density": 1e-6,
                                             "gyro_bias_random_walk": walk})
    _, gyro, _ = qp.sensors.imu_at_rest(sensors, 4000.0, seed=3)
    taus = np.array([20.0, 200.0])
    for axis in range(3):
        deviation = allan_deviation(gyro[:, axis], 0.02, taus)
        slope = math.log(deviation[1] / deviation[0]) / math.log(taus[1] / taus[0])
        assert slope == pytest.approx(0.5, abs=0.15)  # K·√(τ/3): a half-power slope
        assert deviation[0] == pytest.approx(walk * math.sqrt(taus[0] / 3.0), rel=0.3)


def test_the_imu_at_rest_is_reproducible_and_seeded() -> None:
    sensors = Sensors(preset="typical")
    first = qp.sensors.imu_at_rest(sensors, 0.5, seed=1)
    again = qp.sensors.imu_at_rest(sensors, 0.5, seed=1)
    other = qp.sensors.imu_at_rest(sensors, 0.5, seed=2)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.array_equal(first[1], other[1])


@pytest.mark.parametrize("altitude", [0.0, 1000.0, 10999.0, 11000.0, 15000.0, 25000.0, 50000.0])
def test_the_barometer_reads_the_pressure_altitude_of_the_standard_atmosphere(
        altitude: float) -> None:
    pressure = float(ATMOSPHERE_1976(altitude).P)
    geopotential = EARTH_RADIUS * altitude / (EARTH_RADIUS + altitude)
    assert core_sensors.pressure_altitude(pressure) == pytest.approx(geopotential, abs=1e-6)
    assert core_sensors.geometric_altitude(geopotential) == pytest.approx(altitude, abs=1e-6)
    params = np.zeros(P.SIZE)
    params[P.ATMOSPHERE] = P.ATMOSPHERE_COESA76
    params[P.ORIGIN_ELEVATION] = altitude - 10.0
    assert core_sensors.barometer_reading(params, 10.0) == pytest.approx(geopotential, abs=1e-6)


def test_the_gps_error_is_a_gauss_markov_process_of_its_sigma_and_correlation_time() -> None:
    gps = {"horizontal_noise": 2.0, "correlation_time": 3.0, "delay": 0.0, "velocity_noise": 0.0}
    scenario = SQUARE.model_copy(update={
        "waypoints": [(0.0, 0.0, 10.0)], "guidance": SQUARE.guidance.model_copy(
            update={"final_hover": 600.0}),
        "sensors": sensed(gps=gps, seed=11)})
    flight = qp.fly(scenario).flight
    fixes = np.flatnonzero(np.diff(flight.column("gps_x")) != 0.0) + 1
    for axis in ("x", "y"):
        error = flight.column(f"gps_{axis}")[fixes] - flight.column(axis)[fixes]
        assert np.std(error) == pytest.approx(2.0, rel=0.15)
        # fix to fix (0.1 s) the error keeps exp(−0.1/τ) of itself: the correlation time back
        neighbour = np.corrcoef(error[:-1], error[1:])[0, 1]
        assert -0.1 / math.log(neighbour) == pytest.approx(3.0, rel=0.2)


# --- the EKF ---------------------------------------------------------------------------------

def test_with_no_noise_the_ekf_follows_the_truth_to_numerical_precision() -> None:
    mission = flown(sensors=Sensors(), estimator=EKF)
    flight = mission.flight
    assert mission.status == "completed"
    for name in ("x", "y", "altitude"):
        assert np.abs(flight.column(f"{name}_est") - flight.column(name)).max() < 1e-6
    for name in ("u", "v", "w"):
        assert np.abs(flight.column(f"{name}_est") - flight.column(name)).max() < 1e-6
    for name in ("roll", "pitch", "yaw"):
        assert np.abs(flight.column(f"{name}_est") - flight.column(name)).max() < 1e-8
    # the rates are the IMU's, each the mean over the step just flown: a step's change apart
    assert np.abs(flight.column("p_est") - flight.column("p")).max() < 0.01
    # and so the flight is the one flown on the truth, to the controller's sensitivity
    truth = flown().flight
    assert np.abs(flight.states[:, :3] - truth.states[:, :3]).max() < 1e-3


def test_the_ekf_is_consistent_over_a_monte_carlo_of_seeds() -> None:
    """The average NEES over M runs at each time lies in the χ² interval of M·9 degrees of
    freedom, and so does its mean over the flight: the filter is neither over- nor
    under-confident."""
    runs = 20
    nees = []
    for seed in range(runs):
        mission = flown(sensors=Sensors(preset="typical", seed=seed), estimator=EKF,
                        simulation=TENTH)
        assert mission.status == "completed"
        nees.append(mission.flight.column("nees")[20:600])  # from 2 s: the first propagation
    average = np.mean(nees, axis=0)
    low, high = stats.chi2.ppf([0.005, 0.995], 9 * runs) / runs
    assert np.mean((average >= low) & (average <= high)) >= 0.95
    assert low < average.mean() < high


def test_the_ekf_is_consistent_with_a_correlated_gps() -> None:
    runs = 20
    gps = {"correlation_time": 5.0, "horizontal_noise": 1.0}
    means = [flown(sensors=sensed(gps=gps, seed=seed), estimator=EKF,
                   simulation=TENTH).flight.column("nees")[20:600] for seed in range(runs)]
    average = np.mean(means, axis=0)
    low, high = stats.chi2.ppf([0.005, 0.995], 9 * runs) / runs
    assert np.mean((average >= low) & (average <= high)) >= 0.95


def test_with_typical_sensors_the_estimate_is_well_below_the_gps_noise() -> None:
    # windy-square needs a law that holds against the wind (the paper's cascade is blown away
    # on the truth as well, docs/control.md)
    for name, controller in (("paper-square", "paper"), ("paper-hurdle", "paper"),
                             ("windy-square", "robust"), ("windy-square", "pid")):
        mission = flown(qp.load_scenario(name), sensors=Sensors(preset="typical"),
                        estimator=EKF, controller={"preset": controller})
        summary = mission.summary()
        assert mission.status == "completed", (name, mission.message)
        assert summary["estimation_rms_horizontal_m"] < 0.25 * summary["gps_rms_horizontal_m"]
        assert summary["gps_rms_horizontal_m"] == pytest.approx(0.5 * math.sqrt(2.0), rel=0.1)
        assert summary["estimation_rms_attitude_deg"] < 1.0
        assert 4.0 < summary["estimation_nees_mean"] < 20.0  # one run: a loose check


@pytest.mark.parametrize("imu_rate", [333.0, 250.0])
def test_an_imu_slower_than_the_loop_keeps_the_ekf_consistent(imu_rate: float) -> None:
    """The other sensors are read with the IMU, so that the estimate they are compared with is
    of the same instant (read between IMU samples, against an estimate up to one IMU period old,
    a review measured a NEES of 17 800 with no noise at 333 Hz)."""
    mission = flown(sensors=sensed("ideal", imu={"rate": imu_rate}), estimator=EKF)
    summary = mission.summary()
    assert mission.status == "completed"
    assert summary["estimation_nees_mean"] < 9.0
    # what the controller flew on is held between IMU samples: at most a period's motion off
    assert summary["estimation_rms_position_m"] < 2.5 / imu_rate


def test_the_nees_is_measured_whatever_the_covariance_rate() -> None:
    for rate in (100.0, 50.0, 20.0):  # at or below the barometer's and the compass's 50 Hz too
        mission = flown(sensors=Sensors(preset="typical"), simulation=TENTH,
                        estimator=Estimator(type="ekf", covariance_rate=rate))
        assert mission.summary()["estimation_nees_mean"] is not None, rate
        assert np.isfinite(mission.flight.column("nees")[-1])


def test_the_ekf_converges_from_a_wrong_initial_attitude() -> None:
    hover = SQUARE.model_copy(update={
        "waypoints": [(0.0, 0.0, 10.0)],
        "guidance": SQUARE.guidance.model_copy(update={"final_hover": 30.0}),
        "simulation": TENTH, "sensors": Sensors(preset="typical"),
        "estimator": Estimator(type="ekf", initial_attitude_error=(8.0, -8.0, 40.0))})
    mission = qp.fly(hover)
    flight = mission.flight
    assert mission.status == "completed"
    errors = {name: np.degrees(np.abs(flight.column(f"{name}_est") - flight.column(name)))
              for name in ("roll", "pitch", "yaw")}
    assert errors["roll"][0] == pytest.approx(8.0, abs=0.5)
    assert errors["pitch"][0] == pytest.approx(8.0, abs=0.5)
    # the first compass reading already takes out the heading error, as the covariance allows
    assert errors["yaw"][0] < 3.0
    late = flight.t > 20.0
    for name in ("roll", "pitch", "yaw"):
        assert errors[name][late].max() < 1.0, name
    assert np.all(np.isfinite(flight.column("nees")[late]))


def test_a_gps_outage_degrades_gracefully_and_recovers() -> None:
    outage = (25.0, 40.0)
    mission = flown(sensors=sensed(gps={"outages": [outage]}),
                    estimator=EKF, simulation=TENTH)
    flight = mission.flight
    assert mission.status == "completed"
    t = flight.t
    horizontal = np.hypot(flight.column("x_est") - flight.column("x"),
                          flight.column("y_est") - flight.column("y"))
    sigma = np.hypot(flight.column("x_std"), flight.column("y_std"))
    before = (t > 15.0) & (t < outage[0])
    during = (t > outage[0] + 0.2) & (t < outage[1])
    after = t > outage[1] + 10.0
    # no fix arrives in the outage: the GPS columns hold the last one
    taken = t - 0.11
    inside = (taken > outage[0] + 0.1) & (taken < outage[1])
    assert np.ptp(flight.column("gps_x")[inside]) == 0.0
    assert sigma[during].max() > 3.0 * sigma[before].max()  # it knows it is drifting
    assert np.all(horizontal[during] < 3.0 * sigma[during] + 0.05)  # and by how much
    assert horizontal[during].max() < 3.0  # the IMU, baro and compass hold it near the route
    assert horizontal[after].max() < 0.4 and sigma[after].max() < 2.0 * sigma[before].max()


def test_the_complementary_filter_flies_the_route_without_a_covariance() -> None:
    mission = flown(sensors=Sensors(preset="typical"), estimator=Estimator(type="complementary"))
    summary = mission.summary()
    assert mission.status == "completed"
    assert summary["estimation_nees_mean"] is None
    assert np.all(np.isnan(mission.flight.column("x_std")))
    assert summary["estimation_rms_horizontal_m"] < summary["gps_rms_horizontal_m"]


# --- what is flown on, and what is logged ------------------------------------------------------

def test_guidance_and_the_controller_fly_on_the_estimate() -> None:
    """A GPS that is off by the same 2.5 m north all flight (a correlation time far longer than
    the flight) fools the estimate, and the vehicle flies the whole route 2.5 m south of where it
    believes it is."""
    frozen = {"correlation_time": 1e9, "horizontal_noise": 3.0, "vertical_noise": 0.0,
              "velocity_noise": 0.0, "delay": 0.0}
    mission = flown(sensors=sensed(gps=frozen, seed=4), estimator=EKF)
    flight = mission.flight
    offset = flight.column("x_est") - flight.column("x")
    late = flight.t > 10.0
    assert abs(offset[late].mean()) > 1.0
    assert np.ptp(offset[late]) < 0.3  # the same offset all along
    reached = mission.reached_times
    assert len(reached) == len(SQUARE.waypoints)
    # at the last waypoint the estimate, not the truth, is where the waypoint is
    last = flight.t >= reached[-1]
    assert abs(flight.column("x_est")[last][0] - SQUARE.positions[-1][0]) < 0.5
    assert abs(flight.column("x")[last][0] - SQUARE.positions[-1][0]) > 1.0


def test_typical_sensors_with_the_ideal_estimator_log_the_samples_and_fly_the_truth() -> None:
    with_sensors = flown(sensors=Sensors(preset="typical"))
    truth = flown()
    assert np.array_equal(with_sensors.flight.states, truth.flight.states)
    assert "gyro_x" in with_sensors.flight.channels and "x_est" in with_sensors.flight.channels
    summary = with_sensors.summary()
    assert summary["estimation_rms_position_m"] is None
    assert summary["gps_rms_horizontal_m"] == pytest.approx(0.5 * math.sqrt(2.0), rel=0.1)
    assert "gyro_x" not in truth.flight.channels  # nothing is sampled by default
    assert truth.summary()["gps_rms_horizontal_m"] is None


def test_sensor_noise_is_reproducible_and_differs_by_seed() -> None:
    first = flown(sensors=Sensors(preset="typical", seed=5), estimator=EKF, simulation=TENTH)
    again = flown(sensors=Sensors(preset="typical", seed=5), estimator=EKF, simulation=TENTH)
    other = flown(sensors=Sensors(preset="typical", seed=6), estimator=EKF, simulation=TENTH)
    assert np.array_equal(first.flight.states, again.flight.states)
    assert np.array_equal(first.flight.column("gyro_x"), again.flight.column("gyro_x"),
                          equal_nan=True)  # (no sample before the first step)
    assert not np.array_equal(first.flight.states, other.flight.states)


def test_a_flight_cut_into_blocks_senses_as_one_flown_at_once() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    state0 = np.zeros(12)
    state0[2] = -10.0
    sensors = Sensors(preset="typical", seed=2)
    whole = qp.Simulation(vehicle, state0, sensors=sensors, estimator=EKF)
    whole.run([2.0, 1.0, 10.0, 0.0], 3.0)
    pieces = qp.Simulation(vehicle, state0, sensors=sensors, estimator=EKF)
    for _ in range(3):
        pieces.run([2.0, 1.0, 10.0, 0.0], 1.0)
    a, b = whole.flight(), pieces.flight()
    assert np.array_equal(a.states, b.states)
    assert np.array_equal(a.column("nees"), b.column("nees"), equal_nan=True)
    assert np.array_equal(whole.estimate, pieces.estimate)


def test_a_sweep_gives_every_run_its_own_sensor_noise(tmp_path: Path) -> None:
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({
        "name": "hover", "waypoints": [[0.0, 0.0, 5.0]], "sensors": "typical",
        "estimator": {"type": "ekf"}, "guidance": {"final_hover": 1.0},
        "simulation": {"log_rate": 10.0}}))
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"scenario": "base.yaml", "runs": 2, "seed": 1,
                                     "grid": {"estimator.type": ["ekf", "complementary"]}}))
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "quadpilot", "sweep", str(sweep), "--out",
                             str(out), "--workers", "1"], capture_output=True, text=True,
                            timeout=600, cwd=tmp_path, env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 0, result.stderr
    import csv

    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["status"] for row in rows] == ["completed"] * 4
    seeds = [row["sensor_seed"] for row in rows]
    assert seeds[0] != seeds[1] and seeds[:2] == seeds[2:]  # per replicate, paired by cell
    assert rows[0]["estimation_nees_mean"] != "" and rows[2]["estimation_nees_mean"] == ""
    assert float(rows[0]["estimation_rms_horizontal_m"]) < float(rows[0]["gps_rms_horizontal_m"])
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "| estimate horizontal RMS p50 [m] | GPS horizontal RMS p50 [m] | mean NEES |" in report


def test_a_sweep_can_change_the_sensors_preset() -> None:
    """The base scenario's sensors are written as their preset and what differs from it, so a
    ``sensors.preset`` grid path flies that preset's values (it flew the base's, a user found)."""
    from quadpilot.sweep import Sweep, draw_run

    for base_preset in ("ideal", "typical"):
        base = SQUARE.model_copy(update={"sensors": sensed(base_preset, gps={"delay": 0.2})})
        sweep = Sweep.model_validate({"scenario": "paper-square", "runs": 1, "seed": 3,
                                      "grid": {"sensors.preset": ["ideal", "typical"]}})
        data = base.model_dump(mode="json")
        ideal, typical = (qp.Scenario.model_validate(draw_run(sweep, data, index)[0]).sensors
                          for index in (0, 1))
        assert ideal.gps.horizontal_noise == 0.0 and typical.gps.horizontal_noise == 0.5
        assert ideal.gps.delay == typical.gps.delay == 0.2  # the base's own override stays
        assert ideal.seed == typical.seed is not None  # both noisy (a delay), the same seed


def test_the_schema_accepts_the_documented_sensor_forms() -> None:
    import jsonschema

    from quadpilot.scenario import scenario_schema

    schema = scenario_schema()
    for sensors, estimator in (("typical", "ekf"), ({"preset": "typical", "gps": {
            "delay": 0.2, "outages": [[20, 30]]}, "seed": 7}, {"type": "ekf",
                                                            "initial_attitude_error": [5, 5, 20]})):
        document = {"waypoints": [[0, 0, 5]], "sensors": sensors, "estimator": estimator}
        jsonschema.validate(document, schema)
        qp.Scenario.model_validate(document)  # and the format itself agrees
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"waypoints": [[0, 0, 5]], "sensors": "cheap"}, schema)


def test_the_python_api_checks_the_sensors_against_the_loop() -> None:
    vehicle = qp.Vehicle.preset("luukkonen2011")
    hover = np.zeros(12)
    hover[2] = -10.0
    too_fast = sensed(imu={"rate": 5000.0})
    with pytest.raises(qp.InputError, match=r"sensors.imu.rate: 5000 Hz is above the loop"):
        qp.fly_to(vehicle, hover, [0.0, 0.0, 10.0, 0.0], 0.1, sensors=too_fast, estimator=EKF)
    with pytest.raises(qp.InputError, match="sensors: unknown sensors preset 'cheap'"):
        qp.Simulation(vehicle, hover, sensors="cheap")  # type: ignore[arg-type]
    by_name = qp.fly_to(vehicle, hover, [0.0, 0.0, 10.0, 0.0], 0.1, sensors="typical",
                        estimator="ekf")
    by_object = qp.fly_to(vehicle, hover, [0.0, 0.0, 10.0, 0.0], 0.1,
                          sensors=Sensors(preset="typical"), estimator=EKF)
    assert np.array_equal(by_name.states, by_object.states)


# --- bad input ---------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"sensors": {"preset": "typical", "gps": {"horizontal_noise": -1.0}}},
         "sensors.gps.horizontal_noise: must be greater than or equal to 0, not -1"),
        ({"sensors": {"imu": {"rate": 2000.0}}},
         "sensors.imu.rate: 2000 Hz is above the loop rate (1000 Hz"),
        ({"sensors": {"gps": {"outages": [[30.0, 20.0]]}}},
         "outages[0] = [30, 20] ends before it starts"),
        ({"sensors": {"preset": "cheap"}}, "unknown sensors preset 'cheap'"),
        ({"sensors": {"gps": {"delay": 0.5}}},
         "sensors.gps.delay: must be less than or equal to 0.3, not 0.5"),
        ({"sensors": {"preset": "typical", "gps": {"rate": 2000.0}}},
         "sensors.gps.rate: 2000 Hz is above the loop rate"),
        ({"sensors": {"preset": "typical", "gps": {"rate": 200.0, "delay": 0.2}}},
         "sensors.gps.delay: 0.2 s at 200 Hz keeps 40 fixes waiting; at most 30 may be"),
        ({"estimator": {"type": "ekf", "initial_attitude_error": [100, 0, 0]}},
         "estimator.initial_attitude_error.0: must be less than or equal to 90, not 100"),
        ({"estimator": {"type": "ukf"}}, "estimator.type"),
        ({"sensors": {"baro": {"noise": "0.1"}}}, "sensors.baro.noise"),
    ],
)
def test_bad_sensor_input_is_one_line_and_exit_2(tmp_path: Path, fields: dict[str, object],
                                                message: str) -> None:
    scenario = {"name": "bad", "waypoints": [[0.0, 0.0, 5.0]], **fields}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(scenario))
    result = subprocess.run([sys.executable, "-m", "quadpilot", "fly", str(path)],
                            capture_output=True, text=True, timeout=300, cwd=tmp_path,
                            env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr, result.stderr
    assert "bad.yaml" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "quadpilot-out").exists()
