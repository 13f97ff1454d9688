"""Per-frame geometry from vertex buffers: a whole frame (floor and shadow, model, axes, pins,
overlay marks and rings, skin) calls no immediate mode once its display lists exist, leaves no
buffer bound, and a batch with a non-finite vertex never reaches the rasteriser."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from OpenGL import GL

import armik
from armik.viewer import overlay
from armik.viewer.extension import ViewerContext
from armik.viewer.offscreen import OffscreenRenderer, default_camera
from armik.viewer.scene import SceneOptions, draw_scene
from armik.viewer.skin_view import SkinExtension

SIZE = (320, 180)


@pytest.fixture(scope="module")
def offscreen():
    with OffscreenRenderer(SIZE) as r:
        yield r


def _full_frame(r, model, q):
    """One frame with every per-frame piece the viewer draws; the pixels."""
    R = r.renderer
    cam = default_camera(model, SIZE)
    poses = model.forward(q)
    session = SimpleNamespace(model=model, q=q, poses=lambda: poses)
    ctx = ViewerContext(session=session, camera=cam, frame_size=SIZE)
    ctx.renderer = R
    skin = SkinExtension()
    skin.update(0.0, ctx)
    draw_scene(R, model, q, cam, SIZE, floor=r.floor_for(model),
               options=SceneOptions(axes=True, show_model=True, selected_link=model.link_names[1]))
    skin.draw_scene(ctx)
    tip = poses[model.link_names[-1]][:3, 3]
    R.draw_pins(tip[None], (tip + 0.05)[None], 0)
    overlay._marks(R, (tip + 0.1)[None], (1.0, 1.0, 1.0), 6.0)
    overlay._lines(R, np.array([[tip, tip + np.array([0.1, 0.0, 0.0])]]), (1.0, 0.0, 0.0), 2.0)
    px = R.read_pixels()
    import pygame

    pygame.display.flip()
    return px


@pytest.mark.parametrize("name", ["hand", "desk_arm"])
def test_a_frame_uses_no_immediate_mode_once_its_lists_exist(offscreen, name, monkeypatch):
    model = armik.load_model(name)
    q = model.rest_pose()
    first = _full_frame(offscreen, model, q)  # compiles the display lists (glBegin inside)
    calls = []
    for fn in ("glBegin", "glEnd", "glVertex3f", "glNewList"):
        real = getattr(GL, fn)
        monkeypatch.setattr(GL, fn, lambda *a, _fn=fn, _real=real: (calls.append(_fn),
                                                                      _real(*a))[1])
    before = offscreen.renderer.stream.uploads
    second = _full_frame(offscreen, model, q)
    assert calls == []
    assert offscreen.renderer.stream.uploads - before >= 5  # quad, axes, lines, discs...
    differ = np.argwhere((first != second).any(axis=-1))  # and the frame is the same
    assert len(differ) == 0, (f"{len(differ)} pixels differ, rows {differ[:, 0].min()}.."
                              f"{differ[:, 0].max()}, columns {differ[:, 1].min()}.."
                              f"{differ[:, 1].max()}, by up to "
                              f"{np.abs(first.astype(int) - second).max()}")
    assert GL.glGetIntegerv(GL.GL_ARRAY_BUFFER_BINDING) == 0
    for cap in (GL.GL_VERTEX_ARRAY, GL.GL_COLOR_ARRAY, GL.GL_NORMAL_ARRAY):
        assert not GL.glIsEnabled(cap)


def test_a_batch_with_a_non_finite_vertex_is_not_drawn(offscreen):
    R = offscreen.renderer
    model = armik.load_model("planar3")
    q = model.rest_pose()
    cam = default_camera(model, SIZE)

    def frame(segments):
        draw_scene(R, model, q, cam, SIZE, floor=offscreen.floor_for(model),
                   options=SceneOptions(show_model=False, grid=False, shadow=False))
        if segments is not None:
            R.draw_lines(segments, (1.0, 0.0, 0.0), 6.0)
        px = R.read_pixels()
        import pygame

        pygame.display.flip()
        return px

    empty = frame(None)
    seg = np.array([[[-0.3, 0.0, 0.3], [0.3, 0.0, 0.3]]])
    drawn = frame(seg)
    red = (drawn[..., 0].astype(int) - drawn[..., 1]) > 100
    assert red.sum() > 50  # the line is there
    rejected = R.stream.rejected
    bad = seg.copy()
    bad[0, 1, 0] = np.nan
    assert np.array_equal(frame(bad), empty)
    huge = seg.copy()
    huge[0, 0, 2] = np.inf
    assert np.array_equal(frame(huge), empty)
    assert R.stream.rejected == rejected + 2
