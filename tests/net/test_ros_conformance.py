"""The served arm as ROS 2 sees it through rmw_zenoh's wire format, checked from a plain Zenoh
peer on the loopback interface: key expressions and liveliness tokens in the documented formats,
/joint_states decoded with the independent CDR reader (tests/net/cdr.py), the attachment's
layout, /robot_description for a late joiner, and /joint_command driving the servos by name.
Verified against rmw_zenoh's documented formats only, not against a live ROS 2 graph."""

from __future__ import annotations

import math
import re
import threading
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import zenoh.ext as zext

from armik.net import ros
from armik.net.client import RemoteArm

from . import cdr
from .conftest import served, sim_for, wait_for, zenoh_session

pytestmark = pytest.mark.timeout(240)

HASH = r"RIHS01_[0-9a-f]{64}"
QOS = r"[0-9]*:[0-9]*:[0-9]*,[0-9]*:[0-9]*,[0-9]*:[0-9]*,[0-9]*:[0-9]*,[0-9]*,[0-9]*"


def tick(deg: float) -> int:
    return round(2048 + deg * 4096 / 360)


def _tokens(s, timeout: float = 60.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while True:
        found = [str(r.ok.key_expr) for r in s.liveliness().get("@ros2_lv/**", timeout=2.0)
                 if r.ok is not None]
        if len(found) >= 4 or time.monotonic() > deadline:
            return sorted(found)
        time.sleep(0.2)


def test_the_served_arm_speaks_rmw_zenohs_format(planar_cfg, serve):
    bus = sim_for(planar_cfg)
    with served(serve(bus), "--ros-domain", "7") as (srv, ep):
        s = zenoh_session(ep)
        try:
            _check_graph_and_state(s)
            _check_description(s)
            _check_commands(s, bus, srv, ep)
        finally:
            s.close()


def _check_graph_and_state(s) -> None:
    tokens = _tokens(s)
    assert len(tokens) == 4, tokens
    node = [t for t in tokens if "/NN/" in t]
    # the session id as Zenoh writes a ZenohId (hex, no leading zeros: 31 digits one time in 16)
    assert len(node) == 1 and re.fullmatch(r"@ros2_lv/7/([0-9a-f]{1,32})/0/0/NN/%/%/armik",
                                           node[0])
    zid = node[0].split("/")[2]
    js = ros.dds_type_name(ros.JOINT_STATE)
    expected = {
        "MP": [rf"%joint_states/{js}/{HASH}/::,10:,:,:,,",
               rf"%robot_description/std_msgs::msg::dds_::String_/{HASH}/:1:,1:,:,:,,"],
        "MS": [rf"%joint_command/{js}/{HASH}/::,10:,:,:,,"],
    }
    for kind, tails in expected.items():
        for tail in tails:
            pat = rf"@ros2_lv/7/{zid}/0/[0-9]+/{kind}/%/%/armik/{tail}"
            assert any(re.fullmatch(pat, t) and re.fullmatch(QOS, t.rsplit("/", 1)[1])
                       for t in tokens), (pat, tokens)
    # the data key carries the same type hash as the token
    pub = next(t for t in tokens if "/MP/" in t and "joint_states" in t)
    key = f"7/joint_states/{js}/{pub.split('/')[-2]}"
    assert key == ros.topic_key(7, "/joint_states", ros.JOINT_STATE)

    samples: list[tuple[str, bytes, bytes | None]] = []
    got = threading.Event()

    def on(sample) -> None:
        att = sample.attachment
        samples.append((str(sample.key_expr), bytes(sample.payload),
                        None if att is None else bytes(att)))
        if len(samples) >= 30:
            got.set()

    sub = s.declare_subscriber(f"7/joint_states/{js}/*", on)
    try:
        assert got.wait(60), f"{len(samples)} /joint_states samples"
    finally:
        sub.undeclare()
    seqs, gids = [], set()
    for k, payload, att in samples[:30]:
        assert k == key
        msg = cdr.joint_state(payload)
        assert msg["name"] == ["j1", "j2", "j3"]
        np.testing.assert_allclose(msg["position"], 0.0, atol=2 * math.pi / 4096)
        assert len(msg["velocity"]) in (0, 3) and msg["effort"] == []
        assert abs(msg["sec"] + msg["nanosec"] * 1e-9 - time.time()) < 120
        assert att is not None and len(att) == 33
        seq, t_ns = int.from_bytes(att[:8], "little", signed=True), \
            int.from_bytes(att[8:16], "little", signed=True)
        assert att[16] == 16 and abs(t_ns * 1e-9 - time.time()) < 120
        seqs.append(seq)
        gids.add(att[17:])
    assert len(gids) == 1  # one publisher, one GID
    assert np.all(np.diff(seqs) >= 1) and seqs[-1] - seqs[0] >= 29  # increasing


def _check_description(s) -> None:
    key = ros.topic_key(7, "/robot_description", ros.STRING)
    got: list[bytes] = []
    done = threading.Event()

    def on(sample) -> None:
        got.append(bytes(sample.payload))
        done.set()

    # a late joiner (the URDF was published when the server started): history from the cache
    sub = zext.declare_advanced_subscriber(
        s, key, on, history=zext.HistoryConfig(detect_late_publishers=True))
    try:
        assert done.wait(60), "no /robot_description for a late joiner"
    finally:
        sub.undeclare()
    root = ET.fromstring(cdr.string_msg(got[0]))
    assert root.tag == "robot" and root.get("name") == "planar3"
    joints = {j.get("name"): j.get("type") for j in root.findall("joint")}
    # j1 is continuous in the model (it may wrap), j2 and j3 have limits
    assert [joints[n] for n in ("j1", "j2", "j3")] == ["continuous", "revolute", "revolute"]


def _check_commands(s, bus, srv, endpoint) -> None:
    key = ros.topic_key(7, "/joint_command", ros.JOINT_STATE)
    gid = bytes(range(16))
    pub = s.declare_publisher(key)

    def send(names, values, seq, attach=True) -> None:
        att = ros.attachment(seq, time.time_ns(), gid) if attach else None
        pub.put(cdr.encode_joint_state(names, [math.radians(v) for v in values]),
                attachment=att)

    # refused: an unknown joint, no attachment (rmw_zenoh's subscribers need one too)
    for k in range(20):
        send(["elbow"], [30.0], k)
        send(["j2"], [30.0], 100 + k, attach=False)
        time.sleep(0.01)
    srv.wait_line(lambda line: "unknown joint 'elbow'" in line, 30, "the unknown joint refused")
    assert not any(bus.servo(i).torque_on for i in (1, 2, 3))
    # a goal by name: the arm takes it (torque on, soft start); the others stay where they are
    stop = threading.Event()

    def stream() -> None:
        k = 1000
        while not stop.is_set():
            send(["j2"], [-20.0], k)
            k += 1
            stop.wait(0.02)

    t = threading.Thread(target=stream)
    t.start()
    try:
        wait_for(lambda: bus.servo(2).read_register("Goal Position") == tick(-20), 90,
                 "j2's goal from /joint_command")
        assert bus.servo(2).torque_on
        assert [bus.servo(i).read_register("Goal Position") for i in (1, 3)] == [2048, 2048]
        # an emergency stop from any armik client: the node's commands go on, torque stays off
        with RemoteArm(endpoint) as observer:
            assert observer.take_lease() != ""  # the ROS node commands
            assert observer.control("estop")["ok"]
            wait_for(lambda: not any(bus.servo(i).torque_on for i in (1, 2, 3)), 30, "e-stop")
            observer.wait_present(30)
            seq0 = observer.state().seq
            wait_for(lambda: observer.state().seq > seq0 + 50, 60, "a second of commands")
            assert not any(bus.servo(i).torque_on for i in (1, 2, 3))
    finally:
        stop.set()
        t.join()
    pub.undeclare()
