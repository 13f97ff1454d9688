"""Generated first solve of a task step: Jacobian rows, normal equations and Cholesky in one
function of straight-line float code, per model and task-mix shape.

:class:`armik.core.fasttasks.FastTaskProblem` forms the stacked Jacobian of Pin, Orient and Aim
tasks as lists of floats, turns it into a numpy array, multiplies it by its transpose and solves
with the written-out Cholesky. At the size of a full pose (6 rows, 6-7 columns) the conversions
and the per-column loops cost more than the arithmetic. Here the same rows
(``sqrt(w) * (a x (p - o))`` for a point, ``sqrt(w) * G a`` for an orientation or an aim, with
``G`` the task's gain: :func:`armik.core.so3.jr_inv9`, or the Aim's 2x3 :func:`aim_gain`) are
written out once per plan, the entries that are zero by structure (a joint not above the
task's link, a prismatic joint in a rotation row) left out, and the damped normal equations of
:func:`armik.core.reference.direction` (the m x m form when there are fewer rows than columns,
else n x n; columns scaled by the stiffness ``W_q^-1/2``) built and solved by Cholesky in the
same function. Its floats differ from the numpy path's only by the order of the sums (rounding);
tests/core holds both equal to the reference to 1e-12.

Only plans whose chains are revolute and prismatic joints and whose system has at most
:data:`armik.core.linsolve.FULL_MAX` unknowns get one (:func:`compile_direction` returns None
otherwise); the limited re-solves of the active set stay on the numpy path, from the rows this
function returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from armik.core import codegen, linsolve
from armik.core import kernel as K
from armik.core.kernel import P3
from armik.core.linsolve import FULL_MAX

PIN, ORIENT, AIM = 0, 1, 2  # the task kinds a generated direction covers
ROWS = (3, 3, 2)

# per link: (kind, child, qi, axis code, ax, ay, az, compact column, parent, origin rotation)
Chain = Sequence[tuple[int, int, int, int, float, float, float, int, int, Any]]


def aim_gain(u: P3, d: P3, b1: P3, b2: P3) -> tuple[P3, P3]:
    """The 2x3 matrix G with the Aim rows ``G @ J_w`` (as :meth:`armik.core.tasks.Aim.jacobian`)."""
    ux, uy, uz = u
    dx, dy, dz = d
    wx, wy, wz = uy * dz - uz * dy, uz * dx - ux * dz, ux * dy - uy * dx
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    c = ux * dx + uy * dy + uz * dz
    # A = -c I + u d^T (d(u x d) = A omega)
    A = (-c + ux * dx, ux * dy, ux * dz, uy * dx, -c + uy * dy, uy * dz,
         uz * dx, uz * dy, -c + uz * dz)
    M: tuple[float, ...]
    if s < 1e-9:
        if c < 0.0:
            return b1, b2  # opposite: B
        M = A  # aligned: -B A
    else:
        th = math.atan2(s, c)
        nx, ny, nz = wx / s, wy / s, wz / s
        na = (nx * A[0] + ny * A[3] + nz * A[6], nx * A[1] + ny * A[4] + nz * A[7],
              nx * A[2] + ny * A[5] + nz * A[8])
        v = (c * na[0] - s * wx, c * na[1] - s * wy, c * na[2] - s * wz)
        f = th / s
        n3 = (nx, ny, nz)
        M = tuple(n3[i] * v[j] + f * (A[3 * i + j] - n3[i] * na[j])
                  for i in range(3) for j in range(3))
    g = tuple(-(b[0] * M[j] + b[1] * M[3 + j] + b[2] * M[6 + j])
              for b in (b1, b2) for j in range(3))
    return (g[0], g[1], g[2]), (g[3], g[4], g[5])


def _axis(lines: list[str], name: str, kind: int, axc: int, a: tuple[float, float, float],
          child: int) -> None:
    """``name_0..2``: the joint's world axis (a revolute's) or slide direction (a prismatic's),
    as :meth:`FastTaskProblem._axes` computes it."""
    lines.append(f"    r = Rs[{child}]")
    if kind == K.K_REVOLUTE and axc >= 0:
        s = a[axc]
        for i in range(3):
            v = f"r[{3 * i + axc}]"
            lines.append(f"    {name}_{i} = {v}" if s == 1.0 else f"    {name}_{i} = {v} * "
                         f"{codegen.num(s)}")
        return
    for i in range(3):
        lines.append(f"    {name}_{i} = " + " + ".join(
            f"r[{3 * i + k}] * {codegen.num(a[k])}" for k in range(3)))


def _cholesky(lines: list[str], A: list[list[str]], b: list[str]) -> list[str]:
    """Lines solving ``A y = b`` (A's lower triangle as names or expressions) by
    :func:`armik.core.linsolve.solve_spd`'s operations; returns the names of y."""
    return linsolve.cholesky_lines(lines, A, b, forward="u", out="y")


def _sum(terms: list[str]) -> str:
    return " + ".join(terms) if terms else "0.0"


def direction_source(chains: Mapping[int, Chain], tasks: Sequence[tuple[int, int]], nc: int,
                     scale: Sequence[float] | None, masked: bool = False,
                     small: bool | None = None) -> str | None:
    """Source of ``direction(Rs, ps, x, sw, e, lam) -> (dq, rows)`` for ``tasks`` (kind, link
    index) over ``nc`` compact columns, or None when a chain has another joint kind or the
    system is larger than FULL_MAX. ``x[k]`` is task k's world point (Pin) or its gain ``G``
    flattened row by row (9 floats for an Orient, 6 for an Aim); ``sw[k]`` its sqrt(weight);
    ``e`` the stacked weighted errors; ``scale`` the per-column stiffness factors (None: all 1).
    ``dq`` is the damped least-squares direction (compact columns, scaled back), ``rows`` the
    weighted, unscaled Jacobian rows. With ``masked`` the function takes one more argument,
    ``keep`` (per column 1.0, or 0.0 for a column locked at a limit): the locked columns'
    scaled entries are exact zeros, so the direction is that of the other columns alone (the
    active set's re-solve), and theirs is 0. ``small`` picks the form: the m x m one (True),
    the n x n one (False), or the smaller (None); a re-solve must use the form the reference
    would pick for the columns left free (a locked column's zeros leave the n x n form exact,
    but make the m x m matrix singular once no more than m columns are free)."""
    m = sum(ROWS[kind] for kind, _li in tasks)
    if min(m, nc) > FULL_MAX:
        return None
    for _kind, li in tasks:
        if any(j[0] not in (K.K_REVOLUTE, K.K_PRISMATIC) for j in chains[li]):
            return None
    lines = [f"def direction(Rs, ps, x, sw, e, lam{', keep' if masked else ''}):"]
    have: set[int] = set()
    origins: set[int] = set()
    J: list[list[str | None]] = []  # J[row][column]: a local name, or None (a zero by structure)
    for k, (kind, li) in enumerate(tasks):
        for jk, child, _qi, axc, ax, ay, az, c, _par, _O in chains[li]:
            if c not in have:
                have.add(c)
                _axis(lines, f"a{c}", jk, axc, (ax, ay, az), child)
            if kind == PIN and jk == K.K_REVOLUTE and c not in origins:
                origins.add(c)
                lines.append(f"    o{c}_0, o{c}_1, o{c}_2 = ps[{child}]")
        lines.append(f"    s = sw[{k}]")
        nr = ROWS[kind]
        rows: list[list[str | None]] = [[None] * nc for _ in range(nr)]
        r0 = len(J)
        if kind == PIN:
            lines.append(f"    wx, wy, wz = x[{k}]")
        else:
            lines.append(f"    {', '.join(f'g{i}' for i in range(3 * nr))}, = x[{k}]")
        for jk, _child, _qi, _axc, _ax, _ay, _az, c, _par, _O in chains[li]:
            a0, a1, a2 = f"a{c}_0", f"a{c}_1", f"a{c}_2"
            names = [f"J{r0 + i}_{c}" for i in range(nr)]
            if kind == PIN and jk == K.K_PRISMATIC:
                exprs = [f"s * {a0}", f"s * {a1}", f"s * {a2}"]
            elif kind == PIN:
                lines.append(f"    dx = wx - o{c}_0")
                lines.append(f"    dy = wy - o{c}_1")
                lines.append(f"    dz = wz - o{c}_2")
                exprs = [f"s * ({a1} * dz - {a2} * dy)", f"s * ({a2} * dx - {a0} * dz)",
                         f"s * ({a0} * dy - {a1} * dx)"]
            elif jk == K.K_PRISMATIC:
                continue  # a slide turns nothing
            else:
                exprs = [f"s * (g{3 * i} * {a0} + g{3 * i + 1} * {a1} + g{3 * i + 2} * {a2})"
                         for i in range(nr)]
            for i, (nm, ex) in enumerate(zip(names, exprs)):
                lines.append(f"    {nm} = {ex}")
                rows[i][c] = nm
        J += rows
    # the scaled columns J W_q^-1/2
    S: list[list[str | None]] = [row[:] for row in J]
    if masked and nc:
        lines.append(f"    {', '.join(f'k{c}' for c in range(nc))}, = keep")
    for c in range(nc):
        f = 1.0 if scale is None else float(scale[c])
        if f == 1.0 and not masked:
            continue
        for i in range(m):
            if J[i][c] is not None:
                S[i][c] = f"S{i}_{c}"
                v = f"J{i}_{c}" if f == 1.0 else f"J{i}_{c} * {codegen.num(f)}"
                lines.append(f"    S{i}_{c} = {v} * k{c}" if masked else f"    S{i}_{c} = {v}")
    lines.append(f"    {', '.join(f'e{i}' for i in range(m))}, = e")
    if small is None:
        small = m < nc
    if small:  # (S S^T + lam I) y = e, dq = W_q^-1/2 S^T y
        A = [[_sum([f"{S[i][c]} * {S[j][c]}" for c in range(nc)
                    if S[i][c] is not None and S[j][c] is not None]) + (" + lam" if i == j else "")
              for j in range(i + 1)] for i in range(m)]
        y = _cholesky(lines, A, [f"e{i}" for i in range(m)])
        out = [_sum([f"{S[i][c]} * {y[i]}" for i in range(m) if S[i][c] is not None])
               for c in range(nc)]
    else:  # (S^T S + lam I) y = S^T e, dq = W_q^-1/2 y
        A = [[_sum([f"{S[i][c]} * {S[i][d]}" for i in range(m)
                    if S[i][c] is not None and S[i][d] is not None]) + (" + lam" if c == d else "")
              for d in range(c + 1)] for c in range(nc)]
        b = [_sum([f"{S[i][c]} * e{i}" for i in range(m) if S[i][c] is not None])
             for c in range(nc)]
        lines += [f"    b{c} = {v}" for c, v in enumerate(b)]
        out = _cholesky(lines, A, [f"b{c}" for c in range(nc)])
    dq = []
    for c, v in enumerate(out):
        f = 1.0 if scale is None else float(scale[c])
        dq.append(f"({v})" if f == 1.0 else f"({v}) * {codegen.num(f)}")
    rows_src = ", ".join("[" + ", ".join(v or "0.0" for v in row) + "]" for row in J)
    lines.append(f"    return [{', '.join(dq)}], [{rows_src}]")
    return "\n".join(lines) + "\n"


def compile_direction(chains: Mapping[int, Chain], tasks: Sequence[tuple[int, int]], nc: int,
                      scale: Sequence[float] | None, masked: bool = False,
                      small: bool | None = None) -> Callable[..., Any] | None:
    """:func:`direction_source` compiled (None where it gives no source)."""
    src = direction_source(chains, tasks, nc, scale, masked, small)
    if src is None:
        return None
    return codegen.compile_source(src, "direction", {"_sqrt": K._sqrt}, fold=False)
