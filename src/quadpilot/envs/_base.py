"""What the environments share: the world of ``count`` environments in arrays (:class:`World`),
each task's episodes (:class:`Task`), and the single and vector environment classes that
:mod:`quadpilot.envs.hover`, :mod:`~quadpilot.envs.waypoints` and :mod:`~quadpilot.envs.hurdles`
specialise.  The physics is :mod:`quadpilot.core.envstep`'s.

Every environment holds each action over ``1/control_rate`` seconds of ``dt`` physics steps and
observes :mod:`quadpilot.core.envstep`'s layout.  The options common to all of them are those
of :func:`common_options`; each task adds its own.
"""

from __future__ import annotations

import inspect
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadpilot.control import ControlLaw, Controller
from quadpilot.core import envstep
from quadpilot.core import estimation as E
from quadpilot.core import gains as G
from quadpilot.core import state as S
from quadpilot.core.loop import new_aggregates
from quadpilot.core.wind import AIR_SIZE
from quadpilot.environment import Environment
from quadpilot.errors import InputError
from quadpilot.sensors import (
    Estimator,
    EstimatorType,
    SensorPreset,
    Sensors,
    checked_sensing,
    senses,
)
from quadpilot.simulation import kernel_state, pack_params
from quadpilot.vehicle import Vehicle
from quadpilot.wind import Wind

FloatArray = npt.NDArray[np.float64]

ACTIONS = {"rotor_speeds": envstep.ACTION_ROTOR_SPEEDS,
           "thrust_rates": envstep.ACTION_THRUST_RATES, "attitude": envstep.ACTION_ATTITUDE}
# Vehicle fields randomised per episode by ``randomize={name: w}``: each (each axis of the
# inertia) multiplied by a factor drawn uniformly from [1 − w, 1 + w], 0 ≤ w < 1
VEHICLE_FIELDS = ("mass", "inertia", "thrust_coefficient", "drag_coefficient",
                  "motor_time_constant")
# ... and ``wind_speed``: a mean horizontal wind of a speed drawn from [0, w] m/s, from a
# direction drawn uniformly, in place of the environment's mean wind
RANDOMIZABLE = (*VEHICLE_FIELDS, "wind_speed")
ATTITUDES = ("rotation", "quaternion")

Point = tuple[float, float, float]


@dataclass
class Hurdles:
    """Hurdles as the kernel reads them: closed rings (h, points, 2), their sizes (h), tops (h,
    m; ∞ sky-tall, −∞ an empty slot) and bounding boxes (h, 4: x, y low, x, y high)."""

    rings: FloatArray
    sizes: npt.NDArray[np.int64]
    tops: FloatArray
    boxes: FloatArray

    @classmethod
    def empty(cls, slots: int, points: int) -> Hurdles:
        """``slots`` empty slots of ``points`` ring points each (none seen, none touched)."""
        boxes = np.tile(np.array([math.inf, math.inf, -math.inf, -math.inf]), (slots, 1))
        return cls(np.zeros((slots, points, 2)), np.zeros(slots, dtype=np.int64),
                   np.full(slots, -math.inf), boxes)


@dataclass
class Episode:
    """An episode's start and targets, drawn by :meth:`Task.draw`: the start [x north, y east,
    altitude] m and heading (rad), the targets (n, 3) in order, and its hurdles (None: the
    task's fixed ones)."""

    start: FloatArray
    yaw: float
    targets: FloatArray
    hurdles: Hurdles | None = None


class Task:
    """What an environment asks: how many targets an episode has, how near counts as reached
    (0: never), how many further targets and range beams the observation holds, the hurdles'
    slots, and how an episode starts (:meth:`draw`)."""

    name: ClassVar[str]
    default_reward: ClassVar[dict[str, float]]

    target_count: int = 1
    radius: float = 0.0
    lookahead: int = 0
    beams: int = 0
    reach: float = 0.0
    hurdles: Hurdles = Hurdles.empty(0, 0)

    def draw(self, rng: np.random.Generator) -> Episode:
        raise NotImplementedError

    def check_vehicle(self, contact_radius: float) -> None:
        """That the task can be flown by a body of ``contact_radius`` m; ValueError else."""

    def altitude(self) -> float:
        """The altitude whose hover rotor speed is action 0, m."""
        raise NotImplementedError

    def info(self, reached: int) -> dict[str, Any]:
        """What an episode's info says of its targets, ``reached`` of them so far."""
        if self.radius <= 0.0:
            return {}
        return {"targets_reached": reached, "is_success": reached >= self.target_count}


