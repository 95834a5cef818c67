"""The 3-D replay (quadpilot.view): what the scene says of the mission, what the page draws,
and the command line's ``view`` and ``fly --view``.  The page in a real browser is
tests/test_view_browser.py."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

plotly = pytest.importorskip("plotly")

from quadpilot import view  # noqa: E402
from quadpilot.mission import Mission  # noqa: E402
from quadpilot.mission import fly as fly_mission  # noqa: E402
from quadpilot.scenario import load_scenario, parse_scenario  # noqa: E402

CONCAVE = """
name: l-hop
start: [0, 0, 0]
waypoints: [[0, 0, 3], [12, 0, 3]]
hurdles:
  - {name: ell, vertices: [[4, -3], [7, -3], [7, -2], [5, -2], [5, 3], [4, 3]], height: 6}
  - {name: post, vertices: [[9, 2], [10, 2], [10, 3], [9, 3]]}
guidance: {final_hover: 0.2}
"""


@pytest.fixture(scope="module")
def paper_hurdle() -> Mission:
    return fly_mission(load_scenario("paper-hurdle"))


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "quadpilot", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, env=env)


def test_the_scene_says_what_the_mission_flew(paper_hurdle: Mission) -> None:
    scene = json.loads(json.dumps(view.scene_of(paper_hurdle)))  # plain JSON
    scenario = paper_hurdle.scenario
    assert scene["route"] == [list(scenario.start), *[list(p) for p in scenario.positions]]
    assert [h["vertices"] for h in scene["hurdles"]] == [
        [list(v) for v in h.vertices] for h in scenario.hurdles]
    assert scene["inserted"] == [list(p) for p in paper_hurdle.inserted]
    assert len(scene["inserted"]) == 6
    # the grown outline keeps the clearance from its hurdle, all round
    outline = shapely.LinearRing(scene["grown"][0])
    footprint = shapely.Polygon(scenario.hurdles[0].vertices)
    distances = [footprint.distance(shapely.Point(p)) for p in outline.coords]
    assert min(distances) == pytest.approx(scene["clearance"], rel=1e-6)
    assert scene["arm_length"] == pytest.approx(0.225)


def test_the_vehicle_is_drawn_with_its_arms_at_its_attitude() -> None:
    # heading east (yaw 90°): rotor 1 (front) points east, rotor 2 (right) south
    yawed = view.rotations({"roll": np.array([0.0]), "pitch": np.array([0.0]),
                            "yaw": np.array([math.pi / 2])}, np.array([0]))[0]
    east, north, up = view.vehicle_lines([10.0, 20.0, 5.0], yawed, 1.0)
    tips = np.array([(east[k], north[k], up[k]) for k in (1, 4, 7, 10)], dtype=np.float64)
    assert np.allclose(tips, [(21.0, 10.0, 5.0), (20.0, 9.0, 5.0), (19.0, 10.0, 5.0),
                              (20.0, 11.0, 5.0)])
    # pitched nose up 30°: the front arm's tip rises by sin 30°
    pitched = view.rotations({"roll": np.array([0.0]), "pitch": np.array([math.pi / 6]),
                              "yaw": np.array([0.0])}, np.array([0]))[0]
    east, north, up = view.vehicle_lines([0.0, 0.0, 5.0], pitched, 1.0)
    assert up[1] == pytest.approx(5.5) and north[1] == pytest.approx(math.cos(math.pi / 6))


def test_the_quaternion_and_the_euler_angles_of_a_log_give_one_attitude(
        paper_hurdle: Mission) -> None:
    table = paper_hurdle.flight.table()
    rows = np.arange(0, len(table["t"]), 997)
    euler = {name: table[name] for name in ("roll", "pitch", "yaw")}
    assert np.allclose(view.rotations(table, rows), view.rotations(euler, rows), atol=1e-9)


def test_a_concave_hurdle_is_extruded_whole_to_its_height() -> None:
    go = view._plotly()
    ell = {"name": "ell", "vertices": [[4, -3], [7, -3], [7, -2], [5, -2], [5, 3], [4, 3]],
           "height": 6.0}
    mesh = view._hurdle_mesh(go, ell, sky=20.0)
    corners = np.column_stack([mesh.y, mesh.x, mesh.z])  # back to [north, east, up]
    triangles = np.column_stack([mesh.i, mesh.j, mesh.k])
    # the top's triangles tile the footprint exactly (its area, none outside the notch)
    top = [t for t in triangles if np.all(corners[t, 2] == 6.0)]
    area = sum(shapely.Polygon(corners[t, :2]).area for t in top)
    assert area == pytest.approx(shapely.Polygon(ell["vertices"]).area)
    assert all(shapely.Polygon(ell["vertices"]).buffer(1e-9).contains(
        shapely.Polygon(corners[t, :2]).centroid) for t in top)
    assert sorted(set(corners[:, 2])) == [0.0, 6.0]
    assert "(6 m)" in mesh.name
    sky_tall = view._hurdle_mesh(go, {**ell, "height": None}, sky=20.0)
    assert max(sky_tall.z) == 20.0 and "sky-tall" in sky_tall.name


def test_the_page_has_the_track_by_speed_the_hurdles_and_a_frame_a_quarter_second(
        paper_hurdle: Mission) -> None:
    table = paper_hurdle.flight.table()
    figure = view.build_figure(view.scene_of(paper_hurdle), table, paper_hurdle.summary())
    names = [trace.name for trace in figure.data]
    for expected in ("ground", "hurdle wall (sky-tall)", "grown by 1 m", "planned route",
                     "inserted waypoints (6)", "flown (coloured by speed)"):
        assert expected in names
    assert any(name.startswith("mean wind") for name in names if name) is False  # still air
    track = figure.data[names.index("flown (coloured by speed)")]
    speed = np.sqrt(table["u"] ** 2 + table["v"] ** 2 + table["w"] ** 2)
    assert np.max(track.line.color) == pytest.approx(speed.max(), rel=0.02)
    assert figure.layout.scene.aspectmode == "data"  # a metre is a metre on every axis
    duration = float(table["t"][-1])
    assert len(figure.frames) == math.floor(duration / view.FRAME_PERIOD) + 1
    # the sky-tall wall rises above everything flown
    wall = figure.data[names.index("hurdle wall (sky-tall)")]
    assert max(wall.z) > float(table["altitude"].max())
    # each frame moves the vehicle to the logged position of its time
    frame = figure.frames[40]
    row = int(np.searchsorted(table["t"], float(frame.name)))
    arms = frame.data[0]
    assert arms.x[0] == pytest.approx(table["y"][row]) and arms.y[0] == pytest.approx(
        table["x"][row]) and arms.z[0] == pytest.approx(table["altitude"][row])


def test_a_sky_tall_hurdle_is_drawn_above_every_other() -> None:
    scene = {"hurdles": [{"vertices": [[0, 0], [1, 0], [1, 1]], "height": None},
                         {"vertices": [[3, 0], [4, 0], [4, 1]], "height": 14.0}]}
    assert view.sky_top(scene, highest=10.0) == 14.0 + view.SKY_MARGIN
    assert view.sky_top(scene, highest=20.0) == 20.0 + view.SKY_MARGIN


def test_a_log_cut_short_at_a_row_is_refused(tmp_path: Path) -> None:
    (tmp_path / "hop.yaml").write_text(CONCAVE, encoding="utf-8")
    assert run("fly", "hop.yaml", "--out", "out", cwd=tmp_path).returncode == 0
    log = tmp_path / "out" / "flight.csv"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:2000]))
    result = run("view", "out", "--no-open", cwd=tmp_path)
    assert result.returncode == 2 and "the log is cut short" in result.stderr
    assert not (tmp_path / "out" / "view.html").exists()


def test_a_windy_flight_shows_its_mean_wind(tmp_path: Path) -> None:
    scenario = parse_scenario(CONCAVE + "environment: {wind: {velocity: [0, 3, 0]}}\n", "wind")
    mission = fly_mission(scenario)
    figure = view.build_figure(view.scene_of(mission), mission.flight.table())
    cones = [trace for trace in figure.data if trace.type == "cone"]
    assert len(cones) == 1 and cones[0].name == "mean wind 3 m/s at 3 m"
    assert (cones[0].u[0], cones[0].v[0]) == pytest.approx((1.0, 0.0))  # blowing east


def test_the_page_works_offline_with_plotly_inside(tmp_path: Path,
                                                  paper_hurdle: Mission) -> None:
    path = view.write_view(view.scene_of(paper_hurdle), paper_hurdle.flight.table(),
                           tmp_path / "view.html")
    html = path.read_text(encoding="utf-8")
    assert "<script src=" not in html.replace('<script src="data:', "")  # nothing fetched
    assert "plotly.js v" in html or "plotly.js" in html
    assert len(html) > 3_000_000  # the library itself is in the page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["view.html"]


def test_fly_view_writes_the_replay_and_view_rewrites_it(tmp_path: Path) -> None:
    (tmp_path / "hop.yaml").write_text(CONCAVE, encoding="utf-8")
    result = run("fly", "hop.yaml", "--out", "out", "--view", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    written = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"view.html", "scene.json", "flight.csv", "summary.json"} <= written
    first = (tmp_path / "out" / "view.html").stat().st_size
    (tmp_path / "out" / "view.html").unlink()
    result = run("view", "out", "--no-open", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "wrote out/view.html"
    # from the files as from the flight: the same page, to the log's printed digits
    assert abs((tmp_path / "out" / "view.html").stat().st_size - first) < 0.02 * first


@pytest.mark.parametrize(("setup", "message"), [
    ("nothing", "nowhere: not found"),
    ("empty", "has no scene.json: not a quadpilot fly folder"),
    ("sweep", "a sweep's folder without scene.json: run before sweeps kept what their replay "
              "draws"),
    ("results-only", "has a results.csv but no sweep.json: not a whole sweep's folder"),
    ("bad-scene", "scene.json: not readable JSON"),
    ("bad-log", "flight.csv: not a readable flight log"),
    ("no-log", "flight.csv: not found"),
])
def test_a_folder_that_cannot_be_replayed_is_one_line_and_writes_nothing(
        tmp_path: Path, setup: str, message: str) -> None:
    folder = tmp_path / "nowhere"
    scene: dict[str, Any] = {"route": [[0, 0, 0]], "hurdles": []}
    if setup != "nothing":
        folder.mkdir()
    if setup == "sweep":
        (folder / "results.csv").write_text("run\n")
        (folder / "sweep.json").write_text("{}")
    if setup == "results-only":
        (folder / "results.csv").write_text("run,status\n0,completed\n")
    if setup == "bad-scene":
        (folder / "scene.json").write_text("{nope")
    if setup in ("bad-log", "no-log"):
        (folder / "scene.json").write_text(json.dumps(scene))
    if setup == "bad-log":
        (folder / "flight.csv").write_text(
            "t,x,y,z,altitude,u,v,w,p,q,r,roll,pitch,yaw\n0,1,2,3\n")
    before = sorted(p.name for p in folder.iterdir()) if folder.exists() else None
    result = run("view", "nowhere", "--no-open", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith("quadpilot: ") and message in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    after = sorted(p.name for p in folder.iterdir()) if folder.exists() else None
    assert after == before  # no view.html, whole or half
