"""Exceptions quadpilot raises, and one-line descriptions of bad input."""

from __future__ import annotations

from typing import Any

import pydantic


class QuadpilotError(Exception):
    """Base class of quadpilot's own errors."""


class InputError(QuadpilotError, ValueError):
    """Bad input: a file, a field or an argument that cannot be used as given."""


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


def problem_words(item: Any) -> str:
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
    if isinstance(value, bool) and kind in ("string_type", "literal_error", "enum"):
        message += " (an unquoted true or false is read as a boolean: quote it to mean the word)"
    return message


def describe_validation_error(error: pydantic.ValidationError, source: str) -> str:
    """One line naming the source, each bad field's dotted path (``guidance.cruise_speed``,
    ``waypoints.0.2``), and what was wrong with it in plain words."""
    problems = []
    for item in error.errors():
        parts = list(item["loc"])
        for at in range(len(parts) - 2):  # a waypoint's form (a list or a mapping) is no field
            if parts[at] == "waypoints" and parts[at + 2] in ("point", "waypoint"):
                del parts[at + 2]
                break
        path = ".".join(str(part) for part in parts) or "(top level)"
        problems.append(f"{path}: {problem_words(item)}")
    return f"{source}: " + "; ".join(problems)
