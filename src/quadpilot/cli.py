"""The ``quadpilot`` command line."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import numpy as np
import pydantic
import typer
from rich.console import Console
from rich.table import Table

import quadpilot
from quadpilot.control import Controller
from quadpilot.drawing import FigureProcesses
from quadpilot.environment import Environment
from quadpilot.errors import InputError, describe_validation_error, problem_words
from quadpilot.experiments import (
    ATTITUDE_AXES,
    UNITS,
    Axis,
    StepResult,
    experiment_environment,
    experiment_vehicle,
    step_experiment,
)
from quadpilot.flight import Flight, FlightCrashed, FlightDiverged
from quadpilot.io import require_parquet, staged_directory, write_json
from quadpilot.mission import FlightInterrupted, Mission
from quadpilot.mission import fly as fly_mission
from quadpilot.scenario import Scenario, built_in_scenarios, load_scenario, scenario_schema
from quadpilot.sensors import ESTIMATOR_TYPES
from quadpilot.sensors import PRESETS as SENSOR_PRESETS
from quadpilot.simulation import ATTITUDES, open_loop
from quadpilot.vehicle import DEFAULT_PRESET, PRESETS, Vehicle

if TYPE_CHECKING:
    from quadpilot.wind import Wind

EXIT_BAD_INPUT = 2
EXIT_FLIGHT_FAILED = 1
EXIT_INTERRUPTED = 130

app = typer.Typer(
    help="quadpilot: a fast 6-DOF quadrotor simulator and autopilot.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help is plain text: "quadpilot[parquet]", "[default: ...]" stay
)
console = Console()
errors = Console(stderr=True)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    errors.print(f"quadpilot: {message}", markup=False, highlight=False, soft_wrap=True)
    raise SystemExit(code)  # not typer.Exit: the parser turns Ctrl-C into that, silently


@contextlib.contextmanager
def _bad_input_is_one_line(source: str) -> Iterator[None]:
    """Turn quadpilot's input errors into one line on stderr and exit code 2."""
    try:
        yield
    except pydantic.ValidationError as error:
        _fail(describe_validation_error(error, source))
    except InputError as error:
        _fail(str(error))


