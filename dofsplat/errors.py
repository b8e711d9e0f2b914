"""The one exception type users see: its message is a single line naming the cause; and the one
warning type, for input that renders but probably not as meant."""

import warnings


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


class DofsplatWarning(UserWarning):
    """Input that renders, but probably not as meant (an empty scene, a guessed radius)."""


def warn(message: str) -> None:
    """Issue a one-line :class:`DofsplatWarning` (the CLI prints it as ``dofsplat: warning:``)."""
    warnings.warn(" ".join(message.split()), DofsplatWarning, stacklevel=2)
