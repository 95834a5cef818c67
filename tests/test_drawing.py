"""The mission figures drawn in forked processes while ``quadpilot fly`` writes the log: the same
figures as drawn here, failures told in order, a dead drawing process made good, a stop that
leaves no half-written file and no process behind."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import quadpilot.drawing
import quadpilot.plots
from quadpilot.drawing import FigureProcesses
from quadpilot.io import atomic_write
from quadpilot.mission import Mission, fly
from quadpilot.scenario import parse_scenario

pytestmark = pytest.mark.skipif(not quadpilot.drawing.can_fork(), reason="draws in forks on Linux")

HURDLE = (
    "start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [10, 0, 2]]\n"
    "hurdles: [{name: box, vertices: [[4, -1], [6, -1], [6, 1], [4, 1]]}]\n"
    "guidance: {final_hover: 0.5}\n"
)
NAMES = ["track.png", "time.png", "track3d.png", "avoidance.png"]


@pytest.fixture(scope="module")
def mission() -> Mission:
    flown = fly(parse_scenario(HURDLE, "box"))
    assert flown.status == "completed"
    return flown


def _draw(mission: Mission, folder: Path) -> list[str]:
    with FigureProcesses() as figures:
        figures.draw(mission, folder)
        return figures.result()


def _in_drawing_processes(monkeypatch: pytest.MonkeyPatch, name: str,
                          action: Callable[[], object]) -> None:
    """Figure ``name`` does ``action`` first when drawn in a drawing process (not when drawn
    here), then is drawn as it is."""
    here = os.getpid()
    real = quadpilot.plots.MISSION_FIGURES[name]

    def draw(drawn: Mission, path: Path) -> Path:
        if os.getpid() != here:
            action()
        return Path(real(drawn, path))

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, name, draw)


def _leftovers(folder: Path) -> list[str]:
    return sorted(path.name for path in folder.iterdir() if path.name.startswith("."))


def test_the_forked_figures_are_those_drawn_here(mission: Mission, tmp_path: Path) -> None:
    assert quadpilot.plots.mission_figure_names(mission) == NAMES
    assert _draw(mission, tmp_path / "forked") == []
    quadpilot.plots.mission_figures(mission, tmp_path / "here")
    for name in NAMES:  # byte for byte: the same figure, drawn from the same thinned log
        assert (tmp_path / "forked" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()
    assert _leftovers(tmp_path / "forked") == []


def test_one_process_a_figure_draws_them_alike(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On a machine of many cores, each figure in a process of its own."""
    monkeypatch.setattr(quadpilot.drawing, "drawing_processes", lambda: 8)
    for name in NAMES:
        real = quadpilot.plots.MISSION_FIGURES.get(name)
        if real is None:
            continue

        def noted(drawn: Mission, path: Path, real: Any = real) -> Path:
            path.parent.mkdir(exist_ok=True)
            (path.parent / f"pid-{path.stem}").write_text(str(os.getpid()))
            return Path(real(drawn, path))

        monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, name, noted)
    assert _draw(mission, tmp_path / "forked") == []
    quadpilot.plots.mission_figures(mission, tmp_path / "here")
    for name in NAMES:
        assert (tmp_path / "forked" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()
    pids = {(tmp_path / "forked" / f"pid-{Path(name).stem}").read_text()
            for name in quadpilot.plots.MISSION_FIGURES}
    assert len(pids) == 3 and str(os.getpid()) not in pids  # three processes, none this one


def test_failures_in_both_halves_are_told_in_drawing_order(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken(drawn: Mission, path: Path) -> Path:
        raise RuntimeError(f"no {path.stem} today")

    # track.png and track3d.png are drawn in one process, time.png and avoidance.png in the other
    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "track3d.png", broken)
    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "time.png", broken)
    assert _draw(mission, tmp_path) == ["time.png not drawn: RuntimeError: no time today",
                                        "track3d.png not drawn: RuntimeError: no track3d today"]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["avoidance.png", "track.png"]


def test_a_drawing_process_that_dies_leaves_its_figures_to_the_command(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    _in_drawing_processes(monkeypatch, "time.png", lambda: os._exit(9))  # as a crash would
    assert _draw(mission, tmp_path) == []
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(NAMES)


def test_where_it_cannot_fork_the_figures_are_drawn_here(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(quadpilot.drawing, "can_fork", lambda: False)
    drawn_in: set[int] = set()
    real = quadpilot.plots.MISSION_FIGURES["track.png"]

    def noted(drawn: Mission, path: Path) -> Path:
        drawn_in.add(os.getpid())
        return real(drawn, path)

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "track.png", noted)
    assert _draw(mission, tmp_path) == []
    assert drawn_in == {os.getpid()}
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(NAMES)


@pytest.fixture
def slow_time_figure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """time.png made to hang once its temporary file is begun: the file that says it has begun,
    and the folder to draw into."""
    started = tmp_path / "started"
    real = quadpilot.plots.MISSION_FIGURES["time.png"]

    def slow(drawn: Mission, path: Path) -> Path:
        def write(temporary: Path) -> None:
            started.touch()
            time.sleep(60.0)  # stopped long before this ends, the temporary file half-written

        atomic_write(path, write)
        return real(drawn, path)

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "time.png", slow)
    return started, tmp_path / "out"


