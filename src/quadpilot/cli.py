"""The ``quadpilot`` command line."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, NoReturn

import numpy as np
import pydantic
import typer
from rich.console import Console
from rich.table import Table

from quadpilot import __version__
from quadpilot.environment import Environment
from quadpilot.errors import FlightDiverged, InputError, describe_validation_error
from quadpilot.flight import Flight
from quadpilot.io import staged_directory
from quadpilot.simulation import open_loop
from quadpilot.vehicle import DEFAULT_PRESET, PRESETS, Vehicle

EXIT_BAD_INPUT = 2
EXIT_FLIGHT_FAILED = 1

app = typer.Typer(
    help="quadpilot: a fast 6-DOF quadrotor simulator and autopilot.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
console = Console()
errors = Console(stderr=True)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    errors.print(f"quadpilot: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(code)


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
        console.print(f"quadpilot {__version__}")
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


@app.command("open-loop")
def open_loop_command(
    vehicle_name: Annotated[
        str, typer.Option("--vehicle", help="Vehicle preset (see `quadpilot vehicles`).")
    ] = DEFAULT_PRESET,
    duration: Annotated[float, typer.Option(help="Flight time, s.")] = 10.0,
    dt: Annotated[float, typer.Option(help="Integration step, s.")] = 0.001,
    altitude: Annotated[float, typer.Option(help="Starting altitude, m.")] = 10.0,
    rotor_speeds: Annotated[
        str | None,
        typer.Option(help="Four rotor speeds 'w1,w2,w3,w4' in rad/s (default: hover)."),
    ] = None,
    atmosphere: Annotated[str, typer.Option(help="coesa76 or none.")] = "coesa76",
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("quadpilot-out/open-loop"),
    force: Annotated[
        bool, typer.Option(help="Replace an existing output folder (it is never mixed into).")
    ] = False,
    parquet: Annotated[
        bool, typer.Option(help="Also write flight.parquet (needs quadpilot[parquet]).")
    ] = False,
) -> None:
    """Fly with fixed rotor speeds and no controller, and write flight.csv.

    The paper's "validation through inputs and outputs": by default the vehicle hovers at the
    starting altitude; unequal --rotor-speeds show how each rotor tilts and turns it.
    """
    with _bad_input_is_one_line("open-loop"):
        try:
            vehicle = Vehicle.preset(vehicle_name)
        except ValueError as error:
            if isinstance(error, pydantic.ValidationError):
                raise
            raise InputError(f"--vehicle: {error}") from None
        with _bad_input_is_one_line("--atmosphere"):
            environment = Environment(atmosphere=atmosphere)  # type: ignore[arg-type]
        speeds = (
            [vehicle.hover_rotor_speed(environment, altitude)] * 4
            if rotor_speeds is None
            else _parse_rotor_speeds(rotor_speeds)
        )
        state0 = np.zeros(12)
        state0[2] = -altitude
        with staged_directory(out, force=force) as folder:
            started = time.perf_counter()
            failure: FlightDiverged | None = None
            try:
                flight = open_loop(vehicle, state0, speeds, duration, dt=dt,
                                   environment=environment)
            except FlightDiverged as error:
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


def main() -> None:
    """Entry point of the ``quadpilot`` console script."""
    app(prog_name="quadpilot")
    sys.exit(0)
