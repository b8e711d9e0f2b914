"""The ``dofsplat`` command line. Every error is one line on stderr and a non-zero exit;
``--debug`` shows the traceback instead."""

import argparse
import re
import sys
import warnings
from typing import NoReturn

from dofsplat.errors import DofsplatError, DofsplatWarning
from dofsplat.jsonfile import write_json_atomic
from dofsplat.scene.flags import add_scene_overrides, load_with_overrides
from dofsplat.viewer.overlays import COMPARISONS, OVERLAYS  # NumPy only: no window code

EXIT_ERROR = 1
#: A command line argparse cannot parse (its own convention).
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: Arguments that are values, not options, though they start with '-': argparse's own pattern
#: takes only -1 and -1.5, so "--focus-distance -inf" (or -1e3) would read as a missing value.
NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)(e[-+]?\d+)?|inf|infinity|nan)$",
                             re.IGNORECASE)
DEFAULT_OUTPUT = "render.png"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors like every other error of the command (``--help`` as
    argparse writes it), and negative numbers such as ``-inf`` taken as values."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        print(f"dofsplat: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def check_render_outputs(args: argparse.Namespace) -> None:
    """The image and the stats file can be written, and are not the same file."""
    from dofsplat.image_io import check_output_path
    from dofsplat.output_paths import check_distinct, check_writable

    check_output_path(args.output)
    if args.stats is not None:
        check_writable(args.stats)
    check_distinct({"-o": args.output, "--stats": args.stats})


def cmd_render(args: argparse.Namespace) -> int:
    from dofsplat import progress
    from dofsplat.gl.renderer import Renderer
    from dofsplat.image_io import write_image

    progress.set_quiet(args.quiet)
    check_render_outputs(args)
    if args.repeat is not None and args.repeat < 1:
        raise DofsplatError(f"--repeat must be >= 1 (got {args.repeat})")
    scene = load_with_overrides(args)
    renderer = Renderer()
    image = renderer.render(scene, repeat=args.repeat or 0)
    output = write_image(args.output, image)
    if args.stats is not None:
        write_json_atomic(args.stats, {**renderer.stats, "scene": str(scene.path or "")})
    print(f"wrote {output} ({renderer.stats['width']}x{renderer.stats['height']}, "
          f"{renderer.stats['method']}, {renderer.stats['frame_ms']:.1f} ms)")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from dofsplat.viewer.command import run_viewer  # glfw, PyOpenGL, imgui-bundle: only here

    return run_viewer(args)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="dofsplat", description="EWA surface splatting with depth of field.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", required=True)

    render = commands.add_parser("render", help="render a scene to an image")
    add_scene_overrides(render)
    render.add_argument("-o", "--output", default=DEFAULT_OUTPUT,
                        help=f"OUT.png or OUT.exr (default: {DEFAULT_OUTPUT})")
    render.add_argument("--repeat", type=int,
                        help="time N frames after one warm-up (frame_ms = their median; "
                             "default: one frame, timed cold)")
    render.add_argument("--stats", help="write frame statistics to this JSON file")
    render.add_argument("--quiet", action="store_true",
                        help="no progress bars (shown on a terminal for work over 2 s)")
    render.set_defaults(run=cmd_render)

    view = commands.add_parser(
        "view", help="open the interactive viewer (a window: needs a display)",
        description="Interactive viewer: lens and render sliders, orbit camera, click to "
                    "focus, focus overlays, comparison with accum, keyframes for batch. SCENE "
                    "may be a batch spec (its first keyframe is shown). Needs a display (under "
                    "Xvfb: xvfb-run -a dofsplat view).")
    add_scene_overrides(view)
    view.add_argument("--frames", type=int,
                      help="render N frames in the window, then exit (non-interactive)")
    view.add_argument("--screenshot",
                      help="with --frames: save the window (panel included) as PNG or EXR")
    view.add_argument("--no-vsync", action="store_true", help="start with vsync off")
    view.add_argument("--save-prefix", default="dofsplat-view",
                      help="files the keys save: PREFIX-NNN.png/.exr/.toml "
                           "(default: dofsplat-view)")
    view.add_argument("--overlay", choices=OVERLAYS, default="none",
                      help="start with an overlay: the CoC map or focus peaking (key O)")
    view.add_argument("--compare", choices=COMPARISONS,
                      help="start in the comparison mode: fast | accum split screen, or their "
                           "difference heat map (keys C, H)")
    view.set_defaults(run=cmd_view)

    from dofsplat.batch import register as register_batch  # argparse only: no tqdm, no GL
    from dofsplat.bench import register as register_benchmarks  # argparse only: no matplotlib
    from dofsplat.cache import register as register_cache
    from dofsplat.io.convert import register as register_convert  # argparse only: no trimesh

    register_convert(commands)
    register_batch(commands)
    register_benchmarks(commands)
    register_cache(commands)
    for command in commands.choices.values():  # --debug after the command too
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
    return parser


def one_line_warnings(show_other):
    """A ``warnings.showwarning`` that prints DofsplatWarnings as one line like the errors and
    passes any other warning to ``show_other``."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        if issubclass(category, DofsplatWarning):
            print(f"dofsplat: warning: {message}", file=sys.stderr)
        else:
            show_other(message, category, filename, lineno, file, line)

    return show


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = one_line_warnings(warnings.showwarning)
            return args.run(args)
    except KeyboardInterrupt:
        print("dofsplat: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:
        if args.debug:
            raise
        message = str(err) if isinstance(err, DofsplatError) else f"{type(err).__name__}: {err}"
        print(f"dofsplat: error: {' '.join(message.split())}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
