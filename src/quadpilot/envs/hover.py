"""``quadpilot/Hover-v0``: reach and hold a point, on the compiled kernel.

The vehicle starts at rest, level, its rotors at the hover speed, at a point drawn uniformly
within ``start_spread`` metres (per axis) of the target, and its heading drawn within
``start_yaw`` rad of north.  Every step the action is held over ``substeps`` physics steps of
``dt`` (100 Hz control over a 1 kHz loop by default).

Action: four numbers in [−1, 1] (clipped; NaN taken as 0).  ``action="rotor_speeds"``: four
normalised rotor speeds, 0 the hover speed, 1 the vehicle's largest, −1 its smallest, linear in
between on either side.  ``"thrust_rates"``: [collective thrust, p, q, r], the thrust 0 at the
weight, 1 at the rotors' most, −1 none, the rates ±``max_rate``, flown by the cascade's rate
terms.  ``"attitude"``: [roll, pitch (±``max_angle``), yaw (±π), thrust], flown by the inner
loop of ``controller``.  The motors' lag is modelled (the vehicle's ``motor_time_constant``).

Observation: :mod:`quadpilot.core.envstep`'s layout (position error, velocity, attitude as a
rotation matrix or, with ``attitude="quaternion"``, a quaternion, body rates, last action).

Reward per step: ``alive − position·|e| − velocity·|v| − rates·|ω| − action·|a|²`` with the
weights of ``reward`` (:data:`DEFAULT_REWARD`; e the position error, m; v the velocity, m/s;
ω the body rates, rad/s; a the action); the step that terminates gets −``termination`` instead
(so that ending an episode early never pays).

Terminated when the vehicle crashes or the numbers fail (the kernel's status), touches the
ground, strays farther than ``arena`` metres from the target, or tilts beyond ``max_tilt``;
truncated after ``episode_time`` seconds.
"""

from __future__ import annotations

import inspect
import math
import numbers
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadpilot.control import ControlLaw, Controller
from quadpilot.core import envstep
from quadpilot.core import gains as G
from quadpilot.core import state as S
from quadpilot.core.loop import new_aggregates
from quadpilot.core.wind import AIR_SIZE
from quadpilot.environment import Environment
from quadpilot.simulation import kernel_state, pack_params
from quadpilot.vehicle import Vehicle
from quadpilot.wind import Wind

FloatArray = npt.NDArray[np.float64]

DEFAULT_REWARD: dict[str, float] = {"alive": 1.0, "position": 0.5, "velocity": 0.05,
                                    "rates": 0.05, "action": 0.01, "termination": 100.0}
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


