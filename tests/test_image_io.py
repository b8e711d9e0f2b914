"""Image files: sRGB PNG, linear EXR, atomic writes."""

from pathlib import Path

import numpy as np
import pytest

from dofsplat.colour import linear_to_srgb
from dofsplat.errors import DofsplatError
from dofsplat.image_io import read_image, write_image


def test_srgb_encoding_known_values():
    assert linear_to_srgb(np.array([0.0, 1.0]))[1] == pytest.approx(1.0)
    assert linear_to_srgb(np.array([0.2158605]))[0] == pytest.approx(128 / 255, abs=1e-3)
    assert linear_to_srgb(np.array([0.002]))[0] == pytest.approx(0.02584)


def test_png_and_exr_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    image = rng.random((5, 7, 4)).astype(np.float32)
    write_image(tmp_path / "a.exr", image)
    np.testing.assert_allclose(read_image(tmp_path / "a.exr"), image, atol=1e-6)
    write_image(tmp_path / "a.png", image)
    back = read_image(tmp_path / "a.png")
    assert back.shape == (5, 7, 3)
    np.testing.assert_allclose(back, image[..., :3], atol=0.01)  # 8-bit sRGB quantisation


def test_rows_are_top_to_bottom(tmp_path):
    image = np.zeros((4, 4, 4), np.float32)
    image[0, :, 0] = 1.0  # the top row is red
    write_image(tmp_path / "t.exr", image)
    assert read_image(tmp_path / "t.exr")[0, 0, 0] == 1.0


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import dofsplat.image_io as io

    class Broken:
        def __init__(self, pixels):
            pass

        def write(self, name):
            Path(name).write_bytes(b"partial")
            return False

        def geterror(self):
            return "disk full"

    monkeypatch.setattr(io.oiio, "ImageBuf", Broken)
    with pytest.raises(DofsplatError, match="disk full"):
        write_image(tmp_path / "x.png", np.zeros((2, 2, 4)))
    assert list(tmp_path.iterdir()) == []


def test_unknown_extension_rejected(tmp_path):
    with pytest.raises(DofsplatError, match="unsupported image extension"):
        write_image(tmp_path / "x.jpg", np.zeros((2, 2, 4)))


def test_written_images_are_readable_by_others(tmp_path):
    out = write_image(tmp_path / "p.png", np.zeros((2, 2, 4), np.float32))
    assert out.stat().st_mode & 0o044 == 0o044
