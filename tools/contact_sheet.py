"""The contact sheet of docs/inputs.md: every curated scene of scenes/ rendered as it is.

    python tools/contact_sheet.py [SCENE ...] [-o OUT.png] [--scenes-dir DIR]

Each scene renders at its own resolution and settings, is scaled to a common tile size and
labelled with its file name and lens. Scenes whose model files are missing (the real models
live in ../shared/models beside the repository) are left out with a note on stderr. A docs tool
of the checkout (it reads scenes/ and writes docs/), so it is not in the wheel; it needs only
dofsplat's own dependencies (OpenImageIO scales the tiles and draws the labels).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from dofsplat.errors import DofsplatError

REPO = Path(__file__).resolve().parents[1]
#: The curated scenes, in reading order.
SCENES = ("default", "foreground_background", "chessboard", "partial_occlusion", "leakage",
          "bunnies", "igea", "chameleon", "milk_carton", "capture_3dgs", "capture_2dgs",
          "capture_splat")
TILE = (320, 240)
LABEL_HEIGHT = 22
LABEL_SIZE = 13
COLUMNS = 3
#: Linear RGB of the sheet's background and of the labels.
BACKGROUND = (0.009, 0.009, 0.011)
LABEL_COLOR = (0.79, 0.79, 0.79)


def label(scene, name: str) -> str:
    lens = scene.lens
    focus = "inf" if lens.focus_distance == float("inf") else f"{lens.focus_distance:g}"
    return f"{name}  (a = {lens.aperture_radius:g}, P = {focus})"


def scaled_tile(image: np.ndarray) -> np.ndarray:
    """A linear RGB image scaled (Lanczos, in linear light) to TILE."""
    source = oiio.ImageBuf(np.ascontiguousarray(image[..., :3], np.float32))
    roi = oiio.ROI(0, TILE[0], 0, TILE[1], 0, 1, 0, 3)
    return oiio.ImageBufAlgo.resize(source, filtername="lanczos3", roi=roi).get_pixels(
        oiio.FLOAT)


def render_tiles(names: list[str], scenes_dir: Path) -> tuple[list[tuple[str, np.ndarray]],
                                                               list[str]]:
    """(label, linear RGB tile) per scene that loads; notes for those left out."""
    from dofsplat.gl.renderer import Renderer
    from dofsplat.scene.loading import load_scene

    renderer = Renderer()
    tiles, notes = [], []
    for name in names:
        start = time.perf_counter()
        try:
            scene = load_scene(scenes_dir / f"{name}.toml")
        except DofsplatError as err:
            notes.append(f"{name}: left out ({err})")
            continue
        tiles.append((label(scene, name), scaled_tile(renderer.render(scene))))
        print(f"{name}: {scene.surfel_count} surfels, {time.perf_counter() - start:.1f} s",
              file=sys.stderr)
    return tiles, notes


def contact_sheet(tiles: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """The tiles in rows of COLUMNS, each labelled below: (H, W, 4) linear RGBA."""
    rows = -(-len(tiles) // COLUMNS)
    w, h = TILE
    sheet = oiio.ImageBuf(oiio.ImageSpec(COLUMNS * w, rows * (h + LABEL_HEIGHT), 3, oiio.FLOAT))
    oiio.ImageBufAlgo.fill(sheet, BACKGROUND)
    for i, (text, tile) in enumerate(tiles):
        x, y = (i % COLUMNS) * w, (i // COLUMNS) * (h + LABEL_HEIGHT)
        sheet.set_pixels(oiio.ROI(x, x + w, y, y + h, 0, 1, 0, 3), tile)
        if not oiio.ImageBufAlgo.render_text(sheet, x + 6, y + h + 16, text, LABEL_SIZE,
                                             textcolor=LABEL_COLOR):
            raise DofsplatError(f"cannot draw the labels: {sheet.geterror() or oiio.geterror()}")
    rgb = sheet.get_pixels(oiio.FLOAT)
    return np.concatenate([rgb, np.ones((*rgb.shape[:2], 1), np.float32)], axis=2)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contact_sheet.py",
        description="Render the curated scenes as they are and lay them out, labelled, in one "
                    "PNG (docs/contact_sheet.png, shown in docs/inputs.md).")
    parser.add_argument("scenes", nargs="*", metavar="SCENE",
                        help=f"scene names in the scenes folder (default: {' '.join(SCENES)})")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "docs" / "contact_sheet.png",
                        help="output PNG, written atomically (default: docs/contact_sheet.png)")
    parser.add_argument("--scenes-dir", type=Path, default=REPO / "scenes",
                        help="folder of the scene files (default: the checkout's scenes/)")
    return parser


def run(args: argparse.Namespace) -> int:
    from dofsplat.image_io import check_output_path, write_image

    output = check_output_path(args.output)
    if output.suffix.lower() != ".png":
        raise DofsplatError(f"{output}: the contact sheet is a .png")
    tiles, notes = render_tiles(args.scenes or list(SCENES), args.scenes_dir)
    for note in notes:
        print(note, file=sys.stderr)
    if not tiles:
        raise DofsplatError("no scene could be rendered")
    write_image(output, contact_sheet(tiles))
    print(f"wrote {output} ({len(tiles)} scenes)")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except Exception as err:
        message = str(err) if isinstance(err, DofsplatError) else f"{type(err).__name__}: {err}"
        print(f"contact_sheet.py: error: {' '.join(message.split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
