"""Sweeps: many flights of one scenario with fields drawn at random or on a grid.

A sweep file names a base scenario, the number of runs, a seed, and the fields to vary by their
dotted path in the scenario.  Run i flies grid cell i // runs and is replicate k = i % runs of
it; its values depend only on the seed and k (``default_rng([seed, k])``), so the results are the
same whatever the number or order of workers, and replicate k of every grid cell flies the same
drawn values (common random numbers: the cells are compared on the same draws).  A run whose wind
sets no ``seed`` flies turbulence seeded by :func:`quadpilot.wind.run_seed` (the sweep's seed and
k: child k of ``SeedSequence(seed)``, apart from the stream of the draws), the same in replicate k
of every cell and different between replicates, recorded in the ``wind_seed`` column so that the
run can be flown again alone; sensors that set no ``seed`` get the same number (their streams
are keyed apart from the wind's), in the ``sensor_seed`` column.  A sweep without a grid has one
cell, so k = i.  Every finished
run is appended to ``results.csv`` at once (and flushed to disk), so an interrupted
sweep keeps every finished run, and running the same command again runs only what is missing: a
row torn by a crash is cut off first, and results of another sweep, scenario or quadpilot version
are refused.

Runs go to the workers in batches, and each worker flies its batch in lock-step
(:func:`run_batch`, :func:`quadpilot.mission.fly_many`), sending each run's row back as it
finishes; each row is the one the run gets flown alone (:func:`run_one`), bit for bit but for
``wall_time_s``.  A worker that dies loses only its batch's unfinished runs: they are flown again
each alone, so the run that kills a worker is found out, and after a few deaths alone it is
recorded as an ``error`` row.  Ctrl-C stops the workers (they do not see it themselves) and keeps
every row.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import shutil
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_for
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pydantic
import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

import quadpilot
from quadpilot._signals import sigint_ignored
from quadpilot._types import Number
from quadpilot.aerodynamics import Aerodynamics
from quadpilot.errors import InputError, QuadpilotError, describe_validation_error
from quadpilot.io import atomic_write, refuse_path_under_a_file, write_json
from quadpilot.mission import ESTIMATION_FIELDS, fly, fly_many, track_of
from quadpilot.plots import CELLS_FIGURE, SWEEP_FIGURES, sweep_figures
from quadpilot.scenario import BUILT_IN, Scenario, load_scenario
from quadpilot.sensors import SECTIONS as SENSOR_SECTIONS
from quadpilot.view import (
    RESULTS_FILE,
    SCENE_FILE,
    SWEEP_STAMP,
    TRACKS_FOLDER,
    VIEW_FILE,
    scenario_scene,
)
from quadpilot.wind import run_seed

Value = Number | list[Number]


class _Spec(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Uniform(_Spec):
    low: Value
    high: Value


class Normal(_Spec):
    mean: Value
    std: Value


class Distribution(_Spec):
    """One of ``uniform``, ``normal``, ``choice``; or ``offset``: a distribution whose draw is
    added to the field's current value (to every vertex of a polygon, for instance)."""

    uniform: Uniform | None = None
    normal: Normal | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None
    offset: Distribution | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Distribution:
        given = [name for name in ("uniform", "normal", "choice", "offset")
                 if getattr(self, name) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of uniform, normal, choice or offset, "
                             f"not {given or 'none'}")
        for low, high in ([(self.uniform.low, self.uniform.high)] if self.uniform else []):
            if np.shape(low) != np.shape(high) or np.any(np.asarray(high) < np.asarray(low)):
                raise ValueError("uniform needs low ≤ high, of the same shape")
        if self.normal is not None and (np.shape(self.normal.mean) != np.shape(self.normal.std)
                                        or np.any(np.asarray(self.normal.std) < 0)):
            raise ValueError("normal needs std ≥ 0, of the same shape as mean")
        return self

    def draw(self, rng: np.random.Generator, current: Any) -> Any:
        """A value for the field, whose value in the base scenario is ``current``."""
        if self.uniform is not None:
            return _plain(rng.uniform(self.uniform.low, self.uniform.high))
        if self.normal is not None:
            return _plain(rng.normal(self.normal.mean, self.normal.std))
        if self.choice is not None:
            return self.choice[int(rng.integers(len(self.choice)))]
        assert self.offset is not None
        shift = np.asarray(self.offset.draw(rng, None), dtype=np.float64)
        return _plain(np.asarray(current, dtype=np.float64) + shift)


def _plain(value: Any) -> Any:
    array = np.asarray(value)
    return float(array) if array.ndim == 0 else array.tolist()


class Sweep(_Spec):
    """A sweep file."""

    scenario: str = Field(description="a built-in scenario name, or a path (relative to the "
                                      "sweep file)")
    runs: Annotated[int, Field(ge=1, strict=True)] = Field(description="runs per grid point")
    seed: Annotated[int, Field(ge=0, strict=True)] = 0
    vary: dict[str, Distribution] = Field(default_factory=dict)
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)

    def total_runs(self) -> int:
        return self.runs * math.prod(len(values) for values in self.grid.values())

    def columns(self) -> list[str]:
        return [*self.grid, *self.vary]


SUMMARY_FIELDS = (
    "reached_all_waypoints", "waypoints_reached", "flight_time_s", "planned_time_s",
    "path_length_m", "rms_cross_track_m", "max_cross_track_m", "max_tilt_deg",
    "saturated_fraction", "collided",
    "min_clearance_m", "detections", "inserted_waypoints", "reference_length_m", "path_ratio",
    "landed", "touchdown_speed_mps", "wind_speed_mean_mps", "wind_speed_max_mps",
    *ESTIMATION_FIELDS, "wall_time_s",
)
# A row's status: a flight's ("completed", "crashed", "off_track", "time_limit",
# "no_route", "diverged"), or "invalid" for a draw no scenario accepts, or "error" for anything
# else that went wrong in the run.


