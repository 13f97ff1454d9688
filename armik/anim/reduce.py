"""Reduce a dense recording (e.g. servo poses at the stream rate) to a few keyframes.

Refinement in rounds, one refit of the clip's spline per round: start from the first and last
sample and every turning point (an entry reversing by more than its tolerance); each round
inserts the worst sample of every run of samples the spline misses, until every recorded
sample is reproduced within ``tol``. Pruning then drops, again one refit per round, a batch of
keys spread over the clip; a key whose removal makes the spline miss a sample nearby is put
back (the miss blames the removed key nearest to it), and the rest of the batch is tried again,
so every accepted removal is checked by a fit of the whole clip. Errors are absolute for
revolute/prismatic entries [rad]/[m] and the angle between recorded and interpolated rotation
for ball joints [rad]. The tolerance is checked against the same interpolation the clip plays
with, so what you recorded is what replays.

A round costs one spline build and one sampling of the N recorded times; the number of rounds
grows with the depth of the refinement (about log2 of the samples per key), not with the
number of keys.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from armik.anim.clip import TIME_EPS, Clip, Keyframe
from armik.anim.sampler import ClipSampler
from armik.core.so3 import exp_so3_many, rotation_angle_many
from armik.core.spec import JointKind

Array = NDArray[np.float64]
SPREAD = 4  # a pruning batch takes every SPREAD-th key: a key's spline segments reach 2 keys away


def _errors(clip: Clip, Q: Array, P: Array, tol: Array) -> Array:
    """Per-sample worst error (N,) between recorded Q and interpolated P, both (N, dof), in
    units of the per-entry tolerance ``tol`` (so <= 1 means within tolerance)."""
    worst = np.zeros(Q.shape[0])
    for j, sl in zip(clip.joints, clip.joint_slices()):
        if j.kind is JointKind.FREE:  # the translation entries, then the rotation as a ball's
            for c in range(sl.start, sl.start + 3):
                worst = np.maximum(worst, np.abs(Q[:, c] - P[:, c]) / tol[c])
            sl = slice(sl.start + 3, sl.stop)
        if j.kind in (JointKind.BALL, JointKind.FREE):
            Ra, Rb = exp_so3_many(Q[:, sl]), exp_so3_many(P[:, sl])
            err = rotation_angle_many(np.einsum("nji,njk->nik", Ra, Rb))
        else:
            err = np.abs(Q[:, sl.start] - P[:, sl.start])
        worst = np.maximum(worst, err / tol[sl.start])
    return worst


def reduce_recording(
    template: Clip,
    times: Array,
    poses: Array,
    *,
    tol: float | Array = 0.005,
    max_keys: int = 200,
) -> Clip:
    """A clip (model, joints and interpolation of ``template``; its keys are ignored) whose
    spline reproduces the recorded ``poses`` (N, dof) at ``times`` (N,) [s] within ``tol``
    ([rad] / [m]; one value, or one per q entry -- a ball joint uses its first entry's).

    Samples closer in time than TIME_EPS to the previous one are dropped. Stops at ``max_keys``.
    """
    t = np.asarray(times, dtype=np.float64).ravel()
    Q = np.asarray(poses, dtype=np.float64).reshape(t.shape[0], -1)
    if t.shape[0] == 0:
        raise ValueError("the recording is empty")
    if Q.shape[1] != template.dof:
        raise ValueError(f"recorded poses have {Q.shape[1]} entries, the clip needs {template.dof}")
    keep = np.concatenate(([True], np.diff(t) > TIME_EPS))
    if np.any(np.diff(t) < -TIME_EPS):
        raise ValueError("recording times go backwards")
    t, Q = t[keep], Q[keep]
    tols = np.broadcast_to(np.asarray(tol, dtype=np.float64), (template.dof,))
    if not np.all(tols > 0):
        raise ValueError(f"tolerances must be > 0, got {tols}")
    cap = min(max_keys, t.shape[0])
    chosen = {0, t.shape[0] - 1} | _turning_points(Q, tols)
    clean = False
    while True:
        err = _errors(template, Q, _fit(template, t, Q, chosen), tols)
        peaks = _peaks(err)
        clean = peaks.size == 0
        if clean or len(chosen) >= cap:
            break
        # every run the spline misses gets a key at its worst sample, worst runs first
        chosen.update(peaks[np.argsort(-err[peaks], kind="stable")][: cap - len(chosen)].tolist())
    if clean:
        chosen = _prune(template, t, Q, tols, chosen)
    return _clip(template, t, Q, chosen)


def _peaks(err: Array) -> NDArray[np.intp]:
    """The worst sample of each run of consecutive samples with ``err > 1``, in time order."""
    bad = err > 1.0
    if not bad.any():
        return np.zeros(0, dtype=np.intp)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.astype(np.int8), [0]))))
    return np.array([a + int(np.argmax(err[a:b])) for a, b in zip(edges[::2], edges[1::2])],
                    dtype=np.intp)


def _prune(template: Clip, t: Array, Q: Array, tols: Array, chosen: set[int]) -> set[int]:
    """Drop every key of ``chosen`` (which reproduces the recording) the others can do without.

    Each round removes a batch of untried interior keys at least ``SPREAD`` keys apart and refits
    once. A clean fit accepts the whole batch. Otherwise every removed key with a missed sample
    within its reach (up to the second kept key on either side: the segments a key shapes in a
    local interpolation) is put back and kept for good, and the rest of the batch is tried again
    in the next round; a miss out of every key's reach (a global spline) puts back the removed
    key nearest to it."""
    keys = sorted(chosen)
    tried = {keys[0], keys[-1]}
    batch: list[int] = []
    while True:
        if not batch:
            batch = _spread_batch(sorted(chosen), tried)
            if not batch:
                return chosen
        trial = chosen.difference(batch)
        miss = np.flatnonzero(_errors(template, Q, _fit(template, t, Q, trial), tols) > 1.0)
        if miss.size == 0:
            chosen = trial
            tried.update(batch)
            batch = []
            continue
        kept = np.array(sorted(trial))
        removed = np.array(batch)
        at = np.searchsorted(kept, removed)  # kept[at - 1] < removed < kept[at]
        lo = kept[np.maximum(at - 2, 0)]
        hi = kept[np.minimum(at + 1, kept.size - 1)]
        j = np.searchsorted(miss, lo)
        reached = (j < miss.size) & (miss[np.minimum(j, miss.size - 1)] <= hi)
        blamed = set(removed[reached].tolist())
        if not blamed:
            blamed = {int(removed[np.argmin(np.abs(t[removed] - t[m]))]) for m in miss}
        tried.update(blamed)
        batch = [k for k in batch if k not in blamed]


def _spread_batch(keys: list[int], tried: set[int]) -> list[int]:
    """Untried keys of ``keys`` (sorted), in time order, each ``SPREAD`` or more keys after the
    previous one picked."""
    out: list[int] = []
    last = -SPREAD
    for pos, k in enumerate(keys):
        if k not in tried and pos - last >= SPREAD:
            out.append(k)
            last = pos
    return out


def _turning_points(Q: Array, tols: Array) -> set[int]:
    """Samples where an entry turns back by more than its tolerance (a zig-zag filter, so
    noise smaller than the tolerance adds nothing). Monotone splines have zero slope at their
    keys' extremes, so these are where keys belong; seeding them halves the key count."""
    out: set[int] = set()
    for e in range(Q.shape[1]):
        x, tol = Q[:, e], float(tols[e])
        direction, k_ext = 0, 0  # +1 rising / -1 falling / 0 not yet moved; running extreme
        for k in range(1, x.shape[0]):
            if direction == 0:
                if abs(x[k] - x[0]) > tol:
                    direction, k_ext = (1 if x[k] > x[0] else -1), k
            elif (x[k] - x[k_ext]) * direction >= 0:
                k_ext = k  # still going the same way: a new extreme
            elif abs(x[k] - x[k_ext]) > tol:
                out.add(k_ext)  # turned back by more than tol: k_ext was a peak or a trough
                direction, k_ext = -direction, k
    return out


def _clip(template: Clip, t: Array, Q: Array, chosen: set[int]) -> Clip:
    return replace(template, keys=tuple(Keyframe.of(t[i], Q[i]) for i in sorted(chosen)))


def _fit(template: Clip, t: Array, Q: Array, chosen: set[int]) -> Array:
    return ClipSampler(_clip(template, t, Q, chosen)).sample_many(t)[0]
