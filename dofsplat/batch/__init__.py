"""Batch rendering: ``dofsplat batch SPEC.toml`` renders a scene with animated parameters (focus
distance, aperture, camera keyframes) to numbered frames and a manifest of each frame's stats.

The spec format is in :mod:`dofsplat.batch.spec` and docs/batch.md; running, resuming and the
worker processes in :mod:`dofsplat.batch.run`; the frames on a Ray cluster (``--executor ray``)
in :mod:`dofsplat.batch.ray_executor`. This module is what the CLI imports to register the
command: argparse and the scene's override flags (:mod:`dofsplat.scene.flags`) only, the rest
(Ray too) is imported when the command runs.
"""

import argparse
from typing import TYPE_CHECKING

from dofsplat.scene.flags import add_scene_overrides, scene_overrides

if TYPE_CHECKING:
    from dofsplat.batch.ray_executor import RayExecutor

#: Default ``--retries``: a frame survives two lost workers.
RAY_RETRIES = 2
#: ``--ship-scene``: how Ray workers get the scene's files (dofsplat.batch.ray_executor).
SHIP_MODES = ("path", "object-store")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``batch`` to the CLI's subcommands."""
    parser = commands.add_parser(
        "batch", help="render an animated sequence of frames from a batch spec",
        description="Render a scene with animated focus distance, aperture and camera to "
                    "numbered frames (PNG or EXR) and a manifest JSON. Finished frames are "
                    "skipped: a killed run resumes where it stopped.")
    parser.add_argument("spec", help="batch spec TOML (see docs/batch.md)")
    parser.add_argument("-j", "--jobs", type=int, default=1,
                        help="workers, each with its own GL context: local processes (default "
                             "1: render in this process), or Ray actors with --executor ray")
    parser.add_argument("-o", "--output",
                        help="frame file pattern, e.g. out/f_####.exr (default: the spec's)")
    parser.add_argument("--manifest", help="manifest JSON (default: the spec's, or manifest.json "
                        "beside the frames)")
    parser.add_argument("--force", action="store_true",
                        help="render every frame again, finished or not")
    parser.add_argument("--quiet", action="store_true", help="no progress bar of frames (the "
                        "frames' own bars, e.g. accum lens samples, are never shown in a batch)")
    cluster = parser.add_argument_group(
        "cluster", "--executor ray renders the frames on a Ray cluster (pip install "
        "'dofsplat[cluster]'); the driver still writes every frame and the manifest here")
    cluster.add_argument("--executor", choices=("local", "ray"), default="local",
                         help="local worker processes (default) or Ray actors")
    cluster.add_argument("--address", help="Ray cluster to join: its head's HOST:PORT, or auto "
                         "(default: start a local cluster for this run)")
    cluster.add_argument("--retries", type=int, help="times a frame whose Ray worker was lost "
                         f"is rendered again (default {RAY_RETRIES})")
    cluster.add_argument("--ship-scene", choices=SHIP_MODES,
                         help="how Ray workers get the scene and model files: by path (a "
                              "folder shared at the same path on every node; the default) or "
                              "through Ray's object store")
    group = parser.add_argument_group(
        "scene overrides", "fixed for every frame, over the spec's [settings]; SCENE replaces "
        "the spec's scene file")
    add_scene_overrides(group, "scene TOML in place of the spec's (default: the spec's own "
                        "scene)")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from dofsplat.batch.run import describe, run_batch

    summary = run_batch(args.spec, jobs=args.jobs, force=args.force, progress=not args.quiet,
                        scene=args.scene, overrides=scene_overrides(args),
                        output=args.output, manifest=args.manifest, executor=_executor(args))
    print(describe(summary))
    return 0


def _executor(args: argparse.Namespace) -> "RayExecutor | None":
    """The Ray executor for ``--executor ray`` (checked before anything runs), else None."""
    from dofsplat.errors import DofsplatError

    ray_only = {"--address": args.address, "--retries": args.retries,
                "--ship-scene": args.ship_scene}
    if args.executor == "local":
        given = [name for name, value in ray_only.items() if value is not None]
        if given:
            raise DofsplatError(f"{given[0]} applies to --executor ray only")
        return None
    from dofsplat.batch.ray_executor import RayExecutor

    return RayExecutor(address=args.address,
                       retries=RAY_RETRIES if args.retries is None else args.retries,
                       ship_scene=args.ship_scene or SHIP_MODES[0])
