"""Figures.  matplotlib is imported here only, and only when a figure is drawn."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadpilot.experiments import ATTITUDE_AXES, REFERENCE_COLUMN, UNITS, StepResult
from quadpilot.flight import thinned_rows
from quadpilot.guidance.avoidance import HurdleMap
from quadpilot.io import atomic_write
from quadpilot.mission import Mission


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only: no screen needed
    import matplotlib.pyplot as plt

    return plt


# zlib's fastest level: a figure's PNG about 14 % larger, drawn and written about 9 % sooner
PNG_COMPRESSION = 1


def save_figure(figure: Any, path: str | os.PathLike[str]) -> Path:
    """Write a matplotlib figure as PNG, complete or not at all, and close it."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    if isinstance(figure.get_layout_engine(), PlaceHolderLayoutEngine):
        # laid out in place (tight_layout): without this, savefig would draw the whole figure
        # once more before drawing it, to lay it out again
        figure.set_layout_engine(None)
    try:
        return atomic_write(path, lambda temporary: figure.savefig(
            temporary, format="png", dpi=120, pil_kwargs={"compress_level": PNG_COMPRESSION}))
    finally:
        _pyplot().close(figure)


def _tight_layout(figure: Any, best: Sequence[Any] = ()) -> None:
    """``figure.tight_layout()``, then each legend of ``best`` (placed ``loc="best"`` inside
    its axes, so that it does not move the layout) pinned where it is best in the axes as laid
    out: its place is searched for once, not again and again as the figure is drawn (each
    search a pass over every point of every line)."""
    for legend in best:
        legend.set_in_layout(False)
    figure.tight_layout()
    renderer = figure.canvas.get_renderer() if best else None
    for legend in best:
        box = legend.get_window_extent(renderer)  # the best place in the axes as laid out
        anchor = legend.get_bbox_to_anchor()
        legend.set_loc(((box.x0 - anchor.x0) / anchor.width,
                        (box.y0 - anchor.y0) / anchor.height))


