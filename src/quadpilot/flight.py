"""The log of one flight, the files it is written to, and the error of a flight that failed
numerically (which carries the log up to the failure)."""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from quadpilot.core import state as S
from quadpilot.core.loop import AGG_TOUCHDOWN_SPEED, AGG_TOUCHDOWN_STEP
from quadpilot.environment import Environment
from quadpilot.errors import QuadpilotError
from quadpilot.io import atomic_write, write_csv
from quadpilot.vehicle import Vehicle

CORE_COLUMNS = (
    "t", "x", "y", "z", "altitude", "u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw",
    "omega1", "omega2", "omega3", "omega4",
)

QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")

Status = Literal["completed", "diverged", "crashed"]


def thinned_rows(count: int, points: int) -> np.ndarray:
    """The rows of a log of ``count`` rows to draw through at most about ``points``: every
    k-th row, the last always (a line of more points than a figure has pixels only costs
    time)."""
    step = max(1, count // points)
    return np.unique(np.concatenate([np.arange(0, count, step), [count - 1]]))


def thinned_track(t: np.ndarray, positions: np.ndarray, points: int) -> np.ndarray:
    """A flown track kept for an overview (a sweep keeps one for each run): ``t`` (n,) s and
    ``positions`` (n, 3) [x north, y east, altitude] m at at most about ``points`` of their rows
    (:func:`thinned_rows`: the first and the last always), as one (m, 4) float32 array
    [t, x, y, altitude]."""
    if len(t) == 0:
        return np.zeros((0, 4), dtype=np.float32)
    rows = thinned_rows(len(t), points)
    return np.column_stack([np.asarray(t)[rows], np.asarray(positions)[rows]]).astype(np.float32)


@dataclass(frozen=True)
class Flight:
    """Time history of a flight.

    ``t`` is (n,) in s; ``states`` is (n, 12) in the paper's order
    ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]`` (NED m, FRD m/s and rad/s, rad);
    ``rotor_speeds`` is (n, 4), the speeds the rotors actually turned at, rad/s.  ``quaternion``,
    when the kernel logged it, is (n, 4): the attitude ``[qw, qx, qy, qz]`` (body FRD to NED,
    scalar first) that the Euler angles of ``states`` were read from, unambiguous through any
    attitude (columns ``qw``..``qz``, after the core columns).  ``channels`` holds any further
    logged signals, one (n,) array each, written after those.
    ``status`` is ``"completed"``, ``"diverged"`` or ``"crashed"``, with the reason in
    ``message``; a diverged flight holds every good sample up to the failure, a crashed one ends
    with the state at the contact.  ``aggregates`` holds figures over every
    step flown even where the log keeps fewer rows (see
    :func:`quadpilot.simulation.flight_aggregates`).  A flight of a scenario is held by the
    :class:`~quadpilot.mission.Mission` that :func:`quadpilot.fly` returns, which says how the
    mission ended.
    """

    t: np.ndarray
    states: np.ndarray
    rotor_speeds: np.ndarray
    vehicle: Vehicle
    environment: Environment
    dt: float
    status: Status = "completed"
    message: str = ""
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    # figures over every step flown, logged or not (quadpilot.simulation.flight_aggregates)
    aggregates: dict[str, float] = field(default_factory=dict)
    quaternion: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if self.states.shape != (n, S.RIGID_BODY_SIZE) or self.rotor_speeds.shape != (n, 4):
            raise ValueError("Flight: t, states and rotor_speeds must have the same length")
        if self.quaternion is not None and self.quaternion.shape != (n, 4):
            raise ValueError(f"Flight: quaternion must have shape ({n}, 4)")
        for name, values in self.channels.items():
            if values.shape != (n,):
                raise ValueError(f"Flight: channel {name!r} must have shape ({n},)")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def select(self, rows: np.ndarray | slice) -> Flight:
        """The flight with only ``rows`` of its log (an index array or a slice), every column
        cut alike."""
        return dataclasses.replace(
            self, t=self.t[rows], states=self.states[rows], rotor_speeds=self.rotor_speeds[rows],
            quaternion=None if self.quaternion is None else self.quaternion[rows],
            channels={name: values[rows] for name, values in self.channels.items()})

    @property
    def altitude(self) -> np.ndarray:
        """Height above the NED origin, m (−z; on the ground 0, not −0)."""
        return np.asarray(0.0 - self.states[:, S.Z])

    def column(self, name: str) -> np.ndarray:
        """One column of the log by its file name (see :meth:`columns`)."""
        if name == "t":
            return self.t
        if name == "altitude":
            return self.altitude
        if name in S.RIGID_BODY_NAMES:
            return np.asarray(self.states[:, S.RIGID_BODY_NAMES.index(name)])
        if name in ("omega1", "omega2", "omega3", "omega4"):
            return np.asarray(self.rotor_speeds[:, int(name[-1]) - 1])
        if name in QUATERNION_COLUMNS and self.quaternion is not None:
            return np.asarray(self.quaternion[:, QUATERNION_COLUMNS.index(name)])
        if name in self.channels:
            return self.channels[name]
        raise KeyError(f"no column {name!r} in this flight (columns: {', '.join(self.columns())})")

    def columns(self) -> list[str]:
        """Names of the logged columns, in file order: the core ones, the quaternion's (when
        logged), then the channels."""
        attitude = QUATERNION_COLUMNS if self.quaternion is not None else ()
        return [*CORE_COLUMNS, *attitude, *self.channels]

    def table(self) -> dict[str, np.ndarray]:
        """The log as an ordered mapping of column name to (n,) array."""
        return {name: self.column(name) for name in self.columns()}

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as CSV with a header row (the names of :meth:`columns`, in order); SI
        units, angles in radians.

        The file appears complete or not at all.  Each number is written in the shortest form that
        reads back as the same float (``620.5047874715939``, ``-0``, ``1e-7``, ``nan``), so reading
        the file back (``float()``, ``np.loadtxt``, pandas' round-trip parser) gives the values of
        :meth:`table` exactly, the sign of zero included (:func:`quadpilot.io.write_csv`).
        """
        return write_csv(path, self.table())

    def to_pandas(self) -> Any:
        """The log as a pandas DataFrame indexed by time; needs pandas."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_pandas needs pandas: pip install pandas") from None
        table = self.table()
        return pd.DataFrame(table).set_index("t")

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as Parquet; needs the optional extra ``quadpilot[parquet]`` (pyarrow)."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ImportError(
                "writing Parquet needs pyarrow: pip install 'quadpilot[parquet]'"
            ) from None
        table = pa.table({name: np.ascontiguousarray(values)
                          for name, values in self.table().items()})
        return atomic_write(path, lambda temporary: pq.write_table(table, temporary))


