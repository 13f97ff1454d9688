"""Checks for the numbers the public API takes (q, points, targets, weights, solver settings).

Every check raises :class:`~armik.errors.IKError` with one line naming what was given and what
is allowed, before the number is used: nothing NaN, infinite or absurdly large gets into the
math, so nothing NaN or infinite comes out of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armik.errors import IKError

MAX_LENGTH = 1e6  # [m]: the largest coordinate accepted for a point or a target
MAX_WEIGHT = 1e6  # the largest task weight
MAX_Q = 1e9  # [rad] or [m]: the largest |q entry| the kinematics accepts


def q_vector(q: object, dof: int, names: Sequence[str], model: str) -> list[float]:
    """The joint vector ``q`` as a list of ``dof`` finite floats, else IKError naming the first
    bad entries."""
    try:
        arr = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise IKError(f"q must be {dof} numbers for model '{model}', got {q!r:.80}") from None
    if arr.ndim != 1 or arr.shape[0] != dof:
        n = arr.shape[0] if arr.ndim == 1 else f"shape {arr.shape} instead of"
        raise IKError(f"q has {n} entries, model '{model}' needs {dof}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise IKError(f"q contains NaN or inf (at {', '.join(names[i] for i in bad[:3])}); "
                      f"start from model.rest_pose()")
    return arr.tolist()  # type: ignore[no-any-return]


def q_bounded(q: list[float], names: Sequence[str]) -> list[float]:
    """``q`` if every |entry| is at most :data:`MAX_Q`, else IKError."""
    for name, v in zip(names, q):
        if not -MAX_Q <= v <= MAX_Q:
            raise IKError(f"q entry {name} = {v:.6g} is beyond +-{MAX_Q:g} [rad or m]; "
                          f"give a q within the joint's range")
    return q


def vec3(value: Sequence[float] | np.ndarray, what: str, unit: str = "m",
         bound: float = MAX_LENGTH) -> tuple[float, float, float]:
    """``value`` as 3 finite floats of magnitude at most ``bound``, else IKError."""
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise IKError(f"{what} must be 3 numbers [{unit}], got {value!r:.80}") from None
    if not all(math.isfinite(v) and abs(v) <= bound for v in (x, y, z)):
        raise IKError(f"{what} must be finite, each within +-{bound:g} {unit}, "
                      f"got {[x, y, z]}; check its source")
    return x, y, z


def number(value: object, what: str, *, lo: float = 0.0, lo_open: bool = False,
           hi: float = math.inf) -> float:
    """``value`` as a finite float in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``), else
    IKError."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise IKError(f"{what} must be a number, got {value!r:.40}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        rng = f"{'>' if lo_open else '>='} {lo:g}" + ("" if hi == math.inf else f" and <= {hi:g}")
        raise IKError(f"{what} must be a finite number {rng}, got {value!r:.40}")
    return v


def count(value: object, what: str, *, hi: int = 10**9) -> int:
    """``value`` as an int in ``[0, hi]`` (bool refused), else IKError."""
    if type(value) is int and 0 <= value <= hi:  # the common case, without the checks below
        return value
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
            0 <= int(value) <= hi):
        raise IKError(f"{what} must be a whole number from 0 to {hi}, got {value!r:.40}")
    return int(value)


def weight(value: object, what: str) -> float:
    """A task weight: finite, > 0, at most :data:`MAX_WEIGHT`."""
    try:
        return number(value, what, lo=0.0, lo_open=True, hi=MAX_WEIGHT)
    except IKError:
        raise IKError(f"{what} must be a positive number up to {MAX_WEIGHT:g}, "
                      f"got {value!r:.40}") from None
