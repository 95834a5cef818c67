"""Sweeps whose workers die, scripts without a ``__main__`` guard, and Ctrl-C: each run as a user
would, in a subprocess."""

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
from test_sweep import _workers_of, write_sweep

# Runs whose final hover is 0.7 s kill the process that flies them, every time.  The spawn start
# method imports this script again in every worker, so the patch is there too.
KILLER = textwrap.dedent(
    """\
    import os
    import signal
    import sys

    import quadpilot.mission

    _start = quadpilot.mission._Run.__init__


    def start(run, scenario, **options):  # every mission, alone or in a batch, starts here
        if scenario.guidance.final_hover == 0.7:
            os.kill(os.getpid(), signal.SIGKILL)
        _start(run, scenario, **options)


    quadpilot.mission._Run.__init__ = start

    if __name__ == "__main__":
        from quadpilot.sweep import read_results, run_sweep

        on_dask = sys.argv[3] == "dask"
        if on_dask:
            import dask

            dask.config.set({"distributed.scheduler.allowed-failures": 1})
        results = run_sweep(sys.argv[1], sys.argv[2], workers=2, dask=on_dask)
        for row in read_results(results):
            print(row["run"], row["status"], row["error"], sep="|")
    """
)
TWO_HOVERS = textwrap.dedent(
    """\
    scenario: mini.yaml
    runs: 2
    grid:
      guidance.final_hover: [0.5, 0.7]
    """
)


def python(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, env=environment)


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_a_run_that_kills_its_worker_every_time_is_an_error_row(tmp_path: Path, engine: str
                                                                  ) -> None:
    if engine == "dask":
        pytest.importorskip("dask.distributed")
    write_sweep(tmp_path)  # for mini.yaml
    (tmp_path / "hovers.yaml").write_text(TWO_HOVERS, encoding="utf-8")
    (tmp_path / "killer.py").write_text(KILLER, encoding="utf-8")
    result = python("killer.py", "hovers.yaml", "out", engine, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    rows = [line.split("|") for line in result.stdout.splitlines()]
    assert [row[:2] for row in rows] == [["0", "completed"], ["1", "completed"],
                                         ["2", "error"], ["3", "error"]]
    reason = ("its worker process died on each of 3 tries (killed by SIGKILL (out of memory?))"
              if engine == "local" else "its Dask worker died on each of 2 tries (KilledWorker)")
    assert all(row[2].startswith(reason) for row in rows[2:]), rows


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_a_script_without_a_main_guard_gets_one_clear_error(tmp_path: Path, engine: str) -> None:
    if engine == "dask":
        pytest.importorskip("dask.distributed")
    write_sweep(tmp_path)
    (tmp_path / "unguarded.py").write_text(textwrap.dedent(
        f"""\
        from quadpilot.sweep import run_sweep

        run_sweep("sweep.yaml", "out", workers=2, dask={engine == "dask"})
        """), encoding="utf-8")
    result = python("unguarded.py", cwd=tmp_path)
    assert result.returncode == 1
    assert result.stderr.count("Traceback") == 1, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("quadpilot.errors.QuadpilotError: run_sweep() was called from a "
                           "script without an `if __name__ == \"__main__\":` guard"), last


def test_workers_that_cannot_start_stop_the_sweep_with_one_error(tmp_path: Path) -> None:
    write_sweep(tmp_path)
    (tmp_path / "failing.py").write_text(textwrap.dedent(
        """\
        import sys

        if __name__ == "__mp_main__":  # a worker importing the script again
            sys.exit(3)  # as one that cannot import what it needs would

        if __name__ == "__main__":
            from quadpilot.sweep import run_sweep

            run_sweep("sweep.yaml", "out")
        """), encoding="utf-8")
    result = python("failing.py", cwd=tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines()[-1] == (
        "quadpilot.errors.QuadpilotError: the sweep's worker processes die while starting "
        "(exit code 3; see the messages above)")


def _ctrl_c_heard() -> None:
    """In the child: Ctrl-C as at a terminal, even when this test run was started in the
    background, where a shell without job control has its children ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _records_are_whole(path: Path) -> list[int]:
    """The runs in a results file, after checking that every row is whole."""
    if not path.exists():
        return []
    text = path.read_bytes()
    assert text.endswith(b"\r\n") or not text
    with open(path, encoding="utf-8", newline="") as handle:
        header, *records = list(csv.reader(handle))
    assert all(len(record) == len(header) for record in records)
    return [int(record[0]) for record in records]


@pytest.mark.skipif(not hasattr(os, "killpg") or not Path("/proc").exists(),
                    reason="sends Ctrl-C to a process group; finds the workers through /proc")
@pytest.mark.parametrize("when", ["while the workers start", "after the first run"])
def test_ctrl_c_stops_the_sweep_quietly_and_keeps_the_runs(tmp_path: Path, when: str) -> None:
    # runs that hover a while, so that Ctrl-C comes in mid-sweep (a few seconds of flying)
    path = write_sweep(tmp_path, runs=8, extra="  guidance.final_hover: {choice: [150.0]}")
    out = tmp_path / "out"
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    sweep = subprocess.Popen(
        [sys.executable, "-m", "quadpilot", "sweep", str(path), "--out", str(out), "--workers",
         "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment,
        start_new_session=True,  # its own process group, as a shell gives a command
        preexec_fn=_ctrl_c_heard)

    def started() -> bool:
        if when == "while the workers start":  # importing numpy, numba, quadpilot
            return len(_workers_of(sweep.pid)) == 2
        results = out / "results.csv"
        return results.exists() and results.read_bytes().count(b"\r\n") >= 2

    deadline = time.monotonic() + 120
    while not started() and sweep.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    os.killpg(sweep.pid, signal.SIGINT)  # what Ctrl-C at a terminal does
    _, errors = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, errors
    assert "Traceback" not in errors and "KeyboardInterrupt" not in errors, errors
    runs = _records_are_whole(out / "results.csv")
    assert len(runs) == len(set(runs)) < 16
    assert errors == (f"quadpilot: interrupted: {len(runs)} runs are kept in {out}/results.csv; "
                      "the same command resumes\n")


BLOCKED_IN_WORKER = textwrap.dedent(
    """\
    import multiprocessing
    import signal
    import sys

    from quadpilot.sweep import _sigint_blocked


    def report(connection):
        connection.send(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))


    if __name__ == "__main__":
        context = multiprocessing.get_context("spawn")
        answers = []
        for _ in range(2):  # the first start also starts multiprocessing's resource tracker
            ours, theirs = context.Pipe()
            with _sigint_blocked(starting_processes=True):
                process = context.Process(target=report, args=(theirs,))
                process.start()
            answers.append(ours.recv())
            process.join()
        print(answers)
    """)


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
def test_every_worker_starts_with_ctrl_c_held_back_even_the_first(tmp_path: Path) -> None:
    """Ctrl-C at the terminal reaches every process of the group: a worker still importing
    Python when it comes would die with a traceback, so each starts with SIGINT blocked.  (The
    resource tracker, started with the first worker, once unblocked it for that worker.)"""
    script = tmp_path / "blocked.py"
    script.write_text(BLOCKED_IN_WORKER)
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            env=environment, timeout=120, check=True)
    assert result.stdout.strip() == "[True, True]", result.stderr
