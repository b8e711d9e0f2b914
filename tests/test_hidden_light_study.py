"""tools/hidden_light_study.py's rule on synthetic pinhole layers: a splat deep behind a nearer
surface on its side of the focus keeps no weight, one the lens sees around the nearer surface's
edge keeps part, and a splat in focus, across the focus or not hidden keeps all of it."""

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np

TOOL = Path(__file__).resolve().parents[1] / "tools" / "hidden_light_study.py"


def _tool():
    spec = importlib.util.spec_from_file_location("hidden_light_study", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_lens_visibility_of_hidden_splats():
    tool = _tool()
    # The focus at depth 2, 100 px of CoC per unit of 1/z: depth 8 -> rho -37.5, 4 -> -25,
    # 1.5 -> +16.7, 1 -> +50 (in front of the focus).
    view = SimpleNamespace(coc_per_inverse_depth=100.0, inverse_focus=0.5)
    # The pinhole first layer, fully covering: depth 4 left of x = 60, 8 up to x = 100, then 1.
    coverage = np.ones((80, 120))
    depth = np.full((80, 120), 8.0)
    depth[:, :60] = 4.0
    depth[:, 100:] = 1.0
    centres = [(20, 40), (57, 40), (90, 40), (110, 40), (110, 40), (110, 40)]
    splats = SimpleNamespace(center_px=np.array(centres, float),
                             view_depth=np.array([8.0, 8.0, 8.0, 2.0, 8.0, 1.5]))
    weight = tool.lens_visibility(splats, view, coverage, depth, tool.disc_taps(64))
    deep, edge, seen, in_focus, across, blurred_less = weight
    assert deep == 0.0  # its 12.5 px disc lies wholly over the nearer surface
    assert 0.2 < edge < 0.8  # 3 px inside that surface's edge: the lens sees part of it
    assert seen == 1.0  # nothing nearer at its centre
    # Hidden, but "over" already holds: in focus; behind a surface across the focus; blurred
    # less than the surface in front of it.
    assert in_focus == 1.0 and across == 1.0 and blurred_less == 1.0
