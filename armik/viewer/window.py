"""Opening the pygame OpenGL window (on a display or on SDL's offscreen driver).

On a machine without a display, :func:`open_window` raises :class:`armik.errors.DisplayError`
with one line saying how to fix it; the CLI prints it and exits with status 2.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from armik.errors import DisplayError

OFFSCREEN_HINT = (
    "run it on a desktop (DISPLAY or WAYLAND_DISPLAY set, e.g. `xvfb-run armik view`), or for "
    "headless use set SDL_VIDEODRIVER=offscreen PYOPENGL_PLATFORM=egl"
)


def quiet_pygame_environment() -> None:
    """No pygame banner, no audio device (the viewer makes no sound; avoids ALSA noise)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def is_offscreen() -> bool:
    """True when SDL is set to its offscreen driver (``SDL_VIDEODRIVER=offscreen``)."""
    return os.environ.get("SDL_VIDEODRIVER", "") == "offscreen"


#: llvmpipe's rasteriser threads (Mesa's software GL) when the user has not chosen: none, the
#: calling thread rasterises. Mesa 22.3's threads can unlock a fence's mutex after the viewer
#: thread has freed the fence (it checks the fence without the lock and drops it), which writes
#: into freed heap memory; under load that corrupted glibc's heap and a later malloc crashed
#: (the mirror --remote SIGSEGV of issue 16, a core's freed 0x80 chunk held the fence: rank 2,
#: count 2, its lock word zeroed). Ignored by drivers other than llvmpipe.
LLVMPIPE_THREADS = "0"


def prepare_gl_platform() -> None:
    """Pick PyOpenGL's EGL platform for SDL's offscreen driver (before OpenGL is imported;
    afterwards glvnd dispatches either way), and llvmpipe's thread count
    (:data:`LLVMPIPE_THREADS`, unless ``LP_NUM_THREADS`` is set) before a GL context is made."""
    os.environ.setdefault("LP_NUM_THREADS", LLVMPIPE_THREADS)
    if is_offscreen() and "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def no_display_reason() -> str | None:
    """Why no window can be opened here, or None if it looks possible."""
    if os.environ.get("SDL_VIDEODRIVER"):
        return None
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display (DISPLAY and WAYLAND_DISPLAY are not set)"
    return None


@contextmanager
def offscreen_driver() -> Iterator[None]:
    """Temporarily select SDL's offscreen video driver (for ``pygame.display.init``)."""
    old = os.environ.get("SDL_VIDEODRIVER")
    os.environ["SDL_VIDEODRIVER"] = "offscreen"
    prepare_gl_platform()
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("SDL_VIDEODRIVER", None)
        else:
            os.environ["SDL_VIDEODRIVER"] = old


def open_window(size: tuple[int, int], title: str, *, resizable: bool = True):  # -> Surface
    """Init pygame's display and open a double-buffered OpenGL window of ``size`` (w, h).

    Raises DisplayError (one line, with the fix) if there is no display or no OpenGL.
    """
    quiet_pygame_environment()
    reason = no_display_reason()
    if reason:
        raise DisplayError(f"cannot open the viewer window: {reason}; {OFFSCREEN_HINT}")
    prepare_gl_platform()
    import pygame

    try:
        pygame.display.init()
        pygame.font.init()
        pygame.display.gl_set_attribute(pygame.GL_DEPTH_SIZE, 24)
        pygame.display.gl_set_attribute(pygame.GL_STENCIL_SIZE, 8)
        flags = pygame.OPENGL | pygame.DOUBLEBUF | (pygame.RESIZABLE if resizable else 0)
        surface = pygame.display.set_mode(size, flags)
    except pygame.error as err:
        pygame.display.quit()
        raise DisplayError(f"cannot open the viewer window: {err}; {OFFSCREEN_HINT}") from None
    pygame.display.set_caption(title)
    return surface
