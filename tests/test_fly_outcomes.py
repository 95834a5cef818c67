"""How a flight ends when it does not go well: interrupted, an error in flight, a crash, off
track, a figure that cannot be drawn.  Nothing flown is lost, and nothing looks like a success."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import quadpilot as qp
import quadpilot.cli
import quadpilot.plots
from quadpilot.cli import main
from quadpilot.guidance.waypoints import WaypointFollower
from quadpilot.scenario import parse_scenario

HOP = "start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [3, 0, 2]]\nguidance: {final_hover: 0.5}\n"
THROUGH_A_BOX = (
    "start: [0, 0, 0]\nwaypoints: [[0, 0, 2], [10, 0, 2]]\n"
    "hurdles: [{name: box, vertices: [[4, -1], [6, -1], [6, 1], [4, 1]]}]\n"
    "avoidance: {method: off}\nguidance: {final_hover: 0.5}\n"
)


def _cli(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *args: str) -> int:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", ["quadpilot", *args])
    with pytest.raises(SystemExit) as exit_:
        main()
    return int(exit_.value.code or 0)


def _ctrl_c_heard() -> None:
    """In the child: Ctrl-C as at a terminal, even when this test run was started in the
    background, where a shell without job control has its children ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _summary(folder: Path) -> dict[str, Any]:
    return dict(json.loads((folder / "summary.json").read_text()))


def test_ctrl_c_keeps_the_log_and_exits_130(tmp_path: Path) -> None:
    (tmp_path / "long.yaml").write_text(
        "start: [0, 0, 0]\nwaypoints: [[0, 0, 5], [4000, 0, 5]]\nguidance: {cruise_speed: 0.2}\n"
        "simulation: {dt: 0.002, time_limit: 30000}\n", encoding="utf-8")  # about 20 s of wall
    command = [sys.executable, "-m", "quadpilot", "fly", "long.yaml", "--out", "run"]
    flying = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              preexec_fn=_ctrl_c_heard)
    deadline = time.monotonic() + 120
    while not any(path.name.startswith(".run.") for path in tmp_path.iterdir()):
        assert flying.poll() is None and time.monotonic() < deadline, flying.communicate()
        time.sleep(0.02)
    time.sleep(1.0)  # the folder is staged just before take-off: now it is flying
    flying.send_signal(signal.SIGINT)
    out, err = flying.communicate(timeout=300)
    assert re.search(r"status +interrupted", out)
    assert flying.returncode == 130, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("quadpilot: long: interrupted at t = ") and "run/" in err
    summary = _summary(tmp_path / "run")
    assert summary["status"] == "interrupted"
    assert 0.0 < summary["simulated_time_s"] < 15000.0  # stopped well before the end
    data = np.loadtxt(tmp_path / "run" / "flight.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(summary["simulated_time_s"])
    assert sorted(path.name for path in tmp_path.iterdir()) == ["long.yaml", "run"]


def _broken_guidance(monkeypatch: pytest.MonkeyPatch) -> None:
    real_decide = WaypointFollower.decide
    calls = [0]

    def decide(self: WaypointFollower, now: float, position: Any) -> Any:
        calls[0] += 1
        if calls[0] > 3:
            raise RuntimeError("guidance broke")
        return real_decide(self, now, position)

    monkeypatch.setattr(WaypointFollower, "decide", decide)


def test_an_error_in_flight_keeps_the_log(monkeypatch: pytest.MonkeyPatch) -> None:
    _broken_guidance(monkeypatch)
    mission = qp.fly(parse_scenario(HOP, "hop"))
    assert mission.status == "error"
    assert "RuntimeError: guidance broke (test_fly_outcomes.py:" in mission.message
    assert mission.message.startswith("the flight stopped at t = ")
    assert len(mission.flight) > 10 and mission.flight.t[-1] > 0.0


def test_an_error_in_flight_through_the_command_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "hop.yaml").write_text(HOP, encoding="utf-8")
    _broken_guidance(monkeypatch)
    assert _cli(tmp_path, monkeypatch, "fly", "hop.yaml", "--out", "run") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "hop: error: the flight stopped at t = " in err, err
    summary = _summary(tmp_path / "run")
    assert summary["status"] == "error" and "RuntimeError: guidance broke" in summary["reason"]
    assert len(np.loadtxt(tmp_path / "run" / "flight.csv", delimiter=",", skiprows=1)) > 10


