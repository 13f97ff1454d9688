"""Skins generated from a model's own links, joints and geometry (no mesh files needed).

(The bones themselves, :func:`~armik.skin.bones.bone_segments` and
:func:`~armik.skin.bones.bone_cores`, are in :mod:`armik.skin.bones`.)

* :func:`generate_skin`: chains of elongated links (fingers, arms, legs) become one welded
  tube each, through the joint positions, with rounded ends; every other link with geometry
  (palm, torso, head, pelvis) becomes a rounded box or ellipsoid around its main primitive.
  Each part is weighted automatically by the links it belongs to and their parent, so a
  finger's skin never follows its neighbour.

Works for any model; ``hand`` and ``humanoid`` are the ones it is tuned on.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armik.core.spec import DEFAULT_COLOR, Geometry, JointKind, JointSpec, ShapeKind
from armik.skin.blend import MAX_INFLUENCES, Influences, Skin, SkinMethod
from armik.skin.bones import (
    ELONGATED,
    SkinnableModel,
    apply_transform,
    axis_segment,
    bone_cores,
    bone_segments,
    child_joints,
    geometry_transform,
    half_extents,
    is_elongated,
    primary_geometry,
    tube_radius,
)
from armik.skin.mesh import TriMesh, merge, superellipsoid, tube, vertex_normals
from armik.skin.weights import automatic_weights, box_distances, weights_from_distances

F64 = NDArray[np.float64]

_BOX_ROUNDNESS = 0.35  # superellipsoid exponent for boxes (1 = ellipsoid, -> 0 = box)
#: Tessellation follows size: a part of radius r on a model of size S gets about
#: ``_DETAIL * r / S`` vertices around (even, at least ``_MIN_AROUND``, at most the skin's
#: ``around``): with the whole model ~400 px tall on screen (its default view), edges of
#: ~4 px (2 pi * 400 / 4 ~ 630). An eye, a nail or a finger of a full figure is then not
#: hundreds of sub-pixel triangles (llvmpipe pays per triangle), while the large parts keep
#: the full ``around``.
_DETAIL = 630.0
_MIN_AROUND = 8


def _around_for(radius: float, size: float, most: int, least: int = _MIN_AROUND) -> int:
    """Vertices around a part of ``radius`` [m] on a model of ``size`` [m] (see _DETAIL)."""
    if size <= 0.0:
        return most
    n = 2 * round(0.5 * _DETAIL * radius / size)
    return int(min(most, max(least, n)))


def _flat(g: Geometry) -> bool:
    h = np.sort(half_extents(g))
    return bool(h[1] > ELONGATED * h[0])


def _limb_flags(model: SkinnableModel, kids: dict[str, list[JointSpec]]) -> dict[str, bool]:
    """Which links are limb segments: at most one child and elongated (not flat), or a
    connector (no geometry, or a small ball such as a wrist or fingertip) below one."""
    parent = {j.child: j.parent for j in model.joints}
    by_name = {link.name: link for link in model.links}
    flags: dict[str, bool] = {}
    for link in model.links:  # parents come first (depth-first order)
        g = primary_geometry(link)
        if len(kids[link.name]) > 1:
            flags[link.name] = False
        elif g is None or (is_elongated(g) and not _flat(g)):
            flags[link.name] = True
        else:
            p = parent.get(link.name)
            pg = primary_geometry(by_name[p]) if p is not None else None
            flags[link.name] = bool(
                p is not None and flags.get(p, False) and pg is not None
                and g.shape in (ShapeKind.SPHERE, ShapeKind.ELLIPSOID) and not _flat(g)
                and tube_radius(g) <= 1.5 * tube_radius(pg)
            )
    return flags


def _chains(model: SkinnableModel, kids: dict[str, list[JointSpec]]) -> list[list[str]]:
    by_name = {link.name: link for link in model.links}
    parent = {j.child: j.parent for j in model.joints}
    limb = _limb_flags(model, kids)
    chains = []
    for link in model.links:
        n = link.name
        p = parent.get(n)
        if not limb[n] or (p is not None and limb[p] and len(kids[p]) == 1):
            continue  # not a limb, or continues its parent's chain
        chain = [n]
        while len(kids[chain[-1]]) == 1 and limb[kids[chain[-1]][0].child]:
            chain.append(kids[chain[-1]][0].child)
        if any(by_name[c].geometry for c in chain):
            chains.append(chain)
    return chains


def _chain_tube(model: SkinnableModel, chain: list[str], kids: dict[str, list[JointSpec]],
                poses: dict[str, F64], segments: dict[str, tuple[F64, F64]],
                around: int, size: float) -> TriMesh:
    """One tube through the chain's bone segments (joint to joint), out to the next joint."""
    by_name = {link.name: link for link in model.links}
    points: list[F64] = []
    radii: list[float | None] = []
    for k, n in enumerate(chain):
        a, b = segments[n]
        if k == 0:
            nxt = poses[kids[n][0].child][:3, 3] if kids[n] else b
            if np.linalg.norm(a - nxt) < np.linalg.norm(b - nxt):
                a, b = b, a
        elif np.linalg.norm(b - points[-1]) < np.linalg.norm(a - points[-1]):
            a, b = b, a
        g = primary_geometry(by_name[n])
        r = None if g is None else tube_radius(g)
        points += [a, b]
        radii += [r, r]
    last = chain[-1]
    if kids[last]:
        points.append(poses[kids[last][0].child][:3, 3])
        radii.append(radii[-1])
    known = [r for r in radii if r is not None]
    filled = _fill(radii, known[0])
    pts, rads = [points[0]], [filled[0]]
    for p, r in zip(points[1:], filled[1:]):
        if np.linalg.norm(p - pts[-1]) > 0.25 * min(r, rads[-1]):
            pts.append(p)
            rads.append(r)
        else:
            rads[-1] = max(rads[-1], r)
    if len(pts) < 2:  # a chain without length: a ball
        return superellipsoid((rads[0],) * 3, T=_translation(pts[0]))
    return _sized_tube(np.array(pts), np.array(rads), around, size)


