"""The interactive preview and offscreen renderer (pyglet 2, OpenGL 3.3 core).

Modules: :mod:`~rigkit.viewer.camera` (orbit camera, framing, picking; pure numpy),
:mod:`~rigkit.viewer.overlay` (palette, grid and rig overlay lines, face culling; pure
numpy), :mod:`~rigkit.viewer.shaders` (GLSL), :mod:`~rigkit.viewer.scene` (GPU buffers and
draw calls), :mod:`~rigkit.viewer.app` (the window), :mod:`~rigkit.viewer.offscreen` (PNG
pictures), :mod:`~rigkit.viewer.baked` (a glTF animation evaluated at a time),
:mod:`~rigkit.viewer.display` (EGL or X, private Xvfb displays).

Nothing here imports pyglet's GL at package import: ``camera``, ``overlay``, ``baked``
and ``offscreen`` are importable anywhere, and :func:`~rigkit.viewer.display.init_gl`
picks EGL or X before ``scene``/``app`` load.
"""
