"""Output files checked before any work: a render must not run for minutes and then find that
its image, stats or frames cannot be written. Every error names the user's path."""

import os
import tempfile
from pathlib import Path

from dofsplat.errors import DofsplatError


def check_writable(*paths: str | os.PathLike) -> None:
    """Each path is not a folder, its folder exists and takes a new file (tried by creating and
    removing a temporary file there, once per folder: permissions alone do not tell, e.g. for
    root, a read-only mount or ``/proc``)."""
    tried: set[Path] = set()
    for path in map(Path, paths):
        if path.is_dir():
            raise DofsplatError(f"{path}: is a folder")
        folder = path.parent
        if not folder.is_dir():
            what = "is not a folder" if folder.exists() else "does not exist"
            raise DofsplatError(f"{path}: folder {folder} {what}")
        if folder not in tried:
            check_folder_takes_files(folder, path)
            tried.add(folder)


def check_folder_takes_files(folder: Path, path: Path) -> None:
    """A temporary file can be made (and is removed) in ``folder``; errors name ``path``, the
    output meant to go there."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as err:
        raise DofsplatError(f"{path}: cannot write in folder {folder} "
                            f"({err.strerror or err})") from None
    os.close(fd)
    Path(name).unlink()


def check_distinct(named: dict[str, str | os.PathLike | None]) -> None:
    """No two of the outputs given (option -> path; None: not given) are the same file."""
    seen: dict[Path, str] = {}
    for option, path in named.items():
        if path is None:
            continue
        resolved = Path(path).resolve()
        if resolved in seen:
            raise DofsplatError(f"{path}: {seen[resolved]} and {option} name the same file")
        seen[resolved] = option
