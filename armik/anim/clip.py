"""Keyframes and clips: frozen, validated, edited by returning new clips.

A :class:`Clip` names its model and lists the model's movable joints in q order (so a clip can
be checked against a model before it plays). A key's ``q`` uses the model's q layout: one entry
per revolute [rad] or prismatic [m] joint, three per ball joint (rotation vector [rad]).
Times are [s] and strictly increasing. A clip may also carry props (objects it places and
attaches to links, :mod:`armik.anim.props`) and the camera it asks to be seen from.
Pure: no files (see ``armik.model.clipfile``), no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from armik.anim.props import ClipCamera, Prop
from armik.anim.spline import Interpolation
from armik.core.spec import JointKind, entry_names
from armik.errors import ConfigError

Array = NDArray[np.float64]

#: Two keys closer than this [s] are the same key.
TIME_EPS = 1e-6


@dataclass(frozen=True)
class JointChannel:
    """One movable joint of the clip's model: its name and kind (never FIXED)."""

    name: str
    kind: JointKind

    @property
    def nq(self) -> int:
        """Number of q entries of the joint (1, 3 for a ball joint, 6 for a free one)."""
        return self.kind.nq


@dataclass(frozen=True)
class Keyframe:
    """A pose ``q`` (model q layout) at ``time`` [s]."""

    time: float
    q: tuple[float, ...]

    @classmethod
    def of(cls, time: float, q: Sequence[float] | Array) -> Keyframe:
        """A keyframe at ``time`` [s] with pose ``q`` (any array-like, flattened to floats)."""
        return cls(float(time), tuple(float(v) for v in np.asarray(q, dtype=np.float64).ravel()))


@dataclass(frozen=True)
class Clip:
    """Keyframes for one model. ``interpolation`` chooses the spline (see armik.anim.spline)."""

    model: str
    joints: tuple[JointChannel, ...]
    keys: tuple[Keyframe, ...] = ()
    interpolation: Interpolation = Interpolation.CATMULL_ROM
    name: str = ""
    props: tuple[Prop, ...] = ()
    camera: ClipCamera | None = None

    def __post_init__(self) -> None:
        prop_names = [p.name for p in self.props]
        for i, n in enumerate(prop_names):
            if prop_names.index(n) != i:
                raise ConfigError(f"prop '{n}' defined twice", field=f"props[{i}].name",
                                  hint="give every prop its own name")
        names = [j.name for j in self.joints]
        for i, j in enumerate(self.joints):
            if j.kind is JointKind.FIXED:
                raise ConfigError(f"joint '{j.name}' is fixed", field=f"joints[{i}]",
                                  hint="list only movable joints")
            if names.index(j.name) != i:
                raise ConfigError(f"joint '{j.name}' listed twice", field=f"joints[{i}]")
        dof = self.dof
        prev = -math.inf
        for i, k in enumerate(self.keys):
            if not math.isfinite(k.time):
                raise ConfigError(f"time {k.time} is not finite", field=f"keys[{i}].time")
            if k.time <= prev + TIME_EPS:
                raise ConfigError(
                    f"time {k.time:.6g} s is not after the previous key's {prev:.6g} s",
                    field=f"keys[{i}].time", hint="key times must strictly increase")
            prev = k.time
            if len(k.q) != dof:
                raise ConfigError(f"has {len(k.q)} values, the model's joints need {dof}",
                                  field=f"keys[{i}].q")
            if not all(math.isfinite(v) for v in k.q):
                raise ConfigError("contains a non-finite value", field=f"keys[{i}].q")

    # ------------------------------------------------------------------ layout

    @property
    def dof(self) -> int:
        """Number of q entries over all channels."""
        return sum(j.nq for j in self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The channels' joint names, in ``joints`` order."""
        return tuple(j.name for j in self.joints)

    def joint_slices(self) -> tuple[slice, ...]:
        """Where each joint's entries live in q, in ``joints`` order."""
        out, start = [], 0
        for j in self.joints:
            out.append(slice(start, start + j.nq))
            start += j.nq
        return tuple(out)

    def entry_names(self) -> tuple[str, ...]:
        """A name for every q entry: the joint name, with .x/.y/.z for ball components and
        .x/.y/.z/.rx/.ry/.rz for a free joint's (the same names as the model's ``q_names``)."""
        out: list[str] = []
        for j in self.joints:
            out.extend(entry_names(j.name, j.kind))
        return tuple(out)

    # ------------------------------------------------------------------ arrays

    @property
    def times(self) -> Array:
        """Key times ``(K,)`` [s], ascending."""
        return np.array([k.time for k in self.keys], dtype=np.float64)

    @property
    def values(self) -> Array:
        """(n_keys, dof) key poses."""
        return np.array([k.q for k in self.keys], dtype=np.float64).reshape(len(self.keys), -1)

    @property
    def start(self) -> float:
        """Time of the first key [s] (0 without keys)."""
        return self.keys[0].time if self.keys else 0.0

    @property
    def end(self) -> float:
        """Time of the last key [s] (0 without keys)."""
        return self.keys[-1].time if self.keys else 0.0

    @property
    def duration(self) -> float:
        """t_last - t_first [s]."""
        return self.end - self.start

    # ------------------------------------------------------------------ editing

    def key_index_near(self, t: float, tol: float = TIME_EPS) -> int | None:
        """Index of the key within ``tol`` [s] of ``t``, or None."""
        for i, k in enumerate(self.keys):
            if abs(k.time - t) <= tol:
                return i
        return None

    def with_key(self, time: float, q: Sequence[float] | Array, tol: float = TIME_EPS) -> Clip:
        """A clip with the key (time, q) added, replacing a key within ``tol`` of ``time``."""
        new = Keyframe.of(time, q)
        kept = [k for k in self.keys if abs(k.time - new.time) > tol]
        keys = sorted([*kept, new], key=lambda k: k.time)
        return replace(self, keys=tuple(keys))

    def without_key(self, index: int) -> Clip:
        """A copy of the clip without key ``index``."""
        return replace(self, keys=self.keys[:index] + self.keys[index + 1 :])

    def key_time_bounds(self, index: int, gap: float) -> tuple[float, float]:
        """The times [lo, hi] [s] key ``index`` may move to while keeping ``gap`` [s] from its
        neighbours (lo is -inf for the first key, hi +inf for the last)."""
        lo = self.keys[index - 1].time + gap if index > 0 else -math.inf
        hi = self.keys[index + 1].time - gap if index + 1 < len(self.keys) else math.inf
        return lo, hi

    def with_key_moved(self, index: int, time: float) -> Clip:
        """Key ``index`` moved to ``time`` [s]; raises ConfigError if it would pass a neighbour."""
        keys = list(self.keys)
        keys[index] = Keyframe(float(time), keys[index].q)
        return replace(self, keys=tuple(keys))

    def retimed(self, scale: float, offset: float = 0.0) -> Clip:
        """Every key time t becomes offset + scale * t (scale > 0 slows the clip down)."""
        if not scale > 0.0:
            raise ConfigError(f"time scale {scale} must be > 0", field="time_scale")
        keys = tuple(Keyframe(offset + scale * k.time, k.q) for k in self.keys)
        return replace(self, keys=keys)
