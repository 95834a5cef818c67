"""Sweeps on a real Dask cluster, started the way docs/cluster.md tells a user to: a
``dask scheduler`` process and two ``dask worker`` processes on this machine, each in its own
process group, and ``quadpilot sweep --scheduler ADDRESS`` in a subprocess.  The rows are the
local engine's, the same command again has nothing to do, the workers write nothing, and a
worker killed in mid-sweep loses no run.

The first flight in a fresh process compiles numba's kernels unless the compile cache is warm,
so the scenario is flown once here before any worker starts (the cache is shared, beside the
sources)."""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import pytest

import quadpilot as qp
from quadpilot.sweep import read_results

DASK = Path(sys.executable).with_name("dask")  # the `dask` command of this environment

pytestmark = [
    pytest.mark.skipif(importlib.util.find_spec("dask") is None
                       or importlib.util.find_spec("distributed") is None,
                       reason="needs Dask distributed: pip install 'quadpilot[dask]'"),
    pytest.mark.skipif(not DASK.exists(), reason=f"no `dask` command beside {sys.executable}"),
    pytest.mark.skipif(not hasattr(os, "killpg"), reason="stops the cluster by process group"),
]

HOP = textwrap.dedent(
    """\
    name: hop
    waypoints: [[0, 0, 2]]
    simulation: {time_limit: 8}
    """
)
# A longer flight (12 s of flight to a second waypoint), for a sweep that lasts long enough to
# lose a worker in the middle of it.
HOP_AND_LEG = textwrap.dedent(
    """\
    name: hop-and-leg
    waypoints: [[0, 0, 2], [6, 0, 2]]
    simulation: {time_limit: 20}
    """
)
SWEEP = textwrap.dedent(
    """\
    scenario: {scenario}
    runs: {runs}
    seed: 5
    vary:
      vehicle.mass: {{normal: {{mean: 0.468, std: 0.02}}}}
      start: {{uniform: {{low: [-0.3, -0.3, 0], high: [0.3, 0.3, 0]}}}}
    """
)
WORKERS = 2
TIMEOUT = 120  # s, for any one step; the whole file takes 40-55 s on two busy cores


def write_sweep(folder: Path, scenario: str, runs: int) -> Path:
    """A sweep file of ``runs`` runs of ``scenario`` (YAML text), beside it."""
    (folder / "scenario.yaml").write_text(scenario, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(SWEEP.format(scenario="scenario.yaml", runs=runs), encoding="utf-8")
    return path


def environment(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), **extra}


def start_sweep(*args: str | Path, cwd: Path) -> subprocess.Popen[str]:
    """``quadpilot sweep ARGS`` as a user types it, in a process group of its own."""
    return subprocess.Popen([sys.executable, "-m", "quadpilot", "sweep", *map(str, args)],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=environment(), start_new_session=True)


def finish(*sweeps: subprocess.Popen[str]) -> list[subprocess.CompletedProcess[str]]:
    """Wait for each of ``sweeps`` to end; on a failure none is left running."""
    try:
        return [subprocess.CompletedProcess(sweep.args, sweep.returncode, *outputs)
                for sweep in sweeps for outputs in [sweep.communicate(timeout=TIMEOUT)]]
    finally:
        for sweep in sweeps:
            kill_group(sweep)
            sweep.wait()


