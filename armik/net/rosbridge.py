"""The served arm as a ROS 2 node on rmw_zenoh's wire format (no ROS 2 installed).

Publishes ``/joint_states`` (``sensor_msgs/msg/JointState``: the servos' joint names, their
present positions [rad] / [m] and velocities, every stream period) and ``/robot_description``
(``std_msgs/msg/String``, the model's URDF, transient local: a Zenoh advanced publisher with a
one-sample cache that late joiners query, as rmw_zenoh does); subscribes ``/joint_command``
(``sensor_msgs/msg/JointState``, goals by joint name). Each sample carries rmw_zenoh's
attachment; liveliness tokens make the node, its two publishers and its subscription appear in
the ROS graph. Formats: :mod:`armik.net.ros`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from armik.net import ros
from armik.net.wire import State

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RosOptions:
    """Domain, node name and namespace, and the three topics (fully qualified or relative to
    the namespace)."""

    domain: int = 0
    node: str = "armik"
    namespace: str = ""
    joint_states: str = "/joint_states"
    robot_description: str = "/robot_description"
    joint_command: str = "/joint_command"


#: Entity ids inside the node (rmw_zenoh numbers a context's entities; any distinct ids do).
NODE_ID, STATES_ID, DESCRIPTION_ID, COMMAND_ID = 0, 10, 11, 12


class RosBridge:
    """``joints`` in servo order; ``on_command(gid_hex, names, positions)`` gets every
    decoded /joint_command (names unchecked against the arm: the server does that)."""

    def __init__(self, joints: Sequence[str], urdf: str, options: RosOptions,
                 on_command: Callable[[str, tuple[str, ...], np.ndarray], object],
                 on_bad: Callable[[str], None]) -> None:
        self.joints = list(joints)
        self.urdf = urdf
        self.options = options
        self.on_command = on_command
        self.on_bad = on_bad
        self._entities: list[Any] = []
        self._lock = threading.Lock()
        self._seq = 0
        self._states_pub: Any = None
        self.keys: dict[str, str] = {}
        self.tokens: dict[str, str] = {}

    def open(self, session: Any) -> RosBridge:
        """Declare the liveliness tokens, publishers and subscriber on ``session`` and publish
        the URDF once (cached for late joiners)."""
        import zenoh.ext as zext

        o = self.options
        zid = str(session.zid())
        self._zid = zid
        topics = {
            "joint_states": (ros.qualified(o.joint_states, o.namespace), ros.JOINT_STATE,
                             STATES_ID, "MP", ros.QOS_DEFAULT_10),
            "robot_description": (ros.qualified(o.robot_description, o.namespace), ros.STRING,
                                  DESCRIPTION_ID, "MP", ros.QOS_LATCHED_1),
            "joint_command": (ros.qualified(o.joint_command, o.namespace), ros.JOINT_STATE,
                              COMMAND_ID, "MS", ros.QOS_DEFAULT_10),
        }
        self.tokens["node"] = ros.node_token(o.domain, zid, NODE_ID, o.node, o.namespace)
        for name, (topic, typ, eid, kind, qos) in topics.items():
            self.keys[name] = ros.topic_key(o.domain, topic, typ)
            self.tokens[name] = ros.entity_token(o.domain, zid, NODE_ID, eid, kind, o.node,
                                                 topic, typ, qos, o.namespace)
        self._gid = {name: ros.gid(zid, NODE_ID, eid)
                     for name, (_, _, eid, _, _) in topics.items()}
        liveliness = session.liveliness()
        for token in self.tokens.values():
            self._entities.append(liveliness.declare_token(token))
        self._states_pub = session.declare_publisher(self.keys["joint_states"])
        self._entities.append(self._states_pub)
        desc = zext.declare_advanced_publisher(
            session, self.keys["robot_description"], cache=zext.CacheConfig(1),
            publisher_detection=True)
        self._entities.append(desc)
        desc.put(ros.string_cdr(self.urdf),
                 attachment=ros.attachment(1, ros.now_ns(_wall()), self._gid["robot_description"]))
        self._entities.append(session.declare_subscriber(self.keys["joint_command"],
                                                         self._on_command))
        return self

    def close(self) -> None:
        """Undeclare everything (the tokens go last: the graph sees the node leave)."""
        for e in reversed(self._entities):
            try:
                e.undeclare()
            except Exception:  # a closing session
                pass
        self._entities.clear()

    def publish(self, state: State, velocity: np.ndarray | None = None) -> None:
        """One /joint_states sample from a served state (nothing before the first read)."""
        if state.q.size != len(self.joints):
            return
        with self._lock:
            self._seq += 1
            seq = self._seq
        payload = ros.joint_state_cdr(self.joints, state.q, state.t_ns, velocity)
        self._states_pub.put(payload, attachment=ros.attachment(seq, state.t_ns,
                                                                self._gid["joint_states"]))

    def _on_command(self, sample: Any) -> None:
        try:
            att = ros.parse_attachment(None if sample.attachment is None
                                       else bytes(sample.attachment))
            cmd = ros.parse_joint_command(bytes(sample.payload))
        except ros.WireError as err:
            self.on_bad(f"/joint_command refused: {err}")
            return
        self.on_command(att.gid.hex(), cmd.names, cmd.positions)


def _wall() -> float:
    import time

    return time.time()
