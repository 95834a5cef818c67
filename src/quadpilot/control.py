"""Controller gains: typed, validated, with the paper's preset.

The cascade (docs/control.md, "The cascade"; compiled in :mod:`quadpilot.core.control`): an outer
position and altitude loop gives desired roll, pitch and total thrust; an inner attitude loop gives
the torques; every derivative term acts on the measured state.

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

Table 1's gains are absolute torques (N·m/rad, N·m·s/rad) for the paper's body, whose moments of
inertia are 4.856e-3 kg·m² about roll and pitch; on a 1.4e-5 kg·m² body (``crazyflie2``), whose
rotors give a hundredth of the torque, they saturate the rotors for a quarter of a degree of pitch
error, nearly every step.  The gains derived
for a vehicle (:meth:`Controller.for_vehicle`, what a scenario without ``controller: {preset:}``
flies) keep the paper's design instead of its numbers:

* inner loop: Kp and Kd of each axis scaled by that axis's moment of inertia over the paper
  vehicle's, so that ``J s² + Kd s + Kp`` has the same roots, the same closed-loop attitude poles
  as Table 1 gives the paper's vehicle;
* horizontal loop: :func:`place_horizontal_poles` at ζ = 0.5, ωn = 1.25 rad/s on the roll axis,
  rounded to three decimals as in ``paper``.  With the inner loop scaled per axis the quartic is
  the paper vehicle's times a constant, so the placed gains are the same 0.586 and 1.238;
* altitude loop: kp = kd = 4 (a double pole at −2 rad/s) as long as the rotors leave the vehicle
  at least the paper vehicle's vertical headroom (:func:`vertical_headroom`: the upward
  acceleration left at full thrust while tilted to ``max_tilt``, and the downward one at the
  lowest rotor speed, at sea level and standard gravity: 7.18 m/s² for ``luukkonen2011``).  A
  vehicle with less gets ωn² scaled down by the ratio (still critically damped), so that the
  largest altitude error flown without reaching a thrust limit, headroom/kp, stays the paper
  vehicle's 1.8 m; a vehicle that cannot hold its
  altitude at the tilt limit, or cannot hover, is refused.

For the paper's vehicle the derived gains are exactly ``paper``.
:meth:`Controller.saturation_angle` tells how far a set of gains is from the vehicle's torque
limits, and :meth:`Controller.misfit` says why gains cannot fly a vehicle, for instance because
they saturate the rotors for less than 1° of attitude error (Table 1 on ``crazyflie2``: 0.25° of
pitch).  A scenario that names ``preset: paper`` is refused on a vehicle the preset does not fit,
with the way out in the message; gains a scenario writes out on the vehicle's default are flown
as written.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal, Self, cast, overload

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from quadpilot._types import NonNegative, Number, Positive
from quadpilot.core import gains as G
from quadpilot.core.atmosphere import STANDARD_GRAVITY
from quadpilot.errors import InputError
from quadpilot.vehicle import Vehicle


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

    @overload
    @classmethod
    def preset(cls, name: Literal["paper"] = "paper",
               overrides: Mapping[str, Any] | None = None) -> Controller: ...

    @overload
    @classmethod
    def preset(cls, name: Literal["geometric"],
               overrides: Mapping[str, Any] | None = None) -> GeometricController: ...

    @overload
    @classmethod
    def preset(cls, name: Literal["pid"],
               overrides: Mapping[str, Any] | None = None) -> PIDController: ...

    @overload
    @classmethod
    def preset(cls, name: Literal["robust"],
               overrides: Mapping[str, Any] | None = None) -> RobustController: ...

    @overload
    @classmethod
    def preset(cls, name: str, overrides: Mapping[str, Any] | None = None) -> ControlLaw: ...

    @classmethod
    def preset(cls, name: str = "paper", overrides: Mapping[str, Any] | None = None
               ) -> ControlLaw:
        """A named controller of any law (:func:`presets`: a cascade, a geometric, a PID or a
        robust one), with ``overrides`` merged in field by field (``{"position": {"kp": 0.7}}``
        changes that gain alone)."""
        law = _LAW_OF_PRESET.get(name)
        if law is None:
            raise ValueError(f"unknown controller preset {name!r} "
                             f"(known: {', '.join(Controller.presets())})")
        if law is not cls and law is not Controller:
            return cast(ControlLaw, law.preset(name, overrides))
        return cls.model_validate(_merged(PRESETS[name], overrides or {}))

    @staticmethod
    def presets() -> list[str]:
        """The names of the built-in controllers of every law."""
        return sorted(_LAW_OF_PRESET)

    @staticmethod
    def describe_presets() -> list[tuple[str, str]]:
        """Every built-in controller's name with one line on what it is, in the order a user
        would try them (``quadpilot controllers``)."""
        return [(name, PRESET_SUMMARIES[name]) for name in PRESET_SUMMARIES]

    @classmethod
    def for_vehicle(cls, vehicle: Vehicle, overrides: Mapping[str, Any] | None = None
                    ) -> Controller:
        """The default controller of ``vehicle``: the paper's closed-loop design, with gains
        derived for this vehicle's inertia and thrust (see the module's docstring), and
        ``overrides`` merged in as for :meth:`preset`.  For the paper's vehicle
        (``luukkonen2011``) it is exactly ``preset("paper")``.

        Raises InputError for a vehicle that cannot hover or hold its altitude at the tilt limit.
        """
        extra = overrides or {}
        tilt = cls.model_validate(_merged(PRESETS["paper"], extra)).position.max_tilt
        return cls.model_validate(_merged(_derived(vehicle, tilt), extra))

    def saturation_angle(self, vehicle: Vehicle) -> tuple[float, float, float]:
        """For roll, pitch and yaw, the attitude error (rad) at which this controller's
        proportional term alone asks for all the torque ``vehicle``'s rotors can give about hover
        (sea level, standard gravity); infinite for a zero gain.

        Table 1 on its own vehicle: 37°, 25° and 10°; on ``crazyflie2``: 0.38°, 0.25° and 0.38°.
        """
        roll_pitch, yaw = _torque_authority(vehicle)
        gains = (self.attitude.roll.kp, self.attitude.pitch.kp, self.attitude.yaw.kp)
        limits = (roll_pitch, roll_pitch, yaw)
        return tuple(  # type: ignore[return-value]
            limit / kp if kp > 0.0 else math.inf for limit, kp in zip(limits, gains, strict=True))

    def misfit(self, vehicle: Vehicle) -> str | None:
        """Why this controller cannot fly ``vehicle``, or None: the rotors must give the torque
        its proportional terms ask for an attitude error of :data:`SMALLEST_SATURATION_ANGLE` on
        every axis (:meth:`saturation_angle`), and :func:`vertical_headroom` must accept the
        vehicle at the tilt limit."""
        angles = self.saturation_angle(vehicle)
        worst = _misfit_of(vehicle, self.position.max_tilt, angles)
        if not isinstance(worst, int):
            return worst
        axis = ("roll", "pitch", "yaw")[worst]
        gain = getattr(self.attitude, axis).kp
        return (f"the {axis} gain kp = {gain:g} N·m/rad asks for more torque than the vehicle's "
                f"rotors can give ({gain * angles[worst]:.3g} N·m about hover) for a {axis} error "
                f"of {math.degrees(angles[worst]):.2g}°: it would saturate nearly every step")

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
        gains = np.zeros(G.SIZE)  # the geometric law's entries stay zero
        gains[G.LAW] = G.LAW_CASCADE
        gains[G.ROLL_KP], gains[G.ROLL_KD] = self.attitude.roll.kp, self.attitude.roll.kd
        gains[G.PITCH_KP], gains[G.PITCH_KD] = self.attitude.pitch.kp, self.attitude.pitch.kd
        gains[G.YAW_KP], gains[G.YAW_KD] = self.attitude.yaw.kp, self.attitude.yaw.kd
        gains[G.POSITION_KP], gains[G.POSITION_KD] = self.position.kp, self.position.kd
        gains[G.MAX_TILT] = self.position.max_tilt
        gains[G.ALTITUDE_KP], gains[G.ALTITUDE_KD] = self.altitude.kp, self.altitude.kd
        gains[G.OUTER_EVERY] = self.outer_loop_every(dt)
        gains[G.IDEAL] = 1.0 if ideal else 0.0
        return gains


class _PerUnitLaw(_Strict):
    """What the laws whose gains are per unit mass and inertia share: their presets, and one
    update every step."""

    PRESETS: ClassVar[dict[str, dict[str, Any]]]

    @classmethod
    def preset(cls, name: str, overrides: Mapping[str, Any] | None = None) -> Self:
        """A named controller of this law from its ``PRESETS``, with ``overrides`` merged in
        field by field."""
        try:
            fields = cls.PRESETS[name]
        except KeyError:
            raise ValueError(f"unknown controller preset {name!r} for {cls.__name__} "
                             f"(known: {', '.join(sorted(cls.PRESETS))})") from None
        return cls.model_validate(_merged(fields, overrides or {}))

    @classmethod
    def presets(cls) -> list[str]:
        """The names of this law's built-in controllers."""
        return sorted(cls.PRESETS)

    def outer_loop_every(self, dt: float) -> int:
        """The law has no separate outer loop: it runs whole every step (1)."""
        return 1


