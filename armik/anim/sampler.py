"""Sample a clip: q, q' and q'' at any time. Pure; time is the argument.

Revolute and prismatic entries come from :class:`~armik.anim.spline.CubicSpline`; ball joints
from :class:`~armik.anim.rotspline.RotationSpline` (rotations, never component-wise). A free
joint (a floating root) is both: its translation [m] three cubic entries, its rotation vector a
ball's. For a ball
joint the three q entries are the principal rotation vector [rad] (angle <= pi), and the three
``qd`` / ``qdd`` entries are the angular velocity [rad/s] / acceleration [rad/s^2] in the joint
frame -- the tangent space the core's Jacobian columns and integration use.

A rotation has many rotation vectors (axis * (angle + 2 pi k)). The sampler returns the one
nearest the blend of the segment's two key vectors, so a key given with an angle above pi comes
back exactly as written, and q moves continuously through such keys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armik.anim.clip import Clip
from armik.anim.rotspline import RotationSpline
from armik.anim.spline import CubicSpline, locate_many
from armik.core.so3 import log_so3_many
from armik.core.spec import JointKind

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Sample:
    """A clip sampled at ``t`` [s]: pose and its first and second time derivatives."""

    t: float
    q: Array
    qd: Array
    qdd: Array


class ClipSampler:
    """Precomputed splines of one clip (a clip with no keys cannot be sampled)."""

    def __init__(self, clip: Clip) -> None:
        if not clip.keys:
            raise ValueError(f"clip '{clip.name or clip.model}' has no keys to sample")
        self.clip = clip
        self.dof = clip.dof
        scalar: list[int] = []
        ball: list[int] = []
        for j, sl in zip(clip.joints, clip.joint_slices()):
            if j.kind is JointKind.BALL:
                ball.append(sl.start)
            elif j.kind is JointKind.FREE:
                scalar.extend(range(sl.start, sl.start + 3))
                ball.append(sl.start + 3)
            else:
                scalar.append(sl.start)
        self._scalar = np.array(scalar, dtype=np.intp)
        self._ball = np.array([[b, b + 1, b + 2] for b in ball], dtype=np.intp).reshape(-1, 3)
        t, y = clip.times, clip.values
        self._cubic = CubicSpline.through(t, y[:, self._scalar], clip.interpolation)
        self._rot = (
            RotationSpline.through(t, y[:, self._ball], clip.interpolation)
            if ball
            else None
        )
        self._key_rotvecs = y[:, self._ball].reshape(len(t), -1, 3)
        self._times = t

    @property
    def start(self) -> float:
        """Time of the clip's first key [s]."""
        return self.clip.start

    @property
    def end(self) -> float:
        """Time of the clip's last key [s]."""
        return self.clip.end

    def sample(self, t: float) -> Sample:
        """q, qd, qdd (each (dof,)) at ``t`` [s]; outside the clip the end poses hold."""
        Q, QD, QDD = self.sample_many(np.array([float(t)]))
        return Sample(float(t), Q[0], QD[0], QDD[0])

    def _reference(self, ts: Array) -> Array:
        """(N, b, 3) linear blend of the key rotation vectors around each time in ``ts``
        (the end keys outside the clip)."""
        keys: Array = self._key_rotvecs
        times = self._times
        if len(times) == 1:
            return np.broadcast_to(keys[0], (ts.shape[0], *keys.shape[1:]))
        i, tau, _ = locate_many(times, ts)
        u = (tau / (times[i + 1] - times[i]))[:, None, None]
        out: Array = (1.0 - u) * keys[i] + u * keys[i + 1]
        return out

    def pose(self, t: float) -> Array:
        """Just q at ``t`` [s]."""
        return self.sample(t).q

    def sample_many(self, ts: Array) -> tuple[Array, Array, Array]:
        """q, qd, qdd at every time in ``ts`` (N,): arrays (N, dof)."""
        ts = np.asarray(ts, dtype=np.float64).ravel()
        n = ts.shape[0]
        Q, QD, QDD = np.empty((n, self.dof)), np.empty((n, self.dof)), np.empty((n, self.dof))
        p, v, a = self._cubic.evaluate_many(ts)
        Q[:, self._scalar], QD[:, self._scalar], QDD[:, self._scalar] = p, v, a
        if self._rot is not None:
            R, w, wd = self._rot.evaluate_many(ts)
            b = self._ball.shape[0]
            phi = log_so3_many(R.reshape(-1, 3, 3)).reshape(n, b, 3)
            ref = self._reference(ts).reshape(n, b, 3)
            phi = nearest_rotvec_many(phi, ref)
            cols = self._ball.ravel()
            Q[:, cols] = phi.reshape(n, -1)
            QD[:, cols] = w.reshape(n, -1)
            QDD[:, cols] = wd.reshape(n, -1)
        return Q, QD, QDD


def nearest_rotvec(phi: Array, ref: Array) -> Array:
    """The rotation vector of the same rotation as ``phi`` that is nearest ``ref``: among
    axis * (angle + 2 pi k), k = -1, 0, 1 (and the zero rotation's full turns)."""
    theta = float(np.linalg.norm(phi))
    if theta < 1e-12:
        r = float(np.linalg.norm(ref))
        if r < np.pi:
            return phi
        axis = ref / r  # a full turn about the reference's own axis
        return axis * (2.0 * np.pi * round(r / (2.0 * np.pi)))
    axis = phi / theta
    cands = [axis * (theta + 2.0 * np.pi * k) for k in (-1, 0, 1)]
    best: Array = min(cands, key=lambda c: float(np.linalg.norm(c - ref)))
    return best


def nearest_rotvec_many(phi: Array, ref: Array) -> Array:
    """:func:`nearest_rotvec` over arrays (..., 3)."""
    flat, rflat = phi.reshape(-1, 3), ref.reshape(-1, 3)
    theta = np.linalg.norm(flat, axis=1)
    out = flat.copy()
    # the common case needs nothing: the principal vector is already the nearest
    far = np.linalg.norm(flat - rflat, axis=1) > np.pi - 1e-9
    far |= (theta > np.pi - 1e-6) | (np.linalg.norm(rflat, axis=1) > np.pi - 1e-6)
    for k in np.flatnonzero(far):
        out[k] = nearest_rotvec(flat[k], rflat[k])
    result: Array = out.reshape(phi.shape)
    return result
