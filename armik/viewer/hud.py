"""Heads-up text: what the HUD says (pure formatting) and drawing it (pygame.font -> GL).

:func:`hud_lines` turns a session's state into the HUD's lines (mode, model, pins and IK
residual [m], damping, the IK time budget per frame and the steps it ran, FPS, selection and
its value). :class:`TextOverlay`
draws lines of text into the current GL frame with ``glWindowPos2i`` + ``glDrawPixels``; each
distinct block of text is rendered once and cached.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from armik.core.spec import JointKind


def format_joint_value(kind: JointKind, value: float) -> str:
    """A q entry as the UI shows it: degrees for revolute and ball, millimetres for prismatic."""
    if kind is JointKind.PRISMATIC:
        return f"{value:+.3f} m"
    return f"{math.degrees(value):+.1f} deg"


def hud_lines(session: Any, fps: float | None = None) -> list[str]:
    """The HUD's lines for a :class:`armik.control.session.PosingSession`, kept to three:
    mode, model and FPS; pins (IK residual [m]), damping and steps; the selection."""
    s = session
    head = f"{s.mode.label} mode  |  {s.model.name} ({s.model.dof} dof)"
    lines = [head + (f"  |  {fps:.0f} FPS" if fps is not None else "")]
    n = len(s.pins)
    pins = f"pins {n}  residual {s.residual():.4f} m" if n else "pins 0"
    if getattr(s, "orients", None):
        worst = math.degrees(float(s.orient_errors().max()))
        pins += f"  orient {len(s.orients)} ({worst:.1f} deg)"
    ik = f"IK {1e3 * s.budget_s:.3g} ms/frame"
    if s.mode.value == "ik" and (n or getattr(s, "orients", None)):
        ik += f" ({s.last_steps} steps{', converged' if s.converged else ''})"
    lines.append(f"{pins}  |  damping {s.damping:.2g}  |  {ik}")
    sel = []
    entry = s.selected_entry()
    if entry is not None:
        value = format_joint_value(entry.value_kind, float(s.q[entry.index]))
        sel.append(f"{entry.label} = {value}")
    if s.selected_link is not None:
        sel.append(f"link {s.selected_link}")
    if s.selected_pin is not None and s.selected_pin < n:
        pin = s.pins[s.selected_pin]
        err = s.pin_errors()[s.selected_pin]
        sel.append(f"pin {s.selected_pin + 1} on {pin.link} error {err:.4f} m")
    if sel:
        lines.append("  |  ".join(sel))
    return lines


class TextOverlay:
    """Draws text blocks with a translucent background into the GL back buffer."""

    def __init__(self, font_size: int = 19) -> None:
        self.font_size = font_size
        self._font: Any = None
        self._cache: dict[tuple[tuple[str, ...], int], tuple[int, int, bytes]] = {}

    def _render(self, lines: tuple[str, ...], width_min: int) -> tuple[int, int, bytes]:
        key = (lines, width_min)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        import pygame

        if self._font is None:
            pygame.font.init()
            self._font = pygame.font.Font(None, self.font_size)
        font = self._font
        pad, gap = 8, 2
        surfs = [font.render(t, True, (235, 238, 242)) for t in lines]
        w = max([width_min] + [s.get_width() for s in surfs]) + 2 * pad
        h = sum(s.get_height() + gap for s in surfs) + 2 * pad - gap
        block = pygame.Surface((w, h), pygame.SRCALPHA)
        block.fill((16, 18, 22, 175))
        y = pad
        for s in surfs:
            block.blit(s, (pad, y))
            y += s.get_height() + gap
        data = pygame.image.tobytes(block, "RGBA", True)
        if len(self._cache) > 256:
            self._cache.clear()
        out = self._cache[key] = (w, h, data)
        return out

    def draw(
        self,
        lines: Sequence[str],
        size: tuple[int, int],
        *,
        x: int = 10,
        y: int = 10,
        anchor: str = "top-left",
        width_min: int = 0,
    ) -> tuple[int, int]:
        """Draw ``lines`` with their block's corner at (x, y) pixels from the ``anchor`` corner
        ("top-left", "top-right", "bottom-left", "bottom-right", or "center"). Returns (w, h)."""
        from OpenGL import GL

        if not lines:
            return (0, 0)
        w, h, data = self._render(tuple(lines), width_min)
        W, H = size
        left = W - x - w if anchor.endswith("right") else x
        bottom = H - y - h if anchor.startswith("top") else y
        if anchor == "center":
            left, bottom = (W - w) // 2, (H - h) // 2
        GL.glUseProgram(0)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDisable(GL.GL_LIGHTING)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        # glWindowPos cannot start outside the window: clip the block's bottom rows instead.
        skip = max(0, -bottom)
        GL.glPixelStorei(GL.GL_UNPACK_SKIP_ROWS, skip)
        GL.glWindowPos2i(max(0, left), max(0, bottom))
        GL.glDrawPixels(w, h - skip, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, data)
        GL.glPixelStorei(GL.GL_UNPACK_SKIP_ROWS, 0)
        GL.glEnable(GL.GL_DEPTH_TEST)
        return (w, h)
