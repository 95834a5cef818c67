"""Missions flown in a batch (``fly_many``) give the summary each gets when flown alone, and the
compiled guidance decides at exactly the ticks the follower would decide at in Python."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import quadpilot.mission as M
from quadpilot.core import guidance as K
from quadpilot.metrics import distance_to_polyline, footprint_distance
from quadpilot.scenario import Scenario, load_scenario, parse_scenario

SUITE = Path(__file__).resolve().parent.parent / "scenarios" / "suite"

# Variants of the paper's routes that end every way a mission can end, with every kind of world
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "turbulent-hurdle": ("paper-hurdle", {"environment.wind": {
        "speed": 3.0, "from_direction": 90.0, "turbulence": "moderate", "seed": 4}}),
    "paper-avoider": ("paper-hurdle", {"avoidance.method": "paper"}),
    "sparse-log": ("paper-hurdle", {"simulation.log_rate": 40.0}),
    "sensed-ekf": ("paper-hurdle", {"sensors": {"preset": "typical", "seed": 3},
                                    "estimator": {"type": "ekf"}}),
    "complementary": ("paper-square", {"sensors": {"preset": "typical", "seed": 5},
                                       "estimator": {"type": "complementary"},
                                       "simulation.log_rate": 100.0}),
    "time-limit": ("paper-square", {"simulation.time_limit": 12.3}),
    "landing": ("paper-square", {"guidance.land": True, "waypoints": [[0, 0, 3], [4, 0, 3]]}),
    "gusts-robust": ("paper-hurdle", {"controller": {"preset": "robust"}, "environment.wind": {
        "speed": 2.0, "gusts": [{"start": 5.0, "duration": 2.0, "velocity": [0, 4, 0]}]}}),
    # smooth trajectories: segments passed at ticks, stops and replans from them, holds, headings
    "smooth-hurdle": ("paper-hurdle", {"guidance.trajectory": "minimum_snap"}),
    "smooth-turbulent": ("paper-hurdle", {"guidance.trajectory": "minimum_snap",
                                          "environment.wind": {"speed": 3.0,
                                                               "from_direction": 90.0,
                                                               "turbulence": "moderate",
                                                               "seed": 4}}),
    "smooth-paper-avoider": ("paper-hurdle", {"guidance.trajectory": "minimum_snap",
                                              "avoidance.method": "paper"}),
    "smooth-pushed": ("paper-hurdle", {"guidance.trajectory": "minimum_snap", "environment.wind": {
        "gusts": [{"start": 13.0, "duration": 3.0, "velocity": [0, 6, 0]}]}}),
    "smooth-held-headings": ("paper-square", {"guidance.trajectory": "minimum_snap",
                                              "simulation.log_rate": 50.0, "waypoints": [
        [0, 0, 5], {"position": [10, 0, 5], "heading": 90.0},
        {"position": [10, 10, 5], "hold": 1.5, "heading": 180.0}, [0, 10, 6],
        {"position": [0, 0, 5], "heading": -45.0}]}),
    "smooth-pillars": (str(SUITE / "07-pillar-field.yaml"),
                       {"guidance.trajectory": "minimum_snap"}),
    "smooth-landing": ("paper-square", {"guidance.trajectory": "minimum_snap",
                                        "guidance.land": True,
                                        "waypoints": [[0, 0, 3], [4, 0, 3], [4, 3, 3]]}),
}
THROUGH_A_BOX = (  # no avoidance: the body touches the box
    "name: through-a-box\nstart: [0, 0, 0]\nwaypoints: [[0, 0, 2], [10, 0, 2]]\n"
    "hurdles: [{name: box, vertices: [[4, -1], [6, -1], [6, 1], [4, 1]]}]\n"
    "avoidance: {method: off}\nguidance: {final_hover: 0.5}\nsimulation: {log_rate: 125}\n")
INTO_THE_GROUND = (  # a landing far faster than the vehicle can take
    "name: into-the-ground\nstart: [0, 0, 0]\nwaypoints: [[0, 0, 5]]\n"
    "guidance: {land: true, landing_speed: 8.0, acceleration: 8.0}\n"
    "simulation: {log_rate: 40}\n")
INSIDE = (  # a waypoint inside the grown wall: refused before take-off
    "name: inside\nstart: [0, 0, 0]\nwaypoints: [[0, 0, 2], [5.5, 0, 2]]\n"
    "hurdles: [{name: wall, vertices: [[4, -30], [5, -30], [5, 30], [4, 30]]}]\n"
    "avoidance: {clearance: 1.0}\nsimulation: {time_limit: 30}\n")


def _set(data: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    for key in keys[:-1]:
        if data.get(key) is None:
            data[key] = {}
        data = data[key]
    data[keys[-1]] = value


def _variant(name: str) -> Scenario:
    base, changes = VARIANTS[name]
    data = load_scenario(base).model_dump(mode="json")
    for path, value in changes.items():
        _set(data, path, value)
    data["name"] = name
    return Scenario.model_validate(data)


def plans() -> list[Scenario]:
    found = [load_scenario(name) for name in ("paper-hurdle", "paper-square", "windy-square")]
    found += [load_scenario(path) for path in sorted(SUITE.glob("*.yaml"))]
    found += [_variant(name) for name in VARIANTS]
    found += [parse_scenario(text, "test") for text in (THROUGH_A_BOX, INTO_THE_GROUND)]
    return found


def _comparable(summary: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in summary.items() if key != "wall_time_s"}


@pytest.fixture(scope="module")
def alone() -> list[dict[str, Any]]:
    return [_comparable(M.fly(plan).summary()) for plan in plans()]


def test_the_variants_end_every_way(alone: list[dict[str, Any]]) -> None:
    statuses = {summary["scenario"]: summary["status"] for summary in alone}
    assert statuses["through-a-box"] == "crashed"
    assert statuses["into-the-ground"] == "crashed"
    assert statuses["time-limit"] == "time_limit"
    assert statuses["landing"] == "completed"
    assert {"completed", "crashed", "time_limit", "off_track"} <= set(statuses.values())
    crashes = {summary["scenario"]: summary["crash"]["what"] for summary in alone
               if summary["crash"]}
    # (the paper's maneuver clips the wall's corner, as it did before the compiled guidance)
    assert crashes == {"through-a-box": "hurdle", "into-the-ground": "ground",
                       "paper-avoider": "hurdle"}


@pytest.mark.parametrize("slots", [1, 3, 16])
def test_a_batch_gives_each_mission_the_summary_it_gets_alone(
        alone: list[dict[str, Any]], slots: int) -> None:
    batch = dict(M.fly_many(plans(), slots=slots))
    assert sorted(batch) == list(range(len(alone)))
    for index, summary in enumerate(alone):
        flown = batch[index]
        assert isinstance(flown, dict)
        assert _comparable(flown) == summary, summary["scenario"]


def test_a_batch_yields_each_mission_as_it_finishes() -> None:
    short = parse_scenario("start: [0, 0, 0]\nwaypoints: [[0, 0, 1]]\n", "short")
    order = [index for index, _ in M.fly_many([load_scenario("paper-square"), short], slots=2)]
    assert order == [1, 0]


def test_a_refused_plan_is_given_back_as_its_error() -> None:
    refused = parse_scenario(INSIDE, "inside")
    results = dict(M.fly_many([refused, load_scenario("paper-square")]))
    assert isinstance(results[0], Exception) and "within the clearance" in str(results[0])
    assert isinstance(results[1], dict) and results[1]["status"] == "completed"


@pytest.fixture
def deciding_every_tick(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The follower asked at every tick, in Python, as before the compiled guidance."""
    start = M._Run.__init__

    def every_tick(run: M._Run, plan: Scenario, **options: Any) -> None:
        start(run, plan, **options)
        run.block = run.tick

    monkeypatch.setattr(M._Run, "__init__", every_tick)
    yield


