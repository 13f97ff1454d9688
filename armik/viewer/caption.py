"""Titles on video frames (``armik render --title``): composited on the read-back pixels.

:class:`Caption` renders its text once with ``pygame.font`` (no GL, no system font needed) and
blends it into each (H, W, 3) uint8 frame: a title card for the first ``card_s`` seconds (the
text large, centred, on a darkened frame, fading out), then a caption band at the bottom. The
blending is plain numpy on the frame, so a video and its PNG frames show the same pixels.
"""

from __future__ import annotations

import numpy as np

#: How the title card fades into the clip [s] (the card shows, then fades over this long).
FADE_S = 0.5


def _text_mask(text: str, px: int) -> np.ndarray:
    """Anti-aliased coverage (h, w) float32 0..1 of ``text`` at a font size of ``px``."""
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    font = pygame.font.Font(None, px)
    surf = font.render(text, True, (255, 255, 255), (0, 0, 0))  # white on black: coverage
    rgb = pygame.surfarray.array3d(surf).astype(np.float32)  # (w, h, 3)
    return np.ascontiguousarray(rgb[:, :, 0].T / 255.0)


def _fit(text: str, px: int, width: int) -> np.ndarray:
    """The text mask at ``px``, made smaller until it fits in ``width`` [px]."""
    mask = _text_mask(text, px)
    while mask.shape[1] > width and px > 12:
        px = int(px * 0.9)
        mask = _text_mask(text, px)
    return mask[:, :width]


class Caption:
    """``text`` over frames of ``size`` (w, h) [px]: a title card lasting ``card_s`` [s]
    (0: none), and the caption band for the rest of the video."""

    def __init__(self, text: str, size: tuple[int, int], card_s: float = 1.5) -> None:
        self.text = text
        self.size = (int(size[0]), int(size[1]))
        self.card_s = card_s
        w, h = self.size
        self.big = _fit(text, max(24, h // 8), int(0.9 * w))
        self.small = _fit(text, max(16, h // 18), int(0.9 * w))

    def card_weight(self, t: float) -> float:
        """How much of the title card shows at video time ``t`` [s]: 1, then a fade to 0."""
        if self.card_s <= 0.0:
            return 0.0
        if t <= self.card_s:
            return 1.0
        return float(np.clip(1.0 - (t - self.card_s) / FADE_S, 0.0, 1.0))

    def apply(self, frame: np.ndarray, t: float) -> np.ndarray:
        """``frame`` (H, W, 3 uint8) with the title at video time ``t`` [s] (a new array)."""
        out = frame.astype(np.float32)
        w, h = self.size
        card = self.card_weight(t)
        if card < 1.0:
            self._band(out, 1.0 - card)
        if card > 0.0:
            out *= 1.0 - 0.55 * card  # darken the frame behind the card
            mh, mw = self.big.shape
            y0, x0 = (h - mh) // 2, (w - mw) // 2
            region = out[y0:y0 + mh, x0:x0 + mw]
            a = (card * self.big)[:, :, None]
            region[:] = region * (1.0 - a) + 255.0 * a
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def _band(self, out: np.ndarray, weight: float) -> None:
        w, h = self.size
        mh, mw = self.small.shape
        pad = max(6, mh // 3)
        y1 = h - pad
        y0 = y1 - mh - 2 * pad
        band = out[y0:y1]
        band *= 1.0 - 0.5 * weight  # a translucent dark band
        x0 = (w - mw) // 2
        region = out[y0 + pad:y0 + pad + mh, x0:x0 + mw]
        a = (weight * self.small)[:, :, None]
        region[:] = region * (1.0 - a) + 250.0 * a
