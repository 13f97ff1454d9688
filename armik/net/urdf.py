"""A URDF of an armik model, for ``/robot_description``: links with their primitives as visuals,
joints with origin, axis and limits. Pure (a string from the model).

Capsules are drawn as cylinders of the same radius and length, ellipsoids as spheres of the
largest semi-axis (URDF has neither). A ball joint has no URDF equivalent: it is
written as three revolute joints through two small helper links (``<name>_x``, ``<name>_y``),
(the model's q names are ``name.x`` ...; the URDF's joints ``name_x`` ...). A free joint (a
floating root) is a URDF ``floating`` joint.
"""

from __future__ import annotations

import math
from typing import Any
from xml.sax.saxutils import quoteattr

from armik.core.spec import JointKind, ShapeKind


def _v(values: Any) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _visuals(link: Any) -> list[str]:
    out = []
    for g in link.geometry:
        origin = f'<origin xyz="{_v(g.xyz)}" rpy="{_v(g.rpy)}"/>'
        if g.shape is ShapeKind.BOX:
            geoms = [f'<box size="{_v(g.size)}"/>']
        elif g.shape is ShapeKind.SPHERE:
            geoms = [f'<sphere radius="{g.size[0]:.9g}"/>']
        elif g.shape in (ShapeKind.CYLINDER, ShapeKind.CAPSULE):
            geoms = [f'<cylinder radius="{g.size[0]:.9g}" length="{g.size[1]:.9g}"/>']
        else:
            geoms = [f'<sphere radius="{max(g.size):.9g}"/>']
        rgba = _v(g.color)
        for geom in geoms:
            out.append(f"    <visual>{origin}<geometry>{geom}</geometry>"
                       f'<material name=""><color rgba="{rgba}"/></material></visual>')
    return out


def _limit(lower: float, upper: float, velocity: float | None) -> str:
    vel = 0.0 if velocity is None or not math.isfinite(velocity) else float(velocity)
    return (f'<limit lower="{lower:.9g}" upper="{upper:.9g}" effort="0" '
            f'velocity="{vel:.9g}"/>')


def model_urdf(model: Any) -> str:
    """The URDF text of ``model`` (an :class:`armik.Model`)."""
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(model.name)}>"]
    for link in model.links:
        lines.append(f"  <link name={quoteattr(link.name)}>")
        lines.extend(_visuals(link))
        lines.append("  </link>")
    for j in model.joints:
        origin = f'<origin xyz="{_v(j.origin_xyz)}" rpy="{_v(j.origin_rpy)}"/>'
        parent, child = quoteattr(j.parent), quoteattr(j.child)
        if j.kind is JointKind.BALL:
            names = [f"{j.name}_x", f"{j.name}_y", f"{j.name}_z"]
            links = [j.parent, f"{j.name}_x_link", f"{j.name}_y_link", j.child]
            for k, axis in enumerate(("1 0 0", "0 1 0", "0 0 1")):
                if k < 2:
                    lines.append(f"  <link name={quoteattr(links[k + 1])}/>")
                first = origin if k == 0 else '<origin xyz="0 0 0" rpy="0 0 0"/>'
                lines.append(
                    f"  <joint name={quoteattr(names[k])} type=\"revolute\">{first}"
                    f"<parent link={quoteattr(links[k])}/><child link={quoteattr(links[k + 1])}/>"
                    f'<axis xyz="{axis}"/>{_limit(j.lower[k], j.upper[k], j.velocity)}</joint>')
            continue
        if j.kind is JointKind.FIXED:
            kind = "fixed"
        elif j.kind is JointKind.FREE:
            kind = "floating"  # a free root: URDF has no limits for it
        elif j.kind is JointKind.PRISMATIC:
            kind = "prismatic"
        else:
            lo, hi = (j.lower[0], j.upper[0]) if j.lower else (-math.inf, math.inf)
            kind = "continuous" if j.wraps or not (math.isfinite(lo) and math.isfinite(hi)) \
                else "revolute"
        body = f"{origin}<parent link={parent}/><child link={child}/>"
        if kind not in ("fixed", "floating"):
            body += f'<axis xyz="{_v(j.axis)}"/>'
            if kind != "continuous":
                body += _limit(j.lower[0], j.upper[0], j.velocity)
        lines.append(f"  <joint name={quoteattr(j.name)} type=\"{kind}\">{body}</joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
