"""Number types shared by the validated models.

Numbers are strict: a string or a boolean where a number belongs is an error, not something to
convert (``"0.5"`` in a scenario file is a mistake to report), and NaN or infinity is refused by
each model's ``allow_inf_nan=False``.  Integers are accepted as floats.
"""

from typing import Annotated

from pydantic import Field, Strict

Number = Annotated[float, Strict()]
Positive = Annotated[Number, Field(gt=0.0)]
NonNegative = Annotated[Number, Field(ge=0.0)]
