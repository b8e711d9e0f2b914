"""The splat setup stage's interface, shared by the GL pass (dofsplat.gl) and its NumPy twin
(dofsplat.reference): a model's draw state (``Material``) and the per-splat outputs
(``ScreenSplats``).

``ScreenSplats``'s fields are the one Python table of the setup outputs: each field's
annotation says how many floats it is and which GLSL struct of ``shaders/screen_splat.glsl``
carries it, and the transform-feedback varyings, the read-back layout and the reference's
arrays all follow from that. The GLSL structs declare the same members in the same order
(tests/test_shaders.py holds the two equal), so adding an output is one field here and one
member there.
"""

import typing
from dataclasses import dataclass
from typing import Annotated, NamedTuple

import numpy as np

from dofsplat.scene import Model

#: The GLSL structs of the setup outputs: what a splat's fragments read (splat_quad.vert passes
#: it on to them unchanged) ...
FRAGMENT_INPUTS = "SplatFragmentInputs"
#: ... and what only the setup pass and the quad (its bound) or only the read-back (tests, bench)
#: uses.
QUAD_INPUTS = "SplatQuadInputs"
SETUP_STRUCTS = (FRAGMENT_INPUTS, QUAD_INPUTS)


@dataclass(frozen=True)
class Material:
    """Per-model draw state (uniforms on the GPU, named as these fields)."""

    two_sided: bool = False
    specular: float = 0.0
    shininess: float = 32.0


#: The draw state of a model that sets none.
DEFAULT_MATERIAL = Material()


def model_material(model: Model) -> Material:
    """The draw state of a model's splats."""
    return Material(model.two_sided, model.specular, model.shininess)


class OnGPU(NamedTuple):
    """How a ScreenSplats field travels on the GPU (its annotation's metadata)."""

    width: int  # floats per splat: the field is (N,) for 1, else (N, width)
    struct: str  # the GLSL struct that carries it (SETUP_STRUCTS)
    boolean: bool = False  # a bool array here, a float 0 or 1 on the GPU


@dataclass
class ScreenSplats:
    """What the setup stage hands the rasteriser, one row per splat (splat.vert's outputs).
    Float64 arrays of (N,) for one float, else (N, width); ``visible`` is bool."""

    # --- read by every fragment of the splat (struct SplatFragmentInputs) ---
    # GL window coordinates (y up)
    center_px: Annotated[np.ndarray, OnGPU(2, FRAGMENT_INPUTS)]
    # V^-1 as (a, b, c)
    conic: Annotated[np.ndarray, OnGPU(3, FRAGMENT_INPUTS)]
    # rho at the centre per unit profile
    amplitude: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # shaded linear colour
    color: Annotated[np.ndarray, OnGPU(3, FRAGMENT_INPUTS)]
    opacity: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # centre view depth z
    view_depth: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # same-surface depth range on the tangent plane (the layer peel's)
    depth_range: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # its most extra where the fragment's depth is extrapolated
    fringe_depth_range: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # the resolve's same-surface range
    merge_range: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # the centre and the tangent axes in eye space
    eye_position: Annotated[np.ndarray, OnGPU(3, FRAGMENT_INPUTS)]
    eye_axis_u: Annotated[np.ndarray, OnGPU(3, FRAGMENT_INPUTS)]
    eye_axis_v: Annotated[np.ndarray, OnGPU(3, FRAGMENT_INPUTS)]
    # the CoC disc's radius in kernel sigmas (0: Gaussian)
    disc_radius_sigmas: Annotated[np.ndarray, OnGPU(1, FRAGMENT_INPUTS)]
    # the lens-shear weight slope, 1/px
    coc_weight_slope: Annotated[np.ndarray, OnGPU(2, FRAGMENT_INPUTS)]
    # --- read by the quad alone, or by the read-back alone (struct SplatQuadInputs) ---
    # conservative bound (disc + 3 sigmas)
    half_extent_px: Annotated[np.ndarray, OnGPU(2, QUAD_INPUTS)]
    visible: Annotated[np.ndarray, OnGPU(1, QUAD_INPUTS, boolean=True)]
    # the kernel's shape V as (Vxx, Vxy, Vyy)
    screen_covariance: Annotated[np.ndarray, OnGPU(3, QUAD_INPUTS)]
    coc_radius_px: Annotated[np.ndarray, OnGPU(1, QUAD_INPUTS)]

    def __len__(self) -> int:
        return len(self.amplitude)

    @staticmethod
    def concatenate(parts: "list[ScreenSplats]") -> "ScreenSplats":
        return ScreenSplats(**{o.name: np.concatenate([getattr(p, o.name) for p in parts])
                               for o in SETUP_OUTPUTS})

    @staticmethod
    def from_rows(rows: np.ndarray) -> "ScreenSplats":
        """ScreenSplats from rows of SETUP_FLOATS floats, the outputs side by side in
        SETUP_OUTPUTS order (the GL setup pass's transform-feedback layout)."""
        fields, col = {}, 0
        for output in SETUP_OUTPUTS:
            block = rows[:, col : col + output.width].astype(np.float64)
            col += output.width
            values = block[:, 0] if output.width == 1 else block
            fields[output.name] = values > 0.5 if output.boolean else values
        return ScreenSplats(**fields)


class SetupOutput(NamedTuple):
    """One per-splat output of the setup stage: a ScreenSplats field and its OnGPU."""

    name: str
    width: int
    struct: str
    boolean: bool


#: The setup outputs in ScreenSplats order, which is that of the GLSL structs' members.
SETUP_OUTPUTS = tuple(
    SetupOutput(name, *hint.__metadata__[0])
    for name, hint in typing.get_type_hints(ScreenSplats, include_extras=True).items()
)
SETUP_FLOATS = sum(o.width for o in SETUP_OUTPUTS)
