"""The interactive viewer (``dofsplat view``): a glfw window rendering with the same
``Renderer`` as ``dofsplat render``, with a Dear ImGui slider panel, an orbit camera,
click-to-focus, focus overlays, a comparison with ``accum``, keyframes for ``dofsplat batch`` and
files opened by dropping them on the window.

Modules: ``command`` (``dofsplat view``), ``app`` (the Viewer: frame loop, what is shown),
``frames`` (what is rendered when: interaction frames, the full image, lens samples),
``interaction`` (the ladder of cheaper frames and the choice among them from measured times),
``window`` (display check, glfw window, the UI packages), ``input`` (the Viewer's glfw
callbacks), ``actions`` (the Viewer's saving and opening of files), ``controls`` (orbit / pan /
zoom / fly camera), ``state`` (the slider ranges and what the panel sees of the viewer),
``panel`` (the ImGui panel, f-number view of the aperture), ``display`` (the image in the
window, window read-back), ``depth`` (the depth of each pixel), ``focus`` (signed CoC, depth of
field), ``overlays`` (CoC map, focus peaking, split screen, heat map), ``keyframes`` (shots as a
batch spec and back), ``opening`` (a dropped file as a scene), ``toml_writer`` (TOML: the current
view as a scene file, the batch spec). Only ``window``, ``input``, ``actions``, ``app`` and
``command`` import glfw, and only ``window`` and ``panel`` imgui-bundle and PyOpenGL (the
``viewer`` extra).
"""
