"""Sweeps: many flights of one scenario with fields drawn at random or on a grid.

A sweep file names a base scenario, the number of runs, a seed, and the fields to vary by their
dotted path in the scenario.  Run i's values depend only on the seed and i (``default_rng([seed,
i])``), so the results are the same whatever the number or order of workers.  Every finished run
is appended to ``results.csv`` at once (and flushed to disk), so an interrupted sweep keeps every
finished run, and running the same command again runs only what is missing.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pydantic
import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

from quadpilot._types import Number
from quadpilot.errors import InputError, QuadpilotError, describe_validation_error
from quadpilot.io import atomic_write, write_json
from quadpilot.scenario import BUILT_IN, Scenario, load_scenario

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
    "reached_all_waypoints", "waypoints_reached", "flight_time_s", "path_length_m",
    "rms_cross_track_m", "max_cross_track_m", "max_tilt_deg", "saturated_fraction", "collided",
    "min_clearance_m", "detections", "inserted_waypoints", "reference_length_m", "path_ratio",
    "wall_time_s",
)
# A row's status: a flight's ("completed", "time_limit", "no_route", "diverged"), or "invalid"
# for a draw no scenario accepts, or "error" for anything else that went wrong in the run.


def _set_path(data: Any, path: str, value: Any) -> None:
    """Set the field at dotted ``path`` (list indices as numbers) in plain scenario data.

    A vehicle given as a preset name becomes ``{preset: name}`` so that its fields can be set;
    missing mapping keys are created (controller overrides are sparse), and a key the scenario
    does not have is then reported by the scenario's own validation."""
    keys: list[Any] = [int(key) if key.isdigit() else key for key in path.split(".")]
    if keys[0] == "vehicle" and len(keys) > 1 and isinstance(data.get("vehicle"), str):
        data["vehicle"] = {"preset": data["vehicle"]}
    target = data
    for key in keys[:-1]:
        if isinstance(target, dict) and isinstance(key, str):
            target = target.setdefault(key, {})
        elif isinstance(target, list) and isinstance(key, int) and 0 <= key < len(target):
            target = target[key]
        else:
            raise InputError(f"path {path!r}: there is no {key!r} there")
    last = keys[-1]
    in_list = isinstance(target, list) and isinstance(last, int) and 0 <= last < len(target)
    if not (in_list or (isinstance(target, dict) and isinstance(last, str))):
        raise InputError(f"path {path!r}: there is no {last!r} there")
    target[last] = value


def _get_path(data: Any, path: str) -> Any:
    target = data
    for key in path.split("."):
        try:
            target = target[int(key)] if key.isdigit() else target[key]
        except (KeyError, IndexError, TypeError):
            return None
    return target


def draw_run(sweep: Sweep, base: Mapping[str, Any], index: int) -> tuple[dict[str, Any],
                                                                           dict[str, Any]]:
    """The scenario data of run ``index`` and the values drawn for it, by path."""
    data = json.loads(json.dumps(base))  # a deep copy of plain data
    values: dict[str, Any] = {}
    grid_index, _ = divmod(index, sweep.runs)
    combinations = list(itertools.product(*sweep.grid.values())) if sweep.grid else [()]
    for path, value in zip(sweep.grid, combinations[grid_index], strict=True):
        _set_path(data, path, value)
        values[path] = value
    rng = np.random.default_rng([sweep.seed, index])
    for path, distribution in sweep.vary.items():
        value = distribution.draw(rng, _get_path(data, path))
        _set_path(data, path, value)
        values[path] = value
    return data, values


