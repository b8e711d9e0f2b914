"""The interactive viewer (``dofsplat view``): a glfw window rendering with the same
``Renderer`` as ``dofsplat render``, with a Dear ImGui slider panel, an orbit camera and
click-to-focus.

Modules: ``app`` (window, loop, input handlers), ``controls`` (orbit / pan / zoom / fly camera),
``panel`` (the ImGui panel, f-number view of the aperture), ``display`` (the image in the window,
window read-back), ``toml_writer`` (the current view written back as a scene TOML). Only ``app``
and ``panel`` import glfw, PyOpenGL and imgui-bundle (the ``viewer`` extra).
"""
