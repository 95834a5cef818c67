"""The scenario file: a route of waypoints, the vehicle, the world and the autopilot's settings.

A scenario is YAML validated into :class:`Scenario`.  Every field has a default except
``waypoints``; unknown keys, wrong types, strings for numbers, NaN or infinite numbers and
impossible values are errors, reported in one line that names the file, the field's dotted path
and the problem.
"""

from __future__ import annotations

import importlib.resources
import itertools
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from quadpilot._types import NonNegative, Number, Positive, sized
from quadpilot.control import (
    PAPER_VEHICLE,
    ControlLaw,
    Controller,
    GeometricAttitudeGains,
    GeometricPositionGains,
)
from quadpilot.control import PRESETS as CASCADE_PRESETS
from quadpilot.environment import Environment
from quadpilot.errors import InputError, describe_validation_error
from quadpilot.sensors import Estimator, EstimatorType, SensorPreset, Sensors, check_sensing
from quadpilot.vehicle import DEFAULT_PRESET, Vehicle

Point3 = Annotated[tuple[Number, Number, Number], sized(3, "[x, y, altitude]")]
Point2 = Annotated[tuple[Number, Number], sized(2, "[x, y]")]


class _Section(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Hurdle(_Section):
    """An obstacle: a polygon in the x-y plane, as tall as the sky unless ``height`` is given."""

    name: str | None = Field(default=None, description="a name for messages and figures")
    vertices: Annotated[list[Point2], Field(min_length=3)] = Field(
        description="polygon corners [x, y] in metres, in order (either direction)"
    )
    height: Positive | None = Field(default=None, description="top of the hurdle, m; None = ∞")

    @field_validator("vertices")
    @classmethod
    def _simple_polygon(cls, vertices: list[Point2]) -> list[Point2]:
        import shapely

        polygon = shapely.Polygon(vertices)
        if polygon.is_valid and polygon.area > 0.0:
            return vertices
        if shapely.LineString(vertices).convex_hull.area == 0.0:
            raise ValueError("the polygon has no area: its vertices are on one line")
        raise ValueError(
            f"the polygon is not simple: its edges cross ({shapely.is_valid_reason(polygon)})")

    def polygon(self) -> Any:
        """The footprint as a shapely Polygon."""
        import shapely

        return shapely.Polygon(self.vertices)


class Waypoint(_Section):
    """A waypoint written as a mapping: where it is, and optionally its own hold and heading."""

    position: Point3 = Field(description="[x, y, altitude] in metres")
    hold: NonNegative | None = Field(
        default=None, description="hover here this long, s (default: guidance.hold); a "
                                  "minimum_snap trajectory comes to rest at a waypoint held "
                                  "for more than 0 s")
    heading: Number | None = Field(
        default=None, description="the heading to turn to on the way here, degrees clockwise "
                                  "from north (the yaw; default: keep the heading)")


def _waypoint_kind(value: Any) -> str:
    return "waypoint" if isinstance(value, Mapping | Waypoint) else "point"


WaypointEntry = Annotated[
    Annotated[Point3, Tag("point")] | Annotated[Waypoint, Tag("waypoint")],
    Discriminator(_waypoint_kind),
]


class Avoidance(_Section):
    """How hurdles are detected and avoided."""

    method: Literal["geometric", "paper", "off"] = Field(
        default="geometric",
        description="geometric: shortest safe detour; paper: the paper's triangular maneuver; "
                    "off: fly straight",
    )
    lookahead: Positive = Field(default=5.0, description="detection distance ahead, m")
    clearance: NonNegative = Field(default=1.0, description="distance kept from hurdles, m")


class Guidance(_Section):
    """How the route is flown."""

    cruise_speed: Positive = Field(default=2.0, description="speed along each leg, m/s")
    acceleration: Positive = Field(
        default=1.0, description="peak acceleration when speeding up and slowing down, m/s² "
                                 "(with trajectory minimum_snap: the trajectory's largest)"
    )
    trajectory: Literal["stop", "minimum_snap"] = Field(
        default="stop", description="stop: straight legs flown from rest to rest, stopping at "
        "every waypoint and detour corner; minimum_snap: one smooth trajectory through them "
        "(docs/guidance.md, Smooth trajectories)")
    max_tilt: Positive | None = Field(
        default=None, description="the largest tilt a minimum_snap trajectory may ask for, rad "
                                  "(default: half the controller's position.max_tilt)")
    acceptance_radius: Positive = Field(
        default=0.3, description="a waypoint counts as reached within this distance, m"
    )
    hold: NonNegative = Field(default=0.0, description="hover at each waypoint this long, s")
    final_hover: NonNegative = Field(
        default=2.0, description="after the last waypoint, hover this long before the end, s"
    )
    rate: Positive = Field(default=50.0, description="guidance decisions per second, Hz")
    max_cross_track: Positive = Field(
        default=1.0, description="a flight whose track strays farther than this from the planned "
                                 "legs is not a success (status off_track), m")
    land: bool = Field(
        default=False, description="after the last waypoint (and its final_hover), descend at "
                                   "landing_speed and touch down on the ground")
    landing_speed: Positive = Field(
        default=0.5, description="descent speed of a landing, m/s (the speed the vehicle meets "
                                 "the ground at)")


class SimulationSettings(_Section):
    """Integration settings."""

    dt: Positive = Field(default=0.001, description="integration step, s")
    time_limit: Positive = Field(default=300.0, description="the flight stops here, s")
    log_rate: Positive | None = Field(
        default=None, description="rows of the log per second, Hz, a whole number of steps "
        "apart (default: every step); the summary still counts every step")
    attitude: Literal["quaternion", "euler"] = Field(
        default="quaternion", description="how the attitude is integrated: 'quaternion' (any "
        "attitude) or 'euler' (the paper's Euler-rate equations, eq. 2, which stop a flight "
        "within 0.5° of pitch ±90°)")

    @model_validator(mode="after")
    def _step_fits(self) -> SimulationSettings:
        if self.dt > self.time_limit:
            raise ValueError(f"dt ({self.dt} s) is larger than time_limit ({self.time_limit} s)")
        return self


def _error(location: tuple[str | int, ...], message: str, value: Any) -> InitErrorDetails:
    return {"type": PydanticCustomError("value_error", message), "loc": location, "input": value}


def _as_given(value: Any) -> Any:
    """A section as written (the section's own model reads its short forms: a preset name, a
    type); only its JSON Schema says that they are allowed."""
    return value


def _vehicle_spec(value: Any) -> Any:
    if isinstance(value, str | dict):
        return value
    shown = str(value).lower() if isinstance(value, bool) else repr(value)
    raise ValueError(f"must be a preset name or a mapping of vehicle fields, not {shown}")


class Scenario(_Section):
    """A mission: fly from ``start`` through ``waypoints`` in order, avoiding ``hurdles``."""

    name: str = Field(default="scenario", description="used for the default output folder "
                      "(default: the file's name without .yaml; 'scenario' when built in code)")
    vehicle: Annotated[str | dict[str, Any], BeforeValidator(_vehicle_spec)] = Field(
        default=DEFAULT_PRESET,
        description="a preset name, or a mapping of Vehicle fields with an optional 'preset:' "
                    "to start from; its 'aerodynamics' is a mapping that overrides the named "
                    "terms of the preset's aerodynamics, or null for the paper's drag-free "
                    "model; crash_tilt is in radians",
    )
    environment: Environment = Field(default_factory=Environment)
    start: Point3 = Field(default=(0.0, 0.0, 0.0),
                          description="[x north, y east, altitude up], m: where the flight starts")
    waypoints: Annotated[list[WaypointEntry], Field(min_length=1)] = Field(
        description="[x, y, altitude] in metres, visited in order; or a mapping {position, "
                    "hold, heading} for a waypoint with its own hold or heading"
    )
    hurdles: list[Hurdle] = Field(default_factory=list)
    avoidance: Avoidance = Field(default_factory=Avoidance)
    guidance: Guidance = Field(default_factory=Guidance)
    controller: dict[str, Any] = Field(
        default_factory=dict,
        validate_default=True,  # the vehicle's default must fit it too
        description="gains overriding the vehicle's default controller (Controller.for_vehicle: "
                    "the paper's design scaled to the vehicle); with 'preset: paper' overriding "
                    "Table 1's absolute gains instead, refused on a vehicle whose rotors cannot "
                    "give them; with 'preset: geometric' the geometric controller on SE(3) "
                    "(Lee et al. 2010: position {kx, kv, max_tilt}, attitude {kr, komega}, per "
                    "unit mass and inertia), which flies any attitude",
    )
    sensors: Annotated[Sensors, BeforeValidator(_as_given, json_schema_input_type=Sensors
                                                | SensorPreset)] = Field(
        default_factory=Sensors,
        description="what the vehicle measures: a preset name (ideal, typical) or a mapping "
                    "{preset, imu, gps, baro, magnetometer, seed} whose sections override the "
                    "preset's values (docs/sensors.md)")
    estimator: Annotated[Estimator, BeforeValidator(_as_given, json_schema_input_type=Estimator
                                                    | EstimatorType)] = Field(
        default_factory=Estimator,
        description="what the controller, guidance and the avoider fly on: {type: ideal (the "
                    "truth), ekf or complementary}")
    simulation: SimulationSettings = Field(default_factory=SimulationSettings)

    @field_validator("name")
    @classmethod
    def _folder_name(cls, name: str) -> str:
        if name.strip() in ("", ".", "..") or "/" in name or "\\" in name:
            raise ValueError(f"{name!r} cannot name the output folder quadpilot-out/<name>: "
                             "use a name without '/' or '\\', not '', '.' or '..'")
        return name

    @field_validator("vehicle")
    @classmethod
    def _valid_vehicle(cls, spec: str | dict[str, Any]) -> str | dict[str, Any]:
        _build_vehicle(spec)
        return spec

    @field_validator("controller")
    @classmethod
    def _valid_controller(cls, spec: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        vehicle = info.data.get("vehicle")  # absent when the vehicle itself is invalid
        _build_controller(spec, _build_vehicle(vehicle if vehicle is not None else DEFAULT_PRESET))
        return spec

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        import shapely

        problems: list[InitErrorDetails] = []
        if self.start[2] < 0.0:
            problems.append(_error(("start", 2), "altitude must not be negative", self.start[2]))
        for index, point in enumerate(self.positions):
            if point[2] < 0.0:
                problems.append(_error(("waypoints", index, 2), "altitude must not be negative",
                                       point[2]))
        for index, hurdle in enumerate(self.hurdles):
            polygon = hurdle.polygon()
            for label, point in [("start", self.start),
                                 *((f"waypoint {i}", p) for i, p in enumerate(self.positions))]:
                below_top = hurdle.height is None or point[2] < hurdle.height
                if below_top and polygon.covers(shapely.Point(point[0], point[1])):
                    problems.append(_error(
                        ("hurdles", index),
                        f"{label} {list(point)} is inside hurdle {self.hurdle_name(index)!r}",
                        hurdle.vertices))
        guidance_steps = 1.0 / (self.guidance.rate * self.simulation.dt)
        if guidance_steps < 1.0 - 1e-9:
            problems.append(_error(("guidance", "rate"), f"{self.guidance.rate} Hz is faster "
                                   f"than the simulation step ({1.0 / self.simulation.dt:g} Hz)",
                                   self.guidance.rate))
        gravity = self.environment.gravity
        max_tilt = self.build_controller().position.max_tilt
        tilt_limited = gravity * math.tan(max_tilt)
        route = [self.start, *self.positions]
        horizontal = bool(self.hurdles) or any(  # only tilting moves the vehicle sideways
            (here[0], here[1]) != (there[0], there[1]) for here, there in itertools.pairwise(route))
        if gravity > 0.0 and horizontal and self.guidance.acceleration > tilt_limited:
            problems.append(_error(
                ("guidance", "acceleration"),
                f"{self.guidance.acceleration:g} m/s² is more than the tilt limit can give: "
                f"controller.position.max_tilt = {math.degrees(max_tilt):.4g}° allows at most "
                f"g·tan({math.degrees(max_tilt):.4g}°) = {tilt_limited:.3g} m/s²",
                self.guidance.acceleration))
        if self.guidance.max_tilt is not None and self.guidance.max_tilt >= max_tilt:
            problems.append(_error(
                ("guidance", "max_tilt"), f"{self.guidance.max_tilt:g} rad is not below the "
                f"controller's tilt limit, controller.position.max_tilt = {max_tilt:.4g} rad: "
                "the controller needs tilt to spare to correct its errors",
                self.guidance.max_tilt))
        for path, message, value in check_sensing(self.sensors, self.estimator,
                                                  self.simulation.dt):
            problems.append(_error(path, message, value))
        if self.guidance.land and not self.environment.ground:
            problems.append(_error(("guidance", "land"), "there is no ground to land on "
                                   "(environment.ground is false)", self.guidance.land))
        log_rate = self.simulation.log_rate
        if log_rate is not None:
            log_steps = 1.0 / (log_rate * self.simulation.dt)
            if log_steps < 1.0 - 1e-9 or abs(log_steps - round(log_steps)) > 1e-6 * log_steps:
                problems.append(_error(
                    ("simulation", "log_rate"), f"{log_rate:g} Hz is not the step rate "
                    f"({1.0 / self.simulation.dt:g} Hz) divided by a whole number", log_rate))
        if problems:
            raise pydantic.ValidationError.from_exception_data("Scenario", problems)
        return self

    @property
    def positions(self) -> list[tuple[float, float, float]]:
        """The waypoints' positions ``[x, y, altitude]`` (m), in order."""
        points = (entry.position if isinstance(entry, Waypoint) else entry
                  for entry in self.waypoints)
        return [(float(point[0]), float(point[1]), float(point[2])) for point in points]

    def hold_at(self, index: int) -> float:
        """How long the vehicle hovers at waypoint ``index``, s."""
        entry = self.waypoints[index]
        if isinstance(entry, Waypoint) and entry.hold is not None:
            return float(entry.hold)
        return float(self.guidance.hold)

    def heading_at(self, index: int) -> float | None:
        """The heading waypoint ``index`` asks for, rad (None: keep the heading)."""
        entry = self.waypoints[index]
        if isinstance(entry, Waypoint) and entry.heading is not None:
            return math.radians(entry.heading)
        return None

    def trajectory_max_tilt(self) -> float:
        """The largest tilt a minimum_snap trajectory may ask for, rad."""
        if self.guidance.max_tilt is not None:
            return float(self.guidance.max_tilt)
        return 0.5 * float(self.build_controller().position.max_tilt)

    def hurdle_name(self, index: int) -> str:
        """The name of hurdle ``index`` (its own, or 'hurdle N')."""
        return self.hurdles[index].name or f"hurdle {index}"

    def build_vehicle(self) -> Vehicle:
        """The Vehicle this scenario flies."""
        return _build_vehicle(self.vehicle)

    def build_controller(self) -> ControlLaw:
        """The controller this scenario flies with (a cascade, or a geometric one)."""
        return _build_controller(self.controller, self.build_vehicle())

    def guidance_steps(self) -> int:
        """Simulation steps per guidance decision."""
        return max(1, round(1.0 / (self.guidance.rate * self.simulation.dt)))

    def log_steps(self) -> int:
        """Simulation steps per row of the log (``simulation.log_rate``; 1: every step)."""
        if self.simulation.log_rate is None:
            return 1
        return max(1, round(1.0 / (self.simulation.log_rate * self.simulation.dt)))

    def to_yaml(self) -> str:
        """The scenario as YAML text that loads back to an equal scenario."""
        return yaml.dump(self.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False,
                         allow_unicode=True)


def _build_vehicle(spec: str | dict[str, Any]) -> Vehicle:
    if isinstance(spec, str):
        return Vehicle.preset(spec)
    fields = dict(spec)
    preset = fields.pop("preset", DEFAULT_PRESET)
    if not isinstance(preset, str):
        raise pydantic.ValidationError.from_exception_data(
            "Vehicle", [_error(("preset",), "must be a preset name", preset)])
    try:
        # an aerodynamics mapping overrides the named terms of the preset's own (Vehicle.preset)
        return Vehicle.preset(preset, **fields)
    except ValueError as error:
        if isinstance(error, pydantic.ValidationError):
            raise  # pydantic files its errors under vehicle.<field>: one path style
        raise pydantic.ValidationError.from_exception_data(
            "Vehicle", [_error(("preset",), str(error), preset)]) from None


def _build_controller(spec: dict[str, Any], vehicle: Vehicle) -> ControlLaw:
    """Without 'preset:' the vehicle's default controller (:meth:`Controller.for_vehicle`), with
    it the named preset's gains (a cascade's absolute ones, or a geometric controller's per unit
    mass and inertia), refused where they do not fit the vehicle (:meth:`Controller.misfit`,
    :meth:`GeometricController.misfit`); either way with the spec's gains merged in."""
    fields = dict(spec)
    preset = fields.pop("preset", None)
    if preset is not None and not isinstance(preset, str):
        raise ValueError("preset must be a preset name")
    if preset is None or preset in CASCADE_PRESETS:
        _refuse_geometric_gains(fields)  # the cascade has none of them: say where they belong
    # a pydantic.ValidationError goes up as it is: pydantic files it under controller.<field>
    controller = (Controller.for_vehicle(vehicle, fields) if preset is None
                  else Controller.preset(preset, fields))
    # a preset's absolute numbers must not be flown silently on a vehicle they cannot fly; gains
    # written out on the vehicle's own default are flown as written
    problem = controller.misfit(vehicle) if preset is not None else None
    if problem is None:
        return controller
    if not isinstance(controller, Controller):  # already per unit mass and inertia: no way round
        raise ValueError(problem)
    try:
        Controller.for_vehicle(vehicle)
    except InputError:  # no gains can fly it: the problem is the vehicle
        raise ValueError(problem) from None
    raise ValueError(f"{problem}; preset {preset!r} holds absolute gains, for {PAPER_VEHICLE}: "
                     "leave out 'preset' to fly the gains derived for this vehicle")


def _refuse_geometric_gains(fields: Mapping[str, Any]) -> None:
    """A gain only the geometric controller has, written for the cascade, is refused with the
    way to fly it (rather than as an unknown field)."""
    problems: list[InitErrorDetails] = []
    for section, names in (("position", GeometricPositionGains.model_fields),
                           ("attitude", GeometricAttitudeGains.model_fields)):
        given = fields.get(section)
        if not isinstance(given, Mapping):
            continue
        for name in given:
            if name in names and name not in ("max_tilt",):
                problems.append(_error(
                    (section, name), f"{name} is a gain of the geometric controller, not of the "
                    "cascade: add 'preset: geometric' to fly it", given[name]))
    if problems:
        raise pydantic.ValidationError.from_exception_data("Controller", problems)


class _Dumper(yaml.SafeDumper):
    """Writes a list of plain numbers on one line, ``[20.0, 0.0, 10.0]``, as people write them."""

    def represent_plain_list(self, data: list[Any]) -> yaml.SequenceNode:
        flow = all(isinstance(item, int | float | str | bool) for item in data)
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _Dumper.represent_plain_list)


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader with YAML 1.2's plain scalars, refusing a key given twice in one
    mapping (PyYAML keeps the last).

    PyYAML reads YAML 1.1, where an unquoted ``off``, ``on``, ``yes``, ``no`` (and ``y``, ``n``...)
    is a boolean, so ``avoidance: {method: off}`` would name no method; and ``1e3`` is text
    because it has no dot.  Here, as in YAML 1.2, only ``true`` and ``false`` are booleans and
    ``1e3`` is a number.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_BOOL = "tag:yaml.org,2002:bool"
_FLOAT = "tag:yaml.org,2002:float"
_UniqueKeyLoader.yaml_implicit_resolvers = {
    first: [(tag, pattern) for tag, pattern in resolvers if tag != _BOOL]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_UniqueKeyLoader.add_implicit_resolver(
    _BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
_UniqueKeyLoader.add_implicit_resolver(  # 1e3, -2E-5: YAML 1.1 wants a dot, 1.2 does not
    _FLOAT, re.compile(r"^[-+]?[0-9]+[eE][-+]?[0-9]+$"), list("-+0123456789"))
_Dumper.add_implicit_resolver(  # so that the text "1e3" is written quoted and reads back as text
    _FLOAT, re.compile(r"^[-+]?[0-9]+[eE][-+]?[0-9]+$"), list("-+0123456789"))


BUILT_IN = ("paper-square", "paper-hurdle", "windy-square")


def built_in_scenarios() -> dict[str, str]:
    """The built-in scenarios: name → one-line description."""
    result = {}
    for name in BUILT_IN:
        text = _built_in_text(name)
        first = text.splitlines()[0].lstrip("# ").strip()
        result[name] = first
    return result


def _built_in_text(name: str) -> str:
    resource = importlib.resources.files("quadpilot") / "scenarios" / f"{name}.yaml"
    return resource.read_text(encoding="utf-8")


def parse_scenario(text: str, source: str, default_name: str | None = None) -> Scenario:
    """Validate YAML ``text``; errors name ``source``, the field and the problem, in one line.

    A file without ``name`` is named ``default_name`` when given (a file's stem, see
    :func:`load_scenario`)."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise InputError(f"{source}: not valid YAML{where}: {problem}") from None
    if data is None:
        raise InputError(f"{source}: the file is empty (a scenario needs at least 'waypoints')")
    if not isinstance(data, dict):
        raise InputError(f"{source}: the top level must be a mapping of fields, "
                         f"not a {type(data).__name__}")
    if default_name is not None and "name" not in data:
        data["name"] = default_name
    try:
        return Scenario.model_validate(data)
    except pydantic.ValidationError as error:
        raise InputError(describe_validation_error(error, source)) from None


def load_scenario(path_or_name: str | os.PathLike[str]) -> Scenario:
    """A scenario from a YAML file, or a built-in one by name (see :func:`built_in_scenarios`)."""
    if isinstance(path_or_name, str) and path_or_name in BUILT_IN:
        return parse_scenario(_built_in_text(path_or_name), path_or_name)
    path = Path(path_or_name)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        known = ", ".join(BUILT_IN)
        raise InputError(f"{path}: no such file (and not a built-in scenario: {known})") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot be read: {error}") from None
    return parse_scenario(text, str(path), default_name=path.stem)


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of the scenario format, for editors."""
    schema = Scenario.model_json_schema()
    schema["title"] = "quadpilot scenario"
    return schema
