"""Settings replaced after a scene is loaded: the command line's flags
(:mod:`dofsplat.scene.flags`), a batch spec's ``[settings]`` and the viewer's sliders.

:data:`OVERRIDES` is the one list of them. Each is a scene key, checked by the schema's own check
(:mod:`dofsplat.scene.schema`), so an override can never accept a value the scene file refuses.
"""

import dataclasses
import difflib
from typing import Any

from dofsplat.errors import DofsplatError
from dofsplat.scene import Scene
from dofsplat.scene.schema import SCHEMA, Key
from dofsplat.scene.validators import Invalid

#: Override name -> the schema section that holds it. The key in that section has the override's
#: name, and the section is the Scene attribute of the same name (``scene.render.kernel``).
OVERRIDES: dict[str, str] = {
    "width": "camera",
    "height": "camera",
    "aperture_radius": "lens",
    "focus_distance": "lens",
    "kappa": "lens",
    "method": "render",
    "samples": "render",
    "layers": "render",
    "prefilter_variance": "render",
    "kernel": "render",
    "lens_visibility": "render",
    "shading": "render",
    "lod": "render",
    "lod_bias": "render",
    "lod_footprint_px": "render",
    "depth_range_scale": "render",
    "accumulation_precision": "render",
    "compositing": "render",
}


def override_key(name: str) -> Key:
    """The schema entry (default, check, meaning) of override ``name``."""
    return SCHEMA[OVERRIDES[name]][name]


def apply_overrides(scene: Scene, **overrides: Any) -> Scene:
    """A new Scene with the given settings replaced (e.g. from the command line), validated by
    the scene file's own checks. A value of ``None`` means "not given" and is skipped."""
    source = "override"
    changes: dict[str, dict[str, Any]] = {}
    for name, value in overrides.items():
        if name not in OVERRIDES:
            hint = difflib.get_close_matches(name, list(OVERRIDES), n=1)
            suggestion = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise DofsplatError(f"{source}: unknown override '{name}'{suggestion}")
        if value is None:
            continue
        try:
            checked = override_key(name).check(value)
        except Invalid as err:
            raise DofsplatError(f"{source}: '{name}' {err.message}") from None
        changes.setdefault(OVERRIDES[name], {})[name] = checked
    parts = {attr: dataclasses.replace(getattr(scene, attr), **kv) for attr, kv in changes.items()}
    return dataclasses.replace(scene, lights=list(scene.lights), models=list(scene.models),
                               **parts)
