"""The viewer on a served arm: the mirror's T/E/G keys and HUD through a RemoteLink (the same
ArmLink seam a local port uses), and ``armik mirror --remote`` with its window (offscreen)."""

from __future__ import annotations

import numpy as np
import pytest

import armik
from armik.cli.hardware_view import MirrorExtension
from armik.control.io import JointSink, JointSource
from armik.net.client import RemoteArm, RemoteLink
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext
from armik.viewer.input import Action

from .conftest import Proc, served, sim_for, wait_for

pytestmark = pytest.mark.timeout(240)
IDS = (1, 2, 3)


class Session:
    def __init__(self, dof):
        self.q = np.zeros(dof)

    def set_q(self, q, *, record=True):
        self.q = np.array(q, dtype=float)


def test_keys_and_hud_through_a_remote_link(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    model = armik.load_model("planar3")
    with served(serve(bus)) as (_, ep), RemoteArm(ep) as arm:
        # the served arm in servo order is a JointSink/JointSource pair (a teleop follower)
        assert isinstance(arm, JointSink) and isinstance(arm, JointSource)
        link = RemoteLink(arm, [0, 1, 2], model.dof)
        link.send(np.radians([15.0, 0.0, 0.0]))
        link.start()
        wait_for(lambda: all(bus.servo(i).torque_on for i in IDS), 60, "torque on")
        ext = MirrorExtension(link)
        ctx = ViewerContext(session=Session(model.dof), camera=Camera(), link=link)
        wait_for(lambda: link.status().torque_on and link.status().rate_hz > 0, 30, "streaming")
        assert ext.hud_lines(ctx)[0].startswith("bus ") and "torque on" in ext.hud_lines(ctx)[0]
        wait_for(lambda: link.read() is not None and abs(link.read()[0] - np.radians(15)) < 0.01,
                 60, "the present pose read back")
        assert abs(arm.read()[0] - np.radians(15)) < 0.01

        assert ext.on_action(Action.EMERGENCY_STOP, ctx)
        wait_for(lambda: not any(bus.servo(i).torque_on for i in IDS), 30, "e-stop")
        wait_for(lambda: not link.status().torque_on, 30, "the status to say so")

        assert ext.on_action(Action.TOGGLE_TORQUE, ctx)  # on again, from where the arm is
        wait_for(lambda: all(bus.servo(i).torque_on for i in IDS), 30, "torque on again")

        assert ext.on_action(Action.TOGGLE_FOLLOW, ctx)
        wait_for(lambda: link.status().following and not any(bus.servo(i).torque_on
                                                             for i in IDS), 30, "follow")
        bus.servo(2).move_by_hand(200)  # moved by hand: the link reads it
        wait_for(lambda: link.read()[1] > np.radians(15), 30, "the hand move read back")


def test_mirror_remote_with_its_window(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus)) as (_, ep):
        saw_torque = []
        # glibc's tcache and fastbins off: a stray write into freed memory (Mesa 22.3's
        # rasteriser threads unlocking a freed fence: issue 16's SIGSEGV, see
        # benchmarks/llvmpipe_fence_race.py) breaks an unsorted-bin pointer that the next
        # malloc checks, instead of landing unseen in a tcache entry
        m = Proc("mirror", "--remote", ep, "--max-frames", "400",
                 extra_env={"SDL_VIDEODRIVER": "offscreen",
                            "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0:glibc.malloc.mxfast=0"})

        def check() -> bool:
            if all(bus.servo(i).torque_on for i in IDS):
                saw_torque.append(True)
            return bool(saw_torque) or m.p.poll() is not None

        wait_for(check, 120, "torque on once the window is up")
        rc = m.wait(180)
        assert rc == 0, m.text()
        assert saw_torque, m.text()
        wait_for(lambda: not any(bus.servo(i).torque_on for i in IDS), 30, "torque off at exit")


def test_the_viewer_on_a_served_arm_calls_gl_only_from_its_own_thread(planar_cfg, serve,
                                                                       monkeypatch):
    """The windowed mirror on a served arm in one process: Zenoh's callback threads and the
    heartbeat run beside the viewer while it draws; every GL call (armik's and imgui's, both
    through PyOpenGL) must come from the thread that made the context, or the driver's state
    can be corrupted (suspect (c) of the mirror --remote SIGSEGV)."""
    import threading

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    from armik.viewer.window import prepare_gl_platform

    prepare_gl_platform()
    from OpenGL import GL

    from armik.viewer.app import ViewerApp

    main = threading.get_ident()
    calls = {"main": 0}
    off: list[tuple[str, str]] = []

    def watch(name, real):
        def wrapped(*args, **kwargs):
            if threading.get_ident() == main:
                calls["main"] += 1
            else:
                off.append((name, threading.current_thread().name))
            return real(*args, **kwargs)
        return wrapped

    for name in dir(GL):
        fn = getattr(GL, name)
        if name.startswith("gl") and callable(fn):
            monkeypatch.setattr(GL, name, watch(name, fn))
    bus = sim_for(planar_cfg)
    model = armik.load_model("planar3")
    with served(serve(bus)) as (_, ep), RemoteArm(ep) as arm:
        link = RemoteLink(arm, [0, 1, 2], model.dof)
        ext = MirrorExtension(link, on_ready=link.start)
        states = arm._states
        with ViewerApp([model], link=link, extensions=[ext]) as app:
            app.keep_pixels = True
            for _ in range(30):
                app.frame(1 / 60)
            wait_for(lambda: (app.frame(1 / 60) or True) and arm._states > states + 50, 60,
                     "state samples arriving while the window draws")
    assert calls["main"] > 1000  # the watch sees the viewer's calls
    assert off == []