def _set_path(data: Any, path: str, value: Any) -> None:
    """Set the field at dotted ``path`` (list indices as numbers) in plain scenario data.

    A section given by its short form, a name, becomes its mapping so that its fields can be
    set: a vehicle or sensors preset name ``{preset: name}``, an estimator type ``{type: name}``
    (also where an earlier grid or vary path gave the name); missing mapping keys are created
    (controller overrides are sparse), and so is a section that is null (``environment.wind.speed``
    on a scenario in still air makes a wind of that speed, ``vehicle.aerodynamics.body_drag`` on
    a drag-free vehicle that body drag alone); a key the scenario does not have is then reported
    by the scenario's own validation."""
    keys: list[Any] = [int(key) if key.isdigit() else key for key in path.split(".")]
    short_forms = {"vehicle": "preset", "sensors": "preset", "estimator": "type"}
    if keys[0] in short_forms and len(keys) > 1 and isinstance(data.get(keys[0]), str):
        data[keys[0]] = {short_forms[keys[0]]: data[keys[0]]}
    target = data
    for depth, key in enumerate(keys):
        in_mapping = isinstance(target, dict) and isinstance(key, str)
        if not (in_mapping or (isinstance(target, list) and isinstance(key, int)
                               and 0 <= key < len(target))):
            where = ".".join(map(str, keys[:depth])) or "the scenario"
            there = (f"{where} has {len(target)} item{'s' * (len(target) != 1)}"
                     if isinstance(target, list) else
                     f"{where} is a mapping of fields" if isinstance(target, dict) else
                     f"{where} is {target!r}, not a mapping of fields")
            raise InputError(f"path {path!r}: there is no {key!r} there ({there})")
        if depth == len(keys) - 1:
            target[key] = value
            return
        if in_mapping and target.get(key) is None:
            if isinstance(keys[depth + 1], int):  # a list item: no list to make it in
                raise InputError(f"path {path!r}: there is no {keys[depth + 1]!r} there "
                                 f"({'.'.join(map(str, keys[:depth + 1]))} has no items)")
            target[key] = {} if key not in target else _empty_section(tuple(keys[:depth + 1]))
        target = target[key]


def _empty_section(keys: tuple[Any, ...]) -> dict[str, Any]:
    """The section made where a path meets a null: ``{}`` (the section's defaults), but for the
    vehicle's aerodynamics every term written out as zero, since a mapping there overrides the
    preset's terms and a null said there were none."""
    if keys == ("vehicle", "aerodynamics"):
        return Aerodynamics().model_dump(mode="json")
    return {}


def _get_path(data: Any, path: str) -> Any:
    """The value at dotted ``path`` in plain scenario data; where the data does not write it out
    (a vehicle by its preset name, the gains of a controller preset or of the vehicle's default
    one, sensors written as their preset and what differs from it), the value the scenario
    flies, read from its built objects; None where there is none (a field of a wind in still
    air) or the data is no valid scenario."""
    keys = path.split(".")
    target = data
    for key in keys:
        try:
            target = target[int(key)] if key.isdigit() else target[key]
        except (KeyError, IndexError, TypeError):
            break
    else:
        return target
    if keys[0] not in Scenario.model_fields:
        return None
    try:
        scenario = Scenario.model_validate(data)
        built: Any = (scenario.build_vehicle() if keys[0] == "vehicle" else
                      scenario.build_controller() if keys[0] == "controller" else
                      getattr(scenario, keys[0]))
    except (QuadpilotError, ValueError):  # a pydantic.ValidationError is a ValueError
        return None
    for key in keys[1:]:
        if isinstance(built, list | tuple) and key.isdigit() and int(key) < len(built):
            built = built[int(key)]
        elif isinstance(built, BaseModel) and key in type(built).model_fields:
            built = getattr(built, key)
        else:
            return None
    if isinstance(built, BaseModel):
        return built.model_dump(mode="json")
    return json.loads(json.dumps(built))  # plain data: a tuple as a list


def grid_cells(sweep: Sweep) -> list[tuple[Any, ...]]:
    """The grid's cells, each a combination of one value per grid path (in the order of the
    paths), in run order: ``itertools.product`` over the paths as written.  A sweep without a
    grid has one cell, ``()``."""
    return list(itertools.product(*sweep.grid.values()))


def draw_run(sweep: Sweep, base: Mapping[str, Any], index: int) -> tuple[dict[str, Any],
                                                                           dict[str, Any]]:
    """The scenario data of run ``index`` and the values drawn for it, by path.

    Run ``index`` flies grid cell ``index // runs`` and is its replicate ``index % runs``: the
    ``vary`` values come from ``default_rng([seed, replicate])`` and a wind without a seed gets
    ``run_seed(seed, replicate)``, so replicate k of every cell flies the same draws and the
    same turbulence (a paired comparison of the cells).  Without a grid the replicate is the
    run's index."""
    data = json.loads(json.dumps(base))  # a deep copy of plain data
    values: dict[str, Any] = {}
    cell, replicate = divmod(index, sweep.runs)
    for path, value in zip(sweep.grid, grid_cells(sweep)[cell], strict=True):
        _set_path(data, path, value)
        values[path] = value
    rng = np.random.default_rng([sweep.seed, replicate])
    for path, distribution in sweep.vary.items():
        value = distribution.draw(rng, _get_path(data, path))
        _set_path(data, path, value)
        values[path] = value
    wind = _get_path(data, "environment.wind")
    if isinstance(wind, dict) and wind.get("seed") is None:
        wind["seed"] = run_seed(sweep.seed, replicate)
    if isinstance(data.get("sensors"), str):  # a preset name: its noise gets a seed too
        data["sensors"] = {"preset": data["sensors"]}
    sensors = data.get("sensors")
    noisy = isinstance(sensors, dict) and (sensors.get("preset", "ideal") != "ideal" or any(
        section in sensors for section in SENSOR_SECTIONS))  # (the ideal ones have no noise)
    if noisy and sensors.get("seed") is None:
        # the same number as the wind's: the sensors' streams are keyed apart from it
        sensors["seed"] = run_seed(sweep.seed, replicate)
    return data, values


def _sensor_seed(data: Mapping[str, Any]) -> Any:
    """The sensors' noise seed a run's scenario data flies with (None: the ideal default)."""
    sensors = data.get("sensors")
    return sensors.get("seed") if isinstance(sensors, dict) else None


def _wind_seed(data: Mapping[str, Any]) -> Any:
    """The turbulence seed a run's scenario data flies with (None: no wind)."""
    wind = _get_path(data, "environment.wind")
    return wind.get("seed") if isinstance(wind, dict) else None


def _drawn(sweep: Sweep, base: Mapping[str, Any], index: int
           ) -> tuple[dict[str, Any], Scenario | None]:
    """Run ``index``'s row so far (its draws and seeds, or its ``invalid`` status) and its
    scenario (None when the draw is not a valid scenario)."""
    row: dict[str, Any] = {"run": index}
    try:
        data, values = draw_run(sweep, base, index)
    except InputError as error:
        return {**row, "status": "invalid", "error": str(error)}, None
    row.update(values)
    row["wind_seed"] = _wind_seed(data)
    row["sensor_seed"] = _sensor_seed(data)
    try:
        return row, Scenario.model_validate(data)
    except pydantic.ValidationError as error:
        return {**row, "status": "invalid", "error": describe_validation_error(error, "run")}, None
    except QuadpilotError as error:
        return {**row, "status": "invalid", "error": str(error)}, None
    except Exception as error:  # a bug must not stop the other runs; the row keeps the reason
        return {**row, "status": "error", "error": f"{type(error).__name__}: {error}"}, None