class _World:
    """The state of ``count`` Hover environments in arrays, row j environment j's, and what
    they share: the vehicle's parameters, the target, the options."""

    def __init__(self, count: int, *, vehicle: str | Vehicle, environment: Environment | None,
                 target: tuple[float, float, float], start_spread: float, start_yaw: float,
                 control_rate: float, dt: float, episode_time: float, arena: float,
                 max_tilt: float, attitude: str, action: str,
                 reward: Mapping[str, float] | None,
                 randomize: Mapping[str, float] | None, controller: ControlLaw | None,
                 max_angle: float, max_rate: float) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {', '.join(ACTIONS)}, not {action!r}")
        if attitude not in ATTITUDES:
            raise ValueError(f"attitude must be one of {', '.join(ATTITUDES)}, not {attitude!r}")
        weights = dict(DEFAULT_REWARD)
        for key, value in (reward or {}).items():
            if key not in weights:
                raise ValueError(f"reward has no term {key!r} (terms: {', '.join(weights)})")
            weights[key] = float(value)
            if not math.isfinite(weights[key]):
                raise ValueError(f"reward[{key!r}] must be finite, not {value!r}")
        if len(target) != 3 or not all(math.isfinite(float(v)) for v in target):
            raise ValueError(f"target must be three finite numbers [x north, y east, altitude] "
                             f"m, not {target!r}")
        if float(target[2]) - start_spread <= 0.0:
            raise ValueError(f"the target's altitude ({target[2]} m) must exceed start_spread "
                             f"({start_spread} m): every start must be above the ground")
        for name, value in (("dt", dt), ("control_rate", control_rate),
                            ("episode_time", episode_time), ("arena", arena),
                            ("max_tilt", max_tilt), ("max_angle", max_angle),
                            ("max_rate", max_rate)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and positive, not {value!r}")
        for name, value in (("start_spread", start_spread), ("start_yaw", start_yaw)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and at least 0, not {value!r}")
        if math.sqrt(3.0) * start_spread >= arena:
            raise ValueError(f"start_spread ({start_spread} m) must leave every start inside the "
                             f"arena ({arena} m): at most arena/√3 = {arena / math.sqrt(3):.3g} m")
        self.randomize: dict[str, float] = {}
        for key, value in (randomize or {}).items():
            if key not in RANDOMIZABLE:
                raise ValueError(f"randomize has no field {key!r} (fields: "
                                 f"{', '.join(RANDOMIZABLE)})")
            width = float(value)
            in_range = 0.0 <= width < 1.0 if key in VEHICLE_FIELDS else width >= 0.0
            if not (math.isfinite(width) and in_range):
                raise ValueError(f"randomize[{key!r}] must be "
                                 f"{'from 0 to below 1' if key in VEHICLE_FIELDS else '>= 0'}, "
                                 f"not {value!r}")
            self.randomize[key] = width
        substeps = round(1.0 / (control_rate * dt))
        if substeps < 1 or abs(substeps * control_rate * dt - 1.0) > 1e-9:
            raise ValueError(f"1/control_rate ({1.0 / control_rate:g} s) must be a whole number "
                             f"of physics steps dt ({dt:g} s)")
        self.vehicle = vehicle if isinstance(vehicle, Vehicle) else Vehicle.preset(vehicle)
        self.environment = environment if environment is not None else Environment()
        self.dt = dt
        self.substeps = substeps
        self.control_period = substeps * dt
        max_steps = math.ceil(episode_time / self.control_period - 1e-9)
        self.quaternion = attitude == "quaternion"
        self.start_spread = start_spread
        self.start_yaw = start_yaw
        self.target = np.array(target, dtype=np.float64)
        params = pack_params(self.vehicle, self.environment)
        self.params = np.repeat(params[None, :], count, axis=0)
        hover = self.vehicle.hover_rotor_speed(self.environment, float(self.target[2]))
        top = self.vehicle.rotor_speed_max
        speed_down = hover - self.vehicle.rotor_speed_min
        # a vehicle without a top speed: as far up as down
        speed_up = speed_down if top is None else top - hover
        self.settings = np.zeros(envstep.SETTING_SIZE)
        self.settings[envstep.SETTING_HOVER] = hover
        self.settings[envstep.SETTING_SPEED_UP] = speed_up
        self.settings[envstep.SETTING_SPEED_DOWN] = speed_down
        self.settings[envstep.SETTING_ARENA] = arena
        self.settings[envstep.SETTING_TILT_COSINE] = math.cos(max_tilt)
        self.settings[envstep.SETTING_MAX_STEPS] = max_steps
        weight = self.vehicle.mass * self.environment.gravity
        fastest = top if top is not None else 2.0 * hover
        most = 4.0 * self.vehicle.thrust_coefficient * fastest**2
        self.settings[envstep.SETTING_HOVER_THRUST] = weight
        self.settings[envstep.SETTING_THRUST_UP] = max(most - weight, 0.0)
        self.settings[envstep.SETTING_MAX_ANGLE] = max_angle
        self.settings[envstep.SETTING_MAX_RATE] = max_rate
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
        self.weights = np.array([weights[term] for term in envstep.REWARD_TERMS])
        size = (envstep.OBSERVATION_SIZE_QUATERNION if self.quaternion
                else envstep.OBSERVATION_SIZE)
        self.states = np.zeros((count, S.SIZE))
        self.air = np.zeros((count, AIR_SIZE))
        self.aggregates = np.repeat(new_aggregates()[None, :], count, axis=0)
        self.targets = np.repeat(self.target[None, :], count, axis=0)
        self.actions = np.zeros((count, 4))
        self.observations = np.zeros((count, size))
        self.status = np.zeros(count, dtype=np.int64)
        self.steps = np.zeros(count, dtype=np.int64)
        self.rewards = np.zeros(count)
        self.terminated = np.zeros(count, dtype=bool)
        self.truncated = np.zeros(count, dtype=bool)
        low = np.full(size, -np.inf)
        attitude_end = 10 if self.quaternion else 15
        low[6:attitude_end] = -1.0
        low[-4:] = -1.0
        self.observation_space = spaces.Box(low, -low, shape=(size,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float64)

    def reset(self, index: int, rng: np.random.Generator) -> None:
        """Environment ``index`` back to a fresh start drawn from ``rng``."""
        offset = rng.uniform(-self.start_spread, self.start_spread, 3)
        yaw = float(rng.uniform(-self.start_yaw, self.start_yaw))
        vehicle, environment = self._drawn_world(rng)
        # the turbulence's seed (a wind that sets its own replays it every episode)
        self.params[index] = pack_params(vehicle, environment, seed=int(rng.integers(2**63)))
        x, y, altitude = self.target + offset
        rigid_body = np.zeros(S.RIGID_BODY_SIZE)
        rigid_body[S.X], rigid_body[S.Y], rigid_body[S.Z] = x, y, -max(altitude, 0.0)
        rigid_body[S.YAW] = yaw
        self.states[index] = kernel_state(vehicle, environment, rigid_body)
        self.air[index] = 0.0
        self.memory[index] = 0.0
        self.aggregates[index] = new_aggregates()
        self.actions[index] = 0.0
        self.steps[index] = 0
        self.status[index] = S.STATUS_OK
        envstep.observe(self.states[index], self.targets[index], self.actions[index],
                        self.quaternion, self.observations[index])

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

    def info(self, index: int) -> dict[str, Any]:
        return {"time_s": float(self.steps[index] * self.control_period),
                "status": int(self.status[index])}


_OPTIONS_DOC = """Options (all keyword): ``vehicle`` (a preset's name or a
:class:`~quadpilot.Vehicle`), ``environment`` (:class:`~quadpilot.Environment`; default still
air, standard atmosphere, ground), ``target`` [x north, y east, altitude] m, ``start_spread`` m,
``start_yaw`` rad, ``control_rate`` Hz, ``dt`` s, ``episode_time`` s, ``arena`` m, ``max_tilt``
rad, ``attitude`` ("rotation" or "quaternion"), ``action`` ("rotor_speeds", "thrust_rates" or
"attitude"), ``controller`` (the law whose inner loop flies the attitude action; default the
vehicle's cascade), ``max_angle`` rad and ``max_rate`` rad/s (the attitude and rate actions at
±1), ``reward`` (weights by term, see :data:`DEFAULT_REWARD`), ``randomize`` (per episode, see
:data:`RANDOMIZABLE`)."""


def _checked_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The options with their defaults; ValueError naming an unknown one."""
    known = inspect.signature(_options).parameters
    for name in options:
        if name not in known:
            raise ValueError(f"Hover-v0 has no option {name!r} (options: {', '.join(known)})")
    return _options(**options)


def _options(vehicle: str | Vehicle = "luukkonen2011", environment: Environment | None = None,
             target: tuple[float, float, float] = (0.0, 0.0, 10.0), start_spread: float = 1.0,
             start_yaw: float = 0.5, control_rate: float = 100.0, dt: float = 0.001,
             episode_time: float = 10.0, arena: float = 10.0, max_tilt: float = 1.2,
             attitude: str = "rotation", action: str = "rotor_speeds",
             reward: Mapping[str, float] | None = None,
             randomize: Mapping[str, float] | None = None,
             controller: ControlLaw | None = None, max_angle: float = 0.5,
             max_rate: float = 3.0) -> dict[str, Any]:
    return dict(vehicle=vehicle, environment=environment, target=target,
                start_spread=start_spread, start_yaw=start_yaw, control_rate=control_rate,
                dt=dt, episode_time=episode_time, arena=arena, max_tilt=max_tilt,
                attitude=attitude, action=action, reward=reward, randomize=randomize,
                controller=controller, max_angle=max_angle, max_rate=max_rate)


class HoverEnv(gymnasium.Env[FloatArray, FloatArray]):
    __doc__ = f"""Reach and hold a point (``quadpilot/Hover-v0``; see :mod:`quadpilot.envs.hover`).

    {_OPTIONS_DOC}"""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Env's own annotation)

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not offered (None only)")
        self.render_mode = render_mode
        self._world = _World(1, **_checked_options(options))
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
        if given.shape != (4,):
            raise ValueError(f"the action must have shape (4,), not {given.shape}")
        world.actions[0] = given
        world.steps[0] += 1
        status, reward, terminated, truncated = envstep.step_one(
            world.states[0], world.actions[0], world.mode, world.params[0], world.gains,
            world.memory[0], world.air[0], world.aggregates[0], world.substeps, world.dt,
            world.targets[0], world.quaternion, world.weights, world.settings,
            int(world.steps[0]), world.observations[0])
        world.status[0] = status
        self._needs_reset = terminated or truncated
        return (world.observations[0].copy(), reward, terminated, truncated, world.info(0))


class HoverVectorEnv(VectorEnv[FloatArray, FloatArray, npt.NDArray[Any]]):
    __doc__ = f"""``num_envs`` Hover environments stepped in one parallel compiled call, with
    autoreset on the next step (``gymnasium.make_vec("quadpilot/Hover-v0", num_envs=N,
    vectorization_mode="vector_entry_point")``).  ``reset(seed=s)`` seeds environment i with
    s + i, as Gymnasium's own vector environments do, so that each equals a single
    environment reset with that seed and given the same actions.

    {_OPTIONS_DOC}"""

    metadata: dict[str, Any] = {  # noqa: RUF012 (VectorEnv's own annotation)
        "render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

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
        self._world: _World = _World(count, **_checked_options(options))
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
        """Every environment's time in its episode (s) and kernel status, with their masks."""
        world = self._world
        every = np.ones(self.num_envs, dtype=bool)
        return {"time_s": world.steps * world.control_period, "_time_s": every,
                "status": world.status.copy(), "_status": every.copy()}

    def step(self, actions: npt.ArrayLike) -> tuple[FloatArray, npt.NDArray[Any],
                                                     npt.NDArray[Any], npt.NDArray[Any],
                                                     dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        world = self._world
        given = np.asarray(actions, dtype=np.float64)
        if given.shape != (self.num_envs, 4):
            raise ValueError(f"the actions must have shape ({self.num_envs}, 4), not "
                             f"{given.shape}")
        world.actions[:] = given
        np.logical_not(self._autoreset, out=self._active)
        envstep.step_many(world.states, world.actions, world.mode, world.params, world.gains,
                          world.memory, world.air, world.aggregates, world.substeps, world.dt,
                          world.targets, world.quaternion, world.weights, world.settings,
                          world.steps, self._active, world.observations, world.status,
                          world.rewards, world.terminated, world.truncated)
        # the step after an episode's end: a fresh start, its action unused
        for i in np.flatnonzero(self._autoreset):
            world.reset(int(i), self._generators[i])
        np.logical_or(world.terminated, world.truncated, out=self._autoreset)
        return (world.observations.copy(), world.rewards.copy(), world.terminated.copy(),
                world.truncated.copy(), self._infos())
