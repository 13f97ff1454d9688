"""What posing draws over everything else: pins, targets, orientation targets, the rotation
handle and the hover point.

Drawn last in the scene (after the model, the skin and every extension), with depth testing
off and a dark halo under each mark, so a pin on a skinned palm or a foot stays visible and a
ring behind the model can still be seen and grabbed (picking pins and rings is done on screen,
never against the geometry).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armik.control.session import Mode, PosingSession
from armik.viewer.camera import Camera
from armik.viewer.handles import AXES, ring_points, ring_radius
from armik.viewer.pointer import PointerState, handle_centre
from armik.viewer.render import ERROR_LINE, PIN_POINT, PIN_SELECTED, PIN_TARGET

HALO = (0.05, 0.05, 0.07)
HOVER_POINT = (1.0, 1.0, 1.0)
RING_COLORS = ((0.95, 0.3, 0.3), (0.35, 0.9, 0.35), (0.35, 0.55, 1.0))
RING_ACTIVE = (1.0, 0.95, 0.3)
AIM_COLOR = (1.0, 0.45, 0.9)
HALO_PX = 2.5  # how much wider than the mark the halo is [px]


_RIM = np.stack([np.cos(np.linspace(0.0, 2.0 * np.pi, 25)),
                 np.sin(np.linspace(0.0, 2.0 * np.pi, 25))], axis=1)  # unit circle, closed


def disc_triangles(camera: Camera, size: tuple[int, int], points: np.ndarray,
                   radius_px: float | np.ndarray) -> np.ndarray:
    """Triangles (N * 24 * 3 x 3) [m] of flat discs facing ``camera``, one at each of
    ``points`` (N x 3) with ``radius_px`` (a number, or one per point) on screen; points at or
    behind the near plane get none. All points at once (the camera's axes computed once)."""
    pts, r = camera.screen_radii(points, radius_px, size)
    if len(pts) == 0:
        return np.zeros((0, 3))
    offsets = _RIM[:, :1] * camera.right + _RIM[:, 1:] * camera.up  # (25, 3)
    edge = pts[:, None, :] + r[:, None, None] * offsets[None, :, :]  # (N, 25, 3)
    centre = np.broadcast_to(pts[:, None, :], (len(pts), 24, 3))
    return np.stack([centre, edge[:, :-1], edge[:, 1:]], axis=2).reshape(-1, 3)


def _discs(renderer: Any, points: np.ndarray, color: Any,
           radius_px: float | np.ndarray) -> None:
    """Flat unlit discs facing the camera, ``radius_px`` on screen (one for all, or one per
    point), over everything; one batch for all points."""
    from OpenGL import GL

    tris = disc_triangles(renderer.camera, renderer.size, points, radius_px)
    GL.glUseProgram(0)
    GL.glDisable(GL.GL_DEPTH_TEST)
    GL.glDisable(GL.GL_CULL_FACE)
    GL.glColor3f(*color[:3])
    if len(tris):
        renderer.stream.draw(GL.GL_TRIANGLES, tris)
    GL.glEnable(GL.GL_DEPTH_TEST)


def _marks(renderer: Any, points: np.ndarray, color: Any, radius_px: float) -> None:
    """Markers at ``points`` (N x 3) [m], each over a dark halo: the halos of all of them
    first (one batch), then the markers."""
    if len(points) == 0:
        return
    _discs(renderer, points, HALO, radius_px + HALO_PX)
    renderer.draw_markers(points, color, radius_px=radius_px)


def _lines(renderer: Any, segments: np.ndarray, color: Any, width: float) -> None:
    if len(segments) == 0:
        return
    renderer.draw_lines(segments, HALO, width + 2.0 * HALO_PX)
    renderer.draw_lines(segments, color, width)


def orientation_segments(session: PosingSession, camera: Camera,
                         size: tuple[int, int]) -> list[tuple[np.ndarray, Any]]:
    """(segments N x 2 x 3 [m], colour) showing each orientation target at its pin: the aim
    direction as one line, an Orient's target frame as three short axes."""
    out: list[tuple[np.ndarray, Any]] = []
    targets = {p.link: np.asarray(p.target, dtype=np.float64) for p in session.pins}
    for o in session.orients:
        c = targets.get(o.link)
        if c is None:
            continue
        r = 0.8 * ring_radius(camera, c, size)
        if hasattr(o, "direction"):
            d = np.asarray(o.direction, dtype=np.float64)
            out.append((np.array([[c, c + r * d]]), AIM_COLOR))
        else:
            for k in range(3):
                seg = np.array([[c, c + 0.6 * r * o.rotation[:, k]]])
                out.append((seg, RING_COLORS[k]))
    return out


def draw_overlay(renderer: Any, session: PosingSession, camera: Camera,
                 size: tuple[int, int], pointer: PointerState) -> None:
    """Draw the posing marks over the finished scene (the renderer's scene target bound)."""
    from OpenGL import GL

    # an extension may leave fixed-function lighting on (the skin does): the marks' lines are
    # unlit, as the renderer draws them before extensions run
    GL.glDisable(GL.GL_LIGHTING)
    s = session
    if (s.mode is Mode.IK and pointer.gesture is None and pointer.hover_point is not None
            and s.drag is None):  # under the pins: a pin under the cursor stays visible
        _marks(renderer, pointer.hover_point[None, :], HOVER_POINT, 3.5)
    if s.pins:
        poses = s.poses()
        pts = np.array([poses[p.link][:3, :3] @ np.asarray(p.point) + poses[p.link][:3, 3]
                        for p in s.pins])
        tgs = np.array([np.asarray(p.target, dtype=np.float64) for p in s.pins])
        _lines(renderer, np.stack([pts, tgs], axis=1), ERROR_LINE, 2.5)
        _marks(renderer, pts, PIN_POINT, 5.0)
        selected = np.arange(len(tgs)) == s.selected_pin
        _marks(renderer, tgs[~selected], PIN_TARGET, 6.5)  # one batch for the others
        _marks(renderer, tgs[selected], PIN_SELECTED, 8.0)  # the selected one on top
    for seg, color in orientation_segments(s, camera, size):
        _lines(renderer, seg, color, 3.0)
    handle = handle_centre(s) if s.mode is Mode.IK else None
    if handle is not None:
        _k, centre = handle
        r = ring_radius(camera, centre, size)
        active = None if pointer.ring is None else int(np.argmax(np.abs(pointer.ring.axis)))
        for k in range(3):
            pts = ring_points(centre, AXES[k], r)
            seg = np.stack([pts[:-1], pts[1:]], axis=1)
            _lines(renderer, seg, RING_ACTIVE if k == active else RING_COLORS[k], 2.0)
