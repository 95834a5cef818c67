"""The minimum-snap solver and planner (quadpilot.guidance.minimum_snap), against the analytic
solution, the calculus of variations and the limits it is asked to keep."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadpilot.guidance import minimum_snap as ms


def _route(seed: int, count: int, free_yaw: bool = True) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = np.c_[rng.normal(size=(count, 3)) * 5.0, rng.normal(size=count)]
    if free_yaw and count > 2:
        points[1, 3] = np.nan
    durations = rng.uniform(0.5, 3.0, count - 1)
    return points, durations


def test_two_points_give_the_analytic_minimum_snap_polynomial() -> None:
    # From rest to rest the minimum-snap path is p0 + (p1 − p0)·(35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷)
    points = np.array([[1.0, -2.0, 3.0, 0.2], [4.0, 5.0, -1.0, -0.7]])
    duration = 2.5
    trajectory = ms.Trajectory(points, np.array([duration]), ms.solve(points, [duration]))
    tau = np.linspace(0.0, 1.0, 101)
    shape = 35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7
    expected = points[0] + np.outer(shape, points[1] - points[0])
    assert np.allclose(trajectory.evaluate(duration * tau), expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(3, 9))
def test_segments_are_continuous_to_snap_and_pass_every_point_at_rest_at_the_ends(
        seed: int, count: int) -> None:
    points, durations = _route(seed, count)
    trajectory = ms.Trajectory(points, durations, ms.solve(points, durations))
    joints = trajectory.starts[1:]
    segment = np.arange(count - 1)
    for derivative in range(5):  # value to snap: equal from both sides of every joint
        before = ms._evaluate_segments(trajectory.coefficients, trajectory.durations,
                                       segment[:-1], np.ones(count - 2), derivative)
        after = ms._evaluate_segments(trajectory.coefficients, trajectory.durations,
                                      segment[1:], np.zeros(count - 2), derivative)
        scale = max(1.0, float(np.abs(before).max()))
        assert np.allclose(before, after, atol=1e-7 * scale), derivative
    values = trajectory.evaluate(np.concatenate(([0.0], joints, [trajectory.duration])))
    given_points = ~np.isnan(points)
    assert np.allclose(values[given_points], points[given_points], atol=1e-9)
    for derivative in (1, 2, 3):
        ends = trajectory.evaluate([0.0, trajectory.duration], derivative)
        assert np.allclose(ends, 0.0, atol=1e-8)


def test_the_solution_meets_the_optimality_conditions_of_the_variational_problem() -> None:
    # Euler–Lagrange for ∫ snap² dt: each optimal segment has an 8th derivative of zero (degree
    # 7), and the natural joint conditions make the 5th and 6th derivatives continuous too at
    # every joint through a given point (and the 7th where the value is free) — which a
    # trajectory only continuous to snap, say with other joint velocities, does not meet.
    points, durations = _route(3, 6, free_yaw=False)
    coefficients = ms.solve(points, durations)
    segment = np.arange(len(durations))
    for derivative in (5, 6):
        before = ms._evaluate_segments(coefficients, durations, segment[:-1],
                                       np.ones(len(durations) - 1), derivative)
        after = ms._evaluate_segments(coefficients, durations, segment[1:],
                                      np.zeros(len(durations) - 1), derivative)
        assert np.allclose(before, after, rtol=1e-6, atol=1e-6 * np.abs(before).max())
    other = coefficients.copy()  # a non-optimal neighbour fails the same check
    other[0, 0, 7] += 1.0
    jump = (ms._evaluate_segments(other, durations, segment[:1], np.ones(1), 6)
            - ms._evaluate_segments(other, durations, segment[1:2], np.zeros(1), 6))
    assert np.abs(jump).max() > 1.0


def test_planned_trajectories_keep_their_limits_and_tick_aligned_segments() -> None:
    points = np.array([[0, 0, 0, 0], [0, 0, 10, 0], [20, 0, 10, np.nan], [20, 20, 10, 0]],
                      dtype=float)
    trajectory = ms.plan(points, speed=2.0, acceleration=1.0, max_tilt=math.radians(15),
                         gravity=9.80665, quantum=0.02)
    assert trajectory is not None
    assert np.allclose(trajectory.durations / 0.02, np.round(trajectory.durations / 0.02))
    t = np.linspace(0.0, trajectory.duration, 20_001)
    velocity = trajectory.evaluate(t, 1)[:, :3]
    acceleration = trajectory.evaluate(t, 2)[:, :3]
    assert np.linalg.norm(velocity, axis=1).max() <= 2.0 * (1 + 1e-6)
    assert np.linalg.norm(acceleration, axis=1).max() <= 1.0 * (1 + 1e-6)
    tilt = np.arctan2(np.hypot(acceleration[:, 0], acceleration[:, 1]),
                      9.80665 + acceleration[:, 2])
    assert tilt.max() <= math.radians(15) * (1 + 1e-6)
    # and a limit binds somewhere: the times are not merely safe but short
    assert np.linalg.norm(velocity, axis=1).max() > 0.9 * 2.0 or \
        np.linalg.norm(acceleration, axis=1).max() > 0.9


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(3, 7))
def test_refined_times_are_never_longer_and_keep_the_limits_and_the_corridor(
        seed: int, count: int) -> None:
    rng = np.random.default_rng(seed)
    points = np.zeros((count, 4))
    points[:, :2] = np.cumsum(rng.uniform(-8.0, 8.0, (count, 2)), axis=0)
    points[:, 2] = 5.0
    points[1:-1, 3] = np.nan
    options: dict[str, Any] = dict(speed=2.0, acceleration=1.0, max_tilt=math.radians(15),
                                   gravity=9.81, quantum=0.02, corridor=1.0)
    heuristic = ms.plan(points, refine=False, **options)
    refined = ms.plan(points, **options)
    assert heuristic is not None and refined is not None
    assert refined.duration <= heuristic.duration + 1e-9
    t = np.linspace(0.0, refined.duration, 40_001)
    velocity = refined.evaluate(t, 1)[:, :3]
    acceleration = refined.evaluate(t, 2)[:, :3]
    assert np.linalg.norm(velocity, axis=1).max() <= 2.0 * (1 + 1e-6)
    assert np.linalg.norm(acceleration, axis=1).max() <= 1.0 * (1 + 1e-6)
    assert np.arctan2(np.hypot(acceleration[:, 0], acceleration[:, 1]),
                      9.81 + acceleration[:, 2]).max() <= math.radians(15) * (1 + 1e-6)
    samples = ms._segment_samples(refined.coefficients, refined.durations, 256)
    assert ms._chord_distances(refined.points, samples).max() <= 1.0


def test_long_chords_are_split_into_equal_parts_and_every_given_point_is_still_passed() -> None:
    points = np.array([[0, 0, 0, 0], [0, 0, 10, np.nan], [9, 0, 10, np.nan], [9, 2, 10, 1.0]])
    options: dict[str, Any] = dict(speed=2.0, acceleration=1.0, max_tilt=0.3, gravity=9.81,
                                   quantum=0.02)
    whole = ms.plan(points, **options)
    split = ms.plan(points, longest=4.0, **options)
    assert whole is not None and split is not None
    assert len(whole.points) == 4
    # 10 m in three, 9 m in three, 2 m kept whole
    assert len(split.points) == 1 + 3 + 3 + 1
    chords = np.linalg.norm(np.diff(split.points[:, :3], axis=0), axis=1)
    assert np.allclose(chords, [10 / 3] * 3 + [3.0] * 3 + [2.0])
    starts = split.starts
    for point, index in zip(points, (0, 3, 6, 7), strict=True):
        at = split.duration if index == 7 else starts[index]
        assert np.allclose(split.evaluate(at)[0, :3], point[:3], atol=1e-9)
    assert split.evaluate(split.duration)[0, 3] == pytest.approx(1.0)


def test_a_short_longest_splits_a_route_into_a_bounded_number_of_segments() -> None:
    # a slow cruise (longest = speed² / acceleration = 0.04 m) over 33 m: not 825 segments
    points = np.array([[0, 0, 2, 0], [3, 0, 2, np.nan], [3, 3, 2, np.nan], [30, 3, 2, 0.0]])
    trajectory = ms.plan(points, speed=0.2, acceleration=1.0, max_tilt=0.3, gravity=9.81,
                         quantum=0.02, longest=0.04)
    assert trajectory is not None
    assert ms.SPLIT_SEGMENTS - 3 <= len(trajectory.durations) <= ms.SPLIT_SEGMENTS + 3
    assert np.linalg.norm(np.diff(trajectory.points[:, :3], axis=0), axis=1).max() <= (
        33.0 / ms.SPLIT_SEGMENTS + 1e-9)


def test_points_are_inserted_until_the_clearance_test_and_the_corridor_pass() -> None:
    # Left alone the curve swings 1.3 m to the south of the first leg before the corner.
    points = np.array([[0, 0, 10, 0], [10, 0, 10, np.nan], [14, 9, 10, 0]], dtype=float)

    def clear(samples: np.ndarray) -> np.ndarray:  # nothing south of the first leg
        return np.asarray(samples[:, 1] >= -0.5)

    def chord_distance(trajectory: ms.Trajectory) -> float:
        durations = trajectory.durations
        samples = ms._segment_samples(trajectory.coefficients, durations,
                                      ms._check_intervals(durations, 0.01))
        return float(ms._chord_distances(trajectory.points, samples).max())

    def planned(**options: Any) -> ms.Trajectory | None:
        return ms.plan(points, speed=2.0, acceleration=1.0, max_tilt=0.3, gravity=9.81,
                       quantum=0.01, **options)

    loose = planned()
    cleared = planned(clear=clear)
    narrow = planned(corridor=0.2)
    assert loose is not None and cleared is not None and narrow is not None
    times = np.linspace(0.0, 1.0, 5001)
    assert not clear(loose.evaluate(times * loose.duration)[:, :3]).all()
    assert clear(cleared.evaluate(times * cleared.duration)[:, :3]).all()
    assert len(cleared.durations) > len(loose.durations)
    assert chord_distance(loose) > 1.0
    assert chord_distance(narrow) <= 0.2
    # the inserted points lie on the first chords: the straight route is kept to
    assert np.allclose(narrow.points[1:-1, 1][narrow.points[1:-1, 0] < 10.0], 0.0)


def test_a_route_that_cannot_be_cleared_is_none() -> None:
    points = np.array([[0, 0, 10, 0], [10, 0, 10, 0]], dtype=float)
    assert ms.plan(points, speed=2.0, acceleration=1.0, max_tilt=0.3, gravity=9.81,
                   quantum=0.01, clear=lambda samples: samples[:, 0] < 5.0,
                   max_inserted=8) is None


def test_thinning_keeps_the_given_points_and_drops_corners_near_the_line() -> None:
    points = np.array([[0, 0, 10, 0], [5, 0.01, 10, np.nan], [10, 0, 10, np.nan],
                       [10, 5, 10, 1.0], [10, 10, 10, 1.0]], dtype=float)
    thin = ms.thinned(points, 0.05)
    assert np.array_equal(thin, points[[0, 2, 3, 4]], equal_nan=True)
    assert np.array_equal(ms.thinned(points, 0.0), points, equal_nan=True)


@pytest.mark.parametrize(("points", "durations", "message"), [
    (np.zeros((1, 4)), [], "shape"),
    (np.zeros((2, 3)), [1.0], "shape"),
    ([[0, 0, 0, np.nan], [1, 0, 0, 0]], [1.0], "yaw"),
    ([[0, 0, np.inf, 0], [1, 0, 0, 0]], [1.0], "finite"),
    ([[0, 0, 0, 0], [1, 0, 0, 0]], [0.0], "positive"),
    ([[0, 0, 0, 0], [1, 0, 0, 0]], [1.0, 2.0], "shape"),
])
def test_bad_input_is_refused(points: object, durations: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ms.solve(points, durations)  # type: ignore[arg-type]


def test_bad_limits_are_refused() -> None:
    points = [[0, 0, 0, 0], [1, 0, 0, 0]]
    with pytest.raises(ValueError, match="speed"):
        ms.plan(points, speed=0.0, acceleration=1.0, max_tilt=0.3, gravity=9.81, quantum=0.01)
    with pytest.raises(ValueError, match="max_tilt"):
        ms.plan(points, speed=1.0, acceleration=1.0, max_tilt=2.0, gravity=9.81, quantum=0.01)
    with pytest.raises(ValueError, match="corridor"):
        ms.plan(points, speed=1.0, acceleration=1.0, max_tilt=0.3, gravity=9.81, quantum=0.01,
                corridor=-1.0)
