"""End to end on a real X server: Xvfb + xdotool send keys and a mouse drag to `armik view`.

Skips only when Xvfb / xdotool / xwininfo are missing AND ARMIK_REQUIRE_XVFB is unset; with
ARMIK_REQUIRE_XVFB=1 (CI) their absence is a failure.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import armik
from armik.viewer.app import hud_box
from armik.viewer.panel import PANEL_WIDTH
from armik.viewer.views import Layout, default_view

TOOLS = ("Xvfb", "xdotool", "xwininfo")
missing = [t for t in TOOLS if shutil.which(t) is None]
ROOT = Path(__file__).resolve().parents[2]


def _require_tools():
    if not missing:
        return
    if os.environ.get("ARMIK_REQUIRE_XVFB"):
        pytest.fail(
            f"ARMIK_REQUIRE_XVFB is set but {', '.join(missing)} not installed "
            "(apt-get install -y xvfb xdotool x11-utils)"
        )
    pytest.skip(f"{', '.join(missing)} not installed (apt-get install -y xvfb xdotool x11-utils)")


@pytest.fixture
def xserver():
    """A private Xvfb. It picks its own free display number and reports it (``-displayfd``:
    it takes the first number whose lock file it can create), so two suites on one machine, or
    any other X server starting meanwhile, never end up sharing a display; a number chosen here
    by looking for free lock files could be taken between the look and the start, and this test
    would then drive the other suite's window."""
    _require_tools()
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        pass_fds=(write_fd,),
    )
    os.close(write_fd)
    try:
        with os.fdopen(read_fd, "rb") as reader:  # the number, once the server is ready
            number = reader.readline().strip().decode()  # EOF ("") if Xvfb exits
        if not number.isdigit():
            pytest.fail(f"Xvfb did not start (exit status {proc.wait(timeout=10)})")
        env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("SDL_VIDEODRIVER", "PYOPENGL_PLATFORM", "WAYLAND_DISPLAY")
        }
        env["DISPLAY"] = f":{number}"
        env["PYTHONFAULTHANDLER"] = "1"  # a viewer stopped by :func:`_window` shows its stack
        yield env
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _window_id(env, title: str, timeout: float = 120.0) -> str | None:
    """The X id of the window titled ``title`` (a viewer starting beside a loaded host took
    over 30 s to open its window at load 14: the wait is generous)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = subprocess.run(["xwininfo", "-name", title], env=env, capture_output=True, text=True)
        for line in out.stdout.splitlines():
            if "Window id:" in line:
                return line.split("Window id:")[1].split()[0]
        time.sleep(0.1)
    return None


def _window(env, title: str, view, timeout: float = 120.0) -> str:
    """The id of the window titled ``title``, or the test fails with what the viewer printed:
    its error if it exited, else the stack of every thread (a viewer still running without
    its window after the wait is stopped with SIGABRT, which faulthandler reports)."""
    wid = _window_id(env, title, timeout)
    if wid is not None:
        return wid
    if view.poll() is None:
        view.send_signal(signal.SIGABRT)
        try:
            _out, err = view.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            view.kill()
            _out, err = view.communicate()
        pytest.fail(f"no window {title!r} in {timeout} s, the viewer still running; its "
                    f"stack at SIGABRT:\n{err}")
    pytest.fail(f"no window {title!r}: the viewer exited {view.returncode}:\n{view.stderr.read()}")


def _wait_for_file(directory: Path, pattern: str, proc, timeout: float = 120.0) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = sorted(directory.glob(pattern))
        if found:
            return found[0]
        if proc.poll() is not None:
            pytest.fail(f"the viewer exited: {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail(f"no {pattern} in {directory} after {timeout} s")


def _sync(env, shots: Path, view, frames: int = 1) -> None:
    """Wait until the viewer has handled every event sent so far (and drawn ``frames`` more
    frames): each F12 writes a screenshot into ``shots`` at the end of the frame that handled
    it."""
    for _ in range(frames):
        n = len(list(shots.glob("*.png")))
        xdo(env, "key", "F12")
        deadline = time.monotonic() + 60
        while len(list(shots.glob("*.png"))) <= n:
            if view.poll() is not None:
                pytest.fail(f"the viewer exited: {view.stderr.read()}")
            assert time.monotonic() < deadline, "no screenshot in 60 s"
            time.sleep(0.05)


def _settled(report: Path, view, wanted, timeout: float = 120.0) -> dict:
    """The report once the viewer has written it with the IK settled (``ik.converged``: with
    --report the viewer rewrites it each time the IK settles in a new state) and ``wanted``
    true of it."""
    deadline = time.monotonic() + timeout
    rep = None
    while time.monotonic() < deadline:
        if view.poll() is not None:
            pytest.fail(f"the viewer exited: {view.stderr.read()}")
        try:
            rep = json.loads(report.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            rep = None
        if rep is not None and rep["ik"]["converged"] and wanted(rep):
            return rep
        time.sleep(0.1)
    pytest.fail(f"the IK did not settle as wanted in {timeout} s; last report: "
                f"{None if rep is None else (rep['mode'], rep['ik'], rep['pins'])}")


def xdo(env, *args):
    subprocess.run(["xdotool", *args], env=env, check=True, timeout=20)


@pytest.mark.xvfb
@pytest.mark.timeout(400)
def test_keys_and_a_mouse_drag_reach_the_viewer(xserver, tmp_path):
    env = xserver
    report = tmp_path / "report.json"
    view = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "armik",
            "view",
            "planar3",
            "--report",
            str(report),
            "--screenshot-dir",
            str(tmp_path),
        ],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    planar10 = armik.load_model("planar10")
    # the app's default view: clear of the panel, a 4-line HUD and the timeline (160 px)
    layout = Layout(PANEL_WIDTH + 16, hud_box(["x"] * 4), 160.0)
    cam0 = default_view(planar10, (960, 540), layout)[0]
    tip_link = planar10.link_names[-1]
    tip0 = planar10.forward(planar10.rest_pose())[tip_link][:3, 3]
    try:
        wid = _window(env, "armik \u2014 planar3", view)
        xdo(env, "windowfocus", "--sync", wid)
        xdo(env, "key", "--delay", "80", "3", "space")
        # the title follows the model: the key reached the program
        assert _window_id(env, "armik \u2014 planar10", timeout=60) == wid
        # The title changes while the key is handled; the camera then follows the layout for
        # two more frames (HUD and timeline measured). F12's screenshot is written at the end
        # of a frame after the key's: once it exists, the camera that projects the tip below
        # is the one picking uses (a slow frame on a loaded host took longer than any sleep).
        xdo(env, "key", "F12")
        _wait_for_file(tmp_path, "armik_planar10_*.png", view)
        # IK: click the tip, P pins it, left-drag the pin 80 px left and 60 px up. No sleeps:
        # X delivers the events in order, and each step that must have been handled before
        # the next is waited for by mechanism (a screenshot, the report of a settled IK).
        tx, ty, _ = cam0.project(tip0, (960, 540))
        xdo(env, "mousemove", "--window", wid, str(round(tx)), str(round(ty)))
        xdo(env, "click", "1")
        xdo(env, "key", "p")
        xdo(env, "mousedown", "1")
        for _ in range(10):
            xdo(env, "mousemove_relative", "--", "-8", "-6")
        xdo(env, "mouseup", "1")
        _settled(report, view, lambda r: r["mode"] == "ik" and len(r["pins"]) == 1
                 and not r["dragging"] and r["pins"][0]["target"] != list(tip0))
        # right-drag 120 px to the left: orbit
        xdo(env, "mousemove", "--window", wid, "320", "300")
        xdo(env, "mousedown", "3")
        for _ in range(12):
            xdo(env, "mousemove_relative", "--", "-10", "0")
        xdo(env, "mouseup", "3")
        _sync(env, tmp_path, view)  # F12 after the orbit: its screenshot is in the report
        xdo(env, "key", "q")
        view.wait(timeout=30)
    finally:
        if view.poll() is None:
            view.kill()
            view.wait()
    assert view.returncode == 0, view.stderr.read()
    state = json.loads(report.read_text())
    assert state["model"] == "planar10" and state["mode"] == "ik"
    # the left-drag moved the pin's target 100 px across the screen and the IK followed it
    assert len(state["pins"]) == 1 and state["pins"][0]["link"] == tip_link
    target = np.array(state["pins"][0]["target"])
    gx, gy, _ = cam0.project(target, (960, 540))
    assert math.hypot(gx - (tx - 80), gy - (ty - 60)) < 6.0
    q = np.array(state["q"])
    tip = planar10.forward(q)[tip_link][:3, 3]
    assert np.linalg.norm(tip - target) < 0.5 * np.linalg.norm(tip0 - target)
    # dragging left by 120 px orbits the camera by +120 * 0.008 rad of yaw (from the default)
    d_yaw = math.remainder(state["camera"]["yaw"] - cam0.yaw, 2 * math.pi)
    assert 0.7 < d_yaw < 1.2, d_yaw
    shot = Path(state["screenshot"])
    assert shot.parent == tmp_path and shot.stat().st_size > 10_000


def _px(report, p_world):
    """Window pixel (x, y), top-left origin, of a world point with the report's camera."""
    V = np.array(report["camera"]["view"])
    P = np.array(report["camera"]["projection"])
    w, h = report["window"]
    clip = P @ V @ np.append(np.asarray(p_world, dtype=np.float64), 1.0)
    ndc = clip[:3] / clip[3]
    return ((ndc[0] + 1.0) / 2.0 * w, (1.0 - ndc[1]) / 2.0 * h)


