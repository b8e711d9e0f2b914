"""The one exception type users see: its message is a single line naming the cause; and the one
warning type, for input that renders but probably not as meant."""

import warnings

import numpy as np


class DofsplatError(Exception):
    """Bad input or an unusable environment. ``str(err)`` is one line, fit for a CLI."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(message.split()))


def input_error(path: object, message: str, row: int | None = None, field: str | None = None):
    """A ``DofsplatError`` that names the file and, where known, the row and field."""
    where = str(path)
    if row is not None:
        where += f", row {row}"
    if field is not None:
        where += f", field '{field}'"
    return DofsplatError(f"{where}: {message}")


class FirstBadRow:
    """Per-field checks of a file's rows, raising for the smallest bad row (ties: the first
    check), so a file with several faults always names the same one: ``check`` each field,
    then ``raise_if_any``."""

    def __init__(self, path: object) -> None:
        self.path = path
        self.first: tuple[int, str, str] | None = None  # row, field, message

    def check(self, bad: np.ndarray, field: str, message: str) -> None:
        rows = np.flatnonzero(bad)
        if len(rows) and (self.first is None or rows[0] < self.first[0]):
            self.first = (int(rows[0]), field, message)

    def raise_if_any(self) -> None:
        if self.first is not None:
            row, field, message = self.first
            raise input_error(self.path, message, row=row, field=field)

    def finite(self, field: str, values: np.ndarray, dtype: type = np.float64) -> np.ndarray:
        """``values`` as ``dtype``; NaN, Inf and values beyond ``dtype`` are bad rows."""
        with np.errstate(over="ignore", invalid="ignore"):
            converted = np.asarray(values).astype(dtype)
        self.check(~np.isfinite(converted), field,
                   f"not a finite {np.dtype(dtype).name} number (NaN, Inf or too large)")
        return converted


class DofsplatWarning(UserWarning):
    """Input that renders, but probably not as meant (an empty scene, a guessed radius)."""


def warn(message: str) -> None:
    """Issue a one-line :class:`DofsplatWarning` (the CLI prints it as ``dofsplat: warning:``)."""
    warnings.warn(" ".join(message.split()), DofsplatWarning, stacklevel=2)