def check_number(name: str, value: Any) -> float:
    """``value`` as a finite float, or ValueError naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number, not {value!r}")
    return number


def check_finite(name: str, value: Any, *, positive: bool = True) -> float:
    """``value`` as a float, or ValueError naming ``name``: finite and positive (or ≥ 0)."""
    number = check_number(name, value)
    if not (number > 0.0 if positive else number >= 0.0):
        raise ValueError(f"{name} must be finite and {'positive' if positive else 'at least 0'}, "
                         f"not {value!r}")
    return number


def check_count(name: str, value: Any, least: int) -> int:
    """``value`` as a whole number ≥ ``least``, or ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise ValueError(f"{name} must be a whole number >= {least}, not {value!r}")
    return int(value)


def check_pair(name: str, value: Any, *, upper: float | None = None) -> tuple[float, float]:
    """``value`` as [low, high] with 0 ≤ low ≤ high (≤ ``upper``), or ValueError naming
    ``name``."""
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers [low, high], not {value!r}") from None
    low = check_finite(f"{name}[0]", low, positive=False)
    high = check_finite(f"{name}[1]", high)
    if low > high or (upper is not None and high > upper):
        bound = "" if upper is None else f" <= {upper:g}"
        raise ValueError(f"{name} must be [low, high] with 0 <= low <= high{bound}, not "
                         f"{value!r}")
    return low, high


def check_unused(name: str, given: Mapping[str, Any], because: str) -> None:
    """ValueError when any of ``given`` (options whose value is not None) was set: they do
    not apply, ``because``."""
    used = [option for option, value in given.items() if value is not None]
    if used:
        raise ValueError(f"{', '.join(used)} cannot be given with {name}: {because}")


def check_point(name: str, value: Any) -> FloatArray:
    """``value`` as [x north, y east, altitude] m above the ground, or ValueError naming
    ``name``."""
    try:
        point = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        point = np.empty(0)
    if point.shape != (3,) or not np.all(np.isfinite(point)) or point[2] <= 0.0:
        raise ValueError(f"{name} must be three finite numbers [x north, y east, altitude] m "
                         f"with the altitude above 0, not {value!r}")
    return point


def check_start(name: str, start: FloatArray, spread: float, arena: float,
                first: FloatArray, first_name: str) -> None:
    """That every start within ``spread`` (per axis) of ``start`` is in the air and in the
    arena of the first target; ValueError naming ``name`` and ``first_name`` else."""
    if start[2] - spread <= 0.0:
        raise ValueError(f"the {name}'s altitude ({start[2]} m) must exceed start_spread "
                         f"({spread} m): every start must be above the ground")
    apart = float(np.linalg.norm(first - start))
    farthest = apart + math.sqrt(3.0) * spread
    if farthest >= arena:
        raise ValueError(f"every start must be inside the arena ({arena} m) of {first_name}: "
                         f"it is {apart:.3g} m from the {name}, and starts are drawn up to "
                         f"{farthest - apart:.3g} m farther (start_spread {spread} m)")


