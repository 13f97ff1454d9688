"""The skin in the viewer: a :class:`~armik.viewer.extension.ViewerExtension`.

``V`` cycles what is drawn, three looks that read apart at a glance:

* skin: the opaque skin alone;
* skin + skeleton (x-ray): the skin as a translucent shell over a stick skeleton (a bone line
  from each joint to the next, a ball at each joint) drawn through it, on top. The primitives
  are not drawn: the skin is built around them, so their surfaces and the skin's coincide and
  would z-fight; lines and balls on top of a depth-less shell cannot;
* skeleton: the model's primitives, no skin, with the same stick skeleton on top.
 The skin is deformed by the GPU (:mod:`armik.viewer.skin_gpu`: static buffers, the
bones as uniforms), and on the CPU (``armik.skin.blend``) only when a pick needs the
deformed mesh. Models without a given skin
get a generated one (``armik.skin.builtin``) the first time they are shown.

Picking: the viewer's own picking of the (possibly hidden) primitives keeps working. On top,
:meth:`SkinExtension.pick` casts the ray at the deformed skin and returns the link the hit
vertex is weighted to most, with the hit point in that link's frame -- what a pin stores.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from OpenGL import GL

from armik.errors import ArmikError
from armik.skin.blend import Skin, SkinMethod
from armik.skin.builtin import builtin_skin, twist_demo, vertex_colors
from armik.skin.choose import BUILTIN_SKINS, model_skin_files, skin_for
from armik.skin.files import load_skin
from armik.skin.mesh import enclosed_volume, ray_intersect
from armik.viewer.camera import Camera
from armik.viewer.extension import BaseExtension, ViewerContext
from armik.viewer.hud import TextOverlay
from armik.viewer.input import Action
from armik.viewer.panel import PANEL_WINDOW
from armik.viewer.render import Renderer
from armik.viewer.scene import bone_segments

SKIN_COLOR = (0.87, 0.70, 0.58, 1.0)
SKIN_ALPHA_OVER_SKELETON = 0.3
STICK = (0.97, 0.97, 1.0)  # the x-ray skeleton's bones
JOINT_BALL = (1.0, 0.78, 0.30)  # and its joints


class SkinDisplay(Enum):
    """What the viewer shows; ``V`` steps through them in this order."""

    SKIN = "skin"
    BOTH = "skin + skeleton"
    SKELETON = "skeleton"

    def next(self) -> SkinDisplay:
        """The display after this one (V cycles skin, skin + skeleton, skeleton)."""
        order = list(SkinDisplay)
        return order[(order.index(self) + 1) % len(order)]


@dataclass(frozen=True)
class SkinHit:
    """A ray hit on the skin: the link that moves the hit vertex most, the ray parameter
    ``t`` [m], the hit point in the world and in that link's frame [m], and the vertex."""

    link: str
    t: float
    point_world: np.ndarray
    point_link: np.ndarray
    vertex: int


