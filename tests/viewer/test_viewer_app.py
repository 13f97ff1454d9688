"""The real viewer window on SDL's offscreen driver: posted events in, state and pixels out."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pygame
import pytest

import armik
from armik.control.session import Mode
from armik.viewer.app import ViewerApp
from armik.viewer.capture import load_png

DT = 1.0 / 60.0


@pytest.fixture
def app(monkeypatch, tmp_path):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    a = ViewerApp(list(armik.builtin_names()), initial_model=1, screenshot_dir=tmp_path)
    with a:
        a.keep_pixels = True
        a.frame(DT)
        a.frame(DT)  # the default view settles once the HUD has been measured (frame 2)
        yield a


def key(k, mod=0):
    """Press and release a key, as a keyboard does."""
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=k, mod=mod, unicode=""))
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=k, mod=mod, unicode=""))


def mouse(kind, pos, button=1, rel=(0, 0)):
    pos = (int(np.rint(pos[0])), int(np.rint(pos[1])))
    if kind == "down":
        e = pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=button, pos=pos)
    elif kind == "up":
        e = pygame.event.Event(pygame.MOUSEBUTTONUP, button=button, pos=pos)
    else:
        e = pygame.event.Event(pygame.MOUSEMOTION, pos=pos, rel=rel, buttons=(1, 0, 0))
    pygame.event.post(e)


def frames(app, n=1):
    for _ in range(n):
        app.frame(DT)


def geometry_centres(model, q):
    """World centre of each link's first primitive (where FK says the link is drawn)."""
    from armik.viewer.picking import geometry_transform

    poses = model.forward(q)
    out = {}
    for link in model.links:
        if link.geometry:
            out[link.name] = (poses[link.name] @ geometry_transform(link.geometry[0]))[:3, 3]
    return out


def background_frame(app):
    app.ctx.show_model = False
    frames(app)
    bg = app.pixels.copy()
    app.ctx.show_model = True
    frames(app)
    return bg


def drawn_at(app, bg, p_world, tol=25):
    x, y, depth = app.camera.project(p_world, app.size)
    assert depth > 0 and 0 <= x < app.size[0] and 0 <= y < app.size[1], (x, y)
    # the 5x5 pixels around the point (a thin overlay line may cross the exact pixel)
    win = (slice(max(0, int(y) - 2), int(y) + 3), slice(max(0, int(x) - 2), int(x) + 3))
    diff = np.abs(app.pixels[win].astype(int) - bg[win].astype(int)).max(axis=2)
    return np.count_nonzero(diff > tol) >= 13


def test_model_is_drawn_where_forward_kinematics_says(app):
    s = app.session
    s.set_entry(0, 0.9)
    s.set_entry(1, 0.9)
    bg = background_frame(app)
    centres = geometry_centres(s.model, s.q)
    del centres[s.model.link_names[0]]  # the fixed base (dark grey on a dark floor)
    assert len(centres) >= 4
    for name, c in centres.items():
        assert drawn_at(app, bg, c), name
    # where the last arm link was at rest, its orange is gone (only floor or shadow is there)
    rest = geometry_centres(s.model, s.model.rest_pose())
    x, y, _ = app.camera.project(rest[s.model.links[-2].name], app.size)
    r, g, b = (int(v) for v in app.pixels[int(y), int(x)])
    assert not (r > g + 40 and r > b + 60), (r, g, b)
    x, y, _ = app.camera.project(centres[s.model.links[-2].name], app.size)
    r, g, b = (int(v) for v in app.pixels[int(y), int(x)])
    assert r > g + 40 and r > b + 60, (r, g, b)  # ... and is drawn where FK puts the link


def test_pressing_3_shows_the_ten_link_chain(app):
    assert app.session.model.name == "planar3"
    key(pygame.K_3)
    frames(app)
    s = app.session
    assert s.model.name == "planar10" and s.model.dof == 10
    assert pygame.display.get_caption()[0] == "armik \u2014 planar10"
    bg = background_frame(app)
    centres = geometry_centres(s.model, s.q)
    moving = [n for n in s.model.link_names if n in centres][1:11]
    assert sum(drawn_at(app, bg, centres[n]) for n in moving) >= 10


