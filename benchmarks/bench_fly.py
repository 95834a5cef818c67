"""Where the time of a warm ``quadpilot fly`` goes, and the whole command against the command
as issue 17 found it, measured in the same run.

    python benchmarks/bench_fly.py               # best of 3 (two or three minutes)
    python benchmarks/bench_fly.py --repeats 5   # steadier numbers on a busy machine

Flies the default scenario (paper-hurdle) once untimed, so that numba's compile cache, the imports
and matplotlib are warm, then times, each the best of ``--repeats`` runs in this process, the
stages the ``fly`` command goes through, calling the same library functions: reading the scenario
(``load_scenario``), flying it (``quadpilot.mission.fly``), its summary, ``summary.json``
(``write_json``), ``flight.csv`` (``Flight.to_csv``), ``scene.json`` (when ``quadpilot.view``
writes one), the figures (``quadpilot.plots.mission_figures``, with each figure's share) and the
staged output folder made and swapped into place.  Beside ``flight.csv`` it times the old writer,
``np.savetxt`` with ``%.17g``, on the same log, and prints the ratio.  Then the same stages once
each in a fresh interpreter, as the command pays them: the import of the command line, the first
flight (numba loading the compiled loop from its cache), the files, the import of the figures'
module and the figures.  Last, the whole command from the shell, ``quadpilot fly --out DIR --force``
(its console script), warm (numba's cache and the modules' bytecode on disk): its wall time (best
of the repeats, after one untimed run, the two taken in turn) as it is and as issue 17 found it
(the code base at commit 58a3f3e, checked out in a temporary git worktree; without git, this code
base with the old writer put back, the figures drawn in the command's own process one after another
and no ``gc.freeze``), and their ratio.  Numbers, never pass/fail: this machine is shared and noisy,
so each timing is the best of several repeats.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from bench_speed import QUADPILOT, best_of  # benchmarks/, beside this script

import quadpilot.plots
from quadpilot.drawing import drawing_processes
from quadpilot.flight import Flight
from quadpilot.io import atomic_write, staged_directory, write_json
from quadpilot.mission import Mission
from quadpilot.mission import fly as fly_mission
from quadpilot.scenario import load_scenario

SCENARIO = "paper-hurdle"  # the default of `quadpilot fly`

# `quadpilot fly` as issue 17 found it, put back into a fresh interpreter: the old CSV writer
# (np.savetxt, %.17g), the figures drawn in the command's own process one after the other once
# the log is written (no forked drawing processes), and no gc.freeze (quadpilot.cli.main called
# without the console entry point's quadpilot._launch.main).
OLD_FLY = textwrap.dedent(
    """
    import sys
    import numpy as np
    import quadpilot.drawing
    from quadpilot.flight import Flight
    from quadpilot.io import atomic_write

    def to_csv(self, path):
        names = self.columns()
        data = np.column_stack([self.column(name).astype(np.float64) for name in names])

        def write(temporary):
            with open(temporary, "w", encoding="utf-8", newline="\\n") as handle:
                np.savetxt(handle, data, fmt="%.17g", delimiter=",", header=",".join(names),
                           comments="")

        return atomic_write(path, write)

    Flight.to_csv = to_csv
    quadpilot.drawing.can_fork = lambda: False
    from quadpilot.cli import main
    sys.argv = ["quadpilot", *sys.argv[1:]]
    main()
    """
)
# The target of issue 17: 3.6 s then, 1.5 s wanted, as a ratio measured in one run
TARGET_RATIO = 3.6 / 1.5
# main when issue 17 was taken up (`quadpilot fly` took 3.6 s): the baseline, checked out in a
# temporary git worktree; where git or the commit is missing, OLD_FLY stands in for it
ISSUE_START = "58a3f3e"


def savetxt_csv(flight: Flight, path: Path) -> Path:
    """``flight.csv`` as ``Flight.to_csv`` wrote it before issue 17: ``np.savetxt``, ``%.17g``."""
    names = flight.columns()
    data = np.column_stack([flight.column(name).astype(np.float64) for name in names])

    def write(temporary: Path) -> None:
        with open(temporary, "w", encoding="utf-8", newline="\n") as handle:
            np.savetxt(handle, data, fmt="%.17g", delimiter=",", header=",".join(names),
                       comments="")

    return atomic_write(path, write)


def scene_writer() -> Callable[[Mission, Path], object] | None:
    """``quadpilot.view.write_scene`` where the code base has it (``fly`` writes scene.json)."""
    try:
        from quadpilot.view import write_scene
    except ImportError:
        return None
    return write_scene


class FigureClock:
    """Wraps the figure functions ``mission_figures`` calls, to time each figure's share."""

    # the figures mission_figures draws by a module-level name rather than from MISSION_FIGURES
    OTHERS: ClassVar[dict[str, str]] = {
        "plot_avoidance": "avoidance.png", "plot_estimation": "estimation.png",
        "plot_estimation_error": "estimation_error.png"}

    def __init__(self) -> None:
        self.times: dict[str, list[float]] = {}
        self._saved: list[tuple[Any, str, Any]] = []

    def _timed(self, label: str, draw: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(draw)
        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return draw(*args, **kwargs)
            finally:
                self.times.setdefault(label, []).append(time.perf_counter() - started)
        return timed

    def __enter__(self) -> FigureClock:
        figures = quadpilot.plots.MISSION_FIGURES
        for name, draw in list(figures.items()):
            self._saved.append((figures, name, draw))
            figures[name] = self._timed(name, draw)
        for name, label in self.OTHERS.items():
            module_draw = getattr(quadpilot.plots, name, None)
            if module_draw is not None:
                self._saved.append((quadpilot.plots, name, module_draw))
                setattr(quadpilot.plots, name, self._timed(label, module_draw))
        return self

    def __exit__(self, *exc: object) -> None:
        for owner, name, draw in reversed(self._saved):
            if isinstance(owner, dict):
                owner[name] = draw
            else:
                setattr(owner, name, draw)


def stage_times(repeats: int, scratch: Path) -> tuple[dict[str, float], dict[str, float]]:
    """Best-of-``repeats`` seconds of each stage of ``fly`` in this process, warm; and of each
    figure inside ``mission_figures``."""
    write_scene = scene_writer()
    folder = scratch / "stages"
    folder.mkdir()
    mission = fly_mission(SCENARIO)  # warm: compile cache, imports, matplotlib
    quadpilot.plots.mission_figures(mission, folder, [])
    summary = mission.summary()

    plan = load_scenario(SCENARIO)
    times = {
        "load_scenario": best_of(repeats, lambda: load_scenario(SCENARIO)),
        "fly (the flight)": best_of(repeats, lambda: fly_mission(plan, progress=lambda _: None)),
        "mission.summary()": best_of(repeats, mission.summary),
        "summary.json (write_json)": best_of(repeats,
                                             lambda: write_json(folder / "summary.json", summary)),
        "flight.csv (Flight.to_csv)": best_of(repeats,
                                              lambda: mission.flight.to_csv(folder / "flight.csv")),
        "flight.csv, old writer (np.savetxt %.17g)": best_of(
            repeats, lambda: savetxt_csv(mission.flight, folder / "flight-old.csv")),
    }
    if write_scene is not None:
        times["scene.json (view.write_scene)"] = best_of(
            repeats, lambda: write_scene(mission, folder))
    failures: list[str] = []
    with FigureClock() as clock:
        times["figures (plots.mission_figures)"] = best_of(
            repeats, lambda: quadpilot.plots.mission_figures(mission, folder, failures))
    if failures:
        print("figures not drawn: " + "; ".join(sorted(set(failures))))

    def staged() -> None:
        with staged_directory(scratch / "staged", force=True) as inside:
            (inside / "empty").write_bytes(b"")
    times["staged folder (make, swap in)"] = best_of(repeats, staged)
    figures = {name: min(spent) for name, spent in clock.times.items()}
    return times, figures


# The same stages once each in a fresh interpreter, as `quadpilot fly` pays them: the imports,
# and the first call of each (numba loading the compiled loop from its cache, pyarrow and
# matplotlib imported on first use).
FRESH_STAGES = textwrap.dedent(
    """
    import json, sys, time
    from pathlib import Path
    times = {}
    started = time.perf_counter()
    import quadpilot.cli
    from quadpilot.io import write_json
    from quadpilot.mission import fly
    from quadpilot.scenario import load_scenario
    times["import quadpilot.cli"] = time.perf_counter() - started
    folder = Path(sys.argv[1])
    started = time.perf_counter()
    mission = fly(load_scenario("paper-hurdle"), progress=lambda _: None)
    times["first flight (numba cache loaded)"] = time.perf_counter() - started
    started = time.perf_counter()
    write_json(folder / "summary.json", mission.summary())
    mission.flight.to_csv(folder / "flight.csv")
    times["summary.json + flight.csv"] = time.perf_counter() - started
    started = time.perf_counter()
    import quadpilot.plots
    times["import quadpilot.plots"] = time.perf_counter() - started
    started = time.perf_counter()
    quadpilot.plots.mission_figures(mission, folder, [])
    times["figures"] = time.perf_counter() - started
    print(json.dumps(times))
    """
)


def warm_environment() -> dict[str, str]:
    """This process's environment for a warm command: its modules' bytecode cached on disk too,
    as on a user's machine (an environment that says not to write it, as this workplace's does,
    leaves a code base whose folder has none compiling its modules afresh at every run, about
    0.1 s of a ``quadpilot fly``)."""
    return {name: value for name, value in os.environ.items()
            if name != "PYTHONDONTWRITEBYTECODE"}


def fresh_stage_times(repeats: int, scratch: Path) -> dict[str, float]:
    """Each stage's best time over ``repeats`` fresh interpreters (after one untimed), s."""
    folder = scratch / "fresh"
    folder.mkdir()
    command = [sys.executable, "-c", FRESH_STAGES, str(folder)]
    environment = warm_environment()
    subprocess.run(command, check=True, capture_output=True, env=environment)  # warm the caches
    runs = [json.loads(subprocess.run(command, check=True, capture_output=True, text=True,
                                      env=environment).stdout) for _ in range(repeats)]
    return {name: min(run[name] for run in runs) for name in runs[0]}


def issue_start_tree(scratch: Path) -> Path | None:
    """The code base at :data:`ISSUE_START`, checked out in a git worktree under ``scratch``
    (None when it cannot be: no git, or a clone without that commit)."""
    root = Path(__file__).resolve().parent.parent
    tree = scratch / "issue-17-start"
    try:
        made = subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach",
                               str(tree), ISSUE_START], capture_output=True)
    except OSError:
        return None
    return tree if made.returncode == 0 else None


