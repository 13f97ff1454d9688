"""The rotation handle: three rings about a pin, one per world axis (pure numpy, no GL).

Dragging a ring turns the pinned link's orientation target (an Orient, or the direction of an
Aim) about that ring's axis by the angle the cursor swept around the pin, measured in the ring's
own plane. The rings keep a constant size on screen (:data:`RING_RADIUS_PX`).
"""

from __future__ import annotations

import math

import numpy as np

from armik.control.session import ray_plane
from armik.viewer.camera import Camera

RING_RADIUS_PX = 70.0  # on-screen radius of the rings [px]
RING_PICK_PX = 7.0  # a press this close to a ring's line grabs it [px]
RING_SEGMENTS = 64
SNAP_RAD = math.radians(15.0)  # Shift while turning: steps of 15 deg
AXES = np.eye(3)


def ring_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane perpendicular to the unit ``axis`` (right-handed:
    ``b1 x b2 = axis``)."""
    a = np.asarray(axis, dtype=np.float64)
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    b1 = np.cross(helper, a)
    b1 /= np.linalg.norm(b1)
    return b1, np.cross(a, b1)


def ring_radius(camera: Camera, centre: np.ndarray, size: tuple[int, int]) -> float:
    """The rings' radius [m] at ``centre`` for :data:`RING_RADIUS_PX` on screen."""
    depth = float((np.asarray(centre, np.float64) - camera.eye) @ camera.forward)
    if depth <= camera.near:
        return 0.0
    return RING_RADIUS_PX / camera.pixels_per_metre(depth, size)


def ring_points(centre: np.ndarray, axis: np.ndarray, radius: float,
                n: int = RING_SEGMENTS) -> np.ndarray:
    """``n + 1`` points (closed) of the circle of ``radius`` [m] about ``axis`` through
    ``centre``, world [m]."""
    b1, b2 = ring_basis(axis)
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    c = np.asarray(centre, np.float64)
    return c + radius * (np.cos(a)[:, None] * b1 + np.sin(a)[:, None] * b2)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of the 2-D point ``p`` to each segment ``a[i] b[i]`` (N x 2)."""
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                               1e-12), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)  # type: ignore[no-any-return]


def pick_ring(camera: Camera, size: tuple[int, int], centre: np.ndarray, x: float,
              y: float, tol_px: float = RING_PICK_PX) -> int | None:
    """The world axis (0 x, 1 y, 2 z) of the ring nearest the pixel (x, y), if one is within
    ``tol_px``; None otherwise."""
    r = ring_radius(camera, centre, size)
    if r <= 0.0:
        return None
    best: tuple[float, int] | None = None
    p = np.array([x, y], dtype=np.float64)
    for k in range(3):
        pts = ring_points(centre, AXES[k], r)
        px = np.array([camera.project(q, size)[:2] for q in pts])
        d = float(_segment_distance(p, px[:-1], px[1:]).min())
        if d <= tol_px and (best is None or d < best[0]):
            best = (d, k)
    return None if best is None else best[1]


def ring_angle(camera: Camera, size: tuple[int, int], centre: np.ndarray, axis: np.ndarray,
               x: float, y: float) -> float | None:
    """The angle [rad] of the cursor about ``axis`` through ``centre``: where the pick ray of
    (x, y) meets the ring's plane, in :func:`ring_basis`. None if the ray misses the plane
    (the ring seen edge-on)."""
    ray = camera.pick_ray(x, y, size)
    a = np.asarray(axis, np.float64)
    if abs(float(ray.direction @ a)) < 0.05 * float(np.linalg.norm(ray.direction)):
        return None
    hit = ray_plane(ray.origin, ray.direction, np.asarray(centre, np.float64), a)
    if hit is None:
        return None
    b1, b2 = ring_basis(a)
    v = hit - centre
    return math.atan2(float(v @ b2), float(v @ b1))


def sweep(angle_from: float, angle_to: float, *, snap: bool = False) -> float:
    """The turn [rad] from ``angle_from`` to ``angle_to`` the shorter way round (in -pi..pi);
    ``snap`` rounds it to :data:`SNAP_RAD` steps."""
    d = math.remainder(angle_to - angle_from, 2.0 * math.pi)
    return round(d / SNAP_RAD) * SNAP_RAD if snap else d
