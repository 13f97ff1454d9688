"""The six built-in models: sizes, DOF, names; all load by name."""

from __future__ import annotations

import math

import numpy as np

import armik
from armik.core.spec import JointKind


def test_builtin_names():
    assert armik.builtin_names() == ("planar2", "planar3", "planar10", "hand", "humanoid",
                                     "desk_arm", "koch")


def test_every_builtin_loads_and_has_geometry():
    for name in armik.builtin_names():
        m = armik.load_model(name)
        assert m.name == name
        assert len(m.joint_names) >= 2
        # every link is drawn, but a floating figure's root link: the world it hangs from
        floating = any(j.kind is JointKind.FREE for j in m.joints)
        empty = [lk.name for lk in m.links if not lk.geometry]
        assert empty == (["world"] if floating else []), name
        if floating:
            assert m.link_names[0] == "world"
        assert m.limits.contains(m.rest_pose())
        assert np.all(np.isfinite(m.forward_array(m.rest_pose())))


def test_planar_chains():
    for name, n in (("planar2", 2), ("planar3", 3), ("planar10", 10)):
        m = armik.load_model(name)
        assert m.dof == n
        assert all(j.axis == (0.0, 0.0, 1.0) for j in m.joints if j.kind is JointKind.REVOLUTE)
        q = np.random.default_rng(0).uniform(m.limits.lower, m.limits.upper)
        assert abs(m.forward(q)["tip"][2, 3]) < 1e-15  # stays in the plane


def test_hand_structure():
    m = armik.load_model("hand")
    assert m.dof >= 16
    assert m.joint("wrist").kind is JointKind.BALL
    assert m.joint("thumb_cmc").kind is JointKind.BALL
    for finger in ("index", "middle", "ring", "pinky", "thumb"):
        chain = []
        link = f"{finger}_tip"
        while m.parent_link(link) != "palm":
            link = m.parent_link(link)
            chain.append(link)
        assert len(chain) == 3, (finger, chain)  # three phalanges between palm and tip


def test_humanoid_structure():
    m = armik.load_model("humanoid")
    assert m.dof == 39
    # a floating root: the world link, then the pelvis on a free joint (6 entries first in q)
    assert m.link_names[:2] == ("world", "pelvis")
    assert m.joint("pelvis").kind is JointKind.FREE and m.joint_slice("pelvis") == slice(0, 6)
    assert m.q_names[:6] == ("pelvis.x", "pelvis.y", "pelvis.z", "pelvis.rx", "pelvis.ry",
                             "pelvis.rz")
    for j in ("spine", "neck", "shoulder_l", "shoulder_r", "hip_l", "hip_r"):
        assert m.joint(j).kind is JointKind.BALL
    for j in ("elbow_l", "elbow_r", "knee_l", "knee_r"):
        assert m.joint(j).kind is JointKind.REVOLUTE
    for lk in ("hand_l", "hand_r", "foot_l", "foot_r", "head"):
        m.link_index(lk)
    # standing: the pelvis frame sits at the pelvis centre 0.98 m up, its body drawn there;
    # feet near the ground, hips below the chest, head on top
    P = m.forward(m.rest_pose())
    np.testing.assert_allclose(P["pelvis"][:3, 3], (0.0, 0.0, 0.98), atol=1e-15)
    pelvis_z = P["pelvis"][2, 3] + m.links[1].geometry[0].xyz[2]
    assert pelvis_z == 0.98
    assert P["foot_l"][2, 3] < 0.2 < P["thigh_l"][2, 3] < pelvis_z + 0.1 < P["head"][2, 3]
    # moving the root moves the whole figure rigidly
    q = m.rest_pose()
    q[:6] = (0.3, -0.2, 0.1, 0.0, 0.0, math.pi / 2)
    Q = m.forward(q)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for lk in ("head", "hand_l", "foot_r"):
        want = (0.3, -0.2, 1.08) + turn @ (P[lk][:3, 3] - (0.0, 0.0, 0.98))
        np.testing.assert_allclose(Q[lk][:3, 3], want, atol=1e-12)


def test_desk_arm_is_openmanipulator_x():
    m = armik.load_model("desk_arm")
    assert m.joint_names == ("joint1", "joint2", "joint3", "joint4", "gripper")
    assert m.joint("gripper").kind is JointKind.PRISMATIC
    offsets = {"joint1": (0.012, 0.0, 0.017), "joint2": (0.0, 0.0, 0.0595),
               "joint3": (0.024, 0.0, 0.128), "joint4": (0.124, 0.0, 0.0),
               "end_effector_joint": (0.126, 0.0, 0.0)}
    for name, xyz in offsets.items():
        assert m.joint(name).origin_xyz == xyz
    assert m.joint("joint1").axis == (0, 0, 1)
    for name in ("joint2", "joint3", "joint4"):
        assert m.joint(name).axis == (0, 1, 0)
    pi = math.pi
    np.testing.assert_allclose(m.limits.lower[:4], [-0.9 * pi, -0.57 * pi, -0.3 * pi, -0.57 * pi],
                               atol=1e-6)
    np.testing.assert_allclose(m.limits.upper[:4], [0.9 * pi, 0.5 * pi, 0.44 * pi, 0.65 * pi],
                               atol=1e-6)