TiltLimit = Annotated[Number, Field(gt=0.0, le=math.radians(80.0))]
"""A limit on tilt, rad: above 0, at most 80°."""


def _thrust_tilt_field() -> Any:
    """The ``max_tilt`` field of the laws that limit the thrust direction (default 30°)."""
    return Field(default=math.radians(30.0),
                 description="limit on the angle between the desired thrust and vertical, rad")


class GeometricPositionGains(_Strict):
    """Position loop of the geometric law: desired acceleration per m of position error (kx, 1/s²)
    and per m/s of velocity error (kv, 1/s), i.e. Lee's k_x and k_v over the mass; the desired
    thrust direction is kept within ``max_tilt`` of vertical."""

    kx: Positive = Field(description="desired acceleration per m of position error, 1/s²")
    kv: Positive = Field(description="desired acceleration per m/s of velocity error, 1/s")
    max_tilt: TiltLimit = _thrust_tilt_field()


class GeometricAttitudeGains(_Strict):
    """Attitude loop of the geometric law, per unit inertia: angular acceleration (rad/s²) per unit
    of the attitude error e_R (kr, 1/s²; K_R = kr·J) and per rad/s of body-rate error (komega,
    1/s; K_Ω = komega·J)."""

    kr: Positive = Field(description="angular acceleration per unit of attitude error, 1/s²")
    komega: Positive = Field(description="angular acceleration per rad/s of rate error, 1/s")


