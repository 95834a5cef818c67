"""The console entry point ends the process as soon as the command is done (``_launch.run``):
with the command's exit code, its output flushed and the exit handlers run; as Python would end
it where a thread still runs or the command exits with a message."""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from quadpilot import _launch
from quadpilot.scenario import built_in_scenarios

# a script that runs the command line through ``entry`` with ``arguments``; an exit handler
# leaves a file behind, and so does Python's own ending of the process
SCRIPT = """
import atexit, sys, threading
from pathlib import Path
folder = Path(sys.argv[1])
atexit.register(lambda: (folder / "exit-handler-ran").write_text("ran"))
# called as Python ends the process itself (threading's shutdown), never by os._exit
threading._register_atexit(lambda: (folder / "ended-by-python").write_text("ended"))
entry, sys.argv = sys.argv[2], ["quadpilot", *sys.argv[3:]]
from quadpilot import _launch
getattr(_launch, entry)()
"""


def _command(tmp_path: Path, entry: str, *arguments: str) -> subprocess.CompletedProcess[str]:
    # stdout a pipe: block-buffered, so what is not flushed before the process ends is lost
    return subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path), entry, *arguments],
                          capture_output=True, text=True, timeout=300, check=False)


def test_the_output_is_flushed_and_the_exit_handlers_run(tmp_path: Path) -> None:
    result = _command(tmp_path, "run", "scenarios")
    assert result.returncode == 0, result.stderr
    listed = [line.split(":", 1)[0] for line in result.stdout.splitlines() if line]
    assert listed == list(built_in_scenarios())
    assert (tmp_path / "exit-handler-ran").read_text() == "ran"
    assert not (tmp_path / "ended-by-python").exists()  # ended before Python's own ending


def test_main_alone_is_ended_by_python(tmp_path: Path) -> None:
    """``python -m quadpilot``'s way: Python's own ending, which ``run`` skips, happens (the
    check above can fail)."""
    result = _command(tmp_path, "main", "scenarios")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "exit-handler-ran").read_text() == "ran"
    assert (tmp_path / "ended-by-python").read_text() == "ended"


def test_a_flight_through_the_console_script_writes_everything(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = _command(tmp_path, "run", "fly", "paper-square", "--out", str(out))
    assert result.returncode == 0, result.stderr
    written = sorted(path.name for path in out.iterdir())
    assert written == ["flight.csv", "scene.json", "summary.json", "time.png", "track.png",
                       "track3d.png"]
    assert result.stdout.rstrip().endswith(", ".join(written))  # the last line, whole
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert not (tmp_path / "ended-by-python").exists()


def test_a_program_that_runs_the_module_gets_control_back(tmp_path: Path) -> None:
    script = textwrap.dedent("""
        import runpy, sys
        sys.argv = ["quadpilot", "scenarios"]
        try:
            runpy.run_module("quadpilot", run_name="__main__")
        except SystemExit as stop:
            print("the program goes on after exit", stop.code)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[-1] == "the program goes on after exit 0"


def test_the_commands_exit_code_is_kept(tmp_path: Path) -> None:
    result = _command(tmp_path, "run", "fly", "no-such-scenario", "--out", str(tmp_path / "out"))
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "no-such-scenario" in result.stderr
    assert not (tmp_path / "out").exists()
    assert (tmp_path / "exit-handler-ran").exists()
    assert not (tmp_path / "ended-by-python").exists()


class _Ended(Exception):
    pass


def _ending(monkeypatch: pytest.MonkeyPatch, exit_code: object, threads: int) -> list[str]:
    """Make ``_launch.main`` exit with ``exit_code``, ``threads`` threads seem to run, and record
    what ``run`` does then (the exit handlers run, the process ended with a code)."""
    events: list[str] = []

    def main() -> None:
        raise SystemExit(exit_code)

    def end(code: int) -> None:
        events.append(f"ended {code}")
        raise _Ended

    monkeypatch.setattr(_launch, "main", main)
    monkeypatch.setattr(threading, "active_count", lambda: threads)
    monkeypatch.setattr(atexit, "_run_exitfuncs", lambda: events.append("handlers"))
    monkeypatch.setattr(os, "_exit", end)
    return events


@pytest.mark.parametrize(("exit_code", "code"), [(None, 0), (0, 0), (2, 2), (130, 130)])
def test_the_process_ends_after_the_exit_handlers(monkeypatch: pytest.MonkeyPatch,
                                                  exit_code: int | None, code: int) -> None:
    events = _ending(monkeypatch, exit_code, threads=1)
    with pytest.raises(_Ended):
        _launch.run()
    assert events == ["handlers", f"ended {code}"]


def test_a_running_thread_is_waited_for_as_python_does(monkeypatch: pytest.MonkeyPatch) -> None:
    events = _ending(monkeypatch, 3, threads=2)
    with pytest.raises(SystemExit) as stop:
        _launch.run()
    assert stop.value.code == 3 and events == []


def test_an_exit_with_a_message_is_left_to_python(monkeypatch: pytest.MonkeyPatch) -> None:
    events = _ending(monkeypatch, "quadpilot: a message", threads=1)
    with pytest.raises(SystemExit) as stop:
        _launch.run()
    assert stop.value.code == "quadpilot: a message" and events == []
