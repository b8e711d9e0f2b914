"""The interactive viewer (``dofsplat view``) in a real window under X (Xvfb where there is no
display): slider values, simulated clicks and drags through the viewer's own handlers, keys,
resize, and the framebuffer read back; plus the TOML writer, the camera controls and the
command line (non-interactive screenshot mode, the one-line error without a display).

The window lives in a child process: a GLX context cannot be made current on a thread that holds
the EGL context of the other tests' headless renderer (libglvnd), so the tests talk to the
viewer through a pipe (``RemoteViewer``), calling the same methods a user's input reaches.
"""

import math
import multiprocessing
import os
import select
import shutil
import subprocess
import sys
import tomllib
import traceback
from pathlib import Path

import numpy as np
import pytest

from dofsplat.colour import linear_to_srgb
from dofsplat.image_io import read_image
from dofsplat.scene.camera import Camera
from dofsplat.scene.config import apply_overrides, load_scene
from dofsplat.viewer import toml_writer
from dofsplat.viewer.controls import OrbitCamera
from dofsplat.viewer.panel import PANEL_WIDTH, aperture_radius, f_number, focal_length

W, H = 240, 180
NEAR, FAR = 1.5, 4.0
# A checkered card at depth NEAR over the left half of the image, a checkered wall at depth FAR
# behind the right half; with a = 0.06 the defocused one has a CoC radius of about 6 px.
SCENE = f"""
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, -1.0]
fov_y = 40.0
width = {W}
height = {H}

[lens]
aperture_radius = 0.06
focus_distance = {NEAR}

[render]
background = [0.2, 0.2, 0.25]

[[model]]
name = "near card"
shape = "plane"
size = [1.6, 1.4]
spacing = 0.01
pattern = "checker"
pattern_scale = 0.05
color = [0.9, 0.85, 0.8]
color2 = [0.05, 0.05, 0.1]
rotate_deg = [90.0, 0.0, 0.0]
translate = [-0.8, 0.0, -{NEAR}]

[[model]]
name = "far wall"
shape = "plane"
size = [4.0, 3.2]
spacing = 0.03
pattern = "checker"
pattern_scale = 0.133
color = [0.85, 0.9, 0.8]
color2 = [0.1, 0.05, 0.05]
rotate_deg = [90.0, 0.0, 0.0]
translate = [0.0, 0.0, -{FAR}]
"""

# glfw constants (the test process never imports glfw's window code)
PRESS, RELEASE = 1, 0
LEFT, RIGHT = 0, 1
KEY_P, KEY_T, KEY_R, KEY_V, KEY_W, KEY_F1 = 80, 84, 82, 86, 87, 290
MOD_SHIFT = 1
TIMEOUT_S = 120


