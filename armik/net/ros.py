"""rmw_zenoh's wire format, as pure functions: key expressions, liveliness tokens, the sample
attachment, and the CDR payloads of ``sensor_msgs/msg/JointState`` and ``std_msgs/msg/String``.

Formats as documented in ros2/rmw_zenoh ``docs/design.md`` (checked against its documented
examples in tests/net; not against a live ROS 2 graph):

* data key expression ``<domain_id>/<fully_qualified_name>/<type_name>/<type_hash>``, e.g.
  ``0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...``;
* liveliness tokens ``@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<ns>/<node>``
  for a node and ``@ros2_lv/<domain>/<zid>/<node_id>/<entity_id>/<MP|MS>/<enclave>/<ns>/<node>/
  <mangled topic>/<type_name>/<type_hash>/<qos>`` for a publisher or subscription (a mangled
  name has each ``/`` replaced by ``%``; an empty enclave or namespace is ``%``);
* attachment: sequence number (int64 LE), source timestamp [ns since the UNIX epoch] (int64
  LE), the GID's length (one byte, 16) and the 16-byte publisher GID: 33 bytes;
* payload: CDR (little-endian encapsulation), serialised by ``rosbags``; the RIHS01 type hashes
  come from rosbags' Jazzy type store (REP-2016).
"""

from __future__ import annotations

import hashlib
import math
import struct
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"

#: Largest CDR payload taken from the wire [bytes]: a JointState of 64 joints with 64-byte names
#: is ~7 KiB.
MAX_PAYLOAD = 64 * 1024
#: Most joints a /joint_command may name.
MAX_JOINTS = 64
#: Longest joint name taken from the wire [characters].
MAX_NAME = 128

GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
_ATTACHMENT = struct.Struct("<qqB")

#: rmw_zenoh's compact QoS strings (``qos_to_keyexpr``: fields equal to its default are empty).
#: Reliable, volatile, keep last 10 (a sensor topic, and the command subscription).
QOS_DEFAULT_10 = "::,10:,:,:,,"
#: Reliable, transient local (durability 1), keep last 1 (/robot_description, a latched topic).
QOS_LATCHED_1 = ":1:,1:,:,:,,"


class WireError(ValueError):
    """A payload from the wire that is refused (too big, malformed, not finite, unknown)."""