class SkinMesh:
    """One skin and its pose. No GL until :meth:`draw`.

    :meth:`update` only records the bones' poses; the GPU deforms the mesh when it is drawn
    with a renderer (:mod:`armik.viewer.skin_gpu`). The CPU-deformed :attr:`positions` and
    :attr:`normals` (float64, what picking casts against) are computed when first read after
    a pose or method change, and cached.
    """

    def __init__(self, skin: Skin, colors: np.ndarray | None = None) -> None:
        self.skin = skin
        self.method = skin.method
        self.colors = None if colors is None else np.ascontiguousarray(colors, dtype=np.float32)
        self.faces_gl = np.ascontiguousarray(skin.faces, dtype=np.uint32)
        self._key: bytes | None = None
        self.bone_poses: np.ndarray = skin.bind_pose
        self.skinning: np.ndarray = np.broadcast_to(np.eye(4), skin.bind_pose.shape)
        self._deformed: tuple[SkinMethod, np.ndarray, np.ndarray] | None = None
        self.cpu_deforms = 0  # times the mesh was deformed on the CPU

    def update(self, poses: Mapping[str, np.ndarray]) -> None:
        """Follow the link world poses ``poses`` (cheap when they did not change)."""
        self.set_bones(np.stack([poses[b] for b in self.skin.bones]))

    def set_bones(self, T_world_bones: np.ndarray) -> None:
        """Pose the skin with its bones' world transforms (B, 4, 4) [m]."""
        T = np.asarray(T_world_bones, dtype=np.float64)
        key = T.tobytes()
        if key == self._key:
            return
        self.skinning = self.skin.skinning_matrices(T)
        self.bone_poses = T
        self._key = key
        self._deformed = None

    def _cpu(self) -> tuple[np.ndarray, np.ndarray]:
        d = self._deformed
        if d is None or d[0] is not self.method:
            N: np.ndarray | None
            if self._key is None:  # never posed: the bind pose
                P, N = self.skin.vertices, self.skin.normals
            else:
                P, N = self.skin.deform(self.bone_poses, self.method)
                self.cpu_deforms += 1
            assert N is not None
            d = self._deformed = (self.method, np.ascontiguousarray(P), np.ascontiguousarray(N))
        return d[1], d[2]

    @property
    def positions(self) -> np.ndarray:
        """(V, 3) world positions [m] of the deformed skin (CPU, float64)."""
        return self._cpu()[0]

    @property
    def normals(self) -> np.ndarray:
        """(V, 3) unit normals of the deformed skin (CPU, float64)."""
        return self._cpu()[1]

    def draw(
        self,
        color: tuple[float, float, float, float] | None = None,
        alpha: float = 1.0,
        renderer: Renderer | None = None,
    ) -> None:
        """Draw the mesh at its pose (lit by the viewer's renderer) in one ``color``, or with
        the per-vertex colours when ``color`` is None (and there are some). With the frame's
        ``renderer`` the GPU skins it from static buffers; without, it is deformed on the CPU
        and drawn from client-side arrays."""
        translucent = alpha < 1.0 or (color is not None and color[3] < 1.0)
        GL.glEnable(GL.GL_CULL_FACE)  # the renderer's lit program shades it (no GL_LIGHTING)
        if translucent:
            GL.glDepthMask(GL.GL_FALSE)
        per_vertex = color is None and self.colors is not None
        c = None if per_vertex else (color or SKIN_COLOR)
        try:
            if renderer is not None:
                drawer = renderer.skin_drawer
                if not drawer.draw(self.skin, self.colors, self.method, self.skinning,
                                   renderer.up_eye, c, alpha):
                    P, N = self._cpu()
                    drawer.draw_streamed(self.skin, P, N, self.colors, c, alpha)
                renderer.use_lit()
            else:
                self._draw_client_arrays(c, alpha)
        finally:
            GL.glDepthMask(GL.GL_TRUE)

    def _draw_client_arrays(self, color: tuple[float, float, float, float] | None,
                            alpha: float) -> None:
        GL.glPushClientAttrib(GL.GL_CLIENT_VERTEX_ARRAY_BIT)
        GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
        GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
        if color is None and self.colors is not None:
            rgba = self.colors
            if alpha < 1.0:
                rgba = rgba.copy()
                rgba[:, 3] *= alpha
            GL.glEnableClientState(GL.GL_COLOR_ARRAY)
            GL.glColorPointer(4, GL.GL_FLOAT, 0, rgba)
        else:
            c = color or SKIN_COLOR
            GL.glColor4f(c[0], c[1], c[2], c[3] * alpha)
        P, N = self._cpu()
        # float32 for GL (Mesa converts doubles per vertex on every draw); picking keeps float64
        pos = np.ascontiguousarray(P, np.float32)
        nrm = np.ascontiguousarray(N, np.float32)
        GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
        GL.glNormalPointer(GL.GL_FLOAT, 0, nrm)
        GL.glDrawElements(GL.GL_TRIANGLES, self.faces_gl.size, GL.GL_UNSIGNED_INT, self.faces_gl)
        GL.glPopClientAttrib()

    def pick(self, origin: np.ndarray, direction: np.ndarray) -> SkinHit | None:
        """Cast a world ray at the deformed skin (see the module doc)."""
        hit = ray_intersect(self.positions, self.skin.faces, origin, direction)
        if hit is None:
            return None
        t, f, bary = hit
        corners = self.skin.faces[f]
        v = int(corners[int(np.argmax(bary))])
        inf = self.skin.influences
        b = int(inf.indices[v, int(np.argmax(inf.weights[v]))])
        p_world = np.asarray(origin, dtype=np.float64) + t * np.asarray(direction, np.float64)
        T = self.bone_poses[b]
        p_link = T[:3, :3].T @ (p_world - T[:3, 3])
        return SkinHit(self.skin.bones[b], t, p_world, p_link, v)


