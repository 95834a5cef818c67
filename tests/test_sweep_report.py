"""Sweeps over a grid: paired draws across the grid's cells, and the report's table and figure of
the cells (issue 12, the league)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from test_sweep import MINI

import quadpilot as qp
from quadpilot.plots import CELLS_FIGURE_MAX_WIDTH_IN, cells_figure_width, sweep_figures
from quadpilot.sweep import draw_run, load_sweep, read_results, run_sweep
from quadpilot.wind import run_seed

WINDY = MINI.replace("guidance: {final_hover: 0.5}",
                     "guidance: {final_hover: 0.5}\n"
                     "environment: {wind: {speed: 3, turbulence: light}}")
# the league: two controllers, in still air and in light turbulence, on the same draws
LEAGUE = textwrap.dedent(
    """\
    scenario: mini.yaml
    runs: 3
    seed: 3
    vary:
      vehicle.mass: {normal: {mean: 0.468, std: 0.02}}
      start: {uniform: {low: [-0.3, -0.3, 0], high: [0.3, 0.3, 0]}}
      vehicle.rotor_speed_max: {uniform: {low: 700, high: 760}}  # (877 rad/s): some saturate
    grid:
      controller.preset: [paper, geometric]
      environment.wind.turbulence: [null, light]
    """
)
PERCENTILE_COLUMNS = {  # the table's column: the results' column and the percentile
    "RMS cross-track p50 [m]": ("rms_cross_track_m", 50),
    "RMS cross-track p95 [m]": ("rms_cross_track_m", 95),
    "largest cross-track p95 [m]": ("max_cross_track_m", 95),
    "min clearance p1 [m]": ("min_clearance_m", 1),
    "largest tilt p95 [deg]": ("max_tilt_deg", 95),
    "flight time p50 [s]": ("flight_time_s", 50),
}


def _write(folder: Path, sweep: str, scenario: str = MINI) -> Path:
    (folder / "mini.yaml").write_text(scenario, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(sweep, encoding="utf-8")
    return path


def cell_table(report: str) -> list[dict[str, str]]:
    """The rows of the report's table of grid cells, by column."""
    lines = report.splitlines()
    start = lines.index("## By grid cell") + 2
    header = [cell.strip() for cell in lines[start].strip().strip("|").split("|")]
    assert set(lines[start + 1].replace("|", "").split()) == {"---"}
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        rows.append(dict(zip(header, cells, strict=True)))
    return rows


def _numbers(rows: list[dict[str, str]], column: str) -> list[float]:
    return [float(row[column]) for row in rows if row[column] != ""]


def test_replicate_k_of_every_grid_cell_flies_the_same_draws_and_turbulence(tmp_path: Path
                                                                              ) -> None:
    path = _write(tmp_path, LEAGUE.replace("runs: 3", "runs: 4"), WINDY)
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    runs = [draw_run(sweep, base, index) for index in range(16)]
    cells = [(values["controller.preset"], values["environment.wind.turbulence"])
             for _, values in runs]
    assert cells == [(preset, turbulence) for preset in ("paper", "geometric")
                     for turbulence in (None, "light") for _ in range(4)]
    for index, (data, values) in enumerate(runs):
        replicate = index % 4
        same = runs[replicate]  # replicate k of the first cell
        assert values["vehicle.mass"] == same[1]["vehicle.mass"]
        assert values["start"] == same[1]["start"]
        assert data["environment"]["wind"]["seed"] == run_seed(3, replicate)
    masses = [values["vehicle.mass"] for _, values in runs[:4]]
    starts = [tuple(values["start"]) for _, values in runs[:4]]
    seeds = [data["environment"]["wind"]["seed"] for data, _ in runs[:4]]
    assert len(set(masses)) == len(set(starts)) == len(set(seeds)) == 4  # replicates differ


def test_a_sweep_without_a_grid_draws_run_i_from_the_seed_and_i(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: mini.yaml\nruns: 5\nseed: 9\n"
                            "vary: {vehicle.mass: {normal: {mean: 0.468, std: 0.02}}}\n", WINDY)
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    for index in range(5):
        data, values = draw_run(sweep, base, index)
        assert values["vehicle.mass"] == float(np.random.default_rng([9, index]).normal(0.468,
                                                                                        0.02))
        assert data["environment"]["wind"]["seed"] == run_seed(9, index)


