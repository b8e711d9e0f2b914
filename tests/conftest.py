"""Shared fixtures: one headless GL renderer per test session, a temporary LOD cache, and
small scenes as dicts."""

import copy
import os
from pathlib import Path

import numpy as np
import pytest

from dofsplat.gl.renderer import Renderer
from dofsplat.scene.config import scene_from_dict
from dofsplat.shared import find_shared

REPO = Path(__file__).resolve().parents[1]
#: The shared real models (../shared/models beside the checkout, or $DOFSPLAT_SHARED/models).
MODELS = (find_shared() or REPO.parent / "shared") / "models"


@pytest.fixture(scope="session", autouse=True)
def temporary_cache(tmp_path_factory):
    """The LOD cache of this session's renders, its subprocesses' too: never the user's."""
    saved = os.environ.get("DOFSPLAT_CACHE_DIR")
    folder = tmp_path_factory.mktemp("cache")
    os.environ["DOFSPLAT_CACHE_DIR"] = str(folder)
    yield folder
    if saved is None:
        del os.environ["DOFSPLAT_CACHE_DIR"]
    else:
        os.environ["DOFSPLAT_CACHE_DIR"] = saved


@pytest.fixture(scope="session")
def renderer() -> Renderer:
    # No skip: the suite's GPU-vs-NumPy tests are the point; CI provides Mesa EGL (llvmpipe).
    return Renderer()


def make_scene(data: dict, base_dir: Path = REPO):
    return scene_from_dict(copy.deepcopy(data), base_dir, "<test>")


#: A textured card in front of a textured wall: the workhorse of the twin tests (small, fast).
CARD_OVER_WALL = {
    "camera": {"position": [0.0, 0.0, 2.0], "look_at": [0.0, 0.0, 0.0], "fov_y": 40.0,
               "width": 80, "height": 60},
    "model": [
        {"shape": "plane", "size": [1.0, 1.0], "spacing": 0.025, "pattern": "checker",
         "color": [0.9, 0.2, 0.2], "color2": [0.2, 0.3, 0.9], "pattern_scale": 0.125,
         "rotate_deg": [90.0, 0.0, 0.0], "translate": [0.0, 0.0, 0.0]},
        {"shape": "plane", "size": [2.5, 2.5], "spacing": 0.05, "pattern": "checker",
         "color": [0.9, 0.9, 0.8], "color2": [0.2, 0.6, 0.2], "pattern_scale": 0.25,
         "rotate_deg": [90.0, 0.0, 0.0], "translate": [0.3, 0.0, -1.0]},
    ],
}


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR (dB) of the RGB channels, peak 1, optionally over a boolean pixel mask."""
    d = (np.asarray(a, np.float64)[..., :3] - np.asarray(b, np.float64)[..., :3]) ** 2
    mse = d[mask].mean() if mask is not None else d.mean()
    return float(10 * np.log10(1.0 / max(mse, 1e-20)))


def pytest_terminal_summary(terminalreporter):
    """How the ground truths of this run were had (tests/truth.py), when any was asked for."""
    import truth

    if any(truth.counts.values()):
        terminalreporter.write_line(
            "accum ground truths: {rendered} rendered, {disk} from the disk cache, {memory} "
            "shared in memory (tests/truth.py)".format(**truth.counts))
