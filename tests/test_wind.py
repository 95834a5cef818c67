"""The wind against its definitions: MIL-F-8785C's Dryden spectra and intensities, the log law,
the 1-cosine gust, the meteorological direction, and a seeded generator that repeats bit for bit.

The statistical checks use long series and tolerances derived from the estimators' own spread
(stated at each test), so that a wrong σ, a wrong scale length or a factor of 2 between one- and
two-sided spectra fails by many standard errors.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal, special, stats

from quadpilot.core import params as P
from quadpilot.core import wind as core
from quadpilot.environment import Environment
from quadpilot.errors import InputError
from quadpilot.scenario import parse_scenario
from quadpilot.wind import Gust, Intensity, Turbulence, Wind, run_seed

KNOT = 1852.0 / 3600.0
FOOT = 0.3048


def _path_series(wind: Wind, altitude: np.ndarray, velocity: np.ndarray, dt: float,
                 seed: int = 0) -> np.ndarray:
    """The air met along a given path (altitude and NED velocity per sample)."""
    params = np.zeros(P.SIZE)
    wind.write_params(params, seed)
    out = np.empty((altitude.shape[0], 3))
    core.air_velocity_series(params, np.zeros(core.AIR_SIZE), altitude, velocity, dt, out)
    return out


def _dryden(axis: int, sigma: float, scale: float, speed: float, omega: np.ndarray) -> np.ndarray:
    """MIL-F-8785C one-sided Dryden spectrum Φ(ω), per rad/s (∫₀^∞ Φ dω = σ²)."""
    r = scale * omega / speed
    if axis == 0:
        return np.asarray(sigma**2 * (2.0 * scale / (math.pi * speed)) / (1.0 + r**2))
    return np.asarray(sigma**2 * (scale / (math.pi * speed)) * (1.0 + 3.0 * r**2)
                      / (1.0 + r**2) ** 2)


# -- turbulence statistics ------------------------------------------------------------------------

EXPLICIT = Turbulence(sigma=(2.0, 1.5, 1.0), scale=(20.0, 30.0, 10.0))
SPEED = 20.0  # m/s through the field: corners V/L = 1, 0.67 and 2 rad/s
DT = 0.02  # s; the exact discretisation holds at any step, Nyquist (157 rad/s) is far above
COUNT = 2**22  # 84 000 s: 4 000 to 8 000 scale-length crossings per axis


@pytest.fixture(scope="module")
def explicit_series() -> np.ndarray:
    wind = Wind(turbulence=EXPLICIT, seed=20240611)
    return wind.series(COUNT * DT, DT, altitude=50.0, airspeed=SPEED)


def test_sigma_of_each_axis(explicit_series: np.ndarray) -> None:
    # With correlation time T = L/V and duration D, the relative standard error of σ̂ is about
    # √(T/2D) ≤ 0.4 %: 2 % is five standard errors.
    measured = explicit_series.std(axis=0)
    np.testing.assert_allclose(measured, EXPLICIT.sigma, rtol=0.02)
    assert np.all(np.abs(explicit_series.mean(axis=0)) < 0.05 * np.array(EXPLICIT.sigma))


def test_power_spectrum_matches_dryden_around_each_corner(explicit_series: np.ndarray) -> None:
    # Welch with 2^14-sample Hann segments, half overlapping: ~511 segments, so a bin's relative
    # error is ≈ 5 % and an octave band of ≥ 8 bins (neighbours correlated by the window) averages
    # to ≲ 2.5 %; 6 % is beyond that, while a σ or L off by 10 % moves a band by more (see below).
    # Welch gives a one-sided density per Hz; Φ(ω) per rad/s is × 2π per Hz.
    frequency, density = signal.welch(explicit_series.T, fs=1.0 / DT, nperseg=2**14)
    for axis in range(3):
        sigma, scale = EXPLICIT.sigma[axis], EXPLICIT.scale[axis]
        analytic = 2.0 * math.pi * _dryden(axis, sigma, scale, SPEED, 2.0 * math.pi * frequency)
        corner = SPEED / scale / (2.0 * math.pi)  # Hz
        edges = corner * 2.0 ** np.arange(-2, 4)  # octaves from corner/4 to 8 × corner
        for low, high in itertools.pairwise(edges):
            band = (frequency >= low) & (frequency < high)
            assert band.sum() >= 8
            ratio = density[axis][band].mean() / analytic[band].mean()
            assert abs(ratio - 1.0) < 0.06, (axis, low, high, ratio)


def test_wrong_spectrum_would_be_seen(explicit_series: np.ndarray) -> None:
    # The check above can fail: with a scale length 25 % off a band ratio is off by more than 10 %.
    frequency, density = signal.welch(explicit_series.T[0], fs=1.0 / DT, nperseg=2**14)
    wrong = 2.0 * math.pi * _dryden(0, 2.0, 25.0, SPEED, 2.0 * math.pi * frequency)
    corner = SPEED / 20.0 / (2.0 * math.pi)
    band = (frequency >= 2.0 * corner) & (frequency < 4.0 * corner)
    assert abs(density[band].mean() / wrong[band].mean() - 1.0) > 0.1


@pytest.mark.parametrize(("intensity", "altitude"), [("light", 30.0), ("moderate", 100.0),
                                                     ("severe", 250.0)])
def test_sigma_from_intensity_and_altitude(intensity: Intensity, altitude: float) -> None:
    wind = Wind(turbulence=intensity, seed=7)
    expected = _mil_low_altitude({"light": 15.0, "moderate": 30.0, "severe": 45.0}[intensity],
                                 altitude)
    longest = max(expected[1])
    dt = 0.2
    count = int(40000 * longest / SPEED / dt)  # 40 000 crossings of the longest scale length
    measured = wind.series(count * dt, dt, altitude=altitude, airspeed=SPEED).std(axis=0)
    # relative standard error of σ̂ ≈ √(1/(2·40 000)) = 0.35 %; 2 % is about six of them
    np.testing.assert_allclose(measured, expected[0], rtol=0.02)


def test_statistics_hold_when_speed_and_altitude_change_every_step() -> None:
    # The filters are advanced in time scaled by L/V: whatever V and h do, the state keeps its
    # stationary covariance.  Speed jumps between 1 and 40 m/s and the altitude between 20 and
    # 200 m at random; each sample must still have the σ of its own altitude.
    generator = np.random.default_rng(5)
    count = 1_000_000
    altitude = generator.uniform(20.0, 200.0, count)
    velocity = np.zeros((count, 3))
    velocity[:, 0] = generator.uniform(1.0, 40.0, count)
    wind = Wind(turbulence="moderate", seed=11)
    out = _path_series(wind, altitude, velocity, 0.2)
    factor = (0.177 + 0.000823 * altitude / FOOT) ** 0.4
    expected = 3.0 * KNOT * np.stack([1.0 / factor, 1.0 / factor, np.ones(count)], axis=1)
    # correlation times L/V ≲ 15 s over 200 000 s: relative standard error of σ̂ ≲ 0.6 %
    np.testing.assert_allclose((out / expected).std(axis=0), 1.0, rtol=0.03)


def test_coarse_steps_keep_the_statistics() -> None:
    # The discretisation is exact at any step: at dt = 1 s at 20 m/s (Δ = V·dt/L = 2 for u and v,
    # 1 for w) the samples still have σ, and one step apart they correlate as the Dryden
    # autocorrelations say: e^(−Δ) for u, (1 − Δ/2)·e^(−Δ) for v and w (0 and 0.184 here).
    turbulence = Turbulence(sigma=(2.0, 1.5, 1.0), scale=(10.0, 10.0, 20.0))
    series = Wind(turbulence=turbulence, seed=2).series(400_000.0, 1.0, altitude=50.0,
                                                        airspeed=20.0)
    # 400 000 nearly independent samples: σ̂ within ≈ 0.15 %, a correlation within ≈ 0.0016;
    # 1.5 % and 0.01 are more than six of those
    np.testing.assert_allclose(series.std(axis=0), turbulence.sigma, rtol=0.015)
    for axis, expected in [(0, math.exp(-2.0)), (1, 0.0), (2, 0.5 * math.exp(-1.0))]:
        lag = np.corrcoef(series[:-1, axis], series[1:, axis])[0, 1]
        assert lag == pytest.approx(expected, abs=0.01), axis


def test_first_sample_is_drawn_from_the_stationary_distribution() -> None:
    # A flight starts in developed turbulence: over 20 000 seeds the first sample has the full σ
    # (relative standard error 1/√(2·20 000) = 0.5 %; 2.5 % is five of them).
    params = np.zeros(P.SIZE)
    Wind(turbulence=EXPLICIT).write_params(params)
    first = _first_samples(params, 20_000)
    np.testing.assert_allclose(first.std(axis=0), EXPLICIT.sigma, rtol=0.025)


@numba.njit(cache=False)
def _first_samples_kernel(params: np.ndarray, count: int, out: np.ndarray) -> None:
    air = np.zeros(core.AIR_SIZE)
    for seed in range(count):
        params[P.SEED_LOW] = float(seed)
        air[:] = 0.0
        north, east, down = core.air_velocity(params, air, 50.0, 10.0, 0.0, 0.0, 0.01)
        out[seed, 0], out[seed, 1], out[seed, 2] = north, east, down


def _first_samples(params: np.ndarray, count: int) -> np.ndarray:
    out = np.empty((count, 3))
    _first_samples_kernel(params.copy(), count, out)
    return out


def test_frozen_speed_floor() -> None:
    # Below the floor every speed is the floor: hovering and creeping meet the same field.
    wind = Wind(turbulence=EXPLICIT, seed=3, frozen_speed_floor=2.0)
    hover = wind.series(20.0, 0.01, altitude=40.0, airspeed=0.0)
    creep = wind.series(20.0, 0.01, altitude=40.0, airspeed=1.5)
    fast = wind.series(20.0, 0.01, altitude=40.0, airspeed=10.0)
    assert np.array_equal(hover, creep)
    assert not np.array_equal(hover, fast)


# -- the intensities and scale lengths of MIL-F-8785C ---------------------------------------------

def _mil_low_altitude(w20_knots: float, altitude_m: float
                      ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """MIL-F-8785C low altitude, worked in the standard's own units (ft, knots)."""
    h = min(max(altitude_m / FOOT, 10.0), 1000.0)
    sigma_w_knots = 0.1 * w20_knots
    sigma_u_knots = sigma_w_knots / (0.177 + 0.000823 * h) ** 0.4
    scale_u_ft = h / (0.177 + 0.000823 * h) ** 1.2
    sigma = (sigma_u_knots * KNOT, sigma_u_knots * KNOT, sigma_w_knots * KNOT)
    return sigma, (scale_u_ft * FOOT, scale_u_ft * FOOT, h * FOOT)


