"""Compiled IK: when :func:`armik.solve_ik` and :func:`armik.ik_step` run on machine code.

:mod:`armik.core.jitkernel` is the whole solve (FK, every built-in task's error and Jacobian,
the damped step with its active set, the Levenberg-Marquardt loop with its stall checks)
compiled with numba; this module binds a solver's model and a list of tasks to its flat arrays
and runs solve_ik's algorithm on it (restarts drawn here, with solve_ik's own generator), so a
compiled solve returns what the float path returns (tests/core hold both equal to the numpy
reference to 1e-12, and to each other).

Whether it is used (environment variable ``ARMIK_JIT``):

- ``auto`` (the default): once this process has spent :data:`AUTO_AFTER_S` in IK on the float
  path, and numba's cache holds the kernels for this source and numba (a marker beside the
  cache says so, :func:`marker_path`). Loading costs ~0.4 s (``import numba``) plus ~0.3-1 s
  (the cached machine code), so a command that solves a few poses never pays it and a
  session that solves all the time (the viewer's drags, a script's loop) pays it once, in the
  call that finds the cache. Without the cache (the first long session after an install,
  an upgrade or an edit of the kernels) that call starts the compile in a background process
  at low priority (:func:`compile_command`, ~10-30 s of CPU) and the calls stay on the
  float path until it is done: a compile never runs inside a call.
- ``1``: from the first call, loaded (or compiled) in that call.
- ``0``: never.

numba missing, a machine it cannot compile for, or no writable cache folder (numba writes
next to :mod:`armik.core.jitkernel` in ``__pycache__`` when it can, else in
``~/.cache/numba``, or where ``NUMBA_CACHE_DIR`` says): the float path, always
(:func:`status` says why).

Covered: every mix of Pin, Orient, Aim and Posture (exactly those types) on any tree; other
task types take the reference.

What it earns (benchmarks/bench_ik.py, main's float path then this path back to back,
2026-12-18, 2 CPUs at load ~9, CPU medians as ratios to the peer in the same run): position-only
solves planar3 / planar10 / desk_arm / UR5 / Panda 2.52 / 2.09 / 2.48 / 2.22 / 2.63x ->
1.55 / 0.93 / 1.50 / 1.03 / 0.91x roboticstoolbox's C++ ik_LM; full poses UR5 / Panda 3.38 /
3.26x -> 1.09 / 0.74x; one ik_step planar10 (1 pin) / humanoid (4 pins) 0.73 / 1.94x ->
0.45 / 0.46x pinocchio's; the humanoid's natural posture 1.34 -> 0.13 ms, crouch 1.21 ->
0.18 ms; success unchanged (100 % on every chain).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from armik.core import kernel as K
from armik.core.pins import Pin
from armik.core.solver import Solver
from armik.core.tasks import Aim, Orient, Posture
from armik.core.tree import Model

if TYPE_CHECKING:
    import subprocess

F64 = NDArray[np.float64]

AUTO_AFTER_S = 1.0  # [s] of IK on the float path after which "auto" turns to compiled code
_RECHECK_S = 1.0  # [s] between looks at a compile under way (auto)
_PIN, _ORIENT, _AIM, _POSTURE = 0, 1, 2, 3
_KIND = {Pin: _PIN, Orient: _ORIENT, Aim: _AIM, Posture: _POSTURE}
_ROWS = (3, 3, 2)
_CACHE_SIZE = 256  # bound task mixes a solver keeps
_KERNEL_FILE = Path(__file__).with_name("jitkernel.py")


def _stamp() -> dict[str, Any]:
    """What a compile is valid for: the sources' sizes and times (the kernels and the scalar
    helpers they compile), numba's version and this Python (raises when numba is not installed)."""
    from importlib import metadata  # here: it takes ~10 ms to import

    # the kernels, and the float path's scalar helpers they compile (kernel.py, so3.py)
    stats = [f.stat() for f in (_KERNEL_FILE, _KERNEL_FILE.with_name("kernel.py"),
                                _KERNEL_FILE.with_name("so3.py"))]
    return {"source": [[st.st_size, st.st_mtime_ns] for st in stats],
            "numba": metadata.version("numba"),
            "python": sys.implementation.cache_tag,
            "cache": os.environ.get("NUMBA_CACHE_DIR", "")}


def marker_path() -> Path:
    """Where a finished compile is recorded: beside numba's cache in the kernel's
    ``__pycache__`` when that folder can be written, else ``~/.cache/armik`` (or
    ``$XDG_CACHE_HOME/armik``)."""
    here = _KERNEL_FILE.parent / "__pycache__"
    name = f"jitkernel.{sys.implementation.cache_tag}.ready"
    if os.access(here if here.is_dir() else here.parent, os.W_OK):
        return here / name
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "armik" / name