def quadpilot_sweep(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``quadpilot sweep ARGS`` to its end."""
    return finish(start_sweep(*args, cwd=cwd))[0]


def rows_in(path: Path) -> list[dict[str, str]]:
    """The rows of a results file in the order they were written."""
    with open(path, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))


def without_wall_time(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{key: value for key, value in row.items() if key != "wall_time_s"} for row in rows]


def left_in_group(group: int) -> list[int]:
    """The processes of process group ``group`` still running (a zombie is not)."""
    proc = Path("/proc")
    if not proc.exists():
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return []
        return [group]
    left = []
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        state, _parent, process_group = stat.rsplit(")", 1)[1].split()[:3]
        if int(process_group) == group and state != "Z":
            left.append(int(entry.name))
    return left


def kill_group(process: subprocess.Popen[Any]) -> None:
    """SIGKILL the process group that ``process`` leads, if it has a process left: while it does,
    its number names no other group."""
    if process.poll() is None or left_in_group(process.pid):
        with contextlib.suppress(ProcessLookupError):  # gone in the meantime
            os.killpg(process.pid, signal.SIGKILL)


@dataclass
class Cluster:
    """A scheduler and its workers, each a process group of its own (a nanny and its worker)."""

    address: str
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]
    worker_folder: Path  # the workers' working directory
    logs: Path
    files: list[IO[bytes]] = field(default_factory=list)

    def log_text(self) -> str:
        return "\n".join(f"--- {path.name}\n{path.read_text(errors='replace')[-3000:]}"
                         for path in sorted(self.logs.iterdir()))


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Fly once here, so that the compile cache is warm before a worker flies (a cold first
    flight compiles for 10 to 30 s, in every worker at once)."""
    folder = tmp_path_factory.mktemp("warm")
    (folder / "hop.yaml").write_text(HOP, encoding="utf-8")
    assert qp.fly(folder / "hop.yaml").status == "completed"


@pytest.fixture
def cluster(tmp_path_factory: pytest.TempPathFactory, warm_cache: None) -> Iterator[Cluster]:
    """A scheduler on a free port of 127.0.0.1 and two single-threaded workers, started as
    docs/cluster.md starts them; every process group is killed at the end, and checked gone."""
    from distributed import Client

    folder = tmp_path_factory.mktemp("cluster")
    logs, worker_folder = folder / "logs", folder / "worker-cwd"
    logs.mkdir()
    worker_folder.mkdir()
    files: list[IO[bytes]] = []
    started: list[subprocess.Popen[bytes]] = []

    def start(name: str, *args: str | Path, cwd: Path, **extra: str) -> subprocess.Popen[bytes]:
        log = open(logs / f"{name}.log", "wb")  # noqa: SIM115 (closed at the end)
        files.append(log)
        process = subprocess.Popen([str(DASK), *map(str, args)], cwd=cwd, stdout=log,
                                   stderr=subprocess.STDOUT, env=environment(**extra),
                                   start_new_session=True)  # a process group of its own
        started.append(process)
        return process

    scheduler_file = folder / "scheduler.json"
    try:
        scheduler = start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0",
                          "--scheduler-file", scheduler_file,
                          "--dashboard-address", "127.0.0.1:0", cwd=folder,
                          DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION="1.0",
                          DASK_TEMPORARY_DIRECTORY=str(folder / "dask-scratch"))
        deadline = time.monotonic() + TIMEOUT
        address = None
        while address is None:
            try:
                address = json.loads(scheduler_file.read_text())["address"]
            except (OSError, ValueError, KeyError):  # not written yet, or not whole
                assert scheduler.poll() is None and time.monotonic() < deadline, (
                    "the scheduler did not write its address:\n"
                    + (logs / "scheduler.log").read_text(errors="replace"))
                time.sleep(0.05)
        workers = [start(f"worker-{number}", "worker", address, "--nthreads", "1",
                         "--name", f"worker-{number}", "--host", "127.0.0.1", "--no-dashboard",
                         "--local-directory", folder / "dask-scratch", cwd=worker_folder)
                   for number in range(WORKERS)]
        the_cluster = Cluster(address, scheduler, workers, worker_folder, logs, files)
        with Client(address, timeout=30) as client:  # type: ignore[no-untyped-call]
            try:
                client.wait_for_workers(WORKERS, timeout=TIMEOUT)
            except TimeoutError:
                pytest.fail("the workers did not join:\n" + the_cluster.log_text())
        yield the_cluster
    finally:
        for process in started:
            kill_group(process)
        for process in started:
            process.wait(timeout=30)
        for log in files:
            log.close()
        deadline = time.monotonic() + 30
        left = [pid for process in started for pid in left_in_group(process.pid)]
        while left and time.monotonic() < deadline:
            time.sleep(0.1)
            left = [pid for process in started for pid in left_in_group(process.pid)]
        assert not left, f"cluster processes left running: {left}"


def test_a_sweep_on_a_cluster_records_the_local_rows_and_resumes(tmp_path: Path,
                                                                 cluster: Cluster) -> None:
    sweep = write_sweep(tmp_path, HOP, runs=6)
    local, flown = finish(  # side by side, to save the time of one start
        start_sweep(sweep, "--out", "local", "--workers", "1", cwd=tmp_path),
        start_sweep(sweep, "--out", "cluster", "--scheduler", cluster.address, cwd=tmp_path))
    assert local.returncode == 0, local.stderr
    assert flown.returncode == 0, flown.stderr + cluster.log_text()
    assert "(6 new runs, 0 did not succeed)" in flown.stdout
    results = tmp_path / "cluster" / "results.csv"
    assert sorted(int(row["run"]) for row in rows_in(results)) == list(range(6))  # each once
    on_cluster, here = read_results(results), read_results(tmp_path / "local" / "results.csv")
    assert [(row["status"], row["flight_time_s"], row["rms_cross_track_m"])
            for row in on_cluster] == [(row["status"], row["flight_time_s"],
                                        row["rms_cross_track_m"]) for row in here]
    assert without_wall_time(on_cluster) == without_wall_time(here)  # every other column too
    assert all(row["status"] == "completed" for row in on_cluster)
    # the same command again: nothing to do, the file as it was
    before = results.read_bytes()
    again = quadpilot_sweep(sweep, "--out", "cluster", "--scheduler", cluster.address,
                            cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "(0 new runs, 0 did not succeed)" in again.stdout
    assert results.read_bytes() == before
    assert list(cluster.worker_folder.iterdir()) == []  # the workers wrote nothing


def test_a_worker_killed_in_mid_sweep_loses_no_run(tmp_path: Path, cluster: Cluster) -> None:
    runs = 40
    sweep = write_sweep(tmp_path, HOP_AND_LEG, runs=runs)
    results = tmp_path / "out" / "results.csv"
    process = start_sweep(sweep, "--out", "out", "--scheduler", cluster.address, cwd=tmp_path)

    def recorded() -> int:
        return results.read_bytes().count(b"\r\n") - 1 if results.exists() else 0

    victim = cluster.workers[0]
    killed_at: int | None = None
    deadline = time.monotonic() + TIMEOUT
    while killed_at is None and process.poll() is None and time.monotonic() < deadline:
        if recorded() >= 3:
            os.killpg(victim.pid, signal.SIGKILL)  # the nanny and its worker, unwarned
            killed_at = recorded()
        time.sleep(0.01)
    (flown,) = finish(process)
    assert killed_at is not None and killed_at < runs, "the sweep ended before a worker died"
    assert victim.wait(timeout=30) == -signal.SIGKILL
    assert flown.returncode == 0, flown.stderr + cluster.log_text()
    rows = rows_in(results)
    assert sorted(int(row["run"]) for row in rows) == list(range(runs))  # each once
    for row in rows:
        assert row["status"] == "completed" or (row["status"] == "error" and row["error"]), row
    assert cluster.scheduler.poll() is None and cluster.workers[1].poll() is None
