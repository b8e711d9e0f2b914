"""The sample captures of scenes/captures/: one procedural scene (a checkered floor, a sphere and
a box covered in flat anisotropic Gaussians, degree-1 colour) written in each capture format.

    python tools/make_captures.py [-o DIR] [--seed S] [--splats N]

Without options it rewrites the committed files (sample_3dgs.ply, sample_2dgs.ply,
sample.splat) byte for byte: tests/test_captures.py regenerates them and checks that they match.
A tool of the checkout (it writes into scenes/), so it is not in the wheel.
"""

import argparse
import sys
from pathlib import Path

from dofsplat.captures.samples import SAMPLE_SEED, SAMPLE_SPLATS, write_sample_captures
from dofsplat.errors import DofsplatError

REPO = Path(__file__).resolve().parents[1]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="make_captures.py",
        description="Write the procedural sample capture as a 3DGS PLY, a 2DGS PLY and a "
                    ".splat file.")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "scenes" / "captures",
                        help="folder to write into, created if need be "
                             "(default: the checkout's scenes/captures)")
    parser.add_argument("--seed", type=int, default=SAMPLE_SEED,
                        help=f"random seed (default: {SAMPLE_SEED}, the committed files')")
    parser.add_argument("--splats", type=int, default=SAMPLE_SPLATS,
                        help=f"about this many splats (default: {SAMPLE_SPLATS})")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.splats < 1:
            raise DofsplatError(f"--splats must be at least 1, not {args.splats}")
        for format, path in write_sample_captures(args.output, args.seed, args.splats).items():
            print(f"wrote {path} ({format}, {path.stat().st_size} bytes)")
        return 0
    except (DofsplatError, OSError) as err:
        print(f"make_captures.py: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
