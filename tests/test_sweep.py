"""Sweeps: reproducible draws, results kept as runs finish, resuming, dying workers, Dask."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

import quadpilot as qp
from quadpilot.aerodynamics import Aerodynamics
from quadpilot.cli import app
from quadpilot.sweep import (
    SUMMARY_FIELDS,
    SweepProgress,
    _cell,
    _columns,
    _existing,
    batches,
    draw_run,
    load_sweep,
    read_results,
    run_batch,
    run_one,
    run_sweep,
)
from quadpilot.wind import run_seed

MINI = textwrap.dedent(
    """\
    name: mini
    waypoints: [[0, 0, 2], [3, 0, 2]]
    hurdles: [{name: post, vertices: [[1.4, -0.2], [1.6, -0.2], [1.6, 0.2], [1.4, 0.2]]}]
    avoidance: {clearance: 0.5}
    guidance: {final_hover: 0.5}
    """
)
SWEEP = textwrap.dedent(
    """\
    scenario: mini.yaml
    runs: {runs}
    seed: 3
    vary:
      vehicle.mass: {{normal: {{mean: 0.468, std: 0.02}}}}
      start: {{uniform: {{low: [-0.3, -0.3, 0], high: [0.3, 0.3, 0]}}}}
      hurdles.0.vertices: {{offset: {{uniform: {{low: [-0.1, -0.1], high: [0.1, 0.1]}}}}}}
      controller.position.kp: {{choice: [0.5, 0.586]}}
    {extra}
    grid:
      guidance.cruise_speed: [1.0, 1.5]
    """
)


def write_sweep(folder: Path, runs: int = 3, extra: str = "") -> Path:
    (folder / "mini.yaml").write_text(MINI, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(SWEEP.format(runs=runs, extra=extra), encoding="utf-8")
    return path


def comparable(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{key: value for key, value in row.items() if key != "wall_time_s"} for row in rows]


def test_draws_depend_only_on_seed_and_run(tmp_path: Path) -> None:
    path = write_sweep(tmp_path)
    one = read_results(run_sweep(path, tmp_path / "one", workers=1))
    two = read_results(run_sweep(path, tmp_path / "two", workers=2))
    assert [int(row["run"]) for row in one] == list(range(6))
    assert comparable(one) == comparable(two)
    assert len({row["vehicle.mass"] for row in one}) == 3  # every replicate drew its own ...
    for column in ("vehicle.mass", "start", "controller.position.kp"):  # ... in both cells
        assert [row[column] for row in one[:3]] == [row[column] for row in one[3:]], column
    assert [row["guidance.cruise_speed"] for row in one] == ["1.0"] * 3 + ["1.5"] * 3
    assert all(row["status"] == "completed" and row["collided"] == "False" for row in one)
    folder = tmp_path / "one"
    assert (folder / "report.md").read_text().startswith("# Sweep of mini.yaml: 6 runs")
    assert (folder / "results.parquet").stat().st_size > 0
    assert (folder / "min_clearance_m.png").exists()


def test_resuming_runs_only_what_is_missing(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    results = run_sweep(path, out)
    lines = results.read_text().splitlines()
    results.write_text("\n".join(lines[:-2]) + "\n")  # as if interrupted before two runs
    seen: list[tuple[int, int, int]] = []
    run_sweep(path, out, progress=lambda state: seen.append((state.done, state.resumed,
                                                             state.new)))
    assert seen == [(4, 4, 0), (5, 4, 1), (6, 4, 2)]  # told first what was there, then each run
    rows = read_results(results)
    assert sorted(int(row["run"]) for row in rows) == list(range(6))
    # so are the results of another quadpilot version
    before = results.read_bytes()
    monkeypatch.setattr(qp, "__version__", "0.0.1")
    with pytest.raises(qp.InputError, match=r"holds results of quadpilot .*not of this "
                                            r"quadpilot 0\.0\.1"):
        run_sweep(path, out)
    monkeypatch.undo()
    assert results.read_bytes() == before
    # a different sweep in the same folder is refused, not mixed in
    other = write_sweep(tmp_path, runs=2)
    with pytest.raises(qp.InputError, match="different sweep"):
        run_sweep(other, out)
    run_sweep(other, out, force=True)
    assert len(read_results(results)) == 4


def test_impossible_draws_are_recorded_and_do_not_stop_the_sweep(tmp_path: Path) -> None:
    # a yaw moment above the sum of the other two is no rigid body's: replicate 1 draws one
    # (seed 3), so runs 1 and 3 (replicate 1 of both grid cells) are invalid
    path = write_sweep(tmp_path, runs=2, extra="  vehicle.inertia: {uniform: {low: [4.856e-3, "
                       "4.856e-3, 0.008], high: [4.856e-3, 4.856e-3, 0.012]}}")
    rows = read_results(run_sweep(path, tmp_path / "out"))
    assert len(rows) == 4
    invalid = [row for row in rows if row["status"] == "invalid"]
    assert [row["run"] for row in invalid] == ["1", "3"]
    assert all("not a rigid body" in row["error"] for row in invalid)
    # a first run that draws badly by chance does not stop a sweep whose later runs are valid
    path = write_sweep(tmp_path, runs=8, extra="  vehicle.inertia: {choice: [[1, 1, 5], "
                                               "[4.856e-3, 4.856e-3, 8.801e-3]]}")
    load_sweep(path)  # runs 0-6 draw the impossible body, run 7 the paper's


def test_a_sweep_whose_every_run_is_invalid_fails(tmp_path: Path) -> None:
    # every draw is refused before anything is written ...
    path = write_sweep(tmp_path, runs=2, extra="  vehicle.inertia: {choice: [[1, 1, 5]]}")
    with pytest.raises(qp.InputError, match=r"no run is a valid scenario \(runs 0-3 checked\); "
                                            "run 0: vehicle: .*not a rigid body"):
        run_sweep(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    # ... and a sweep whose every run is refused at take-off (the goal too near the post) fails
    path.write_text(path.read_text().replace("  vehicle.inertia: {choice: [[1, 1, 5]]}",
                                             "  waypoints.1: {choice: [[1.5, 0.5, 2]]}"))
    with pytest.raises(qp.InputError, match=r"every run is invalid \(see .*results\.csv\); "
                                            r"run 0: mini: waypoint 1 .* within the clearance"):
        run_sweep(path, tmp_path / "out")
    rows = read_results(tmp_path / "out" / "results.csv")
    assert len(rows) == 4 and all("within the clearance" in row["error"] for row in rows)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("scenario: paper-square\n", "runs: required, but missing"),
        ("scenario: paper-square\nruns: 2\nwind: 1\n", "wind: unknown field"),
        ("scenario: paper-square\nruns: 2\nvary: {guidance.speed: {choice: [1]}}\n",
         "path 'guidance.speed' is not a scenario field"),
        ("scenario: paper-square\nruns: 2\nvary: {waypoints.9.0: {choice: [1]}}\n",
         "there is no 9 there"),
        ("scenario: paper-square\nruns: 2\nvary: {start: {uniform: {low: 1, high: 0}}}\n",
         "low ≤ high"),
        ("scenario: paper-square\nruns: 2\nvary: {start: {}}\n", "exactly one of"),
        ("scenario: nowhere.yaml\nruns: 2\n", "no such file"),
        ("scenario: paper-square\nruns: 20\nvary: {vehicle.mas: {normal: {mean: 0.5, std: 0}}}\n",
         "vary/grid path 'vehicle.mas' is not a scenario field"),
        ("scenario: paper-square\nruns: 1\nvary: {start: {uniform: {low: [0, 0], high: [1, 1]}}}"
         "\n", "no run is a valid scenario (run 0 checked); run 0: start: "),
        ("scenario: paper-square\nruns: 2\nvary: {controller.position.kp: {choice: [0.5]}}\n"
         "grid: {controller.preset: [paper, pid]}\n", "vary/grid path 'controller.position.kp' "
         "is not a field of the scenario of grid cell controller.preset: pid"),
    ],
)
def test_bad_sweep_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(qp.InputError) as error:
        load_sweep(path)
    assert message in str(error.value) and "\n" not in str(error.value)


def _workers_of(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        parent = next(line for line in status.splitlines() if line.startswith("PPid:"))
        if int(parent.split()[1]) == pid and "spawn_main" in command:
            found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc").exists(), reason="finds the workers through /proc")
def test_a_killed_worker_loses_no_run(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=8)
    out = tmp_path / "out"
    sweep = subprocess.Popen(
        [sys.executable, "-m", "quadpilot", "sweep", str(path), "--out", str(out),
         "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "results.csv"
    deadline = time.monotonic() + 120
    killed = False
    while time.monotonic() < deadline and sweep.poll() is None:
        rows = len(results.read_text().splitlines()) - 1 if results.exists() else 0
        workers = _workers_of(sweep.pid)
        if rows >= 2 and workers:
            os.kill(workers[0], signal.SIGKILL)
            killed = True
            break
        time.sleep(0.05)
    _, errors = sweep.communicate(timeout=300)
    assert killed, "the sweep ended before a worker could be killed"
    assert sweep.returncode == 0, errors
    with open(results, encoding="utf-8", newline="") as handle:
        runs = [int(row["run"]) for row in csv.DictReader(handle)]
    assert sorted(runs) == list(range(16))


def test_dask_local_cluster_gives_the_same_rows(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    path = write_sweep(tmp_path, runs=2)
    local = read_results(run_sweep(path, tmp_path / "local"))
    counted: list[SweepProgress] = []
    on_dask = read_results(run_sweep(path, tmp_path / "dask", dask=True, workers=2,
                                     progress=counted.append))
    assert comparable(local) == comparable(on_dask)
    assert counted[-1].done == 4


def _records(path: Path) -> list[list[str]]:
    with open(path, encoding="utf-8", newline="") as handle:
        return list(csv.reader(handle))


def test_a_torn_last_row_is_cut_off_before_resuming(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=2)
    out = tmp_path / "out"
    results = run_sweep(path, out)
    whole = results.read_bytes()
    header, *rows = _records(results)
    rows_text = whole.split(b"\r\n")
    assert len(rows) == 4 and rows_text[-1] == b""
    # a crash in mid-write: half of the last row, no line break
    torn = b"\r\n".join(rows_text[:-2]) + b"\r\n" + rows_text[-2][: len(rows_text[-2]) // 2]
    # and what resuming such a file did before: the next row glued to the torn one
    glued = torn + rows_text[1] + b"\r\n"
    for damaged in (torn, glued, torn[:-1] + b'"'):
        results.write_bytes(damaged)
        for _ in range(2):  # resumed twice: nothing is duplicated
            run_sweep(path, out)
            records = _records(results)
            assert records[0] == header
            assert all(len(record) == len(header) for record in records[1:])
            assert sorted(int(record[0]) for record in records[1:]) == list(range(4))
            assert {record[header.index("status")] for record in records[1:]} == {"completed"}
            assert results.read_bytes().endswith(b"\r\n")
    # a finished sweep run again leaves its results as they were, byte for byte
    finished = results.read_bytes()
    progress: list[SweepProgress] = []
    run_sweep(path, out, progress=progress.append)
    assert results.read_bytes() == finished
    assert [(state.done, state.new) for state in progress] == [(4, 0)]
    # a header cut short is no sweep's: the file starts again
    results.write_bytes(whole[:10])
    assert _existing(results, header, 4) == set() and not results.exists()
    results.write_bytes(finished)
    # results without the stamp that says whose they are are not resumed
    (out / "sweep.json").unlink()
    with pytest.raises(qp.InputError, match=r"no sweep\.json"):
        run_sweep(path, out)


def _cli(*args: str) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of the command, each line's words joined by single spaces
    (the output may be wrapped at 80 columns)."""
    result = CliRunner().invoke(app, list(args))
    def join(text: str) -> str:
        return "".join(" ".join(line.split()) + "\n" for line in text.splitlines())
    return result.exit_code, " ".join(result.stdout.split()), join(result.stderr)