def _version(value: bool) -> None:
    if value:
        console.print(f"quadpilot {quadpilot.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """quadpilot: a fast 6-DOF quadrotor simulator and autopilot."""


@app.command()
def vehicles() -> None:
    """List the built-in vehicle presets."""
    table = Table("preset", "mass kg", "arm m", "hover rad/s", "max rad/s", "motor lag s")
    env = Environment()
    for name in Vehicle.presets():
        vehicle = Vehicle.preset(name)
        top = "unlimited" if vehicle.rotor_speed_max is None else f"{vehicle.rotor_speed_max:.0f}"
        table.add_row(name, f"{vehicle.mass:g}", f"{vehicle.arm_length:g}",
                      f"{vehicle.hover_rotor_speed(env):.1f}", top,
                      f"{vehicle.motor_time_constant:g}")
    console.print(table)
    for name in Vehicle.presets():
        console.print(f"[bold]{name}[/bold]: {PRESETS[name]['source']}", highlight=False)


def _parse_rotor_speeds(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise InputError(f"--rotor-speeds: {text!r} is not four comma-separated numbers") from None
    if len(values) != 4:
        raise InputError(f"--rotor-speeds: expected four numbers (rad/s), got {len(values)}")
    return values


def _write_flight(flight: Flight, folder: Path, parquet: bool) -> None:
    flight.to_csv(folder / "flight.csv")
    if parquet:
        flight.to_parquet(folder / "flight.parquet")


def _vehicle(name: str) -> Vehicle:
    try:
        return Vehicle.preset(name)
    except pydantic.ValidationError:
        raise
    except ValueError as error:
        raise InputError(f"--vehicle: {error}") from None


def _experiment_vehicle(name: str, aerodynamics: bool) -> Vehicle:
    _vehicle(name)  # an unknown preset is told as --vehicle's
    return experiment_vehicle(name, aerodynamics=aerodynamics)


# The flags that turn the air on for the paper's experiments, and the Wind field each sets
_WIND_FLAGS = {"speed": "--wind", "from_direction": "--wind-from", "turbulence": "--turbulence",
               "seed": "--wind-seed"}


def _wind(speed: float | None, from_direction: float | None, turbulence: str | None,
          seed: int | None) -> Wind | None:
    """The wind of the --wind, --wind-from, --turbulence and --wind-seed flags (None: still
    air); a bad value is an InputError naming the flag."""
    if speed is None and turbulence is None:
        for value, flag in ((from_direction, "--wind-from"), (seed, "--wind-seed")):
            if value is not None:
                raise InputError(f"{flag}: needs --wind SPEED or --turbulence (still air has "
                                 "no direction and no turbulence to seed)")
        return None
    from quadpilot.wind import Wind

    fields = {"speed": speed, "from_direction": from_direction, "turbulence": turbulence,
              "seed": seed}
    try:
        return Wind.model_validate({key: value for key, value in fields.items()
                                    if value is not None})
    except pydantic.ValidationError as error:
        problems = []
        for item in error.errors():
            field = str(item["loc"][0]) if item["loc"] else ""
            problems.append(f"{_WIND_FLAGS.get(field, '--wind')}: {problem_words(item)}")
        raise InputError("; ".join(problems)) from None


AerodynamicsOption = Annotated[
    bool,
    typer.Option("--aerodynamics", help="Fly with the vehicle preset's aerodynamic drag "
                                        "(default: the paper's drag-free model)."),
]
WindOption = Annotated[
    float | None,
    typer.Option("--wind", metavar="SPEED", help="Mean wind speed, m/s, at 6.096 m (20 ft), with "
                                                 "the log law's shear (default: still air)."),
]
WindFromOption = Annotated[
    float | None,
    typer.Option("--wind-from", metavar="DEG",
                 help="Where the wind blows from, degrees clockwise from north (270: a west "
                      "wind, blowing east) [default: 0, a north wind]."),
]
TurbulenceOption = Annotated[
    str | None,
    typer.Option("--turbulence", metavar="LEVEL",
                 help="Dryden turbulence of MIL-F-8785C: light, moderate or severe (W20 = 15, "
                      "30, 45 knots) (default: none)."),
]
WindSeedOption = Annotated[
    int | None, typer.Option("--wind-seed", help="Seed of the turbulence [default: the Wind's].")
]


ForceOption = Annotated[
    bool,
    typer.Option(help="Replace an existing output folder; without it a non-empty folder is "
                      "refused. Either way old and new files are never mixed."),
]
VehicleOption = Annotated[
    str, typer.Option("--vehicle", help="Vehicle preset (see `quadpilot vehicles`).")
]


@app.command("open-loop", help=(
    "Fly with fixed rotor speeds and no controller, and write flight.csv: the paper's "
    "\"validation through inputs and outputs\". By default the vehicle hovers at the starting "
    "altitude; unequal --rotor-speeds show how each rotor tilts and turns it."
))
def open_loop_command(
    vehicle_name: VehicleOption = DEFAULT_PRESET,
    duration: Annotated[float, typer.Option(help="Flight time, s.")] = 10.0,
    dt: Annotated[float, typer.Option(help="Integration step, s.")] = 0.001,
    altitude: Annotated[float, typer.Option(help="Starting altitude, m.")] = 10.0,
    rotor_speeds: Annotated[
        str | None,
        typer.Option(help="Four rotor speeds 'w1,w2,w3,w4' in rad/s (default: hover)."),
    ] = None,
    atmosphere: Annotated[str, typer.Option(help="coesa76 or none.")] = "coesa76",
    attitude_model: Annotated[str, typer.Option(
        "--attitude", help="quaternion (any attitude) or euler (the paper's Euler rates, "
        "singular at pitch ±90°).")] = "quaternion",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("quadpilot-out/open-loop"),
    force: ForceOption = False,
    parquet: Annotated[
        bool, typer.Option(help="Also write flight.parquet (needs quadpilot[parquet]).")
    ] = False,
) -> None:
    """The ``open-loop`` command (help above)."""
    with _bad_input_is_one_line("open-loop"):
        if attitude_model not in ATTITUDES:
            _fail(f"--attitude: must be 'quaternion' or 'euler', not {attitude_model!r}")
        vehicle = _vehicle(vehicle_name)
        try:
            environment = Environment(atmosphere=atmosphere)  # type: ignore[arg-type]
        except pydantic.ValidationError as error:
            _fail(describe_validation_error(error, "--atmosphere").replace(
                "--atmosphere: atmosphere: ", "--atmosphere: ", 1))
        if parquet:
            require_parquet()
        speeds = (
            [vehicle.hover_rotor_speed(environment, altitude)] * 4
            if rotor_speeds is None
            else _parse_rotor_speeds(rotor_speeds)
        )
        state0 = np.zeros(12)
        state0[2] = -altitude
        with staged_directory(out, force=force) as folder:
            started = time.perf_counter()
            failure: FlightDiverged | FlightCrashed | None = None
            try:
                flight = open_loop(vehicle, state0, speeds, duration, dt=dt,
                                   environment=environment,
                                   attitude_model=attitude_model)
            except (FlightDiverged, FlightCrashed) as error:
                failure = error
                flight = error.flight
            wall = time.perf_counter() - started
            _write_flight(flight, folder, parquet)
    final = flight.states[-1]
    console.print(
        f"flew {flight.t[-1]:.3f} s in {wall:.3f} s wall ({len(flight) - 1} steps); final "
        f"position x={final[0]:.3f} y={final[1]:.3f} altitude={flight.altitude[-1]:.3f} m, "
        f"roll={np.degrees(final[9]):.2f}° pitch={np.degrees(final[10]):.2f}° "
        f"yaw={np.degrees(final[11]):.2f}°"
    )
    console.print(f"wrote {out / 'flight.csv'}", highlight=False)
    if failure is not None:
        _fail(str(failure), EXIT_FLIGHT_FAILED)


def _step_summary(result: StepResult | None, axis: str, size: float, ideal: bool,
                  flight: Flight, failure: FlightDiverged | FlightCrashed | None
                  ) -> dict[str, object]:
    summary: dict[str, object] = {
        "axis": axis,
        "size": size,
        "unit": UNITS[axis],
        "ideal": ideal,
        "duration_s": float(flight.t[-1]),
        "saturated_fraction": float(np.mean(flight.column("saturated") > 0.5)),
        "status": "completed" if failure is None else failure.flight.status,
        "error": None if failure is None else str(failure),
    }
    if result is not None:
        info = result.info.as_dict()
        summary.update({
            "rise_time_s": info["rise_time"],
            "overshoot_percent": info["overshoot_percent"],
            "settling_time_s": info["settling_time"],
            "settling_band": info["band"],
            "steady_state_error": info["steady_state_error"],
            "peak": info["peak"],
            "peak_time_s": info["peak_time"],
        })
    return summary


@app.command(help=(
    "Fly the paper's unit-step experiment and write flight.csv, step.json and step.png. "
    "Attitude steps hold the thrust at the weight and exercise the inner loop alone; x, y and "
    "altitude steps fly the whole cascade. The vehicle starts hovering at 10 m. It flies the "
    "paper's model, without aerodynamic drag in still air, unless --aerodynamics, --wind or "
    "--turbulence turn the air on."
))
def step(
    axis: Annotated[Axis, typer.Argument(help="The axis to step.")],
    size: Annotated[
        float, typer.Option(help="Step size, rad for roll/pitch/yaw, m for x/y/altitude.")
    ] = 1.0,
    ideal: Annotated[
        bool,
        typer.Option(help="Apply the controller's u1..u4 exactly: no rotor limits, not even "
                          "Ω² ≥ 0, as the paper's figures imply."),
    ] = False,
    duration: Annotated[
        float | None, typer.Option(help="Flight time, s (default 5 for attitude, 10 for "
                                        "position).")
    ] = None,
    vehicle_name: VehicleOption = DEFAULT_PRESET,
    out: Annotated[
        Path | None, typer.Option(help="Output folder [default: quadpilot-out/step-AXIS].")
    ] = None,
    force: ForceOption = False,
    aerodynamics: AerodynamicsOption = False,
    wind_speed: WindOption = None,
    wind_from: WindFromOption = None,
    turbulence: TurbulenceOption = None,
    wind_seed: WindSeedOption = None,
) -> None:
    """The ``step`` command (help above)."""
    folder_path = out if out is not None else Path(f"quadpilot-out/step-{axis}")
    with _bad_input_is_one_line("step"):
        vehicle = _experiment_vehicle(vehicle_name, aerodynamics)
        wind = _wind(wind_speed, wind_from, turbulence, wind_seed)
        with staged_directory(folder_path, force=force) as folder:
            result: StepResult | None = None
            failure: FlightDiverged | FlightCrashed | None = None
            try:
                result = step_experiment(axis, size, ideal=ideal, duration=duration,
                                         vehicle=vehicle, environment=experiment_environment(wind))
                flight = result.flight
            except (FlightDiverged, FlightCrashed) as error:
                failure = error
                flight = error.flight
            flight.to_csv(folder / "flight.csv")
            summary = _step_summary(result, axis, size, ideal, flight, failure)
            summary["aerodynamics"] = aerodynamics
            summary["wind"] = None if wind is None else wind.model_dump(mode="json")
            write_json(folder / "step.json", summary)
            not_drawn = ""
            if result is not None:
                from quadpilot.plots import plot_step

                try:
                    plot_step(result, folder / "step.png")
                except Exception as error:  # reported; the other files are kept
                    not_drawn = f"step.png not drawn: {type(error).__name__}: {error}"
    if result is not None:
        info = result.info
        scale, unit = (np.degrees(1.0), "°") if axis in ATTITUDE_AXES else (1.0, " m")
        settling = ("not settled" if np.isnan(info.settling_time)
                    else f"{info.settling_time:.2f} s")
        rise = "not reached" if np.isnan(info.rise_time) else f"{info.rise_time:.3f} s"
        console.print(
            f"{axis} step of {size * scale:.4g}{unit}: rise time {rise}, overshoot "
            f"{info.overshoot_percent:.2f} %, settling (2 %) {settling}, steady-state error "
            f"{info.steady_state_error * scale:.2g}{unit}", highlight=False,
        )
    console.print(f"wrote {folder_path}/flight.csv, step.json"
                  + (", step.png" if result is not None and not not_drawn else ""),
                  highlight=False)
    if failure is not None:
        _fail(str(failure), EXIT_FLIGHT_FAILED)
    if not_drawn:
        _fail(f"{not_drawn} (the other files are written)", EXIT_FLIGHT_FAILED)


DEFAULT_SCENARIO = "paper-hurdle"
SensorsOption = Annotated[
    str | None,
    typer.Option("--sensors", metavar="PRESET",
                 help="Fly on these sensors instead of the scenario's: ideal or typical "
                      "(docs/sensors.md); the scenario's sensors.seed is kept."),
]
EstimatorOption = Annotated[
    str | None,
    typer.Option("--estimator", metavar="TYPE",
                 help="What the controller, guidance and the avoider fly on instead of the "
                      "scenario's estimator.type: ideal (the truth), ekf or complementary."),
]


def _with_sensing(plan: Scenario, sensors: str | None, estimator: str | None) -> Scenario:
    """``plan`` with the --sensors preset and the --estimator type, if given; a bad value is an
    InputError naming the flag."""
    if sensors is None and estimator is None:
        return plan
    data = plan.model_dump(mode="json")
    if sensors is not None:
        if sensors not in SENSOR_PRESETS:
            raise InputError(f"--sensors: must be {' or '.join(map(repr, SENSOR_PRESETS))}, "
                             f"not {sensors!r}")
        data["sensors"] = {"preset": sensors, "seed": plan.sensors.seed}
    if estimator is not None:
        if estimator not in ESTIMATOR_TYPES:
            raise InputError(f"--estimator: must be "
                             f"{', '.join(map(repr, ESTIMATOR_TYPES[:-1]))} or "
                             f"{ESTIMATOR_TYPES[-1]!r}, not {estimator!r}")
        data["estimator"] = {**data["estimator"], "type": estimator}
    return Scenario.model_validate(data)


@app.command(help=(
    "Fly a scenario from take-off to its last waypoint, around its hurdles, and write "
    "flight.csv, summary.json and the figures (track.png in the style of the paper's Fig. 9, "
    "time.png, track3d.png, avoidance.png, Fig. 10, when there are hurdles, and with an "
    "estimator estimation.png and estimation_error.png). "
    "SCENARIO is a built-in name (see `quadpilot scenarios`) or a YAML file. An existing, "
    "non-empty output folder is refused unless --force replaces it whole. Exit code 0 when every "
    "waypoint was reached with the track clear of the hurdles and within "
    "guidance.max_cross_track of the planned legs; 1 otherwise (time limit, crashed, off_track, "
    "numerical failure, an error in flight, or a figure that could not be drawn: the log and "
    "summary are written all the same); 130 on Ctrl-C (the log and summary so far are written); "
    "2 for bad input."
))
def fly(
    scenario: Annotated[
        str, typer.Argument(help="Built-in scenario name or path to a scenario YAML file.")
    ] = DEFAULT_SCENARIO,
    out: Annotated[
        Path | None, typer.Option(help="Output folder [default: quadpilot-out/<scenario name>].")
    ] = None,
    force: ForceOption = False,
    parquet: Annotated[
        bool, typer.Option(help="Also write flight.parquet (needs quadpilot[parquet]).")
    ] = False,
    sensors: SensorsOption = None,
    estimator: EstimatorOption = None,
    view: Annotated[
        bool, typer.Option("--view", help="Also write view.html, the 3-D replay (needs "
                                          "quadpilot[view]).")
    ] = False,
) -> None:
    """The ``fly`` command (help above)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from quadpilot.view import SCENE_FILE, require_plotly, scene_of

    with _bad_input_is_one_line(scenario), FigureProcesses() as figures:  # matplotlib loads
        if parquet:                                                         # while it flies
            require_parquet()
        if view:
            require_plotly()
        plan = _with_sensing(load_scenario(scenario), sensors, estimator)
        folder_path = out if out is not None else Path("quadpilot-out") / plan.name
        with staged_directory(folder_path, force=force) as folder:
            try:
                with Progress(TextColumn("{task.description}"), BarColumn(),
                              TextColumn("{task.percentage:>3.0f} % of the route"),
                              TimeElapsedColumn(), console=console, transient=True,
                              disable=not console.is_terminal) as bar:
                    task = bar.add_task(f"flying {plan.name}", total=1.0)
                    with _interrupt_noted() as noted:
                        try:
                            mission = fly_mission(
                                plan, progress=lambda done: bar.update(task, completed=done))
                        except FlightInterrupted as stop:  # Ctrl-C: keep what was flown
                            mission = stop.mission
                with _interrupt_held() as pressed:  # Ctrl-C now waits until the log is written
                    if mission.status != "interrupted":
                        figures.draw(mission, folder)  # drawn elsewhere while the log is written
                    summary = mission.summary()
                    write_json(folder / "summary.json", summary)
                    _write_flight(mission.flight, folder, parquet)
                    scene = scene_of(mission)  # computed once: the replay draws it too
                    write_json(folder / SCENE_FILE, scene)
                not_drawn: list[str] = []
                # (a Ctrl-C that a callback of numba's compiled code swallowed stops it here)
                stopped = mission.status == "interrupted" or pressed() or noted()
                if not stopped:
                    try:  # the replay written here while the figures are drawn elsewhere
                        replay = _draw_view(scene, mission, summary, folder) if view else []
                        not_drawn = figures.result() + replay
                    except KeyboardInterrupt:  # the figures drawn so far are whole and kept
                        stopped = True
            finally:  # before the folder is swapped in or put away: nothing is drawing into it
                figures.stop()  # (Ctrl-C: the figures being drawn are given up)
    table = Table("", "", show_header=False, box=None)
    for key in ("status", "waypoints_reached", "flight_time_s", "planned_time_s", "path_length_m",
                "rms_cross_track_m", "max_cross_track_m", "max_tilt_deg", "min_clearance_m",
                "collided", "landed", "touchdown_speed_mps", "wind_speed_mean_mps",
                "wind_speed_max_mps", "detections", "inserted_waypoints", "path_ratio",
                "estimation_rms_horizontal_m", "estimation_rms_attitude_deg",
                "estimation_nees_mean", "gps_rms_horizontal_m", "wall_time_s"):
        value = summary[key]
        if key.startswith(("estimation_", "gps_")) and value is None:
            continue  # flown on the truth
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        if key == "waypoints_reached":
            shown = f"{value} of {summary['waypoints']}"
        table.add_row(key, shown)
    console.print(table)
    written = ", ".join(sorted(path.name for path in folder_path.iterdir()))
    console.print(f"wrote {folder_path}/ {written}", highlight=False)
    if mission.status == "interrupted":
        _fail(f"{plan.name}: {mission.message}; the log so far is in {folder_path}/",
              EXIT_INTERRUPTED)
    if stopped:
        from quadpilot.plots import mission_figure_names
        from quadpilot.view import VIEW_FILE

        wanted = [*mission_figure_names(mission), *([VIEW_FILE] if view else [])]
        drawn = all((folder_path / name).exists() for name in wanted)  # (drawn before the stop)
        _fail(f"{plan.name}: interrupted after the flight ({mission.status}); the log and the "
              f"summary are in {folder_path}/, "
              + ("and the figures" if drawn else "not every figure is drawn"), EXIT_INTERRUPTED)
    if not_drawn and mission.status == "completed":
        _fail("; ".join(not_drawn) + " (the other files are written)", EXIT_FLIGHT_FAILED)
    if not_drawn:
        errors.print("quadpilot: " + "; ".join(not_drawn) + " (the other files are written)",
                     markup=False, highlight=False, soft_wrap=True)
    if mission.status != "completed":
        _fail(f"{plan.name}: {mission.status}: {mission.message}", EXIT_FLIGHT_FAILED)


@contextlib.contextmanager
def _interrupt_noted() -> Iterator[Callable[[], bool]]:
    """Ctrl-C as always (a KeyboardInterrupt), and noted: yields a function that says whether
    Ctrl-C was pressed in the block.  A KeyboardInterrupt raised while numba's compiled code is
    calling back into Python (llvmlite's object cache, as a kernel loads) is dropped by ctypes,
    which would print it as an exception ignored: the note keeps it, and it is not printed.
    Where Ctrl-C is not Python's usual KeyboardInterrupt (ignored, or handled by someone else),
    nothing is changed."""
    pressed: list[bool] = []
    if (threading.current_thread() is not threading.main_thread()  # signals reach only main
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield lambda: False
        return

    def note(signum: int, frame: FrameType | None) -> None:
        pressed.append(True)
        raise KeyboardInterrupt

    unraisable = sys.unraisablehook

    def drop_noted(report: Any) -> None:
        if not (pressed and report.exc_type is KeyboardInterrupt):
            unraisable(report)

    signal.signal(signal.SIGINT, note)
    sys.unraisablehook = drop_noted
    try:
        yield lambda: bool(pressed)
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = unraisable


@contextlib.contextmanager
def _interrupt_held() -> Iterator[Callable[[], bool]]:
    """Hold a Ctrl-C until the block ends, so that what it writes is written whole; yields a
    function that says whether Ctrl-C was pressed.  A second Ctrl-C is not held."""
    pressed: list[bool] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        if pressed:
            raise KeyboardInterrupt
        pressed.append(True)

    if threading.current_thread() is not threading.main_thread():  # signals reach only main
        yield lambda: False
        return
    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield lambda: bool(pressed)
    finally:
        signal.signal(signal.SIGINT, previous)


def _draw_view(scene: dict[str, Any], mission: Mission, summary: dict[str, Any], folder: Path
               ) -> list[str]:
    """Write the 3-D replay; its failure is reported as a figure's is."""
    from quadpilot.view import VIEW_FILE, write_view

    try:
        write_view(scene, mission.flight.table(), folder / VIEW_FILE, summary)
    except Exception as error:  # one figure that cannot be drawn must not lose the others
        return [f"{VIEW_FILE} not written: {error}"]
    return []


@app.command(help=(
    "Regenerate the paper's figures 4 to 10 and its Table 1, with a report.md that shows them "
    "with their metrics beside the paper's claims. They fly the paper's model, without "
    "aerodynamic drag in still air, unless --aerodynamics, --wind or --turbulence turn the air "
    "on."
))
def reproduce(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("quadpilot-out/reproduce"),
    force: ForceOption = False,
    aerodynamics: AerodynamicsOption = False,
    wind_speed: WindOption = None,
    wind_from: WindFromOption = None,
    turbulence: TurbulenceOption = None,
    wind_seed: WindSeedOption = None,
) -> None:
    """The ``reproduce`` command (help above)."""
    from quadpilot.reproduce import reproduce as reproduce_paper

    with _bad_input_is_one_line("reproduce"):
        wind = _wind(wind_speed, wind_from, turbulence, wind_seed)
        with staged_directory(out, force=force) as folder:
            written = reproduce_paper(folder, aerodynamics=aerodynamics, wind=wind)
    console.print(f"wrote {out}/ " + ", ".join(path.name for path in written), highlight=False)


@app.command(help=(
    "Fly many runs of a scenario with fields drawn at random or on a grid (see docs/sweeps.md) and "
    "write results.csv (one row a run, appended as runs finish), results.parquet when pyarrow "
    "is installed, and report.md with its figures. Interrupted, the finished runs are kept: "
    "the same command again runs only what is missing. Runs go to local worker processes, or "
    "to Dask with --scheduler ADDRESS or --dask (a local cluster; needs quadpilot[dask])."
))
def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="The sweep YAML file.")],
    out: Annotated[
        Path | None, typer.Option(help="Output folder [default: quadpilot-out/sweep-<file>].")
    ] = None,
    workers: Annotated[int, typer.Option(min=1, help="Worker processes.")] = 1,
    scheduler: Annotated[
        str | None, typer.Option(help="Address of a Dask scheduler to run on.")
    ] = None,
    dask: Annotated[bool, typer.Option(help="Run on a local Dask cluster of --workers.")] = False,
    force: Annotated[
        bool, typer.Option(help="Discard earlier results in the folder and start over.")
    ] = False,
) -> None:
    """The ``sweep`` command (help above)."""
    import time as clock

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from quadpilot.errors import QuadpilotError
    from quadpilot.sweep import SweepProgress, run_sweep, sweep_rate

    folder = out if out is not None else Path("quadpilot-out") / f"sweep-{sweep_file.stem}"
    started = clock.perf_counter()
    counts = SweepProgress(total=0)
    with _bad_input_is_one_line(str(sweep_file)), Progress(
        TextColumn("[bold]sweep"), BarColumn(),
        TextColumn("{task.completed}/{task.fields[planned]} runs, {task.fields[failed]} failed, "
                   "{task.fields[rate]:.2f} runs/s"),
        TimeElapsedColumn(), console=console, transient=True,
        disable=not console.is_terminal,
    ) as bar:
        task = bar.add_task("sweep", total=None, planned="?", failed=0, rate=0.0)

        def report(state: SweepProgress) -> None:
            counts.total, counts.done, counts.failed = state.total, state.done, state.failed
            counts.resumed = state.resumed
            bar.update(task, total=state.total, planned=state.total, completed=state.done,
                       failed=state.failed,
                       rate=sweep_rate(started, state))

        try:
            results = run_sweep(sweep_file, folder, workers=workers, scheduler=scheduler,
                                dask=dask, force=force, progress=report)
        except KeyboardInterrupt:
            _fail(f"interrupted: {counts.done} runs are kept in {folder}/results.csv; the same "
                  "command resumes", 130)
        except QuadpilotError as error:  # the workers cannot start, say: one line, exit 1
            if isinstance(error, InputError):
                raise
            _fail(f"{error}; {counts.done} runs are kept in {folder}/results.csv",
                  EXIT_FLIGHT_FAILED)
    runs = "run" if counts.new == 1 else "runs"
    console.print(f"wrote {results} ({counts.new} new {runs}, {counts.failed} did not succeed); "
                  f"see {folder}/report.md", highlight=False)


