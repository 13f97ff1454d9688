"""The skin extension drawn for real on SDL's offscreen driver (EGL), and its picking."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from armik.skin.builtin import generate_skin
from armik.viewer.camera import Camera
from armik.viewer.extension import ViewerContext, ViewerExtension
from armik.viewer.input import Action
from armik.viewer.offscreen import OffscreenRenderer, default_camera
from armik.viewer.scene import SceneOptions, draw_scene
from armik.viewer.skin_view import SKIN_COLOR, SkinDisplay, SkinExtension

from .conftest import skin_mask
from .fake_model import SpecModel, hand_spec

SIZE = (480, 360)


@pytest.fixture(scope="module")
def hand():
    return SpecModel(hand_spec())


@pytest.fixture(scope="module")
def offscreen():
    with OffscreenRenderer(SIZE) as r:
        yield r


def _ctx(model, q, camera=None):
    q = np.asarray(q, dtype=float)
    session = SimpleNamespace(model=model, q=q, poses=lambda: model.forward(q))
    return ViewerContext(session=session, camera=camera or default_camera(model, SIZE),
                         frame_size=SIZE)


def _frame(r, ext, ctx):
    """One frame as the app draws it: the scene (model shown or not), then the extension."""
    ext.update(0.016, ctx)
    draw_scene(r.renderer, ctx.session.model, ctx.session.q, ctx.camera, SIZE,
               floor=r.floor_for(ctx.session.model),
               options=SceneOptions(show_model=ctx.show_model, shadow=False, grid=False))
    ext.draw_scene(ctx)
    pixels = r.renderer.read_pixels()
    import pygame

    pygame.display.flip()
    return pixels


def _is_skin(px):
    return bool(skin_mask(px))


def _fingertips(model, q):
    poses = model.forward(q)
    return [poses[f"f{f}_3"][:3, :3] @ [0, 0, 0.015] + poses[f"f{f}_3"][:3, 3]
            for f in range(4)]


def test_extension_satisfies_the_protocol_and_cycles_with_v(hand):
    ext = SkinExtension(make_skin=generate_skin)
    assert isinstance(ext, ViewerExtension)
    ctx = _ctx(hand, hand.rest_pose())
    seen = []
    for _ in range(3):
        assert ext.on_action(Action.CYCLE_SKIN, ctx) is True
        seen.append((ext.display, ctx.show_model))
    assert seen == [(SkinDisplay.BOTH, False), (SkinDisplay.SKELETON, True),
                    (SkinDisplay.SKIN, False)]
    assert ext.on_action(Action.TOGGLE_MODE, ctx) is False
    assert ext.help_lines() == [("V", "cycle skin / skin + skeleton (x-ray) / skeleton")]
    assert ext.hud_lines(ctx)[0].startswith("skin: skin, linear, ")


def test_render_shows_skin_pixels_where_the_fingers_are(hand, offscreen):
    q = hand.rest_pose()
    q[[0, 1, 2]] = 0.5  # bend the first finger a little
    ext = SkinExtension(make_skin=generate_skin, color=SKIN_COLOR)  # grey model, skin colour
    ctx = _ctx(hand, q)
    skin_px = _frame(offscreen, ext, ctx)
    ext.display = SkinDisplay.SKELETON
    bone_px = _frame(offscreen, ext, ctx)
    hits = 0
    for p in _fingertips(hand, q):
        x, y, depth = ctx.camera.project(p, SIZE)
        assert depth > 0 and 0 <= x < SIZE[0] and 0 <= y < SIZE[1]
        hits += _is_skin(skin_px[int(y), int(x)])
        assert not _is_skin(bone_px[int(y), int(x)])  # grey primitives there instead
    assert hits == 4
    # the skin covers about as much of the image as the primitives, not the whole frame
    n_skin = int(skin_mask(skin_px.reshape(-1, 3)[::7]).sum())
    assert 200 < n_skin < 0.5 * SIZE[0] * SIZE[1] / 7
    # and it follows the pose: with the finger curled hard the old tip pixel is background
    tip_x, tip_y, _ = ctx.camera.project(_fingertips(hand, q)[0], SIZE)
    q2 = q.copy()
    q2[[0, 1, 2]] = 1.5
    ext.display = SkinDisplay.SKIN
    curled = _frame(offscreen, ext, _ctx(hand, q2, ctx.camera))
    assert not _is_skin(curled[int(tip_y), int(tip_x)])


FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def test_render_of_the_builtin_hand_shows_skin_where_the_fingers_are(offscreen):
    import armik

    hand = armik.load_model("hand")
    q = hand.rest_pose()
    for f in ("index", "middle"):
        q[hand.joint_slice(f"{f}_pip")] = 0.6  # a slight curl
    ext = SkinExtension()  # the default: the hand's built-in skin
    poses = hand.forward(q)
    tips = [poses[f"{f}_tip"][:3, 3] for f in FINGERS]
    bases = [poses[f"{f}_2"][:3, 3] for f in FINGERS]
    cam = Camera(yaw=-0.9, pitch=0.7).frame(np.array([*tips, poses["palm"][:3, 3]]),
                                            aspect=SIZE[0] / SIZE[1], margin=1.4)
    ctx = _ctx(hand, q, cam)
    skin_px = _frame(offscreen, ext, ctx)
    ext.display = SkinDisplay.SKELETON
    bone_px = _frame(offscreen, ext, ctx)
    for p in tips + bases:
        x, y, depth = cam.project(p, SIZE)
        assert depth > 0 and 0 <= x < SIZE[0] and 0 <= y < SIZE[1]
        assert _is_skin(skin_px[int(y), int(x)]), (p, skin_px[int(y), int(x)])
    # the skeleton view differs (primitives, not the skin) and the skin covers no more than
    # a fraction of the frame
    assert np.abs(skin_px.astype(int) - bone_px.astype(int)).max(axis=2).mean() > 1.0
    covered = float(skin_mask(skin_px.reshape(-1, 3)[::5]).mean())
    assert 0.05 < covered < 0.6


def test_picking_the_skin_pins_to_the_link_weighted_most(hand, offscreen):
    q = hand.rest_pose()
    q[[6, 7, 8]] = 0.6
    cam = Camera().frame(np.array(_fingertips(hand, q)), aspect=SIZE[0] / SIZE[1])
    ext = SkinExtension(make_skin=generate_skin)
    ctx = _ctx(hand, q, cam)
    tip = _fingertips(hand, q)[2]
    x, y, _ = cam.project(tip, SIZE)
    ray = cam.pick_ray(x, y, SIZE)
    hit = ext.pick(ray, ctx)
    assert hit is not None and hit.link == "f2_3"
    T = hand.forward(q)["f2_3"]
    np.testing.assert_allclose(T[:3, :3] @ hit.point_link + T[:3, 3], hit.point_world,
                               atol=1e-12)
    # the hit is on the skin surface: about one finger radius from the bone axis
    assert 0.006 < np.linalg.norm(hit.point_link[:2]) < 0.0095
    ext.display = SkinDisplay.SKELETON
    assert ext.pick(ray, ctx) is None


def test_model_without_geometry_has_no_skin(offscreen):
    from armik.core.spec import JointKind, JointSpec, LinkSpec, ModelSpec

    bare = SpecModel(ModelSpec("bare", (LinkSpec("a"), LinkSpec("b")),
                               (JointSpec("j", JointKind.REVOLUTE, "a", "b",
                                          lower=(-1.0,), upper=(1.0,)),)))
    with pytest.raises(ValueError, match="no geometry"):
        generate_skin(bare)
    ext = SkinExtension(make_skin=generate_skin)
    ctx = _ctx(bare, bare.rest_pose(), Camera())
    ext.update(0.0, ctx)
    assert ctx.show_model is True and ext.hud_lines(ctx) == []
    ext.draw_scene(ctx)  # draws nothing, raises nothing


def test_by_default_only_the_hand_and_humanoid_wear_a_skin():
    import dataclasses

    import armik

    ext = SkinExtension()
    arm = armik.load_model("desk_arm")
    assert ext.mesh_for(arm) is None
    ctx = _ctx(arm, arm.rest_pose(), Camera())
    ext.update(0.0, ctx)
    assert ctx.show_model is True
    named_hand = SpecModel(dataclasses.replace(hand_spec(), name="hand"))
    mesh = ext.mesh_for(named_hand)
    assert mesh is not None and mesh.skin.bones == named_hand.link_names


def test_skin_extension_with_a_user_mesh_for_a_model(tmp_path):
    import armik
    from armik.errors import ConfigError
    from armik.skin.files import write_obj
    from armik.viewer.skin_view import skin_extension

    arm = armik.load_model("desk_arm")
    s = generate_skin(arm)
    write_obj(tmp_path / "arm.obj", s.vertices, s.faces)
    ext = skin_extension(arm, str(tmp_path / "arm.obj"))
    mesh = ext.mesh_for(arm)
    assert mesh is not None and mesh.skin.n_vertices == s.n_vertices  # automatic weights
    assert ext.mesh_for(armik.load_model("planar3")) is None
    with pytest.raises(ConfigError, match=r"nope\.obj: cannot read mesh"):
        skin_extension(arm, str(tmp_path / "nope.obj"))


@pytest.mark.parametrize("name", ["hand", "humanoid"])
def test_the_three_v_modes_look_clearly_different(offscreen, name):
    """V's three looks differ over a large part of the figure, not in a few pixels: the
    opaque skin; the x-ray (a translucent shell, no primitives under it to z-fight with, and
    a stick skeleton on top); the primitives with the sticks (no skin)."""
    import armik

    model = armik.load_model(name)
    q = model.rest_pose()
    images = {}
    for display in SkinDisplay:
        ext = SkinExtension(display=display)
        ctx = _ctx(model, q)
        ctx.renderer = offscreen.renderer
        images[display] = _frame(offscreen, ext, ctx).astype(int)
        assert ctx.show_model is (display is SkinDisplay.SKELETON)
    bg = images[SkinDisplay.SKIN][0, 0]
    figure = np.zeros(images[SkinDisplay.SKIN].shape[:2], dtype=bool)
    for img in images.values():
        figure |= np.abs(img - bg).max(axis=2) > 12
    area = int(figure.sum())
    assert area > 2000
    modes = list(SkinDisplay)
    for i, a in enumerate(modes):
        for b in modes[i + 1:]:
            changed = np.abs(images[a] - images[b]).max(axis=2) > 40
            assert changed.sum() > 0.15 * area, (a, b, int(changed.sum()), area)
    # the stick skeleton (near-white bones) shows in the x-ray and the skeleton, never on
    # the opaque skin
    white = {d: int((img.min(axis=2) > 225).sum()) for d, img in images.items()}
    assert white[SkinDisplay.SKIN] == 0
    assert white[SkinDisplay.BOTH] > 100 and white[SkinDisplay.SKELETON] > 100
