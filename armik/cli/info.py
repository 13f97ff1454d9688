"""``armik info MODEL``: print a model's tree (links, joints, kinds, axes, limits, DOF)."""

from __future__ import annotations

import argparse
import math

from armik.cli.helptext import add_command

#: Deepest level shown by indentation in ``armik info``.
MAX_INDENT = 32


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``info`` command to the subparsers ``sub``."""
    p = add_command(
        sub, "info", help="print a model's links, joints, kinds, axes, limits and DOF",
        description="Print a model's tree: every link, and every joint with its kind, axis, "
        "limits and its place in q, then the number of degrees of freedom. MODEL is "
        "a built-in name (planar2, planar3, planar10, hand, humanoid, desk_arm, koch), a model in "
        "the user folder ($ARMIK_HOME, else ~/.config/armik), or a .toml / .urdf file.",
        example=["armik info planar3", "armik info my_arm.urdf"])
    p.add_argument("model", help="model name, or a .toml / .urdf file")
    p.set_defaults(func=run)


def _limits(model, joint) -> str:  # type: ignore[no-untyped-def]
    from armik.core.spec import JointKind

    s = model.joint_slice(joint.name)
    if joint.kind is JointKind.FIXED:
        return ""
    lo, hi = model.limits.lower[s], model.limits.upper[s]
    if bool(model.limits.wraps[s].all()):
        return "continuous"
    if joint.kind is JointKind.PRISMATIC:
        text = f"[{lo[0]:.4g}, {hi[0]:.4g}] m"
    elif joint.kind is JointKind.FREE:
        parts = [f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo[:3], hi[:3])]
        rot = [f"[{math.degrees(a):.4g}, {math.degrees(b):.4g}]" for a, b in zip(lo[3:], hi[3:])]
        unbounded = all(math.isinf(v) for v in (*lo[3:], *hi[3:]))
        text = (" x ".join(parts) + " m, rotation "
                + ("unbounded" if unbounded else " x ".join(rot) + " deg"))
    else:
        parts = [f"[{math.degrees(a):.4g}, {math.degrees(b):.4g}]" for a, b in zip(lo, hi)]
        text = " x ".join(parts) + " deg"
    vel = float(model.limits.velocity[s][0])
    if math.isfinite(vel):
        unit = "m/s" if joint.kind is JointKind.PRISMATIC else "deg/s"
        shown = vel if joint.kind is JointKind.PRISMATIC else math.degrees(vel)
        if joint.kind is JointKind.FREE:
            unit, shown = "m/s and rad/s", vel
        text += f", <= {shown:.4g} {unit}"
    return text


def format_tree(model) -> list[str]:  # type: ignore[no-untyped-def]
    """The lines ``armik info`` prints for ``model``."""
    from armik.core.spec import JointKind

    src = f" ({model.source})" if model.source else ""
    lines = [f"model {model.name}{src}: {len(model.links)} links, {len(model.joints)} joints, "
             f"{model.dof} DOF"]
    by_parent: dict[str, list] = {}  # type: ignore[type-arg]
    for j in model.joints:
        by_parent.setdefault(j.parent, []).append(j)

    def geom(link_name: str) -> str:
        link = model.links[model.link_index(link_name)]
        return ", ".join(g.shape.value for g in link.geometry) or "no geometry"

    def joint_lines(j, depth: int) -> None:  # type: ignore[no-untyped-def]
        s = model.joint_slice(j.name)
        qtxt = f"q[{s.start}]" if s.stop - s.start == 1 else (
            f"q[{s.start}:{s.stop}]" if s.stop > s.start else "no q")
        kind = "continuous" if j.wraps and j.kind is JointKind.REVOLUTE else j.kind.value
        axis = ""
        if j.kind in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            axis = " axis (" + ", ".join(f"{a:.4g}" for a in j.axis) + ")"
        lim = _limits(model, j)
        lim = f" {lim}" if lim else ""
        # Indentation shows the depth up to MAX_INDENT levels, then the depth is written out:
        # a chain of thousands of links prints in linear, not quadratic, space.
        pad = "  " * (min(depth, MAX_INDENT) + 1)
        if depth > MAX_INDENT:
            pad += f"(depth {depth + 1}) "
        lines.append(f"{pad}+- {j.name} [{kind}{axis}]{lim} {qtxt}")
        lines.append(f"{pad}   {j.child} ({geom(j.child)})")

    root = model.link_names[0]
    lines.append(f"{root} (root, {geom(root)})")
    # Depth first, children in file order, with an explicit stack (a chain may be deeper than
    # Python's recursion limit).
    stack = [(j, 0) for j in reversed(by_parent.get(root, []))]
    while stack:
        j, depth = stack.pop()
        joint_lines(j, depth)
        stack.extend((c, depth + 1) for c in reversed(by_parent.get(j.child, [])))
    lines.append(q_layout(model))
    return lines


def q_layout(model) -> str:  # type: ignore[no-untyped-def]
    """The q layout line: every entry's name in q order, with its unit ([m] or [rad])."""
    unit = []
    for j in model.joints:
        unit += ["m" if j.kind.is_length(k) else "rad" for k in range(j.kind.nq)]
    parts = [f"{n} [{u}]" for n, u in zip(model.q_names, unit)]
    return f"q layout ({model.dof}): " + (", ".join(parts) if parts else "empty")


def run(args: argparse.Namespace) -> int:
    """``armik info``: print the model's tree and DOF; returns the exit status."""
    from armik.model import load_model

    model = load_model(args.model)
    print("\n".join(format_tree(model)))
    return 0