@app.command(help=(
    "Write view.html in a fly output folder: an interactive 3-D replay of the flight (its track "
    "coloured by speed, the hurdles, the planned route, a vehicle moved by a play button and a "
    "time slider, linked time plots), one file that works offline; then open it. In a sweep's "
    "output folder: every run's track in the base scenario's scene, coloured by the run's "
    "status, and the report's histograms. Needs quadpilot[view]."
))
def view(
    folder: Annotated[Path, typer.Argument(help="A quadpilot fly or sweep output folder.")],
    open_page: Annotated[
        bool, typer.Option("--open/--no-open", help="Open the page in the browser, or only "
                                                     "print its path.")
    ] = True,
) -> None:
    """The ``view`` command (help above)."""
    import webbrowser

    from quadpilot.view import view_folder

    with _bad_input_is_one_line(str(folder)):
        written = view_folder(folder)
    console.print(f"wrote {written}", highlight=False)
    if open_page and not webbrowser.open(written.resolve().as_uri()):
        console.print("no browser to open it with: open the file above", highlight=False)


@app.command(help=(
    "Render a fly output folder's replay as a video (the 3-D scene with the vehicle at its "
    "attitude, and the altitude against time): .gif (nothing more needed) or .mp4 (needs "
    "quadpilot[video]), at --speed times real time."
))
def animate(
    folder: Annotated[Path, typer.Argument(help="A quadpilot fly output folder.")],
    out: Annotated[Path, typer.Option(help="The video: flight.gif or flight.mp4.")],
    speed: Annotated[float, typer.Option(help="Times real time.")] = 5.0,
    fps: Annotated[int, typer.Option(help="Frames a second of video, 1 to 60.")] = 20,
) -> None:
    """The ``animate`` command (help above)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from quadpilot.animate import animate_folder

    with _bad_input_is_one_line(str(folder)), Progress(
            TextColumn("[bold]animating"), BarColumn(),
            TextColumn("{task.completed}/{task.total} frames"), TimeElapsedColumn(),
            console=console, transient=True, disable=not console.is_terminal) as bar:
        task = bar.add_task("animate", total=None)
        try:
            written = animate_folder(folder, out, speed, fps, progress=lambda done, total:
                                     bar.update(task, completed=done, total=total))
        except KeyboardInterrupt:
            _fail(f"interrupted: {out} not written", EXIT_INTERRUPTED)
        except subprocess.CalledProcessError as error:  # the encoder (ffmpeg) stopped
            # Ctrl-C reaches ffmpeg too, which stops first (exit 255): that is the interrupt
            if error.returncode in (255, -signal.SIGINT):
                _fail(f"interrupted: {out} not written", EXIT_INTERRUPTED)
            _fail(f"{out}: the video encoder failed (exit {error.returncode}); not written",
                  EXIT_FLIGHT_FAILED)
    console.print(f"wrote {written}", highlight=False)


@app.command(help="List the built-in controllers (scenario: controller: {preset: NAME}).")
def controllers() -> None:
    """The ``controllers`` command: one line a preset."""
    for name, description in Controller.describe_presets():
        console.print(f"[bold]{name}[/bold]: {description}", highlight=False)


@app.command(help="List the built-in scenarios.")
def scenarios() -> None:
    """The ``scenarios`` command."""
    for name, description in built_in_scenarios().items():
        console.print(f"[bold]{name}[/bold]: {description}", highlight=False)


@app.command(help="Print the JSON Schema of the scenario file format, for editors.")
def schema() -> None:
    """The ``schema`` command."""
    import json

    print(json.dumps(scenario_schema(), indent=2))


def main() -> None:
    """Entry point of the ``quadpilot`` console script.

    Usage errors (an unknown command, a bad option value) are one line on stderr and exit code 2,
    like every other bad input.
    """
    for stream in (console, errors):
        if not stream.is_terminal:  # a file or a pipe: no line is broken at 80 columns
            stream.soft_wrap = True
            stream.width = 100_000
    try:
        code = app(prog_name="quadpilot", standalone_mode=False)
    except (KeyboardInterrupt, typer.Abort):
        errors.print("quadpilot: interrupted", markup=False, highlight=False)
        sys.exit(130)
    except Exception as error:
        # The argument parser's usage errors carry exit code 2 and a message; they are matched by
        # shape because typer's parser classes are not public (they moved from click into typer).
        format_message = getattr(error, "format_message", None)
        if getattr(error, "exit_code", None) != EXIT_BAD_INPUT or not callable(format_message):
            raise
        if type(error).__name__ == "Abort":  # the parser's word for Ctrl-C
            errors.print("quadpilot: interrupted", markup=False, highlight=False)
            sys.exit(130)
        if type(error).__name__ == "NoArgsIsHelpError":
            console.print(format_message(), markup=False, highlight=False)
            sys.exit(EXIT_BAD_INPUT)
        context = getattr(error, "ctx", None)
        hint = f" (see `{context.command_path} --help`)" if context is not None else ""
        errors.print(f"quadpilot: {format_message()}{hint}", markup=False,
                     highlight=False, soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    if code == EXIT_INTERRUPTED:  # the parser's answer to a Ctrl-C that no command caught
        errors.print("quadpilot: interrupted", markup=False, highlight=False)
    sys.exit(code if isinstance(code, int) else 0)
