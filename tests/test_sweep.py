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

import quadpilot as qp
from quadpilot.sweep import SweepProgress, load_sweep, read_results, run_sweep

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
    assert len({row["vehicle.mass"] for row in one}) == 6  # every run drew its own
    assert [row["guidance.cruise_speed"] for row in one] == ["1.0"] * 3 + ["1.5"] * 3
    assert all(row["status"] == "completed" and row["collided"] == "False" for row in one)
    folder = tmp_path / "one"
    assert (folder / "report.md").read_text().startswith("# Sweep of mini.yaml: 6 runs")
    assert (folder / "results.parquet").stat().st_size > 0
    assert (folder / "min_clearance_m.png").exists()


def test_resuming_runs_only_what_is_missing(tmp_path: Path) -> None:
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    results = run_sweep(path, out)
    lines = results.read_text().splitlines()
    results.write_text("\n".join(lines[:-2]) + "\n")  # as if interrupted before two runs
    new: list[int] = []
    run_sweep(path, out, progress=lambda state: new.append(state.done))
    assert len(new) == 2
    rows = read_results(results)
    assert sorted(int(row["run"]) for row in rows) == list(range(6))
    # a different sweep in the same folder is refused, not mixed in
    other = write_sweep(tmp_path, runs=2)
    with pytest.raises(qp.InputError, match="different sweep"):
        run_sweep(other, out)
    run_sweep(other, out, force=True)
    assert len(read_results(results)) == 4


def test_impossible_draws_are_recorded_and_do_not_stop_the_sweep(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, runs=2, extra="  vehicle.inertia: {choice: [[1, 1, 5]]}")
    rows = read_results(run_sweep(path, tmp_path / "out"))
    assert len(rows) == 4
    assert all(row["status"] == "invalid" and "not a rigid body" in row["error"]
               for row in rows)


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
