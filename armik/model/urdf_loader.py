"""Read a URDF file into a :class:`ModelSpec` (the same internal model as the TOML format).

Supported: ``<joint type="revolute|continuous|prismatic|fixed">`` with ``<origin xyz rpy>``,
``<axis xyz>`` (URDF default 1 0 0), ``<limit lower upper velocity>``, ``<parent>``/``<child>``;
``<link>`` ``<visual>`` geometry ``<box size>``, ``<cylinder radius length>``, ``<sphere radius>``
with ``<origin>`` and a ``<material>`` colour (inline or by name). Meshes are skipped with one
logged warning per file; ``<mimic>`` is ignored (the joint becomes independent) with a notice.
Everything else (inertial, collision, transmission, gazebo...) is ignored.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from armik.core.spec import (
    DEFAULT_COLOR,
    Geometry,
    JointKind,
    JointSpec,
    LinkSpec,
    ModelSpec,
    ShapeKind,
)
from armik.errors import ConfigError, UnknownNameError
from armik.model.fields import (
    ANGLE,
    ANY,
    LENGTH,
    MAX_LINKS,
    RATIO,
    SPEED,
    Bound,
    check_name,
    show,
)
from armik.model.files import read_text

log = logging.getLogger(__name__)

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating")


class _Reader:
    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.skipped = 0
        self.skipped_links: list[str] = []

    def error(self, field: str, problem: str, hint: str) -> ConfigError:
        return ConfigError(problem, path=self.path, field=field, hint=hint)

    def floats(self, el: ET.Element | None, attr: str, n: int, default: tuple[float, ...],
               field: str, bound: Bound = ANY) -> tuple[float, ...]:
        if el is None or el.get(attr) is None:
            return default
        text = el.get(attr, "")
        try:
            vals = tuple(float(v) for v in text.split())
        except ValueError:
            raise self.error(f"{field} {attr}", f"expected {n} numbers, got {show(text)}",
                             f"write {attr}=\"{' '.join(['0'] * n)}\"") from None
        if len(vals) != n or not all(math.isfinite(v) for v in vals):
            raise self.error(f"{field} {attr}", f"expected {n} finite numbers, got {show(text)}",
                             f"write {attr}=\"{' '.join(['0'] * n)}\"")
        for v in vals:
            if abs(v) > bound.limit:
                raise self.error(f"{field} {attr}", f"{v:.6g} {bound.unit} is out of range "
                                 f"(|value| <= {bound.limit:g} {bound.unit})",
                                 "check the value and its unit")
        return vals

    def number(self, el: ET.Element, attr: str, default: float | None, field: str,
               bound: Bound = ANY) -> float:
        if el.get(attr) is None:
            if default is None:
                raise self.error(f"{field} {attr}", "missing", f"add {attr}=\"...\"")
            return default
        return self.floats(el, attr, 1, (0.0,), field, bound)[0]

    def name(self, el: ET.Element, what: str, index: int) -> str:
        n = el.get("name")
        if not n:
            raise self.error(f"{what}[{index}]", f"a <{what}> without a name",
                             f"add name=\"...\" to every <{what}>")
        return check_name(n, self.path, f"{what}[{index}] name")


def _color(rd: _Reader, visual: ET.Element, materials: dict[str, tuple[float, ...]],
           field: str) -> tuple[float, ...]:
    mat = visual.find("material")
    if mat is None:
        return DEFAULT_COLOR
    c = mat.find("color")
    if c is not None:
        return rd.floats(c, "rgba", 4, DEFAULT_COLOR, f"{field} <material><color>")
    return materials.get(mat.get("name", ""), DEFAULT_COLOR)


def _link(rd: _Reader, el: ET.Element, index: int,
          materials: dict[str, tuple[float, ...]]) -> LinkSpec:
    name = rd.name(el, "link", index)
    geoms: list[Geometry] = []
    skipped = 0
    for vi, vis in enumerate(el.findall("visual")):
        field = f"link '{name}' <visual>[{vi}]"
        origin = vis.find("origin")
        xyz = rd.floats(origin, "xyz", 3, (0.0, 0.0, 0.0), f"{field} <origin>", LENGTH)
        rpy = rd.floats(origin, "rpy", 3, (0.0, 0.0, 0.0), f"{field} <origin>", ANGLE)
        color = _color(rd, vis, materials, field)
        g = vis.find("geometry")
        shape = None if g is None or len(g) == 0 else g[0]
        if shape is None:
            continue
        try:
            if shape.tag == "box":
                size = rd.floats(shape, "size", 3, (), f"{field} <box>", LENGTH)
                if not size:
                    raise rd.error(f"{field} <box> size", "missing", "add size=\"x y z\"")
                geoms.append(Geometry(ShapeKind.BOX, size, xyz, rpy, color))  # type: ignore[arg-type]
            elif shape.tag == "cylinder":
                r = rd.number(shape, "radius", None, f"{field} <cylinder>", LENGTH)
                L = rd.number(shape, "length", None, f"{field} <cylinder>", LENGTH)
                geoms.append(Geometry(ShapeKind.CYLINDER, (r, L), xyz, rpy, color))  # type: ignore[arg-type]
            elif shape.tag == "sphere":
                r = rd.number(shape, "radius", None, f"{field} <sphere>", LENGTH)
                geoms.append(Geometry(ShapeKind.SPHERE, (r,), xyz, rpy, color))  # type: ignore[arg-type]
            else:
                skipped += 1
        except ValueError as err:
            raise rd.error(f"{field} <{shape.tag}>", str(err), "sizes are positive lengths [m]"
                           ) from None
    rd.skipped += skipped
    if skipped:
        rd.skipped_links.append(name)
    return LinkSpec(name, tuple(geoms))


def _joint(rd: _Reader, el: ET.Element, index: int) -> JointSpec:
    name = rd.name(el, "joint", index)
    field = f"joint '{name}'"
    jtype = el.get("type", "")
    if jtype not in JOINT_TYPES:
        raise UnknownNameError("joint type", jtype, JOINT_TYPES, path=rd.path,
                               field=f"{field} type")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or not parent.get("link"):
        raise rd.error(f"{field} <parent>", "missing parent link", "add <parent link=\"...\"/>")
    if child is None or not child.get("link"):
        raise rd.error(f"{field} <child>", "missing child link", "add <child link=\"...\"/>")
    origin = el.find("origin")
    xyz = rd.floats(origin, "xyz", 3, (0.0, 0.0, 0.0), f"{field} <origin>", LENGTH)
    rpy = rd.floats(origin, "rpy", 3, (0.0, 0.0, 0.0), f"{field} <origin>", ANGLE)
    axis = rd.floats(el.find("axis"), "xyz", 3, (1.0, 0.0, 0.0), f"{field} <axis>", RATIO)
    if el.find("mimic") is not None:
        log.warning("%s: joint '%s': <mimic> ignored, the joint moves independently",
                    rd.path, name)
    kind = {"revolute": JointKind.REVOLUTE, "continuous": JointKind.REVOLUTE,
            "prismatic": JointKind.PRISMATIC, "fixed": JointKind.FIXED,
            "floating": JointKind.FREE}[jtype]
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    velocity = None
    lim = el.find("limit")
    if kind is JointKind.FREE:  # a floating root: URDF gives it no limits, unbounded here
        if lim is not None:
            log.warning("%s: joint '%s': <limit> of a floating joint ignored (unbounded)",
                        rd.path, name)
        parent_name = check_name(parent.get("link", ""), rd.path, f"{field} <parent> link")
        child_name = check_name(child.get("link", ""), rd.path, f"{field} <child> link")
        return JointSpec(name, kind, parent_name, child_name, xyz, rpy,  # type: ignore[arg-type]
                         axis, (-math.inf,) * 6, (math.inf,) * 6)  # type: ignore[arg-type]
    if kind is not JointKind.FIXED and jtype != "continuous" and lim is None:
        raise rd.error(f"{field} <limit>", f"a {jtype} joint needs a <limit>",
                       "add <limit lower=\"...\" upper=\"...\" effort=\"1\" velocity=\"1\"/>")
    if lim is not None and kind is not JointKind.FIXED:
        v = rd.number(lim, "velocity", 0.0, f"{field} <limit>", SPEED)
        velocity = v if v > 0.0 else None
    if jtype == "continuous":
        lower, upper = (-math.pi,), (math.pi,)
    elif kind is not JointKind.FIXED and lim is not None:
        unit = LENGTH if kind is JointKind.PRISMATIC else ANGLE
        lo = rd.number(lim, "lower", 0.0, f"{field} <limit>", unit)
        hi = rd.number(lim, "upper", 0.0, f"{field} <limit>", unit)
        if lo > hi:
            raise rd.error(f"{field} <limit>", f"lower {lo:.6g} > upper {hi:.6g}",
                           "swap lower and upper")
        lower, upper = (lo,), (hi,)
    if kind is not JointKind.FIXED and max(abs(a) for a in axis) == 0.0:
        raise rd.error(f"{field} <axis>", "zero axis \"0 0 0\"",
                       "give a non-zero direction, e.g. xyz=\"0 0 1\"")
    parent_name = check_name(parent.get("link", ""), rd.path, f"{field} <parent> link")
    child_name = check_name(child.get("link", ""), rd.path, f"{field} <child> link")
    return JointSpec(name, kind, parent_name, child_name,
                     xyz, rpy, axis, lower, upper, velocity,  # type: ignore[arg-type]
                     wraps=jtype == "continuous")


def spec_from_urdf(text: str, path: str | Path | None = None) -> ModelSpec:
    """Parse URDF ``text`` (``path`` only names the file in errors)."""
    p = None if path is None else Path(path)
    rd = _Reader(p)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ConfigError(f"malformed URDF XML: {err}", path=p,
                          hint="fix the XML at the line and column shown") from None
    if root.tag != "robot":
        raise rd.error("<robot>", f"the root element is <{root.tag}>, not <robot>",
                       "a URDF file starts with <robot name=\"...\">")
    materials: dict[str, tuple[float, ...]] = {}
    for mat in root.findall("material"):
        c = mat.find("color")
        if c is not None and mat.get("name"):
            materials[mat.get("name", "")] = rd.floats(c, "rgba", 4, DEFAULT_COLOR,
                                                       f"material '{mat.get('name')}'")
    link_els, joint_els = root.findall("link"), root.findall("joint")
    for what, els in (("link", link_els), ("joint", joint_els)):
        if len(els) > MAX_LINKS:
            raise rd.error(f"<{what}>", f"{len(els)} {what}s, more than the {MAX_LINKS} armik "
                           "handles", "split the model")
    links = tuple(_link(rd, el, i, materials) for i, el in enumerate(link_els))
    joints = tuple(_joint(rd, el, i) for i, el in enumerate(joint_els))
    if rd.skipped:
        shown = ", ".join(rd.skipped_links[:5]) + (", ..." if len(rd.skipped_links) > 5 else "")
        log.warning("%s: skipped %d mesh visual(s) on link(s) %s; armik draws only box, "
                    "cylinder and sphere visuals", p or "URDF", rd.skipped, shown)
    name = check_name(root.get("name") or (p.stem[:255] if p else "robot"), p, "<robot> name")
    return ModelSpec(name, links, joints, None if p is None else str(p), {"format": "urdf"})


def load_urdf(path: str | Path) -> ModelSpec:
    """Read a URDF file. Errors name the file and the element."""
    p = Path(path)
    text = read_text(p, kind="model", unreadable="cannot read URDF file ({reason})",
                     hint="check the path")
    return spec_from_urdf(text, p)
