"""rmw_zenoh's wire format, checked against the examples ros2/rmw_zenoh docs/design.md documents
and against an independent CDR codec (tests/net/cdr.py). Not against a live ROS 2 graph."""

from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.net import ros
from armik.net.urdf import model_urdf

from . import cdr

# documented in rmw_zenoh docs/design.md (the demo_nodes_cpp examples)
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
LISTENER_ZID = "aac3178e146ba6f1fc6e6a4085e77f21"
TALKER_ZID = "8b20917502ee955ac4476e0266340d5c"


def test_data_key_expressions_match_the_documented_examples():
    assert ros.type_hash(ros.STRING) == STRING_HASH
    assert ros.topic_key(0, "/chatter", ros.STRING) == (
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    assert ros.topic_key(0, ros.qualified("chatter", "/robot1"), ros.STRING) == (
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
    key = ros.topic_key(3, "/joint_states", ros.JOINT_STATE)
    assert key.startswith("3/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_")
    assert len(key.rsplit("_", 1)[1]) == 64  # 256-bit hash in hex


def test_liveliness_tokens_match_the_documented_examples():
    assert ros.node_token(2, LISTENER_ZID, 0, "listener") == (
        f"@ros2_lv/2/{LISTENER_ZID}/0/0/NN/%/%/listener")
    assert ros.entity_token(2, LISTENER_ZID, 0, 10, "MS", "listener", "/chatter", ros.STRING,
                            ros.QOS_DEFAULT_10) == (
        f"@ros2_lv/2/{LISTENER_ZID}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,10:,:,:,,")
    assert ros.entity_token(2, TALKER_ZID, 0, 10, "MP", "talker", "/chatter", ros.STRING,
                            "::,7:,:,:,,") == (
        f"@ros2_lv/2/{TALKER_ZID}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,7:,:,:,,")
    # a namespace is mangled in the token (and qualified into the topic)
    tok = ros.entity_token(0, TALKER_ZID, 0, 11, "MP", "armik", "/arm1/joint_states",
                           ros.JOINT_STATE, ros.QOS_DEFAULT_10, "/arm1")
    assert "/MP/%/%arm1/armik/%arm1%joint_states/sensor_msgs::msg::dds_::JointState_/" in tok


def test_qos_strings_follow_qos_to_keyexpr():
    # reliability : durability : history,depth : deadline : lifespan : liveliness; fields at
    # rmw_zenoh's default are empty; TRANSIENT_LOCAL is durability 1 (rmw/types.h)
    rel, dur, hist, *rest = ros.QOS_LATCHED_1.split(":")
    assert (rel, dur, hist) == ("", "1", ",1") and rest == [",", ",", ",,"]
    assert ros.QOS_DEFAULT_10.split(":")[:3] == ["", "", ",10"]


@given(st.integers(0, 2**63 - 1), st.integers(0, 2**63 - 1), st.binary(min_size=16,
                                                                       max_size=16))
def test_attachment_layout(seq, t_ns, gid):
    a = ros.attachment(seq, t_ns, gid)
    # design.md: 8 bytes sequence number (int64 LE), 8 bytes timestamp (int64 LE), 1 byte GID
    # length (16), 16 bytes GID
    assert a == struct.pack("<q", seq) + struct.pack("<q", t_ns) + b"\x10" + gid
    assert ros.parse_attachment(a) == ros.Attachment(seq, t_ns, gid)


def test_a_malformed_attachment_is_refused():
    with pytest.raises(ros.WireError, match="attachment of 0 bytes"):
        ros.parse_attachment(None)
    bad = bytearray(ros.attachment(1, 2, bytes(16)))
    bad[16] = 12
    with pytest.raises(ros.WireError, match="GID length 12"):
        ros.parse_attachment(bytes(bad))


@given(st.lists(st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=20),
                min_size=1, max_size=8),
       st.data(), st.integers(0, 2**40))
@settings(max_examples=100)
def test_joint_state_decodes_with_an_independent_cdr_reader(names, data, t_ns):
    pos = data.draw(st.lists(st.floats(allow_nan=False), min_size=len(names),
                             max_size=len(names)))
    vel = data.draw(st.lists(st.floats(allow_nan=False), max_size=3))
    payload = ros.joint_state_cdr(names, np.array(pos), t_ns, np.array(vel))
    msg = cdr.joint_state(payload)
    assert msg["name"] == names and msg["position"] == pos and msg["velocity"] == vel
    assert msg["effort"] == [] and msg["frame_id"] == ""
    assert msg["sec"] * 1_000_000_000 + msg["nanosec"] == t_ns


def test_string_decodes_with_the_independent_reader():
    text = '<robot name="x"><link name="ü"/></robot>'
    assert cdr.string_msg(ros.string_cdr(text)) == text


def test_a_command_encoded_by_hand_decodes():
    cmd = ros.parse_joint_command(cdr.encode_joint_state(["j2", "j1"], [0.25, -0.5]))
    assert cmd.names == ("j2", "j1")
    np.testing.assert_array_equal(cmd.positions, [0.25, -0.5])


@pytest.mark.parametrize(("payload", "match"), [
    (cdr.encode_joint_state(["j1"], [math.nan]), "not a finite number"),
    (cdr.encode_joint_state(["j1"], [math.inf]), "not a finite number"),
    (cdr.encode_joint_state(["j1", "j2"], [0.1]), "2 names but 1 positions"),
    (cdr.encode_joint_state(["j1", "j1"], [0.1, 0.2]), "named twice"),
    (cdr.encode_joint_state([], []), "0 joint names"),
    (cdr.encode_joint_state([f"j{k}" for k in range(65)], [0.0] * 65), "65 joint names"),
    (cdr.encode_joint_state(["x" * 200], [0.0]), "longer than 128"),
    (b"\x00\x00\x00\x00" + bytes(40), "not a little-endian CDR"),
    (b"\x00\x01\x00\x00" + bytes(3), "malformed JointState"),
    (b"\x00\x01\x00\x00" + b"\xff" * 64, "malformed JointState"),
    (b"\x00\x01\x00\x00" + bytes(70_000), "at most 65536"),
])
def test_bad_commands_are_refused(payload, match):
    with pytest.raises(ros.WireError, match=match):
        ros.parse_joint_command(payload)


def test_a_sequence_length_that_lies_is_refused():
    # header, then a name sequence claiming 2**31 strings in a 40-byte buffer
    payload = b"\x00\x01\x00\x00" + bytes(12) + struct.pack("<I", 2**31) + bytes(24)
    with pytest.raises(ros.WireError):
        ros.parse_joint_command(payload)


@given(st.binary(max_size=600))
@settings(max_examples=300)
def test_fuzzed_commands_raise_only_wire_errors(tail):
    try:
        cmd = ros.parse_joint_command(b"\x00\x01\x00\x00" + tail)
    except ros.WireError:
        return
    assert np.all(np.isfinite(cmd.positions)) and len(cmd.names) == cmd.positions.size


@pytest.mark.parametrize("name", ["desk_arm", "planar3", "humanoid", "hand"])
def test_the_urdf_reads_back_with_armiks_urdf_loader(tmp_path, name):
    model = armik.load_model(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(model_urdf(model))
    ET.parse(path)  # well-formed XML
    back = armik.load_model(path)
    movable = {j.name for j in model.joints if j.kind.nq == 1}
    assert movable <= {j.name for j in back.joints}
    rng = np.random.default_rng(3)
    revolute_only = all(j.kind.nq <= 1 for j in model.joints)
    assert revolute_only == (name in ("desk_arm", "planar3"))  # ball joints: 3 revolute ones
    assert back.dof == model.dof
    if revolute_only:  # the same kinematics: forward kinematics agree link by link
        q = rng.uniform(-0.3, 0.3, model.dof)
        q_back = np.zeros(back.dof)
        for j in model.joints:
            if j.kind.nq == 1:
                q_back[back.joint_slice(j.name)] = q[model.joint_slice(j.name)]
        a, b = model.forward(q), back.forward(q_back)
        for link in model.link_names:
            np.testing.assert_allclose(a[link], b[link], atol=1e-9)


def test_a_free_root_becomes_a_floating_joint_and_reads_back(tmp_path):
    src = tmp_path / "drone.toml"
    src.write_text('name = "drone"\n\n[[link]]\nname = "world"\n\n[[link]]\nname = "body"\n\n'
                   '[[link]]\nname = "arm"\n\n'
                   '[[joint]]\nname = "root"\nkind = "free"\nparent = "world"\nchild = "body"\n\n'
                   '[[joint]]\nname = "j1"\nkind = "revolute"\nparent = "body"\nchild = "arm"\n'
                   'origin = [0.1, 0, 0]\naxis = [0, 1, 0]\nmin_deg = -90\nmax_deg = 90\n')
    model = armik.load_model(src)
    text = model_urdf(model)
    types = {j.get("name"): j.get("type") for j in ET.fromstring(text).findall("joint")}
    assert types == {"root": "floating", "j1": "revolute"}
    path = tmp_path / "drone.urdf"
    path.write_text(text)
    back = armik.load_model(path)
    assert back.dof == model.dof == 7
    q = np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.4, 0.5])
    for link in model.link_names:
        np.testing.assert_allclose(model.forward(q)[link], back.forward(q)[link], atol=1e-9)
