"""Posing in the window (issue 13): direct drags, pins drawn over the skin, rotation rings,
planar chains dragged in their plane, the IK budget keys, and the scripting report."""

from __future__ import annotations

import json
import math

import numpy as np
import pygame
import pytest

import armik
from armik.control.session import Mode
from armik.viewer.app import ViewerApp
from armik.viewer.handles import ring_points, ring_radius
from armik.viewer.skin_view import SkinExtension

DT = 1.0 / 60.0
NAMES = list(armik.builtin_names())


@pytest.fixture
def app(monkeypatch, tmp_path):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    a = ViewerApp(NAMES, initial_model=NAMES.index("humanoid"), screenshot_dir=tmp_path,
                  extensions=[SkinExtension()])
    with a:
        a.keep_pixels = True
        a.frame(DT)
        a.frame(DT)
        yield a


def key(k, mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod, unicode=""))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=mod, unicode=""))


def mouse(kind, pos, button=1, mod=0):
    pos = (int(np.rint(pos[0])), int(np.rint(pos[1])))
    if kind == "down":
        e = pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=button, pos=pos, mod=mod)
    elif kind == "up":
        e = pygame.event.Event(pygame.MOUSEBUTTONUP, button=button, pos=pos, mod=mod)
    else:
        e = pygame.event.Event(pygame.MOUSEMOTION, pos=pos, rel=(0, 0), buttons=(1, 0, 0),
                               mod=mod)
    pygame.event.post(e)


def frames(app, n=1):
    for _ in range(n):
        app.frame(DT)


def px(app, p_world):
    x, y, _ = app.camera.project(np.asarray(p_world, dtype=np.float64), app.size)
    return x, y


def drag(app, start, goal, steps=10, mod=0):
    mouse("down", start, mod=mod)
    frames(app)
    for k in range(1, steps + 1):
        mouse("move", (start[0] + (goal[0] - start[0]) * k / steps,
                       start[1] + (goal[1] - start[1]) * k / steps), mod=mod)
        frames(app)


def hand_centre(s):
    """The centre of the right hand's first primitive, in the hand's frame [m]."""
    from armik.viewer.picking import geometry_transform

    link = next(k for k in s.model.links if k.name == "hand_r")
    return geometry_transform(link.geometry[0])[:3, 3]


def test_direct_drag_moves_the_pressed_point_and_shift_keeps_the_pin(app):
    s = app.session
    key(pygame.K_SPACE)
    frames(app)
    assert s.mode is Mode.IK and s.model.name == "humanoid"
    q0 = s.q.copy()
    palm = hand_centre(s)
    start = px(app, s.point_world("hand_r", palm))
    goal = (start[0] + 40, start[1] - 60)
    # a press on the skin over the hand starts nothing but a pick
    mouse("down", start)
    frames(app)
    assert s.pick is not None and s.pick.link == "hand_r" and s.pins == []
    mouse("up", start)
    frames(app)
    assert s.pins == [] and np.array_equal(s.q, q0)
    drag(app, start, goal)
    assert len(s.pins) == 1 and s.drag is not None and s.drag.temporary
    frames(app, 5)
    # the pressed point is under the cursor (view-plane drag, the IK converged each frame)
    gx, gy = px(app, s.pin_points_world()[0])
    assert math.hypot(gx - goal[0], gy - goal[1]) < 1.0
    assert s.residual() < 1e-4
    # the dragged target is drawn over the skin: the selected pin's yellow at the cursor
    r, g, b = (int(v) for v in app.pixels[int(goal[1]), int(goal[0])])
    assert r > 200 and g > 200 and b < 170, (r, g, b)
    mouse("up", goal)
    frames(app)
    assert s.pins == [] and s.drag is None
    assert np.abs(s.q - q0).max() > 0.05  # the pose stays
    # the same with Shift held: the pin stays
    start2 = px(app, s.point_world("hand_r", palm))
    drag(app, start2, (start2[0] - 30, start2[1]), mod=pygame.KMOD_LSHIFT)
    mouse("up", (start2[0] - 30, start2[1]), mod=pygame.KMOD_LSHIFT)
    frames(app)
    assert len(s.pins) == 1 and s.drag is None
    # Ctrl+Z undoes the kept drag as one step, then the first drag
    key(pygame.K_z, pygame.KMOD_LCTRL)
    frames(app)
    assert s.pins == []
    key(pygame.K_z, pygame.KMOD_LCTRL)
    frames(app)
    assert np.allclose(s.q, q0)


