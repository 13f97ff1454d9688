"""Camera maths: projection and pick rays are inverse, GL matrices agree, framing, gestures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armik.viewer.camera import Camera

SIZE = (960, 540)
finite = st.floats(-2.0, 2.0, allow_nan=False)
point3 = st.tuples(finite, finite, finite).map(np.array)

cameras = st.builds(
    Camera,
    target=st.tuples(finite, finite, finite),
    distance=st.floats(0.2, 20.0),
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.4, 1.4),
    fov_y=st.floats(math.radians(20), math.radians(90)),
    shift_x=st.floats(-0.5, 0.5),
)
pixels = st.tuples(st.floats(0.0, SIZE[0]), st.floats(0.0, SIZE[1]))


def _distance_to_ray(p, ray):
    v = p - ray.origin
    return float(np.linalg.norm(v - (v @ ray.direction) * ray.direction))


@settings(max_examples=150, deadline=None)
@given(cameras, point3)
def test_projected_point_unprojects_onto_its_ray(cam, p):
    x, y, depth = cam.project(p, SIZE)
    if depth < cam.near:  # behind the camera: not visible, no pixel
        assert depth < cam.near
        return
    ray = cam.pick_ray(x, y, SIZE)
    assert abs(np.linalg.norm(ray.direction) - 1.0) < 1e-12
    assert np.allclose(ray.origin, cam.eye)
    assert _distance_to_ray(p, ray) < 1e-9 * max(1.0, depth)
    assert (p - ray.origin) @ ray.direction > 0.0


@settings(max_examples=150, deadline=None)
@given(cameras, pixels, st.floats(0.1, 30.0))
def test_pick_ray_points_project_back_to_the_pixel(cam, px, t):
    ray = cam.pick_ray(px[0], px[1], SIZE)
    x, y, depth = cam.project(ray.at(t), SIZE)
    assert depth > 0.0
    assert abs(x - px[0]) < 1e-6 and abs(y - px[1]) < 1e-6


@settings(max_examples=100, deadline=None)
@given(cameras, point3)
def test_gl_matrices_agree_with_project(cam, p):
    """What OpenGL draws (P V p -> NDC -> window pixels) lands where project() says."""
    x, y, depth = cam.project(p, SIZE)
    if depth < cam.near:
        return
    clip = cam.projection_matrix(SIZE[0] / SIZE[1]) @ cam.view_matrix() @ np.append(p, 1.0)
    ndc = clip[:3] / clip[3]
    gl_x = (ndc[0] + 1.0) * SIZE[0] / 2.0
    gl_y = (1.0 - ndc[1]) * SIZE[1] / 2.0  # GL rows count from the bottom
    assert abs(gl_x - x) < 1e-6 and abs(gl_y - y) < 1e-6
    assert -1.0 <= ndc[2] <= 1.0 or depth > cam.far


def test_view_matrix_puts_target_straight_ahead():
    cam = Camera(target=(0.5, -0.2, 0.3), distance=3.0, yaw=0.4, pitch=0.3)
    e = cam.view_matrix() @ np.append(cam.target_array, 1.0)
    assert np.allclose(e[:3], [0.0, 0.0, -3.0])
    R = cam.view_matrix()[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3))
    assert np.isclose(np.linalg.det(R), 1.0)


@settings(max_examples=100, deadline=None)
@given(cameras, st.lists(point3, min_size=1, max_size=12))
def test_frame_puts_every_point_in_view(cam, pts):
    framed = cam.frame(np.array(pts), aspect=SIZE[0] / SIZE[1])
    for p in pts:
        x, y, depth = framed.project(p, SIZE)
        assert depth > framed.near
        # lens shift moves the picture by up to half a viewport; allow for it
        slack = abs(framed.shift_x) * SIZE[0] / 2.0 + 1e-6
        assert -slack <= x <= SIZE[0] + slack and 0.0 <= y <= SIZE[1]


@settings(max_examples=100, deadline=None)
@given(cameras, st.floats(-3, 3), st.floats(-3, 3))
def test_orbit_keeps_target_and_distance(cam, dyaw, dpitch):
    o = cam.orbit(dyaw, dpitch)
    assert o.target == cam.target and o.distance == cam.distance
    assert abs(np.linalg.norm(o.eye - o.target_array) - cam.distance) < 1e-9
    assert abs(o.pitch) <= math.radians(89.0) + 1e-12


@settings(max_examples=100, deadline=None)
@given(cameras, st.floats(-300, 300), st.floats(-300, 300))
def test_pan_moves_target_in_the_view_plane_with_the_cursor(cam, dx, dy):
    p = cam.pan(dx, dy, SIZE)
    delta = p.target_array - cam.target_array
    assert abs(delta @ cam.forward) < 1e-9
    # a point at the target's depth stays under the cursor: it moves by (dx, dy) pixels
    x0, y0, _ = cam.project(cam.target_array, SIZE)
    x1, y1, _ = p.project(cam.target_array, SIZE)
    assert abs((x1 - x0) - dx) < 1e-6 * max(1, abs(dx)) + 1e-6
    assert abs((y1 - y0) - dy) < 1e-6 * max(1, abs(dy)) + 1e-6


def test_zoom_moves_closer_and_back():
    cam = Camera(distance=2.0)
    assert cam.zoom(1).distance == 2.0 * 0.85
    assert cam.zoom(-1).distance > 2.0
    assert math.isclose(cam.zoom(3).zoom(-3).distance, 2.0)


@given(
    yaw=st.floats(-3.1, 3.1),
    pitch=st.floats(-1.5, 1.5),
    distance=st.floats(0.05, 50.0),
    tz=st.floats(-5.0, 5.0),
    floor=st.floats(-1.0, 1.0),
    margin=st.floats(0.0, 0.1),
)
def test_above_keeps_the_eye_over_the_floor(yaw, pitch, distance, tz, floor, margin):
    cam = Camera(target=(0.2, -0.1, tz), distance=distance, yaw=yaw, pitch=pitch)
    kept = cam.above(floor, margin)
    assert kept.eye[2] >= floor + margin - 1e-9
    assert abs(kept.pitch) <= math.radians(89.0) + 1e-12
    assert kept.distance == cam.distance and kept.yaw == cam.yaw
    if cam.eye[2] >= floor + margin:
        assert kept is cam  # nothing to do: the very same camera
    elif tz + distance * math.sin(math.radians(89.0)) >= floor + margin:
        assert kept.target == cam.target  # only the pitch rose, and only as far as needed
        assert kept.pitch >= cam.pitch
        assert kept.eye[2] == pytest.approx(floor + margin, abs=1e-9)
    else:
        assert kept.target[2] > cam.target[2]  # the target panned too far down is lifted


def test_orbit_down_stops_at_the_floor():
    cam = Camera(target=(0.0, 0.0, 0.3), distance=2.0, pitch=0.3)
    for _ in range(40):  # drag the mouse down a long way
        cam = cam.orbit(0.0, -0.05).above(0.0, 0.01)
    assert cam.eye[2] == pytest.approx(0.01, abs=1e-9)
    assert math.degrees(cam.pitch) == pytest.approx(math.degrees(math.asin(-0.29 / 2.0)))