def write_marker(path: Path) -> None:
    """Record (atomically) that the kernels are compiled and cached for :func:`_stamp`."""
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(_stamp()))
    os.replace(tmp, path)


def _marker_ok(path: Path) -> bool:
    """True when ``path`` records a compile for this source and numba (raises when numba is
    not installed)."""
    import json

    want = _stamp()
    try:
        return bool(json.loads(path.read_text()) == want)
    except (OSError, ValueError):
        return False


class Loader:
    """The process's compiled code (one :data:`_LOADER`): the kernel module once loaded, and
    what "auto" counts and waits for."""

    def __init__(self, mode: str | None = None, after_s: float = AUTO_AFTER_S,
                 marker: Path | None = None) -> None:
        self.mode = (os.environ.get("ARMIK_JIT", "auto") if mode is None else mode)
        self.mode = self.mode.strip().lower()
        self.after_s = after_s
        self.marker = marker
        self.kernels: ModuleType | None = None
        self.spent = 0.0  # [s] of IK on the float path so far
        self.failed = ""  # why the compiled code cannot be used (empty: it can)
        self.compiling: subprocess.Popen[bytes] | None = None
        self.started = False  # auto: a background compile was asked for
        self.next_look = 0.0
        self.lock = threading.Lock()
        self.load_s = math.nan  # [s] the import and load (or compile) took in this process

    def load(self) -> None:
        """Import the kernels and run each once (loads numba's cached machine code, or compiles
        and caches it), record the compile; on any failure remember why."""
        t0 = time.perf_counter()
        try:
            from armik.core import jitkernel

            _warm(jitkernel)
        except Exception as exc:  # numba missing or broken, no cache folder, no target
            self.failed = f"{type(exc).__name__}: {exc}"[:300]
            return
        self.load_s = time.perf_counter() - t0
        self.kernels = jitkernel
        try:
            write_marker(self.marker or marker_path())
        except OSError:
            pass  # nowhere to record it: auto processes will compile in the background again

    def _auto(self) -> None:
        """After ``after_s`` on floats: load when a compile is recorded for this source and
        numba, else start one in a background process (once) and look again later."""
        now = time.monotonic()
        if now < self.next_look:
            return
        self.next_look = now + _RECHECK_S
        marker = self.marker or marker_path()
        try:
            ready = _marker_ok(marker)
        except Exception as exc:  # numba not installed (no version to compare)
            self.failed = f"{type(exc).__name__}: {exc}"[:300]
            return
        proc = self.compiling
        if ready:
            if proc is not None:
                proc.poll()  # reap it
            self.load()
            return
        if not self.started:
            self.started = True
            if _claim(_lock_path(marker)):  # else another process compiles: wait for its marker
                self.compiling = _start_compile(marker)
                if self.compiling is None:
                    self.failed = "could not start the background compile"
        elif proc is not None and proc.poll() is not None:
            if proc.returncode == 0:
                self.load()  # done, but its marker could not be written: numba's cache is there
            else:
                self.failed = (f"the background compile (armik.core.jit.main) exited "
                               f"with status {proc.returncode}")

    def get(self) -> ModuleType | None:
        """The kernel module if calls are to use compiled code now, else None."""
        if self.mode == "0":
            return None
        k = self.kernels
        if k is not None or self.failed:
            return k
        with self.lock:
            if self.kernels is None and not self.failed:
                if self.mode == "1":
                    self.load()
                elif self.mode == "auto" and self.spent >= self.after_s:
                    self._auto()
        return self.kernels

    def count(self, seconds: float) -> None:
        """Add ``seconds`` of IK done on the float path."""
        self.spent += seconds


_LOCK_STALE_S = 900.0  # [s] after which a compile's lock file is taken to be left behind


def _lock_path(marker: Path) -> Path:
    return marker.with_name(marker.name + ".compiling")


def _claim(lock: Path) -> bool:
    """Create ``lock`` (True), or False while another process's fresh one is there."""
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        if lock.exists() and time.time() - lock.stat().st_mtime > _LOCK_STALE_S:
            lock.unlink()
        os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    except OSError:
        return True  # no lock to be had: compile anyway
    return True


def compile_command(marker: Path) -> list[str]:
    """The command of the background compile: :func:`main` in a new Python."""
    return [sys.executable, "-c", "import sys; from armik.core.jit import main; "
            "sys.exit(main(sys.argv[1:]))", str(marker)]