def _sized_tube(points: F64, radii: F64, around: int, size: float) -> TriMesh:
    """A tube whose vertices around follow its largest radius (see _DETAIL), with rings as
    far apart along it as around it (half the mean radius at 16 around) and caps of
    rings in proportion."""
    n = _around_for(float(np.max(radii)), size, around)
    return tube(points, radii, around=n, spacing=8.0 * float(np.mean(radii)) / n,
                cap_rings=max(2, n // 4))


def _fill(values: list[float | None], default: float) -> list[float]:
    out: list[float] = []
    for i, v in enumerate(values):
        if v is None:
            later = next((x for x in values[i:] if x is not None), None)
            v = out[-1] if out else (later if later is not None else default)
        out.append(v)
    return out


def _translation(p: F64) -> F64:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _blob(g: Geometry, T_world_link: F64, around: int, size: float) -> TriMesh:
    if is_elongated(g) and not _flat(g) and g.shape in (ShapeKind.CAPSULE, ShapeKind.CYLINDER):
        a, b = (apply_transform(T_world_link, p) for p in axis_segment(g))
        return _sized_tube(np.array([a, b]), np.full(2, tube_radius(g)), around, size)
    h = half_extents(g)
    exponent = _BOX_ROUNDNESS if g.shape in (ShapeKind.BOX, ShapeKind.CYLINDER) else 1.0
    scale = 1.08 if g.shape is ShapeKind.BOX else 1.0
    n = _around_for(float(np.max(h)), size, around + 8, least=_MIN_AROUND + 2)
    return superellipsoid(h * scale, exponent=exponent, around=n,
                          rings=max(8, around // 2 + 4) if n >= around + 8 else max(6, n // 2),
                          T=T_world_link @ geometry_transform(g))


#: Most vertices a generated skin may have (the humanoid's has about 10,000): every tube and
#: blob is bounded (``tube(max_rings=...)``) and so is the number of links, and this bounds
#: their sum, so a model of many long thin links cannot build a mesh of gigabytes. An exported
#: skin this large (about 29 MB of OBJ) still reads back under the mesh size cap (32 MB).
MAX_SKIN_VERTICES = 400_000


def generate_skin(model: SkinnableModel, *, method: SkinMethod = SkinMethod.LINEAR,
                  around: int = 16) -> Skin:
    """A skin for ``model`` built from its geometry at the rest pose (see the module doc)."""
    poses = model.forward(model.rest_pose())
    names, seg_a, seg_b = bone_segments(model, poses)
    _, centres, axes, halves = bone_cores(model, poses)
    index = {n: i for i, n in enumerate(names)}
    kids = child_joints(model)
    # a part blends with its parent link, but not across a free joint: a floating root's skin
    # follows the root alone, never the world it hangs from
    parent = {j.child: j.parent for j in model.joints if j.kind is not JointKind.FREE}
    parts: list[tuple[TriMesh, list[str]]] = []
    in_chain: set[str] = set()
    segments = {n: (seg_a[i], seg_b[i]) for i, n in enumerate(names)}
    ends = np.concatenate([np.reshape(seg_a, (-1, 3)), np.reshape(seg_b, (-1, 3))])
    size = float(np.max(np.ptp(ends, axis=0))) if len(ends) else 0.0  # [m] the model's extent
    for chain in _chains(model, kids):
        in_chain.update(chain)
        allowed = chain + ([parent[chain[0]]] if chain[0] in parent else [])
        parts.append((_chain_tube(model, chain, kids, poses, segments, around, size),
                      allowed))
    for link in model.links:
        if link.name in in_chain:
            continue
        allowed = [link.name] + ([parent[link.name]] if link.name in parent else [])
        parts.extend((_blob(g, poses[link.name], around, size), allowed)
                     for g in link.geometry)
    if not parts:
        raise ValueError(f"model '{model.name}' has no geometry to build a skin from")
    n_vertices = sum(m.n_vertices for m, _ in parts)
    if n_vertices > MAX_SKIN_VERTICES:
        raise ValueError(f"the skin of model '{model.name}' would have {n_vertices} vertices, "
                         f"more than {MAX_SKIN_VERTICES}")
    idx_rows, w_rows = [], []
    for mesh, allowed in parts:
        cols = np.array([index[n] for n in allowed])
        d = box_distances(mesh.vertices, centres[cols], axes[cols], halves[cols])
        inf = weights_from_distances(d, mesh.faces)
        idx_rows.append(np.where(inf.weights > 0, cols[inf.indices], 0))
        w_rows.append(inf.weights)
    mesh, _ = merge([m for m, _ in parts])
    influences = Influences(np.concatenate(idx_rows), np.concatenate(w_rows))
    assert influences.indices.shape[1] == MAX_INFLUENCES
    bind = np.stack([poses[n] for n in names])
    return Skin(mesh.vertices, vertex_normals(mesh.vertices, mesh.faces), mesh.faces, names,
                bind, influences, method)


def builtin_skin(model: SkinnableModel) -> Skin:
    """The built-in skin of a model: generated; dual quaternions for the humanoid (twisting
    forearms and shins), linear blending elsewhere."""
    method = SkinMethod.DUAL_QUATERNION if model.name == "humanoid" else SkinMethod.LINEAR
    return generate_skin(model, method=method)


def _surface_level(g: Geometry, p_link: F64) -> F64:
    """For points ``(N, 3)`` in the link frame, ~1 on the surface of primitive ``g``, < 1 inside
    and > 1 outside (scaled distance: by the half extents, or from the axis by the radius)."""
    T = geometry_transform(g)
    p = (p_link - T[:3, 3]) @ T[:3, :3]
    h = np.maximum(half_extents(g), 1e-9)
    if g.shape is ShapeKind.BOX:
        return np.asarray(np.max(np.abs(p) / h, axis=1), dtype=np.float64)
    if g.shape in (ShapeKind.CAPSULE, ShapeKind.CYLINDER):
        r = float(g.size[0])
        half = 0.5 * float(g.size[1])
        z = np.clip(p[:, 2], -half, half) if g.shape is ShapeKind.CAPSULE else p[:, 2]
        radial = np.hypot(np.hypot(p[:, 0], p[:, 1]), p[:, 2] - z) / max(r, 1e-9)
        if g.shape is ShapeKind.CYLINDER:
            return np.asarray(np.maximum(radial, np.abs(p[:, 2]) / max(half, 1e-9)))
        return np.asarray(radial, dtype=np.float64)
    return np.asarray(np.linalg.norm(p / h, axis=1), dtype=np.float64)


def _bone_colors(link_geometry: tuple[Geometry, ...], p_link: F64) -> F64:
    """``(N, 4)``: for each point, the colour of the link primitive whose surface it lies on
    (the lowest surface level: a point on the nose is on the nose, not inside the head)."""
    if not link_geometry:
        return np.tile(np.asarray(DEFAULT_COLOR, dtype=np.float64), (len(p_link), 1))
    levels = np.stack([_surface_level(g, p_link) for g in link_geometry], axis=1)
    colors = np.asarray([g.color for g in link_geometry], dtype=np.float64)
    return np.asarray(colors[np.argmin(levels, axis=1)], dtype=np.float64)


def vertex_colors(model: SkinnableModel, skin: Skin) -> F64:
    """``(V, 4)`` RGBA per vertex: the colours of its links blended by weight, so a skin shows
    the model's own colours (clothes, skin, plastic) with soft transitions. For each link the
    colour is that of the primitive the vertex lies on at rest (so hair, eyes, nails and a belt
    keep their colours), else the link's main primitive's."""
    by_name = {link.name: link for link in model.links}
    inf = skin.influences
    V = len(skin.vertices)
    per = np.zeros((V, inf.indices.shape[1], 4), dtype=np.float64)
    homog = np.c_[skin.vertices, np.ones(V)]
    for b, bone in enumerate(skin.bones):
        rows, cols = np.nonzero((inf.indices == b) & (inf.weights > 0))
        if len(rows) == 0:
            continue
        link = by_name.get(bone)
        geometry = link.geometry if link is not None else ()
        p_link = (homog[rows] @ np.linalg.inv(skin.bind_pose[b]).T)[:, :3]
        per[rows, cols] = _bone_colors(tuple(geometry), p_link)
    return np.asarray(np.einsum("vk,vkc->vc", inf.weights, per), dtype=np.float64)


def twist_demo(angle: float, *, length: float = 0.3, radius: float = 0.06,
               method: SkinMethod = SkinMethod.LINEAR) -> tuple[Skin, F64]:
    """The candy-wrapper test: a closed tube on two bones along z (each ``length`` [m], tube
    ``radius`` [m]), automatically weighted, the second bone twisted by ``angle`` [rad] about
    its own axis. Returns the skin (bound at rest) and the twisted bone transforms (2, 4, 4)."""
    z0 = 0.5 * radius
    mesh = tube([[0.0, 0.0, z0], [0.0, 0.0, z0 + length], [0.0, 0.0, z0 + 2 * length]],
                [radius] * 3, around=32, spacing=radius / 6.0)
    a = np.array([[0.0, 0.0, z0], [0.0, 0.0, z0 + length]])
    b = np.array([[0.0, 0.0, z0 + length], [0.0, 0.0, z0 + 2 * length]])
    bind = np.stack([np.eye(4), np.eye(4)])
    bind[:, :3, 3] = a
    skin = Skin(mesh.vertices, vertex_normals(mesh.vertices, mesh.faces), mesh.faces,
                ("lower", "upper"), bind, automatic_weights(mesh.vertices, a, b, mesh.faces),
                method)
    T = bind.copy()
    c, s = math.cos(angle), math.sin(angle)
    T[1, :3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    return skin, T
