"""Fixed-function OpenGL drawing: lit primitives, floor grid, shadows, joint axes, pins, ghosts.

Only draws; knows nothing about events or the session. Needs a current GL context (a pygame
OPENGL window or :class:`armik.viewer.offscreen.OffscreenRenderer`); GL objects (display lists)
are made on first use, not in the constructor.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from OpenGL import GL

from armik.core.spec import LinkSpec
from armik.viewer.camera import Camera
from armik.viewer.picking import geometry_transform
from armik.viewer.primitives import MESHES, geometry_corners_world, level_for, shape_parts

# Background and floor colours survive H.264's yuv420p round trip exactly (flat areas of
# most other colours come back off by one level, which is most of a video's error).
BACKGROUND = (64 / 255, 62 / 255, 72 / 255)
HIGHLIGHT = (1.0, 0.62, 0.15)
HOVER = (0.55, 0.80, 1.0)
PIN_POINT = (1.0, 0.55, 0.1)
PIN_TARGET = (0.2, 0.9, 1.0)
PIN_SELECTED = (1.0, 1.0, 0.3)
ERROR_LINE = (1.0, 0.3, 0.3)
GHOST = (0.45, 0.75, 1.0, 0.35)
BONE = (0.78, 0.80, 0.86)
LIMIT_ARC = (1.0, 0.85, 0.45, 0.8)
FLOOR = (50 / 255, 48 / 255, 58 / 255)
_SHADOW_DIR = np.array([0.35, 0.25, 1.0]) / np.linalg.norm([0.35, 0.25, 1.0])


@dataclass(frozen=True)
class DrawItem:
    link: str
    mesh: str  # base mesh name, without the level suffix
    T_link_part: np.ndarray  # unit mesh -> link frame (placement and scale)
    color: tuple[float, float, float, float]
    radius: float  # [m] half of the part's largest dimension, for the level of detail


def draw_items(links: Sequence[LinkSpec]) -> tuple[DrawItem, ...]:
    items = []
    for link in links:
        for geom in link.geometry:
            T_lg = geometry_transform(geom)
            for mesh, M in shape_parts(geom):
                radius = 0.5 * float(np.max(np.linalg.norm(M[:3, :3], axis=0)))
                if mesh in ("sphere", "hemi"):
                    radius *= 2.0  # unit sphere has radius 1, the others size 1
                items.append(DrawItem(link.name, mesh, T_lg @ M, geom.color, radius))
    return tuple(items)


@dataclass(frozen=True)
class LinkDraw:
    """One link's parts, drawn with one display list per level of detail."""

    name: str
    parts: tuple[DrawItem, ...]
    centre: np.ndarray  # [m] middle of the parts, link frame (for the level of detail)
    part_radius: float  # [m] the largest part's radius
    color: tuple[float, float, float, float]  # the first part's colour (for tints)


def link_draws(links: Sequence[LinkSpec]) -> tuple[LinkDraw, ...]:
    items = draw_items(links)
    out = []
    for link in links:
        parts = tuple(i for i in items if i.link == link.name)
        if not parts:
            continue
        centre = np.mean([p.T_link_part[:3, 3] for p in parts], axis=0)
        out.append(LinkDraw(link.name, parts, centre, max(p.radius for p in parts), parts[0].color))
    return tuple(out)


def model_bounds(links: Sequence[LinkSpec], poses: Mapping[str, np.ndarray]) -> np.ndarray:
    """All primitives' bounding-box corners in world coordinates (N x 3) [m]; link origins
    for links without geometry."""
    pts = []
    for link in links:
        T = poses.get(link.name)
        if T is None:
            continue
        pts.append(T[:3, 3][None, :])
        for g in link.geometry:
            pts.append(geometry_corners_world(T @ geometry_transform(g), g))
    return np.concatenate(pts) if pts else np.zeros((1, 3))


