"""Exceptions quadpilot raises, and one-line descriptions of bad input."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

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


def _shown(value: Any) -> str:
    """A value as the user wrote it in YAML: true/false/null, strings quoted, long ones cut."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


_KINDS = {  # pydantic error type -> what the value must be
    "float_type": "a number", "float_parsing": "a number", "int_type": "a whole number",
    "int_parsing": "a whole number", "int_from_float": "a whole number",
    "string_type": "text", "bool_type": "true or false", "bool_parsing": "true or false",
    "list_type": "a list", "tuple_type": "a list", "dict_type": "a mapping of fields",
    "model_type": "a mapping of fields", "model_attributes_type": "a mapping of fields",
}


def _problem(item: Any) -> str:
    """The plain-words problem of one pydantic error."""
    kind = item["type"]
    context = item.get("ctx") or {}
    value = item.get("input")
    if kind == "missing":
        return "required, but missing"
    if kind == "extra_forbidden":
        return "unknown field"
    if kind in _KINDS:
        message = f"must be {_KINDS[kind]}, not {_shown(value)}"
    elif kind == "finite_number":
        return f"must be a finite number, not {_shown(value)}"
    elif kind == "literal_error":
        expected = context.get("expected", "one of the listed words")
        message = f"must be {expected}, not {_shown(value)}"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        words = {"greater_than": "greater than", "greater_than_equal": "greater than or equal to",
                 "less_than": "less than", "less_than_equal": "less than or equal to"}[kind]
        bound = next(iter(context.values()), None)
        return f"must be {words} {_shown(bound)}, not {_shown(value)}"
    elif kind in ("too_short", "too_long"):
        least = kind == "too_short"
        count = context.get("min_length" if least else "max_length")
        items = "item" if count == 1 else "items"
        return (f"must have at {'least' if least else 'most'} {count} {items}, "
                f"not {context.get('actual_length')}")
    else:
        message = str(item["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if isinstance(value, bool) and kind not in ("bool_type", "bool_parsing"):
        message += " (an unquoted true or false is read as a boolean: quote it to mean the word)"
    return message


def describe_validation_error(error: pydantic.ValidationError, source: str) -> str:
    """One line naming the source, each bad field's dotted path (``guidance.cruise_speed``,
    ``waypoints.0.2``), and what was wrong with it in plain words."""
    problems = []
    for item in error.errors():
        path = ".".join(str(part) for part in item["loc"]) or "(top level)"
        problems.append(f"{path}: {_problem(item)}")
    return f"{source}: " + "; ".join(problems)
