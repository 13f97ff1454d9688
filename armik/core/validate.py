"""Check a :class:`~armik.core.spec.ModelSpec` before it is built: names, tree shape, limits.

Every problem raises one armik error naming the file (``spec.source``), the field and what to do.
"""

from __future__ import annotations

import math

from armik.core.spec import JointKind, JointSpec, ModelSpec
from armik.errors import ConfigError, UnknownNameError


def _jfield(j: JointSpec, what: str) -> str:
    return f"joint '{j.name}'.{what}"


def check_names(spec: ModelSpec) -> None:
    """Check that there is a link, that link and joint names are non-empty and unique, and
    that every joint's parent and child name a link (ConfigError or UnknownNameError)."""
    src = spec.source
    if not spec.links:
        raise ConfigError("the model has no links", path=src, field="link",
                          hint="add at least one link (the root)")
    seen: set[str] = set()
    for i, link in enumerate(spec.links):
        if not link.name:
            raise ConfigError("empty link name", path=src, field=f"link[{i}].name",
                              hint="give every link a unique name")
        if link.name in seen:
            raise ConfigError(f"duplicate link name '{link.name}'", path=src,
                              field=f"link[{i}].name", hint="link names must be unique")
        seen.add(link.name)
    jseen: set[str] = set()
    for i, j in enumerate(spec.joints):
        if not j.name:
            raise ConfigError("empty joint name", path=src, field=f"joint[{i}].name",
                              hint="give every joint a unique name")
        if j.name in jseen:
            raise ConfigError(f"duplicate joint name '{j.name}'", path=src,
                              field=f"joint[{i}].name", hint="joint names must be unique")
        jseen.add(j.name)
        for role in ("parent", "child"):
            name = getattr(j, role)
            if name not in seen:
                raise UnknownNameError("link", name, [lk.name for lk in spec.links],
                                       context=f"joint '{j.name}'", path=src,
                                       field=_jfield(j, role))


def check_joint_values(spec: ModelSpec) -> None:
    """Check each joint's numbers: origin [m], rpy [rad] and axis as 3 finite numbers, a
    non-zero axis for revolute/prismatic, one lower <= upper limit pair per q entry ([rad] or
    [m]), stiffness from 1e-6 to 1e6 and a positive velocity limit [rad/s] or [m/s]."""
    src = spec.source
    for j in spec.joints:
        nums = (*j.origin_xyz, *j.origin_rpy, *j.axis)
        if len(j.origin_xyz) != 3 or len(j.origin_rpy) != 3 or len(j.axis) != 3:
            raise ConfigError("origin, rpy and axis need 3 numbers each", path=src,
                              field=_jfield(j, "origin"), hint="write [x, y, z]")
        if not all(math.isfinite(v) for v in nums):
            raise ConfigError(f"non-finite number in {nums}", path=src,
                              field=_jfield(j, "origin"), hint="use finite numbers")
        if j.kind in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            if math.sqrt(sum(a * a for a in j.axis)) < 1e-9:
                raise ConfigError(f"zero axis {list(j.axis)}", path=src,
                                  field=_jfield(j, "axis"),
                                  hint="give a non-zero direction, e.g. [0, 0, 1]")
        n = j.kind.nq
        if len(j.lower) != n or len(j.upper) != n:
            raise ConfigError(f"{j.kind.value} joint needs {n} lower and upper limit values, got "
                              f"{len(j.lower)} and {len(j.upper)}", path=src,
                              field=_jfield(j, "limits"), hint=f"give {n} value(s) each")
        for k, (lo, hi) in enumerate(zip(j.lower, j.upper)):
            if math.isnan(lo) or math.isnan(hi):
                raise ConfigError("NaN limit", path=src, field=_jfield(j, "limits"),
                                  hint="use numbers")
            if lo == math.inf or hi == -math.inf:
                raise ConfigError(f"limit range [{lo:g}, {hi:g}] is empty", path=src,
                                  field=_jfield(j, "limits"),
                                  hint="min must be below +inf and max above -inf")
            if lo > hi:
                comp = f"[{k}]" if n > 1 else ""
                raise ConfigError(f"min {lo:.6g} > max {hi:.6g}{comp}", path=src,
                                  field=_jfield(j, "limits"), hint="swap min and max")
        if not (math.isfinite(j.stiffness) and 1e-6 <= j.stiffness <= 1e6):
            raise ConfigError(f"stiffness {j.stiffness} must be a number from 1e-6 to 1e6",
                              path=src, field=_jfield(j, "stiffness"),
                              hint="1 is the default; larger makes the joint move less in IK")
        if j.velocity is not None and not (j.velocity > 0.0):
            raise ConfigError(f"velocity limit {j.velocity} must be > 0", path=src,
                              field=_jfield(j, "velocity"), hint="give a positive speed or omit it")


def check_tree(spec: ModelSpec) -> str:
    """Check that links and joints form one tree; return the root link's name."""
    src = spec.source
    parent_joint: dict[str, JointSpec] = {}
    for j in spec.joints:
        if j.parent == j.child:
            raise ConfigError(f"joint '{j.name}' connects link '{j.child}' to itself (a cycle)",
                              path=src, field=_jfield(j, "child"),
                              hint="parent and child must be different links")
        if j.child in parent_joint:
            other = parent_joint[j.child]
            raise ConfigError(
                f"link '{j.child}' is the child of two joints, '{other.name}' and '{j.name}'",
                path=src, field=_jfield(j, "child"),
                hint="every link has one parent joint; a closed loop is not a tree")
        parent_joint[j.child] = j
    roots = [lk.name for lk in spec.links if lk.name not in parent_joint]
    if len(roots) > 1:
        raise ConfigError(
            f"two roots: links {', '.join(repr(r) for r in roots[:4])} have no parent joint",
            path=src, field="joint",
            hint="connect every link but one (the root) to a parent with a joint")
    children: dict[str, list[str]] = {}
    for j in spec.joints:
        children.setdefault(j.parent, []).append(j.child)
    reached: set[str] = set()
    stack = list(roots)
    while stack:
        name = stack.pop()
        reached.add(name)
        stack.extend(children.get(name, ()))
    missing = [lk.name for lk in spec.links if lk.name not in reached]
    if missing:
        # follow parents from a missing link until a name repeats: that is the cycle
        start = missing[0]
        path_names = [start]
        cur = parent_joint[start].parent
        while cur not in path_names:
            path_names.append(cur)
            cur = parent_joint[cur].parent
        loop = [*path_names[path_names.index(cur):], cur]
        j = parent_joint[start]
        raise ConfigError(f"cycle: links {' <- '.join(loop)}", path=src,
                          field=_jfield(j, "parent"),
                          hint="a model is a tree: one root, every other link has one parent")
    return roots[0]


def check_free_joints(spec: ModelSpec, root: str) -> None:
    """Check that every free joint hangs from the root link ``root`` (a floating root), else
    ConfigError naming the joint and its parent."""
    for j in spec.joints:
        if j.kind is JointKind.FREE and j.parent != root:
            raise ConfigError(
                f"free joint '{j.name}' hangs from link '{j.parent}', not from the root "
                f"link '{root}'", path=spec.source, field=_jfield(j, "parent"),
                hint=f"a free joint is a floating root: give it parent = \"{root}\", or use "
                     f"kind = \"ball\" (rotation only) here")


def check_spec(spec: ModelSpec) -> str:
    """Run every check; return the root link's name."""
    check_names(spec)
    check_joint_values(spec)
    root = check_tree(spec)
    check_free_joints(spec, root)
    return root
