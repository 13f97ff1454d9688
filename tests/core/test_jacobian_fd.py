"""Analytic point Jacobians against central finite differences, every joint kind."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core.spec import JointKind
from armik.core.transforms import left_jacobian_so3
from tests.helpers.numjac import numerical_point_jacobian, numerical_rotvec_jacobian
from tests.helpers.strategies import models, q_within

points = st.tuples(*[st.floats(-0.2, 0.2, allow_nan=False)] * 3)


@settings(max_examples=80, deadline=None)
@given(models(), st.integers(0, 2**31), points)
def test_random_trees_all_joint_kinds(model, seed, point):
    q = q_within(model, seed)
    for link in model.link_names:
        J = model.point_jacobian(q, link, point)
        np.testing.assert_allclose(J, numerical_rotvec_jacobian(model, q, link, point),
                                   atol=2e-7)


@settings(max_examples=60, deadline=None)
@given(models(kinds=(JointKind.BALL, JointKind.REVOLUTE)), st.integers(0, 2**31), points)
def test_ball_columns_on_the_manifold(model, seed, point):
    """Perturbing a ball joint on SO(3) (R_J exp(h e_k) exp(phi)), never by adding to phi: the
    point moves with the world angular velocity R_J e_k, which the analytic ball columns give
    after undoing the left Jacobian: J_ball @ inv(J_l(phi))."""
    q = q_within(model, seed)
    link = model.link_names[-1]
    J = model.point_jacobian(q, link, point)
    Jm = numerical_point_jacobian(model, q, link, point)
    for j in model.joints:
        s = model.joint_slice(j.name)
        if j.kind is JointKind.BALL:
            np.testing.assert_allclose(J[:, s] @ np.linalg.inv(left_jacobian_so3(q[s])),
                                       Jm[:, s], atol=2e-7)
        else:
            np.testing.assert_allclose(J[:, s], Jm[:, s], atol=2e-7)


@pytest.mark.parametrize("name", ["hand", "humanoid"])
def test_builtin_ball_models(name):
    m = armik.load_model(name)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(*m.limits.sampling_bounds())
        for link in m.link_names:
            point = rng.normal(size=3) * 0.03
            np.testing.assert_allclose(m.point_jacobian(q, link, point),
                                       numerical_rotvec_jacobian(m, q, link, point), atol=2e-7)


def test_ball_jacobian_near_zero_rotation_is_finite_and_correct():
    m = armik.load_model("humanoid")
    q = m.rest_pose()
    q[m.joint_slice("shoulder_l")] = [1e-9, -2e-9, 0.0]
    J = m.point_jacobian(q, "hand_l", (0, 0, 0))
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, numerical_rotvec_jacobian(m, q, "hand_l", (0, 0, 0)),
                               atol=2e-7)
