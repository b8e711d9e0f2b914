"""The shared test models (``shared/models``: igea.ply, the bunny, ...), never copied into the
repository: found beside the working directory or the checkout, or where ``$DOFSPLAT_SHARED``
says, so that an installed package (``pip install .``) finds them as a checkout does.
"""

import os
from collections.abc import Mapping
from pathlib import Path

#: Names the folder that holds ``models/`` (it alone is looked at when set).
ENV_VAR = "DOFSPLAT_SHARED"
#: The repository root, when this package runs from a checkout (not from an installed wheel).
_PACKAGE_PARENT = Path(__file__).resolve().parents[1]
CHECKOUT: Path | None = _PACKAGE_PARENT if (_PACKAGE_PARENT / "pyproject.toml").is_file() else None


def shared_places(cwd: Path | None = None, environ: Mapping[str, str] = os.environ,
                  checkout: Path | None = CHECKOUT) -> list[Path]:
    """Where a ``shared`` folder is looked for, in order: $DOFSPLAT_SHARED alone when set; else
    ``cwd/shared``, ``cwd/../shared`` and, from a checkout, ``checkout/../shared``."""
    if environ.get(ENV_VAR):
        return [Path(environ[ENV_VAR])]
    cwd = Path.cwd() if cwd is None else cwd
    places = [cwd / "shared", cwd.parent / "shared"]
    if checkout is not None:
        places.append(checkout.parent / "shared")
    unique: dict[Path, None] = {}
    for place in places:
        unique.setdefault(Path(os.path.abspath(place)), None)
    return list(unique)


def find_shared(cwd: Path | None = None, environ: Mapping[str, str] = os.environ,
                checkout: Path | None = CHECKOUT) -> Path | None:
    """The first of :func:`shared_places` that holds a ``models`` folder, else None."""
    for place in shared_places(cwd, environ, checkout):
        if (place / "models").is_dir():
            return place
    return None


def shared_model(name: str) -> Path | None:
    """``shared/models/NAME`` where the shared folder is found (the file may still be absent)."""
    shared = find_shared()
    return None if shared is None else shared / "models" / name


def not_found_note(cwd: Path | None = None, environ: Mapping[str, str] = os.environ,
                   checkout: Path | None = CHECKOUT) -> str:
    """One line naming the places looked in."""
    places = ", ".join(str(p) for p in shared_places(cwd, environ, checkout))
    return f"shared/models not found (looked in {places}; {ENV_VAR} names another folder)"
