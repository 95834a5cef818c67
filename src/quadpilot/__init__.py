"""quadpilot: a fast 6-DOF quadrotor simulator and autopilot.

The model follows "Trajectory Tracking and Hurdle Avoidance for an Autonomous Quadrotor UAV":
NED inertial frame, FRD body frame, state ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]``,
plus-configuration rotors, the US Standard Atmosphere 1976.

The names below load their modules when first used (PEP 562), so that ``import quadpilot`` is
quick and the command line can answer a Ctrl-C while numba and scipy are still loading.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what __getattr__ loads, for type checkers and editors
    from quadpilot.aerodynamics import Aerodynamics
    from quadpilot.control import (
        ControlLaw,
        Controller,
        GeometricController,
        PIDController,
        RobustController,
    )
    from quadpilot.environment import Environment
    from quadpilot.errors import InputError, QuadpilotError
    from quadpilot.flight import Flight, FlightCrashed, FlightDiverged
    from quadpilot.mission import Mission, fly, fly_many
    from quadpilot.scenario import Scenario, load_scenario
    from quadpilot.sensors import Estimator, Sensors
    from quadpilot.simulation import Simulation, fly_to, hold_attitude, open_loop
    from quadpilot.vehicle import Vehicle
    from quadpilot.wind import Gust, Turbulence, Wind

_HOMES = {
    "Aerodynamics": "aerodynamics",
    "ControlLaw": "control",
    "Controller": "control",
    "Environment": "environment",
    "Estimator": "sensors",
    "InputError": "errors",
    "QuadpilotError": "errors",
    "Flight": "flight",
    "FlightCrashed": "flight",
    "FlightDiverged": "flight",
    "GeometricController": "control",
    "Gust": "wind",
    "Mission": "mission",
    "PIDController": "control",
    "RobustController": "control",
    "fly": "mission",
    "fly_many": "mission",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "Sensors": "sensors",
    "Simulation": "simulation",
    "fly_to": "simulation",
    "hold_attitude": "simulation",
    "open_loop": "simulation",
    "Turbulence": "wind",
    "Vehicle": "vehicle",
    "Wind": "wind",
}

__all__ = [
    "Aerodynamics",
    "ControlLaw",
    "Controller",
    "Environment",
    "Estimator",
    "Flight",
    "FlightCrashed",
    "FlightDiverged",
    "GeometricController",
    "Gust",
    "InputError",
    "Mission",
    "PIDController",
    "QuadpilotError",
    "RobustController",
    "Scenario",
    "Sensors",
    "Simulation",
    "Turbulence",
    "Vehicle",
    "Wind",
    "__version__",
    "fly",
    "fly_many",
    "fly_to",
    "hold_attitude",
    "load_scenario",
    "open_loop",
]


# modules reached as attributes (``qp.sensors.imu_at_rest``), loaded when first used
_SUBMODULES = frozenset({"sensors"})


def _version() -> str:
    import importlib.metadata  # (read when asked: it costs a tenth of a second to load)

    try:
        return importlib.metadata.version("quadpilot")
    except importlib.metadata.PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        version = globals()["__version__"] = _version()
        return version
    if name in _SUBMODULES:
        return importlib.import_module(f"quadpilot.{name}")
    if name not in _HOMES:
        raise AttributeError(f"module 'quadpilot' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"quadpilot.{_HOMES[name]}"), name)
    globals()[name] = value  # found once, then an ordinary attribute
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES, *_SUBMODULES, "__version__"})
