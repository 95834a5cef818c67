"""The moving air: mean wind with shear, Dryden turbulence and 1-cosine gusts (docs/wind.md).

A :class:`Wind` is a validated description; :meth:`Wind.write_params` packs it into the
``WIND .. GUSTS`` entries of the kernel's parameter vector, and the compiled
:mod:`quadpilot.core.wind` turns those into the air velocity met at every step.
:meth:`Wind.series` runs that same compiled code for a vehicle at a fixed altitude and airspeed, for
users who want to look at the wind itself.

Velocities are NED (north, east, down), in m/s, and say where the air moves *to*;
``from_direction`` is the meteorological direction the wind blows *from*, in degrees clockwise from
north (270 = a west wind, moving east).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Self

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from quadpilot._types import NonNegative, Number, Positive, sized
from quadpilot.core import params as P
from quadpilot.core import wind as _wind
from quadpilot.errors import InputError

Intensity = Literal["light", "moderate", "severe"]
INTENSITY_W20_KNOTS: dict[str, float] = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""W20, the wind speed at 20 ft that sets MIL-F-8785C's low-altitude intensity, in knots."""
KNOT = _wind.KNOT  # m/s
FOOT = _wind.FOOT  # m
DEFAULT_REFERENCE_HEIGHT = 6.096  # m, 20 ft
DEFAULT_ROUGHNESS = 0.04572  # m, z0 = 0.15 ft, MIL-F-8785C flight phase C
DEFAULT_FROZEN_SPEED_FLOOR = 1.0  # m/s
SEED_LIMIT = 2**64


Vector3 = Annotated[tuple[Number, Number, Number], sized(3, "[north, east, down]")]
Seed = Annotated[int, Strict(), Field(ge=0, lt=SEED_LIMIT)]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class Gust(_Model):
    """A discrete 1-cosine gust: ``velocity·½(1 − cos(2π(t − start)/duration))`` while
    ``start ≤ t ≤ start + duration``, added to the air velocity."""

    start: Number = Field(description="s after the start of the flight when the gust begins")
    duration: Positive = Field(description="s from the gust's start to its end")
    velocity: Vector3 = Field(description="(north, east, down) m/s at the gust's peak")


class Turbulence(_Model):
    """Explicit Dryden intensities and scale lengths, the same at every altitude."""

    sigma: Annotated[tuple[NonNegative, NonNegative, NonNegative], sized(3, "[u, v, w]")] = Field(
        description="(σ_u, σ_v, σ_w), m/s: u along the mean wind, v across it, w down")
    scale: Annotated[tuple[Positive, Positive, Positive], sized(3, "[u, v, w]")] = Field(
        description="(L_u, L_v, L_w), m")


_MEAN_WIND_FIELDS = ("from_direction", "shear", "reference_height", "roughness")


def _error(field: str, message: str, value: Any) -> InitErrorDetails:
    return {"type": PydanticCustomError("value_error", message), "loc": (field,), "input": value}


def _direction_cos_sin(degrees: float) -> tuple[float, float]:
    """cos and sin of an angle in degrees, exact at multiples of 90°."""
    quarter = round(degrees / 90.0)
    rest = math.radians(degrees - 90.0 * quarter)
    cos_rest, sin_rest = math.cos(rest), math.sin(rest)
    return [(cos_rest, sin_rest), (-sin_rest, cos_rest), (-cos_rest, -sin_rest),
            (sin_rest, -cos_rest)][quarter % 4]


def write_still_air(params: np.ndarray) -> None:
    """Fill the ``WIND .. GUSTS`` entries of ``params`` with still air (no wind at all)."""
    params[P.WIND:P.SENSING] = 0.0
    params[P.WIND_REFERENCE_HEIGHT] = DEFAULT_REFERENCE_HEIGHT
    params[P.WIND_ROUGHNESS] = DEFAULT_ROUGHNESS
    params[P.FROZEN_SPEED_FLOOR] = DEFAULT_FROZEN_SPEED_FLOOR


def run_seed(seed: int, index: int) -> int:
    """A 64-bit turbulence seed for replicate ``index`` of a sweep whose seed is ``seed`` (the
    sweep passes the run's number within its grid cell): different for every replicate, the
    same every time (numpy's ``SeedSequence(seed, spawn_key=(index,))``)."""
    words = np.random.SeedSequence(seed, spawn_key=(index,)).generate_state(2, np.uint32)
    return (int(words[0]) << 32) | int(words[1])


