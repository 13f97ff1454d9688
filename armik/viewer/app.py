"""The viewer window loop: events -> actions -> session, one IK step per frame, draw, flip.

:func:`run_viewer` is what ``armik view`` (and ``armik mirror``) call. :class:`ViewerApp` is
the same loop one frame at a time, for tests and benchmarks: post pygame events, call
:meth:`ViewerApp.frame`, then look at ``app.session`` and ``app.pixels``.

The app owns the clock (``clock`` is injectable); everything below it takes ``dt``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import armik
from armik.control.session import Mode, PosingSession
from armik.errors import ArmikError
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext
from armik.viewer.input import (
    REPEATABLE,
    Action,
    translate,
    translate_pointer,
)
from armik.viewer.messages import MESSAGE_ROOM, ShownLine
from armik.viewer.messages import layout as message_layout
from armik.viewer.pointer import PointerState
from armik.viewer.views import (
    Layout,
    default_view,
    frame_in,
    framing,
    framing_points,
    lens_shifts,
)

#: The key hint under the messages.
HINT = "H help   Space FK/IK   right-drag orbit   middle-drag pan   wheel zoom   F frame"
#: Message lines shown at once (over the key hint); more are in the help overlay's history.
MESSAGE_LINES = 3
#: imgui windows of extensions that sit along the bottom edge (the animation timeline).
BOTTOM_WINDOWS = ("##armik-timeline",)
#: How long a message from the arm link stays [s].
LINK_MESSAGE_S = 8.0
#: Frames still drawn after the last change (imgui settles hover and layout in a frame or two).
SETTLE_FRAMES = 3
#: A joint moved by less than this [rad or m] since the last frame drawn is not redrawn
#: (1e-5 rad moves a point 1 m out by 10 um, a hundredth of a pixel at 1 m from the camera).
Q_EPS = 1e-5
#: Longest wait for an event while idle [s] (what fades with time is checked this often).
IDLE_WAIT_S = 0.05
#: Average glyph width [px] of the UI font, for layout before imgui has measured anything.
GLYPH_W = 6.5
LINE_H = 17.0
#: Width the default view keeps free for the HUD box at least [px] (wider text: more).
HUD_MIN_W = 420.0


def _estimate_width(text: str) -> float:
    return GLYPH_W * len(text)


def hud_box(lines: Sequence[str]) -> tuple[float, float]:
    """The HUD box's right and bottom edge [px] for ``lines``, from the text alone (no font
    needed, so the default view does not depend on what imgui measured last)."""
    if not lines:
        return (0.0, 0.0)
    width = max(_estimate_width(t) for t in lines)
    return (max(HUD_MIN_W, 8.0 + 16.0 + width), 8.0 + 10.0 + LINE_H * len(lines))


@dataclass
class FrameTimes:
    """Where the last frame's time went [s]."""

    ik: float = 0.0
    pick: float = 0.0
    ui: float = 0.0
    render: float = 0.0
    total: float = 0.0


