"""Clips and a floating root (free joint): the root's six values in the file, a clip written
before the model had a root keeps it at rest, a clip that animates the root moves the whole
figure, and the sampler treats the root's rotation as a rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armik
from armik.anim.clip import Keyframe
from armik.anim.sampler import ClipSampler
from armik.core.transforms import exp_so3, log_so3
from armik.errors import ConfigError
from armik.model.clipfile import dumps_clip, empty_clip, loads_clip

HUMANOID = armik.load_model("humanoid")
OLD_JOINTS = [n for n in HUMANOID.joint_names if n != "pelvis"]


def _old_clip(knee: float) -> str:
    """A humanoid clip as written before the pelvis was a floating root (no 'pelvis')."""
    def vals(k: float) -> str:
        out = []
        for n in OLD_JOINTS:
            nq = HUMANOID.joint(n).kind.nq
            v = k if n == "knee_l" else 0.0
            out.append(repr(v) if nq == 1 else "[" + ", ".join(["0.0"] * nq) + "]")
        return "[" + ", ".join(out) + "]"

    names = ", ".join(f'"{n}"' for n in OLD_JOINTS)
    return (f'format = "armik-clip"\nversion = 1\nmodel = "humanoid"\njoints = [{names}]\n'
            f"[[keys]]\nt = 0.0\nq = {vals(0.0)}\n[[keys]]\nt = 1.0\nq = {vals(knee)}\n")


def test_a_clip_without_the_root_keeps_the_root_at_rest():
    clip = loads_clip(_old_clip(0.8), HUMANOID)
    assert clip.joint_names == HUMANOID.joint_names  # the model's channels, root included
    q = np.array(clip.keys[1].q)
    np.testing.assert_array_equal(q[HUMANOID.joint_slice("pelvis")], np.zeros(6))
    assert q[HUMANOID.joint_slice("knee_l")][0] == 0.8
    P = HUMANOID.forward(q)
    np.testing.assert_allclose(P["pelvis"][:3, 3], (0.0, 0.0, 0.98), atol=1e-15)


def test_a_clip_missing_another_joint_is_still_refused():
    text = _old_clip(0.8).replace('"spine", ', "").replace("[[0.0, 0.0, 0.0], ", "[", 2)
    with pytest.raises(ConfigError, match=r"joints: does not list joint\(s\) spine of model "
                                          r"'humanoid'"):
        loads_clip(text, HUMANOID)


def test_the_root_round_trips_and_bad_root_values_are_one_line():
    clip = empty_clip(HUMANOID, "walk")
    q0 = HUMANOID.rest_pose()
    q1 = q0.copy()
    q1[:6] = (0.5, -0.25, -0.1, 0.0, 0.0, math.pi / 2)
    clip = clip.with_key(0.0, q0).with_key(2.0, q1)
    text = dumps_clip(clip)
    assert "q = [[0.5, -0.25, -0.1, 0.0, 0.0, 1.5707963267948966], " in text
    back = loads_clip(text, HUMANOID)
    np.testing.assert_array_equal(back.values, clip.values)
    bad = text.replace("[0.5, -0.25, -0.1, 0.0, 0.0, 1.5707963267948966]", "[0.5, -0.25]")
    with pytest.raises(ConfigError, match=r"keys\[1\]\.q\[0\]: free joint 'pelvis' needs "
                                          r"\[x, y, z, rx, ry, rz\]"):
        loads_clip(bad, HUMANOID)
    far = text.replace("[0.5, -0.25, -0.1,", "[2.5, -0.25, -0.1,")
    with pytest.raises(ConfigError, match=r"keys\[1\]\.q\[0\]: joint 'pelvis' component x = 2\.5 "
                                          r"m at t = 2 s is outside its limits \[-2, 2\] m"):
        loads_clip(far, HUMANOID)


def test_a_clip_animating_the_root_moves_the_whole_figure():
    """Root keys 0.5 m forward and a quarter turn: halfway, the figure is halfway along and
    turned 45 deg (the rotation interpolated as a rotation), every link rigidly with it."""
    q0 = HUMANOID.rest_pose()
    q1 = q0.copy()
    q1[:6] = (0.5, 0.0, 0.0, 0.0, 0.0, math.pi / 2)
    clip = empty_clip(HUMANOID, "turn").with_key(0.0, q0).with_key(1.0, q1)
    s = ClipSampler(clip)
    mid = s.pose(0.5)
    np.testing.assert_allclose(mid[:3], (0.25, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(log_so3(exp_so3(mid[3:6])), (0.0, 0.0, math.pi / 4), atol=1e-9)
    rest, P = HUMANOID.forward(q0), HUMANOID.forward(mid)
    R = exp_so3((0.0, 0.0, math.pi / 4))
    centre = np.array([0.0, 0.0, 0.98])
    for lk in ("head", "hand_r", "foot_l"):
        want = (0.25, 0.0, 0.0) + centre + R @ (rest[lk][:3, 3] - centre)
        np.testing.assert_allclose(P[lk][:3, 3], want, atol=1e-9)
    # and the root's angular rate is a rate: d/dt of the turn, in the joint frame [rad/s]
    w = s.sample(0.5).qd[3:6]
    assert w[2] > 0.0 and abs(w[0]) < 1e-9 and abs(w[1]) < 1e-9


def test_the_shipped_wave_clip_lists_the_root():
    from armik.model.clipfile import load_clip

    clip = load_clip("humanoid_wave")
    assert clip.joint_names[0] == "pelvis" and clip.dof == HUMANOID.dof
    assert isinstance(clip.keys[0], Keyframe)
