"""Plain-Python-float kinematics kernel: the hot path behind FK, Jacobians and IK.

A model is compiled once (at build time) into flat tuples of floats per joint; evaluating forward
kinematics then costs a few hundred float operations and no numpy calls, which for the small
fixed-size 3x3 math of a kinematic chain is several times faster than numpy (whose per-call
overhead is 1.5-4 us). Rotations are row-major 9-tuples ``(r00, r01, r02, r10, ..., r22)``,
positions 3-tuples, both in the world frame; lengths [m], angles [rad].

Joint records (one per joint, parents before children) are tuples::

    (kind, parent, child, qi, tx, ty, tz, O, axcode, ax, ay, az)

``kind`` is one of the ``K_*`` codes (``NQ[kind]`` entries of q: a free joint's
``q[qi:qi + 3]`` is its translation [m] in the joint frame, ``q[qi + 3:qi + 6]`` its rotation
vector [rad]), ``parent``/``child`` are link indices, ``qi`` the first index in q, ``t`` the
joint origin in the parent frame, ``O`` the origin rotation (None when it is the identity),
``axcode`` 0/1/2 when the axis is +-x/y/z (then ``ax, ay, az`` is that signed unit
vector) or -1 for a general unit axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

K_FIXED = 0
K_REVOLUTE = 1
K_PRISMATIC = 2
K_BALL = 3
K_FREE = 4

NQ = (0, 1, 1, 3, 6)  # entries of q per kind code

R9 = tuple[float, float, float, float, float, float, float, float, float]
P3 = tuple[float, float, float]
JointRec = tuple[int, int, int, int, float, float, float, "R9 | None", int, float, float, float]

IDENTITY9: R9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
ZERO3: P3 = (0.0, 0.0, 0.0)

_cos = math.cos
_sin = math.sin
_sqrt = math.sqrt


def mul9(a: R9, b: R9) -> R9:
    """Product of two row-major 3x3 rotations."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (
        a0 * b0 + a1 * b3 + a2 * b6,
        a0 * b1 + a1 * b4 + a2 * b7,
        a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6,
        a3 * b1 + a4 * b4 + a5 * b7,
        a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6,
        a6 * b1 + a7 * b4 + a8 * b7,
        a6 * b2 + a7 * b5 + a8 * b8,
    )


def _ab(t2: float) -> tuple[float, float]:
    """``(sin t / t, (1 - cos t) / t^2)`` for ``t2 = t^2`` without cancellation
    (``1 - cos t = 2 sin^2(t / 2)``)."""
    if t2 < 1e-12:
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    t = _sqrt(t2)
    h = _sin(0.5 * t)
    return _sin(t) / t, 2.0 * h * h / t2


def _c(t2: float) -> float:
    """``(t - sin t) / t^3`` for ``t2 = t^2``: its Taylor series (Horner) below t = 1, where the
    closed form loses digits to cancellation."""
    if t2 < 1.0:
        return (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0 * (
            1.0 - t2 / 156.0 * (1.0 - t2 / 210.0 * (1.0 - t2 / 272.0 * (
                1.0 - t2 / 342.0)))))))) / 6.0
    t = _sqrt(t2)
    return (t - _sin(t)) / (t2 * t)


def so3_coefficients(t2: float) -> tuple[float, float, float]:
    """``(sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3)`` for ``t2 = t^2``, accurate to
    rounding at every angle."""
    a, b = _ab(t2)
    return a, b, _c(t2)


def exp9(x: float, y: float, z: float) -> R9:
    """Rotation of the rotation vector (x, y, z) [rad] (Rodrigues), as a 9-tuple."""
    a, b = _ab(x * x + y * y + z * z)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return (
        1.0 - b * (yy + zz),
        b * xy - a * z,
        b * xz + a * y,
        b * xy + a * z,
        1.0 - b * (xx + zz),
        b * yz - a * x,
        b * xz - a * y,
        b * yz + a * x,
        1.0 - b * (xx + yy),
    )


