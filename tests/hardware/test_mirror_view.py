"""The mirror's viewer extension: T/E/G keys through the ArmLink, HUD lines, follow mode."""

from __future__ import annotations

import time

import numpy as np
import pytest

import armik
from armik.cli.hardware_view import MirrorExtension
from armik.hardware.arm import Arm
from armik.hardware.link import HardwareLink
from armik.hardware.stream import Stream
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext
from armik.viewer.input import Action

from .conftest import sim_for, wait_for

pytestmark = pytest.mark.timeout(60)


class Session:
    """The part of the posing session the extension uses."""

    def __init__(self, dof):
        self.q = np.zeros(dof)

    def set_q(self, q, *, record=True):
        self.q = np.array(q, dtype=float)


@pytest.fixture
def planar_mirror(planar_cfg, catalog, serve):
    """(model, sim bus, link): planar3 streamed to a sim bus on a pty."""
    model = armik.load_model("planar3")
    bus = sim_for(planar_cfg)
    port = serve(bus)
    with Arm(planar_cfg, catalog, port=port, retries=5) as arm, \
            Stream(arm, lost_after=5) as stream:
        yield model, bus, HardwareLink(stream, [0, 1, 2], model.dof)


def test_keys_hud_and_follow(planar_cfg, planar_mirror):
    model, bus, link = planar_mirror
    ext = MirrorExtension(link)
    ctx = ViewerContext(session=Session(model.dof), camera=Camera(), link=link)
    wait_for(lambda: link.status().torque_on and link.status().rate_hz > 0, 5, "streaming")
    wait_for(lambda: link.status().servos[0].temperature_c is not None, 5, "health")
    hud = ext.hud_lines(ctx)
    assert hud[0].startswith("bus ") and "torque on" in hud[0]
    assert hud[1].split()[:2] == ["1", "j1"] and hud[1].split()[3] == "C"
    assert len(hud) == 4

    assert ext.on_action(Action.EMERGENCY_STOP, ctx)
    assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)
    assert "EMERGENCY STOP" in ctx.active_messages()[-1]

    assert ext.on_action(Action.TOGGLE_FOLLOW, ctx)
    bus.servo(3).move_by_hand(512)  # 45 deg by hand
    # the viewer sets its pose to link.read() in follow mode (the window test below)
    wait_for(lambda: abs(link.read()[2] - np.pi / 4) < 2e-3, 5, "the link to follow the arm")
    assert "FOLLOW" in ext.hud_lines(ctx)[0]

    assert ext.on_action(Action.TOGGLE_TORQUE, ctx)  # torque on from where the arm is
    wait_for(lambda: all(bus.servo(i).torque_on for i in planar_cfg.ids), 5, "torque on")
    for _ in range(20):
        link.send(ctx.session.q)
        time.sleep(0.01)
    assert abs(bus.servo(3).read_register("Goal Position") - (2048 + 512)) <= 1
    assert not ext.on_action(Action.QUIT, ctx)
    assert [k for k, _ in ext.help_lines()] == ["T", "E", "G"]


def key(k):
    import pygame

    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=0, unicode=""))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=0, unicode=""))


def test_real_viewer_window_mirrors_to_the_sim(planar_cfg, planar_mirror, monkeypatch):
    """The viewer app on SDL's offscreen driver with the real link: slider pose reaches the
    servos, E / T / G keys act on them, the HUD carries the bus lines."""
    import pygame

    from armik.viewer.app import ViewerApp

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    model, bus, link = planar_mirror
    app = ViewerApp([model], link=link, extensions=[MirrorExtension(link)])
    with app:
        app.frame(1 / 60)
        app.session.set_entry(1, np.radians(20.0))
        want = 2048 + round(20 / 360 * 4096)

        def frame_until(cond):
            for _ in range(400):
                app.frame(1 / 60)
                if cond():
                    return True
                time.sleep(0.005)
            return False

        assert frame_until(lambda: bus.servo(2).read_register("Goal Position") == want)
        assert frame_until(lambda: app.ctx.ghost_q is not None
                           and abs(app.ctx.ghost_q[1] - np.radians(20)) < 3e-3)
        top, _ = app.hud_text()
        assert any(line.startswith("bus ") and "torque on" in line for line in top)
        key(pygame.K_e)
        app.frame(1 / 60)
        assert not any(bus.servo(i).torque_on for i in planar_cfg.ids)
        key(pygame.K_t)
        assert frame_until(lambda: all(bus.servo(i).torque_on for i in planar_cfg.ids))
        key(pygame.K_g)
        bus_moved = False

        def followed():
            nonlocal bus_moved
            if not bus_moved and not any(bus.servo(i).torque_on for i in planar_cfg.ids):
                bus.servo(1).move_by_hand(-256)  # -22.5 deg
                bus_moved = True
            return bus_moved and abs(app.session.q[0] - np.radians(-22.5)) < 3e-3

        assert frame_until(followed)


def test_the_mirrors_frame_cap_sleeps_out_each_frame(monkeypatch):
    """armik mirror caps the viewer at MIRROR_MAX_FPS so it leaves the CPU and the GIL to the
    stream and the sim: with a clock that does not move (every frame drawn in no time) each
    frame is followed by a sleep of the whole budget; a late frame is not caught up."""
    from armik.cli.hardware import MIRROR_MAX_FPS
    from armik.viewer.app import ViewerApp

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    now = [100.0]
    slept: list[float] = []

    def sleep(dt):
        slept.append(dt)
        now[0] += dt

    monkeypatch.setattr("armik.viewer.app.time.sleep", sleep)
    app = ViewerApp([armik.load_model("planar3")], clock=lambda: now[0])
    with app:
        # every frame drawn, as with the mirror's arm link (without one, an unchanging view
        # would idle: run() then waits for events instead of drawing, see test_viewer_idle)
        app.keep_pixels = True
        app.run(max_frames=5, max_fps=MIRROR_MAX_FPS)
        assert slept == pytest.approx([1 / MIRROR_MAX_FPS] * 4)
        slept.clear()
        real_frame = app.frame

        def slow_frame():  # each frame takes two budgets
            now[0] += 2 / MIRROR_MAX_FPS
            return real_frame()

        app.frame = slow_frame
        app.run(max_frames=9)
        assert slept == []  # no cap asked: no sleep
        app.run(max_frames=13, max_fps=MIRROR_MAX_FPS)
        assert slept == [0.0] * 3  # late frames: no sleep, and no burst afterwards
