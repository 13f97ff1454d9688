"""An orbit camera as pure numpy maths: view/projection matrices, pick rays, projection.

The camera scheme of the viewer (documented in the help overlay, see ``armik.viewer.input``):

* right-drag orbits about the target (yaw about world +z, pitch up/down),
* middle-drag or Shift+right-drag pans the target in the view plane,
* the wheel zooms (changes the distance to the target),
* F frames the model, Home resets the view,
* the viewer keeps the eye above the floor (:meth:`Camera.above`): orbiting stops at the
  floor instead of going under it.

The world is z-up (URDF convention). :class:`Camera` is a frozen dataclass: every operation
returns a new camera, so the app replaces its camera and tests compare values.

Pixel coordinates are continuous, origin at the top-left corner of the window, x right, y down
(pygame's convention); pixel ``(i, j)`` covers ``[i, i+1) x [j, j+1)``, so the centre of the pixel
under the mouse at integer position ``(mx, my)`` is ``(mx + 0.5, my + 0.5)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

_PITCH_LIMIT = math.radians(89.0)
_MIN_DISTANCE = 1e-3
_MAX_DISTANCE = 1e4


@dataclass(frozen=True)
class Ray:
    """A ray ``origin + t * direction`` (t >= 0) in world coordinates [m]; direction is unit."""

    origin: np.ndarray
    direction: np.ndarray

    def at(self, t: float) -> np.ndarray:
        """The point ``origin + t * direction`` [m] at distance ``t`` [m]."""
        return self.origin + t * self.direction


@dataclass(frozen=True)
class Camera:
    """Orbit camera looking at ``target`` [m] from ``distance`` [m].

    ``yaw`` [rad] is the azimuth of the eye about world +z measured from +x, ``pitch`` [rad] its
    elevation above the x-y plane (clamped to +-89 deg), ``fov_y`` [rad] the vertical field of
    view.
    """

    target: tuple[float, float, float] = (0.0, 0.0, 0.3)
    distance: float = 2.0
    yaw: float = math.radians(-55.0)
    pitch: float = math.radians(25.0)
    fov_y: float = math.radians(45.0)
    shift_x: float = 0.0
    shift_y: float = 0.0

    # ``shift_x`` / ``shift_y`` move the image right / up by that many NDC units (lens shift;
    # 1.0 = half the viewport), so the target can sit in the middle of the part of the window
    # not covered by the side panel, HUD and timeline. Pick rays and projection use them.

    # ------------------------------------------------------------------ frame vectors
    @property
    def target_array(self) -> np.ndarray:
        """The orbit centre [m] as an array."""
        return np.asarray(self.target, dtype=np.float64)

    @property
    def eye(self) -> np.ndarray:
        """The eye position [m]: ``distance`` from the target along yaw and pitch [rad]."""
        cp = math.cos(self.pitch)
        offset = np.array([cp * math.cos(self.yaw), cp * math.sin(self.yaw), math.sin(self.pitch)])
        return self.target_array + self.distance * offset

    @property
    def forward(self) -> np.ndarray:
        """Unit view direction (from the eye towards the target), world frame."""
        cp = math.cos(self.pitch)
        return -np.array([cp * math.cos(self.yaw), cp * math.sin(self.yaw), math.sin(self.pitch)])

    @property
    def right(self) -> np.ndarray:
        """Unit vector pointing to the right of the screen, world frame (always horizontal)."""
        return np.array([-math.sin(self.yaw), math.cos(self.yaw), 0.0])

    @property
    def up(self) -> np.ndarray:
        """Unit vector pointing up on the screen, world frame."""
        return np.cross(self.right, self.forward)

    @property
    def near(self) -> float:
        """Near clipping distance [m], 1 % of the orbit distance (at least 1 mm)."""
        return max(1e-3, 0.01 * self.distance)

    @property
    def far(self) -> float:
        """Far clipping distance [m]."""
        return 100.0 * self.distance + 10.0

    # ------------------------------------------------------------------ matrices
    def view_matrix(self) -> np.ndarray:
        """4x4 world -> eye transform (OpenGL convention: the camera looks down its -z)."""
        r, u, f = self.right, self.up, self.forward
        eye = self.eye
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """4x4 perspective projection (OpenGL clip space), ``aspect`` = width / height."""
        f = 1.0 / math.tan(self.fov_y / 2.0)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = f / aspect
        m[0, 2] = -self.shift_x
        m[1, 1] = f
        m[1, 2] = -self.shift_y
        m[2, 2] = (fa + n) / (n - fa)
        m[2, 3] = 2.0 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m

    # ------------------------------------------------------------------ pixels <-> world
    def pick_ray(self, x: float, y: float, size: tuple[int, int]) -> Ray:
        """The world ray through continuous pixel position ``(x, y)`` of a ``size`` = (w, h)
        viewport (origin top-left, y down)."""
        w, h = size
        ndc_x = 2.0 * x / w - 1.0 - self.shift_x
        ndc_y = 1.0 - 2.0 * y / h - self.shift_y
        t = math.tan(self.fov_y / 2.0)
        d = self.forward + ndc_x * t * (w / h) * self.right + ndc_y * t * self.up
        return Ray(self.eye, d / np.linalg.norm(d))

    def project(self, p_world: np.ndarray, size: tuple[int, int]) -> tuple[float, float, float]:
        """Continuous pixel ``(x, y)`` of a world point and its depth along the view axis [m]
        (positive in front of the camera). The inverse of :meth:`pick_ray`."""
        w, h = size
        v = np.asarray(p_world, dtype=np.float64) - self.eye
        depth = float(v @ self.forward)
        if depth <= 1e-12:
            return (math.nan, math.nan, depth)
        t = math.tan(self.fov_y / 2.0)
        ndc_x = float(v @ self.right) / (depth * t * (w / h))
        ndc_y = float(v @ self.up) / (depth * t)
        return ((ndc_x + self.shift_x + 1.0) * w / 2.0, (1.0 - ndc_y - self.shift_y) * h / 2.0,
                depth)

    def pixels_per_metre(self, depth: float, size: tuple[int, int]) -> float:
        """How many pixels one metre spans at ``depth`` [m] in front of the camera."""
        return size[1] / (2.0 * depth * math.tan(self.fov_y / 2.0))

    def screen_radii(self, points: np.ndarray, radius_px: float | np.ndarray,
                     size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """The ``points`` (N x 3) [m] in front of the near plane, and at each the radius [m]
        that spans ``radius_px`` (one for all, or one per point) on screen: what marks drawn
        at a constant on-screen size are scaled by. All points at once."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        radii = np.broadcast_to(np.asarray(radius_px, dtype=np.float64), (len(pts),))
        depth = (pts - self.eye) @ self.forward
        keep = depth > self.near
        # pixels per metre fall as 1 / depth: the radius grows with depth
        return pts[keep], radii[keep] * depth[keep] / self.pixels_per_metre(1.0, size)

    # ------------------------------------------------------------------ interaction
    def orbit(self, d_yaw: float, d_pitch: float) -> Camera:
        """Rotate the eye about the target by ``d_yaw`` / ``d_pitch`` [rad]."""
        pitch = min(_PITCH_LIMIT, max(-_PITCH_LIMIT, self.pitch + d_pitch))
        yaw = math.remainder(self.yaw + d_yaw, 2.0 * math.pi)
        return replace(self, yaw=yaw, pitch=pitch)

    def pan(self, dx_px: float, dy_px: float, size: tuple[int, int]) -> Camera:
        """Move target and eye so the scene under the cursor follows a drag of
        ``(dx_px, dy_px)`` pixels (at the target's depth)."""
        s = 1.0 / self.pixels_per_metre(self.distance, size)
        delta = (-dx_px * s) * self.right + (dy_px * s) * self.up
        return replace(self, target=_tuple3(self.target_array + delta))

    def zoom(self, steps: float) -> Camera:
        """Wheel zoom: each step moves 15% closer (positive) or farther (negative)."""
        d = self.distance * (0.85**steps)
        return replace(self, distance=min(_MAX_DISTANCE, max(_MIN_DISTANCE, d)))

    def above(self, z: float, margin: float) -> Camera:
        """This camera with its eye at least ``margin`` [m] above height ``z`` [m] (the
        floor): the pitch is raised just enough, keeping target, distance and yaw; if even the
        steepest pitch is too low (the target panned far under the floor), the target is
        lifted too. Returns ``self`` when the eye is already high enough."""
        z_min = float(z) + float(margin)
        if float(self.eye[2]) >= z_min - 1e-12:
            return self
        top = math.sin(_PITCH_LIMIT)
        need = (z_min - self.target[2]) / self.distance
        if need <= top:
            return replace(self, pitch=max(self.pitch, math.asin(need)))
        tx, ty, _ = self.target
        return replace(self, pitch=_PITCH_LIMIT, target=(tx, ty, z_min - self.distance * top))

    def frame(
        self,
        points: np.ndarray,
        aspect: float = 16 / 9,
        margin: float = 1.1,
        fill_y: float = 1.0,
    ) -> Camera:
        """Keep the viewing direction, aim at the centre of the bounding box of ``points``
        (N x 3) [m] and move to the smallest distance at which every point is inside a view of
        ``aspect`` (width / height), shrunk by ``margin``. ``fill_y`` is the fraction of the
        window's height that view spans (a free area between HUD and timeline; the lens shift
        puts the target in its middle)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            return self
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = (lo + hi) / 2.0
        ty = math.tan(self.fov_y / 2.0) * fill_y / margin
        tx = ty * aspect
        rel = pts - centre
        along = rel @ self.forward  # > 0: farther from the camera than the centre
        need_x = np.abs(rel @ self.right) / tx - along
        need_y = np.abs(rel @ self.up) / ty - along
        radius = float(np.linalg.norm(hi - lo)) / 2.0
        # every point also stays well in front of the eye (points on the view axis)
        need_depth = float(np.max(-along)) + 0.2 * (radius + 0.05)
        distance = max(float(np.max(need_x)), float(np.max(need_y)), need_depth, radius, 0.05)
        return replace(self, target=_tuple3(centre), distance=distance)


def _tuple3(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