class World:
    """The state of ``count`` environments of one task in arrays, row j environment j's, and
    what they share: the vehicle's parameters, the options."""

    def __init__(self, count: int, task: Task, *, vehicle: str | Vehicle,
                 environment: Environment | None, sensors: Sensors | SensorPreset | None,
                 estimator: Estimator | EstimatorType | None, start_spread: float, start_yaw: float,
                 control_rate: float, dt: float, episode_time: float, arena: float,
                 max_tilt: float, attitude: str, action: str,
                 reward: Mapping[str, float] | None, randomize: Mapping[str, float] | None,
                 controller: ControlLaw | str | None, max_angle: float, max_rate: float
                 ) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {', '.join(ACTIONS)}, not {action!r}")
        if attitude not in ATTITUDES:
            raise ValueError(f"attitude must be one of {', '.join(ATTITUDES)}, not {attitude!r}")
        weights = dict(task.default_reward)
        for key, value in (reward or {}).items():
            if key not in weights:
                raise ValueError(f"reward has no term {key!r} (terms: {', '.join(weights)})")
            weights[key] = check_number(f"reward[{key!r}]", value)
        for name, value in (("dt", dt), ("control_rate", control_rate),
                            ("episode_time", episode_time), ("max_tilt", max_tilt),
                            ("max_angle", max_angle), ("max_rate", max_rate)):
            check_finite(name, value)
        if max_tilt > math.pi:
            raise ValueError(f"max_tilt must be at most π rad (upside down), not {max_tilt!r}")
        if environment is not None and not isinstance(environment, Environment):
            raise ValueError(f"environment must be a quadpilot.Environment, not {environment!r}")
        if isinstance(controller, str):
            controller = Controller.preset(controller)
        elif controller is not None and not isinstance(controller, ControlLaw):
            raise ValueError(f"controller must be a preset's name or a quadpilot controller "
                             f"(quadpilot.Controller.preset(...)), not {controller!r}")
        self.randomize: dict[str, float] = {}
        for key, value in (randomize or {}).items():
            if key not in RANDOMIZABLE:
                raise ValueError(f"randomize has no field {key!r} (fields: "
                                 f"{', '.join(RANDOMIZABLE)})")
            width = check_number(f"randomize[{key!r}]", value)
            in_range = 0.0 <= width < 1.0 if key in VEHICLE_FIELDS else width >= 0.0
            if not in_range:
                raise ValueError(f"randomize[{key!r}] must be "
                                 f"{'from 0 to below 1' if key in VEHICLE_FIELDS else '>= 0'}, "
                                 f"not {value!r}")
            self.randomize[key] = width
        substeps = round(1.0 / (control_rate * dt))
        if substeps < 1 or abs(substeps * control_rate * dt - 1.0) > 1e-9:
            raise ValueError(f"1/control_rate ({1.0 / control_rate:g} s) must be a whole number "
                             f"of physics steps dt ({dt:g} s)")
        self.task = task
        self.vehicle = vehicle if isinstance(vehicle, Vehicle) else Vehicle.preset(vehicle)
        self.environment = environment if environment is not None else Environment()
        task.check_vehicle(self.vehicle.contact_radius)
        self.sensors, self.estimator = self._sensing(sensors, estimator, dt)
        self.sensed = senses(self.sensors, self.estimator)
        self.dt = dt
        self.substeps = substeps
        self.control_period = substeps * dt
        max_steps = math.ceil(episode_time / self.control_period - 1e-9)
        self.quaternion = attitude == "quaternion"
        self.start_spread = start_spread
        self.start_yaw = start_yaw
        params = self._pack(self.vehicle, self.environment, 0)
        self.params = np.repeat(params[None, :], count, axis=0)
        hover = self.vehicle.hover_rotor_speed(self.environment, task.altitude())
        top = self.vehicle.rotor_speed_max
        speed_down = hover - self.vehicle.rotor_speed_min
        # a vehicle without a top speed: as far up as down
        speed_up = speed_down if top is None else top - hover
        settings = np.zeros(envstep.SETTING_SIZE)
        settings[envstep.SETTING_HOVER] = hover
        settings[envstep.SETTING_SPEED_UP] = speed_up
        settings[envstep.SETTING_SPEED_DOWN] = speed_down
        settings[envstep.SETTING_ARENA] = arena
        settings[envstep.SETTING_TILT_COSINE] = math.cos(max_tilt)
        settings[envstep.SETTING_MAX_STEPS] = max_steps
        weight = self.vehicle.mass * self.environment.gravity
        fastest = top if top is not None else 2.0 * hover
        most = 4.0 * self.vehicle.thrust_coefficient * fastest**2
        settings[envstep.SETTING_HOVER_THRUST] = weight
        settings[envstep.SETTING_THRUST_UP] = max(most - weight, 0.0)
        settings[envstep.SETTING_MAX_ANGLE] = max_angle
        settings[envstep.SETTING_MAX_RATE] = max_rate
        settings[envstep.SETTING_RADIUS] = task.radius
        settings[envstep.SETTING_LOOKAHEAD] = task.lookahead
        settings[envstep.SETTING_BEAMS] = task.beams
        settings[envstep.SETTING_RANGE] = task.reach
        settings[envstep.SETTING_SENSED] = 1.0 if self.sensed else 0.0
        self.settings = settings
        self.mode = ACTIONS[action]
        # the attitude action's law (any controller's inner loop), and the rate action's gains:
        # the cascade's attitude kd, the inner loop's rate terms
        law = controller if controller is not None else Controller.for_vehicle(self.vehicle)
        self.gains = law.pack(dt)
        if self.mode == envstep.ACTION_THRUST_RATES and not isinstance(law, Controller):
            cascade = Controller.for_vehicle(self.vehicle).pack(dt)
            for index in (G.ROLL_KD, G.PITCH_KD, G.YAW_KD):
                self.gains[index] = cascade[index]
        self.memory = np.zeros((count, G.MEMORY_SIZE))
        self.sensing = np.zeros((count, E.MEMORY_SIZE if self.sensed else 0))
        self.weights = np.array([weights[term] for term in envstep.REWARD_TERMS])
        size = envstep.observation_size(self.quaternion, task.lookahead, task.beams)
        self.states = np.zeros((count, S.SIZE))
        self.seen = np.zeros((count, S.SIZE))
        self.air = np.zeros((count, AIR_SIZE))
        self.aggregates = np.repeat(new_aggregates()[None, :], count, axis=0)
        self.targets = np.zeros((count, task.target_count, 3))
        self.current = np.zeros(count, dtype=np.int64)
        fixed = task.hurdles
        self.rings = np.repeat(fixed.rings[None], count, axis=0)
        self.sizes = np.repeat(fixed.sizes[None], count, axis=0)
        self.tops = np.repeat(fixed.tops[None], count, axis=0)
        self.boxes = np.repeat(fixed.boxes[None], count, axis=0)
        self.actions = np.zeros((count, envstep.ACTION_SIZE))
        self.observations = np.zeros((count, size))
        self.status = np.zeros(count, dtype=np.int64)
        self.endings = np.zeros(count, dtype=np.int64)
        self.steps = np.zeros(count, dtype=np.int64)
        self.rewards = np.zeros(count)
        self.terminated = np.zeros(count, dtype=bool)
        self.truncated = np.zeros(count, dtype=bool)
        low = np.full(size, -np.inf)
        high = np.full(size, np.inf)
        attitude_end = 10 if self.quaternion else 15
        low[6:attitude_end] = -1.0
        high[6:attitude_end] = 1.0
        actions_at = attitude_end + 3
        low[actions_at:actions_at + envstep.ACTION_SIZE] = -1.0
        high[actions_at:actions_at + envstep.ACTION_SIZE] = 1.0
        if task.beams:
            low[size - task.beams:] = 0.0
            high[size - task.beams:] = task.reach
        self.observation_space = spaces.Box(low, high, shape=(size,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(envstep.ACTION_SIZE,),
                                       dtype=np.float64)

    @staticmethod
    def _sensing(sensors: Sensors | SensorPreset | None,
                 estimator: Estimator | EstimatorType | None, dt: float
                 ) -> tuple[Sensors | None, Estimator | None]:
        """The sensors and estimator as objects; sensors without an estimator are read through
        the EKF (an ideal estimator would observe the truth and ignore them)."""
        if sensors is not None and estimator is None:
            estimator = "ekf"
        try:
            return checked_sensing(sensors, estimator, dt)
        except InputError as error:
            raise ValueError(str(error)) from None

    def _pack(self, vehicle: Vehicle, environment: Environment, seed: int) -> FloatArray:
        return pack_params(vehicle, environment, seed=seed, sensors=self.sensors,
                           estimator=self.estimator)

    def reset(self, index: int, rng: np.random.Generator) -> None:
        """Environment ``index`` back to a fresh start drawn from ``rng``."""
        episode = self.task.draw(rng)
        offset = rng.uniform(-self.start_spread, self.start_spread, 3)
        yaw = episode.yaw + float(rng.uniform(-self.start_yaw, self.start_yaw))
        vehicle, environment = self._drawn_world(rng)
        # the turbulence's and the sensors' seed (a wind or sensors that set their own replay
        # it every episode)
        self.params[index] = self._pack(vehicle, environment, int(rng.integers(2**63)))
        x, y, altitude = episode.start + offset
        rigid_body = np.zeros(S.RIGID_BODY_SIZE)
        rigid_body[S.X], rigid_body[S.Y], rigid_body[S.Z] = x, y, -max(altitude, 0.0)
        rigid_body[S.YAW] = yaw
        self.states[index] = kernel_state(vehicle, environment, rigid_body)
        self.targets[index] = episode.targets
        self.current[index] = 0
        if episode.hurdles is not None:
            self.rings[index] = episode.hurdles.rings
            self.sizes[index] = episode.hurdles.sizes
            self.tops[index] = episode.hurdles.tops
            self.boxes[index] = episode.hurdles.boxes
        self.air[index] = 0.0
        self.memory[index] = 0.0
        self.aggregates[index] = new_aggregates()
        self.actions[index] = 0.0
        self.steps[index] = 0
        self.status[index] = S.STATUS_OK
        self.endings[index] = envstep.ENDING_FLYING
        view = self.states[index]
        if self.sensed:  # the sensors' first samples, of the start: the estimate begins
            self.sensing[index] = 0.0
            E.sense_and_estimate(self.states[index], self.params[index],
                                       self.sensing[index], self.dt, self.seen[index])
            view = self.seen[index]
        envstep.observe(view, self.states[index], self.targets[index], 0, self.actions[index],
                        self.quaternion, self.settings, self.rings[index], self.sizes[index],
                        self.tops[index], self.boxes[index], self.observations[index])

    def _drawn_world(self, rng: np.random.Generator) -> tuple[Vehicle, Environment]:
        """The vehicle and environment of an episode: the given ones, with each randomised
        field drawn (see :data:`RANDOMIZABLE`)."""
        vehicle, environment = self.vehicle, self.environment
        if not self.randomize:
            return vehicle, environment
        changes: dict[str, Any] = {}
        for name in VEHICLE_FIELDS:
            width = self.randomize.get(name)
            if width:
                value = getattr(vehicle, name)
                if name == "inertia":
                    changes[name] = tuple(float(axis * rng.uniform(1.0 - width, 1.0 + width))
                                          for axis in value)
                else:
                    changes[name] = float(value * rng.uniform(1.0 - width, 1.0 + width))
        if changes:
            vehicle = vehicle.model_copy(update=changes)
        top = self.randomize.get("wind_speed")
        if top:
            speed = float(rng.uniform(0.0, top))
            heading = float(rng.uniform(0.0, 2.0 * math.pi))
            velocity = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
            # the mean wind drawn; the given wind's turbulence and gusts kept
            base = environment.wind if environment.wind is not None else Wind()
            wind = base.model_copy(update={"velocity": velocity, "speed": None})
            environment = environment.model_copy(update={"wind": wind})
        return vehicle, environment

    def step_one(self, index: int) -> tuple[int, float, bool, bool]:
        """Environment ``index`` stepped with its action in ``actions`` (its step count
        advanced first): the status, reward, terminated and truncated."""
        self.steps[index] += 1
        i = index
        status, reward, terminated, truncated, current, ending = envstep.step_one(
            self.states[i], self.seen[i], self.actions[i], self.mode, self.params[i],
            self.gains, self.memory[i], self.air[i], self.aggregates[i], self.sensing[i],
            self.substeps, self.dt, self.targets[i], int(self.current[i]), self.rings[i],
            self.sizes[i], self.tops[i], self.boxes[i], self.quaternion, self.weights,
            self.settings, int(self.steps[i]), self.observations[i])
        self.status[i] = status
        self.current[i] = current
        self.endings[i] = ending
        return status, reward, terminated, truncated

    def step_many(self, active: npt.NDArray[np.bool_]) -> None:
        """Every environment with ``active`` stepped with its action, over the cores."""
        envstep.step_many(self.states, self.seen, self.actions, self.mode, self.params,
                          self.gains, self.memory, self.air, self.aggregates, self.sensing,
                          self.substeps, self.dt, self.targets, self.current, self.rings,
                          self.sizes, self.tops, self.boxes, self.quaternion, self.weights,
                          self.settings, self.steps, active, self.observations, self.status,
                          self.rewards, self.terminated, self.truncated, self.endings)

    def info(self, index: int) -> dict[str, Any]:
        return {"time_s": float(self.steps[index] * self.control_period),
                "status": int(self.status[index]),
                "ending": envstep.ENDINGS[int(self.endings[index])],
                **self.task.info(int(self.current[index]))}

    def observation_slices(self) -> dict[str, slice]:
        """Where each part of the observation is (see :mod:`quadpilot.core.envstep`)."""
        parts = {"error": 3, "velocity": 3, "attitude": 4 if self.quaternion else 9,
                 "rates": 3, "action": envstep.ACTION_SIZE,
                 "targets": 3 * self.task.lookahead, "ranges": self.task.beams}
        slices, at = {}, 0
        for name, size in parts.items():
            slices[name] = slice(at, at + size)
            at += size
        return slices


COMMON_OPTIONS_DOC = """``vehicle`` (a preset's name or a :class:`~quadpilot.Vehicle`),
``environment`` (:class:`~quadpilot.Environment`; default still air, standard atmosphere,
ground), ``sensors`` and ``estimator`` (:class:`~quadpilot.Sensors` or a preset name,
:class:`~quadpilot.Estimator` or a type: the observation and the attitude and rate actions then
read the estimate; sensors alone are read through the EKF), ``start_spread`` m, ``start_yaw``
rad, ``control_rate`` Hz, ``dt`` s, ``episode_time`` s, ``arena`` m (the largest distance from
the current target), ``max_tilt`` rad (at most π), ``attitude`` ("rotation" or "quaternion"),
``action`` ("rotor_speeds", "thrust_rates" or "attitude"), ``controller`` (a law or a preset's
name: its inner loop flies the attitude action; default the vehicle's cascade), ``max_angle``
rad and ``max_rate`` rad/s (the attitude and rate actions at ±1), ``reward`` (weights by term),
``randomize`` (per episode, see :data:`RANDOMIZABLE`)."""


def common_options(vehicle: str | Vehicle = "luukkonen2011",
                   environment: Environment | None = None,
                   sensors: Sensors | SensorPreset | None = None,
                   estimator: Estimator | EstimatorType | None = None,
                   start_spread: float = 1.0, start_yaw: float = 0.5,
                   control_rate: float = 100.0, dt: float = 0.001, episode_time: float = 10.0,
                   arena: float = 10.0, max_tilt: float = 1.2, attitude: str = "rotation",
                   action: str = "rotor_speeds", reward: Mapping[str, float] | None = None,
                   randomize: Mapping[str, float] | None = None,
                   controller: ControlLaw | str | None = None, max_angle: float = 0.5,
                   max_rate: float = 3.0) -> dict[str, Any]:
    """The options every environment takes, with their defaults (a task may change a default)."""
    return dict(vehicle=vehicle, environment=environment, sensors=sensors, estimator=estimator,
                start_spread=start_spread, start_yaw=start_yaw, control_rate=control_rate,
                dt=dt, episode_time=episode_time, arena=arena, max_tilt=max_tilt,
                attitude=attitude, action=action, reward=reward, randomize=randomize,
                controller=controller, max_angle=max_angle, max_rate=max_rate)


COMMON = tuple(inspect.signature(common_options).parameters)


def split_options(name: str, options: Mapping[str, Any], own: Callable[..., Task],
                  defaults: Mapping[str, Any]) -> tuple[dict[str, Any], Task]:
    """The common options (with ``defaults`` in place of the shared ones) and the task that
    ``own`` builds from the rest, both checked; ValueError naming an unknown option."""
    task_names = tuple(inspect.signature(own).parameters)
    for option in options:
        if option not in COMMON and option not in task_names:
            raise ValueError(f"{name} has no option {option!r} (options: "
                             f"{', '.join((*COMMON, *task_names))})")
    common = common_options(**{**defaults, **{k: v for k, v in options.items() if k in COMMON}})
    common["start_spread"] = check_finite("start_spread", common["start_spread"],
                                          positive=False)
    common["start_yaw"] = check_finite("start_yaw", common["start_yaw"], positive=False)
    common["arena"] = check_finite("arena", common["arena"])
    given = {k: v for k, v in options.items() if k in task_names}
    for shared in ("start_spread", "arena"):  # the task checks its starts against these
        if shared in task_names:
            given[shared] = common[shared]
    return common, own(**given)


class QuadpilotEnv(gymnasium.Env[FloatArray, FloatArray]):
    """One environment of a task on the compiled kernel: a subclass names the task (``name``),
    builds it from its options (``make_task``) and may change the common options' defaults
    (``defaults``)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Env's own annotation)
    name: ClassVar[str]
    make_task: ClassVar[Callable[..., Task]]
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not offered (None only)")
        self.render_mode = render_mode
        common, task = split_options(self.name, options, type(self).make_task, self.defaults)
        self._world = World(1, task, **common)
        self.observation_space = self._world.observation_space
        self.action_space = self._world.action_space
        self._needs_reset = True

    @property
    def vehicle(self) -> Vehicle:
        """The vehicle flown."""
        return self._world.vehicle

    @property
    def control_period(self) -> float:
        """The time an action is held, s."""
        return self._world.control_period

    @property
    def targets(self) -> FloatArray:
        """The episode's targets (n, 3: [x north, y east, altitude] m), in order."""
        targets: FloatArray = self._world.targets[0].copy()
        return targets

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each part of the observation is: ``error``, ``velocity``, ``attitude``,
        ``rates``, ``action``, ``targets`` (the further targets) and ``ranges`` (the range
        readings), each a slice (empty for a part the task has not)."""
        return self._world.observation_slices()

    @property
    def hurdles(self) -> list[tuple[FloatArray, float]]:
        """The episode's hurdles: each its footprint's corners (n, 2: [x north, y east] m, in
        order) and its top (m; ∞ for a sky-tall one)."""
        world = self._world
        return [(world.rings[0, h, : size - 1].copy(), float(world.tops[0, h]))
                for h, size in enumerate(world.sizes[0]) if size > 0]

    def action_from_rotor_speeds(self, speeds: npt.ArrayLike) -> FloatArray:
        """The normalised action that asks for rotor speeds ``speeds`` (4, rad/s), clipped to
        [−1, 1] (the inverse of the action's mapping)."""
        settings = self._world.settings
        above = np.asarray(speeds, dtype=np.float64) - settings[envstep.SETTING_HOVER]
        action = np.where(above >= 0.0, above / settings[envstep.SETTING_SPEED_UP],
                          above / settings[envstep.SETTING_SPEED_DOWN])
        return np.asarray(np.clip(action, -1.0, 1.0), dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        self._world.reset(0, self.np_random)
        self._needs_reset = False
        return self._world.observations[0].copy(), self._world.info(0)

    def step(self, action: npt.ArrayLike
             ) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        world = self._world
        given = np.asarray(action, dtype=np.float64)
        if given.shape != (envstep.ACTION_SIZE,):
            raise ValueError(f"the action must have shape ({envstep.ACTION_SIZE},), not "
                             f"{given.shape}")
        world.actions[0] = given
        _, reward, terminated, truncated = world.step_one(0)
        self._needs_reset = terminated or truncated
        return (world.observations[0].copy(), reward, terminated, truncated, world.info(0))


class QuadpilotVectorEnv(VectorEnv[FloatArray, FloatArray, npt.NDArray[Any]]):
    """``num_envs`` environments of a task stepped in one parallel compiled call, with
    autoreset on the next step; a subclass names the single environment (``single``) whose
    task and defaults it takes."""

    metadata: dict[str, Any] = {  # noqa: RUF012 (VectorEnv's own annotation)
        "render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    single: ClassVar[type[QuadpilotEnv]]

    def __init__(self, num_envs: int | np.integer[Any] = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None, **options: Any) -> None:
        if (isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral)
                or num_envs < 1):
            raise ValueError(f"num_envs must be a whole number >= 1, not {num_envs!r}")
        count = int(num_envs)
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not offered (None only)")
        self.render_mode = render_mode
        self.num_envs = count
        single = self.single
        common, task = split_options(single.name, options, single.make_task, single.defaults)
        self._world: World = World(count, task, **common)
        if max_episode_steps is not None:  # gymnasium.make_vec's, as TimeLimit would
            if (isinstance(max_episode_steps, bool)
                    or not isinstance(max_episode_steps, numbers.Integral)
                    or max_episode_steps < 1):
                raise ValueError(f"max_episode_steps must be >= 1, not {max_episode_steps!r}")
            self._world.settings[envstep.SETTING_MAX_STEPS] = int(max_episode_steps)
        self.single_observation_space = self._world.observation_space
        self.single_action_space = self._world.action_space
        self.observation_space = batch_space(self.single_observation_space, count)
        self.action_space = batch_space(self.single_action_space, count)
        self._generators: list[np.random.Generator] = [np.random.default_rng()
                                                        for _ in range(count)]
        self._autoreset: npt.NDArray[np.bool_] = np.zeros(count, dtype=bool)
        self._active: npt.NDArray[np.bool_] = np.ones(count, dtype=bool)
        self._needs_reset: bool = True

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each part of an environment's observation is (as
        :attr:`QuadpilotEnv.observation_slices`)."""
        return self._world.observation_slices()

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[FloatArray, dict[str, Any]]:
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, list | tuple):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed holds {len(seeds)} seeds for {self.num_envs} envs")
        else:
            raise ValueError(f"seed must be a whole number, a list of them (or None), or None, "
                             f"not {seed!r}")
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and options.get("reset_mask") is not None:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), "
                                 f"not {mask.shape}")
        for i, each in enumerate(seeds):
            if not mask[i]:
                continue
            if each is not None:  # None: go on drawing from the generator it has
                self._generators[i], _ = gymnasium.utils.seeding.np_random(each)
            self._world.reset(i, self._generators[i])
        self._autoreset[mask] = False
        self._needs_reset = False
        return self._world.observations.copy(), self._infos()

    def _infos(self) -> dict[str, Any]:
        """Every environment's time in its episode (s) and kernel status (and, for a task of
        targets, how many it reached and whether all), with their masks."""
        world = self._world
        every = np.ones(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {"time_s": world.steps * world.control_period,
                                 "status": world.status.copy(),
                                 "ending": np.array(envstep.ENDINGS)[world.endings]}
        if world.task.radius > 0.0:
            infos["targets_reached"] = world.current.copy()
            infos["is_success"] = world.current >= world.task.target_count
        for key in list(infos):
            infos[f"_{key}"] = every.copy()
        return infos

    def step(self, actions: npt.ArrayLike) -> tuple[FloatArray, npt.NDArray[Any],
                                                     npt.NDArray[Any], npt.NDArray[Any],
                                                     dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        world = self._world
        given = np.asarray(actions, dtype=np.float64)
        if given.shape != (self.num_envs, envstep.ACTION_SIZE):
            raise ValueError(f"the actions must have shape ({self.num_envs}, "
                             f"{envstep.ACTION_SIZE}), not {given.shape}")
        world.actions[:] = given
        np.logical_not(self._autoreset, out=self._active)
        world.step_many(self._active)
        # the step after an episode's end: a fresh start, its action unused
        for i in np.flatnonzero(self._autoreset):
            world.reset(int(i), self._generators[i])
        np.logical_or(world.terminated, world.truncated, out=self._autoreset)
        return (world.observations.copy(), world.rewards.copy(), world.terminated.copy(),
                world.truncated.copy(), self._infos())