class GeometricController(_PerUnitLaw):
    """Gains of the geometric tracking controller on SE(3) (Lee, Leok & McClamroch 2010), flown by
    :mod:`quadpilot.core.geometric`: it reads the attitude from the quaternion and recovers from
    any attitude, upside down included.

    The gains are per unit mass and inertia, so one set gives every vehicle the same closed-loop
    bandwidth: linearised about hover each attitude axis is ``s² + komega s + kr`` and each
    translation axis ``s² + kv s + kx``.  For a vehicle with equal moments of inertia this is
    Lee's law with scalar gains ``K_R = kr·J``, ``K_Ω = komega·J``; otherwise the gains are the
    diagonal matrices ``kr·J`` and ``komega·J``.

    The preset ``geometric`` (:data:`GEOMETRIC_PRESETS`), and why:

    * ``kr = 100 /s²``: since |e_R| ≤ 1 (it is sin θ for an error of θ), the proportional term
      never asks for more than ``kr·J``, 100 rad/s² of angular acceleration, and the roll and
      pitch torque the rotors of ``luukkonen2011`` can give about hover is 106 rad/s² of it
      (``crazyflie2``: 375 rad/s²).  So the proportional term alone never saturates roll or
      pitch on either vehicle; the attitude's natural frequency is √kr = 10 rad/s.
    * ``komega = 20 /s``: damping ζ = komega/(2√kr) = 1, a double pole at −10 rad/s, the
      fastest linear attitude loop without overshoot at that frequency.  Braking a 10 rad/s
      tumble asks for 200 rad/s²: the mixer then scales roll and pitch torque together and the
      rotors give what they have.
    * ``kx = 4 /s², kv = 4 /s``: a double pole at −2 rad/s for each translation axis, five times
      slower than the attitude loop so that the attitude follows the thrust direction asked for;
      the largest altitude error flown without reaching the thrust limit is then the vertical
      headroom over kx, 7.18/4 = 1.8 m for ``luukkonen2011``, as with the cascade's altitude
      loop (kp = kd = 4).
    * ``max_tilt = 30°``, the cascade's: the scenario's check of ``guidance.acceleration``
      against ``g·tan(max_tilt)`` holds for both laws.

    Yaw is the weak axis: the rotors of ``luukkonen2011`` give 20 rad/s² about z at hover, so
    kr asks for all of it from an error of 11.5° of yaw on; the mixer gives yaw up first, as it
    should.
    """

    PRESETS: ClassVar[dict[str, dict[str, Any]]]

    position: GeometricPositionGains
    attitude: GeometricAttitudeGains

    def saturation_angle(self, vehicle: Vehicle) -> tuple[float, float, float]:
        """For an attitude error about body x, y and z alone, the angle (rad) from which the
        proportional term ``kr·J·sin θ`` asks for all the torque ``vehicle``'s rotors can give
        about hover (sea level, standard gravity); infinite when it never does.

        The preset on ``luukkonen2011``: never about x and y, 11.5° about z."""
        return _unit_gain_saturation(vehicle, (self.attitude.kr,) * 3)

    def misfit(self, vehicle: Vehicle) -> str | None:
        """Why this controller cannot fly ``vehicle``, or None: as for the cascade
        (:meth:`Controller.misfit`), the rotors must give the torque the proportional term asks
        for an attitude error of :data:`SMALLEST_SATURATION_ANGLE` about every axis, and
        :func:`vertical_headroom` must accept the vehicle at the tilt limit."""
        return _unit_gain_misfit(vehicle, self.position.max_tilt, (self.attitude.kr,) * 3,
                                 f"the attitude gain kr = {self.attitude.kr:g} /s²")

    def pack(self, dt: float, ideal: bool = False) -> np.ndarray:
        """The flat gain vector the compiled controller reads (:mod:`quadpilot.core.gains`), with
        ``LAW`` = geometric; the other laws' entries stay zero."""
        return _geometric_gain_vector(G.LAW_GEOMETRIC, self.position, self.attitude, dt, ideal)


