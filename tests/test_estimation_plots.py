"""The estimation figures (estimation.png, estimation_error.png) on a synthetic mission whose log
carries the channels a flight flown with an estimator has: no flight is flown, so these are
quick and do not wait for the kernel."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import quadpilot as qp
import quadpilot.plots
from quadpilot.flight import Flight
from quadpilot.mission import Mission
from quadpilot.scenario import parse_scenario
from quadpilot.sensors import Estimator, EstimatorType

DT = 0.01  # s, a row of the synthetic log
GPS_EVERY = 10  # rows: 10 Hz
FIRST_FIX = 100  # row of the first GPS fix (NaN before)
POSITION_NOISE = 0.2  # m, of the estimate
GPS_NOISE = 1.5  # m, of a fix
STD = 0.25  # m, the filter's 1σ

PLAN = parse_scenario("start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [5, 5, 2]]\n"
                      "sensors: {preset: typical, gps: {delay: 0}}\nestimator: {type: ekf}\n",
                      "synthetic",
                      default_name="synthetic")


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.asarray((angle + math.pi) % (2.0 * math.pi) - math.pi)


def _held(values: np.ndarray, every: int, first: int) -> np.ndarray:
    """``values`` sampled at rows ``first``, ``first + every``, ..., held between, NaN before."""
    rows = np.arange(len(values))
    sampled = first + (rows - first) // every * every
    return np.where(rows >= first, values[np.clip(sampled, 0, None)], np.nan)


def _wandering(rng: np.random.Generator, rows: int, size: float) -> np.ndarray:
    """An error of RMS ``size`` that wanders over about a second, as a filter's does."""
    keep = math.exp(-DT / 1.0)
    steps = size * math.sqrt(1.0 - keep * keep) * rng.standard_normal(rows)
    error = np.empty(rows)
    error[0] = size * rng.standard_normal()
    for row in range(1, rows):
        error[row] = keep * error[row - 1] + steps[row]
    return error


def _mission(rows: int = 2001, estimate: bool = True) -> Mission:
    """A mission on a circle, yawing steadily through ±180° several times, with (``estimate``)
    the estimator's and the sensors' channels: an estimate about 0.2 m off, a 1σ of 0.25 m and 10 Hz
    GPS fixes 1.5 m off from t = 1 s."""
    rng = np.random.default_rng(13)
    t = np.arange(rows) * DT
    states = np.zeros((rows, 12))
    states[:, 0] = 5.0 * np.sin(0.3 * t)  # x
    states[:, 1] = 5.0 * (1.0 - np.cos(0.3 * t))  # y
    states[:, 2] = -2.0 * (1.0 - np.exp(-t))  # z: altitude 2 m
    states[:, 3] = 1.5  # u
    states[:, 8] = 0.5  # r
    states[:, 9] = 0.05 * np.sin(t)  # roll
    states[:, 10] = 0.05 * np.cos(t)  # pitch
    states[:, 11] = _wrap(3.0 + 0.5 * t)  # yaw, across ±π every 2π/0.5 s
    channels: dict[str, np.ndarray] = {"altitude_ref": np.full(rows, 2.0),
                                       "saturated": np.zeros(rows)}
    if estimate:
        truth = {"x": states[:, 0], "y": states[:, 1], "altitude": -states[:, 2]}
        for name, values in truth.items():
            channels[f"{name}_est"] = values + _wandering(rng, rows, POSITION_NOISE)
            channels[f"{name}_std"] = np.full(rows, STD)
        for index, name in enumerate(("u", "v", "w", "p", "q", "r"), start=3):
            channels[f"{name}_est"] = states[:, index] + 0.01 * rng.standard_normal(rows)
        for index, name in enumerate(("roll", "pitch"), start=9):
            channels[f"{name}_est"] = states[:, index] + 0.002 * rng.standard_normal(rows)
        # wrapped on its own: it crosses ±180° at other rows than the truth does
        channels["yaw_est"] = _wrap(states[:, 11] + 0.02 * rng.standard_normal(rows))
        channels["nees"] = rng.chisquare(9, rows)
        for axis in ("x", "y", "z"):
            channels[f"gyro_{axis}"] = 0.01 * rng.standard_normal(rows)
            gravity = -9.81 if axis == "z" else 0.0  # m/s²: specific force in a hover, FRD
            channels[f"accel_{axis}"] = gravity + 0.05 * rng.standard_normal(rows)
        for name, values in (("gps_x", truth["x"]), ("gps_y", truth["y"]),
                             ("gps_altitude", truth["altitude"])):
            channels[name] = _held(values + GPS_NOISE * rng.standard_normal(rows), GPS_EVERY,
                                   FIRST_FIX)
        for name in ("gps_v_north", "gps_v_east", "gps_v_down"):
            channels[name] = _held(0.05 * rng.standard_normal(rows), GPS_EVERY, FIRST_FIX)
        channels["baro_altitude"] = truth["altitude"] + 0.15 * rng.standard_normal(rows)
        channels["magnetometer_heading"] = _wrap(states[:, 11] + 0.03 * rng.standard_normal(rows))
    flight = Flight(t=t, states=states, rotor_speeds=np.full((rows, 4), 400.0),
                    vehicle=qp.Vehicle.preset("luukkonen2011", aerodynamics=None),
                    environment=qp.Environment(atmosphere="none"), dt=DT, channels=channels)
    return Mission(flight=flight, scenario=PLAN, status="completed", message="",
                   reached_times=(), finished_at=None, wall_time_s=0.0)