def _flown(row: dict[str, Any], outcome: dict[str, Any] | BaseException) -> dict[str, Any]:
    """The row of a run whose mission gave ``outcome``: its summary, or the error it was
    refused (or failed) with."""
    if isinstance(outcome, QuadpilotError):  # refused before take-off: a route no one can fly
        return {**row, "status": "invalid", "error": str(outcome)}
    if isinstance(outcome, BaseException):  # a bug must not stop the other runs
        return {**row, "status": "error", "error": f"{type(outcome).__name__}: {outcome}"}
    row.update({name: outcome[name] for name in SUMMARY_FIELDS})
    row["status"] = outcome["status"]
    row["error"] = outcome["reason"]
    if "track" in outcome:  # kept beside the results (TRACKS_FOLDER), not in a column
        row["track"] = outcome["track"]
    return row


def run_one(sweep: Sweep, base: Mapping[str, Any], index: int) -> dict[str, Any]:
    """Fly run ``index`` alone and return its row of the results table (it never raises for a
    bad draw or a failed flight: the row says what happened), with its ``"track"`` (see
    :func:`track_path`) when it flew."""
    row, scenario = _drawn(sweep, base, index)
    if scenario is None:
        return row
    try:
        mission = fly(scenario)
        outcome: dict[str, Any] | BaseException = {**mission.summary(),
                                                   "track": track_of(mission, TRACK_POINTS)}
    except Exception as error:
        outcome = error
    return _flown(row, outcome)


# Missions a worker flies at once in lock-step (quadpilot.mission.fly_many)
SLOTS = 16
# Each run's track is kept (for the sweep's replay) through about this many of its log's rows
TRACK_POINTS = 300


def run_batch(sweep: Sweep, base: Mapping[str, Any], indices: Sequence[int]
              ) -> Iterator[dict[str, Any]]:
    """Fly runs ``indices`` together (:func:`quadpilot.mission.fly_many`: in lock-step, one
    compiled call for all of them between guidance decisions) and yield each one's row as it
    finishes; each row is the row :func:`run_one` gives for that run (all but
    ``wall_time_s``)."""
    rows: dict[int, dict[str, Any]] = {}
    plans: list[tuple[int, Scenario]] = []
    for index in indices:
        row, scenario = _drawn(sweep, base, index)
        if scenario is None:
            yield row
        else:
            rows[index] = row
            plans.append((index, scenario))
    flights = fly_many([scenario for _, scenario in plans], slots=SLOTS,
                       track_points=TRACK_POINTS)
    while True:
        try:
            place, outcome = next(flights)
        except StopIteration:
            return
        except Exception as error:  # the batch itself failed: every run left says why
            for index in rows:
                yield _flown(rows[index], error)
            return
        index = plans[place][0]
        yield _flown(rows.pop(index), outcome)


def batches(indices: Sequence[int], workers: int) -> list[list[int]]:
    """The runs ``indices`` cut into the batches that go out to ``workers`` workers: each a
    quarter of what is left per worker (at most four times the lock-step slots), so that the
    batches shrink toward the end and the workers' last ones end at about the same time."""
    cut: list[list[int]] = []
    start = 0
    while start < len(indices):
        size = max(1, min(4 * SLOTS, math.ceil((len(indices) - start) / (4 * max(workers, 1)))))
        cut.append(list(indices[start : start + size]))
        start += size
    return cut