class PIDGains(_Strict):
    """One PID term of the flight stacks: ``kp·error + ki·∫error − kd·(measured derivative)``,
    the derivative on the measurement, never on the error."""

    kp: Positive = Field(description="per unit of error")
    ki: NonNegative = Field(default=0.0, description="per unit of integrated error, /s")
    kd: NonNegative = Field(default=0.0, description="per unit of the measurement's rate, s")


class PIDPositionGains(_Strict):
    """Position P of the PID law: the velocity asked for per m of position error (1/s); the
    desired thrust direction is kept within ``max_tilt`` of vertical."""

    horizontal: Positive = Field(description="horizontal velocity per m of error, 1/s")
    vertical: Positive = Field(description="climb rate per m of altitude error, 1/s")
    max_tilt: TiltLimit = _thrust_tilt_field()


class PIDVelocityGains(_Strict):
    """Velocity PID of the PID law, per unit mass: acceleration (m/s²) per m/s of velocity error
    (kp, 1/s), per m of its integral (ki, 1/s²) and per m/s² of measured acceleration (kd)."""

    horizontal: PIDGains
    vertical: PIDGains
    integral_limit: Positive = Field(
        description="the most the integral may add on each axis, m/s²")


class PIDAttitudeGains(_Strict):
    """Attitude P of the PID law: the body rate asked for (rad/s) per unit of attitude error."""

    roll_pitch: Positive = Field(description="roll and pitch rate per unit of error, 1/s")
    yaw: Positive = Field(description="yaw rate per unit of error, 1/s")


class PIDRateGains(_Strict):
    """Body-rate PID of the PID law, per unit inertia: angular acceleration (rad/s²) per rad/s
    of rate error (kp, 1/s), per rad of its integral (ki, 1/s²) and per rad/s² of measured
    angular acceleration (kd); the torque is J times it."""

    roll_pitch: PIDGains
    yaw: PIDGains
    integral_limit: Positive = Field(
        description="the most the integral may add on each axis, rad/s²")