class SkinExtension(BaseExtension):
    """Draws skins over (or instead of) the model's primitives; ``V`` cycles the display.

    ``color`` paints the whole skin; by default each vertex takes its links' colours.

    ``skins`` maps model names to skins. Other models get ``make_skin(model)``; without
    ``make_skin`` only the models named in ``builtin`` (the hand and the humanoid) get their
    generated built-in skin, the rest are drawn as before. A ``make_skin`` that raises
    ``ValueError`` (no geometry) means no skin.
    """

    def __init__(
        self,
        skins: Mapping[str, Skin] | None = None,
        *,
        display: SkinDisplay = SkinDisplay.SKIN,
        color: tuple[float, float, float, float] | None = None,
        make_skin: Callable[[Any], Skin] | None = None,
        builtin: tuple[str, ...] = BUILTIN_SKINS,
    ) -> None:
        self.display = display
        self.color = color
        self._given = dict(skins or {})
        self._make = make_skin
        self._builtin = builtin
        self._meshes: dict[str, SkinMesh | None] = {}
        self.errors: dict[str, str] = {}  # model name -> why its skin file did not load

    # ------------------------------------------------------------------ skins
    def mesh_for(self, model: Any) -> SkinMesh | None:
        """The (cached) skin of ``model``, generated on first use; None if it has none."""
        name = model.name
        if name not in self._meshes:
            skin = self._given.get(name)
            if skin is None and model_skin_files(model) is not None:
                try:
                    skin = skin_for(model)
                except ArmikError as err:  # the CLI checks it first; a model loaded later
                    self.errors[name] = str(err)  # (keys 1-9) shows the error in the HUD
            if skin is None:
                make = self._make
                if make is None and name in self._builtin:
                    make = builtin_skin
                try:
                    skin = None if make is None else make(model)
                except ValueError:
                    skin = None
            if skin is None:
                self._meshes[name] = None
            else:
                self._meshes[name] = SkinMesh(skin, vertex_colors(model, skin))
        return self._meshes[name]

    def _current(self, ctx: ViewerContext) -> SkinMesh | None:
        mesh = self.mesh_for(ctx.session.model)
        if mesh is not None:
            mesh.update(ctx.session.poses())  # the frame's FK, computed once per q
        return mesh

    def pick(self, ray: Any, ctx: ViewerContext) -> SkinHit | None:
        """The skin under a world ``ray`` (``.origin``, ``.direction``), if the skin is shown.

        The hit has the fields of :class:`armik.viewer.picking.Hit` that a pin needs (``link``,
        ``t``, ``point_world``, ``point_link``), so the app can take the nearer of this and
        its primitive hit.
        """
        if self.display is SkinDisplay.SKELETON:
            return None
        mesh = self._current(ctx)
        return None if mesh is None else mesh.pick(ray.origin, ray.direction)

    # ------------------------------------------------------------------ extension hooks
    def on_action(self, action: Action, ctx: ViewerContext) -> bool:
        """V cycles the skin display; True if the action was taken."""
        if action is not Action.CYCLE_SKIN:
            return False
        if self.mesh_for(ctx.session.model) is None:
            ctx.notify(f"no skin for model '{ctx.session.model.name}'")
            return True
        self.display = self.display.next()
        ctx.notify(f"showing {self.display.value}")
        self._sync(ctx)
        return True

    def _sync(self, ctx: ViewerContext) -> None:
        has_skin = self.mesh_for(ctx.session.model) is not None
        ctx.show_model = not has_skin or self.display is SkinDisplay.SKELETON

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """Follow the session's model and pose (``dt`` [s] unused)."""
        self._sync(ctx)

    def draw_scene(self, ctx: ViewerContext) -> None:
        """Draw the deformed skin at the current pose (unless only the skeleton is shown)."""
        mesh = self._current(ctx)
        if mesh is None:
            return
        if self.display is SkinDisplay.SKIN:
            mesh.draw(self.color, 1.0, ctx.renderer)
            return
        if self.display is SkinDisplay.BOTH:
            mesh.draw(self.color, SKIN_ALPHA_OVER_SKELETON, ctx.renderer)
        self._draw_sticks(ctx)

    def _draw_sticks(self, ctx: ViewerContext) -> None:
        """The stick skeleton on top of everything: a bone from each joint's parent link
        origin to its child's, a ball at each joint."""
        renderer = ctx.renderer
        if renderer is None:
            return
        model = ctx.session.model
        poses = ctx.session.poses()
        renderer.draw_lines(bone_segments(model, poses), STICK, 3.0, on_top=True)
        joints = np.array([poses[j.child][:3, 3] for j in model.joints]).reshape(-1, 3)
        renderer.draw_markers(joints, JOINT_BALL, radius_px=4.0, on_top=True)

    def draw_ui(self, ctx: ViewerContext) -> None:
        """A "skin" section appended to the viewer's side panel (the imgui window "armik"):
        the display (same as V) and the blend method (linear / dual quaternion)."""
        mesh = self.mesh_for(ctx.session.model)
        if mesh is None:
            return
        from imgui_bundle import imgui

        imgui.begin(PANEL_WINDOW)
        imgui.separator()
        imgui.text("skin")
        for i, d in enumerate(SkinDisplay):
            if i:
                imgui.same_line()
            if imgui.radio_button(d.value, self.display is d):
                self.display = d
                self._sync(ctx)
        changed, dq = imgui.checkbox(
            "dual quaternions (keeps volume when twisting)",
            mesh.method is SkinMethod.DUAL_QUATERNION,
        )
        if changed:
            mesh.method = SkinMethod.DUAL_QUATERNION if dq else SkinMethod.LINEAR
        imgui.end()

    def hud_lines(self, ctx: ViewerContext) -> list[str]:
        """The skin's line for the HUD: display mode, method and vertex count."""
        mesh = self.mesh_for(ctx.session.model)
        if mesh is None:
            error = self.errors.get(ctx.session.model.name)
            return [] if error is None else [f"skin not loaded: {error}"]
        if self.display is SkinDisplay.SKELETON:
            return ["skin: hidden (V)"]
        method = "dual quaternion" if mesh.method is SkinMethod.DUAL_QUATERNION else "linear"
        return [f"skin: {self.display.value}, {method}, {mesh.skin.n_vertices} vertices (V)"]

    def help_lines(self) -> list[tuple[str, str]]:
        """The V key's row for the help overlay."""
        return [("V", "cycle skin / skin + skeleton (x-ray) / skeleton")]

    def on_model_changed(self, ctx: ViewerContext) -> None:
        """Switch to the new model's skin."""
        self._sync(ctx)


