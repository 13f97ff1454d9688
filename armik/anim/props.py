"""Props in clips: simple objects (box, cylinder, sphere) a clip places in the world and
attaches to / detaches from links at given times. Pure: no files, no clock, no GL.

A :class:`Prop` starts at its world pose (``xyz`` [m], ``rpy`` [rad]) and is free. An
:class:`PropEvent` with a link attaches it at ``time`` [s]: from then on it keeps the pose
relative to that link it had at that instant (it rides along, as a block held in a gripper); an
event without a link releases it, and it stays where it was let go. Attaching an attached prop
to another link hands it over.

:func:`prop_track` resolves the events once, given the link poses at the event times (from
the clip's sampled poses through the model's forward kinematics), into segments;
:meth:`PropTrack.pose` then gives the prop's world pose at any time from the link poses of
that time -- the model's pose being shown, so a held prop follows the arm exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from armik.core.transforms import origin_transform
from armik.errors import ConfigError

Array = NDArray[np.float64]


class PropShape(Enum):
    """Shapes a prop may have. Sizes [m]: box (sx, sy, sz) full edges; cylinder (radius,
    length) along its z axis, centred; sphere (radius,)."""

    BOX = "box"
    CYLINDER = "cylinder"
    SPHERE = "sphere"

    @property
    def n_size(self) -> int:
        """How many numbers the size has (3, 2, 1)."""
        return {PropShape.BOX: 3, PropShape.CYLINDER: 2, PropShape.SPHERE: 1}[self]


@dataclass(frozen=True)
class PropEvent:
    """At ``time`` [s] the prop is attached to ``link`` (keeping its pose relative to it), or
    released where it is when ``link`` is None."""

    time: float
    link: str | None = None


@dataclass(frozen=True)
class Prop:
    """An object of the clip: ``shape`` and ``size`` [m], ``color`` RGBA 0..1, its world pose
    at the clip's start (``xyz`` [m], ``rpy`` [rad], R = Rz Ry Rx) and its events in time
    order."""

    name: str
    shape: PropShape
    size: tuple[float, ...]
    color: tuple[float, float, float, float] = (0.85, 0.35, 0.25, 1.0)
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    events: tuple[PropEvent, ...] = ()

    def __post_init__(self) -> None:
        where = f"props '{self.name}'"
        if len(self.size) != self.shape.n_size:
            raise ConfigError(f"a {self.shape.value} needs {self.shape.n_size} size numbers, "
                              f"got {len(self.size)}", field=f"{where}.size")
        if not all(math.isfinite(s) and s > 0.0 for s in self.size):
            raise ConfigError(f"sizes must be positive [m], got {list(self.size)}",
                              field=f"{where}.size")
        prev = -math.inf
        attached = False
        for i, ev in enumerate(self.events):
            field = f"{where}.events[{i}]"
            if not math.isfinite(ev.time) or ev.time <= prev:
                raise ConfigError(f"time {ev.time:.6g} s is not after the previous event's",
                                  field=f"{field}.t", hint="event times must strictly increase")
            if ev.link is None and not attached:
                raise ConfigError(f"detaches at t = {ev.time:.6g} s a prop that is not attached",
                                  field=field, hint="attach it to a link first")
            attached = ev.link is not None
            prev = ev.time

    @property
    def T_world_start(self) -> Array:
        """The pose at the clip's start, 4x4."""
        return origin_transform(self.xyz, self.rpy)


@dataclass(frozen=True)
class PropSegment:
    """From ``start`` [s] on: held by ``link`` with ``T`` = T_link_prop, or free (``link``
    None) with ``T`` = T_world_prop."""

    start: float
    link: str | None
    T: Array


@dataclass(frozen=True)
class PropTrack:
    """A prop with its events resolved (see :func:`prop_track`)."""

    prop: Prop
    segments: tuple[PropSegment, ...]

    def segment_at(self, t: float) -> PropSegment:
        """The segment in force at time ``t`` [s] (an event takes effect at its time)."""
        seg = self.segments[0]
        for s in self.segments[1:]:
            if s.start <= t:
                seg = s
            else:
                break
        return seg

    def pose(self, t: float, link_poses: Mapping[str, Array]) -> Array:
        """World pose 4x4 of the prop at ``t`` [s], given the link world poses at ``t``."""
        seg = self.segment_at(t)
        if seg.link is None:
            return np.array(seg.T, dtype=np.float64)
        return np.asarray(link_poses[seg.link] @ seg.T, dtype=np.float64)


def prop_track(prop: Prop, poses_at: Callable[[float], Mapping[str, Array]]) -> PropTrack:
    """Resolve ``prop``'s events: ``poses_at(t)`` gives the link world poses at time ``t`` [s]
    (called once per event time)."""
    segments = [PropSegment(-math.inf, None, prop.T_world_start)]
    for ev in prop.events:
        poses = poses_at(ev.time)
        last = segments[-1]
        T_world = last.T if last.link is None else poses[last.link] @ last.T
        if ev.link is None:
            segments.append(PropSegment(ev.time, None, np.array(T_world, dtype=np.float64)))
        else:
            T_rel = np.linalg.inv(poses[ev.link]) @ T_world
            segments.append(PropSegment(ev.time, ev.link, np.asarray(T_rel, dtype=np.float64)))
    return PropTrack(prop, tuple(segments))


def prop_tracks(props: tuple[Prop, ...], poses_at: Callable[[float], Mapping[str, Array]]
                ) -> tuple[PropTrack, ...]:
    """:func:`prop_track` for every prop, sharing the link poses of equal event times."""
    cache: dict[float, Mapping[str, Array]] = {}

    def cached(t: float) -> Mapping[str, Array]:
        if t not in cache:
            cache[t] = poses_at(t)
        return cache[t]

    return tuple(prop_track(p, cached) for p in props)


@dataclass(frozen=True)
class ClipCamera:
    """How a clip asks to be looked at (``armik render``, the docs' media): the camera's
    ``yaw`` and ``pitch`` [rad] (the viewer's convention); the distance frames the motion."""

    yaw: float
    pitch: float
