"""Generate the shipped clips in armik/data/clips/ (run: python3 armik/data/clips/make_clips.py).

Every clip is made with the public armik API, so it is reproducible and checked on load:

* ``desk_arm_pick_place.toml``: from a ready pose the desk arm picks a block (a prop, attached
  to the gripper while it is closed on it) and puts it down 0.2 m away. Each waypoint is an IK
  solve with two pins on link5 (the gripper tip at the target and a point 5 cm up the wrist
  above it), so the gripper always approaches vertically.
  Monotone interpolation: the arm never overshoots a waypoint (what you want near a table), and
  it starts and ends at rest. Slow enough for armik/data/hardware/desk_arm.toml's speed limits.
* ``planar10_snake.toml``: a travelling sine wave down the 10-link chain, amplitude growing
  towards the tip, two full periods.
* ``hand_count.toml``: the hand counts one to five from a fist, one finger per second, the
  wrist bent up so the palm faces the clip's camera.
* ``humanoid_wave.toml``: the humanoid stands upright and waves with its right hand above the
  shoulder; both feet are pinned (IK pins on the feet, targets = their rest positions) at every
  key, the floating root (the pelvis) is held at rest (a Pin and an Orient on it) and the chest
  upright (an Orient), so the legs stand still, the feet stay put between the keys too, and
  only the arm moves.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

import armik  # noqa: E402  (the checkout, not an installed copy)
from armik.anim.props import ClipCamera, Prop, PropEvent, PropShape  # noqa: E402
from armik.anim.spline import Interpolation  # noqa: E402
from armik.core.so3 import exp_so3  # noqa: E402
from armik.model.clipfile import empty_clip, load_clip, save_clip  # noqa: E402


def _solve(model: armik.Model, pins: Sequence[armik.Pin], q0: np.ndarray, what: str,
           tol: float = 1e-4, exact: int | None = None) -> np.ndarray:
    """IK from ``q0``; the first ``exact`` pins (default all) must be met within ``tol`` [m].

    With soft pins (those after ``exact``), a first solve with every pin shapes the posture and
    a second one from there, with the exact pins only, meets them precisely."""
    res = armik.solve_ik(model, pins, q0, tol=1e-6, max_iterations=300)
    if exact is not None and exact < len(pins):
        res = armik.solve_ik(model, pins[:exact], res.q, tol=1e-6, max_iterations=300)
    miss = float(np.max(np.asarray(res.errors)[: exact if exact is not None else len(pins)]))
    if miss > tol:
        raise SystemExit(f"make_clips: {what}: IK missed by {miss * 1000:.2f} mm")
    return np.asarray(res.q)


# ------------------------------------------------------------------------- desk arm


def desk_arm_pick_place() -> object:
    """The desk arm picking a block up and placing it (IK on the tip, gripper opening and
    closing)."""
    model = armik.load_model("desk_arm")
    tip, wrist = (0.126, 0.0, 0.0), (0.076, 0.0, 0.0)  # on link5 [m]
    g = model.joint_slice("gripper")
    opened, closed = 0.012, -0.004  # gripper travel [m]
    block = (0.03, 0.0322, 0.05)  # [m]: radial, across the fingers (their gap when closed), up
    pick, place = np.array([0.17, 0.10, 0.025]), np.array([0.17, -0.10, 0.025])
    up = np.array([0.0, 0.0, 0.06])
    ready = np.array([0.17, 0.0, 0.11])
    plan = [  # (t [s], tip target, gripper); repeated poses hold the arm still (PCHIP: v = 0)
        (0.0, ready, opened),
        (0.3, ready, opened),
        (1.4, pick + up, opened),
        (2.1, pick, opened),
        (3.4, pick, closed),  # the gripper takes 1.3 s: the desk arm's gripper is slow
        (4.1, pick + up, closed),
        (5.3, place + up, closed),
        (6.0, place, closed),
        (7.3, place, opened),
        (8.0, place + up, opened),
        (9.2, ready, opened),
        (9.5, ready, opened),
    ]
    clip = empty_clip(model, "pick and place", Interpolation.MONOTONE)
    q = model.rest_pose()
    for t, target, grip in plan:
        pins = [armik.Pin("link5", tip, target),
                armik.Pin("link5", wrist, target + np.array([0.0, 0.0, 0.05]))]
        q = _solve(model, pins, q, f"desk_arm at t={t}").copy()
        q[g] = grip
        clip = clip.with_key(t, q)
    # the block stands where the gripper comes down, turned like the arm reaching it; it is
    # held from the moment the closing fingers touch it until they start to open
    yaw = math.atan2(pick[1], pick[0])
    prop = Prop("block", PropShape.BOX, block, (0.85, 0.3, 0.2, 1.0),
                (float(pick[0]), float(pick[1]), block[2] / 2.0), (0.0, 0.0, yaw),
                (PropEvent(3.3, "link5"), PropEvent(6.05)))
    return replace(clip, props=(prop,), camera=ClipCamera(math.radians(20.0),
                                                          math.radians(28.0)))


# ------------------------------------------------------------------------- planar10


def planar10_snake() -> object:
    """The planar10 chain waving like a snake."""
    model = armik.load_model("planar10")
    clip = empty_clip(model, "snake", Interpolation.CATMULL_ROM)
    period, dt, n = 4.0, 0.25, model.dof
    for k in range(int(2 * period / dt) + 1):
        t = k * dt
        ramp = min(1.0, t / 1.0)  # ease in from the straight pose
        q = [ramp * (0.15 + 0.35 * i / (n - 1))
             * math.sin(2 * math.pi * t / period - 0.7 * i) for i in range(n)]
        clip = clip.with_key(t, q)
    return clip


# ------------------------------------------------------------------------- hand


def hand_count() -> object:
    """Counting one to five from a fist: index, middle, ring, pinky, then the thumb."""
    model = armik.load_model("hand")
    d = math.radians
    fist = {f"{f}_{j}": d(a) for f in ("index", "middle", "ring", "pinky")
            for j, a in (("mcp", 85.0), ("pip", 100.0), ("dip", 60.0))}
    fist.update(thumb_mcp=d(45.0), thumb_ip=d(60.0))
    open_ = {name: 0.0 for name in fist}
    thumb_in, thumb_out = [d(20.0), d(-10.0), d(-40.0)], [0.0, 0.0, 0.0]
    # the wrist bent up and turned (near its limits) so the fingers point up and the palm
    # faces the camera, which looks along the palm's normal from a little above
    wrist = [d(-58.0), d(-68.0), d(-29.0)]
    normal = exp_so3(wrist) @ np.array([0.0, 0.0, -1.0])  # the palm faces -z at rest

    def pose(extended: int) -> np.ndarray:
        q = model.rest_pose().copy()
        q[model.joint_slice("wrist")] = wrist
        order = ("index", "middle", "ring", "pinky")
        for k, finger in enumerate(order):
            src = open_ if k < extended else fist
            for j in ("mcp", "pip", "dip"):
                q[model.joint_slice(f"{finger}_{j}")] = src[f"{finger}_{j}"]
        thumb_open = extended >= 5
        q[model.joint_slice("thumb_cmc")] = thumb_out if thumb_open else thumb_in
        for j in ("thumb_mcp", "thumb_ip"):
            q[model.joint_slice(j)] = open_[j] if thumb_open else fist[j]
        return q

    clip = empty_clip(model, "count one to five", Interpolation.MONOTONE)
    clip = clip.with_key(0.0, pose(0)).with_key(0.6, pose(0))
    t = 0.6
    for n in range(1, 6):
        clip = clip.with_key(t + 0.6, pose(n)).with_key(t + 1.1, pose(n))  # move, then hold
        t += 1.1
    clip = clip.with_key(t + 0.6, pose(5))
    return replace(clip, camera=ClipCamera(math.atan2(normal[1], normal[0]), d(12.0)))


# ------------------------------------------------------------------------- humanoid


def humanoid_wave() -> object:
    """Right-hand wave above the shoulder, standing upright; the feet stay pinned where they
    stand at rest.

    Each key: exact targets -- the hand, both feet, the pelvis held at rest (a Pin and an
    Orient) and the chest upright (an Orient at its rest orientation); shaping only -- the
    elbow out to the side at shoulder height (a soft pin), the head upright (a soft Orient) and
    a Posture pull toward rest weighted by the joints' stiffness, so only the arm moves. The
    forearm swings side to side about the raised elbow."""
    model = armik.load_model("humanoid")
    rest = model.rest_pose()
    poses = model.forward(rest)
    feet = [armik.Pin(f, (0.0, 0.0, 0.0), poses[f][:3, 3]) for f in ("foot_l", "foot_r")]
    hips = [armik.Pin("pelvis", (0.0, 0.0, 0.0), poses["pelvis"][:3, 3]),  # the root at rest
            armik.Orient("pelvis", poses["pelvis"][:3, :3])]
    upright = armik.Orient("chest", poses["chest"][:3, :3])
    shoulder = poses["upper_arm_r"][:3, 3]
    elbow = shoulder + np.array([0.04, -0.26, 0.10])  # out to the side, a little up
    posture = armik.Posture(rest, 1e-3 * np.asarray(model.stiffness))
    clip = empty_clip(model, "wave", Interpolation.MONOTONE)  # the elbow rests at its limit
    clip = clip.with_key(0.0, rest).with_key(0.4, rest)
    q = rest
    times = np.arange(1.4, 6.01, 0.3)
    for k, t in enumerate(times):
        sway = 0.0 if k == 0 else (1.0 if k % 2 else -1.0)  # side to side every 0.3 s
        hand = elbow + np.array([0.0, 0.10 * sway, 0.23])  # the forearm up, tilting
        tasks = [armik.Pin("hand_r", (0.0, 0.0, 0.0), hand), *feet, *hips, upright,
                 armik.Pin("forearm_r", (0.0, 0.0, 0.0), elbow, weight=0.3),
                 armik.Orient("head", poses["head"][:3, :3], weight=0.3), posture]
        q = _solve(model, tasks, q, f"humanoid at t={t:.1f}", tol=1e-4, exact=6)
        clip = clip.with_key(float(t), q)
    clip = clip.with_key(7.4, rest).with_key(7.8, rest)
    # seen from the front-right: the face and the waving right hand (-y) towards the camera
    return replace(clip, camera=ClipCamera(math.radians(-25.0), math.radians(12.0)))


# ------------------------------------------------------------------------- main

CLIPS = {
    "desk_arm_pick_place.toml": desk_arm_pick_place,
    "planar10_snake.toml": planar10_snake,
    "hand_count.toml": hand_count,
    "humanoid_wave.toml": humanoid_wave,
}


def main() -> int:
    """Write every clip in CLIPS beside this script; returns the exit status."""
    for name, make in CLIPS.items():
        clip = make()
        path = save_clip(clip, HERE / name)  # type: ignore[arg-type]
        back = load_clip(path)  # the same checks a user's file gets
        print(f"{path.relative_to(HERE.parents[2])}: {len(back.keys)} keys, "
              f"{back.duration:.2f} s, model {back.model}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