def test_ik_drag_moves_the_tip_toward_the_cursor(app):
    key(pygame.K_3)
    key(pygame.K_SPACE)
    frames(app)
    s = app.session
    assert s.mode is Mode.IK
    # each frame iterates until converged or out of budget: an unlimited budget here, so that
    # what is checked is the iteration, not how many steps a loaded host fits into 4 ms
    # (beside two hogs the tip was 6 px behind at the drag's last frame, then converged)
    s.budget_s = math.inf
    tip = s.model.link_names[-1]
    tip_world = s.point_world(tip, (0.0, 0.0, 0.0))
    x, y, _ = app.camera.project(tip_world, app.size)
    mouse("down", (x, y))
    mouse("up", (x, y))
    key(pygame.K_p)
    frames(app)
    assert s.pick is not None and len(s.pins) == 1
    assert np.linalg.norm(s.pick.point_world - tip_world) < 0.05  # the click hit the tip
    tx, ty, _ = app.camera.project(np.array(s.pins[0].target), app.size)
    goal = (tx - 120, ty + 90)  # 150 px from the tip
    mouse("down", (tx, ty))
    frames(app)
    assert s.drag is not None
    for k in range(1, 11):  # drag in ten motion events, one per frame
        mouse("move", (tx + (goal[0] - tx) * k / 10, ty + (goal[1] - ty) * k / 10))
        frames(app)
    # the target stays under the cursor ...
    gx, gy, _ = app.camera.project(np.array(s.pins[0].target), app.size)
    assert math.hypot(gx - goal[0], gy - goal[1]) < 1.0
    # ... and the IK puts the tip there within the frames of the drag (it iterates until
    # converged or out of budget each frame), in the chain's own plane: on the cursor
    tip_px = [app.camera.project(s.pin_points_world()[0], app.size)[:2]]
    for _ in range(40):
        frames(app)
        tip_px.append(app.camera.project(s.pin_points_world()[0], app.size)[:2])
    d = [math.hypot(px - goal[0], py - goal[1]) for px, py in tip_px]
    assert d[0] < 0.5 and d[-1] < 0.5, d
    assert s.residual() < 1e-6
    mouse("up", goal)
    frames(app)
    assert s.drag is None
    # pixels: the dragged (selected, yellow) pin's target marker is drawn at the cursor
    r, g, b = (int(v) for v in app.pixels[int(goal[1]), int(goal[0])])
    assert r > 200 and g > 200 and b < 170, (r, g, b)
    # Ctrl+Z undoes the whole drag
    key(pygame.K_z, pygame.KMOD_LCTRL)
    frames(app)
    ux, uy, _ = app.camera.project(np.array(s.pins[0].target), app.size)
    assert math.hypot(ux - tx, uy - ty) < 1.0


def test_fk_keys_and_panel_slider_move_the_joint(app):
    s = app.session
    key(pygame.K_TAB)
    key(pygame.K_RIGHT)
    key(pygame.K_RIGHT, pygame.KMOD_LSHIFT)
    frames(app)
    assert s.selected == 1
    assert s.q[1] == pytest.approx(math.radians(2.0) + math.radians(0.2))
    x, y, w, h = app.ui.item_rects["q0"]
    start = (x + w / 2, y + h / 2)
    mouse("move", start)
    frames(app)
    mouse("down", start)
    frames(app)
    for k in range(1, 6):
        mouse("move", (start[0] + 12 * k, start[1]))
        frames(app)
    mouse("up", (start[0] + 60, start[1]))
    frames(app, 2)
    assert s.q[0] > math.radians(10.0)  # dragged right: positive angle
    assert s.q[0] <= s.model.limits.upper[0]
    assert s.undo() and s.q[0] == 0.0  # the slider drag is one undo step


def test_camera_scheme_orbit_pan_zoom_and_reset(app):
    cam0 = app.camera
    mouse("down", (200, 300), button=3)
    mouse("move", (260, 300), rel=(60, 0))
    mouse("up", (260, 300), button=3)
    frames(app)
    assert app.camera.yaw == pytest.approx(cam0.yaw - 60 * 0.008)
    assert app.camera.target == cam0.target
    mouse("down", (200, 300), button=2)
    mouse("move", (220, 300), rel=(20, 0))
    mouse("up", (220, 300), button=2)
    pygame.event.post(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=2))
    frames(app)
    assert app.camera.target != cam0.target
    assert app.camera.distance == pytest.approx(cam0.distance * 0.85**2)
    key(pygame.K_HOME)
    frames(app)
    assert app.camera == cam0


