"""A clip's props in the scene: drawn like links (same renderer, shadow and colours).

:class:`PropScene` resolves a clip's props once for a model (:func:`armik.anim.props.
prop_tracks`, with the link poses at the event times from the clip's sampler) and then gives,
for a time and the link poses shown at that time, the props' world poses under link-like names
``prop:<name>``. Its ``links`` (the props alone) and ``all_links`` (the model's links and the
props: what casts the shadow) are built once, so the renderer's per-links caches hold.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from armik.anim.clip import Clip
from armik.anim.props import PropTrack, prop_tracks
from armik.core.spec import Geometry, LinkSpec, ShapeKind

PREFIX = "prop:"


class PropScene:
    """The props of ``clip`` for ``model``; ``poses_at(t)`` gives the model's link world poses
    at clip time ``t`` [s] (default: the clip sampled through the model's forward kinematics)."""

    def __init__(self, model: Any, clip: Clip,
                 poses_at: Callable[[float], Mapping[str, np.ndarray]] | None = None) -> None:
        if poses_at is None:
            from armik.anim.sampler import ClipSampler

            sampler = ClipSampler(clip) if clip.keys else None

            def poses_at(t: float) -> Mapping[str, np.ndarray]:
                q = sampler.pose(t) if sampler is not None else model.rest_pose()
                return model.forward(q)  # type: ignore[no-any-return]

        self.clip = clip
        self.tracks: tuple[PropTrack, ...] = prop_tracks(clip.props, poses_at)
        self.links: tuple[LinkSpec, ...] = tuple(
            LinkSpec(PREFIX + p.name,
                     (Geometry(ShapeKind(p.shape.value), tuple(p.size), color=p.color),))
            for p in clip.props)
        self.all_links: tuple[LinkSpec, ...] = tuple(model.links) + self.links

    def __bool__(self) -> bool:
        return bool(self.tracks)

    def poses(self, t: float, link_poses: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``{"prop:<name>": T_world_prop}`` at clip time ``t`` [s], for the link world poses
        shown at ``t``."""
        return {PREFIX + tr.prop.name: tr.pose(t, link_poses) for tr in self.tracks}

    def with_links(self, t: float, link_poses: Mapping[str, np.ndarray]
                   ) -> dict[str, np.ndarray]:
        """The link poses and the props' poses in one dict (for :attr:`all_links`)."""
        return {**link_poses, **self.poses(t, link_poses)}


def clip_props(model: Any, clip: Clip | None) -> PropScene | None:
    """A :class:`PropScene` if ``clip`` has props, else None."""
    if clip is None or not clip.props:
        return None
    return PropScene(model, clip)