def load_sweep(path: str | os.PathLike[str]) -> tuple[Sweep, Scenario, str]:
    """The sweep file, its base scenario, and a fingerprint of both (for resuming)."""
    source = Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as error:
        raise InputError(f"{source}: cannot be read: {error}") from None
    except UnicodeDecodeError as error:
        raise InputError(f"{source}: not a text file in UTF-8 ({error.reason} at byte "
                         f"{error.start})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise InputError(f"{source}: not valid YAML: {error}".splitlines()[0]) from None
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be a mapping of fields")
    try:
        sweep = Sweep.model_validate(data)
    except pydantic.ValidationError as error:
        raise InputError(describe_validation_error(error, str(source))) from None
    name = sweep.scenario
    scenario = load_scenario(name if name in BUILT_IN else source.parent / name)
    base = _base_data(scenario)
    _check_draws(sweep, base, str(source))
    _check_cells(sweep, base, str(source))
    fingerprint = hashlib.sha256(json.dumps(
        {"sweep": sweep.model_dump(mode="json"), "scenario": base,
         "quadpilot": _quadpilot_version()}, sort_keys=True).encode()
    ).hexdigest()
    return sweep, scenario, fingerprint


# How many runs are drawn and validated before a sweep starts: when every one of them is invalid,
# the mistake is in the file (a misspelt path, a vector of the wrong length, an impossible value),
# not in one unlucky draw.
CHECKED_RUNS = 8


def _check_draws(sweep: Sweep, base: Mapping[str, Any], source: str) -> None:
    """Refuse a sweep file whose draws no scenario accepts, before anything runs or is written.

    Run 0 is drawn and validated; if it is not a valid scenario, the next runs (up to
    ``CHECKED_RUNS`` in all) are tried, and only when none of them is valid is the file refused,
    with run 0's reason: a field that takes a bad value by chance now and then is recorded run by
    run as ``invalid`` instead."""
    first_error = ""
    checked = min(sweep.total_runs(), CHECKED_RUNS)
    for index in range(checked):
        try:
            data, _ = draw_run(sweep, base, index)
        except InputError as error:  # a path that leads nowhere: the same for every run
            raise InputError(f"{source}: {error}") from None
        try:
            Scenario.model_validate(data)
        except pydantic.ValidationError as error:
            unknown = _unknown_field(error)
            if unknown is not None:
                raise InputError(f"{source}: vary/grid path {unknown!r} is not a scenario "
                                 "field") from None
            if index == 0:
                first_error = describe_validation_error(error, "run 0")
            continue
        except QuadpilotError as error:
            if index == 0:
                first_error = f"run 0: {error}"
            continue
        return
    checked_runs = f"runs 0-{checked - 1}" if checked > 1 else "run 0"
    raise InputError(f"{source}: no run is a valid scenario ({checked_runs} checked); "
                     f"{first_error}")


def _check_cells(sweep: Sweep, base: Mapping[str, Any], source: str) -> None:
    """Refuse a grid one of whose cells has no field where a path leads (a gain that the cell's
    controller preset does not have, say): every run of that cell would be invalid."""
    for cell, values in enumerate(grid_cells(sweep)[1:], start=1):
        where = ", ".join(f"{path}: {_cell_value_text(value)}"
                          for path, value in zip(sweep.grid, values, strict=True))
        try:
            data, _ = draw_run(sweep, base, cell * sweep.runs)
        except InputError as error:  # a path that leads nowhere in this cell's scenario
            raise InputError(f"{source}: grid cell {where}: {error}") from None
        try:
            Scenario.model_validate(data)
        except pydantic.ValidationError as error:
            unknown = _unknown_field(error)
            if unknown is not None:
                raise InputError(f"{source}: vary/grid path {unknown!r} is not a field of "
                                 f"the scenario of grid cell {where}") from None
        except QuadpilotError:
            pass  # a bad value, not a missing field: recorded run by run


def _unknown_field(error: pydantic.ValidationError) -> str | None:
    """The first field a scenario's validation found that the scenario has not (a path of a
    sweep that leads nowhere), dotted; None if there is none."""
    for item in error.errors():
        if item["type"] == "extra_forbidden":
            return ".".join(map(str, item["loc"]))
    return None


def _quadpilot_version() -> str:
    return str(quadpilot.__version__)  # read when asked: a test stands in another version


def _base_data(scenario: Scenario) -> dict[str, Any]:
    data: dict[str, Any] = scenario.model_dump(mode="json")
    return data


class Engine:
    """Runs ``run_one`` for many indices and yields the rows as they finish."""

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Generator[dict[str, Any], None, None]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""


# The exit code of a worker process that found itself re-running the user's script: the spawn
# start method imports the parent's ``__main__`` module again in every worker, and a script that
# calls ``run_sweep`` outside ``if __name__ == "__main__":`` would start a sweep in each of them.
_UNGUARDED_EXIT = 86
UNGUARDED_MESSAGE = (
    "run_sweep() was called from a script without an `if __name__ == \"__main__\":` guard: "
    "each worker process imports the script again (the spawn start method), so the call must "
    "be inside that guard"
)
# A worker that dies before it is ready to fly (it cannot import quadpilot, say) is no run's
# fault; after this many in a row the sweep stops instead of trying forever.
_STARTUP_FAILURES = 3


def _starting_a_worker() -> bool:
    """Whether this process is a spawned worker still importing its parent's ``__main__``."""
    return bool(getattr(multiprocessing.current_process(), "_inheriting", False))


@contextlib.contextmanager
def _sigint_blocked(starting_processes: bool = False) -> Iterator[None]:
    """Hold Ctrl-C back until the block ends (it is delivered then).

    Worker processes started in the block (say so with ``starting_processes``) inherit the
    blocked signal, so Ctrl-C at the terminal (sent to every process of the group) reaches only
    this process, which stops the workers itself; a row written in the block is written and
    counted whole."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    if starting_processes:
        # Starting the first process also starts multiprocessing's resource tracker, which
        # blocks SIGINT around its own start and then *unblocks* it, whatever the mask was:
        # started first, out here, it cannot let Ctrl-C through to a worker importing Python.
        from multiprocessing import resource_tracker

        resource_tracker.ensure_running()
    # The mask holds the signal back from this thread only: a thread of a library (numpy's
    # BLAS starts some at import) may still take it, and Python then raises KeyboardInterrupt
    # here at once.  So Ctrl-C is also caught by a handler of our own and raised at the end.
    deferred: list[int] = []
    handler: Any = None
    if threading.current_thread() is threading.main_thread():
        handler = signal.signal(signal.SIGINT, lambda number, frame: deferred.append(number))
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        if handler is not None:
            signal.signal(signal.SIGINT, handler)
            if deferred and callable(handler):
                handler(signal.SIGINT, None)  # Python's own raises KeyboardInterrupt
            elif deferred and handler == signal.SIG_DFL:
                raise KeyboardInterrupt


def _work(connection: Connection, sweep: Sweep, base: Mapping[str, Any], threads: int) -> None:
    """A worker process: says it is ready, then flies each batch of run indices it receives,
    sending each run's row as it finishes and ``("done", None)`` after the batch's last."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the workers on Ctrl-C
    import numba

    numba.set_num_threads(min(threads, numba.get_num_threads()))
    connection.send(None)
    while True:
        try:
            batch = connection.recv()
        except EOFError:
            return
        if batch is None:
            return
        for row in run_batch(sweep, base, batch):
            connection.send(("row", row))
        connection.send(("done", None))


def _nothing() -> None:
    """A process that only starts."""


def _check_main_guard(method: str) -> None:
    """Start one process the way Dask starts its workers, to learn whether the script that called
    ``run_sweep`` runs it again in every worker (no ``__main__`` guard)."""
    import sys

    if method == "fork" or getattr(sys.modules.get("__main__"), "__file__", None) is None:
        return  # nothing is imported again: forked, or called from an interactive session
    context: Any = multiprocessing.get_context(method)
    probe = context.Process(target=_nothing, daemon=True)
    with _sigint_blocked(starting_processes=True):
        probe.start()
    probe.join()
    if probe.exitcode == _UNGUARDED_EXIT:
        raise QuadpilotError(UNGUARDED_MESSAGE)


def _died(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name}" + (" (out of memory?)" if -code == signal.SIGKILL else "")
    return f"exit code {code}"


def _lost_run(sweep: Sweep, base: Mapping[str, Any], index: int, reason: str
              ) -> dict[str, Any]:
    """The row of a run whose worker never came back: its draws, status ``error``, the reason."""
    row: dict[str, Any] = {"run": index}
    with contextlib.suppress(InputError):
        data, values = draw_run(sweep, base, index)
        row.update(values)
        row["wind_seed"] = _wind_seed(data)
        row["sensor_seed"] = _sensor_seed(data)
    return {**row, "status": "error", "error": reason}


class _Worker:
    """One worker process and its end of the pipe; ``pending`` are the runs of the batch it is
    flying that it has not sent back yet (None: it is idle), ``alone`` whether that batch was
    one run."""

    def __init__(self, context: Any, sweep: Sweep, base: Mapping[str, Any], threads: int):
        ours, theirs = context.Pipe()
        self.process = context.Process(target=_work, args=(theirs, sweep, base, threads),
                                       daemon=True)
        self.process.start()
        theirs.close()
        self.connection: Connection = ours
        self.ready = False
        self.pending: list[int] | None = None
        self.alone = False

    def stop(self) -> None:
        if self.process.is_alive():
            with contextlib.suppress(OSError):
                self.connection.send(None)
            self.process.join(timeout=0.5 if self.pending is None else 0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


class LocalEngine(Engine):
    """Worker processes on this machine, each flying a batch of runs at a time in lock-step
    (:func:`run_batch`) and sending back each run's row as it finishes.

    A worker that dies (killed, out of memory, a crash in compiled code) loses only the runs of
    its batch it had not sent back: they are flown again, each alone on a new worker, so that
    a run that kills its worker is found out; a run whose worker dies on each of ``tries`` tries
    alone is recorded as an ``error`` row with the reason, and the sweep goes on.  Each worker
    flies with ``cores // workers`` threads (at least one)."""

    def __init__(self, workers: int, tries: int = 3):
        self.workers = workers
        self.tries = tries

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Generator[dict[str, Any], None, None]:
        context = multiprocessing.get_context("spawn")
        threads = max(1, (os.cpu_count() or 1) // self.workers)
        queue = deque(batches(indices, self.workers))
        deaths: dict[int, int] = {}
        startup_failures = 0
        workers: list[_Worker] = []
        try:
            while queue or any(worker.pending is not None for worker in workers):
                while len(workers) < self.workers and len(queue) > sum(
                        worker.pending is None for worker in workers):
                    with _sigint_blocked(starting_processes=True):  # Ctrl-C: once it is listed
                        workers.append(_Worker(context, sweep, base, threads))
                for worker in list(workers):
                    if worker.pending is None and queue:
                        try:
                            worker.connection.send(queue[0])
                        except OSError:  # it died while idle: no run's fault
                            workers.remove(worker)
                            worker.stop()
                            continue
                        batch = queue.popleft()
                        worker.pending = list(batch)
                        worker.alone = len(batch) == 1
                busy = [worker for worker in workers if worker.pending is not None]
                ready = set(wait_for([worker.connection for worker in busy]
                                     + [worker.process.sentinel for worker in busy]))
                for worker in busy:
                    if worker.connection in ready:
                        try:
                            message = worker.connection.recv()
                        except (EOFError, OSError):
                            pass  # it died: below
                        else:
                            if message is None:
                                worker.ready = True
                                startup_failures = 0
                            elif message[0] == "row":
                                row = message[1]
                                assert worker.pending is not None
                                worker.pending.remove(row["run"])
                                yield row
                            else:  # the batch is done
                                worker.pending = None
                            continue
                    elif worker.process.sentinel not in ready:
                        continue
                    lost = worker.pending
                    assert lost is not None
                    workers.remove(worker)
                    worker.stop()
                    code = worker.process.exitcode
                    if code == _UNGUARDED_EXIT:
                        raise QuadpilotError(UNGUARDED_MESSAGE)
                    if not worker.ready:
                        startup_failures += 1
                        if startup_failures >= _STARTUP_FAILURES:
                            raise QuadpilotError(
                                f"the sweep's worker processes die while starting "
                                f"({_died(code)}; see the messages above)")
                        if lost:
                            queue.appendleft(lost)
                        continue
                    if not worker.alone:  # which of them killed it is not known: each alone
                        queue.extendleft([index] for index in reversed(lost))
                        continue
                    for index in lost:
                        deaths[index] = deaths.get(index, 0) + 1
                        if deaths[index] < self.tries:
                            queue.appendleft([index])
                        else:
                            yield _lost_run(sweep, base, index,
                                            f"its worker process died on each of {self.tries} "
                                            f"tries ({_died(code)})")
        finally:
            for worker in workers:
                worker.stop()


# How long a sweep waits for the first worker of a scheduler of the user's own, s
DASK_WORKER_WAIT = 30.0


def _check_dask_workers(client: Any, address: str) -> None:
    """Refuse a cluster with no worker (after waiting :data:`DASK_WORKER_WAIT` s for one) or
    with a worker that runs another quadpilot (or none): its rows would be recorded as this
    version's."""
    try:
        client.wait_for_workers(1, timeout=DASK_WORKER_WAIT)
    except TimeoutError:
        raise InputError(f"--scheduler {address}: no Dask worker is connected to it (waited "
                         f"{DASK_WORKER_WAIT:g} s); start one with `dask worker {address}`"
                         ) from None
    versions = client.get_versions(packages=["quadpilot"]).get("workers", {})
    ours = _quadpilot_version()
    for worker, found in sorted(versions.items()):
        theirs = (found.get("packages", {}) if isinstance(found, dict) else {}).get("quadpilot")
        if theirs != ours:
            raise InputError(f"--scheduler {address}: worker {worker} runs quadpilot "
                             f"{theirs or '(not installed)'}, not this quadpilot {ours}: "
                             "install the same version on every worker")


def _run_batch_rows(sweep: Sweep, base: Mapping[str, Any], indices: Sequence[int]
                    ) -> list[dict[str, Any]]:
    """A Dask task: the rows of a batch of runs (:func:`run_batch`), flown on one thread (Dask
    gives each of its threads a core)."""
    import numba

    numba.set_num_threads(1)
    return list(run_batch(sweep, base, indices))


class DaskEngine(Engine):
    """Dask distributed: a scheduler at ``address``, or a local cluster of ``workers``.

    A run whose worker dies is flown again by Dask; when it has killed workers more often than
    Dask allows (``distributed.scheduler.allowed-failures``, 3 by default), it is recorded as an
    ``error`` row.  Dask holds every run queued on a dying worker against it, so a scheduler of
    one's own should run with ``distributed.scheduler.worker-saturation: 1.0`` (the local
    cluster does)."""

    def __init__(self, address: str | None, workers: int):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError("Dask is not installed: pip install 'quadpilot[dask]' to use "
                             "--scheduler or --dask") from None
        import dask

        self.cluster: Any = None
        self.client: Any = None
        if address is None:
            _check_main_guard(str(dask.config.get("distributed.worker.multiprocessing-method",
                                                  "spawn")))
            # one run at a time on each worker, none queued behind it: when a worker dies, only
            # the run it was flying is held against (Dask counts every run the worker held)
            try:
                with _sigint_blocked(starting_processes=True), dask.config.set(
                        {"distributed.scheduler.worker-saturation": 1.0}):
                    self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                                processes=True, dashboard_address=None)
                    self.client = Client(self.cluster)
            except BaseException:  # Ctrl-C while the cluster started: leave nothing running
                with sigint_ignored():
                    self.close()
                raise
        else:
            try:
                self.client = Client(address, timeout=10)
            except (OSError, ValueError) as error:  # unreachable, or not an address
                raise InputError(f"--scheduler {address}: cannot connect: {error}") from None
            try:
                _check_dask_workers(self.client, address)
            except BaseException:
                self.close()
                raise

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Generator[dict[str, Any], None, None]:
        from dask.distributed import as_completed
        from distributed import KilledWorker

        threads = sum(int(count) for count in self.client.nthreads().values())
        futures: dict[Any, list[int]] = {}

        def submit(batch: list[int]) -> Any:
            future = self.client.submit(_run_batch_rows, sweep, base, batch, pure=False)
            futures[future] = batch
            return future

        running = as_completed([submit(batch) for batch in batches(indices, threads or 1)])
        for future in running:
            batch = futures.pop(future)
            try:
                rows: list[dict[str, Any]] = future.result()
            except KilledWorker as error:
                if len(batch) > 1:  # which run killed it is not known: each alone
                    for index in batch:
                        running.add(submit([index]))
                    continue
                allowed = getattr(error, "allowed_failures", None)
                tries = f"each of {allowed + 1}" if isinstance(allowed, int) else "every"
                rows = [_lost_run(sweep, base, batch[0],
                                  f"its Dask worker died on {tries} tries (KilledWorker)")]
            yield from rows

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None


@dataclass
class SweepProgress:
    """How far a sweep is: ``done`` of ``total`` runs are in the results, ``resumed`` of them
    were there before this call; ``failed`` of the new ones did not complete."""

    total: int
    done: int = 0
    failed: int = 0
    resumed: int = 0

    @property
    def new(self) -> int:
        """The runs this call has added."""
        return self.done - self.resumed


def _columns(sweep: Sweep) -> list[str]:
    return ["run", *sweep.columns(), "wind_seed", "sensor_seed", *SUMMARY_FIELDS, "status",
            "error"]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def _records(text: str) -> Iterator[tuple[str, list[str] | None]]:
    """Each CSV record of ``text`` with its exact text; the fields are None for a record that
    cannot be parsed (a quote left open by a torn write, for instance)."""
    lines = text.split("\n")
    pieces = [line + "\n" for line in lines[:-1]] + ([lines[-1]] if lines[-1] else [])
    taken: list[str] = []

    def feed() -> Iterator[str]:
        for piece in pieces:
            taken.append(piece)
            yield piece

    reader = csv.reader(feed(), strict=True)
    while True:
        try:
            fields: list[str] | None = next(reader)
        except StopIteration:
            return
        except csv.Error:
            fields = None
        yield "".join(taken), fields
        taken.clear()


def _existing(path: Path, columns: list[str], total: int) -> set[int]:
    """The runs already in ``path``, after cutting it back to its whole rows.

    A row is kept if it is complete (it ends with its line break: a crash in mid-write leaves
    the last row without one), has every column, and is the first row of its run.  When the file
    holds anything else, it is rewritten (atomically) with the header and the kept rows, each
    byte for byte as it was, so that the rows appended next start on a line of their own; a file
    of whole rows is left untouched."""
    if not path.exists():
        return set()
    original = path.read_bytes()
    text = original.decode("utf-8", errors="surrogateescape")
    kept: list[str] = []
    done: set[int] = set()
    for number, (raw, fields) in enumerate(_records(text)):
        whole = fields is not None and raw.endswith("\n")
        if number == 0:
            if whole and fields == columns:
                kept.append(raw)
                continue
            if not whole and (",".join(columns) + "\r\n").startswith(raw):
                break  # a header cut short: nothing was recorded yet
            raise InputError(f"{path}: its columns are not this sweep's (use --force to start "
                             "over)")
        if (whole and fields is not None and len(fields) == len(columns) and fields[0].isdigit()
                and int(fields[0]) < total and int(fields[0]) not in done):
            done.add(int(fields[0]))
            kept.append(raw)
    if not kept:  # not even a whole header: start the file again
        path.unlink()
        return set()
    cleaned = "".join(kept).encode("utf-8", errors="surrogateescape")
    if cleaned != original:

        def write(temporary: Path) -> None:
            with open(temporary, "wb") as handle:
                handle.write(cleaned)
                handle.flush()
                os.fsync(handle.fileno())

        atomic_write(path, write)
    return done


def _prepare_folder(folder: Path) -> None:
    """Make the output folder, or say in one line why it cannot be made."""
    refuse_path_under_a_file(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"{folder}: cannot make the output folder: "
                         f"{error.strerror or error}") from None


# How a sweep's runs draw their values, written in sweep.json: replicate k (run i % runs) of every
# grid cell shares its draws and its turbulence seed.  A grid sweep's folder whose sweep.json does
# not say so was begun when every run drew its own, and resuming it would mix the two.
DRAWS = "paired by replicate"


def _check_stamp(folder: Path, stamp_path: Path, fingerprint: str, version: str,
                 has_grid: bool) -> None:
    try:
        stamp = json.loads(stamp_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise InputError(f"{stamp_path}: cannot be read ({error}); use --force to start "
                         "over") from None
    made_by = stamp.get("quadpilot") if isinstance(stamp, dict) else None
    if made_by != version:
        raise InputError(f"{folder}: holds results of quadpilot {made_by or '(an older version)'}"
                         f", not of this quadpilot {version}; resume it with that version, or "
                         "use --force to start over")
    if stamp.get("fingerprint") != fingerprint:
        raise InputError(f"{folder}: holds results of a different sweep (or scenario); "
                         "use --force to start over")
    if has_grid and stamp.get("draws") != DRAWS:  # without a grid the two ways draw alike
        drawn = (f"draws {stamp['draws']!r}" if "draws" in stamp
                 else "each run its own draws")
        raise InputError(f"{folder}: holds results whose runs were drawn another way ({drawn}, "
                         f"not {DRAWS}: the same draws in replicate k of every grid cell); use "
                         "--force to start over")


def run_sweep(
    sweep_file: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask: bool = False,
    force: bool = False,
    progress: Callable[[SweepProgress], None] | None = None,
) -> Path:
    """Run (or resume) a sweep into folder ``out``: ``results.csv`` (one row a run, appended as
    runs finish), ``results.parquet`` (when pyarrow is installed), ``report.md`` and its figures.
    Returns the results file.

    ``progress`` is called once before the first new run (with the runs already in the folder)
    and after each run.  Raises ``InputError`` for a bad sweep file or folder, and when every run
    of the sweep is ``invalid``; ``QuadpilotError`` when called from a script without an
    ``if __name__ == "__main__":`` guard."""
    if _starting_a_worker():  # a worker re-running an unguarded script: tell the parent so
        raise SystemExit(_UNGUARDED_EXIT)
    sweep, scenario, fingerprint = load_sweep(sweep_file)
    version = _quadpilot_version()
    folder = Path(out)
    refuse_path_under_a_file(folder)
    # a scheduler of the user's own is reached (and its workers checked) before anything is
    # written: a wrong address or a cluster without workers leaves no folder behind
    cluster = DaskEngine(scheduler, workers) if scheduler else None
    try:
        return _run_sweep(sweep, scenario, fingerprint, version, folder, sweep_file, cluster,
                          workers=workers, dask=dask, force=force, progress=progress)
    finally:
        if cluster is not None:
            cluster.close()


def _run_sweep(sweep: Sweep, scenario: Scenario, fingerprint: str, version: str, folder: Path,
               sweep_file: str | os.PathLike[str], cluster: Engine | None, *, workers: int,
               dask: bool, force: bool, progress: Callable[[SweepProgress], None] | None
               ) -> Path:
    """:func:`run_sweep` once the sweep is read and the cluster (if any) reached."""
    results_path = folder / RESULTS_FILE
    stamp_path = folder / SWEEP_STAMP
    _prepare_folder(folder)
    if force:
        for name in (RESULTS_FILE, "results.parquet", SWEEP_STAMP, "report.md", SCENE_FILE,
                     VIEW_FILE, *SWEEP_FIGURES):
            (folder / name).unlink(missing_ok=True)
        shutil.rmtree(folder / TRACKS_FOLDER, ignore_errors=True)
    if stamp_path.exists():
        _check_stamp(folder, stamp_path, fingerprint, version, bool(sweep.grid))
    elif results_path.exists():
        raise InputError(f"{folder}: holds a results.csv but no sweep.json, so which sweep it "
                         "belongs to is unknown; use --force to start over")
    else:
        write_json(stamp_path, {"fingerprint": fingerprint, "quadpilot": version,
                                "draws": DRAWS, "sweep": sweep.model_dump(mode="json")})
    write_json(folder / SCENE_FILE, scenario_scene(scenario))  # the base scenario, for the replay
    for left in (folder / TRACKS_FOLDER).glob(".run-*.part"):  # a track cut short by a crash
        left.unlink(missing_ok=True)
    columns = _columns(sweep)
    done = _existing(results_path, columns, sweep.total_runs())
    todo = [index for index in range(sweep.total_runs()) if index not in done]
    state = SweepProgress(total=sweep.total_runs(), done=len(done), resumed=len(done))
    if progress is not None:
        progress(state)
    if todo:
        engine: Engine = cluster or (DaskEngine(None, workers) if dask
                                     else LocalEngine(workers))
        new_rows = engine.results(sweep, _base_data(scenario), todo)
        new_file = not results_path.exists()
        try:
            with open(results_path, "a", encoding="utf-8", newline="") as handle:
                writer = csv.writer(handle)
                if new_file:
                    writer.writerow(columns)
                for row in new_rows:
                    with _sigint_blocked():  # Ctrl-C comes after the row is written and counted
                        _keep_track(folder, row)  # before its row: a row always has its track
                        writer.writerow([_cell(row.get(column)) for column in columns])
                        handle.flush()
                        os.fsync(handle.fileno())
                        state.done += 1
                        state.failed += row.get("status") not in ("completed",)
                        if progress is not None:
                            progress(state)
        finally:
            with sigint_ignored():  # a second Ctrl-C must not leave workers behind
                new_rows.close()
                engine.close()
    rows = _finish(folder, sweep, columns)
    if rows and all(row["status"] == "invalid" for row in rows):
        reason = (rows[0]["error"].splitlines() or [""])[0]
        raise InputError(f"{sweep_file}: every run is invalid (see {results_path}); run "
                         f"{rows[0]['run']}: {reason}")
    return results_path


def track_path(folder: str | os.PathLike[str], run: int) -> Path:
    """Where a sweep in ``folder`` keeps run ``run``'s track: ``tracks/run-000042.npy``, a
    float32 (n, 4) array [t s, x north m, y east m, altitude m] through about
    :data:`TRACK_POINTS` rows of the run's log (none for a run that never flew)."""
    return Path(folder) / TRACKS_FOLDER / f"run-{run:06d}.npy"


def _keep_track(folder: Path, row: dict[str, Any]) -> None:
    """Write ``row``'s track (taken out of the row) whole, or remove a stale one of its run (a
    run flown before, whose row was never written)."""
    track = row.pop("track", None)
    path = track_path(folder, int(row["run"]))
    if track is None:
        path.unlink(missing_ok=True)
        return

    def write(temporary: Path) -> None:
        with open(temporary, "wb") as handle:
            np.save(handle, np.asarray(track, dtype=np.float32))
            handle.flush()
            os.fsync(handle.fileno())  # on the disk before its row, as the row is

    atomic_write(path, write)


def read_track(folder: str | os.PathLike[str], run: int) -> np.ndarray | None:
    """Run ``run``'s kept track (see :func:`track_path`), or None when there is none or it
    cannot be read as one."""
    try:
        track = np.load(track_path(folder, run), allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if track.ndim != 2 or track.shape[1] != 4 or not np.issubdtype(track.dtype, np.floating):
        return None
    return np.asarray(track, dtype=np.float64)


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a results.csv, sorted by run."""
    with open(path, encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return sorted(rows, key=lambda row: int(row["run"]))


def _numbers(rows: Iterable[Mapping[str, str]], column: str) -> np.ndarray:
    values = [float(row[column]) for row in rows if row.get(column) not in (None, "")]
    return np.asarray(values, dtype=np.float64)


def _finish(folder: Path, sweep: Sweep, columns: list[str]) -> list[dict[str, str]]:
    """Write the parquet table and the report; return the rows, sorted by run."""
    rows = read_results(folder / RESULTS_FILE)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:
        table = pa.table({column: [row[column] for row in rows] for column in columns})
        atomic_write(folder / "results.parquet", lambda temporary: pq.write_table(table,
                                                                                 temporary))
    _report(folder, sweep, rows)
    return rows


def _report(folder: Path, sweep: Sweep, rows: list[dict[str, str]]) -> None:
    total = len(rows)
    # "completed" means every waypoint reached, clear of the hurdles and on track
    success = [row for row in rows if row["status"] == "completed"]
    statuses: dict[str, int] = {}
    for row in rows:
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    lines = [f"# Sweep of {sweep.scenario}: {total} runs", "",
             f"Success (completed, every waypoint reached, no collision): {len(success)} of "
             f"{total} ({100 * len(success) / max(total, 1):.1f} %).", "",
             "| status | runs |", "|---|---|",
             *(f"| {status} | {count} |" for status, count in sorted(statuses.items())), "",
             "| figure | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|"]
    for column in ("min_clearance_m", "rms_cross_track_m", "max_cross_track_m", "path_ratio",
                   "flight_time_s", "touchdown_speed_mps", "wind_speed_mean_mps",
                   "wind_speed_max_mps"):
        values = _numbers(rows, column)
        if values.size and (not column.startswith("wind_") or values.any()):  # not in still air
            q = np.percentile(values, [0, 5, 50, 95, 100])
            lines.append(f"| {column} | " + " | ".join(f"{v:.4g}" for v in q) + " |")
    lines.append("")
    cells = _rows_by_cell(sweep, rows) if sweep.grid else None
    figures = sweep_figures(rows, folder, cells=cells, cell_paths=list(sweep.grid))
    if cells is not None:
        lines += _cell_table(sweep, cells, rows)
        lines += [f"![{name}]({name})" for name in figures if name == CELLS_FIGURE]
        lines.append("")
    failures = [row for row in rows if row["status"] != "completed"][:20]
    if failures:
        lines += ["Runs that did not succeed (up to 20):", ""]
        lines += [f"- run {row['run']}: {row['status']}: {row['error'] or 'no reason recorded'}"
                  for row in failures]
        lines.append("")
    lines += [f"![{name}]({name})" for name in figures if name != CELLS_FIGURE]
    text = "\n".join(lines) + "\n"

    def write(temporary: Path) -> None:
        temporary.write_text(text, encoding="utf-8")

    atomic_write(folder / "report.md", write)


def _cell_value_text(value: Any) -> str:
    """A grid value as the report shows it: a text as it is, null as ``none``, anything else as
    JSON (``1.5``, ``[0, 1, 2]``)."""
    if value is None:
        return "none"
    return value if isinstance(value, str) else json.dumps(value)


def _rows_by_cell(sweep: Sweep, rows: list[dict[str, str]]
                  ) -> list[tuple[tuple[str, ...], list[dict[str, str]]]]:
    """Each grid cell (its values as text) with its rows, in grid order; a cell none of whose
    runs is in ``rows`` has no rows."""
    cells = grid_cells(sweep)
    members: list[list[dict[str, str]]] = [[] for _ in cells]
    for row in rows:
        members[int(row["run"]) // sweep.runs].append(row)
    return [(tuple(_cell_value_text(value) for value in cell), cell_rows)
            for cell, cell_rows in zip(cells, members, strict=True)]


def _percentile_text(rows: list[dict[str, str]], column: str, q: float) -> str:
    values = _numbers(rows, column)
    return f"{np.percentile(values, q):.4g}" if values.size else "–"


def _cell_table(sweep: Sweep, cells: list[tuple[tuple[str, ...], list[dict[str, str]]]],
                rows: list[dict[str, str]]) -> list[str]:
    """The report's table of one row per grid cell, with the line that says how it is made."""
    with_hurdles = _numbers(rows, "min_clearance_m").size > 0
    estimated = _numbers(rows, "estimation_rms_horizontal_m").size > 0  # flown on an estimator
    # each column's heading and how it is made from the cell's rows
    columns: list[tuple[str, Callable[[list[dict[str, str]]], str]]] = [
        ("runs", lambda cell: str(len(cell))),
        ("completed %", lambda cell: _share_text(cell, "completed")),
        ("crashed %", lambda cell: _share_text(cell, "crashed")),
        ("RMS cross-track p50 [m]", lambda cell: _percentile_text(cell, "rms_cross_track_m", 50)),
        ("RMS cross-track p95 [m]", lambda cell: _percentile_text(cell, "rms_cross_track_m", 95)),
        ("largest cross-track p95 [m]",
         lambda cell: _percentile_text(cell, "max_cross_track_m", 95)),
        *([("min clearance p1 [m]", lambda cell: _percentile_text(cell, "min_clearance_m", 1))]
          if with_hurdles else []),
        ("largest tilt p95 [deg]", lambda cell: _percentile_text(cell, "max_tilt_deg", 95)),
        ("saturated fraction", _mean_saturated_text),
        ("flight time p50 [s]", lambda cell: _percentile_text(cell, "flight_time_s", 50)),
        *([("estimate horizontal RMS p50 [m]",
            lambda cell: _percentile_text(cell, "estimation_rms_horizontal_m", 50)),
           ("GPS horizontal RMS p50 [m]",
            lambda cell: _percentile_text(cell, "gps_rms_horizontal_m", 50)),
           ("mean NEES", lambda cell: _mean_text(cell, "estimation_nees_mean"))]
          if estimated else []),
    ]
    header = [*sweep.grid, *(name for name, _ in columns)]
    lines = ["## By grid cell", "", _table_row(header), _table_row(["---"] * len(header))]
    for values, cell_rows in cells:
        lines.append(_table_row([*values, *(text(cell_rows) for _, text in columns)]))
    lines += ["", "One row per grid cell, in run order. Percentiles: numpy's `percentile` "
              "(linear) over the cell's runs that have the value, whatever their status; "
              "saturated fraction and mean NEES (the EKF's, 9 when consistent): the mean over "
              "the cell's flown runs that have it; completed % and "
              "crashed % of all the cell's runs, invalid and error ones included; –: no run of "
              "the cell has the value.", ""]
    return lines


def _share_text(rows: list[dict[str, str]], status: str) -> str:
    if not rows:
        return "–"
    return f"{100 * sum(row['status'] == status for row in rows) / len(rows):.1f}"


def _mean_text(rows: list[dict[str, str]], column: str) -> str:
    values = _numbers(rows, column)
    return f"{values.mean():.4g}" if values.size else "–"


def _mean_saturated_text(rows: list[dict[str, str]]) -> str:
    return _mean_text(rows, "saturated_fraction")


def _table_row(cells: Iterable[str]) -> str:
    return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"


def sweep_rate(start: float, progress: SweepProgress) -> float:
    """New runs finished per second since ``start`` (a perf_counter reading)."""
    return progress.new / max(time.perf_counter() - start, 1e-9)
