"""JSON files (stats, manifests, benchmark results): values made JSON-ready, written atomically."""

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Literal

import numpy as np

from dofsplat.errors import DofsplatError


def json_ready(value: Any, non_finite: Literal["string", "null"]) -> Any:
    """``value`` with NumPy scalars and arrays as Python ones, tuples as lists, keys and paths as
    strings, and non-finite floats as ``"inf"`` / ``"nan"`` strings (batch stats and manifests,
    where an infinite focus distance is a value) or ``null`` (benchmark results, where it means
    "not measured")."""
    if isinstance(value, dict):
        return {str(k): json_ready(v, non_finite) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v, non_finite) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist(), non_finite)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value) if non_finite == "string" else None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json_atomic(path: str | os.PathLike, data: dict, *, make_parents: bool = False) -> Path:
    """Write ``data`` as indented JSON through a temporary file in the same folder and a rename,
    so a crash never leaves half a file. The folder must exist unless ``make_parents``."""
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    elif not path.parent.is_dir():
        raise DofsplatError(f"{path}: folder {path.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as err:  # its message would name the temporary file, not the user's
        raise DofsplatError(f"{path}: cannot write ({err.strerror or err})") from None
    try:
        os.fchmod(fd, 0o644)  # mkstemp's 0600 would hide the file from other users
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
