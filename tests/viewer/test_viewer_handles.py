"""The rotation handle's pure math: ring basis, picking a ring on screen, the cursor's angle
about a ring and the swept turn (hypothesis draws cameras, centres and angles)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armik.viewer.camera import Camera
from armik.viewer.handles import (
    AXES,
    RING_RADIUS_PX,
    SNAP_RAD,
    pick_ring,
    ring_angle,
    ring_basis,
    ring_points,
    ring_radius,
    sweep,
)

SIZE = (960, 540)
angles = st.floats(-math.pi, math.pi, allow_nan=False)
cameras = st.builds(
    lambda yaw, pitch, dist: Camera(yaw=yaw, pitch=pitch, distance=dist),
    st.floats(-3.0, 3.0), st.floats(-1.2, 1.2), st.floats(1.0, 4.0),
)


@given(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 0.1))
def test_ring_basis_is_right_handed_and_orthonormal(v):
    a = np.asarray(v) / np.linalg.norm(v)
    b1, b2 = ring_basis(a)
    M = np.stack([b1, b2, a], axis=1)
    assert np.allclose(M.T @ M, np.eye(3), atol=1e-12)
    assert np.allclose(np.cross(b1, b2), a, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(cameras, st.integers(0, 2), angles)
def test_the_angle_of_a_ring_point_is_the_angle_it_was_made_at(cam, k, theta):
    centre = np.array(cam.target)
    axis = AXES[k]
    if abs(float(cam.forward @ axis)) < 0.2:
        return  # the ring seen nearly edge-on: its plane is not usable (None, tested below)
    r = ring_radius(cam, centre, SIZE)
    b1, b2 = ring_basis(axis)
    p = centre + r * (math.cos(theta) * b1 + math.sin(theta) * b2)
    x, y, _ = cam.project(p, SIZE)
    got = ring_angle(cam, SIZE, centre, axis, x, y)
    assert got is not None and abs(math.remainder(got - theta, 2 * math.pi)) < 1e-6
    # and the ring under that pixel is picked (the one nearest, within 7 px)
    assert pick_ring(cam, SIZE, centre, x, y) is not None


def test_rings_have_a_constant_size_on_screen_and_a_ring_far_off_is_not_picked():
    for dist in (0.5, 2.0, 8.0):
        cam = Camera(yaw=0.3, pitch=0.4, distance=dist)
        centre = np.array(cam.target)
        pts = ring_points(centre, cam.forward, ring_radius(cam, centre, SIZE))
        cx, cy, _ = cam.project(centre, SIZE)
        for p in pts:
            x, y, _ = cam.project(p, SIZE)
            assert abs(math.hypot(x - cx, y - cy) - RING_RADIUS_PX) < 1e-6
        assert pick_ring(cam, SIZE, centre, cx, cy) is None  # the centre is off every ring
        assert pick_ring(cam, SIZE, centre, cx + 2 * RING_RADIUS_PX, cy) is None


def test_edge_on_ring_gives_no_angle():
    cam = Camera(yaw=0.0, pitch=0.0, distance=2.0)
    centre = np.array(cam.target)
    side = AXES[int(np.argmin(np.abs(AXES @ cam.forward)))]  # a ring seen edge-on
    assert abs(float(side @ cam.forward)) < 1e-9
    assert ring_angle(cam, SIZE, centre, side, 480.0, 200.0) is None


@given(angles, angles)
def test_sweep_is_the_shorter_way_round_and_snaps_to_15_degrees(a, b):
    d = sweep(a, b)
    assert -math.pi - 1e-12 <= d <= math.pi + 1e-12
    assert abs(math.remainder(a + d - b, 2 * math.pi)) < 1e-9
    s = sweep(a, b, snap=True)
    assert abs(s / SNAP_RAD - round(s / SNAP_RAD)) < 1e-9 and abs(s - d) <= SNAP_RAD / 2 + 1e-9
