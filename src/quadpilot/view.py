"""An interactive 3-D replay of a flight in one self-contained HTML file (extra
``quadpilot[view]``: plotly, whose script is embedded in the page, so that it works offline).

``quadpilot fly`` writes ``scene.json`` beside the log (:func:`scene_of`: the hurdles, their
grown outlines, the planned route, the inserted waypoints, the mean wind and the vehicle's
size; no plotly needed).  :func:`write_view` turns a scene and the log's columns into
``view.html``: the track coloured by speed, the hurdles extruded to their heights (a sky-tall
one drawn a little above the flight), their grown outlines on the ground, the planned route and
the inserted waypoints, the ground, the mean wind's arrow, and a play button and a time slider
that move a drawn vehicle (its four arms at its attitude, its nose marked, enlarged so that it
can be seen) along the track, with the time plots (altitude, attitude, rotor speeds, wind)
marking the same time.  :func:`view_folder` does it for a ``fly`` output folder.

Plot axes: east across, north up the page, altitude up, as in the other figures.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadpilot.errors import InputError
from quadpilot.flight import thinned_rows
from quadpilot.io import atomic_write, write_json

if TYPE_CHECKING:
    from quadpilot.mission import Mission
    from quadpilot.scenario import Scenario

SCENE_FILE = "scene.json"
VIEW_FILE = "view.html"
LOG_FILE = "flight.csv"
SUMMARY_FILE = "summary.json"
SCENE_VERSION = 1
TRACK_POINTS = 4000  # the 3-D track and the time plots are drawn through at most this many
FRAME_PERIOD = 0.25  # s of flight between two frames of the replay
FRAME_DURATION_MS = 50  # ms a frame is shown while playing: 5× real time
SKY_MARGIN = 2.0  # m above the highest point drawn, for a sky-tall hurdle's top
VEHICLE_SHARE = 0.05  # the drawn arm at least this share of the scene's size
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")  # a time plot's lines, in order
DASHES = ("solid", "dash", "dot", "dashdot")
# the log's columns the replay reads (those it lacks are left out of the time plots)
LOG_COLUMNS = ("t", "x", "y", "altitude", "u", "v", "w", "roll", "pitch", "yaw", "qw", "qx",
               "qy", "qz", "altitude_ref", "omega1", "omega2", "omega3", "omega4", "wind_north",
               "wind_east", "wind_down")


def scenario_scene(scenario: Scenario) -> dict[str, Any]:
    """The scene of ``scenario`` before it is flown (see :func:`scene_of`), with no status,
    inserted waypoints, planned trajectory or contact: what a sweep's replay draws of its base
    scenario."""
    from quadpilot.guidance.avoidance import HurdleMap

    hurdles = [{"name": scenario.hurdle_name(index), "vertices": [list(v) for v in h.vertices],
                "height": h.height} for index, h in enumerate(scenario.hurdles)]
    grown = ([[list(point) for point in outline.exterior.coords]
              for outline in HurdleMap(scenario).grown] if scenario.hurdles else [])
    route = [list(scenario.start), *[list(point) for point in scenario.positions]]
    mean: dict[str, float] | None = None
    wind = scenario.environment.wind
    if wind is not None:
        altitude = max(point[2] for point in route)
        north, east, down = (float(value) for value in np.asarray(wind.mean_at(altitude)))
        mean = {"north": north, "east": east, "down": down, "altitude": float(altitude)}
    return {"version": SCENE_VERSION, "name": scenario.name, "status": None,
            "hurdles": hurdles, "grown": grown, "clearance": scenario.avoidance.clearance,
            "route": route, "inserted": [], "trajectory": [], "mean_wind": mean,
            "arm_length": scenario.build_vehicle().arm_length, "contact": None}


def scene_of(mission: Mission) -> dict[str, Any]:
    """What the replay draws besides the log, as plain JSON-ready data (lengths m): the hurdles
    (corners [x north, y east], height or None for sky-tall, name), their outlines grown by the
    clearance, the planned route (start and waypoints [x, y, altitude]), the waypoints the
    avoider inserted, the sampled planned trajectory, the mean wind at the route's highest
    point (m/s, NED), the contact of a crash and the vehicle's arm length."""
    trajectory: list[list[float]] = []
    for planned in mission.trajectories:
        times = np.arange(0.0, planned.duration + 0.05, 0.05)
        trajectory += planned.evaluate(np.minimum(times, planned.duration))[:, :3].tolist()
    return {**scenario_scene(mission.scenario), "status": mission.status,
            "inserted": [list(point) for point in mission.inserted], "trajectory": trajectory,
            "contact": None if mission.contact is None else list(mission.contact.position)}


