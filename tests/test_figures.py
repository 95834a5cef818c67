"""The static figures read as they should: the 3-D view to scale with its hurdles named in the
legend, the step figures' legends off the data and every rotor visible, Fig. 10's look-ahead in
its legend and its inserted waypoints told apart, the sweep's histograms titled and in a unit
that suits their values.  The figures are inspected as matplotlib objects (kept by the
``drawn`` fixture instead of saved), not compared as pictures."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.text import Text

import quadpilot as qp
import quadpilot.plots
from quadpilot.experiments import (
    Axis,
    StepResult,
    experiment_environment,
    experiment_vehicle,
    step_experiment,
)
from quadpilot.mission import Mission
from quadpilot.plots import length_unit, rotor_labels
from quadpilot.scenario import load_scenario, parse_scenario

TWO_KINDS = """
name: two-kinds
start: [0, 0, 0]
waypoints: [[0, 0, 4], [15, 0, 4], [15, 8, 4]]
hurdles:
  - {name: low, vertices: [[4, -2], [6, -2], [6, 2], [4, 2]], height: 2.5}
  - {name: tall, vertices: [[9, -2], [10, -2], [10, 1], [9, 1]]}
  - {name: post, vertices: [[13, 3], [14, 3], [14, 4]], height: 7}
avoidance: {method: geometric, clearance: 1.0}
"""


@pytest.fixture(scope="module")
def hurdle() -> Mission:
    """paper-hurdle with the geometric avoider: one detection, six inserted waypoints in two
    groups of three a few centimetres apart (the corners of the grown wall)."""
    return qp.fly("paper-hurdle")


@pytest.fixture(scope="module")
def paper_method() -> Mission:
    """paper-hurdle with the paper's look-ahead method (it crashes into the wall)."""
    plan = load_scenario("paper-hurdle")
    return qp.fly(plan.model_copy(update={
        "avoidance": plan.avoidance.model_copy(update={"method": "paper"})}))


@pytest.fixture(scope="module")
def two_kinds() -> Mission:
    """A low hurdle flown over, a sky-tall one flown round and a post taller than the flight."""
    return qp.fly(parse_scenario(TWO_KINDS, "two-kinds"))


def _legend_labels(axes: Any) -> list[str]:
    return [text.get_text() for text in axes.get_legend().get_texts()]


# --- the 3-D view -------------------------------------------------------------------------


def _edges_up_to(axes: Any, height: float) -> list[Any]:
    """The lines of ``axes`` that are hurdle edges (colour HURDLE_EDGE) reaching ``height``."""
    import matplotlib.colors

    edge = matplotlib.colors.to_rgba(quadpilot.plots.HURDLE_EDGE)
    return [line for line in axes.get_lines()
            if matplotlib.colors.to_rgba(line.get_color()) == edge
            and np.isclose(np.max(line.get_data_3d()[2]), height)]


def test_the_3d_view_is_to_scale_and_titled(hurdle: Mission, drawn: list[Any],
                                            tmp_path: Path) -> None:
    quadpilot.plots.plot_3d(hurdle, tmp_path / "track3d.png")
    (axes,) = drawn[0].get_axes()
    assert axes.get_title().startswith("paper-hurdle: ")
    spans = np.array([np.ptp(axes.get_xlim()), np.ptp(axes.get_ylim()), np.ptp(axes.get_zlim())])
    # a metre as long on every axis: the box's sides in the ratio of the spans they show
    box = np.asarray(axes.get_box_aspect(), dtype=float)
    np.testing.assert_allclose(box / box[0], spans / spans[0], rtol=1e-9)
    assert spans[2] < 0.7 * spans[0]  # the 10 m altitude is not stretched to the 24 m width
    # everything drawn is inside the box, from the ground up
    flight = hurdle.flight
    assert axes.get_zlim()[0] <= 0.0 and axes.get_zlim()[1] >= flight.altitude.max()
    assert axes.get_xlim()[0] <= flight.states[:, 1].min() <= axes.get_xlim()[1]
    assert axes.get_ylim()[0] <= flight.states[:, 0].min() <= axes.get_ylim()[1]