def test_pins_on_the_skin_are_drawn_on_top_with_a_halo(app):
    s = app.session
    key(pygame.K_SPACE)
    frames(app)
    centre = s.point_world("foot_l", (0.0, 0.0, 0.0))
    s.set_pick("foot_l", (0.0, 0.0, 0.0), centre)
    s.add_pin()
    s.selected_pin = None
    frames(app, 2)
    x, y = px(app, centre)
    r, g, b = (int(v) for v in app.pixels[round(y), round(x)])
    assert g > 170 and b > 170 and r < 120, (r, g, b)  # the cyan target, over the skin
    # the halo: a dark ring just outside the 6.5 px marker
    ring = [app.pixels[round(y + 8.0 * math.sin(a)), round(x + 8.0 * math.cos(a))]
            for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
    dark = sum(int(p.max()) < 60 for p in ring)
    assert dark >= 10, dark
    # a press on the target (drawn over the skin) grabs the pin, not the skin under it
    mouse("down", (x, y))
    frames(app)
    assert s.drag is not None and not s.drag.temporary and s.drag.pin == 0
    mouse("up", (x, y))
    frames(app)
    assert len(s.pins) == 1


def test_the_default_camera_and_report_repeat_from_run_to_run(tmp_path):
    """Two offscreen runs of `armik view humanoid --report` give the same camera matrices and
    links_px: a script can take pixels from a first run to drive a second."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "PYOPENGL_PLATFORM": "egl",
           "SDL_AUDIODRIVER": "dummy"}
    env.pop("DISPLAY", None)
    reports = []
    for k in range(2):
        out = tmp_path / f"r{k}.json"
        subprocess.run([sys.executable, "-m", "armik", "view", "humanoid", "--max-frames", "4",
                        "--report", str(out)], env=env, cwd=root, check=True, timeout=120,
                       capture_output=True)
        reports.append(json.loads(out.read_text()))
    a, b = reports
    assert a["camera"]["view"] == b["camera"]["view"]
    assert a["camera"]["projection"] == b["camera"]["projection"]
    assert a["links_px"] == b["links_px"] and a["window"] == [960, 540]
    x, y = a["links_px"]["head"]
    assert 0 <= x < 960 and 0 <= y < 540


def test_a_ring_turns_the_aim_of_the_desk_arm_gripper(app):
    s = app.session
    key(pygame.K_6)
    key(pygame.K_SPACE)
    frames(app)
    assert s.model.name == "desk_arm" and s.mode is Mode.IK
    link = "end_effector_link"
    s.set_pick(link, (0.0, 0.0, 0.0), s.point_world(link, (0.0, 0.0, 0.0)))
    key(pygame.K_a)
    frames(app)
    assert len(s.orients) == 1 and np.allclose(s.orients[0].direction, (1.0, 0.0, 0.0))
    centre = np.array(s.pins[0].target)
    r = ring_radius(app.camera, centre, app.size)
    ring = ring_points(centre, np.array([0.0, 1.0, 0.0]), r, 64)
    # grab the green (world y) ring at the sample best seen (farthest on screen from the
    # centre), then sweep the cursor a quarter turn around the centre on screen
    cx, cy = px(app, centre)
    onscreen = [px(app, p) for p in ring[:-1]]
    k0 = max(range(64), key=lambda k: math.hypot(onscreen[k][0] - cx, onscreen[k][1] - cy))
    path = [onscreen[(k0 + j) % 64] for j in range(0, 17)]
    mouse("down", path[0])
    frames(app)
    assert app.pointer.ring is not None and app.pointer.ring.axis[1] == 1.0
    for p in path[1:]:
        mouse("move", p)
        frames(app)
    mouse("up", path[-1])
    frames(app, 30)
    d = np.array(s.orients[0].direction)
    # a quarter turn about world y: the approach axis went from +x to straight up or down
    assert abs(d[1]) < 1e-9 and abs(abs(d[2]) - 1.0) < 0.05, d
    x_world = s.link_rotation(link)[:, 0]
    assert float(x_world @ d) > math.cos(math.radians(1.0))  # the gripper follows it
    key(pygame.K_z, pygame.KMOD_LCTRL)  # the whole turn is one undo step
    frames(app)
    assert np.allclose(s.orients[0].direction, (1.0, 0.0, 0.0))


def test_planar_chain_is_dragged_in_its_own_plane(monkeypatch, tmp_path):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    with ViewerApp(NAMES, initial_model=NAMES.index("planar3")) as a:
        frames(a, 2)
        a.camera = a.camera.orbit(0.4, -0.5)  # a slanted view: the view plane is not the chain's
        key(pygame.K_SPACE)
        frames(a)
        s = a.session
        tip = s.model.link_names[-1]
        start = px(a, s.point_world(tip, (0.0, 0.0, 0.0)))
        drag(a, start, (start[0] - 60, start[1] + 40))
        frames(a, 10)
        target = np.array(s.pins[0].target)
        normal = a.pointer.plane_normal(s.model)
        assert normal is not None
        pressed = np.array(s.pick.point_world)  # where the press hit the tip's surface
        # the target moved in the plane through the pressed point parallel to the chain's
        assert abs(float((target - pressed) @ normal)) < 1e-9
        assert np.linalg.norm(target - pressed) > 0.05
        assert s.residual() < 1e-6  # so the tip reaches it: no out-of-plane "error"


def test_report_has_the_documented_fields(app, tmp_path):
    s = app.session
    key(pygame.K_SPACE)
    frames(app)
    s.set_pick("foot_r", (0.0, 0.0, 0.0), s.point_world("foot_r", (0.0, 0.0, 0.0)))
    s.add_pin()
    frames(app)
    path = tmp_path / "report.json"
    app.write_report(path)
    rep = json.loads(path.read_text())
    assert rep["model"] == "humanoid" and rep["mode"] == "ik"
    assert rep["q_names"] == list(s.model.q_names) and len(rep["q"]) == s.model.dof
    assert rep["window"] == [960, 540]
    (pin,) = rep["pins"]
    assert pin["link"] == "foot_r" and pin["error"] < 1e-9 and len(pin["target"]) == 3
    V = np.array(rep["camera"]["view"])
    P = np.array(rep["camera"]["projection"])
    assert V.shape == (4, 4) and P.shape == (4, 4)
    # links_px: each link origin projected with view and projection, y down from the top
    for link, (x, y) in rep["links_px"].items():
        p = s.poses()[link][:3, 3]
        clip = P @ V @ np.append(p, 1.0)
        ndc = clip[:3] / clip[3]
        assert x == pytest.approx((ndc[0] + 1) / 2 * 960, abs=1e-6)
        assert y == pytest.approx((1 - ndc[1]) / 2 * 540, abs=1e-6)
        cx, cy = px(app, p)
        assert math.hypot(cx - x, cy - y) < 1e-6
    assert set(rep["links_px"]) == set(s.model.link_names)


def test_the_report_is_rewritten_each_time_the_ik_settles(app, tmp_path):
    """With a report path the window writes the report whenever the pose settles in a new
    state (a script waits for the IK by reading it), and not again while nothing changes."""
    s = app.session
    path = tmp_path / "settled.json"
    app.report_path = path
    key(pygame.K_SPACE)
    frames(app)
    s.set_pick("foot_r", (0.0, 0.0, 0.0), s.point_world("foot_r", (0.0, 0.0, 0.0)))
    s.add_pin()
    frames(app, 2)
    rep = json.loads(path.read_text())
    assert rep["ik"]["converged"] and not rep["dragging"] and len(rep["pins"]) == 1
    inode = path.stat().st_ino
    frames(app, 3)  # nothing changed: not written again
    assert path.stat().st_ino == inode
    start = px(app, s.point_world("hand_r", hand_centre(s)))
    drag(app, start, (start[0] + 40, start[1] - 50))
    for _ in range(200):
        if s.converged:
            break
        frames(app)
    frames(app)
    rep = json.loads(path.read_text())
    assert rep["ik"]["converged"] and rep["dragging"] and len(rep["pins"]) == 2
    assert rep["q"] == [float(v) for v in s.q] and rep["pins"][1]["error"] < 1e-6
    mouse("up", (start[0] + 40, start[1] - 50), mod=pygame.KMOD_SHIFT)
    frames(app, 2)
    after = json.loads(path.read_text())
    assert not after["dragging"] and len(after["pins"]) == 2 and after["q"] == rep["q"]
