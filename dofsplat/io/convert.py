"""``dofsplat convert IN -o OUT.ply``: a mesh or point cloud to a surfel PLY file, or a
Gaussian-splat capture to another capture format.

The output is the surfel PLY that ``dofsplat.surfels.ply`` reads back unchanged (positions,
normals, linear colours, alpha, radii, area weights), written atomically. A capture (3DGS or 2DGS
PLY, ``.splat``) converts only to a capture (``dofsplat.captures.files.write_capture``: a
``.splat`` output is a ``.splat``, a ``.ply`` one keeps the capture's PLY layout, "3dgs" for a
``.splat`` source): surfels carry no opacity model a capture could be turned into, and a
capture's anisotropic 3D Gaussians are no surfels. Importing this module
costs nothing beyond argparse: the readers are imported when the command runs.
"""

import argparse
import time
from pathlib import Path

from dofsplat.errors import DofsplatError


def convert(source: str | Path, output: str | Path, *, samples: int | None = None,
            sampling: str | None = None, seed: int = 0, binary: bool = True) -> dict:
    """Read ``source`` with :func:`dofsplat.io.read_model`, write ``output`` (a surfel PLY);
    a capture source is read and written as a capture (module docstring). Returns a summary:
    surfels (or splats), kind, seconds (reading and estimation; the write excluded)."""
    from dofsplat.captures.files import CAPTURE_SUFFIXES, read_capture, write_capture
    from dofsplat.io import model_kind, read_model
    from dofsplat.output_paths import check_writable
    from dofsplat.surfels.ply import write_surfel_ply

    source, output = Path(source), Path(output)
    kind = model_kind(source) if source.is_file() else None
    allowed = CAPTURE_SUFFIXES if kind == "capture" else (".ply",)
    if output.suffix.lower() not in allowed:
        what = "a capture converts to a .ply or .splat capture" if kind == "capture" else \
            "the output must be a .ply file"
        raise DofsplatError(f"{output}: {what} (got '{output.suffix}')")
    check_writable(output)
    if output.exists() and source.exists() and output.resolve() == source.resolve():
        raise DofsplatError(f"{output}: is the input file; give another output name")
    start = time.perf_counter()
    if kind == "capture":
        if samples is not None or sampling is not None or not binary:
            raise DofsplatError(f"{source}: --samples, --sampling and --ascii apply to surfel "
                                "outputs only; this file is a capture")
        capture = read_capture(source)
        seconds = time.perf_counter() - start
        write_capture(output, capture)
        return {"surfels": len(capture), "kind": kind, "seconds": seconds}
    surfels = read_model(source, samples=samples, sampling=sampling, seed=seed)
    seconds = time.perf_counter() - start
    write_surfel_ply(output, surfels, binary=binary)
    return {"surfels": len(surfels), "kind": kind, "seconds": seconds}


def cmd_convert(args: argparse.Namespace) -> int:
    from dofsplat import progress

    progress.set_quiet(args.quiet)
    summary = convert(args.input, args.output, samples=args.samples, sampling=args.sampling,
                      seed=args.seed, binary=not args.ascii)
    kind = {"mesh": "mesh", "points": "point cloud", "surfels": "surfel PLY",
            "capture": "capture"}[summary["kind"]]
    unit = "splats" if summary["kind"] == "capture" else "surfels"
    print(f"wrote {args.output} ({summary['surfels']} {unit} from a {kind} file, "
          f"{summary['seconds']:.2f} s)")
    return 0


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``convert`` to the CLI's subcommands."""
    from dofsplat.io import MESH_SAMPLINGS, SUFFIXES

    parser = commands.add_parser(
        "convert", help="turn a mesh or point cloud into a surfel PLY (a capture into another "
                        "capture format)",
        description="Turn a mesh (OBJ, PLY with faces or triangle strips, STL, OFF, glTF) or a "
                    "point cloud (PLY, PCD) into a surfel PLY: positions, normals, colours, "
                    "radii and area weights; or a Gaussian-splat capture (3DGS/2DGS PLY, "
                    ".splat) into a .ply or .splat capture. Input extensions: "
                    f"{' '.join(SUFFIXES)}.")
    parser.add_argument("input", help="mesh or point cloud file")
    parser.add_argument("-o", "--output", required=True,
                        help="OUT.ply, or for a capture OUT.ply or OUT.splat (written atomically)")
    parser.add_argument("--samples", type=_positive_int,
                        help="meshes: surfels to sample (default: the vertex count, >= 20000)")
    parser.add_argument("--sampling", choices=MESH_SAMPLINGS,
                        help="meshes: even area-uniform samples (default) or one per vertex")
    parser.add_argument("--seed", type=_natural, default=0, help="meshes: sampling seed (>= 0)")
    parser.add_argument("--ascii", action="store_true", help="write ASCII PLY (default binary)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars (shown on a terminal for work over 2 s)")
    parser.set_defaults(run=cmd_convert)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (got {value})")
    return value


def _natural(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {value})")
    return value
