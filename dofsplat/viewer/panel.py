"""The viewer's slider panel (Dear ImGui): lens, render settings and live statistics.

The panel draws for a :class:`~dofsplat.viewer.state.PanelHost` (the Viewer), reading its state
and calling its actions. Every widget writes through ``apply`` (the same call the tests use), so
what a slider does and what the scene file would say cannot differ.

The aperture has two views of one value: the radius a (scene units) and the f-number
N = f / (2 a). The focal length f is the scene's own ``lens.focal_length`` where its TOML gives
one; otherwise the full-frame equivalent of the field of view, taking scene units as metres:
f = 12 mm / tan(fov_y / 2) (half the 24 mm height of a 35 mm sensor), e.g. 33 mm at 40 degrees.
"""

import math

from imgui_bundle import imgui

from dofsplat.constants import MAX_LAYERS
from dofsplat.scene import METHODS, SHADINGS
from dofsplat.viewer.overlays import BEHIND_COLOUR, FRONT_COLOUR, OVERLAYS
from dofsplat.viewer.state import PanelHost

#: Half the height of a 35 mm full-frame sensor, in metres (scene units taken as metres).
FULL_FRAME_HALF_HEIGHT = 0.012

#: Panel width, in window coordinates (ImGui's units).
PANEL_WIDTH = 300

HELP = (
    "Mouse on the image: click = focus there; drag = orbit; right/middle or shift drag = pan; "
    "wheel = zoom; drop a file = open it.  Keys: WASD fly (Q/E down/up, shift fast), R reset "
    "camera, O overlay (CoC map, focus peaking), C compare with accum, H heat map, X save both "
    "compared images, K add keyframe, B write keyframes as a batch spec, P save PNG (shift: "
    "EXR), T save scene TOML, V vsync, F1 or Tab panel, Esc quit."
)
#: Margin of the comparison's labels over the image, window coordinates.
LABEL_PAD = 4.0
#: The overlays' names in the panel, by OVERLAYS' order.
OVERLAY_LABELS = ("none", "CoC map", "focus peaking")


def focal_length(fov_y_deg: float, scene_focal_length: float | None = None) -> float:
    """The focal length (scene units) that the f-number view uses (see the module doc)."""
    if scene_focal_length is not None:
        return scene_focal_length
    return FULL_FRAME_HALF_HEIGHT / math.tan(math.radians(fov_y_deg) / 2.0)


def f_number(aperture_radius: float, focal: float) -> float:
    """N = f / (2 a); infinite for a pinhole."""
    return math.inf if aperture_radius <= 0.0 else focal / (2.0 * aperture_radius)


def aperture_radius(f_num: float, focal: float) -> float:
    """a = f / (2 N)."""
    return focal / (2.0 * f_num)


def draw_panel(viewer: PanelHost, height: float) -> None:
    imgui.set_next_window_pos((0.0, 0.0), imgui.Cond_.always)
    imgui.set_next_window_size((float(PANEL_WIDTH), float(height)), imgui.Cond_.always)
    flags = (imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
             | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_saved_settings)
    imgui.begin("dofsplat view", None, flags)
    imgui.push_item_width(-110.0)
    _statistics(viewer)
    _lens(viewer)
    _focus_overlays(viewer)
    _comparison(viewer)
    _render_settings(viewer)
    _camera(viewer)
    imgui.pop_item_width()
    if imgui.collapsing_header("Controls"):
        imgui.push_text_wrap_pos(0.0)
        imgui.text_disabled(HELP)
        imgui.pop_text_wrap_pos()
    imgui.end()


def draw_image_labels(viewer: PanelHost, left: float, width: float) -> None:
    """The comparison's labels over the image (from x = ``left``, ``width`` wide, window
    coordinates): what each half is, or what the heat map shows, and the running PSNR."""
    frames = viewer.frames
    if not frames.compare or frames.psnr is None:
        return
    samples = f"accum {viewer.accum_count}/{viewer.accum_total}"
    if viewer.heat_map:
        labels = [(left, f"|fast - {samples}|, 0 to {viewer.heat_scale:.3g}: "
                         f"PSNR {frames.psnr:.2f} dB")]
    else:
        labels = [(left, f"fast ({frames.stats.get('method', '')})"),
                  (left + width / 2, f"{samples}: PSNR {frames.psnr:.2f} dB")]
    draw = imgui.get_foreground_draw_list()
    for x, text in labels:
        w, h = imgui.calc_text_size(text)
        draw.add_rect_filled(imgui.ImVec2(x, 0.0), imgui.ImVec2(x + w + 2 * LABEL_PAD,
                                                                h + 2 * LABEL_PAD),
                             imgui.get_color_u32(imgui.ImVec4(0.0, 0.0, 0.0, 0.6)))
        draw.add_text(imgui.ImVec2(x + LABEL_PAD, LABEL_PAD),
                      imgui.get_color_u32(imgui.ImVec4(1.0, 1.0, 1.0, 1.0)), text)


