"""Batch rendering: ``dofsplat batch SPEC.toml`` renders a scene with animated parameters (focus
distance, aperture, camera keyframes) to numbered frames and a manifest of each frame's stats.

The spec format is in :mod:`dofsplat.batch.spec` and the README; running, resuming and the
worker processes in :mod:`dofsplat.batch.run`. This module is what the CLI imports to register
the command: argparse only, the rest is imported when the command runs.
"""

import argparse


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Add ``batch`` to the CLI's subcommands."""
    from dofsplat.cli import add_scene_overrides

    parser = commands.add_parser(
        "batch", help="render an animated sequence of frames from a batch spec",
        description="Render a scene with animated focus distance, aperture and camera to "
                    "numbered frames (PNG or EXR) and a manifest JSON. Finished frames are "
                    "skipped: a killed run resumes where it stopped.")
    parser.add_argument("spec", help="batch spec TOML (see the README, 'Batch rendering')")
    parser.add_argument("-j", "--jobs", type=int, default=1,
                        help="worker processes, each with its own GL context (default 1: "
                             "render in this process)")
    parser.add_argument("-o", "--output",
                        help="frame file pattern, e.g. out/f_####.exr (default: the spec's)")
    parser.add_argument("--manifest", help="manifest JSON (default: the spec's, or manifest.json "
                        "beside the frames)")
    parser.add_argument("--force", action="store_true",
                        help="render every frame again, finished or not")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    group = parser.add_argument_group(
        "scene overrides", "fixed for every frame, over the spec's [settings]; SCENE replaces "
        "the spec's scene file")
    add_scene_overrides(group)
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from dofsplat.batch.run import describe, run_batch
    from dofsplat.cli import scene_overrides

    summary = run_batch(args.spec, jobs=args.jobs, force=args.force, progress=not args.quiet,
                        scene=args.scene, overrides=scene_overrides(args),
                        output=args.output, manifest=args.manifest)
    print(describe(summary))
    return 0
