"""The float task path (armik.core.fasttasks: generated FK, per-column float Jacobians of Pin,
Orient, Aim and Posture, the written-out Cholesky) computes what armik.core.reference defines:
errors, the stacked Jacobian and the limited step, to 1e-12, on hypothesis-generated trees and
task mixes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import ik
from armik.core import reference as ref
from armik.core.fasttasks import FastTaskProblem, supports
from armik.core.linsolve import FULL_MAX, SMALL_N, solve_spd, solve_spd_full
from armik.core.so3 import exp_so3, jr_inv9, log9, log_so3, right_jacobian_inverse_so3
from armik.core.spec import JointKind
from armik.core.taskproblem import TaskProblem
from armik.errors import IKError
from tests.helpers.strategies import models


def stiffened(model, data):
    """``model`` with a drawn stiffness on every joint (its columns are then scaled)."""
    stiff = data.draw(st.lists(st.floats(0.05, 50.0), min_size=len(model.spec.joints),
                               max_size=len(model.spec.joints)))
    return armik.Model(replace(model.spec, joints=tuple(
        replace(j, stiffness=s) for j, s in zip(model.spec.joints, stiff))))


def draw_tasks(model, data, rng, max_tasks):
    """1..``max_tasks`` tasks of every kind (Pin, Orient, Aim, Posture) on drawn links."""
    kinds = data.draw(st.lists(st.sampled_from(["pin", "orient", "aim", "posture"]),
                               min_size=1, max_size=max_tasks))
    links = data.draw(st.lists(st.sampled_from(model.link_names[1:]), min_size=len(kinds),
                               max_size=len(kinds)))
    return _random_tasks(model, rng, kinds, links)


def draw_q(model, data, rng, at_limits=True):
    """A q within the limits; with ``at_limits``, maybe some entries exactly at a limit, as
    after earlier steps."""
    q = rng.uniform(model.limits.lower, model.limits.upper)
    if at_limits and data.draw(st.booleans()):
        pick = rng.random(model.dof) < 0.4
        q[pick] = np.where(rng.random(model.dof) < 0.5, model.limits.lower,
                           model.limits.upper)[pick]
    return q


def _random_tasks(model, rng, kinds, links):
    poses = model.forward(rng.uniform(model.limits.lower, model.limits.upper))
    tasks = []
    for kind, lk in zip(kinds, links):
        w = float(rng.uniform(0.3, 3.0))
        if kind == "pin":
            tasks.append(armik.Pin(lk, rng.normal(size=3) * 0.05 * (rng.random() < 0.7),
                                   poses[lk][:3, 3] + rng.normal(size=3) * 0.05, weight=w))
        elif kind == "orient":
            tasks.append(armik.Orient(lk, poses[lk][:3, :3] @ exp_so3(rng.normal(size=3)), w))
        elif kind == "aim":
            tasks.append(armik.Aim(lk, rng.normal(size=3), rng.normal(size=3), w))
        else:
            tasks.append(armik.Posture(rng.uniform(model.limits.lower, model.limits.upper),
                                       rng.uniform(0.0, 0.1, size=model.dof)))
    return tasks


@settings(max_examples=150, deadline=None)
@given(models(max_links=9), st.data())
def test_fast_task_step_equals_the_reference_step_on_random_trees_and_mixes(model, data):
    seed = data.draw(st.integers(0, 2**31))
    if data.draw(st.booleans()):  # joint stiffness: the columns are scaled
        model = stiffened(model, data)
    rng = np.random.default_rng(seed)
    tasks = draw_tasks(model, data, rng, 4)
    q = draw_q(model, data, rng)
    assert supports(model, tasks)
    fast, slow = FastTaskProblem(model, tasks), TaskProblem(model, tasks)
    fev, sev = fast.evaluate(q.tolist()), slow.evaluate(q.tolist())
    np.testing.assert_allclose(fev.e, sev.e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fev.E, sev.E, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fev.E_targets, sev.E_targets, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fev.err2, sev.err2, rtol=1e-12, atol=1e-15)
    J = slow.columns(sev)
    cols = fast.plan.qcols
    np.testing.assert_allclose(fast.jacobian(fev), J[:, cols], rtol=0, atol=1e-12)
    others = np.setdiff1d(np.arange(model.dof), cols)
    assert not J[:, others].any()  # the columns the plan leaves out are zero in the reference
    max_step = float(rng.choice([0.05, 0.2, 1.2]))
    if data.draw(st.booleans()):
        fast.set_speed_caps(0.01)
        slow.set_speed_caps(0.01)
    lam = 1e-3 + sev.E
    got = np.array(fast.step(fev, fast.columns(fev), lam, max_step))
    want = np.array(slow.step(sev, J, lam, max_step))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert model.limits.contains(got)


@settings(max_examples=150, deadline=None)
@given(models(max_links=9, kinds=(JointKind.REVOLUTE, JointKind.PRISMATIC, JointKind.FIXED)),
       st.data())
def test_generated_direction_equals_the_reference_direction(model, data):
    """Pin/Orient/Aim mixes on revolute and prismatic chains take the generated first solve
    (armik.core.taskgen): its rows are the reference's stacked Jacobian and its direction the
    reference's damped least-squares direction (both forms, stiffness-scaled), to 1e-12; so
    are its re-solves with columns locked at limits."""
    seed = data.draw(st.integers(0, 2**31))
    if data.draw(st.booleans()):
        stiff = data.draw(st.lists(st.floats(0.05, 50.0), min_size=len(model.spec.joints),
                                   max_size=len(model.spec.joints)))
        model = armik.Model(replace(model.spec, joints=tuple(
            replace(j, stiffness=s) for j, s in zip(model.spec.joints, stiff))))
    kinds = data.draw(st.lists(st.sampled_from(["pin", "orient", "aim"]), min_size=1,
                               max_size=4))
    links = data.draw(st.lists(st.sampled_from(model.link_names[1:]), min_size=len(kinds),
                               max_size=len(kinds)))
    rng = np.random.default_rng(seed)
    tasks = _random_tasks(model, rng, kinds, links)
    q = rng.uniform(model.limits.lower, model.limits.upper)
    fast, slow = FastTaskProblem(model, tasks), TaskProblem(model, tasks)
    assert fast.plan.direction is not None
    fev, sev = fast.evaluate(q.tolist()), slow.evaluate(q.tolist())
    lam = float(rng.choice([1e-9, 1e-3])) + sev.E
    raw, rows = fast.plan.direction(fev.Rs, fev.ps, fast._gains(fev), fast.sw, fev.e, lam)
    J = slow.columns(sev)
    cols = fast.plan.qcols
    np.testing.assert_allclose(np.array(rows).reshape(len(fev.e), len(cols)), J[:, cols],
                               rtol=0, atol=1e-12)
    want = ref.direction(J, np.array(sev.e), lam, model.stiffness, cols)
    np.testing.assert_allclose(raw, want[cols], rtol=0,
                               atol=1e-12 * max(1.0, np.abs(want).max(initial=0.0)))
    assert fast.columns(fev) is None  # the step forms its first solve itself
    # the active set's re-solves: some columns locked, another residual
    pl = fast.plan
    locked = rng.random(len(cols)) < 0.4
    keep = [0.0 if lk else 1.0 for lk in locked]
    res = (np.array(sev.e) + rng.normal(size=len(sev.e)) * 0.01).tolist()
    free = [c for c, lk in zip(cols, locked) if not lk]
    solve = pl.resolver(len(free))
    got = solve(fev.Rs, fev.ps, fast._gains(fev), fast.sw, res, lam, keep)[0]
    want = ref.direction(J, np.array(res), lam, model.stiffness, free)
    np.testing.assert_allclose(got, want[cols], rtol=0,
                               atol=1e-12 * max(1.0, np.abs(want).max(initial=0.0)))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.2, 3.2), min_size=3, max_size=3))
def test_float_log_and_inverse_right_jacobian_equal_so3(phi):
    R = exp_so3(phi)
    np.testing.assert_allclose(log9(tuple(R.ravel())), log_so3(R), rtol=0, atol=1e-13)
    e = log_so3(R)  # principal (angle <= pi): where the Orient task evaluates it
    np.testing.assert_allclose(np.array(jr_inv9(*e)).reshape(3, 3),
                               right_jacobian_inverse_so3(e), rtol=0, atol=1e-12)


def test_a_task_type_of_the_callers_runs_on_the_reference():
    m = armik.load_model("planar3")

    class Half(armik.Pin):  # a subclass: not exactly one of the built-in types
        pass

    tasks = [Half("tip", (0, 0, 0), (0.2, 0.1, 0.0)), armik.Posture(m.rest_pose(), 0.01)]
    assert not supports(m, tasks)
    assert isinstance(ik._problem(ik.Solver(m), tasks), TaskProblem)
    assert math.isfinite(armik.solve_ik(m, tasks).error)


@pytest.mark.parametrize("source", ["ur5", "panda"])
def test_full_pose_solves_take_the_float_path_and_reach_1e6(source):
    """Random reachable full poses (seed 3's fourth Panda goal needed 10 restarts: it failed
    at the pins' budget of 150 iterations and 8 restarts)."""
    m = armik.load_model(f"benchmarks/urdf/{source}.urdf")
    rng = np.random.default_rng(3)
    for _ in range(5):
        T = m.forward(rng.uniform(m.limits.lower, m.limits.upper))["tool0"]
        tasks = list(armik.full_pose("tool0", T))
        assert isinstance(ik._problem(ik.Solver(m), tasks), FastTaskProblem)
        res = armik.solve_ik(m, tasks)
        got = m.forward(res.q)["tool0"]
        assert res.converged
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) <= 1e-6
        assert np.linalg.norm(log_so3(T[:3, :3] @ got[:3, :3].T)) <= 1e-6
        assert m.limits.contains(res.q)
        assert res.iterations <= 400 and res.restarts <= 24


