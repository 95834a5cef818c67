"""The benchmark scripts still run (their numbers are read by people, never asserted)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def test_speed_benchmark_runs_and_reports_every_figure() -> None:
    result = subprocess.run([sys.executable, str(BENCHMARKS / "bench_speed.py"), "--quick"],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr
    for line in ("first call, empty cache", "cache warm", "atmosphere=coesa76",
                 "atmosphere=none", "solve_ivp", "faster", "paper-square mission",
                 "`quadpilot fly` from the shell", "square-with-hurdles", "per replan",
                 "batched set-point flights", "quaternion kernel / Euler kernel, closed loop",
                 "geometric controller"):
        assert line in result.stdout


def test_sweep_benchmark_runs() -> None:
    result = subprocess.run([sys.executable, str(BENCHMARKS / "bench_sweep.py"), "--runs", "4",
                             "--cli-runs", "2"],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr
    assert "kernel-bound rate" in result.stdout and "% of the kernel-bound rate" in result.stdout
    assert "from the command line" in result.stdout


def test_env_benchmark_runs_and_reports_both_rates() -> None:
    pytest.importorskip("gymnasium")
    result = subprocess.run([sys.executable, str(BENCHMARKS / "bench_envs.py"), "--seconds",
                             "0.2", "--envs", "64"],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr
    assert "single env (gymnasium.make)" in result.stdout
    assert "vector env, N = 64" in result.stdout
