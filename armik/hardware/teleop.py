"""Leader-follower teleoperation: a leader arm moved by hand drives a follower arm.

The leader is only read: its pose comes from a :class:`~armik.control.io.JointSource` (a model
pose [rad] / [m], or None before the first reading), here the leader's own stream with torque
off (:func:`leader_stream`); a remote arm can be another source. The follower is an ordinary
:class:`~armik.hardware.stream.Stream`: every goal :class:`Teleop` hands it goes through the
follower's safety gate (limits, velocity caps, soft start), and the follower's ``Arm`` switches
torque off on exit unless ``--hold``.

The mapping lives in the follower's hardware file, in a ``[teleop]`` table read with the same
field reader as the rest of the file (one-line errors naming the file and field)::

    [teleop]
    leader = "koch_leader"        # default leader hardware file (optional)
    [[teleop.joint]]
    joint = "gripper"             # a follower joint (one of the file's servos)
    leader_joint = "gripper"      # the leader joint it follows (default: the same name)
    direction = 1                 # 1 or -1
    scale = 1.0                   # (0, 100]
    offset_deg = 0.0              # offset_m for a prismatic joint

follower joint = offset + direction * scale * leader joint. A follower joint not listed follows
the leader joint of the same name one to one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from armik.control.io import JointSource
from armik.core.spec import JointKind
from armik.errors import ConfigError, UnknownNameError
from armik.hardware.config import HardwareConfig
from armik.model.fields import ANGLE_DEG, LENGTH, Fields
from armik.model.files import parse_toml, read_text

#: Teleop steps per follower stream cycle: the leader's latest pose reaches the follower's next
#: cycle within half a cycle of being read, not a whole one (a step is a read and a command).
STEPS_PER_CYCLE = 2

_TELEOP_KEYS = ("leader", "joint")
_JOINT_KEYS = ("joint", "leader_joint", "direction", "scale", "offset_deg", "offset_m")
MAX_SCALE = 100.0


@dataclass(frozen=True)
class JointMap:
    """One follower joint: ``offset + direction * scale * leader`` ([rad], or [m] for a
    prismatic joint)."""

    joint: str
    leader_joint: str
    direction: int = 1
    scale: float = 1.0
    offset: float = 0.0
    field: str = ""  # where the leader joint is named (errors point there)


@dataclass(frozen=True)
class TeleopMap:
    """The follower's ``[teleop]`` table: the default ``leader`` file ("" = none given) and one
    :class:`JointMap` per follower servo, in the follower file's order."""

    leader: str
    joints: tuple[JointMap, ...]

    def bind(self, leader_model: Any, path: Any = None) -> BoundMap:
        """The mapping as arrays against the leader's kinematic model (its ``joints`` and
        ``joint_slice``): UnknownNameError (one line, naming the follower's field) for a
        leader joint the model does not have."""
        movable = [j.name for j in leader_model.joints if j.kind is not JointKind.FIXED]
        index = []
        for m in self.joints:
            if m.leader_joint not in movable:
                raise UnknownNameError("leader joint", m.leader_joint, movable, path=path,
                                       field=m.field)
            index.append(leader_model.joint_slice(m.leader_joint).start)
        return BoundMap(
            index=np.array(index, dtype=np.int64),
            gain=np.array([m.direction * m.scale for m in self.joints], dtype=np.float64),
            offset=np.array([m.offset for m in self.joints], dtype=np.float64),
        )


@dataclass(frozen=True)
class BoundMap:
    """The bound mapping: follower q (servo order) = ``offset + gain * leader_q[index]``."""

    index: np.ndarray
    gain: np.ndarray
    offset: np.ndarray

    def __call__(self, leader_q: np.ndarray) -> np.ndarray:
        """The follower goal [rad] / [m] in the follower file's servo order for the leader's
        model pose ``leader_q``."""
        return self.offset + self.gain * np.asarray(leader_q, dtype=np.float64)[self.index]


