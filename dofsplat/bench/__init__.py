"""Benchmarks (DESIGN §7): ``dofsplat bench <name>`` writes JSON and charts; they are never
timed tests. Each benchmark lives in its own module, imported only when it runs, so that other
commands never import matplotlib."""

import argparse
from pathlib import Path

#: Where benchmarks write their results unless told otherwise.
DEFAULT_OUT = Path("bench-results")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``bench`` and its benchmarks to the CLI's subcommands."""
    bench = commands.add_parser("bench", help="run a benchmark (JSON and a chart, not a test)")
    benchmarks = bench.add_subparsers(dest="benchmark", required=True)

    lod = benchmarks.add_parser(
        "lod", help="frame time vs CoC radius with and without level of detail")
    lod.add_argument("--quick", action="store_true",
                     help="lower resolution, fewer CoC radii and repeats (a few minutes)")
    lod.add_argument("--out", type=Path, default=DEFAULT_OUT,
                     help=f"output folder (default: {DEFAULT_OUT}/)")
    lod.add_argument("--scan", type=Path, default=None,
                     help="vertex PLY of a real scan (default: shared/models/igea.ply "
                          "next to the repository, skipped when absent)")
    lod.set_defaults(run=_run_lod)


def _run_lod(args: argparse.Namespace) -> int:
    from dofsplat.bench import lod

    return lod.main(quick=args.quick, out=args.out, scan=args.scan or lod.DEFAULT_SCAN)
