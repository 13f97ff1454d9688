"""Clip files: lossless round trip, atomic save, and one pinned message per kind of bad file."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from armik.anim.spline import Interpolation
from armik.core.spec import JointKind, JointSpec
from armik.errors import ConfigError, OutputError, UnknownNameError
from armik.model.clipfile import dumps_clip, empty_clip, load_clip, loads_clip, save_clip


@dataclass(frozen=True)
class _Limits:
    lower: np.ndarray
    upper: np.ndarray
    wraps: np.ndarray


@dataclass(frozen=True)
class _Model:
    """The three attributes the loader reads, shaped like armik.core.tree.Model's."""

    name: str
    joints: tuple
    limits: _Limits


def _toy():
    j = [
        JointSpec("base", JointKind.REVOLUTE, "l0", "l1", lower=(-2.0,), upper=(2.0,)),
        JointSpec("mount", JointKind.FIXED, "l1", "l2"),
        JointSpec("wrist", JointKind.BALL, "l2", "l3", lower=(-1.0,) * 3, upper=(1.0,) * 3),
        JointSpec("slide", JointKind.PRISMATIC, "l3", "l4", lower=(0.0,), upper=(0.1,)),
        JointSpec("spin", JointKind.REVOLUTE, "l4", "l5", lower=(-3.2,), upper=(3.2,), wraps=True),
    ]
    lo = np.array([-2.0, -1, -1, -1, 0.0, -3.2])
    hi = np.array([2.0, 1, 1, 1, 0.1, 3.2])
    wraps = np.array([False, False, False, False, False, True])
    return _Model("toy", tuple(j), _Limits(lo, hi, wraps))


MODEL = _toy()

GOOD = """
format = "armik-clip"
version = 1
model = "toy"
name = "demo"
interpolation = "monotone"
joints = ["slide", "base", "wrist", "spin"]   # any order

[[keys]]
t = 0.0
q = [0.0, 0.5, [0.1, 0.2, 0.3], 0.0]

[[keys]]
t = 1.5
q = [0.05, -0.25, [0.0, 0.0, -0.5], 12.0]     # spin wraps: no limit check
"""


def test_loads_into_model_q_order():
    clip = loads_clip(GOOD, MODEL)
    assert clip.model == "toy" and clip.name == "demo"
    assert clip.interpolation is Interpolation.MONOTONE
    assert clip.joint_names == ("base", "wrist", "slide", "spin")
    assert clip.keys[0].q == (0.5, 0.1, 0.2, 0.3, 0.0, 0.0)
    assert clip.keys[1].time == 1.5 and clip.keys[1].q[4] == 0.05


def test_round_trip_is_lossless(tmp_path):
    rng = np.random.default_rng(7)
    clip = empty_clip(MODEL, "rt \"quoted\"", Interpolation.NATURAL)
    for i in range(5):
        q = np.concatenate(([rng.uniform(-2, 2)], rng.uniform(-1, 1, 3), [rng.uniform(0, 0.1)],
                            [rng.uniform(-9, 9)]))
        clip = clip.with_key(0.1 * i + rng.uniform(0, 0.05), q)
    path = save_clip(clip, tmp_path / "rt.toml")
    back = load_clip(path, MODEL)
    assert back == clip
    assert dumps_clip(back) == path.read_text()


def test_save_is_atomic_and_leaves_no_temp_file(tmp_path, monkeypatch):
    path = tmp_path / "c.toml"
    clip = loads_clip(GOOD, MODEL)
    save_clip(clip, path)
    before = path.read_text()

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OutputError, match=r"c\.toml: No space left on device; the disk is full"):
        save_clip(clip.without_key(0), path)  # one line, not an OSError traceback
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def _bad(text: str, tmp_path: Path, model=MODEL):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return load_clip(p, model)


