"""OpenGL drawing: lit primitives, the ground grid, soft shadows, joint axes, pins, ghosts.

Only draws; knows nothing about events or the session. Needs a current GL context (a pygame
OPENGL window or :class:`armik.viewer.offscreen.OffscreenRenderer`); GL objects (display lists,
programs, framebuffers) are made on first use, not in the constructor.

A frame: :meth:`Renderer.begin_frame` binds a 4x multisampled scene target
(:mod:`armik.viewer.targets`) and the per-pixel lit program (:mod:`armik.viewer.shaders`);
the scene's pieces are drawn; :meth:`Renderer.end_scene` resolves it into the window's back
buffer, where the HUD and panels are drawn without multisampling.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from OpenGL import GL

from armik.core.spec import LinkSpec
from armik.viewer.camera import Camera
from armik.viewer.ground import floor_disc, grid_lines, grid_step
from armik.viewer.picking import geometry_transform
from armik.viewer.primitives import MESHES, geometry_corners_world, level_for, shape_parts
from armik.viewer.shaders import Programs
from armik.viewer.skin_gpu import SkinDrawer
from armik.viewer.targets import SceneTarget, ShadowTarget
from armik.viewer.vertices import VertexStream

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
GRID_MINOR = (0.33, 0.33, 0.37)
GRID_MAJOR = (0.50, 0.50, 0.55)
AXIS_X = (0.85, 0.25, 0.25)
AXIS_Y = (0.3, 0.8, 0.3)
FLOOR_FADE = 1.8  # the floor is gone at this many half extents from its centre
SHADOW_SOFTNESS = 0.07  # penumbra radius per metre of occluder height (a sun ~4 deg wide)
SHADOW_STRENGTH = 0.7  # the floor under a large occluder keeps 30 % of its light
_SHADOW_DIR = np.array([0.35, 0.25, 1.0]) / np.linalg.norm([0.35, 0.25, 1.0])


@dataclass(frozen=True)
class DrawItem:
    """One unit mesh to draw for a link: which mesh, where in the link frame, what colour."""

    link: str
    mesh: str  # base mesh name, without the level suffix
    T_link_part: np.ndarray  # unit mesh -> link frame (placement and scale)
    color: tuple[float, float, float, float]
    radius: float  # [m] half of the part's largest dimension, for the level of detail


def draw_items(links: Sequence[LinkSpec]) -> tuple[DrawItem, ...]:
    """Every link's geometry as unit meshes placed in the link frame, in link order (a capsule
    is a tube and two hemispheres), each with its radius [m] for the level of detail."""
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
    """The parts of each link that has geometry, grouped per link in link order; links
    without geometry are left out."""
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
    """All primitives' bounding-box corners in world coordinates (N x 3) [m], and every posed
    link's origin. A renderer drawing the same links each frame keeps their
    :func:`link_corners` and calls :func:`bounds_from_corners`."""
    return bounds_from_corners(link_corners(links), poses)


def link_corners(links: Sequence[LinkSpec]) -> tuple[tuple[str, np.ndarray], ...]:
    """Per link: its name and the points (1 + 8 per primitive, x 3) [m] in its own frame whose
    world images are the model's bounds: the frame origin, then each primitive's bounding-box
    corners."""
    out = []
    for link in links:
        pts = [np.zeros((1, 3))]
        pts += [geometry_corners_world(geometry_transform(g), g) for g in link.geometry]
        out.append((link.name, np.concatenate(pts)))
    return tuple(out)


def bounds_from_corners(corners: tuple[tuple[str, np.ndarray], ...],
                        poses: Mapping[str, np.ndarray]) -> np.ndarray:
    """The world images (N x 3) [m] of the links' :func:`link_corners` (computed once per
    model), one matrix product per posed link; links missing from ``poses`` give none."""
    pts = []
    for name, local in corners:
        T = poses.get(name)
        if T is not None:
            pts.append(local @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(pts) if pts else np.zeros((1, 3))


@dataclass(frozen=True)
class _LinksEntry:
    """A renderer's cache for one links object (kept, so its id stays unique): draw data, the
    key of its display lists, the corners its bounds come from."""

    links: Sequence[LinkSpec]
    draws: tuple[LinkDraw, ...]
    key: int
    corners: tuple[tuple[str, np.ndarray], ...]


@dataclass(frozen=True)
class _ShadowFrame:
    """Where this frame's shadow target lies on the floor: the square from (x0, y0) of side
    ``size`` [m], heights up to ``height_max`` [m], and the rectangle (x0, y0, x1, y1) [m]
    that the shadow can darken."""

    x0: float
    y0: float
    size: float
    height_max: float
    tallest: float  # [m] the highest occluder point above the floor
    footprint: tuple[float, float, float, float]


def shadow_footprint(
    corners: np.ndarray, floor_z: float, centre: tuple[float, float], half: float
) -> tuple[float, float, float, float]:
    """The floor rectangle (x0, y0, x1, y1) [m] that the shadow of points ``corners`` (N x 3)
    can darken: their projections along the light onto the floor at ``floor_z``, widened by the
    largest penumbra, within the shadow target's square of ``half`` [m] around ``centre``."""
    L = _SHADOW_DIR
    h = np.maximum(corners[:, 2] - floor_z, 0.0)
    flat = corners[:, :2] - h[:, None] * (L[:2] / L[2])
    margin = SHADOW_SOFTNESS * float(h.max(initial=0.0)) * 1.5 + 0.02 * half
    lo = np.maximum(flat.min(axis=0) - margin, np.asarray(centre) - half)
    hi = np.minimum(flat.max(axis=0) + margin, np.asarray(centre) + half)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _draw_arrays(mode: int, points: np.ndarray, rgba: np.ndarray) -> None:
    """Vertices (N x 3) with colours (N x 4) in one call (copied into a display list being
    compiled)."""
    if len(points) == 0:
        return
    pos = np.ascontiguousarray(points, dtype=np.float32)
    col = np.ascontiguousarray(rgba, dtype=np.float32)
    GL.glPushClientAttrib(GL.GL_CLIENT_VERTEX_ARRAY_BIT)
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_COLOR_ARRAY)
    GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
    GL.glColorPointer(4, GL.GL_FLOAT, 0, col)
    GL.glDrawArrays(mode, 0, len(pos))
    GL.glPopClientAttrib()