def test_the_command_counts_only_the_new_runs_of_a_resumed_sweep(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=1)
    out = tmp_path / "out"
    code, stdout, _ = _cli("sweep", str(path), "--out", str(out))
    assert code == 0 and "(2 new runs" in stdout
    results = out / "results.csv"
    lines = results.read_bytes().split(b"\r\n")
    results.write_bytes(b"\r\n".join(lines[:-2]) + b"\r\n")  # the last run is missing
    code, stdout, _ = _cli("sweep", str(path), "--out", str(out))
    assert code == 0 and "(1 new run," in stdout, stdout
    code, stdout, _ = _cli("sweep", str(path), "--out", str(out))
    assert code == 0 and "(0 new runs" in stdout, stdout


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("  vehicle.mas: {normal: {mean: 0.5, std: 0.01}}",
         "vary/grid path 'vehicle.mas' is not a scenario field"),
        ("  start: {uniform: {low: [0, 0], high: [1, 1]}}",
         "no run is a valid scenario (runs 0-5 checked); run 0: start: "),
    ],
)
def test_the_command_refuses_bad_draws_up_front(tmp_path: Path, extra: str, message: str
                                                ) -> None:
    path = write_sweep(tmp_path, extra=extra)
    code, stdout, stderr = _cli("sweep", str(path), "--out", str(tmp_path / "out"))
    assert code == 2, stdout + stderr
    assert stderr.count("\n") == 1 and message in stderr
    assert not (tmp_path / "out").exists()


