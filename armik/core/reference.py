"""The definition of armik's kinematics and of one IK step, in plain numpy.

Short and readable on purpose: this module is what the fast path (:mod:`armik.core.kernel`,
:mod:`armik.core.codegen`, :mod:`armik.core.dls`) must agree with (tests hold them equal to
1e-12 on hypothesis-generated trees and task mixes), and it is the solver for every task mix the
fast path does not cover (orientations, aims, postures, joint stiffness).

Forward kinematics, from the joint specs only (URDF conventions, :mod:`armik.core.spec`)::

    T_world_child = T_world_parent @ origin(xyz, rpy) @ motion(q_joint)

Frame Jacobian of a link: ``(6, dof)``, rows 0-2 the world velocity of the link's origin [m/s],
rows 3-5 its world angular velocity [rad/s], per unit rate of each q entry. A revolute joint
turns about its world axis through its child's origin; a prismatic one slides along it; a ball
joint's angular columns are ``R_world_child J_r(phi)``. A free joint's six columns are its
translation's (the joint frame's world axes, moving every point alike), then a ball's.

One step, for tasks i with error e_i (rows), Jacobian J_i (``J_i dq`` is the change that removes
e_i) and weight w_i, with per-entry joint stiffness s (``W_q = diag(s)``)::

    minimise  sum_i w_i |J_i dq - e_i|^2 + lam dq^T W_q dq
    dq = (J^T W J + lam W_q)^-1 J^T W e                         (n x n form)
       = W_q^-1/2 Jt^T (Jt Jt^T + lam I)^-1 et,  Jt = W^1/2 J W_q^-1/2, et = W^1/2 e
                                                               (m x m form, when m < n)

then the limits as an active set: the step is scaled so no |dq_k| exceeds ``max_step`` (or its
speed cap), entries it would push past a limit are set at that limit and locked, and the others
are re-solved against what is left (up to four rounds, then clipped); wrapping entries wrap; a
rotation vector the step moves (a ball's, or a free joint's last three entries) that is longer
than pi is replaced by the equivalent shorter one if the limits allow. Only the q entries the
tasks move (those of the joints between the root and the tasks' links) take part.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from armik.core.limits import TWO_PI
from armik.core.spec import JointKind
from armik.core.transforms import axis_angle_matrix, exp_so3, left_jacobian_so3, origin_transform
from armik.core.tree import Model

F64 = NDArray[np.float64]


def _unit(axis: Sequence[float]) -> F64:
    a = np.asarray(axis, dtype=np.float64)
    u: F64 = a / np.linalg.norm(a)
    return u


def forward(model: Model, q: F64) -> F64:
    """World transforms of every link, ``(n_links, 4, 4)`` in ``model.link_names`` order."""
    T = np.zeros((len(model.links), 4, 4))
    T[0] = np.eye(4)
    for j in model.joints:
        qj = q[model.joint_slice(j.name)]
        M = np.eye(4)
        if j.kind is JointKind.REVOLUTE:
            M[:3, :3] = axis_angle_matrix(_unit(j.axis), float(qj[0]))
        elif j.kind is JointKind.PRISMATIC:
            M[:3, 3] = _unit(j.axis) * qj[0]
        elif j.kind is JointKind.BALL:
            M[:3, :3] = exp_so3(qj)
        elif j.kind is JointKind.FREE:  # translation in the joint frame, then a ball's turn
            M[:3, 3] = qj[:3]
            M[:3, :3] = exp_so3(qj[3:])
        T[model.link_index(j.child)] = (T[model.link_index(j.parent)]
                                        @ origin_transform(j.origin_xyz, j.origin_rpy) @ M)
    return T


def _cross(a: F64, b: F64) -> F64:
    """Row-wise cross products of (k, 3) arrays (or a (k, 3) array and a 3-vector)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