def run_one(sweep: Sweep, base: Mapping[str, Any], index: int) -> dict[str, Any]:
    """Fly run ``index`` and return its row of the results table (it never raises for a bad
    draw or a failed flight: the row says what happened)."""
    from quadpilot.mission import fly

    row: dict[str, Any] = {"run": index}
    try:
        data, values = draw_run(sweep, base, index)
    except InputError as error:
        return {**row, "status": "invalid", "error": str(error)}
    row.update(values)
    try:
        scenario = Scenario.model_validate(data)
        summary = fly(scenario).summary()
    except pydantic.ValidationError as error:
        return {**row, "status": "invalid", "error": describe_validation_error(error, "run")}
    except QuadpilotError as error:
        return {**row, "status": "invalid", "error": str(error)}
    except Exception as error:  # a bug must not stop the other runs; the row keeps the reason
        return {**row, "status": "error", "error": f"{type(error).__name__}: {error}"}
    row.update({name: summary[name] for name in SUMMARY_FIELDS})
    row["status"] = summary["status"]
    row["error"] = summary["reason"]
    return row


def load_sweep(path: str | os.PathLike[str]) -> tuple[Sweep, Scenario, str]:
    """The sweep file, its base scenario, and a fingerprint of both (for resuming)."""
    source = Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as error:
        raise InputError(f"{source}: cannot be read: {error}") from None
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
    # every path must name a field: a misspelt one is a mistake in the file, not a bad draw
    try:
        data, _ = draw_run(sweep, base, 0)
    except InputError as error:
        raise InputError(f"{source}: {error}") from None
    try:
        Scenario.model_validate(data)
    except pydantic.ValidationError as error:
        unknown = [".".join(map(str, item["loc"])) for item in error.errors()
                   if item["type"] == "extra_forbidden"]
        if unknown:
            raise InputError(f"{source}: vary/grid path {unknown[0]!r} is not a scenario "
                             "field") from None
    fingerprint = hashlib.sha256(json.dumps(
        {"sweep": sweep.model_dump(mode="json"), "scenario": base}, sort_keys=True).encode()
    ).hexdigest()
    return sweep, scenario, fingerprint


def _base_data(scenario: Scenario) -> dict[str, Any]:
    data: dict[str, Any] = scenario.model_dump(mode="json")
    return data


