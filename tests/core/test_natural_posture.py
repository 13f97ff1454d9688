"""The built-in figures' stiffness: raising a hand moves the arm, not the back; the floating
humanoid crouches over pinned feet; curling a finger moves the finger, not the wrist (issue
12's targets)."""

from __future__ import annotations

import numpy as np

import armik
from armik.core.transforms import log_so3


def _turn_deg(before, after, link):
    return float(np.degrees(np.linalg.norm(log_so3(after[link][:3, :3]
                                                   @ before[link][:3, :3].T))))


def test_humanoid_raises_a_hand_above_its_shoulder_with_the_arm():
    m = armik.load_model("humanoid")
    q0 = m.rest_pose()
    rest = m.forward(q0)
    target = rest["upper_arm_r"][:3, 3] + np.array([0.1, 0.0, 0.45])  # above the shoulder
    pins = [armik.Pin("foot_l", (0, 0, 0), rest["foot_l"][:3, 3]),
            armik.Pin("foot_r", (0, 0, 0), rest["foot_r"][:3, 3]),
            armik.Pin("hand_r", (0, 0, 0), target)]
    res = armik.solve_ik(m, pins, q0)
    assert res.converged and max(res.errors) <= 1e-3
    assert m.limits.contains(res.q)
    got = m.forward(res.q)
    for p in pins:
        assert np.linalg.norm(got[p.link][:3, 3] - p.target) <= 1e-3
    assert _turn_deg(rest, got, "chest") <= 10.0
    assert _turn_deg(rest, got, "pelvis") <= 10.0
    assert _turn_deg(rest, got, "upper_arm_r") >= 90.0  # the arm did the raising
    # the same pose without the stiffness bends the back: the tuning is what keeps it upright
    from dataclasses import replace

    soft = armik.Model(replace(m.spec, joints=tuple(replace(j, stiffness=1.0)
                                                    for j in m.spec.joints)))
    res_soft = armik.solve_ik(soft, pins, q0)
    assert res_soft.converged
    assert _turn_deg(rest, soft.forward(res_soft.q), "chest") > 30.0


def test_humanoid_crouches_over_pinned_feet():
    """Feet pinned where they rest, the pelvis pinned 0.15 m lower: every pin within 1 mm, by
    bending the knees (the floating root moves the body over the feet), the body upright."""
    m = armik.load_model("humanoid")
    q0 = m.rest_pose()
    rest = m.forward(q0)
    low = rest["pelvis"][:3, 3] - np.array([0.0, 0.0, 0.15])
    pins = [armik.Pin("foot_l", (0, 0, 0), rest["foot_l"][:3, 3]),
            armik.Pin("foot_r", (0, 0, 0), rest["foot_r"][:3, 3]),
            armik.Pin("pelvis", (0, 0, 0), low)]
    res = armik.solve_ik(m, pins, q0, tol=1e-6)
    assert res.converged and max(res.errors) <= 1e-6
    assert m.limits.contains(res.q)
    got = m.forward(res.q)
    for p in pins:
        assert np.linalg.norm(got[p.link][:3, 3] - p.target) <= 1e-3
    np.testing.assert_allclose(res.q[m.joint_slice("pelvis")][2], -0.15, atol=1e-6)
    for knee in ("knee_l", "knee_r"):  # a 0.15 m drop of 0.85 m legs: about 69 deg each
        assert 50.0 <= np.degrees(res.q[m.joint_slice(knee)][0]) <= 90.0, knee
    assert _turn_deg(rest, got, "pelvis") <= 10.0
    assert _turn_deg(rest, got, "chest") <= 10.0


def test_hand_curls_a_finger_with_the_finger():
    m = armik.load_model("hand")
    q0 = m.rest_pose()
    rest = m.forward(q0)
    # bend the index finger: its own joints can put the tip there
    qc = q0.copy()
    for j in ("index_mcp", "index_pip", "index_dip"):
        qc[m.joint_slice(j)] = 0.6 * np.clip(1.0, m.limits.lower[m.joint_slice(j)],
                                             m.limits.upper[m.joint_slice(j)])
    target = m.forward(qc)["index_tip"][:3, 3]
    assert np.linalg.norm(target - rest["index_tip"][:3, 3]) > 0.02
    res = armik.solve_ik(m, [armik.Pin("index_tip", (0, 0, 0), target)], q0)
    assert res.converged and res.error <= 1e-6
    got = m.forward(res.q)
    assert _turn_deg(rest, got, "palm") <= 2.0  # 3.9 deg with a wrist as free as a finger
    moved = {j: float(np.abs(res.q[m.joint_slice(j)] - q0[m.joint_slice(j)]).max())
             for j in ("index_mcp", "index_pip", "index_dip")}
    assert min(moved.values()) > 0.05, moved
