"""Number types shared by the validated models.

Numbers are strict: a string or a boolean where a number belongs is an error, not something to
convert (``"0.5"`` in a scenario file is a mistake to report), and NaN or infinity is refused by
each model's ``allow_inf_nan=False``.  Integers are accepted as floats.
"""

from typing import Annotated, Any

from pydantic import BeforeValidator, Field, Strict

Number = Annotated[float, Strict()]
Positive = Annotated[Number, Field(gt=0.0)]
NonNegative = Annotated[Number, Field(ge=0.0)]


def sized(count: int, layout: str) -> BeforeValidator:
    """A validator that refuses a list or tuple of other than ``count`` items, saying the
    ``layout`` expected (``"[x, y, altitude]"``), before the items themselves are checked."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != count:
            raise ValueError(f"expected {layout}, {count} numbers, got {len(value)}")
        return value

    return BeforeValidator(check)