class FlightDiverged(QuadpilotError):
    """A flight stopped because its state became non-finite or its pitch reached ±90°.

    ``flight`` holds the log up to the last good step and can still be saved; ``time`` and
    ``state`` describe the step that failed.
    """

    def __init__(self, message: str, flight: Flight, time: float, state: dict[str, float]):
        super().__init__(message)
        self.flight = flight
        self.time = time
        self.state = state




class FlightCrashed(QuadpilotError):
    """A flight stopped because the vehicle hit something: the ground faster or more tilted than
    it can take (or, in a mission, a hurdle).

    ``flight`` holds the log up to and including the contact (marked ``"crashed"``); ``time``
    (s), ``position`` (``[x, y, altitude]``, m) and ``speed`` (m/s) describe the contact and
    ``what`` names what was hit.
    """

    def __init__(self, message: str, flight: Flight, time: float, position: tuple[float, ...],
                 speed: float, what: str):
        super().__init__(message)
        self.flight = flight
        self.time = time
        self.position = position
        self.speed = speed
        self.what = what


def ground_crash(vehicle: Vehicle, aggregates: np.ndarray, dt: float, state: np.ndarray,
                 flight: Flight) -> FlightCrashed:
    """The error for a flight that the kernel stopped with ``STATUS_CRASHED`` in the contact
    ``state`` (20 entries), from its running ``aggregates`` (:mod:`quadpilot.core.loop`);
    ``flight`` is the log up to and including the contact, returned marked ``"crashed"`` with
    its last row stamped at the contact's time."""
    message, time, position, speed = describe_crash(vehicle, aggregates, dt, state)
    t = flight.t.copy()
    t[-1] = time  # the last row is the contact, between two steps
    return FlightCrashed(
        message, dataclasses.replace(flight, t=t, status="crashed", message=message), time,
        position, speed, "ground")