# --- a display ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def display():
    """$DISPLAY, or a private Xvfb for this module where there is none (skip without Xvfb)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no DISPLAY and no Xvfb binary to make one (apt-get install xvfb; "
                    ".ci/run installs it)")
    read_end, write_end = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_end), "-screen", "0", "1280x1024x24",
                             "-nolisten", "tcp"], pass_fds=(write_end,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_end)
    number = b""
    while not number.endswith(b"\n"):
        ready, _, _ = select.select([read_end], [], [], 20.0)
        chunk = os.read(read_end, 16) if ready else b""
        if not chunk:
            proc.kill()
            pytest.fail("Xvfb did not start")
        number += chunk
    os.close(read_end)
    os.environ["DISPLAY"] = f":{number.decode().strip()}"
    try:
        yield os.environ["DISPLAY"]
    finally:
        del os.environ["DISPLAY"]
        proc.terminate()
        proc.wait(10)


# --- the viewer in a child process ---------------------------------------------------------


def _resolve(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _host(conn, scene_path: str, save_prefix: str) -> None:
    """Child process: one Viewer, driven by (op, name, args, kwargs) messages."""
    import glfw

    from dofsplat.viewer.app import Viewer

    try:
        viewer = Viewer(load_scene(scene_path), vsync=False, save_prefix=save_prefix)
    except BaseException:
        conn.send(("error", traceback.format_exc()))
        return

    def resize(width: int, height: int) -> tuple[int, int]:
        glfw.set_window_size(viewer.window, width, height)
        for _ in range(50):
            viewer.step()
            if tuple(glfw.get_framebuffer_size(viewer.window)) == (width, height):
                break
        return tuple(glfw.get_framebuffer_size(viewer.window))

    helpers = {
        "reference_accum": lambda samples: viewer.renderer.render(
            viewer.view_scene(), method="accum", samples=samples),
        "resize": resize,
        "framebuffer_size": lambda: tuple(glfw.get_framebuffer_size(viewer.window)),
    }
    conn.send(("ok", None))
    while True:
        op, name, args, kwargs = conn.recv()
        try:
            if op == "close":
                viewer.close()
                conn.send(("ok", None))
                return
            if op == "helper":
                result = helpers[name](*args, **kwargs)
            elif op == "call":
                result = _resolve(viewer, name)(*args, **kwargs)
            else:
                result = _resolve(viewer, name)
            conn.send(("ok", result))
        except BaseException:
            conn.send(("error", traceback.format_exc()))


class RemoteViewer:
    def __init__(self, scene_path: Path, save_prefix: Path) -> None:
        mp = multiprocessing.get_context("spawn")
        self.conn, child = mp.Pipe()
        self.proc = mp.Process(target=_host, args=(child, str(scene_path), str(save_prefix)),
                               daemon=True)
        self.proc.start()
        child.close()
        self._answer()

    def _answer(self):
        if not self.conn.poll(TIMEOUT_S):
            raise TimeoutError("the viewer process did not answer")
        status, value = self.conn.recv()
        if status != "ok":
            raise AssertionError(f"in the viewer process:\n{value}")
        return value

    def call(self, name: str, *args, **kwargs):
        self.conn.send(("call", name, args, kwargs))
        return self._answer()

    def get(self, name: str):
        self.conn.send(("get", name, (), {}))
        return self._answer()

    def helper(self, name: str, *args, **kwargs):
        self.conn.send(("helper", name, args, kwargs))
        return self._answer()

    def close(self) -> None:
        try:
            self.conn.send(("close", "", (), {}))
            self._answer()
        finally:
            self.proc.join(20)
            if self.proc.is_alive():
                self.proc.kill()

    # what a user does
    def frame(self) -> np.ndarray:
        """One frame; the window read back (H, W, 3) uint8."""
        return self.call("step", capture=True)

    def image_part(self, pixels: np.ndarray) -> np.ndarray:
        return pixels[:, self.get("panel_width_px"):]

    def click(self, x: float, y: float, button: int = LEFT, mods: int = 0) -> None:
        self.call("on_cursor_pos", None, x, y)
        self.call("on_mouse_button", None, button, PRESS, mods)
        self.call("on_mouse_button", None, button, RELEASE, mods)

    def drag(self, start, end, button: int = LEFT, steps: int = 4) -> None:
        self.call("on_cursor_pos", None, *start)
        self.call("on_mouse_button", None, button, PRESS, 0)
        for t in np.linspace(0, 1, steps + 1)[1:]:
            self.call("on_cursor_pos", None, start[0] + t * (end[0] - start[0]),
                      start[1] + t * (end[1] - start[1]))
        self.call("on_mouse_button", None, button, RELEASE, 0)

    def key(self, key: int, mods: int = 0) -> None:
        self.call("on_key", None, key, 0, PRESS, mods)
        self.call("on_key", None, key, 0, RELEASE, mods)


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("viewer") / "cards.toml"
    path.write_text(SCENE)
    return path


@pytest.fixture(scope="module")
def viewer(display, scene_path):
    remote = RemoteViewer(scene_path, scene_path.parent / "shot")
    try:
        remote.frame()
        yield remote
    finally:
        remote.close()


@pytest.fixture
def home(viewer):
    """Each test starts from the scene's camera and lens, panel shown, splat method."""
    viewer.call("reset_camera")
    viewer.call("apply", method="splat", aperture_radius=0.06, focus_distance=NEAR, layers=None)
    if not viewer.get("show_panel"):
        viewer.key(KEY_F1)
    return viewer


def _sharpness(rgb: np.ndarray) -> float:
    """Mean absolute horizontal and vertical difference of the luminance (0..255 values)."""
    y = rgb.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    return float(np.abs(np.diff(y, axis=0)).mean() + np.abs(np.diff(y, axis=1)).mean())


