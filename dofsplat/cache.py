"""The on-disk cache (LOD hierarchies), bounded by size with least-recently-used eviction.

- Folder: ``$DOFSPLAT_CACHE_DIR``, else ``$XDG_CACHE_HOME/dofsplat``, else ``~/.cache/dofsplat``;
  entries are the ``*.npz`` files of its ``lod/`` subfolder.
- Limit: ``$DOFSPLAT_CACHE_MAX_BYTES`` (bytes, or with a K, M or G suffix, powers of 1024;
  0 keeps nothing), default 2 GiB. After each write the least recently used entries (oldest
  modification time: a read touches its entry) are removed until the total fits.
- Writes are atomic (a temporary file in the same folder, then a rename); a read-only or
  missing folder only costs the rebuild.

``dofsplat cache info`` and ``dofsplat cache clear`` (registered here) show and empty it.
"""

import argparse
import contextlib
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from dofsplat.errors import DofsplatError

DEFAULT_MAX_BYTES = 2 * 1024**3
ENTRY_SUFFIX = ".npz"
#: Temporaries of writes in progress (or of a killed process): ``.<entry name>.<random>.tmp``.
TEMP_SUFFIX = ".tmp"
_UNITS = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3}


def cache_dir() -> Path:
    """$DOFSPLAT_CACHE_DIR, else $XDG_CACHE_HOME/dofsplat, else ~/.cache/dofsplat."""
    if os.environ.get("DOFSPLAT_CACHE_DIR"):
        return Path(os.environ["DOFSPLAT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "dofsplat"


def entries_dir() -> Path:
    return cache_dir() / "lod"


def max_bytes() -> int:
    """The size limit: $DOFSPLAT_CACHE_MAX_BYTES, else DEFAULT_MAX_BYTES."""
    text = os.environ.get("DOFSPLAT_CACHE_MAX_BYTES", "").strip()
    if not text:
        return DEFAULT_MAX_BYTES
    match = re.fullmatch(r"(\d+)\s*([KMG]?)i?B?", text, re.IGNORECASE)
    if match is None:
        raise DofsplatError(f"DOFSPLAT_CACHE_MAX_BYTES: expected bytes, e.g. 2000000000 or 2G "
                            f"(got {text!r})")
    return int(match[1]) * _UNITS[match[2].upper()]


@dataclass(frozen=True)
class Entry:
    path: Path
    size: int
    used: float  # modification time: the last write or read


def entries(folder: Path | None = None) -> list[Entry]:
    """The cache entries, least recently used first (none where the folder is missing)."""
    folder = entries_dir() if folder is None else folder
    found = []
    with contextlib.suppress(OSError):
        for path in folder.glob(f"*{ENTRY_SUFFIX}"):
            with contextlib.suppress(OSError):  # removed meanwhile by another process
                stat = path.stat()
                found.append(Entry(path, stat.st_size, stat.st_mtime))
    return sorted(found, key=lambda e: e.used)


def touch(path: Path) -> None:
    """Mark an entry as just used (its modification time; atime is often not kept)."""
    with contextlib.suppress(OSError):
        os.utime(path)


def write_entry(path: Path, write: Callable[[BinaryIO], None], limit: int) -> None:
    """Write an entry atomically with ``write(file)``, then evict down to ``limit`` bytes.
    Keeps nothing where the entry alone is over the limit or the folder cannot be written."""
    if limit == 0:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            fits = f.tell() <= limit
        if fits:
            os.replace(tmp, path)
    except OSError:
        fits = False
    finally:
        Path(tmp).unlink(missing_ok=True)  # a failed or too large write, or nothing (renamed)
    if fits:
        evict(limit, path.parent)


def evict(limit: int, folder: Path | None = None) -> list[Entry]:
    """Remove the least recently used entries until their total is at most ``limit`` bytes;
    returns those removed."""
    found = entries(folder)
    total = sum(e.size for e in found)
    removed = []
    for entry in found:
        if total <= limit:
            break
        with contextlib.suppress(FileNotFoundError):
            entry.path.unlink()
        total -= entry.size
        removed.append(entry)
    return removed


def clear() -> tuple[int, int]:
    """Remove every entry and leftover temporary (nothing else in the folder): (count, bytes)
    of the entries removed."""
    folder = entries_dir()
    removed = evict(0, folder)
    with contextlib.suppress(OSError):
        for tmp in folder.glob(f".*{ENTRY_SUFFIX}.*{TEMP_SUFFIX}"):
            tmp.unlink(missing_ok=True)
    return len(removed), sum(e.size for e in removed)


def _mib(n: int) -> str:
    return f"{n / 1024**2:.1f} MiB"


def cmd_info(args: argparse.Namespace) -> int:
    found = entries()
    total = sum(e.size for e in found)
    print(f"folder: {entries_dir()}")
    print(f"entries: {len(found)}")
    print(f"size: {total} bytes ({_mib(total)})")
    limit = max_bytes()
    print(f"limit: {limit} bytes ({_mib(limit)}; DOFSPLAT_CACHE_MAX_BYTES)")
    return 0


def cmd_clear(args: argparse.Namespace) -> int:
    count, size = clear()
    print(f"removed {count} entries ({_mib(size)}) from {entries_dir()}")
    return 0


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``cache info|clear`` to the CLI's subcommands."""
    parser = commands.add_parser(
        "cache", help="show or empty the LOD cache",
        description="The LOD hierarchy cache: $DOFSPLAT_CACHE_DIR (default "
                    "$XDG_CACHE_HOME/dofsplat or ~/.cache/dofsplat), limited to "
                    "$DOFSPLAT_CACHE_MAX_BYTES (bytes or 500M, 2G, ...; default 2G; 0 keeps "
                    "nothing); the least recently used entries go first.")
    actions = parser.add_subparsers(dest="action", required=True)
    actions.add_parser("info", help="folder, entries, size and limit").set_defaults(run=cmd_info)
    actions.add_parser("clear", help="remove every cache entry").set_defaults(run=cmd_clear)
