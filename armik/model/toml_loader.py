"""Read the armik model TOML format (docs/model_format.md) into a :class:`ModelSpec`.

Two ways to place joints (top-level ``frame``):

* ``frame = "parent"`` (default, URDF-like): each joint has ``origin`` [m] and ``rpy_deg`` in its
  parent link's frame, and ``axis`` in the joint frame.
* ``frame = "world"`` (the seed's rest-pose form): each joint has its centre ``center`` = c_j and
  axis ``axis`` = r_j in world coordinates at rest. Every link frame is then world-aligned at
  rest with its origin at its joint's centre, so ``origin = c_j - c_parent`` and ``rpy = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from armik.core.spec import (
    DEFAULT_COLOR,
    Geometry,
    JointKind,
    JointSpec,
    LinkSpec,
    ModelSpec,
    ShapeKind,
)
from armik.core.transforms import matrix_to_rpy
from armik.errors import UnknownNameError
from armik.model.fields import (
    ANGLE_DEG,
    LENGTH,
    MAX_LINKS,
    RATIO,
    SPEED,
    SPEED_DEG,
    Fields,
    deg,
)
from armik.model.files import parse_toml, read_text

TOP_KEYS = ("name", "description", "frame", "link", "joint", "skin")
#: ``[skin]``: an OBJ mesh and/or an armik weights file, relative to the model file.
SKIN_KEYS = ("mesh", "weights")
LINK_KEYS = ("name", "geometry")
GEOM_KEYS = ("shape", "size", "xyz", "rpy_deg", "color", "from", "to", "radius")
JOINT_KEYS = ("name", "kind", "parent", "child", "origin", "rpy_deg", "center", "axis",
              "min_deg", "max_deg", "min", "max", "max_velocity_deg_s", "max_velocity",
              "stiffness")
KIND_NAMES = ("revolute", "continuous", "prismatic", "ball", "fixed", "free")


def _geometry(g: Fields) -> Geometry:
    g.check_keys(GEOM_KEYS)
    shape_name = g.string("shape")
    shapes = [s.value for s in ShapeKind]
    if shape_name not in shapes:
        raise UnknownNameError("shape", shape_name, shapes, path=g.path, field=g.field("shape"))
    shape = ShapeKind(shape_name)
    color: tuple[float, ...] = DEFAULT_COLOR
    if g.has("color"):
        raw = g.table["color"]
        n = len(raw) if isinstance(raw, list) and len(raw) in (3, 4) else 4
        color = g.vector("color", n, bound=RATIO)
        color = color if n == 4 else (*color, 1.0)
        if not all(0.0 <= c <= 1.0 for c in color):
            raise g.error("color", f"colour components must be in [0, 1], got {list(color)}",
                          "write color = [r, g, b] or [r, g, b, a] with values 0..1")
    if g.has("from") or g.has("to"):
        if shape not in (ShapeKind.CYLINDER, ShapeKind.CAPSULE):
            raise g.error("from", f"from/to only place cylinders and capsules, not a {shape_name}",
                          "use xyz/rpy_deg/size for this shape")
        a = g.vector("from", 3, (0.0, 0.0, 0.0), bound=LENGTH)
        b = g.vector("to", 3, bound=LENGTH)
        d = [b[i] - a[i] for i in range(3)]
        length = math.sqrt(sum(v * v for v in d))
        if length <= 0.0:
            raise g.error("to", "from and to are the same point", "give two different points")
        radius = g.number("radius", bound=LENGTH)
        xyz: tuple[float, ...] = tuple(0.5 * (a[i] + b[i]) for i in range(3))
        rpy: tuple[float, ...] = _rpy_z_to(d)
        size: tuple[float, ...] = (radius, length)
    else:
        size = g.scalar_or_vector("size", shape.n_size, bound=LENGTH) or ()
        if not size:
            raise g.error("size", "missing", f"give {shape.n_size} size value(s) [m]")
        xyz = g.vector("xyz", 3, (0.0, 0.0, 0.0), bound=LENGTH)
        rpy = deg(g.vector("rpy_deg", 3, (0.0, 0.0, 0.0), bound=ANGLE_DEG)) or (0.0, 0.0, 0.0)
    try:
        return Geometry(shape, tuple(size), xyz, rpy, color)  # type: ignore[arg-type]
    except ValueError as err:
        raise g.error("size", str(err), "sizes are positive lengths [m]") from None


def _rpy_z_to(d: list[float]) -> tuple[float, float, float]:
    """Roll-pitch-yaw [rad] of a rotation taking local +z onto direction d."""
    import numpy as np

    n = np.asarray(d) / math.sqrt(sum(v * v for v in d))
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, n)
    s = float(np.linalg.norm(v))
    c = float(z @ n)
    if s < 1e-12:
        return (0.0, 0.0, 0.0) if c > 0 else (math.pi, 0.0, 0.0)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = math.atan2(s, c)
    R = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * (K @ K)
    return matrix_to_rpy(R)


def _limits(j: Fields, kind: JointKind, wraps: bool) -> tuple[tuple[float, ...], ...]:
    n = kind.nq
    if kind is JointKind.FIXED:
        for key in ("min_deg", "max_deg", "min", "max"):
            if j.has(key):
                raise j.error(key, "a fixed joint has no limits", f"remove {key}")
        return (), ()
    if kind is JointKind.FREE:
        return _free_limits(j)
    if kind is JointKind.PRISMATIC:
        for key in ("min_deg", "max_deg"):
            if j.has(key):
                raise j.error(key, "a prismatic joint's limits are lengths",
                              "use min/max in metres")
        lo = j.scalar_or_vector("min", 1, bound=LENGTH)
        hi = j.scalar_or_vector("max", 1, bound=LENGTH)
        if lo is None or hi is None:
            raise j.error("min" if lo is None else "max", "missing",
                          "a prismatic joint needs min and max [m]")
        lo_key, hi_key = "min", "max"
    else:
        for key in ("min", "max"):
            if j.has(key):
                raise j.error(key, "angle limits are given in degrees", f"use {key}_deg")
        lo = deg(j.scalar_or_vector("min_deg", n, bound=ANGLE_DEG))
        hi = deg(j.scalar_or_vector("max_deg", n, bound=ANGLE_DEG))
        lo_key, hi_key = "min_deg", "max_deg"
        if wraps:
            if lo is not None or hi is not None:
                raise j.error("min_deg", "a continuous joint has no limits",
                              "remove min_deg/max_deg or use kind = \"revolute\"")
            return (-math.pi,), (math.pi,)
        if lo is None:
            lo = (-math.pi,) * n
        if hi is None:
            hi = (math.pi,) * n
    for k, (a, b) in enumerate(zip(lo, hi)):
        if a > b:
            unit = (math.degrees(a), math.degrees(b)) if lo_key.endswith("deg") else (a, b)
            comp = f"[{k}]" if n > 1 else ""
            raise j.error(lo_key, f"{lo_key}{comp} = {unit[0]:.6g} is greater than "
                          f"{hi_key}{comp} = {unit[1]:.6g}", f"swap {lo_key} and {hi_key}")
    return lo, hi


def _free_limits(j: Fields) -> tuple[tuple[float, ...], ...]:
    """A free joint's six limits: ``min``/``max`` [m] for the translation (one number or three;
    unbounded when absent), then ``min_deg``/``max_deg`` for the rotation vector (one or three;
    unbounded when absent: the rotation vector is kept within pi by shortening it)."""
    out: list[tuple[float, ...]] = []
    for key, bound, n_default in (("min", LENGTH, -math.inf), ("max", LENGTH, math.inf)):
        v = j.scalar_or_vector(key, 3, bound=bound)
        out.append((n_default,) * 3 if v is None else tuple(v))
    for key, n_default in (("min_deg", -math.inf), ("max_deg", math.inf)):
        v = deg(j.scalar_or_vector(key, 3, bound=ANGLE_DEG))
        out.append((n_default,) * 3 if v is None else tuple(v))
    lo, hi = out[0] + out[2], out[1] + out[3]
    for k, (a, b) in enumerate(zip(lo, hi)):
        if a > b:
            lo_key, hi_key = ("min", "max") if k < 3 else ("min_deg", "max_deg")
            shown = (a, b) if k < 3 else (math.degrees(a), math.degrees(b))
            raise j.error(lo_key, f"{lo_key}[{k % 3}] = {shown[0]:.6g} is greater than "
                          f"{hi_key}[{k % 3}] = {shown[1]:.6g}", f"swap {lo_key} and {hi_key}")
    return lo, hi


def spec_from_toml(data: Mapping[str, Any], path: str | Path | None = None) -> ModelSpec:
    """Build a ModelSpec from parsed TOML ``data`` (``path`` only names the file in errors)."""
    top = Fields(data, path, "")
    top.check_keys(TOP_KEYS)
    name = top.name("name", Path(path).stem[:255] if path else "model")
    frame = top.string("frame", "parent")
    if frame not in ("parent", "world"):
        raise UnknownNameError("frame", frame, ("parent", "world"), path=path, field="frame")
    top.at_most("link", MAX_LINKS, "links")
    top.at_most("joint", MAX_LINKS, "joints")
    links: list[LinkSpec] = []
    for i, lt in enumerate(top.tables("link")):
        lf = Fields(lt, path, f"link[{i}]")
        lf.check_keys(LINK_KEYS)
        geoms = tuple(_geometry(Fields(g, path, f"link[{i}].geometry[{k}]"))
                      for k, g in enumerate(lf.tables("geometry")))
        links.append(LinkSpec(lf.name("name"), geoms))
    raw: list[tuple[Fields, JointSpec]] = []
    for i, jt in enumerate(top.tables("joint")):
        jf = Fields(jt, path, f"joint[{i}]")
        jf.check_keys(JOINT_KEYS)
        kname = jf.string("kind", "revolute")
        if kname not in KIND_NAMES:
            raise UnknownNameError("joint kind", kname, KIND_NAMES, path=path,
                                   field=jf.field("kind"))
        wraps = kname == "continuous"
        kind = JointKind.REVOLUTE if wraps else JointKind(kname)
        if frame == "world":
            for key in ("origin", "rpy_deg"):
                if jf.has(key):
                    raise jf.error(key, f"{key} is for frame = \"parent\" files",
                                   "in a frame = \"world\" file give center = c_j (world, rest)")
            xyz = jf.vector("center", 3, bound=LENGTH)
            rpy: tuple[float, ...] = (0.0, 0.0, 0.0)
        else:
            if jf.has("center"):
                raise jf.error("center", "center is for frame = \"world\" files",
                               "give origin (in the parent frame) or set frame = \"world\"")
            xyz = jf.vector("origin", 3, (0.0, 0.0, 0.0), bound=LENGTH)
            rpy = deg(jf.vector("rpy_deg", 3, (0.0, 0.0, 0.0), bound=ANGLE_DEG)) or (0.0, 0.0, 0.0)
        axis = jf.vector("axis", 3, (0.0, 0.0, 1.0), bound=RATIO)
        if kind in (JointKind.REVOLUTE, JointKind.PRISMATIC) and max(abs(a) for a in axis) == 0:
            raise jf.error("axis", f"zero axis {list(axis)}",
                           "give a non-zero direction, e.g. [0, 0, 1]")
        lo, hi = _limits(jf, kind, wraps)
        vel = None
        if jf.has("max_velocity_deg_s") and jf.has("max_velocity"):
            raise jf.error("max_velocity", "both max_velocity and max_velocity_deg_s given",
                           "keep one of them")
        if jf.has("max_velocity_deg_s"):
            if kind in (JointKind.PRISMATIC, JointKind.FREE):
                raise jf.error("max_velocity_deg_s", f"a {kind.value} joint's speed is in m/s",
                               "use max_velocity [m/s] (a free joint's applies to each entry, "
                               "[m/s] and [rad/s])")
            vel = math.radians(jf.number("max_velocity_deg_s", bound=SPEED_DEG))
        elif jf.has("max_velocity"):
            vel = jf.number("max_velocity", bound=SPEED)
        if vel is not None and vel <= 0:
            raise jf.error("max_velocity_deg_s", f"speed limit {vel} must be > 0",
                           "give a positive speed or omit it")
        stiffness = jf.number("stiffness", 1.0, bound=RATIO)
        if not 1e-6 <= stiffness <= 1e6:
            raise jf.error("stiffness", f"stiffness {stiffness:g} must be from 1e-6 to 1e6",
                           "1 is the default; larger makes the joint move less in IK")
        spec = JointSpec(jf.name("name"), kind, jf.name("parent"), jf.name("child"),
                         xyz, rpy, axis, lo, hi, vel, wraps, stiffness)  # type: ignore[arg-type]
        raw.append((jf, spec))
    joints = [s for _f, s in raw]
    if frame == "world":
        joints = _world_to_parent(joints)
    meta = {"frame": frame, "description": top.string("description", "")}
    meta.update(_skin_files(top, path))
    return ModelSpec(name, tuple(links), tuple(joints), None if path is None else str(path),
                     meta)


def _skin_files(top: Fields, path: str | Path | None) -> dict[str, str]:
    """``[skin]`` mesh / weights as paths relative to the model file's folder, under the
    metadata keys ``skin_mesh`` / ``skin_weights`` (the files are read when the skin is
    loaded, see ``armik.skin.files.load_skin``)."""
    if not top.has("skin"):
        return {}
    sk = top.table_of("skin")
    sk.check_keys(SKIN_KEYS)
    if not any(sk.has(k) for k in SKIN_KEYS):
        raise top.error("skin", "the [skin] table names no file",
                        'give mesh = "arm.obj" and/or weights = "arm.json" (next to this file)')
    base = Path(path).parent if path is not None else Path(".")
    out = {}
    for key, suffix in (("mesh", ".obj"), ("weights", ".json")):
        if sk.has(key):
            rel = sk.string(key, max_len=1024)
            if not rel.strip():
                raise sk.error(key, "is empty", f"give the {suffix} file's path")
            out[f"skin_{key}"] = str(base / rel)
    return out


def _world_to_parent(joints: list[JointSpec]) -> list[JointSpec]:
    """Convert world rest-pose centres c_j to parent-relative origins: c_j - c_parent."""
    center = {j.child: j.origin_xyz for j in joints}
    out = []
    for j in joints:
        c_par = center.get(j.parent, (0.0, 0.0, 0.0))
        rel = tuple(j.origin_xyz[i] - c_par[i] for i in range(3))
        out.append(JointSpec(j.name, j.kind, j.parent, j.child, rel, j.origin_rpy,  # type: ignore[arg-type]
                             j.axis, j.lower, j.upper, j.velocity, j.wraps, j.stiffness))
    return out


def load_toml(path: str | Path) -> ModelSpec:
    """Read a model TOML file. Errors name the file and field."""
    p = Path(path)
    text = read_text(p, kind="model", unreadable="cannot read model file ({reason})",
                     hint="check the path")
    data = parse_toml(text, p, problem="malformed TOML",
                      hint="fix the syntax at the line and column shown")
    return spec_from_toml(data, p)
