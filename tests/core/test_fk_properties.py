"""Forward kinematics: composition along the tree against an independent numpy implementation."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armik.core.spec import JointKind
from armik.core.transforms import axis_angle_matrix, exp_so3, origin_transform, transform
from tests.helpers.strategies import models, q_within


def motion(joint, q):
    a = np.array(joint.axis, dtype=float)
    a = a / np.linalg.norm(a)
    if joint.kind is JointKind.REVOLUTE:
        return transform(axis_angle_matrix(a, q[0]))
    if joint.kind is JointKind.PRISMATIC:
        return transform(None, a * q[0])
    if joint.kind is JointKind.BALL:
        return transform(exp_so3(q))
    if joint.kind is JointKind.FREE:  # translate in the joint frame, then turn about there
        return transform(None, q[:3]) @ transform(exp_so3(q[3:]))
    return np.eye(4)


@settings(max_examples=100, deadline=None)
@given(models(max_links=8), st.integers(0, 2**31))
def test_child_pose_is_parent_pose_times_origin_times_motion(model, seed):
    q = q_within(model, seed)
    poses = model.forward(q)
    assert np.allclose(poses[model.link_names[0]], np.eye(4))
    for j in model.joints:
        expected = (poses[j.parent] @ origin_transform(j.origin_xyz, j.origin_rpy)
                    @ motion(j, q[model.joint_slice(j.name)]))
        np.testing.assert_allclose(poses[j.child], expected, atol=1e-12)
        R = poses[j.child][:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(models(max_links=6), st.integers(0, 2**31), st.tuples(*[st.floats(-1, 1)] * 3))
def test_point_position_is_pose_applied_to_point(model, seed, point):
    q = q_within(model, seed)
    T = model.forward_array(q)
    for i, link in enumerate(model.link_names):
        np.testing.assert_allclose(model.point_position(q, link, point),
                                   T[i, :3, :3] @ np.array(point) + T[i, :3, 3], atol=1e-12)
