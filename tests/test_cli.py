"""The command line, run as a user would: in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadpilot as qp
import quadpilot.flight


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "quadpilot", *args]
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300, env=env)


def test_open_loop_hovers_and_writes_the_log(tmp_path: Path) -> None:
    result = run("open-loop", "--duration", "2", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    path = tmp_path / "quadpilot-out" / "open-loop" / "flight.csv"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (2001, 18)
    assert np.abs(data[:, 4] - 10.0).max() < 1e-9  # hovering at the default 10 m
    assert "wrote" in result.stdout


def test_open_loop_with_rotor_speeds_and_parquet(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    result = run("open-loop", "--duration", "1", "--rotor-speeds", "623,620.6,618,620.6",
                 "--out", "run", "--parquet", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = np.loadtxt(tmp_path / "run" / "flight.csv", delimiter=",", skiprows=1)
    assert data[-1, 12] > 0.0  # front rotor faster: nose up
    assert (tmp_path / "run" / "flight.parquet").stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rotor-speeds", "1,2,3"], "--rotor-speeds: expected four numbers"),
        (["--rotor-speeds", "a,b,c,d"], "--rotor-speeds: 'a,b,c,d' is not"),
        (["--rotor-speeds", "600,-600,600,600"], "rotor_speeds[0, 1] = -600.0"),
        (["--vehicle", "x500"], "--vehicle: unknown vehicle preset 'x500'"),
        (["--atmosphere", "isa"], "--atmosphere: atmosphere: Input should be"),
        (["--duration", "-1"], "duration must be a positive"),
        (["--dt", "0"], "dt must be a positive"),
        (["--duration", "1.0005"], "whole number of steps"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    result = run("open-loop", "--out", "run", *args, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "run").exists()
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_refused_without_force(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "notes.txt").write_text("mine")
    result = run("open-loop", "--out", "run", "--duration", "0.1", cwd=tmp_path)
    assert result.returncode == 2 and "pass --force" in result.stderr
    assert (tmp_path / "run" / "notes.txt").read_text() == "mine"
    result = run("open-loop", "--out", "run", "--duration", "0.1", "--force", cwd=tmp_path)
    assert result.returncode == 0
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["flight.csv"]


def test_diverging_flight_writes_the_log_and_fails(tmp_path: Path) -> None:
    hover = qp.Vehicle.preset("luukkonen2011").hover_rotor_speed()
    speeds = f"{1.2 * hover},{hover},{0.8 * hover},{hover}"
    result = run("open-loop", "--out", "run", "--rotor-speeds", speeds, cwd=tmp_path)
    assert result.returncode == 1
    assert "flight diverged at t = " in result.stderr and "Traceback" not in result.stderr
    data = np.loadtxt(tmp_path / "run" / "flight.csv", delimiter=",", skiprows=1)
    assert 10 < len(data) < 10001
    assert np.all(np.isfinite(data))


def test_version_and_vehicles(tmp_path: Path) -> None:
    assert run("--version", cwd=tmp_path).stdout.strip() == f"quadpilot {qp.__version__}"
    listing = run("vehicles", cwd=tmp_path)
    assert listing.returncode == 0
    assert "luukkonen2011" in listing.stdout and "crazyflie2" in listing.stdout


STEP_COLUMNS = ["x_ref", "y_ref", "altitude_ref", "roll_ref", "pitch_ref", "yaw_ref",
                "u1", "u2", "u3", "u4", "saturated"]


@pytest.mark.parametrize(("axis", "extra"), [("x", []), ("roll", ["--ideal"])])
def test_step_writes_log_metrics_and_figure(tmp_path: Path, axis: str, extra: list[str]) -> None:
    import json

    result = run("step", axis, "--out", "run", *extra, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "settling (2 %)" in result.stdout
    with open(tmp_path / "run" / "flight.csv", encoding="utf-8") as handle:
        header = handle.readline().strip().split(",")
    assert header[:18] == list(qp.flight.CORE_COLUMNS)
    assert all(column in header for column in STEP_COLUMNS)
    summary = json.loads((tmp_path / "run" / "step.json").read_text())
    assert summary["axis"] == axis and summary["status"] == "completed"
    assert summary["ideal"] == bool(extra)
    for key in ("rise_time_s", "overshoot_percent", "settling_time_s", "steady_state_error"):
        assert isinstance(summary[key], float)
    assert summary["settling_time_s"] < 5.0
    assert (tmp_path / "run" / "step.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_step_default_folder_and_saturation(tmp_path: Path) -> None:
    import json

    result = run("step", "roll", cwd=tmp_path)  # a unit roll step needs more than the rotors give
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "quadpilot-out" / "step-roll" / "step.json").read_text())
    assert summary["saturated_fraction"] > 0.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["step", "spin"], "'spin' is not one of"),
        (["step", "x", "--size", "abc"], "Invalid value for '--size'"),
        (["step", "x", "--size", "0"], "step size must be a finite, non-zero number"),
        (["flyy"], "No such command 'flyy'"),
        (["open-loop", "--bogus"], "No such option: --bogus"),
    ],
)
def test_usage_errors_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr, result.stderr
    assert list(tmp_path.iterdir()) == []
