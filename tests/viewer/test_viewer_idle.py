"""Idle: the viewer draws a frame only when what it shows changes (issue 13 item 6).

The clock is injected (a counter the test moves), so nothing here depends on wall time or on
how busy the host is; the events are posted pygame events. ``app.drawn`` says whether the last
``frame()`` drew, ``app.frames_drawn`` counts the frames drawn.
"""

from __future__ import annotations

import numpy as np
import pygame
import pytest

import armik
from armik.control.session import Mode
from armik.viewer.app import SETTLE_FRAMES, ViewerApp

DT = 1.0 / 60.0


class FakeClock:
    """A clock that moves only when the test says so [s]."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock():
    return FakeClock()


def _open(monkeypatch, tmp_path, clock, extensions=()):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    return ViewerApp(list(armik.builtin_names()), initial_model=1, screenshot_dir=tmp_path,
                     clock=clock, extensions=extensions)


def _run(app, clock, n):
    """``n`` frames, 1/60 s apart on the fake clock; how many of them were drawn."""
    before = app.frames_drawn
    for _ in range(n):
        clock.t += DT
        app.frame(DT)
    return app.frames_drawn - before


def _settle(app, clock):
    """Frames until one is not drawn (the default view and imgui have settled)."""
    for _ in range(60):
        clock.t += DT
        app.frame(DT)
        if not app.drawn:
            return
    raise AssertionError("the viewer never went idle")


def test_idle_viewer_draws_nothing_until_a_key(monkeypatch, tmp_path, clock):
    from armik.cli.view import default_extensions

    app = _open(monkeypatch, tmp_path, clock, default_extensions(str(tmp_path)))
    with app:
        _settle(app, clock)
        assert _run(app, clock, 120) == 0  # two seconds with nothing happening
        assert app.frames >= 120  # the frames ran (events, IK, extensions) but drew nothing
        q0 = app.session.q.copy()
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_RIGHT, mod=0,
                                             unicode=""))
        clock.t += DT
        app.frame(DT)
        assert app.drawn
        assert not np.array_equal(app.session.q, q0)  # the key moved the joint, and was drawn
        # then SETTLE_FRAMES more frames, then idle again
        assert _run(app, clock, SETTLE_FRAMES + 10) == SETTLE_FRAMES


def test_a_pose_change_without_events_is_drawn(monkeypatch, tmp_path, clock):
    app = _open(monkeypatch, tmp_path, clock)
    with app:
        _settle(app, clock)
        q = app.session.q.copy()
        q[0] += 0.3
        app.session.set_q(q)  # as the timeline or a servo link does, no input event
        assert _run(app, clock, 1) == 1
        _settle(app, clock)
        q[0] += 1e-6  # far below a pixel: not a reason to draw
        app.session.set_q(q)
        assert _run(app, clock, 5) == 0


def test_a_message_is_drawn_while_it_fades_then_idle(monkeypatch, tmp_path, clock):
    app = _open(monkeypatch, tmp_path, clock)
    with app:
        _settle(app, clock)
        app.ctx.notify("hello", 1.0)
        drawn = _run(app, clock, 3 * 60)  # 3 s: the message shows, fades and goes
        assert drawn >= 2
        assert not app.message_lines(len)  # gone
        assert _run(app, clock, 60) == 0


def test_converged_ik_goes_idle(monkeypatch, tmp_path, clock):
    app = _open(monkeypatch, tmp_path, clock)
    with app:
        s = app.session
        if s.mode is not Mode.IK:
            s.toggle_mode()
        link = s.model.link_names[-1]
        q_goal = s.q.copy()
        q_goal[0] += 0.2
        target = s.model.forward(q_goal)[link][:3, 3]  # reachable: the tip at another pose
        s.add_pin(link, np.zeros(3), target)
        assert _run(app, clock, 1) == 1  # the pose moves towards the target: drawn
        s.settle()  # converge (the per-frame steps would take a while to get there)
        _settle(app, clock)  # IK runs every frame, but the pose no longer moves
        assert np.linalg.norm(s.pin_errors()) < 1e-4
        assert _run(app, clock, 60) == 0
        assert s.mode is Mode.IK and len(s.pins) == 1


def test_keep_pixels_draws_every_frame(monkeypatch, tmp_path, clock):
    app = _open(monkeypatch, tmp_path, clock)
    with app:
        _settle(app, clock)
        app.keep_pixels = True  # tests and captures that read every frame
        assert _run(app, clock, 5) == 5
        assert app.pixels is not None and app.pixels.shape == (540, 960, 3)
