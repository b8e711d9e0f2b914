"""The interactive viewer (``dofsplat view``): a glfw window rendering with the same
``Renderer`` as ``dofsplat render``, with a Dear ImGui slider panel, an orbit camera and
click-to-focus.

Modules: ``command`` (``dofsplat view``), ``app`` (the Viewer: render loop, actions),
``window`` (display check, glfw window, the UI packages), ``input`` (the Viewer's glfw
callbacks), ``controls`` (orbit / pan / zoom / fly camera), ``state`` (the slider ranges and what
the panel sees of the viewer), ``panel`` (the ImGui panel, f-number view of the aperture),
``display`` (the image in the window, window read-back), ``toml_writer`` (the current view
written back as a scene TOML). Only ``window``, ``input``, ``app`` and ``command`` import glfw,
and only ``window`` and ``panel`` imgui-bundle and PyOpenGL (the ``viewer`` extra).
"""
