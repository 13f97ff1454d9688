"""Default framing: every built-in model, at rest and across its joint range, is drawn inside
the free part of a 960x540 window (left of the panel, clear of the HUD box, above the message
band or the timeline)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.viewer.app import MESSAGE_ROOM, hud_box
from armik.viewer.camera import Camera
from armik.viewer.panel import PANEL_WIDTH
from armik.viewer.views import (
    FreeArea,
    Layout,
    boxes_clear,
    default_view,
    frame_in,
    primitive_boxes,
    sample_poses,
    screen_boxes,
)

SIZE = (960, 540)
PANEL = PANEL_WIDTH + 16
#: `armik view` (HUD of 4 lines, the timeline keeps 160 px) and `armik demo` (6 HUD lines)
LAYOUTS = {
    "view": Layout(PANEL, hud_box(["x" * 60] * 4), 160.0),
    "demo": Layout(PANEL, hud_box(["x" * 60] * 6), 160.0),
    "bare": Layout(PANEL, hud_box(["x" * 45] * 3), MESSAGE_ROOM),
}
MODELS = armik.model.builtin_names()


def _floor(model) -> float:
    return min(0.0, float(primitive_boxes(model, model.rest_pose())[..., 2].min()))


def _rects(cam, model, q):
    return screen_boxes(cam, primitive_boxes(model, q), SIZE)


@pytest.mark.parametrize("layout_name", sorted(LAYOUTS))
@pytest.mark.parametrize("name", MODELS)
def test_the_whole_model_is_in_the_free_area_at_rest_and_across_its_range(name, layout_name):
    model = armik.load_model(name)
    layout = LAYOUTS[layout_name]
    cam, area = default_view(model, SIZE, layout)
    hud = layout.hud_area()
    # the area is left of the panel and above the bottom band
    assert area.right <= SIZE[0] - PANEL and area.bottom <= SIZE[1] - layout.bottom
    assert area.left >= 0 and area.top >= 0
    rest = _rects(cam, model, model.rest_pose())
    assert boxes_clear(rest, area, (hud,))
    # not a speck: the rest pose spans a good part of the area one way or the other
    span_x = rest[:, 2].max() - rest[:, 0].min()
    span_y = rest[:, 3].max() - rest[:, 1].min()
    assert max(span_x, span_y) > 0.3 * min(area.width, area.height), (span_x, span_y)
    # the poses the view was framed on (the model across its joint range) ...
    floor = _floor(model)
    for q in sample_poses(model, 48)[1:]:
        boxes = primitive_boxes(model, q)
        if boxes[..., 2].min() < floor - 1e-9:
            continue  # through the floor: not a pose an arm on a table takes
        assert boxes_clear(screen_boxes(cam, boxes, SIZE), area, (hud,))


@pytest.mark.parametrize("name", MODELS)
def test_fresh_poses_across_the_range_stay_in_view(name):
    """Poses the framing never saw: all but a few percent are wholly inside the free area,
    and every one is within 5% of the area's size of it."""
    model = armik.load_model(name)
    layout = LAYOUTS["view"]
    cam, area = default_view(model, SIZE, layout)
    slack = FreeArea(area.left - 0.05 * area.width, area.top - 0.05 * area.height,
                     area.right + 0.05 * area.width, area.bottom + 0.05 * area.height)
    floor, inside, total = _floor(model), 0, 0
    for q in sample_poses(model, 120, seed=12345)[1:]:
        boxes = primitive_boxes(model, q)
        if boxes[..., 2].min() < floor - 0.01:
            continue
        total += 1
        rects = screen_boxes(cam, boxes, SIZE)
        inside += boxes_clear(rects, area, (layout.hud_area(),))
        assert boxes_clear(rects, slack), q
    assert total >= 30 and inside >= 0.95 * total, (inside, total)


def test_sample_poses_are_within_the_limits_and_reproducible():
    model = armik.load_model("desk_arm")
    a, b = sample_poses(model, 10, seed=3), sample_poses(model, 10, seed=3)
    assert len(a) == 11 and np.array_equal(a[0], model.rest_pose())
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    lo, hi = model.limits.lower, model.limits.upper
    assert all(np.all(q >= lo) and np.all(q <= hi) for q in a)
    spread = np.ptp(np.array(a), axis=0)
    assert np.all(spread > 0.3 * (hi - lo))  # they do cover the range


def test_lens_shift_puts_the_target_in_the_middle_of_the_area():
    area = FreeArea(100.0, 80.0, 600.0, 380.0)
    pts = np.array([[0.3, -0.2, 0.1], [-0.1, 0.4, 0.5], [0.0, 0.0, 0.9]])
    cam, got = frame_in(Camera(), pts, SIZE, Layout(SIZE[0] - 600.0, (0.0, 0.0), SIZE[1] - 380.0))
    x, y, _ = cam.project(np.array(cam.target), SIZE)
    assert got.right == 600.0 and got.bottom == 380.0
    assert x == pytest.approx((got.left + got.right) / 2, abs=1e-6)
    assert y == pytest.approx((got.top + got.bottom) / 2, abs=1e-6)
    del area


@settings(max_examples=100, deadline=None)
@given(
    sx=st.floats(-0.8, 0.8),
    sy=st.floats(-0.8, 0.8),
    px=st.floats(5.0, 955.0),
    py=st.floats(5.0, 535.0),
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.2, 1.2),
)
def test_pick_ray_and_project_agree_with_a_vertical_lens_shift(sx, sy, px, py, yaw, pitch):
    cam = Camera(yaw=yaw, pitch=pitch, shift_x=sx, shift_y=sy)
    ray = cam.pick_ray(px, py, SIZE)
    x, y, depth = cam.project(ray.at(2.5), SIZE)
    assert depth > 0 and x == pytest.approx(px, abs=1e-6) and y == pytest.approx(py, abs=1e-6)
    # the GL projection matrix maps the point to the same pixel
    v = cam.view_matrix() @ np.append(ray.at(2.5), 1.0)
    clip = cam.projection_matrix(SIZE[0] / SIZE[1]) @ v
    ndc = clip[:2] / clip[3]
    assert (ndc[0] + 1) * SIZE[0] / 2 == pytest.approx(px, abs=1e-5)
    assert (1 - ndc[1]) * SIZE[1] / 2 == pytest.approx(py, abs=1e-5)


@pytest.mark.parametrize("name", MODELS)
def test_default_view_fills_at_least_half_of_the_free_area(name):
    """Issue 13 item 4: what the default view frames (the model at rest and across its joint
    range) spans at least half of the free area's width or height, and the rest pose itself
    is no speck (at least 20 % one way)."""
    model = armik.load_model(name)
    layout = LAYOUTS["view"]
    cam, area = default_view(model, SIZE, layout)
    framed = np.concatenate([primitive_boxes(model, q) for q in sample_poses(model, 48)])
    framed[..., 2] = np.maximum(framed[..., 2], _floor(model))  # as the framing clamps
    r = screen_boxes(cam, framed, SIZE)
    fill = max((r[:, 2].max() - r[:, 0].min()) / area.width,
               (r[:, 3].max() - r[:, 1].min()) / area.height)
    assert fill >= 0.5, fill
    rest = _rects(cam, model, model.rest_pose())
    fill_rest = max((rest[:, 2].max() - rest[:, 0].min()) / area.width,
                    (rest[:, 3].max() - rest[:, 1].min()) / area.height)
    assert fill_rest >= 0.2, fill_rest