@pytest.mark.parametrize(
    "old,new,exc,message",
    [
        ("version = 1", "version = 3", ConfigError,
         r"bad\.toml: version: clip format version 3 is not supported; this armik reads "
         r"versions 1, 2"),
        ("version = 1", 'version = 1\n[camera]\nyaw = 0.5', UnknownNameError,
         r"bad\.toml: camera: unknown key 'camera'"),
        ('model = "toy"', 'model = "tyo"', ConfigError,
         r"bad\.toml: model: the clip is for model 'tyo', not 'toy'"),
        ('"wrist", "spin"]', '"wrsit", "spin"]', UnknownNameError,
         r"bad\.toml: joints\[2\]: unknown joint 'wrsit' in model 'toy' "
         r"\(did you mean 'wrist'\?\)"),
        (', "spin"]', "]", ConfigError,
         r"bad\.toml: joints: does not list joint\(s\) spin of model 'toy'"),
        ("t = 1.5", "t = 0.0", ConfigError,
         r"bad\.toml: keys\[1\]\.time: time 0 s is not after the previous key's 0 s"),
        ("q = [0.0, 0.5,", "q = [0.0, 2.5,", ConfigError,
         r"bad\.toml: keys\[0\]\.q\[1\]: joint 'base' = 2\.5 rad at t = 0 s is outside its limits "
         r"\[-2, 2\] rad"),
        ("[0.0, 0.0, -0.5]", "[0.0, 0.0, -1.5]", ConfigError,
         r"keys\[1\]\.q\[2\]: joint 'wrist' component z = -1\.5 rad at t = 1\.5 s is outside"),
        ("q = [0.05,", "q = [0.15,", ConfigError,
         r"keys\[1\]\.q\[0\]: joint 'slide' = 0\.15 m at t = 1\.5 s is outside its limits "
         r"\[0, 0\.1\] m"),
        ("[0.1, 0.2, 0.3]", "0.1", ConfigError,
         r"keys\[0\]\.q\[2\]: ball joint 'wrist' needs a rotation vector \[x, y, z\] \[rad\], "
         r"got 0\.1"),
        ("q = [0.0, 0.5, [0.1, 0.2, 0.3], 0.0]", "q = [0.0, 0.5]", ConfigError,
         r"keys\[0\]\.q: has 2 entries, the clip lists 4 joints"),
        ('format = "armik-clip"', 'format = "other"', ConfigError,
         r"bad\.toml: format: is 'other', not 'armik-clip'; this is not an armik clip file"),
        ('interpolation = "monotone"', 'interpolation = "monotonic"', UnknownNameError,
         r"unknown interpolation 'monotonic' \(did you mean 'monotone'\?\)"),
        ("t = 1.5", "time = 1.5", UnknownNameError,
         r"keys\[1\]\.time: unknown key 'time'; known keys: t, q"),
        ("version = 1", "version = 1\nversoin = 1", UnknownNameError,
         r"bad\.toml: versoin: unknown key 'versoin' \(did you mean 'version'\?\)"),
        ("t = 1.5", "t = = 1.5", ConfigError, r"bad\.toml: not valid TOML: "),
    ],
)
def test_bad_files_give_one_line_errors(tmp_path, old, new, exc, message):
    assert old in GOOD
    with pytest.raises(exc, match=message) as info:
        _bad(GOOD.replace(old, new, 1), tmp_path)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: no such clip file; check the path"):
        load_clip(tmp_path / "nope.toml", MODEL)


# ---------------------------------------------------------------- version 2: camera and props

PROPS = GOOD.replace("version = 1", "version = 2", 1).replace("\n[[keys]]", """
[camera]
yaw = 0.5
pitch = 0.3

[[props]]
name = "block"
shape = "box"
size = [0.03, 0.04, 0.05]
color = [0.9, 0.3, 0.2]
xyz = [0.2, 0.1, 0.025]
rpy = [0.0, 0.0, 0.5]
events = [{ t = 0.5, attach = "l5" }, { t = 1.0, detach = true }]

[[props]]
name = "ball"
shape = "sphere"
size = 0.02

[[keys]]""", 1)


def test_version_1_files_load_and_save_as_version_2(tmp_path):
    old = loads_clip(GOOD, MODEL)
    assert old.props == () and old.camera is None
    path = save_clip(old, tmp_path / "c.toml")
    text = path.read_text()
    assert "\nversion = 2\n" in text
    new = load_clip(path, MODEL)
    assert new == old  # the migration changes nothing but the version