def _ray(report, x, y):
    """The world ray (origin, unit direction) through window pixel (x, y)."""
    V = np.array(report["camera"]["view"])
    P = np.array(report["camera"]["projection"])
    w, h = report["window"]
    inv = np.linalg.inv(P @ V)
    ndc = np.array([2.0 * x / w - 1.0, 1.0 - 2.0 * y / h])
    a = inv @ np.array([*ndc, -1.0, 1.0])
    b = inv @ np.array([*ndc, 1.0, 1.0])
    a, b = a[:3] / a[3], b[:3] / b[3]
    return a, (b - a) / np.linalg.norm(b - a)


def _centre(model, q, link):
    """World centre of ``link``'s first primitive at pose ``q``."""
    from armik.viewer.picking import geometry_transform

    spec = next(k for k in model.links if k.name == link)
    return (model.forward(q)[link] @ geometry_transform(spec.geometry[0]))[:3, 3]


def _figures(model, rep, pressed_px):
    """(worst foot drift [m], hand's distance to the cursor's view-plane point [m], the hand's
    travel [m], chest tilt from upright [deg]) in the report ``rep``; ``pressed_px`` is the
    window pixel where the cursor rests."""
    rest = model.rest_pose()
    q = np.array(rep["q"])
    got, at_rest = model.forward(q), model.forward(rest)
    feet = 0.0
    for pin in rep["pins"][:2]:
        T0, T1 = at_rest[pin["link"]], got[pin["link"]]
        p = np.array(pin["point"])
        feet = max(feet, float(np.linalg.norm((T1[:3, :3] @ p + T1[:3, 3])
                                              - (T0[:3, :3] @ p + T0[:3, 3]))))
    # the cursor's view-plane point: its ray meets the plane through the pressed point that
    # faces the camera
    p_link = np.array(rep["pins"][2]["point"])
    pressed = at_rest["hand_r"][:3, :3] @ p_link + at_rest["hand_r"][:3, 3]
    forward = -np.array(rep["camera"]["view"])[2, :3]
    o, d = _ray(rep, pressed_px[0] + 0.5, pressed_px[1] + 0.5)
    cursor = o + ((pressed - o) @ forward) / (d @ forward) * d
    hand_now = got["hand_r"][:3, :3] @ p_link + got["hand_r"][:3, 3]
    R = got["chest"][:3, :3] @ at_rest["chest"][:3, :3].T
    tilt = math.degrees(math.acos(min(1.0, (np.trace(R) - 1.0) / 2.0)))
    return (feet, float(np.linalg.norm(hand_now - cursor)),
            float(np.linalg.norm(hand_now - pressed)), tilt)