def remove_tree(tree: Path) -> None:
    root = Path(__file__).resolve().parent.parent
    subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tree)],
                   capture_output=True)


def shell_fly_times(repeats: int, scratch: Path, baseline: Path | None
                    ) -> tuple[float, float]:
    """Best wall times of ``quadpilot fly`` (the default scenario) from the shell, warm (after
    one untimed run of each: the baseline's first compiles its kernels, a minute), as it is and
    as issue 17 found it: the code base at ``baseline`` (a checkout of :data:`ISSUE_START`), or
    without one this code base with the old parts put back (:data:`OLD_FLY`).  The two are
    taken in turn, so that a machine that slows down or speeds up meanwhile slows both."""
    environment = warm_environment()
    old = [sys.executable, "-c", OLD_FLY]
    if baseline is not None:  # (its console script was `python -m quadpilot`'s _launch.main)
        old = [sys.executable, "-m", "quadpilot"]
        environment_old = {**environment, "PYTHONPATH": str(baseline / "src")}
    commands = [(QUADPILOT, environment),
                (old, environment_old if baseline is not None else environment)]
    best = [math.inf, math.inf]
    for round_ in range(repeats + 1):
        for which, (command, env) in enumerate(commands):
            started = time.perf_counter()
            subprocess.run([*command, "fly", "--out", str(scratch / f"shell-{which}"),
                            "--force"], check=True, capture_output=True, env=env)
            if round_ > 0:  # the first round only warms
                best[which] = min(best[which], time.perf_counter() - started)
    return best[0], best[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed runs of each stage and of the command (default 3)")
    args = parser.parse_args()
    repeats = max(1, args.repeats)
    cpu_count = os.cpu_count()
    with tempfile.TemporaryDirectory() as scratch_name:
        scratch = Path(scratch_name)
        times, figures = stage_times(repeats, scratch)
        baseline = issue_start_tree(scratch)
        try:
            new_fly, old_fly = shell_fly_times(repeats, scratch, baseline)
        finally:
            if baseline is not None:
                remove_tree(baseline)
        fresh = fresh_stage_times(repeats, scratch)
        rows = len(fly_mission(SCENARIO).flight)

    width = max(len(name) for name in [*times, *(f"  {name}" for name in figures), *fresh]) + 2
    old = "flight.csv, old writer (np.savetxt %.17g)"
    print(f"`quadpilot fly` ({SCENARIO}, {rows:,} log rows), warm, each stage the best of "
          f"{repeats} in one process:")
    for name, seconds in times.items():
        print(f"  {name:{width}s} {seconds:7.3f} s")
        if name.startswith("figures"):
            for figure, spent in figures.items():
                print(f"    {figure:{width - 2}s} {spent:7.3f} s")
    command_stages = sum(seconds for name, seconds in times.items() if name != old)
    print(f"  {'sum of the stages fly runs':{width}s} {command_stages:7.3f} s")
    print(f"the same once each in a fresh interpreter (warm caches on disk), best of {repeats}:")
    for name, seconds in fresh.items():
        print(f"  {name:{width}s} {seconds:7.3f} s")
    print(f"  {'sum':{width}s} {sum(fresh.values()):7.3f} s")
    csv = times["flight.csv (Flight.to_csv)"]
    print(f"flight.csv: Flight.to_csv / np.savetxt %.17g, same run: {times[old] / csv:.1f}x "
          f"faster ({csv:.3f} s against {times[old]:.3f} s)")
    print(f"`quadpilot fly` from the shell, warm, best of {repeats} taken in turn: "
          f"{new_fly:.2f} s; as issue 17 found it ("
          + (f"commit {ISSUE_START}" if baseline is not None else
             "no git checkout: this code with the old CSV writer, the figures one after another "
             "in the command's process, no gc.freeze") + f") {old_fly:.2f} s: "
          f"{old_fly / new_fly:.2f}x faster (the issue's target: 3.6 s to 1.5 s, "
          f"{TARGET_RATIO:.1f}x; {cpu_count} cores here, figures drawn in "
          f"{drawing_processes()} processes)")


if __name__ == "__main__":
    main()