def test_props_and_camera_round_trip_exactly(tmp_path):
    clip = loads_clip(PROPS, MODEL)
    assert clip.camera is not None and (clip.camera.yaw, clip.camera.pitch) == (0.5, 0.3)
    block, ball = clip.props
    assert block.shape.value == "box" and block.size == (0.03, 0.04, 0.05)
    assert block.color == (0.9, 0.3, 0.2, 1.0) and block.xyz == (0.2, 0.1, 0.025)
    assert [(e.time, e.link) for e in block.events] == [(0.5, "l5"), (1.0, None)]
    assert ball.size == (0.02,) and ball.events == () and ball.xyz == (0.0, 0.0, 0.0)
    back = load_clip(save_clip(clip, tmp_path / "p.toml"), MODEL)
    assert back == clip
    # editing keys keeps the props
    assert clip.with_key(2.0, clip.values[-1]).props == clip.props


@pytest.mark.parametrize(
    "old,new,exc,message",
    [
        ('shape = "box"', 'shape = "cube"', UnknownNameError,
         r"bad\.toml: props\[0\]\.shape: unknown shape 'cube'; "
         r"known shapes: box, cylinder, sphere"),
        ('size = [0.03, 0.04, 0.05]', 'size = [0.03, 0.04]', ConfigError,
         r"bad\.toml: props\[0\]\.size: expected 3 numbers, got \[0\.03, 0\.04\]"),
        ('size = [0.03, 0.04, 0.05]', 'size = [0.03, -0.04, 0.05]', ConfigError,
         r"props\[0\]\.size: \[0\.03, -0\.04, 0\.05\] must be positive \[m\]"),
        ('size = 0.02', 'size = [0.02]', ConfigError,
         r"props\[1\]\.size: a sphere's size is its radius, one number \[m\]"),
        ('size = 0.02', 'size = 1e9', ConfigError,
         r"props\[1\]\.size: 1e\+09 m is out of range"),
        ('attach = "l5"', 'attach = "l55"', UnknownNameError,
         r"props\[0\]\.events\[0\]\.attach: unknown link 'l55' in model 'toy' "
         r"\(did you mean 'l5'"),
        ('{ t = 1.0, detach = true }', '{ t = 0.5, detach = true }', ConfigError,
         r"props\[0\]\.events\[1\]\.t: time 0\.5 s is not after the previous event's"),
        ('{ t = 0.5, attach = "l5" }, ', '', ConfigError,
         r"props\[0\]\.events\[0\]: detaches at t = 1 s a prop that is not attached"),
        ('detach = true', 'detach = false', ConfigError,
         r"props\[0\]\.events\[1\]\.detach: must be true"),
        ('{ t = 1.0, detach = true }', '{ t = 1.0 }', ConfigError,
         r"props\[0\]\.events\[1\]\.attach: an event either attaches"),
        ('color = [0.9, 0.3, 0.2]', 'color = [0.9, 3, 0.2]', ConfigError,
         r"props\[0\]\.color: .* out of range|props\[0\]\.color: .*outside 0\.\.1"),
        ('name = "ball"', 'name = "block"', ConfigError,
         r"bad\.toml: props\[1\]\.name: prop 'block' defined twice"),
        ("yaw = 0.5", "yaw = 0.5\nroll = 1", UnknownNameError,
         r"bad\.toml: camera\.roll: unknown key 'roll'"),
        ("pitch = 0.3", "pitch = 1.6", ConfigError,
         r"bad\.toml: camera\.pitch: 1\.6 rad is outside -1\.55\.\.1\.55"),
        ("rpy = [0.0, 0.0, 0.5]", "rpy_deg = [0.0, 0.0, 30]", UnknownNameError,
         r"props\[0\]\.rpy_deg: unknown key 'rpy_deg' \(did you mean 'rpy'\?\)"),
    ],
)
def test_bad_props_give_one_line_errors(tmp_path, old, new, exc, message):
    assert old in PROPS
    with pytest.raises(exc, match=message) as info:
        _bad(PROPS.replace(old, new, 1), tmp_path)
    assert "\n" not in str(info.value)