class Kinematics:
    """FK at one q, and the frame Jacobians of its links (what tasks read)."""

    def __init__(self, model: Model, q: F64) -> None:
        self.model = model
        self.q = np.asarray(q, dtype=np.float64)
        self.T = forward(model, self.q)
        self._origin_jacobians: dict[int, tuple[F64, F64]] = {}

    def transform(self, link: str) -> F64:
        """World transform (4x4) of ``link``."""
        return self.T[self.model.link_index(link)]  # type: ignore[no-any-return]

    def _origin_jacobian(self, li: int) -> tuple[F64, F64]:
        """(3, dof) world velocity of link ``li``'s origin and (3, dof) angular velocity."""
        got = self._origin_jacobians.get(li)
        if got is not None:
            return got
        m = self.model
        p = self.T[li, :3, 3]
        Jv = np.zeros((3, m.dof))
        Jw = np.zeros((3, m.dof))
        c = li
        while c > 0:  # links are the root, then the child of each joint in joint order
            j = m.joints[c - 1]
            s = m.joint_slice(j.name)
            R, o = self.T[c, :3, :3], self.T[c, :3, 3]
            if j.kind is JointKind.REVOLUTE:
                w = R @ _unit(j.axis)
                Jv[:, s.start] = _cross(w, p - o)
                Jw[:, s.start] = w
            elif j.kind is JointKind.PRISMATIC:
                Jv[:, s.start] = R @ _unit(j.axis)
            elif j.kind is JointKind.BALL:
                W = R @ left_jacobian_so3(-self.q[s])  # J_r(phi) = J_l(-phi)
                Jv[:, s] = _cross(W.T, p - o).T
                Jw[:, s] = W
            elif j.kind is JointKind.FREE:
                pi = m.link_index(j.parent)
                O = origin_transform(j.origin_xyz, j.origin_rpy)[:3, :3]
                Jv[:, s.start:s.start + 3] = self.T[pi, :3, :3] @ O  # the joint frame's axes
                W = R @ left_jacobian_so3(-self.q[s.start + 3:s.stop])
                Jv[:, s.start + 3:s.stop] = _cross(W.T, p - o).T
                Jw[:, s.start + 3:s.stop] = W
            c = m.link_index(j.parent)
        self._origin_jacobians[li] = (Jv, Jw)
        return Jv, Jw

    def frame_jacobian(self, link: str, point: Sequence[float] = (0.0, 0.0, 0.0)) -> F64:
        """``(6, dof)``: world velocity [m/s] of ``point`` (in ``link``'s frame [m]) and the
        link's world angular velocity [rad/s] per unit rate of each q entry."""
        li = self.model.link_index(link)
        Jv, Jw = self._origin_jacobian(li)
        r = self.T[li, :3, :3] @ np.asarray(point, dtype=np.float64)  # origin -> point, world
        return np.vstack([Jv + _cross(Jw.T, r).T, Jw])


class Task(Protocol):
    """What the solver needs of a task: its error and Jacobian at one configuration.

    ``error`` has ``rows`` entries; ``J @ dq`` is the first-order change of q that removes it
    (the error's derivative is ``-J``). ``weight`` scales the task's rows in the least-squares
    sum. ``hard`` tasks count for convergence (``residual`` in [m] or [rad]); soft ones
    (a posture) only shape the solution."""

    @property
    def weight(self) -> float:
        """Scale of the task's rows in the least-squares sum (rows times sqrt(weight))."""

    @property
    def hard(self) -> bool:
        """True for a target that counts for convergence; False for a soft pull."""

    def error(self, kin: Kinematics) -> F64:
        """The task's error at ``kin``'s q, ``rows`` entries ([m] or [rad])."""

    def jacobian(self, kin: Kinematics) -> F64:
        """The ``(rows, dof)`` matrix J with ``J @ dq`` the first-order change of q that
        removes the error."""

    def residual(self, e: F64) -> float:
        """How far the task is from done for the error ``e`` ([m] or [rad]), compared with
        the solver's tolerance."""