class PIDController(_PerUnitLaw):
    """Gains of the PID cascade that the flight stacks fly (PX4, ArduPilot), compiled in
    :mod:`quadpilot.core.pid`: position P → velocity PID → acceleration and thrust with tilt
    compensation → attitude P → body-rate PID, with the set-point's velocity and acceleration
    fed forward and both integrals protected against wind-up (none while saturated or on the
    ground, and each clamped).

    Its gains are per unit mass and inertia, so the one preset gives every vehicle the same
    bandwidth.  The preset ``pid``, and why (linearised about hover):

    * attitude and rate: each roll and pitch axis is ``s² + kp_rate s + kp_rate kp_att``; with
      ``kp_rate = 40 /s`` and ``kp_att = 8 /s`` its poles are −11 and −29 rad/s, no overshoot,
      as fast as the geometric law's double pole at −10.  The rate integral (ki = 20 /s²) only
      trims what the model leaves out; it adds a slow zero and pole near −0.5 rad/s.  Yaw:
      ``kp_rate = 10``, ``kp_att = 3``, poles −5 ± 2.2j (+ the integral's), gentle, since the
      rotors of ``luukkonen2011`` give only 20 rad/s² about z.
    * velocity and position, per axis ``s³ + kv s² + (kv kp + ki) s + ki kp`` (the position P
      in front of the velocity PI): kp = 1.5 /s, kv = 5 /s, ki = 4 /s² put its poles at −0.71
      and −2.15 ± 1.95j rad/s, five times slower than the attitude so that the attitude follows
      the thrust direction asked for.  The slow real pole is the integral's: in a steady wind
      the offset it takes out falls by e every 1.4 s.  The same numbers serve the vertical axis.
    * ``integral_limit``: 5 m/s² (about half of g) and 50 rad/s².
    * ``max_tilt`` 45°, PX4's default (``MPC_TILTMAX_AIR``): in a 5 m/s wind with moderate
      turbulence the drag of the strong spells needs more than the 30° of ``paper`` and
      ``geometric`` (with 30° every law is blown off the paper's square in 4 or 5 of 5 seeds).
    * no derivative terms (kd = 0): the feed-forward and the attitude loop's own damping are
      enough here; they are there, on the filtered measurement (``derivative_cutoff``), for a
      vehicle that needs them.
    """

    PRESETS: ClassVar[dict[str, dict[str, Any]]]

    position: PIDPositionGains
    velocity: PIDVelocityGains
    attitude: PIDAttitudeGains
    rate: PIDRateGains
    derivative_cutoff: NonNegative = Field(
        default=50.0, description="Hz, first-order low-pass on the measured derivatives; 0: none")

    def saturation_angle(self, vehicle: Vehicle) -> tuple[float, float, float]:
        """For an attitude error about body x, y and z alone, from rest, the angle (rad) from
        which the proportional path ``J·kp_rate·kp_att·sin θ`` asks for all the torque the
        rotors can give about hover; infinite when it never does."""
        return _unit_gain_saturation(vehicle, self._attitude_stiffness())

    def _attitude_stiffness(self) -> tuple[float, float, float]:
        roll_pitch = self.rate.roll_pitch.kp * self.attitude.roll_pitch
        return roll_pitch, roll_pitch, self.rate.yaw.kp * self.attitude.yaw

    def misfit(self, vehicle: Vehicle) -> str | None:
        """Why this controller cannot fly ``vehicle``, or None (as for the geometric law)."""
        stiffness = self._attitude_stiffness()
        return _unit_gain_misfit(vehicle, self.position.max_tilt, stiffness,
                                 f"the product of the attitude and rate gains, kp_att·kp_rate = "
                                 f"{min(stiffness):g}..{max(stiffness):g} /s²,")

    def pack(self, dt: float, ideal: bool = False) -> np.ndarray:
        """The flat gain vector the compiled controller reads (:mod:`quadpilot.core.gains`), with
        ``LAW`` = PID."""
        gains = _unit_gain_vector(G.LAW_PID, self.position.max_tilt, dt, ideal)
        gains[G.PID_POSITION_KP] = self.position.horizontal
        gains[G.PID_POSITION_KP_VERTICAL] = self.position.vertical
        for first, term in ((G.PID_VELOCITY_KP, self.velocity.horizontal),
                            (G.PID_VELOCITY_KP_VERTICAL, self.velocity.vertical),
                            (G.PID_RATE_KP, self.rate.roll_pitch),
                            (G.PID_RATE_KP_YAW, self.rate.yaw)):
            gains[first:first + 3] = term.kp, term.ki, term.kd  # kp, ki, kd are adjacent
        gains[G.PID_VELOCITY_INTEGRAL_LIMIT] = self.velocity.integral_limit
        gains[G.PID_ATTITUDE_KP] = self.attitude.roll_pitch
        gains[G.PID_ATTITUDE_KP_YAW] = self.attitude.yaw
        gains[G.PID_RATE_INTEGRAL_LIMIT] = self.rate.integral_limit
        gains[G.PID_DERIVATIVE_CUTOFF] = self.derivative_cutoff
        return gains


