"""Default camera placement for a model: look at its rest pose from a sensible direction."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from armik.core.spec import JointKind
from armik.viewer.camera import Camera

FRAME_MARGIN = 1.08  # a little air around the model inside the free area


def motion_normal(model: Any) -> np.ndarray | None:
    """The common axis (world, at rest) of every moving joint if the model is a serial chain of
    revolute joints about parallel axes, i.e. it moves in a plane; None otherwise."""
    parents = [j.parent for j in model.joints if j.kind is not JointKind.FIXED]
    if len(parents) != len(set(parents)):  # a tree (a hand): seen face-on, links hide
        return None
    poses = model.forward(model.rest_pose())
    axes = []
    for j in model.joints:
        if j.kind is JointKind.FIXED:
            continue
        if j.kind is not JointKind.REVOLUTE:
            return None
        a = poses[j.child][:3, :3] @ np.asarray(j.axis, dtype=np.float64)
        axes.append(a / np.linalg.norm(a))
    if not axes or any(abs(float(a @ axes[0])) < 0.99 for a in axes):
        return None
    return axes[0] if axes[0][np.argmax(np.abs(axes[0]))] > 0 else -axes[0]


def view_direction(normal: np.ndarray | None) -> tuple[float, float]:
    """(yaw, pitch) [rad]: a planar model (motion ``normal``) seen nearly face-on but tilted
    for depth; anything else from the front-right (+x is the front) and a little above."""
    if normal is None:
        return (math.radians(-50.0), math.radians(20.0))
    n = np.asarray(normal, dtype=np.float64)
    if abs(n[2]) > 0.7:  # moves in a horizontal plane: from above
        return (math.radians(-90.0), math.radians(78.0))  # near top-down: drags stay in plane
    yaw = math.atan2(-n[1], -n[0]) if abs(n[1]) > abs(n[0]) else math.atan2(n[1], n[0])
    return (yaw - math.radians(12.0), math.radians(18.0))


def reach_circle(pts: np.ndarray, n: int = 16, scale: float = 1.0) -> np.ndarray:
    """Points on a circle in the x-y plane (at the points' mean height) of ``scale`` times the
    farthest point's distance from the z axis: what a chain moving flat about its base can
    sweep. Framing it keeps a planar arm in view however it is posed."""
    r = scale * float(np.max(np.linalg.norm(pts[:, :2], axis=1)))
    z = float(np.mean(pts[:, 2]))
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], axis=1)


@dataclass(frozen=True)
class FreeArea:
    """The part of the window the 3-D view may use, in pixels (origin top-left, y down):
    ``left <= x < right``, ``top <= y < bottom``."""

    left: float
    top: float
    right: float
    bottom: float

    @property
    def width(self) -> float:
        """Width [px], at least 1."""
        return max(1.0, self.right - self.left)

    @property
    def height(self) -> float:
        """Height [px], at least 1."""
        return max(1.0, self.bottom - self.top)


@dataclass(frozen=True)
class Layout:
    """What covers the window: the side panel's width, the HUD box (width, height) at the
    top-left corner, and the height taken at the bottom (messages, timeline) [px]."""

    panel_width: float = 0.0
    hud: tuple[float, float] = (0.0, 0.0)
    bottom: float = 0.0

    def whole(self, size: tuple[int, int]) -> FreeArea:
        """Left of the panel, above the bottom band (the HUD box in its corner)."""
        w, h = size
        return FreeArea(0.0, 0.0, max(64.0, w - self.panel_width), max(64.0, h - self.bottom))

    def hud_area(self) -> FreeArea | None:
        """The HUD box as an area, or None if there is no HUD."""
        hud_w, hud_h = self.hud
        return FreeArea(0.0, 0.0, hud_w, hud_h) if hud_w > 0 and hud_h > 0 else None

    def candidates(self, size: tuple[int, int]) -> list[FreeArea]:
        """Free rectangles to frame the model in: below the HUD, and right of it."""
        w, h = size
        right = max(64.0, w - self.panel_width)
        bottom = max(64.0, h - self.bottom)
        hud_w, hud_h = self.hud
        areas = [FreeArea(0.0, min(hud_h, bottom - 64.0), right, bottom)]
        if hud_w > 0 and right - hud_w > 0.3 * right:
            areas.append(FreeArea(hud_w, 0.0, right, bottom))
        return areas


def lens_shifts(size: tuple[int, int], area: FreeArea) -> tuple[float, float]:
    """(shift_x, shift_y) [NDC] that put the image centre in the middle of ``area``."""
    w, h = size
    cx, cy = (area.left + area.right) / 2.0, (area.top + area.bottom) / 2.0
    return (2.0 * cx / w - 1.0, 1.0 - 2.0 * cy / h)


def sample_poses(model: Any, n: int = 12, seed: int = 0) -> list[np.ndarray]:
    """The rest pose and ``n`` poses drawn uniformly within the joint limits (unlimited
    joints: one turn, unlimited prismatic: +-0.1 m), reproducibly from ``seed``. A floating
    root (free joint) stays at rest: the figure is framed where it stands, moving its limbs."""
    rest = np.asarray(model.rest_pose(), dtype=np.float64)
    if getattr(model, "limits", None) is None:  # a bare kinematic stand-in: its rest pose
        return [rest]
    lo = np.array(model.limits.lower, dtype=np.float64)
    hi = np.array(model.limits.upper, dtype=np.float64)
    span = np.full(model.dof, math.pi)
    for j in model.joints:
        if j.kind is JointKind.PRISMATIC:
            span[model.joint_slice(j.name)] = 0.1
    lo = np.where(np.isfinite(lo), lo, rest - span)
    hi = np.where(np.isfinite(hi), hi, rest + span)
    for j in model.joints:
        if j.kind is JointKind.FREE:
            s = model.joint_slice(j.name)
            lo[s] = hi[s] = rest[s]
    rng = np.random.default_rng(seed)
    return [rest] + [rng.uniform(lo, hi) for _ in range(n)]


def primitive_boxes(model: Any, q: np.ndarray) -> np.ndarray:
    """Every primitive's bounding box at pose ``q`` as 8 world corners (P x 8 x 3) [m]; a link
    without geometry counts as a point (its origin, repeated)."""
    from armik.viewer.picking import geometry_transform
    from armik.viewer.primitives import geometry_corners_world

    poses = model.forward(q)
    boxes = []
    for link in model.links:
        T = poses.get(link.name)
        if T is None:
            continue
        if not link.geometry:
            boxes.append(np.repeat(T[None, :3, 3], 8, axis=0))
        for g in link.geometry:
            boxes.append(geometry_corners_world(T @ geometry_transform(g), g))
    return np.stack(boxes) if boxes else np.zeros((0, 8, 3))


def framing_boxes(model: Any, n: int = 48) -> np.ndarray:
    """Boxes (B x 8 x 3) [m] the default view keeps in sight: every primitive at rest and at
    :func:`sample_poses` (the model across its joint range) down to its floor, and for a
    chain moving in a horizontal plane its reach circle (as two boxes of 8 points)."""
    rest = primitive_boxes(model, model.rest_pose())
    boxes = np.concatenate([primitive_boxes(model, q) for q in sample_poses(model, n)])
    # poses through the floor (z = 0, or the rest pose's lowest point if lower) are not
    # framed: an arm on a table cannot take them
    boxes[..., 2] = np.maximum(boxes[..., 2], min(0.0, float(rest[..., 2].min())))
    normal = motion_normal(model)
    if normal is not None and abs(normal[2]) > 0.7:
        circle = reach_circle(boxes.reshape(-1, 3), scale=1.0)
        boxes = np.concatenate([boxes, circle.reshape(2, 8, 3)])
    return boxes


def framing_points(model: Any, n: int = 48) -> np.ndarray:
    """:func:`framing_boxes` as one list of points (N x 3) [m]."""
    return framing_boxes(model, n).reshape(-1, 3)


def screen_boxes(cam: Camera, boxes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Each box's projected pixel bounding box (B x 4: x0, y0, x1, y1); a box reaching behind
    the eye gets infinite extent."""
    w, h = size
    v = boxes.reshape(-1, 3) - cam.eye
    depth = v @ cam.forward
    t = math.tan(cam.fov_y / 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc_x = (v @ cam.right) / (depth * t * (w / h))
        ndc_y = (v @ cam.up) / (depth * t)
    x = (ndc_x + cam.shift_x + 1.0) * w / 2.0
    y = (1.0 - ndc_y - cam.shift_y) * h / 2.0
    bad = depth <= 1e-9
    x = np.where(bad, np.nan, x).reshape(-1, 8)
    y = np.where(bad, np.nan, y).reshape(-1, 8)
    out = np.stack([x.min(axis=1), y.min(axis=1), x.max(axis=1), y.max(axis=1)], axis=1)
    out[np.isnan(out).any(axis=1)] = (-np.inf, -np.inf, np.inf, np.inf)
    return out


def boxes_clear(
    rects: np.ndarray, area: FreeArea, blocked: tuple[FreeArea, ...] = ()
) -> bool:
    """True if every pixel rect (B x 4) lies inside ``area`` and overlaps none of
    ``blocked``."""
    if len(rects) == 0:
        return True
    x0, y0, x1, y1 = rects.T
    inside = (x0 >= area.left) & (y0 >= area.top) & (x1 <= area.right) & (y1 <= area.bottom)
    if not inside.all():
        return False
    for b in blocked:
        hit = (x0 < b.right) & (x1 > b.left) & (y0 < b.bottom) & (y1 > b.top)
        if hit.any():
            return False
    return True


def frame_in(
    cam: Camera, pts: np.ndarray, size: tuple[int, int], layout: Layout
) -> tuple[Camera, FreeArea]:
    """``cam`` (its direction kept) framing ``pts`` (N x 3, or boxes B x 8 x 3) [m] where they
    show largest: in the whole area left of the panel and above the bottom band if they stay
    clear of the HUD box there, else in the free rectangle below or right of the HUD. Returns
    the camera and the area the points are inside (the HUD box, if any, excepted)."""
    pts = np.asarray(pts, dtype=np.float64)
    flat = pts.reshape(-1, 3)
    boxes = pts if pts.ndim == 3 else flat[:, None, :].repeat(8, axis=1)
    best: tuple[Camera, FreeArea] | None = None

    def fit(area: FreeArea) -> Camera:
        sx, sy = lens_shifts(size, area)
        return replace(cam, shift_x=sx, shift_y=sy).frame(
            flat, aspect=area.width / area.height, margin=FRAME_MARGIN,
            fill_y=area.height / size[1],
        )

    for area in layout.candidates(size):
        c = fit(area)
        if best is None or c.distance < best[0].distance:
            best = (c, area)
    assert best is not None
    whole, hud = layout.whole(size), layout.hud_area()
    if hud is not None:
        c = fit(whole)
        for _ in range(8):  # zooming out draws the model in, away from the HUD's corner
            if c.distance >= best[0].distance:
                break
            if boxes_clear(screen_boxes(c, boxes, size), whole, (hud,)):
                best = (c, whole)
                break
            c = replace(c, distance=c.distance * 1.06)
    return best


def default_camera_for(model: Any, size: tuple[int, int], panel_width: int = 0) -> Camera:
    """A camera keeping all of ``model`` in view, at rest and across its joint range, in the
    window's free area (left of a panel ``panel_width`` [px] wide)."""
    return default_view(model, size, Layout(panel_width=panel_width))[0]


def framing(model: Any) -> tuple[Camera, np.ndarray]:
    """What the default view takes from ``model``: its direction (as a camera) and
    :func:`framing_boxes`. It depends on the model only (49 FK poses): compute it once per
    model and pass it to :func:`default_view`."""
    yaw, pitch = view_direction(motion_normal(model))
    return Camera(yaw=yaw, pitch=pitch), framing_boxes(model)


def default_view(
    model: Any, size: tuple[int, int], layout: Layout,
    framed: tuple[Camera, np.ndarray] | None = None,
) -> tuple[Camera, FreeArea]:
    """:func:`default_camera_for` and the free area it frames the model in (clear of the HUD
    box, :meth:`Layout.hud_area`, in every case). ``framed``: :func:`framing` of ``model``,
    if the caller keeps it."""
    camera, boxes = framing(model) if framed is None else framed
    return frame_in(camera, boxes, size, layout)