def stacked(tasks: Sequence[Task], kin: Kinematics) -> tuple[F64, F64]:
    """``(J, e)`` of all tasks, each task's rows scaled by sqrt(weight)."""
    Js, es = [], []
    for t in tasks:
        sw = math.sqrt(t.weight)
        Js.append(sw * t.jacobian(kin))
        es.append(sw * t.error(kin))
    return np.vstack(Js), np.concatenate(es)


def direction(J: F64, e: F64, lam: float, stiffness: F64, free: Sequence[int]) -> F64:
    """The damped least-squares dq over the ``free`` columns (others 0), in the smaller form."""
    dq = np.zeros(J.shape[1])
    free = list(free)
    if not free:
        return dq
    r = 1.0 / np.sqrt(stiffness[free])
    Jt = J[:, free] * r
    m, n = Jt.shape
    if m < n:
        dq[free] = r * (Jt.T @ np.linalg.solve(Jt @ Jt.T + lam * np.eye(m), e))
    else:
        dq[free] = r * np.linalg.solve(Jt.T @ Jt + lam * np.eye(n), Jt.T @ e)
    return dq


def step(model: Model, J: F64, e: F64, q: F64, lam: float, max_step: float,
         caps: F64 | None = None, stiffness: F64 | None = None,
         moved: Sequence[int] | None = None) -> F64:
    """The next q from ``q``: the damped direction for the stacked ``(J, e)`` (see
    :func:`stacked`), clamped, with the limits as an active set (module docstring). ``moved``
    are the q entries the tasks move (:meth:`Model.moving_entries` of their links; default:
    the columns of J that are not all zero); the step leaves every other entry alone."""
    lo, hi, wraps = model.limits.lower, model.limits.upper, model.limits.wraps
    s = np.ones(model.dof) if stiffness is None else stiffness
    if moved is None:
        moved = [int(c) for c in np.flatnonzero(np.abs(J).sum(axis=0) > 0)]
    moved = sorted(int(c) for c in moved)
    moved_set = set(moved)

    def clamp(dq: F64) -> F64:
        f = 1.0
        big = float(np.abs(dq).max()) if dq.size else 0.0
        if big > max_step:
            f = max_step / big
        if caps is not None:
            for c in moved:
                a = abs(dq[c]) * f
                if a > caps[c]:
                    f *= caps[c] / a
        return dq * f if f != 1.0 else dq

    def crossing(dq: F64, fixed: dict[int, float]) -> list[int]:
        return [c for c in moved if not wraps[c] and c not in fixed
                and not lo[c] <= q[c] + dq[c] <= hi[c]]

    dq = clamp(direction(J, e, lam, s, moved))
    fixed: dict[int, float] = {}
    res = e.copy()
    for _round in range(4):
        hit = crossing(dq, fixed)
        if not hit:
            break
        for c in hit:
            fixed[c] = (lo[c] if q[c] + dq[c] < lo[c] else hi[c]) - q[c]
            res = res - J[:, c] * fixed[c]
        dq = clamp(direction(J, res, lam, s, [c for c in moved if c not in fixed]))
    qn: F64 = q.copy()
    for c in moved:
        v = q[c] + fixed.get(c, dq[c])
        if wraps[c]:
            base = 0.5 * (lo[c] + hi[c]) - math.pi
            v = base + math.fmod(v - base, TWO_PI)
            v += TWO_PI if v < base else 0.0
        else:
            v = min(max(v, lo[c]), hi[c])
        qn[c] = v
    for j in model.joints:  # the rotation vectors the step moves (it leaves others alone)
        sl = model.joint_slice(j.name)
        if j.kind is JointKind.FREE:
            sl = slice(sl.start + 3, sl.stop)
        if j.kind in (JointKind.BALL, JointKind.FREE) and sl.start in moved_set:
            t = float(np.linalg.norm(qn[sl]))
            if t > math.pi:
                short = qn[sl] * (1.0 - TWO_PI / t)
                if np.all(short >= lo[sl]) and np.all(short <= hi[sl]):
                    qn[sl] = short
    return qn