def test_a_sky_tall_hurdle_is_cut_above_the_flight_and_says_so(hurdle: Mission, drawn: list[Any],
                                                               tmp_path: Path) -> None:
    assert hurdle.scenario.hurdles[0].height is None
    quadpilot.plots.plot_3d(hurdle, tmp_path / "track3d.png")
    (axes,) = drawn[0].get_axes()
    highest = max(float(hurdle.flight.altitude.max()), 10.0)
    sky = highest + quadpilot.plots.SKY_TALL_MARGIN_M
    labels = _legend_labels(axes)
    assert labels[0] == f"sky-tall hurdle, cut at {sky:.3g} m"
    assert labels[1:] == ["planned route", "flown"]
    edges = _edges_up_to(axes, sky)
    assert len(edges) == 1 + 4  # the cut outline and the four corners
    (cut,) = [line for line in edges if np.ptp(line.get_data_3d()[2]) == 0.0]
    assert cut.get_linestyle() == "--"  # the cut drawn dashed: the wall goes on up
    assert axes.get_zlim()[1] >= sky


def test_hurdles_of_a_height_are_drawn_to_it(two_kinds: Mission, drawn: list[Any],
                                             tmp_path: Path) -> None:
    quadpilot.plots.plot_3d(two_kinds, tmp_path / "track3d.png")
    (axes,) = drawn[0].get_axes()
    # the sky-tall one above everything, the post (7 m) included
    sky = 7.0 + quadpilot.plots.SKY_TALL_MARGIN_M
    assert _legend_labels(axes)[:2] == [f"sky-tall hurdle, cut at {sky:.3g} m", "hurdles"]
    for height, corners in ((2.5, 4), (7.0, 3), (sky, 4)):
        edges = _edges_up_to(axes, height)
        assert len(edges) == 1 + corners, height
        top = next(line for line in edges if np.ptp(line.get_data_3d()[2]) == 0.0)
        assert top.get_linestyle() == ("--" if height == sky else "-")


# --- the step figures ---------------------------------------------------------------------


Steps = dict[tuple[Axis, float, bool], StepResult]
STEPS: list[tuple[Axis, float, bool]] = [("yaw", 1.0, False), ("yaw", 1.0, True),
                                         ("x", 1.0, False), ("roll", 1.0, False),
                                         ("x", -1.0, False)]


@pytest.fixture(scope="module")
def steps() -> Steps:
    """The unit steps (axis, size, ideal) of ``STEPS``, flown as ``quadpilot step`` does."""
    vehicle, environment = experiment_vehicle(), experiment_environment(None)
    return {(axis, size, ideal): step_experiment(axis, size, ideal=ideal, vehicle=vehicle,
                                                 environment=environment)
            for axis, size, ideal in STEPS}


def _display_points(line: Any) -> np.ndarray:
    x, y = (np.asarray(values, dtype=float) for values in line.get_data())
    return np.asarray(line.axes.transData.transform(np.column_stack([x, y])))


def _inside(box: Any, points: np.ndarray) -> np.ndarray:
    return np.asarray((points[:, 0] > box.x0) & (points[:, 0] < box.x1)
                      & (points[:, 1] > box.y0) & (points[:, 1] < box.y1))


