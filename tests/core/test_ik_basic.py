"""IK on the built-in chains: convergence with real numbers, limits, steps."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

import armik


def reachable_target(m, link, rng):
    q = rng.uniform(*m.limits.sampling_bounds())
    return m.forward(q)[link][:3, 3]


@pytest.mark.parametrize("name,link", [("planar3", "tip"), ("planar10", "tip"),
                                       ("desk_arm", "end_effector_link")])
def test_solve_reaches_random_reachable_targets(name, link):
    m = armik.load_model(name)
    rng = np.random.default_rng(1)
    for _ in range(20):
        target = reachable_target(m, link, rng)
        res = armik.solve_ik(m, [armik.Pin(link, (0, 0, 0), target)], m.rest_pose())
        assert res.converged, (target, res)
        assert res.error <= 1e-6
        assert m.limits.contains(res.q)
        p = m.forward(res.q)[link][:3, 3]
        assert np.linalg.norm(p - target) <= 1e-6


def test_ik_step_reduces_error_and_converges_planar3():
    m = armik.load_model("planar3")
    target = np.array([0.3, 0.5, 0.0])
    pin = armik.Pin("tip", (0, 0, 0), target)
    q = m.rest_pose()
    errs = []
    for _ in range(60):
        q = armik.ik_step(m, [pin], q, damping=1e-3)
        errs.append(np.linalg.norm(m.forward(q)["tip"][:3, 3] - target))
    assert all(b <= a + 1e-12 for a, b in pairwise(errs))
    assert errs[-1] < 1e-5


def test_unreachable_target_ends_at_closest_point():
    m = armik.load_model("planar3")
    target = np.array([2.0, 0.0, 0.0])  # reach is 0.9 m
    res = armik.solve_ik(m, [armik.Pin("tip", (0, 0, 0), target)], [0.3, 0.3, 0.3])
    assert not res.converged
    np.testing.assert_allclose(m.forward(res.q)["tip"][:3, 3], [0.9, 0, 0], atol=1e-5)
    assert abs(res.error - 1.1) < 1e-5
