"""The interactive preview and offscreen renderer (pyglet 2, OpenGL 3.3 core).

Modules: :mod:`~rigkit.viewer.camera` (orbit camera and picking, pure numpy),
:mod:`~rigkit.viewer.shaders` (GLSL), :mod:`~rigkit.viewer.scene` (GPU buffers and draw
calls), :mod:`~rigkit.viewer.app` (the window), :mod:`~rigkit.viewer.offscreen` (PNG
pictures), :mod:`~rigkit.viewer.display` (EGL vs X, private Xvfb).

Nothing here imports pyglet's GL at package import: ``camera`` is importable anywhere,
and :func:`~rigkit.viewer.display.init_gl` picks EGL or X before ``scene``/``app`` load.
"""