@pytest.mark.parametrize("intensity", ["light", "moderate", "severe"])
@pytest.mark.parametrize("altitude", [0.0, 1.0, 3.048, 10.0, 50.0, 152.4, 304.8, 2000.0])
def test_mode_one_sigma_and_scale_follow_the_standard(intensity: Intensity,
                                                      altitude: float) -> None:
    w20 = {"light": 15.0, "moderate": 30.0, "severe": 45.0}[intensity]
    model = Wind(turbulence=intensity).turbulence_at(altitude)
    assert model is not None
    sigma, scale = _mil_low_altitude(w20, altitude)
    np.testing.assert_allclose(model[0], sigma, rtol=1e-13)
    np.testing.assert_allclose(model[1], scale, rtol=1e-13)


def test_mode_one_is_isotropic_at_1000_ft() -> None:
    # 0.177 + 0.000823·1000 = 1: at 1000 ft the low-altitude model has σ_u = σ_v = σ_w = 0.1·W20
    # and L_u = L_v = L_w = 1000 ft (its match to the medium/high-altitude model).
    model = Wind(turbulence="moderate").turbulence_at(1000 * FOOT)
    assert model is not None
    np.testing.assert_allclose(model[0], [3.0 * KNOT] * 3, rtol=1e-12)
    np.testing.assert_allclose(model[1], [304.8] * 3, rtol=1e-12)


