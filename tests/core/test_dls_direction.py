"""The DLS direction (sparse per-group m x m form, 3x3 form, dense n x n form) equals the
textbook dq = (J^T W J + lam W_q)^-1 J^T W e computed densely with numpy (W_q: the model's joint
stiffness; the fast path solves the problem scaled by W_q^-1/2 and scales its dq back)."""

from __future__ import annotations

import numpy as np
import pytest

import armik
from armik.core.dls import Problem

CASES = [
    ("planar2", ("tip",)),
    ("planar3", ("tip",)),
    ("planar3", ("tip", "link2")),  # 6 rows > 3 columns: the n x n form
    ("planar10", ("tip", "link5")),
    ("desk_arm", ("end_effector_link", "gripper_link")),
    ("hand", ("index_tip", "middle_tip", "ring_tip", "pinky_tip", "thumb_tip")),
    ("humanoid", ("hand_l", "hand_r", "foot_l", "foot_r")),
    ("humanoid", ("hand_l", "head", "foot_r", "hand_l")),
]


def reference(model, pins, q, lam, locked_q=()):
    J = np.vstack([np.sqrt(p.weight) * model.point_jacobian(q, p.link, p.point) for p in pins])
    e = np.concatenate([np.sqrt(p.weight) * (np.array(p.target)
                                             - model.point_position(q, p.link, p.point))
                        for p in pins])
    J[:, list(locked_q)] = 0.0
    A = J.T @ J + lam * np.diag(model.stiffness)
    dq = np.linalg.solve(A, J.T @ e)
    dq[list(locked_q)] = 0.0
    return dq


@pytest.mark.parametrize("name,links", CASES)
def test_direction_equals_dense_normal_equations(name, links):
    m = armik.load_model(name)
    rng = np.random.default_rng(5)
    for trial in range(4):
        q = rng.uniform(*m.limits.sampling_bounds())
        pins = [armik.Pin(lk, rng.normal(size=3) * 0.02, rng.normal(size=3) * 0.3,
                          weight=float(rng.uniform(0.2, 4.0))) for lk in links]
        prob = Problem(m, pins)
        ev = prob.evaluate(q.tolist())
        cols = prob.columns(ev)
        lam = 10.0 ** rng.uniform(-6, -1)
        locked = set(rng.choice(prob.st.nc, size=min(2, prob.st.nc - 1), replace=False).tolist()
                     ) if trial % 2 else set()
        dq = np.zeros(m.dof)
        dq[prob.st.qcols] = prob._unscaled(prob.direction(cols, ev.res, lam, locked))
        ref = reference(m, pins, q, lam, [prob.st.qcols[c] for c in locked])
        np.testing.assert_allclose(dq, ref, rtol=1e-7, atol=1e-10)


def test_independent_pins_split_into_groups():
    """On the humanoid with its pelvis fixed, the hands share the spine and the feet nothing:
    three groups. On its floating root every pin moves the root: one group."""
    from dataclasses import replace

    from armik.core.spec import JointKind

    m = armik.load_model("humanoid")
    pins = [armik.Pin(lk, (0, 0, 0), (0, 0, 0)) for lk in ("hand_l", "hand_r", "foot_l",
                                                            "foot_r")]
    assert sorted(map(sorted, Problem(m, pins).st.components)) == [[0, 1, 2, 3]]
    fixed = armik.Model(replace(m.spec, joints=tuple(
        replace(j, kind=JointKind.FIXED, lower=(), upper=()) if j.kind is JointKind.FREE else j
        for j in m.spec.joints)))
    assert fixed.dof == m.dof - 6
    assert sorted(map(sorted, Problem(fixed, pins).st.components)) == [[0, 1], [2], [3]]
