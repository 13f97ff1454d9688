"""The free joint (a floating root): q layout, FK, Jacobians against finite differences (in q
and on the manifold), the fast path against the reference, re-wrapping of its rotation vector,
translation limits, and the refusal anywhere but at the root."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import reference as ref
from armik.core.dls import Problem
from armik.core.so3 import right_jacobian_inverse_so3
from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec
from armik.core.transforms import exp_so3, left_jacobian_so3, log_so3, rpy_to_matrix
from armik.errors import ConfigError
from tests.helpers.numjac import numerical_point_jacobian, numerical_rotvec_jacobian
from tests.helpers.strategies import models

INF = math.inf


def floating(rpy=(0.0, 0.0, 0.0), lower=(-INF,) * 6, upper=(INF,) * 6, stiffness=1.0):
    """world -(free)-> body -(revolute y)-> arm -(ball)-> hand."""
    links = tuple(LinkSpec(n) for n in ("world", "body", "arm", "hand"))
    joints = (
        JointSpec("root", JointKind.FREE, "world", "body", (0.1, -0.2, 0.9), rpy,
                  lower=lower, upper=upper, stiffness=stiffness),
        JointSpec("shoulder", JointKind.REVOLUTE, "body", "arm", (0.0, 0.2, 0.3),
                  axis=(0.0, 1.0, 0.0), lower=(-2.0,), upper=(2.0,)),
        JointSpec("wrist", JointKind.BALL, "arm", "hand", (0.3, 0.0, 0.0),
                  lower=(-2.0,) * 3, upper=(2.0,) * 3),
    )
    return armik.Model(ModelSpec("floating", links, joints))


def test_q_layout_names_and_limits():
    m = floating(lower=(-1.0, -2.0, -0.5, -INF, -INF, -INF), upper=(1.0, 2.0, 0.25, INF, INF, INF))
    assert m.dof == 6 + 1 + 3
    assert m.q_names[:7] == ("root.x", "root.y", "root.z", "root.rx", "root.ry", "root.rz",
                             "shoulder")
    assert m.joint_slice("root") == slice(0, 6)
    assert m.joint_names[0] == "root"
    np.testing.assert_array_equal(m.limits.lower[:6], [-1.0, -2.0, -0.5, -INF, -INF, -INF])
    np.testing.assert_array_equal(m.rest_pose(), np.zeros(m.dof))
    assert m.moving_entries("body") == (0, 1, 2, 3, 4, 5)
    assert m.moving_entries("hand") == tuple(range(10))


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.4, -0.3, 1.1)])
def test_fk_translation_in_the_joint_frame_then_rotation_about_the_body_origin(rpy):
    m = floating(rpy=rpy)
    q = m.rest_pose()
    t, r = np.array([0.3, -0.1, 0.2]), np.array([0.5, -0.7, 1.9])
    q[:3], q[3:6] = t, r
    P = m.forward(q)
    R_joint = rpy_to_matrix(rpy)
    np.testing.assert_allclose(P["body"][:3, 3], np.array([0.1, -0.2, 0.9]) + R_joint @ t,
                               atol=1e-15)
    np.testing.assert_allclose(P["body"][:3, :3], R_joint @ exp_so3(r), atol=1e-15)
    # the rest of the figure rides along rigidly: the hand relative to the body is unchanged
    rest = m.forward(m.rest_pose())
    np.testing.assert_allclose(np.linalg.inv(P["body"]) @ P["hand"],
                               np.linalg.inv(rest["body"]) @ rest["hand"], atol=1e-14)
    np.testing.assert_allclose(ref.forward(m, q), m.forward_array(q), rtol=0, atol=1e-14)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.booleans())
def test_jacobians_match_central_differences_in_q_and_on_the_manifold(seed, tilted):
    m = floating(rpy=(0.4, -0.3, 1.1) if tilted else (0.0, 0.0, 0.0))
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, m.dof)
    q[3:6] = rng.normal(size=3) * rng.uniform(0.0, 1.0)  # rotation angles up to ~3 rad
    kin = ref.Kinematics(m, q)
    for link in ("body", "arm", "hand"):
        point = rng.normal(size=3) * 0.1
        J = m.point_jacobian(q, link, point)
        np.testing.assert_allclose(J, numerical_rotvec_jacobian(m, q, link, point), atol=2e-7)
        np.testing.assert_allclose(kin.frame_jacobian(link, point)[:3], J, rtol=0, atol=1e-12)
        # on the manifold: a turn exp(h e_k) of the joint frame moves the point with the world
        # angular velocity R_joint e_k, which the rotation columns give after J_l(r)^-1
        Jm = numerical_point_jacobian(m, q, link, point)
        np.testing.assert_allclose(J[:, 3:6] @ np.linalg.inv(left_jacobian_so3(q[3:6])),
                                   Jm[:, 3:6], atol=2e-7)
        np.testing.assert_allclose(J[:, :3], Jm[:, :3], atol=2e-7)
        # every point moves with the translation alike: the joint frame's axes
        R_joint = rpy_to_matrix((0.4, -0.3, 1.1) if tilted else (0.0, 0.0, 0.0))
        np.testing.assert_allclose(J[:, :3], R_joint, atol=1e-15)
    # the angular rows against differences of the body's orientation (log of R(q+h) R(q)^T)
    h = 1e-6
    Jw = kin.frame_jacobian("hand")[3:]
    for k in range(m.dof):
        qp, qm = q.copy(), q.copy()
        qp[k] += h
        qm[k] -= h
        Rp, Rm = m.forward(qp)["hand"][:3, :3], m.forward(qm)["hand"][:3, :3]
        np.testing.assert_allclose(log_so3(Rp @ Rm.T) / (2 * h), Jw[:, k], atol=2e-7)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31), st.floats(0.0, 1.0), st.sampled_from([0.05, 0.2, 1.2]))
def test_fast_step_equals_the_reference_with_an_unbounded_rotation_beyond_pi(seed, spread,
                                                                             max_step):
    """Rotation vectors longer than pi (unbounded limits): both paths take the same step and
    both shorten the rotation vector to the same rotation."""
    m = floating(stiffness=float(1.0 + 20 * spread))
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, m.dof)
    axis = rng.normal(size=3)
    q[3:6] = axis / np.linalg.norm(axis) * rng.uniform(2.5, 3.1)
    P = m.forward(q)
    pins = [armik.Pin("hand", rng.normal(size=3) * 0.05,
                      P["hand"][:3, 3] + rng.normal(size=3) * 0.3),
            armik.Pin("body", (0, 0, 0), P["body"][:3, 3] + rng.normal(size=3) * 0.1, 0.5)]
    fast = Problem(m, pins)
    ev = fast.evaluate(q.tolist())
    lam = 1e-3 + ev.E
    got = np.array(fast.step(ev, fast.columns(ev), lam, max_step))
    J, e = ref.stacked(pins, ref.Kinematics(m, q))
    want = ref.step(m, J, e, q, lam, max_step, stiffness=m.stiffness,
                    moved=m.moving_entries("hand"))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.linalg.norm(got[3:6]) <= math.pi + 1e-12


def test_the_rotation_vector_stays_within_pi_while_the_root_spins_turn_after_turn():
    """An Orient target on the body stepped around z by 0.5 rad, 40 times (3.2 turns): every
    ik_step keeps the rotation vector finite and at most pi long, and the body follows."""
    m = floating()
    q = m.rest_pose()
    longest = 0.0
    for i in range(1, 41):
        target = exp_so3([0.0, 0.0, 0.5 * i])
        for _ in range(6):
            q = armik.ik_step(m, [armik.Orient("body", target)], q, max_step=0.4)
            assert np.all(np.isfinite(q))
            longest = max(longest, float(np.linalg.norm(q[3:6])))
        err = log_so3(target @ m.forward(q)["body"][:3, :3].T)
        assert np.linalg.norm(err) < 1e-6, (i, err)
    assert longest <= math.pi + 1e-12
    assert longest > 3.0  # it did go round past the half turn


def test_a_step_composes_the_rotation_to_first_order():
    """The step's rotation entries are exponential coordinates: the body turns by
    exp(r + dr) = exp(r) exp(J_r(r) dr) + O(|dr|^2)."""
    m = floating()
    q = m.rest_pose()
    q[3:6] = [0.4, -1.1, 0.8]
    R0 = exp_so3(q[3:6])
    for scale in (1e-2, 1e-3):
        dr = np.array([0.3, 0.2, -0.5]) * scale
        Jr = np.linalg.inv(right_jacobian_inverse_so3(q[3:6]))
        gap = np.linalg.norm(log_so3((R0 @ exp_so3(Jr @ dr)).T @ exp_so3(q[3:6] + dr)))
        assert gap < 2.0 * np.linalg.norm(dr) ** 2


def test_a_free_root_reaches_a_target_no_fixed_chain_could():
    m = floating()
    res = armik.solve_ik(m, [armik.Pin("hand", (0, 0, 0), (3.0, -2.0, 0.5))])
    assert res.converged and res.error <= 1e-6
    np.testing.assert_allclose(m.point_position(res.q, "hand"), (3.0, -2.0, 0.5), atol=1e-6)


def test_translation_limits_hold_and_the_pin_stops_at_its_closest_point():
    lo, hi = (-0.2, -0.2, -0.1, -INF, -INF, -INF), (0.2, 0.2, 0.1, INF, INF, INF)
    m = floating(lower=lo, upper=hi)
    res = armik.solve_ik(m, [armik.Pin("body", (0, 0, 0), (1.0, 0.0, 0.9))])
    assert not res.converged
    assert m.limits.contains(res.q)
    assert res.q[0] == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_allclose(m.point_position(res.q, "body"), (0.3, 0.0, 0.9), atol=1e-7)


def test_a_free_joint_below_the_root_is_refused():
    links = tuple(LinkSpec(n) for n in ("base", "a", "b"))
    joints = (JointSpec("j", JointKind.REVOLUTE, "base", "a", lower=(-1.0,), upper=(1.0,)),
              JointSpec("f", JointKind.FREE, "a", "b", lower=(-INF,) * 6, upper=(INF,) * 6))
    with pytest.raises(ConfigError, match=r"joint 'f'\.parent: free joint 'f' hangs from link "
                                          r"'a', not from the root link 'base'.*parent = \"base\""):
        armik.Model(ModelSpec("bad", links, joints))


def test_a_free_joint_needs_six_limits():
    links = (LinkSpec("w"), LinkSpec("b"))
    joints = (JointSpec("f", JointKind.FREE, "w", "b", lower=(-1.0,) * 3, upper=(1.0,) * 3),)
    with pytest.raises(ConfigError, match="free joint needs 6 lower and upper limit values"):
        armik.Model(ModelSpec("bad", links, joints))


@settings(max_examples=40, deadline=None)
@given(models(max_links=7, kinds=(JointKind.FREE, JointKind.BALL, JointKind.REVOLUTE,
                                  JointKind.PRISMATIC)), st.integers(0, 2**31))
def test_random_trees_with_free_roots_solve_a_reachable_pin(model, seed):
    rng = np.random.default_rng(seed)
    q_goal = rng.uniform(model.limits.lower, model.limits.upper)
    link = model.link_names[-1]
    target = model.point_position(q_goal, link)
    res = armik.solve_ik(model, [armik.Pin(link, (0, 0, 0), target)])
    assert model.limits.contains(res.q)
    if any(j.kind is JointKind.FREE for j in model.joints):
        free = [j for j in model.joints if j.kind is JointKind.FREE]
        if link in _below(model, [j.child for j in free]):
            assert res.converged, res
    if res.converged:
        np.testing.assert_allclose(model.point_position(res.q, link), target, atol=1e-6)


def _below(model, roots):
    out = set(roots)
    for j in model.joints:
        if j.parent in out:
            out.add(j.child)
    return out


def test_sampling_bounds_close_unbounded_sides_only():
    m = floating(lower=(-0.2, -INF, 1.0, -INF, -INF, -INF), upper=(0.2, 0.5, INF, INF, INF, INF))
    lo, hi = m.limits.sampling_bounds()
    np.testing.assert_array_equal(lo[:6], [-0.2, 0.5 - 2 * math.pi, 1.0, -math.pi, -math.pi,
                                           -math.pi])
    np.testing.assert_array_equal(hi[:6], [0.2, 0.5, 1.0 + 2 * math.pi, math.pi, math.pi,
                                           math.pi])
    np.testing.assert_array_equal(lo[6:], m.limits.lower[6:])  # finite limits untouched
    np.testing.assert_array_equal(hi[6:], m.limits.upper[6:])


def test_restarts_keep_what_no_task_moves_and_the_root_where_it_stood():
    """The right hand pinned out of reach (the root stops at its 2 m translation limit): the
    solve restarts, yet the left arm and the legs, which no task moves, keep their start
    values exactly, and the result is the closest point within limits."""
    m = armik.load_model("humanoid")
    q0 = m.rest_pose()
    q0[m.joint_slice("shoulder_l")] = (0.3, -0.2, 0.1)
    q0[m.joint_slice("knee_r")] = 0.4
    res = armik.solve_ik(m, [armik.Pin("hand_r", (0, 0, 0), (4.0, 0.0, 1.0))], q0)
    assert not res.converged and res.restarts >= 1
    assert m.limits.contains(res.q)
    moved = set(m.moving_entries("hand_r"))
    still = [k for k in range(m.dof) if k not in moved]
    np.testing.assert_array_equal(res.q[still], q0[still])
    assert res.q[0] == pytest.approx(2.0, abs=1e-9)  # the root went as far as it may