def test_incomplete_gamma_against_scipy() -> None:
    for x in np.concatenate([np.logspace(-9, 2, 300), [0.999999, 1.0, 1.000001]]):
        got = core.incomplete_gamma_123(x, math.exp(-x))
        np.testing.assert_allclose(got, special.gammainc([1.0, 2.0, 3.0], x), rtol=2e-14)


# -- the random numbers ---------------------------------------------------------------------------

@numba.njit(cache=False)
def _gaussians(key: np.uint64, count: int, out: np.ndarray) -> None:
    for step in range(count):
        n0, n1, n2, n3, n4 = core.step_gaussians(key, float(step))
        out[step, 0], out[step, 1], out[step, 2], out[step, 3], out[step, 4] = n0, n1, n2, n3, n4


def test_generator_is_standard_normal_and_uncorrelated() -> None:
    params = np.zeros(P.SIZE)
    params[P.SEED_HIGH], params[P.SEED_LOW] = 12.0, 345.0
    out = np.empty((200_000, 5))
    _gaussians(core.stream_key(params), out.shape[0], out)
    for column in out.T:
        assert stats.kstest(column, "norm").pvalue > 1e-3
    correlation: np.ndarray = np.asarray(np.corrcoef(out.T))
    off_diagonal = correlation[~np.eye(5, dtype=bool)]
    assert np.abs(off_diagonal).max() < 5.0 / math.sqrt(out.shape[0])  # 5 standard errors
    lagged = np.corrcoef(out[:-1, 0], out[1:, 0])[0, 1]
    assert abs(lagged) < 5.0 / math.sqrt(out.shape[0])