def _start_compile(marker: Path) -> subprocess.Popen[bytes] | None:
    """:func:`compile_command` at low priority, detached, silent: compiles the kernels into
    numba's cache and writes the marker."""
    import subprocess

    root = str(_KERNEL_FILE.parents[2])  # the folder holding this armik package
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    try:
        return subprocess.Popen(compile_command(marker), cwd=root, env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return None


def _warm(kn: ModuleType) -> None:
    """Run every kernel once on a one-joint arm with one pin (the argument types of every real
    call), so numba loads or compiles them now."""
    mi = np.array([K.K_REVOLUTE, 0, 0], dtype=np.int64)
    mf = np.array([0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0,
                   -3.0, 3.0])
    ci = np.array([0, 0, 0, 0], dtype=np.int64)  # where, qcols, wraps, wrap_q
    cf = np.array([-3.0, 3.0, 1.0, math.inf])
    ti = np.array([0, 1, 0], dtype=np.int64)
    tf = np.array([1.0, 1.0, 0.1, 0.0, 0.0, 0.0, 0.1, 0.0] + [0.0] * 9)
    dims = np.array([1, 1, 1, 0, 1, 3, 0], dtype=np.int64)
    args = (mi, mf, ci, cf, ti, tf, _NO_POSTURE, dims)
    q = np.zeros(1)
    kn.ik_step(*args, q, 1e-3, 1.0, 0.2, np.empty(1))
    kn.errors(*args, q, np.empty(1))
    kn.attempt(*args, q.copy(), 1e-12, 1.2, 1e-12, 50, np.zeros(4), q.copy())
    kn.polish(*args, q.copy(), 1e-12, 1.2, 1e-12, 5, np.zeros(2))


_LOADER = Loader()


def main(argv: Sequence[str]) -> int:
    """The background compile (:func:`compile_command`, arguments: MARKER): compile (or load)
    the kernels into numba's cache at low priority and write MARKER; status 0 when done, 1
    (and why, one line on stderr) if not."""
    try:
        os.nice(10)
    except (AttributeError, OSError):
        pass
    marker = Path(argv[0]) if argv else marker_path()
    loader = Loader("1", marker=marker)
    try:
        loader.get()
    finally:
        try:
            _lock_path(marker).unlink(missing_ok=True)
        except OSError:
            pass  # a folder that cannot be written holds no lock of ours
    if loader.kernels is None:
        print(f"armik.core.jit: no compiled IK: {loader.failed}", file=sys.stderr)
        return 1
    return 0


def kernels() -> ModuleType | None:
    """The compiled kernels when calls are to use them now (``ARMIK_JIT``, module docstring),
    else None."""
    return _LOADER.get()


def count(seconds: float) -> None:
    """Tell "auto" that a call spent ``seconds`` [s] in IK on the float path."""
    _LOADER.count(seconds)


def status() -> dict[str, Any]:
    """What the compiled path is doing: ``mode``, ``ready``, ``failed`` (why not, or ""),
    ``spent`` [s] on the float path, ``load_s`` [s] (import and load or compile)."""
    L = _LOADER
    return {"mode": L.mode, "ready": L.kernels is not None, "failed": L.failed,
            "spent": L.spent, "load_s": L.load_s}


def set_mode(mode: str) -> str:
    """Set this process's mode ("auto", "1" or "0", as ``ARMIK_JIT``); returns the old one.
    For benchmarks and tests that compare the paths."""
    old = _LOADER.mode
    _LOADER.mode = mode
    return old


# ---------------------------------------------------------------------------- binding

class ModelArrays:
    """A model as the kernels read it: ``mi``, ``mf`` (:mod:`armik.core.jitkernel`'s packed
    arrays), its limits and stiffness."""

    __slots__ = ("dof", "lower", "mf", "mi", "nj", "stiffness", "upper", "velocity",
                 "wraps")

    def __init__(self, model: Model) -> None:
        recs = model._recs
        if any(r[2] != j + 1 for j, r in enumerate(recs)):
            raise AssertionError("links are the root, then each joint's child in joint order")
        eye = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self.nj = len(recs)
        self.mi = np.array([r[0] for r in recs] + [r[1] for r in recs] + [r[3] for r in recs],
                           dtype=np.int64)
        self.mf = np.array([v for r in recs for v in r[4:7]]
                           + [v for r in recs for v in (eye if r[7] is None else r[7])]
                           + [v for r in recs for v in r[9:12]]
                           + list(model.limits.lower) + list(model.limits.upper),
                           dtype=np.float64)
        lim = model.limits
        self.lower = np.array(lim.lower, dtype=np.float64)
        self.upper = np.array(lim.upper, dtype=np.float64)
        self.wraps = np.array(lim.wraps, dtype=np.int64)
        self.velocity = np.array(lim.velocity, dtype=np.float64)
        self.stiffness = np.array(model.stiffness, dtype=np.float64)
        self.dof = model.dof


class Bound:
    """The structure of one task mix ((kind, link) per task) on a model: the rows, the compact
    columns (the q entries the tasks move) with their limits, packed (``ci``, ``cf``, ``ti``,
    ``dims``)."""

    __slots__ = (
        "cf",
        "ci",
        "dims",
        "hard",
        "kinds",
        "nc",
        "nt",
        "pins",
        "qcols",
        "qidx",
        "ti",
    )

    def __init__(self, ma: ModelArrays, model: Model, key: tuple[tuple[int, int], ...]) -> None:
        self.kinds = [k for k, _li in key]
        self.nt = nt = len(key)
        self.hard = [k != _POSTURE for k in self.kinds]
        self.pins = all(k == _PIN for k in self.kinds)
        every = not all(self.hard)
        qcols = list(range(model.dof)) if every else sorted(
            {c for _k, li in key for c in model._cols[li]})
        rows = []
        n = 0
        for k in self.kinds:
            rows.append(n)
            n += model.dof if k == _POSTURE else _ROWS[k]
        self.qcols = qcols
        self.nc = nc = len(qcols)
        qc = np.array(qcols, dtype=np.int64)
        self.qidx = qc
        where = np.full(model.dof, -1, dtype=np.int64)
        where[qc] = np.arange(nc, dtype=np.int64)
        balls = [int(where[r[3] + (3 if r[0] == K.K_FREE else 0)]) for r in model._recs
                 if r[0] in (K.K_BALL, K.K_FREE) and where[r[3]] >= 0]
        self.ci = np.concatenate([where, qc, np.array(balls, dtype=np.int64), ma.wraps[qc],
                                  ma.wraps]).astype(np.int64)
        self.cf = np.concatenate([ma.lower[qc], ma.upper[qc], 1.0 / np.sqrt(ma.stiffness[qc]),
                                  np.full(nc, math.inf)])
        self.ti = np.array(self.kinds + [max(li, 0) for _k, li in key] + rows, dtype=np.int64)
        self.dims = np.array([ma.nj, model.dof, nc, len(balls), nt, n,
                              0 if not every else model.dof], dtype=np.int64)


_NO_POSTURE = np.zeros(0)


class Call:
    """Tasks bound for one call: the structure (cached per solver) and this call's numbers
    (``tf``, ``tp``; ``cf`` with this call's speed caps)."""

    __slots__ = ("args", "b", "ma", "tasks")

    def __init__(self, ma: ModelArrays, b: Bound, tasks: Sequence[Any]) -> None:
        self.tasks = tasks
        self.ma = ma
        self.b = b
        nt = b.nt
        if b.pins:  # the common case in one pass: weights, points, targets
            w = [t.weight for t in tasks]
            tf = np.array(w + w + [v for t in tasks for v in t.point]
                          + [v for t in tasks for v in t.target] + [0.0] * (9 * nt))
            tf[nt:2 * nt] = np.sqrt(tf[:nt])
            tp = _NO_POSTURE
        else:
            tf = np.zeros(17 * nt)
            tp = np.zeros(2 * nt * ma.dof) if b.dims[6] else _NO_POSTURE
            vec = tf[2 * nt:5 * nt].reshape(nt, 3)
            target = tf[5 * nt:8 * nt].reshape(nt, 3)
            rot = tf[8 * nt:].reshape(nt, 3, 3)
            npd = int(b.dims[6])
            ref = tp[:nt * npd].reshape(nt, npd)
            psw = tp[nt * npd:].reshape(nt, npd)
            for i, (k, t) in enumerate(zip(b.kinds, tasks)):
                if k == _POSTURE:
                    ref[i] = t.reference
                    psw[i] = np.sqrt(t.weights)
                    tf[i] = 1.0
                    continue
                tf[i] = t.weight
                if k == _PIN:
                    vec[i] = t.point
                    target[i] = t.target
                elif k == _ORIENT:
                    rot[i] = t.rotation
                else:
                    vec[i] = t.axis
                    target[i] = t.direction
                    rot[i, 0], rot[i, 1] = t._b
            tf[nt:2 * nt] = np.sqrt(tf[:nt])
        self.args = (ma.mi, ma.mf, b.ci, b.cf, b.ti, tf, tp, b.dims)

    def set_speed_caps(self, dt: float) -> None:
        """Also cap each |dq_i| at ``velocity_i * dt`` [s]."""
        nc = self.b.nc
        cf = self.b.cf.copy()
        cf[3 * nc:] = self.ma.velocity[self.b.qidx] * dt
        self.args = (*self.args[:3], cf, *self.args[4:])


def bind(solver: Solver, tasks: Sequence[object]) -> Call | None:
    """The tasks bound for the compiled path, or None when it does not take them (a task type
    of the caller's, an unknown link, a posture of the wrong size: the float path then says
    what is wrong)."""
    if type(tasks) is not list and type(tasks) is not tuple:
        return None
    model = solver.model
    index = model._link_index
    key: list[tuple[int, int]] = []
    t: Any
    for t in tasks:
        k = _KIND.get(type(t))
        if k is None:
            return None
        if k == _POSTURE:
            if t.reference.shape[0] != model.dof:
                return None
            key.append((_POSTURE, -1))
            continue
        li = index.get(t.link)
        if li is None:
            return None
        key.append((k, li))
    if not key:
        return None
    table = solver.compiled
    ma = table.get(None)
    if ma is None:
        ma = table[None] = ModelArrays(model)
    kt = tuple(key)
    b = table.get(kt)
    if b is None:
        if len(table) >= _CACHE_SIZE:
            table.clear()
            table[None] = ma
        b = table[kt] = Bound(ma, model, kt)
    return Call(ma, b, tasks)


# ---------------------------------------------------------------------------- the calls

def step(kn: ModuleType, c: Call, q: F64, damping: float, lm_damping: float,
         max_step: float) -> tuple[float, int, F64]:
    """One ik_step from ``q`` (float64, dof entries; moved into the limits first): (E at q,
    status, the next q); status 1: the next q is not finite, 2: q has an entry that is not
    finite or beyond +-1e9 (the caller's checks say which)."""
    qa = q.copy()
    qn = np.empty_like(qa)
    E, status = kn.ik_step(*c.args, qa, damping, lm_damping, max_step, qn)
    return E, status, qn


def polish(kn: ModuleType, c: Call, q: F64, damping: float, max_step: float, tol2: float,
           iterations: int) -> tuple[int, float]:
    """solve_ik's plain LM iterations from ``q`` (in place): (iterations run, E)."""
    st = np.zeros(2)
    n = kn.polish(*c.args, q, damping, max_step, tol2, iterations, st)
    return int(n), float(st[0])


def errors(kn: ModuleType, c: Call, q: F64) -> tuple[float, list[float]]:
    """(E, each task's squared residual) at ``q``."""
    err2 = np.empty(c.b.nt)
    E = kn.errors(*c.args, q, err2)
    return float(E), err2.tolist()


def solve(kn: ModuleType, c: Call, q: F64, restart_q: Any, tol2: float, it: int,
          max_iterations: int, damping: float, max_step: float, max_restarts: int,
          seed: int, polish_iterations: int) -> tuple[F64, int, int]:
    """solve_ik's attempts and restarts from ``q`` (a within-limits start, ``it`` iterations
    already run): (the best q, iterations, restarts). ``restart_q(rng, restart, best, start,
    moved)`` is solve_ik's draw of a restart's start."""
    b = c.b
    start = q.tolist()
    E0, err2 = errors(kn, c, q)
    worst0 = max(err2)
    best_q = q.copy()
    state = np.array([float(it), E0, E0, worst0])
    restarts = 0
    minima: list[float] = []
    same = 0
    rng: np.random.Generator | None = None
    cur = q.copy()
    while True:
        code = kn.attempt(*c.args, cur, damping, max_step, tol2, max_iterations, state, best_q)
        if code == kn.CONVERGED or code == kn.SPENT:
            break
        E = float(state[2])
        if code == kn.STALLED:
            if any(abs(E - m) <= 1e-6 * m for m in minima):
                same += 1
            minima.append(E)
        if restarts >= max_restarts or same >= 2:
            break
        restarts += 1
        if rng is None:
            rng = np.random.default_rng(seed)
        cur = np.array(restart_q(rng, restarts, best_q.tolist(), start, b.qcols),
                       dtype=np.float64)
    if state[2] < state[1]:
        best_q = cur
    it = int(state[0])
    _E, err2 = errors(kn, c, best_q)
    if max(err2) > tol2:
        n, _E = polish(kn, c, best_q, damping, max_step, tol2, polish_iterations)
        it += n
    return best_q, it, restarts
