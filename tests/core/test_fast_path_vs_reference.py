"""The fast path (armik.core.dls: generated kinematics, plain-float solves, downdated active
set) takes the step armik.core.reference defines, to 1e-12, on hypothesis-generated trees."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import reference as ref
from armik.core.dls import Problem
from armik.core.taskproblem import TaskProblem
from tests.helpers.strategies import models


@settings(max_examples=150, deadline=None)
@given(models(max_links=9), st.data())
def test_fast_pin_step_equals_the_reference_step_on_random_trees(model, data):
    seed = data.draw(st.integers(0, 2**31))
    at_limits = data.draw(st.booleans())
    if data.draw(st.booleans()):  # joint stiffness: the fast path scales its columns
        stiff = data.draw(st.lists(st.floats(0.05, 50.0), min_size=len(model.spec.joints),
                                   max_size=len(model.spec.joints)))
        model = armik.Model(replace(model.spec, joints=tuple(
            replace(j, stiffness=s) for j, s in zip(model.spec.joints, stiff))))
    links = data.draw(st.lists(st.sampled_from(model.link_names[1:]), min_size=1, max_size=4))
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    if at_limits:  # some entries exactly at a limit, as after earlier steps
        pick = rng.random(model.dof) < 0.4
        q[pick] = np.where(rng.random(model.dof) < 0.5, model.limits.lower,
                           model.limits.upper)[pick]
    poses = model.forward(q)
    # some points exactly at their link's origin: a ball joint there has all-zero columns
    pins = [armik.Pin(lk, rng.normal(size=3) * 0.05 * (rng.random() < 0.7),
                      poses[lk][:3, 3] + rng.normal(size=3) * float(rng.choice([0.01, 0.1, 1.0])),
                      weight=float(rng.uniform(0.3, 3.0))) for lk in links]
    max_step = float(rng.choice([0.05, 0.2, 1.2]))
    fast = Problem(model, pins)
    ev = fast.evaluate(q.tolist())
    lam = 1e-3 + ev.E
    got = np.array(fast.step(ev, fast.columns(ev), lam, max_step))
    kin = ref.Kinematics(model, q)
    J, e = ref.stacked(pins, kin)
    np.testing.assert_allclose(e @ e, ev.E, rtol=1e-12, atol=1e-15)
    moved = sorted({c for p in pins for c in model.moving_entries(p.link)})
    want = ref.step(model, J, e, q, lam, max_step, stiffness=model.stiffness, moved=moved)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # and the task path (what solve_ik uses for any other mix) is the reference itself
    slow = TaskProblem(model, pins)
    sev = slow.evaluate(q.tolist())
    np.testing.assert_allclose(slow.step(sev, slow.columns(sev), lam, max_step), want,
                               rtol=0, atol=0)
    assert model.limits.contains(got)


def test_unit_stiffness_uses_the_fast_path_and_both_agree_on_a_whole_solve():
    m = armik.load_model("planar10")
    target = (0.3, 0.4, 0.0)
    fast = armik.solve_ik(m, [armik.Pin("tip", (0, 0, 0), target)])
    # an explicit posture of weight 0 goes through the task path; its targets solved alone
    slow = armik.solve_ik(m, [armik.Pin("tip", (0, 0, 0), target),
                              armik.Posture(m.rest_pose(), 0.0)])
    assert fast.converged and slow.converged
    assert math.isclose(fast.error, 0.0, abs_tol=1e-6) and slow.error <= 1e-6


def test_a_ball_with_all_zero_columns_is_still_moved_by_the_step():
    """A pin at a ball joint's own centre: the ball's columns are exactly zero, yet it is one of
    the entries the pin moves (the step shortens its rotation vector beyond pi), in both."""
    from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec

    m = armik.Model(ModelSpec("ball", (LinkSpec("a"), LinkSpec("b")), (
        JointSpec("j", JointKind.BALL, "a", "b", lower=(-math.pi,) * 3, upper=(math.pi,) * 3),)))
    q = np.array([2.5, 2.5, 0.0])  # |phi| = 3.54 > pi
    pin = armik.Pin("b", (0, 0, 0), (0.1, 0.0, 0.0))
    fast = armik.ik_step(m, [pin], q)
    kin = ref.Kinematics(m, q)
    J, e = ref.stacked([pin], kin)
    assert not J.any()
    want = ref.step(m, J, e, q, 1e-3, 0.2, moved=m.moving_entries("b"))
    np.testing.assert_allclose(fast, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast, q * (1 - 2 * math.pi / np.linalg.norm(q)), atol=1e-12)
    np.testing.assert_allclose(m.forward(fast)["b"], m.forward(q)["b"], atol=1e-12)
