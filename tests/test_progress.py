"""Progress bars: on a terminal for work longer than the delay, never when quiet or piped."""

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios

import numpy as np
import pytest

from dofsplat import progress


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def bars_on(monkeypatch):
    """Bars on, no delay (every bar shows at once)."""
    monkeypatch.setattr(progress, "_state", {"quiet": False})
    monkeypatch.setattr(progress, "DELAY_S", 0.0)


def _stderr_of_work(stderr: io.StringIO) -> str:
    """What a bar of three steps writes to ``stderr`` (set here: pytest's capture resets
    sys.stderr between a fixture and its test)."""
    saved, sys.stderr = sys.stderr, stderr
    try:
        with progress.bar(3, "some work", unit="step") as bar:
            for _ in range(3):
                bar.update()
    finally:
        sys.stderr = saved
    return stderr.getvalue()


def test_a_bar_shows_on_a_terminal(bars_on):
    out = _stderr_of_work(FakeTerminal())
    assert "some work" in out and "/3" in out


def test_quiet_turns_the_bars_off(bars_on):
    progress.set_quiet()
    assert _stderr_of_work(FakeTerminal()) == ""
    progress.set_quiet(False)
    with progress.quiet():
        assert _stderr_of_work(FakeTerminal()) == ""
    assert "some work" in _stderr_of_work(FakeTerminal())  # quiet() restores what was before


def test_no_bar_when_stderr_is_not_a_terminal(bars_on):
    assert _stderr_of_work(io.StringIO()) == ""


def test_short_work_shows_no_bar(bars_on, monkeypatch):
    monkeypatch.setattr(progress, "DELAY_S", 60.0)
    assert _stderr_of_work(FakeTerminal()) == ""


#: The CLI with the delay at 0, so that a tiny render shows its bars.
CLI_WITHOUT_DELAY = ("import sys; from dofsplat import progress; progress.DELAY_S = 0.0; "
                     "from dofsplat.cli import main; sys.exit(main(sys.argv[1:]))")
ACCUM = ["render", "--method", "accum", "--samples", "4", "--width", "32", "--height", "24"]


def _on_a_terminal(args: list[str], code: str = CLI_WITHOUT_DELAY) -> str:
    """stderr of the CLI run with a pseudo-terminal (100 columns) as its stderr."""
    parent, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen([sys.executable, "-c", code, *args],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=child)
    os.close(child)
    chunks = []
    while True:
        try:
            chunk = os.read(parent, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(parent)
    assert proc.wait(timeout=120) == 0, b"".join(chunks)
    return b"".join(chunks).decode(errors="replace")


def test_render_shows_the_accum_bar_on_a_terminal_unless_quiet(tmp_path):
    out = ["-o", str(tmp_path / "a.png")]
    assert "accum lens samples" in _on_a_terminal([*ACCUM, *out])
    assert "accum lens samples" not in _on_a_terminal([*ACCUM, *out, "--quiet"])


def test_render_shows_no_bar_for_short_work_or_when_piped(tmp_path):
    # A delay longer than the work (the default, 2 s, would depend on the machine's load).
    long_delay = CLI_WITHOUT_DELAY.replace("DELAY_S = 0.0", "DELAY_S = 600.0")
    assert "accum lens samples" not in _on_a_terminal([*ACCUM, "-o", str(tmp_path / "a.png")],
                                                      long_delay)
    piped = subprocess.run([sys.executable, "-c", CLI_WITHOUT_DELAY, *ACCUM, "-o",
                            str(tmp_path / "b.png")], capture_output=True, text=True,
                           timeout=120)
    assert piped.returncode == 0 and piped.stderr == ""


def test_convert_shows_the_area_weights_bar_unless_quiet(tmp_path):
    points = np.random.default_rng(0).uniform(size=(400, 3)) * [1.0, 1.0, 0.01]
    source = tmp_path / "points.ply"
    source.write_text("ply\nformat ascii 1.0\nelement vertex 400\nproperty float x\n"
                      "property float y\nproperty float z\nend_header\n"
                      + "".join(f"{x} {y} {z}\n" for x, y, z in points))
    convert = ["convert", str(source), "-o", str(tmp_path / "surfels.ply")]
    assert "area weights of 400 surfels" in _on_a_terminal(convert)
    assert _on_a_terminal([*convert, "--quiet"]) == ""


BATCH = """
scene = "scene.toml"
frames = 2
output = "out/f_#.png"
[settings]
width = 32
height = 24
method = "accum"
samples = 4
"""


def test_batch_shows_its_bar_of_frames_only_and_nothing_when_quiet(tmp_path):
    (tmp_path / "scene.toml").write_text(
        "[lens]\naperture_radius = 0.05\nfocus_distance = 2.0\n[[model]]\nshape = 'sphere'\n"
        "spacing = 0.05\ntranslate = [0.0, 0.0, -2.0]\n")
    (tmp_path / "spec.toml").write_text(BATCH)
    shown = _on_a_terminal(["batch", str(tmp_path / "spec.toml")])
    assert "2/2" in shown and "frame" in shown
    assert "accum lens samples" not in shown and "area weights" not in shown
    assert _on_a_terminal(["batch", str(tmp_path / "spec.toml"), "--force", "--quiet"]) == ""
