"""The package version as installed (pyproject.toml's): ``dofsplat.__version__``, and part of
the LOD cache key. A module of its own so that the library's modules read it without importing
the package's ``__init__`` (which imports the renderer)."""

from importlib.metadata import PackageNotFoundError, version

try:
    VERSION: str = version("dofsplat")
except PackageNotFoundError:  # a source tree on sys.path, never installed
    VERSION = "0+unknown"
