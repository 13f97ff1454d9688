"""The timeline inside the real viewer (SDL offscreen window): keys posted as pygame events,
then the session's pose, the HUD and the drawn timeline checked."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from armik.anim.sampler import ClipSampler
from armik.control.session import PosingSession
from armik.viewer.app import ViewerApp
from armik.viewer.input import help_lines
from armik.viewer.messages import MESSAGE_ROOM
from armik.viewer.timeline import PANEL_H, TimelineExtension
from armik.viewer.video import RecordingExtension

DT = 1.0 / 30.0


def key(k, mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod, unicode=""))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=mod, unicode=""))


@pytest.fixture
def app(monkeypatch, tmp_path):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    tl = TimelineExtension(tmp_path / "clip.toml")
    a = ViewerApp(["planar3"], extensions=[tl, RecordingExtension(tmp_path)])
    with a:
        a.keep_pixels = True
        a.frame(DT)
        yield a, tl


def test_timeline_in_the_window(app, tmp_path):
    a, tl = app
    s: PosingSession = a.session
    key(pygame.K_k)  # key 0 at 0 s from the rest pose
    a.frame(DT)
    s.set_q([0.8, -0.6, 0.4])
    key(pygame.K_k)  # key 1 at 1 s
    a.frame(DT)
    assert [k.time for k in tl.clip.keys] == [0.0, 1.0]
    key(pygame.K_b)  # back to key 1, then key 0
    key(pygame.K_b)
    a.frame(DT)
    np.testing.assert_allclose(s.q, [0.0, 0.0, 0.0])
    key(pygame.K_RETURN)  # play
    for _ in range(15):
        a.frame(DT)
    assert tl.playing
    np.testing.assert_allclose(s.q, ClipSampler(tl.clip).pose(tl.playhead), atol=1e-12)
    assert 0.4 < tl.playhead < 0.6
    key(pygame.K_RETURN)  # pause
    key(pygame.K_PERIOD, pygame.KMOD_SHIFT)  # +1 s (Shift+.)
    a.frame(DT)
    assert not tl.playing and tl.playhead == pytest.approx(1.0 + 15 * DT, abs=0.05)
    key(pygame.K_s, pygame.KMOD_CTRL)
    a.frame(DT)
    assert (tmp_path / "clip.toml").exists()

    # the bar is drawn where the layout says: the red playhead line inside it
    w, h = a.size
    top = int(h - MESSAGE_ROOM - PANEL_H)
    panel = a.pixels[top:top + int(PANEL_H), 8:w - 316].astype(int)
    red = (panel[..., 0] > 180) & (panel[..., 1] < 110) & (panel[..., 2] < 110)
    assert red.sum() > 10
    cols = np.flatnonzero(red.any(axis=0))
    x_expected = (tl.playhead / tl.visible_span()) * (w - 316 - 8 - 16)  # minus window padding
    assert abs(cols.mean() - x_expected) < 25
    assert any("clip: 2 keys" in line for line in tl.hud_lines(a.ctx))


def test_every_animation_key_is_in_the_help_overlay():
    rows = dict(help_lines())
    for label in ("K / Shift+K", "Enter", "O", ", / .", "Alt+, / Alt+.", "N / B",
                  "Ctrl+S / Ctrl+O", "F9"):
        assert label in rows, label
    assert "Shift: 1 s" in rows[", / ."]
    assert TimelineExtension().help_lines() == [("timeline bar",
                                                 "click or drag to move the playhead")]


def test_f9_in_the_window_records_an_mp4(app, tmp_path):
    import imageio_ffmpeg

    a, _ = app
    rec = a.extensions[1]
    key(pygame.K_F9)
    for _ in range(12):
        a.frame(DT)
    key(pygame.K_F9)
    a.frame(DT)
    assert rec.last_path is not None and rec.last_path.exists()
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(rec.last_path))
    assert n >= 1 and secs > 0
    gen = imageio_ffmpeg.read_frames(str(rec.last_path))
    assert tuple(next(gen)["size"]) == a.size


def test_clicking_the_bar_moves_the_playhead(app):
    a, tl = app
    for q in ([0.0, 0.0, 0.0], [0.5, 0.5, 0.5], [1.0, 0.0, -0.5]):
        a.session.set_q(q)
        key(pygame.K_k)
        a.frame(DT)
    assert tl.clip.end == 2.0 and tl.playhead == 3.0
    w, h = a.size
    top = h - MESSAGE_ROOM - PANEL_H
    # the bar is the second row of the panel; aim at 1.0 s of the visible span
    y = top + PANEL_H - 16
    x0, width = 8 + 8, w - 316 - 8 - 16
    x = x0 + width * 1.0 / tl.visible_span()
    for kind, button in ((pygame.MOUSEMOTION, None), (pygame.MOUSEBUTTONDOWN, 1),
                         (pygame.MOUSEBUTTONUP, 1)):
        ev = dict(pos=(int(x), int(y)))
        if button is None:
            ev.update(rel=(0, 0), buttons=(0, 0, 0))
        else:
            ev.update(button=button)
        pygame.event.post(pygame.event.Event(kind, **ev))
        a.frame(DT)
    assert tl.playhead == pytest.approx(1.0, abs=0.1)
    np.testing.assert_allclose(a.session.q, ClipSampler(tl.clip).pose(tl.playhead), atol=1e-9)


def test_quitting_with_unsaved_keys_asks_then_keeps_a_recovery_file(app, tmp_path, capsys):
    from armik.model.clipfile import load_clip

    a, _tl = app
    s: PosingSession = a.session
    key(pygame.K_k)
    s.set_q([0.5, 0.2, -0.3])
    key(pygame.K_k)
    a.frame(DT)
    key(pygame.K_q)
    assert a.frame(DT) is True  # held: the keys are not saved
    assert any("2 unsaved clip keys (planar3)" in m for m in a.ctx.active_messages())
    key(pygame.K_ESCAPE)  # again, within 5 s: quits
    assert a.frame(DT) is False
    a.close()
    err = capsys.readouterr().err
    recovery = tmp_path / "armik_planar3.recovery.clip.toml"
    assert f"2 unsaved clip keys of 'planar3' kept in {recovery}" in err
    assert err.count("\n") == 1
    clip = load_clip(recovery, s.model)
    assert [k.time for k in clip.keys] == [0.0, 1.0]
    np.testing.assert_allclose(clip.keys[1].q, [0.5, 0.2, -0.3])
    a.open()  # for the fixture's own close


def test_saved_keys_quit_at_once_and_leave_no_recovery_file(app, tmp_path):
    a, tl = app
    key(pygame.K_k)
    a.frame(DT)
    key(pygame.K_s, pygame.KMOD_CTRL)
    a.frame(DT)
    assert (tmp_path / "clip.toml").exists()
    key(pygame.K_q)
    assert a.frame(DT) is False
    assert tl.on_exit(a.ctx) == []
    assert not list(tmp_path.glob("*.recovery.clip.toml"))
def test_a_clips_props_are_drawn_in_the_window_and_ride_with_the_gripper(monkeypatch, tmp_path):
    """desk_arm_pick_place in the viewer's timeline: the block is drawn (red pixels the same
    frame without the clip lacks) where the clip puts it, on the desk at the start and in the
    gripper, 6 cm up, at 4.7 s."""
    from armik.model.clipfile import load_clip

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    clip = load_clip("desk_arm_pick_place")
    tl = TimelineExtension(tmp_path / "clip.toml", clip=clip)
    a = ViewerApp(["desk_arm"], extensions=[tl])

    def red():
        f = a.pixels.astype(int)
        return (f[..., 0] > 150) & (f[..., 1] < 110) & (f[..., 2] < 100)

    with a:
        a.keep_pixels = True
        a.frame(DT)
        for t in (0.0, 4.7):
            tl._set_playhead(a.ctx, t)
            a.frame(DT)
            with_block = red()
            scene = tl.prop_scene(a.ctx)
            centre = scene.poses(t, a.session.poses())["prop:block"][:3, 3]
            tl.clip = None  # the same pose without the clip: no block
            a.frame(DT)
            block = with_block & ~red()
            tl.clip = clip
            assert block.sum() > (300 if t == 0.0 else 100), (t, block.sum())  # held: the
            # fingers hide part of it
            x, y, _ = a.ctx.camera.project(centre, a.ctx.frame_size)
            ys, xs = np.nonzero(block)
            # within the block's own size on screen (the fingers hide a side of it when held)
            assert abs(xs.mean() - x) < 30 and abs(ys.mean() - y) < 30, (t, xs.mean(), x)
        assert centre[2] > 0.08  # lifted: the test looked at the block in the air