def test_the_report_has_a_row_per_grid_cell(tmp_path: Path) -> None:
    path = _write(tmp_path, LEAGUE)
    out = tmp_path / "out"
    rows = read_results(run_sweep(path, out, workers=2))
    assert len(rows) == 12
    # paired: replicate k of every cell flew the same mass and the same turbulence seed
    for column in ("vehicle.mass", "wind_seed"):
        assert [row[column] for row in rows] == [row[column] for row in rows[:3]] * 4, column
    report = (out / "report.md").read_text(encoding="utf-8")
    assert report.startswith("# Sweep of mini.yaml: 12 runs")
    assert "| rms_cross_track_m |" in report  # the whole-sweep summary, above the cells
    assert report.index("| rms_cross_track_m |") < report.index("## By grid cell")
    table = cell_table(report)
    assert list(table[0]) == [
        "controller.preset", "environment.wind.turbulence", "runs", "completed %", "crashed %",
        "RMS cross-track p50 [m]", "RMS cross-track p95 [m]", "largest cross-track p95 [m]",
        "min clearance p1 [m]", "largest tilt p95 [deg]", "saturated fraction",
        "flight time p50 [s]"]
    assert [(row["controller.preset"], row["environment.wind.turbulence"]) for row in table] == [
        ("paper", "none"), ("paper", "light"), ("geometric", "none"), ("geometric", "light")]
    for row in table:
        turbulence = "" if row["environment.wind.turbulence"] == "none" else "light"
        cell = [result for result in rows if result["controller.preset"] ==
                row["controller.preset"] and result["environment.wind.turbulence"] == turbulence]
        assert row["runs"] == str(len(cell)) == "3"
        for status in ("completed", "crashed"):
            share = 100 * sum(result["status"] == status for result in cell) / len(cell)
            assert row[f"{status} %"] == f"{share:.1f}"
        for column, (source, q) in PERCENTILE_COLUMNS.items():
            values = _numbers(cell, source)
            assert len(values) == 3
            assert row[column] == f"{np.percentile(values, q):.4g}", column
        assert row["saturated fraction"] == f"{np.mean(_numbers(cell, 'saturated_fraction')):.4g}"
    assert any(row["saturated fraction"] != "0" for row in table)  # a mean of some weight
    # the cells differ, so a figure taken over the whole sweep would not match every row
    assert len({row["RMS cross-track p50 [m]"] for row in table}) == 4
    assert "numpy's `percentile` (linear)" in report
    figure = out / "cells.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "![cells.png](cells.png)" in report
    # cells.png is linked under the table, the histograms of the whole sweep still at the end
    assert report.index("![cells.png](cells.png)") > report.index("## By grid cell")
    assert (out / "rms_cross_track_m.png").exists()
    assert "![rms_cross_track_m.png](rms_cross_track_m.png)" in report


def test_a_cell_whose_every_run_is_invalid_keeps_its_row(tmp_path: Path) -> None:
    no_hurdles = "\n".join(line for line in MINI.splitlines()
                           if not line.startswith(("hurdles", "avoidance"))) + "\n"
    path = _write(tmp_path, "scenario: mini.yaml\nruns: 2\n"
                            "grid: {vehicle.mass: [0.468, -1.0]}\n", no_hurdles)
    out = tmp_path / "out"
    rows = read_results(run_sweep(path, out))
    assert [row["status"] for row in rows] == ["completed", "completed", "invalid", "invalid"]
    report = (out / "report.md").read_text(encoding="utf-8")
    table = cell_table(report)
    assert [row["vehicle.mass"] for row in table] == ["0.468", "-1.0"]
    assert "min clearance p1 [m]" not in table[0]  # no hurdles, no clearance
    invalid = table[1]
    assert (invalid["runs"], invalid["completed %"], invalid["crashed %"]) == ("2", "0.0", "0.0")
    assert all(invalid[column] == "–" for column in (*PERCENTILE_COLUMNS, "saturated fraction")
               if column != "min clearance p1 [m]")
    assert table[0]["completed %"] == "100.0" and table[0]["RMS cross-track p50 [m]"] != "–"
    assert (out / "cells.png").exists() and "![cells.png](cells.png)" in report


def test_the_cells_figure_widens_with_the_cells_up_to_a_limit(tmp_path: Path) -> None:
    widths = [cells_figure_width(count) for count in (1, 4, 20, 40, 200)]
    assert widths == sorted(widths) and widths[2] > widths[1]
    assert widths[-1] == CELLS_FIGURE_MAX_WIDTH_IN
    pixels = []
    for count in (4, 40):
        cells = [((f"kp {k}", "a long value that is cut short"),
                  [{"rms_cross_track_m": str(0.1 + 0.01 * k + 0.001 * j), "min_clearance_m": ""}
                   for j in range(3)]) for k in range(count)]
        folder = tmp_path / str(count)
        folder.mkdir()
        rows = [row for _, cell_rows in cells for row in cell_rows]
        assert sweep_figures(rows, folder, cells=cells, cell_paths=["a", "b"])[0] == "cells.png"
        header = (folder / "cells.png").read_bytes()[16:24]  # the PNG's IHDR: width, height
        pixels.append(int.from_bytes(header[:4], "big"))
    assert pixels[1] > pixels[0]
    assert pixels[1] <= CELLS_FIGURE_MAX_WIDTH_IN * 120 + 1  # at save_figure's 120 dpi


def test_a_grid_folder_begun_before_the_draws_were_paired_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: mini.yaml\nruns: 1\n"
                            "vary: {vehicle.mass: {normal: {mean: 0.468, std: 0.02}}}\n"
                            "grid: {guidance.cruise_speed: [1.0, 1.5]}\n")
    out = tmp_path / "out"
    results = run_sweep(path, out)
    stamp = json.loads((out / "sweep.json").read_text())
    assert stamp["draws"] == "paired by replicate"
    del stamp["draws"]  # as sweep.json was written when every run drew its own
    (out / "sweep.json").write_text(json.dumps(stamp))
    before = results.read_bytes()
    with pytest.raises(qp.InputError, match=r"drawn another way \(each run its own draws, not "
                                            r"paired by replicate"):
        run_sweep(path, out)
    assert results.read_bytes() == before
    run_sweep(path, out, force=True)
    # without a grid both ways draw alike: such a folder is resumed
    plain = _write(tmp_path, "scenario: mini.yaml\nruns: 1\n")
    run_sweep(plain, tmp_path / "plain")
    stamp = json.loads((tmp_path / "plain" / "sweep.json").read_text())
    del stamp["draws"]
    (tmp_path / "plain" / "sweep.json").write_text(json.dumps(stamp))
    run_sweep(plain, tmp_path / "plain")
