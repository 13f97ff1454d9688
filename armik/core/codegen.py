"""Straight-line forward kinematics and Jacobian columns, generated per set of joint records.

:func:`armik.core.kernel.forward` and :func:`armik.core.kernel.point_columns` walk joint records
in a loop: per joint they unpack a 12-tuple, dispatch on the joint kind and axis code, multiply
by origin translations that are mostly zero and by parent rotations that are the identity at the
root. Here the same arithmetic is written out once per model (or per set of pinned links) as
Python source, with every record's constants inlined and products by exact 0.0, 1.0 and -1.0
folded away, then compiled. The generated code performs the kernel's floating-point operations
in the kernel's order, minus the ones that are exact no-ops (``x + 0.0 * y``, ``1.0 * x``), so
its results equal the kernel's (up to the sign of a zero). It is 1.5-2x as fast. The Jacobian
code also forms the small pin groups' J J^T (:mod:`armik.core.normal_equations`) from the
columns while they are still local variables.

Constants never pass through ``repr``: the generator writes each float as a token naming its
IEEE-754 bits (:func:`num`), and :func:`compile_source` parses the source and replaces every token
by that exact float as a constant of the syntax tree before compiling. So what runs is bit-exact
whatever the value (no ``inf`` or ``nan`` names, no round trip through text). The source is kept
on the returned object (``.source``, tokens shown as ``repr`` for reading) so it can be read and
tested.
"""

from __future__ import annotations

import ast
import re
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from armik.core import kernel as K
from armik.core.normal_equations import GroupLayout

Sym = float | str  # a compile-time constant or the name/expression of a runtime value
Term = tuple[int, Sym, Sym]  # sign * a * b


@dataclass(frozen=True)
class Generated:
    """A compiled generated function and the source it came from."""

    fn: Callable[..., Any]
    source: str


_TOKEN = re.compile(r"_k_([0-9a-f]{16})")


def num(v: float) -> str:
    """A source token standing for the float ``v`` exactly (its IEEE-754 bits in hex)."""
    return "_k_" + struct.pack(">d", float(v)).hex()


def _value(token_hex: str) -> float:
    return float(struct.unpack(">d", bytes.fromhex(token_hex))[0])


def readable(src: str) -> str:
    """``src`` with every float token written as the float's ``repr`` (for reading only)."""
    return _TOKEN.sub(lambda mt: repr(_value(mt.group(1))), src)


class _Constants(ast.NodeTransformer):
    def visit_Name(self, node: ast.Name) -> ast.AST:
        mt = _TOKEN.fullmatch(node.id)
        if mt is None:
            return node
        return ast.copy_location(ast.Constant(_value(mt.group(1))), node)


def compile_source(src: str, name: str, env: dict[str, object], fold: bool = True
                   ) -> Callable[..., Any]:
    """Compile generated source defining ``name``, its float tokens replaced by the exact
    floats; returns the function. ``env`` holds the helpers it calls. With ``fold`` off the
    tokens stay names, each bound in ``env`` to its exact float (a global load where it is
    used, instead of a constant): for source with few tokens, where the syntax-tree pass would
    cost more than the compile (a 230-line step function: 14 ms against 3.4 ms)."""
    code: Any
    if fold:
        code = ast.fix_missing_locations(_Constants().visit(ast.parse(src)))
    else:
        env.update({f"_k_{h}": _value(h) for h in set(_TOKEN.findall(src))})
        code = src
    # runs only source generated in this package (kept on the result for reading and tests)
    exec(compile(code, f"<armik generated {name}>", "exec"), env)
    return env[name]  # type: ignore[return-value]


def _prod(a: Sym, b: Sym) -> Sym | None:
    """The product ``a * b`` folded: None when it is an exact zero."""
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    if isinstance(a, float):
        a, b = b, a
    if isinstance(b, float):
        if b == 0.0:
            return None
        if b == 1.0:
            return a
        if b == -1.0:
            return f"-{a}"
        return f"{a} * {num(b)}"
    return f"{a} * {b}"


