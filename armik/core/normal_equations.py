"""The m x m normal matrix of a group of pins that share joints, in plain floats, with downdates.

For pins k = 0..p-1 (rows scaled by sqrt(w_k)) sharing some Jacobian columns, the damped
least-squares step in its m x m form (m = 3p rows, fewer than the group's n columns) is

    dq = J^T W^1/2 y,   (W^1/2 J J^T W^1/2 + lam I) y = W^1/2 e.

``S = W^1/2 J J^T W^1/2`` is a sum of one outer product per column, ``S = sum_c v_c v_c^T``
with ``v_c`` the column's weighted rows. Locking a column at a limit (the active set of
:mod:`armik.core.dls`) removes its term: ``S -= v_c v_c^T`` (a downdate, a few products)
instead of rebuilding S over every remaining column. The sums are formed per 3x3 block of a pin
pair over the columns both pins move, so columns private to one pin cost 6 products, not 21.
Used for groups of up to four pins (m <= 12: the humanoid's hands and feet through its floating
root); larger groups use numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

from armik.core.kernel import P3
from armik.core.linsolve import SPD_SOLVERS, solve_spd

MAX_ROWS = 12  # groups with more rows than this are solved with numpy


def _t(i: int, j: int) -> int:
    """Index of A[i][j] (j <= i) in a row-by-row lower triangle."""
    return i * (i + 1) // 2 + j


class GroupLayout:
    """Which columns each pair of pins in a group shares, computed once per pin set.

    ``idx[a]`` lists the compact column indices of the group's a-th pin (aligned with that
    pin's Jacobian columns)."""

    __slots__ = ("blocks", "colpins", "diag", "m")

    def __init__(self, idx: Sequence[Sequence[int]]) -> None:
        where = [{c: j for j, c in enumerate(ix)} for ix in idx]
        p = len(idx)
        self.m = 3 * p
        # (a, b, [(c, index of c in pin a's columns, index in pin b's)], where in the lower
        # triangle the block's sums s00 s01 s02 s10 ... s22 go) for a <= b; entry
        # (3b + k, 3a + r) holds sum pin_a[r] * pin_b[k]; a diagonal block fills its lower half
        self.blocks = []
        for a in range(p):
            for b in range(a, p):
                shared = [(c, j, where[b][c]) for j, c in enumerate(idx[a]) if c in where[b]]
                ra, rb = 3 * a, 3 * b
                if a == b:
                    to = [_t(ra, ra), _t(ra + 1, ra), _t(ra + 2, ra), _t(ra + 1, ra + 1),
                          _t(ra + 2, ra + 1), _t(ra + 2, ra + 2)]
                else:
                    to = [_t(rb + k, ra + r) for r in range(3) for k in range(3)]
                self.blocks.append((a, b, shared, to))
        self.diag = [_t(i, i) for i in range(self.m)]
        # column -> [(pin, index of c in that pin's columns)]
        self.colpins: dict[int, list[tuple[int, int]]] = {}
        for a in range(p):
            for c, j in where[a].items():
                self.colpins.setdefault(c, []).append((a, j))


def build(lay: GroupLayout, cols: Sequence[Sequence[P3]], locked: set[int] | None
          ) -> list[float]:
    """The unweighted J J^T over the columns not in ``locked``, as its lower triangle row by
    row (``cols[a]``: the a-th pin's columns). The generated Jacobian code
    (:func:`armik.core.codegen.columns_source`) forms the same sums, in the same order."""
    S = [0.0] * (lay.m * (lay.m + 1) // 2)
    for a, b, shared, to in lay.blocks:
        ca, cb = cols[a], cols[b]
        s00 = s01 = s02 = s10 = s11 = s12 = s20 = s21 = s22 = 0.0
        if a == b:
            for c, j, _jb in shared:
                if locked and c in locked:
                    continue
                x, y, z = ca[j]
                s00 += x * x
                s01 += x * y
                s02 += x * z
                s11 += y * y
                s12 += y * z
                s22 += z * z
            t0, t1, t2, t3, t4, t5 = to
            S[t0] = s00
            S[t1] = s01
            S[t2] = s02
            S[t3] = s11
            S[t4] = s12
            S[t5] = s22
            continue
        for c, j, jb in shared:
            if locked and c in locked:
                continue
            x, y, z = ca[j]
            u, v, t = cb[jb]
            s00 += x * u
            s01 += x * v
            s02 += x * t
            s10 += y * u
            s11 += y * v
            s12 += y * t
            s20 += z * u
            s21 += z * v
            s22 += z * t
        for t, val in zip(to, (s00, s01, s02, s10, s11, s12, s20, s21, s22)):
            S[t] = val
    return S


def downdate(lay: GroupLayout, S: list[float], cols: Sequence[Sequence[P3]], c: int) -> None:
    """Remove column ``c``'s term ``v_c v_c^T`` from S (unweighted lower triangle) in place."""
    v: list[tuple[int, float]] = []
    for a, j in lay.colpins.get(c, ()):
        x, y, z = cols[a][j]
        v += ((3 * a, x), (3 * a + 1, y), (3 * a + 2, z))
    for i, (ri, vi) in enumerate(v):
        base = ri * (ri + 1) // 2
        for rj, vj in v[: i + 1]:
            S[base + rj] -= vi * vj


def entry_weights(lay: GroupLayout, sw: Sequence[float]) -> list[float] | None:
    """sqrt(w_row pin) * sqrt(w_column pin) per lower-triangle entry (W^1/2 S W^1/2), or None
    when every weight is 1."""
    if all(v == 1.0 for v in sw):
        return None
    return [sw[i // 3] * sw[j // 3] for i in range(lay.m) for j in range(i + 1)]


def solve(lay: GroupLayout, S: list[float], wt: Sequence[float] | None, lam: float,
          cols: Sequence[Sequence[P3]], idx: Sequence[Sequence[int]], sw: Sequence[float],
          res: Sequence[P3], locked: set[int] | None, dq: list[float]) -> None:
    """Add ``J^T W^1/2 (W^1/2 S W^1/2 + lam I)^-1 W^1/2 e`` to ``dq`` (compact columns; locked
    ones skipped); ``wt`` from :func:`entry_weights`."""
    m = lay.m
    A = S[:] if wt is None else [f * v for f, v in zip(wt, S)]
    for i in lay.diag:
        A[i] += lam
    rhs: list[float] = []
    for a in range(m // 3):
        f = sw[a]
        ex, ey, ez = res[a]
        rhs += (f * ex, f * ey, f * ez)
    y = SPD_SOLVERS[m](A, rhs) if m in SPD_SOLVERS else solve_spd(_full(A, m), rhs)
    for a, (ca, ia) in enumerate(zip(cols, idx)):
        f = sw[a]
        y0, y1, y2 = f * y[3 * a], f * y[3 * a + 1], f * y[3 * a + 2]
        for c, (x, yy, z) in zip(ia, ca):
            if locked and c in locked:
                continue
            dq[c] += x * y0 + yy * y1 + z * y2


def _full(tri: list[float], m: int) -> list[list[float]]:
    """The lower triangle as a list of rows (what :func:`solve_spd` reads)."""
    return [[tri[_t(i, j)] if j <= i else 0.0 for j in range(m)] for i in range(m)]