def right_jacobian9(x: float, y: float, z: float) -> R9:
    """SO(3) right Jacobian J_r(phi) = J_l(-phi) as a 9-tuple: world angular velocity of a ball
    joint's child is ``R_world_child @ J_r(phi) @ phi_dot``."""
    t2 = x * x + y * y + z * z
    _s, a = _ab(t2)
    b = _c(t2)
    # J_r = I - a K + b K^2 with K = [phi]x; K^2 = phi phi^T - t2 I
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return (
        1.0 - b * (yy + zz),
        a * z + b * xy,
        -a * y + b * xz,
        -a * z + b * xy,
        1.0 - b * (xx + zz),
        a * x + b * yz,
        a * y + b * xz,
        -a * x + b * yz,
        1.0 - b * (xx + yy),
    )


def forward(
    joints: Sequence[JointRec], q: Sequence[float], Rs: list[R9], ps: list[P3]
) -> None:
    """Fill ``Rs[link]``/``ps[link]`` (world rotation / origin) for every child of ``joints``.

    ``Rs``/``ps`` must already hold the parents of the first joints (the root at index 0).
    """
    for kind, par, child, qi, tx, ty, tz, O, axc, ax, ay, az in joints:
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = Rs[par]
        px, py, pz = ps[par]
        jx = px + r0 * tx + r1 * ty + r2 * tz
        jy = py + r3 * tx + r4 * ty + r5 * tz
        jz = pz + r6 * tx + r7 * ty + r8 * tz
        if O is not None:
            o0, o1, o2, o3, o4, o5, o6, o7, o8 = O
            r0, r1, r2, r3, r4, r5, r6, r7, r8 = (
                r0 * o0 + r1 * o3 + r2 * o6, r0 * o1 + r1 * o4 + r2 * o7,
                r0 * o2 + r1 * o5 + r2 * o8, r3 * o0 + r4 * o3 + r5 * o6,
                r3 * o1 + r4 * o4 + r5 * o7, r3 * o2 + r4 * o5 + r5 * o8,
                r6 * o0 + r7 * o3 + r8 * o6, r6 * o1 + r7 * o4 + r8 * o7,
                r6 * o2 + r7 * o5 + r8 * o8,
            )  # fmt: skip
        if kind == K_REVOLUTE:
            if axc == 2:
                th = q[qi] * az
                c = _cos(th)
                s = _sin(th)
                Rs[child] = (
                    c * r0 + s * r1, c * r1 - s * r0, r2,
                    c * r3 + s * r4, c * r4 - s * r3, r5,
                    c * r6 + s * r7, c * r7 - s * r6, r8,
                )  # fmt: skip
            elif axc == 1:
                th = q[qi] * ay
                c = _cos(th)
                s = _sin(th)
                Rs[child] = (
                    c * r0 - s * r2, r1, s * r0 + c * r2,
                    c * r3 - s * r5, r4, s * r3 + c * r5,
                    c * r6 - s * r8, r7, s * r6 + c * r8,
                )  # fmt: skip
            elif axc == 0:
                th = q[qi] * ax
                c = _cos(th)
                s = _sin(th)
                Rs[child] = (
                    r0, c * r1 + s * r2, c * r2 - s * r1,
                    r3, c * r4 + s * r5, c * r5 - s * r4,
                    r6, c * r7 + s * r8, c * r8 - s * r7,
                )  # fmt: skip
            else:
                th = q[qi]
                Rs[child] = mul9(
                    (r0, r1, r2, r3, r4, r5, r6, r7, r8), exp9(ax * th, ay * th, az * th)
                )
            ps[child] = (jx, jy, jz)
        elif kind == K_PRISMATIC:
            d = q[qi]
            Rs[child] = (r0, r1, r2, r3, r4, r5, r6, r7, r8)
            ps[child] = (
                jx + d * (r0 * ax + r1 * ay + r2 * az),
                jy + d * (r3 * ax + r4 * ay + r5 * az),
                jz + d * (r6 * ax + r7 * ay + r8 * az),
            )
        elif kind == K_BALL:
            Rs[child] = mul9(
                (r0, r1, r2, r3, r4, r5, r6, r7, r8), exp9(q[qi], q[qi + 1], q[qi + 2])
            )
            ps[child] = (jx, jy, jz)
        elif kind == K_FREE:  # translate along the joint frame's axes, then rotate (a ball's)
            a, b, c = q[qi], q[qi + 1], q[qi + 2]
            ps[child] = (
                jx + r0 * a + r1 * b + r2 * c,
                jy + r3 * a + r4 * b + r5 * c,
                jz + r6 * a + r7 * b + r8 * c,
            )
            Rs[child] = mul9(
                (r0, r1, r2, r3, r4, r5, r6, r7, r8), exp9(q[qi + 3], q[qi + 4], q[qi + 5])
            )
        else:
            Rs[child] = (r0, r1, r2, r3, r4, r5, r6, r7, r8)
            ps[child] = (jx, jy, jz)


