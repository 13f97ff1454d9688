"""URDF import: FK against independently computed DH products, features, and bad input."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest

import armik
from armik.core.spec import JointKind, ShapeKind
from armik.errors import ConfigError, UnknownNameError
from armik.model.urdf_loader import spec_from_urdf

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "urdf"


def rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def tr(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def ur5_dh(q):
    """Standard DH (Universal Robots' table): T_i = Rz(q) Tz(d) Tx(a) Rx(alpha)."""
    d = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
    a = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
    alpha = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
    T = np.eye(4)
    for i in range(6):
        T = T @ rz(q[i]) @ tr(0, 0, d[i]) @ tr(a[i], 0, 0) @ rx(alpha[i])
    return T


def panda_dh(q):
    """Craig (modified) DH (Franka's table): T_i = Rx(alpha) Tx(a) Rz(q) Tz(d); flange d=0.107."""
    a = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
    d = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
    alpha = (0.0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2)
    T = np.eye(4)
    for i in range(7):
        T = T @ rx(alpha[i]) @ tr(a[i], 0, 0) @ rz(q[i]) @ tr(0, 0, d[i])
    return T @ tr(0, 0, 0.107)


@pytest.mark.parametrize("file,dh", [("ur5.urdf", ur5_dh), ("panda.urdf", panda_dh)])
def test_benchmark_urdfs_match_published_dh(file, dh):
    m = armik.load_model(BENCH / file)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(m.limits.lower, m.limits.upper)
        np.testing.assert_allclose(m.forward(q)["tool0"], dh(q), atol=1e-12)


def test_ur5_zero_pose_known_value():
    m = armik.load_model(BENCH / "ur5.urdf")
    np.testing.assert_allclose(m.forward(np.zeros(6))["tool0"][:3, 3],
                               [-0.81725, -0.19145, -0.005491], atol=1e-6)


URDF = """<?xml version="1.0"?>
<robot name="demo">
  <material name="red"><color rgba="1 0 0 1"/></material>
  <link name="base">
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.1 0.2 0.1"/></geometry>
      <material name="red"/></visual>
  </link>
  <link name="a">
    <visual><geometry><cylinder radius="0.02" length="0.3"/></geometry>
      <material name="x"><color rgba="0 0 1 0.5"/></material></visual>
    <visual><geometry><mesh filename="package://demo/a.stl"/></geometry></visual>
  </link>
  <link name="b"><visual><geometry><sphere radius="0.03"/></geometry></visual></link>
  <link name="c"/>
  <link name="d"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="a"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="a"/><child link="b"/><origin xyz="0 0 0.3" rpy="0 1.5707963267948966 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.1" upper="0.2" effort="1" velocity="0.5"/>
  </joint>
  <joint name="bend" type="revolute">
    <parent link="b"/><child link="c"/><origin xyz="0.1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="2"/>
  </joint>
  <joint name="weld" type="fixed"><parent link="c"/><child link="d"/><origin xyz="0 0 0.05"/>
  </joint>
</robot>
"""


def test_urdf_features_and_fk(caplog):
    with caplog.at_level(logging.WARNING, logger="armik.model.urdf_loader"):
        m = armik.Model(spec_from_urdf(URDF, "demo.urdf"))
    assert [r.getMessage() for r in caplog.records if "mesh" in r.getMessage()] == [
        "demo.urdf: skipped 1 mesh visual(s) on link(s) a; armik draws only box, cylinder and "
        "sphere visuals"]
    assert m.name == "demo" and m.dof == 3
    assert [j.kind for j in m.joints] == [JointKind.REVOLUTE, JointKind.PRISMATIC,
                                          JointKind.REVOLUTE, JointKind.FIXED]
    assert bool(m.limits.wraps[0]) and not bool(m.limits.wraps[1])
    assert m.joint("bend").axis == (1.0, 0.0, 0.0)  # URDF's default axis
    assert m.limits.velocity[1] == 0.5
    base, a, b = (m.links[m.link_index(n)].geometry for n in ("base", "a", "b"))
    assert base[0].shape is ShapeKind.BOX and base[0].color == (1, 0, 0, 1)
    assert base[0].xyz == (0, 0, 0.05)
    assert len(a) == 1 and a[0].size == (0.02, 0.3) and a[0].color == (0, 0, 1, 0.5)
    assert b[0].shape is ShapeKind.SPHERE
    # independent FK: Rz(spin) then up 0.3, pitch 90 deg, slide along the rotated x
    q = np.array([0.5, 0.1, 0.7])
    R_pitch = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])
    p_b = np.array([0, 0, 0.4]) + rz(0.5)[:3, :3] @ R_pitch @ np.array([0.1, 0, 0])
    np.testing.assert_allclose(m.forward(q)["b"][:3, 3], p_b, atol=1e-12)
    R_c = rz(0.5)[:3, :3] @ R_pitch @ rx(0.7)[:3, :3]
    p_d = p_b + rz(0.5)[:3, :3] @ R_pitch @ np.array([0.1, 0, 0]) + R_c @ [0, 0, 0.05]
    np.testing.assert_allclose(m.forward(q)["d"][:3, 3], p_d, atol=1e-12)
    # the continuous joint wraps in IK instead of stopping
    res = armik.solve_ik(m, [armik.Pin("d", (0, 0, 0), m.forward([3.0, 0.05, 0.2])["d"][:3, 3])],
                         [-3.0, 0.0, 0.0])
    assert res.converged and -math.pi <= res.q[0] < math.pi


