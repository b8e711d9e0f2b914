"""Files written whole or not at all: every output (images, JSON, PLY, captures, scene TOML)
goes to a temporary file in its target's folder and is renamed over the target only once
complete, so a crash, a full disk or an error never leaves half a file under the final name."""

import glob
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dofsplat.errors import DofsplatError


@contextmanager
def atomic_output(path: Path, *, suffix: str = "", what: str = "") -> Iterator[Path]:
    """A temporary path beside ``path`` for the block to write; renamed over ``path`` when the
    block ends, removed when it raises. ``suffix`` ends the temporary name (a writer that picks
    the format by extension needs it); ``what`` names the output in errors ("image"). An
    ``OSError`` becomes a one-line DofsplatError naming ``path``, never the hidden temporary."""
    label = f"cannot write {what}".rstrip()
    if not path.parent.is_dir():
        raise DofsplatError(f"{path}: {label} (folder {path.parent} does not exist)")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    except OSError as err:
        raise DofsplatError(f"{path}: {label} ({err.strerror or err})") from None
    os.fchmod(fd, 0o644)  # mkstemp's 0600 would hide the file from other users
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise DofsplatError(f"{path}: {label} ({err.strerror or err})") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def remove_stale_temporaries(path: Path, *, suffix: str = "") -> None:
    """Remove the temporaries that ``atomic_output(path, suffix=suffix)`` left beside ``path``
    in a run that was killed before renaming them (a kill -9 runs no clean-up). Only for a
    writer that owns ``path`` and is about to write it again: another live writer's temporary
    would go too."""
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*{suffix}"):
        tmp.unlink(missing_ok=True)