class Wind(_Model):
    """The air the vehicle flies through: a mean wind, continuous turbulence and discrete gusts.

    The mean wind is either ``velocity`` — the same at every height — or ``speed`` at
    ``reference_height`` blowing from ``from_direction``, with the MIL-F-8785C log law
    ``W(h) = W(h_ref)·ln(h/z0)/ln(h_ref/z0)`` above z0 = ``roughness`` (0 below it), or no shear.
    ``turbulence`` is the Dryden model of MIL-F-8785C, low altitude: an intensity word (W20 = 15,
    30, 45 knots) or an explicit :class:`Turbulence`; its axes follow the mean wind and its
    frozen-field speed is the vehicle's speed through the mean air, at least
    ``frozen_speed_floor``.  ``seed`` picks the turbulence; without one a flight uses the seed it is
    given (a sweep gives every run its own), else 0.
    """

    velocity: Vector3 | None = Field(
        default=None, description="(north, east, down) m/s, the mean wind at every height")
    speed: NonNegative | None = Field(
        default=None, description="m/s, the mean wind speed at reference_height")
    reference_height: Positive = Field(
        default=DEFAULT_REFERENCE_HEIGHT, description="m above the ground where speed holds")
    from_direction: Number = Field(
        default=0.0, description="degrees clockwise from north the wind blows from (270: west)")
    shear: Literal["log", "none"] = Field(
        default="log", description="how speed changes with height: MIL-F-8785C log law, or none")
    roughness: Positive = Field(default=DEFAULT_ROUGHNESS, description="z0 of the log law, m")
    turbulence: Intensity | Turbulence | None = Field(
        default=None, description="Dryden turbulence: light, moderate, severe, or {sigma, scale}")
    gusts: Annotated[list[Gust], Field(max_length=P.MAX_GUSTS)] = Field(
        default_factory=list, description="discrete 1-cosine gusts")
    seed: Seed | None = Field(default=None, description="the turbulence's seed, 0 ≤ seed < 2^64")
    frozen_speed_floor: Positive = Field(
        default=DEFAULT_FROZEN_SPEED_FLOOR,
        description="m/s, the least speed at which the vehicle moves through the turbulence")

    @field_validator("turbulence", mode="before")
    @classmethod
    def _turbulence(cls, value: Any) -> Any:
        if value is None or isinstance(value, Turbulence):
            return value
        if isinstance(value, str):
            if value not in INTENSITY_W20_KNOTS:
                raise ValueError(f"unknown intensity {value!r}: light, moderate or severe, or "
                                 "explicit {sigma: [u, v, w], scale: [u, v, w]}")
            return value
        if isinstance(value, dict):
            return Turbulence.model_validate(value)  # its errors under turbulence.<field>
        shown = str(value).lower() if isinstance(value, bool) else repr(value)
        raise ValueError("must be light, moderate, severe, null or "
                         f"{{sigma: [u, v, w], scale: [u, v, w]}}, not {shown}")

    @model_validator(mode="after")
    def _one_mean_wind(self) -> Self:
        problems: list[InitErrorDetails] = []
        if self.velocity is not None and self.speed is not None:
            problems.append(_error("speed", "give velocity (the same at every height) or speed "
                                   "(with from_direction and shear), not both", self.speed))
        elif self.speed is None:
            for name in _MEAN_WIND_FIELDS:  # a default written out (to_yaml) is no conflict
                if getattr(self, name) != type(self).model_fields[name].default:
                    problems.append(_error(name, "describes a mean wind given by speed, and "
                                           + ("velocity is the same at every height"
                                              if self.velocity is not None else "none is given"),
                                           getattr(self, name)))
        elif self.shear == "log" and self.reference_height <= self.roughness:
            problems.append(_error("reference_height", f"{self.reference_height:g} m is not "
                                   f"above roughness ({self.roughness:g} m), as the log law "
                                   "needs", self.reference_height))
        if problems:
            raise ValidationError.from_exception_data("Wind", problems)
        return self

    # -- what the wind is ---------------------------------------------------------------------

    @property
    def mean_velocity(self) -> tuple[float, float, float]:
        """The mean wind (north, east, down) m/s: ``velocity``, or ``speed`` from
        ``from_direction`` (at ``reference_height`` with the log law)."""
        if self.velocity is not None:
            return self.velocity
        if self.speed is None:
            return 0.0, 0.0, 0.0
        cos_from, sin_from = _direction_cos_sin(self.from_direction)
        return -self.speed * cos_from + 0.0, -self.speed * sin_from + 0.0, 0.0

    @property
    def w20(self) -> float | None:
        """The W20 (m/s) of an intensity word, None for explicit or no turbulence."""
        if isinstance(self.turbulence, str):
            return INTENSITY_W20_KNOTS[self.turbulence] * KNOT
        return None

    def write_params(self, params: np.ndarray, seed: int | None = None) -> None:
        """Fill the ``WIND .. GUSTS`` entries of the kernel's ``params`` (``WIND = 0``, still air,
        when this wind has no mean, no turbulence and no gusts).  The turbulence's seed is
        ``self.seed``, else ``seed``, else 0."""
        write_still_air(params)
        north, east, down = self.mean_velocity
        params[P.WIND_NORTH], params[P.WIND_EAST], params[P.WIND_DOWN] = north, east, down
        sheared = self.speed is not None and self.shear == "log"
        params[P.WIND_SHEAR] = 1.0 if sheared else 0.0
        params[P.WIND_REFERENCE_HEIGHT] = self.reference_height
        params[P.WIND_ROUGHNESS] = self.roughness
        turbulent = False
        if isinstance(self.turbulence, str):
            params[P.TURBULENCE] = 1.0
            params[P.TURBULENCE_W20] = INTENSITY_W20_KNOTS[self.turbulence] * KNOT
            turbulent = True
        elif isinstance(self.turbulence, Turbulence) and any(self.turbulence.sigma):
            params[P.TURBULENCE] = 2.0
            params[P.TURBULENCE_SIGMA_U:P.TURBULENCE_SIGMA_W + 1] = self.turbulence.sigma
            params[P.TURBULENCE_SCALE_U:P.TURBULENCE_SCALE_W + 1] = self.turbulence.scale
            turbulent = True
        params[P.FROZEN_SPEED_FLOOR] = self.frozen_speed_floor
        key = self.seed if self.seed is not None else (seed if seed is not None else 0)
        if not 0 <= key < SEED_LIMIT:
            raise InputError(f"seed must be a whole number from 0 to 2^64 − 1, not {key}")
        params[P.SEED_HIGH] = float(key >> 32)
        params[P.SEED_LOW] = float(key & 0xFFFFFFFF)
        params[P.GUST_COUNT] = len(self.gusts)
        for row, gust in enumerate(self.gusts):
            base = P.GUSTS + P.GUST_SIZE * row
            params[base:base + P.GUST_SIZE] = (gust.start, gust.duration, *gust.velocity)
        moving = any(value != 0.0 for value in (north, east, down))
        params[P.WIND] = 1.0 if (moving or turbulent or self.gusts) else 0.0

    def _params(self, seed: int | None = None) -> np.ndarray:
        params = np.zeros(P.SIZE)
        self.write_params(params, seed)
        return params

    def mean_at(self, altitude: float) -> tuple[float, float, float]:
        """The mean wind (north, east, down) m/s at ``altitude`` (m above the ground), as the
        kernel sees it."""
        north, east, down = _wind.mean_wind(self._params(), float(altitude))
        return float(north), float(east), float(down)

    def turbulence_at(self, altitude: float
                      ) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """((σ_u, σ_v, σ_w) m/s, (L_u, L_v, L_w) m) at ``altitude``, None without turbulence."""
        params = self._params()
        if params[P.TURBULENCE] == 0.0:
            return None
        su, sv, sw, lu, lv, lw = _wind.turbulence_model(params, float(altitude))
        return (su, sv, sw), (lu, lv, lw)

    def series(self, duration: float, dt: float, *, altitude: float, airspeed: float,
               seed: int | None = None) -> np.ndarray:
        """The (n, 3) NED air velocity (m/s) met by a vehicle at ``altitude`` (m above the ground)
        moving at ``airspeed`` (m/s) through the mean air along the mean wind: row k at
        ``t = k·dt``, for ``k·dt < duration``.  The same compiled generator as a flight; ``seed``,
        when given, overrides the wind's own (else the wind's seed, else 0)."""
        for name, value, least in (("duration", duration, 0.0), ("dt", dt, 0.0)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > least):
                raise InputError(f"{name} must be a finite number of seconds above 0, not "
                                 f"{value!r}")
        for name, value in (("altitude", altitude), ("airspeed", airspeed)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name} must be a finite number ≥ 0, not {value!r}")
        count = max(1, math.ceil(duration / dt - 1e-9))
        wind = self if seed is None else self.model_copy(update={"seed": None})
        params = wind._params(seed)
        north, east, down = _wind.mean_wind(params, float(altitude))
        horizontal = math.hypot(params[P.WIND_NORTH], params[P.WIND_EAST])
        if horizontal > 0.0:
            along = (params[P.WIND_NORTH] / horizontal, params[P.WIND_EAST] / horizontal)
        else:
            along = (1.0, 0.0)
        velocity = np.empty((count, 3))
        velocity[:] = (north + airspeed * along[0], east + airspeed * along[1], down)
        heights = np.full(count, float(altitude))
        out = np.empty((count, 3))
        _wind.air_velocity_series(params, np.zeros(_wind.AIR_SIZE), heights, velocity,
                                  float(dt), out)
        return out
