"""Choosing the OpenGL platform before pyglet opens one, and private virtual X displays.

pyglet decides between EGL (headless, no X server) and GLX (an X display) when
``pyglet.gl`` / ``pyglet.window`` are first imported, so :func:`init_gl` must run first.
``RIGKIT_GL=egl`` or ``RIGKIT_GL=x11`` overrides the choice.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator

from rigkit.errors import ViewerError


def init_gl(headless: bool | None = None) -> bool:
    """Select headless EGL (True) or the X display in ``$DISPLAY`` (False) for pyglet.

    ``None`` picks ``$RIGKIT_GL`` if set, else X when a display is set, else EGL. Returns
    the mode pyglet will use; if pyglet's GL was already imported its mode stands.
    """
    import pyglet

    if "pyglet.gl" in sys.modules or "pyglet.window" in sys.modules:
        return bool(pyglet.options["headless"])
    if headless is None:
        choice = os.environ.get("RIGKIT_GL", "").lower()
        if choice in ("egl", "headless"):
            headless = True
        elif choice in ("x11", "glx", "x"):
            headless = False
        else:
            headless = not os.environ.get("DISPLAY")
    pyglet.options["headless"] = headless
    pyglet.options["shadow_window"] = False  # one context per window; no hidden extra window
    return headless


def gl_advice(headless: bool) -> str:
    """What to do when no OpenGL context opens, for the platform :func:`init_gl` chose.

    Examples
    --------
    >>> gl_advice(True).startswith("install Mesa")
    True
    """
    if headless:
        return "install Mesa's EGL (libegl1, libgl1-mesa-dri), or set DISPLAY to use an X server"
    shown = os.environ.get("DISPLAY") or "unset"
    return (
        f"no X server answers on DISPLAY={shown}: start one (or run under xvfb-run), "
        "or use RIGKIT_GL=egl for headless rendering"
    )


def check_display() -> None:
    """Raise :class:`ViewerError` (one line) unless the X display in ``$DISPLAY`` answers.

    Call after :func:`init_gl` chose X, before any slow work, so that a wrong ``DISPLAY``
    fails at once with advice instead of with pyglet's traceback from inside the window.
    """
    try:
        import pyglet.display

        pyglet.display.get_display()
    except Exception as exc:  # pyglet raises platform-specific types (NoSuchDisplayException ...)
        raise ViewerError(f"cannot open the display ({type(exc).__name__}: {exc}); {gl_advice(False)}") from None


@contextlib.contextmanager
def virtual_display(width: int = 1280, height: int = 800) -> Iterator[str]:
    """Start a private Xvfb server for the duration of the block; yields its ``DISPLAY``.

    The server picks a free display number itself (``-displayfd``); it is stopped on exit.
    """
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise ViewerError("Xvfb is not installed (apt-get install xvfb)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        [xvfb, "-displayfd", str(write), "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp", "-noreset"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        number = b""
        with os.fdopen(read, "rb") as fh:
            while not number.endswith(b"\n"):
                chunk = fh.read(1)
                if not chunk:
                    break
                number += chunk
        if not number.strip():
            raise ViewerError(f"Xvfb did not start (exit code {proc.poll()})")
        yield f":{number.decode().strip()}"
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
            proc.wait()
