"""Flying scenarios: the paper's square route, guidance, summaries and the files `fly` writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import quadpilot as qp
from quadpilot.core.trajectory import profile, profile_duration
from quadpilot.metrics import distance_to_polyline
from quadpilot.scenario import parse_scenario


@pytest.fixture(scope="module")
def square() -> qp.Mission:
    return qp.fly("paper-square")


def test_paper_square_is_flown_as_the_paper_claims(square: qp.Mission) -> None:
    summary = square.summary()
    assert summary["status"] == "completed"
    assert summary["reached_all_waypoints"] and summary["waypoints_reached"] == 5
    # measured: RMS 0.71 mm, max 5.0 mm (at the corners, where the legs join)
    assert summary["rms_cross_track_m"] <= 0.002
    assert summary["max_cross_track_m"] <= 0.01
    scenario = qp.load_scenario("paper-square")
    route = np.array([scenario.start, *scenario.waypoints])
    flight = square.flight
    track = np.column_stack([flight.states[:, 0], flight.states[:, 1], flight.altitude])
    corners = np.min(np.linalg.norm(track[:, None, :2] - route[None, 1:, :2], axis=2), axis=1)
    away = corners > 2.0
    assert distance_to_polyline(track[away], route).max() <= 0.005  # measured 1.9 mm
    # it ends hovering at the last waypoint
    assert np.linalg.norm(track[-1] - route[-1]) < 0.002  # measured 0.90 mm
    assert np.linalg.norm(flight.states[-1, 3:6]) < 0.005  # measured 2.5 mm/s
    assert flight.t[-1] == pytest.approx(summary["flight_time_s"] + 2.0)  # the final hover


def test_summary_fields(square: qp.Mission) -> None:
    summary = square.summary()
    for key in ("scenario", "reached_all_waypoints", "waypoints_reached", "flight_time_s",
                "path_length_m", "rms_cross_track_m", "max_cross_track_m", "max_tilt_deg",
                "saturated_fraction", "collided", "min_clearance_m", "wall_time_s"):
        assert key in summary
    assert summary["min_clearance_m"] is None and summary["collided"] is False
    # the planned route is 10 m up and 80 m round: the flown path is hardly longer
    assert summary["path_length_m"] == pytest.approx(90.0, abs=0.1)
    assert 0 < summary["max_tilt_deg"] < 15
    json.dumps(summary)


def test_waypoints_are_reached_in_order_and_legs_are_straight(square: qp.Mission) -> None:
    times = square.reached_times
    assert list(times) == sorted(times) and len(times) == 5
    first_leg = (square.flight.t > times[0]) & (square.flight.t < times[1])
    # along the first leg (due north at 10 m) the vehicle stays on the line
    assert np.abs(square.flight.states[first_leg, 1]).max() < 0.01
    assert np.abs(square.flight.altitude[first_leg] - 10.0).max() < 0.01
    # and no faster than the cruise speed
    speed = np.linalg.norm(np.diff(square.flight.states[:, 0:3], axis=0), axis=1) / square.flight.dt
    assert speed.max() < 2.0 * 1.01


def test_hold_at_each_waypoint() -> None:
    scenario = qp.load_scenario("paper-square").model_copy(
        update={"guidance": qp.load_scenario("paper-square").guidance.model_copy(
            update={"hold": 2.0})})
    mission = qp.fly(scenario)
    assert mission.status == "completed"
    times = np.array(mission.reached_times)
    legs = np.diff(times)
    plain = np.diff(qp.fly("paper-square").reached_times)
    assert np.allclose(legs - plain, 2.0, atol=0.05)


MINI = textwrap.dedent(
    """\
    name: mini
    start: [0, 0, 0]
    waypoints: [[0, 0, 2], [3, 0, 2]]
    """
)


def test_time_limit_keeps_the_log_and_says_why() -> None:
    mission = qp.fly(parse_scenario(MINI + "simulation: {time_limit: 4}\n", "mini"))
    assert mission.status == "time_limit"
    assert "time limit of 4 s" in mission.message and "1 of 2 waypoints" in mission.message
    assert mission.flight.t[-1] == pytest.approx(4.0)
    summary = mission.summary()
    assert summary["status"] == "time_limit" and summary["reason"] == mission.message
    assert not summary["reached_all_waypoints"] and summary["waypoints_reached"] == 1


def test_numerical_failure_keeps_the_log_and_says_why() -> None:
    flight = qp.fly(parse_scenario(
        MINI + "controller: {attitude: {pitch: {kp: 60, kd: 0}}, position: {max_tilt: 1.3}}\n"
        "vehicle: {rotor_speed_max: null}\nsimulation: {attitude: euler}\n", "mini"))
    assert flight.status == "diverged" and "flight diverged at t = " in flight.message
    assert flight.flight.status == "diverged" and flight.flight.message == flight.message
    assert len(flight.flight) > 100 and np.all(np.isfinite(flight.flight.states))
    assert flight.summary()["status"] == "diverged"


def test_hurdles_without_avoidance_are_flown_straight_and_hit() -> None:
    scenario = qp.load_scenario("paper-hurdle")
    scenario = scenario.model_copy(
        update={"avoidance": scenario.avoidance.model_copy(update={"method": "off"})})
    mission = qp.fly(scenario)
    summary = mission.summary()
    assert summary["status"] == "crashed" and summary["collided"] is True
    # straight at the wall's face (x = 9.5 m), until the body touches it
    radius = mission.flight.vehicle.contact_radius
    assert 9.5 - mission.flight.states[-1, 0] == pytest.approx(summary["min_clearance_m"])
    assert radius - 0.0021 < summary["min_clearance_m"] < radius
    assert summary["detections"] == 0 and summary["inserted_waypoints"] == 0


def test_pandas_and_csv(square: qp.Mission, tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    frame = square.to_pandas()
    assert isinstance(frame, pd.DataFrame)
    assert frame.index.name == "t" and "x_ref" in frame.columns
    square.to_csv(tmp_path / "f.csv")
    header = (tmp_path / "f.csv").read_text().splitlines()[0].split(",")
    assert "altitude_ref" in header and "yaw_ref" in header


@pytest.mark.parametrize("length", [0.5, 3.0, 20.0])
def test_speed_profile_is_consistent(length: float) -> None:
    speed, acceleration = 2.0, 1.0
    total = profile_duration(length, speed, acceleration)
    t = np.linspace(0.0, total, 20001)
    values = np.array([profile(time, length, speed, acceleration) for time in t])
    distance, velocity, accel, jerk = values.T
    assert distance[-1] == pytest.approx(length) and velocity[-1] == pytest.approx(0.0)
    assert velocity.max() <= speed * (1 + 1e-12)
    assert np.abs(accel).max() <= acceleration * (1 + 1e-9)
    step = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(distance, step), velocity, atol=1e-3)
    np.testing.assert_allclose(np.gradient(velocity, step), accel, atol=2e-3)
    # the jerk steps where a ramp meets the cruise (or the other ramp): compare away from there
    top = min(speed, np.sqrt(2 * acceleration * length / np.pi))
    ramp = np.pi * top / (2 * acceleration)
    corners = np.array([0.0, ramp, total - ramp, total])
    smooth = np.min(np.abs(t[:, None] - corners[None, :]), axis=1) > 3 * step
    np.testing.assert_allclose(np.gradient(accel, step)[smooth], jerk[smooth], atol=1e-3)
    if length >= speed**2 * np.pi / (2 * acceleration):
        assert velocity.max() == pytest.approx(speed)


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "quadpilot", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_fly_from_the_shell_writes_everything(tmp_path: Path) -> None:
    result = run("fly", "paper-square", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "quadpilot-out" / "paper-square"
    assert sorted(p.name for p in folder.iterdir()) == [
        "flight.csv", "scene.json", "summary.json", "time.png", "track.png", "track3d.png"]
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["scenario"] == "paper-square" and summary["reached_all_waypoints"]
    data = np.loadtxt(folder / "flight.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == round(summary["simulated_time_s"] / 0.001) + 1
    for name in ("track.png", "time.png", "track3d.png"):
        assert (folder / name).read_bytes()[:4] == b"\x89PNG"
    assert "rms_cross_track_m" in result.stdout
    # a second run does not mix into the first: refused, then replaced with --force
    again = run("fly", "paper-square", cwd=tmp_path)
    assert again.returncode == 2 and "pass --force" in again.stderr
    (folder / "mine.txt").write_text("x")
    forced = run("fly", "paper-square", "--force", cwd=tmp_path)
    assert forced.returncode == 0
    assert not (folder / "mine.txt").exists()


def test_fly_a_file_that_runs_out_of_time(tmp_path: Path) -> None:
    (tmp_path / "mini.yaml").write_text(MINI + "simulation: {time_limit: 4}\n")
    result = run("fly", "mini.yaml", "--out", "run", cwd=tmp_path)
    assert result.returncode == 1
    assert "time limit of 4 s" in result.stderr and "Traceback" not in result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "time_limit"
    assert (tmp_path / "run" / "flight.csv").stat().st_size > 0


def test_scenarios_and_schema_commands(tmp_path: Path) -> None:
    listing = run("scenarios", cwd=tmp_path)
    assert "paper-square" in listing.stdout and "paper-hurdle" in listing.stdout
    schema = json.loads(run("schema", cwd=tmp_path).stdout)
    assert schema["title"] == "quadpilot scenario"


def test_the_moving_set_point_is_tracked_to_centimetres(square: qp.Mission) -> None:
    # velocity, acceleration and jerk fed forward: the vehicle follows the set-point closely
    error = np.linalg.norm(np.column_stack([
        square.flight.column("x_ref") - square.flight.column("x"),
        square.flight.column("y_ref") - square.flight.column("y"),
        square.flight.column("altitude_ref") - square.flight.altitude,
    ]), axis=1)
    assert error.max() < 0.02


def test_reproduce_writes_every_figure_and_the_report(tmp_path: Path) -> None:
    from quadpilot.reproduce import reproduce

    names = sorted(path.name for path in reproduce(tmp_path))
    assert names == sorted([
        "fig4_roll_step.png", "fig5_pitch_step.png", "fig6_yaw_step.png", "fig7_x_step.png",
        "fig8_y_step.png", "fig9_square_route.png", "fig10_paper_method.png",
        "fig10_geometric.png", "report.md"])
    report = (tmp_path / "report.md").read_text()
    assert "| pitch | 1.2 | 0.4 |" in report and "| roll | 0.8 | 0.4 |" in report
    assert report.count("| Fig. ") >= 8
    for name in names[:-1]:
        assert f"({name})" in report
