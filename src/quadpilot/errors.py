"""Exceptions quadpilot raises, and one-line descriptions of bad input."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
import pydantic

from quadpilot.core import state as S

if TYPE_CHECKING:
    from quadpilot.flight import Flight


class QuadpilotError(Exception):
    """Base class of quadpilot's own errors."""


class InputError(QuadpilotError, ValueError):
    """Bad input: a file, a field or an argument that cannot be used as given."""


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


def describe_failure(status: int, time: float, state: np.ndarray) -> str:
    """One line saying why a compiled loop stopped with ``status`` (a ``STATUS_*`` code of
    :mod:`quadpilot.core.state`) at ``time`` s, with the offending 16-entry ``state``."""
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
    """The error for a flight that stopped with ``status`` at ``time`` s in the 16-entry
    ``state``; ``flight`` is the log up to it, returned marked ``"diverged"``."""
    message = describe_failure(status, time, state)
    names = [*S.RIGID_BODY_NAMES, "omega1", "omega2", "omega3", "omega4"]
    return FlightDiverged(
        message,
        dataclasses.replace(flight, status="diverged", message=message),
        time,
        dict(zip(names, (float(value) for value in state), strict=True)),
    )


def describe_validation_error(error: pydantic.ValidationError, source: str) -> str:
    """One line naming the source, each bad field's dotted path, and what was wrong with it."""
    problems = []
    for item in error.errors():
        path = ".".join(str(part) for part in item["loc"]) or "(top level)"
        message = item["msg"]
        if message.startswith("Value error, "):
            message = message[len("Value error, ") :]
        problems.append(f"{path}: {message}")
    return f"{source}: " + "; ".join(problems)
