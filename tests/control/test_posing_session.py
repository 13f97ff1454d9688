"""Posing in the session (issue 13): the per-frame IK budget on an injected clock, direct drags
with a temporary pin, orientation tasks (Orient, Aim) and the pin rule for FK edits and R."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armik
from armik.control.session import MAX_FRAME_STEPS, Mode, PosingSession
from armik.core.transforms import axis_angle_matrix, log_so3


class FakeClock:
    """A clock that advances ``tick`` [s] each time it is read (no wall clock)."""

    def __init__(self, tick: float) -> None:
        self.t = 0.0
        self.tick = tick
        self.reads = 0

    def __call__(self) -> float:
        self.t += self.tick
        self.reads += 1
        return self.t


@pytest.fixture(scope="module")
def humanoid():
    return armik.load_model("humanoid")


@pytest.fixture(scope="module")
def desk_arm():
    return armik.load_model("desk_arm")


def _pick(s, link, point=(0.0, 0.0, 0.0)):
    s.set_pick(link, point, s.point_world(link, point))


def _posed(model):
    s = PosingSession([model])
    s.toggle_mode()
    return s


def _turn_deg(R0, R1):
    return math.degrees(float(np.linalg.norm(log_so3(R1 @ R0.T))))


def test_budget_bounds_the_steps_of_a_frame_on_the_injected_clock(humanoid):
    s = _posed(humanoid)
    _pick(s, "hand_r")
    s.add_pin()
    up = np.array(s.pins[0].target) + np.array([0.1, 0.0, 0.3])
    s.pins[0] = armik.Pin("hand_r", (0, 0, 0), up)
    s.budget_s = 0.0035
    clock = FakeClock(0.001)  # each read: 1 ms later
    n = s.step(clock)
    # the clock is read at the start and after each step; the 4th step's read is 4 ms after
    # t0, past the 3.5 ms budget
    assert n == 4 and not s.converged and clock.reads == 1 + 4
    s.budget_s = 1e9  # a clock that never runs out: the step count caps the frame
    assert s.step(FakeClock(0.0)) <= MAX_FRAME_STEPS
    assert s.converged and s.residual() < 1e-6
    # converged for unchanged tasks: the next frame does not step at all
    assert s.step(FakeClock(0.0)) == 0 and s.converged


def test_the_pose_a_drag_ends_at_does_not_depend_on_the_frame_rate(humanoid):
    """The same cursor path at 15 and 60 frames per second (a step costs 0.5 ms of the fake
    clock, the budget is 4 ms): once the cursor rests, the hand is on the target in both."""
    rest = humanoid.forward(humanoid.rest_pose())
    hand0 = rest["hand_r"][:3, 3]
    goal = rest["upper_arm_r"][:3, 3] + np.array([0.1, 0.0, 0.45])  # above the shoulder
    goal[1] = hand0[1]  # in the drag plane (y = the hand's, a camera looking along +y)
    ends = []
    for fps in (15, 60):
        s = _posed(humanoid)
        for foot in ("foot_l", "foot_r"):
            _pick(s, foot)
            s.add_pin()
        d = s.begin_direct_drag("hand_r", (0, 0, 0), (0.0, 1.0, 0.0))
        clock = FakeClock(0.0005)
        frames = int(2.0 * fps)  # a 2 s drag
        for k in range(frames + 1):
            target = hand0 + (goal - hand0) * k / frames
            s.drag_ray(target - np.array([0.0, 1.0, 0.0]), [0.0, 1.0, 0.0])
            s.step(clock)
        for _ in range(fps):  # the cursor rests for 1 s
            s.step(clock)
        assert s.converged
        got = s.point_world("hand_r", (0, 0, 0))
        assert np.linalg.norm(got - goal) < 1e-6
        for foot in ("foot_l", "foot_r"):
            assert np.linalg.norm(s.point_world(foot, (0, 0, 0)) - rest[foot][:3, 3]) < 1e-6
        # the posture pull keeps the back upright while the arm does the reaching
        assert _turn_deg(rest["chest"][:3, :3], s.link_rotation("chest")) < 10.0
        ends.append(got)
        assert d.temporary
    assert np.linalg.norm(ends[0] - ends[1]) < 1e-3


def test_direct_drag_pin_goes_on_release_and_stays_with_shift(humanoid):
    s = _posed(humanoid)
    q0 = s.q.copy()
    p0 = s.point_world("hand_r", (0.0, 0.0, -0.02))
    s.begin_direct_drag("hand_r", (0.0, 0.0, -0.02), (1.0, 0.0, 0.0))
    assert len(s.pins) == 1 and s.drag.temporary
    s.drag_ray(p0 + np.array([1.0, 0.05, 0.1]), [-1.0, 0.0, 0.0])
    assert np.allclose(s.pins[0].target, p0 + np.array([0.0, 0.05, 0.1]))
    s.step(FakeClock(0.0))
    moved = s.point_world("hand_r", (0.0, 0.0, -0.02))
    assert np.linalg.norm(moved - (p0 + np.array([0.0, 0.05, 0.1]))) < 1e-6
    s.end_drag()
    assert s.pins == [] and s.drag is None
    q_dragged = s.q.copy()
    assert np.abs(q_dragged - q0).max() > 0.01  # the pose stays where the drag left it
    assert s.undo() and np.allclose(s.q, q0) and s.pins == []  # one undo step
    assert s.redo() and np.allclose(s.q, q_dragged)
    # with Shift at release the temporary pin becomes a pin
    s.begin_direct_drag("hand_r", (0.0, 0.0, -0.02), (1.0, 0.0, 0.0))
    s.drag_ray(moved + np.array([1.0, 0.0, -0.05]), [-1.0, 0.0, 0.0])
    s.end_drag(keep=True)
    assert len(s.pins) == 1 and np.allclose(s.pins[0].target, moved + np.array([0.0, 0.0, -0.05]))


def test_fk_edit_and_rest_with_pins_are_kept_by_the_ik(desk_arm):
    """The pin rule: pins re-target to where their points are after an FK edit or R."""
    s = _posed(desk_arm)
    _pick(s, "end_effector_link")
    s.add_pin()
    s.add_orient()
    s.set_entry(1, 0.5)  # joint2, an FK edit in IK mode
    q_edit = s.q.copy()
    assert s.residual() < 1e-12 and s.orient_errors().max() < 1e-9
    for _ in range(5):
        s.step(FakeClock(0.0))
    assert np.allclose(s.q, q_edit, atol=1e-9)  # not undone
    s.toggle_mode()  # FK mode: a slider edit, then back to IK
    s.set_entry(2, -0.4)
    q_edit = s.q.copy()
    s.toggle_mode()
    s.step(FakeClock(0.0))
    assert np.allclose(s.q, q_edit, atol=1e-9)
    s.rest()
    s.step(FakeClock(0.0))
    assert np.allclose(s.q, desk_arm.rest_pose(), atol=1e-9)
    tip = desk_arm.forward(desk_arm.rest_pose())["end_effector_link"][:3, 3]
    assert np.allclose(s.pins[0].target, tip)
    assert s.undo() and np.allclose(s.q, q_edit)  # R is one undo step, pins and all
    assert np.linalg.norm(np.array(s.pins[0].target) - s.point_world("end_effector_link",
                                                                       (0, 0, 0))) < 1e-12


def test_desk_arm_gripper_pointing_down_dragged_over_the_table(desk_arm):
    s = _posed(desk_arm)
    link = "end_effector_link"
    _pick(s, link)
    k = s.add_aim()
    assert isinstance(s.orients[k], armik.Aim)
    assert np.allclose(s.orients[k].axis, (1.0, 0.0, 0.0))  # the bone from link5: approach
    # the rotation ring about world y turns the approach axis from +x to straight down
    down = s.turn_orient(k, axis_angle_matrix(np.array([0.0, 1.0, 0.0]), math.pi / 2))
    assert np.allclose(down.direction, (0.0, 0.0, -1.0), atol=1e-12)
    clock = FakeClock(0.0005)
    d = s.begin_drag(0, (0.0, 0.0, 1.0))  # drag in a horizontal plane
    assert d is s.drag
    # 6 cm above the table, across the reach that the gripper pointing down has there
    table = [np.array([x, y, 0.06]) for x in (0.2, 0.16, 0.12) for y in (0.0, -0.1, 0.1)]
    for target in table:
        s.pins[0] = armik.Pin(link, (0, 0, 0), target)
        for _ in range(60):
            s.step(clock)
        assert s.converged
        assert s.pin_errors()[0] < 1e-4, target
        assert math.degrees(s.orient_errors()[0]) < 0.1
        x_world = s.link_rotation(link)[:, 0]
        assert x_world[2] < -0.9999  # the gripper points down
    s.end_drag()
    assert desk_arm.limits.contains(s.q)


def test_orientation_tasks_follow_pin_removal_and_clear(desk_arm):
    s = _posed(desk_arm)
    with pytest.raises(armik.ArmikError, match="left-click a link first, then press L"):
        s.add_orient()
    _pick(s, "link5")
    s.add_orient()
    assert [p.link for p in s.pins] == ["link5"] and [o.link for o in s.orients] == ["link5"]
    R0 = s.link_rotation("link5")
    s.turn_orient(0, axis_angle_matrix(np.array([0.0, 1.0, 0.0]), 0.3))  # pitch: reachable
    for _ in range(40):
        s.step(FakeClock(0.0))
    assert _turn_deg(R0, s.link_rotation("link5")) == pytest.approx(math.degrees(0.3), abs=0.05)
    assert s.remove_pin(0) and s.orients == []
    assert s.undo() and len(s.orients) == 1
    assert s.clear_pins() and s.pins == [] and s.orients == []
    assert s.mode is Mode.IK


def _humanoid_drag_frames(s, steps_per_frame: int, moves_per_frame: int, hold_frames: int):
    """The Xvfb end-to-end drag (tests/viewer/test_viewer_xvfb.py), frame by frame without X:
    both feet pinned, a direct drag on the palm in the view plane of the viewer's default
    humanoid camera (yaw -50 deg, pitch 20 deg; 9.25 mm per pixel at the hand), the cursor up
    60 px, right 30, left 60, right 45, ``moves_per_frame`` pointer moves handled per frame
    (a slow host batches them), a frame's IK ``steps_per_frame`` steps of the budget (a fake
    clock), then ``hold_frames`` frames with the cursor at rest. Returns the chest's tilt
    from upright [deg] after each frame."""
    rest = s.model.forward(s.model.rest_pose())
    yaw, pitch = math.radians(-50.0), math.radians(20.0)
    forward = -np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                         math.sin(pitch)])
    right = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    up = np.cross(right, forward)
    for foot in ("foot_l", "foot_r"):
        _pick(s, foot)
        s.add_pin()
    palm = (0.016, -0.0167, -0.0466)  # where a press on the hand's centre meets its surface
    pressed = s.point_world("hand_r", palm)
    s.begin_direct_drag("hand_r", palm, forward)
    clock = FakeClock(s.budget_s / steps_per_frame * 1.0001)
    path = [(0, -6)] * 10 + [(5, 0)] * 6 + [(-5, 0)] * 12 + [(5, 0)] * 9
    px = np.zeros(2)
    tilts = []

    def frame():
        s.step(clock)
        tilts.append(_turn_deg(rest["chest"][:3, :3], s.link_rotation("chest")))

    for k in range(0, len(path), moves_per_frame):
        for dx, dy in path[k:k + moves_per_frame]:
            px += (dx, dy)
            cursor = pressed + 9.25e-3 * (px[0] * right - px[1] * up)
            s.drag_ray(cursor - forward, forward)
        frame()
    for _ in range(hold_frames):
        frame()
    return tilts


@pytest.mark.parametrize("steps_per_frame", [4, 8])
def test_a_slow_host_drag_keeps_the_chest_up_before_and_after_the_release(humanoid,
                                                                           steps_per_frame):
    """A loaded host handles a dozen pointer moves a frame and runs a few IK steps: the hand's
    target jumps up to 0.33 m between frames. The pose the IK settles at (before or after the
    Shift release keeps the hand's pin) leans no further than the drag did and stays upright,
    as on a fast host. It used to settle leaning 36 deg: a few long steps from a far target
    threw the arm to its limits, and the pelvis tilted to reach."""
    s = _posed(humanoid)
    tilts = _humanoid_drag_frames(s, steps_per_frame, moves_per_frame=12, hold_frames=3)
    rest = humanoid.forward(humanoid.rest_pose())
    during = max(tilts)
    s.end_drag(keep=True)
    clock = FakeClock(s.budget_s / steps_per_frame * 1.0001)
    after = []
    for _ in range(200):  # the cursor rests; frames until the IK has converged
        s.step(clock)
        after.append(_turn_deg(rest["chest"][:3, :3], s.link_rotation("chest")))
        if s.converged:
            break
    assert s.converged
    assert [p.link for p in s.pins] == ["foot_l", "foot_r", "hand_r"]
    assert s.residual() < 1e-6  # feet where they were, hand on the cursor's point
    for foot in ("foot_l", "foot_r"):
        assert np.linalg.norm(s.point_world(foot, (0, 0, 0)) - rest[foot][:3, 3]) < 1e-6
    assert max(after) <= max(during, 1.0), (during, max(after))
    assert after[-1] < 5.0, after[-1]
    # the same drag on a fast host (the IK converging every frame) settles at the same pose
    fast = _posed(humanoid)
    _humanoid_drag_frames(fast, 400, moves_per_frame=1, hold_frames=3)
    assert fast.converged
    assert _turn_deg(fast.link_rotation("chest"), s.link_rotation("chest")) < 1.0
