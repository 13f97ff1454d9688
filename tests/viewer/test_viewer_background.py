"""The renderer's saved background (floor and grid): copied while the camera stays, drawn again
when it moves, and the same pixels either way."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import armik
from armik.viewer.offscreen import OffscreenRenderer, default_camera

SIZE = (320, 180)


def _sequence(model, frames, **options):
    """Render ``frames`` [(q, camera)] in a row with one renderer: (images, how many of them
    drew the floor rather than copying it)."""
    with OffscreenRenderer(SIZE) as r:
        images, drawn = [], []
        for q, cam in frames:
            before = r.renderer.background_draws
            images.append(r.render(model, q, cam, **options))
            drawn.append(r.renderer.background_draws - before)
        return images, drawn


def _fresh(model, q, cam):
    """The same frame from a renderer that has never drawn (nothing saved)."""
    with OffscreenRenderer(SIZE) as r:
        return r.render(model, q, cam)


def test_still_camera_copies_the_background_and_draws_the_same():
    model = armik.load_model("planar3")
    cam = default_camera(model, SIZE)
    q0 = model.rest_pose()
    q1 = q0 + np.array([0.4, -0.3, 0.2])
    images, drawn = _sequence(model, [(q0, cam), (q1, cam), (q0, cam)])
    assert drawn == [1, 0, 0]  # same camera: the floor is copied, not drawn
    assert np.array_equal(images[1], _fresh(model, q1, cam))  # every pixel the same
    assert np.array_equal(images[2], images[0])  # the moved model left nothing behind


def test_camera_move_draws_the_background_again():
    model = armik.load_model("desk_arm")
    cam = default_camera(model, SIZE)
    q = model.rest_pose()
    moved = cam.orbit(0.3, 0.1)
    below = replace(cam, pitch=-0.3)  # from under the floor: the veil, blended
    images, drawn = _sequence(model, [(q, cam), (q, moved), (q, below), (q, below)])
    assert drawn == [1, 1, 1, 0]
    _close(images[1], _fresh(model, q, moved))
    _close(images[3], _fresh(model, q, below))


def _close(a, b):
    """The same picture up to the model's edge pixels. (A renderer's second frame differs
    from a fresh renderer's first in a few hundred model pixels by up to 4 levels, with or
    without the saved background; a stale floor would differ over thousands of pixels.)"""
    diff = np.abs(a.astype(int) - b).max(axis=2)
    assert diff.max() <= 6
    assert np.count_nonzero(diff) <= 0.01 * diff.size


def test_no_grid_clears_to_the_background():
    from armik.viewer.render import BACKGROUND

    model = armik.load_model("planar2")
    cam = default_camera(model, SIZE)
    q = model.rest_pose()
    (with_floor,), _ = _sequence(model, [(q, cam)])
    images, drawn = _sequence(model, [(q, cam), (q, cam)], grid=False)
    assert drawn == [0, 0]
    corner = images[1][-5:, :5].reshape(-1, 3).astype(int)
    bg = np.rint(np.asarray(BACKGROUND) * 255)
    assert np.all(np.abs(corner - bg) <= 1)  # nothing of a floor without the grid
    assert not np.array_equal(with_floor, images[1])
