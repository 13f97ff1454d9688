"""The fast path for task mixes (Pin, Orient, Aim, Posture): plain floats, the reference's step.

:mod:`armik.core.reference` defines FK, every task's error and Jacobian and the damped
least-squares step with its active set; :class:`armik.core.taskproblem.TaskProblem` runs that
definition in numpy. This module computes the same numbers with the generated forward kinematics
(:mod:`armik.core.codegen`) and per-column float arithmetic. A mix without a Posture on
revolute and prismatic chains solves its step in code generated for its plan
(:mod:`armik.core.taskgen`: rows, normal equations and Cholesky written out, full pose 25-30 %
faster than the numpy products); any other mix in numpy products and the written-out Cholesky of
:mod:`armik.core.linsolve` (up to ``FULL_MAX`` unknowns in the smaller form; numpy's solve
beyond). Tests hold both equal to the reference to 1e-12 on hypothesis-generated trees and task
mixes (tests/core/test_fast_tasks_vs_reference.py).

Only the built-in task types on joint kinds listed in :data:`KINDS` (every movable kind,
the free root included) take this path;
:func:`supports` says whether a mix does (anything else runs on the reference).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armik.core import codegen, taskgen
from armik.core import kernel as K
from armik.core.limits import TWO_PI, clamp_step, speed_caps
from armik.core.linsolve import FULL_MAX, solve_spd_full
from armik.core.pins import Pin
from armik.core.so3 import jr_inv9, log9
from armik.core.solver import solver_for
from armik.core.taskgen import aim_gain
from armik.core.tasks import Aim, Orient, Posture
from armik.core.tree import Model
from armik.errors import IKError, UnknownNameError

F64 = NDArray[np.float64]

KINDS = frozenset((K.K_REVOLUTE, K.K_PRISMATIC, K.K_BALL, K.K_FREE))  # with a float case
_TYPES = (Pin, Orient, Aim, Posture)
_CACHE_SIZE = 256  # plans a solver keeps per model


def supports(model: Model, tasks: Sequence[object]) -> bool:
    """True when every task is a Pin, Orient, Aim or Posture (exactly those types) and every
    movable joint of the model has a float case here."""
    if not tasks or not all(type(t) in _TYPES for t in tasks):
        return False
    return all(r[0] in KINDS for chain in model._anc_movable for r in chain)


# ---------------------------------------------------------------------------- the plan

class Plan:
    """What a mix of tasks on given links needs, computed once per model and (kind, link)
    tuple: the generated FK of the links involved, the compact columns (the q entries the tasks
    move), per link its chain as (kind, child, qi, axis code, axis, compact column)."""

    __slots__ = ("balls", "chains", "colinfo", "direction", "fk", "key", "masked", "n_links",
                 "nc", "qcols", "r_array", "rows", "scaled")

    def __init__(self, model: Model, key: tuple[tuple[int, int], ...]) -> None:
        lis = sorted({li for _k, li in key if li >= 0})
        every = any(li < 0 for _k, li in key)  # a posture: every q entry
        qcols = list(range(model.dof)) if every else sorted(
            {c for li in lis for c in model._cols[li]})
        where = {qi: c for c, qi in enumerate(qcols)}
        self.qcols = qcols
        self.nc = len(qcols)
        recs = model.subset_records(lis)
        self.fk = (model._fk_all if len(recs) == len(model._recs) else
                   codegen.compile_fk(recs)).fn
        self.n_links = len(model.links)
        # per link: (kind, child, qi, axis code, axis, compact column, parent, origin rotation)
        self.chains: dict[int, list[tuple[int, int, int, int, float, float, float, int, int,
                                          K.R9 | None]]] = {
            li: [(r[0], r[2], r[3], r[8], r[9], r[10], r[11], where[r[3]], r[1], r[7])
                 for r in model._anc_movable[li]] for li in lis}
        lo, hi, wr = model._lower_list, model._upper_list, model._wraps_list
        self.colinfo = [(c, qi, lo[qi], hi[qi], wr[qi], 0.5 * (lo[qi] + hi[qi]) - math.pi)
                        for c, qi in enumerate(qcols)]
        # the rotation vectors (a ball's, a free joint's last three entries) a step shortens
        self.balls = [r[3] + (3 if r[0] == K.K_FREE else 0) for r in model._recs
                      if r[0] in (K.K_BALL, K.K_FREE) and r[3] in where]
        stiff = model.stiffness
        self.r_array = 1.0 / np.sqrt(stiff[qcols])
        self.scaled = not model.uniform_stiffness
        # a step's solves as generated code (armik.core.taskgen), where it applies: the first,
        # and the active set's re-solves with columns locked (in the n x n form, and in the
        # m x m one while more than m columns are free)
        r = self.r_array.tolist() if self.scaled else None
        self.rows = sum(taskgen.ROWS[k] for k, _li in key if k != _POSTURE)
        self.direction = None if every else taskgen.compile_direction(self.chains, key,
                                                                      self.nc, r)
        self.key = key
        self.masked: list[Any] = [None, None]  # compiled on a first limit hit (resolver)


    def resolver(self, free: int) -> Any:
        """The generated re-solve with columns locked for ``free`` columns left: the m x m form
        while more than m are free, else the n x n one (compiled on first use)."""
        small = self.rows < free
        fn = self.masked[small]
        if fn is None:
            r = self.r_array.tolist() if self.scaled else None
            fn = self.masked[small] = taskgen.compile_direction(self.chains, self.key, self.nc,
                                                                r, True, small)
        return fn


def plan(model: Model, key: tuple[tuple[int, int], ...],
         table: dict[tuple[tuple[int, int], ...], Plan] | None = None) -> Plan:
    """The :class:`Plan` of ``model`` for tasks of (kind, link index) ``key``, from ``table``
    (a solver's, :class:`armik.core.solver.Solver`) when it has it, else built (and kept there)."""
    p = None if table is None else table.get(key)
    if p is None:
        p = Plan(model, key)
        if table is not None:
            if len(table) >= _CACHE_SIZE:
                table.clear()
            table[key] = p
    return p


# ---------------------------------------------------------------------------- evaluation

_PIN, _ORIENT, _AIM, _POSTURE = 0, 1, 2, 3


class FastEval:
    """FK, task errors and their intermediate values at one q (plain floats)."""

    __slots__ = ("E", "E_targets", "J", "Rs", "e", "err2", "extra", "ps", "q")

    def __init__(self, q: list[float], Rs: list[K.R9], ps: list[K.P3], e: list[float],
                 extra: list[Any], E: float, E_targets: float, err2: list[float]) -> None:
        self.q = q
        self.Rs = Rs
        self.ps = ps
        self.e = e  # stacked errors, each task's rows times sqrt(weight)
        self.extra = extra  # per task: what its Jacobian rows need (point, error, axis)
        self.E = E
        self.E_targets = E_targets
        self.err2 = err2
        self.J: F64 | None = None


class FastTaskProblem:
    """Tasks bound to a model's :class:`Plan` (from ``plans``, a solver's table; by default that
    of the model's solver); the interface of
    :class:`armik.core.taskproblem.TaskProblem` (``evaluate``, ``columns``, ``step``)."""

    def __init__(self, model: Model, tasks: Sequence[object],
                 plans: dict[tuple[tuple[int, int], ...], Plan] | None = None) -> None:
        index = model._link_index
        specs: list[tuple[Any, ...]] = []
        key: list[tuple[int, int]] = []
        t: Any
        for i, t in enumerate(tasks):
            tp = type(t)
            if tp is Posture:
                if t.reference.shape[0] != model.dof:
                    raise IKError(f"Posture reference has {t.reference.shape[0]} entries, "
                                  f"model '{model.name}' needs {model.dof}")
                key.append((_POSTURE, -1))
                specs.append((_POSTURE, -1, 1.0, t.reference.tolist(),
                              np.sqrt(t.weights).tolist()))
                continue
            li = index.get(t.link)
            if li is None:
                raise UnknownNameError("link", t.link, model.link_names,
                                       context=f"{tp.__name__} {i} (model '{model.name}')")
            w = float(t.weight)
            if tp is Pin:
                key.append((_PIN, li))
                specs.append((_PIN, li, w, t.point, t.target))
            elif tp is Orient:
                key.append((_ORIENT, li))
                specs.append((_ORIENT, li, w, tuple(float(v) for v in t.rotation.ravel())))
            else:
                b1, b2 = t._b
                key.append((_AIM, li))
                specs.append((_AIM, li, w, t.axis, t.direction,
                              tuple(float(v) for v in b1), tuple(float(v) for v in b2)))
        self.model = model
        self.tasks = list(tasks)
        self.hard = [type(t) is not Posture for t in tasks]
        self.specs = specs
        self.sw = [math.sqrt(s[2]) for s in specs]
        if plans is None:
            plans = solver_for(model).plans
        self.plan = plan(model, tuple(key), plans)
        self.dense = any(s[0] == _POSTURE for s in specs)
        self.caps: list[float] | None = None
        self.wraps = model._wraps_list

    def evaluate(self, q: list[float]) -> FastEval:
        """Forward kinematics at ``q`` and every task's error (as the reference computes it)."""
        pl = self.plan
        n = pl.n_links
        Rs: list[K.R9] = [K.IDENTITY9] * n
        ps: list[K.P3] = [K.ZERO3] * n
        pl.fk(q, Rs, ps)
        e: list[float] = []
        extra: list[Any] = []
        err2: list[float] = []
        E_t = 0.0
        for spec, sw in zip(self.specs, self.sw):
            kind, li = spec[0], spec[1]
            if kind == _POSTURE:
                ref, sws = spec[3], spec[4]
                wraps = self.wraps
                for k, (rk, qk, s) in enumerate(zip(ref, q, sws)):
                    d = rk - qk
                    if wraps[k]:
                        d = (d + math.pi) % TWO_PI - math.pi
                    e.append(s * d)
                extra.append(None)
                continue
            R = Rs[li]
            if kind == _PIN:
                x, y, z = spec[3]
                p = ps[li]
                pw = (p[0] + R[0] * x + R[1] * y + R[2] * z,
                      p[1] + R[3] * x + R[4] * y + R[5] * z,
                      p[2] + R[6] * x + R[7] * y + R[8] * z)
                tx, ty, tz = spec[4]
                r3: tuple[float, ...] = (tx - pw[0], ty - pw[1], tz - pw[2])
                extra.append(pw)
            elif kind == _ORIENT:
                t0, t1, t2, t3, t4, t5, t6, t7, t8 = spec[3]
                q0, q1, q2, q3, q4, q5, q6, q7, q8 = R
                # log(R_target R^T)
                r3 = log9((t0 * q0 + t1 * q1 + t2 * q2, t0 * q3 + t1 * q4 + t2 * q5,
                           t0 * q6 + t1 * q7 + t2 * q8, t3 * q0 + t4 * q1 + t5 * q2,
                           t3 * q3 + t4 * q4 + t5 * q5, t3 * q6 + t4 * q7 + t5 * q8,
                           t6 * q0 + t7 * q1 + t8 * q2, t6 * q3 + t7 * q4 + t8 * q5,
                           t6 * q6 + t7 * q7 + t8 * q8))
                extra.append(r3)
            else:
                ax, ay, az = spec[3]
                d = spec[4]
                b1, b2 = spec[5], spec[6]
                u = (R[0] * ax + R[1] * ay + R[2] * az, R[3] * ax + R[4] * ay + R[5] * az,
                     R[6] * ax + R[7] * ay + R[8] * az)
                dx, dy, dz = d
                wx, wy, wz = u[1] * dz - u[2] * dy, u[2] * dx - u[0] * dz, u[0] * dy - u[1] * dx
                s = math.sqrt(wx * wx + wy * wy + wz * wz)
                th = math.atan2(s, u[0] * dx + u[1] * dy + u[2] * dz)
                if s < 1e-12:
                    phi = (th * b1[0], th * b1[1], th * b1[2])
                else:
                    f = th / s
                    phi = (f * wx, f * wy, f * wz)
                r3 = (b1[0] * phi[0] + b1[1] * phi[1] + b1[2] * phi[2],
                      b2[0] * phi[0] + b2[1] * phi[1] + b2[2] * phi[2])
                extra.append(u)
            s2 = 0.0
            for v in r3:
                s2 += v * v
                e.append(sw * v)
            err2.append(s2)
            E_t += spec[2] * s2
        E = sum(map(float.__mul__, e, e))
        return FastEval(q, Rs, ps, e, extra, E, E_t, err2)

    def columns(self, ev: FastEval) -> F64 | None:
        """What :meth:`step` takes: the stacked Jacobian (:meth:`jacobian`), or None when the
        plan's generated direction forms it in the step itself."""
        return None if self.plan.direction is not None else self.jacobian(ev)

    def _gains(self, ev: FastEval) -> list[Any]:
        """Per task what the generated direction needs: a Pin's world point, the gain G of an
        Orient (``J_r^-1`` of its error) or an Aim (2x3), flattened."""
        out: list[Any] = []
        for spec, ex in zip(self.specs, ev.extra):
            kind = spec[0]
            if kind == _PIN:
                out.append(ex)
            elif kind == _ORIENT:
                out.append(jr_inv9(*ex))
            else:
                g1, g2 = aim_gain(ex, spec[4], spec[5], spec[6])
                out.append(g1 + g2)
        return out

    def jacobian(self, ev: FastEval) -> F64:
        """The stacked Jacobian (rows times sqrt(weight)) over the plan's compact columns."""
        if ev.J is not None:
            return ev.J
        pl = self.plan
        nc = pl.nc
        q, Rs, ps = ev.q, ev.Rs, ev.ps
        rows: list[list[float]] = []
        ang_cache: dict[int, list[tuple[int, int, K.P3, K.P3 | None]]] = {}
        balls: dict[int, K.R9] = {}  # child link -> R_world_child J_r(phi), shared by links
        post: list[tuple[int, list[float]]] = []
        for spec, sw, ex in zip(self.specs, self.sw, ev.extra):
            kind, li = spec[0], spec[1]
            if kind == _POSTURE:
                post.append((len(rows), spec[4]))
                rows.extend([] for _ in range(len(pl.qcols)))
                continue
            axes = ang_cache.get(li)
            if axes is None:
                axes = ang_cache[li] = self._axes(li, q, Rs, ps, balls)
            if kind == _PIN:
                wx, wy, wz = ex
                r0, r1, r2 = [0.0] * nc, [0.0] * nc, [0.0] * nc
                for c, kd, a, o in axes:
                    if kd == K.K_PRISMATIC:
                        r0[c], r1[c], r2[c] = sw * a[0], sw * a[1], sw * a[2]
                        continue
                    dx, dy, dz = wx - o[0], wy - o[1], wz - o[2]  # type: ignore[index]
                    a0, a1, a2 = a
                    r0[c] = sw * (a1 * dz - a2 * dy)
                    r1[c] = sw * (a2 * dx - a0 * dz)
                    r2[c] = sw * (a0 * dy - a1 * dx)
                rows += (r0, r1, r2)
                continue
            if kind == _ORIENT:
                G = jr_inv9(*ex)
                g00, g01, g02, g10, g11, g12, g20, g21, g22 = G
                r0, r1, r2 = [0.0] * nc, [0.0] * nc, [0.0] * nc
                for c, kd, a, _o in axes:  # the rows sqrt(w) G J_w, one pass over the columns
                    if kd != K.K_PRISMATIC:
                        a0, a1, a2 = a
                        r0[c] = sw * (g00 * a0 + g01 * a1 + g02 * a2)
                        r1[c] = sw * (g10 * a0 + g11 * a1 + g12 * a2)
                        r2[c] = sw * (g20 * a0 + g21 * a1 + g22 * a2)
                rows += (r0, r1, r2)
                continue
            (g00, g01, g02), (g10, g11, g12) = aim_gain(ex, spec[4], spec[5], spec[6])
            r0, r1 = [0.0] * nc, [0.0] * nc
            for c, kd, a, _o in axes:
                if kd != K.K_PRISMATIC:
                    a0, a1, a2 = a
                    r0[c] = sw * (g00 * a0 + g01 * a1 + g02 * a2)
                    r1[c] = sw * (g10 * a0 + g11 * a1 + g12 * a2)
            rows += (r0, r1)
        if not self.dense:
            ev.J = np.array(rows)
            return ev.J
        J = np.zeros((len(rows), nc))
        for i, row in enumerate(rows):
            if row:
                J[i] = row
        for start, sws in post:
            J[np.arange(start, start + nc), np.arange(nc)] = sws
        ev.J = J
        return J

    def _axes(self, li: int, q: list[float], Rs: list[K.R9], ps: list[K.P3],
              balls: dict[int, K.R9]) -> list[tuple[int, int, K.P3, K.P3 | None]]:
        """Per movable joint column above link ``li``: (compact column, kind, world axis
        (angular velocity per unit rate, or the slide direction), the joint's world origin)."""
        out: list[tuple[int, int, K.P3, K.P3 | None]] = []
        for kind, child, qi, axc, ax, ay, az, c, par, O in self.plan.chains[li]:
            R = Rs[child]
            if kind == K.K_REVOLUTE:
                if axc == 2:
                    a = (R[2] * az, R[5] * az, R[8] * az)
                elif axc == 1:
                    a = (R[1] * ay, R[4] * ay, R[7] * ay)
                elif axc == 0:
                    a = (R[0] * ax, R[3] * ax, R[6] * ax)
                else:
                    a = (R[0] * ax + R[1] * ay + R[2] * az, R[3] * ax + R[4] * ay + R[5] * az,
                         R[6] * ax + R[7] * ay + R[8] * az)
                out.append((c, kind, a, ps[child]))
            elif kind == K.K_PRISMATIC:
                out.append((c, kind, (R[0] * ax + R[1] * ay + R[2] * az,
                                      R[3] * ax + R[4] * ay + R[5] * az,
                                      R[6] * ax + R[7] * ay + R[8] * az), None))
            elif kind == K.K_BALL:
                W = balls.get(child)
                if W is None:
                    W = balls[child] = K.mul9(R, K.right_jacobian9(q[qi], q[qi + 1], q[qi + 2]))
                o = ps[child]
                for k in range(3):
                    out.append((c + k, kind, (W[k], W[3 + k], W[6 + k]), o))
            elif kind == K.K_FREE:
                # the translation slides along the joint frame's axes (R_parent O); the
                # rotation vector turns like a ball's, about the child's origin
                Rj = Rs[par] if O is None else K.mul9(Rs[par], O)
                for k in range(3):
                    out.append((c + k, K.K_PRISMATIC, (Rj[k], Rj[3 + k], Rj[6 + k]), None))
                W = balls.get(child)
                if W is None:
                    W = balls[child] = K.mul9(R, K.right_jacobian9(q[qi + 3], q[qi + 4],
                                                                    q[qi + 5]))
                o = ps[child]
                for k in range(3):
                    out.append((c + 3 + k, K.K_BALL, (W[k], W[3 + k], W[6 + k]), o))
            else:  # supports() keeps other kinds on the reference
                raise IKError(f"joint kind {kind} has no fast-path case")
        return out

    # ------------------------------------------------------------------ the step

    def set_speed_caps(self, dt: float) -> None:
        """Also cap each |dq_i| at ``velocity_i * dt`` (the model's velocity limits, [s])."""
        self.caps = speed_caps(self.model._velocity_list, self.plan.qcols, dt)

    def _direction(self, J: F64, e: F64, lam: float, free: list[int] | None) -> list[float]:
        """:func:`armik.core.reference.direction` over the compact ``free`` columns (None: all
        of them), in numpy: at this size one LAPACK call beats plain-float loops."""
        pl = self.plan
        if free is None:
            free = list(range(pl.nc))
            Jt = J if not pl.scaled else J * pl.r_array
            rf = pl.r_array if pl.scaled else None
        else:
            dq = [0.0] * pl.nc
            if not free:
                return dq
            Jt = J[:, free]
            rf = pl.r_array[free] if pl.scaled else None
            if rf is not None:
                Jt = Jt * rf
        m, n = Jt.shape
        k = m if m < n else n
        A = Jt @ Jt.T if m < n else Jt.T @ Jt
        b = e if m < n else e @ Jt
        if k <= FULL_MAX:
            a = A.ravel().tolist()
            for i in range(0, k * k, k + 1):
                a[i] += lam
            y = np.array(solve_spd_full(a, b.tolist()))
        else:
            A.flat[:: k + 1] += lam
            y = np.linalg.solve(A, b)
        out = y @ Jt if m < n else y
        if rf is not None:
            out = out * rf
        if len(free) == pl.nc:
            return out.tolist()  # type: ignore[no-any-return]
        for c, v in zip(free, out.tolist()):
            dq[c] = v
        return dq

    def _clamp(self, dq: list[float], max_step: float) -> list[float]:
        return clamp_step(dq, max_step, self.caps)

    def step(self, ev: FastEval, J: F64 | None, lam: float, max_step: float) -> list[float]:
        """The next q (a new list) from ``ev``: :func:`armik.core.reference.step` (damped
        direction, step clamp, the limits as an active set, wraps, ball shortening). ``J`` is
        what :meth:`columns` gave: None for the plan's generated first solve."""
        pl = self.plan
        q = ev.q
        info = pl.colinfo
        rows: list[list[float]] = []
        fused = J is None and pl.direction is not None
        if fused:
            gains = self._gains(ev)
            raw, rows = pl.direction(ev.Rs, ev.ps, gains, self.sw, ev.e, lam)  # type: ignore[misc]
        else:
            J = self.jacobian(ev) if J is None else J
            raw = self._direction(J, np.array(ev.e), lam, None)
        dq = self._clamp(raw, max_step)
        fixed: dict[int, float] = {}
        res: Any = None
        for _round in range(4):
            hit = [(c, lo, hi) for c, qi, lo, hi, wr, _b in info
                   if not wr and c not in fixed and not lo <= q[qi] + dq[c] <= hi]
            if not hit:
                break
            if res is None:
                res = ev.e[:] if fused else np.array(ev.e)
            for c, lo, hi in hit:
                qi = pl.qcols[c]
                f = fixed[c] = (lo if q[qi] + dq[c] < lo else hi) - q[qi]
                if fused:
                    for i, row in enumerate(rows):
                        res[i] -= row[c] * f
                else:
                    res = res - J[:, c] * f  # type: ignore[index]
            if fused:
                keep = [0.0 if c in fixed else 1.0 for c in range(pl.nc)]
                solve = pl.resolver(pl.nc - len(fixed))
                raw = solve(ev.Rs, ev.ps, gains, self.sw, res, lam, keep)[0]
            else:
                raw = self._direction(J, res, lam,  # type: ignore[arg-type]
                                      [c for c in range(pl.nc) if c not in fixed])
            dq = self._clamp(raw, max_step)
        qn = q[:]
        for c, qi, lo, hi, wr, base in info:
            v = q[qi] + fixed.get(c, dq[c]) if fixed else q[qi] + dq[c]
            if wr:
                v = base + math.fmod(v - base, TWO_PI)
                v += TWO_PI if v < base else 0.0
            else:
                v = lo if v < lo else hi if v > hi else v
            qn[qi] = v
        if pl.balls:
            lo_l, hi_l = self.model._lower_list, self.model._upper_list
            for b in pl.balls:
                x, y, z = qn[b], qn[b + 1], qn[b + 2]
                t = math.sqrt(x * x + y * y + z * z)
                if t > math.pi:
                    s = 1.0 - TWO_PI / t
                    short = (x * s, y * s, z * s)
                    if all(lo_l[b + k] <= short[k] <= hi_l[b + k] for k in range(3)):
                        qn[b], qn[b + 1], qn[b + 2] = short
        return qn