class RobustController(_PerUnitLaw):
    """Gains of the ``robust`` controller: incremental nonlinear dynamic inversion (INDI, Smeur,
    Chu & de Croon 2016; Tal & Karaman 2021) on the geometric law, compiled in
    :mod:`quadpilot.core.indi`.  It measures the linear and angular accelerations and the rotor
    speeds, takes what is neither gravity nor the rotors' thrust and torque for a disturbance,
    and asks the rotors for that much less: a steady wind leaves no offset, a step of force is
    rejected at the rate of the measurement filter, with nothing to wind up.

    ``position`` and ``attitude`` are the geometric law's gains (same meaning, per unit mass and
    inertia); the preset ``robust`` takes the geometric preset's (double poles at −2 and −10
    rad/s: see :class:`GeometricController`), so that the two differ only by the disturbance
    measured and by the tilt limit: 50°.  The wind needs it: in a 5 m/s wind with moderate
    turbulence the strongest spells (over 15 m/s) push harder than the rotors can lean against
    at 30°, and on ``paper-hurdle`` with the preset's drag, 50 seeds, the smallest clearance was
    under 0.8 m in 1 of 50 at 45° and in none at 50° (smallest 0.91 m).  The vertical headroom
    left at 50° on ``luukkonen2011`` is 2.8 m/s² (:func:`vertical_headroom`).

    ``filter_cutoff``: the first-order low-pass on the measured accelerations and on
    the rotors' thrust and torque (the same on both, so they stay in step).  A constant
    disturbance is then taken out as ``e^{−t/T}``, T = 1/(2π·cutoff): 20 Hz gives T = 8 ms,
    about 13 times faster than the attitude loop (its poles at −10 rad/s), and still a filter
    for the sensors that the simulator will add.
    """

    PRESETS: ClassVar[dict[str, dict[str, Any]]]

    position: GeometricPositionGains
    attitude: GeometricAttitudeGains
    filter_cutoff: Positive = Field(
        default=20.0, description="Hz, first-order low-pass on the measured accelerations")

    def saturation_angle(self, vehicle: Vehicle) -> tuple[float, float, float]:
        """As :meth:`GeometricController.saturation_angle`."""
        return _unit_gain_saturation(vehicle, (self.attitude.kr,) * 3)

    def misfit(self, vehicle: Vehicle) -> str | None:
        """Why this controller cannot fly ``vehicle``, or None (as for the geometric law)."""
        return _unit_gain_misfit(vehicle, self.position.max_tilt, (self.attitude.kr,) * 3,
                                 f"the attitude gain kr = {self.attitude.kr:g} /s²")

    def pack(self, dt: float, ideal: bool = False) -> np.ndarray:
        """The flat gain vector the compiled controller reads (:mod:`quadpilot.core.gains`), with
        ``LAW`` = INDI and the geometric law's entries."""
        gains = _geometric_gain_vector(G.LAW_INDI, self.position, self.attitude, dt, ideal)
        gains[G.INDI_FILTER_CUTOFF] = self.filter_cutoff
        return gains


ControlLaw = Controller | GeometricController | PIDController | RobustController
"""Any controller: what a scenario's ``controller:`` builds and every flight accepts."""


def _unit_gain_vector(law: float, max_tilt: float, dt: float, ideal: bool) -> np.ndarray:
    """A gain vector for ``law`` with the entries every law shares (the others zero)."""
    gains = np.zeros(G.SIZE)
    gains[G.LAW] = law
    gains[G.MAX_TILT] = max_tilt
    gains[G.OUTER_EVERY] = 1
    gains[G.IDEAL] = 1.0 if ideal else 0.0
    gains[G.TIME_STEP] = dt
    return gains


def _geometric_gain_vector(law: float, position: GeometricPositionGains,
                           attitude: GeometricAttitudeGains, dt: float, ideal: bool
                           ) -> np.ndarray:
    """A gain vector for ``law`` (geometric or INDI) with the geometric law's four gains."""
    gains = _unit_gain_vector(law, position.max_tilt, dt, ideal)
    gains[G.GEOMETRIC_KX] = position.kx
    gains[G.GEOMETRIC_KV] = position.kv
    gains[G.GEOMETRIC_KR] = attitude.kr
    gains[G.GEOMETRIC_KOMEGA] = attitude.komega
    return gains


def _unit_gain_saturation(vehicle: Vehicle, stiffness: tuple[float, float, float]
                          ) -> tuple[float, float, float]:
    """For a law whose proportional attitude term asks for ``J·k·sin θ`` about body x, y, z
    (``stiffness`` k, 1/s², per axis), the error angle (rad) from which that is all the torque
    the rotors can give about hover; infinite when it never is."""
    roll_pitch, yaw = _torque_authority(vehicle)
    angles = []
    for inertia, limit, k in zip(vehicle.inertia, (roll_pitch, roll_pitch, yaw), stiffness,
                                 strict=True):
        peak = k * inertia  # N·m, at an error of 90°
        angles.append(math.asin(limit / peak) if limit < peak else math.inf)
    return angles[0], angles[1], angles[2]


