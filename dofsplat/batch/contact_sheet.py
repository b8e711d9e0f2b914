"""The README's contact sheet: every curated scene of scenes/ rendered as it is, side by side.

    python -m dofsplat.batch.contact_sheet [OUT.png]     (default: docs/contact_sheet.png)

Each scene renders at its own resolution and settings, is scaled to a common tile size and
labelled with its file name and lens. Scenes whose model files are missing (the real models
live in ../shared/models beside the repository) are left out with a note on stderr. Needs
Pillow (the ``io`` extra).
"""

import sys
import time
from pathlib import Path

import numpy as np

from dofsplat.errors import DofsplatError

REPO = Path(__file__).resolve().parents[2]
#: The curated scenes, in reading order.
SCENES = ("default", "foreground_background", "chessboard", "partial_occlusion", "leakage",
          "bunnies", "igea", "milk_carton")
TILE = (320, 240)
LABEL_HEIGHT = 22
COLUMNS = 4


def _label(scene, name: str) -> str:
    lens = scene.lens
    focus = "inf" if lens.focus_distance == float("inf") else f"{lens.focus_distance:g}"
    return f"{name}  (a = {lens.aperture_radius:g}, P = {focus})"


def render_tiles(names=SCENES, scenes_dir: Path = REPO / "scenes"):
    """(name, label, RGB uint8 tile) per scene that loads; notes for those left out."""
    from PIL import Image

    from dofsplat.gl.renderer import Renderer
    from dofsplat.image_io import linear_to_srgb
    from dofsplat.scene.config import load_scene

    renderer = Renderer()
    tiles, notes = [], []
    for name in names:
        start = time.perf_counter()
        try:
            scene = load_scene(scenes_dir / f"{name}.toml")
        except DofsplatError as err:
            notes.append(f"{name}: left out ({err})")
            continue
        image = renderer.render(scene)
        rgb = np.round(linear_to_srgb(image[..., :3]) * 255).astype(np.uint8)
        tile = Image.fromarray(rgb).resize(TILE, Image.Resampling.LANCZOS)
        tiles.append((name, _label(scene, name), tile))
        print(f"{name}: {scene.surfel_count} surfels, {time.perf_counter() - start:.1f} s",
              file=sys.stderr)
    return tiles, notes


def contact_sheet(tiles) -> "object":
    from PIL import Image, ImageDraw, ImageFont

    rows = -(-len(tiles) // COLUMNS)
    w, h = TILE
    sheet = Image.new("RGB", (COLUMNS * w, rows * (h + LABEL_HEIGHT)), (24, 24, 28))
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=13)
    for i, (_, label, tile) in enumerate(tiles):
        x, y = (i % COLUMNS) * w, (i // COLUMNS) * (h + LABEL_HEIGHT)
        sheet.paste(tile, (x, y))
        draw.text((x + 6, y + h + 4), label, fill=(230, 230, 230), font=font)
    return sheet


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else REPO / "docs" / "contact_sheet.png"
    tiles, notes = render_tiles()
    for note in notes:
        print(note, file=sys.stderr)
    if not tiles:
        print("no scene could be rendered", file=sys.stderr)
        return 1
    sheet = contact_sheet(tiles)
    tmp = out.with_name(f".{out.name}.tmp.png")
    sheet.save(tmp, optimize=True)
    tmp.replace(out)
    print(f"wrote {out} ({len(tiles)} scenes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