class Engine:
    """Runs ``run_one`` for many indices and yields the rows as they finish."""

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Iterator[dict[str, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers."""


class LocalEngine(Engine):
    """Worker processes on this machine.  A worker that dies (killed, out of memory) takes its
    run with it; the pool is started again and the missing runs are flown again."""

    def __init__(self, workers: int):
        self.workers = workers

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Iterator[dict[str, Any]]:
        remaining = list(indices)
        restarts = 0
        while remaining:
            finished: set[int] = set()
            pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"))
            try:
                pending: dict[Future[dict[str, Any]], int] = {}
                queue = iter(remaining)
                for index in itertools.islice(queue, 2 * self.workers):
                    pending[pool.submit(run_one, sweep, base, index)] = index
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = pending.pop(future)
                        row = future.result()  # BrokenProcessPool if a worker died
                        finished.add(index)
                        yield row
                        following = next(queue, None)
                        if following is not None:
                            pending[pool.submit(run_one, sweep, base, following)] = following
                remaining = []
            except BrokenProcessPool:
                restarts += 1
                if restarts > 10:
                    raise QuadpilotError("the sweep's worker processes keep dying") from None
                remaining = [index for index in remaining if index not in finished]
            finally:
                pool.shutdown(wait=False, cancel_futures=True)


class DaskEngine(Engine):
    """Dask distributed: a scheduler at ``address``, or a local cluster of ``workers``."""

    def __init__(self, address: str | None, workers: int):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError("Dask is not installed: pip install 'quadpilot[dask]' to use "
                             "--scheduler or --dask") from None
        self.cluster: Any = None
        if address is None:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=10)
            except OSError as error:
                raise InputError(f"--scheduler {address}: cannot connect: {error}") from None

    def results(self, sweep: Sweep, base: Mapping[str, Any], indices: list[int]
                ) -> Iterator[dict[str, Any]]:
        from dask.distributed import as_completed

        futures = [self.client.submit(run_one, sweep, base, index, pure=False)
                   for index in indices]
        for future in as_completed(futures):
            yield future.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@dataclass
class SweepProgress:
    total: int
    done: int = 0
    failed: int = 0


def _columns(sweep: Sweep) -> list[str]:
    return ["run", *sweep.columns(), *SUMMARY_FIELDS, "status", "error"]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def _existing(path: Path, columns: list[str]) -> set[int]:
    if not path.exists():
        return set()
    with open(path, encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header != columns:
            raise InputError(f"{path}: its columns are not this sweep's (use --force to start "
                             "over)")
        done = set()
        for record in reader:
            if len(record) == len(columns) and record[0].isdigit():
                done.add(int(record[0]))
        return done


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
    Returns the results file."""
    sweep, scenario, fingerprint = load_sweep(sweep_file)
    folder = Path(out)
    results_path = folder / "results.csv"
    stamp_path = folder / "sweep.json"
    if force and folder.exists():
        for name in ("results.csv", "results.parquet", "sweep.json", "report.md"):
            (folder / name).unlink(missing_ok=True)
    folder.mkdir(parents=True, exist_ok=True)
    if stamp_path.exists():
        stamp = json.loads(stamp_path.read_text(encoding="utf-8"))
        if stamp.get("fingerprint") != fingerprint:
            raise InputError(f"{folder}: holds results of a different sweep (or scenario); "
                             "use --force to start over")
    else:
        write_json(stamp_path, {"fingerprint": fingerprint, "sweep": sweep.model_dump(
            mode="json")})
    columns = _columns(sweep)
    done = _existing(results_path, columns)
    todo = [index for index in range(sweep.total_runs()) if index not in done]
    state = SweepProgress(total=sweep.total_runs(), done=len(done))
    if todo:
        engine: Engine = (DaskEngine(scheduler, workers) if (scheduler or dask)
                          else LocalEngine(workers))
        base = _base_data(scenario)
        new_file = not results_path.exists()
        try:
            with open(results_path, "a", encoding="utf-8", newline="") as handle:
                writer = csv.writer(handle)
                if new_file:
                    writer.writerow(columns)
                for row in engine.results(sweep, base, todo):
                    writer.writerow([_cell(row.get(column)) for column in columns])
                    handle.flush()
                    os.fsync(handle.fileno())
                    state.done += 1
                    state.failed += row.get("status") not in ("completed",)
                    if progress is not None:
                        progress(state)
        finally:
            engine.close()
    _finish(folder, sweep, columns)
    return results_path


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a results.csv, sorted by run."""
    with open(path, encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return sorted(rows, key=lambda row: int(row["run"]))


def _numbers(rows: Iterable[Mapping[str, str]], column: str) -> np.ndarray:
    values = [float(row[column]) for row in rows if row.get(column) not in (None, "")]
    return np.asarray(values, dtype=np.float64)


def _finish(folder: Path, sweep: Sweep, columns: list[str]) -> None:
    rows = read_results(folder / "results.csv")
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


def _report(folder: Path, sweep: Sweep, rows: list[dict[str, str]]) -> None:
    from quadpilot.plots import sweep_figures

    total = len(rows)
    success = [row for row in rows if row["status"] == "completed"
               and row["reached_all_waypoints"] == "True" and row["collided"] != "True"]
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
                   "flight_time_s"):
        values = _numbers(rows, column)
        if values.size:
            q = np.percentile(values, [0, 5, 50, 95, 100])
            lines.append(f"| {column} | " + " | ".join(f"{v:.4g}" for v in q) + " |")
    lines.append("")
    failures = [row for row in rows if row not in success][:20]
    if failures:
        lines += ["Runs that did not succeed (up to 20):", ""]
        lines += [f"- run {row['run']}: {row['status']}: {row['error'] or 'collided'}"
                  for row in failures]
        lines.append("")
    for name in sweep_figures(rows, folder):
        lines.append(f"![{name}]({name})")
    text = "\n".join(lines) + "\n"

    def write(temporary: Path) -> None:
        temporary.write_text(text, encoding="utf-8")

    atomic_write(folder / "report.md", write)


def sweep_rate(start: float, progress: SweepProgress) -> float:
    """Runs finished per second since ``start`` (a perf_counter reading)."""
    return progress.done / max(time.perf_counter() - start, 1e-9)