def _unit_gain_misfit(vehicle: Vehicle, max_tilt: float, stiffness: tuple[float, float, float],
                      gains: str) -> str | None:
    """:func:`_misfit_of` for a law with per-unit-inertia attitude ``stiffness`` (1/s² per
    axis), described as ``gains`` in the message."""
    angles = _unit_gain_saturation(vehicle, stiffness)
    worst = _misfit_of(vehicle, max_tilt, angles)
    if not isinstance(worst, int):
        return worst
    axis = "xyz"[worst]
    available = _torque_authority(vehicle)[0 if worst < 2 else 1]
    need = stiffness[worst] * vehicle.inertia[worst] * math.sin(SMALLEST_SATURATION_ANGLE)
    return (f"{gains} asks for more torque about body {axis} than the vehicle's rotors can give "
            f"about hover ({available:.3g} N·m) for an error of "
            f"{math.degrees(angles[worst]):.2g}°: it would saturate nearly every step (a "
            f"{math.degrees(SMALLEST_SATURATION_ANGLE):g}° error asks for {need:.3g} N·m)")


def _misfit_of(vehicle: Vehicle, max_tilt: float, angles: tuple[float, float, float]
               ) -> str | int | None:
    """What both laws' ``misfit`` check first: the vehicle's headroom at ``max_tilt`` (its
    problem, a str), then the attitude errors at which the proportional torque saturates: None
    when every one is at least :data:`SMALLEST_SATURATION_ANGLE`, else the worst axis (0, 1, 2)
    for the caller to describe in its own gains."""
    try:
        vertical_headroom(vehicle, max_tilt)
    except ValueError as error:
        return str(error)
    worst = min(range(3), key=lambda index: angles[index])
    return None if angles[worst] >= SMALLEST_SATURATION_ANGLE else worst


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


def vertical_headroom(vehicle: Vehicle, max_tilt: float) -> float:
    """The smallest vertical acceleration (m/s²) the rotors can add to a hover, at sea level with
    standard gravity: up, at full thrust tilted to ``max_tilt`` (rad); down, at the lowest rotor
    speed, level.  Infinite for unlimited rotors without a lower limit.

    Raises InputError when the vehicle cannot hover or cannot hold its altitude at ``max_tilt``.
    """
    gravity = STANDARD_GRAVITY
    top = math.inf if vehicle.rotor_speed_max is None else vehicle.rotor_speed_max
    highest = 4.0 * vehicle.thrust_coefficient * top**2 / vehicle.mass
    lowest = 4.0 * vehicle.thrust_coefficient * vehicle.rotor_speed_min**2 / vehicle.mass
    ratio = highest / gravity
    if lowest >= gravity:
        raise InputError(
            f"the vehicle cannot hover: at rotor_speed_min ({vehicle.rotor_speed_min:g} rad/s) "
            f"its rotors lift {lowest / gravity:.3g} times its weight")
    up = highest * math.cos(max_tilt) - gravity
    if up <= 0.0:
        raise InputError(
            f"the vehicle cannot hold its altitude at the {math.degrees(max_tilt):g}° tilt limit: "
            f"its thrust-to-weight ratio is {ratio:.3g}, below 1/cos(tilt) = "
            f"{1.0 / math.cos(max_tilt):.3g}")
    down = gravity - lowest
    return min(up, down) if lowest > 0.0 else up


def _torque_authority(vehicle: Vehicle) -> tuple[float, float]:
    """The largest roll (= pitch) torque and yaw torque (N·m) the rotors can give about hover at
    sea level with standard gravity, each alone."""
    hover = vehicle.mass * STANDARD_GRAVITY / (4.0 * vehicle.thrust_coefficient)  # Ω², rad²/s²
    top = math.inf if vehicle.rotor_speed_max is None else vehicle.rotor_speed_max**2
    # the squared speeds of opposite rotors move by ±delta about hover
    delta = max(min(top - hover, hover - vehicle.rotor_speed_min**2), 0.0)
    roll_pitch = 2.0 * vehicle.thrust_coefficient * vehicle.arm_length * delta
    yaw = 4.0 * vehicle.drag_coefficient * delta
    return roll_pitch, yaw


SMALLEST_SATURATION_ANGLE = math.radians(1.0)
"""A controller whose torque saturates the rotors for a smaller attitude error cannot fly
(:meth:`Controller.misfit`): Table 1 on its own vehicle saturates at 10° (yaw) at the least."""

PAPER_VEHICLE = "luukkonen2011"
"""The vehicle that Table 1's gains (preset ``paper``) were designed for."""

