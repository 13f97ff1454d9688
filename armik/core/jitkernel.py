"""The IK solve compiled with numba: forward kinematics, task errors and Jacobians, the damped
step with its active set, and the solve's Levenberg-Marquardt loop, as machine code.

Imported only by :mod:`armik.core.jit` when it decides to use compiled code (never at
``import armik``: importing numba takes ~0.4 s and loading the cached machine code ~0.3-1 s).
Every function computes what :mod:`armik.core.reference` defines, in the same order of
operations where it matters (the active set's rounds, the columns' order), on flat arrays:

model (one per Solver): ``jkind, jpar, jqi`` (per joint: kind code of
:mod:`armik.core.kernel`, parent link, first q entry), ``jt`` (origin translation, (nj, 3)),
``jrot`` (origin rotation, (nj, 3, 3)), ``jax`` (unit axis, (nj, 3)); link ``c > 0`` is the child
of joint ``c - 1`` (links are the root, then each joint's child in joint order).

tasks (one per task mix): ``tkind`` (T_PIN, T_ORIENT, T_AIM, T_POSTURE), ``tlink``, ``trow``
(first row), ``tw`` (weight), ``tsw`` (its square root), ``tvec`` (a pin's point in the link
frame [m], an aim's axis), ``ttarget`` (a pin's world target [m], an aim's direction), ``trot``
(an orient's target rotation; an aim's two basis vectors in rows 0-1), ``tref``/``tpsw`` (a
posture's reference q and sqrt of its per-entry weights, (nt, dof)).

columns: ``qcols`` (compact column -> q entry, ascending), ``where`` (q entry -> compact column
or -1), and per compact column ``lo, hi, wraps, r`` (limits, wrapping, 1/sqrt(stiffness)),
``caps`` (speed caps [rad or m], inf for none); ``balls``: the compact column of the first
entry of every rotation vector a step may shorten.

Compiled with ``cache=True`` (numba writes the machine code next to this file in __pycache__,
or where NUMBA_CACHE_DIR says; a second process loads it instead of compiling).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from armik.core import kernel as _kernel
from armik.core import so3 as _so3
from armik.core.kernel import K_BALL, K_FREE, K_PRISMATIC, K_REVOLUTE

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
B1 = NDArray[Any]  # 0/1 flags: bool, or int64 in the packed arrays


T_PIN, T_ORIENT, T_AIM, T_POSTURE = 0, 1, 2, 3
TWO_PI = 2.0 * math.pi
PI = math.pi

# the solve loop's schedule (armik.core.ik: _MU_*, _WINDOW, _ATTEMPT_ITERATIONS, _SLOW)
MU_START, MU_MIN, MU_DOWN, MU_UP = 0.1, 0.1, 0.25, 8.0
WINDOW, ATTEMPT_ITERATIONS, SLOW = 6, 20, 0.5

# attempt's outcomes
CONVERGED, SPENT, STALLED, RESTART = 0, 1, 2, 3

_F = TypeVar("_F", bound=Callable[..., Any])


def _jit(fn: _F) -> _F:
    """Compile with numba (nopython) with the on-disk cache; no bounds checks, float division by
    zero gives inf/nan as numpy does (the callers never divide by zero)."""
    return cast(_F, numba.njit(cache=True, nogil=True, error_model="numpy",
                               boundscheck=False)(fn))


# The scalar helpers of the float path, compiled as they are (one definition each).
_ab = _jit(_kernel._ab)  # (sin t / t, (1 - cos t) / t^2) for t2 = t^2
_c = _jit(_kernel._c)  # (t - sin t) / t^3 for t2 = t^2
_quat9 = _jit(_so3.quat9)  # Shepperd's quaternion of nine floats
_rotvec3 = _jit(_so3.rotvec3)  # a unit quaternion's principal rotation vector


@_jit
def _exp(x: float, y: float, z: float, M: F64) -> None:
    """M <- exp([x, y, z]x) (Rodrigues)."""
    a, b = _ab(x * x + y * y + z * z)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    M[0, 0] = 1.0 - b * (yy + zz)
    M[0, 1] = b * xy - a * z
    M[0, 2] = b * xz + a * y
    M[1, 0] = b * xy + a * z
    M[1, 1] = 1.0 - b * (xx + zz)
    M[1, 2] = b * yz - a * x
    M[2, 0] = b * xz - a * y
    M[2, 1] = b * yz + a * x
    M[2, 2] = 1.0 - b * (xx + yy)


@_jit
def _jr(x: float, y: float, z: float, M: F64) -> None:
    """M <- J_r(phi), the SO(3) right Jacobian (kernel.right_jacobian9)."""
    t2 = x * x + y * y + z * z
    _s, a = _ab(t2)
    b = _c(t2)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    M[0, 0] = 1.0 - b * (yy + zz)
    M[0, 1] = a * z + b * xy
    M[0, 2] = -a * y + b * xz
    M[1, 0] = -a * z + b * xy
    M[1, 1] = 1.0 - b * (xx + zz)
    M[1, 2] = a * x + b * yz
    M[2, 0] = a * y + b * xz
    M[2, 1] = -a * x + b * yz
    M[2, 2] = 1.0 - b * (xx + yy)


@_jit
def _mul3(A: F64, B: F64, C: F64) -> None:
    """C <- A @ B (3x3)."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@_jit