def _lin(terms: Sequence[Term]) -> Sym:
    """The sum of ``sign * a * b`` terms, left to right as the kernel adds them, exact zeros
    dropped and a leading run of constants folded."""
    parts: list[tuple[int, Sym]] = []
    for sign, a, b in terms:
        v = _prod(a, b)
        if v is None or (isinstance(v, float) and v == 0.0):
            continue
        if parts and isinstance(v, float) and all(isinstance(p, float) for _s, p in parts):
            s0, c0 = parts[0]
            parts[0] = (1, s0 * c0 + sign * v)  # type: ignore[operator]
            continue
        parts.append((sign, v))
    if not parts:
        return 0.0
    if all(isinstance(p, float) for _s, p in parts):
        return parts[0][0] * parts[0][1]
    out = ""
    for i, (sign, v) in enumerate(parts):
        if isinstance(v, float):
            v = num(v)
        if i == 0:
            out = v if sign > 0 else f"-({v})"
        else:
            out += f" + {v}" if sign > 0 else f" - {v}"
    return out


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def bind(self, name: str, value: Sym) -> Sym:
        """``name = value`` unless value is a constant or a plain name (then it is reused)."""
        if isinstance(value, float) or value.isidentifier():
            return value
        self.lines.append(f"    {name} = {value}")
        return name


def _tuple(values: Sequence[Sym]) -> str:
    return "(" + ", ".join(num(v) if isinstance(v, float) else v for v in values) + ")"


def _mul9(w: _Writer, R: Sequence[Sym], B: Sequence[Sym], name: str) -> list[Sym]:
    """R @ B (row-major 3x3), as :func:`kernel.mul9` computes it."""
    return [w.bind(f"{name}_{3 * i + j}",
                   _lin([(1, R[3 * i + k], B[3 * k + j]) for k in range(3)]))
            for i in range(3) for j in range(3)]


def _rotate(R: Sequence[Sym], axc: int, c: Sym, s: Sym) -> list[list[Term]]:
    """Terms of R @ rot(axis code, angle with cos c, sin s), in the kernel's order."""
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
    if axc == 2:
        return [[(1, c, r0), (1, s, r1)], [(1, c, r1), (-1, s, r0)], [(1, r2, 1.0)],
                [(1, c, r3), (1, s, r4)], [(1, c, r4), (-1, s, r3)], [(1, r5, 1.0)],
                [(1, c, r6), (1, s, r7)], [(1, c, r7), (-1, s, r6)], [(1, r8, 1.0)]]
    if axc == 1:
        return [[(1, c, r0), (-1, s, r2)], [(1, r1, 1.0)], [(1, s, r0), (1, c, r2)],
                [(1, c, r3), (-1, s, r5)], [(1, r4, 1.0)], [(1, s, r3), (1, c, r5)],
                [(1, c, r6), (-1, s, r8)], [(1, r7, 1.0)], [(1, s, r6), (1, c, r8)]]
    return [[(1, r0, 1.0)], [(1, c, r1), (1, s, r2)], [(1, c, r2), (-1, s, r1)],
            [(1, r3, 1.0)], [(1, c, r4), (1, s, r5)], [(1, c, r5), (-1, s, r4)],
            [(1, r6, 1.0)], [(1, c, r7), (1, s, r8)], [(1, c, r8), (-1, s, r7)]]


def _ball_exp(lines: list[str], L: int, qi: int) -> list[Sym]:
    """Lines computing :func:`kernel.exp9` of q[qi:qi+3] inline (same operations) into
    ``e{L}_0..8``; returns those names."""
    x, y, z = f"x{L}", f"y{L}", f"z{L}"
    lines += [
        f"    {x}, {y}, {z} = q[{qi}], q[{qi + 1}], q[{qi + 2}]",
        f"    t2 = {x} * {x} + {y} * {y} + {z} * {z}",
        "    if t2 < 1e-12:",
        "        a = 1.0 - t2 / 6.0",
        "        b = 0.5 - t2 / 24.0",
        "    else:",
        "        t = _sqrt(t2)",
        "        h = _sin(0.5 * t)",
        "        a = _sin(t) / t",
        "        b = 2.0 * h * h / t2",
        f"    xx, yy, zz, xy, xz, yz = {x} * {x}, {y} * {y}, {z} * {z}, {x} * {y}, {x} * {z}, "
        f"{y} * {z}",
    ]
    E = [f"e{L}_{k}" for k in range(9)]
    exprs = ["1.0 - b * (yy + zz)", f"b * xy - a * {z}", f"b * xz + a * {y}",
             f"b * xy + a * {z}", "1.0 - b * (xx + zz)", f"b * yz - a * {x}",
             f"b * xz - a * {y}", f"b * yz + a * {x}", "1.0 - b * (xx + yy)"]
    lines += [f"    {e} = {v}" for e, v in zip(E, exprs)]
    return list(E)