BAD = [
    ("malformed", URDF.replace("</robot>", ""), ConfigError,
     r"malformed\.urdf: malformed URDF XML: .*line \d+.*; fix the XML"),
    ("not_robot", "<robot_x/>", ConfigError, r"<robot>: the root element is <robot_x>"),
    ("bad_type", URDF.replace('type="continuous"', 'type="continous"'), UnknownNameError,
     r"bad_type\.urdf: joint 'spin' type: unknown joint type 'continous' \(did you mean "
     r"'continuous'\?\)"),
    ("planar", URDF.replace('type="continuous"', 'type="planar"'), UnknownNameError,
     r"unknown joint type 'planar'.*known joint types: revolute, continuous, prismatic, fixed, "
     r"floating"),
    ("no_limit", URDF.replace('<limit lower="-1" upper="1" effort="1" velocity="2"/>', ""),
     ConfigError, r"joint 'bend' <limit>: a revolute joint needs a <limit>"),
    ("lower_above_upper", URDF.replace('lower="-1" upper="1"', 'lower="1" upper="-1"'),
     ConfigError, r"joint 'bend' <limit>: lower 1 > upper -1; swap lower and upper"),
    ("zero_axis", URDF.replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>'), ConfigError,
     r"joint 'lift' <axis>: zero axis"),
    ("bad_numbers", URDF.replace('xyz="0.1 0 0"', 'xyz="0.1 0"'), ConfigError,
     r"joint 'bend' <origin> xyz: expected 3 finite numbers, got '0.1 0'"),
    ("missing_parent", URDF.replace('<parent link="b"/>', '<parent link="bb"/>'),
     UnknownNameError, r"joint 'bend'\.parent: unknown link 'bb'.*did you mean 'b'"),
    ("two_roots", URDF.replace('<link name="d"/>', '<link name="d"/><link name="e"/>'),
     ConfigError, r"two roots: links 'base', 'e' have no parent joint"),
    ("duplicate", URDF.replace('<link name="d"/>', '<link name="c"/>'), ConfigError,
     r"duplicate link name 'c'"),
]


@pytest.mark.parametrize("stem,text,error,pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_urdf(tmp_path, stem, text, error, pattern):
    path = tmp_path / f"{stem}.urdf"
    path.write_text(text)
    with pytest.raises(error, match=pattern) as info:
        armik.load_model(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