def test_a_track_into_a_hurdle_is_a_crash(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    mission = qp.fly(parse_scenario(THROUGH_A_BOX, "through"))
    assert len(mission.reached_times) == 1  # it took off, and hit the box on the way
    assert mission.status == "crashed"
    assert mission.message.startswith("the body touched hurdle 'box' at t = ")
    assert mission.summary()["collided"] is True
    (tmp_path / "through.yaml").write_text(THROUGH_A_BOX, encoding="utf-8")
    assert _cli(tmp_path, monkeypatch, "fly", "through.yaml", "--out", "run") == 1
    assert "through: crashed: the body touched hurdle 'box'" in capsys.readouterr().err
    assert _summary(tmp_path / "run")["status"] == "crashed"


def test_a_track_beyond_the_cross_track_bound_is_not_a_success() -> None:
    good = qp.fly(parse_scenario(HOP, "hop"))
    assert good.status == "completed"
    worst = good.summary()["max_cross_track_m"]
    assert 0.0 < worst < parse_scenario(HOP, "hop").guidance.max_cross_track
    bound = f"{{final_hover: 0.5, max_cross_track: {worst / 2!r}}}"
    tight = qp.fly(parse_scenario(HOP.replace("{final_hover: 0.5}", bound), "hop"))
    assert tight.status == "off_track"
    assert tight.message.startswith(f"the track strayed {worst:.3g} m from the planned legs")
    assert "guidance.max_cross_track" in tight.message
    np.testing.assert_array_equal(tight.flight.states, good.flight.states)  # the same flight


def test_a_figure_that_fails_is_reported_and_the_other_files_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "hop.yaml").write_text(HOP, encoding="utf-8")

    def broken(mission: object, path: Path) -> Path:
        raise RuntimeError("no fonts")

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "time.png", broken)
    assert _cli(tmp_path, monkeypatch, "fly", "hop.yaml", "--out", "run") == 1
    err = capsys.readouterr().err
    assert err == ("quadpilot: time.png not drawn: RuntimeError: no fonts (the other files are "
                   "written)\n")
    assert sorted(path.name for path in (tmp_path / "run").iterdir()) == [
        "flight.csv", "scene.json", "summary.json", "track.png", "track3d.png"]
    assert _summary(tmp_path / "run")["status"] == "completed"


def test_a_step_figure_that_fails_is_reported_and_the_log_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    def broken(result: object, path: Path) -> Path:
        raise RuntimeError("no fonts")

    monkeypatch.setattr(quadpilot.plots, "plot_step", broken)
    assert _cli(tmp_path, monkeypatch, "step", "x", "--duration", "1", "--out", "run") == 1
    err = capsys.readouterr().err
    assert err == "quadpilot: step.png not drawn: RuntimeError: no fonts (the other files are " \
                  "written)\n"
    assert sorted(path.name for path in (tmp_path / "run").iterdir()) == ["flight.csv",
                                                                          "step.json"]