@pytest.mark.parametrize("step", STEPS, ids=lambda step: "-".join(map(str, step)))
def test_the_step_legends_cover_no_data(step: tuple[Axis, float, bool], steps: Steps,
                                        drawn: list[Any], tmp_path: Path) -> None:
    quadpilot.plots.plot_step(steps[step], tmp_path / "step.png")
    figure = drawn[0]
    figure.canvas.draw()
    panels = figure.get_axes()
    for axes in (panels[0], panels[-1]):
        box = axes.get_legend().get_window_extent()
        for line in axes.get_lines():
            points = _display_points(line)
            if len(points) > 2:  # a line of data (not Ωmax's, drawn across under the legend)
                assert not _inside(box, points).any(), (axes.get_ylabel(), line.get_label())
    top = panels[0]
    reference, response = top.get_lines()[:2]
    assert reference.get_label() == "reference"
    # the summary covers neither: it sits on the side the response left
    (summary,) = top.texts
    box = summary.get_window_extent()
    for line in (reference, response):
        assert not _inside(box, _display_points(line)[len(line.get_xdata()) // 2:]).any()


def test_the_rotor_speed_limit_is_labelled(steps: Steps, drawn: list[Any],
                                           tmp_path: Path) -> None:
    result = steps[("x", 1.0, False)]
    quadpilot.plots.plot_step(result, tmp_path / "step.png")
    rotors = drawn[0].get_axes()[-1]
    limit = result.flight.vehicle.rotor_speed_max
    assert limit is not None
    (line,) = [line for line in rotors.get_lines() if line.get_label().startswith("Ωmax")]
    assert np.allclose(line.get_ydata(), limit)
    assert line.get_label() == f"Ωmax {limit:.4g} rad/s"
    assert line.get_label() in _legend_labels(rotors)
    drawn.clear()
    quadpilot.plots.plot_step(steps[("yaw", 1.0, True)], tmp_path / "step.png")  # no limit: none
    assert not any(text.startswith("Ωmax") for text in _legend_labels(drawn[0].get_axes()[-1]))


def test_a_yaw_step_shows_every_rotor_and_says_which_are_equal(
        steps: Steps, drawn: list[Any], tmp_path: Path) -> None:
    result = steps[("yaw", 1.0, False)]
    flight = result.flight
    commands = [flight.column(f"omega{k}_cmd") for k in range(1, 5)]
    np.testing.assert_allclose(commands[0], commands[2])  # a yaw step: pairs equal throughout
    np.testing.assert_allclose(commands[1], commands[3])
    assert not np.allclose(commands[0], commands[1])
    quadpilot.plots.plot_step(result, tmp_path / "step.png")
    rotors = drawn[0].get_axes()[-1]
    lines = {line.get_label(): line for line in rotors.get_lines()}
    named = [label for label in _legend_labels(rotors) if not label.startswith(("Ωmax", "sat"))]
    assert named == ["Ω1", "Ω2", "Ω3 = Ω1", "Ω4 = Ω2"]
    for below, over in (("Ω1", "Ω3 = Ω1"), ("Ω2", "Ω4 = Ω2")):
        wide, dashed = lines[below], lines[over]
        np.testing.assert_array_equal(wide.get_ydata(), dashed.get_ydata())
        # the one drawn over is dashed, narrower and on top: both show
        assert wide.get_linestyle() == "-" and dashed.get_linestyle() == "--"
        assert dashed.get_linewidth() < 0.7 * wide.get_linewidth()
        assert dashed.get_zorder() > wide.get_zorder()
        assert wide.get_color() != dashed.get_color()
    # Ω3's and Ω4's dashes fall in each other's gaps: over each other both show too
    three, four = lines["Ω3 = Ω1"], lines["Ω4 = Ω2"]
    (offset3, dashes3), (offset4, dashes4) = three._unscaled_dash_pattern, \
        four._unscaled_dash_pattern
    assert dashes3 == dashes4 and len(dashes3) == 2
    assert offset4 - offset3 == pytest.approx(dashes3[0])
    # and Ω2 over Ω1 leaves a rim of Ω1
    assert lines["Ω2"].get_linewidth() < 0.7 * lines["Ω1"].get_linewidth()
    styles = {(line.get_color(), line.get_linestyle(), line.get_linewidth())
              for label, line in lines.items() if label.startswith("Ω") and "max" not in label}
    assert len(styles) == 4


def test_the_time_figure_shows_every_rotor_even_where_they_are_equal(
        drawn: list[Any], tmp_path: Path) -> None:
    # a straight climb and hover: the four rotors equal throughout, each still seen
    mission = qp.fly(parse_scenario(
        "start: [0, 0, 0]\nwaypoints: [[0, 0, 2]]\nguidance: {final_hover: 0.5}\n", "climb"))
    quadpilot.plots.plot_time_history(mission, tmp_path / "time.png")
    rotors = next(axes for axes in drawn[0].get_axes()
                  if axes.get_ylabel() == "rotor speed [rad/s]")
    lines = [line for line in rotors.get_lines() if line.get_label().startswith("Ω")]
    assert [line.get_label() for line in lines] == ["Ω1", "Ω2 = Ω1", "Ω3 = Ω1", "Ω4 = Ω1"]
    widths = [line.get_linewidth() for line in lines]
    assert widths[0] > widths[1] > widths[2]  # each narrower over the one it may hide
    assert len({str(line.get_linestyle()) + line.get_color() for line in lines}) == 4


def test_rotor_labels_name_only_pairs_equal_throughout() -> None:
    one, two = np.linspace(600.0, 650.0, 50), np.linspace(650.0, 600.0, 50)
    assert rotor_labels([one, two, one, two]) == ["Ω1", "Ω2", "Ω3 = Ω1", "Ω4 = Ω2"]
    nudged = one.copy()
    nudged[10] += 0.5  # rad/s: a real difference at one row
    assert rotor_labels([one, two, nudged, two + 1.0]) == ["Ω1", "Ω2", "Ω3", "Ω4"]
    assert rotor_labels([one, two, one + 1e-9, two]) == ["Ω1", "Ω2", "Ω3 = Ω1", "Ω4 = Ω2"]
    # a climb: all four equal, each named after the first
    assert rotor_labels([one] * 4) == ["Ω1", "Ω2 = Ω1", "Ω3 = Ω1", "Ω4 = Ω1"]
    assert rotor_labels([one, two, nudged, one]) == ["Ω1", "Ω2", "Ω3", "Ω4 = Ω1"]


def test_a_roll_step_names_the_one_equal_pair(steps: Steps,
                                              drawn: list[Any], tmp_path: Path) -> None:
    quadpilot.plots.plot_step(steps[("roll", 1.0, False)], tmp_path / "step.png")
    labels = _legend_labels(drawn[0].get_axes()[-1])
    assert "Ω3 = Ω1" in labels and "Ω4" in labels  # rolling: rotors 2 and 4 differ


# --- Fig. 10 ------------------------------------------------------------------------------


def test_the_look_ahead_is_in_the_legend(paper_method: Mission, hurdle: Mission,
                                         drawn: list[Any], tmp_path: Path) -> None:
    looked = [d for d in paper_method.detections if d.lookahead is not None]
    assert looked
    quadpilot.plots.plot_avoidance(paper_method, tmp_path / "avoidance.png")
    axes = drawn[0].get_axes()[0]
    assert "look-ahead at a detection" in _legend_labels(axes)
    segments = [line for line in axes.get_lines() if line.get_color() == "tab:orange"
                and line.get_linestyle() == "-"]
    assert len(segments) == len(looked)
    detection = looked[0]
    assert detection.lookahead is not None
    np.testing.assert_allclose(segments[0].get_xdata(),
                               [detection.position[1], detection.lookahead[1]])
    drawn.clear()
    assert all(d.lookahead is None for d in hurdle.detections)  # the geometric avoider: none
    quadpilot.plots.plot_avoidance(hurdle, tmp_path / "avoidance.png")
    assert "look-ahead at a detection" not in _legend_labels(drawn[0].get_axes()[0])


def test_the_inserted_waypoints_are_numbered_apart(hurdle: Mission, drawn: list[Any],
                                                   tmp_path: Path) -> None:
    inserted = np.array(hurdle.inserted)
    assert len(inserted) == 6
    # they crowd: the nearest are a few tenths of a metre apart on a map 25 m wide
    nearest = min(np.hypot(*(a - b)[:2]) for a, b in itertools.combinations(inserted, 2))
    assert nearest < 0.3
    quadpilot.plots.plot_avoidance(hurdle, tmp_path / "avoidance.png")
    figure = drawn[0]
    axes = figure.get_axes()[0]
    assert "inserted waypoints 1–6" in _legend_labels(axes)
    figure.canvas.draw()
    numbers = {text.get_text(): text for text in axes.texts if text.get_text().isdigit()}
    assert sorted(numbers) == ["1", "2", "3", "4", "5", "6"]
    # the numbers' own boxes (an annotation's extent takes in its leader line too)
    boxes = {name: Text.get_window_extent(text) for name, text in numbers.items()}
    for (one, a), (other, b) in itertools.combinations(boxes.items(), 2):
        assert not a.overlaps(b), (one, other)  # every number stands alone
    axes_box = axes.get_window_extent()
    for name, text in numbers.items():
        assert axes_box.contains(*boxes[name].min) and axes_box.contains(*boxes[name].max)
        # each joined to its own waypoint (the k-th inserted) by a leader line
        np.testing.assert_allclose(text.xy, inserted[int(name) - 1][[1, 0]])
        assert text.arrow_patch is not None
        # and it is off the track, beside it
        track = _display_points(next(line for line in axes.get_lines()
                                     if line.get_label() == "flown"))
        assert not _inside(boxes[name], track).any(), name
    # numbers in one row follow their waypoints: no leaders cross
    for group in ((0, 1, 2), (3, 4, 5)):
        along = [boxes[str(k + 1)].y0 for k in group]
        waypoints = [inserted[k][0] for k in group]
        assert np.argsort(along).tolist() == np.argsort(waypoints).tolist()


def test_clusters_chain_near_points() -> None:
    points = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [0.2, 0.0], [5.05, 5.0], [9.0, 0.0]])
    assert quadpilot.plots._clusters(points, 0.15) == [[0, 1, 3], [2, 4], [5]]