def test_the_compiled_guidance_decides_where_the_follower_would(
        alone: list[dict[str, Any]], deciding_every_tick: None) -> None:
    for plan, summary in zip(plans(), alone, strict=True):
        assert _comparable(M.fly(plan).summary()) == summary, plan.name


# The compiled geometry against shapely and the metrics it stands in for

coordinate = st.floats(-20.0, 20.0, allow_nan=False)
BOX = np.array([[-2.0, -1.0], [3.0, -1.5], [2.5, 2.0], [0.0, 1.0], [-2.5, 2.5], [-2.0, -1.0]])
POLYGON = shapely.Polygon(BOX[:-1])


@settings(max_examples=300, deadline=None)
@given(coordinate, coordinate)
def test_the_footprint_distance_is_the_metrics_one(x: float, y: float) -> None:
    expected = footprint_distance(np.array([[x, y]]), BOX, POLYGON)[0]
    assert K.footprint_distance(x, y, BOX, len(BOX)) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(coordinate, coordinate, coordinate, coordinate)
def test_the_segment_distance_is_shapelys(ax: float, ay: float, bx: float, by: float) -> None:
    line = shapely.Point(ax, ay) if (ax, ay) == (bx, by) else shapely.LineString(
        [(ax, ay), (bx, by)])
    with np.errstate(divide="ignore", invalid="ignore"):  # shapely, a segment of length ~0
        expected = float(shapely.distance(line, POLYGON))
    assert K.segment_distance(ax, ay, bx, by, BOX, len(BOX)) == pytest.approx(expected,
                                                                              abs=1e-9)