def write_scene(mission: Mission, folder: str | os.PathLike[str]) -> Path:
    """``scene.json`` of ``mission`` in ``folder`` (written whole or not at all)."""
    return write_json(Path(folder) / SCENE_FILE, scene_of(mission))


def sky_top(scene: Mapping[str, Any], highest: float) -> float:
    """Where a sky-tall hurdle is drawn to: :data:`SKY_MARGIN` above the highest point flown or
    planned (``highest``) and above every hurdle that has a height."""
    tops = [float(h["height"]) for h in scene.get("hurdles", []) if h.get("height") is not None]
    return max([highest, 0.0, *tops]) + SKY_MARGIN


def scene_route(scene: Mapping[str, Any]) -> np.ndarray:
    """The scene's planned route, (n, 3) [x north, y east, altitude] m."""
    return np.asarray(scene.get("route") or np.zeros((0, 3)), dtype=np.float64).reshape(-1, 3)


def scene_points(scene: Mapping[str, Any], track: np.ndarray) -> np.ndarray:
    """Every point drawn ([x north, y east, altitude] m): the ``track``'s, the route's and the
    hurdles' corners on the ground, for the drawing's bounds."""
    corners = [np.column_stack([np.asarray(h["vertices"], dtype=np.float64),
                                np.zeros(len(h["vertices"]))]) for h in scene.get("hurdles", [])]
    return np.vstack([track, scene_route(scene), *corners])


def _plotly() -> Any:
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise InputError("the 3-D replay needs plotly, which is not installed: "
                         "pip install 'quadpilot[view]'") from None
    return go


def require_plotly() -> None:
    """Check, before any work, that the replay can be written (plotly is installed)."""
    _plotly()


