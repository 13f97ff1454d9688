"""Plan a replay on hardware: limit checks before anything moves, soft moves, loops. Pure.

:func:`fit_clip` checks the clip's whole spline (positions and velocities, sampled every
millisecond) against the hardware's limits and either returns the clip (time-scaled if asked)
or raises a one-line :class:`~armik.errors.LimitViolation` naming the joint, the time and the
value. :func:`plan_replay` then strings together a soft move from the present pose to the first
key, the clip (``loops`` times, with a soft move back to the first key between loops when the
clip does not end where it starts) and optionally a soft move home. The streaming loop only
calls :meth:`ReplayPlan.pose` with the time since playback started.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from armik.anim.check import LimitKind, first_violation, required_time_scale
from armik.anim.clip import Clip, Keyframe
from armik.anim.sampler import ClipSampler
from armik.anim.spline import Interpolation
from armik.errors import ArmikError, LimitViolation

Array = NDArray[np.float64]

#: Peak speed of the soft moves [rad/s] / [m/s] (capped further by each joint's limit).
SOFT_SPEED = math.radians(25.0)  # below the stream's own soft start (30 deg/s)
SOFT_SPEED_LINEAR = 0.02
#: Shortest soft move [s].
SOFT_MIN_S = 0.5


@dataclass(frozen=True, eq=False)
class Limits:
    """Limits per q entry: ``lower``/``upper`` [rad]/[m], ``velocity`` [rad/s]/[m/s] (inf:
    none). ``source`` says where they come from, for messages (e.g. the hardware file)."""

    lower: Array
    upper: Array
    velocity: Array
    source: str = ""


def _units(clip: Clip) -> list[tuple[str, float]]:
    """(unit, factor from SI) per q entry: degrees for angles, metres for slides."""
    out: list[tuple[str, float]] = []
    for j in clip.joints:
        out.extend(("m", 1.0) if j.kind.is_length(k) else ("deg", math.degrees(1.0))
                   for k in range(j.nq))
    return out


def fit_clip(clip: Clip, limits: Limits, time_scale: float | None = None, *,
             auto: bool = False, dt: float = 1e-3) -> Clip:
    """The clip to play: stretched by ``time_scale`` (> 1 is slower), or by just enough to fit
    the velocity limits when ``auto``; raises LimitViolation if it breaks a limit anyway."""
    if time_scale is not None:
        clip = clip.retimed(time_scale, offset=clip.start * (1.0 - time_scale))
    sampler = ClipSampler(clip)
    if auto:
        scale = required_time_scale(sampler, limits.velocity, dt=dt) * (1.0 + 1e-6)
        if scale > 1.0:
            clip = clip.retimed(scale, offset=clip.start * (1.0 - scale))
            sampler = ClipSampler(clip)
    bad = first_violation(sampler, limits.lower, limits.upper, limits.velocity, dt=dt)
    if bad is None:
        return clip
    k = clip.entry_names().index(bad.entry)
    unit, f = _units(clip)[k]
    src = f" ({limits.source})" if limits.source else ""
    name = clip.name or clip.model
    if not math.isfinite(bad.value):
        raise ArmikError(
            f"clip '{name}': joint '{bad.entry}' is {bad.value} at t = {bad.time:.3f} s (its "
            "keys are too large for the spline to be computed); fix the keys before replaying")
    if bad.kind is LimitKind.POSITION:
        raise LimitViolation(
            f"clip '{name}': joint '{bad.entry}' at t = {bad.time:.3f} s", bad.value * f,
            bad.lower * f, bad.upper * f, unit=unit,
            hint=f"the spline leaves the limits{src}; move the keys inside them, or use "
                 "interpolation = \"monotone\" so the curve cannot overshoot its keys")
    need = required_time_scale(sampler, limits.velocity, dt=dt) * (time_scale or 1.0)
    raise LimitViolation(
        f"clip '{name}': joint '{bad.entry}' speed at t = {bad.time:.3f} s", bad.value * f,
        bad.lower * f, bad.upper * f, unit=f"{unit}/s",
        hint=f"too fast for the limits{src}; slow it down with --time-scale "
             f"{math.ceil(need * 100) / 100:.2f} (or --time-scale auto)")


def soft_move(template: Clip, q_from: Array, q_to: Array, velocity: Array) -> Clip:
    """A two-key clamped cubic (rest to rest, no overshoot) from ``q_from`` to ``q_to`` whose
    peak speed (1.5 x the mean) stays within the soft speed and ``velocity``."""
    a = np.asarray(q_from, dtype=np.float64)
    b = np.asarray(q_to, dtype=np.float64)
    soft = np.array([SOFT_SPEED_LINEAR if u == "m" else SOFT_SPEED for u, _ in _units(template)])
    vmax = np.minimum(soft, np.asarray(velocity, dtype=np.float64))
    duration = max(SOFT_MIN_S, float(np.max(1.5 * np.abs(b - a) / vmax)))
    keys = (Keyframe.of(0.0, a), Keyframe.of(duration, b))
    return replace(template, keys=keys, interpolation=Interpolation.CLAMPED, name="soft move")


@dataclass(frozen=True, eq=False)
class Segment:
    """One clip's stretch of a replay plan, from plan time ``start`` [s] until :attr:`end`."""
    label: str
    start: float  # plan time [s] the segment begins
    sampler: ClipSampler
    offset: float  # clip time = plan time - start + offset

    @property
    def end(self) -> float:
        """Plan time [s] at which the segment ends."""
        return self.start + self.sampler.end - self.offset


@dataclass(frozen=True, eq=False)
class ReplayPlan:
    """Consecutive segments; ``pose(t)`` for plan time t [s] from 0 to ``duration``."""

    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        """Length of the whole plan [s]."""
        return self.segments[-1].end

    def segment_at(self, t: float) -> Segment:
        """The segment playing at plan time ``t`` [s] (the last one after the end)."""
        for s in self.segments:
            if t < s.end:
                return s
        return self.segments[-1]

    def pose(self, t: float) -> Array:
        """The pose q [rad, m] at plan time ``t`` [s]."""
        s = self.segment_at(t)
        return s.sampler.pose(t - s.start + s.offset)


def plan_replay(clip: Clip, q_present: Array, velocity: Array, *, loops: int = 1,
                home: Array | None = None, tol: float = 1e-3) -> ReplayPlan:
    """Soft move present -> first key, the clip ``loops`` times, then a soft move to ``home``."""
    if loops < 1:
        raise ValueError("loops must be >= 1")
    main = ClipSampler(clip)
    first, last = clip.values[0], clip.values[-1]
    segs: list[Segment] = []
    t = 0.0

    def add(label: str, sampler: ClipSampler, offset: float) -> None:
        nonlocal t
        segs.append(Segment(label, t, sampler, offset))
        t = segs[-1].end

    if np.max(np.abs(np.asarray(q_present) - first)) > tol:
        add("soft start", ClipSampler(soft_move(clip, q_present, first, velocity)), 0.0)
    for k in range(loops):
        if k > 0 and np.max(np.abs(last - first)) > tol:
            add("back to start", ClipSampler(soft_move(clip, last, first, velocity)), 0.0)
        add(f"loop {k + 1}/{loops}" if loops > 1 else "clip", main, clip.start)
    if home is not None and np.max(np.abs(np.asarray(home) - last)) > tol:
        add("return home", ClipSampler(soft_move(clip, last, home, velocity)), 0.0)
    return ReplayPlan(tuple(segs))
