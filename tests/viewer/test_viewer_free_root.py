"""The viewer's slider text for a floating root: the translation in metres, the rotation in
degrees (the panel and the HUD read the entry's unit, not only its joint's kind)."""

from __future__ import annotations

import armik
from armik.control.entries import q_entries
from armik.viewer.hud import format_joint_value
from armik.viewer.panel import limits_text, slider_format
from armik.viewer.scene import bone_segments


def test_root_sliders_show_metres_then_degrees():
    e = q_entries(armik.load_model("humanoid"))
    assert slider_format(e[2].value_kind, e[2].lower, e[2].upper) == ("%.3f m", 1.0, -0.9, 0.5)
    assert limits_text(e[0].value_kind, e[0].lower, e[0].upper) == "[-2, 2]"
    assert limits_text(e[3].value_kind, e[3].lower, e[3].upper) == "\u00b1180\u00b0"
    assert format_joint_value(e[0].value_kind, 0.25) == "+0.250 m"
    assert format_joint_value(e[5].value_kind, 0.5) == "+28.6 deg"


def test_no_bone_from_the_world_to_the_floating_root():
    m = armik.load_model("humanoid")
    segs = bone_segments(m, m.forward(m.rest_pose()))
    assert len(segs) == len(m.joints) - 1
    assert not any((s[0] == 0.0).all() for s in segs)  # none starts at the world origin
