"""quadpilot: a fast 6-DOF quadrotor simulator and autopilot.

The model follows "Trajectory Tracking and Hurdle Avoidance for an Autonomous Quadrotor UAV":
NED inertial frame, FRD body frame, state ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]``,
plus-configuration rotors, the US Standard Atmosphere 1976.
"""

from importlib.metadata import PackageNotFoundError, version

from quadpilot.control import Controller
from quadpilot.environment import Environment
from quadpilot.errors import InputError, QuadpilotError
from quadpilot.flight import Flight, FlightDiverged
from quadpilot.mission import Mission, fly
from quadpilot.scenario import Scenario, load_scenario
from quadpilot.simulation import Simulation, fly_to, hold_attitude, open_loop
from quadpilot.vehicle import Vehicle

try:
    __version__ = version("quadpilot")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "Controller",
    "Environment",
    "Flight",
    "FlightDiverged",
    "InputError",
    "Mission",
    "QuadpilotError",
    "Scenario",
    "Simulation",
    "Vehicle",
    "__version__",
    "fly",
    "fly_to",
    "hold_attitude",
    "load_scenario",
    "open_loop",
]