def rotations(table: Mapping[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
    """The body → NED rotation at ``rows`` of the log (n, 3, 3): from the quaternion columns
    when the log has them, else from roll, pitch and yaw (Z-Y-X)."""
    if all(name in table for name in ("qw", "qx", "qy", "qz")):
        w, x, y, z = (np.asarray(table[name], dtype=np.float64)[rows]
                      for name in ("qw", "qx", "qy", "qz"))
        norm = np.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        rows_of = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                   [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                   [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    else:
        roll, pitch, yaw = (np.asarray(table[name], dtype=np.float64)[rows]
                            for name in ("roll", "pitch", "yaw"))
        cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
        cy, sy = np.cos(yaw), np.sin(yaw)
        rows_of = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                   [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                   [-sp, cp * sr, cp * cr]]
    return np.stack([np.stack(row, axis=-1) for row in rows_of], axis=-2)


def vehicle_lines(position: Sequence[float], rotation: np.ndarray, arm: float
                  ) -> tuple[list[float | None], list[float | None], list[float | None]]:
    """The drawn vehicle at ``position`` ([x north, y east, altitude] m) with attitude
    ``rotation`` (body → NED): its four arms, rotor 1 front, 2 right, 3 back, 4 left, each
    ``arm`` long from the centre, as plot lines [east], [north], [up] broken by None."""
    east: list[float | None] = []
    north: list[float | None] = []
    up: list[float | None] = []
    x, y, altitude = (float(value) for value in position)
    for body in ((arm, 0.0, 0.0), (0.0, arm, 0.0), (-arm, 0.0, 0.0), (0.0, -arm, 0.0)):
        ned = rotation @ np.asarray(body)
        east += [y, y + float(ned[1]), None]
        north += [x, x + float(ned[0]), None]
        up += [altitude, altitude - float(ned[2]), None]
    return east, north, up


def _footprint_triangles(vertices: Sequence[Sequence[float]]) -> list[tuple[int, int, int]]:
    """The footprint cut into triangles of its corners (concave ones too), as corner indices."""
    import shapely

    polygon = shapely.Polygon(vertices)
    index = {(float(x), float(y)): k for k, (x, y) in enumerate(vertices)}
    triangles = []
    for triangle in shapely.constrained_delaunay_triangles(polygon).geoms:
        corners = [index.get((float(x), float(y))) for x, y in triangle.exterior.coords[:3]]
        if None not in corners:
            a, b, c = (int(k) for k in corners if k is not None)
            triangles.append((a, b, c))
    return triangles


def _hurdle_mesh(go: Any, hurdle: Mapping[str, Any], sky: float) -> Any:
    """A hurdle as a closed prism from the ground to its height (``sky`` when sky-tall)."""
    vertices = [tuple(float(v) for v in vertex) for vertex in hurdle["vertices"]]
    count = len(vertices)
    top = sky if hurdle["height"] is None else float(hurdle["height"])
    east = [v[1] for v in vertices] * 2
    north = [v[0] for v in vertices] * 2
    up = [0.0] * count + [top] * count
    i: list[int] = []
    j: list[int] = []
    k: list[int] = []
    for a, b, c in _footprint_triangles(vertices):
        i += [a, a + count]
        j += [b, b + count]
        k += [c, c + count]
    for a in range(count):  # the sides, each two triangles
        b = (a + 1) % count
        i += [a, b]
        j += [b, b + count]
        k += [a + count, a + count]
    tall = "sky-tall" if hurdle["height"] is None else f"{top:g} m"
    return go.Mesh3d(x=east, y=north, z=up, i=i, j=j, k=k, color="gray", opacity=0.55,
                     flatshading=True, name=f"hurdle {hurdle['name']} ({tall})",
                     showlegend=True, legendgroup="hurdles", hoverinfo="name")


def _time_panels(table: Mapping[str, np.ndarray], rows: np.ndarray
                 ) -> list[tuple[str, list[tuple[str, np.ndarray]]]]:
    """The time plots: (title with unit, [(label, values at rows)]), those the log has."""
    def have(*names: str) -> bool:
        return all(name in table for name in names)

    def at(name: str, scale: float = 1.0) -> np.ndarray:
        values: np.ndarray = np.asarray(table[name], dtype=np.float64)[rows] * scale
        return values

    panels: list[tuple[str, list[tuple[str, np.ndarray]]]] = []
    altitude = [("altitude", at("altitude"))]
    if have("altitude_ref"):
        altitude.append(("reference", at("altitude_ref")))
    panels.append(("altitude [m]", altitude))
    degrees = 180.0 / math.pi
    panels.append(("attitude [deg]", [(name, at(name, degrees))
                                      for name in ("roll", "pitch", "yaw")]))
    if have("omega1", "omega2", "omega3", "omega4"):
        panels.append(("rotor speeds [rad/s]", [(f"Ω{k}", at(f"omega{k}")) for k in range(1, 5)]))
    if have("wind_north", "wind_east", "wind_down"):
        panels.append(("wind met [m/s]", [(f"wind {axis}", at(f"wind_{axis}"))
                                          for axis in ("north", "east", "down")]))
    return panels


def _scene_layout() -> dict[str, Any]:
    """The 3-D panel's layout: its axes named, to scale, seen from afar."""
    return {"xaxis": {"title": {"text": "east [m]"}},
            "yaxis": {"title": {"text": "north [m]"}},
            "zaxis": {"title": {"text": "altitude [m]"}}, "aspectmode": "data",
            # from farther than plotly's default, so that a long scene and the altitude axis's
            # labels and title are all in view (nearer, they were cut at the panel's left edge)
            "camera": {"eye": {"x": 1.85, "y": 1.85, "z": 1.2}},
            # off the page's left edge: the altitude axis's title would be cut there
            "domain": {"x": [0.04, 0.58], "y": [0.0, 1.0]}}


def _draw_scene(go: Any, figure: Any, scene: Mapping[str, Any], drawn: np.ndarray) -> float:
    """Draw the scene into ``figure``'s 3-D panel (row 1, column 1): the ground, a little wider
    than everything on it, the hurdles, their grown outlines, the planned route and
    trajectory, the inserted waypoints and the mean wind's arrow, around the points ``drawn``
    ([x north, y east, altitude] m, the tracks); return the horizontal span of everything
    drawn (m)."""
    route = scene_route(scene)
    every = scene_points(scene, drawn)
    low, high = every.min(axis=0), every.max(axis=0)
    span = float(max(np.ptp(every[:, :2], axis=0).max(), 1.0))
    sky = sky_top(scene, float(high[2]))
    # the ground, a little wider than everything on it
    margin = 0.08 * span
    figure.add_trace(go.Mesh3d(
        x=[low[1] - margin, high[1] + margin, high[1] + margin, low[1] - margin],
        y=[low[0] - margin, low[0] - margin, high[0] + margin, high[0] + margin],
        z=[0.0] * 4, i=[0, 0], j=[1, 2], k=[2, 3], color="#c8d6b9", opacity=0.45,
        name="ground", showlegend=True, hoverinfo="skip"), row=1, col=1)
    for hurdle in scene.get("hurdles", []):
        figure.add_trace(_hurdle_mesh(go, hurdle, sky), row=1, col=1)
    for index, outline in enumerate(scene.get("grown", [])):
        ring = np.asarray(outline, dtype=np.float64)
        figure.add_trace(go.Scatter3d(
            x=ring[:, 1], y=ring[:, 0], z=np.zeros(len(ring)), mode="lines",
            line={"color": "firebrick", "width": 3, "dash": "dot"},
            name=f"grown by {scene.get('clearance', 0):g} m", legendgroup="grown",
            showlegend=index == 0, hoverinfo="skip"), row=1, col=1)
    if len(route):
        figure.add_trace(go.Scatter3d(
            x=route[:, 1], y=route[:, 0], z=route[:, 2], mode="lines+markers",
            line={"color": "black", "width": 3, "dash": "dash"}, marker={"size": 4},
            name="planned route"), row=1, col=1)
    trajectory = np.asarray(scene.get("trajectory") or np.zeros((0, 3)),
                            dtype=np.float64).reshape(-1, 3)
    if len(trajectory):
        figure.add_trace(go.Scatter3d(
            x=trajectory[:, 1], y=trajectory[:, 0], z=trajectory[:, 2], mode="lines",
            line={"color": "purple", "width": 3}, name="planned trajectory"), row=1, col=1)
    inserted = np.asarray(scene.get("inserted") or np.zeros((0, 3)),
                          dtype=np.float64).reshape(-1, 3)
    if len(inserted):
        figure.add_trace(go.Scatter3d(
            x=inserted[:, 1], y=inserted[:, 0], z=inserted[:, 2], mode="markers",
            marker={"symbol": "diamond", "size": 5, "color": "green"},
            hovertext=[f"inserted waypoint {k + 1}" for k in range(len(inserted))],
            hoverinfo="text", name=f"inserted waypoints ({len(inserted)})"), row=1, col=1)
    wind = scene.get("mean_wind")
    if wind is not None:
        north, east, down = wind["north"], wind["east"], wind["down"]
        strength = math.sqrt(north * north + east * east + down * down)
        if strength > 0.0:
            direction = np.array([east, north, -down]) / strength  # [east, north, up]
            centre = np.array([(low[1] + high[1]) / 2, (low[0] + high[0]) / 2, wind["altitude"]])
            tail = centre - direction * (0.5 * span + 0.15 * span)
            figure.add_trace(go.Cone(
                x=[tail[0]], y=[tail[1]], z=[tail[2]], u=[direction[0]], v=[direction[1]],
                w=[direction[2]], sizemode="absolute", sizeref=0.12 * span, anchor="tail",
                colorscale=[[0, "deepskyblue"], [1, "deepskyblue"]], showscale=False,
                name=f"mean wind {strength:.3g} m/s at {wind['altitude']:g} m",
                showlegend=True, hoverinfo="name"), row=1, col=1)
    return span


def build_figure(scene: Mapping[str, Any], table: Mapping[str, np.ndarray],
                 summary: Mapping[str, Any] | None = None) -> Any:
    """The replay's plotly figure (see the module's description)."""
    go = _plotly()
    from plotly.subplots import make_subplots

    t = np.asarray(table["t"], dtype=np.float64)
    count = len(t)
    if count == 0:
        raise InputError("the log has no rows: nothing to replay")
    rows = thinned_rows(count, TRACK_POINTS)
    x, y, altitude = (np.asarray(table[name], dtype=np.float64) for name in ("x", "y",
                                                                            "altitude"))
    speed = np.sqrt(sum(np.asarray(table[name], dtype=np.float64) ** 2
                        for name in ("u", "v", "w")))
    panels = _time_panels(table, rows)
    figure = make_subplots(
        rows=len(panels), cols=2, column_widths=[0.6, 0.4], horizontal_spacing=0.09,
        vertical_spacing=0.05, shared_xaxes=True,
        specs=[[{"type": "scene", "rowspan": len(panels)}, {"type": "xy"}],
               *[[None, {"type": "xy"}] for _ in panels[1:]]],
        # each time plot's title names its lines in their colours (its legend)
        subplot_titles=["", *[f"{title}: " + " ".join(
            f"<span style='color:{COLOURS[k % 4]}'>{label}</span>"
            for k, (label, _) in enumerate(lines)) for title, lines in panels]])
    span = _draw_scene(go, figure, scene, np.column_stack([x, y, altitude])[rows])
    figure.add_trace(go.Scatter3d(
        x=y[rows], y=x[rows], z=altitude[rows], mode="lines",
        line={"color": speed[rows].tolist(), "colorscale": "Viridis", "width": 5,
              "colorbar": {"title": {"text": "speed [m/s]", "side": "right"},
                           "orientation": "h", "x": 0.02, "xanchor": "left", "y": 0.99,
                           "yanchor": "top", "len": 0.3, "thickness": 10}},
        customdata=np.column_stack([t[rows], speed[rows]]),
        hovertemplate="t %{customdata[0]:.2f} s<br>speed %{customdata[1]:.2f} m/s"
                      "<extra>flown</extra>", name="flown (coloured by speed)"), row=1, col=1)
    contact = scene.get("contact")
    if contact is not None:
        figure.add_trace(go.Scatter3d(
            x=[contact[1]], y=[contact[0]], z=[contact[2]], mode="markers",
            marker={"symbol": "diamond", "size": 9, "color": "red",
                    "line": {"color": "black", "width": 2}}, name="contact"), row=1, col=1)
    arm = max(float(scene.get("arm_length", 0.2)), VEHICLE_SHARE * span)
    scale = arm / float(scene.get("arm_length", arm) or arm)
    frame_rows = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, FRAME_PERIOD)))
    frame_rows = frame_rows[frame_rows < count]
    turned = rotations(table, frame_rows)
    position = np.column_stack([x, y, altitude])

    def vehicle_at(k: int) -> list[Any]:
        row = int(frame_rows[k])
        east, north, up = vehicle_lines(position[row], turned[k], arm)
        nose = turned[k] @ np.array([arm, 0.0, 0.0])
        return [go.Scatter3d(x=east, y=north, z=up, mode="lines",
                             line={"color": "black", "width": 9},
                             name=f"vehicle (arms drawn ×{scale:.2g})"),
                go.Scatter3d(x=[y[row] + nose[1]], y=[x[row] + nose[0]],
                             z=[altitude[row] - nose[2]], mode="markers",
                             marker={"size": 6, "color": "red"}, name="rotor 1 (front)")]

    moving = [len(figure.data), len(figure.data) + 1]
    for trace in vehicle_at(0):
        figure.add_trace(trace, row=1, col=1)
    bounds = []
    for panel, (_, lines) in enumerate(panels, start=1):
        for index, (label, values) in enumerate(lines):
            figure.add_trace(go.Scatter(
                x=t[rows], y=values, mode="lines", name=label, legendgroup=f"panel{panel}",
                line={"color": COLOURS[index % 4], "dash": DASHES[index % 4], "width": 1.5},
                showlegend=False, hovertemplate=f"{label} %{{y:.4g}}<extra></extra>"),
                row=panel, col=2)
        finite = np.concatenate([values[np.isfinite(values)] for _, values in lines])
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        pad = 0.05 * (hi - lo) if hi > lo else 1.0
        bounds.append((lo - pad, hi + pad))
    for panel, (lo, hi) in enumerate(bounds, start=1):
        moving.append(len(figure.data))
        figure.add_trace(go.Scatter(x=[t[0], t[0]], y=[lo, hi], mode="lines",
                                    line={"color": "crimson", "width": 1.5}, showlegend=False,
                                    hoverinfo="skip"), row=panel, col=2)
        figure.update_yaxes(range=[lo, hi], row=panel, col=2)
    figure.update_xaxes(title_text="time [s]", row=len(panels), col=2)
    frames = []
    for k, row in enumerate(frame_rows):
        now = float(t[row])
        markers = [go.Scatter(x=[now, now], y=[lo, hi]) for lo, hi in bounds]
        frames.append(go.Frame(name=f"{now:.2f}", data=[*vehicle_at(k), *markers],
                               traces=moving))
    figure.frames = frames
    slider_steps = [{"label": f"{float(t[row]):.1f} s", "method": "animate",
                     "args": [[f"{float(t[row]):.2f}"],
                              {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                               "transition": {"duration": 0}}]} for row in frame_rows]
    play = {"frame": {"duration": FRAME_DURATION_MS, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
             "transition": {"duration": 0}}
    title = f"{scene.get('name', 'flight')}: {scene.get('status', '')}"
    if summary:
        clearance = summary.get("min_clearance_m")
        title += (f" — {summary.get('flight_time_s', float('nan')):.3g} s flown"
                  + ("" if clearance is None else f", min clearance {clearance:.2f} m"))
    figure.update_layout(
        title={"text": title, "x": 0.01}, height=880, margin={"l": 40, "r": 10, "t": 60,
                                                               "b": 90},
        legend={"orientation": "h", "x": 0.0, "y": -0.1, "yanchor": "top",
                "font": {"size": 11}},
        scene=_scene_layout(),
        updatemenus=[{"type": "buttons", "direction": "left", "x": 0.0, "y": -0.02,
                      "xanchor": "left", "yanchor": "top", "showactive": False,
                      "buttons": [{"label": "▶ play", "method": "animate", "args": [None, play]},
                                  {"label": "❚❚ pause", "method": "animate",
                                   "args": [[None], pause]}]}],
        # a step's label is the time shown above the slider; a label under every one of
        # hundreds of steps would be unreadable, so they are not drawn there
        sliders=[{"active": 0, "x": 0.12, "len": 0.86, "y": -0.02, "yanchor": "top",
                  "currentvalue": {"prefix": "t = ", "font": {"size": 13, "color": "#333"}},
                  "pad": {"t": 10}, "font": {"color": "rgba(0,0,0,0)"}, "ticklen": 0,
                  "steps": slider_steps}])
    return figure


# a run's track coloured by its status; one not named here is drawn grey
STATUS_COLOURS = {"completed": "#2ca02c", "off_track": "#ff7f0e", "time_limit": "#9467bd",
                  "crashed": "#d62728", "diverged": "#8c564b", "no_route": "#e377c2",
                  "error": "#111111", "interrupted": "#7f7f7f"}
OTHER_STATUS_COLOUR = "#bbbbbb"
MAX_SWEEP_TRACKS = 500  # a sweep's replay draws at most this many runs' tracks
NEVER_FLOWN = ("invalid", "error")  # a sweep's rows of runs that never flew: they keep no track
# what a sweep's output folder holds, named here for quadpilot.sweep too (which writes them, and
# whose import this module's readers would not pay): its results, its stamp, its runs' tracks
RESULTS_FILE = "results.csv"
SWEEP_STAMP = "sweep.json"
TRACKS_FOLDER = "tracks"


def _runs(count: int) -> str:
    return f"{count} run" + ("" if count == 1 else "s")


def sweep_runs_drawn(rows: Sequence[Mapping[str, str]], tracks: Mapping[int, np.ndarray],
                     most: int = MAX_SWEEP_TRACKS) -> list[int]:
    """The runs (of ``rows`` that have a track in ``tracks``) whose tracks a sweep's replay
    draws: all of them when they are at most ``most``; else every run that did not complete
    first (the first ``most`` of them), then completed runs spread evenly over the sweep."""
    kept = [int(row["run"]) for row in rows if int(row["run"]) in tracks]
    if len(kept) <= most:
        return kept
    status = {int(row["run"]): row.get("status", "") for row in rows}
    failed = [run for run in kept if status[run] != "completed"][:most]
    completed = [run for run in kept if status[run] == "completed"]
    room = most - len(failed)
    if room <= 0 or not completed:
        return sorted(failed)
    spread = np.unique(np.linspace(0, len(completed) - 1, room).round().astype(int))
    return sorted(failed + [completed[k] for k in spread])


def build_sweep_figure(scene: Mapping[str, Any], rows: Sequence[Mapping[str, str]],
                       tracks: Mapping[int, np.ndarray]) -> Any:
    """A sweep's replay: every run's track (see :func:`sweep_runs_drawn`) overlaid in the base
    scenario's scene, coloured by the run's status, and the histograms of the report (the
    minimum clearance and the RMS cross-track error of every run, in the unit that suits
    them)."""
    go = _plotly()
    from plotly.subplots import make_subplots

    from quadpilot.plots import HISTOGRAM_COLUMNS, histogram_bins, length_unit

    if not rows:
        raise InputError("the sweep has no results yet: nothing to show")
    drawn = sweep_runs_drawn(rows, tracks)
    status = {int(row["run"]): row.get("status") or "unknown" for row in rows}
    histograms = []
    for column, label in HISTOGRAM_COLUMNS:
        values = np.array([float(row[column]) for row in rows if row.get(column) not in
                           (None, "")], dtype=np.float64)
        values = values[np.isfinite(values)]
        unit, per_metre = length_unit(values.tolist())
        title = (f"{label} [{unit}]: {len(values)} runs, median "
                 f"{float(np.median(values)) * per_metre:.3g}" if len(values)
                 else f"{label}: no run has one")
        histograms.append((title, values * per_metre))
    figure = make_subplots(
        rows=len(histograms), cols=2, column_widths=[0.6, 0.4], horizontal_spacing=0.09,
        vertical_spacing=0.12,
        specs=[[{"type": "scene", "rowspan": len(histograms)}, {"type": "xy"}],
               *[[None, {"type": "xy"}] for _ in histograms[1:]]],
        subplot_titles=["", *[title for title, _ in histograms]])
    points = (np.vstack([tracks[run][:, 1:4] for run in drawn]) if drawn
              else np.zeros((0, 3)))
    _draw_scene(go, figure, scene, points)
    statuses = sorted({status[run] for run in drawn},
                      key=lambda name: (name != "completed", name))
    counts = {name: sum(1 for row in rows if (row.get("status") or "unknown") == name)
              for name in status.values()}
    for name in statuses:
        east: list[float | None] = []
        north: list[float | None] = []
        up: list[float | None] = []
        text: list[str] = []
        runs = [run for run in drawn if status[run] == name]
        for run in runs:
            track = tracks[run]
            east += [*track[:, 2].tolist(), None]
            north += [*track[:, 1].tolist(), None]
            up += [*track[:, 3].tolist(), None]
            text += [f"run {run}"] * len(track) + [""]
        shown = f"{len(runs)} of {counts[name]}" if len(runs) < counts[name] else f"{len(runs)}"
        figure.add_trace(go.Scatter3d(
            x=east, y=north, z=up, mode="lines", text=text, hoverinfo="text+name",
            line={"color": STATUS_COLOURS.get(name, OTHER_STATUS_COLOUR),
                  "width": 3 if name == "completed" else 4},
            opacity=0.55 if name == "completed" else 0.9, name=f"{name} ({shown})"),
            row=1, col=1)
    for panel, (_, values) in enumerate(histograms, start=1):
        if not len(values):
            continue
        in_bin, edges = np.histogram(values, bins=histogram_bins(len(values)))  # the report's
        figure.add_trace(go.Bar(
            x=(edges[:-1] + edges[1:]) / 2, y=in_bin, width=np.diff(edges), showlegend=False,
            marker={"color": "#1f77b4", "line": {"color": "white", "width": 0.6}},
            customdata=np.column_stack([edges[:-1], edges[1:]]),
            hovertemplate="%{customdata[0]:.4g} to %{customdata[1]:.4g}: %{y} runs"
                          "<extra></extra>"), row=panel, col=2)
        figure.update_yaxes(title_text="runs", tick0=0,
                            dtick=max(1, math.ceil(int(in_bin.max()) / 6)), row=panel, col=2)
        pad = 0.04 * float(edges[-1] - edges[0])  # the outer bars clear of the axis's ends
        figure.update_xaxes(range=[float(edges[0]) - pad, float(edges[-1]) + pad], row=panel,
                            col=2)
    total = len(rows)
    completed = counts.get("completed", 0)
    title = (f"sweep of {scene.get('name', 'a scenario')}: {total} runs, {completed} completed "
             f"({100.0 * completed / total:.1f} %)")
    with_track = sum(1 for row in rows if int(row["run"]) in tracks)
    if len(drawn) < with_track:
        title += f"; {len(drawn)} of {with_track} tracks drawn, every failed run's first"
    without = [row for row in rows if int(row["run"]) not in tracks]
    never = sum(1 for row in without if row.get("status") in NEVER_FLOWN)
    if never:
        title += f"; {_runs(never)} never flew ({' or '.join(NEVER_FLOWN)})"
    if len(without) > never:
        title += (f"; {_runs(len(without) - never)} flown without a readable track in "
                  f"{TRACKS_FOLDER}/ (run before sweeps kept them, or the file missing or "
                  "damaged)")
    title += ("<br><sup>the hurdles and the route drawn are the base scenario's; each run's own "
              "values are in results.csv" + (" (hover a track for its run)" if drawn else "")
              + "</sup>")
    figure.update_layout(
        title={"text": title, "x": 0.01, "font": {"size": 15}}, height=820,
        margin={"l": 40, "r": 10, "t": 70, "b": 40},
        legend={"orientation": "h", "x": 0.0, "y": -0.02, "yanchor": "top",
                "font": {"size": 11}},
        scene=_scene_layout())
    return figure


# Pausing interrupts plotly's animation, whose promise it then rejects with no reason; its own
# buttons do not catch that, which would print "Uncaught (in promise) undefined" on every pause.
# Only that rejection (no reason at all) is caught; any real error still reaches the console.
INTERRUPTED_ANIMATION = """window.addEventListener('unhandledrejection', function (event) {
  if (event.reason === undefined) { event.preventDefault(); }
});"""


def write_view(scene: Mapping[str, Any], table: Mapping[str, np.ndarray],
               path: str | os.PathLike[str], summary: Mapping[str, Any] | None = None) -> Path:
    """``view.html`` at ``path``: the replay, plotly's script embedded (works offline); the
    file appears whole or not at all."""
    return _write_page(build_figure(scene, table, summary), path)


def _write_page(figure: Any, path: str | os.PathLike[str]) -> Path:
    """``figure`` as one HTML page at ``path``, plotly's script embedded (works offline); the
    file appears whole or not at all."""
    html = figure.to_html(include_plotlyjs=True, full_html=True, auto_play=False,
                          div_id="quadpilot-view", config={"displaylogo": False},
                          post_script=INTERRUPTED_ANIMATION)

    def write(temporary: Path) -> None:
        temporary.write_text(html, encoding="utf-8")

    return atomic_write(path, write)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: not readable JSON ({error})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a JSON object")
    return data


def read_scene(path: Path) -> dict[str, Any]:
    """A ``scene.json`` (:func:`scene_of`), its lists checked."""
    scene = _read_json(path)
    for key in ("route", "hurdles"):
        if not isinstance(scene.get(key), list):
            raise InputError(f"{path}: {key}: missing or not a list")
    return scene


def read_log(path: Path) -> dict[str, np.ndarray]:
    """The columns of a ``flight.csv`` that the replay reads (:data:`LOG_COLUMNS`)."""
    if not path.is_file():
        raise InputError(f"{path}: not found")
    import pyarrow.csv as pacsv  # a base dependency: it also writes the file

    try:
        with open(path, encoding="utf-8") as handle:
            header = handle.readline().strip().split(",")
        wanted = [name for name in LOG_COLUMNS if name in header]
        for name in ("t", "x", "y", "altitude", "u", "v", "w", "roll", "pitch", "yaw"):
            if name not in header:
                raise InputError(f"{path}: has no column {name!r}: not a flight log")
        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            include_columns=wanted))
        return {name: table.column(name).to_numpy().astype(np.float64) for name in wanted}
    except InputError:
        raise
    except (OSError, ValueError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not a readable flight log ({error})") from None
    except Exception as error:  # pyarrow's own errors (ArrowInvalid) name the row
        raise InputError(f"{path}: not a readable flight log ({error})") from None


def read_fly_folder(folder: str | os.PathLike[str]
                    ) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, Any] | None]:
    """The scene, the log's columns and the summary (None without one) of a ``quadpilot fly``
    output folder; a log that ends before the time the summary says was flown is refused (a
    file cut short)."""
    root = Path(folder)
    if not root.exists():
        raise InputError(f"{root}: not found")
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    if is_sweep_folder(root):
        raise InputError(f"{root}: a sweep's folder, not one flight's: `quadpilot view` shows "
                         "its runs")
    if (root / RESULTS_FILE).is_file() and not (root / SCENE_FILE).is_file():
        raise InputError(f"{root}: has a {RESULTS_FILE} but no {SWEEP_STAMP}: not a whole sweep's "
                         "folder, nor a fly folder")
    if not (root / SCENE_FILE).is_file():
        raise InputError(f"{root}: has no {SCENE_FILE}: not a quadpilot fly folder, or one "
                         f"written before the replay existed (fly it again)")
    scene = read_scene(root / SCENE_FILE)
    summary = _read_json(root / SUMMARY_FILE) if (root / SUMMARY_FILE).is_file() else None
    table = read_log(root / LOG_FILE)
    simulated = None if summary is None else summary.get("simulated_time_s")
    t = table["t"]
    if isinstance(simulated, int | float) and (len(t) == 0 or float(t[-1]) < simulated - 0.5):
        last = "no rows" if len(t) == 0 else f"rows up to {float(t[-1]):.3g} s"
        raise InputError(f"{root / LOG_FILE}: has {last}, but {SUMMARY_FILE} says "
                         f"{simulated:.3g} s were flown: the log is cut short")
    return scene, table, summary