HORIZONTAL_DESIGN = (0.5, 1.25)
"""Damping and natural frequency (rad/s) of the horizontal pole pair, on the roll axis."""


def _derived(vehicle: Vehicle, max_tilt: float) -> dict[str, Any]:
    """The fields of :meth:`Controller.for_vehicle` before any override."""
    paper = PRESETS["paper"]
    reference = Vehicle.preset(PAPER_VEHICLE)
    attitude = {}
    for index, axis in enumerate(("roll", "pitch", "yaw")):
        scale = vehicle.inertia[index] / reference.inertia[index]
        attitude[axis] = {"kp": paper["attitude"][axis]["kp"] * scale,
                          "kd": paper["attitude"][axis]["kd"] * scale}
    kp, kd = place_horizontal_poles(PD.model_validate(attitude["roll"]), vehicle.inertia[0],
                                    *HORIZONTAL_DESIGN)
    headroom = vertical_headroom(vehicle, max_tilt)
    design = vertical_headroom(reference, paper["position"]["max_tilt"])
    altitude = dict(paper["altitude"])
    if headroom < design:
        # ωn² (= kp) in proportion to the headroom, critically damped: kd = 2 ωn
        omega2 = altitude["kp"] * headroom / design
        altitude = {"kp": omega2, "kd": 2.0 * math.sqrt(omega2)}
    return {
        "attitude": attitude,
        "position": {"kp": round(kp, 3), "kd": round(kd, 3), "max_tilt": max_tilt},
        "altitude": altitude,
        "outer_loop_rate": paper["outer_loop_rate"],
    }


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


GEOMETRIC_PRESETS: dict[str, dict[str, Any]] = {
    # the reasons are in GeometricController's docstring
    "geometric": {
        "position": {"kx": 4.0, "kv": 4.0, "max_tilt": math.radians(30.0)},
        "attitude": {"kr": 100.0, "komega": 20.0},
    },
}

PID_PRESETS: dict[str, dict[str, Any]] = {
    # the reasons are in PIDController's docstring
    "pid": {
        "position": {"horizontal": 1.5, "vertical": 1.5, "max_tilt": math.radians(45.0)},
        "velocity": {"horizontal": {"kp": 5.0, "ki": 4.0, "kd": 0.0},
                     "vertical": {"kp": 5.0, "ki": 4.0, "kd": 0.0},
                     "integral_limit": 5.0},
        "attitude": {"roll_pitch": 8.0, "yaw": 3.0},
        "rate": {"roll_pitch": {"kp": 40.0, "ki": 20.0, "kd": 0.0},
                 "yaw": {"kp": 10.0, "ki": 5.0, "kd": 0.0},
                 "integral_limit": 50.0},
        "derivative_cutoff": 50.0,
    },
}

ROBUST_PRESETS: dict[str, dict[str, Any]] = {
    # the geometric preset's gains, a 50° tilt limit and a 20 Hz measurement filter: see
    # RobustController
    "robust": {"position": {**GEOMETRIC_PRESETS["geometric"]["position"],
                            "max_tilt": math.radians(50.0)},
               "attitude": GEOMETRIC_PRESETS["geometric"]["attitude"],
               "filter_cutoff": 20.0},
}

GeometricController.PRESETS = GEOMETRIC_PRESETS
PIDController.PRESETS = PID_PRESETS
RobustController.PRESETS = ROBUST_PRESETS

_LAW_OF_PRESET: dict[str, type[Controller] | type[_PerUnitLaw]] = {
    **dict.fromkeys(PRESETS, Controller),
    **dict.fromkeys(GEOMETRIC_PRESETS, GeometricController),
    **dict.fromkeys(PID_PRESETS, PIDController),
    **dict.fromkeys(ROBUST_PRESETS, RobustController),
}

PRESET_SUMMARIES: dict[str, str] = {
    "paper": "the paper's cascade PD (Table 1, pole-placed outer loop); no integral action, "
             "so a steady wind leaves an offset",
    "pid": "the flight stacks' cascade (PX4, ArduPilot): position P, velocity PID, attitude P, "
           "rate PID, integrals protected against wind-up; no offset in a steady wind",
    "robust": "incremental nonlinear dynamic inversion on the geometric law (Smeur 2016, Tal & "
              "Karaman 2021): measures the disturbance and cancels it",
    "geometric": "Lee's geometric tracking law on SE(3) (2010): any attitude, upside down "
                 "included; no integral action",
}
"""One line on each built-in controller, for ``quadpilot controllers``."""
