"""One limited DLS step (Problem.step: generated kinematics, per-group plain-float solves,
downdated re-solves) equals the plain numpy reference of the same active-set step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import reference
from armik.core.dls import Problem

TWO_PI = 2.0 * math.pi


def reference_step(model, pins, q, lam, max_step):
    """The plain numpy definition (armik.core.reference.step) of the same step: the stacked
    sqrt(w)-scaled Jacobian and error of the pins, stiffness-scaled damped solve, limits as an
    active set, wraps wrapped, long ball rotation vectors shortened."""
    J = np.vstack([math.sqrt(p.weight) * model.point_jacobian(q, p.link, p.point) for p in pins])
    e = np.concatenate([math.sqrt(p.weight) * (np.array(p.target)
                                               - model.point_position(q, p.link, p.point))
                        for p in pins])
    return reference.step(model, J, e, q, lam, max_step, stiffness=model.stiffness)


CASES = [
    ("humanoid", ("hand_l", "hand_r", "foot_l", "foot_r")),
    ("humanoid", ("hand_l", "head")),
    ("planar10", ("tip",)),
    ("planar3", ("tip", "link2")),
    ("desk_arm", ("end_effector_link",)),
    ("hand", ("index_tip", "middle_tip", "thumb_tip")),
]


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(CASES), st.integers(0, 2**31), st.booleans())
def test_step_equals_dense_active_set_reference(case, seed, at_limits):
    name, links = case
    m = armik.load_model(name)
    rng = np.random.default_rng(seed)
    q = rng.uniform(*m.limits.sampling_bounds())
    if at_limits:  # some entries exactly at a limit, as after earlier steps (rest: elbows at 0)
        pick = rng.random(m.dof) < 0.4
        q[pick] = np.where(rng.random(m.dof) < 0.5, *m.limits.sampling_bounds())[pick]
    poses = m.forward(q)
    pins = [armik.Pin(lk, rng.normal(size=3) * 0.02,
                      poses[lk][:3, 3] + rng.normal(size=3) * float(rng.choice([0.01, 0.1, 0.5])),
                      weight=float(rng.uniform(0.3, 3.0))) for lk in links]
    prob = Problem(m, pins)
    ev = prob.evaluate(q.tolist())
    lam = 1e-3 + ev.E
    got = np.array(prob.step(ev, prob.columns(ev), lam, 0.2))
    want = reference_step(m, pins, q, lam, 0.2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.all(got >= m.limits.lower) and np.all(got <= m.limits.upper)


@pytest.mark.parametrize("name,links", CASES[:2])
def test_a_run_of_steps_from_rest_matches_the_reference_and_limits_lock(name, links):
    """The benchmark's situation: from the rest pose (humanoid elbows and knees at their
    lower limit 0), steps towards moving targets; every step equals the reference, and the
    active set is exercised (some step locks an entry, and a locked joint leaves its limit
    again later)."""
    m = armik.load_model(name)
    rng = np.random.default_rng(1)
    q = m.rest_pose()
    base = [m.forward(q)[lk][:3, 3] for lk in links]
    at_limit_steps = left_limit = 0
    for i in range(150):
        offs = 0.05 * np.sin(0.05 * i + np.arange(len(links)))[:, None] * rng.normal(size=(1, 3))
        pins = [armik.Pin(lk, (0, 0, 0), b + o) for lk, b, o in zip(links, base, offs)]
        prob = Problem(m, pins)
        ev = prob.evaluate(q.tolist())
        lam = 1e-3 + ev.E
        got = np.array(prob.step(ev, prob.columns(ev), lam, 0.2))
        np.testing.assert_allclose(got, reference_step(m, pins, q, lam, 0.2), rtol=0,
                                   atol=1e-12)
        on = (got == m.limits.lower) | (got == m.limits.upper)
        was = (q == m.limits.lower) | (q == m.limits.upper)
        at_limit_steps += bool(on.any())
        left_limit += bool((was & ~on).any())
        q = got
    assert at_limit_steps > 0 and left_limit > 0
