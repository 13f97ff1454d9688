"""One damped least-squares step for stacked, weighted position pins (plain-float hot path).

A step solves ``min sum_k w_k |J_k dq - e_k|^2 + lam |dq|^2`` for dq, i.e.
``dq = (J^T W J + lam I)^-1 J^T W e``, in the cheaper equivalent form
``dq = J^T W^1/2 (W^1/2 J J^T W^1/2 + lam I)^-1 W^1/2 e`` when the pins have fewer rows than the
joints they move have columns (always with one pin and three or more joints: a 3x3 solve).

Limits: the step is clamped to ``max_step`` (largest |dq_i|); entries the step would push past a
limit are set exactly at the limit and locked, and the remaining entries are re-solved against
the residual that is left (an active set). So a joint resting at a limit never traps the others,
and a joint at a limit whose step points back inside moves freely. Wrapping (continuous)
entries wrap; a ball rotation vector longer than pi is replaced by the equivalent shorter one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armik.core import codegen, normal_equations
from armik.core import kernel as K
from armik.core.limits import TWO_PI, clamp_step, speed_caps
from armik.core.linsolve import solve3, solve_spd
from armik.core.pins import Pin
from armik.core.solver import solver_for
from armik.core.tree import Model
from armik.errors import IKError, UnknownNameError

_CACHE_SIZE = 256  # structures a solver keeps per model

# per column: (c, qi, lower, upper, wraps, wrap_base)
ColInfo = tuple[int, int, float, float, bool, float]


class Structure:
    """What a set of pinned links needs, computed once per model and link tuple."""

    __slots__ = ("balls", "chains", "col_group", "col_pins", "colinfo", "cols", "components", "fk",
                 "group_cols", "has_wraps", "idx", "layouts", "n_links", "nc", "qcols", "recs",
                 "scale")

    def __init__(self, model: Model, lis: tuple[int, ...]) -> None:
        self.recs = model.subset_records(sorted(set(lis)))
        qcols = sorted({c for li in lis for c in model._cols[li]})
        where = {qi: c for c, qi in enumerate(qcols)}
        self.qcols = qcols
        self.nc = len(qcols)
        self.chains = [model._anc_movable[li] for li in lis]
        # straight-line code for this pin set (armik.core.codegen; same floats as the kernel)
        self.fk = (model._fk_all if len(self.recs) == len(model._recs) else
                   codegen.compile_fk(self.recs)).fn
        self.idx = [[where[qi] for qi in model._cols[li]] for li in lis]
        # per compact column: (pin, index among that pin's columns) for every pin it moves
        self.col_pins: list[list[tuple[int, int]]] = [[] for _ in qcols]
        for k, ix in enumerate(self.idx):
            for j, c in enumerate(ix):
                self.col_pins[c].append((k, j))
        lo, hi, wr = model._lower_list, model._upper_list, model._wraps_list
        self.colinfo: list[ColInfo] = [
            (c, qi, lo[qi], hi[qi], wr[qi], 0.5 * (lo[qi] + hi[qi]) - math.pi)
            for c, qi in enumerate(qcols)
        ]
        self.has_wraps = any(wr[qi] for qi in qcols)
        # rotation vectors (a ball's, a free joint's last three entries): shortened past pi
        self.balls = [
            (b, tuple(lo[b + k] for k in range(3)), tuple(hi[b + k] for k in range(3)))
            for b in (r[3] + (3 if r[0] == K.K_FREE else 0) for r in self.recs
                      if r[0] in (K.K_BALL, K.K_FREE))
        ]
        self.n_links = len(model.links)
        # pins that move no common joint are independent: their normal equations decouple
        # into one small solve per group ("component") of pins linked by shared columns
        n = len(lis)
        group = list(range(n))

        def find(i: int) -> int:
            while group[i] != i:
                i = group[i]
            return i

        for a in range(n):
            for b in range(a + 1, n):
                if set(self.idx[a]) & set(self.idx[b]):
                    group[find(b)] = find(a)
        comps: dict[int, list[int]] = {}
        for a in range(n):
            comps.setdefault(find(a), []).append(a)
        self.components = list(comps.values())
        self.group_cols = [sorted({c for k in comp for c in self.idx[k]})
                           for comp in self.components]
        # groups of one to four pins: plain-float m x m normal matrix J J^T (formed by the
        # generated Jacobian code, downdated by the active set; armik.core.normal_equations)
        self.layouts = [normal_equations.GroupLayout([self.idx[k] for k in comp])
                        if 3 * len(comp) <= normal_equations.MAX_ROWS else None
                        for comp in self.components]
        # joint stiffness s: the columns are generated scaled by 1/sqrt(s) (J W_q^-1/2), the
        # solves run on the scaled problem and its dq is scaled back (armik.core.reference)
        stiff = model.stiffness
        self.scale: list[float] | None = (
            None if model.uniform_stiffness else [1.0 / math.sqrt(float(stiff[qi]))
                                                  for qi in qcols])
        self.cols = codegen.compile_columns(
            self.chains, [None if lay is None else (comp, lay)
                          for comp, lay in zip(self.components, self.layouts)],
            None if self.scale is None else dict(zip(qcols, self.scale))).fn
        self.col_group = [0] * self.nc
        for g, cs in enumerate(self.group_cols):
            for c in cs:
                self.col_group[c] = g


def structure(model: Model, lis: tuple[int, ...],
              table: dict[tuple[int, ...], Structure] | None = None) -> Structure:
    """The :class:`Structure` of ``model`` for pins on links ``lis`` (in pin order), from
    ``table`` (a solver's, :class:`armik.core.solver.Solver`) when it has it, else built (and kept
    there)."""
    st = None if table is None else table.get(lis)
    if st is None:
        st = Structure(model, lis)
        if table is not None:
            if len(table) >= _CACHE_SIZE:
                table.clear()  # a memo, not state: many distinct pin sets just rebuild
            table[lis] = st
    return st


class Eval:
    """Forward kinematics and pin residuals at one q."""

    __slots__ = ("E", "Rs", "err2", "ps", "pws", "q", "res")

    def __init__(self, q: list[float], Rs: list[K.R9], ps: list[K.P3], pws: list[K.P3],
                 res: list[K.P3], E: float, err2: list[float]) -> None:
        self.q = q
        self.Rs = Rs
        self.ps = ps
        self.pws = pws
        self.res = res
        self.E = E
        self.err2 = err2


class Problem:
    """Pins bound to a model's structure, from ``structures`` (a solver's table of them; by
    default that of the model's solver, :func:`armik.core.solver.solver_for`)."""

    def __init__(self, model: Model, pins: Sequence[Pin],
                 structures: dict[tuple[int, ...], Structure] | None = None) -> None:
        if not pins:
            raise IKError("IK needs at least one Pin")
        index = model._link_index
        lis = []
        for i, p in enumerate(pins):
            li = index.get(p.link)
            if li is None:
                raise UnknownNameError("link", p.link, model.link_names,
                                       context=f"Pin {i} (model '{model.name}')")
            lis.append(li)
        if structures is None:
            structures = solver_for(model).structures
        st = structure(model, tuple(lis), structures)
        self.st = st
        self.pins = [(li, p.point, p.target, p.weight) for li, p in zip(lis, pins)]
        self.sw = [math.sqrt(p.weight) for p in pins]
        self.caps: list[float] | None = None
        self.model_velocity = model._velocity_list
        # one pin moving three or more columns, in compact order: its first solve is the 3x3
        # m < n form written out in step (what _one does for it, without the bookkeeping)
        self._one_pin = (len(pins) == 1 and st.layouts[0] is not None
                         and st.idx[0] == list(range(st.nc)) and st.nc >= 3)
        # group -> (the columns it was built from, S, columns already removed from S)
        self._normal: dict[int, tuple[list[list[K.P3]], list[float], set[int]]] = {}

    def evaluate(self, q: list[float]) -> Eval:
        """Forward kinematics of the pinned chains at ``q`` and each pin's residual
        ``target - point`` [m], its square [m^2] and the weighted sum ``E`` [m^2]."""
        n = self.st.n_links
        Rs: list[K.R9] = [K.IDENTITY9] * n
        ps: list[K.P3] = [K.ZERO3] * n
        self.st.fk(q, Rs, ps)
        pws: list[K.P3] = []
        res: list[K.P3] = []
        err2: list[float] = []
        E = 0.0
        for li, (x, y, z), (tx, ty, tz), w in self.pins:
            R = Rs[li]
            p = ps[li]
            px = p[0] + R[0] * x + R[1] * y + R[2] * z
            py = p[1] + R[3] * x + R[4] * y + R[5] * z
            pz = p[2] + R[6] * x + R[7] * y + R[8] * z
            ex = tx - px
            ey = ty - py
            ez = tz - pz
            d2 = ex * ex + ey * ey + ez * ez
            pws.append((px, py, pz))
            res.append((ex, ey, ez))
            err2.append(d2)
            E += w * d2
        return Eval(q, Rs, ps, pws, res, E, err2)

    def columns(self, ev: Eval) -> list[list[K.P3]]:
        """Unweighted Jacobian columns per pin (aligned with ``st.idx[k]``)."""
        cols: list[list[K.P3]]
        cols, norms = self.st.cols(ev.q, ev.Rs, ev.ps, ev.pws)
        self._normal = {g: (cols, S, set()) for g, S in enumerate(norms) if S is not None}
        return cols

    # ------------------------------------------------------------------ one linear solve

    def direction(self, cols: list[list[K.P3]], res: list[K.P3], lam: float,
                  locked: set[int] | None, groups: set[int] | None = None,
                  dq: list[float] | None = None) -> list[float]:
        """The damped least-squares dq (per compact column); locked columns stay at 0.

        With ``groups`` (indices into ``st.components``) only those groups are re-solved,
        in place in ``dq``; the other groups' entries are kept."""
        st = self.st
        if dq is None or groups is None or len(self.pins) == 1:
            dq = [0.0] * st.nc
            groups = None
        if len(self.pins) == 1:
            self._one(0, 0, cols, res[0], lam, locked, dq)
            return dq
        for g, comp in enumerate(st.components):
            if groups is not None:
                if g not in groups:
                    continue
                for c in st.group_cols[g]:
                    dq[c] = 0.0
            if len(comp) == 1:
                k = comp[0]
                self._one(g, k, cols, res[k], lam, locked, dq)
            else:
                self._group(g, comp, cols, res, lam, locked, dq)
        return dq

    def _kept(self, g: int, lay: normal_equations.GroupLayout, cols: list[list[K.P3]],
              ccols: list[list[K.P3]], locked: set[int] | None) -> list[float]:
        """Group g's unweighted J J^T without the locked columns: the one the Jacobian code
        formed for ``cols``, downdated by columns locked since, or else built afresh."""
        memo = self._normal.get(g)
        if not locked and memo is not None and memo[0] is cols and not memo[2]:
            return memo[1]  # the step's first solve: as the Jacobian code formed it
        lk = locked or set()
        if memo is not None and memo[0] is cols and memo[2] <= lk:
            S, out = memo[1], memo[2]
            for c in lk - out:
                if c in lay.colpins:
                    normal_equations.downdate(lay, S, ccols, c)
                out.add(c)
            return S
        S = normal_equations.build(lay, ccols, locked)
        self._normal[g] = (cols, S, set(lk))
        return S

    def _one(self, g: int, k: int, cols: list[list[K.P3]], rk: K.P3, lam: float,
             locked: set[int] | None, dq: list[float]) -> None:
        """One pin (group g): a 3x3 solve (m < n form), or the n x n form below three
        columns."""
        w = self.pins[k][3]
        sw = self.sw[k]
        ck = cols[k]
        use = list(zip(self.st.idx[k], ck))
        if locked:
            use = [u for u in use if u[0] not in locked]
        ex, ey, ez = rk
        lay = self.st.layouts[g]
        if len(use) >= 3 and lay is not None:
            a00, a01, a11, a02, a12, a22 = self._kept(g, lay, cols, [ck], locked)
            y0, y1, y2 = solve3(w * a00 + lam, w * a01, w * a02, w * a11 + lam, w * a12,
                                w * a22 + lam, sw * ex, sw * ey, sw * ez)
            y0 *= sw
            y1 *= sw
            y2 *= sw
            for i, (x, y, z) in use:
                dq[i] += x * y0 + y * y1 + z * y2
            return
        n = len(use)
        if n == 0:
            return
        A = [[w * (use[r][1][0] * use[c][1][0] + use[r][1][1] * use[c][1][1]
                   + use[r][1][2] * use[c][1][2]) + (lam if r == c else 0.0)
              for c in range(n)] for r in range(n)]
        rhs = [w * (c[0] * ex + c[1] * ey + c[2] * ez) for _i, c in use]
        for (i, _c), v in zip(use, solve_spd(A, rhs)):
            dq[i] += v

    def _group(self, g: int, comp: list[int], cols: list[list[K.P3]], res: list[K.P3],
               lam: float, locked: set[int] | None, dq: list[float]) -> None:
        """Pins that share columns, solved together: the m x m form ``J^T (J J^T + lam I)^-1 e``
        when the group has fewer rows than columns, else the n x n form
        ``(J^T J + lam I)^-1 J^T e`` (rows and errors scaled by sqrt(weight)). Up to four pins:
        plain floats, and a re-solve with more columns locked downdates the kept J J^T; more
        pins: numpy."""
        st = self.st
        gcols = st.group_cols[g]
        cset = [c for c in gcols if c not in locked] if locked else gcols
        if not cset:
            return
        lay = st.layouts[g]
        if lay is not None and lay.m <= len(cset):
            ccols = [cols[k] for k in comp]
            sws = [self.sw[k] for k in comp]
            normal_equations.solve(lay, self._kept(g, lay, cols, ccols, locked),
                                   normal_equations.entry_weights(lay, sws), lam, ccols,
                                   [st.idx[k] for k in comp], sws, [res[k] for k in comp],
                                   locked, dq)
            return
        pos = {c: i for i, c in enumerate(cset)}
        n = len(cset)
        rows = []
        ew: list[float] = []
        for k in comp:
            sw = self.sw[k]
            r0, r1, r2 = [0.0] * n, [0.0] * n, [0.0] * n
            for i, (x, y, z) in zip(st.idx[k], cols[k]):
                j = pos.get(i)
                if j is not None:
                    r0[j] = sw * x
                    r1[j] = sw * y
                    r2[j] = sw * z
            rows += [r0, r1, r2]
            ex, ey, ez = res[k]
            ew += [sw * ex, sw * ey, sw * ez]
        J = np.array(rows)
        m = len(rows)
        if m <= n:
            A = J @ J.T
            A.flat[:: m + 1] += lam
            out = (np.linalg.solve(A, np.array(ew)) @ J).tolist()
        else:
            A = J.T @ J
            A.flat[:: n + 1] += lam
            out = np.linalg.solve(A, np.array(ew) @ J).tolist()
        for c, v in zip(cset, out):
            dq[c] += v

    # ------------------------------------------------------------------ a limited step

    def set_speed_caps(self, dt: float) -> None:
        """Also cap each |dq_i| at ``velocity_i * dt`` (the model's velocity limits, [s])."""
        self.caps = speed_caps(self.model_velocity, self.st.qcols, dt)

    def _unscaled(self, dq: list[float]) -> list[float]:
        """The step in q from the step of the stiffness-scaled problem (``W_q^-1/2 dq``)."""
        sc = self.st.scale
        return dq if sc is None else [v * f for v, f in zip(dq, sc)]

    def _clamp(self, dq: list[float], max_step: float) -> list[float]:
        return clamp_step(dq, max_step, self.caps)

    def step(self, ev: Eval, cols: list[list[K.P3]], lam: float, max_step: float) -> list[float]:
        """The next q (a new list) from ``ev``: damped direction, step clamp, active-set limits."""
        st = self.st
        q = ev.q
        memo = self._normal.get(0) if self._one_pin else None
        if memo is not None and memo[0] is cols and not memo[2]:  # J J^T as generated
            a00, a01, a11, a02, a12, a22 = memo[1]
            w = self.pins[0][3]
            sw = self.sw[0]
            ex, ey, ez = ev.res[0]
            y0, y1, y2 = solve3(w * a00 + lam, w * a01, w * a02, w * a11 + lam, w * a12,
                                w * a22 + lam, sw * ex, sw * ey, sw * ez)
            y0 *= sw
            y1 *= sw
            y2 *= sw
            raw = [0.0 + (x * y0 + y * y1 + z * y2) for x, y, z in cols[0]]
        else:
            raw = self.direction(cols, ev.res, lam, None)
        qn, hits = self._apply(q, self._clamp(self._unscaled(raw), max_step))
        if hits:
            qn = self._limited(ev, cols, lam, max_step, raw, hits)
        for b, blo, bhi in st.balls:
            x, y, z = qn[b], qn[b + 1], qn[b + 2]
            t = math.sqrt(x * x + y * y + z * z)
            if t > math.pi:
                # the same rotation by the shorter vector, if the limits allow it
                s = 1.0 - TWO_PI / t
                short = (x * s, y * s, z * s)
                if all(blo[k] <= short[k] <= bhi[k] for k in range(3)):
                    qn[b], qn[b + 1], qn[b + 2] = short
        return qn

    def _limited(self, ev: Eval, cols: list[list[K.P3]], lam: float, max_step: float,
                 raw: list[float], hits: list[tuple[int, float]]) -> list[float]:
        """Active-set step: lock the entries ``hits`` (column, move to the limit it crossed)
        at that limit and re-solve the rest (only the groups of pins those entries belong to,
        whose kept J J^T is downdated); repeat while the new step crosses more limits (at most
        four re-solves, then clip). ``raw`` is the unclamped direction."""
        st = self.st
        q = ev.q
        res = list(ev.res)
        locked: set[int] = set()
        fixed: dict[int, float] = {}
        qn = q
        for _attempt in range(4):
            groups = set()
            for c, move in hits:
                fixed[c] = move
                locked.add(c)
                groups.add(st.col_group[c])
                mv = move if st.scale is None else move / st.scale[c]  # the scaled column's
                for k, j in st.col_pins[c]:
                    x, y, z = cols[k][j]
                    ex, ey, ez = res[k]
                    res[k] = (ex - x * mv, ey - y * mv, ez - z * mv)
            raw = self.direction(cols, res, lam, locked, groups, raw[:])
            qn, hits = self._apply(q, self._clamp(self._unscaled(raw), max_step), fixed)
            if not hits:
                break
        return qn

    def _apply(self, q: list[float], dq: list[float], fixed: dict[int, float] | None = None
               ) -> tuple[list[float], list[tuple[int, float]]]:
        """``q + dq`` (a new list) with continuous joints wrapped and the columns in ``fixed``
        moved by their fixed amount, and the (column, move to the limit) of every entry the
        step takes past a limit; those entries are clipped to it (the last round of the
        active set keeps them)."""
        qn = q[:]
        hits: list[tuple[int, float]] = []
        fmod = math.fmod
        for c, qi, lo, hi, wr, base in self.st.colinfo:
            if fixed and c in fixed:
                v = q[qi] + fixed[c]
                qn[qi] = lo if v < lo else hi if v > hi else v
                continue
            v = q[qi] + dq[c]
            if wr:  # limits.wrap_angle, inlined (the hot loop of every step)
                v = base + fmod(v - base, TWO_PI)
                if v < base:
                    v += TWO_PI
            elif v < lo or v > hi:
                hits.append((c, (lo if v < lo else hi) - q[qi]))
                v = lo if v < lo else hi
            qn[qi] = v
        return qn, hits
