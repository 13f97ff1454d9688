"""hypothesis strategies: random kinematic trees with every joint kind, and joint vectors."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from armik.core.spec import Geometry, JointKind, JointSpec, LinkSpec, ModelSpec, ShapeKind
from armik.core.tree import Model

finite = st.floats(-0.3, 0.3, allow_nan=False, allow_infinity=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)
rpy3 = st.tuples(angle, angle, angle)
axis_choices = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0),
                (0.0, -1.0, 0.0)]


@st.composite
def axes(draw: st.DrawFn) -> tuple[float, float, float]:
    if draw(st.booleans()):
        return draw(st.sampled_from(axis_choices))
    v = draw(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3))
    if math.sqrt(sum(a * a for a in v)) < 0.1:
        return (0.0, 0.0, 1.0)
    return v


@st.composite
def joint_specs(draw: st.DrawFn, name: str, parent: str, child: str,
                kinds: tuple[JointKind, ...]) -> JointSpec:
    kind = draw(st.sampled_from(kinds))
    xyz = draw(vec3)
    rpy = draw(rpy3) if draw(st.booleans()) else (0.0, 0.0, 0.0)
    axis = draw(axes())
    wraps = False
    if kind is JointKind.REVOLUTE:
        wraps = draw(st.booleans())
        lower, upper = ((-math.pi,), (math.pi,)) if wraps else ((-2.0,), (2.0,))
    elif kind is JointKind.PRISMATIC:
        lower, upper = (-0.2,), (0.3,)
    elif kind is JointKind.BALL:
        lower, upper = (-2.0, -2.0, -2.0), (2.0, 2.0, 2.0)
    elif kind is JointKind.FREE:  # translation [m], then the rotation vector [rad]
        lower, upper = (-0.5, -0.4, -0.3, -2.0, -2.0, -2.0), (0.5, 0.4, 0.3, 2.0, 2.0, 2.0)
    else:
        lower, upper = (), ()
    return JointSpec(name, kind, parent, child, xyz, rpy, axis, lower, upper, None, wraps)


ALL_KINDS = (JointKind.REVOLUTE, JointKind.PRISMATIC, JointKind.BALL, JointKind.FIXED,
             JointKind.FREE)


@st.composite
def models(draw: st.DrawFn, max_links: int = 7, kinds: tuple[JointKind, ...] = ALL_KINDS
           ) -> Model:
    """A random tree (2..max_links links) whose joints are drawn from ``kinds`` (a free joint
    only where the parent is the root link l0, the one place it is allowed)."""
    n = draw(st.integers(2, max_links))
    links = tuple(
        LinkSpec(f"l{i}", (Geometry(ShapeKind.SPHERE, (0.02,)),)) for i in range(n)
    )
    below = tuple(k for k in kinds if k is not JointKind.FREE) or (JointKind.REVOLUTE,)
    joints = []
    for i in range(1, n):
        parent = draw(st.integers(0, i - 1))
        joints.append(draw(joint_specs(f"j{i}", f"l{parent}", f"l{i}",
                                       kinds if parent == 0 else below)))
    return Model(ModelSpec("random", links, tuple(joints)))


def q_within(model: Model, seed: int) -> np.ndarray:
    """A joint vector drawn uniformly within the limits (seeded)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(*model.limits.sampling_bounds())
