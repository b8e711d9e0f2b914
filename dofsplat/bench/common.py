"""What every benchmark shares (DESIGN §7): the machine it ran on, frame timing, the CoC a lens
gives a scene, and JSON output.

Timings are medians of repeated frames after one warm-up, each read back to ``ctx.finish()``
(:meth:`dofsplat.gl.renderer.Renderer.render` times one frame per call). They are compared as
ratios within one run, never against thresholds.
"""

import dataclasses
import datetime
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from dofsplat.errors import DofsplatError
from dofsplat.gl.renderer import Renderer
from dofsplat.jsonfile import json_ready, write_json_atomic
from dofsplat.scene import Scene
from dofsplat.scene.camera import max_coc_radius_px

T = TypeVar("T")

# --- the machine ---------------------------------------------------------------------------------


def cpu_model() -> str:
    """The CPU's marketing name: /proc/cpuinfo's "model name" (Linux), else platform's guess."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def source_version() -> dict[str, Any] | None:
    """The git commit of the dofsplat checkout that ran, and whether its tree had changes
    (None outside a git checkout, e.g. an installed wheel)."""
    repo = Path(__file__).resolve().parents[2]
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(repo), *args], capture_output=True,
                                  text=True, timeout=10, check=True).stdout.strip()

        return {"commit": git("rev-parse", "HEAD"),
                "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info(gl_renderer: str) -> dict[str, Any]:
    """Where a benchmark ran: GL renderer string, CPU, cores, library versions, date (UTC),
    and the source version."""
    import moderngl

    return {
        "gl_renderer": gl_renderer,
        "cpu": cpu_model(),
        "platform_processor": platform.processor(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "moderngl": moderngl.__version__,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "source": source_version(),
        # Other processes share the CPU with a software rasteriser: timings under load are noisy.
        "load_average": load_average(),
    }


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def require_matplotlib() -> None:
    """Fail before the work, not after it, when the charts cannot be drawn."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise DofsplatError(
            "dofsplat bench draws its charts with matplotlib, which is not installed; "
            "install it with: pip install 'dofsplat[bench]'"
        ) from None


# --- timing --------------------------------------------------------------------------------------


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall time in milliseconds."""
    start = time.perf_counter()
    result = fn()
    return result, 1e3 * (time.perf_counter() - start)


@dataclass
class FrameTiming:
    """A scene's frame time: the median of ``frames_ms`` (taken after one warm-up frame), or the
    warm-up frame itself when the point's time budget allowed no further frame."""

    frame_ms: float
    warmup_ms: float
    frames_ms: list[float]
    stats: dict[str, Any]
    image: np.ndarray = field(repr=False)

    @property
    def from_warmup(self) -> bool:
        return not self.frames_ms


def time_frames(renderer: Renderer, scene: Scene, repeats: int, budget_s: float, *,
                method: str | None = None, samples: int | None = None) -> FrameTiming:
    """One warm-up frame, then up to ``repeats`` timed frames while they fit in ``budget_s``
    (estimated from the warm-up), each through ``Renderer.render`` to ``ctx.finish()``.

    A frame slower than the whole budget is timed once, by its warm-up (its first-use costs,
    e.g. the shader JIT of a software rasteriser, are then a negligible share of it).
    """
    image = renderer.render(scene, method=method, samples=samples)
    warmup_ms = float(renderer.stats["frame_ms"])
    count = min(repeats, int(1e3 * budget_s / max(warmup_ms, 1e-3)))
    frames_ms = []
    for _ in range(count):
        image = renderer.render(scene, method=method, samples=samples)
        frames_ms.append(float(renderer.stats["frame_ms"]))
    frame_ms = statistics.median(frames_ms) if frames_ms else warmup_ms
    return FrameTiming(frame_ms, warmup_ms, frames_ms, dict(renderer.stats), image)


# --- lens ----------------------------------------------------------------------------------------


def coc_per_aperture(scene: Scene) -> float:
    """``eta * max |1/z - 1/P|`` over the surfel centres inside the view frustum: the largest
    CoC radius in pixels per unit of aperture radius, so that ``a = R / coc_per_aperture``
    gives a largest CoC of R pixels (DESIGN §1, R(z) = eta a |1/z - 1/P|)."""
    cam = scene.camera
    unit_aperture = dataclasses.replace(scene.lens, aperture_radius=1.0)
    return max_coc_radius_px((m.positions for m in scene.models), cam.view_matrix(), cam,
                             unit_aperture)


def aperture_for_coc(scene: Scene, coc_px: float) -> float:
    """The aperture radius that gives ``scene`` a largest CoC radius of ``coc_px`` pixels."""
    if coc_px == 0:
        return 0.0
    per_aperture = coc_per_aperture(scene)
    if per_aperture <= 0:
        raise DofsplatError("cannot blur this view: every visible surfel lies on the focus plane")
    return coc_px / per_aperture


# --- output --------------------------------------------------------------------------------------


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON, atomically (a crash never leaves half a file)."""
    return write_json_atomic(path, json_ready(data, "null"), make_parents=True)


def save_result(result: dict[str, Any], out_dir: Path, report: Callable[[dict], str],
                plot: Callable[[dict, Path], Path] | None) -> None:
    """Finish a benchmark: note the load average, write ``NAME[-MODE].json`` (the mode left out
    for "full"), print the report, draw the chart ``NAME[-MODE].png`` unless ``plot`` is None."""
    result["load_average_end"] = load_average()
    name, mode = result["benchmark"], result["mode"]
    stem = name if mode == "full" else f"{name}-{mode}"
    json_path = write_json(out_dir / f"{stem}.json", result)
    log(report(result))
    log(f"wrote {json_path}")
    if plot is not None:
        log(f"wrote {plot(result, out_dir / f'{stem}.png')}")


def machine_line(result: dict[str, Any]) -> str:
    """The report's first line: where it ran and how busy the machine was."""
    m = result["machine"]
    return (f"\nGL renderer: {m['gl_renderer']}; CPU: {m['cpu']} x {m['cores']}; load average "
            f"{m.get('load_average')} at the start, {result.get('load_average_end')} at the end")


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (charts are files; no display is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Lay ``fig`` out, write it to ``path`` (folders made as needed) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def log(message: str) -> None:
    """Progress on stdout, flushed (benchmarks run for minutes)."""
    print(message, flush=True)
