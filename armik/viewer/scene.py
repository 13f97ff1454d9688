"""One frame's 3-D scene, the same for the window, the offscreen renderer and video export.

:func:`draw_scene` draws background, the ground grid with the model's soft shadow, the model at
pose ``q``, an optional translucent ghost pose, joint axes and pins, using
:class:`armik.viewer.render.Renderer`, into its multisampled scene target; the caller ends the
scene (``renderer.end_scene()``) before drawing HUD or panels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from armik.core.spec import JointKind
from armik.core.transforms import axis_angle_matrix
from armik.viewer.camera import Camera
from armik.viewer.render import BONE, GHOST, HIGHLIGHT, LIMIT_ARC, Renderer, model_bounds


class PinLike(Protocol):
    """What the scene draws of a pin (read-only, so frozen dataclasses like Pin fit)."""

    @property
    def link(self) -> str:
        """Name of the pinned link."""

    @property
    def point(self) -> Any:
        """The pinned point, (3,) in the link frame [m]."""

    @property
    def target(self) -> Any:
        """Where the point is pulled to, (3,) in the world frame [m]."""


@dataclass(frozen=True)
class Floor:
    """Where the floor grid goes: height ``z`` [m], centre (x, y) and half extent [m]."""

    z: float
    centre: tuple[float, float]
    half_extent: float
    size: float  # the model's bounding-box diagonal at rest [m], for axis lengths

    @classmethod
    def for_model(cls, model: Any) -> Floor:
        """Under the model's rest pose: at z = 0, or lower if the model reaches below."""
        pts = model_bounds(model.links, model.forward(model.rest_pose()))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        diag = float(np.linalg.norm(hi - lo))
        z = min(0.0, float(lo[2]))
        centre = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0)
        return cls(z, (float(centre[0]), float(centre[1])), max(0.5, 1.5 * diag), max(diag, 0.05))


@dataclass(frozen=True)
class SceneOptions:
    """What a frame shows besides the model at its pose: grid, shadow, axes, bones, the
    selected / hovered link and pin, a ghost pose and one joint's range."""

    grid: bool = True
    shadow: bool = True
    show_model: bool = True
    axes: bool = False
    bones: bool = True  # a thin line from each link's origin to its children's (skeleton)
    selected_link: str | None = None
    hover_link: str | None = None
    selected_pin: int | None = None
    ghost_q: np.ndarray | None = None
    limit_entry: Any = None  # a QEntry: its joint's range is drawn in 3-D (arc / slide)


