"""The entries of q as a posing UI sees them: one per revolute / prismatic joint, three per ball,
six per free joint (its translation x, y, z [m], then its rotation vector rx, ry, rz [rad]).

Each :class:`QEntry` knows its index in q, its joint, kind, label and the range a slider or a
key press may move it in (the joint limits; an angle without limits gets +-180 deg, a length
+-1 m, so a slider always has ends). Labels are the model's q names (``pelvis.x``,
``pelvis.rz``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armik.core.spec import JointKind, entry_names

STEP_ANGLE = math.radians(2.0)  # [rad] per key press (Shift: a tenth)
STEP_LENGTH = 0.005  # [m] per key press (Shift: a tenth)
FINE = 0.1


@dataclass(frozen=True)
class QEntry:
    """One entry of q. ``lower`` / ``upper`` [rad] or [m] are the slider's ends; ``limited``
    says whether they come from real joint limits; ``wraps`` marks a full-turn joint."""

    index: int
    joint: str
    kind: JointKind
    label: str
    lower: float
    upper: float
    limited: bool
    wraps: bool
    length: bool = False

    @property
    def value_kind(self) -> JointKind:
        """The kind whose unit the entry has: PRISMATIC for a length [m] (a prismatic joint, a
        free joint's translation), else the joint's kind (an angle [rad])."""
        return JointKind.PRISMATIC if self.length else self.kind

    @property
    def step(self) -> float:
        """Change per key press: STEP_LENGTH [m] for a length, else STEP_ANGLE [rad]."""
        return STEP_LENGTH if self.length else STEP_ANGLE

    def clamp(self, value: float) -> float:
        """``value`` kept in range: wrapped into [-pi, pi) for full-turn joints, else clipped."""
        if self.wraps:
            return math.remainder(value, 2.0 * math.pi)
        return min(self.upper, max(self.lower, value))


def q_entries(model: Any) -> tuple[QEntry, ...]:
    """The entries of ``model``'s q, in q order."""
    lower = np.asarray(model.limits.lower, dtype=np.float64)
    upper = np.asarray(model.limits.upper, dtype=np.float64)
    wraps = getattr(model.limits, "wraps", None)
    names = getattr(model, "q_names", None)
    out = []
    for joint in model.joints:
        n = joint.kind.nq
        if n == 0:
            continue
        sl = model.joint_slice(joint.name)
        for k, i in enumerate(range(sl.start, sl.start + n)):
            label = names[i] if names is not None else entry_names(joint.name, joint.kind)[k]
            lo, hi = float(lower[i]), float(upper[i])
            limited = math.isfinite(lo) and math.isfinite(hi)
            length = joint.kind.is_length(k)
            default = 1.0 if length else math.pi
            if not math.isfinite(lo):
                lo = -default
            if not math.isfinite(hi):
                hi = default
            w = bool(wraps[i]) if wraps is not None else bool(joint.wraps)
            out.append(QEntry(i, joint.name, joint.kind, label, lo, hi, limited, w, length))
    return tuple(out)


def entry_for_link(model: Any, entries: tuple[QEntry, ...], link: str) -> int | None:
    """Position in ``entries`` of the first entry of the nearest movable joint at or above
    ``link`` (the joint that moves it), or None for the root / an all-fixed chain."""
    by_child = {j.child: j for j in model.joints}
    current: str | None = link
    while current is not None:
        joint = by_child.get(current)
        if joint is None:
            return None
        if joint.kind.nq > 0:
            for pos, e in enumerate(entries):
                if e.joint == joint.name:
                    return pos
        current = joint.parent
    return None


def project(entries: tuple[QEntry, ...], q: np.ndarray) -> np.ndarray:
    """A copy of ``q`` with every entry kept in its range (see :meth:`QEntry.clamp`)."""
    out = np.array(q, dtype=np.float64)
    for e in entries:
        out[e.index] = e.clamp(float(out[e.index]))
    return out
