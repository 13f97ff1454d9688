"""Rendering without a screen: :class:`OffscreenRenderer` (SDL offscreen driver + EGL).

Used by ``armik render`` (video export) and by tests::

    with OffscreenRenderer((960, 540)) as r:
        rgb = r.render(model, q)              # (540, 960, 3) uint8, camera framing the model
        rgb = r.render(model, q, camera, pins=pins, hud=["t = 1.00 s"])

The frames are drawn by exactly the code the window uses (:func:`armik.viewer.scene.draw_scene`).
Only one pygame display exists per process: do not open a viewer window while this is open.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from armik.viewer.camera import Camera
from armik.viewer.window import offscreen_driver, open_window, quiet_pygame_environment


def default_camera(model: Any, size: tuple[int, int]) -> Camera:
    """The viewer's default camera for ``model`` (framing its rest pose), without side panel."""
    from armik.viewer.views import default_camera_for

    return default_camera_for(model, size, 0)


class OffscreenRenderer:
    """A hidden OpenGL context of ``size`` (w, h) [px]; a context manager."""

    def __init__(self, size: tuple[int, int] = (960, 540), samples: int = 4) -> None:
        self.size = (int(size[0]), int(size[1]))
        self.samples = samples  # multisampling (0: none)
        self._renderer: Any = None
        self._hud: Any = None
        self._floors: dict[int, Any] = {}
        self._open = False

    def __enter__(self) -> OffscreenRenderer:
        quiet_pygame_environment()
        with offscreen_driver():
            open_window(self.size, "armik offscreen", resizable=False)
        from armik.viewer.hud import TextOverlay
        from armik.viewer.render import Renderer

        self._renderer = Renderer(self.samples)
        self._hud = TextOverlay()
        self._open = True
        return self

    def __exit__(self, *exc: object) -> None:
        import pygame

        self._open = False
        pygame.display.quit()

    @property
    def renderer(self) -> Any:
        """The :class:`~armik.viewer.render.Renderer` on the hidden context (None until the
        context is entered)."""
        return self._renderer

    def floor_for(self, model: Any) -> Any:
        """The :class:`~armik.viewer.scene.Floor` under ``model``'s rest pose, computed once
        per model and kept for the next frames."""
        from armik.viewer.scene import Floor

        key = id(model)
        if key not in self._floors:
            self._floors[key] = (model, Floor.for_model(model))
        return self._floors[key][1]

    def render(
        self,
        model: Any,
        q: np.ndarray,
        camera: Camera | None = None,
        *,
        pins: Sequence[Any] = (),
        hud: Sequence[str] = (),
        skin: Any = None,
        props: Any = None,
        t: float = 0.0,
        **options: Any,
    ) -> np.ndarray:
        """The model at pose ``q`` as an (H, W, 3) uint8 image, top row first.

        ``camera`` defaults to one framing the model's rest pose. ``options`` are the fields of
        :class:`armik.viewer.scene.SceneOptions` (``axes``, ``grid``, ``shadow``,
        ``selected_link``, ``ghost_q``...). ``hud`` lines are drawn top-left. ``skin``: a
        :class:`~armik.viewer.skin_view.SkinMesh` drawn at the pose instead of the primitives
        (as the viewer's default look; ``show_model=True`` draws both). ``props`` (an
        :class:`armik.viewer.props.PropScene`) are drawn at clip time ``t`` [s].
        """
        if not self._open:
            raise RuntimeError("OffscreenRenderer.render() outside its `with` block")
        from armik.viewer.scene import SceneOptions, draw_scene

        cam = camera if camera is not None else default_camera(model, self.size)
        if skin is not None:
            options.setdefault("show_model", False)
        opts = replace(SceneOptions(), **options)
        poses = draw_scene(
            self._renderer,
            model,
            np.asarray(q, dtype=np.float64),
            cam,
            self.size,
            floor=self.floor_for(model),
            pins=pins,
            options=opts,
            props=props,
            t=t,
        )
        if skin is not None:
            skin.update(poses)
            self._renderer.use_lit()
            skin.draw()
        self._renderer.end_scene()
        if hud:
            self._hud.draw(list(hud), self.size)
        pixels = self._renderer.read_pixels()
        import pygame

        pygame.display.flip()
        return pixels