def test_same_seed_same_series_bit_for_bit_and_seeds_differ() -> None:
    wind = Wind(speed=5.0, from_direction=270.0, turbulence="moderate", seed=42)
    first = wind.series(30.0, 0.001, altitude=20.0, airspeed=3.0)
    again = wind.series(30.0, 0.001, altitude=20.0, airspeed=3.0)
    assert np.array_equal(first, again)
    other = wind.model_copy(update={"seed": 43}).series(30.0, 0.001, altitude=20.0, airspeed=3.0)
    assert not np.any(first[:, 0] == other[:, 0])
    assert np.array_equal(wind.model_copy(update={"seed": None}).series(
        30.0, 0.001, altitude=20.0, airspeed=3.0, seed=42), first)
    high = wind.model_copy(update={"seed": 42 + 2**40}).series(1.0, 0.001, altitude=20.0,
                                                               airspeed=3.0)
    assert not np.array_equal(high, first[: high.shape[0]])


def test_a_series_cut_in_blocks_equals_one_block() -> None:
    wind = Wind(speed=4.0, from_direction=30.0, turbulence="severe", seed=9,
                gusts=[Gust(start=0.3, duration=0.5, velocity=(1.0, 2.0, -1.0))])
    params = np.zeros(P.SIZE)
    wind.write_params(params)
    count = 3000
    generator = np.random.default_rng(1)
    altitude = generator.uniform(5.0, 60.0, count)
    velocity = generator.normal(0.0, 5.0, (count, 3))
    whole = np.empty((count, 3))
    core.air_velocity_series(params, np.zeros(core.AIR_SIZE), altitude, velocity, 0.001, whole)
    air = np.zeros(core.AIR_SIZE)
    parts = np.empty((count, 3))
    for start, stop in [(0, 1), (1, 1234), (1234, 1235), (1235, count)]:
        core.air_velocity_series(params, air, altitude[start:stop], velocity[start:stop], 0.001,
                                 parts[start:stop])
    assert np.array_equal(whole, parts)
    assert air[core.AIR_COUNTER] == count


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**64 - 1), cuts=st.lists(st.integers(0, 400), max_size=4))
def test_any_seed_any_cuts(seed: int, cuts: list[int]) -> None:
    wind = Wind(velocity=(2.0, -1.0, 0.0), turbulence="light", seed=seed)
    params = np.zeros(P.SIZE)
    wind.write_params(params)
    altitude = np.linspace(1.0, 90.0, 400)
    velocity = np.zeros((400, 3))
    whole = np.empty((400, 3))
    core.air_velocity_series(params, np.zeros(core.AIR_SIZE), altitude, velocity, 0.01, whole)
    air = np.zeros(core.AIR_SIZE)
    parts = np.empty((400, 3))
    edges = [0, *sorted(cuts), 400]
    for start, stop in itertools.pairwise(edges):
        core.air_velocity_series(params, air, altitude[start:stop], velocity[start:stop], 0.01,
                                 parts[start:stop])
    assert np.array_equal(whole, parts)
    assert np.all(np.isfinite(whole))