def forward(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64, q: F64, R: F64,
            p: F64) -> None:
    """R[link], p[link] <- world rotation and origin of every link (the root's: I, 0)."""
    M = np.empty((3, 3))
    Rj = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            R[0, i, k] = 1.0 if i == k else 0.0
        p[0, i] = 0.0
    for j in range(jkind.shape[0]):
        a = jpar[j]
        c = j + 1
        for i in range(3):
            p[c, i] = (p[a, i] + R[a, i, 0] * jt[j, 0] + R[a, i, 1] * jt[j, 1]
                       + R[a, i, 2] * jt[j, 2])
        _mul3(R[a], jrot[j], Rj)
        k = jkind[j]
        qi = jqi[j]
        if k == K_REVOLUTE:
            th = q[qi]
            _exp(jax[j, 0] * th, jax[j, 1] * th, jax[j, 2] * th, M)
            _mul3(Rj, M, R[c])
        elif k == K_BALL:
            _exp(q[qi], q[qi + 1], q[qi + 2], M)
            _mul3(Rj, M, R[c])
        elif k == K_FREE:
            for i in range(3):
                p[c, i] += Rj[i, 0] * q[qi] + Rj[i, 1] * q[qi + 1] + Rj[i, 2] * q[qi + 2]
            _exp(q[qi + 3], q[qi + 4], q[qi + 5], M)
            _mul3(Rj, M, R[c])
        else:
            if k == K_PRISMATIC:
                d = q[qi]
                for i in range(3):
                    p[c, i] += d * (Rj[i, 0] * jax[j, 0] + Rj[i, 1] * jax[j, 1]
                                    + Rj[i, 2] * jax[j, 2])
            for i in range(3):
                for m in range(3):
                    R[c, i, m] = Rj[i, m]


@_jit
def _log(M: F64, out: F64) -> None:
    """Write the principal rotation vector of M into out (so3.log9)."""
    w, x, y, z = _quat9(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2],
                        M[2, 0], M[2, 1], M[2, 2])
    out[0], out[1], out[2] = _rotvec3(w, x, y, z)


@_jit
def evaluate(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64,
             tkind: I64, tlink: I64, trow: I64, tw: F64, tsw: F64, tvec: F64, ttarget: F64,
             trot: F64, tref: F64, tpsw: F64, wrapq: B1,
             q: F64, R: F64, p: F64, e: F64, err2: F64) -> tuple[float, float, float]:
    """FK at q, the stacked errors e (each task's rows times sqrt(weight)) and each target
    task's squared residual err2 [m^2 or rad^2] (0 for a posture). Returns (E, E_targets,
    max err2): E = sum w |e_t|^2 over every task, E_targets over the targets only."""
    forward(jkind, jpar, jqi, jt, jrot, jax, q, R, p)
    M = np.empty((3, 3))
    v = np.empty(3)
    E = 0.0
    e_t = 0.0
    worst = 0.0
    for t in range(tkind.shape[0]):
        li = tlink[t]
        sw = tsw[t]
        r0 = trow[t]
        kind = tkind[t]
        if kind == T_POSTURE:
            s2 = 0.0
            for k in range(q.shape[0]):
                d = tref[t, k] - q[k]
                if wrapq[k]:
                    d = np.mod(d + PI, TWO_PI) - PI
                x = tpsw[t, k] * d
                e[r0 + k] = x
                s2 += x * x
            err2[t] = 0.0
            E += s2
            continue
        if kind == T_PIN:
            for i in range(3):
                v[i] = ttarget[t, i] - (p[li, i] + R[li, i, 0] * tvec[t, 0]
                                        + R[li, i, 1] * tvec[t, 1] + R[li, i, 2] * tvec[t, 2])
            n = 3
        elif kind == T_ORIENT:  # log(R_target R^T)
            for i in range(3):
                for k in range(3):
                    M[i, k] = (trot[t, i, 0] * R[li, k, 0] + trot[t, i, 1] * R[li, k, 1]
                               + trot[t, i, 2] * R[li, k, 2])
            _log(M, v)
            n = 3
        else:  # aim: the rotation vector turning the world axis u onto d, in the basis b1, b2
            ux = R[li, 0, 0] * tvec[t, 0] + R[li, 0, 1] * tvec[t, 1] + R[li, 0, 2] * tvec[t, 2]
            uy = R[li, 1, 0] * tvec[t, 0] + R[li, 1, 1] * tvec[t, 1] + R[li, 1, 2] * tvec[t, 2]
            uz = R[li, 2, 0] * tvec[t, 0] + R[li, 2, 1] * tvec[t, 1] + R[li, 2, 2] * tvec[t, 2]
            dx, dy, dz = ttarget[t, 0], ttarget[t, 1], ttarget[t, 2]
            wx, wy, wz = uy * dz - uz * dy, uz * dx - ux * dz, ux * dy - uy * dx
            s = math.sqrt(wx * wx + wy * wy + wz * wz)
            th = math.atan2(s, ux * dx + uy * dy + uz * dz)
            if s < 1e-12:
                f0, f1, f2 = th * trot[t, 0, 0], th * trot[t, 0, 1], th * trot[t, 0, 2]
            else:
                f = th / s
                f0, f1, f2 = f * wx, f * wy, f * wz
            v[0] = trot[t, 0, 0] * f0 + trot[t, 0, 1] * f1 + trot[t, 0, 2] * f2
            v[1] = trot[t, 1, 0] * f0 + trot[t, 1, 1] * f1 + trot[t, 1, 2] * f2
            n = 2
        d2 = 0.0
        for i in range(n):
            d2 += v[i] * v[i]
            e[r0 + i] = sw * v[i]
        err2[t] = d2
        worst = max(worst, d2)
        E += tw[t] * d2
        e_t += tw[t] * d2
    return E, e_t, worst


