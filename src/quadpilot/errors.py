"""Exceptions quadpilot raises, and one-line descriptions of bad input."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pydantic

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
