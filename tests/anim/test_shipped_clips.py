"""The shipped clips load against their models, stay within limits along the whole spline, and
are exactly what armik/data/clips/make_clips.py generates."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import armik
from armik import data
from armik.anim.check import first_violation
from armik.anim.sampler import ClipSampler
from armik.model.clipfile import load_clip

CLIPS = data.builtin_dir("clips")


def _generator():
    spec = importlib.util.spec_from_file_location("make_clips", CLIPS / "make_clips.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


@pytest.mark.parametrize("name", sorted(GEN.CLIPS))
def test_shipped_clip_is_what_the_generator_makes_and_fits_the_limits(name):
    clip = load_clip(CLIPS / name)
    made = GEN.CLIPS[name]()
    assert (made.model, made.joints, made.interpolation) == (clip.model, clip.joints,
                                                             clip.interpolation)
    np.testing.assert_array_equal(made.times, clip.times)
    np.testing.assert_allclose(made.values, clip.values, atol=1e-4)  # IK solver tolerance
    assert (made.props, made.camera) == (clip.props, clip.camera)
    model = armik.load_model(clip.model)
    assert clip.joint_names == model.joint_names
    assert clip.duration <= 10.0  # renders without --speed
    lim = model.limits
    assert first_violation(ClipSampler(clip), lim.lower, lim.upper, lim.velocity, dt=0.01) is None


def test_desk_arm_pick_place_reaches_its_targets():
    clip = load_clip(CLIPS / "desk_arm_pick_place.toml")
    model = armik.load_model("desk_arm")
    tip = np.array([0.126, 0.0, 0.0, 1.0])
    by_time = {k.time: k for k in clip.keys}
    for t, want in ((2.1, [0.17, 0.10, 0.025]), (6.0, [0.17, -0.10, 0.025])):
        T = model.forward(np.array(by_time[t].q))["link5"]
        np.testing.assert_allclose((T @ tip)[:3], want, atol=1e-4)
        assert T[2, 0] < -0.999  # link5's x axis (the gripper) points straight down
    g = model.joint_slice("gripper").start
    assert by_time[2.1].q[g] > by_time[3.4].q[g]  # the gripper closes on the block
    assert by_time[2.1].q[:4] == by_time[3.4].q[:4]  # ... while the arm holds still


def test_desk_arm_pick_place_carries_its_block_from_the_pick_to_the_place():
    from armik.anim.props import prop_tracks

    clip = load_clip(CLIPS / "desk_arm_pick_place.toml")
    model = armik.load_model("desk_arm")
    sampler = ClipSampler(clip)
    (block,) = clip.props
    assert block.shape.value == "box"
    (track,) = prop_tracks(clip.props, lambda t: model.forward(sampler.pose(t)))

    def centre(t):
        return track.pose(t, model.forward(sampler.pose(t)))[:3, 3]

    half_height = block.size[2] / 2.0
    np.testing.assert_allclose(centre(0.0), [0.17, 0.10, half_height], atol=1e-9)  # on the desk
    np.testing.assert_allclose(centre(3.3), centre(0.0), atol=1e-9)  # picked up: no jump
    assert centre(4.7)[2] > half_height + 0.05  # carried well above the desk
    end = centre(clip.end)
    np.testing.assert_allclose(end[:2], [0.17, -0.10], atol=2e-3)  # put down at the place
    assert abs(end[2] - half_height) < 2e-3  # ... standing on the desk, not in the air
    np.testing.assert_allclose(centre(8.5), end, atol=1e-12)  # released: stays as the arm leaves
    # while held it sits between the fingers: the closed gap is the block's width
    g = model.joint_slice("gripper").start
    closed = sampler.pose(4.7)
    poses = model.forward(closed)
    fixed_y = -0.021 + 0.003  # the fixed finger's inner face on link5 [m]
    moving_y = poses["gripper_link"][:3, 3] @ poses["link5"][:3, 1] - (
        poses["link5"][:3, 3] @ poses["link5"][:3, 1]) - 0.003
    assert abs((moving_y - fixed_y) - block.size[1]) < 1e-3, (closed[g], moving_y - fixed_y)


def test_desk_arm_clip_fits_the_desk_arm_hardware_limits_as_shipped():
    from armik.anim.replay import fit_clip
    from armik.cli.hardware import load_config
    from armik.cli.replay import replay_limits

    cfg, _ = load_config("desk_arm", calibration=False)
    clip = load_clip(CLIPS / "desk_arm_pick_place.toml")
    limits, _ = replay_limits(armik.load_model("desk_arm"), cfg)
    assert fit_clip(clip, limits) is clip  # no --time-scale needed
    s = ClipSampler(clip)
    assert np.abs(s.sample(clip.start).qd).max() == 0.0  # starts and ends at rest
    assert np.abs(s.sample(clip.end).qd).max() == 0.0


def test_humanoid_wave_keeps_both_feet_pinned_the_whole_time():
    clip = load_clip(CLIPS / "humanoid_wave.toml")
    model = armik.load_model("humanoid")
    rest = model.forward(model.rest_pose())
    s = ClipSampler(clip)
    hand_z = []
    for t in np.linspace(clip.start, clip.end, 157):  # between the keys too, not only at them
        poses = model.forward(s.pose(float(t)))
        for foot in ("foot_l", "foot_r"):
            np.testing.assert_allclose(poses[foot][:3, 3], rest[foot][:3, 3], atol=1e-3)
        for link in ("chest", "head"):  # standing upright: a wave, not a lean or a bow
            R = poses[link][:3, :3] @ rest[link][:3, :3].T
            assert np.trace(R) > 1.0 + 2.0 * np.cos(np.radians(5.0)), (link, float(t))
        hand_z.append(poses["hand_r"][2, 3])
    assert max(hand_z) > rest["head"][2, 3]  # the hand goes up above the head and waves
    mid = [model.forward(s.pose(t))["hand_r"][1, 3] for t in np.arange(2.0, 5.5, 0.05)]
    assert max(mid) - min(mid) > 0.1  # side to side by more than 10 cm


def test_hand_counts_one_to_five():
    clip = load_clip(CLIPS / "hand_count.toml")
    model = armik.load_model("hand")
    s = ClipSampler(clip)
    fingers = ("index", "middle", "ring", "pinky")

    def extended(q):
        n = [f for f in fingers if q[model.joint_slice(f"{f}_pip")][0] < 0.2]
        if q[model.joint_slice("thumb_ip")][0] < 0.2:
            n.append("thumb")
        return n

    assert extended(s.pose(0.3)) == []
    counts = [extended(s.pose(1.2 + 1.1 * k + 0.2)) for k in range(5)]
    assert counts == [["index"], ["index", "middle"], ["index", "middle", "ring"],
                      list(fingers), [*fingers, "thumb"]]