@_jit
def _gain(kind: int, t: int, sw: float, e: F64, r0: int, R: F64, li: int, tvec: F64,
          ttarget: F64, trot: F64, G: F64) -> None:
    """G[:rows] <- the matrix that turns the link's angular-velocity columns into the task's
    rows: an orient's J_r(e)^-1, an aim's 2x3 gain (taskgen.aim_gain)."""
    if kind == T_ORIENT:
        x, y, z = e[r0] / sw, e[r0 + 1] / sw, e[r0 + 2] / sw
        t2 = x * x + y * y + z * z
        if t2 < 1e-4:
            cc = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
        else:
            tt = math.sqrt(t2)
            cc = 1.0 / t2 - (1.0 + math.cos(tt)) / (2.0 * tt * math.sin(tt))
        G[0, 0] = 1.0 + cc * (x * x - t2)
        G[0, 1] = -0.5 * z + cc * x * y
        G[0, 2] = 0.5 * y + cc * x * z
        G[1, 0] = 0.5 * z + cc * x * y
        G[1, 1] = 1.0 + cc * (y * y - t2)
        G[1, 2] = -0.5 * x + cc * y * z
        G[2, 0] = -0.5 * y + cc * x * z
        G[2, 1] = 0.5 * x + cc * y * z
        G[2, 2] = 1.0 + cc * (z * z - t2)
        return
    u = np.empty(3)
    d = np.empty(3)
    for i in range(3):
        u[i] = R[li, i, 0] * tvec[t, 0] + R[li, i, 1] * tvec[t, 1] + R[li, i, 2] * tvec[t, 2]
        d[i] = ttarget[t, i]
    wx, wy, wz = u[1] * d[2] - u[2] * d[1], u[2] * d[0] - u[0] * d[2], u[0] * d[1] - u[1] * d[0]
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    c = u[0] * d[0] + u[1] * d[1] + u[2] * d[2]
    A = np.empty((3, 3))  # -c I + u d^T
    for i in range(3):
        for j in range(3):
            A[i, j] = u[i] * d[j] - (c if i == j else 0.0)
    M = np.empty((3, 3))
    if s < 1e-9:
        if c < 0.0:  # opposite: G = B
            for j in range(3):
                G[0, j] = trot[t, 0, j]
                G[1, j] = trot[t, 1, j]
            return
        M[:, :] = A  # aligned: G = -B A
    else:
        th = math.atan2(s, c)
        n = np.empty(3)
        n[0], n[1], n[2] = wx / s, wy / s, wz / s
        na = np.empty(3)
        for j in range(3):
            na[j] = n[0] * A[0, j] + n[1] * A[1, j] + n[2] * A[2, j]
        w = np.empty(3)
        w[0], w[1], w[2] = wx, wy, wz
        f = th / s
        for i in range(3):
            for j in range(3):
                M[i, j] = n[i] * (c * na[j] - s * w[j]) + f * (A[i, j] - n[i] * na[j])
    for b in range(2):
        for j in range(3):
            G[b, j] = -(trot[t, b, 0] * M[0, j] + trot[t, b, 1] * M[1, j] + trot[t, b, 2] * M[2, j])


