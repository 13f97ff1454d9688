"""A free joint (floating root) in the TOML format (``kind = "free"``) and in URDF
(``type="floating"``): limits, layout, and the errors that name the file and field."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armik
from armik.errors import ConfigError

TOML = """\
name = "floater"
[[link]]
name = "world"
[[link]]
name = "body"
[[link]]
name = "arm"
[[joint]]
name = "root"
kind = "free"
parent = "world"
child = "body"
origin = [0, 0, 0.9]
{limits}
[[joint]]
name = "elbow"
parent = "body"
child = "arm"
origin = [0.2, 0, 0]
axis = [0, 1, 0]
min_deg = -90
max_deg = 90
"""


def load(tmp_path, limits="", name="floater.toml", text=TOML):
    p = tmp_path / name
    p.write_text(text.format(limits=limits))
    return armik.load_model(p)


def test_toml_free_joint_defaults_to_unbounded(tmp_path):
    m = load(tmp_path)
    assert m.joint("root").kind is armik.core.spec.JointKind.FREE
    assert m.q_names == ("root.x", "root.y", "root.z", "root.rx", "root.ry", "root.rz", "elbow")
    assert np.all(np.isinf(m.limits.lower[:6])) and np.all(m.limits.lower[:6] < 0)
    assert np.all(np.isinf(m.limits.upper[:6])) and np.all(m.limits.upper[:6] > 0)
    q = m.rest_pose()
    q[:6] = [0.5, 0.0, -0.1, 0.0, 0.0, math.pi / 2]
    np.testing.assert_allclose(m.forward(q)["arm"][:3, 3], [0.5, 0.2, 0.8], atol=1e-12)


def test_toml_free_joint_limits_metres_then_degrees(tmp_path):
    m = load(tmp_path, "min = [-1, -2, -0.5]\nmax = 0.25\nmin_deg = -30\nmax_deg = [30, 40, 180]")
    np.testing.assert_allclose(m.limits.lower[:6], [-1, -2, -0.5] + [math.radians(-30)] * 3)
    np.testing.assert_allclose(m.limits.upper[:6], [0.25] * 3 + [math.radians(v)
                                                                  for v in (30, 40, 180)])


@pytest.mark.parametrize(("limits", "pattern"), [
    ("min = [0, 0, 1]\nmax = [1, 1, 0]",
     r"floater\.toml: joint\[0\]\.min: min\[2\] = 1 is greater than max\[2\] = 0; swap"),
    ("min_deg = 10\nmax_deg = [20, 5, 30]",
     r"joint\[0\]\.min_deg: min_deg\[1\] = 10 is greater than max_deg\[1\] = 5"),
    ("min = [0, 0]", r"joint\[0\]\.min"),
    ("max_velocity_deg_s = 90", r"joint\[0\]\.max_velocity_deg_s: a free joint's speed is in m/s"),
])
def test_toml_free_joint_bad_limits(tmp_path, limits, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load(tmp_path, limits)


def test_toml_free_joint_below_the_root_is_refused_naming_file_and_field(tmp_path):
    text = TOML.replace('parent = "world"\nchild = "body"', 'parent = "arm"\nchild = "body"')
    text = text.replace('parent = "body"\nchild = "arm"', 'parent = "world"\nchild = "arm"')
    with pytest.raises(ConfigError, match=r"floater\.toml: joint 'root'\.parent: free joint "
                                          r"'root' hangs from link 'arm', not from the root "
                                          r"link 'world'"):
        load(tmp_path, text=text)


URDF = """<robot name="floaty">
  <link name="world"/>
  <link name="base"/>
  <link name="tip"/>
  <joint name="float" type="floating">
    <parent link="{parent}"/><child link="base"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <joint name="j" type="revolute">
    <parent link="{other}"/><child link="tip"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="2"/>
  </joint>
</robot>
"""


def test_urdf_floating_is_a_free_joint(tmp_path):
    p = tmp_path / "floaty.urdf"
    p.write_text(URDF.format(parent="world", other="base"))
    m = armik.load_model(p)
    assert m.dof == 7 and m.joint_slice("float") == slice(0, 6)
    assert np.all(np.isinf(m.limits.lower[:6]))
    res = armik.solve_ik(m, [armik.Pin("tip", (0, 0, 0), (2.0, 1.0, 0.5))])
    assert res.converged
    np.testing.assert_allclose(m.point_position(res.q, "tip"), (2.0, 1.0, 0.5), atol=1e-6)


def test_urdf_floating_below_the_root_is_refused(tmp_path):
    p = tmp_path / "floaty.urdf"
    p.write_text(URDF.format(parent="tip", other="world"))
    with pytest.raises(ConfigError, match=r"floaty\.urdf: joint 'float'\.parent: free joint "
                                          r"'float' hangs from link 'tip'"):
        armik.load_model(p)


def test_pose_files_carry_the_root_and_old_ones_keep_it_at_rest(tmp_path):
    from armik.model.posefile import read_pose, write_pose

    m = armik.load_model("humanoid")
    q = m.rest_pose()
    q[:6] = (0.1, -0.2, -0.15, 0.05, -0.1, 1.0)
    q[m.joint_slice("knee_l")] = 1.2
    p = write_pose(tmp_path / "crouch.toml", m, q)
    text = p.read_text()
    assert '"pelvis.x" = 0.1\n' in text and '"pelvis.rz" = 1.0\n' in text
    np.testing.assert_array_equal(read_pose(p, m), q)
    old = tmp_path / "old.toml"
    old.write_text('model = "humanoid"\n[q]\nknee_l = 0.5\n"spine.y" = 0.1\n')
    got = read_pose(old, m)
    np.testing.assert_array_equal(got[:6], np.zeros(6))
    assert got[m.joint_slice("knee_l")][0] == 0.5
