"""Joint position and velocity limits as arrays over q."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def speed_caps(velocity: Sequence[float], qcols: Sequence[int], dt: float) -> list[float] | None:
    """Per-column step caps ``velocity[q] * dt`` [rad or m] for the q entries ``qcols``; None
    when every one is infinite (no cap to apply)."""
    caps = [velocity[qi] * dt for qi in qcols]
    return caps if any(math.isfinite(c) for c in caps) else None


def clamp_step(dq: list[float], max_step: float, caps: list[float] | None) -> list[float]:
    """``dq`` scaled (its direction kept) so no entry exceeds ``max_step`` or its cap."""
    if not dq:
        return dq
    f = 1.0
    big = max(map(abs, dq))
    if big > max_step:
        f = max_step / big
    if caps is not None:
        for v, cap in zip(dq, caps):
            a = abs(v) * f
            if a > cap:
                f *= cap / a
    return dq if f == 1.0 else [v * f for v in dq]


def wrap_angle(v: float, base: float) -> float:
    """``v`` [rad] wrapped into the window ``[base, base + 2 pi)`` (plain floats, hot path)."""
    w = base + math.fmod(v - base, TWO_PI)
    return w + TWO_PI if w < base else w


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per-entry-of-q limits. ``lower``/``upper`` [rad] or [m]; ``velocity`` [rad/s] or [m/s]
    (``inf`` = none); ``wraps`` marks revolute entries whose range spans a full turn (continuous
    joints): their values wrap into the 2 pi window centred on the range,
    ``[(lower + upper) / 2 - pi, (lower + upper) / 2 + pi)``, instead of stopping.
    All arrays are read-only."""

    lower: F64
    upper: F64
    velocity: F64
    wraps: NDArray[np.bool_]

    def __post_init__(self) -> None:
        for a in (self.lower, self.upper, self.velocity, self.wraps):
            a.setflags(write=False)

    @property
    def wrap_base(self) -> F64:
        """Start of each entry's wrapping window [rad] (meaningful where ``wraps``)."""
        return 0.5 * (self.lower + self.upper) - math.pi

    def sampling_bounds(self, span: float = math.pi) -> tuple[F64, F64]:
        """Finite ``(lower, upper)`` to draw random q from: the limits where they are finite;
        an unbounded side (a floating root's rotation, a URDF floating joint) closes a window
        of ``2 span`` [rad or m]: ``[-span, span]`` where both sides are unbounded."""
        lo = np.where(np.isfinite(self.lower), self.lower,
                      np.minimum(self.upper, span) - 2.0 * span)
        hi = np.where(np.isfinite(self.upper), self.upper, lo + 2.0 * span)
        return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)

    @property
    def size(self) -> int:
        """How many q entries the limits cover (the model's dof)."""
        return int(self.lower.shape[0])

    def contains(self, q: F64, tol: float = 0.0) -> bool:
        """True if every entry of q is within its limits (plus ``tol``)."""
        q = np.asarray(q, dtype=np.float64)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def project(self, q: F64) -> F64:
        """A copy of ``q`` with wrapping entries wrapped and every other entry clipped into its
        limits."""
        q = np.array(q, dtype=np.float64)
        if self.wraps.any():
            base = self.wrap_base[self.wraps]
            q[self.wraps] = base + np.mod(q[self.wraps] - base, TWO_PI)
        return np.clip(q, self.lower, self.upper)
