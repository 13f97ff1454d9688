"""The skin extension inside the real viewer app (offscreen window, imgui panel, keys posted)."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from armik.skin.blend import SkinMethod
from armik.viewer.app import ViewerApp
from armik.viewer.skin_view import SkinDisplay, SkinExtension

from .conftest import skin_mask

DT = 1.0 / 60.0


@pytest.fixture
def app(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    ext = SkinExtension()
    a = ViewerApp(["hand", "planar3"], extensions=[ext], size=(640, 360))
    with a:
        a.keep_pixels = True
        a.frame(DT)
        yield a, ext


def _press(k):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=0, unicode=""))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=0, unicode=""))


def _skin_fraction(px):
    return float(skin_mask(px.reshape(-1, 3)[::3]).mean())


def test_v_cycles_the_display_in_the_running_viewer(app):
    a, ext = app
    assert ext.display is SkinDisplay.SKIN and a.ctx.show_model is False
    seen = []
    for _ in range(3):
        _press(pygame.K_v)
        a.frame(DT)
        seen.append((ext.display, a.ctx.show_model))
    assert seen == [(SkinDisplay.BOTH, False), (SkinDisplay.SKELETON, True),
                    (SkinDisplay.SKIN, False)]
    assert any("skin" in m for m in a.ctx.active_messages())


def test_skin_is_drawn_and_moves_with_the_pose_in_the_viewer(app):
    a, ext = app
    a.frame(DT)
    rest = a.pixels.copy()
    assert _skin_fraction(rest) > 0.01
    mesh = ext.mesh_for(a.session.model)
    before = mesh.positions.copy()
    q = a.session.q.copy()
    q[a.session.model.joint_slice("index_mcp")] = 1.4
    a.session.q = q  # as a slider drag would
    a.frame(DT)
    moved = np.linalg.norm(mesh.positions - before, axis=1)
    index = np.char.startswith(np.array(mesh.skin.bones)[mesh.skin.influences.dominant], "index")
    assert moved[index].max() > 0.03 and np.median(moved[~index]) == 0.0
    assert np.abs(a.pixels.astype(int) - rest.astype(int)).max(axis=2).mean() > 0.05


def test_switching_to_a_model_without_a_skin_shows_its_primitives(app):
    a, ext = app
    _press(pygame.K_2)
    a.frame(DT)
    a.frame(DT)
    assert a.session.model.name == "planar3"
    assert ext.mesh_for(a.session.model) is None and a.ctx.show_model is True
    assert ext.hud_lines(a.ctx) == []
    _press(pygame.K_v)  # V says so instead of silently changing a mode that does nothing
    a.frame(DT)
    assert ext.display is SkinDisplay.SKIN
    assert "no skin for model 'planar3'" in a.ctx.active_messages()


def test_dual_quaternion_choice_changes_the_deformation(app):
    a, ext = app
    mesh = ext.mesh_for(a.session.model)
    q = a.session.q.copy()
    q[a.session.model.joint_slice("wrist")] = [0.0, 0.0, 0.5]  # twist the wrist
    a.session.q = q
    a.frame(DT)
    lbs = mesh.positions.copy()
    mesh.method = SkinMethod.DUAL_QUATERNION
    a.frame(DT)
    assert np.abs(mesh.positions - lbs).max() > 1e-4
    assert ext.hud_lines(a.ctx)[0].startswith("skin: skin, dual quaternion, ")


def test_clicks_pick_the_nearer_of_skin_and_primitives(app):
    from armik.viewer.pointer import pick_nearest

    a, ext = app
    s = a.session
    poses = s.model.forward(s.q)
    T = poses["middle_2"]
    x, y, _ = a.camera.project(T[:3, 3] + T[:3, 0] * 0.01, a.size)  # over the middle finger
    ray = a.camera.pick_ray(x, y, a.size)
    prim = a.pick_scene.pick(ray, poses)
    skin = ext.pick(ray, a.ctx)
    assert skin is not None and skin.link.startswith("middle_")
    hit = pick_nearest(a, ray)
    want = skin if prim is None or skin.t < prim.t else prim
    assert (hit.link, hit.t) == (want.link, want.t)
    assert prim is None or hit.t <= prim.t  # never a hit behind the primitives
    assert prim is None or skin.t < prim.t  # here the skin lies over the primitives
    Th = poses[hit.link]  # the pin point is in the frame of the link it names
    np.testing.assert_allclose(Th[:3, :3] @ hit.point_link + Th[:3, 3], hit.point_world,
                               atol=1e-9)
    ext.display = SkinDisplay.SKELETON  # skin hidden: primitives only
    assert ext.pick(ray, a.ctx) is None
    again = pick_nearest(a, ray)
    assert (again is None) == (prim is None) and (prim is None or again.t == prim.t)
