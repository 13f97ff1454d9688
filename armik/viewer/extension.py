"""How other parts of armik plug into the viewer (animation, skinning, hardware mirroring).

An extension is any object with the methods of :class:`ViewerExtension` (subclass
:class:`BaseExtension` to get no-op defaults). The app calls, every frame and in this order:

1. ``on_action(action, ctx)`` for each key :class:`~armik.viewer.input.Action` (extensions see
   an action first, in the order given to ``run_viewer``; returning True consumes it, so the
   viewer's own handler does not run),
2. ``update(dt, ctx)`` with the frame's time step [s] (after the session's IK step),
3. ``draw_scene(ctx)`` with the world-space GL state of the model (the renderer's per-pixel lit
   program current, depth test on, drawing into the multisampled scene target), after the
   model and ghost are drawn and before the posing marks (pins, targets, rotation rings:
   :mod:`armik.viewer.overlay`), which go on top of whatever an extension draws; anything
   sent with normals and ``glColor`` is lit like the model, ``glUseProgram(0)`` draws unlit,
4. ``draw_ui(ctx)`` inside the imgui frame (``from imgui_bundle import imgui``),
5. ``hud_lines(ctx)`` -> extra lines for the HUD (top-left),
6. ``frame_rendered(ctx, pixels)`` (optional method) with the finished frame as an (H, W, 3)
   uint8 array, only while ``ctx.capture_frames`` is True (for video recording).

``help_lines()`` adds (key, what) rows to the help overlay; ``on_model_changed(ctx)`` runs after
the user switched models (pins are already cleared, q is at rest).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from armik.viewer.camera import Camera
from armik.viewer.input import Action
from armik.viewer.messages import Message, active, post, remember

if TYPE_CHECKING:
    from armik.control.io import ArmLink, LinkStatus
    from armik.control.session import PosingSession


@dataclass
class ViewerContext:
    """What the viewer shares with extensions. The app updates it every frame.

    * ``session``: the :class:`armik.control.session.PosingSession` (model, q, mode, pins,
      selection, undo).
    * ``camera``: the current :class:`~armik.viewer.camera.Camera` (assign a new one to move it).
    * ``renderer``: the :class:`armik.viewer.render.Renderer` (GL drawing helpers: lines, points,
      ``draw_model(model, q, ...)`` for ghosts and skins).
    * ``link``: the :class:`~armik.control.io.ArmLink` given to ``run_viewer``, or None.
    * ``link_status``: ``link.status()``, fetched once per frame by the app (before
      ``update``), or None without a link. The app also posts the link's message and, in
      follow mode, sets the session's q to the link's present pose.
    * ``frame_size``: the window's (width, height) [px].
    * ``time``: seconds since the viewer started (the app owns the clock).
    * ``ghost_q``: a second pose drawn translucent (the present pose of ``link`` by default);
      extensions may set it, None hides it.
    * ``show_model``: draw the model's primitives (the skin extension turns it off for "skin").
    * ``capture_frames``: ask the app for ``frame_rendered(ctx, pixels)`` calls.
    """

    session: PosingSession
    camera: Camera
    renderer: Any = None
    link: ArmLink | None = None
    link_status: LinkStatus | None = None
    frame_size: tuple[int, int] = (960, 540)
    time: float = 0.0
    ghost_q: np.ndarray | None = None
    show_model: bool = True
    capture_frames: bool = False
    messages: list[Message] = field(default_factory=list)
    history: list[Message] = field(default_factory=list)
    quit_requested: bool = False
    read_pixels: Callable[[], np.ndarray] | None = None

    def notify(self, text: str, seconds: float = 3.0) -> None:
        """Show ``text`` in the message box for ``seconds`` [s] (fading out at the end). The
        same text while it is still shown counts up ("x2") instead of adding a line."""
        self.messages[:] = post(active(self.messages, self.time), text, self.time, seconds)
        self.history[:] = remember(self.history, self.messages[-1:])

    def status(self) -> LinkStatus | None:
        """This frame's :attr:`link_status` (asked of the link if no frame has fetched it yet,
        e.g. outside the app), or None without a link."""
        if self.link_status is None and self.link is not None:
            return self.link.status()
        return self.link_status

    def active_messages(self) -> list[str]:
        """The full text of every message still shown, oldest first."""
        self.messages[:] = active(self.messages, self.time)
        return [m.text for m in self.messages]


@runtime_checkable
class ViewerExtension(Protocol):
    """What the app calls on an extension every frame (see the module docstring for the order)."""
    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """React to a key action; True consumes it (later extensions and the viewer do not see
        it)."""

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """Advance by the frame's time step ``dt`` [s], after the session's IK step."""

    def draw_scene(self, ctx: ViewerContext) -> None:
        """Draw in world space [m] after the model, pins and ghost (GL lighting and depth test
        on)."""

    def draw_ui(self, ctx: ViewerContext) -> None:
        """Draw imgui widgets inside the frame's imgui frame."""

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """Extra lines for the HUD (top-left)."""

    def help_lines(self) -> list[tuple[str, str]]:
        """(key, what it does) rows for the help overlay."""

    def on_model_changed(self, ctx: ViewerContext) -> None:
        """Called after the user switched models (pins cleared, q at rest)."""


class BaseExtension:
    """No-op implementations of every :class:`ViewerExtension` method; override what you need."""

    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """No-op: the action is not taken (False)."""
        return False

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """No-op."""
        return None

    def draw_scene(self, ctx: ViewerContext) -> None:
        """No-op: nothing drawn in the scene."""
        return None

    def draw_ui(self, ctx: ViewerContext) -> None:
        """No-op: no imgui widgets."""
        return None

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """No HUD lines."""
        return []

    def help_lines(self) -> list[tuple[str, str]]:
        """No help rows."""
        return []

    def on_model_changed(self, ctx: ViewerContext) -> None:
        """No-op."""
        return None
