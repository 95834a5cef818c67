"""The log of one flight and the files it is written to."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from quadpilot.core import state as S
from quadpilot.environment import Environment
from quadpilot.io import atomic_write
from quadpilot.vehicle import Vehicle

CORE_COLUMNS = (
    "t", "x", "y", "z", "altitude", "u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw",
    "omega1", "omega2", "omega3", "omega4",
)

Status = Literal["completed", "diverged"]


@dataclass(frozen=True)
class Flight:
    """Time history of a flight.

    ``t`` is (n,) in s; ``states`` is (n, 12) in the paper's order
    ``[x, y, z, u, v, w, p, q, r, roll, pitch, yaw]`` (NED m, FRD m/s and rad/s, rad);
    ``rotor_speeds`` is (n, 4), the speeds the rotors actually turned at, rad/s.  ``channels`` holds
    any further logged signals, one (n,) array each, written after the core columns.
    ``status`` is ``"completed"`` or ``"diverged"``, with the reason in ``message``; a diverged
    flight holds every good sample up to the failure.  A flight of a scenario is held by the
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

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if self.states.shape != (n, S.RIGID_BODY_SIZE) or self.rotor_speeds.shape != (n, 4):
            raise ValueError("Flight: t, states and rotor_speeds must have the same length")
        for name, values in self.channels.items():
            if values.shape != (n,):
                raise ValueError(f"Flight: channel {name!r} must have shape ({n},)")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def altitude(self) -> np.ndarray:
        """Height above the NED origin, m (−z)."""
        return np.asarray(-self.states[:, S.Z])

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
        if name in self.channels:
            return self.channels[name]
        raise KeyError(f"no column {name!r} in this flight (columns: {', '.join(self.columns())})")

    def columns(self) -> list[str]:
        """Names of the logged columns, in file order: the core ones, then the channels."""
        return [*CORE_COLUMNS, *self.channels]

    def table(self) -> dict[str, np.ndarray]:
        """The log as an ordered mapping of column name to (n,) array."""
        return {name: self.column(name) for name in self.columns()}

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as CSV with a header row; SI units, angles in radians.

        The file appears complete or not at all.  Numbers are written with 17 significant digits, so
        reading them back gives the same floats.
        """
        names = self.columns()
        data = np.column_stack([self.column(name).astype(np.float64) for name in names])

        def write(temporary: Path) -> None:
            with open(temporary, "w", encoding="utf-8", newline="\n") as handle:
                np.savetxt(handle, data, fmt="%.17g", delimiter=",", header=",".join(names),
                           comments="")

        return atomic_write(path, write)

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