def _ball_rj(lines: list[str], L: int, qi: int) -> list[Sym]:
    """Lines computing :func:`kernel.right_jacobian9` of q[qi:qi+3] inline (same operations)
    into ``j{L}_0..8``; returns those names."""
    x, y, z = f"x{L}", f"y{L}", f"z{L}"
    lines += [
        f"    {x}, {y}, {z} = q[{qi}], q[{qi + 1}], q[{qi + 2}]",
        f"    t2 = {x} * {x} + {y} * {y} + {z} * {z}",
        "    if t2 < 1e-12:",
        "        a = 0.5 - t2 / 24.0",
        "    else:",
        "        h = _sin(0.5 * _sqrt(t2))",
        "        a = 2.0 * h * h / t2",
        "    b = _c(t2)",
        f"    xx, yy, zz, xy, xz, yz = {x} * {x}, {y} * {y}, {z} * {z}, {x} * {y}, {x} * {z}, "
        f"{y} * {z}",
    ]
    Jn = [f"j{L}_{k}" for k in range(9)]
    exprs = ["1.0 - b * (yy + zz)", f"a * {z} + b * xy", f"-a * {y} + b * xz",
             f"-a * {z} + b * xy", "1.0 - b * (xx + zz)", f"a * {x} + b * yz",
             f"a * {y} + b * xz", f"-a * {x} + b * yz", "1.0 - b * (xx + yy)"]
    lines += [f"    {e} = {v}" for e, v in zip(Jn, exprs)]
    return list(Jn)


def fk_source(recs: Sequence[K.JointRec], names: dict[int, str] | None = None) -> str:
    """Source of ``fk(q, Rs, ps)``: fills ``Rs[child]``/``ps[child]`` for every record exactly
    as ``kernel.forward(recs, q, Rs, ps)`` does, given the root (link 0) at the identity."""
    w = _Writer()
    Rs: dict[int, list[Sym]] = {0: list(K.IDENTITY9)}
    ps: dict[int, list[Sym]] = {0: list(K.ZERO3)}
    lines = w.lines
    for kind, par, child, qi, tx, ty, tz, O, axc, ax, ay, az in recs:
        if par not in Rs:  # a parent placed by the caller (not the root, not in recs)
            lines.append(f"    {', '.join(f'r{par}_{k}' for k in range(9))} = Rs[{par}]")
            lines.append(f"    p{par}_0, p{par}_1, p{par}_2 = ps[{par}]")
            Rs[par] = [f"r{par}_{k}" for k in range(9)]
            ps[par] = [f"p{par}_{k}" for k in range(3)]
        what = ("fixed", "revolute", "prismatic", "ball", "free")[kind]
        label = f" {names[child]!r}" if names and child in names else ""
        lines.append(f"    # joint{label}: {what}, link {par} -> {child}, q[{qi}]")
        R, P = Rs[par], ps[par]
        t = (tx, ty, tz)
        J = [w.bind(f"j{child}_{i}", _lin([(1, P[i], 1.0)] + [(1, R[3 * i + k], t[k])
                                                              for k in range(3)]))
             for i in range(3)]
        if O is not None:
            R = _mul9(w, R, list(O), f"o{child}")
        if kind == K.K_REVOLUTE:
            sign = (ax, ay, az)[axc] if axc >= 0 else 1.0
            th = f"q[{qi}]" if sign == 1.0 else f"-q[{qi}]"
            if axc >= 0:
                lines.append(f"    c{child} = _cos({th})")
                lines.append(f"    s{child} = _sin({th})")
                new = [w.bind(f"r{child}_{k}", _lin(terms))
                       for k, terms in enumerate(_rotate(R, axc, f"c{child}", f"s{child}"))]
            else:
                lines.append(f"    th{child} = q[{qi}]")
                E: list[Sym] = [f"e{child}_{k}" for k in range(9)]
                lines.append(f"    {', '.join(map(str, E))} = _exp9({num(ax)} * th{child}, "
                             f"{num(ay)} * th{child}, {num(az)} * th{child})")
                new = _mul9(w, R, E, f"r{child}")
            Rs[child], ps[child] = new, J
        elif kind == K.K_PRISMATIC:
            lines.append(f"    d{child} = q[{qi}]")
            a = (ax, ay, az)
            u = [w.bind(f"u{child}_{i}", _lin([(1, R[3 * i + k], a[k]) for k in range(3)]))
                 for i in range(3)]
            Rs[child] = list(R)
            ps[child] = [w.bind(f"p{child}_{i}", _lin([(1, J[i], 1.0), (1, f"d{child}",
                                                       f"({u[i]})" if isinstance(u[i], str)
                                                       else u[i])]))
                         for i in range(3)]
        elif kind == K.K_BALL:
            E = _ball_exp(lines, child, qi)
            Rs[child], ps[child] = _mul9(w, R, E, f"r{child}"), J
        elif kind == K.K_FREE:  # as kernel.forward: J + R_joint t, then R_joint exp(r)
            d = [f"d{child}_{i}" for i in range(3)]
            lines.append(f"    {', '.join(d)} = q[{qi}], q[{qi + 1}], q[{qi + 2}]")
            ps[child] = [w.bind(f"p{child}_{i}", _lin([(1, J[i], 1.0)] + [
                (1, R[3 * i + k], d[k]) for k in range(3)])) for i in range(3)]
            E = _ball_exp(lines, child, qi + 3)
            Rs[child] = _mul9(w, R, E, f"r{child}")
        else:
            Rs[child], ps[child] = list(R), J
        lines.append(f"    Rs[{child}] = {_tuple(Rs[child])}")
        lines.append(f"    ps[{child}] = {_tuple(ps[child])}")
    body = "\n".join(lines) if lines else "    pass"
    return f"def fk(q, Rs, ps):\n{body}\n"