class ViewerApp:
    """The interactive viewer. ``models`` are loaded ``armik.Model`` objects (keys 1-9 pick
    them in order); ``link`` an optional :class:`~armik.control.io.ArmLink`."""

    def __init__(
        self,
        models: Sequence[Any],
        *,
        link: Any = None,
        extensions: Sequence[Any] = (),
        size: tuple[int, int] = (960, 540),
        screenshot_dir: str | Path = ".",
        ui: bool = True,
        clock: Callable[[], float] = time.perf_counter,
        initial_model: int = 0,
    ) -> None:
        self.session = PosingSession(models, index=initial_model)
        self.link = link
        self.extensions = tuple(extensions)
        self.ctx = ViewerContext(session=self.session, camera=Camera(), link=link,
                                 frame_size=(int(size[0]), int(size[1])))
        self.screenshot_dir = Path(screenshot_dir)
        self.use_ui = ui
        self.clock = clock
        self.running = False
        self.show_help = False
        self.show_axes = False
        self.keep_pixels = False
        self.pixels: np.ndarray | None = None
        self.last_screenshot: Path | None = None
        self.times = FrameTimes()
        self.ui: Any = None
        self.fps = 0.0
        self.frames = 0
        self.pointer = PointerState(pos=(self.size[0] // 2, self.size[1] // 2))
        self._screenshot_requested = False
        self._last_sent: np.ndarray | None = None
        self._last_link_message = ""
        self._t0 = 0.0
        self._t_last = 0.0
        self.status_lines: list[str] = []  # extensions' detail lines (side panel "status")
        self._auto_camera: Camera | None = None  # the default view, until the user moves it
        self._auto_frames = 0  # frames left in which the default view follows the layout
        self._framed: tuple[Any, tuple[Camera, np.ndarray]] | None = None  # (model, framing)
        self.frames_drawn = 0  # frames drawn (``frames`` counts every frame, drawn or idle)
        self.report_path: Path | None = None  # --report: also written each time IK settles
        self._reported: tuple[Any, ...] | None = None  # the settled state written last
        self.drawn = False  # the last frame() drew (False: nothing had changed)
        self._drawn_state: tuple[Any, ...] | None = None  # what the last frame drawn showed
        self._drawn_q: np.ndarray | None = None
        self._settle = 0
        self._pending: list[Any] = []  # events taken by run()'s idle wait
        self._last_drawn_frame = -1
        self._held: dict[int, int] = {}  # keys down now -> the press they belong to
        self._presses = 0
        self.held_key: tuple[int, int] | None = None  # (key, press) of the last KEYDOWN
        self._drawn: tuple[Camera, tuple[int, int], dict[str, np.ndarray]] | None = None

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> ViewerApp:
        """Open the window, the GL renderer, the text overlay and (with ``use_ui``) imgui; returns
        self."""
        from armik.viewer.window import open_window, prepare_gl_platform

        prepare_gl_platform()  # before the first OpenGL import
        from armik.viewer.hud import TextOverlay
        from armik.viewer.render import Renderer
        from armik.viewer.ui import UiLayer

        open_window(self.size, self.title)
        import pygame

        pygame.key.set_repeat(350, 35)  # holding an arrow key keeps stepping the joint
        self.renderer = Renderer()
        self.text = TextOverlay()
        self.ui = UiLayer()  # before the first layout
        if self.use_ui:
            self.ui.open(self.size)
        self.ctx.renderer = self.renderer
        self.ctx.read_pixels = self.renderer.read_pixels
        self.model_changed(notify_extensions=False)
        self._t0 = self._t_last = self.clock()
        self.running = True
        return self

    def close(self) -> None:
        """Close imgui and the window; extensions with an ``on_exit(ctx)`` hook (the timeline
        keeps unsaved clip keys in a recovery file) run first."""
        import pygame

        for ext in self.extensions:
            hook = getattr(ext, "on_exit", None)
            if hook is not None:
                hook(self.ctx)

        if self.ui.is_open:
            self.ui.close()
        pygame.display.quit()
        self.running = False

    def __enter__(self) -> ViewerApp:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def title(self) -> str:
        """The window title, naming the model."""
        return f"armik \u2014 {self.session.model.name}"

    @property
    def size(self) -> tuple[int, int]:
        """The window's (width, height) [px] (one owner: the context extensions see)."""
        return self.ctx.frame_size

    @size.setter
    def size(self, wh: tuple[int, int]) -> None:
        self.ctx.frame_size = (int(wh[0]), int(wh[1]))

    @property
    def camera(self) -> Camera:
        """The camera of the 3-D view."""
        return self.ctx.camera

    @camera.setter
    def camera(self, cam: Camera) -> None:
        self.ctx.camera = cam

    def panel_width(self) -> int:
        """Width [px] the side panel takes on the right (0 without imgui)."""
        from armik.viewer.panel import PANEL_ROOM

        return PANEL_ROOM if self.use_ui else 0

    def model_changed(self, *, notify_extensions: bool = True) -> None:
        """After the session switched models: floor, pick scene, default view, pointer state,
        window title, and (``notify_extensions``) the extensions' ``on_model_changed``."""
        import pygame

        from armik.viewer.picking import PickScene
        from armik.viewer.scene import Floor

        model = self.session.model
        self.floor = Floor.for_model(model)
        self.pick_scene = PickScene.from_links(model.links)
        self.reset_view()
        self.pointer = PointerState(pos=self.pointer.pos)
        pygame.display.set_caption(self.title)
        if notify_extensions:
            for ext in self.extensions:
                ext.on_model_changed(self.ctx)

    # ------------------------------------------------------------------ events
    def handle_event(self, event: Any) -> None:
        """Handle one pygame event: quit, resize, keys (as Actions) and the mouse."""
        import pygame

        if event.type == pygame.QUIT:
            self.running = False
            return
        if event.type == pygame.VIDEORESIZE:
            self._resize((event.w, event.h))
            return
        if self.ui.is_open:
            self.ui.process_event(event)
        if event.type == pygame.KEYUP:
            if self._held.pop(int(event.key), None) is not None:
                self.session.end_edit()  # a held key's edit ends when it is released
            self.held_key = None
            return
        if event.type == pygame.KEYDOWN:
            if self.ui.wants_text():
                return
            k = int(event.key)
            repeat = k in self._held  # a repeat (no KEYUP between) keeps the press's id
            if not repeat:
                self._presses += 1
                self._held[k] = self._presses
            self.held_key = (k, self._held[k])
            action = translate(event)
            # a held key repeats what moves in steps; a toggle (Space, T, P, ...) acts once a
            # press: held, or with its release late on a busy host (X then autorepeats), it
            # flipped back and forth (IK mode lost; torque on, off, on)
            if action is not None and (not repeat or action in REPEATABLE):
                self.dispatch(action)
            return
        p = translate_pointer(event, pygame.key.get_mods() | getattr(event, "mod", 0))
        if p is not None:
            self._pointer(p)

    def _resize(self, size: tuple[int, int]) -> None:
        self.size = (max(64, int(size[0])), max(64, int(size[1])))
        if self._auto_camera is not None and self.camera is self._auto_camera:
            self.reset_view()
            return
        _, area = frame_in(self.camera, framing_points(self.session.model, 4), self.size,
                           self.layout())
        sx, sy = lens_shifts(self.size, area)
        self.camera = replace(self.camera, shift_x=sx, shift_y=sy)

    # ------------------------------------------------------------------ layout
    def layout(self) -> Layout:
        """What covers the window: panel, HUD box (from its text) and the bottom band
        (messages; an extension's bottom window such as the timeline, as drawn last frame)."""
        _w, h = self.size
        hud_wh = hud_box(self.hud_text()[0])
        bottom = MESSAGE_ROOM
        for top_y in self._bottom_window_tops():
            bottom = max(bottom, h - top_y)
        return Layout(panel_width=float(self.panel_width()), hud=hud_wh, bottom=bottom)

    def _bottom_window_tops(self) -> list[float]:
        if self.ui is None or not self.ui.is_open:
            return []
        from imgui_bundle import imgui

        tops = []
        for name in BOTTOM_WINDOWS:
            win = imgui.internal.find_window_by_name(name)
            if win is not None and win.was_active:
                tops.append(float(win.pos.y))
        return tops

    def _cover_bottom_windows(self) -> None:
        """Extensions' bottom windows (the timeline) block 3-D clicks like the panel does."""
        from imgui_bundle import imgui

        for name in BOTTOM_WINDOWS:
            win = imgui.internal.find_window_by_name(name)
            if win is not None and win.active:
                self.ui.rects.append((win.pos.x, win.pos.y, win.size.x, win.size.y))

    def _framing(self) -> tuple[Camera, np.ndarray]:
        """views.framing of the session's model, kept while the model stays (49 FK poses)."""
        model = self.session.model
        if self._framed is None or self._framed[0] is not model:
            self._framed = (model, framing(model))
        return self._framed[1]

    def reset_view(self) -> None:
        """The default view of the model (Home, model switch): the model at rest and across
        its joint range in the free area; it follows the layout for the next two frames
        (until the HUD and timeline have been measured) unless the user moves it."""
        self.camera, _ = default_view(self.session.model, self.size, self.layout(),
                                      self._framing())
        self._auto_camera = self.camera
        self._auto_frames = 2

    def _follow_layout(self) -> None:
        if self._auto_frames <= 0:
            return
        self._auto_frames -= 1
        if self.camera is self._auto_camera:
            self.camera, _ = default_view(self.session.model, self.size, self.layout(),
                                          self._framing())
            self._auto_camera = self.camera

    def dispatch(self, action: Action) -> None:
        """Run an action: extensions first (in order), then the viewer's own handler."""
        for ext in self.extensions:
            if ext.on_action(action, self.ctx):
                return
        from armik.viewer.actions import handle_action

        handle_action(self, action)

    def _pointer(self, p: Any) -> None:
        from armik.viewer.pointer import handle_pointer

        handle_pointer(self, p)

    def _update_hover(self) -> None:
        from armik.viewer.pointer import update_hover

        update_hover(self)

    # ------------------------------------------------------------------ frame
    def frame(self, dt: float | None = None) -> bool:
        """Process pending events, step IK once, draw and flip. Returns False once quit."""
        import pygame

        from armik.viewer.scene import SceneOptions, draw_scene

        t_start = self.clock()
        if dt is None:
            dt = max(0.0, t_start - self._t_last)
        self._t_last = t_start
        self.ctx.time = t_start - self._t0
        times = self.times = FrameTimes()
        events, self._pending = self._pending + pygame.event.get(), []
        for event in events:
            self.handle_event(event)
            if not self.running:
                return False
        self._keep_above_floor()
        t = self.clock()
        self._update_hover()
        times.pick += self.clock() - t

        s = self.session
        t = self.clock()
        s.step(self.clock)
        times.ik = self.clock() - t
        self._exchange_with_link()
        for ext in self.extensions:
            ext.update(dt, self.ctx)
        self.frames += 1
        self.drawn = self._needs_draw(bool(events))
        if not self.drawn:
            self._report_settled()
            return self.running and not self.ctx.quit_requested

        t = self.clock()
        opts = SceneOptions(
            show_model=self.ctx.show_model,
            axes=self.show_axes,
            selected_link=s.selected_link,
            hover_link=(self.pointer.hover_link
                        if self.pointer.hover_link != s.selected_link else None),
            selected_pin=s.selected_pin,
            ghost_q=self.ctx.ghost_q,
            limit_entry=s.selected_entry() if s.mode is Mode.FK else None,
        )
        draw_scene(
            self.renderer,
            s.model,
            s.q,
            self.camera,
            self.size,
            floor=self.floor,
            options=opts,
            poses=s.poses(),
        )
        for ext in self.extensions:
            ext.draw_scene(self.ctx)
        from armik.viewer.overlay import draw_overlay

        draw_overlay(self.renderer, s, self.camera, self.size, self.pointer)  # on top of all
        self._drawn = (self.camera, self.size, s.poses())
        self.renderer.end_scene()  # resolve the multisampled scene; the UI goes on top
        times.render = self.clock() - t

        t = self.clock()
        self._draw_ui(dt)
        times.ui = self.clock() - t
        self._follow_layout()

        t = self.clock()
        if self.keep_pixels or self._screenshot_requested or self.ctx.capture_frames:
            self.pixels = self.renderer.read_pixels()
            self._after_read()
        pygame.display.flip()
        times.render += self.clock() - t
        times.total = self.clock() - t_start
        if self._last_drawn_frame == self.frames - 1:  # the rate of frames drawn in a row
            self.fps = 1.0 / dt if self.fps == 0.0 and dt > 0 else self.fps
            if dt > 0:
                self.fps = 0.9 * self.fps + 0.1 / dt
        self._last_drawn_frame = self.frames
        self.frames_drawn += 1
        self._report_settled()
        return self.running and not self.ctx.quit_requested

    def _keep_above_floor(self) -> None:
        """The eye stays above the floor (by 1 % of the model's size, at least 5 mm): an
        orbit, pan or zoom that would take it under is stopped at the floor."""
        cam = self.camera
        kept = cam.above(self.floor.z, max(0.005, 0.01 * self.floor.size))
        if kept is not cam:
            self.camera = kept

    def _view_state(self) -> tuple[Any, ...]:
        """Everything a frame shows besides the pose (compared with ``==``; the pose is
        compared with a tolerance, see :data:`Q_EPS`)."""
        s = self.session
        top, bottom = self.hud_text(with_fps=False)
        shown = tuple((m.text, round(m.alpha, 2)) for m in self.message_lines(_estimate_width))
        ghost = None if self.ctx.ghost_q is None else self.ctx.ghost_q.tobytes()
        return (
            s.model.name, s.mode, repr(s.pins), s.selected_link, s.selected_pin,
            repr(s.selected_entry()), repr(s.drag), repr(s.orients), self.camera, self.size,
            self.pointer.hover_link,
            None if self.pointer.hover_point is None else self.pointer.hover_point.tobytes(),
            repr(self.pointer.ring), s.budget_s,
            self.show_help, self.show_axes, self.ctx.show_model, ghost, tuple(top),
            tuple(bottom), shown,
        )

    def _needs_draw(self, had_events: bool) -> bool:
        """Whether this frame is drawn: after input, a change of what is shown (pose, pins,
        camera, HUD, messages fading), while an extension records frames, with a link to an
        arm, a screenshot due or ``keep_pixels``; and for :data:`SETTLE_FRAMES` after a
        change. Otherwise the window keeps its last frame and the loop idles."""
        q = self.session.q
        moved = (
            self._drawn_q is None
            or q.shape != self._drawn_q.shape
            or bool(np.max(np.abs(q - self._drawn_q), initial=0.0) > Q_EPS)
        )
        state = self._view_state()
        changed = had_events or moved or state != self._drawn_state
        if changed:
            self._settle = SETTLE_FRAMES
        elif self._settle > 0:
            self._settle -= 1
        else:
            always = (
                self.keep_pixels or self._screenshot_requested or self.ctx.capture_frames
                or self.link is not None or self._auto_frames > 0
                or (self.ui is not None and self.ui.is_open and self.ui.wants_text())
            )
            if not always:
                return False
        self._drawn_state = state
        self._drawn_q = q.copy()
        return True

    def _after_read(self) -> None:
        from armik.viewer.capture import save_png, screenshot_path

        if self._screenshot_requested and self.pixels is not None:
            self._screenshot_requested = False
            path = screenshot_path(self.screenshot_dir, self.session.model.name)
            try:
                self.last_screenshot = save_png(self.pixels, path)
            except ArmikError as err:  # a full disk, a read-only folder: said, the app goes on
                self.ctx.notify(f"screenshot not saved: {err}", 8.0)
            else:
                self.ctx.notify(f"screenshot saved: {path}")
        if self.ctx.capture_frames and self.pixels is not None:
            for ext in self.extensions:
                hook = getattr(ext, "frame_rendered", None)
                if hook is not None:
                    hook(self.ctx, self.pixels)

    def _exchange_with_link(self) -> None:
        """Send the pose (when it changed) and show the present pose as a ghost; in follow
        mode (torque off, arm moved by hand) the pose follows the arm instead."""
        if self.link is None:
            return
        status = self.ctx.link_status = self.link.status()
        message = status.message
        if message and message != self._last_link_message:
            self.ctx.notify(message, LINK_MESSAGE_S)
        self._last_link_message = message
        present = self.link.read()
        present = None if present is None else np.asarray(present, dtype=np.float64)
        if status.following:
            if present is not None:
                self.session.set_q(present, record=False)
        else:
            q = self.session.q
            if self._last_sent is None or not np.array_equal(q, self._last_sent):
                self.link.send(q.copy())
                self._last_sent = q.copy()
        self.ctx.ghost_q = present

    def hud_text(self, *, with_fps: bool = True) -> tuple[list[str], list[str]]:
        """(top-left HUD lines, bottom-left lines: recent messages and the key hint).

        With the imgui panel, an extension's HUD lines after its first go to the panel's
        "status" section (:attr:`status_lines`) so the HUD stays a compact block."""
        from armik.viewer.hud import hud_lines

        lines = hud_lines(self.session, self.fps if self.frames_drawn and with_fps else None)
        details: list[str] = []
        compact = self.ui is not None and self.ui.is_open
        for ext in self.extensions:
            ext_lines = list(ext.hud_lines(self.ctx))
            if compact:
                lines += ext_lines[:1]
                details += ext_lines[1:]
            else:
                lines += ext_lines
        self.status_lines = details
        st = self.ctx.link_status
        if self.link is not None and st is not None:
            # st.message is shown (wrapped, collapsed, fading) in the message box; a healthy
            # link's line sits in the panel's status section, a lost one in the HUD
            line = (
                f"link {st.state}  torque "
                f"{'on' if st.torque_on else 'off'}{'  FOLLOW' if st.following else ''}  "
                f"{st.rate_hz:.0f} Hz"
            )
            if compact and st.connected:
                details.insert(0, line)
            else:
                lines.append(line)
        shown = self.message_lines(_estimate_width)
        return lines, [m.text for m in shown] + [HINT]

    def message_width(self) -> float:
        """Text width [px] the message box may use: up to the side panel (or timeline)."""
        return max(120.0, self.size[0] - self.panel_width() - 40.0)

    def message_lines(self, measure: Any) -> list[ShownLine]:
        """The message box's lines now: newest last, repeats counted, faded, fitted."""
        self.ctx.active_messages()  # drop expired ones
        return message_layout(
            self.ctx.messages, self.ctx.time, self.message_width(), measure, MESSAGE_LINES
        )

    def help_rows(self) -> list[tuple[str, str]]:
        """Every key and mouse binding for the help overlay, extensions' lines last; an
        extension's line for a key the keymap already lists replaces that line's text (one
        row per key)."""
        from armik.viewer.input import HARDWARE_ACTIONS, MOUSE_HELP, help_lines

        without = () if self.link is not None else HARDWARE_ACTIONS  # no arm: no servo keys
        rows = list(help_lines(without=without)) + list(MOUSE_HELP)
        for ext in self.extensions:
            for key, what in ext.help_lines():
                at = next((i for i, (k, _) in enumerate(rows) if k == key), None)
                if at is None:
                    rows.append((key, what))
                else:
                    rows[at] = (key, what)
        return rows

    def _draw_ui(self, dt: float) -> None:
        from armik.viewer.panel import draw_help, draw_panel, draw_text_box

        top, bottom = self.hud_text()
        if not self.ui.is_open:  # no imgui: plain text overlay
            self.text.draw(top, self.size, width_min=250)
            self.text.draw(bottom, self.size, anchor="bottom-left")
            return
        from imgui_bundle import imgui

        self.ui.begin_frame(self.size, dt)
        draw_text_box(self.ui, "##hud", top, "top-left", self.size)
        shown = self.message_lines(lambda text: imgui.calc_text_size(text).x)
        messages = [(m.text, m.alpha) for m in shown] + [(HINT, 0.55)]
        draw_text_box(self.ui, "##messages", messages, "bottom-left", self.size)
        self.ui.rects.clear()  # the text boxes are click-through
        clicked = draw_panel(
            self.ui, self.session, self.size, self.session.model_names(),
            status=self.status_lines,
        )
        if self.show_help:
            draw_help(self.ui, self.size, self.help_rows(), recent=self.recent_messages())
        for ext in self.extensions:
            ext.draw_ui(self.ctx)
        self._cover_bottom_windows()
        self.ui.end_frame()
        for action in clicked:
            self.dispatch(action)

    def recent_messages(self) -> list[str]:
        """The message history, newest first, in full (the help overlay lists it)."""
        return [m.label for m in reversed(self.ctx.history)]

    def request_screenshot(self) -> None:
        """Save a PNG of the next frame drawn."""
        self._screenshot_requested = True

    def state_report(self) -> dict[str, Any]:
        """The session and view state as plain data: the ``--report`` format, a stable
        interface documented in docs/viewer.md ("The report"). ``camera.view`` and
        ``camera.projection`` are the 4x4 matrices (row-major lists) of the last frame drawn;
        ``links_px`` the window pixel [x, y] (top-left origin) of every link frame's origin in
        that frame."""
        s = self.session
        c, size, poses = self._drawn if self._drawn is not None else (
            self.camera, self.size, s.poses())
        errors = s.pin_errors()
        o_errors = s.orient_errors()
        links_px = {}
        for name in s.model.link_names:
            x, y, _depth = c.project(poses[name][:3, 3], size)
            links_px[name] = [float(x), float(y)]
        orients = []
        for o, err in zip(s.orients, o_errors):
            row: dict[str, Any] = {"kind": o.kind, "link": o.link, "error": float(err)}
            if isinstance(o, armik.Aim):
                row["axis"], row["direction"] = list(o.axis), list(o.direction)
            else:
                row["rotation"] = np.asarray(o.rotation).tolist()
            orients.append(row)
        return {
            "model": s.model.name,
            "mode": s.mode.value,
            "q_names": list(s.model.q_names),
            "q": [float(v) for v in s.q],
            "pins": [{"link": p.link, "point": list(p.point), "target": list(p.target),
                      "error": float(e)} for p, e in zip(s.pins, errors)],
            "orients": orients,
            "selected_link": s.selected_link,
            "camera": {
                "view": c.view_matrix().tolist(),
                "projection": c.projection_matrix(size[0] / size[1]).tolist(),
                "yaw": c.yaw,
                "pitch": c.pitch,
                "distance": c.distance,
                "target": list(c.target),
            },
            "window": [int(size[0]), int(size[1])],
            "links_px": links_px,
            "ik_budget_s": s.budget_s,
            "ik": {"converged": bool(s.converged), "steps": int(s.last_steps)},
            "dragging": s.drag is not None,
            "frames": self.frames,
            "fps": self.fps,
            "size": list(self.size),
            "screenshot": None if self.last_screenshot is None else str(self.last_screenshot),
        }

    def write_report(self, path: str | Path) -> None:
        """Write :meth:`state_report` to ``path`` as JSON, in one step."""
        import json

        from armik.model.files import write_atomic

        write_atomic(path, json.dumps(self.state_report(), indent=1))

    def _report_settled(self) -> None:
        """With :attr:`report_path`: write the report whenever the pose has settled in a state
        not written yet (IK converged, or nothing to solve, after a change of the pose, the
        pins or a drag's start or end), so a script can wait for the IK by reading the file
        instead of by waiting some time."""
        if self.report_path is None or not self.session.converged:
            return
        s = self.session
        state = (s.model.name, s.mode, s.q.tobytes(), repr(s.pins), repr(s.orients),
                 s.drag is not None)
        if state != self._reported:
            self._reported = state
            self.write_report(self.report_path)

    def run(self, max_frames: int | None = None, max_fps: float | None = None) -> int:
        """Loop until quit (or ``max_frames``). ``max_fps``: sleep out the rest of each frame
        so the loop leaves the CPU (and the GIL) to others, e.g. a servo stream and its bus.
        Returns the exit status (0)."""
        import pygame

        budget = 1.0 / max_fps if max_fps else 0.0
        next_t = self.clock()
        while self.frame():
            if max_frames is not None and self.frames >= max_frames:
                break
            if not self.drawn:  # nothing changed: sleep until an event (or what fades) is due
                event = pygame.event.wait(int(1000 * IDLE_WAIT_S))
                if event.type != pygame.NOEVENT:
                    self._pending.append(event)
                next_t = self.clock()
                continue
            if budget:
                next_t = max(next_t + budget, self.clock() - budget)  # late: no catching up
                time.sleep(max(0.0, next_t - self.clock()))
        return 0


def run_viewer(
    models: Sequence[Any],
    *,
    link: Any = None,
    extensions: Sequence[Any] = (),
    size: tuple[int, int] = (960, 540),
    max_frames: int | None = None,
    screenshot_dir: str | Path = ".",
    initial_model: int = 0,
    report: str | Path | None = None,
    max_fps: float | None = None,
) -> int:
    """Open the window and run the viewer until the user quits. ``models``: loaded models, or
    names / paths for ``armik.load_model`` (loaded when first selected); ``max_fps`` caps the
    frame rate (None: as fast as it draws). Raises DisplayError if no window can be opened."""
    app = ViewerApp(
        models,
        link=link,
        extensions=extensions,
        size=size,
        screenshot_dir=screenshot_dir,
        initial_model=initial_model,
    )
    app.report_path = None if report is None else Path(report)
    with app:
        status = app.run(max_frames, max_fps)
        if report is not None:
            app.write_report(report)
        return status
