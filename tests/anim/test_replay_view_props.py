"""``armik replay --view`` draws the clip's props: the view follows the replay plan's time
(soft start, the clip, loops, the way home) and the commanded pose."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import armik
from armik.anim.replay import plan_replay
from armik.cli.replay import _ReplayView
from armik.model.clipfile import load_clip


class _Renderer:
    def __init__(self):
        self.calls = []

    def draw_model(self, links, poses, **kw):
        self.calls.append(([link.name for link in links], poses))


@pytest.fixture(scope="module")
def pick():
    model = armik.load_model("desk_arm")
    return model, load_clip("desk_arm_pick_place", model)


def test_the_view_maps_plan_time_to_clip_time(pick):
    model, clip = pick
    q0 = np.asarray(clip.keys[0].q) + 0.2  # the arm starts elsewhere: a soft start first
    plan = plan_replay(clip, q0, model.limits.velocity, loops=2, home=model.rest_pose())
    labels = [s.label for s in plan.segments]
    assert labels[0] == "soft start" and labels[-1] == "return home"
    view = _ReplayView(model, clip)
    assert view.clip_time() == clip.start  # nothing sent yet
    view.set_plan(plan)
    first = plan.segments[1]
    for plan_t, want in ((0.0, clip.start), (first.start + 2.5, clip.start + 2.5),
                         (plan.duration - 1e-3, clip.end)):
        view.plan_time = plan_t
        assert view.clip_time() == pytest.approx(want)
    second = next(s for s in plan.segments if s.label == "loop 2/2")
    view.plan_time = second.start + 4.0  # the second loop starts the clip again
    assert view.clip_time() == pytest.approx(clip.start + 4.0)


def test_the_view_draws_the_block_on_the_commanded_gripper(pick):
    model, clip = pick
    view = _ReplayView(model, clip)
    plan = plan_replay(clip, np.asarray(clip.keys[0].q), model.limits.velocity)
    view.set_plan(plan)
    q = np.asarray(clip.keys[6].q)  # 5.3 s: carried over the place
    session = SimpleNamespace(q=q, set_q=lambda *a, **k: None,
                              poses=lambda: model.forward(q))
    renderer = _Renderer()
    ctx = SimpleNamespace(session=session, renderer=renderer, quit_requested=False)
    view.set_pose(q)
    view.update(0.0, ctx)  # the first command: plan time 0
    view.update(5.3, ctx)  # the viewer's dt adds up
    assert view.plan_time == pytest.approx(5.3)
    view.draw_scene(ctx)
    (names, poses), = renderer.calls
    assert names == ["prop:block"]
    T_link5 = model.forward(q)["link5"]
    held = np.linalg.inv(T_link5) @ poses["prop:block"]
    # the block hangs at the gripper tip, 10 cm along link5 (which points down)
    assert 0.08 < held[0, 3] < 0.13 and abs(held[1, 3]) < 0.01 and abs(held[2, 3]) < 0.01
    without = _ReplayView(model, None)
    without.draw_scene(ctx)
    assert len(renderer.calls) == 1  # a clip without props draws nothing
