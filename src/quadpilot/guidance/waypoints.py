"""The waypoint follower: straight legs flown from rest to rest at the cruise speed."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadpilot.scenario import Guidance
from quadpilot.simulation import Simulation


@dataclass(frozen=True)
class Decision:
    """What to fly until the next guidance decision: ``steps`` steps along ``leg``, whose set-point
    started moving ``since_start`` seconds before."""

    leg: np.ndarray
    since_start: float
    steps: int


@dataclass
class WaypointFollower:
    """Flies ``route[0] → route[1] → …`` (each ``[x, y, altitude]``), one straight leg at a time.

    Each leg's set-point moves from the leg's start to its end at the cruise speed and stops there
    (so the position loop never sees a 20 m step, and no corner is cut).  A waypoint is reached when
    the set-point has arrived and the vehicle is within the acceptance radius; the follower then
    holds for ``hold`` seconds and starts the next leg.  After the last waypoint it hovers there
    for ``final_hover`` seconds and is done.

    Decisions are taken every ``tick`` steps.  While a leg's set-point is still moving no decision
    can change anything, so those ticks are passed over in one block: the result is the same as
    deciding at every tick, with far fewer returns to Python.
    """

    simulation: Simulation
    route: list[tuple[float, float, float]]
    guidance: Guidance
    tick: int
    yaw: float = 0.0
    leg_index: int = 0
    reached: list[float] = field(default_factory=list)
    finished_at: float | None = None
    _leg: np.ndarray = field(init=False)
    _leg_started: float = field(init=False, default=0.0)
    _arrival: float = field(init=False, default=0.0)
    _hold_until: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if len(self.route) < 2:
            raise ValueError("a route needs a start and at least one waypoint")
        self._start_leg(0, 0.0)

    def _start_leg(self, index: int, now: float) -> None:
        self.leg_index = index
        self._leg = self.simulation.leg(self.route[index], self.route[index + 1],
                                        speed=self.guidance.cruise_speed,
                                        acceleration=self.guidance.acceleration, yaw=self.yaw)
        self._leg_started = now
        self._arrival = now + self.simulation.leg_duration(self._leg)
        self._hold_until = None

    @property
    def target(self) -> tuple[float, float, float]:
        """The waypoint the current leg flies to."""
        return self.route[self.leg_index + 1]

    def decide(self, now: float, position: np.ndarray) -> Decision | None:
        """The next block to fly, or None when the mission is over.  ``position`` is
        ``[x, y, altitude]``, the vehicle's now."""
        dt = self.simulation.dt
        tick_time = self.tick * dt
        if self.finished_at is not None:
            if now >= self.finished_at + self.guidance.final_hover - 0.5 * dt:
                return None
            return Decision(self._leg, now - self._leg_started, self.tick)
        if now >= self._arrival - 0.5 * dt:
            distance = math.dist(position, self.target)
            if distance <= self.guidance.acceptance_radius:
                if self._hold_until is None:
                    self.reached.append(now)
                    self._hold_until = now + self.guidance.hold
                if now >= self._hold_until - 0.5 * dt:
                    if self.leg_index + 1 == len(self.route) - 1:
                        self.finished_at = now
                        if self.guidance.final_hover <= 0.0:
                            return None
                    else:
                        self._start_leg(self.leg_index + 1, now)
            if now >= self._arrival - 0.5 * dt:
                return Decision(self._leg, now - self._leg_started, self.tick)
        # the set-point is still moving: fly on to the first tick at or after its arrival
        ticks = max(1, math.ceil((self._arrival - now) / tick_time - 1e-9))
        return Decision(self._leg, now - self._leg_started, ticks * self.tick)