def test_ctrl_c_is_a_keyboard_interrupt_for_library_callers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A sweep or a script that stops on Ctrl-C still stops; the mission flown comes with it."""
    real_decide = WaypointFollower.decide
    calls = [0]

    def decide(self: WaypointFollower, now: float, position: Any) -> Any:
        calls[0] += 1
        if calls[0] > 3:
            raise KeyboardInterrupt
        return real_decide(self, now, position)

    monkeypatch.setattr(WaypointFollower, "decide", decide)
    with pytest.raises(KeyboardInterrupt) as stop:
        qp.fly(parse_scenario(HOP, "hop"))
    mission = stop.value.mission  # type: ignore[attr-defined]
    assert mission.status == "interrupted" and len(mission.flight) > 10
    import pickle

    sent = pickle.loads(pickle.dumps(stop.value))  # as from a sweep's worker process
    assert type(sent) is KeyboardInterrupt and str(sent) == mission.message


def test_ctrl_c_while_the_log_is_written_waits_for_the_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    """Ctrl-C after the flight, in the middle of writing flight.csv: the log is still written
    whole, the folder is kept, the figures being drawn are given up (none half-written), one
    line, exit 130."""
    (tmp_path / "hop.yaml").write_text(HOP, encoding="utf-8")
    write = qp.Flight.to_csv

    def interrupted_write(flight: qp.Flight, path: Path) -> Path:
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands while the CSV is being written
        return write(flight, path)

    def drawing(*args: Any, **kwargs: Any) -> None:
        # still drawing when the command stops (a small mission's figures could otherwise be
        # done before it, and kept whole)
        time.sleep(60.0)

    monkeypatch.setattr(qp.Flight, "to_csv", interrupted_write)
    monkeypatch.setattr(quadpilot.plots, "mission_figures", drawing)  # (the drawing's too)
    assert _cli(tmp_path, monkeypatch, "fly", "hop.yaml", "--out", "run") == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted after the flight (completed)" in err, err
    assert "not every figure is drawn" in err, err
    assert sorted(path.name for path in (tmp_path / "run").iterdir()) == [
        "flight.csv", "scene.json", "summary.json"]
    rows = (tmp_path / "run" / "flight.csv").read_text().splitlines()
    assert len(rows) == 1 + round(_summary(tmp_path / "run")["simulated_time_s"] / 0.001) + 1
    assert _summary(tmp_path / "run")["status"] == "completed"


def test_a_ctrl_c_that_compiled_code_swallows_still_stops_the_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    """A Ctrl-C that lands while compiled code calls back into Python (as llvmlite's object
    cache does while numba loads a kernel) is dropped by ctypes: the flight flies on to its
    end, and the command then stops as after a Ctrl-C after the flight (the log whole, 130),
    with one line and no "Exception ignored" report."""
    import ctypes

    (tmp_path / "hop.yaml").write_text(HOP, encoding="utf-8")
    real = qp.fly
    swallowed: list[bool] = []

    def through_a_callback(plan: Any, **options: Any) -> Any:
        compare_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)

        def compare(left: object, right: object) -> int:
            swallowed.append(True)
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands in the callback
            return 0

        items = (ctypes.c_int * 2)(1, 2)
        ctypes.CDLL(None).qsort(items, 2, ctypes.sizeof(ctypes.c_int), compare_type(compare))
        return real(plan, **options)  # flown on: the KeyboardInterrupt went nowhere

    monkeypatch.setattr(quadpilot.cli, "fly_mission", through_a_callback)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert _cli(tmp_path, monkeypatch, "fly", "hop.yaml", "--out", "run") == 130
    finally:
        signal.signal(signal.SIGINT, previous)
    assert swallowed
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted after the flight (completed)" in err, err
    assert _summary(tmp_path / "run")["status"] == "completed"
    rows = (tmp_path / "run" / "flight.csv").read_text().splitlines()
    assert len(rows) == 1 + round(_summary(tmp_path / "run")["simulated_time_s"] / 0.001) + 1


def test_ctrl_c_while_the_figures_are_drawn_keeps_the_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "hop.yaml").write_text(HOP, encoding="utf-8")

    def interrupted(mission: object, path: Path) -> Path:
        raise KeyboardInterrupt

    monkeypatch.setitem(quadpilot.plots.MISSION_FIGURES, "time.png", interrupted)
    assert _cli(tmp_path, monkeypatch, "fly", "hop.yaml", "--out", "run") == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not every figure is drawn" in err, err
    names = sorted(path.name for path in (tmp_path / "run").iterdir())
    assert names[:3] == ["flight.csv", "scene.json", "summary.json"] and "time.png" not in names


def test_ctrl_c_while_the_command_line_loads_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    import builtins

    from quadpilot import _launch

    real_import = builtins.__import__

    def loading(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "quadpilot.cli":
            raise KeyboardInterrupt  # Ctrl-C while numba and scipy load
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", loading)
    with pytest.raises(SystemExit) as exit_:
        _launch.main()
    assert exit_.value.code == 130
    assert capsys.readouterr().err == "quadpilot: interrupted\n"


def test_importing_quadpilot_loads_no_compiler() -> None:
    """`import quadpilot` is quick: its names load their modules when first used."""
    code = ("import sys, quadpilot as qp; before = 'numba' in sys.modules; qp.fly; "
            "print(before, 'numba' in sys.modules, all(getattr(qp, name) is not None and name "
            "in dir(qp) for name in qp.__all__))")
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.split()
    assert shown == ["False", "True", "True"]


def test_ctrl_c_before_take_off_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    def reading(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt  # Ctrl-C while the scenario is read

    monkeypatch.setattr("quadpilot.cli.load_scenario", reading)
    assert _cli(tmp_path, monkeypatch, "fly", "paper-square", "--out", "run") == 130
    assert capsys.readouterr().err == "quadpilot: interrupted\n"
    assert list(tmp_path.iterdir()) == []