def test_the_cross_track_is_the_distance_to_the_nearest_leg() -> None:
    rng = np.random.default_rng(3)
    track = np.cumsum(rng.normal(0.0, 0.05, (5000, 3)), axis=0)
    legs = rng.uniform(-5.0, 5.0, (9, 2, 3))
    expected = np.min([distance_to_polyline(track, leg) for leg in legs], axis=0)
    np.testing.assert_allclose(K.cross_track(track, legs), expected, rtol=0, atol=1e-12)


def test_the_path_length_is_numpys() -> None:
    track = np.random.default_rng(4).normal(size=(1000, 3))
    expected = np.sum(np.linalg.norm(np.diff(track[10:700, :2], axis=0), axis=1))
    assert K.path_length(track, 10, 700, 2) == pytest.approx(expected, rel=1e-12)
    assert K.path_length(track, 5, 6, 3) == 0.0


def test_a_body_touches_a_prism_where_the_metrics_say() -> None:
    ring = BOX
    top = 3.0
    rng = np.random.default_rng(5)
    points = rng.uniform([-5, -5, 0], [5, 5, 5], (400, 3))
    for x, y, altitude in points:
        signed = footprint_distance(np.array([[x, y]]), ring, POLYGON)[0]
        above = altitude - top
        expected = math.hypot(max(signed, 0.0), above) if above > 0 else signed
        assert K.body_distance(x, y, altitude, ring, len(ring), top) == pytest.approx(
            expected, abs=1e-9)


def test_a_mission_that_fails_to_sum_up_fails_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    summary = M._Slot.summary

    def failing(slot: M._Slot) -> dict[str, Any]:
        if slot.index == 1:
            raise RuntimeError("a bug in one mission")
        return summary(slot)

    monkeypatch.setattr(M._Slot, "summary", failing)
    short = parse_scenario("start: [0, 0, 0]\nwaypoints: [[0, 0, 1]]\n", "short")
    results = dict(M.fly_many([short, short, short], slots=3))
    assert isinstance(results[1], RuntimeError)
    assert all(isinstance(results[index], dict) for index in (0, 2))
