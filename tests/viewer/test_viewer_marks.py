"""The per-frame geometry computed once per model or once per batch (no GL): the shadow's
bounds from link-frame corners equal each primitive's corners posed in the world, and the
overlay's halo discs built for all marks at once lie at their on-screen radius around each
mark."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.viewer.camera import Camera
from armik.viewer.overlay import disc_triangles
from armik.viewer.picking import geometry_transform
from armik.viewer.primitives import geometry_corners_world
from armik.viewer.render import bounds_from_corners, link_corners, model_bounds
from tests.helpers.strategies import q_within

SIZE = (960, 540)


def _posed_corners(links, poses):
    """The reference: each posed link's origin and each primitive's corners, posed whole."""
    pts = []
    for link in links:
        T = poses.get(link.name)
        if T is None:
            continue
        pts.append(T[:3, 3][None, :])
        for g in link.geometry:
            pts.append(geometry_corners_world(T @ geometry_transform(g), g))
    return np.concatenate(pts)


@pytest.mark.parametrize("name", list(armik.builtin_names()))
def test_bounds_from_link_corners_equal_model_bounds(name):
    model = armik.load_model(name)
    corners = link_corners(model.links)
    for seed in range(5):
        poses = model.forward(q_within(model, seed))
        want = _posed_corners(model.links, poses)
        got = bounds_from_corners(corners, poses)
        np.testing.assert_array_equal(model_bounds(model.links, poses), got)
        assert got.shape == want.shape and len(got) > len(model.links)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # a link missing from the poses contributes nothing, in both
    poses = model.forward(model.rest_pose())
    poses.pop(model.links[-1].name)
    np.testing.assert_allclose(bounds_from_corners(corners, poses),
                               _posed_corners(model.links, poses), rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.2, 1.2),
    distance=st.floats(0.3, 6.0),
    radii=st.lists(st.floats(2.0, 20.0), min_size=1, max_size=6),
    seed=st.integers(0, 2**16),
)
def test_halo_discs_have_their_screen_radius_around_each_mark(yaw, pitch, distance, radii,
                                                             seed):
    cam = Camera(target=(0.1, -0.2, 0.4), distance=distance, yaw=yaw, pitch=pitch)
    rng = np.random.default_rng(seed)
    pts = np.array(cam.target) + rng.uniform(-0.3, 0.3, (len(radii), 3))
    tris = disc_triangles(cam, SIZE, pts, np.array(radii)).reshape(len(radii), 24, 3, 3)
    for p, r, disc in zip(pts, radii, tris):
        cx, cy, _ = cam.project(p, SIZE)
        np.testing.assert_allclose(disc[:, 0], np.broadcast_to(p, (24, 3)), atol=1e-12)
        rim = np.array([cam.project(v, SIZE)[:2] for v in disc[:, 1]])
        d = np.hypot(rim[:, 0] - cx, rim[:, 1] - cy)
        # flat in the view plane through the mark: within a few % of r (perspective)
        assert np.all(np.abs(d - r) < 0.06 * r + 0.05), (d, r)
        # consecutive triangles share their rim vertex: a closed fan of 24
        np.testing.assert_allclose(disc[1:, 1], disc[:-1, 2], atol=1e-12)
        np.testing.assert_allclose(disc[0, 1], disc[-1, 2], atol=1e-9)


def test_marks_behind_the_camera_get_no_disc_and_one_radius_serves_all():
    cam = Camera(target=(0.0, 0.0, 0.0), distance=2.0)
    front = np.array(cam.target)
    behind = cam.eye - 0.5 * cam.forward
    tris = disc_triangles(cam, SIZE, np.array([behind, front, behind]), 6.0)
    assert tris.shape == (24 * 3, 3)  # only the point in front
    np.testing.assert_allclose(tris[::3], np.broadcast_to(front, (24, 3)), atol=1e-12)
    assert disc_triangles(cam, SIZE, np.zeros((0, 3)), 6.0).shape == (0, 3)
    # the on-screen radius is 6 px at the target's depth
    x0, y0, _ = cam.project(front, SIZE)
    x1, y1, _ = cam.project(tris[1], SIZE)
    assert abs(math.hypot(x1 - x0, y1 - y0) - 6.0) < 0.05