def _lens(viewer: PanelHost) -> None:
    scene, limits = viewer.scene, viewer.limits
    lens = scene.lens
    imgui.separator_text("Lens")
    infinite = math.isinf(lens.focus_distance)
    changed, infinite_now = imgui.checkbox("focus at infinity", infinite)
    if changed:
        viewer.apply(focus_distance=math.inf if infinite_now else limits.focus_home)
    imgui.begin_disabled(infinite)
    p = limits.focus_max if infinite else lens.focus_distance
    changed, p = imgui.slider_float("focus distance", p, limits.focus_min, limits.focus_max,
                                    "%.3f", imgui.SliderFlags_.logarithmic)
    if changed and not infinite:
        viewer.apply(focus_distance=min(max(p, limits.focus_min), limits.focus_max))
    imgui.end_disabled()
    near, far = viewer.depth_of_field()
    far_text = "inf" if math.isinf(far) else f"{far:.4g}"
    imgui.text(f"sharp (CoC < {viewer.peaking_px:.3g} px): {near:.4g} to {far_text}")

    a = lens.aperture_radius
    changed, a = imgui.slider_float("aperture radius", a, 0.0, limits.aperture_max, "%.4f",
                                    imgui.SliderFlags_.logarithmic)
    if changed:
        viewer.apply(aperture_radius=min(max(a, 0.0), limits.aperture_max))
    f = viewer.focal_length
    n_min = f / (2.0 * limits.aperture_max)
    n_max = max(1000.0, 100.0 * n_min)
    n = min(f_number(lens.aperture_radius, f), n_max)
    label = "pinhole" if lens.aperture_radius <= 0.0 else "f/%.3g"
    changed, n = imgui.slider_float("f-number", n, n_min, n_max, label,
                                    imgui.SliderFlags_.logarithmic)
    if changed:
        viewer.apply(aperture_radius=aperture_radius(min(max(n, n_min), n_max), f))
    source = "lens.focal_length" if viewer.scene_focal_length else "full-frame equiv. of fov"
    imgui.text_disabled(f"f = {1000 * f:.3g} mm ({source})")
    changed, kappa = imgui.slider_float("kappa", lens.kappa, 0.05, 2.0, "%.3f")
    if changed:
        viewer.apply(kappa=min(max(kappa, 0.05), 2.0))


def _focus_overlays(viewer: PanelHost) -> None:
    imgui.separator_text("Focus overlays (O)")
    changed, index = imgui.combo("overlay", OVERLAYS.index(viewer.overlay), list(OVERLAY_LABELS))
    if changed:
        viewer.set_overlay(OVERLAYS[index])
    changed, threshold = imgui.slider_float("sharp under (px)", viewer.peaking_px, 0.1, 10.0,
                                            "%.2f", imgui.SliderFlags_.logarithmic)
    if changed:
        viewer.peaking_px = min(max(threshold, 0.1), 10.0)
    if viewer.overlay == "coc":
        changed, scale = imgui.slider_float("CoC scale (px)", viewer.coc_scale_px, 1.0, 100.0,
                                            "%.1f", imgui.SliderFlags_.logarithmic)
        if changed:
            viewer.coc_scale_px = min(max(scale, 1.0), 100.0)
        imgui.text_colored((*FRONT_COLOUR, 1.0), f"in front: +{viewer.coc_scale_px:.3g} px")
        imgui.same_line()
        imgui.text_colored((*BEHIND_COLOUR, 1.0), f"behind: -{viewer.coc_scale_px:.3g} px")
    if viewer.overlay != "none" and viewer.depth_map() is None:
        imgui.text_disabled("(the overlay shows once the view holds still)")


def _comparison(viewer: PanelHost) -> None:
    frames = viewer.frames
    imgui.separator_text("Compare with accum (C)")
    changed, on = imgui.checkbox("fast | accum", frames.compare)
    if changed:
        viewer.set_compare(on)
    if not frames.compare:
        return
    imgui.same_line()
    changed, heat = imgui.checkbox("heat map (H)", viewer.heat_map)
    if changed:
        viewer.heat_map = heat
    if viewer.heat_map:
        changed, scale = imgui.slider_float("heat scale", viewer.heat_scale, 0.001, 1.0, "%.3f",
                                            imgui.SliderFlags_.logarithmic)
        if changed:
            viewer.heat_scale = min(max(scale, 0.001), 1.0)
    if frames.psnr is not None:
        imgui.text(f"accum {viewer.accum_count} / {viewer.accum_total}: "
                   f"PSNR {frames.psnr:.2f} dB")
    if imgui.button("save both (X)"):
        viewer.save_comparison()


