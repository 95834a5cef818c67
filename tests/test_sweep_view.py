"""A sweep's replay: every run keeps its track (the rows of its log, thinned) beside its row of
results, resumed and forced like the rows, and ``quadpilot view`` on a sweep's folder draws them
all, coloured by status, with the report's histograms.  The page in a real browser is
tests/test_view_browser.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

plotly = pytest.importorskip("plotly")

from quadpilot import sweep as sweeps  # noqa: E402
from quadpilot import view  # noqa: E402
from quadpilot.plots import length_unit  # noqa: E402
from quadpilot.sweep import (  # noqa: E402
    TRACK_POINTS,
    load_sweep,
    read_results,
    read_track,
    run_one,
    run_sweep,
    track_path,
)

HOP = textwrap.dedent(
    """\
    name: hop
    waypoints: [[0, 0, 2], [3, 0, 2]]
    hurdles: [{name: post, vertices: [[1.4, -0.2], [1.6, -0.2], [1.6, 0.2], [1.4, 0.2]]}]
    avoidance: {clearance: 0.5}
    guidance: {final_hover: 0.5}
    """
)
# half the runs are held to a cross-track bound no flight keeps: they end off_track
SWEEP = textwrap.dedent(
    """\
    scenario: hop.yaml
    runs: {runs}
    seed: 5
    vary:
      start: {{uniform: {{low: [-0.3, -0.3, 0], high: [0.3, 0.3, 0]}}}}
    grid:
      guidance.max_cross_track: [5.0, 0.0001]
    """
)


def write_sweep(folder: Path, runs: int) -> Path:
    (folder / "hop.yaml").write_text(HOP, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(SWEEP.format(runs=runs), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def swept(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A sweep of 8 runs (4 completed, 4 off track) and its folder."""
    folder = tmp_path_factory.mktemp("swept")
    path = write_sweep(folder, runs=4)
    return path, run_sweep(path, folder / "out", workers=1).parent


def test_every_run_keeps_the_track_it_flies_alone(swept: tuple[Path, Path]) -> None:
    path, out = swept
    sweep, scenario, _ = load_sweep(path)
    base = sweeps._base_data(scenario)
    rows = read_results(out / "results.csv")
    assert sorted(row["status"] for row in rows) == ["completed"] * 4 + ["off_track"] * 4
    for row in rows:
        run = int(row["run"])
        kept = read_track(out, run)
        assert kept is not None
        # flown in a batch by the sweep's worker, kept as flown alone: the same rows of the log
        alone = run_one(sweep, base, run)["track"]
        assert alone.dtype == np.float32
        np.testing.assert_array_equal(kept, alone)
        assert TRACK_POINTS <= len(kept) <= 2 * TRACK_POINTS  # every k-th row (a long log)
        start = json.loads(row["start"])
        np.testing.assert_allclose(kept[0], [0.0, start[0], start[1], start[2]], atol=1e-6)
        assert kept[-1, 0] >= float(row["flight_time_s"])  # to the end of the log
        if row["status"] == "completed":  # (an off-track flight is stopped where it strays)
            radius = scenario.guidance.acceptance_radius  # the last waypoint reached, hovering
            assert np.linalg.norm(kept[-1, 1:] - [3.0, 0.0, 2.0]) < radius + 0.05
    assert json.loads((out / "scene.json").read_text())["name"] == "hop"


def test_a_resumed_sweep_has_a_whole_track_for_every_row(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=2)
    out = run_sweep(path, tmp_path / "out", workers=1).parent
    expected = {run: read_track(out, run) for run in range(4)}
    # as a crash leaves it: the last two rows never written, one of their tracks written (and
    # then spoiled here) and the other not
    results = out / "results.csv"
    lines = results.read_text(encoding="utf-8").splitlines(keepends=True)
    lost = [int(line.split(",", 1)[0]) for line in lines[-2:]]
    results.write_text("".join(lines[:-2]), encoding="utf-8")
    np.save(track_path(out, lost[0]), np.zeros((3, 4), dtype=np.float32))
    track_path(out, lost[1]).unlink()
    (out / "tracks" / f".{track_path(out, lost[1]).name}.x1y2z3.part").write_bytes(b"\x93NU")
    run_sweep(path, out, workers=1)
    assert len(read_results(results)) == 4
    for run, track in expected.items():
        assert track is not None
        np.testing.assert_array_equal(read_track(out, run), track)
    assert not any(name.startswith(".") for name in os.listdir(out / "tracks"))


def test_force_starts_the_tracks_over(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=1)
    out = run_sweep(path, tmp_path / "out", workers=1).parent
    stray = track_path(out, 99)
    np.save(stray, np.zeros((2, 4), dtype=np.float32))
    (out / "view.html").write_text("an old page")
    run_sweep(path, out, workers=1, force=True)
    assert sorted(os.listdir(out / "tracks")) == ["run-000000.npy", "run-000001.npy"]
    assert not (out / "view.html").exists()


def test_a_track_that_cannot_be_read_is_none(tmp_path: Path) -> None:
    (tmp_path / "tracks").mkdir()
    track_path(tmp_path, 0).write_bytes(b"\x93NUMPY half a file")
    np.save(track_path(tmp_path, 1), np.zeros((5, 3)))  # not [t, x, y, altitude]
    assert read_track(tmp_path, 0) is None and read_track(tmp_path, 1) is None
    assert read_track(tmp_path, 2) is None  # never kept


