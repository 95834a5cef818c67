"""Controller gains: typed, validated, with the paper's preset.

The cascade (ARCHITECTURE §2, compiled in :mod:`quadpilot.core.control`): an outer position and
altitude loop gives desired roll, pitch and total thrust; an inner attitude loop gives the torques;
every derivative term acts on the measured state.

How the outer-loop gains of the ``paper`` preset were chosen (the paper gives none).  Linearised
about hover, a horizontal channel is ``ẍ = g·tilt``, the tilt follows the inner loop
``Kp/(J s² + Kd s + Kp)``, and the outer PD asks for ``a = kp·(x_ref − x) − kd·ẋ``, i.e. a tilt
of ``a/g``.  The closed loop from x_ref to x is then
``Kp·kp / (J s⁴ + Kd s³ + Kp s² + Kp·kd s + Kp·kp)``: no zeros, because the derivative acts on
the measurement.  :func:`place_horizontal_poles` solves for the (kp, kd) that put a pair of its
poles exactly at damping ζ and natural frequency ωn, by dividing the quartic by
``s² + 2ζωn s + ωn²``.  The inner roll loop is the slower one (poles −2.05 and −80 rad/s against
−3.1 and −79 for pitch), so the pair is placed on the roll axis (y) of the default vehicle, at
ζ = 0.5, ωn = 1.25 rad/s.  Its other poles are −80 and −0.77 rad/s: the slow real pole close to
the pair cancels most of the pair's overshoot.  On the pitch axis (x) the same gains give poles
at −0.99 ± 0.84j, −1.08 and −79.  The linear unit steps show 0.8 % overshoot and 3.9 s settling
(2 %) in y, 0.1 % and 4.5 s in x: the shortest settling, on the slower axis, of a grid over ζ
and ωn with both overshoots under 1 %.  The altitude channel with tilt compensation is exactly
``ḧ = a`` (a double integrator), and kp = kd = 4 puts a double pole at −2 rad/s: critically
damped, no overshoot, 2 % settling in 2.9 s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from quadpilot._types import NonNegative, Number, Positive
from quadpilot.core import gains as G


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class PD(_Strict):
    """One PD law ``kp·error − kd·measured rate``."""

    kp: NonNegative = Field(description="proportional gain")
    kd: NonNegative = Field(description="derivative gain, on the measured rate")


class AttitudeGains(_Strict):
    """Inner loop: torque (N·m) per rad of angle error and per rad/s of body rate."""

    roll: PD
    pitch: PD
    yaw: PD


class PositionGains(_Strict):
    """Horizontal outer loop: desired acceleration per m of error (kp, 1/s²) and per m/s of
    measured velocity (kd, 1/s); the desired roll and pitch are limited to ``max_tilt``."""

    kp: NonNegative
    kd: NonNegative
    max_tilt: Annotated[Number, Field(gt=0.0, le=math.radians(80.0))] = Field(
        default=math.radians(30.0), description="limit on desired roll and pitch, rad"
    )


class AltitudeGains(_Strict):
    """Altitude outer loop: desired vertical acceleration per m of error (kp, 1/s²) and per m/s of
    measured climb rate (kd, 1/s), added to gravity feed-forward."""

    kp: NonNegative
    kd: NonNegative


class Controller(_Strict):
    """Gains and rates of the cascade PD controller."""

    attitude: AttitudeGains
    position: PositionGains
    altitude: AltitudeGains
    outer_loop_rate: Positive | None = Field(
        default=None, description="rate of the position loop, Hz; None = every simulation step"
    )

    @classmethod
    def preset(cls, name: str = "paper", overrides: Mapping[str, Any] | None = None) -> Controller:
        """A named controller from :data:`PRESETS`, with ``overrides`` merged in field by field
        (``{"position": {"kp": 0.7}}`` changes that gain alone)."""
        try:
            fields = PRESETS[name]
        except KeyError:
            known = ", ".join(sorted(PRESETS))
            raise ValueError(f"unknown controller preset {name!r} (known: {known})") from None
        return cls.model_validate(_merged(fields, overrides or {}))

    @staticmethod
    def presets() -> list[str]:
        """The names of the built-in controllers."""
        return sorted(PRESETS)

    def outer_loop_every(self, dt: float) -> int:
        """How many steps of ``dt`` pass between position-loop updates."""
        if self.outer_loop_rate is None:
            return 1
        steps = round(1.0 / (self.outer_loop_rate * dt))
        if steps < 1:
            raise ValueError(
                f"outer_loop_rate {self.outer_loop_rate} Hz is faster than the simulation step "
                f"({1.0 / dt:g} Hz)"
            )
        return int(steps)

    def pack(self, dt: float, ideal: bool = False) -> np.ndarray:
        """The flat gain vector the compiled controller reads (:mod:`quadpilot.core.gains`)."""
        gains = np.empty(G.SIZE)
        gains[G.ROLL_KP], gains[G.ROLL_KD] = self.attitude.roll.kp, self.attitude.roll.kd
        gains[G.PITCH_KP], gains[G.PITCH_KD] = self.attitude.pitch.kp, self.attitude.pitch.kd
        gains[G.YAW_KP], gains[G.YAW_KD] = self.attitude.yaw.kp, self.attitude.yaw.kd
        gains[G.POSITION_KP], gains[G.POSITION_KD] = self.position.kp, self.position.kd
        gains[G.MAX_TILT] = self.position.max_tilt
        gains[G.ALTITUDE_KP], gains[G.ALTITUDE_KD] = self.altitude.kp, self.altitude.kd
        gains[G.OUTER_EVERY] = self.outer_loop_every(dt)
        gains[G.IDEAL] = 1.0 if ideal else 0.0
        return gains


def _merged(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    result = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(result.get(key), Mapping):
            result[key] = _merged(result[key], value)
        else:
            result[key] = value
    return result


def place_horizontal_poles(
    inner: PD, inertia: float, damping: float, natural_frequency: float
) -> tuple[float, float]:
    """Outer-loop (kp, kd) that put a closed-loop pole pair at ``damping`` and
    ``natural_frequency`` (rad/s) for a horizontal channel behind the inner loop ``inner``.

    Solves ``J s⁴ + Kd s³ + Kp s² + Kp·kd s + Kp·kp = (s² + 2ζω s + ω²)(J s² + α s + β)``.
    """
    zeta_omega = damping * natural_frequency
    omega2 = natural_frequency**2
    alpha = inner.kd - 2.0 * zeta_omega * inertia
    beta = inner.kp - 2.0 * zeta_omega * alpha - omega2 * inertia
    kd = (2.0 * zeta_omega * beta + omega2 * alpha) / inner.kp
    kp = omega2 * beta / inner.kp
    return kp, kd


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {
        # Table 1 of the paper, N·m/rad and N·m·s/rad
        "attitude": {
            "roll": {"kp": 0.8, "kd": 0.4},
            "pitch": {"kp": 1.2, "kd": 0.4},
            "yaw": {"kp": 1.0, "kd": 0.4},
        },
        # place_horizontal_poles(roll, Ixx of luukkonen2011, 0.5, 1.25) = (0.58594, 1.23814)
        "position": {"kp": 0.586, "kd": 1.238, "max_tilt": math.radians(30.0)},
        "altitude": {"kp": 4.0, "kd": 4.0},
        "outer_loop_rate": None,
    },
}