def test_help_overlay_and_screenshot(app, tmp_path):
    before = app.pixels.copy()
    key(pygame.K_h)
    frames(app)
    assert app.show_help
    centre = np.abs(app.pixels[200:340, 300:660].astype(int) - before[200:340, 300:660].astype(int))
    assert centre.mean() > 10  # a big panel of text appeared
    key(pygame.K_F1)
    key(pygame.K_F12)
    frames(app)
    assert not app.show_help
    path = app.last_screenshot
    assert path is not None and path.parent == tmp_path and path.suffix == ".png"
    assert np.array_equal(load_png(path), app.pixels)


def test_quit_keys(app):
    key(pygame.K_ESCAPE)
    assert app.frame(DT) is False


def test_no_display_prints_one_line_and_exits_2(tmp_path):
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")
    }
    out = subprocess.run(
        [sys.executable, "-m", "armik", "view", "planar3"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path.parent if False else os.getcwd(),
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "no display" in lines[0] and "SDL_VIDEODRIVER=offscreen" in lines[0]
    assert out.stdout == ""


def test_pin_keys_remove_under_cursor_clear_damping_steps_and_frame(app):
    s = app.session
    key(pygame.K_SPACE)
    frames(app)
    for link in s.model.link_names[-2:]:
        x, y, _ = app.camera.project(s.point_world(link, (0.0, 0.0, 0.0)), app.size)
        mouse("down", (x, y))
        mouse("up", (x, y))
        key(pygame.K_p)
        frames(app)
    assert [p.link for p in s.pins] == list(s.model.link_names[-2:])
    # X removes the pin under the cursor, not the selected (last) one
    x, y, _ = app.camera.project(np.array(s.pins[0].target), app.size)
    mouse("move", (x + 2, y - 1))
    key(pygame.K_x)
    frames(app)
    assert [p.link for p in s.pins] == [s.model.link_names[-1]]
    key(pygame.K_c)
    frames(app)
    assert s.pins == []
    d0, b0 = s.damping, s.budget_s
    key(pygame.K_EQUALS, pygame.KMOD_LSHIFT)  # "+"
    key(pygame.K_PAGEUP)
    key(pygame.K_PAGEUP)
    frames(app)
    assert s.damping == pytest.approx(2 * d0) and s.budget_s == pytest.approx(4 * b0)
    key(pygame.K_MINUS)
    key(pygame.K_MINUS)
    key(pygame.K_PAGEDOWN)
    frames(app)
    assert s.damping == pytest.approx(d0 / 2) and s.budget_s == pytest.approx(2 * b0)
    top, _ = app.hud_text()
    assert f"pins 0  |  damping {d0 / 2:.2g}  |  IK {2e3 * b0:.3g} ms/frame" == top[1]
    # F frames the current pose: zoomed far out, F brings every link back into view
    app.camera = app.camera.zoom(-12)
    key(pygame.K_f)
    frames(app)
    for c in geometry_centres(s.model, s.q).values():
        x, y, depth = app.camera.project(c, app.size)
        assert depth > 0 and 0 <= x < app.size[0] - app.panel_width() and 0 <= y < app.size[1]


def test_armik_view_command_runs_offscreen_with_a_model_file(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    report = tmp_path / "state.json"
    env = dict(os.environ, SDL_VIDEODRIVER="offscreen")
    hand = root / "armik" / "data" / "models" / "hand.toml"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "armik",
            "view",
            str(hand),
            "--model-file",
            str(hand),
            "--max-frames",
            "3",
            "--report",
            str(report),
        ],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    import json

    state = json.loads(report.read_text())
    assert state["model"] == "hand" and state["frames"] == 3 and state["size"] == [960, 540]
    bad = subprocess.run(
        [sys.executable, "-m", "armik", "view", "--size", "big"],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "--size must look like 960x540" in bad.stderr


def test_window_resize_updates_viewport_camera_and_panel(app):
    from armik.viewer.render import model_bounds

    pygame.event.post(pygame.event.Event(pygame.VIDEORESIZE, w=1280, h=720, size=(1280, 720)))
    frames(app)
    assert app.size == (1280, 720) and app.ctx.frame_size == (1280, 720)
    # the default view was re-framed for the new size: the model stays left of the panel
    m = app.session.model
    xy = np.array([app.camera.project(p, app.size)[:2] for p in
                   model_bounds(m.links, m.forward(m.rest_pose()))])
    assert xy[:, 0].min() >= 0 and xy[:, 0].max() <= 1280 - app.panel_width()
    assert xy[:, 1].min() >= 0 and xy[:, 1].max() <= 720
    assert xy[:, 0].max() > 0.6 * (1280 - app.panel_width())  # and uses the new width
    x, _y, _w, _h = app.ui.item_rects["q0"]
    assert x > 1280 - app.panel_width()  # the panel moved to the new right edge


def test_without_imgui_the_hud_is_drawn_as_text(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    with ViewerApp(["planar3"], ui=False) as plain:
        plain.keep_pixels = True
        frames(plain)
        assert not plain.ui.is_open
        corner = plain.pixels[10:60, 10:200].astype(int)
        # light HUD text on its dark box: both extremes are present in the corner
        assert corner.max() > 200 and corner.min() < 40
        mouse("down", (480, 270), button=3)  # the mouse still reaches the 3-D view
        mouse("move", (500, 270), rel=(20, 0))
        mouse("up", (500, 270), button=3)
        yaw = plain.camera.yaw
        frames(plain)
        assert plain.camera.yaw == pytest.approx(yaw - 20 * 0.008)


def test_the_timeline_is_measured_for_the_layout_and_blocks_3d_clicks(monkeypatch, tmp_path):
    from armik.viewer.messages import MESSAGE_ROOM
    from armik.viewer.timeline import PANEL_H, TimelineExtension
    from armik.viewer.views import primitive_boxes, screen_boxes

    monkeypatch.setenv("SDL_VIDEODRIVER", "offscreen")
    tl = TimelineExtension(directory=tmp_path)
    with ViewerApp(["desk_arm"], extensions=[tl]) as a:
        frames(a, 3)
        w, h = a.size
        top = h - MESSAGE_ROOM - PANEL_H
        assert a.layout().bottom == pytest.approx(h - top)  # the measured timeline top
        assert a.ui.covers((100, int(top) + 10))  # a click on the timeline is not a pick
        assert not a.ui.covers((100, int(top) - 10))
        # the default view keeps the model above the timeline and left of the panel
        m = a.session.model
        r = screen_boxes(a.camera, primitive_boxes(m, m.rest_pose()), a.size)
        assert r[:, 3].max() < top and r[:, 2].max() < w - a.panel_width()


def test_orbiting_down_stops_above_the_floor(app):
    """A long right-drag upwards (orbit under the model) leaves the eye just above the floor
    and the model still in sight."""
    z = app.floor.z
    x, y = 480, 300
    mouse("down", (x, y), button=3)
    frames(app)
    for i in range(1, 30):
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(x, y - 20 * i),
                                             rel=(0, -20), buttons=(0, 0, 1)))
        frames(app)
        assert app.camera.eye[2] >= z - 1e-9
    mouse("up", (x, y - 580), button=3)
    frames(app)
    assert app.camera.eye[2] == pytest.approx(z + max(0.005, 0.01 * app.floor.size), abs=1e-6)
    assert app.camera.pitch < 0.2  # it did orbit down, to the floor


def test_a_held_arrow_key_is_one_undo_step(app):
    """Key repeats (KEYDOWN after KEYDOWN, no KEYUP between, as pygame's key repeat and X's
    autorepeat send them) are one edit; separate presses are separate edits."""
    s = app.session
    q0 = s.q.copy()
    for _ in range(6):  # held: the first press and five repeats
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_RIGHT, mod=0,
                                             unicode=""))
        frames(app)
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_RIGHT, mod=0, unicode=""))
    frames(app)
    e = s.selected_entry()
    held = s.q.copy()
    assert held[e.index] == pytest.approx(q0[e.index] + 6 * e.step)
    key(pygame.K_RIGHT)  # two separate presses
    frames(app)
    key(pygame.K_RIGHT)
    frames(app)
    assert s.q[e.index] == pytest.approx(q0[e.index] + 8 * e.step)
    key(pygame.K_z, pygame.KMOD_CTRL)
    frames(app)
    key(pygame.K_z, pygame.KMOD_CTRL)
    frames(app)
    assert np.allclose(s.q, held)  # the two presses: two undo steps
    key(pygame.K_z, pygame.KMOD_CTRL)
    frames(app)
    assert np.allclose(s.q, q0)  # the whole hold: one undo step


