"""Benchmarks (DESIGN §7): ``dofsplat bench [PART ...]`` writes JSON and charts; they are never
timed tests. Each part lives in its own module, imported only when it runs, so that other
commands never import matplotlib:

- ``trade``: image error (PSNR, SSIM, FLIP) against frame time for every method and setting;
- ``lod``: frame time against blur with and without level of detail;
- ``scale``: frame time and peak memory against surfel count and resolution;
- ``ceiling``: our frames against the raw splat rate of the same GL implementation;
- ``accuracy``: every scene in ``scenes/`` (its own lens), fast method and baseline vs accum.
"""

import argparse
import importlib
import time
from pathlib import Path

#: Where benchmarks write their results unless told otherwise.
DEFAULT_OUT = Path("bench-results")
#: The parts, in the order ``dofsplat bench`` runs them.
PARTS = ("trade", "lod", "scale", "ceiling", "accuracy")
#: The parts that take ``--scan``.
SCAN_PARTS = ("trade", "lod")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``bench`` to the CLI's subcommands."""
    bench = commands.add_parser(
        "bench", help="run benchmarks (JSON and charts, not tests)",
        description="Run benchmark parts (default: all of them, in this order): trade = image "
                    "error vs frame time per method and setting; lod = frame time vs blur with "
                    "and without LOD; scale = frame time and peak memory vs surfel count and "
                    "resolution; ceiling = our frames vs the raw splat rate of the GL "
                    "implementation; accuracy = every scene in scenes/ against accum. Each part "
                    "writes PART.json and (but accuracy) PART.png (PART-quick.* with --quick).")
    bench.add_argument("parts", nargs="*", metavar="PART",
                       help=f"any of {', '.join(PARTS)} (default: all)")
    bench.add_argument("--quick", action="store_true",
                       help="smaller images, fewer settings and repeats: every part together "
                            "in under 3 minutes on a 2-core software rasteriser")
    bench.add_argument("--out", type=Path, default=DEFAULT_OUT,
                       help=f"output folder (default: {DEFAULT_OUT}/)")
    bench.add_argument("--scan", type=Path, default=None,
                       help="vertex PLY of a real scan for trade and lod (default: "
                            "shared/models/igea.ply in ./shared, ../shared, the checkout's "
                            "../shared or $DOFSPLAT_SHARED; skipped with a note when absent)")
    bench.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from dofsplat.bench.common import log, require_matplotlib
    from dofsplat.bench.scenes import default_scan
    from dofsplat.errors import DofsplatError

    unknown = [p for p in args.parts if p not in PARTS]
    if unknown:
        raise DofsplatError(f"unknown benchmark part {unknown[0]!r}; the parts are "
                            f"{', '.join(PARTS)}")
    require_matplotlib()
    parts = [p for p in PARTS if p in args.parts] if args.parts else list(PARTS)
    start = time.perf_counter()
    for part in parts:
        module = importlib.import_module(f"dofsplat.bench.{part}")
        options = {"scan": args.scan or default_scan()} if part in SCAN_PARTS else {}
        module.main(quick=args.quick, out=args.out, **options)
    log(f"dofsplat bench: {', '.join(parts)} in {time.perf_counter() - start:.0f} s; "
        f"results in {args.out}/")
    return 0