@lru_cache(maxsize=1)
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def dds_type_name(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(ros_type: str) -> str:
    """The RIHS01 type hash of ``ros_type`` (REP-2016), e.g. ``RIHS01_df66...``."""
    return str(_typestore().hash_rihs01(ros_type))


def mangle(name: str) -> str:
    """rmw_zenoh's mangled name: each ``/`` replaced by ``%``; empty -> ``%``."""
    return name.replace("/", "%") if name else "%"


def qualified(topic: str, namespace: str = "") -> str:
    """The fully qualified topic name: ``joint_states`` in ``/arm`` -> ``/arm/joint_states``."""
    if topic.startswith("/"):
        return topic
    ns = namespace.rstrip("/")
    return f"{ns}/{topic}" if ns else f"/{topic}"


def check_topic(topic: str, option: str) -> str:
    """``topic`` if it is a valid ROS 2 name (letters, digits, ``_`` and ``/`` separators,
    a segment not starting with a digit), else WireError naming the ``option``."""
    body = topic.strip("/")
    segments = body.split("/") if body else []
    ok = bool(segments) and "//" not in topic and all(
        s and not s[0].isdigit() and all((c.isalnum() and c.isascii()) or c == "_" for c in s)
        for s in segments)
    if not ok:
        raise WireError(f"{option} {topic!r} is not a ROS 2 topic name (letters, digits, '_' "
                        "and '/' between segments, e.g. /joint_states)")
    return topic if topic.startswith("/") else "/" + topic


def topic_key(domain: int, topic: str, ros_type: str) -> str:
    """The data key expression of ``topic`` (fully qualified) on ``domain``."""
    return f"{domain}/{topic.strip('/')}/{dds_type_name(ros_type)}/{type_hash(ros_type)}"


def node_token(domain: int, zid: str, node_id: int, node: str, namespace: str = "") -> str:
    """A node's liveliness token (``NN``)."""
    return f"@ros2_lv/{domain}/{zid}/{node_id}/{node_id}/NN/%/{mangle(namespace)}/{node}"


def entity_token(domain: int, zid: str, node_id: int, entity_id: int, kind: str, node: str,
                 topic: str, ros_type: str, qos: str, namespace: str = "") -> str:
    """A publisher's (``MP``) or subscription's (``MS``) liveliness token; ``topic`` fully
    qualified."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"entity kind {kind!r}: MP or MS")
    return (f"@ros2_lv/{domain}/{zid}/{node_id}/{entity_id}/{kind}/%/{mangle(namespace)}/"
            f"{node}/{mangle(topic)}/{dds_type_name(ros_type)}/{type_hash(ros_type)}/{qos}")


def gid(zid: str, node_id: int, entity_id: int) -> bytes:
    """A 16-byte publisher GID, stable for the session, node and entity."""
    return hashlib.sha256(f"{zid}/{node_id}/{entity_id}".encode()).digest()[:GID_SIZE]


def attachment(seq: int, t_ns: int, gid_bytes: bytes) -> bytes:
    """rmw_zenoh's 33-byte attachment: sequence number, timestamp [ns], GID length, GID."""
    if len(gid_bytes) != GID_SIZE:
        raise ValueError(f"a GID has {GID_SIZE} bytes, got {len(gid_bytes)}")
    return _ATTACHMENT.pack(seq, t_ns, GID_SIZE) + gid_bytes


@dataclass(frozen=True)
class Attachment:
    """A decoded attachment: ``seq``, ``t_ns`` [ns since the epoch], ``gid`` (16 bytes)."""

    seq: int
    t_ns: int
    gid: bytes


def parse_attachment(data: bytes | None) -> Attachment:
    """Decode rmw_zenoh's attachment; WireError if it is missing or malformed."""
    if data is None or len(data) != ATTACHMENT_SIZE:
        raise WireError(f"attachment of {0 if data is None else len(data)} bytes, expected "
                        f"{ATTACHMENT_SIZE}")
    seq, t_ns, n = _ATTACHMENT.unpack_from(data)
    if n != GID_SIZE:
        raise WireError(f"attachment GID length {n}, expected {GID_SIZE}")
    return Attachment(seq, t_ns, bytes(data[17:]))


def joint_state_cdr(names: list[str], positions: np.ndarray, t_ns: int,
                    velocities: np.ndarray | None = None, frame_id: str = "") -> bytes:
    """A ``sensor_msgs/msg/JointState`` in CDR: ``positions`` [rad] / [m], stamp ``t_ns``."""
    ts = _typestore()
    js = ts.types[JOINT_STATE]
    header = ts.types["std_msgs/msg/Header"]
    stamp = ts.types["builtin_interfaces/msg/Time"]
    msg = js(header=header(stamp=stamp(sec=int(t_ns // 1_000_000_000),
                                       nanosec=int(t_ns % 1_000_000_000)), frame_id=frame_id),
             name=list(names), position=np.asarray(positions, dtype=np.float64),
             velocity=np.asarray([] if velocities is None else velocities, dtype=np.float64),
             effort=np.zeros(0, dtype=np.float64))
    return bytes(ts.serialize_cdr(msg, JOINT_STATE))


def string_cdr(text: str) -> bytes:
    """A ``std_msgs/msg/String`` in CDR."""
    ts = _typestore()
    return bytes(ts.serialize_cdr(ts.types[STRING](data=text), STRING))


@dataclass(frozen=True)
class JointCommand:
    """A decoded /joint_command: joint ``names`` and their ``positions`` [rad] / [m]."""

    names: tuple[str, ...]
    positions: np.ndarray


def parse_joint_command(payload: bytes) -> JointCommand:
    """Decode an untrusted ``JointState`` used as a command: size-capped, names unique and
    short, one finite position per name. WireError says what is wrong."""
    if len(payload) > MAX_PAYLOAD:
        raise WireError(f"payload of {len(payload)} bytes (at most {MAX_PAYLOAD})")
    if len(payload) < 4 or payload[:4] != b"\x00\x01\x00\x00":
        raise WireError("not a little-endian CDR payload")
    try:
        msg = _typestore().deserialize_cdr(payload, JOINT_STATE)
    except Exception as err:  # rosbags raises several kinds on a malformed buffer
        raise WireError(f"malformed JointState: {type(err).__name__}") from None
    names = tuple(msg.name)
    positions = np.asarray(msg.position, dtype=np.float64)
    if not names or len(names) > MAX_JOINTS:
        raise WireError(f"{len(names)} joint names (1..{MAX_JOINTS})")
    if len(set(names)) != len(names):
        raise WireError("a joint is named twice")
    if any(len(n) > MAX_NAME for n in names):
        raise WireError(f"a joint name longer than {MAX_NAME} characters")
    if positions.shape != (len(names),):
        raise WireError(f"{len(names)} names but {positions.size} positions")
    if not np.all(np.isfinite(positions)):
        raise WireError("a position is not a finite number")
    return JointCommand(names, positions)


def now_ns(t_s: float) -> int:
    """``t_s`` [s since the epoch] as integer nanoseconds."""
    return math.floor(t_s * 1e9)