def _gl_matrix(T: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(T.T, dtype=np.float64)


class Renderer:
    """Draws into the current GL context. One per context."""

    def __init__(self) -> None:
        self._lists: dict[str, int] = {}
        # per links object (by identity; the object is kept so its id stays unique)
        self._links: dict[int, tuple[Sequence[LinkSpec], tuple[LinkDraw, ...], int]] = {}
        self._link_lists: dict[tuple[int, int, str, bool], int] = {}
        self.camera = Camera()
        self.size = (960, 540)
        self.stencil = False
        self._stencil_bits: int | None = None

    # ------------------------------------------------------------------ setup
    def _mesh_list(self, name: str) -> int:
        lst = self._lists.get(name)
        if lst is None:
            pos, nrm = MESHES[name]()
            lst = GL.glGenLists(1)
            GL.glNewList(lst, GL.GL_COMPILE)
            GL.glBegin(GL.GL_TRIANGLES)
            for p, n in zip(pos.tolist(), nrm.tolist()):
                GL.glNormal3f(*n)
                GL.glVertex3f(*p)
            GL.glEnd()
            GL.glEndList()
            self._lists[name] = lst
        return lst

    def _link_draws(self, links: Sequence[LinkSpec]) -> tuple[tuple[LinkDraw, ...], int]:
        """(per-link draw data, a key for its display lists), cached by the links object."""
        hit = self._links.get(id(links))
        if hit is None or hit[0] is not links:
            hit = (links, link_draws(links), len(self._links))
            self._links[id(links)] = hit
        return hit[1], hit[2]

    def _link_list(self, key: int, index: int, lk: LinkDraw, level: str, colored: bool) -> int:
        """A display list drawing all of ``lk``'s parts in its link frame (``colored``: with
        their own colours, else in the current colour)."""
        k = (key, index, level, colored)
        lst = self._link_lists.get(k)
        if lst is None:
            meshes = [self._mesh_list(f"{p.mesh}_{level}") for p in lk.parts]  # before NewList
            lst = GL.glGenLists(1)
            GL.glNewList(lst, GL.GL_COMPILE)
            for part, mesh in zip(lk.parts, meshes):
                GL.glPushMatrix()
                GL.glMultMatrixd(_gl_matrix(part.T_link_part))
                if colored:
                    GL.glColor4f(*part.color)
                GL.glCallList(mesh)
                GL.glPopMatrix()
            GL.glEndList()
            self._link_lists[k] = lst
        return lst

    # ------------------------------------------------------------------ frame
    def begin_frame(self, camera: Camera, size: tuple[int, int]) -> None:
        """Clear to the background colour, set projection, view and lights."""
        self.camera, self.size = camera, size
        w, h = size
        GL.glViewport(0, 0, w, h)
        GL.glUseProgram(0)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        # A flat background: a full-window gradient quad costs ~2 ms of llvmpipe fill per frame.
        GL.glClearColor(*BACKGROUND, 1.0)
        GL.glClearStencil(0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT | GL.GL_STENCIL_BUFFER_BIT)
        if self._stencil_bits is None:
            self._stencil_bits = int(GL.glGetIntegerv(GL.GL_STENCIL_BITS))
        self.stencil = self._stencil_bits > 0
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadMatrixd(_gl_matrix(camera.projection_matrix(w / max(1, h))))
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadIdentity()
        self._lights()
        GL.glLoadMatrixd(_gl_matrix(camera.view_matrix()))
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDepthMask(GL.GL_TRUE)
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK)
        GL.glEnable(GL.GL_NORMALIZE)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        GL.glShadeModel(GL.GL_SMOOTH)
        GL.glDisable(GL.GL_LINE_SMOOTH)

    def _lights(self) -> None:
        """Three lights fixed to the camera (key, fill, rim), so the model is always lit."""
        GL.glEnable(GL.GL_LIGHTING)
        GL.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, (0.22, 0.22, 0.25, 1.0))
        GL.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, GL.GL_FALSE)
        lights = (  # eye space: key from the upper left, fill from the right, rim from behind
            ((-0.45, 0.65, 0.75, 0.0), (0.82, 0.80, 0.76, 1.0), (0.45, 0.45, 0.45, 1.0)),
            ((0.85, 0.05, 0.50, 0.0), (0.26, 0.28, 0.33, 1.0), (0.0, 0.0, 0.0, 1.0)),
            ((0.0, 0.6, -1.0, 0.0), (0.22, 0.22, 0.24, 1.0), (0.0, 0.0, 0.0, 1.0)),
        )
        for i, (pos, diffuse, specular) in enumerate(lights):
            light = GL.GL_LIGHT0 + i
            GL.glEnable(light)
            GL.glLightfv(light, GL.GL_POSITION, pos)
            GL.glLightfv(light, GL.GL_DIFFUSE, diffuse)
            GL.glLightfv(light, GL.GL_SPECULAR, specular)
            GL.glLightfv(light, GL.GL_AMBIENT, (0.0, 0.0, 0.0, 1.0))
        GL.glEnable(GL.GL_COLOR_MATERIAL)
        GL.glColorMaterial(GL.GL_FRONT_AND_BACK, GL.GL_AMBIENT_AND_DIFFUSE)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_SPECULAR, (0.35, 0.35, 0.35, 1.0))
        GL.glMaterialf(GL.GL_FRONT_AND_BACK, GL.GL_SHININESS, 40.0)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))

    # ------------------------------------------------------------------ scene pieces
    def _cached(self, key: str, build: Callable[[], None]) -> None:
        """Run ``build``'s GL calls from a display list compiled on first use (Python-side
        immediate-mode calls cost microseconds each; a list replays them in C)."""
        lst = self._lists.get(key)
        if lst is None:
            lst = GL.glGenLists(1)
            GL.glNewList(lst, GL.GL_COMPILE)
            build()
            GL.glEndList()
            self._lists[key] = lst
        GL.glCallList(lst)

    def draw_grid(self, z: float, centre: np.ndarray, half_extent: float) -> None:
        """Floor grid on the plane at height ``z`` [m] around ``centre`` (x, y)."""
        GL.glDisable(GL.GL_LIGHTING)
        GL.glDisable(GL.GL_CULL_FACE)
        key = f"grid {z:.6g} {float(centre[0]):.6g} {float(centre[1]):.6g} {half_extent:.6g}"
        GL.glEnable(GL.GL_LINE_SMOOTH)
        self._cached(key, lambda: self._grid(z, centre, half_extent))
        GL.glDisable(GL.GL_LINE_SMOOTH)

    def _grid(self, z: float, centre: np.ndarray, half_extent: float) -> None:
        step = 10.0 ** math.floor(math.log10(max(half_extent, 1e-3) / 2.0))
        major = step * 10.0
        n = int(math.ceil(half_extent / step))
        cx = round(float(centre[0]) / major) * major
        cy = round(float(centre[1]) / major) * major
        ext = n * step
        # an opaque floor plane under the lines
        GL.glEnable(GL.GL_POLYGON_OFFSET_FILL)
        GL.glPolygonOffset(1.0, 1.0)
        GL.glDisable(GL.GL_BLEND)
        GL.glColor4f(*FLOOR, 1.0)
        GL.glBegin(GL.GL_QUADS)
        for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            GL.glVertex3f(cx + dx * ext, cy + dy * ext, z)
        GL.glEnd()
        GL.glDisable(GL.GL_POLYGON_OFFSET_FILL)
        GL.glEnable(GL.GL_BLEND)
        GL.glLineWidth(1.0)
        GL.glBegin(GL.GL_LINES)
        for i in range(-n, n + 1):
            off = i * step
            is_major = abs((off / major) - round(off / major)) < 1e-6
            c = 0.52 if is_major else 0.36
            GL.glColor4f(c, c, c + 0.02, 0.9)
            GL.glVertex3f(cx + off, cy - ext, z)
            GL.glVertex3f(cx + off, cy + ext, z)
            GL.glVertex3f(cx - ext, cy + off, z)
            GL.glVertex3f(cx + ext, cy + off, z)
        GL.glEnd()
        # world x (red) and y (green) axes on the floor
        GL.glLineWidth(2.0)
        GL.glBegin(GL.GL_LINES)
        GL.glColor3f(0.85, 0.25, 0.25)
        GL.glVertex3f(0, 0, z + 1e-4)
        GL.glVertex3f(ext / 2.0, 0, z + 1e-4)
        GL.glColor3f(0.3, 0.8, 0.3)
        GL.glVertex3f(0, 0, z + 1e-4)
        GL.glVertex3f(0, ext / 2.0, z + 1e-4)
        GL.glEnd()
        GL.glLineWidth(1.0)

    def draw_model(
        self,
        links: Sequence[LinkSpec],
        poses: Mapping[str, np.ndarray],
        *,
        highlight: str | None = None,
        hover: str | None = None,
        color: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Every primitive of ``links`` at its link's world pose; ``highlight`` / ``hover``
        links are tinted; ``color`` overrides all colours (ghosts, with alpha)."""
        GL.glEnable(GL.GL_LIGHTING)
        GL.glEnable(GL.GL_CULL_FACE)
        translucent = color is not None and color[3] < 1.0
        if translucent:
            GL.glDepthMask(GL.GL_FALSE)
        cam, size = self.camera, self.size
        eye, fwd = cam.eye, cam.forward
        ppm = cam.pixels_per_metre(1.0, size)  # pixels per metre at 1 m depth
        emission_now: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, emission_now)
        draws, key = self._link_draws(links)
        for index, lk in enumerate(draws):
            T = poses.get(lk.name)
            if T is None:
                continue
            c = color
            emission: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
            if lk.name == highlight:
                c = _mix(color or lk.color, HIGHLIGHT, 0.55)
                emission = (0.22, 0.12, 0.0, 1.0)
            elif lk.name == hover:
                c = _mix(color or lk.color, HOVER, 0.3)
                emission = (0.05, 0.08, 0.12, 1.0)
            if emission != emission_now:  # material changes are slow calls: only on change
                GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, emission)
                emission_now = emission
            depth = max(float((T[:3, :3] @ lk.centre + T[:3, 3] - eye) @ fwd), cam.near)
            level = level_for(lk.part_radius * ppm / depth)
            if c is not None:
                GL.glColor4f(*c)
            GL.glPushMatrix()
            GL.glMultMatrixd(_gl_matrix(T))
            GL.glCallList(self._link_list(key, index, lk, level, c is None))
            GL.glPopMatrix()
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
        GL.glDepthMask(GL.GL_TRUE)

    def draw_shadow(self, links: Sequence[LinkSpec], poses: Mapping[str, np.ndarray], z: float):
        """The model flattened onto the floor at ``z`` along a fixed light direction."""
        L = _SHADOW_DIR
        S = np.eye(4)
        S[:3, 2] = -L / L[2]  # p' = p - (p_z - z)/L_z * L
        S[2, 2] = 0.0
        S[:3, 3] = L / L[2] * z
        S[2, 3] = z
        GL.glDisable(GL.GL_LIGHTING)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDepthMask(GL.GL_FALSE)
        if self.stencil:
            GL.glEnable(GL.GL_STENCIL_TEST)
            GL.glStencilFunc(GL.GL_EQUAL, 0, 0xFF)
            GL.glStencilOp(GL.GL_KEEP, GL.GL_KEEP, GL.GL_INCR)
        GL.glColor4f(0.0, 0.0, 0.0, 0.28)
        GL.glEnable(GL.GL_POLYGON_OFFSET_FILL)
        GL.glPolygonOffset(-1.0, -1.0)
        GL.glPushMatrix()
        GL.glMultMatrixd(_gl_matrix(S))
        draws, key = self._link_draws(links)
        for index, lk in enumerate(draws):
            T = poses.get(lk.name)
            if T is None:
                continue
            GL.glPushMatrix()
            GL.glMultMatrixd(_gl_matrix(T))
            GL.glCallList(self._link_list(key, index, lk, "lo", False))
            GL.glPopMatrix()
        GL.glPopMatrix()
        GL.glDisable(GL.GL_POLYGON_OFFSET_FILL)
        if self.stencil:
            GL.glDisable(GL.GL_STENCIL_TEST)
        GL.glDepthMask(GL.GL_TRUE)

    def draw_frames(self, frames: Sequence[np.ndarray], length: float) -> None:
        """RGB triads (x red, y green, z blue) of length ``length`` [m] at 4x4 ``frames``."""
        GL.glDisable(GL.GL_LIGHTING)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glLineWidth(2.0)
        GL.glBegin(GL.GL_LINES)
        for T in frames:
            o = T[:3, 3]
            for k, col in enumerate(((1, 0.25, 0.25), (0.3, 1, 0.3), (0.35, 0.5, 1))):
                GL.glColor3f(*col)
                GL.glVertex3f(*o)
                GL.glVertex3f(*(o + length * T[:3, k]))
        GL.glEnd()
        GL.glLineWidth(1.0)
        GL.glEnable(GL.GL_DEPTH_TEST)

    def draw_lines(
        self, segments: np.ndarray, color: Sequence[float], width: float = 2.0, on_top=True
    ) -> None:
        """Line segments (N x 2 x 3) [m] in world coordinates."""
        GL.glDisable(GL.GL_LIGHTING)
        if on_top:
            GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glLineWidth(width)
        GL.glEnable(GL.GL_LINE_SMOOTH)
        GL.glColor4f(*color) if len(color) == 4 else GL.glColor3f(*color)
        GL.glBegin(GL.GL_LINES)
        for a, b in np.asarray(segments, dtype=np.float64).reshape(-1, 2, 3):
            GL.glVertex3f(*a)
            GL.glVertex3f(*b)
        GL.glEnd()
        GL.glDisable(GL.GL_LINE_SMOOTH)
        GL.glLineWidth(1.0)
        GL.glEnable(GL.GL_DEPTH_TEST)

    def draw_markers(
        self, points: np.ndarray, color: Sequence[float], radius_px: float = 6.0, on_top=True
    ) -> None:
        """Small lit spheres of a constant on-screen radius at world ``points`` (N x 3)."""
        GL.glEnable(GL.GL_LIGHTING)
        GL.glEnable(GL.GL_CULL_FACE)
        if on_top:
            GL.glDisable(GL.GL_DEPTH_TEST)
        c = tuple(color) + ((1.0,) if len(color) == 3 else ())
        GL.glColor4f(*c)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, tuple(0.35 * x for x in c[:3]) + (1,))
        cam, size = self.camera, self.size
        for p in np.asarray(points, dtype=np.float64).reshape(-1, 3):
            depth = float((p - cam.eye) @ cam.forward)
            if depth <= cam.near:
                continue
            r = radius_px / cam.pixels_per_metre(depth, size)
            GL.glPushMatrix()
            GL.glTranslatef(*p)
            GL.glScalef(r, r, r)
            GL.glCallList(self._mesh_list("sphere_mid"))
            GL.glPopMatrix()
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
        GL.glEnable(GL.GL_DEPTH_TEST)

    def draw_pins(
        self,
        points_world: np.ndarray,
        targets_world: np.ndarray,
        selected: int | None = None,
    ) -> None:
        """Each pin: an orange marker on the link, a cyan target, and a red error line."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        tgs = np.asarray(targets_world, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return
        self.draw_lines(np.stack([pts, tgs], axis=1), ERROR_LINE, width=2.5)
        self.draw_markers(pts, PIN_POINT, radius_px=5.0)
        for i, t in enumerate(tgs):
            col = PIN_SELECTED if i == selected else PIN_TARGET
            self.draw_markers(t[None, :], col, radius_px=8.0 if i == selected else 6.5)

    # ------------------------------------------------------------------ read back
    def read_pixels(self) -> np.ndarray:
        """The current back buffer as (H, W, 3) uint8, top row first. Call before flip()."""
        w, h = self.size
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        GL.glReadBuffer(GL.GL_BACK)
        data = GL.glReadPixels(0, 0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        return np.flipud(np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)).copy()


def _mix(a: Sequence[float], b: Sequence[float], t: float) -> tuple[float, float, float, float]:
    alpha = a[3] if len(a) == 4 else 1.0
    return (
        a[0] * (1 - t) + b[0] * t,
        a[1] * (1 - t) + b[1] * t,
        a[2] * (1 - t) + b[2] * t,
        alpha,
    )
