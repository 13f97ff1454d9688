"""SO(3): the one home of rotation math (exp/log, quaternions, hat, Jacobians).

Pure numpy + stdlib, float64. Core kinematics, animation and skinning all call this module.

Conventions: rotation matrices are 3x3 (or stacks ``(..., 3, 3)``); rotation vectors ``phi`` are
``axis * angle`` [rad] (the q layout of a ball joint); quaternions are ``(w, x, y, z)`` with unit
norm and, where this module makes one from a matrix, ``w >= 0``. :func:`log_so3` returns the
principal rotation vector (angle in [0, pi]).

The logarithm goes through the quaternion (Shepperd's branch on the largest of trace and the
diagonal, then ``2 atan2(|v|, w)``): its relative error stays at rounding both near 0 and near
pi, where the trace/arccos formula loses up to 1e-6 rad within 1e-5 rad of pi (measured
against 40-digit Rodrigues; see tests/core/test_so3.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from armik.core.kernel import P3, R9, so3_coefficients

F64 = NDArray[np.float64]

__all__ = [
    "F64",
    "axis_angle_matrix",
    "exp_so3",
    "exp_so3_many",
    "hat",
    "left_jacobian_so3",
    "log_so3",
    "log_so3_many",
    "quat_conj",
    "quat_from_matrix",
    "quat_from_rotvec",
    "quat_mul",
    "right_jacobian_inverse_so3",
    "rotation_angle_many",
    "rotvec_from_quat",
]


def hat(v: Sequence[float] | F64) -> F64:
    """The cross-product matrix ``[v]x``, with ``hat(a) @ b == cross(a, b)``.

    Args:
        v: a 3-vector (any unit).

    Returns:
        The 3x3 skew-symmetric matrix of ``v``.
    """
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exp_so3(phi: Sequence[float] | F64) -> F64:
    """Rotation matrix of a rotation vector (the SO(3) exponential map, Rodrigues).

    Args:
        phi: rotation vector ``axis * angle`` [rad].

    Returns:
        The 3x3 rotation matrix; the coefficients are accurate to rounding at every angle.
    """
    v = np.asarray(phi, dtype=np.float64)
    K = hat(v)
    a, b, _c = so3_coefficients(float(v @ v))
    return np.eye(3) + a * K + b * (K @ K)


def axis_angle_matrix(axis: Sequence[float] | F64, angle: float) -> F64:
    """Rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    K = hat(axis)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def quat9(m00: float, m01: float, m02: float, m10: float, m11: float, m12: float,
          m20: float, m21: float, m22: float) -> tuple[float, float, float, float]:
    """Shepperd's method on the nine Python floats of a row-major rotation: (w, x, y, z),
    ``w >= 0``, unit (the float path of :func:`quat_from_matrix`)."""
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        w, x, y, z = 1.0 + tr, m21 - m12, m02 - m20, m10 - m01
    elif m00 >= m11 and m00 >= m22:
        w, x, y, z = m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20
    elif m11 >= m22:
        w, x, y, z = m02 - m20, m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21
    else:
        w, x, y, z = m10 - m01, m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


def _quat4(R: F64) -> tuple[float, float, float, float]:
    """:func:`quat9` of one 3x3 matrix."""
    return quat9(float(R[0, 0]), float(R[0, 1]), float(R[0, 2]),
                 float(R[1, 0]), float(R[1, 1]), float(R[1, 2]),
                 float(R[2, 0]), float(R[2, 1]), float(R[2, 2]))


def quat_from_matrix(R: F64) -> F64:
    """Unit quaternions of rotation matrices (Shepperd's method), ``w >= 0``.

    The branch on the largest of (trace, R00, R11, R22) keeps it accurate near 180 degrees.

    Args:
        R: one rotation matrix ``(3, 3)`` or a stack ``(..., 3, 3)``.

    Returns:
        ``(4,)`` or ``(..., 4)`` quaternions (w, x, y, z).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape == (3, 3):
        return np.array(_quat4(R))
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = r00 + r11 + r22
    cands = np.stack(
        [
            np.stack([1 + tr, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                      R[..., 1, 0] - R[..., 0, 1]], -1),
            np.stack([R[..., 2, 1] - R[..., 1, 2], 1 + r00 - r11 - r22,
                      R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
            np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0],
                      1 - r00 + r11 - r22, R[..., 1, 2] + R[..., 2, 1]], -1),
            np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0],
                      R[..., 1, 2] + R[..., 2, 1], 1 - r00 - r11 + r22], -1),
        ],
        axis=-2,
    )
    choice = np.argmax(np.stack([tr, r00, r11, r22], -1), axis=-1)
    q = np.take_along_axis(cands, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., :1] < 0.0, -q, q), dtype=np.float64)


def quat_from_rotvec(phi: Sequence[float] | F64) -> F64:
    """Unit quaternion (w, x, y, z) of the rotation vector ``phi`` [rad]."""
    p = np.asarray(phi, dtype=np.float64)
    theta = float(np.linalg.norm(p))
    half = 0.5 * theta
    k = 0.5 - theta * theta / 48.0 if theta < 1e-6 else math.sin(half) / theta
    return np.concatenate(([math.cos(half)], k * p))


def rotvec3(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Principal rotation vector [rad] of a unit quaternion, on Python floats."""
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    k = 2.0 / max(w, 1e-300) if s < 1e-12 else 2.0 * math.atan2(s, w) / s
    return k * x, k * y, k * z


def log9(m: R9) -> P3:
    """Principal rotation vector [rad] of a row-major rotation: :func:`quat9` then :func:`rotvec3`,
    the operations of :func:`log_so3`."""
    return rotvec3(*quat9(*m))