def test_a_held_toggle_key_acts_once(app):
    """Space held (or its release late: X autorepeats) toggles FK/IK once, not once per repeat;
    a held arrow key still steps (above)."""
    s = app.session
    mode0 = s.mode
    for _ in range(4):  # the press and three repeats
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE, mod=0,
                                             unicode=" "))
        frames(app)
    assert s.mode is not mode0  # toggled once: an even number of toggles would have undone it
    pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_SPACE, mod=0, unicode=" "))
    frames(app)
    key(pygame.K_SPACE)  # a new press toggles again
    frames(app)
    assert s.mode is mode0


def test_view_help_lists_no_servo_keys(app):
    """``armik view`` has no arm: its help overlay lists no T / E / G (the servo keys); the
    keymap still has them for ``armik mirror``, whose arm link makes them apply."""
    from armik.viewer.input import HARDWARE_ACTIONS, help_rows

    keys = [k for k, _ in app.help_rows()]
    assert not {"T", "E", "G"} & set(keys)
    full = {k for k, _, _ in help_rows()}
    assert {"T", "E", "G"} <= full
    rows = help_rows(without=HARDWARE_ACTIONS)
    assert all(not set(a) & set(HARDWARE_ACTIONS) for _, _, a in rows)
    app.link = object()  # with an arm (the rows only look at whether there is one)
    assert {"T", "E", "G"} <= {k for k, _ in app.help_rows()}
    app.link = None


