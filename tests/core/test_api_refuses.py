"""The public kinematics API refuses bad numbers with IKError/ConfigError and never returns NaN
or inf (issue 11, item 2)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.core import codegen
from armik.core import kernel as K
from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec
from armik.errors import ConfigError, IKError
from tests.helpers.strategies import models

P3 = armik.load_model("planar3")
PIN = armik.Pin("tip", (0, 0, 0), (0.1, 0.2, 0.0))


@pytest.mark.parametrize("q0,match", [
    ([math.inf, -math.inf, 0.0], r"q contains NaN or inf \(at j1, j2\)"),  # fsum raised
    ([math.nan, 0.0, 0.0], r"q contains NaN or inf \(at j1\)"),
    ([[0.0, 0.0, 0.0]], r"q has shape \(1, 3\) instead of entries"),
    (["a", 0.0, 0.0], r"q must be 3 numbers"),
    ([0.0, 0.0], r"q has 2 entries, model 'planar3' needs 3"),
])
def test_bad_q_is_refused_by_solve_ik_and_ik_step(q0, match):
    with pytest.raises(IKError, match=match):
        armik.solve_ik(P3, [PIN], q0)
    with pytest.raises(IKError, match=match):
        armik.ik_step(P3, [PIN], q0)


def test_a_huge_finite_q0_is_moved_into_the_limits_not_an_overflow():
    res = armik.solve_ik(P3, [PIN], [1e308, -1e308, 1e308])  # fsum raised OverflowError
    assert res.converged and res.error <= 1e-6
    assert P3.limits.contains(res.q) and np.all(np.isfinite(res.q))


@pytest.mark.parametrize("kwargs,match", [
    # was a ZeroDivisionError
    (dict(max_step=-2.0), r"max_step must be a finite number > 0 and <= 1000, got -2"),
    (dict(max_step=0.0), r"max_step must be a finite number > 0"),
    (dict(damping=-1.0), r"damping must be a finite number >= 0"),
    (dict(damping=math.nan), r"damping must be a finite number >= 0"),
    (dict(lm_damping=math.inf), r"lm_damping must be a finite number >= 0"),
    (dict(dt=-0.01), r"dt must be a positive number of seconds"),
    (dict(damping="x"), r"damping must be a number"),
])
def test_bad_ik_step_settings_are_refused(kwargs, match):
    with pytest.raises(IKError, match=match):
        armik.ik_step(P3, [PIN], P3.rest_pose(), **kwargs)


@pytest.mark.parametrize("kwargs,match", [
    (dict(tol=-1.0), r"tol must be a finite number > 0 and <= 1, got -1"),  # "converged"
    (dict(tol=0.0), r"tol must be a finite number > 0"),
    (dict(tol=math.nan), r"tol must be a finite number > 0"),
    (dict(damping=-1e-3), r"damping must be a finite number >= 0"),
    (dict(max_step=math.inf), r"max_step must be a finite number > 0"),
    (dict(max_iterations=-1), r"max_iterations must be a whole number from 0"),
    (dict(max_iterations=2.5), r"max_iterations must be a whole number"),
    (dict(max_restarts=True), r"max_restarts must be a whole number"),
    (dict(seed=-3), r"seed must be a whole number from 0"),
])
def test_bad_solve_ik_settings_are_refused(kwargs, match):
    with pytest.raises(IKError, match=match):
        armik.solve_ik(P3, [PIN], **kwargs)


def test_a_target_at_an_absurd_distance_is_refused_not_nan():
    with pytest.raises(IKError, match=r"Pin target must be finite, each within \+-1e\+06 m"):
        armik.Pin("tip", (0, 0, 0), (1e154, 0.0, 0.0))  # gave q = [nan, nan] with damping 0
    with pytest.raises(IKError, match=r"Pin point must be finite"):
        armik.Pin("tip", (0, 0, -2e6), (0, 0, 0))
    with pytest.raises(IKError, match=r"Pin weight must be a positive number up to 1e\+06"):
        armik.Pin("tip", (0, 0, 0), (0, 0, 0), weight=1e300)
    # the largest accepted target with damping 0: finite, within limits, error decreasing
    far = armik.Pin("tip", (0, 0, 0), (1e6, 1e6, 0.0))
    q1 = armik.ik_step(P3, [far], [0.1, 0.2, 0.3], damping=0.0)
    res = armik.solve_ik(P3, [far], damping=0.0)
    for q in (q1, res.q):
        assert np.all(np.isfinite(q)) and P3.limits.contains(q)
    assert not res.converged and math.isfinite(res.error)
    # the arm stretches towards the target: the closest reachable point is 0.9 m along
    # (1, 1); at 1e6 m the error-scaled damping makes the last 1e-5 m and 1e-3 rad slow
    tip = P3.forward(res.q)["tip"][:3, 3]
    assert np.linalg.norm(tip) == pytest.approx(0.9, abs=1e-4)
    assert abs(math.atan2(tip[1], tip[0]) - math.pi / 4) < 2e-3


def test_nan_q_gives_no_nan_transforms():
    for q in ([math.nan, 0, 0], [0, math.inf, 0]):
        with pytest.raises(IKError, match=r"q contains NaN or inf"):
            P3.forward(q)
        with pytest.raises(IKError, match=r"q contains NaN or inf"):
            P3.point_jacobian(q, "tip")
        with pytest.raises(IKError, match=r"q contains NaN or inf"):
            P3.point_position(q, "tip")
    with pytest.raises(IKError, match=r"point must be finite"):
        P3.point_jacobian([0, 0, 0], "tip", (math.inf, 0, 0))


def _chain(*origins, kind=JointKind.FIXED, lower=(), upper=()):
    links = tuple(LinkSpec(f"l{i}") for i in range(len(origins) + 1))
    joints = tuple(JointSpec(f"j{i}", kind, f"l{i}", f"l{i + 1}", (x, 0.0, 0.0),
                             lower=lower, upper=upper) for i, x in enumerate(origins))
    return ModelSpec("big", links, joints, source="big.toml")


def test_a_model_whose_frames_overflow_is_refused_at_build_naming_the_joint():
    # two fixed origins of 1e308 fold to inf: the generated code used to name `inf`
    with pytest.raises(ConfigError, match=r"big\.toml: joint 'j1'\.origin: the link frame "
                                          r"'l2' is not finite at the rest pose"):
        armik.Model(_chain(1e308, 1e308))
    with pytest.raises(ConfigError, match=r"joint 'j2'\.origin"):
        armik.Model(_chain(0.1, 1e308, 1e308, kind=JointKind.REVOLUTE, lower=(-1.0,),
                           upper=(1.0,)))
    with pytest.raises(ConfigError, match=r"joint 'j0'\.limits: limit range \[inf, inf\] "
                                          r"is empty"):
        armik.Model(_chain(0.1, kind=JointKind.REVOLUTE, lower=(math.inf,), upper=(math.inf,)))


def test_a_model_at_the_edge_of_overflow_gives_errors_not_nan():
    m = armik.Model(_chain(1e308))  # finite frames, but any error against it overflows
    np.testing.assert_array_equal(m.forward([])["l1"][:3, 3], [1e308, 0.0, 0.0])
    with pytest.raises(IKError, match=r"the pin errors overflow"):
        armik.solve_ik(m, [armik.Pin("l1", (0, 0, 0), (0, 0, 0))])
    # two opposite origins of 1e308 around a revolute joint: 0 at rest, 2e308 at q = pi
    fold = armik.Model(ModelSpec("fold", tuple(LinkSpec(f"l{i}") for i in range(4)), (
        JointSpec("a", JointKind.FIXED, "l0", "l1", (1e308, 0.0, 0.0)),
        JointSpec("r", JointKind.REVOLUTE, "l1", "l2", lower=(-4.0,), upper=(4.0,)),
        JointSpec("b", JointKind.FIXED, "l2", "l3", (-1e308, 0.0, 0.0)),
    )))
    np.testing.assert_array_equal(fold.forward([0.0])["l3"][:3, 3], [0.0, 0.0, 0.0])
    with pytest.raises(IKError, match=r"q puts a link at a non-finite place \(overflow\)"):
        fold.forward([math.pi])
    with pytest.raises(IKError, match=r"q puts a link at a non-finite place"):
        fold.point_position([math.pi], "l3")
    slide = armik.Model(_chain(0.0, kind=JointKind.PRISMATIC, lower=(-math.inf,),
                               upper=(math.inf,)))
    assert np.isfinite(slide.forward([1e9])["l1"]).all()
    with pytest.raises(IKError, match=r"q entry j0 = 1e\+308 is beyond \+-1e\+09"):
        slide.forward([1e308])
    with pytest.raises(IKError, match=r"q entry j0 = 1e\+308 is beyond"):
        armik.ik_step(slide, [armik.Pin("l1", (0, 0, 0), (0, 0, 1.0))], [1e308])


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_codegen_float_tokens_are_bit_exact_for_every_float(v):
    for fold in (True, False):  # a constant of the syntax tree, or a name bound to the float
        fn = codegen.compile_source(f"def f():\n    return {codegen.num(v)}\n", "f", {}, fold)
        assert struct.pack(">d", fn()) == struct.pack(">d", v)
    assert codegen.readable(codegen.num(v)) == repr(v)


def test_generated_fk_does_not_depend_on_float_repr():
    """Records whose constants fold to inf compile and run (bit-exact inf, no NameError)."""
    recs = [(K.K_FIXED, 0, 1, 0, 1e308, 0.0, 0.0, None, -1, 0.0, 0.0, 1.0),
            (K.K_FIXED, 1, 2, 0, 1e308, 0.0, 0.0, None, -1, 0.0, 0.0, 1.0)]
    gen = codegen.compile_fk(recs)
    Rs, ps = [K.IDENTITY9] * 3, [K.ZERO3] * 3
    gen.fn([], Rs, ps)
    assert ps[2] == (math.inf, 0.0, 0.0) and "inf" in gen.source


any_float = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=100, deadline=None)
@given(models(max_links=6), st.data())
def test_finite_in_finite_or_ikerror_out(model, data):
    """Any q (any floats) and any pin numbers: IKError, or finite output (within limits for
    the solvers). Never NaN, never another exception."""
    q = data.draw(st.lists(any_float, min_size=model.dof, max_size=model.dof))
    link = data.draw(st.sampled_from(model.link_names))
    target = data.draw(st.tuples(any_float, any_float, any_float))
    damping = data.draw(st.floats(0.0, 1.0))
    calls = [
        lambda: model.forward(q)[link],
        lambda: model.point_jacobian(q, link, (0.05, 0.0, 0.0)),
        lambda: armik.ik_step(model, [armik.Pin(link, (0.05, 0, 0), target)], q,
                              damping=damping),
        lambda: armik.solve_ik(model, [armik.Pin(link, (0.05, 0, 0), target)], q,
                               damping=0.0, max_iterations=20).q,
    ]
    for k, call in enumerate(calls):
        try:
            out = call()
        except IKError:
            continue
        assert np.all(np.isfinite(out))
        if k >= 2:
            assert model.limits.contains(out)