def point_world(R: R9, p: P3, point: P3) -> P3:
    """World position of ``point`` (given in a link frame with world rotation R, origin p)."""
    x, y, z = point
    return (
        p[0] + R[0] * x + R[1] * y + R[2] * z,
        p[1] + R[3] * x + R[4] * y + R[5] * z,
        p[2] + R[6] * x + R[7] * y + R[8] * z,
    )


def point_columns(
    chain: Sequence[JointRec],
    q: Sequence[float],
    Rs: Sequence[R9],
    ps: Sequence[P3],
    pw: P3,
    ball_cache: dict[int, R9] | None = None,
) -> list[P3]:
    """Jacobian columns (world velocity of the world point ``pw`` per unit joint rate) of the
    movable joints in ``chain`` (ancestors of the point's link), in chain order; a ball joint
    contributes three columns, a free joint six (its joint frame's axes, then a ball's three).
    ``ball_cache`` (child link -> R_world_child J_r(phi)) lets several points on one
    configuration share the ball joints' work."""
    cols: list[P3] = []
    wx, wy, wz = pw
    for kind, par, child, qi, _tx, _ty, _tz, O, axc, ax, ay, az in chain:
        R = Rs[child]
        if kind == K_REVOLUTE:
            o = ps[child]
            dx = wx - o[0]
            dy = wy - o[1]
            dz = wz - o[2]
            if axc == 2:  # world axis = +-third column of R
                a0 = R[2] * az
                a1 = R[5] * az
                a2 = R[8] * az
            elif axc == 1:
                a0 = R[1] * ay
                a1 = R[4] * ay
                a2 = R[7] * ay
            elif axc == 0:
                a0 = R[0] * ax
                a1 = R[3] * ax
                a2 = R[6] * ax
            else:
                a0 = R[0] * ax + R[1] * ay + R[2] * az
                a1 = R[3] * ax + R[4] * ay + R[5] * az
                a2 = R[6] * ax + R[7] * ay + R[8] * az
            cols.append((a1 * dz - a2 * dy, a2 * dx - a0 * dz, a0 * dy - a1 * dx))
        elif kind == K_PRISMATIC:
            cols.append(
                (
                    R[0] * ax + R[1] * ay + R[2] * az,
                    R[3] * ax + R[4] * ay + R[5] * az,
                    R[6] * ax + R[7] * ay + R[8] * az,
                )
            )
        elif kind == K_BALL or kind == K_FREE:
            o = ps[child]
            dx = wx - o[0]
            dy = wy - o[1]
            dz = wz - o[2]
            qr = qi
            if kind == K_FREE:  # the translation moves every point along the joint axes
                Rj = Rs[par] if O is None else mul9(Rs[par], O)
                cols.append((Rj[0], Rj[3], Rj[6]))
                cols.append((Rj[1], Rj[4], Rj[7]))
                cols.append((Rj[2], Rj[5], Rj[8]))
                qr = qi + 3
            W = None if ball_cache is None else ball_cache.get(child)
            if W is None:
                W = mul9(R, right_jacobian9(q[qr], q[qr + 1], q[qr + 2]))
                if ball_cache is not None:
                    ball_cache[child] = W
            for k in range(3):
                a0 = W[k]
                a1 = W[3 + k]
                a2 = W[6 + k]
                cols.append((a1 * dz - a2 * dy, a2 * dx - a0 * dz, a0 * dy - a1 * dx))
    return cols