def render_twist_comparison(
    size: tuple[int, int], angle: float
) -> tuple[np.ndarray, dict[str, float]]:
    """Side by side, linear blend (left) and dual quaternions (right) on a tube twisted by
    ``angle`` [rad] at its joint (see :func:`armik.skin.builtin.twist_demo`).

    Needs an open GL context of ``size`` (e.g. inside :class:`~armik.viewer.offscreen.
    OffscreenRenderer`). Returns the (H, W, 3) image and the volume kept by each method.
    """
    skin, T = twist_demo(angle)
    v0 = enclosed_volume(skin.vertices, skin.faces)
    renderer = Renderer()
    text = TextOverlay()
    w, h = size
    half = (w // 2, h)
    top = float(skin.vertices[:, 2].max())
    cam = Camera(
        target=(0.0, 0.0, top / 2),
        distance=2.2 * top,
        yaw=math.radians(-35.0),
        pitch=math.radians(12.0),
    )
    images, kept = [], {}
    for method in (SkinMethod.LINEAR, SkinMethod.DUAL_QUATERNION):
        mesh = SkinMesh(skin)
        mesh.method = method
        mesh.set_bones(T)
        kept[method.value] = enclosed_volume(mesh.positions, skin.faces) / v0
        renderer.begin_frame(cam, half)
        mesh.draw(SKIN_COLOR, renderer=renderer)
        label = "linear blend" if method is SkinMethod.LINEAR else "dual quaternion"
        text.draw(
            [
                f"{label}: {100 * kept[method.value]:.1f} % volume",
                f"twist {math.degrees(angle):.0f} deg",
            ],
            half,
        )
        images.append(renderer.read_pixels())
    return np.concatenate(images, axis=1), kept


def skin_extension(
    model: Any = None,
    mesh: str | None = None,
    weights: str | None = None,
    *,
    method: SkinMethod | None = None,
) -> SkinExtension:
    """A skin extension with the built-in skins plus (with ``mesh`` and/or ``weights``) a skin
    for ``model`` read from files (see ``armik.skin.files.load_skin``), for a program that runs
    the viewer itself; ``armik view`` installs a plain :class:`SkinExtension` (built-ins only).
    Raises the loader's one-line :class:`~armik.errors.ConfigError` for bad files."""
    skins: dict[str, Skin] = {}
    if mesh is not None or weights is not None:
        if model is None:
            raise ValueError("a skin from files needs the model it belongs to")
        skins[model.name] = load_skin(model, mesh, weights, method=method)
    return SkinExtension(skins)