def test_mission_figures_draws_fig_10_from_the_thinned_log(hurdle: Mission, drawn: list[Any],
                                                           tmp_path: Path) -> None:
    assert len(hurdle.flight) > 10_000
    quadpilot.plots.mission_figures(hurdle, tmp_path)
    avoidance = drawn[-1].get_axes()[0]
    (flown,) = [line for line in avoidance.get_lines() if line.get_label() == "flown"]
    assert len(flown.get_xdata()) <= 4100  # every 18th row of 73 001
    assert avoidance.get_title().endswith("min clearance 1.00 m")  # the whole flight's figure


# --- the sweep's histograms ---------------------------------------------------------------


def test_length_units_suit_the_values() -> None:
    assert length_unit([0.5, 1.2]) == ("m", 1.0)
    assert length_unit([-0.3, 0.05]) == ("m", 1.0)  # the largest in size sets it
    assert length_unit([0.0007, 0.0021]) == ("mm", 1e3)
    assert length_unit([2e-6, 5e-5]) == ("µm", 1e6)
    assert length_unit([0.0, 0.0]) == ("m", 1.0)


def test_the_histograms_are_titled_edged_and_in_mm_when_small(drawn: list[Any],
                                                              tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    rows = [{"min_clearance_m": f"{1.0 + 0.02 * rng.standard_normal():.6f}",
             "rms_cross_track_m": f"{abs(0.001 + 0.0003 * rng.standard_normal()):.8f}"}
            for _ in range(120)]
    rows.append({"min_clearance_m": "", "rms_cross_track_m": "0.00095"})  # no clearance here
    names = quadpilot.plots.sweep_figures(rows, tmp_path)
    assert names == ["min_clearance_m.png", "rms_cross_track_m.png"]
    clearance, tracking = (figure.get_axes()[0] for figure in drawn)
    assert clearance.get_xlabel() == "minimum clearance to a hurdle [m]"
    assert tracking.get_xlabel() == "RMS cross-track error [mm]"
    assert clearance.get_title().startswith("Minimum clearance to a hurdle: 120 runs, median ")
    assert tracking.get_title().startswith("RMS cross-track error: 121 runs, median ")
    assert tracking.get_title().endswith(" mm")
    # drawn in mm: ticks like 1.0, not 0.0010
    values = np.array([float(row["rms_cross_track_m"]) for row in rows])
    low, high = tracking.get_xlim()
    assert low <= 1e3 * values.min() and 1e3 * values.max() <= high and high < 10.0
    counts = [patch.get_height() for patch in tracking.patches]
    assert sum(counts) == len(values)
    for axes in (clearance, tracking):
        bars = axes.patches
        assert all(bar.get_linewidth() > 0.0 and bar.get_edgecolor()[3] > 0.0 for bar in bars)
        assert bars[0].get_edgecolor() != bars[0].get_facecolor()
        ticks = axes.get_yticks()
        assert np.allclose(ticks, np.round(ticks))  # a count of runs is a whole number