def jr_inv9(x: float, y: float, z: float) -> R9:
    """``J_r(phi)^-1 = I + [phi]x / 2 + c [phi]x^2`` (as
    :func:`right_jacobian_inverse_so3`, on floats), row-major."""
    t2 = x * x + y * y + z * z
    if t2 < 1e-4:
        c = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        t = math.sqrt(t2)
        c = 1.0 / t2 - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    # [phi]x^2 = phi phi^T - t2 I
    return (1.0 + c * (x * x - t2), -0.5 * z + c * x * y, 0.5 * y + c * x * z,
            0.5 * z + c * x * y, 1.0 + c * (y * y - t2), -0.5 * x + c * y * z,
            -0.5 * y + c * x * z, 0.5 * x + c * y * z, 1.0 + c * (z * z - t2))


def _rotvec4(w: float, x: float, y: float, z: float) -> F64:
    return np.array(rotvec3(w, x, y, z))


def rotvec_from_quat(q: Sequence[float] | F64) -> F64:
    """Principal rotation vector [rad] (angle in [0, pi]) of a unit quaternion (w, x, y, z)."""
    return _rotvec4(float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def log_so3(R: F64) -> F64:
    """Principal rotation vector [rad] (angle in [0, pi]) of a rotation matrix.

    Goes through the quaternion, so it is accurate to rounding near 0 and near pi. At exactly
    pi the sign of the axis is that of Shepperd's largest component (both answers are right).
    """
    return _rotvec4(*_quat4(R))


def quat_mul(a: Sequence[float] | F64, b: Sequence[float] | F64) -> F64:
    """Hamilton product ``a * b`` of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = (float(c) for c in a)
    w2, x2, y2, z2 = (float(c) for c in b)
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conj(q: Sequence[float] | F64) -> F64:
    """Conjugate (w, -x, -y, -z): the inverse of a unit quaternion."""
    return np.array([float(q[0]), -float(q[1]), -float(q[2]), -float(q[3])])


def left_jacobian_so3(phi: Sequence[float] | F64) -> F64:
    """SO(3) left Jacobian: ``d/dt exp(phi) = [J_l(phi) phi_dot]x exp(phi)``.

    Args:
        phi: rotation vector [rad].

    Returns:
        The 3x3 matrix ``J_l(phi)`` (dimensionless).
    """
    v = np.asarray(phi, dtype=np.float64)
    K = hat(v)
    _s, a, b = so3_coefficients(float(v @ v))
    return np.eye(3) + a * K + b * (K @ K)


def right_jacobian_inverse_so3(phi: Sequence[float] | F64) -> F64:
    """Inverse of the SO(3) right Jacobian, ``J_r(phi)^-1 = I + [phi]x / 2 + c [phi]x^2``.

    ``c = 1 / t^2 - (1 + cos t) / (2 t sin t)``, with its series ``1/12 + t^2/720 + t^4/30240``
    below t = 1e-2. Valid for angles t < 2 pi (singular at 2 pi).

    Args:
        phi: rotation vector [rad].

    Returns:
        The 3x3 matrix ``J_r(phi)^-1`` (dimensionless).
    """
    v = np.asarray(phi, dtype=np.float64)
    K = hat(v)
    t2 = float(v @ v)
    if t2 < 1e-4:
        c = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        t = math.sqrt(t2)
        c = 1.0 / t2 - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    return np.eye(3) + 0.5 * K + c * (K @ K)


# ---------------------------------------------------------------------------- batches

_SMALL = 1e-9  # theta^2 [rad^2] below which the batch exp uses its series


def exp_so3_many(phi: F64) -> F64:
    """Rotation matrices ``(M, 3, 3)`` of rotation vectors ``phi`` ``(M, 3)`` [rad]."""
    p = np.asarray(phi, dtype=np.float64).reshape(-1, 3)
    theta2 = np.einsum("ij,ij->i", p, p)
    small = theta2 < _SMALL
    theta = np.sqrt(theta2)
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = np.zeros((p.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
    out: F64 = np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)
    return out


def rotation_angle_many(R: F64) -> F64:
    """Rotation angles ``(M,)`` [rad] in [0, pi] of matrices ``(M, 3, 3)``, accurate near 0."""
    m = np.asarray(R, dtype=np.float64)
    s = 0.5 * np.stack((m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0],
                        m[:, 1, 0] - m[:, 0, 1]), axis=1)
    c = 0.5 * (m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2] - 1.0)
    out: F64 = np.arctan2(np.linalg.norm(s, axis=1), c)
    return out


#: [rad] from pi within which log_so3_many takes the quaternion route: the arctan2 route's
#: error grows as pi is approached (1.0e-12 rad at 1.3e-4 rad from pi, which hypothesis found
#: past the batch test's 1e-12; 1.7e-13 at 1e-3, 1.3e-15 at 1e-2).
NEAR_PI_BATCH = 1e-3


def log_so3_many(R: F64) -> F64:
    """Principal rotation vectors ``(M, 3)`` [rad] of matrices ``(M, 3, 3)``.

    Rows within :data:`NEAR_PI_BATCH` of pi go through :func:`log_so3` (the quaternion route).
    """
    m = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    v = 0.5 * np.stack((m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0],
                        m[:, 1, 0] - m[:, 0, 1]), axis=1)
    sin = np.linalg.norm(v, axis=1)
    theta = np.arctan2(sin, 0.5 * (m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2] - 1.0))
    small = sin < 1e-12
    scale = np.where(small, 1.0, theta / np.where(small, 1.0, sin))
    out: F64 = v * scale[:, None]
    for i in np.flatnonzero(theta > np.pi - NEAR_PI_BATCH):
        out[i] = log_so3(m[i])
    return out
