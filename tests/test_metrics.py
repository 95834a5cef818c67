"""Step-response metrics on analytic responses with known figures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from quadpilot.metrics import step_info

T = np.linspace(0.0, 20.0, 200_001)  # 0.1 ms samples


def test_first_order() -> None:
    tau = 0.7
    info = step_info(T, 3.0 * (1.0 - np.exp(-T / tau)), target=3.0)
    assert info.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-6)
    assert info.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-6)
    assert info.overshoot_percent == 0.0
    assert info.steady_state_error == pytest.approx(3.0 * math.exp(-20.0 / tau), abs=1e-12)


def test_second_order_underdamped() -> None:
    zeta, omega = 0.5, 2.0
    damped = omega * math.sqrt(1 - zeta**2)
    phase = math.acos(zeta)

    def response(t: float) -> float:
        return 1.0 - math.exp(-zeta * omega * t) * math.sin(damped * t + phase) / math.sqrt(
            1 - zeta**2)

    values = np.array([response(t) for t in T])
    info = step_info(T, values, target=1.0)
    assert info.overshoot_percent == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-6)
    assert info.peak_time == pytest.approx(math.pi / damped, abs=1e-3)
    rise = brentq(lambda t: response(t) - 0.9, 0.1, math.pi / damped) - brentq(
        lambda t: response(t) - 0.1, 0.0, math.pi / damped)
    assert info.rise_time == pytest.approx(rise, abs=1e-6)
    # the last time the response leaves the ±2 % band, found on the analytic envelope crossings
    crossings = [t for t in T[1:] if abs(response(t) - 1) > 0.02]
    last = crossings[-1]
    settle = brentq(lambda t: abs(response(t) - 1) - 0.02, last, last + 1e-3)
    assert info.settling_time == pytest.approx(settle, abs=1e-6)


def test_step_down_offsets_and_step_time() -> None:
    tau = 0.5
    t = T[T <= 10.0]
    values = np.where(t < 2.0, 5.0, 5.0 - 2.0 * (1 - np.exp(-(t - 2.0) / tau)))
    info = step_info(t, values, target=3.0, step_time=2.0)
    assert info.initial == 5.0
    assert info.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-6)
    assert info.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-6)


def test_unsettled_response_has_no_settling_time() -> None:
    info = step_info(T[:1000], 1 - np.exp(-T[:1000]), target=1.0)
    assert math.isnan(info.settling_time)
    assert info.as_dict()["settling_time"] is None


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="zero size"):
        step_info(T, np.zeros_like(T), target=0.0)
    with pytest.raises(ValueError, match="same length"):
        step_info(T, np.zeros(3), target=1.0)


def test_hurdle_clearance_is_the_signed_distance_shapely_measures() -> None:
    import shapely

    from quadpilot.metrics import distance_to_polyline, hurdle_clearance
    from quadpilot.scenario import Hurdle

    rng = np.random.default_rng(7)
    walls = [Hurdle(name="wall", vertices=[(2.0, -1.0), (3.0, -1.0), (3.0, 1.0), (2.0, 1.0)]),
             Hurdle(name="low", vertices=[(-4.0, 0.0), (-2.0, 3.0), (-5.0, 2.0)], height=5.0)]
    x, y = rng.uniform(-6.0, 6.0, 2000), rng.uniform(-4.0, 4.0, 2000)
    altitude = rng.uniform(0.0, 10.0, 2000)
    expected = np.full(2000, np.inf)
    for wall in walls:
        polygon = wall.polygon()
        points = shapely.points(x, y)
        signed = np.where(shapely.contains(polygon, points), -1.0, 1.0) * shapely.distance(
            polygon.exterior, points)
        if wall.height is not None:
            signed = np.where(altitude < wall.height, signed, np.inf)
        expected = np.minimum(expected, signed)
    clearance = hurdle_clearance(x, y, altitude, walls)
    np.testing.assert_allclose(clearance, expected, rtol=0.0, atol=1e-12)
    assert np.any(clearance < 0.0)  # some points are inside
    assert np.any(np.isinf(hurdle_clearance(x, y, altitude, walls[1:])))  # some above 'low'
    # the polyline distance in 3-D against the closed form for one segment
    points = rng.uniform(-2.0, 2.0, (500, 3))
    along = np.clip(points[:, 0], 0.0, 1.0)
    direct = np.linalg.norm(points - np.column_stack([along, 0 * along, 0 * along]), axis=1)
    np.testing.assert_allclose(distance_to_polyline(points, np.array([[0.0, 0, 0], [1, 0, 0]])),
                               direct, rtol=0.0, atol=1e-12)