def read_teleop_map(cfg: HardwareConfig) -> TeleopMap:
    """The ``[teleop]`` table of the follower's hardware file ``cfg`` (identity by joint name
    when the file has none). One-line ConfigError naming the file and field for a bad entry."""
    servos = {s.joint: s for s in cfg.servos}
    given: dict[str, JointMap] = {}
    leader = ""
    if cfg.path is not None:
        path = cfg.path
        doc = parse_toml(read_text(path, kind="hardware", missing="hardware file not found"),
                         path)
        top = Fields(doc, path, "")
        if top.has("teleop"):
            t = top.table_of("teleop")
            t.check_keys(_TELEOP_KEYS)
            leader = t.name("leader", "") if t.has("leader") else ""
            for f in t.each("joint"):
                f.check_keys(_JOINT_KEYS)
                joint = f.name("joint")
                servo = servos.get(joint)
                if servo is None:
                    raise UnknownNameError("joint", joint, list(servos), path=path,
                                           field=f.field("joint"))
                if joint in given:
                    raise f.error("joint", f"joint '{joint}' is mapped twice",
                                  "keep one [[teleop.joint]] per joint")
                direction = f.integer("direction", 1, lo=-1, hi=1)
                if direction == 0:
                    raise f.error("direction", "direction must be 1 or -1, got 0")
                scale = f.number("scale", 1.0, bound=ANGLE_DEG)
                if not 0.0 < scale <= MAX_SCALE:
                    raise f.error("scale", f"scale {scale:g} must be within (0, {MAX_SCALE:g}]",
                                  "1.0 follows the leader one to one")
                wrong, right = ("offset_deg", "offset_m") if servo.prismatic else (
                    "offset_m", "offset_deg")
                if f.has(wrong):
                    raise f.error(wrong, f"joint '{joint}' is "
                                  f"{'prismatic' if servo.prismatic else 'revolute'}: give "
                                  f"{right}, not {wrong}")
                if servo.prismatic:
                    offset = f.number("offset_m", 0.0, bound=LENGTH)
                else:
                    offset = math.radians(f.number("offset_deg", 0.0, bound=ANGLE_DEG))
                given[joint] = JointMap(joint, f.name("leader_joint", joint), direction,
                                        scale, offset, f.field("leader_joint"))
    joints = tuple(given.get(s.joint, JointMap(s.joint, s.joint, field=f"servo[{i}].joint"))
                   for i, s in enumerate(cfg.servos))
    return TeleopMap(leader=leader, joints=joints)


def check_leader_kinds(teleop: TeleopMap, follower: HardwareConfig,
                       leader: HardwareConfig) -> None:
    """Refuse a follower joint mapped to a leader joint that no leader servo reads, or one of
    the other kind (revolute to prismatic): one line naming the follower file's field."""
    read = {s.joint: s for s in leader.servos}
    for m, s in zip(teleop.joints, follower.servos):
        other = read.get(m.leader_joint)
        if other is None:
            raise UnknownNameError("leader joint", m.leader_joint, list(read),
                                   path=follower.path, field=m.field)
        if other.prismatic != s.prismatic:
            raise ConfigError(
                f"joint '{s.joint}' is {'prismatic' if s.prismatic else 'revolute'} but its "
                f"leader joint '{m.leader_joint}' is not", path=follower.path, field=m.field,
                hint="map it to a leader joint of the same kind")


class Teleop:
    """Each :meth:`step` reads the leader (``source``), maps its pose and commands the follower
    (``sink``, a Stream's ``command``: the follower's safety gate applies there). ``record``,
    if given, is called with (t [s], follower goal) each time a goal was sent."""

    def __init__(self, source: JointSource, sink: Callable[[np.ndarray], None],
                 mapping: BoundMap, record: Callable[[float, np.ndarray], None] | None = None
                 ) -> None:
        self.source = source
        self.sink = sink
        self.mapping = mapping
        self.record = record
        self.sent = 0
        self.last: np.ndarray | None = None

    def step(self, t: float) -> np.ndarray | None:
        """One pass at time ``t`` [s]: the follower goal sent, or None while the leader has not
        been read yet (nothing is sent then)."""
        q = self.source.read()
        if q is None:
            return None
        goal = self.mapping(q)
        if not np.all(np.isfinite(goal)):
            return None  # the stream would drop it too; keep the previous goal
        self.sink(goal)
        self.sent += 1
        self.last = goal
        if self.record is not None:
            self.record(t, goal)
        return goal
