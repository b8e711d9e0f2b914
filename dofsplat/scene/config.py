"""The scene file's API in one place, as scripts and the tests import it: each name lives in the
module of its job (DESIGN §2):

- :mod:`dofsplat.scene.validators`: the checks of single values;
- :mod:`dofsplat.scene.schema`: every section and key, its check, default and meaning;
- :mod:`dofsplat.scene.loading`: reading and validating a scene TOML file;
- :mod:`dofsplat.scene.transforms`: model space to world space;
- :mod:`dofsplat.scene.overrides`: settings replaced after loading;
- :mod:`dofsplat.scene.schema_doc`: the schema as the Markdown table of docs/inputs.md.
"""

from dofsplat.scene.loading import DEFAULT_SCENE_PATH, load_scene, scene_from_dict
from dofsplat.scene.overrides import OVERRIDES, apply_overrides, override_key
from dofsplat.scene.schema import (
    ARRAY_SECTIONS,
    MAX_IMAGE_SIZE,
    MESH_FILE_KEYS,
    SCHEMA,
    SECTION_DOCS,
    SHAPE_KEYS,
    SIZE_LENGTHS,
    Key,
)
from dofsplat.scene.schema_doc import schema_markdown
from dofsplat.scene.transforms import rotation_matrix, transform_surfels
from dofsplat.scene.validators import (
    Boolean,
    Choice,
    Invalid,
    Number,
    String,
    Validator,
    Vector,
    show,
)

__all__ = [
    "ARRAY_SECTIONS", "DEFAULT_SCENE_PATH", "MAX_IMAGE_SIZE", "MESH_FILE_KEYS", "OVERRIDES",
    "SCHEMA", "SECTION_DOCS", "SHAPE_KEYS", "SIZE_LENGTHS", "Boolean", "Choice", "Invalid", "Key",
    "Number", "String", "Validator", "Vector", "apply_overrides", "load_scene", "override_key",
    "rotation_matrix", "scene_from_dict", "schema_markdown", "show", "transform_surfels",
]