def test_the_solver_owns_the_compiled_code_and_the_model_holds_none(floats):
    m = armik.load_model("planar10")
    before = set(vars(m))
    solver = ik.Solver(m)
    pins = [armik.Pin("tip", (0, 0, 0), (0.3, 0.4, 0.0))]
    a = armik.solve_ik(solver, pins)
    assert len(solver.structures) == 1 and not solver.plans
    armik.ik_step(solver, [*pins, armik.Orient("tip", (0.0, 0.0, 0.3))], a.q)
    assert len(solver.plans) == 1
    # the same answers as the free functions (which use the one solver kept per model)
    b = armik.solve_ik(m, pins)
    np.testing.assert_array_equal(a.q, b.q)
    assert ik.solver_for(m) is ik.solver_for(m) and ik.solver_for(m) is not solver
    assert ik.solver_for(solver) is solver
    assert set(vars(m)) == before  # nothing stored on the (immutable) model
    with pytest.raises(IKError, match="IK needs a Model"):
        armik.solve_ik("planar10", pins)  # type: ignore[arg-type]


@settings(max_examples=120, deadline=None)
@given(st.integers(1, FULL_MAX), st.integers(0, 2**31), st.sampled_from([1e-9, 1e-3, 1.0]))
def test_written_out_cholesky_equals_the_loop_and_numpy(n, seed, lam):
    """solve_spd_full (what the task path solves with) does solve_spd's operations in its
    order: bit-equal to it up to SMALL_N (where solve_spd loops in floats), and equal to numpy's
    solve to rounding at every size it covers."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n + 2))
    A = M @ M.T + lam * np.eye(n)
    b = rng.normal(size=n)
    got = solve_spd_full(A.ravel().tolist(), b.tolist())
    if n <= SMALL_N:
        assert got == solve_spd(A.tolist(), b.tolist())
    want = np.linalg.solve(A, b)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max() + 1e-12)
