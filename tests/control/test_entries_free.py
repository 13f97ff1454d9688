"""The posing UI's q entries of a floating root: six sliders, labelled by the model's q names,
in metres then degrees, with ends from the limits (or +-1 m / +-180 deg where unbounded)."""

from __future__ import annotations

import math

import armik
from armik.control.entries import STEP_ANGLE, STEP_LENGTH, q_entries
from armik.control.session import PosingSession
from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec


def test_humanoid_root_sliders():
    m = armik.load_model("humanoid")
    e = q_entries(m)[:7]
    assert [x.label for x in e] == ["pelvis.x", "pelvis.y", "pelvis.z", "pelvis.rx",
                                    "pelvis.ry", "pelvis.rz", "spine.x"]
    assert [x.length for x in e] == [True] * 3 + [False] * 4
    assert [(x.lower, x.upper) for x in e[:3]] == [(-2.0, 2.0), (-2.0, 2.0), (-0.9, 0.5)]
    assert all((x.lower, x.upper, x.limited) == (-math.pi, math.pi, False) for x in e[3:6])
    assert [x.step for x in e[:4]] == [STEP_LENGTH] * 3 + [STEP_ANGLE]
    assert [x.value_kind for x in e[2:4]] == [JointKind.PRISMATIC, JointKind.FREE]


def test_moving_a_root_slider_moves_the_whole_figure():
    s = PosingSession(["humanoid"])
    before = s.model.forward(s.q)
    pos = [x.label for x in s.entries].index("pelvis.z")
    s.set_entry(pos, -0.2)
    after = s.model.forward(s.q)
    for link in ("head", "hand_l", "foot_r"):
        assert abs(after[link][2, 3] - before[link][2, 3] + 0.2) < 1e-12


def test_unbounded_translation_gets_one_metre_ends():
    m = armik.Model(ModelSpec("f", (LinkSpec("w"), LinkSpec("b")), (
        JointSpec("root", JointKind.FREE, "w", "b", lower=(-math.inf,) * 6,
                  upper=(math.inf,) * 6),)))
    e = q_entries(m)
    assert [(x.lower, x.upper) for x in e] == [(-1.0, 1.0)] * 3 + [(-math.pi, math.pi)] * 3