@_jit
def jacobian(jkind: I64, jpar: I64, jqi: I64, jrot: F64, jax: F64,
             tkind: I64, tlink: I64, trow: I64, tsw: F64, tvec: F64, ttarget: F64, trot: F64,
             tpsw: F64, where: I64, q: F64, R: F64, p: F64, e: F64, J: F64) -> None:
    """J <- the stacked (rows, compact columns) Jacobian at the q that R, p and e were
    evaluated at; each task's rows times sqrt(weight)."""
    J[:, :] = 0.0
    W = np.empty((3, 3))
    Jr = np.empty((3, 3))
    Rj = np.empty((3, 3))
    G = np.empty((3, 3))
    pw = np.empty(3)
    for t in range(tkind.shape[0]):
        kind = tkind[t]
        r0 = trow[t]
        if kind == T_POSTURE:
            for k in range(q.shape[0]):
                J[r0 + k, where[k]] = tpsw[t, k]
            continue
        li = tlink[t]
        sw = tsw[t]
        pin = kind == T_PIN
        rows = 2 if kind == T_AIM else 3
        if pin:
            for i in range(3):
                pw[i] = (p[li, i] + R[li, i, 0] * tvec[t, 0] + R[li, i, 1] * tvec[t, 1]
                         + R[li, i, 2] * tvec[t, 2])
        else:
            _gain(kind, t, sw, e, r0, R, li, tvec, ttarget, trot, G)
        c = li
        while c > 0:
            j = c - 1
            k = jkind[j]
            qi = jqi[j]
            if k == K_REVOLUTE or k == K_PRISMATIC:
                col = where[qi]
                a0 = R[c, 0, 0] * jax[j, 0] + R[c, 0, 1] * jax[j, 1] + R[c, 0, 2] * jax[j, 2]
                a1 = R[c, 1, 0] * jax[j, 0] + R[c, 1, 1] * jax[j, 1] + R[c, 1, 2] * jax[j, 2]
                a2 = R[c, 2, 0] * jax[j, 0] + R[c, 2, 1] * jax[j, 1] + R[c, 2, 2] * jax[j, 2]
                if k == K_PRISMATIC:
                    if pin:
                        J[r0, col] = sw * a0
                        J[r0 + 1, col] = sw * a1
                        J[r0 + 2, col] = sw * a2
                elif pin:
                    dx = pw[0] - p[c, 0]
                    dy = pw[1] - p[c, 1]
                    dz = pw[2] - p[c, 2]
                    J[r0, col] = sw * (a1 * dz - a2 * dy)
                    J[r0 + 1, col] = sw * (a2 * dx - a0 * dz)
                    J[r0 + 2, col] = sw * (a0 * dy - a1 * dx)
                else:
                    for i in range(rows):
                        J[r0 + i, col] = sw * (G[i, 0] * a0 + G[i, 1] * a1 + G[i, 2] * a2)
            elif k == K_BALL or k == K_FREE:
                qr = qi
                if k == K_FREE:  # the translation moves every point along the joint axes
                    if pin:
                        _mul3(R[jpar[j]], jrot[j], Rj)
                        for m in range(3):
                            col = where[qi + m]
                            for i in range(3):
                                J[r0 + i, col] = sw * Rj[i, m]
                    qr = qi + 3
                _jr(q[qr], q[qr + 1], q[qr + 2], Jr)
                _mul3(R[c], Jr, W)
                dx = pw[0] - p[c, 0]
                dy = pw[1] - p[c, 1]
                dz = pw[2] - p[c, 2]
                for m in range(3):
                    col = where[qr + m]
                    a0, a1, a2 = W[0, m], W[1, m], W[2, m]
                    if pin:
                        J[r0, col] = sw * (a1 * dz - a2 * dy)
                        J[r0 + 1, col] = sw * (a2 * dx - a0 * dz)
                        J[r0 + 2, col] = sw * (a0 * dy - a1 * dx)
                    else:
                        for i in range(rows):
                            J[r0 + i, col] = sw * (G[i, 0] * a0 + G[i, 1] * a1 + G[i, 2] * a2)
            c = jpar[j]


