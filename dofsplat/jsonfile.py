"""JSON files (stats, manifests, benchmark results): values made JSON-ready, written atomically."""

import json
import math
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from dofsplat.atomic import atomic_output


def json_ready(value: Any, non_finite: Literal["string", "null", "keep"]) -> Any:
    """``value`` with NumPy scalars and arrays as Python ones, tuples as lists, keys and paths as
    strings, and non-finite floats as ``"inf"`` / ``"nan"`` strings (batch stats and manifests,
    where an infinite focus distance is a value), ``null`` (benchmark results, where it means
    "not measured") or kept as floats (``"keep"``: TOML, which writes them as ``inf``)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v, non_finite) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v, non_finite) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist(), non_finite)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return {"string": str(value), "null": None, "keep": value}[non_finite]
    if isinstance(value, Path):
        return str(value)
    return value


def write_json_atomic(path: str | os.PathLike, data: dict, *, make_parents: bool = False) -> Path:
    """Write ``data`` as indented JSON through a temporary file in the same folder and a rename,
    so a crash never leaves half a file. The folder must exist unless ``make_parents``."""
    path = Path(path)
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    return path
