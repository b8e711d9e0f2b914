"""Progress bars (tqdm, on stderr) for work that takes a while: ``accum`` lens samples, LOD
hierarchy builds, area weights of imports, large uploads.

A bar appears only when stderr is a terminal (tqdm's ``disable=None``) and the work is still
going after ``DELAY_S`` seconds, so short work prints nothing; it is removed when done.
``--quiet`` (``set_quiet``) turns every bar off; a batch run shows its own bar of frames only.
"""

import contextlib
import sys
from collections.abc import Iterator

from tqdm import tqdm

#: Work that ends sooner shows no bar.
DELAY_S = 2.0
_state = {"quiet": False}


def set_quiet(quiet: bool = True) -> None:
    """Turn the bars off (``--quiet``) or back on (where stderr is a terminal)."""
    _state["quiet"] = quiet


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """No bars inside (a batch run, whose own bar counts frames)."""
    before = _state["quiet"]
    _state["quiet"] = True
    try:
        yield
    finally:
        _state["quiet"] = before


def bar(total: int | None, desc: str, unit: str = "it", **options) -> tqdm:
    """A bar on stderr that shows after DELAY_S where stderr is a terminal, never when quiet.
    ``options``: more tqdm arguments (e.g. ``unit_scale``)."""
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, delay=DELAY_S,
                disable=True if _state["quiet"] else None, leave=False, dynamic_ncols=True,
                **options)