@_jit
def _cholesky_solve(A: F64, b: F64, n: int) -> None:
    """b[:n] <- A^-1 b for the leading n x n block of the SPD A (its lower triangle read and
    overwritten with the factor)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]


@_jit
def direction(J: F64, e: F64, lam: float, r: F64, free: I64, nfree: int, dq: F64, H: F64,
              g: F64, Jt: F64) -> None:
    """Write into dq the damped least-squares direction over the compact columns free[:nfree] (the
    others 0), in the smaller form (reference.direction); H, g, Jt are scratch."""
    m = J.shape[0]
    dq[:] = 0.0
    if nfree == 0:
        return
    for i in range(m):
        for a in range(nfree):
            c = free[a]
            Jt[i, a] = J[i, c] * r[c]
    if m < nfree:
        for i in range(m):
            for k in range(i + 1):
                s = 0.0
                for a in range(nfree):
                    s += Jt[i, a] * Jt[k, a]
                H[i, k] = s
            H[i, i] += lam
            g[i] = e[i]
        _cholesky_solve(H, g, m)
        for a in range(nfree):
            s = 0.0
            for i in range(m):
                s += Jt[i, a] * g[i]
            dq[free[a]] = r[free[a]] * s
    else:
        for a in range(nfree):
            for b in range(a + 1):
                s = 0.0
                for i in range(m):
                    s += Jt[i, a] * Jt[i, b]
                H[a, b] = s
            H[a, a] += lam
            s = 0.0
            for i in range(m):
                s += Jt[i, a] * e[i]
            g[a] = s
        _cholesky_solve(H, g, nfree)
        for a in range(nfree):
            dq[free[a]] = r[free[a]] * g[a]


@_jit
def _clamp(dq: F64, max_step: float, caps: F64) -> None:
    """Scale dq as a whole so no |dq_c| exceeds max_step or caps[c]."""
    f = 1.0
    big = 0.0
    for c in range(dq.shape[0]):
        big = max(big, abs(dq[c]))
    if big > max_step:
        f = max_step / big
    for c in range(dq.shape[0]):
        a = abs(dq[c]) * f
        if a > caps[c]:
            f *= caps[c] / a
    if f != 1.0:
        for c in range(dq.shape[0]):
            dq[c] *= f


@_jit
def step(J: F64, e: F64, q: F64, lam: float, max_step: float, caps: F64, r: F64, qcols: I64,
         lo: F64, hi: F64, wraps: B1, balls: I64, qn: F64) -> None:
    """Write into qn the next q from q: the damped direction for (J, e), clamped, the limits as an
    active set (up to four rounds), wrapping entries wrapped, long rotation vectors shortened
    (reference.step)."""
    m, nc = J.shape
    big = max(m, nc)
    dq = np.zeros(nc)
    fixed = np.zeros(nc)
    isfixed = np.zeros(nc, dtype=np.bool_)
    res = e.copy()
    H = np.empty((big, big))
    g = np.empty(big)
    Jt = np.empty((m, nc))
    free = np.arange(nc)
    direction(J, e, lam, r, free, nc, dq, H, g, Jt)
    _clamp(dq, max_step, caps)
    for _round in range(4):
        hit = False
        for c in range(nc):
            if wraps[c] or isfixed[c]:
                continue
            v = q[qcols[c]] + dq[c]
            if not (lo[c] <= v <= hi[c]):
                hit = True
                fixed[c] = (lo[c] if v < lo[c] else hi[c]) - q[qcols[c]]
                isfixed[c] = True
                for i in range(m):
                    res[i] -= J[i, c] * fixed[c]
        if not hit:
            break
        nf = 0
        for c in range(nc):
            if not isfixed[c]:
                free[nf] = c
                nf += 1
        direction(J, res, lam, r, free, nf, dq, H, g, Jt)
        _clamp(dq, max_step, caps)
    qn[:] = q
    for c in range(nc):
        qi = qcols[c]
        v = q[qi] + (fixed[c] if isfixed[c] else dq[c])
        if wraps[c]:
            base = 0.5 * (lo[c] + hi[c]) - PI
            v = base + np.fmod(v - base, TWO_PI)
            if v < base:
                v += TWO_PI
        else:
            v = min(max(v, lo[c]), hi[c])
        qn[qi] = v
    for b in range(balls.shape[0]):
        c0 = balls[b]
        q0 = qcols[c0]
        t = math.sqrt(qn[q0] * qn[q0] + qn[q0 + 1] * qn[q0 + 1] + qn[q0 + 2] * qn[q0 + 2])
        if t > PI:
            f = 1.0 - TWO_PI / t
            inside = True
            for k in range(3):
                s = qn[q0 + k] * f
                if not (lo[c0 + k] <= s <= hi[c0 + k]):
                    inside = False
            if inside:
                for k in range(3):
                    qn[q0 + k] *= f


@_jit
def _ik_step(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64,
            tkind: I64, tlink: I64, trow: I64, tw: F64, tsw: F64, tvec: F64, ttarget: F64,
            trot: F64, tref: F64, tpsw: F64, wrapq: B1,
            where: I64, qcols: I64, lo: F64, hi: F64, wraps: B1, balls: I64, r: F64,
            caps: F64, rows: int, q: F64, damping: float, lm_damping: float, max_step: float,
            qn: F64) -> float:
    """One ik_step (armik.core.ik.ik_step): qn <- the step from q with lam = damping +
    lm_damping * E (1e-12 when not positive, 1e300 when not finite). Returns E."""
    nl = jkind.shape[0] + 1
    R = np.empty((nl, 3, 3))
    p = np.empty((nl, 3))
    e = np.empty(rows)
    err2 = np.empty(tkind.shape[0])
    J = np.empty((rows, qcols.shape[0]))
    E, _Et, _w = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw, tvec,
                          ttarget, trot, tref, tpsw, wrapq, q, R, p, e, err2)
    if not math.isfinite(E):
        return E
    lam = damping + lm_damping * E
    if not lam > 0.0:
        lam = 1e-12
    elif not math.isfinite(lam):
        lam = 1e300
    jacobian(jkind, jpar, jqi, jrot, jax, tkind, tlink, trow, tsw, tvec, ttarget, trot, tpsw,
             where, q, R, p, e, J)
    step(J, e, q, lam, max_step, caps, r, qcols, lo, hi, wraps, balls, qn)
    return E


@_jit
def _work(nl: int, nt: int, rows: int, nc: int, q: F64) -> tuple[F64, ...]:
    """The LM loops' work arrays for ``nl`` links, ``nt`` tasks, ``rows`` error rows and
    ``nc`` columns: FK (R, p), errors e and per-task err2 of the current q, the same for a
    trial q, then J and the trial q."""
    return (np.empty((nl, 3, 3)), np.empty((nl, 3)), np.empty(rows), np.empty(nt),
            np.empty((nl, 3, 3)), np.empty((nl, 3)), np.empty(rows), np.empty(nt),
            np.empty((rows, nc)), np.empty_like(q))


@_jit
def _attempt(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64,
            tkind: I64, tlink: I64, trow: I64, tw: F64, tsw: F64, tvec: F64, ttarget: F64,
            trot: F64, tref: F64, tpsw: F64, wrapq: B1,
            where: I64, qcols: I64, lo: F64, hi: F64, wraps: B1, balls: I64, r: F64,
            caps: F64, rows: int, q: F64, damping: float, max_step: float, tol2: float,
            max_iterations: int, state: F64, best_q: F64) -> int:
    """One attempt of solve_ik's loop (armik.core.ik.solve_ik) from q: LM iterations until
    the targets are within tol, the iteration budget is spent, or a restart is due (a window
    that stalled or was slow, or the attempt's 20 iterations spent).

    ``state`` (in/out): [iterations so far, best E, E of q on return, max err2 of q on
    return]; ``best_q`` (in/out) the best q so far (kept by every accepted step that beats
    it). q is left at the attempt's last accepted q. Returns CONVERGED, SPENT, STALLED or
    RESTART."""
    R, p, e, err2, R2, p2, e2, err22, J, qn = _work(jkind.shape[0] + 1, tkind.shape[0],
                                                    rows, qcols.shape[0], q)
    E, _Et, worst = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw, tvec,
                             ttarget, trot, tref, tpsw, wrapq, q, R, p, e, err2)
    it = int(state[0])
    best_E = state[1]
    mu = MU_START
    window_E = E
    window_q = q.copy()
    ait = 0
    code = SPENT
    while worst > tol2 and it < max_iterations:
        it += 1
        ait += 1
        jacobian(jkind, jpar, jqi, jrot, jax, tkind, tlink, trow, tsw, tvec, ttarget, trot, tpsw,
                 where, q, R, p, e, J)
        step(J, e, q, damping + mu * E, max_step, caps, r, qcols, lo, hi, wraps, balls, qn)
        E2, _Et, worst2 = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw,
                                   tvec, ttarget, trot, tref, tpsw, wrapq, qn, R2, p2, e2, err22)
        if E2 < E:
            E = E2
            worst = worst2
            q[:] = qn
            R, R2 = R2, R
            p, p2 = p2, p
            e, e2 = e2, e
            err2, err22 = err22, err2
            mu = max(mu * MU_DOWN, MU_MIN)
            if E < best_E:
                best_E = E
                best_q[:] = q
        else:
            mu = min(mu * MU_UP, 1e8)
        if ait % WINDOW and ait < ATTEMPT_ITERATIONS:
            continue
        moved = 0.0
        for k in range(q.shape[0]):
            moved = max(moved, abs(q[k] - window_q[k]))
        stalled = E > (1.0 - 1e-4) * window_E or (E > (1.0 - 1e-3) * window_E
                                                  and moved < 1e-6)
        slow = E > SLOW * window_E
        window_E = E
        window_q[:] = q
        if worst <= tol2 or not (stalled or slow or ait >= ATTEMPT_ITERATIONS):
            continue
        code = STALLED if stalled else RESTART
        break
    if worst <= tol2:
        code = CONVERGED
    state[0] = it
    state[1] = best_E
    state[2] = E
    state[3] = worst
    return code


@_jit
def _polish(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64,
           tkind: I64, tlink: I64, trow: I64, tw: F64, tsw: F64, tvec: F64, ttarget: F64,
           trot: F64, tref: F64, tpsw: F64, wrapq: B1,
           where: I64, qcols: I64, lo: F64, hi: F64, wraps: B1, balls: I64, r: F64,
           caps: F64, rows: int, q: F64, damping: float, max_step: float, tol2: float,
           iterations: int, state: F64) -> int:
    """Plain LM iterations from q without restarts (armik.core.ik._polish): lam = damping +
    mu E_targets, a step kept when it lowers E; ends within tol2, after four failures in a row
    or ``iterations``. q (in/out) ends at the last kept q; state <- [E, max err2] of it.
    Returns the iterations run."""
    R, p, e, err2, R2, p2, e2, err22, J, qn = _work(jkind.shape[0] + 1, tkind.shape[0],
                                                    rows, qcols.shape[0], q)
    E, e_t, worst = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw, tvec,
                            ttarget, trot, tref, tpsw, wrapq, q, R, p, e, err2)
    mu = MU_MIN
    fails = 0
    n = 0
    for k in range(1, iterations + 1):
        n = k
        jacobian(jkind, jpar, jqi, jrot, jax, tkind, tlink, trow, tsw, tvec, ttarget, trot, tpsw,
                 where, q, R, p, e, J)
        step(J, e, q, damping + mu * e_t, max_step, caps, r, qcols, lo, hi, wraps, balls, qn)
        E2, e_t2, worst2 = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw,
                                   tvec, ttarget, trot, tref, tpsw, wrapq, qn, R2, p2, e2, err22)
        if E2 < E:
            E, e_t, worst = E2, e_t2, worst2
            q[:] = qn
            R, R2 = R2, R
            p, p2 = p2, p
            e, e2 = e2, e
            err2, err22 = err22, err2
            mu = max(mu * MU_DOWN, 1e-6)
            fails = 0
            if worst <= tol2:
                break
        else:
            mu = min(mu * MU_UP, 1e8)
            fails += 1
            if fails >= 4:
                break
    state[0] = E
    state[1] = worst
    return n


@_jit
def _errors(jkind: I64, jpar: I64, jqi: I64, jt: F64, jrot: F64, jax: F64,
           tkind: I64, tlink: I64, trow: I64, tw: F64, tsw: F64, tvec: F64, ttarget: F64,
           trot: F64, tref: F64, tpsw: F64, wrapq: B1, rows: int, q: F64, err2: F64) -> float:
    """Write each task's squared residual at q into err2; returns E."""
    nl = jkind.shape[0] + 1
    R = np.empty((nl, 3, 3))
    p = np.empty((nl, 3))
    e = np.empty(rows)
    E, _Et, _w = evaluate(jkind, jpar, jqi, jt, jrot, jax, tkind, tlink, trow, tw, tsw, tvec,
                          ttarget, trot, tref, tpsw, wrapq, q, R, p, e, err2)
    return E


# ---------------------------------------------------------------------------- packed entry points
# What Python calls: seven flat arrays and the sizes (dispatching a call costs ~0.1 us per
# argument, so the thirty arrays above are passed as views of these):
#   mi = [jkind | jpar | jqi] (nj each),
#   mf = [jt (3 nj) | jrot (9 nj) | jax (3 nj) | lower (dof) | upper (dof)],
#   ci = [where (dof) | qcols (nc) | balls (nb) | wraps (nc) | wrap_q (dof)] (0/1 for wraps),
#   cf = [lo | hi | r | caps] (nc each), ti = [tkind | tlink | trow] (nt each),
#   tf = [tw | tsw (nt each) | tvec (3 nt) | ttarget (3 nt) | trot (9 nt)],
#   tp = [tref | tpsw] (nt * npd each; npd = dof with a posture, else 0),
#   dims = [nj, dof, nc, nb, nt, rows, npd].


@_jit
def views(mi: I64, mf: F64, ci: I64, cf: F64, ti: I64, tf: F64, tp: F64, dims: I64
          ) -> Any:
    """The arrays of the functions above, as views of the packed ones: (model, tasks,
    columns, rows) (typed Any: mypy cannot count the arguments the tuples spread into)."""
    nj, dof, nc, nb, nt, rows, npd = (dims[0], dims[1], dims[2], dims[3], dims[4], dims[5],
                                      dims[6])
    model = (mi[0:nj], mi[nj:2 * nj], mi[2 * nj:3 * nj], mf[0:3 * nj].reshape((nj, 3)),
             mf[3 * nj:12 * nj].reshape((nj, 3, 3)), mf[12 * nj:15 * nj].reshape((nj, 3)))
    o = 2 * nt
    tasks = (ti[0:nt], ti[nt:2 * nt], ti[2 * nt:3 * nt], tf[0:nt], tf[nt:2 * nt],
             tf[o:o + 3 * nt].reshape((nt, 3)), tf[o + 3 * nt:o + 6 * nt].reshape((nt, 3)),
             tf[o + 6 * nt:o + 15 * nt].reshape((nt, 3, 3)),
             tp[0:nt * npd].reshape((nt, npd)), tp[nt * npd:2 * nt * npd].reshape((nt, npd)),
             ci[dof + 2 * nc + nb:2 * dof + 2 * nc + nb])
    cols = (ci[0:dof], ci[dof:dof + nc], cf[0:nc], cf[nc:2 * nc],
            ci[dof + nc + nb:dof + 2 * nc + nb], ci[dof + nc:dof + nc + nb], cf[2 * nc:3 * nc],
            cf[3 * nc:4 * nc])
    return model, tasks, cols, rows


@_jit
def _project(q: F64, mf: F64, ci: I64, dims: I64) -> bool:
    """Move q (in place) into the limits as Model.project_list does (wrap or clip), the
    limits at the end of mf (lower, upper: dof each); False (q untouched) when an entry is not
    finite or beyond +-1e9 (checks.MAX_Q): the caller's checks then say what is wrong."""
    nj, dof, nc, nb = dims[0], dims[1], dims[2], dims[3]
    for k in range(dof):
        if not -1e9 <= q[k] <= 1e9:
            return False
    lo = mf[15 * nj:15 * nj + dof]
    hi = mf[15 * nj + dof:15 * nj + 2 * dof]
    wraps = ci[dof + 2 * nc + nb:2 * dof + 2 * nc + nb]
    for k in range(dof):
        v = q[k]
        if wraps[k]:
            base = 0.5 * (lo[k] + hi[k]) - PI
            if v < base or v >= base + TWO_PI:
                w = base + np.fmod(v - base, TWO_PI)
                q[k] = w + TWO_PI if w < base else w
        elif v < lo[k]:
            q[k] = lo[k]
        elif v > hi[k]:
            q[k] = hi[k]
    return True


@_jit
def ik_step(mi: I64, mf: F64, ci: I64, cf: F64, ti: I64, tf: F64, tp: F64, dims: I64, q: F64,
            damping: float, lm_damping: float, max_step: float, qn: F64) -> tuple[float, int]:
    """One ik_step (:func:`_ik_step`) on the packed arrays from q, first moved into the limits
    (in place, :func:`_project`): (E, 0) with qn finite, (E, 1) when qn is not finite, (nan, 2)
    when q has an entry that is not finite or beyond +-1e9 (qn untouched)."""
    if not _project(q, mf, ci, dims):
        return math.nan, 2
    model, tasks, cols, rows = views(mi, mf, ci, cf, ti, tf, tp, dims)
    E = _ik_step(*(model + tasks + cols + (rows, q, damping, lm_damping, max_step, qn)))
    for k in range(qn.shape[0]):
        if not math.isfinite(qn[k]):
            return E, 1
    return E, 0


@_jit
def attempt(mi: I64, mf: F64, ci: I64, cf: F64, ti: I64, tf: F64, tp: F64, dims: I64, q: F64,
            damping: float, max_step: float, tol2: float, max_iterations: int, state: F64,
            best_q: F64) -> int:
    """:func:`_attempt` on the packed arrays."""
    model, tasks, cols, rows = views(mi, mf, ci, cf, ti, tf, tp, dims)
    return _attempt(*(model + tasks + cols + (rows, q, damping, max_step, tol2, max_iterations,
                                               state, best_q)))


@_jit
def polish(mi: I64, mf: F64, ci: I64, cf: F64, ti: I64, tf: F64, tp: F64, dims: I64, q: F64,
           damping: float, max_step: float, tol2: float, iterations: int, state: F64) -> int:
    """:func:`_polish` on the packed arrays."""
    model, tasks, cols, rows = views(mi, mf, ci, cf, ti, tf, tp, dims)
    return _polish(*(model + tasks + cols + (rows, q, damping, max_step, tol2, iterations,
                                             state)))


@_jit
def errors(mi: I64, mf: F64, ci: I64, cf: F64, ti: I64, tf: F64, tp: F64, dims: I64, q: F64,
           err2: F64) -> float:
    """:func:`_errors` on the packed arrays."""
    model, tasks, _cols, rows = views(mi, mf, ci, cf, ti, tf, tp, dims)
    return _errors(*(model + tasks + (rows, q, err2)))