def test_a_stop_leaves_no_half_written_figure_and_no_process(
    mission: Mission, slow_time_figure: tuple[Path, Path],
) -> None:
    started, folder = slow_time_figure
    with FigureProcesses() as figures:
        figures.draw(mission, folder)
        while not started.exists():
            time.sleep(0.01)
        assert _leftovers(folder)  # the figure being written
        pid = figures._pid
        began = time.monotonic()
    assert time.monotonic() - began < 5.0  # stopped, not waited for
    assert pid is not None
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped: no process left behind
    assert _leftovers(folder) == [] and "time.png" not in os.listdir(folder)


def test_ctrl_c_while_waiting_stops_the_drawing(
    mission: Mission, slow_time_figure: tuple[Path, Path],
) -> None:
    started, folder = slow_time_figure

    def press_ctrl_c() -> None:
        while not started.exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)  # to the command only: the drawing ignores it

    presser = threading.Thread(target=press_ctrl_c)
    began = time.monotonic()
    with FigureProcesses() as figures:
        figures.draw(mission, folder)
        presser.start()
        with pytest.raises(KeyboardInterrupt):
            figures.result()
        assert figures._pid is None  # stopped and reaped by result()
    presser.join()
    assert time.monotonic() - began < 30.0
    assert _leftovers(folder) == [] and "time.png" not in os.listdir(folder)


def test_left_unused_the_drawing_process_ends(tmp_path: Path) -> None:
    """A scenario refused, or a flight interrupted: no mission is sent, and nothing remains."""
    with FigureProcesses() as figures:
        pid = figures._pid
    assert pid is not None
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)


def test_a_second_ctrl_c_while_stopping_is_ignored(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The stop is not cut short: the command goes on to keep its log (its folder swapped in,
    not put away with a drawing process still writing into it)."""
    started = tmp_path / "started"
    real = quadpilot.plots.MISSION_FIGURES["time.png"]

    def slow_to_stop(drawn: Mission, path: Path) -> Path:
        def write(temporary: Path) -> None:
            started.touch()
            try:
                time.sleep(60.0)
            except KeyboardInterrupt:  # SIGTERM: a cleanup that takes a second
                until = time.monotonic() + 1.0
                while time.monotonic() < until:
                    with contextlib.suppress(KeyboardInterrupt):  # (SIGTERM again)
                        time.sleep(0.05)
                raise

        atomic_write(path, write)
        return real(drawn, path)

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "time.png", slow_to_stop)
    folder = tmp_path / "out"
    heard: list[int] = []  # a Ctrl-C outside the stop: told here, not stopping the test run

    def hear(signum: int, frame: object) -> None:
        heard.append(signum)

    before = signal.signal(signal.SIGINT, hear)
    try:
        with FigureProcesses() as figures:
            figures.draw(mission, folder)
            while not started.exists():
                time.sleep(0.01)
            pressed = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
            pressed.start()
            began = time.monotonic()
            figures.stop()  # ignores the Ctrl-C
            stopping = time.monotonic() - began
            pressed.join()
        assert stopping > 0.9 and heard == []  # the Ctrl-C came while it stopped, unheard
        assert signal.getsignal(signal.SIGINT) is hear  # the handler before the stop, back
    finally:
        signal.signal(signal.SIGINT, before)
    assert _leftovers(folder) == []


def test_drawing_that_hangs_is_given_up_and_done_here(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    # as a lock held at the fork would hold it, for ever
    _in_drawing_processes(monkeypatch, "time.png", lambda: time.sleep(120.0))
    monkeypatch.setattr(quadpilot.drawing, "DRAWING_TIMEOUT_S", 2.0)
    began = time.monotonic()
    with FigureProcesses() as figures:
        pid = figures._pid
        assert pid is not None
        figures.draw(mission, tmp_path)
        assert figures.result() == []
    assert time.monotonic() - began < 60.0
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(NAMES)
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # none of its group left: the helper stuck in time.png is gone too


def test_a_drawing_process_that_dies_is_seen_at_once(
    mission: Mission, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Its helpers hold no copy of the pipe to the command: its death is seen while a helper
    still draws, and the helper is stopped with it."""
    _in_drawing_processes(monkeypatch, "track.png", lambda: os._exit(9))  # its own figure
    _in_drawing_processes(monkeypatch, "time.png", lambda: time.sleep(60.0))  # a helper's
    began = time.monotonic()
    assert _draw(mission, tmp_path) == []
    assert time.monotonic() - began < 30.0
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(NAMES)