def _gl_matrix(T: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(T.T, dtype=np.float64)


class Renderer:
    """Draws into the current GL context. One per context."""

    def __init__(self, samples: int = 4) -> None:
        """``samples``: multisampling of the scene target (0: draw straight to the window)."""
        self._lists: dict[str, int] = {}
        # per links object (by identity; the object is kept so its id stays unique)
        self._links: dict[int, _LinksEntry] = {}
        self._link_lists: dict[tuple[int, int, str, bool], int] = {}
        self.camera = Camera()
        self.size = (960, 540)
        self._programs: Programs | None = None
        self.target = SceneTarget(samples)
        self.shadow = ShadowTarget(256)
        self._shadow_frame: _ShadowFrame | None = None
        self._floor_lists: dict[tuple[object, ...], int] = {}
        self._clip_floor = False  # the floor's clip plane is on (this frame, from above)
        self._bg_key: tuple[object, ...] | None = None  # what the saved background shows
        self._floor_drawn: tuple[float, tuple[float, float], float] | None = None
        self.background_draws = 0  # times begin_frame drew the floor (not copied it)
        self.up_eye = (0.0, 0.0, 1.0)  # world up in eye space, this frame (the lit programs')
        self._skin_drawer: SkinDrawer | None = None
        self.stream = VertexStream()  # per-frame lines, quads and discs (no immediate mode)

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

    def _links_entry(self, links: Sequence[LinkSpec]) -> _LinksEntry:
        """What is derived once from a links object, cached by its identity."""
        hit = self._links.get(id(links))
        if hit is None or hit.links is not links:
            hit = _LinksEntry(links, link_draws(links), len(self._links), link_corners(links))
            self._links[id(links)] = hit
        return hit

    def _link_draws(self, links: Sequence[LinkSpec]) -> tuple[tuple[LinkDraw, ...], int]:
        """(per-link draw data, a key for its display lists), cached by the links object."""
        hit = self._links_entry(links)
        return hit.draws, hit.key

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
    def _programs_built(self) -> Programs:
        if self._programs is None:
            self._programs = Programs.build()
        return self._programs

    @property
    def skin_drawer(self) -> SkinDrawer:
        """The skins' GPU buffers and programs in this renderer's context."""
        if self._skin_drawer is None:
            self._skin_drawer = SkinDrawer()
        return self._skin_drawer

    def _use_lit(self) -> None:
        if self._programs is not None:
            self._programs.lit.use()

    def use_lit(self) -> None:
        """Make the per-pixel lit program current again (after unlit lines or markers), for
        geometry an extension draws itself (the skin)."""
        self._use_lit()

    def begin_frame(
        self,
        camera: Camera,
        size: tuple[int, int],
        floor: tuple[float, tuple[float, float], float] | None = None,
    ) -> None:
        """Start a frame: bind the multisampled scene target, clear it to the background,
        set projection and view and make the lit program current.

        ``floor`` = (z, centre, half_extent) [m] draws the floor and grid of
        :meth:`draw_floor` as part of the background (its shadow still comes from
        :meth:`draw_floor`). While camera, size and floor stay the same, that background is
        copied from the last frame's instead of being cleared and drawn again (on llvmpipe
        ~0.4 ms instead of ~10 ms at 960x540: a pin drag does not move the camera).

        Until :meth:`end_scene` everything drawn goes into the scene target; anything drawn
        with ``gl_Vertex`` / ``gl_Normal`` / ``gl_Color`` (display lists, vertex arrays) is lit
        per pixel. :meth:`read_pixels` ends the scene itself if it is still open.
        """
        self.camera, self.size = camera, size
        w, h = size
        programs = self._programs_built()
        GL.glUseProgram(0)
        self._unclip()
        self.target.bind((w, h))
        GL.glViewport(0, 0, w, h)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        # A flat background: a full-window gradient quad costs ~2 ms of llvmpipe fill per frame.
        GL.glClearColor(*BACKGROUND, 1.0)
        GL.glClearStencil(0)
        GL.glClearDepth(1.0)
        GL.glDepthMask(GL.GL_TRUE)
        key = None
        if floor is not None and self.target.samples:
            z, c, half = floor
            key = (camera, (w, h), float(z), (float(c[0]), float(c[1])), float(half))
        cached = key is not None and key == self._bg_key
        if cached:  # colour from the saved background, depth and stencil cleared by copy
            self.target.restore_background()
        else:
            GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT | GL.GL_STENCIL_BUFFER_BIT)
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadMatrixd(_gl_matrix(camera.projection_matrix(w / max(1, h))))
        GL.glMatrixMode(GL.GL_MODELVIEW)
        view = camera.view_matrix()
        GL.glLoadMatrixd(_gl_matrix(view))
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        GL.glDisable(GL.GL_LIGHTING)  # the programs light; fixed-function lines stay unlit
        GL.glDisable(GL.GL_LINE_SMOOTH)  # multisampling smooths lines (and LINE_SMOOTH
        # would blend their edges twice)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
        self._floor_drawn = None
        if floor is not None:
            z, c, half = floor
            fkey = (float(z), (float(c[0]), float(c[1])), float(half))
            if not cached:
                self.background_draws += 1
                self._draw_floor_list(*fkey, below=float(camera.eye[2]) < fkey[0])
                saved = key is not None and self.target.save_background()
                self._bg_key = key if saved else None
            self._floor_drawn = fkey
        up = view[:3, :3] @ np.array([0.0, 0.0, 1.0])
        self.up_eye = (float(up[0]), float(up[1]), float(up[2]))
        programs.lit.use()
        programs.lit.set_float("u_up", *self.up_eye)

    def _unclip(self) -> None:
        GL.glDisable(GL.GL_CLIP_PLANE0)
        self._clip_floor = False

    def _on_top(self, on_top: bool) -> None:
        """Overlays (``on_top``) ignore depth and the floor's clip plane; the rest use both."""
        if on_top:
            GL.glDisable(GL.GL_DEPTH_TEST)
            GL.glDisable(GL.GL_CLIP_PLANE0)
        else:
            GL.glEnable(GL.GL_DEPTH_TEST)

    def _off_top(self) -> None:
        GL.glEnable(GL.GL_DEPTH_TEST)
        if self._clip_floor:
            GL.glEnable(GL.GL_CLIP_PLANE0)

    def end_scene(self) -> None:
        """Resolve the multisampled scene into the window's back buffer; what is drawn
        afterwards (HUD, panels) goes straight to the window. Safe to call twice."""
        GL.glUseProgram(0)
        self._unclip()
        self.target.resolve()
        GL.glViewport(0, 0, *self.size)

    @property
    def samples(self) -> int:
        """Samples per pixel of the scene target (0: drawing straight to the window)."""
        return self.target.samples

    # ------------------------------------------------------------------ scene pieces
    def shadow_pass(
        self,
        links: Sequence[LinkSpec],
        poses: Mapping[str, np.ndarray],
        floor_z: float,
        centre: np.ndarray,
        half_extent: float,
    ) -> None:
        """Draw ``links``' occluder heights into the shadow target (the square of
        ``half_extent`` [m] around ``centre`` on the floor at ``floor_z``), for the next
        :meth:`draw_floor` of this frame. Best called before :meth:`begin_frame` (llvmpipe
        then renders each target once per frame, with one switch between them)."""
        programs = self._programs_built()
        hs = max(float(half_extent), 1e-3)
        hmax = 4.0 * hs
        L = _SHADOW_DIR
        cx, cy = float(centre[0]), float(centre[1])
        P = np.array(
            [
                [1 / hs, 0.0, -L[0] / L[2] / hs, (floor_z * L[0] / L[2] - cx) / hs],
                [0.0, 1 / hs, -L[1] / L[2] / hs, (floor_z * L[1] / L[2] - cy) / hs],
                [0.0, 0.0, 2.0 / hmax, -2.0 * floor_z / hmax - 1.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        self._unclip()
        self.shadow.begin()
        GL.glDisable(GL.GL_BLEND)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glEnable(GL.GL_DEPTH_CLAMP)
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glPushMatrix()
        GL.glLoadMatrixd(_gl_matrix(P))
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glPushMatrix()
        prog = programs.shadow
        prog.use()
        prog.set_float("u_floor_z", floor_z)
        prog.set_float("u_height_max", hmax)
        draws, key = self._link_draws(links)
        for index, lk in enumerate(draws):
            T = poses.get(lk.name)
            if T is None:
                continue
            GL.glLoadMatrixd(_gl_matrix(T))
            GL.glCallList(self._link_list(key, index, lk, "lo", False))
        GL.glPopMatrix()
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glPopMatrix()
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glDisable(GL.GL_DEPTH_CLAMP)
        self.shadow.end()
        corners = bounds_from_corners(self._links_entry(links).corners, poses)
        self._shadow_frame = _ShadowFrame(
            cx - hs, cy - hs, 2.0 * hs, hmax,
            max(float(corners[:, 2].max()) - floor_z, 0.0),
            shadow_footprint(corners, floor_z, (cx, cy), hs),
        )
        GL.glEnable(GL.GL_BLEND)
        GL.glEnable(GL.GL_CULL_FACE)
        if self.target.bound:  # called inside a frame: back to the scene
            self.target.rebind()
            self._use_lit()
        else:
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
            GL.glUseProgram(0)

    def _floor_list(self, z: float, centre: tuple[float, float], half_extent: float,
                    below: bool) -> int:
        key = ("floor", z, centre, half_extent, below)
        lst = self._floor_lists.get(key)
        if lst is not None:
            return lst
        radius = FLOOR_FADE * half_extent
        step = grid_step(half_extent)
        veil = 0.3 if below else 1.0  # seen from below: a faint veil that hides nothing
        tris, alpha = floor_disc(centre, radius, z)
        segs, seg_alpha, major = grid_lines(centre, radius, step, z)
        lst = GL.glGenLists(1)
        GL.glNewList(lst, GL.GL_COMPILE)
        # Above the floor it fades by mixing its colour into the (flat) background's, opaque:
        # the same pixels as blending, and llvmpipe's 4x blending of half the window is not
        # free. From below it is blended.
        f, bg = np.asarray(FLOOR), np.asarray(BACKGROUND)
        if below:
            rgba = np.column_stack([np.tile(f, (len(alpha), 1)), alpha * veil])
        else:
            rgba = np.column_stack([bg + alpha[:, None] * (f - bg), np.ones(len(alpha))])
            GL.glDisable(GL.GL_BLEND)
        GL.glDisable(GL.GL_MULTISAMPLE)  # the disc has no edge to smooth: one sample a pixel
        _draw_arrays(GL.GL_TRIANGLES, tris, rgba)
        GL.glEnable(GL.GL_MULTISAMPLE)
        GL.glEnable(GL.GL_BLEND)
        for is_major, width, color in ((False, 1.0, GRID_MINOR), (True, 1.5, GRID_MAJOR)):
            pick = major == is_major
            a = seg_alpha[pick].reshape(-1) * veil
            GL.glLineWidth(width)
            rgba = np.column_stack([np.tile(color, (len(a), 1)), a])
            _draw_arrays(GL.GL_LINES, segs[pick].reshape(-1, 3), rgba)
        # world x (red) and y (green) axes on the floor, as long as the grid's old half extent
        length = 0.5 * step * math.ceil(half_extent / step)
        GL.glLineWidth(2.0)
        GL.glBegin(GL.GL_LINES)
        for axis, color in ((0, AXIS_X), (1, AXIS_Y)):
            end = [0.0, 0.0, z]
            end[axis] = length
            GL.glColor4f(*color, veil)
            GL.glVertex3f(0.0, 0.0, z)
            GL.glVertex3f(*end)
        GL.glEnd()
        GL.glLineWidth(1.0)
        GL.glEndList()
        self._floor_lists[key] = lst
        return lst

    def draw_floor(
        self, z: float, centre: np.ndarray, half_extent: float, *, shadow: bool = False
    ) -> None:
        """The ground at height ``z`` [m]: a floor and grid that fade into the background
        with distance from ``centre`` (x, y) (no edge), the world x (red) and y (green) axes,
        and with ``shadow`` the soft shadow of this frame's :meth:`shadow_pass`. From below the
        floor is a faint veil that writes no depth, so the model stays visible."""
        c = (float(centre[0]), float(centre[1]))
        below = float(self.camera.eye[2]) < z
        if self._floor_drawn != (float(z), c, float(half_extent)):  # not by begin_frame
            self._draw_floor_list(float(z), c, float(half_extent), below)
        self._floor_drawn = None
        GL.glUseProgram(0)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDepthMask(GL.GL_FALSE)
        frame = self._shadow_frame
        if shadow and not below and frame is not None:
            self._receive_shadow(z, frame)
        self._shadow_frame = None
        GL.glDepthMask(GL.GL_TRUE)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glEnable(GL.GL_CULL_FACE)
        if not below:
            GL.glClipPlane(GL.GL_CLIP_PLANE0, (0.0, 0.0, 1.0, -float(z)))  # keeps z >= floor
            GL.glEnable(GL.GL_CLIP_PLANE0)
            self._clip_floor = True
        self._use_lit()

    def _draw_floor_list(
        self, z: float, centre: tuple[float, float], half_extent: float, below: bool
    ) -> None:
        """The floor and grid (no shadow). The floor is the first thing drawn and writes no
        depth (half the window's samples less to write); from above, a clip plane at its
        height (set by :meth:`draw_floor`) cuts away what would be under it instead."""
        GL.glUseProgram(0)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glDepthMask(GL.GL_FALSE)
        GL.glCallList(self._floor_list(z, centre, half_extent, below))
        GL.glDepthMask(GL.GL_TRUE)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glEnable(GL.GL_CULL_FACE)

    def _receive_shadow(self, z: float, frame: _ShadowFrame) -> None:
        """Darken the floor under the shadow's footprint (a quad, so only those pixels are
        shaded)."""
        prog = self._programs_built().receive
        prog.use()
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.shadow.texture)
        prog.set_int("u_shadow", 0)
        prog.set_float("u_shadow_rect", frame.x0, frame.y0, 1.0 / frame.size, 1.0 / frame.size)
        prog.set_float("u_height_max", frame.height_max)
        prog.set_float("u_texel", frame.size / self.shadow.size)
        prog.set_float("u_softness", SHADOW_SOFTNESS)
        prog.set_float("u_search", SHADOW_SOFTNESS * 0.5 * frame.tallest + frame.size / 256)
        prog.set_float("u_strength", SHADOW_STRENGTH)
        GL.glBlendFunc(GL.GL_ZERO, GL.GL_ONE_MINUS_SRC_ALPHA)
        x0, y0, x1, y1 = frame.footprint
        quad = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
        self.stream.draw(GL.GL_TRIANGLE_FAN, quad)
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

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
        self._use_lit()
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

    def draw_frames(self, frames: Sequence[np.ndarray], length: float) -> None:
        """RGB triads (x red, y green, z blue) of length ``length`` [m] at 4x4 ``frames``."""
        GL.glUseProgram(0)
        self._on_top(True)
        GL.glLineWidth(2.0)
        rgb = ((1, 0.25, 0.25), (0.3, 1, 0.3), (0.35, 0.5, 1))
        pts, cols = [], []
        for T in frames:
            o = T[:3, 3]
            for k, col in enumerate(rgb):
                pts += [o, o + length * T[:3, k]]
                cols += [(*col, 1.0)] * 2
        if pts:
            self.stream.draw(GL.GL_LINES, np.array(pts), np.array(cols))
        GL.glLineWidth(1.0)
        self._off_top()
        self._use_lit()

    def draw_lines(
        self, segments: np.ndarray, color: Sequence[float], width: float = 2.0, on_top=True
    ) -> None:
        """Line segments (N x 2 x 3) [m] in world coordinates (unlit; smoothed by the
        scene target's multisampling)."""
        GL.glUseProgram(0)
        self._on_top(on_top)
        GL.glLineWidth(width)
        GL.glColor4f(*color) if len(color) == 4 else GL.glColor3f(*color)
        self.stream.draw(GL.GL_LINES, np.asarray(segments, dtype=np.float64).reshape(-1, 3))
        GL.glLineWidth(1.0)
        self._off_top()
        self._use_lit()

    def draw_markers(
        self, points: np.ndarray, color: Sequence[float], radius_px: float = 6.0, on_top=True
    ) -> None:
        """Small lit spheres of a constant on-screen radius at world ``points`` (N x 3)."""
        self._use_lit()
        GL.glEnable(GL.GL_CULL_FACE)
        self._on_top(on_top)
        c = tuple(color) + ((1.0,) if len(color) == 3 else ())
        GL.glColor4f(*c)
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (*(0.35 * x for x in c[:3]), 1))
        pts, radii = self.camera.screen_radii(points, radius_px, self.size)
        sphere = self._mesh_list("sphere_mid")
        for p, r in zip(pts.tolist(), radii.tolist()):
            GL.glPushMatrix()
            GL.glTranslatef(*p)
            GL.glScalef(r, r, r)
            GL.glCallList(sphere)
            GL.glPopMatrix()
        GL.glMaterialfv(GL.GL_FRONT_AND_BACK, GL.GL_EMISSION, (0.0, 0.0, 0.0, 1.0))
        self._off_top()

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
        """The current back buffer as (H, W, 3) uint8, top row first. Call before flip().
        Resolves the scene first if :meth:`end_scene` was not called yet."""
        if self.target.bound:
            self.end_scene()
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
