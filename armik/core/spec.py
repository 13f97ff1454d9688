"""Frozen, validated descriptions of links, joints and their geometry.

These are the plain data a :class:`~armik.core.tree.KinematicTree` is built from. They live in
the pure core (not in ``armik.model``) because the tree, picking and skinning all read them and
the core may not import the file loaders; ``armik.model`` turns TOML/URDF files into these.

Conventions (the same as URDF):

* Every link has a frame. The root link's frame is the world frame at rest.
* A joint connects ``parent`` -> ``child``. ``origin_xyz`` [m] / ``origin_rpy`` [rad] place the
  joint frame in the parent link's frame. At q = 0 the child link's frame *is* the joint frame;
  the joint's motion is applied in that frame: revolute rotates about ``axis``, prismatic slides
  along ``axis``, ball rotates by the rotation vector ``q[3]`` (axis * angle [rad], exponential
  coordinates), fixed does nothing.
* A ``free`` joint (a floating root) owns six entries ``(tx, ty, tz, rx, ry, rz)``: a
  translation t [m] along the joint frame's axes, then the rotation vector r [rad] (as a ball's),
  ``T_child = T_parent @ origin @ [exp(r) | t]``: the child's origin sits at t in the joint frame
  and its axes are turned by exp(r) about that origin. With ``origin_rpy = 0`` the joint frame's
  axes are the parent's (for the usual root, the world's). A free joint may only hang from the
  root link (it makes its child the figure's floating root); ``axis`` is ignored.
* Geometry is placed in its link's frame by ``xyz`` [m] / ``rpy`` [rad] (roll-pitch-yaw, i.e.
  R = Rz(yaw) Ry(pitch) Rx(roll)). Cylinders and capsules run along their local z axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]


class JointKind(Enum):
    """What a joint allows. ``nq`` is how many entries of q it owns."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"
    BALL = "ball"
    FIXED = "fixed"
    FREE = "free"

    @property
    def nq(self) -> int:
        """Entries of q the joint owns: 1 (revolute, prismatic), 3 (ball), 6 (free), 0 (fixed)."""
        return {"revolute": 1, "prismatic": 1, "ball": 3, "fixed": 0, "free": 6}[self.value]

    def is_length(self, k: int) -> bool:
        """Whether the joint's entry ``k`` of q is a length [m] (a prismatic joint's, a free
        joint's translation 0-2) rather than an angle [rad]."""
        return self is JointKind.PRISMATIC or (self is JointKind.FREE and k < 3)


class ShapeKind(Enum):
    """Primitive shapes.

    Sizes (all [m]) by kind:

    * BOX: (sx, sy, sz) full edge lengths
    * SPHERE: (radius,)
    * CYLINDER: (radius, length) along local z, centred
    * CAPSULE: (radius, length) cylinder part along local z, centred, plus two hemispheres
    * ELLIPSOID: (a, b, c) semi-axes along local x, y, z
    """

    BOX = "box"
    SPHERE = "sphere"
    CYLINDER = "cylinder"
    CAPSULE = "capsule"
    ELLIPSOID = "ellipsoid"

    @property
    def n_size(self) -> int:
        """How many size numbers [m] the shape takes (see the class docstring)."""
        return {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2, "ellipsoid": 3}[self.value]


# suffixes of the q names of a joint with several entries (ball: its rotation vector; free:
# its translation [m], then its rotation vector [rad])
_SUFFIXES = {3: ("x", "y", "z"), 6: ("x", "y", "z", "rx", "ry", "rz")}


def entry_names(joint: str, kind: JointKind) -> tuple[str, ...]:
    """Names of the q entries of joint ``joint`` of ``kind``: the joint's name for one entry,
    ``name.x/.y/.z`` for a ball, ``name.x/.y/.z/.rx/.ry/.rz`` for a free joint, none for a
    fixed one (``Model.q_names``, clips, pose files and sliders all use these)."""
    n = kind.nq
    return (joint,) if n == 1 else tuple(f"{joint}.{s}" for s in _SUFFIXES.get(n, ()))


DEFAULT_COLOR: RGBA = (0.7, 0.7, 0.72, 1.0)


@dataclass(frozen=True)
class Geometry:
    """One primitive attached to a link, placed in the link frame."""

    shape: ShapeKind
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    color: RGBA = DEFAULT_COLOR

    def __post_init__(self) -> None:
        if len(self.size) != self.shape.n_size:
            raise ValueError(
                f"{self.shape.value} needs {self.shape.n_size} size values, got {len(self.size)}"
            )
        if not all(math.isfinite(s) and s > 0.0 for s in self.size):
            raise ValueError(f"{self.shape.value} sizes must be positive, got {self.size}")


@dataclass(frozen=True)
class LinkSpec:
    """A rigid body: a name and the primitives that draw it (and that picking hits)."""

    name: str
    geometry: tuple[Geometry, ...] = ()


@dataclass(frozen=True)
class JointSpec:
    """A joint from ``parent`` to ``child``.

    ``lower``/``upper`` have ``kind.nq`` entries: [rad] for revolute, [m] for prismatic, [rad]
    per rotation-vector component for ball; for free, three translation limits [m] then three
    rotation-vector limits [rad] (``-inf``/``inf`` where unbounded). ``velocity`` is the
    optional speed limit [rad/s] or [m/s] (same for each component). ``wraps`` marks a
    revolute joint that spans a full turn (URDF "continuous"): its angle may wrap instead of
    stopping at a limit. ``stiffness`` (> 0, default 1) weighs the joint's motion in the IK's
    damping: a joint with stiffness 4 moves about a quarter as much as one with 1 for the same
    pull (``W_q`` in :mod:`armik.core.reference`).
    """

    name: str
    kind: JointKind
    parent: str
    child: str
    origin_xyz: Vec3 = (0.0, 0.0, 0.0)
    origin_rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 0.0, 1.0)
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    velocity: float | None = None
    wraps: bool = False
    stiffness: float = 1.0


@dataclass(frozen=True)
class ModelSpec:
    """A whole model before it is built into a tree. ``source`` is the file it came from."""

    name: str
    links: tuple[LinkSpec, ...]
    joints: tuple[JointSpec, ...]
    source: str | None = None
    metadata: dict[str, str] = field(default_factory=dict, compare=False, hash=False)