def test_the_view_draws_every_run_by_status_and_the_histograms(
        swept: tuple[Path, Path]) -> None:
    _, out = swept
    scene, rows, tracks = view.read_sweep_folder(out)
    figure = view.build_sweep_figure(scene, rows, tracks)
    by_name = {trace.name: trace for trace in figure.data}
    assert "completed (4)" in by_name and "off_track (4)" in by_name
    for name, status in (("completed (4)", "completed"), ("off_track (4)", "off_track")):
        trace = by_name[name]
        runs = [int(row["run"]) for row in rows if row["status"] == status]
        # one line a run, each broken from the next by a gap, through the run's kept track
        breaks = [k for k, value in enumerate(trace.x) if value is None]
        assert len(breaks) == len(runs)
        starts = [0, *[k + 1 for k in breaks[:-1]]]
        for run, first, end in zip(runs, starts, breaks, strict=True):
            np.testing.assert_array_equal(np.array(trace.x[first:end], dtype=float),
                                          tracks[run][:, 2])  # east across
            np.testing.assert_array_equal(np.array(trace.z[first:end], dtype=float),
                                          tracks[run][:, 3])  # altitude up
            assert set(trace.text[first:end]) == {f"run {run}"}
        assert trace.line.color == view.STATUS_COLOURS[status]
    histograms = [trace for trace in figure.data if trace.type == "bar"]
    assert len(histograms) == 2
    clearance = np.array([float(row["min_clearance_m"]) for row in rows])
    unit, per_metre = length_unit(clearance.tolist())
    # every run counted once, in the bin that holds its value (in the unit shown)
    bars = histograms[0]
    assert sum(bars.y) == len(rows)
    low, high = np.asarray(bars.customdata).T
    for value in clearance * per_metre:
        assert sum((low <= value) & (value <= high)) >= 1
    assert low.min() == pytest.approx(clearance.min() * per_metre)
    assert high.max() == pytest.approx(clearance.max() * per_metre)
    titles = [annotation.text for annotation in figure.layout.annotations]
    heading = f"minimum clearance to a hurdle [{unit}]: 8 runs"
    assert any(text.startswith(heading) for text in titles)
    assert figure.layout.title.text.startswith("sweep of hop: 8 runs, 4 completed (50.0 %)")


def test_a_large_sweep_draws_every_failure_first() -> None:
    rows = [{"run": str(run), "status": "crashed" if run % 10 == 3 else "completed"}
            for run in range(1000)]
    tracks = {run: np.zeros((2, 4)) for run in range(1000) if run != 7}
    drawn = view.sweep_runs_drawn(rows, tracks, most=300)
    assert len(drawn) == 300 and drawn == sorted(drawn)
    assert {run for run in range(1000) if run % 10 == 3} <= set(drawn)  # all 100 failures
    completed = [run for run in drawn if run % 10 != 3]
    assert completed[0] == 0 and completed[-1] == 999 and 7 not in drawn  # spread, kept ones
    assert view.sweep_runs_drawn(rows[:50], tracks, most=300) == [r for r in range(50) if r != 7]
    assert len(view.sweep_runs_drawn(rows, tracks, most=50)) == 50  # failures alone fill it


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "quadpilot", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "COLUMNS": "200"})


def test_the_command_line_views_a_sweep_and_says_what_it_lacks(
        swept: tuple[Path, Path], tmp_path: Path) -> None:
    _, out = swept
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-r", str(out), str(copy)], check=True)
    result = _run("view", "copy", "--no-open", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "wrote copy/view.html"
    page = (copy / "view.html").read_text(encoding="utf-8")
    assert "off_track (4)" in page and "sweep of hop" in page
    # a sweep run before tracks were kept: the histograms, and the title says what is missing
    for name in os.listdir(copy / "tracks"):
        (copy / "tracks" / name).unlink()
    scene, rows, tracks = view.read_sweep_folder(copy)
    assert tracks == {}
    figure = view.build_sweep_figure(scene, rows, tracks)
    assert "8 runs flown without a readable track in tracks/" in figure.layout.title.text
    assert "hover a track" not in figure.layout.title.text  # there is none to hover
    # one flight's video, not a sweep's
    result = _run("animate", "copy", "--out", "sweep.gif", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "a sweep's folder, not one flight's: `quadpilot view` shows its runs" in result.stderr
    assert not (tmp_path / "sweep.gif").exists()


def test_the_title_says_which_runs_have_no_track(swept: tuple[Path, Path]) -> None:
    _, out = swept
    scene, rows, tracks = view.read_sweep_folder(out)
    rows = [*rows, {**rows[0], "run": "8", "status": "invalid", "min_clearance_m": "",
                    "rms_cross_track_m": ""}]
    del tracks[3]  # as a track file deleted or damaged would leave it
    title = view.build_sweep_figure(scene, rows, tracks).layout.title.text
    assert "9 runs, 4 completed" in title
    assert "; 1 run never flew (invalid or error)" in title
    assert "; 1 run flown without a readable track in tracks/" in title
    assert "(hover a track for its run)" in title
