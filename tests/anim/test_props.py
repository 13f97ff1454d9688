"""Props: attached, a prop keeps its pose relative to the link; released, it stays put."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armik.anim.props import Prop, PropEvent, PropShape, prop_track, prop_tracks
from armik.core.so3 import exp_so3
from armik.errors import ConfigError


def _T(phi, p):
    T = np.eye(4)
    T[:3, :3] = exp_so3(phi)
    T[:3, 3] = p
    return T


def _moving_link(seed: int):
    """Link poses as a smooth function of time: a random rotation and translation path."""
    rng = np.random.default_rng(seed)
    a, b, c, d = (rng.normal(size=3) for _ in range(4))

    def poses_at(t: float) -> dict[str, np.ndarray]:
        return {"hand": _T(a * math.sin(t) + b * t * 0.3, c * math.cos(t) + d * t * 0.1),
                "other": _T(b * 0.5 * t, a * 0.2 + c * t * 0.05)}

    return poses_at


vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), xyz=vectors, rpy=vectors,
       t_attach=st.floats(0.1, 2.0), hold=st.floats(0.05, 2.0),
       ts=st.lists(st.floats(0.0, 6.0), min_size=1, max_size=8))
def test_attached_props_ride_on_the_link_and_stay_where_released(seed, xyz, rpy, t_attach,
                                                                  hold, ts):
    poses_at = _moving_link(seed)
    t_detach = t_attach + hold
    prop = Prop("p", PropShape.BOX, (0.1, 0.2, 0.3), xyz=tuple(xyz), rpy=tuple(rpy),
                events=(PropEvent(t_attach, "hand"), PropEvent(t_detach)))
    track = prop_track(prop, poses_at)
    start = prop.T_world_start
    # when it is picked up it does not jump: the pose just before and at the attach agree
    np.testing.assert_allclose(track.pose(t_attach, poses_at(t_attach)), start, atol=1e-9)
    T_rel = np.linalg.inv(poses_at(t_attach)["hand"]) @ start
    released = poses_at(t_detach)["hand"] @ T_rel
    for t in ts:
        T = track.pose(t, poses_at(t))
        np.testing.assert_allclose(T[3], [0, 0, 0, 1])
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
        if t < t_attach:
            np.testing.assert_allclose(T, start, atol=1e-12)  # free before: where it was put
        elif t < t_detach:
            np.testing.assert_allclose(np.linalg.inv(poses_at(t)["hand"]) @ T, T_rel,
                                       atol=1e-9)  # held: fixed relative to the hand
        else:
            np.testing.assert_allclose(T, released, atol=1e-9)  # released: it stays


def test_a_prop_handed_from_one_link_to_another_keeps_its_world_pose_at_the_handover():
    poses_at = _moving_link(3)
    prop = Prop("p", PropShape.SPHERE, (0.05,), xyz=(0.3, 0.0, 0.1),
                events=(PropEvent(1.0, "hand"), PropEvent(2.0, "other")))
    track = prop_track(prop, poses_at)
    before = poses_at(2.0)["hand"] @ track.segments[1].T
    np.testing.assert_allclose(track.pose(2.0, poses_at(2.0)), before, atol=1e-9)
    at4 = poses_at(4.0)
    T_rel = np.linalg.inv(poses_at(2.0)["other"]) @ before
    np.testing.assert_allclose(track.pose(4.0, at4), at4["other"] @ T_rel, atol=1e-9)
    # the hand moved on between 2 s and 4 s; the prop followed the other link, not the hand
    assert np.linalg.norm(track.pose(4.0, at4)[:3, 3]
                          - (at4["hand"] @ track.segments[1].T)[:3, 3]) > 1e-3


def test_tracks_ask_for_the_link_poses_once_per_event_time():
    asked = []

    def poses_at(t):
        asked.append(t)
        return {"hand": np.eye(4)}

    props = tuple(Prop(f"p{k}", PropShape.BOX, (0.1, 0.1, 0.1),
                       events=(PropEvent(1.0, "hand"), PropEvent(2.0))) for k in range(3))
    assert len(prop_tracks(props, poses_at)) == 3
    assert sorted(asked) == [1.0, 2.0]


@pytest.mark.parametrize("kw,message", [
    (dict(shape=PropShape.CYLINDER, size=(0.1,)), r"a cylinder needs 2 size numbers, got 1"),
    (dict(size=(0.1, 0.0, 0.1)), r"sizes must be positive"),
    (dict(events=(PropEvent(1.0),)), r"detaches at t = 1 s a prop that is not attached"),
    (dict(events=(PropEvent(1.0, "a"), PropEvent(1.0))), r"time 1 s is not after"),
    (dict(events=(PropEvent(math.nan, "a"),)), r"time nan s is not after"),
])
def test_bad_props_are_refused(kw, message):
    args = dict(name="p", shape=PropShape.BOX, size=(0.1, 0.1, 0.1)) | kw
    with pytest.raises(ConfigError, match=message):
        Prop(**args)