@pytest.mark.xvfb
@pytest.mark.timeout(400)
def test_humanoid_feet_pinned_hand_dragged_up_and_sideways(xserver, tmp_path):
    """Issue 13's end-to-end target: pin both feet, direct-drag the right hand up and from side
    to side (Shift at the release keeps its pin): the feet stay within 1 mm, the hand ends
    within 5 mm of the cursor's view-plane point, the chest within 15 deg of upright -- with
    the button held and again after the release. The pixels come from a first run's --report
    (the default camera is deterministic). The test waits for the IK by mechanism, not time:
    with --report the viewer rewrites the report each time the IK settles (``ik.converged``),
    and the test reads it until it shows the state asked for (on a loaded host the frames'
    IK budgets take longer to bring the feet back than any fixed number of frames)."""
    env = xserver
    model = armik.load_model("humanoid")
    rest = model.rest_pose()
    first = tmp_path / "first.json"
    subprocess.run([sys.executable, "-m", "armik", "view", "humanoid", "--max-frames", "6",
                    "--report", str(first)], env=env, cwd=ROOT, check=True, timeout=90,
                   capture_output=True)
    r1 = json.loads(first.read_text())
    assert r1["model"] == "humanoid" and set(r1["links_px"]) == set(model.link_names)
    shots = tmp_path / "shots"
    shots.mkdir()
    report = tmp_path / "report.json"
    view = subprocess.Popen(
        [sys.executable, "-m", "armik", "view", "humanoid", "--report", str(report),
         "--screenshot-dir", str(shots)],
        env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )

    def sync(frames=1):
        _sync(env, shots, view, frames)

    def settled(dragging, cursor_px):
        """The settled report with three pins, the drag in progress or not as asked, and the
        hand's target on the cursor's point."""
        def wanted(rep):
            if rep["dragging"] is not dragging or len(rep["pins"]) != 3:
                return False
            target = np.array(rep["pins"][2]["target"])
            return math.dist(_px(rep, target), (cursor_px[0] + 0.5, cursor_px[1] + 0.5)) < 0.5
        return _settled(report, view, wanted)

    figures = {}
    try:
        wid = _window(env, "armik \u2014 humanoid", view)
        xdo(env, "windowfocus", "--sync", wid)
        sync(2)
        xdo(env, "key", "space")
        for foot in ("foot_l", "foot_r"):
            x, y = _px(r1, _centre(model, rest, foot))
            xdo(env, "mousemove", "--window", wid, str(round(x)), str(round(y)))
            sync()
            xdo(env, "click", "1")
            sync()
            xdo(env, "key", "p")
        hx, hy = (round(v) for v in _px(r1, _centre(model, rest, "hand_r")))
        xdo(env, "mousemove", "--window", wid, str(hx), str(hy))
        sync()
        xdo(env, "mousedown", "1")
        sync()
        path = [(0, -6)] * 10 + [(5, 0)] * 6 + [(-5, 0)] * 12 + [(5, 0)] * 9
        for dx, dy in path:  # up 60 px, then right, left and back to 15 px right of centre
            xdo(env, "mousemove_relative", "--", str(dx), str(dy))
            time.sleep(0.02)
        rest_px = (hx + 15, hy - 60)
        held = settled(True, rest_px)  # the cursor rests with the button held
        figures["held"] = _figures(model, held, rest_px)
        xdo(env, "keydown", "shift")
        sync()
        xdo(env, "mouseup", "1")
        sync()
        xdo(env, "keyup", "shift")
        released = settled(False, rest_px)
        figures["released"] = _figures(model, released, rest_px)
        xdo(env, "key", "q")
        view.wait(timeout=30)
    finally:
        if view.poll() is None:
            view.kill()
            view.wait()
    assert view.returncode == 0, view.stderr.read()
    rep = json.loads(report.read_text())
    assert rep["camera"]["view"] == r1["camera"]["view"]  # nothing moved the camera
    assert [p["link"] for p in rep["pins"]] == ["foot_l", "foot_r", "hand_r"]
    figures["exit"] = _figures(model, rep, rest_px)
    for when, (feet, hand, travel, tilt) in figures.items():
        print(f"{when}: feet {1e3 * feet:.3f} mm, hand {1e3 * hand:.3f} mm from the cursor "
              f"point, moved {travel:.3f} m; chest {tilt:.2f} deg")
    for when, (feet, hand, travel, tilt) in figures.items():
        assert feet < 1e-3, (when, feet)  # the feet did not move
        assert hand < 5e-3, (when, hand)  # the hand is on the cursor's view-plane point
        assert travel > 0.2, (when, travel)  # it did go up
        assert tilt < 15.0, (when, tilt)
    # the release changed nothing: the settled pose is the pose of the hold
    assert np.abs(np.array(released["q"]) - np.array(held["q"])).max() < 1e-3