def test_the_command_refuses_an_output_folder_under_a_file(tmp_path: Path) -> None:
    path = write_sweep(tmp_path)
    (tmp_path / "afile").write_text("not a folder")
    for out in (tmp_path / "afile" / "sub", tmp_path / "afile"):
        code, stdout, stderr = _cli("sweep", str(path), "--out", str(out))
        assert code == 2, stdout + stderr
        assert stderr.count("\n") == 1 and "exists and is not a folder" in stderr, stderr
        assert "Traceback" not in stderr
    assert (tmp_path / "afile").read_text() == "not a folder"


def test_the_rows_have_every_column() -> None:
    assert "status" not in SUMMARY_FIELDS


# Issue 10: the wind in sweeps

WINDY = MINI.replace("guidance: {final_hover: 0.5}",
                     "guidance: {final_hover: 0.5}\n"
                     "environment: {wind: {speed: 3, turbulence: light}}")


def _windy_sweep(folder: Path, text: str, scenario: str = WINDY) -> Path:
    (folder / "windy.yaml").write_text(scenario, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text("scenario: windy.yaml\n" + textwrap.dedent(text), encoding="utf-8")
    return path


def test_run_seeds_differ_between_runs_and_sweeps_and_repeat() -> None:
    seeds = [run_seed(3, index) for index in range(1000)]
    assert len(set(seeds)) == 1000
    assert seeds == [run_seed(3, index) for index in range(1000)]
    assert not set(seeds) & {run_seed(4, index) for index in range(1000)}
    assert all(0 <= seed < 2**64 for seed in seeds)


def test_each_windy_run_gets_its_own_turbulence_seed(tmp_path: Path) -> None:
    path = _windy_sweep(tmp_path, "runs: 4\nseed: 3\n")
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    assert base["environment"]["wind"]["seed"] is None
    seeds = [draw_run(sweep, base, index)[0]["environment"]["wind"]["seed"] for index in range(4)]
    assert seeds == [run_seed(3, index) for index in range(4)]
    assert base["environment"]["wind"]["seed"] is None  # the base is left as it was
    # a wind that sets its seed flies it in every run
    seeded = _windy_sweep(tmp_path, "runs: 2\n", WINDY.replace("turbulence: light",
                                                                "turbulence: light, seed: 11"))
    sweep, scenario, _ = load_sweep(seeded)
    base = scenario.model_dump(mode="json")
    assert [draw_run(sweep, base, index)[0]["environment"]["wind"]["seed"]
            for index in range(2)] == [11, 11]
    # and a scenario in still air stays in still air
    calm = _windy_sweep(tmp_path, "runs: 2\n", MINI)
    sweep, scenario, _ = load_sweep(calm)
    assert draw_run(sweep, scenario.model_dump(mode="json"), 1)[0]["environment"]["wind"] is None


def test_vary_and_grid_reach_the_wind_and_make_a_missing_one(tmp_path: Path) -> None:
    path = _windy_sweep(tmp_path, """\
        runs: 2
        vary:
          environment.wind.speed: {uniform: {low: 2, high: 6}}
          environment.wind.from_direction: {uniform: {low: 0, high: 360}}
          vehicle.aerodynamics.body_drag: {choice: [[0.01, 0.01, 0.02]]}
        grid:
          environment.wind.turbulence: [moderate, severe]
        """, MINI)  # MINI is in still air, its vehicle the preset
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    for index in range(4):
        data, values = draw_run(sweep, base, index)
        plan = qp.Scenario.model_validate(data)
        wind = plan.environment.wind
        assert wind is not None
        assert wind.turbulence == ("moderate" if index < 2 else "severe")
        assert wind.speed == values["environment.wind.speed"]
        assert wind.from_direction == values["environment.wind.from_direction"]
        assert wind.seed == run_seed(0, index % 2)  # replicate index % runs of its cell
        aerodynamics = plan.build_vehicle().aerodynamics
        preset = qp.Vehicle.preset("luukkonen2011").aerodynamics
        assert aerodynamics is not None and preset is not None
        assert aerodynamics.body_drag == (0.01, 0.01, 0.02)
        assert aerodynamics.rotor_drag == preset.rotor_drag  # the preset's other terms stay


def test_a_windy_run_is_flown_again_alone_from_its_row(tmp_path: Path) -> None:
    path = _windy_sweep(tmp_path, "runs: 2\nseed: 5\n")
    rows = read_results(run_sweep(path, tmp_path / "out"))
    assert all(row["status"] not in ("invalid", "error") for row in rows), rows  # both flown
    assert [int(row["wind_seed"]) for row in rows] == [run_seed(5, 0), run_seed(5, 1)]
    assert rows[0]["rms_cross_track_m"] != rows[1]["rms_cross_track_m"]  # other turbulence
    alone = qp.load_scenario(tmp_path / "windy.yaml")
    assert alone.environment.wind is not None
    again = qp.fly(alone.model_copy(update={"environment": alone.environment.model_copy(
        update={"wind": alone.environment.wind.model_copy(
            update={"seed": int(rows[1]["wind_seed"])})})})).summary()
    assert rows[1]["status"] == again["status"]
    for name in ("rms_cross_track_m", "max_cross_track_m", "flight_time_s", "min_clearance_m",
                 "wind_speed_mean_mps", "wind_speed_max_mps"):
        assert rows[1][name] == str(again[name]), name
    assert float(rows[1]["wind_speed_max_mps"]) > float(rows[1]["wind_speed_mean_mps"]) > 2.0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| wind_speed_max_mps |" in report
    # no grid: no table of grid cells, no figure of them, the histograms
    assert "## By grid cell" not in report and "cells.png" not in report
    assert not (tmp_path / "out" / "cells.png").exists()
    assert "![rms_cross_track_m.png](rms_cross_track_m.png)" in report


def test_a_run_in_still_air_has_no_wind_seed(tmp_path: Path) -> None:
    rows = read_results(run_sweep(write_sweep(tmp_path, runs=1), tmp_path / "out"))
    assert all(row["wind_seed"] == "" for row in rows)
    assert all(float(row["wind_speed_max_mps"]) == 0.0 for row in rows)
    assert all(row["landed"] == "False" and row["touchdown_speed_mps"] == "" for row in rows)
    assert "wind_speed" not in (tmp_path / "out" / "report.md").read_text()


def test_a_drawn_aerodynamic_term_on_a_drag_free_vehicle_acts_alone(tmp_path: Path) -> None:
    """``aerodynamics: null`` said the vehicle has none: a drawn term is the only one."""
    calm = MINI.replace("name: mini", "name: mini\nvehicle: {preset: luukkonen2011, "
                        "aerodynamics: null}")
    path = _windy_sweep(tmp_path, """\
        runs: 1
        vary:
          vehicle.aerodynamics.body_drag: {choice: [[0.01, 0.01, 0.02]]}
        """, calm)
    sweep, scenario, _ = load_sweep(path)
    assert scenario.build_vehicle().aerodynamics is None
    data, _ = draw_run(sweep, scenario.model_dump(mode="json"), 0)
    drawn = qp.Scenario.model_validate(data).build_vehicle().aerodynamics
    assert drawn == Aerodynamics(body_drag=(0.01, 0.01, 0.02))


def test_a_batched_run_gets_the_row_it_gets_flown_alone(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=3, extra="  environment.wind.turbulence: "
                                                 "{choice: [moderate, light]}")
    rows = read_results(run_sweep(path, tmp_path / "out", workers=1))
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    assert len(rows) == 6 and all(row["status"] not in ("error", "invalid") for row in rows)
    for row in rows:
        alone = run_one(sweep, base, int(row["run"]))
        expected = {column: _cell(alone.get(column)) for column in _columns(sweep)}
        assert comparable([row]) == comparable([expected])


def test_each_row_is_written_when_its_run_finishes_not_its_batch(tmp_path: Path) -> None:
    (tmp_path / "mini.yaml").write_text(MINI, encoding="utf-8")
    path = tmp_path / "sweep.yaml"  # run 0 flies 20 m, run 1 hops 1 m: in one batch
    path.write_text("scenario: mini.yaml\nruns: 1\ngrid:\n  waypoints.1: [[20, 0, 2], "
                    "[0, 1, 2]]\n", encoding="utf-8")
    sweep, scenario, _ = load_sweep(path)
    rows = run_batch(sweep, scenario.model_dump(mode="json"), [0, 1])
    assert next(rows)["run"] == 1  # sent back while run 0 still flies
    assert next(rows)["run"] == 0


@pytest.mark.parametrize(("runs", "workers"), [(1, 1), (7, 2), (500, 2), (5000, 8)])
def test_the_batches_hold_every_run_once_and_shrink_toward_the_end(runs: int, workers: int
                                                                    ) -> None:
    cut = batches(list(range(runs)), workers)
    assert [index for batch in cut for index in batch] == list(range(runs))
    sizes = [len(batch) for batch in cut]
    assert all(1 <= size <= 64 for size in sizes)
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1


def test_a_sweep_file_that_is_not_text_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "sweep.yaml"
    path.write_bytes(b"scenario: caf\xe9\nruns: 2\n")
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "not a text file in UTF-8" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["notanaddress", "tcp://127.0.0.1:1"])
def test_a_scheduler_that_cannot_be_reached_leaves_nothing(tmp_path: Path, address: str) -> None:
    pytest.importorskip("dask.distributed")
    path = write_sweep(tmp_path, runs=1)
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out"),
                                      "--scheduler", address])
    assert result.exit_code == 2, result.output
    assert f"--scheduler {address}: cannot connect" in result.output
    assert not (tmp_path / "out").exists()
