"""The imgui layer: one imgui context drawn into the pygame OpenGL window (imgui-bundle).

:class:`UiLayer` owns the imgui context and imgui-bundle's pygame backend. The app feeds it
every pygame event, asks whether imgui wants the mouse or the keyboard, and brackets each frame
with :meth:`UiLayer.begin_frame` / :meth:`UiLayer.end_frame`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

FONT_SIZE = 15.0


def _bundled_font() -> Path | None:
    try:
        import imgui_bundle
    except ImportError:  # pragma: no cover - imgui-bundle is a dependency
        return None
    path = Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "DroidSans.ttf"
    return path if path.is_file() else None


class UiLayer:
    """imgui over the scene. Call :meth:`open` once the GL window exists."""

    def __init__(self) -> None:
        self._impl: Any = None
        self._ctx: Any = None
        self.rects: list[tuple[float, float, float, float]] = []  # imgui windows (x, y, w, h)
        self.item_rects: dict[str, tuple[float, float, float, float]] = {}  # widgets, for tests
        self.scrolled_to: tuple[int, int] | None = None  # the panel row last scrolled into view
        self.joint_name_width = 0.0  # the joint table's name column [px], this frame
        self.joint_name_need = 0.0  # the widest joint name [px], this frame
        self.joint_labels: dict[int, str] = {}  # q entry position -> the name as shown

    def open(self, size: tuple[int, int]) -> None:
        """Create the imgui context and its pygame backend for a window of ``size`` [px]."""
        from imgui_bundle import imgui
        from imgui_bundle.python_backends.pygame_backend import PygameRenderer

        self._ctx = imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")
        # Apply every queued input event in the frame it arrived: with trickling, a burst of
        # key events (or posted test events) delays later mouse events by several frames.
        io.config_input_trickle_event_queue = False
        io.display_size = imgui.ImVec2(*size)
        font = _bundled_font()
        if font is not None:
            io.fonts.add_font_from_file_ttf(str(font), FONT_SIZE)
        self._impl = PygameRenderer()
        style = imgui.get_style()
        style.window_rounding = 6.0
        style.frame_rounding = 4.0
        style.grab_rounding = 4.0
        style.window_border_size = 0.0
        imgui.style_colors_dark()

    def close(self) -> None:
        """Destroy the imgui context."""
        from imgui_bundle import imgui

        if self._ctx is not None:
            imgui.destroy_context(self._ctx)
        self._ctx = None
        self._impl = None

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close`."""
        return self._impl is not None

    def process_event(self, event: Any) -> None:
        """Pass a pygame event to imgui (window resizes are the app's)."""
        import pygame

        if self._impl is None or event.type == pygame.VIDEORESIZE:
            return  # the app handles resizes (the backend would re-create the window)
        self._impl.process_event(event)

    def covers(self, pos: tuple[int, int]) -> bool:
        """True if pixel ``pos`` is over an imgui window drawn last frame."""
        x, y = pos
        return any(rx <= x < rx + rw and ry <= y < ry + rh for rx, ry, rw, rh in self.rects)

    def wants_mouse(self) -> bool:
        """True while imgui is busy with the mouse (e.g. a slider is being dragged)."""
        from imgui_bundle import imgui

        return self._impl is not None and imgui.is_any_item_active()

    def wants_text(self) -> bool:
        """True if an imgui text field has the keyboard."""
        from imgui_bundle import imgui

        return self._impl is not None and bool(imgui.get_io().want_text_input)

    def begin_frame(self, size: tuple[int, int], dt: float) -> None:
        """Start an imgui frame of ``size`` [px] and time step ``dt`` [s]."""
        from imgui_bundle import imgui

        io = imgui.get_io()
        io.display_size = imgui.ImVec2(*size)
        io.delta_time = max(1e-6, dt)
        self.rects = []
        imgui.new_frame()

    def remember_window(self) -> None:
        """Call inside ``imgui.begin``/``end``: the window's rect blocks 3-D mouse input."""
        from imgui_bundle import imgui

        p, s = imgui.get_window_pos(), imgui.get_window_size()
        self.rects.append((p.x, p.y, s.x, s.y))

    def end_frame(self) -> None:
        """Render the imgui frame."""
        from imgui_bundle import imgui

        imgui.render()
        self._impl.render(imgui.get_draw_data())