def _halves(image: np.ndarray) -> tuple[float, float]:
    """Sharpness of the card's half (left) and the wall's half (right), away from the edge."""
    h, w = image.shape[:2]
    left = image[10:h - 10, 10:w // 2 - 20]
    right = image[10:h - 10, w // 2 + 20:w - 10]
    return _sharpness(left), _sharpness(right)


def _window_point(viewer, ix: int, iy: int) -> tuple[float, float]:
    """Window coordinates of image pixel (ix, iy) (Xvfb: framebuffer = window pixels)."""
    return viewer.get("panel_width_px") + ix + 0.5, iy + 0.5


# --- in the window -------------------------------------------------------------------------


def test_window_shows_image_beside_panel(home):
    pixels = home.frame()
    panel = home.get("panel_width_px")
    assert panel == PANEL_WIDTH
    assert pixels.shape == (H, W + panel, 3)
    stats = home.get("stats")
    assert (stats["width"], stats["height"]) == (W, H)
    assert stats["splats"] > 1000 and stats["max_coc_px"] > 3.0
    assert home.get("renderer.gl_renderer")
    # The framebuffer's image part is the renderer's image, sRGB-encoded as a PNG would be.
    expected = np.round(linear_to_srgb(home.get("image")[..., :3]) * 255)
    assert np.abs(home.image_part(pixels).astype(np.float64) - expected).max() <= 1.0
    # The panel is drawn: widgets in several colours, and light text.
    assert len(np.unique(pixels[:, :panel].reshape(-1, 3), axis=0)) >= 5
    assert (pixels[:, :panel].min(axis=2) > 200).sum() > 300
    # F1 hides it: the image takes the whole window.
    home.key(KEY_F1)
    pixels = home.frame()
    assert home.get("panel_width_px") == 0 and home.get("stats")["width"] == W + panel
    home.key(KEY_F1)
    home.frame()
    assert home.get("stats")["width"] == W


def test_focus_slider_moves_the_sharp_region(home, scene_path, renderer):
    home.call("apply", focus_distance=NEAR)
    near_left, near_right = _halves(home.image_part(home.frame()))
    home.call("apply", focus_distance=FAR)
    far_left, far_right = _halves(home.image_part(home.frame()))
    # Rendered on the window's context after ImGui frames, the image is the headless one.
    headless = renderer.render(apply_overrides(load_scene(scene_path), focus_distance=FAR))
    assert np.abs(home.get("image") - headless).max() < 1e-3
    assert near_left > 1.5 * near_right  # focused on the card: card sharp, wall blurred
    assert far_right > 1.5 * far_left  # focused on the wall: the other way round
    assert near_left > 1.5 * far_left and far_right > 1.5 * near_right
    # A pinhole (aperture slider at 0) makes both sharp.
    home.call("apply", aperture_radius=0.0)
    pin_left, pin_right = _halves(home.image_part(home.frame()))
    assert pin_left >= 0.95 * near_left and pin_right >= 0.95 * far_right


def test_click_to_focus_picks_the_clicked_depth(home):
    home.call("apply", focus_distance=2.5)
    home.click(*_window_point(home, W // 4, H // 2))  # on the card
    assert home.get("scene.lens.focus_distance") == pytest.approx(NEAR, rel=0.01)
    left, right = _halves(home.image_part(home.frame()))
    assert left > 1.5 * right
    home.click(*_window_point(home, 3 * W // 4, H // 3))  # on the wall
    assert home.get("scene.lens.focus_distance") == pytest.approx(FAR, rel=0.01)
    left, right = _halves(home.image_part(home.frame()))
    assert right > 1.5 * left
    # A click on the panel (its statistics text) is the panel's, not a focus pick.
    home.click(PANEL_WIDTH / 2, 40)
    home.frame()
    home.frame()
    assert home.get("scene.lens.focus_distance") == pytest.approx(FAR, rel=0.01)


def test_mouse_orbit_pan_zoom_and_fly_move_the_camera(home):
    start = home.call("camera")
    centre = _window_point(home, W // 2, H // 2)
    home.drag(centre, (centre[0] + 40, centre[1]))  # a drag orbits: no focus pick
    orbited = home.call("camera")
    assert orbited.look_at == pytest.approx(start.look_at)
    assert orbited.position != pytest.approx(start.position)
    assert np.linalg.norm(np.subtract(orbited.position, orbited.look_at)) == pytest.approx(1.0)
    assert home.get("scene.lens.focus_distance") == pytest.approx(NEAR)
    before = home.image_part(home.frame())
    home.drag(centre, (centre[0] - 30, centre[1] + 20), button=RIGHT)  # pan
    panned = home.call("camera")
    assert panned.look_at != pytest.approx(orbited.look_at)
    assert np.abs(home.image_part(home.frame()).astype(int) - before).mean() > 2.0
    home.call("on_cursor_pos", None, *centre)
    home.call("on_scroll", None, 0.0, 2.0)  # zoom in
    zoomed = home.call("camera")
    assert np.linalg.norm(np.subtract(zoomed.position, zoomed.look_at)) < 0.8
    home.call("on_key", None, KEY_W, 0, PRESS, 0)  # fly forward while W is held
    home.frame()
    home.frame()
    home.call("on_key", None, KEY_W, 0, RELEASE, 0)
    flown = home.call("camera")
    forward = np.subtract(zoomed.look_at, zoomed.position)
    assert np.dot(np.subtract(flown.position, zoomed.position), forward) > 0
    home.key(KEY_R)  # reset
    assert home.call("camera") == start


def test_accum_converges_progressively_to_the_ground_truth(home):
    samples = 6
    home.call("apply", method="accum", samples=samples)
    counts = []
    for _ in range(samples + 2):
        pixels = home.frame()
        counts.append(home.get("accum_count"))
    assert counts == [1, 2, 3, 4, 5, 6, 6, 6]  # one lens sample a frame, then still
    reference = home.helper("reference_accum", samples)
    assert np.abs(home.get("image") - reference).max() < 1e-5
    expected = np.round(linear_to_srgb(reference[..., :3]) * 255)
    assert np.abs(home.image_part(pixels).astype(np.float64) - expected).max() <= 1.0
    home.call("apply", focus_distance=FAR)  # a change starts over
    home.frame()
    assert home.get("accum_count") == 1


def test_keys_save_image_and_scene_that_loads_back(home, scene_path):
    home.drag(_window_point(home, W // 2, H // 2), _window_point(home, W // 2 + 25, H // 2 + 10))
    home.click(*_window_point(home, 3 * W // 4, H // 2))
    home.frame()
    home.key(KEY_P)
    home.key(KEY_P, MOD_SHIFT)
    home.key(KEY_T)
    folder = scene_path.parent
    png, exr, toml = (folder / f"shot-001.{ext}" for ext in ("png", "exr", "toml"))
    assert read_image(png).shape == (H, W, 3)
    assert np.abs(read_image(exr) - home.get("image")).max() < 1e-6
    loaded = load_scene(toml)
    assert loaded.camera == home.call("camera")
    assert loaded.lens == home.get("scene.lens")
    assert loaded.render == home.get("scene.render")
    assert [m.name for m in loaded.models] == ["near card", "far wall"]
    home.key(KEY_T)
    assert (folder / "shot-002.toml").is_file()  # never overwrites


def test_vsync_toggle_and_resize(home):
    vsync = home.get("vsync")
    home.key(KEY_V)
    assert home.get("vsync") is (not vsync)
    home.key(KEY_V)
    assert home.helper("resize", PANEL_WIDTH + 160, 120) == (PANEL_WIDTH + 160, 120)
    pixels = home.frame()
    assert pixels.shape == (120, PANEL_WIDTH + 160, 3)
    assert (home.get("stats")["width"], home.get("stats")["height"]) == (160, 120)
    assert home.helper("resize", PANEL_WIDTH + W, H) == (PANEL_WIDTH + W, H)
    home.frame()


# --- the command line ----------------------------------------------------------------------


def _dofsplat(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "dofsplat.cli", *args], capture_output=True,
                          text=True, env=env, timeout=timeout)


def test_cli_frames_screenshot_saves_the_window(display, scene_path, tmp_path):
    out = tmp_path / "window.png"
    result = _dofsplat("view", str(scene_path), "--width", "200", "--height", "150",
                       "--focus-distance", str(FAR), "--frames", "2", "--screenshot", str(out))
    assert result.returncode == 0, result.stderr
    assert "start-up" in result.stdout
    pixels = read_image(out)
    assert pixels.shape == (150, PANEL_WIDTH + 200, 3)
    image = np.round(linear_to_srgb(pixels[:, PANEL_WIDTH:]) * 255)
    left, right = _halves(image)
    assert right > 1.5 * left  # --focus-distance reached the window's renderer


def test_cli_opens_a_batch_spec_at_its_first_keyframe(display, scene_path, tmp_path):
    from dofsplat.viewer.keyframes import write_spec

    base = load_scene(scene_path)
    first = apply_overrides(base, width=160, height=120, focus_distance=FAR)
    second = apply_overrides(base, width=160, height=120, focus_distance=NEAR)
    spec, _ = write_spec(tmp_path / "shots.toml", [first, second], scene_path, 4)
    out = tmp_path / "window.png"
    result = _dofsplat("view", str(spec), "--frames", "2", "--screenshot", str(out))
    assert result.returncode == 0, result.stderr
    pixels = read_image(out)
    assert pixels.shape == (120, PANEL_WIDTH + 160, 3)
    left, right = _halves(np.round(linear_to_srgb(pixels[:, PANEL_WIDTH:]) * 255))
    assert right > 1.5 * left  # keyframe 1 focuses on the wall


def test_cli_starts_with_an_overlay_and_the_comparison(display, scene_path, tmp_path):
    result = _dofsplat("view", str(scene_path), "--width", "160", "--height", "120",
                       "--method", "accum", "--samples", "3", "--compare", "heat",
                       "--overlay", "peaking", "--frames", "5")
    assert result.returncode == 0, result.stderr
    assert "PSNR fast vs accum (3/3 samples)" in result.stdout


def test_cli_without_display_says_how_to_get_one(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = _dofsplat("view", "--frames", "1", env=env, timeout=60)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "xvfb-run" in lines[0] and "dofsplat render" in lines[0]


def test_cli_screenshot_needs_frames():
    result = _dofsplat("view", "--screenshot", "x.png", timeout=60)
    assert result.returncode != 0 and "--frames" in result.stderr


# --- no window needed ------------------------------------------------------------------------


def test_toml_writer_values_round_trip():
    doc = {"camera": {"position": [0.1, -2.5e-7, 3.0], "width": 7, "fov_y": 1 / 3},
           "lens": {"focus_distance": math.inf, "kappa": 0.5},
           "render": {"shading": 'ph"o\\ng', "lod": False},
           "model": [{"name": "a b", "size": [1.0, 2.0]}, {"name": "é\n"}]}
    text = toml_writer.dumps(doc, header="a\nb")
    assert text.startswith("# a\n# b\n")
    assert tomllib.loads(text) == doc


def test_toml_writer_rebases_model_files(tmp_path):
    source = tmp_path / "scenes" / "s.toml"
    source.parent.mkdir()
    source.write_text('[[model]]\nfile = "models/a.ply"\n\n[[model]]\nshape = "sphere"\n')
    (tmp_path / "out").mkdir()
    from dofsplat.scene import Scene

    doc = toml_writer.scene_document(Scene(), source, tmp_path / "out" / "v.toml")
    assert doc["model"] == [{"file": "../scenes/models/a.ply"}, {"shape": "sphere"}]
    assert doc["lens"] == {"aperture_radius": 0.0, "focus_distance": math.inf, "kappa": 0.5}
    assert "layers" not in doc["render"] and "light" not in doc


def test_orbit_camera_motions():
    home = Camera(position=(1.0, 2.0, 3.0), look_at=(0.0, 0.5, 0.0), fov_y=50.0)
    cam = OrbitCamera(home)
    assert cam.camera(320, 240) == home  # untouched: exactly the scene's camera
    d0 = cam.distance
    cam.orbit(100, -40)
    c = cam.camera(320, 240)
    assert c.look_at == pytest.approx(home.look_at)
    assert np.linalg.norm(np.subtract(c.position, c.look_at)) == pytest.approx(d0)
    cam.pan(10, 0, 240)
    assert np.dot(np.subtract(cam.target, home.look_at), cam.forward) == pytest.approx(0.0)
    cam.zoom(1)
    assert cam.distance == pytest.approx(0.88 * d0)
    for _ in range(200):
        cam.orbit(0, 50)  # the pitch stops short of the pole
    assert abs(cam.forward @ cam.up) < math.cos(math.radians(0.5))
    cam.reset()
    assert cam.camera(320, 240) == home


def test_f_number_view_of_the_aperture():
    f = focal_length(40.0)
    assert f == pytest.approx(0.012 / math.tan(math.radians(20.0)))  # about 33 mm
    assert focal_length(40.0, 0.05) == 0.05
    assert f_number(aperture_radius(2.8, f), f) == pytest.approx(2.8)
    assert math.isinf(f_number(0.0, f))


# --- issue 16: interaction frames, focus overlays, comparison, keyframes, drop to open --------


def _upscaled(small: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest-texel upscale to (W, H), as the display draws an interaction frame."""
    rows = np.arange(size[1]) * small.shape[0] // size[1]
    cols = np.arange(size[0]) * small.shape[1] // size[0]
    return small[rows][:, cols]


def _srgb8(linear: np.ndarray) -> np.ndarray:
    return np.round(linear_to_srgb(np.asarray(linear)[..., :3]) * 255)


@pytest.mark.parametrize("level", range(1, 8))
def test_display_scales_every_interaction_level_by_the_nearest_texel(renderer, level):
    """The display's upscale is texel = floor(pixel * size / shown) from the top-left corner at
    every rung's scale, not only those that divide the window (0.35 does not): which rung a
    drag draws depends on the machine's speed, so each is checked here without a window."""
    from dofsplat.scene import Scene
    from dofsplat.viewer.display import ImageDisplay
    from dofsplat.viewer.interaction import LEVELS, level_scene

    ctx = renderer.ctx
    camera = level_scene(apply_overrides(Scene(), width=W, height=H), LEVELS[level]).camera
    w, h = camera.width, camera.height  # the size the viewer renders this rung at
    small = np.random.default_rng(level).random((h, w, 4)).astype(np.float32)
    origin = (7, 5)  # the image's lower-left corner, as the panel beside it offsets it
    fbo = ctx.simple_framebuffer((W + 20, H + 10), components=4)
    fbo.use()
    display = ImageDisplay(ctx)
    try:
        display.upload(small)
        display.draw(origin, (W, H))
        window = np.frombuffer(fbo.read(components=3), np.uint8).reshape(H + 10, W + 20, 3)
    finally:
        display.release()
        fbo.release()
    top = 10 - origin[1]  # rows above the image, once the bottom-up read-back is flipped
    part = window[::-1][top:top + H, origin[0]:origin[0] + W]
    assert np.abs(part.astype(np.float64) - _srgb8(_upscaled(small, (W, H)))).max() <= 1.0


def test_drag_shows_reduced_frames_then_the_full_image(home):
    centre = _window_point(home, W // 2, H // 2)
    home.call("on_cursor_pos", None, *centre)
    home.call("on_mouse_button", None, LEFT, PRESS, 0)
    for i in range(5):
        home.call("on_cursor_pos", None, centre[0] + 6 * (i + 1), centre[1])
        pixels = home.frame()
        shown = home.get("frames.interaction")
        assert shown is not None and shown["width"] < W and shown["height"] < H
        small = home.get("frames.shown")
        assert small.shape[:2] == (shown["height"], shown["width"])
        # The window shows the reduced frame scaled up to the image's size.
        expected = _srgb8(_upscaled(small, (W, H)))
        assert np.abs(home.image_part(pixels).astype(np.float64) - expected).max() <= 1.0
    home.call("on_mouse_button", None, LEFT, RELEASE, 0)  # the drag ends: the full image
    pixels = home.frame()
    assert home.get("frames.interaction") is None
    assert (home.get("stats")["width"], home.get("stats")["height"]) == (W, H)
    expected = _srgb8(home.get("image"))
    assert np.abs(home.image_part(pixels).astype(np.float64) - expected).max() <= 1.0


def test_input_between_frames_is_coalesced_into_one_render(home):
    centre = _window_point(home, W // 2, H // 2)
    home.call("on_cursor_pos", None, *centre)
    home.call("on_mouse_button", None, LEFT, PRESS, 0)
    home.call("on_cursor_pos", None, centre[0] + 5, centre[1])
    home.frame()
    renders = home.get("frames.renders")
    for i in range(30):  # a burst of events while the frame before was rendering
        home.call("on_cursor_pos", None, centre[0] + 5 + i, centre[1] + 0.5 * i)
    camera = home.call("camera")
    home.frame()
    assert home.get("frames.renders") == renders + 1  # one frame for the 30 events
    home.frame()  # the frame shown is already the last event's view: nothing to render
    assert home.get("frames.renders") == renders + 1
    assert home.call("camera") == camera
    home.call("on_mouse_button", None, LEFT, RELEASE, 0)
    home.frame()
    assert home.get("frames.renders") == renders + 2  # the full image


def test_overlays_match_the_numpy_coc(home):
    from dofsplat.scene.camera import coc_radius_px
    from dofsplat.viewer import overlays

    home.call("apply", focus_distance=NEAR)
    home.call("set_overlay", "coc")
    pixels = home.image_part(home.frame())
    depth, coc = home.call("depth_map"), home.call("coc_map")
    camera, lens = home.call("camera"), home.get("scene.lens")
    # The NumPy CoC of the same pixels: the thin lens at their depths, signed by the side.
    numpy_coc = np.where(depth < NEAR, 1.0, -1.0) * coc_radius_px(depth, camera, lens)
    covered = ~np.isnan(depth)
    assert covered.mean() > 0.95
    assert np.allclose(coc[covered], numpy_coc[covered], rtol=1e-9, atol=1e-9)
    # ... and at the depths the scene puts the card and the wall at.
    card, wall = coc[20:H - 20, 20:W // 2 - 30], coc[20:H - 20, W // 2 + 30:W - 20]
    assert np.abs(card).max() < 0.05
    wall_coc = camera.eta * lens.aperture_radius * (1 / FAR - 1 / NEAR)
    assert np.allclose(wall, wall_coc, rtol=2e-3)
    scale = home.get("coc_scale_px")
    expected = _srgb8(overlays.coc_colours(numpy_coc, scale))
    assert np.abs(pixels.astype(np.float64) - expected).max() <= 1.0
    # Focus peaking: the card (CoC under 1 px) tinted and outlined, the wall untouched.
    home.call("set_overlay", "peaking")
    pixels = home.image_part(home.frame())
    sharp = overlays.in_focus(numpy_coc, home.get("peaking_px"))
    assert sharp[20:H - 20, 20:W // 2 - 30].all() and not sharp[:, W // 2 + 30:].any()
    expected = _srgb8(overlays.peaking(home.get("image"), numpy_coc, home.get("peaking_px")))
    assert np.abs(pixels.astype(np.float64) - expected).max() <= 1.0
    outline = pixels[overlays.outline(sharp)]
    assert (outline == np.round(linear_to_srgb(overlays.PEAKING_COLOUR) * 255)).all()
    # Pulling focus (a slider held): the overlay follows live over the interaction frames,
    # from the same depth map (the camera has not moved).
    home.call("touch")
    home.call("apply", focus_distance=FAR)
    pixels = home.image_part(home.frame())
    shown = home.get("frames.shown")
    assert home.get("frames.interaction") is not None and shown.shape[1] < W
    lens = home.get("scene.lens")
    numpy_coc = np.where(depth < FAR, 1.0, -1.0) * coc_radius_px(depth, camera, lens)
    expected = _srgb8(overlays.peaking(_upscaled(shown, (W, H)), numpy_coc, 1.0))
    assert np.abs(pixels.astype(np.float64) - expected).max() <= 1.0
    assert overlays.in_focus(numpy_coc, 1.0)[20:H - 20, W // 2 + 30:W - 20].all()
    home.call("release")
    home.frame()
    home.call("set_overlay", "none")
    home.frame()


def test_depth_of_field_readout_is_the_thin_lens_formula(home):
    home.call("apply", focus_distance=2.0)
    near, far = home.call("depth_of_field")
    camera, lens, c = home.call("camera"), home.get("scene.lens"), home.get("peaking_px")
    hyperfocal = camera.eta * lens.aperture_radius / c  # where the CoC of infinity is c px
    p = lens.focus_distance
    assert near == pytest.approx(p * hyperfocal / (hyperfocal + p), rel=1e-12)
    assert far == pytest.approx(p * hyperfocal / (hyperfocal - p), rel=1e-12)


#: Rows at the top of the image under the comparison's labels.
LABEL_ROWS = 24


def test_comparison_psnr_is_that_of_the_two_saved_images(home, tmp_path):
    from dofsplat.bench.metrics import psnr
    from dofsplat.viewer import overlays

    samples = 4
    home.call("apply", samples=samples, focus_distance=NEAR)
    home.call("set_compare", True)
    for _ in range(samples + 2):
        pixels = home.image_part(home.frame())
    assert home.get("accum_count") == samples
    fast_path, truth_path = home.call("save_comparison", tmp_path / "cmp")
    fast, truth = read_image(fast_path), read_image(truth_path)
    assert home.get("frames.psnr") == pytest.approx(psnr(fast, truth), abs=1e-9)
    assert np.abs(truth - home.helper("reference_accum", samples)).max() < 1e-5
    assert 15.0 < home.get("frames.psnr") < 60.0  # the fast image differs, but not much
    # Below the labels (text over the top rows), the split screen and then the heat map.
    split = overlays.split(fast[..., :3], truth[..., :3], W // 2)
    assert np.abs(pixels[LABEL_ROWS:].astype(np.float64) - _srgb8(split)[LABEL_ROWS:]).max() <= 1
    assert (pixels[:LABEL_ROWS].min(axis=2) > 200).sum() > 30  # the labels' light text
    home.key(72)  # H: the heat map
    pixels = home.image_part(home.frame())
    heat = overlays.heat_colours(overlays.difference(fast, truth), home.get("heat_scale"))
    assert np.abs(pixels[LABEL_ROWS:].astype(np.float64) - _srgb8(heat)[LABEL_ROWS:]).max() <= 1
    home.key(72)
    home.call("set_compare", False)
    home.frame()


def test_keyframes_as_a_batch_spec_render_the_views_shown_and_load_back(home, scene_path,
                                                                        tmp_path):
    from dofsplat.batch.spec import load_spec

    home.call("apply", focus_distance=NEAR)
    home.frame()
    home.key(75)  # K
    home.drag(_window_point(home, W // 2, H // 2), _window_point(home, W // 2 + 30, H // 2 + 8))
    home.call("apply", focus_distance=FAR, aperture_radius=0.04)
    home.frame()
    home.key(75)
    views = [home.get("keyframes")[i] for i in range(2)]
    images = home.get("keyframe_images")
    between = 3
    spec_path = home.call("write_keyframes", tmp_path / "shots.toml", frames_between=between)
    spec = load_spec(spec_path)
    assert spec.frames == between + 1 and spec.scene_path == tmp_path / "shots-scene.toml"
    result = _dofsplat("batch", str(spec_path), "-o", str(tmp_path / "out" / "f_##.exr"),
                       "--quiet", timeout=300)
    assert result.returncode == 0, result.stderr
    for k, frame in enumerate((0, between)):
        rendered = read_image(tmp_path / "out" / f"f_{frame:02d}.exr")
        assert np.abs(rendered - images[k]).max() <= 1e-5, k
    # The frames between are a focus pull: neither keyframe's image.
    middle = read_image(tmp_path / "out" / "f_01.exr")
    assert min(np.abs(middle - images[0]).max(), np.abs(middle - images[1]).max()) > 1e-3
    # Loaded back (dropped on the window), the spec shows its first keyframe.
    home.call("on_drop", None, [str(spec_path)])
    home.frame()
    assert home.call("camera") == views[0].camera
    assert home.get("scene.lens") == views[0].lens
    assert len(home.get("keyframes")) == 2 and "keyframe 1 of 2" in home.get("message")
    assert np.abs(home.get("image") - images[0]).max() <= 1e-5
    home.call("on_drop", None, [str(scene_path)])  # back to the test scene
    home.frame()


def test_dropped_files_open_or_leave_a_one_line_message(home, scene_path, tmp_path):
    from dofsplat.surfels.ply import write_surfel_ply
    from dofsplat.surfels.shapes import make_shape

    camera = home.call("camera")
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                       b"end_header\n1\n")
    for bad in (broken, tmp_path / "missing.obj", scene_path.with_suffix(".xyz")):
        if bad.suffix == ".xyz":
            bad.write_text("1 2 3\n")
        home.call("on_drop", None, [str(bad)])
        message = home.get("message")
        assert bad.name in message and "\n" not in message, message
        pixels = home.frame()  # still running, on the same scene and view
        assert pixels.shape == (H, W + PANEL_WIDTH, 3)
        assert home.call("camera") == camera
    # A Gaussian-splat capture opens (alpha compositing, by its kind) and renders.
    capture = Path(__file__).resolve().parents[1] / "scenes" / "captures" / "sample_3dgs.ply"
    assert home.call("open_path", capture), home.get("message")
    home.frame()
    assert home.get("stats")["splats"] > 1000
    # A surfel PLY opens with a camera framed on it and the focus at its centre.
    ball = tmp_path / "ball.ply"
    write_surfel_ply(ball, make_shape("sphere", radius=0.3, spacing=0.02))
    home.call("on_drop", None, [str(ball)])
    home.frame()
    framed = home.call("camera")
    assert framed.look_at == pytest.approx((0.0, 0.0, 0.0), abs=0.02)
    assert home.get("scene.lens.focus_distance") == pytest.approx(
        np.linalg.norm(framed.position), rel=0.02)
    assert home.get("stats")["splats"] > 1000
    home.call("on_drop", None, [str(scene_path)])
    home.frame()
    assert home.call("camera") == camera
