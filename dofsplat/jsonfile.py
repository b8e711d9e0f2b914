"""Writing JSON files (stats, manifests, benchmark results) atomically."""

import json
import os
import tempfile
from pathlib import Path

from dofsplat.errors import DofsplatError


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