def test_run_seeds_differ_and_repeat() -> None:
    seeds = [run_seed(7, index) for index in range(100)]
    assert len(set(seeds)) == 100
    assert seeds == [run_seed(7, index) for index in range(100)]
    assert run_seed(8, 0) != run_seed(7, 0)
    assert all(0 <= seed < 2**64 for seed in seeds)


# -- mean wind, direction, axes, gusts ------------------------------------------------------------

@pytest.mark.parametrize("altitude", [0.05, 1.0, 6.096, 10.0, 123.4, 900.0])
def test_log_law(altitude: float) -> None:
    wind = Wind(speed=8.0, from_direction=270.0)
    expected = 8.0 * math.log(altitude / 0.04572) / math.log(6.096 / 0.04572)
    north, east, down = wind.mean_at(altitude)
    assert north == 0.0 and down == 0.0
    assert east == pytest.approx(expected, rel=1e-14)


def test_log_law_with_its_own_reference_and_roughness() -> None:
    wind = Wind(speed=3.0, from_direction=0.0, reference_height=10.0, roughness=0.3)
    assert wind.mean_at(10.0)[0] == pytest.approx(-3.0, rel=1e-15)
    assert wind.mean_at(40.0)[0] == pytest.approx(-3.0 * math.log(40 / 0.3) / math.log(10 / 0.3),
                                                  rel=1e-14)


def test_no_wind_at_and_below_the_roughness_height() -> None:
    wind = Wind(speed=8.0, from_direction=100.0)
    for altitude in (0.04572, 0.01, 0.0, -3.0):
        assert wind.mean_at(altitude) == (0.0, 0.0, 0.0)


def test_uniform_wind_is_the_same_everywhere() -> None:
    for wind, expected in [(Wind(velocity=(1.0, -2.0, 0.5)), (1.0, -2.0, 0.5)),
                           (Wind(speed=6.0, from_direction=180.0, shear="none"), (6.0, 0.0, 0.0))]:
        for altitude in (0.0, 0.01, 6.096, 300.0):
            assert wind.mean_at(altitude) == expected
        series = wind.series(1.0, 0.1, altitude=12.0, airspeed=4.0)
        assert np.array_equal(series, np.tile(expected, (10, 1)))


