"""Central finite-difference Jacobians, perturbing ball joints on the manifold."""

from __future__ import annotations

import numpy as np

from armik.core.spec import JointKind
from armik.core.transforms import exp_so3, log_so3


def perturb(model, q, k, h):
    """q with entry k moved by h: plain addition for revolute/prismatic entries; for a ball
    joint's entry, the rotation vector phi is moved so that its rotation changes by exp(h e_k)
    applied on the left in the joint frame (phi' = log(exp(h e_k) exp(phi))), i.e. on the
    manifold, not by adding to the rotation vector; a free joint's rotation entries likewise
    (its translation entries add)."""
    q = np.array(q, dtype=float)
    for j in model.joints:
        s = model.joint_slice(j.name)
        if j.kind is JointKind.FREE:  # its rotation vector: the last three entries
            s = slice(s.start + 3, s.stop)
        if s.start <= k < s.stop and j.kind in (JointKind.BALL, JointKind.FREE):
            e = np.zeros(3)
            e[k - s.start] = h
            q[s] = log_so3(exp_so3(e) @ exp_so3(q[s]))
            return q
    q[k] += h
    return q


def numerical_point_jacobian(model, q, link, point, h=1e-6):
    """Columns d p_world / d q_k by central differences; for ball entries the derivative is with
    respect to the left-perturbation coordinates (world angular velocity in the joint frame)."""
    J = np.zeros((3, model.dof))
    for k in range(model.dof):
        qp = perturb(model, q, k, h)
        qm = perturb(model, q, k, -h)
        dp = model.point_position(qp, link, point) - model.point_position(qm, link, point)
        J[:, k] = dp / (2 * h)
    return J


def numerical_rotvec_jacobian(model, q, link, point, h=1e-6):
    """Plain central differences in q (additive in the rotation-vector coordinates)."""
    J = np.zeros((3, model.dof))
    for k in range(model.dof):
        qp = np.array(q, dtype=float)
        qm = np.array(q, dtype=float)
        qp[k] += h
        qm[k] -= h
        dp = model.point_position(qp, link, point) - model.point_position(qm, link, point)
        J[:, k] = dp / (2 * h)
    return J