def _shade_saturation(axes: Any, t: np.ndarray, saturated: np.ndarray) -> None:
    flagged = saturated > 0.5
    if not np.any(flagged):
        return
    edges = np.diff(np.concatenate([[0], flagged.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    for first, last in zip(starts, ends, strict=True):
        axes.axvspan(t[first], t[last], color="tab:red", alpha=0.15, lw=0,
                     label="saturated" if first == starts[0] else None)


# the rotors in the rotor panels of the step figures and time.png: a step about one axis, or a
# straight climb or hover, leaves rotors equal (1 and 3 on one arm, 2 and 4 on the other; all
# four in a climb), so each is drawn so that it
# shows over the one it may equal: Ω1 wide and pale, Ω2 narrower over it, Ω3 and Ω4 dashed over
# both, their dashes in each other's gaps
ROTOR_STYLES: tuple[dict[str, Any], ...] = (
    {"lw": 4.0, "ls": "-", "alpha": 0.5, "zorder": 2},
    {"lw": 2.0, "ls": "-", "alpha": 0.9, "zorder": 2.1},
    {"lw": 1.2, "ls": (0.0, (3.0, 3.0)), "zorder": 3},
    {"lw": 1.2, "ls": (3.0, (3.0, 3.0)), "zorder": 3.1},
)


def _equal_throughout(first: np.ndarray, second: np.ndarray) -> bool:
    """Whether two rotor commands are equal at every row (to a millionth of the larger)."""
    both = np.concatenate([first, second])
    scale = max(1.0, float(np.max(np.abs(both[np.isfinite(both)]), initial=0.0)))
    return bool(np.allclose(first, second, rtol=0.0, atol=1e-6 * scale, equal_nan=True))


def rotor_labels(commands: Sequence[np.ndarray]) -> list[str]:
    """The legend's names of the rotor commands (rad/s): ``"Ω3 = Ω1"`` for one equal throughout
    to an earlier one (the first such)."""
    labels = []
    for k, command in enumerate(commands):
        same = next((j for j in range(k) if _equal_throughout(commands[j], command)), None)
        labels.append(f"Ω{k + 1}" if same is None else f"Ω{k + 1} = Ω{same + 1}")
    return labels


def plot_step(result: StepResult, path: str | os.PathLike[str]) -> Path:
    """The step response in the style of the paper's Figs. 4–8, with its figures, and the rotor
    commands below it (saturated stretches shaded, the rotor speed limit Ωmax drawn dotted); the
    legends sit at mid-height on the right, where the response has settled at the reference's
    end above or below them."""
    plt = _pyplot()
    flight = result.flight
    angle = result.axis in ATTITUDE_AXES
    scale = math.degrees(1.0) if angle else 1.0
    unit = "deg" if angle else UNITS[result.axis]
    # position steps get a middle panel with what the outer loop asked of the inner one
    inner = {"x": "pitch", "y": "roll"}.get(result.axis)
    rows = 2 if angle else 3
    figure, panels = plt.subplots(rows, 1, figsize=(8, 6.5 if angle else 8.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 2] if angle else [3, 2, 2]})
    top, bottom = panels[0], panels[-1]
    if inner is not None:
        middle = panels[1]
        middle.plot(flight.t, np.degrees(flight.column(f"{inner}_ref")), "k--", lw=1,
                    label=f"{inner} reference")
        middle.plot(flight.t, np.degrees(flight.column(inner)), "tab:orange", lw=1.5,
                    label=inner)
        middle.set_ylabel(f"{inner} [deg]")
        middle.grid(alpha=0.3)
        middle.legend(loc="upper right", fontsize="small")
    elif not angle:
        middle = panels[1]
        middle.plot(flight.t, flight.column("u1"), "tab:orange", lw=1.5, label="thrust u1")
        middle.axhline(flight.vehicle.mass * flight.environment.gravity, color="0.4", lw=0.8,
                       ls=":", label="weight")
        middle.set_ylabel("thrust [N]")
        middle.grid(alpha=0.3)
        middle.legend(loc="upper right", fontsize="small")
    top.plot(flight.t, flight.column(REFERENCE_COLUMN[result.axis]) * scale, "k--", lw=1,
             label="reference")
    top.plot(flight.t, result.response * scale, "tab:blue", lw=1.8, label=result.axis)
    info = result.info
    settling = "not settled" if math.isnan(info.settling_time) else f"{info.settling_time:.2f} s"
    summary = (f"rise time (10–90 %) {info.rise_time:.2f} s\n"
               f"overshoot {info.overshoot_percent:.2f} %\nsettling (2 %) {settling}\n"
               f"steady-state error {info.steady_state_error * scale:.2g} {unit}")
    # on the side the response left: below the reference's end for a step up, above it for one
    # down
    up = result.size >= 0.0
    top.text(0.98, 0.05 if up else 0.95, summary, transform=top.transAxes, ha="right",
             va="bottom" if up else "top",
             bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85})
    mode = "ideal actuators" if result.ideal else "rotor limits on"
    size = result.size * scale
    top.set_title(f"Step response of {result.axis} ({size:.4g} {unit} step, {mode})")
    top.set_ylabel(f"{result.axis} [{unit}]")
    top.grid(alpha=0.3)
    top.legend(loc="center right")
    commands = [flight.column(f"omega{k + 1}_cmd") for k in range(4)]
    for k, (command, label) in enumerate(zip(commands, rotor_labels(commands), strict=True)):
        bottom.plot(flight.t, command, color=f"C{k}", label=label, **ROTOR_STYLES[k])
    _shade_saturation(bottom, flight.t, flight.column("saturated"))
    top_speed = flight.vehicle.rotor_speed_max
    if top_speed is not None and not result.ideal:
        bottom.axhline(top_speed, color="0.3", lw=1.0, ls=":",
                       label=f"Ωmax {top_speed:.4g} rad/s")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("rotor command [rad/s]")
    bottom.grid(alpha=0.3)
    entries = len(bottom.get_legend_handles_labels()[1])
    bottom.legend(loc="center right", ncol=(entries + 1) // 2, fontsize="small")
    figure.tight_layout()
    return save_figure(figure, path)


def thinned_mission(mission: Mission, points: int = 4000) -> Mission:
    """The mission as its figures draw it: every k-th sample of a long log (a line of more
    points than a figure has pixels only costs time)."""
    flight = mission.flight
    if len(flight) <= 2 * points - 1:  # every row would be kept
        return mission
    return dataclasses.replace(mission, flight=flight.select(thinned_rows(len(flight), points)))


def _planned_route(mission: Mission) -> np.ndarray:
    scenario = mission.scenario
    return np.array([scenario.start, *scenario.positions], dtype=np.float64)


def _trajectory_points(mission: Mission) -> list[np.ndarray]:
    """The smooth trajectories a ``minimum_snap`` flight planned, each sampled every 0.05 s as
    (n, 3) ``[x, y, altitude]``."""
    samples = []
    for trajectory in mission.trajectories:
        times = np.arange(0.0, trajectory.duration + 0.05, 0.05)
        samples.append(np.asarray(trajectory.evaluate(np.minimum(times, trajectory.duration))))
    return samples


def _draw_trajectories(axes: Any, mission: Mission) -> None:
    """The smooth trajectories a ``minimum_snap`` flight planned, on a map."""
    for index, points in enumerate(_trajectory_points(mission)):
        axes.plot(points[:, 1], points[:, 0], color="tab:purple", lw=1,
                  label="planned trajectory" if index == 0 else None)


def _draw_hurdles(axes: Any, mission: Mission) -> None:
    scenario = mission.scenario
    for index, hurdle in enumerate(scenario.hurdles):
        corners = np.array([*hurdle.vertices, hurdle.vertices[0]])
        # drawn like the tracks: y (east) across, x (north) up
        axes.fill(corners[:, 1], corners[:, 0], color="0.55", alpha=0.6,
                  label="hurdles" if index == 0 else None)
        center = corners[:-1].mean(axis=0)
        axes.annotate(scenario.hurdle_name(index), (center[1], center[0]), ha="center",
                      va="center", fontsize="small")


WIND_CHANNELS = ("wind_north", "wind_east", "wind_down")


def _mean_wind(mission: Mission) -> tuple[float, float, float, float] | None:
    """The scenario's mean wind at the route's highest waypoint, ``(north, east, down,
    altitude)`` (m/s, m), or None without a wind."""
    wind = mission.scenario.environment.wind
    if wind is None:
        return None
    altitude = max(point[2] for point in [mission.scenario.start, *mission.scenario.positions])
    north, east, down = (float(value) for value in np.asarray(wind.mean_at(altitude)))
    return north, east, down, float(altitude)


def _draw_mean_wind(axes: Any, mission: Mission, route: np.ndarray) -> None:
    """The mean wind as an arrow (its horizontal part, a fifth as long as the route is wide)
    upwind of the route, blowing onto it, with its speed in the legend."""
    mean = _mean_wind(mission)
    if mean is None:
        return
    north, east, down, altitude = mean
    horizontal = math.hypot(north, east)
    speed = math.sqrt(north * north + east * east + down * down)
    if speed == 0.0:
        return
    label = f"mean wind {speed:.3g} m/s at {altitude:g} m"
    if horizontal == 0.0:  # straight up or down: nothing to point at in the plane
        axes.plot([], [], " ", label=label + " (vertical)")
        return
    extent = np.ptp(route[:, :2], axis=0)
    span = float(extent.max()) or 10.0
    direction = np.array([north, east]) / horizontal
    centre = route[:, :2].min(axis=0) + 0.5 * extent
    # upwind of the route, blowing onto it: from outside its box, a fifth of its size long
    reach = float(np.abs(direction) @ (0.5 * extent))
    tail = centre - direction * (reach + 0.3 * span)
    along = direction * 0.2 * span
    # drawn like the tracks: y (east) across, x (north) up
    axes.arrow(tail[1], tail[0], along[1], along[0], width=0.015 * span,
               length_includes_head=True, color="tab:cyan", alpha=0.9, zorder=3, label=label)


def _wind_met(flight: Any) -> np.ndarray | None:
    """The air velocity the vehicle met, (n, 3) NED m/s, or None in still air (no wind
    channels, or nothing but zeros in them)."""
    if not all(name in flight.channels for name in WIND_CHANNELS):
        return None
    wind = np.column_stack([flight.channels[name] for name in WIND_CHANNELS])
    finite = wind[np.all(np.isfinite(wind), axis=1)]
    return wind if finite.size and np.any(finite != 0.0) else None


def plot_track(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """The paper's Fig. 9: the x-y track over the planned route, roll and pitch below it; the
    scenario's mean wind as an arrow when it has one."""
    plt = _pyplot()
    flight = mission.flight
    route = _planned_route(mission)
    figure = plt.figure(figsize=(8, 9))
    grid = figure.add_gridspec(3, 1, height_ratios=[3, 1, 1])
    track = figure.add_subplot(grid[0])
    _draw_hurdles(track, mission)
    # x north is drawn up and y east to the right, as on a map
    track.plot(route[:, 1], route[:, 0], "k--", lw=1, marker="o", ms=5, label="planned route")
    _draw_trajectories(track, mission)
    track.plot(flight.states[:, 1], flight.states[:, 0], "tab:blue", lw=1.8, label="flown")
    _draw_mean_wind(track, mission, route)
    track.set_xlabel("y (east) [m]")
    track.set_ylabel("x (north) [m]")
    track.set_aspect("equal", adjustable="datalim")
    track.grid(alpha=0.3)
    legend = track.legend(loc="best", fontsize="small")
    track.set_title(f"{mission.scenario.name}: trajectory tracking ({mission.status})")
    for row, (name, label) in enumerate((("roll", "roll"), ("pitch", "pitch")), start=1):
        axes = figure.add_subplot(grid[row])
        axes.plot(flight.t, np.degrees(flight.column(name)), lw=1.2)
        axes.set_ylabel(f"{label} [deg]")
        axes.grid(alpha=0.3)
        if row == 2:
            axes.set_xlabel("time [s]")
    _tight_layout(figure, [legend])
    return save_figure(figure, path)


def plot_time_history(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """Altitude, attitude and rotor speeds against time, with their references, and the wind
    the vehicle met (its speed and NED components) unless the air was still."""
    plt = _pyplot()
    flight = mission.flight
    wind = _wind_met(flight)
    rows = 3 if wind is None else 4
    figure, panels = plt.subplots(rows, 1, figsize=(8, 8 if wind is None else 10.5),
                                  sharex=True)
    height, attitude, rotors = panels[:3]
    if wind is None:
        height.set_title("still air", fontsize="small", loc="right")
    height.plot(flight.t, flight.column("altitude_ref"), "k--", lw=1, label="reference")
    height.plot(flight.t, flight.altitude, "tab:blue", lw=1.5, label="altitude")
    height.set_ylabel("altitude [m]")
    legends = [height.legend(loc="best", fontsize="small")]
    for name, colour in (("roll", "tab:blue"), ("pitch", "tab:orange"), ("yaw", "tab:green")):
        attitude.plot(flight.t, np.degrees(flight.column(name)), colour, lw=1.2, label=name)
    attitude.set_ylabel("attitude [deg]")
    legends.append(attitude.legend(loc="best", fontsize="small", ncol=3))
    speeds = [flight.rotor_speeds[:, k] for k in range(4)]
    for k, (speed, label) in enumerate(zip(speeds, rotor_labels(speeds), strict=True)):
        rotors.plot(flight.t, speed, color=f"C{k}", label=label, **ROTOR_STYLES[k])
    _shade_saturation(rotors, flight.t, flight.column("saturated"))
    rotors.set_ylabel("rotor speed [rad/s]")
    legends.append(rotors.legend(loc="best", fontsize="small", ncol=5))
    if wind is not None:
        air = panels[3]
        air.plot(flight.t, np.linalg.norm(wind, axis=1), "k", lw=1.3, label="speed")
        for column, (name, colour) in enumerate((("north", "tab:blue"), ("east", "tab:orange"),
                                                 ("down", "tab:green"))):
            air.plot(flight.t, wind[:, column], colour, lw=0.9, label=name)
        air.set_ylabel("wind met [m/s]")
        legends.append(air.legend(loc="best", fontsize="small", ncol=4))
    panels[-1].set_xlabel("time [s]")
    for axes in panels:
        axes.grid(alpha=0.3)
    _tight_layout(figure, legends)
    return save_figure(figure, path)


# how far above the highest point flown, planned or of a hurdle a sky-tall hurdle (height None)
# is drawn, m
SKY_TALL_MARGIN_M = 2.0
HURDLE_FACE = (0.55, 0.55, 0.55, 0.25)  # RGBA: see-through
HURDLE_EDGE = "0.35"


def _equal_scale_limits(points: np.ndarray) -> list[tuple[float, float]]:
    """Limits for each column of ``points`` (n, 3) that hold them with a small margin, each at
    least a fifth as wide as the widest (and 1 m), widened about its middle: drawn in a box of
    these spans, a metre is as long on every axis."""
    low, high = np.min(points, axis=0), np.max(points, axis=0)
    widest = float(np.max(high - low))
    spans = np.maximum(high - low, max(1.0, 0.2 * widest))
    middles = 0.5 * (low + high)
    pad = 0.03 * float(np.max(spans))
    return [(float(m - 0.5 * w - pad), float(m + 0.5 * w + pad))
            for m, w in zip(middles, spans, strict=True)]


def plot_3d(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """A 3-D view of the flown track, the planned route and the hurdles (as prisms, a sky-tall
    one cut ``SKY_TALL_MARGIN_M`` above the highest point flown, planned or of another hurdle,
    its cut edge dashed), drawn to scale: a metre is as long on every axis."""
    plt = _pyplot()
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    flight = mission.flight
    scenario = mission.scenario
    route = _planned_route(mission)
    trajectories = _trajectory_points(mission)
    # drawn like the tracks: y (east) across, x (north) up the page, altitude up
    flown = np.column_stack([flight.states[:, 1], flight.states[:, 0], flight.altitude])
    flown = flown[np.all(np.isfinite(flown), axis=1)]
    drawn = [flown, route[:, [1, 0, 2]], *(points[:, [1, 0, 2]] for points in trajectories)]
    # a sky-tall hurdle reaches above everything else drawn, the hurdles of a height too
    highest = max([float(np.max(points[:, 2])) for points in drawn if len(points)]
                  + [float(hurdle.height) for hurdle in scenario.hurdles
                     if hurdle.height is not None])
    sky = highest + SKY_TALL_MARGIN_M
    figure = plt.figure(figsize=(8, 7))
    axes = figure.add_subplot(projection="3d")
    handles = []
    for sky_tall in (True, False):
        hurdles = [hurdle for hurdle in scenario.hurdles if (hurdle.height is None) == sky_tall]
        for hurdle in hurdles:
            corners = np.array([(east, north) for north, east in hurdle.vertices])
            ceiling = sky if hurdle.height is None else float(hurdle.height)
            ring = np.vstack([corners, corners[:1]])
            sides = [[(*a, 0.0), (*b, 0.0), (*b, ceiling), (*a, ceiling)]
                     for a, b in itertools.pairwise(ring)]
            faces = sides + ([] if sky_tall else [[(*c, ceiling) for c in corners]])
            axes.add_collection3d(Poly3DCollection(faces, facecolor=HURDLE_FACE, linewidths=0))
            axes.plot(ring[:, 0], ring[:, 1], 0.0, color=HURDLE_EDGE, lw=1.0)
            axes.plot(ring[:, 0], ring[:, 1], ceiling, color=HURDLE_EDGE, lw=1.0,
                      ls="--" if sky_tall else "-")
            for corner in corners:
                axes.plot([corner[0]] * 2, [corner[1]] * 2, [0.0, ceiling], color=HURDLE_EDGE,
                          lw=1.0)
            drawn.append(np.column_stack([corners, np.full(len(corners), ceiling)]))
        if hurdles:
            label = (f"sky-tall {'hurdle' if len(hurdles) == 1 else 'hurdles'}, cut at "
                     f"{sky:.3g} m" if sky_tall
                     else "hurdle" if len(hurdles) == 1 else "hurdles")
            handles.append(Patch(facecolor=HURDLE_FACE, edgecolor=HURDLE_EDGE,
                                 ls="--" if sky_tall else "-", label=label))
    axes.plot(route[:, 1], route[:, 0], route[:, 2], "k--", lw=1, marker="o", ms=4,
              label="planned route")
    for index, points in enumerate(trajectories):
        axes.plot(points[:, 1], points[:, 0], points[:, 2], color="tab:purple", lw=1,
                  label="planned trajectory" if index == 0 else None)
    axes.plot(flight.states[:, 1], flight.states[:, 0], flight.altitude, "tab:blue", lw=1.6,
              label="flown")
    points = np.vstack(drawn)
    ground = points[:1].copy()
    ground[:, 2] = 0.0  # the box stands on the ground
    limits = _equal_scale_limits(np.vstack([points, ground]))
    axes.set_xlim(*limits[0])
    axes.set_ylim(*limits[1])
    axes.set_zlim(*limits[2])
    axes.set_box_aspect([high - low for low, high in limits], zoom=0.95)
    axes.set_xlabel("y (east) [m]")
    axes.set_ylabel("x (north) [m]")
    axes.set_zlabel("altitude [m]")
    lines, labels = axes.get_legend_handles_labels()
    axes.legend([*handles, *lines], [h.get_label() for h in handles] + labels, loc="upper left",
                fontsize="small")
    axes.set_title(f"{scenario.name}: the flight in 3-D, to scale ({mission.status})")
    figure.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.95)
    return save_figure(figure, path)


# the numbers of the inserted waypoints on Fig. 10: how far from their waypoints they are
# written, outward from the nearest hurdle, how far apart along a row of them, and how close
# two waypoints are (all in points, 1/72 in) before their numbers share a row
LABEL_DISTANCE_PT = 20.0
LABEL_SPACING_PT = 11.0
LABEL_CLUSTER_PT = 14.0


def _clusters(points: np.ndarray, reach: float) -> list[list[int]]:
    """The indices of ``points`` (n, 2) in groups, two points in the same group when a chain of
    points each within ``reach`` of the next joins them; each group and the groups in order."""
    groups: list[list[int]] = []
    for index, point in enumerate(points):
        near = [group for group in groups
                if np.min(np.hypot(*(points[group] - point).T)) <= reach]
        merged = sorted({member for group in near for member in group} | {index})
        groups = [group for group in groups if group not in near] + [merged]
    return sorted(groups)


def _label_inserted(axes: Any, mission: Mission, inserted: np.ndarray,
                    metres_per_point: float) -> None:
    """Number the inserted waypoints (``inserted``: (n, 2) east, north) 1, 2, ... in the order
    inserted, each number joined to its waypoint by a thin leader line: waypoints closer than
    ``LABEL_CLUSTER_PT`` share a row of numbers, across the way outward from the nearest hurdle,
    ``LABEL_DISTANCE_PT`` out, in the order they lie along it (the leaders do not cross)."""
    import shapely
    from shapely.ops import nearest_points

    footprints = [shapely.Polygon([(east, north) for north, east in hurdle.vertices])
                  for hurdle in mission.scenario.hurdles]
    route = _planned_route(mission)[:, [1, 0]]
    anchors = []
    for group in _clusters(inserted, LABEL_CLUSTER_PT * metres_per_point):
        centre = inserted[group].mean(axis=0)
        if footprints:
            spot = shapely.Point(centre)
            nearest = min(footprints, key=lambda footprint: footprint.distance(spot))
            away = centre - np.array(nearest_points(nearest, spot)[0].coords[0])
        else:
            away = centre - route.mean(axis=0)
        length = float(np.hypot(*away))
        outward = away / length if length > 0.0 else np.array([-1.0, 0.0])
        across = np.array([-outward[1], outward[0]])
        order = sorted(group, key=lambda k: float((inserted[k] - centre) @ across))
        for place, k in enumerate(order):
            spread = (place - 0.5 * (len(order) - 1)) * LABEL_SPACING_PT
            # in points from the waypoint: to the group's centre, then out and along the row
            offset = ((centre - inserted[k]) / metres_per_point + outward * LABEL_DISTANCE_PT
                      + across * spread)
            axes.annotate(str(k + 1), inserted[k], xytext=tuple(offset),
                          textcoords="offset points", ha="center", va="center",
                          fontsize="small", color="darkgreen",
                          # from near the number (not clipped to its box: that is slow)
                          arrowprops={"arrowstyle": "-", "color": "tab:green", "lw": 0.7,
                                      "patchA": None, "shrinkA": 5.0, "shrinkB": 2.0})
            anchors.append(inserted[k] + offset * metres_per_point)
    # the numbers inside the axes, with room for a number around each
    room = 0.7 * LABEL_SPACING_PT * metres_per_point
    anchors_array = np.array(anchors)
    axes.update_datalim(np.vstack([anchors_array - room, anchors_array + room]))
    axes.autoscale_view()


def _metres_per_point(axes: Any, extent: np.ndarray) -> float:
    """About how many metres a point (1/72 in) is on ``axes`` drawn to an equal aspect, for
    data spanning ``extent`` (east, north; m) with the default margins."""
    width, height = axes.get_figure().get_size_inches() * axes.get_position().size * 72.0
    margin = 1.0 + 2.0 * 0.05
    return float(max(extent[0] * margin / width, extent[1] * margin / height, 1e-9))


def plot_avoidance(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """The paper's Fig. 10: the x-y track, the hurdles and their outlines grown by the clearance,
    the planned route, where hurdles were detected and what the vehicle looked at then (the
    paper's method's look-ahead), and the waypoints the avoider inserted, numbered in the order
    inserted."""
    plt = _pyplot()
    flight = mission.flight
    scenario = mission.scenario
    route = _planned_route(mission)
    figure, axes = plt.subplots(figsize=(8, 8))
    _draw_hurdles(axes, mission)
    for index, grown in enumerate(HurdleMap(scenario).grown):
        x, y = grown.exterior.xy
        axes.plot(y, x, color="tab:red", lw=0.9, ls=":",
                  label=f"grown by {scenario.avoidance.clearance:g} m" if index == 0 else None)
    axes.plot(route[:, 1], route[:, 0], "k--", lw=1, marker="o", ms=5, label="planned route")
    _draw_trajectories(axes, mission)
    axes.plot(flight.states[:, 1], flight.states[:, 0], "tab:blue", lw=1.8, label="flown")
    if mission.detections:
        seen = np.array([d.position[:2] for d in mission.detections])
        axes.plot(seen[:, 1], seen[:, 0], "*", color="tab:orange", ms=13, label="detection")
        looked = [(d.position, d.lookahead) for d in mission.detections
                  if d.lookahead is not None]
        for index, (position, lookahead) in enumerate(looked):
            axes.plot([position[1], lookahead[1]], [position[0], lookahead[0]], color="tab:orange",
                      lw=2.2, alpha=0.8, marker="o", ms=3.5, markevery=[1],
                      label="look-ahead at a detection" if index == 0 else None)
    if mission.inserted:
        inserted = np.array(mission.inserted)[:, [1, 0]]
        # small, edged in white, so that waypoints a few centimetres apart stay apart
        axes.plot(inserted[:, 0], inserted[:, 1], "D", color="tab:green", ms=3.5, mec="white",
                  mew=0.6, zorder=4)
        axes.plot([], [], "D", color="tab:green", ms=6,  # in the legend, as large as the rest
                  label=f"inserted waypoints 1–{len(inserted)}" if len(inserted) > 1
                  else "inserted waypoint")
        extent = np.ptp(np.vstack([axes.dataLim.get_points(), inserted]), axis=0)
        _label_inserted(axes, mission, inserted, _metres_per_point(axes, extent))
    contact = mission.contact
    if contact is not None and contact.hurdle:
        axes.plot(contact.position[1], contact.position[0], "X", color="tab:red", ms=11,
                  label="contact")
    axes.set_xlabel("y (east) [m]")
    axes.set_ylabel("x (north) [m]")
    axes.set_aspect("equal", adjustable="datalim")
    axes.grid(alpha=0.3)
    legend = axes.legend(loc="best", fontsize="small", ncol=2)
    clearance = mission.min_clearance_m
    shown = "n/a" if clearance is None else f"{clearance:.2f} m"
    hit = (f", CRASHED into {contact.hurdle!r}" if contact is not None and contact.hurdle
           else "")
    axes.set_title(f"{scenario.name}: hurdle avoidance ({scenario.avoidance.method}), "
                   f"min clearance {shown}{hit}")
    _tight_layout(figure, [legend])
    return save_figure(figure, path)


# the channels a flight flown with an estimator carries (see plot_estimation)
ESTIMATE_CHANNEL = "x_est"
GPS_CHANNELS = ("gps_x", "gps_y", "gps_altitude")
ESTIMATOR_NAMES = {"ekf": "EKF", "complementary": "complementary filter"}


def _estimate_label(mission: Mission) -> str:
    """What the estimate is called on a figure: ``"EKF estimate"`` or ``"complementary filter
    estimate"``."""
    kind = mission.scenario.estimator.type
    return f"{ESTIMATOR_NAMES.get(kind, kind)} estimate"


def _channel_or_nan(flight: Any, name: str) -> np.ndarray:
    """A channel of ``flight``, or NaN throughout when it was not logged."""
    values = flight.channels.get(name)
    return np.full(len(flight), np.nan) if values is None else np.asarray(values, dtype=float)


def _gps_fixes(flight: Any) -> np.ndarray | None:
    """The rows of the log at which a new GPS fix arrived, as an index array: the GPS columns
    hold the latest fix between fixes and are NaN before the first one, so a fix is a row with
    finite GPS values different from the row before.  None when no GPS was logged."""
    if not all(name in flight.channels for name in GPS_CHANNELS):
        return None
    gps = np.column_stack([flight.channels[name] for name in GPS_CHANNELS])
    finite = np.all(np.isfinite(gps), axis=1)
    new = np.ones(len(flight), dtype=bool)
    new[1:] = np.any(gps[1:] != gps[:-1], axis=1)  # NaN before: a change
    return np.flatnonzero(finite & new)


def _gps_delay(mission: Mission) -> float:
    """The GPS's delay, s: a fix logged at t was taken at t − delay."""
    return mission.scenario.sensors.gps.delay


def _unwrapped(angle: np.ndarray) -> np.ndarray:
    """``angle`` (rad) without its jumps of 2π, NaN kept where it is NaN (and not carried on)."""
    out = np.full(angle.shape, np.nan)
    finite = np.isfinite(angle)
    out[finite] = np.unwrap(angle[finite])
    return out


def _near(angle: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``angle`` (rad) moved by whole turns to within ±π of ``reference``."""
    return np.asarray(reference + (angle - reference + math.pi) % (2.0 * math.pi) - math.pi)


def _rms(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan


def plot_estimation(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """The estimate against the truth over time: x, y and altitude (m) on the left with the GPS
    fixes as dots, roll, pitch and yaw (deg) on the right; the truth solid, the estimate dashed.
    The yaw is unwrapped, and its estimate drawn on the turn nearest the truth, so that neither
    jumps at ±180°."""
    plt = _pyplot()
    flight = mission.flight
    t = flight.t
    label = _estimate_label(mission)
    figure, panels = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True, layout="constrained")
    fixes = _gps_fixes(flight)
    positions = (("x", "x (north) [m]", "gps_x"), ("y", "y (east) [m]", "gps_y"),
                 ("altitude", "altitude [m]", "gps_altitude"))
    for axes, (name, ylabel, gps) in zip(panels[:, 0], positions, strict=True):
        axes.plot(t, flight.column(name), "tab:blue", lw=1.4, label="truth")
        axes.plot(t, flight.column(f"{name}_est"), "tab:orange", lw=1.2, ls="--", label=label)
        if fixes is not None and fixes.size:  # drawn when taken, not when they arrived
            axes.plot(t[fixes] - _gps_delay(mission), flight.channels[gps][fixes], ".",
                      color="0.35", ms=2.5, label="GPS fixes")
        axes.set_ylabel(ylabel)
    yaw = _unwrapped(flight.column("yaw"))
    angles = ((flight.column("roll"), flight.column("roll_est"), "roll [deg]"),
              (flight.column("pitch"), flight.column("pitch_est"), "pitch [deg]"),
              (yaw, _near(flight.column("yaw_est"), yaw), "yaw [deg]"))
    for axes, (truth, estimate, ylabel) in zip(panels[:, 1], angles, strict=True):
        axes.plot(t, np.degrees(truth), "tab:blue", lw=1.4, label="truth")
        axes.plot(t, np.degrees(estimate), "tab:orange", lw=1.2, ls="--", label=label)
        axes.set_ylabel(ylabel)
    for axes in panels.flat:
        axes.grid(alpha=0.3)
    for axes in panels[-1]:
        axes.set_xlabel("time [s]")
    # one legend for all six panels, below them: it covers no data
    handles, labels = panels[0, 0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=len(handles),
                  fontsize="small", markerscale=3)
    figure.suptitle(f"{mission.scenario.name}: {label} against truth")
    return save_figure(figure, path)


def plot_estimation_error(mission: Mission, path: str | os.PathLike[str]) -> Path:
    """The horizontal error of the estimate: x_est − x and y_est − y with the filter's own ±3σ
    shaded (none when it reports no covariance, said in the title), and the horizontal error
    √(ex² + ey²) against that of the GPS fixes themselves, √((gps_x − x)² + (gps_y − y)²) at
    the time each fix was taken (its delay before it is logged taken off), with the RMS of
    both."""
    plt = _pyplot()
    flight = mission.flight
    t = flight.t
    label = _estimate_label(mission)
    figure, panels = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True, layout="constrained")
    errors: dict[str, np.ndarray] = {}
    no_band: list[str] = []
    for axes, name, across in zip(panels[:2], ("x", "y"), ("north", "east"), strict=True):
        error = flight.column(f"{name}_est") - flight.column(name)
        errors[name] = error
        axes.plot(t, error, "tab:blue", lw=1.0, label=f"{name}_est − {name}")
        sigma = _channel_or_nan(flight, f"{name}_std")
        if np.any(np.isfinite(sigma)):
            bound = 3.0 * sigma
            shown = np.isfinite(bound) & np.isfinite(error)
            inside = (f" ({100.0 * np.mean(np.abs(error[shown]) <= bound[shown]):.1f} % inside)"
                      if shown.any() else "")
            axes.fill_between(t, -bound, bound, where=np.isfinite(bound), color="tab:orange",
                              alpha=0.2, lw=0, label=f"±3σ{inside}")
            # a filter that starts unsure has a wide band at first: the scale follows the error
            # and most of the band, not its first seconds
            finite_error = np.abs(error[np.isfinite(error)])
            reach = max(float(finite_error.max()) if finite_error.size else 0.0,
                        float(np.nanpercentile(bound, 90)))
            if reach > 0.0:
                axes.set_ylim(-1.1 * reach, 1.1 * reach)
        else:
            no_band.append(f"{name}_std")
        axes.axhline(0.0, color="0.4", lw=0.7)
        axes.set_ylabel(f"{name} ({across}) error [m]")
    horizontal = np.hypot(errors["x"], errors["y"])
    bottom = panels[2]
    # the RMS over every step flown when the flight counted it (the figure may be thinned)
    figures = flight.aggregates
    estimate_rms = figures.get("estimation_rms_horizontal_m", math.nan)
    bottom.plot(t, horizontal, "tab:blue", lw=1.0, label=f"{label}, RMS "
                f"{(estimate_rms if math.isfinite(estimate_rms) else _rms(horizontal)):.3g} m")
    fixes = _gps_fixes(flight)
    if fixes is not None and fixes.size:  # each fix against the truth when it was taken
        taken = t[fixes] - _gps_delay(mission)
        gps = np.hypot(flight.channels["gps_x"][fixes] - np.interp(taken, t, flight.column("x")),
                       flight.channels["gps_y"][fixes] - np.interp(taken, t, flight.column("y")))
        gps_rms = figures.get("gps_rms_horizontal_m", math.nan)
        bottom.plot(taken, gps, ".", color="0.35", ms=3, label="GPS fixes, RMS "
                    f"{(gps_rms if math.isfinite(gps_rms) else _rms(gps)):.3g} m")
    bottom.set_ylabel("horizontal error [m]")
    bottom.set_ylim(bottom=0.0)
    bottom.set_xlabel("time [s]")
    for axes in panels:
        axes.grid(alpha=0.3)
        # beside the panel, not over the data
        axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small",
                    markerscale=2)
    title = f"{mission.scenario.name}: horizontal error of the {label}"
    if no_band:
        title += (f"\nno 3σ band: {' and '.join(no_band)} NaN throughout "
                  "(the filter reports no covariance)")
    figure.suptitle(title)
    return save_figure(figure, path)


MISSION_FIGURES = {"track.png": plot_track, "time.png": plot_time_history, "track3d.png": plot_3d}


def mission_figure_names(mission: Mission) -> list[str]:
    """The figures :func:`mission_figures` draws of ``mission``, in the order it draws them:
    track.png, time.png, track3d.png, avoidance.png (Fig. 10) when the scenario has hurdles, and
    estimation.png and estimation_error.png when the flight was flown on an estimator other than
    the ideal one (it has ``x_est``)."""
    names = list(MISSION_FIGURES)
    if mission.scenario.hurdles:  # the detections and insertions are the mission's, not the log's
        names.append("avoidance.png")
    flown_on_estimate = mission.scenario.estimator.type != "ideal"  # (else it is the truth)
    if flown_on_estimate and ESTIMATE_CHANNEL in mission.flight.channels:
        names += ["estimation.png", "estimation_error.png"]
    return names


def mission_figures(mission: Mission, folder: str | os.PathLike[str],
                    failures: list[str] | None = None,
                    names: Sequence[str] | None = None) -> list[Path]:
    """Every mission figure (see :func:`mission_figure_names`), or those of ``names``, written
    into ``folder``.

    With ``failures``, a figure that cannot be drawn is told there (``"time.png not drawn:
    RuntimeError: ..."``) and the others are still drawn; without it the error goes up."""
    folder = Path(folder)
    thin = thinned_mission(mission)  # once, for every figure
    draws = {**MISSION_FIGURES, "avoidance.png": plot_avoidance, "estimation.png": plot_estimation,
             "estimation_error.png": plot_estimation_error}
    paths = []
    for name in mission_figure_names(mission) if names is None else names:
        try:
            paths.append(draws[name](thin, folder / name))
        except Exception as error:  # told, and the other figures are still drawn
            if failures is None:
                raise
            failures.append(f"{name} not drawn: {type(error).__name__}: {error}")
    return paths


def warm_up() -> None:
    """Load what a first figure loads (pyplot, the 3-D axes, the fonts of its text, the PNG
    writer) by drawing two small figures into memory, so that the figures drawn next pay only
    for themselves."""
    import io

    plt = _pyplot()
    figure = plt.figure(figsize=(2, 1))
    flat = figure.add_subplot(1, 2, 1)
    flat.plot([0.0, 1.0], label="warm-up")
    flat.set_title("warm-up")
    flat.legend()
    figure.add_subplot(1, 2, 2, projection="3d").plot([0.0, 1.0], [0.0, 1.0], [0.0, 1.0])
    figure.savefig(io.BytesIO(), format="png", dpi=40)
    plt.close(figure)


# the sweep's histograms: each column and what it is (its values in m)
HISTOGRAM_COLUMNS = (("min_clearance_m", "minimum clearance to a hurdle"),
                     ("rms_cross_track_m", "RMS cross-track error"))
CELLS_FIGURE = "cells.png"
# every figure a sweep report may link (its folder is cleared of them by --force)
SWEEP_FIGURES = (*(f"{column}.png" for column, _ in HISTOGRAM_COLUMNS), CELLS_FIGURE)
# the grid-cell figure: inches of width per cell, and the widest it is drawn (beyond that the
# cells share the width); a value longer than this many characters is cut short in a label
CELL_WIDTH_IN = 0.55
CELLS_FIGURE_MAX_WIDTH_IN = 20.0
CELL_VALUE_CHARS = 14


def histogram_bins(count: int) -> int:
    """The bins of a sweep's histogram of ``count`` values: one for about five runs, 5 to 30."""
    return min(30, max(5, count // 5))


def _column_values(rows: Sequence[Mapping[str, str]], column: str) -> list[float]:
    return [float(row[column]) for row in rows if row.get(column) not in (None, "")]


def length_unit(values: Sequence[float]) -> tuple[str, float]:
    """The unit to show lengths ``values`` (m) in, and how many of it a metre is: m when the
    largest is at least 0.1 m, mm down to 0.1 mm, µm below that."""
    largest = max((abs(value) for value in values if math.isfinite(value)), default=0.0)
    if largest >= 0.1 or largest == 0.0:
        return "m", 1.0
    return ("mm", 1e3) if largest >= 1e-4 else ("µm", 1e6)


def sweep_figures(rows: list[dict[str, str]], folder: Path,
                  cells: Sequence[tuple[Sequence[str], Sequence[Mapping[str, str]]]] | None = None,
                  cell_paths: Sequence[str] = ()) -> list[str]:
    """A sweep's figures, written into ``folder``; their file names.

    Histograms of the clearance and the tracking error over every run, each in the unit that
    suits its values (m, mm or µm, see :func:`length_unit`), titled with the number of runs and
    their median; with ``cells`` (a grid sweep's cells, each its values as text, one per path of
    ``cell_paths``, and its rows) also ``cells.png``, box plots comparing the cells (see
    :func:`plot_sweep_cells`)."""
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator

    written = []
    if cells is not None and plot_sweep_cells(cells, cell_paths, folder / CELLS_FIGURE):
        written.append(CELLS_FIGURE)
    for column, label in HISTOGRAM_COLUMNS:
        values = _column_values(rows, column)
        if not values:
            continue
        unit, per_metre = length_unit(values)
        shown = np.asarray(values) * per_metre
        figure, axes = plt.subplots(figsize=(6, 4))
        axes.hist(shown, bins=histogram_bins(len(values)), color="tab:blue",
                  edgecolor="white", linewidth=0.6)
        axes.set_xlabel(f"{label} [{unit}]")
        axes.set_ylabel("runs")
        axes.yaxis.set_major_locator(MaxNLocator(integer=True))
        axes.grid(alpha=0.3)
        axes.set_axisbelow(True)
        runs = f"{len(values)} run{'s' if len(values) != 1 else ''}"
        axes.set_title(f"{label[0].upper()}{label[1:]}: {runs}, median "
                       f"{float(np.median(shown)):.3g} {unit}", fontsize="medium")
        figure.tight_layout()
        name = f"{column}.png"
        save_figure(figure, folder / name)
        written.append(name)
    return written


def _cell_label(values: Sequence[str]) -> str:
    """A cell's values, each cut to ``CELL_VALUE_CHARS`` characters, joined by commas."""
    return ", ".join(value if len(value) <= CELL_VALUE_CHARS
                     else value[:CELL_VALUE_CHARS - 1] + "…" for value in values)


def cells_figure_width(count: int) -> float:
    """The width of the grid-cell figure in inches: growing with the number of cells, from 6 to
    ``CELLS_FIGURE_MAX_WIDTH_IN``."""
    return min(CELLS_FIGURE_MAX_WIDTH_IN, max(6.0, 1.5 + CELL_WIDTH_IN * count))


def plot_sweep_cells(cells: Sequence[tuple[Sequence[str], Sequence[Mapping[str, str]]]],
                     cell_paths: Sequence[str], path: str | os.PathLike[str]) -> Path | None:
    """Box plots of ``rms_cross_track_m`` and (when some run has one) ``min_clearance_m``, one
    box per grid cell in the order given, each run's value drawn over its box as a dot, the cells
    labelled by their values; None (nothing written) when no run has either value.  A cell
    without values keeps its place, marked "no values".  The figure widens with the number of
    cells up to ``CELLS_FIGURE_MAX_WIDTH_IN``; the labels are turned when they would not fit."""
    panels = []
    for column, label in (("rms_cross_track_m", "RMS cross-track error [m]"),
                          ("min_clearance_m", "minimum clearance [m]")):
        values = [_column_values(cell_rows, column) for _, cell_rows in cells]
        if any(values):
            panels.append((label, values))
    if not panels:
        return None
    plt = _pyplot()
    count = len(cells)
    labels = [_cell_label(values) for values, _ in cells]
    width = cells_figure_width(count)
    # about 0.075 in a character at the small font: turn the labels when they would overlap
    turned = max(len(label) for label in labels) * 0.075 > 0.9 * (width - 1.5) / count
    font = "small" if count <= 40 else "x-small"
    label_room = 0.06 * max(len(label) for label in labels) if turned else 0.3
    figure, axes_list = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                                     figsize=(width, 3.0 * len(panels) + 0.8 + label_room))
    positions = np.arange(1, count + 1)
    for axes, (label, values) in zip(axes_list[:, 0], panels, strict=True):
        filled = [k for k, cell_values in enumerate(values) if cell_values]
        axes.boxplot([values[k] for k in filled], positions=positions[filled], widths=0.6,
                     showfliers=False, medianprops={"color": "tab:orange"})
        for k in filled:
            axes.plot(np.full(len(values[k]), positions[k]), values[k], ".", color="tab:blue",
                      alpha=0.6, ms=5, zorder=3)
        for k, cell_values in enumerate(values):
            if not cell_values:
                axes.text(positions[k], 0.5, "no values", transform=axes.get_xaxis_transform(),
                          rotation=90, ha="center", va="center", color="0.5", fontsize=font)
        axes.set_ylabel(label)
        axes.grid(alpha=0.3, axis="y")
    bottom = axes_list[-1, 0]
    bottom.set_xlim(0.4, count + 0.6)
    bottom.set_xticks(positions, labels, fontsize=font, rotation=45 if turned else 0,
                      ha="right" if turned else "center", rotation_mode="anchor")
    bottom.set_xlabel(f"grid cell ({', '.join(cell_paths)})" if cell_paths else "grid cell")
    axes_list[0, 0].set_title("By grid cell: a box per cell (quartiles, whiskers to 1.5 IQR), "
                              "a dot per run", fontsize="medium")
    figure.tight_layout()
    return save_figure(figure, path)