def _render_settings(viewer: PanelHost) -> None:
    render = viewer.scene.render
    imgui.separator_text("Render")
    changed, method = imgui.combo("method", METHODS.index(render.method), list(METHODS))
    if changed:
        viewer.apply(method=METHODS[method])
    if render.method == "accum":
        changed, samples = imgui.slider_int("lens samples", render.samples, 1, 256)
        if changed:
            viewer.apply(samples=max(samples, 1))
    changed, shading = imgui.combo("shading", SHADINGS.index(render.shading), list(SHADINGS))
    if changed:
        viewer.apply(shading=SHADINGS[shading])
    layers = render.layers or 0
    changed, layers = imgui.slider_int("layers", layers, 0, MAX_LAYERS,
                                       "auto" if layers == 0 else "%d")
    if changed:
        viewer.apply(layers=min(max(layers, 0), MAX_LAYERS) or None)
    changed, visibility = imgui.checkbox("lens visibility", render.lens_visibility)
    if changed:
        viewer.apply(lens_visibility=visibility)
    changed, lod = imgui.checkbox("level of detail", render.lod)
    if changed:
        viewer.apply(lod=lod)
    imgui.begin_disabled(not render.lod)
    changed, bias = imgui.slider_float("LOD bias", render.lod_bias, 0.0, 1.0, "%.3f")
    if changed:
        viewer.apply(lod_bias=min(max(bias, 0.0), 1.0))
    imgui.end_disabled()


def _interaction(viewer: PanelHost) -> None:
    frames = viewer.frames
    shown = frames.interaction
    if shown is not None:
        imgui.text(f"dragging: {shown['width']} x {shown['height']} (level {shown['level']}), "
                   f"{shown['ms']:.0f} ms")
    changed, target = imgui.slider_float("drag target (ms)", frames.target_ms, 20.0, 1000.0,
                                         "%.0f", imgui.SliderFlags_.logarithmic)
    if changed:
        frames.target_ms = min(max(target, 20.0), 1000.0)


def _camera(viewer: PanelHost) -> None:
    imgui.separator_text("Camera and files")
    if imgui.button("reset camera (R)"):
        viewer.reset_camera()
    imgui.same_line()
    changed, vsync = imgui.checkbox("vsync (V)", viewer.vsync)
    if changed:
        viewer.set_vsync(vsync)
    if imgui.button("save PNG (P)"):
        viewer.save_image()
    imgui.same_line()
    if imgui.button("EXR (shift P)"):
        viewer.save_image(exr=True)
    imgui.same_line()
    if imgui.button("scene (T)"):
        viewer.save_scene()
    if imgui.button("add keyframe (K)"):
        viewer.add_keyframe()
    imgui.same_line()
    imgui.begin_disabled(not viewer.keyframes)
    if imgui.button(f"batch spec of {len(viewer.keyframes)} (B)"):
        viewer.write_keyframes()
    imgui.end_disabled()


def _statistics(viewer: PanelHost) -> None:
    stats = viewer.stats
    imgui.separator_text("Statistics")
    if stats:
        w, h = stats["width"], stats["height"]
        imgui.text(f"{w} x {h}, {stats['method']}, {stats['layers']} layer(s)")
        if viewer.accumulating and not viewer.frames.compare:
            imgui.text(f"lens samples {viewer.accum_count} / {viewer.accum_total}")
            imgui.text(f"sample time {stats['frame_ms']:.1f} ms")
        else:
            imgui.text(f"render time {stats['frame_ms']:.1f} ms")
        imgui.text(f"frame time {viewer.frame_ms:.1f} ms")
        _interaction(viewer)
        kind = "Gaussians" if any(m.capture is not None for m in viewer.scene.models) else "surfels"
        imgui.text(f"splats drawn {stats['splats']:,} of {stats['surfels']:,} {kind}")
        imgui.text(f"max CoC radius {stats['max_coc_px']:.1f} px")
    imgui.text_wrapped(f"GL: {viewer.gl_renderer}")
    if viewer.message:
        imgui.text_colored((1.0, 0.8, 0.3, 1.0), viewer.message)