@pytest.mark.parametrize(("from_direction", "expected"), [
    (270.0, (0.0, 5.0, 0.0)),  # a west wind blows east
    (0.0, (-5.0, 0.0, 0.0)),  # a north wind blows south
    (90.0, (0.0, -5.0, 0.0)),
    (180.0, (5.0, 0.0, 0.0)),
    (-90.0, (0.0, 5.0, 0.0)),
    (630.0, (0.0, 5.0, 0.0)),
    (45.0, (-5.0 / math.sqrt(2.0), -5.0 / math.sqrt(2.0), 0.0)),
])
def test_meteorological_direction(from_direction: float,
                                  expected: tuple[float, float, float]) -> None:
    wind = Wind(speed=5.0, from_direction=from_direction)
    np.testing.assert_allclose(wind.mean_velocity, expected, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(wind.mean_at(6.096), expected, rtol=1e-15, atol=1e-15)


@given(from_direction=st.floats(-1e4, 1e4), speed=st.floats(0.0, 100.0))
def test_direction_for_any_angle(from_direction: float, speed: float) -> None:
    north, east, down = Wind(speed=speed, from_direction=from_direction).mean_velocity
    angle = math.radians(from_direction)
    assert north == pytest.approx(-speed * math.cos(angle), abs=1e-9 * (1.0 + speed))
    assert east == pytest.approx(-speed * math.sin(angle), abs=1e-9 * (1.0 + speed))
    assert down == 0.0
    assert math.hypot(north, east) == pytest.approx(speed, rel=1e-15, abs=1e-300)


def test_turbulence_axes_follow_the_mean_wind() -> None:
    # u along the mean wind (east, for a west wind), v across it to the right (south), w down.
    along = Wind(speed=5.0, from_direction=270.0, shear="none",
                 turbulence=Turbulence(sigma=(2.0, 0.0, 0.0), scale=(30.0, 30.0, 30.0)), seed=1)
    series = along.series(2000.0, 0.05, altitude=20.0, airspeed=10.0)
    assert np.all(series[:, 0] == 0.0) and np.all(series[:, 2] == 0.0)
    assert series[:, 1].std() == pytest.approx(2.0, rel=0.1)
    across = along.model_copy(update={"turbulence": Turbulence(sigma=(0.0, 2.0, 0.0),
                                                                  scale=(30.0, 30.0, 30.0))})
    series = across.series(2000.0, 0.05, altitude=20.0, airspeed=10.0)
    assert np.all(series[:, 1] == 5.0) and np.all(series[:, 2] == 0.0)
    assert series[:, 0].std() == pytest.approx(2.0, rel=0.1)
    calm = Wind(turbulence=Turbulence(sigma=(2.0, 0.0, 0.0), scale=(30.0, 30.0, 30.0)), seed=1)
    series = calm.series(2000.0, 0.05, altitude=20.0, airspeed=10.0)  # no mean wind: u north
    assert np.all(series[:, 1] == 0.0) and series[:, 0].std() == pytest.approx(2.0, rel=0.1)


def test_gusts_are_exact_one_minus_cosine() -> None:
    gusts = [Gust(start=0.5, duration=1.0, velocity=(2.0, -1.0, 0.5)),
             Gust(start=1.2, duration=0.4, velocity=(0.0, 3.0, 0.0))]
    dt = 0.001
    series = Wind(gusts=gusts).series(3.0, dt, altitude=10.0, airspeed=0.0)
    time = np.arange(series.shape[0]) * dt
    expected = np.zeros_like(series)
    for gust in gusts:
        inside = (time >= gust.start) & (time <= gust.start + gust.duration)
        shape = 0.5 * (1.0 - np.cos(2.0 * math.pi * (time - gust.start) / gust.duration))
        expected += np.where(inside, shape, 0.0)[:, None] * np.array(gust.velocity)
    np.testing.assert_allclose(series, expected, rtol=0.0, atol=1e-14)
    peak = round(1.0 / dt)  # t = 1.0 s: the first gust at its peak, the second not yet
    np.testing.assert_allclose(series[peak], (2.0, -1.0, 0.5), rtol=1e-15)
    assert np.all(series[time > 2.0] == 0.0)


def test_gusts_add_to_the_mean_wind() -> None:
    wind = Wind(velocity=(1.0, 1.0, 0.0), gusts=[Gust(start=0.0, duration=2.0,
                                                      velocity=(0.0, 0.0, 4.0))])
    series = wind.series(2.0, 0.5, altitude=10.0, airspeed=0.0)
    np.testing.assert_allclose(series, [[1, 1, 0], [1, 1, 2], [1, 1, 4], [1, 1, 2]], atol=1e-15)


def test_still_air() -> None:
    params = np.full(P.SIZE, 7.0)
    Wind().write_params(params)
    assert params[P.WIND] == 0.0
    assert np.all(params[: P.WIND] == 7.0)  # nothing before the wind's entries is touched
    assert np.all(Wind().series(1.0, 0.1, altitude=3.0, airspeed=1.0) == 0.0)
    assert Wind(velocity=(0.0, 0.0, 0.0)).mean_at(5.0) == (0.0, 0.0, 0.0)


def test_params_layout() -> None:
    wind = Wind(speed=5.0, from_direction=270.0, turbulence="moderate",
                gusts=[Gust(start=1.0, duration=2.0, velocity=(3.0, 4.0, 5.0))])
    params = np.zeros(P.SIZE)
    wind.write_params(params, seed=2**63 + 5)
    assert params[P.WIND] == 1.0 and params[P.WIND_SHEAR] == 1.0
    assert params[P.TURBULENCE] == 1.0 and params[P.TURBULENCE_W20] == 30.0 * KNOT
    assert (int(params[P.SEED_HIGH]) << 32) | int(params[P.SEED_LOW]) == 2**63 + 5
    assert params[P.GUST_COUNT] == 1.0
    assert list(params[P.GUSTS:P.GUSTS + P.GUST_SIZE]) == [1.0, 2.0, 3.0, 4.0, 5.0]
    wind.model_copy(update={"seed": 17}).write_params(params, seed=99)  # the wind's own wins
    assert params[P.SEED_HIGH] == 0.0 and params[P.SEED_LOW] == 17.0
    Wind(turbulence="light").write_params(params)  # no seed anywhere: 0
    assert params[P.SEED_HIGH] == 0.0 and params[P.SEED_LOW] == 0.0


def test_environment_carries_the_wind() -> None:
    spec: Any = {"speed": 5, "from_direction": 270, "turbulence": "light"}
    environment = Environment(wind=spec)
    assert isinstance(environment.wind, Wind)
    assert Environment().wind is None
    assert Environment.model_validate(environment.model_dump(mode="json")) == environment


# -- bad input ------------------------------------------------------------------------------------

SCENARIO = "waypoints: [[1, 0, 1]]\nenvironment:\n  wind: {wind}\n"


@pytest.mark.parametrize(("wind", "words"), [
    ("{speed: -1}", "environment.wind.speed: must be greater than or equal to 0, not -1"),
    ("{speed: 5, roughness: -0.1}", "environment.wind.roughness: must be greater than 0"),
    ("{turbulence: strong}", "environment.wind.turbulence: unknown intensity 'strong'"),
    ("{turbulence: {sigma: [1, 1], scale: [1, 1, 1]}}",
     "environment.wind.turbulence.sigma: expected [u, v, w], 3 numbers, got 2"),
    ("{turbulence: {sigma: [1, 1, -1], scale: [1, 1, 1]}}",
     "environment.wind.turbulence.sigma.2: must be greater than or equal to 0"),
    ("{turbulence: 3}", "environment.wind.turbulence: must be light, moderate, severe, null"),
    ("{gusts: [{start: 1, duration: 0, velocity: [1, 0, 0]}]}",
     "environment.wind.gusts.0.duration: must be greater than 0, not 0"),
    ("{gusts: [{start: 1, duration: -2, velocity: [1, 0, 0]}]}",
     "environment.wind.gusts.0.duration: must be greater than 0, not -2"),
    ("{speed: 5, from_direction: .nan}", "environment.wind.from_direction: must be a finite"),
    ("{speed: 5, from_direction: .inf}", "environment.wind.from_direction: must be a finite"),
    ("{velocity: [1, 0, 0], speed: 5}", "environment.wind.speed: give velocity"),
    ("{velocity: [1, 0, 0], from_direction: 90}",
     "environment.wind.from_direction: describes a mean wind given by speed"),
    ("{velocity: [1, 0]}", "environment.wind.velocity: expected [north, east, down]"),
    ("{speed: 5, reference_height: 0.01}", "environment.wind.reference_height: 0.01 m is not"),
    ("{seed: -1}", "environment.wind.seed: must be greater than or equal to 0"),
    ("{seed: 1.5}", "environment.wind.seed: must be a whole number"),
    ("{gust: []}", "environment.wind.gust: unknown field"),
])
def test_bad_input_one_line(wind: str, words: str) -> None:
    with pytest.raises(InputError) as raised:
        parse_scenario(SCENARIO.format(wind=wind), "bad.yaml")
    message = str(raised.value)
    assert "\n" not in message
    assert message.startswith("bad.yaml: ")
    assert words in message, message


def test_bad_wind_in_a_file_exits_2_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "windy.yaml").write_text(SCENARIO.format(wind="{speed: 5, turbulence: gale}"))
    result = subprocess.run([sys.executable, "-m", "quadpilot", "fly", "windy.yaml"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1, result.stderr
    assert "windy.yaml: environment.wind.turbulence: unknown intensity 'gale'" in result.stderr


def test_a_scenario_with_wind_writes_and_reads_back() -> None:
    for wind in ("{velocity: [1, 2, 0], turbulence: light, seed: 3}",
                 "{speed: 4, from_direction: 200, shear: none, gusts: [{start: 1, duration: 2, "
                 "velocity: [0, 3, 0]}]}",
                 "{turbulence: {sigma: [1, 1, 0.5], scale: [50, 50, 10]}}"):
        scenario = parse_scenario(SCENARIO.format(wind=wind), "windy.yaml")
        assert scenario.environment.wind is not None
        assert parse_scenario(scenario.to_yaml(), "again.yaml") == scenario


def test_too_many_gusts() -> None:
    gust = {"start": 0.0, "duration": 1.0, "velocity": [1.0, 0.0, 0.0]}
    with pytest.raises(ValueError, match="gusts: must have at most 16 items"):
        parse_scenario(SCENARIO.format(wind={"gusts": [gust] * 17}), "bad.yaml")


@pytest.mark.parametrize("arguments", [
    {"duration": 0.0, "dt": 0.1, "altitude": 1.0, "airspeed": 1.0},
    {"duration": 1.0, "dt": -0.1, "altitude": 1.0, "airspeed": 1.0},
    {"duration": 1.0, "dt": 0.1, "altitude": math.nan, "airspeed": 1.0},
    {"duration": 1.0, "dt": 0.1, "altitude": 1.0, "airspeed": -1.0},
])
def test_series_refuses_bad_arguments(arguments: dict[str, float]) -> None:
    with pytest.raises(InputError):
        Wind(turbulence="light").series(arguments["duration"], arguments["dt"],
                                        altitude=arguments["altitude"],
                                        airspeed=arguments["airspeed"])


def test_series_sample_count_and_times() -> None:
    wind = Wind(gusts=[Gust(start=0.0, duration=1.0, velocity=(1.0, 0.0, 0.0))])
    assert wind.series(10.0, 0.01, altitude=1.0, airspeed=0.0).shape == (1000, 3)
    assert wind.series(1.0, 0.3, altitude=1.0, airspeed=0.0).shape == (4, 3)  # t = 0 .. 0.9
