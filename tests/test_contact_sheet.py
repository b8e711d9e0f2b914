"""tools/contact_sheet.py, the contact sheet of docs/inputs.md: a command with options and one-line
errors, a PNG of labelled tiles, scenes that cannot load left out with a note."""

import subprocess
import sys
from pathlib import Path

from conftest import REPO

from dofsplat.image_io import read_image

TOOL = REPO / "tools" / "contact_sheet.py"
TINY = """
[camera]
position = [0.0, 0.0, 2.0]
width = 48
height = 36
[lens]
aperture_radius = 0.05
focus_distance = 2.0
[[model]]
shape = "sphere"
radius = 0.5
spacing = 0.06
color = [0.9, 0.3, 0.2]
"""


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_help_writes_nothing(tmp_path):
    proc = _run("--help", cwd=tmp_path)
    assert proc.returncode == 0 and "usage: contact_sheet.py" in proc.stdout
    assert list(tmp_path.iterdir()) == []


def test_bad_output_is_one_line_before_any_rendering(tmp_path):
    for output, needle in ((tmp_path / "no" / "s.png", "does not exist"),
                           (tmp_path / "s.exr", ".png")):
        proc = _run("-o", str(output), "--scenes-dir", str(tmp_path), "nope", cwd=tmp_path)
        assert proc.returncode == 1
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("contact_sheet.py: error:"), proc.stderr
        assert needle in lines[0]
        assert "nope" not in proc.stderr  # refused before the scenes are read


def test_sheet_of_the_scenes_that_load(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    out = tmp_path / "sheet.png"
    proc = _run("--scenes-dir", str(tmp_path), "-o", str(out), "tiny", "missing", "tiny",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "missing: left out" in proc.stderr and "wrote" in proc.stdout
    sheet = read_image(out)
    assert sheet.shape == (240 + 22, 3 * 320, 3)  # one row of three tiles, two of them used
    tile, label, unused = sheet[:240, :320], sheet[240:, :320], sheet[:240, 640:]
    assert tile.std() > 0.05 and label.max() > 0.5  # the sphere, and a label's text
    assert (unused == unused[0, 0]).all()  # the background only
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sheet.png", "tiny.toml"]


def test_no_scene_at_all_is_an_error(tmp_path):
    proc = _run("--scenes-dir", str(tmp_path), "-o", str(tmp_path / "s.png"), "missing",
                cwd=tmp_path)
    assert proc.returncode == 1 and "no scene could be rendered" in proc.stderr
    assert not (tmp_path / "s.png").exists()


def test_every_curated_scene_is_on_the_sheet_and_in_the_readme():
    sys.path.insert(0, str(TOOL.parent))
    try:
        import contact_sheet
    finally:
        sys.path.remove(str(TOOL.parent))
    curated = sorted(p.stem for p in (REPO / "scenes").glob("*.toml"))
    assert sorted(contact_sheet.SCENES) == curated
    readme = (REPO / "docs" / "inputs.md").read_text()
    for name in curated:
        assert f"| `{name}.toml` |" in readme, name