FIXES = len(range(FIRST_FIX, 2001, GPS_EVERY))  # in the default synthetic log


def _flown_with(mission: Mission, kind: EstimatorType) -> Mission:
    scenario = PLAN.model_copy(update={"estimator": Estimator(type=kind)})
    return dataclasses.replace(mission, scenario=scenario)


def _without_covariance(mission: Mission) -> Mission:
    """The mission as a complementary filter logs it: every std column (and the NEES) NaN."""
    flight = mission.flight
    nan = np.full(len(flight), np.nan)
    channels = {**flight.channels, "x_std": nan, "y_std": nan, "altitude_std": nan, "nees": nan}
    return _flown_with(dataclasses.replace(mission, flight=dataclasses.replace(
        flight, channels=channels)), "complementary")


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height in pixels of the PNG at ``path``, read whole (so it must decode)."""
    import matplotlib.image

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    pixels = matplotlib.image.imread(path)
    assert pixels.shape[:2] == (height, width)
    assert np.ptp(pixels[..., :3]) > 0.5  # something is drawn on it
    return width, height


def _suptitle(figure: Any) -> str:
    return str(figure.get_suptitle())


@pytest.mark.parametrize("draw", [quadpilot.plots.plot_estimation,
                                  quadpilot.plots.plot_estimation_error])
def test_the_figures_are_pngs_of_a_sensible_size(draw: Any, tmp_path: Path) -> None:
    path = draw(_mission(), tmp_path / "figure.png")
    assert path == tmp_path / "figure.png"
    width, height = _png_size(path)
    assert 1000 <= width <= 2000 and 800 <= height <= 1500
    assert sorted(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_the_estimate_is_drawn_over_the_truth_with_the_gps_fixes(drawn: list[Any],
                                                                 tmp_path: Path) -> None:
    mission = _mission()
    quadpilot.plots.plot_estimation(mission, tmp_path / "estimation.png")
    figure = drawn[0]
    panels = figure.get_axes()
    # position on the left, attitude on the right, read row by row
    assert [axes.get_ylabel() for axes in panels] == [
        "x (north) [m]", "roll [deg]", "y (east) [m]", "pitch [deg]", "altitude [m]",
        "yaw [deg]"]
    by_label = {axes.get_ylabel(): axes for axes in panels}
    flight = mission.flight
    for ylabel, name, gps in (("x (north) [m]", "x", "gps_x"), ("y (east) [m]", "y", "gps_y"),
                              ("altitude [m]", "altitude", "gps_altitude")):
        truth, estimate, fixes = by_label[ylabel].get_lines()
        assert truth.get_linestyle() == "-" and estimate.get_linestyle() == "--"
        np.testing.assert_array_equal(truth.get_ydata(), flight.column(name))
        np.testing.assert_array_equal(estimate.get_ydata(), flight.column(f"{name}_est"))
        # a dot per fix, not per held row, and none before the first fix
        assert fixes.get_linestyle() == "None" and fixes.get_marker() == "."
        assert len(fixes.get_xdata()) == FIXES
        assert fixes.get_xdata()[0] == pytest.approx(FIRST_FIX * DT)
        assert np.all(np.isfinite(fixes.get_ydata()))
        np.testing.assert_array_equal(fixes.get_ydata(), flight.channels[gps][FIRST_FIX::GPS_EVERY])
    roll = by_label["roll [deg]"].get_lines()[0].get_ydata()
    np.testing.assert_allclose(roll, np.degrees(flight.column("roll")))  # degrees on the figure
    for axes in panels:
        assert axes.get_xlabel() in ("", "time [s]")
    assert sum(axes.get_xlabel() == "time [s]" for axes in panels) == 2
    assert _suptitle(figure) == "synthetic: EKF estimate against truth"
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert labels == ["truth", "EKF estimate", "GPS fixes"]


def test_the_yaw_is_unwrapped_and_its_estimate_kept_on_the_truths_turn(
        drawn: list[Any], tmp_path: Path) -> None:
    mission = _mission()
    assert np.max(np.abs(np.diff(mission.flight.column("yaw")))) > math.pi  # it does wrap
    quadpilot.plots.plot_estimation(mission, tmp_path / "estimation.png")
    yaw = next(axes for axes in drawn[0].get_axes() if axes.get_ylabel() == "yaw [deg]")
    truth, estimate = (np.asarray(line.get_ydata()) for line in yaw.get_lines())
    assert np.max(np.abs(np.diff(truth))) < 1.0  # deg a row: no vertical line at ±180°
    assert np.max(np.abs(np.diff(estimate))) < 10.0
    assert np.max(np.abs(estimate - truth)) < 10.0
    np.testing.assert_allclose(truth[-1] - truth[0], math.degrees(0.5 * 20.0), atol=1e-6)


def test_nan_in_the_yaw_does_not_spoil_the_rest(drawn: list[Any], tmp_path: Path) -> None:
    mission = _mission()
    states = mission.flight.states.copy()
    states[500, 11] = np.nan
    broken = dataclasses.replace(mission, flight=dataclasses.replace(mission.flight,
                                                                     states=states))
    quadpilot.plots.plot_estimation(broken, tmp_path / "estimation.png")
    yaw = next(axes for axes in drawn[0].get_axes() if axes.get_ylabel() == "yaw [deg]")
    truth = np.asarray(yaw.get_lines()[0].get_ydata())
    assert np.isnan(truth[500]) and np.isfinite(np.delete(truth, 500)).all()


@pytest.mark.parametrize(("kind", "title"), [
    ("ekf", "synthetic: EKF estimate against truth"),
    ("complementary", "synthetic: complementary filter estimate against truth"),
])
def test_the_title_names_the_estimator(kind: EstimatorType, title: str, drawn: list[Any],
                                       tmp_path: Path) -> None:
    mission = _flown_with(_mission(), kind)
    quadpilot.plots.plot_estimation(mission, tmp_path / "estimation.png")
    quadpilot.plots.plot_estimation_error(mission, tmp_path / "estimation_error.png")
    assert _suptitle(drawn[0]) == title
    assert _suptitle(drawn[1]).startswith(title.replace(" against truth", "").replace(
        ": ", ": horizontal error of the "))


def test_the_error_figure_shades_3_sigma_and_compares_with_the_gps(
        drawn: list[Any], tmp_path: Path) -> None:
    mission = _mission()
    quadpilot.plots.plot_estimation_error(mission, tmp_path / "estimation_error.png")
    figure = drawn[0]
    x_panel, y_panel, horizontal = figure.get_axes()
    assert x_panel.get_ylabel() == "x (north) error [m]"
    assert y_panel.get_ylabel() == "y (east) error [m]"
    assert horizontal.get_ylabel() == "horizontal error [m]"
    assert horizontal.get_xlabel() == "time [s]"
    flight = mission.flight
    for axes, name in ((x_panel, "x"), (y_panel, "y")):
        (band,) = axes.collections
        extent = band.get_paths()[0].get_extents()
        assert extent.y0 == pytest.approx(-3.0 * STD) and extent.y1 == pytest.approx(3.0 * STD)
        error = axes.get_lines()[0].get_ydata()
        np.testing.assert_allclose(error, flight.column(f"{name}_est") - flight.column(name))
        labels = [text.get_text() for text in axes.get_legend().get_texts()]
        assert labels[0] == f"{name}_est − {name}" and labels[1].startswith("±3σ (")
        assert labels[1].endswith("% inside)")
    filter_line, gps_dots = horizontal.get_lines()
    ex = flight.column("x_est") - flight.column("x")
    ey = flight.column("y_est") - flight.column("y")
    np.testing.assert_allclose(filter_line.get_ydata(), np.hypot(ex, ey))
    rows = np.arange(FIRST_FIX, len(flight), GPS_EVERY)
    np.testing.assert_allclose(gps_dots.get_ydata(), np.hypot(
        flight.channels["gps_x"][rows] - flight.column("x")[rows],
        flight.channels["gps_y"][rows] - flight.column("y")[rows]))
    labels = [text.get_text() for text in horizontal.get_legend().get_texts()]
    filter_rms, gps_rms = (float(label.split("RMS ")[1].removesuffix(" m")) for label in labels)
    assert filter_rms < 0.5 < 1.5 < gps_rms  # the filter beats the raw GPS, and it shows
    assert "no 3σ band" not in _suptitle(figure)
    # the legends sit beside the panels, over none of the data
    figure.canvas.draw()
    for axes in figure.get_axes():
        assert axes.get_legend().get_window_extent().x0 >= axes.get_window_extent().x1
        assert figure.bbox.contains(*axes.get_legend().get_window_extent().max)


def test_a_wide_band_at_the_start_does_not_set_the_scale(drawn: list[Any],
                                                        tmp_path: Path) -> None:
    mission = _mission()
    flight = mission.flight
    unsure = np.where(flight.t < 0.5, 30.0, STD)  # m: a filter that starts unsure, then settles
    channels = {**flight.channels, "x_std": unsure, "y_std": unsure}
    settling = dataclasses.replace(mission, flight=dataclasses.replace(flight, channels=channels))
    quadpilot.plots.plot_estimation_error(settling, tmp_path / "estimation_error.png")
    for axes, name in zip(drawn[0].get_axes()[:2], ("x", "y"), strict=False):
        low, high = axes.get_ylim()
        largest = np.max(np.abs(flight.column(f"{name}_est") - flight.column(name)))
        assert low == -high and max(largest, 3.0 * STD) < high < 1.2 * max(largest, 3.0 * STD)


def test_all_nan_std_columns_draw_without_a_band(drawn: list[Any], tmp_path: Path) -> None:
    mission = _without_covariance(_mission())
    quadpilot.plots.plot_estimation_error(mission, tmp_path / "estimation_error.png")
    quadpilot.plots.plot_estimation(mission, tmp_path / "estimation.png")
    error_figure = drawn[0]
    assert all(not axes.collections for axes in error_figure.get_axes())
    title = _suptitle(error_figure)
    assert title.startswith("synthetic: horizontal error of the complementary filter estimate")
    assert "no 3σ band: x_std and y_std NaN throughout" in title


def test_all_nan_std_columns_still_write_the_files(tmp_path: Path) -> None:
    mission = _without_covariance(_mission())
    for draw, name in ((quadpilot.plots.plot_estimation_error, "estimation_error.png"),
                       (quadpilot.plots.plot_estimation, "estimation.png")):
        width, height = _png_size(draw(mission, tmp_path / name))
        assert width > 1000 and height > 800


def test_no_gps_yet_draws_the_estimate_alone(drawn: list[Any], tmp_path: Path) -> None:
    mission = _mission()
    nan = np.full(len(mission.flight), np.nan)
    channels = {**mission.flight.channels, "gps_x": nan, "gps_y": nan, "gps_altitude": nan}
    blind = dataclasses.replace(mission, flight=dataclasses.replace(mission.flight,
                                                                    channels=channels))
    quadpilot.plots.plot_estimation(blind, tmp_path / "estimation.png")
    quadpilot.plots.plot_estimation_error(blind, tmp_path / "estimation_error.png")
    assert len(drawn[0].get_axes()[0].get_lines()) == 2
    assert len(drawn[1].get_axes()[2].get_lines()) == 1


def test_mission_figures_draws_them_only_with_x_est(tmp_path: Path) -> None:
    plain = quadpilot.plots.mission_figures(_mission(estimate=False), tmp_path / "plain")
    assert sorted(path.name for path in plain) == ["time.png", "track.png", "track3d.png"]
    estimated = quadpilot.plots.mission_figures(_mission(), tmp_path / "estimated")
    assert sorted(path.name for path in estimated) == [
        "estimation.png", "estimation_error.png", "time.png", "track.png", "track3d.png"]
    for path in estimated:
        _png_size(path)
    assert sorted(path.name for path in (tmp_path / "estimated").iterdir()) == sorted(
        path.name for path in estimated)


def test_mission_figures_draws_them_from_the_thinned_log(drawn: list[Any],
                                                        tmp_path: Path) -> None:
    mission = _mission(rows=12001)
    quadpilot.plots.mission_figures(mission, tmp_path)
    estimation, error = drawn[-2:]
    assert _suptitle(estimation).endswith("estimate against truth")
    for figure in (estimation, error):
        lengths = {len(line.get_xdata()) for axes in figure.get_axes()
                   for line in axes.get_lines()[:1]}
        assert max(lengths) < len(mission.flight) and max(lengths) <= 4001


def test_an_estimation_figure_that_fails_is_told_and_the_others_drawn(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    def broken(mission: object, path: Path) -> Path:
        raise RuntimeError("no fonts")

    monkeypatch.setattr(quadpilot.plots, "plot_estimation", broken)
    monkeypatch.setattr(quadpilot.plots, "MISSION_FIGURES", {})  # only the estimation ones
    failures: list[str] = []
    paths = quadpilot.plots.mission_figures(_mission(), tmp_path, failures)
    assert failures == ["estimation.png not drawn: RuntimeError: no fonts"]
    assert [path.name for path in paths] == ["estimation_error.png"]
    with pytest.raises(RuntimeError, match="no fonts"):  # without a list the error goes up
        quadpilot.plots.mission_figures(_mission(), tmp_path)


def test_a_delayed_fix_is_drawn_when_it_was_taken(drawn: list[Any], tmp_path: Path) -> None:
    """A fix logged at t was taken ``gps.delay`` earlier: that is where it is drawn."""
    mission = _mission()
    sensors = PLAN.sensors.model_copy(update={
        "gps": PLAN.sensors.gps.model_copy(update={"delay": 0.11})})
    delayed = dataclasses.replace(mission, scenario=PLAN.model_copy(update={"sensors": sensors}))
    quadpilot.plots.plot_estimation(delayed, tmp_path / "estimation.png")
    panel = next(axes for axes in drawn[0].get_axes() if axes.get_ylabel() == "x (north) [m]")
    fixes = panel.get_lines()[2]
    assert fixes.get_xdata()[0] == pytest.approx(FIRST_FIX * DT - 0.11)