def pin_world_points(
    pins: Sequence[PinLike], poses: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """(points on the links, targets), both N x 3 world [m]."""
    if not pins:
        return np.zeros((0, 3)), np.zeros((0, 3))
    pts = []
    for p in pins:
        T = poses[p.link]
        pts.append(T[:3, :3] @ np.asarray(p.point, dtype=np.float64) + T[:3, 3])
    return np.asarray(pts), np.asarray([np.asarray(p.target, dtype=np.float64) for p in pins])


def joint_axis_segments(model: Any, poses: dict[str, np.ndarray], length: float) -> np.ndarray:
    """Segments (N x 2 x 3) along each revolute / prismatic joint axis through its child."""
    segs = []
    for j in model.joints:
        if j.kind not in (JointKind.REVOLUTE, JointKind.PRISMATIC):
            continue
        T = poses[j.child]
        a = T[:3, :3] @ np.asarray(j.axis, dtype=np.float64)
        a = a / max(np.linalg.norm(a), 1e-12)
        o = T[:3, 3]
        segs.append([o - 0.5 * length * a, o + 0.5 * length * a])
    return np.asarray(segs).reshape(-1, 2, 3)


def bone_segments(model: Any, poses: dict[str, np.ndarray]) -> np.ndarray:
    """Segments (N x 2 x 3) from each joint's parent link origin to its child link origin; none
    for a free joint (a floating root hangs from the world by no bone)."""
    segs = [[poses[j.parent][:3, 3], poses[j.child][:3, 3]] for j in model.joints
            if j.kind is not JointKind.FREE]
    return np.asarray(segs, dtype=np.float64).reshape(-1, 2, 3)


def limit_segments(
    model: Any, poses: dict[str, np.ndarray], q: np.ndarray, entry: Any, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """The selected q entry's range in 3-D, as (range segments, needle segment), N x 2 x 3.

    Revolute: an arc of ``radius`` [m] about the joint axis through the joint, from the lower
    to the upper limit, and a mark across it at the current angle (0 points along the child
    link, towards its first child joint). Prismatic: the slide from
    lower to upper along the axis, and a tick at the current value. Ball and others: empty.
    """
    empty = np.zeros((0, 2, 3))
    joint = next((j for j in model.joints if j.name == entry.joint), None)
    if joint is None or joint.kind not in (JointKind.REVOLUTE, JointKind.PRISMATIC):
        return empty, empty
    T = poses[joint.child]
    axis_l = np.asarray(joint.axis, dtype=np.float64)
    axis_l = axis_l / np.linalg.norm(axis_l)
    value = float(q[entry.index])
    if joint.kind is JointKind.PRISMATIC:
        origin = T[:3, 3] - value * (T[:3, :3] @ axis_l)  # where the slide is at 0
        a = T[:3, :3] @ axis_l
        rail = np.array([[origin + entry.lower * a, origin + entry.upper * a]])
        side = np.cross(a, [0.0, 0.0, 1.0])
        if np.linalg.norm(side) < 1e-6:
            side = np.cross(a, [1.0, 0.0, 0.0])
        side = 0.15 * radius * side / np.linalg.norm(side)
        tick = np.array([[T[:3, 3] - side, T[:3, 3] + side]])
        return rail, tick
    R0 = T[:3, :3] @ axis_angle_matrix(axis_l, -value)  # the joint frame at angle 0
    ref = np.zeros(3)
    for j in model.joints:
        if j.parent == joint.child:
            ref = np.asarray(j.origin_xyz, dtype=np.float64)
            break
    ref = ref - (ref @ axis_l) * axis_l
    if np.linalg.norm(ref) < 1e-9:
        ref = np.cross(axis_l, [1.0, 0.0, 0.0])
        if np.linalg.norm(ref) < 1e-6:
            ref = np.cross(axis_l, [0.0, 1.0, 0.0])
    ref = radius * ref / np.linalg.norm(ref)
    o = T[:3, 3]
    n = max(8, int(abs(entry.upper - entry.lower) / 0.1))
    angles = np.linspace(entry.lower, entry.upper, n + 1)
    pts = np.array([o + R0 @ (axis_angle_matrix(axis_l, t) @ ref) for t in angles])
    arc = np.stack([pts[:-1], pts[1:]], axis=1)
    tip = R0 @ (axis_angle_matrix(axis_l, value) @ ref)
    needle = np.array([[o + 0.8 * tip, o + 1.25 * tip]])  # a gauge mark across the arc
    return arc, needle


def draw_scene(
    renderer: Renderer,
    model: Any,
    q: np.ndarray,
    camera: Camera,
    size: tuple[int, int],
    *,
    floor: Floor,
    pins: Sequence[PinLike] = (),
    options: SceneOptions = SceneOptions(),
    poses: dict[str, np.ndarray] | None = None,
    props: Any = None,
    t: float = 0.0,
) -> dict[str, np.ndarray]:
    """Draw one frame's scene (no UI). Returns the link poses used (from ``model.forward(q)``
    unless ``poses`` is given). ``props`` (an :class:`armik.viewer.props.PropScene`) are drawn
    at clip time ``t`` [s], held ones with the links at ``poses``, and cast shadows too."""
    if poses is None:
        poses = model.forward(q)
    prop_poses = props.poses(t, poses) if props else {}
    centre = np.asarray(floor.centre)
    # the primitives cast the shadow even when a skin is drawn instead of them (the skin
    # is built around them): the shadow is soft enough not to tell the difference
    shadow = options.shadow and options.grid
    if shadow:
        if prop_poses:
            renderer.shadow_pass(props.all_links, {**poses, **prop_poses}, floor.z, centre,
                                 floor.half_extent)
        else:
            renderer.shadow_pass(model.links, poses, floor.z, centre, floor.half_extent)
    background = (floor.z, floor.centre, floor.half_extent) if options.grid else None
    renderer.begin_frame(camera, size, background)
    if options.grid:
        renderer.draw_floor(floor.z, centre, floor.half_extent, shadow=shadow)
    if options.show_model:
        renderer.draw_model(
            model.links, poses, highlight=options.selected_link, hover=options.hover_link
        )
        if options.bones and model.joints:
            renderer.draw_lines(bone_segments(model, poses), BONE, 2.0, on_top=False)
    if prop_poses:
        renderer.draw_model(props.links, prop_poses)
    if options.ghost_q is not None:
        renderer.draw_model(model.links, model.forward(options.ghost_q), color=GHOST)
    if options.axes:
        length = 0.12 * floor.size
        renderer.draw_frames([poses[n] for n in model.link_names], 0.6 * length)
        renderer.draw_lines(joint_axis_segments(model, poses, length), (1.0, 0.9, 0.2), 3.0)
    if options.limit_entry is not None:
        arc, needle = limit_segments(model, poses, q, options.limit_entry, 0.12 * floor.size)
        renderer.draw_lines(arc, LIMIT_ARC, 2.0)
        renderer.draw_lines(needle, HIGHLIGHT, 3.0)
    if pins:
        pts, tgs = pin_world_points(pins, poses)
        renderer.draw_pins(pts, tgs, options.selected_pin)
    return poses