def compile_fk(recs: Sequence[K.JointRec], names: dict[int, str] | None = None) -> Generated:
    """:func:`fk_source` compiled: ``fk(q, Rs, ps)``, a drop-in for ``kernel.forward(recs, ...)``
    when ``Rs[0]``/``ps[0]`` hold the identity (and any parent outside ``recs`` is filled)."""
    src = fk_source(recs, names)
    env: dict[str, object] = {"_cos": K._cos, "_sin": K._sin, "_sqrt": K._sqrt,
                              "_exp9": K.exp9}
    return Generated(compile_source(src, "fk", env), readable(src))


def columns_source(chains: Sequence[Sequence[K.JointRec]],
                   groups: Sequence[tuple[Sequence[int], GroupLayout] | None] = (),
                   scale: dict[int, float] | None = None) -> str:
    """Source of ``cols(q, Rs, ps, pws) -> (columns, normals)``. ``columns[k]`` lists the
    Jacobian columns of the world point ``pws[k]`` for chain k (movable joint records from the
    root to a pinned link), exactly as ``kernel.point_columns(chains[k], q, Rs, ps, pws[k],
    cache)`` computes them; ball joints shared by several chains are evaluated once.
    ``normals[g]`` is, for each ``(pins, layout)`` in ``groups``, the unweighted J J^T of those
    pins (lower triangle), the sums :func:`armik.core.normal_equations.build` forms, in its
    order; None where ``groups`` has None. ``scale`` (q index -> factor) multiplies those q
    entries' columns (the stiffness scaling ``J W_q^-1/2``); entries not in it are left as they
    are."""
    lines: list[str] = []
    have: set[int] = set()
    per_chain: list[list[str]] = []
    for k, chain in enumerate(chains):
        lines.append(f"    # chain {k}")
        lines.append(f"    wx, wy, wz = pws[{k}]")
        names: list[str] = []
        for kind, par, ch, qi, _tx, _ty, _tz, O, axc, ax, ay, az in chain:
            qr = qi + 3 if kind == K.K_FREE else qi  # where a rotation vector starts
            if ch not in have:  # this joint's child frame (and ball matrix), once per function
                have.add(ch)
                lines.append(f"    {', '.join(f'r{ch}_{i}' for i in range(9))} = Rs[{ch}]")
                w = _Writer()
                w.lines = lines
                if kind == K.K_FREE:  # R_joint = R_parent O, as kernel.mul9 forms it
                    Rp: list[Sym] = [f"rp{ch}_{i}" for i in range(9)]
                    lines.append(f"    {', '.join(map(str, Rp))} = Rs[{par}]")
                    if O is not None:
                        Rp = _mul9(w, Rp, list(O), f"f{ch}")
                    lines += [f"    f{ch}_{i} = {num(v) if isinstance(v, float) else v}"
                              for i, v in enumerate(Rp) if v != f"f{ch}_{i}"]
                if kind in (K.K_BALL, K.K_FREE):  # W = R_world_child J_r(phi), as kernel
                    _mul9(w, [f"r{ch}_{i}" for i in range(9)], _ball_rj(lines, ch, qr),
                          f"w{ch}")
                if kind != K.K_PRISMATIC:
                    lines.append(f"    p{ch}_0, p{ch}_1, p{ch}_2 = ps[{ch}]")
            R = [f"r{ch}_{i}" for i in range(9)]
            a = (ax, ay, az)
            if kind in (K.K_BALL, K.K_FREE):
                axes: list[list[Sym]] = [[f"w{ch}_{i}", f"w{ch}_{3 + i}", f"w{ch}_{6 + i}"]
                                         for i in range(3)]
            elif kind == K.K_REVOLUTE and axc >= 0:
                axes = [[_prod(R[3 * i + axc], a[axc]) or 0.0 for i in range(3)]]
            else:
                axes = [[_lin([(1, R[3 * i + j], a[j]) for j in range(3)]) for i in range(3)]]
            axes = [[f"({v})" if isinstance(v, str) and not v.isidentifier() else v
                     for v in ax3] for ax3 in axes]
            if kind == K.K_PRISMATIC:
                exprs = [axes[0]]
            else:
                lines.append(f"    dx = wx - p{ch}_0")
                lines.append(f"    dy = wy - p{ch}_1")
                lines.append(f"    dz = wz - p{ch}_2")
                exprs = [[_lin([(1, a1, "dz"), (-1, a2, "dy")]),
                          _lin([(1, a2, "dx"), (-1, a0, "dz")]),
                          _lin([(1, a0, "dy"), (-1, a1, "dx")])] for a0, a1, a2 in axes]
                if kind == K.K_FREE:  # the translation's columns: the joint frame's axes
                    trans: list[list[Sym]] = [[f"f{ch}_{i}", f"f{ch}_{3 + i}", f"f{ch}_{6 + i}"]
                                              for i in range(3)]
                    exprs = trans + exprs
            for jx, e3 in enumerate(exprs):
                n = f"c{k}_{len(names)}"
                names.append(n)
                f = None if scale is None else scale.get(qi + jx)
                for comp, v in zip("xyz", e3):
                    if f is not None:
                        v = _prod(f"({v})" if isinstance(v, str) else v, f) or 0.0
                    lines.append(f"    {n}{comp} = {num(v)}" if isinstance(v, float)
                                 else f"    {n}{comp} = {v}")
        per_chain.append(names)
    norms = []
    for g, grp in enumerate(groups):
        if grp is None:
            norms.append("None")
            continue
        pins, lay = grp
        S = ["0.0"] * (lay.m * (lay.m + 1) // 2)
        for pa, pb, shared, to in lay.blocks:
            ka, kb = pins[pa], pins[pb]
            pairs = ([(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)] if pa == pb
                     else [(r, kk) for r in range(3) for kk in range(3)])
            for t, (r, kk) in zip(to, pairs):
                terms = [f"c{ka}_{j}{'xyz'[r]} * c{kb}_{jb}{'xyz'[kk]}" for _c, j, jb in shared]
                S[t] = " + ".join(terms) if terms else "0.0"
        lines.append(f"    # J J^T of group {g}")
        lines.append(f"    n{g} = [")
        lines += [f"        {v}," for v in S]
        lines.append("    ]")
        norms.append(f"n{g}")
    cols = ", ".join("[" + ", ".join(f"({n}x, {n}y, {n}z)" for n in names) + "]"
                     for names in per_chain)
    lines.append(f"    return [{cols}], [{', '.join(norms)}]")
    body = "\n".join(lines)
    return f"def cols(q, Rs, ps, pws):\n{body}\n"


def compile_columns(chains: Sequence[Sequence[K.JointRec]],
                    groups: Sequence[tuple[Sequence[int], GroupLayout] | None] = (),
                    scale: dict[int, float] | None = None) -> Generated:
    """:func:`columns_source` compiled: ``cols(q, Rs, ps, pws) -> (columns, normals)``."""
    src = columns_source(chains, groups, scale)
    env: dict[str, object] = {"_sin": K._sin, "_sqrt": K._sqrt, "_c": K._c}
    return Generated(compile_source(src, "cols", env), readable(src))
