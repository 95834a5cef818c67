"""What the vehicle can hit, and landing: a body that touches a hurdle or meets the ground too
hard ends the flight ``crashed`` with the log up to the contact; a mission can land; the summary
and the figures say so."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import quadpilot as qp
import quadpilot.plots
from quadpilot.cli import main
from quadpilot.scenario import parse_scenario


def _without_avoidance(plan: qp.Scenario) -> qp.Scenario:
    return plan.model_copy(update={"avoidance": plan.avoidance.model_copy(
        update={"method": "off"})})


@pytest.fixture(scope="module")
def through_the_wall() -> qp.Mission:
    return qp.fly(_without_avoidance(qp.load_scenario("paper-hurdle")))


def test_flying_through_the_wall_without_avoidance_crashes_at_the_contact(
        through_the_wall: qp.Mission) -> None:
    mission = through_the_wall
    radius = mission.flight.vehicle.contact_radius
    assert mission.status == "crashed"
    assert mission.message.startswith("the body touched hurdle 'wall' at t = ")
    flight = mission.flight
    # the first leg flies due north at 10 m along y = 0 into the wall's face at x = 9.5 m
    # (it spans y from -3 to 3): the centre's distance to the wall is 9.5 - x
    gap = 9.5 - flight.states[:, 0]
    assert gap[-1] < radius <= gap[-2]  # the log ends at the first step the body touches
    assert np.all(gap[:-1] >= radius)
    assert f"at t = {flight.t[-1]:.3f} s" in mission.message
    assert mission.contact is not None and mission.contact.hurdle == "wall"
    assert mission.contact.speed == pytest.approx(2.0, rel=0.01)  # the cruise speed
    assert mission.contact.time == flight.t[-1]
    summary = mission.summary()
    assert summary["status"] == "crashed" and summary["collided"] is True
    assert summary["reason"] == mission.message
    crash = summary["crash"]
    assert crash["what"] == "hurdle" and crash["hurdle"] == "wall"
    assert crash["position_m"] == pytest.approx([flight.states[-1, 0], 0.0, 10.0], abs=1e-3)
    # the centre never came nearer the wall than the body radius, less the last step
    assert radius - 0.0021 < summary["min_clearance_m"] < radius
    json.dumps(summary)


def test_the_crashed_flight_is_the_same_flight_up_to_the_contact(
        through_the_wall: qp.Mission) -> None:
    plan = _without_avoidance(qp.load_scenario("paper-hurdle"))
    free = qp.fly(plan.model_copy(update={"hurdles": []}))  # the same straight flight, no wall
    crashed = through_the_wall.flight
    n = len(crashed)
    assert free.status == "completed" and len(free.flight) > n
    np.testing.assert_array_equal(crashed.states, free.flight.states[:n])
    np.testing.assert_array_equal(crashed.rotor_speeds, free.flight.rotor_speeds[:n])


BOX = (
    "start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [10, 0, 2]]\n"
    "hurdles: [{name: box, vertices: [[4, -1], [6, -1], [6, 1], [4, 1]]}]\n"
    "avoidance: {method: off}\nguidance: {final_hover: 0.5}\n"
)


def test_a_sparse_log_ends_at_the_same_contact() -> None:
    full = qp.fly(parse_scenario(BOX, "box"))
    sparse = qp.fly(parse_scenario(BOX + "simulation: {log_rate: 1}\n", "box"))
    assert full.status == sparse.status == "crashed"
    assert sparse.message == full.message
    assert "hurdle 'box'" in full.message
    np.testing.assert_array_equal(sparse.flight.states[-1], full.flight.states[-1])
    assert sparse.flight.t[-1] == full.flight.t[-1]
    steps = len(full.flight) - 1
    assert len(sparse.flight) == math.ceil(steps / 1000) + 1  # a row a second, and the contact


def test_a_body_above_a_low_hurdle_touches_its_top() -> None:
    """A hurdle 1.8 m tall under a route at 2 m: the centre passes 0.2 m over the top, inside
    the body radius, so the body touches the top."""
    low = BOX.replace("[4, 1]]}", "[4, 1]], height: 1.8}")
    mission = qp.fly(parse_scenario(low, "low"))
    radius = mission.flight.vehicle.contact_radius
    assert radius > 0.2
    assert mission.status == "crashed" and "hurdle 'box'" in mission.message
    last = mission.flight.states[-1]
    # it touches at the top's edge: the distance from the centre to the edge x = 4, altitude 1.8
    assert math.hypot(4.0 - last[0], -last[2] - 1.8) < radius
    clear = qp.fly(parse_scenario(BOX.replace("[4, 1]]}", "[4, 1]], height: 1.5}"), "clear"))
    assert clear.status == "completed"  # 0.5 m over the top, more than the radius


def test_a_crash_through_the_command_line_writes_the_log(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "box.yaml").write_text(BOX, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", ["quadpilot", "fly", "box.yaml", "--out", "run"])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 1
    assert "crashed: the body touched hurdle 'box'" in capsys.readouterr().err
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "crashed" and summary["crash"]["hurdle"] == "box"
    rows = np.loadtxt(tmp_path / "run" / "flight.csv", delimiter=",", skiprows=1)
    assert rows[-1, 0] == pytest.approx(summary["crash"]["time_s"])


LANDING = (
    "start: [0, 0, 0]\nwaypoints: [[0, 0, 4], [3, 0, 4]]\n"
    "guidance: {{land: true, landing_speed: {speed}, final_hover: 2.0}}\n"
)


@pytest.fixture(scope="module")
def landed() -> qp.Mission:
    return qp.fly(parse_scenario(LANDING.format(speed=0.5), "land"))


def test_a_mission_lands_at_its_landing_speed(landed: qp.Mission) -> None:
    assert landed.status == "completed", landed.message
    summary = landed.summary()
    assert summary["landed"] is True
    # the set-point moves down at 0.5 m/s through the ground: the vehicle, following it with
    # its velocity fed forward, meets the ground at that speed
    assert summary["touchdown_speed_mps"] == pytest.approx(0.5, rel=1e-4)  # measured 0.4999992
    flight = landed.flight
    assert flight.altitude[-1] == 0.0
    # it landed below the last waypoint
    assert flight.states[-1, 0] == pytest.approx(3.0, abs=0.05)
    assert flight.states[-1, 1] == pytest.approx(0.0, abs=0.05)
    assert summary["flight_time_s"] == pytest.approx(flight.t[-1] - 2.0)  # then rests 2 s


def test_a_landed_vehicle_rests_without_creeping(landed: qp.Mission) -> None:
    flight = landed.flight
    resting = flight.t >= flight.t[-1] - 1.0  # the last second on the ground
    still = flight.states[resting]
    assert np.all(still[:, :3] == still[0, :3])  # not a nanometre of creep
    assert np.all(still[:, 3:9] == 0.0)  # no velocity, no rotation
    assert np.all(flight.altitude >= 0.0)  # never into the ground


def test_a_landing_too_fast_is_a_crash() -> None:
    crash_speed = qp.Vehicle.preset("luukkonen2011").crash_speed
    speed = 2.0 * crash_speed
    # from 10 m, speeding up at 4 m/s² (over π·v²/(4a) = 7.1 m at 6 m/s) to the landing speed;
    # drag-free: the rotors' induced drag at 6 m/s (about a quarter of the weight) would hold the
    # paper's PD, which has no integrator, a few percent behind the set-point's speed
    plan = parse_scenario(
        "start: [0, 0, 0]\nwaypoints: [[0, 0, 10], [3, 0, 10]]\n"
        "vehicle: {preset: luukkonen2011, aerodynamics: null}\n"
        f"guidance: {{land: true, landing_speed: {speed}, acceleration: 4.0}}\n", "hard")
    mission = qp.fly(plan)
    assert mission.status == "crashed"
    assert mission.message.startswith("crashed into the ground at t = ")
    summary = mission.summary()
    assert summary["landed"] is False
    assert summary["crash"]["what"] == "ground" and summary["crash"]["hurdle"] is None
    assert summary["crash"]["speed_mps"] == pytest.approx(speed, rel=1e-3)  # measured 4.99983
    assert summary["touchdown_speed_mps"] == summary["crash"]["speed_mps"]
    assert summary["crash"]["position_m"][2] == 0.0
    assert mission.flight.altitude[-1] == 0.0  # the log ends at the contact
    assert mission.flight.t[-1] == pytest.approx(summary["crash"]["time_s"], abs=0.001)


def test_summary_fields_in_still_air(landed: qp.Mission) -> None:
    summary = qp.fly(parse_scenario(BOX.replace("method: off", "method: geometric"),
                                    "round")).summary()
    for key in ("landed", "touchdown_speed_mps", "wind_speed_mean_mps", "wind_speed_max_mps",
                "crash", "collided"):
        assert key in summary
    assert summary["status"] == "completed"
    assert summary["landed"] is False and summary["touchdown_speed_mps"] is None
    assert summary["crash"] is None and summary["collided"] is False
    assert summary["wind_speed_mean_mps"] == 0.0 and summary["wind_speed_max_mps"] == 0.0
    json.dumps(summary)
    json.dumps(landed.summary())


def test_time_history_says_still_air_without_wind(
        landed: qp.Mission, drawn: list[Any], tmp_path: Path) -> None:
    quadpilot.plots.plot_time_history(landed, tmp_path / "time.png")
    axes = drawn[0].get_axes()
    assert len(axes) == 3 and axes[0].get_title(loc="right") == "still air"


def test_time_history_shows_the_wind_met(
        landed: qp.Mission, drawn: list[Any], tmp_path: Path) -> None:
    flight = landed.flight
    gusty = np.sin(flight.t)
    windy = dataclasses.replace(landed, flight=dataclasses.replace(flight, channels={
        **flight.channels, "wind_north": 3.0 + gusty, "wind_east": 4.0 + 0.0 * gusty,
        "wind_down": 0.0 * gusty}))
    quadpilot.plots.plot_time_history(windy, tmp_path / "time.png")
    axes = drawn[0].get_axes()
    assert len(axes) == 4 and axes[3].get_ylabel() == "wind met [m/s]"
    speed = axes[3].get_lines()[0].get_ydata()
    np.testing.assert_allclose(speed, np.hypot(3.0 + gusty, 4.0))


def test_the_track_plot_draws_the_mean_wind(drawn: list[Any], monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    plan = parse_scenario(
        "start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [3, 0, 2]]\nguidance: {final_hover: 0.5}\n"
        "environment: {wind: {velocity: [0, 5, 0]}}\n", "windy")
    mission = qp.fly(plan)
    assert mission.summary()["wind_speed_mean_mps"] == pytest.approx(5.0, rel=0.05)
    quadpilot.plots.plot_track(mission, tmp_path / "track.png")
    labels = [text.get_text() for text in drawn[0].get_axes()[0].get_legend().get_texts()]
    assert "mean wind 5 m/s at 2 m" in labels
    drawn.clear()
    quadpilot.plots.plot_time_history(mission, tmp_path / "time.png")
    assert len(drawn[0].get_axes()) == 4
    monkeypatch.undo()  # and they draw for real (the drawn fixture's patch undone)
    quadpilot.plots.mission_figures(mission, tmp_path)
    for name in ("track.png", "time.png", "track3d.png"):
        assert (tmp_path / name).stat().st_size > 0