def is_sweep_folder(folder: str | os.PathLike[str]) -> bool:
    """Whether ``folder`` is a ``quadpilot sweep`` output folder (it has the sweep's stamp)."""
    return (Path(folder) / SWEEP_STAMP).is_file()


def read_sweep_folder(folder: str | os.PathLike[str]
                      ) -> tuple[dict[str, Any], list[dict[str, str]], dict[int, np.ndarray]]:
    """The base scenario's scene, the results' rows (by run) and the kept tracks (by run) of a
    ``quadpilot sweep`` output folder."""
    from quadpilot.sweep import read_results, read_track

    root = Path(folder)
    if not (root / SCENE_FILE).is_file():
        raise InputError(f"{root}: a sweep's folder without {SCENE_FILE}: run before sweeps "
                         "kept what their replay draws; the same `quadpilot sweep` command again "
                         "writes it (the runs flown before keep no track; --force flies them "
                         "all again)")
    scene = read_scene(root / SCENE_FILE)
    results = root / RESULTS_FILE
    if not results.is_file():
        raise InputError(f"{results}: not found: the sweep has no results yet")
    try:
        rows = read_results(results)
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{results}: not a readable results file ({error})") from None
    except (KeyError, ValueError):
        raise InputError(f"{results}: a row without a run number: not a sweep's "
                         "results") from None
    if rows and "status" not in rows[0]:
        raise InputError(f"{results}: has no column 'status': not a sweep's results")
    tracks = {}
    for row in rows:
        track = read_track(root, int(row["run"]))
        if track is not None and len(track):
            tracks[int(row["run"])] = track
    return scene, rows, tracks


def view_folder(folder: str | os.PathLike[str], out: str | os.PathLike[str] | None = None
                ) -> Path:
    """``view.html`` of a ``quadpilot fly`` output folder (its ``scene.json``, ``flight.csv``
    and ``summary.json``) or of a ``quadpilot sweep`` output folder (its ``scene.json``,
    ``results.csv`` and ``tracks/``), in the folder unless ``out`` is given; its path."""
    require_plotly()  # the extra's absence said before any file is read
    root = Path(folder)
    path = Path(out) if out is not None else root / VIEW_FILE
    if root.is_dir() and is_sweep_folder(root):
        return _write_page(build_sweep_figure(*read_sweep_folder(root)), path)
    scene, table, summary = read_fly_folder(folder)
    return write_view(scene, table, path, summary)
