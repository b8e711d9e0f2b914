"""The one JSON-ready converter (batch stats and manifests, benchmark results) and the atomic
writer."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dofsplat.errors import DofsplatError
from dofsplat.jsonfile import json_ready, write_json_atomic

VALUE = {1: (np.float32(0.5), np.int64(3)), "a": np.arange(3), "p": Path("x/y.png"),
         "focus": math.inf, "nan": np.float64("nan"), "neg": -math.inf}


def test_non_finite_floats_as_strings_for_batch():
    out = json_ready(VALUE, "string")
    assert out == {"1": [0.5, 3], "a": [0, 1, 2], "p": "x/y.png", "focus": "inf", "nan": "nan",
                   "neg": "-inf"}
    json.dumps(out, allow_nan=False)


def test_non_finite_floats_as_null_for_benchmarks():
    out = json_ready(VALUE, "null")
    assert out["focus"] is None and out["nan"] is None and out["neg"] is None
    assert out["1"] == [0.5, 3] and type(out["1"][1]) is int
    json.dumps(out, allow_nan=False)


def test_non_finite_floats_kept_for_toml():
    """The viewer's scene TOML writes an infinite focus as TOML's own inf."""
    out = json_ready(VALUE, "keep")
    assert out["focus"] == math.inf and out["neg"] == -math.inf and math.isnan(out["nan"])
    assert out["1"] == [0.5, 3] and type(out["1"][1]) is int and out["p"] == "x/y.png"


def test_atomic_writer_refuses_a_missing_folder_and_leaves_nothing(tmp_path):
    with pytest.raises(DofsplatError, match="does not exist"):
        write_json_atomic(tmp_path / "no" / "s.json", {"a": 1})
    path = write_json_atomic(tmp_path / "s.json", json_ready({"x": np.float32(2)}, "null"))
    assert json.loads(path.read_text()) == {"x": 2.0}
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]