@pytest.mark.parametrize("number", [pygame.K_4, pygame.K_5])  # hand, humanoid
def test_joint_names_are_shown_in_full(app, number):
    """Every joint's name fits its column (ball joints show their axis: "shoulder_l.x")."""
    key(number)
    frames(app, 3)
    s = app.session
    assert s.model.name in ("hand", "humanoid")
    shown = app.ui.joint_labels
    assert shown  # rows were drawn
    for pos, text in shown.items():
        assert text == s.entries[pos].label
    assert app.ui.joint_name_need > 60  # measured: "ankle_pitch_l", "thumb_cmc.x"
    assert app.ui.joint_name_width >= app.ui.joint_name_need  # every row's name fits
    assert any(t.endswith((".x", ".y", ".z")) for t in shown.values()) or s.model.name == "hand"


def test_fit_label_keeps_the_axis_of_a_long_ball_joint_name():
    from armik.viewer.panel import fit_label, joint_columns

    def measure(t):
        return 7.0 * len(t)

    assert fit_label("shoulder_l.x", 200, measure) == "shoulder_l.x"
    short = fit_label("a_very_long_shoulder_name_left.z", 70, measure)
    assert short.endswith("~.z") and measure(short) <= 70 and short.startswith("a_very")
    assert fit_label("x" * 40, 70, measure).endswith("~xx")
    slider, name, lim = joint_columns(["ankle_pitch_l", "j1"], ["-45..60 deg"], 284, measure)
    assert name == measure("ankle_pitch_l") and lim == measure("-45..60 deg")
    assert slider >= 90 and slider + name + lim <= 284
    slider, name, _ = joint_columns(["n" * 60], ["-1..1"], 284, measure)
    assert slider == 90 and name < measure("n" * 60)  # the slider keeps its room


def test_dragging_a_slider_does_not_scroll_the_joint_list(app):
    key(pygame.K_5)  # the humanoid: more joints than the list shows
    frames(app, 3)
    rects = app.ui.item_rects
    rows = sorted((r[1], k) for k, r in rects.items() if k.startswith("q") and r[1] < 400)
    y0, name = rows[-1]  # a row low in the list, far from its middle
    x, y, w, h = rects[name]
    start = (x + w / 2, y + h / 2)
    mouse("move", start)
    frames(app)
    mouse("down", start)
    frames(app)
    for k in range(1, 6):
        mouse("move", (start[0] + 6 * k, start[1]))
        frames(app)
        assert app.ui.item_rects[name][1] == pytest.approx(y0)  # still under the pointer
    mouse("up", (start[0] + 30, start[1]))
    frames(app, 2)
    assert app.session.selected == int(name[1:])
    assert app.ui.item_rects[name][1] == pytest.approx(y0)