def describe_crash(vehicle: Vehicle, aggregates: np.ndarray, dt: float, state: np.ndarray
                   ) -> tuple[str, float, tuple[float, float, float], float]:
    """One line saying where, when and how the vehicle hit the ground (see
    :func:`ground_crash`), with the time (s), the position ``[x, y, altitude]`` (m) and the
    speed (m/s) of the contact."""
    time = float(aggregates[AGG_TOUCHDOWN_STEP]) * dt
    speed = float(aggregates[AGG_TOUCHDOWN_SPEED])
    tilt = math.degrees(math.acos(min(1.0, math.cos(state[S.ROLL]) * math.cos(state[S.PITCH]))))
    limit_speed = vehicle.crash_speed
    limit_tilt = math.degrees(vehicle.crash_tilt)
    reasons = []
    if speed > limit_speed:
        reasons.append(f"{speed:.3g} m/s, faster than the crash speed of {limit_speed:g} m/s")
    else:
        reasons.append(f"{speed:.3g} m/s")
    if tilt > limit_tilt:
        reasons.append(f"tilted {tilt:.3g}°, more than the crash tilt of {limit_tilt:.3g}°")
    position = (float(state[S.X]), float(state[S.Y]), float(-state[S.Z]))
    message = (f"crashed into the ground at t = {time:.3f} s at x = {position[0]:.3g} m, "
               f"y = {position[1]:.3g} m: {', '.join(reasons)}")
    return message, time, position, speed


def describe_failure(status: int, time: float, state: np.ndarray) -> str:
    """One line saying why a compiled loop stopped with ``status`` (a ``STATUS_*`` code of
    :mod:`quadpilot.core.state`) at ``time`` s, with the offending kernel ``state``."""
    values = ", ".join(f"{name}={value:.6g}" for name, value in zip(S.RIGID_BODY_NAMES, state,
                                                                     strict=False))
    rotors = ", ".join(f"omega{i + 1}={state[S.ROTOR + i]:.6g}" for i in range(4))
    if status == S.STATUS_NON_FINITE:
        reason = "the state became non-finite"
    elif status == S.STATUS_PITCH_SINGULAR:
        reason = (f"pitch reached {math.degrees(state[S.PITCH]):.3f}°, within "
                  f"{math.degrees(S.PITCH_MARGIN):.2f}° of the Euler-angle singularity at ±90°")
    else:
        raise ValueError(f"status {status} is not a failure")
    return f"flight diverged at t = {time:.6g} s: {reason} [{values}, {rotors}]"


def flight_diverged(status: int, time: float, state: np.ndarray, flight: Flight
                    ) -> FlightDiverged:
    """The error for a flight that stopped with ``status`` at ``time`` s in the kernel's
    ``state``; ``flight`` is the log up to it, returned marked ``"diverged"``."""
    message = describe_failure(status, time, state)
    names = [*S.RIGID_BODY_NAMES, "omega1", "omega2", "omega3", "omega4"]
    return FlightDiverged(
        message,
        dataclasses.replace(flight, status="diverged", message=message),
        time,
        dict(zip(names, (float(value) for value in state[: S.ROTOR_END]), strict=True)),
    )
