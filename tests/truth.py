"""The lens-sampling ground truth (method "accum") of the tests, rendered once (issue 14).

``accum_truth(renderer, scene, samples)`` is ``renderer.render(scene, method="accum",
samples=samples)`` (same samples, same image), memoised by what determines that image:

* within a test run, in memory, keyed by the scene's content (its pickle: camera, lens,
  settings, lights and every model's surfel arrays) and the sample count;
* across runs, on disk (``.pytest_cache/dofsplat-truth`` beside the tests, or
  ``$DOFSPLAT_TEST_TRUTH_CACHE``; ``DOFSPLAT_TEST_TRUTH_CACHE=off`` turns it off), keyed
  additionally by every file of the imported ``dofsplat`` package and of ``shaders/``, the
  GL renderer and version strings and the versions of NumPy and moderngl: any change to the
  code that renders the truth, or another driver, renders it again. A fresh checkout (CI) has
  no such cache and renders every truth once.

The renderer's ``stats`` after a cache hit are those of its previous render: tests read stats
after their own fast render, never after the truth's.
"""

import functools
import hashlib
import os
import pickle
from pathlib import Path

import numpy as np

from dofsplat.atomic import atomic_output

REPO = Path(__file__).resolve().parents[1]
_memo: dict[str, np.ndarray] = {}
#: Hits and misses of this run, by where the truth came from (for the suite's timing report).
counts = {"memory": 0, "disk": 0, "rendered": 0}


@functools.cache
def _code_version() -> str:
    """A hash of the renderer's code as imported: every file of the ``dofsplat`` package that
    runs (an installed wheel holds its shaders inside it) and the checkout's ``shaders/``."""
    import moderngl

    import dofsplat

    h = hashlib.sha256(f"moderngl {moderngl.__version__}".encode())
    package = Path(dofsplat.__file__).resolve().parent
    for root in (package, REPO / "shaders"):
        for path in sorted(root.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                h.update(str(path.relative_to(root)).encode())
                h.update(path.read_bytes())
    return h.hexdigest()


def _disk_folder() -> Path | None:
    setting = os.environ.get("DOFSPLAT_TEST_TRUTH_CACHE", "")
    if setting.lower() in ("off", "0", "no", "false"):
        return None
    return Path(setting) if setting else REPO / ".pytest_cache" / "dofsplat-truth"


def truth_key(renderer, scene, samples: int) -> str:
    """What the truth image depends on, hashed."""
    h = hashlib.sha256(pickle.dumps((scene, int(samples)), protocol=5))
    info = renderer.ctx.info
    h.update(repr((info.get("GL_RENDERER"), info.get("GL_VERSION"), np.__version__,
                   _code_version())).encode())
    return h.hexdigest()[:32]


def accum_truth(renderer, scene, samples: int) -> np.ndarray:
    """``renderer.render(scene, method="accum", samples=samples)``, rendered once (a copy)."""
    key = truth_key(renderer, scene, samples)
    if key in _memo:
        counts["memory"] += 1
        return _memo[key].copy()
    folder = _disk_folder()
    path = folder / f"{key}.npy" if folder is not None else None
    if path is not None and path.exists():
        image = np.load(path)
        counts["disk"] += 1
    else:
        image = renderer.render(scene, method="accum", samples=samples)
        counts["rendered"] += 1
        if path is not None:
            folder.mkdir(parents=True, exist_ok=True)
            # atomic: a killed run leaves no half file (the suffix keeps np.save's name as is)
            with atomic_output(path, suffix=".npy") as tmp:
                np.save(tmp, image)
    _memo[key] = image
    return image.copy()
