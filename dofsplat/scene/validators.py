"""The checks of scene values (DESIGN §2): each validator takes a parsed TOML value and returns it
normalised (a float, an int, a tuple) or raises :class:`Invalid` with a message that the loader
prefixes with the file and the dotted key; ``describe`` gives the type column of the schema
table. Used by the scene schema (:mod:`dofsplat.scene.schema`) and the batch spec.
"""

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np


class Invalid(Exception):
    """A value failed its check; ``key_suffix`` (e.g. "[1]") refines the key it belongs to."""

    def __init__(self, message: str, key_suffix: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.key_suffix = key_suffix


def show(value: Any) -> str:
    """A value written as in TOML, for "(got ...)" in messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


def show_number(x: float) -> str:
    """A bound or a number in a message: ``0.5``, ``1e-06``, ``16384``."""
    return f"{x:g}"


def toml_literal(value: Any) -> str:
    """A default as it would be written in the TOML file (``inf``, ``[0, 1, 0]``, ``"unlit"``)."""
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_literal(x) for x in value) + "]"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else show_number(value)
    return show(value)


@dataclass(frozen=True)
class Number:
    """A float (TOML integers accepted) or, with ``integer``, an int; bools are rejected
    (``true`` where a number belongs is a mistake, not 1)."""

    integer: bool = False
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    allow_inf: bool = False

    def __call__(self, value: Any) -> float | int:
        if self.allow_inf and isinstance(value, str) and value.strip().lower() == "inf":
            return math.inf  # "inf" as a string is what many would write; TOML's is bare inf
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            kind = "an integer" if self.integer else "a number"
            raise Invalid(f"must be {kind}{' or inf' if self.allow_inf else ''} "
                          f"(got {show(value)})")
        if self.integer and not isinstance(value, numbers.Integral):
            raise Invalid(f"must be an integer (got {show(value)})")
        if math.isnan(value):
            raise Invalid("must be a number (got nan)")
        if math.isinf(value) and not self.allow_inf:
            raise Invalid(f"must be finite (got {show(value)})")
        for bound, ok, op in (
            (self.gt, lambda b: value > b, ">"),
            (self.ge, lambda b: value >= b, ">="),
            (self.lt, lambda b: value < b, "<"),
            (self.le, lambda b: value <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                raise Invalid(f"must be {op} {show_number(bound)} (got {show(value)})")
        if value == -math.inf:  # allow_inf is for +inf only
            raise Invalid("must be finite or inf (got -inf)")
        return int(value) if self.integer else float(value)

    def describe(self) -> str:
        parts = ["int" if self.integer else "float"]
        for bound, op in ((self.gt, ">"), (self.ge, ">="), (self.lt, "<"), (self.le, "<=")):
            if bound is not None:
                parts.append(f"{op} {show_number(bound)}")
        text = parts[0] + (" " + ", ".join(parts[1:]) if parts[1:] else "")
        return text + (" or inf" if self.allow_inf else "")


@dataclass(frozen=True)
class Vector:
    """A list of ``lengths`` numbers, each checked by ``element``; ``nonzero`` rejects all zeros."""

    lengths: tuple[int, ...] = (3,)
    element: Number = Number()
    nonzero: bool = False

    def __call__(self, value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) not in self.lengths:
            raise Invalid(f"must be a list of {self._count()} numbers (got {show(value)})")
        out = []
        for i, x in enumerate(value):
            try:
                out.append(self.element(x))
            except Invalid as err:
                raise Invalid(err.message, f"[{i}]") from None
        if self.nonzero and not any(out):
            raise Invalid(f"must not be all zeros (got {show(value)})")
        return tuple(out)

    def _count(self) -> str:
        return " or ".join(str(n) for n in self.lengths)

    def describe(self) -> str:
        bounds = self.element.describe().removeprefix("float").strip()
        text = f"{self._count()} floats" + (f" {bounds}" if bounds else "")
        return text + (", not all 0" if self.nonzero else "")


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def __call__(self, value: Any) -> str:
        if not isinstance(value, str) or value not in self.options:
            raise Invalid(f"must be one of {', '.join(show(o) for o in self.options)} "
                          f"(got {show(value)})")
        return value

    def describe(self) -> str:
        return " \\| ".join(show(o) for o in self.options)


@dataclass(frozen=True)
class Boolean:
    """``true`` or ``false`` only: TOML has real booleans, so 0/1 here is a mistake."""

    def __call__(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise Invalid(f"must be true or false (got {show(value)})")
        return value

    def describe(self) -> str:
        return "bool"


@dataclass(frozen=True)
class String:
    """A non-empty string (an empty file name or label is never what was meant)."""

    def __call__(self, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise Invalid(f"must be a non-empty string (got {show(value)})")
        return value

    def describe(self) -> str:
        return "string"


Validator = Number | Vector | Choice | Boolean | String
