"""Inverse kinematics entry points: one incremental step and a full solve to tolerance.

Both take any list of tasks (:class:`~armik.core.pins.Pin`, :class:`~armik.core.tasks.Orient`,
:class:`~armik.core.tasks.Aim`, :class:`~armik.core.tasks.Posture`). The step itself is defined
by :mod:`armik.core.reference` (stacked weighted tasks, stiffness-weighted damping, the m < n
form, the step clamp and the active-set treatment of limits); position pins take the fast path
:mod:`armik.core.dls` and any other mix of the built-in tasks :mod:`armik.core.fasttasks`, both
tested equal to it.

The code compiled for a model (per set of pinned links, per task mix) belongs to a
:class:`~armik.core.solver.Solver`; the functions keep one solver per model (weakly held), and
take a Solver in place of the model too. The model holds none of it.

``lam = damping + lm_damping * E`` with ``E = sum_k w_k |e_k|^2`` (error-scaled,
Levenberg-Marquardt style): large errors (unreachable or far targets) are damped hard, so they
settle at the closest point without jitter; small errors get Gauss-Newton steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armik.core import checks, jit
from armik.core.dls import Eval, Problem
from armik.core.fasttasks import FastEval, FastTaskProblem, supports
from armik.core.limits import TWO_PI
from armik.core.pins import Pin
from armik.core.solver import Solver, solver_for
from armik.core.taskproblem import TaskEval, TaskProblem
from armik.core.tasks import Aim, Orient
from armik.core.tree import Model
from armik.errors import IKError

AnyProblem = Problem | FastTaskProblem | TaskProblem
AnyEval = Eval | FastEval | TaskEval

F64 = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class IKResult:
    """Outcome of :func:`solve_ik`. ``errors`` has one entry per target task (every task but
    postures), in task order: the distance [m] of a Pin, the angle [rad] of an Orient or Aim;
    ``error`` is the largest (0 when there is none); ``q`` is always within the model's limits
    and finite."""

    q: F64
    converged: bool
    iterations: int
    error: float
    errors: tuple[float, ...]
    restarts: int = 0


def _start(model: Model, q: Sequence[float] | F64 | None) -> list[float]:
    """The start ``q`` as a list of floats, checked (numbers, shape, each finite) and moved
    into the limits; the rest pose when ``q`` is None."""
    if q is None:
        return model.rest_pose().tolist()  # type: ignore[no-any-return]
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (model.dof,):
        # the common case (a float vector of the right size) checked in one pass over a list;
        # anything it does not pass goes through the checks below for their message
        qv = q.tolist()
        if all(map(math.isfinite, qv)) and max(map(abs, qv), default=0.0) <= checks.MAX_Q:
            return model.project_list(qv)
    qv = checks.q_vector(q, model.dof, model.q_names, model.name)
    return checks.q_bounded(model.project_list(qv), model.q_names)


def _problem(model: Model | Solver, tasks: Sequence[object]) -> AnyProblem:
    """The tasks bound to the model of ``model``'s solver: the fast path for position pins,
    the float task path for any other mix of the built-in tasks, else (a task type of the
    caller's) the reference."""
    solver = solver_for(model)
    model = solver.model
    if type(tasks) is not list and type(tasks) is not tuple and not isinstance(tasks, Sequence):
        try:
            tasks = list(tasks)
        except TypeError:
            raise IKError(f"tasks must be a list of Pin, Orient, Aim or Posture, got "
                          f"{type(tasks).__name__}") from None
    if not tasks or all(type(t) is Pin for t in tasks):
        return Problem(model, tasks, solver.structures)  # type: ignore[arg-type]
    if supports(model, tasks):
        return FastTaskProblem(model, tasks, solver.plans)
    return TaskProblem(model, tasks)


def _finite_E(E: float) -> float:
    """``E`` if the weighted error is finite, else IKError (it can only overflow for models
    or targets at absurd distances)."""
    if not math.isfinite(E):
        raise IKError("the pin errors overflow (targets or links at absurd distances); "
                      "use targets and models of a sane size [m]")
    return E


def _finite(ev: AnyEval) -> AnyEval:
    """``ev`` if its weighted error is finite, else IKError (:func:`_finite_E`)."""
    _finite_E(ev.E)
    return ev


def _finite_q(q: list[float], what: str) -> F64:
    """The list ``q`` as an array if every entry is finite, else IKError (never NaN out)."""
    if not all(map(math.isfinite, q)):
        raise IKError(f"{what} produced a non-finite q; the pins or model are at absurd "
                      f"distances (report this with the model and pins)")
    return np.array(q)


def ik_step(
    model: Model | Solver,
    tasks: Sequence[object],
    q: Sequence[float] | F64,
    damping: float = 1e-3,
    *,
    lm_damping: float = 1.0,
    max_step: float = 0.2,
    dt: float | None = None,
) -> F64:
    """One damped least-squares step from ``q`` for the tasks; returns a new q within limits.

    ``damping`` is the constant part of lam [m^2], ``lm_damping`` scales the error-dependent part
    (``lam = damping + lm_damping * sum(w |e|^2)``), ``max_step`` caps each |dq_i| [rad] or [m].
    With ``dt`` [s] (e.g. the frame time) each |dq_i| is also capped at the joint's velocity
    limit times dt; the step is scaled as a whole, so its direction is kept.
    """
    damping = checks.number(damping, "damping")
    lm_damping = checks.number(lm_damping, "lm_damping")
    max_step = checks.number(max_step, "max_step", lo_open=True, hi=1e3)
    if dt is not None:
        try:
            dt = checks.number(dt, "dt", lo_open=True)
        except IKError:
            raise IKError(f"dt must be a positive number of seconds, got {dt!r:.40}") from None
    solver = solver_for(model)
    model = solver.model
    kn = jit.kernels()
    call = None if kn is None else jit.bind(solver, tasks)
    if call is not None:
        assert kn is not None
        if dt is not None:
            call.set_speed_caps(dt)
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (model.dof,):
            qa = q  # checked and moved into the limits by the kernel
        else:
            qa = np.array(_start(model, q), dtype=np.float64)
        E, status, qn = jit.step(kn, call, qa, damping, lm_damping, max_step)
        if status == 2:  # _start raises, naming what is wrong
            E, status, qn = jit.step(kn, call, np.array(_start(model, q), dtype=np.float64),
                                     damping, lm_damping, max_step)
        _finite_E(E)
        return _finite_q([math.nan], "ik_step") if status else qn
    t0 = time.perf_counter()
    prob = _problem(solver, tasks)
    if dt is not None:
        prob.set_speed_caps(dt)
    ev = _finite(prob.evaluate(_start(model, q)))
    lam = damping + lm_damping * ev.E
    if not lam > 0.0 or not math.isfinite(lam):
        lam = 1e-12 if not lam > 0.0 else 1e300
    dq = prob.step(ev, prob.columns(ev), lam, max_step)  # type: ignore[arg-type]  # ev is prob's
    out = _finite_q(dq, "ik_step")
    jit.count(time.perf_counter() - t0)
    return out


# Levenberg-Marquardt schedule of solve_ik: lam = damping + mu * E
_MU_START = 0.1
_MU_MIN = 0.1
_MU_DOWN = 0.25
_MU_UP = 8.0
_WINDOW = 6  # iterations between stall checks
_ATTEMPT_ITERATIONS = 20  # an attempt that has not converged by then restarts
_SLOW = 0.5  # a window that keeps more than this fraction of E restarts
_POLISH_ITERATIONS = 40  # final iterations from the best attempt when none converged


def _polish(prob: AnyProblem, ev: AnyEval, damping: float, max_step: float, tol2: float,
            iterations: int = _POLISH_ITERATIONS) -> tuple[AnyEval, int]:
    """Plain LM iterations from the best attempt, without restarts: settles an unreachable or
    conflicting set of pins precisely at its closest point. Returns the result and the count."""
    mu = _MU_MIN
    fails = 0
    for n in range(1, iterations + 1):
        lam_E = ev.E if isinstance(ev, Eval) else ev.E_targets
        trial = prob.evaluate(prob.step(ev, prob.columns(ev), damping + mu * lam_E,  # type: ignore[arg-type]
                                        max_step))
        if trial.E < ev.E:
            ev = trial
            mu = max(mu * _MU_DOWN, 1e-6)
            fails = 0
            if max(ev.err2, default=0.0) <= tol2:
                return ev, n
        else:
            mu = min(mu * _MU_UP, 1e8)
            fails += 1
            if fails >= 4:
                return ev, n
    return ev, iterations


_SHAPE_ITERATIONS = 40  # iterations with the postures before the targets are solved alone
# default budgets: pins alone, and mixes with an orientation target (Orient, Aim)
_ITERATIONS, _RESTARTS = 150, 8
_TURN_ITERATIONS, _TURN_RESTARTS = 400, 24
_TURNS = (Orient, Aim)
_JIGGLE = 0.05  # [rad or m]: a floating figure's first restart moves each entry at most this


def _moved(prob: AnyProblem) -> Sequence[int]:
    """The q entries the problem's tasks move (those of the joints above their links)."""
    if isinstance(prob, Problem):
        return prob.st.qcols
    if isinstance(prob, FastTaskProblem):
        return prob.plan.qcols
    return prob.moved


def _restart_q(model: Model, rng: np.random.Generator, restart: int, best: list[float],
               start: list[float], moved: Sequence[int]) -> list[float]:
    """Where restart number ``restart`` (from 1) starts. A random q within the limits, from a
    window of at most one turn (or 2 pi m): [-pi, pi] where the limits are wider or infinite;
    the entries no task moves (``moved`` are those the tasks do) keep their start values, as
    a step leaves them (an arm no pin pulls is not flung to a random pose).

    A model with a floating root (free joints, :attr:`Model.floating`) is not thrown around the
    room: the root keeps the start's pose, and the first restart only jiggles the best q found
    so far, each entry by at most :data:`_JIGGLE` within its limits (the root's too). That
    frees a figure stalled at a singular straight limb (straight knees, whose columns cannot
    lower the pelvis) without forgetting its posture; later restarts draw the rest at random."""
    lim = model.limits
    keep = np.ones(model.dof, dtype=bool)
    keep[list(moved)] = False
    if model.floating and restart == 1:
        b = np.array(best)
        out = rng.uniform(np.maximum(lim.lower, b - _JIGGLE), np.minimum(lim.upper, b + _JIGGLE))
    else:
        lo = np.maximum(lim.lower, np.minimum(lim.upper, math.pi) - TWO_PI)
        hi = np.minimum(lim.upper, lo + TWO_PI)
        out = rng.uniform(lo, hi)
        keep[list(model.floating)] = True
    out[keep] = np.array(start)[keep]
    return out.tolist()  # type: ignore[no-any-return]


def solve_ik(
    model: Model | Solver,
    tasks: Sequence[object],
    q0: Sequence[float] | F64 | None = None,
    *,
    tol: float = 1e-6,
    max_iterations: int | None = None,
    damping: float = 1e-12,
    max_step: float = 1.2,
    max_restarts: int | None = None,
    seed: int = 0,
) -> IKResult:
    """Solve to tolerance: every target task within ``tol`` ([m] for pins, [rad] for Orient
    and Aim), q within limits.

    Levenberg-Marquardt iterations (a step is kept only if it lowers the weighted error ``E``;
    ``lam = damping + mu * E`` with ``mu`` adapting). When an attempt stalls (a window of
    iterations barely lowers ``E``) or runs out of its iteration budget away from the
    tolerance, the solve restarts from a random q within limits (seeded, so results repeat);
    the best q found is returned. When two attempts settle at the same error the pins are
    taken to be unreachable or conflicting, and the solve ends at that (weighted) closest point.
    ``iterations`` counts every iteration of every attempt (at most ``max_iterations``).

    ``max_iterations`` and ``max_restarts`` default to 150 and 8 when every target is a
    :class:`Pin`, and to 400 and 24 when an Orient or Aim is among them: under joint limits an
    orientation target has more local minima, so more attempts are needed (Panda, 400 random
    full poses from the rest pose: 97.2 % within 1e-6 m and 1e-6 rad at 150/8, 100 % at 400/24;
    the median solve is the same, only the rare hard goals use the larger budget).

    With a :class:`~armik.core.tasks.Posture` among the tasks, the solve first runs up to 40
    plain LM iterations on every task (the posture shapes where the targets are met), then
    solves the target tasks alone from there, to the tolerance (a posture is never a target).
    """
    tol = checks.number(tol, "tol", lo_open=True, hi=1.0)
    turns = (any(type(t) in _TURNS for t in tasks)
             if type(tasks) is list or type(tasks) is tuple or isinstance(tasks, Sequence)
             else True)
    if max_iterations is None:
        max_iterations = _TURN_ITERATIONS if turns else _ITERATIONS
    if max_restarts is None:
        max_restarts = _TURN_RESTARTS if turns else _RESTARTS
    max_iterations = checks.count(max_iterations, "max_iterations")
    damping = checks.number(damping, "damping")
    max_step = checks.number(max_step, "max_step", lo_open=True, hi=1e3)
    max_restarts = checks.count(max_restarts, "max_restarts")
    seed = checks.count(seed, "seed", hi=2**63 - 1)
    solver = solver_for(model)
    kn = jit.kernels()
    call = None if kn is None else jit.bind(solver, tasks)
    if call is not None:
        assert kn is not None
        return _solve_compiled(kn, call, solver, q0, tol * tol, max_iterations, damping,
                               max_step, max_restarts, seed)
    t0 = time.perf_counter()
    res = _solve_float(solver, tasks, q0, tol * tol, max_iterations, damping, max_step,
                       max_restarts, seed)
    jit.count(time.perf_counter() - t0)
    return res


def _solve_compiled(kn: Any, call: jit.Call, solver: Solver, q0: Sequence[float] | F64 | None,
                    tol2: float, max_iterations: int, damping: float, max_step: float,
                    max_restarts: int, seed: int) -> IKResult:
    """:func:`solve_ik` on the compiled kernels (:mod:`armik.core.jit`): the same algorithm as
    :func:`_solve_float`, its loops in machine code."""
    model = solver.model
    q = np.array(_start(model, q0), dtype=np.float64)
    _finite_E(jit.errors(kn, call, q)[0])
    it = 0
    if not all(call.b.hard):
        it, _E = jit.polish(kn, call, q, damping, max_step, -1.0,
                            min(_SHAPE_ITERATIONS, max_iterations))
        targets = [t for t, h in zip(call.tasks, call.b.hard) if h]
        if not targets:
            return IKResult(q=_finite_q(q.tolist(), "solve_ik"), converged=True,
                            iterations=it, error=0.0, errors=())
        shaped = jit.bind(solver, targets)
        assert shaped is not None  # the same tasks without their postures
        call = shaped
        _finite_E(jit.errors(kn, call, q)[0])

    def restart(rng: np.random.Generator, n: int, best: list[float], start: list[float],
                moved: Sequence[int]) -> list[float]:
        return _restart_q(model, rng, n, best, start, moved)

    best_q, it, restarts = jit.solve(kn, call, q, restart, tol2, it, max_iterations, damping,
                                     max_step, max_restarts, seed, _POLISH_ITERATIONS)
    _E, err2 = jit.errors(kn, call, best_q)
    errors = tuple(math.sqrt(e) for e in err2)
    return IKResult(
        q=_finite_q(best_q.tolist(), "solve_ik"),
        converged=max(err2) <= tol2,
        iterations=it,
        error=max(errors),
        errors=errors,
        restarts=restarts,
    )


def _solve_float(solver: Solver, tasks: Sequence[object], q0: Sequence[float] | F64 | None,
                 tol2: float, max_iterations: int, damping: float, max_step: float,
                 max_restarts: int, seed: int) -> IKResult:
    """:func:`solve_ik` on the float path (the fast Problem / FastTaskProblem, or the
    reference for task types of the caller's)."""
    model = solver.model
    prob = _problem(solver, tasks)
    rng: np.random.Generator | None = None
    start_q = _start(model, q0)
    ev = _finite(prob.evaluate(start_q))
    it = 0
    if not isinstance(prob, Problem) and not all(prob.hard):
        ev, it = _polish(prob, ev, damping, max_step, -1.0,
                         min(_SHAPE_ITERATIONS, max_iterations))
        targets = [t for t, h in zip(prob.tasks, prob.hard) if h]
        if not targets:
            return IKResult(q=_finite_q(ev.q, "solve_ik"), converged=True, iterations=it,
                            error=0.0, errors=())
        prob = _problem(solver, targets)
        ev = _finite(prob.evaluate(ev.q))
        start_q = ev.q  # what restarts keep: the shaped pose
    best = ev
    mu = _MU_START
    restarts = 0
    attempt_it = 0
    window_E = ev.E
    window_q = ev.q
    minima: list[float] = []
    same_minimum = 0
    while max(ev.err2) > tol2 and it < max_iterations:
        it += 1
        attempt_it += 1
        qn = prob.step(ev, prob.columns(ev), damping + mu * ev.E, max_step)  # type: ignore[arg-type]
        trial = prob.evaluate(qn)
        if trial.E < ev.E:
            ev = trial
            mu = max(mu * _MU_DOWN, _MU_MIN)
            if ev.E < best.E:
                best = ev
        else:
            mu = min(mu * _MU_UP, 1e8)
        if attempt_it % _WINDOW and attempt_it < _ATTEMPT_ITERATIONS:
            continue
        # stalled: the window took off less than 0.01 % of the error, or less than 0.1 %
        # while no entry of q moved by more than 1e-6
        stalled = ev.E > (1.0 - 1e-4) * window_E or (
            ev.E > (1.0 - 1e-3) * window_E
            and max(abs(a - b) for a, b in zip(ev.q, window_q)) < 1e-6
        )
        slow = ev.E > _SLOW * window_E
        window_E = ev.E
        window_q = ev.q
        if max(ev.err2) <= tol2 or not (stalled or slow or attempt_it >= _ATTEMPT_ITERATIONS):
            continue
        if stalled:
            if any(abs(ev.E - e) <= 1e-6 * e for e in minima):
                same_minimum += 1  # an attempt settled where an earlier one did
            minima.append(ev.E)
        if restarts >= max_restarts or same_minimum >= 2:
            break
        restarts += 1
        if rng is None:
            rng = np.random.default_rng(seed)
        ev = prob.evaluate(_restart_q(model, rng, restarts, best.q, start_q, _moved(prob)))
        mu = _MU_START
        attempt_it = 0
        window_E = ev.E
        window_q = ev.q
    if ev.E < best.E:
        best = ev
    if max(best.err2) > tol2:
        best, extra = _polish(prob, best, damping, max_step, tol2)
        it += extra
    errors = tuple(math.sqrt(e) for e in best.err2)
    return IKResult(
        q=_finite_q(best.q, "solve_ik"),
        converged=max(best.err2) <= tol2,
        iterations=it,
        error=max(errors),
        errors=errors,
        restarts=restarts,
    )
