"""The plain-float group normal matrix (build, downdate, solve) and the unrolled SPD solvers."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import normal_equations
from armik.core.dls import Problem
from armik.core.linsolve import SMALL_N, SPD_SOLVERS, solve_spd
from tests.helpers.strategies import models, q_within

HANDS = ("hand_l", "hand_r")


@functools.cache
def humanoid():
    """The humanoid, loaded once: a Model is immutable, and the solver memoises the Structure
    (generated FK and Jacobian code) per model and pinned links, so the examples below share
    one compile instead of paying ~0.5 s of code generation each; every example still builds
    its own Problem, pins, q and J J^T."""
    return armik.load_model("humanoid")


def hands_problem(seed):
    m = humanoid()
    rng = np.random.default_rng(seed)
    q = rng.uniform(*m.limits.sampling_bounds())
    pins = [armik.Pin(lk, rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5,
                      weight=float(rng.uniform(0.2, 5.0))) for lk in HANDS]
    prob = Problem(m, pins)
    ev = prob.evaluate(q.tolist())
    return m, prob, ev, prob.columns(ev), rng


def dense_S(prob, cols, locked):
    """J J^T (unweighted) over the free compact columns, densely with numpy."""
    st = prob.st
    J = np.zeros((3 * len(cols), st.nc))
    for k, (idx, ck) in enumerate(zip(st.idx, cols)):
        for c, col in zip(idx, ck):
            if c not in locked:
                J[3 * k:3 * k + 3, c] = col
    return J @ J.T


def lower(S):
    return np.array([S[i][j] for i in range(len(S)) for j in range(i + 1)])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(0, 8))
def test_build_and_downdate_equal_dense_normal_matrix(seed, n_locked):
    _m, prob, _ev, cols, rng = hands_problem(seed)
    lay = prob.st.layouts[0]
    assert lay is not None and lay.m == 6
    locked = set(rng.choice(prob.st.nc, size=n_locked, replace=False).tolist())
    S = normal_equations.build(lay, cols, None)
    np.testing.assert_allclose(S, lower(dense_S(prob, cols, set())), rtol=0, atol=1e-12)
    # the generated Jacobian code forms the same sums in the same order
    assert prob._normal[0][1] == S
    for c in locked:
        normal_equations.downdate(lay, S, cols, c)
    want = lower(dense_S(prob, cols, locked))
    np.testing.assert_allclose(S, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(normal_equations.build(lay, cols, locked), want, rtol=0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31))
def test_re_solve_after_locking_equals_a_fresh_solve(seed):
    """direction() on the same columns with more entries locked downdates its kept J J^T; the
    result equals a solve built from scratch with those entries locked, to rounding: 1e-11
    relative to the step (lam >= 1e-4 as in ik_step, where lam >= damping + E, so cond(A)
    <= ~1e4; the differences are ~1e-16 * cond)."""
    m, prob, ev, cols, rng = hands_problem(seed)
    lam = 10.0 ** rng.uniform(-4, -1)
    prob.direction(cols, ev.res, lam, None)
    locked: set[int] = set()
    for _round in range(3):
        locked |= set(rng.choice(prob.st.nc, size=3, replace=False).tolist())
        got = prob.direction(cols, ev.res, lam, set(locked), {0}, [0.0] * prob.st.nc)
        fresh = Problem(m, [armik.Pin(lk, p[1], p[2], p[3]) for lk, p in zip(HANDS, prob.pins)])
        want = fresh.direction(cols, ev.res, lam, set(locked))
        scale = max(1.0, float(np.abs(want).max()))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * scale)
        assert all(got[c] == 0.0 for c in locked)


@pytest.mark.parametrize("n", sorted(SPD_SOLVERS))
def test_unrolled_spd_solver_is_solve_spd_written_out(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        M = rng.normal(size=(n, n + 2))
        A = M @ M.T + 10.0 ** rng.uniform(-8, 0) * np.eye(n)
        b = rng.normal(size=n)
        got = SPD_SOLVERS[n](lower(A).tolist(), b.tolist())
        if n <= SMALL_N:  # where solve_spd loops in floats: the same operations, same order
            assert got == solve_spd(A.tolist(), b.tolist())
        want = np.linalg.solve(A, b)  # beyond, solve_spd is numpy's: equal to rounding
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max() + 1e-12)
        np.testing.assert_allclose(A @ np.array(got), b, atol=1e-8 * np.abs(A).max())


def test_unrolled_spd_solver_stays_finite_on_a_singular_matrix():
    A = np.ones((6, 6))
    x = SPD_SOLVERS[6](lower(A).tolist(), [1.0] * 6)
    assert all(np.isfinite(x))


@pytest.mark.parametrize("name,links", [
    ("humanoid", ("hand_l", "hand_r", "foot_l", "foot_r")),
    ("planar10", ("tip",)),
    ("hand", ("index_tip", "middle_tip", "thumb_tip")),  # 9 rows
    ("hand", ("index_tip", "middle_tip", "ring_tip", "pinky_tip", "thumb_tip")),  # 15: numpy
])
def test_generated_normals_equal_build_for_every_group(name, links):
    m = armik.load_model(name)
    rng = np.random.default_rng(4)
    q = rng.uniform(*m.limits.sampling_bounds())
    pins = [armik.Pin(lk, rng.normal(size=3) * 0.02, rng.normal(size=3)) for lk in links]
    prob = Problem(m, pins)
    cols = prob.columns(prob.evaluate(q.tolist()))
    for g, (comp, lay) in enumerate(zip(prob.st.components, prob.st.layouts)):
        if lay is None:
            assert g not in prob._normal and 3 * len(comp) > normal_equations.MAX_ROWS
            continue
        assert prob._normal[g][0] is cols
        assert prob._normal[g][1] == normal_equations.build(lay, [cols[k] for k in comp], None)


@settings(max_examples=80, deadline=None)
@given(models(max_links=8), st.integers(0, 2**31), st.data())
def test_generated_normals_equal_build_on_random_trees(model, seed, data):
    n = len(model.links)
    links = data.draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=3))
    rng = np.random.default_rng(seed)
    pins = [armik.Pin(model.link_names[li], rng.normal(size=3) * 0.1, rng.normal(size=3),
                      weight=float(rng.uniform(0.5, 2.0))) for li in links]
    prob = Problem(model, pins)
    cols = prob.columns(prob.evaluate(q_within(model, seed).tolist()))
    for g, (comp, lay) in enumerate(zip(prob.st.components, prob.st.layouts)):
        if lay is not None:
            assert prob._normal[g][1] == normal_equations.build(lay, [cols[k] for k in comp], None)
