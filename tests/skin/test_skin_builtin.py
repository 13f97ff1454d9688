"""Skins generated from model geometry: closed parts, sane weights, bending with the joints."""

from __future__ import annotations

import numpy as np
import pytest

from armik.skin.blend import SkinMethod
from armik.skin.bones import bone_segments
from armik.skin.builtin import generate_skin
from armik.skin.mesh import enclosed_volume

from .fake_model import SpecModel, hand_spec


@pytest.fixture(scope="module")
def hand():
    return SpecModel(hand_spec())


@pytest.fixture(scope="module")
def hand_skin(hand):
    return generate_skin(hand)


def test_bone_segments_run_joint_to_joint(hand):
    names, a, b = bone_segments(hand, hand.forward(hand.rest_pose()))
    i = names.index("f0_1")
    np.testing.assert_allclose(a[i], [-0.03, 0, 0.09])
    np.testing.assert_allclose(b[i], [-0.03, 0, 0.135])
    tip = names.index("f0_3")  # leaf: along its capsule, shortened by the radius
    np.testing.assert_allclose(b[tip, 2], 0.09 + 0.045 + 0.028 + 0.011 + 0.008, atol=1e-12)
    palm = names.index("palm")  # box: along its longest side (z)
    np.testing.assert_allclose(a[palm, :2], 0.0, atol=1e-12)
    assert a[palm, 2] < 0.045 < b[palm, 2]


def test_generated_hand_skin_is_weighted_and_reproduces_itself_at_rest(hand, hand_skin):
    s = hand_skin
    assert s.bones == hand.link_names
    assert 2000 < s.n_vertices < 20000
    assert np.all(s.influences.weights >= 0.0)
    np.testing.assert_allclose(s.influences.weights.sum(axis=1), 1.0, atol=1e-12)
    P, _ = s.deform(hand.forward_array(hand.rest_pose()))
    np.testing.assert_allclose(P, s.vertices, atol=1e-12)
    assert enclosed_volume(s.vertices, s.faces) > 0.0


def test_each_finger_skin_follows_only_its_own_finger_and_the_palm(hand, hand_skin):
    s = hand_skin
    dom = np.array(s.bones)[s.influences.dominant]
    on_f1 = np.char.startswith(dom, "f1_") & (s.vertices[:, 2] > 0.1)  # above the palm
    used = {s.bones[i] for i in np.unique(s.influences.indices[on_f1][
        s.influences.weights[on_f1] > 0])}
    assert used <= {"palm", "f1_1", "f1_2", "f1_3"}
    # fingertip vertices follow the distal link almost rigidly
    tip = (s.vertices[:, 2] > 0.185) & (np.abs(s.vertices[:, 0] + 0.01) < 0.009)
    assert np.sum(tip) > 10
    assert np.all(dom[tip] == "f1_3") and np.all(s.influences.weights[tip, 0] > 0.95)


def test_curling_a_finger_moves_its_skin_with_the_bones(hand, hand_skin):
    s = hand_skin
    q = hand.rest_pose()
    q[[3, 4, 5]] = 1.2  # curl finger 1
    T = hand.forward_array(q)
    P, _N = s.deform(T)
    dom = s.influences.dominant
    w0 = s.influences.weights[:, 0]
    for b in ("f1_3", "palm"):
        k = s.bones.index(b)
        sel = (w0 > 0.99) & (dom == k)
        assert sel.sum() > 20
        M = T[k] @ np.linalg.inv(s.bind_pose[k])
        err = np.linalg.norm(P[sel] - (s.vertices[sel] @ M[:3, :3].T + M[:3, 3]), axis=1)
        # off by at most the other links' share (< 1 %) of their motion relative to it
        assert err.max() < 0.01 * 0.2, b
    moved = np.linalg.norm(P - s.vertices, axis=1)
    assert moved[dom == s.bones.index("f1_3")].min() > 0.02
    assert moved[dom == s.bones.index("f2_3")].max() < 1e-12


@pytest.fixture(scope="module", params=["hand", "humanoid"])
def builtin(request):
    import armik
    from armik.skin.builtin import builtin_skin

    model = armik.load_model(request.param)
    return model, builtin_skin(model)


def _random_q(model, seed):
    """Uniform within the limits; an unbounded entry (the humanoid's floating root turns
    freely) within [-pi, pi]: the skin must follow the root wherever it is turned."""
    rng = np.random.default_rng(seed)
    lo, hi = model.limits.sampling_bounds()
    return lo + rng.random(model.dof) * (hi - lo)


def test_builtin_skins_are_valid_and_rest_exactly(builtin):
    model, skin = builtin
    assert skin.bones == model.link_names
    assert 2000 < skin.n_vertices < 15000  # cheap enough to skin every frame
    assert np.all(skin.influences.weights >= 0.0)
    np.testing.assert_allclose(skin.influences.weights.sum(axis=1), 1.0, atol=1e-12)
    P, N = skin.deform(model.forward_array(model.rest_pose()))
    np.testing.assert_allclose(P, skin.vertices, atol=1e-12)
    np.testing.assert_allclose(N, skin.normals, atol=1e-12)
    assert skin.method is (SkinMethod.DUAL_QUATERNION if model.name == "humanoid"
                           else SkinMethod.LINEAR)


def test_builtin_skins_stay_on_their_links_in_random_poses(builtin):
    model, skin = builtin
    dom = skin.influences.dominant
    rigid = skin.influences.weights[:, 0] > 0.99
    extent = float(np.ptp(skin.vertices, axis=0).max())
    for seed in range(5):
        q = _random_q(model, seed)
        T = model.forward_array(q)
        P, N = skin.deform(T)
        assert np.all(np.isfinite(P)) and np.all(np.isfinite(N))
        # vertices owned (> 99 %) by one link ride on it: off by at most 1 % of the
        # relative motion of the other links, itself below twice the model's extent
        M = T @ np.linalg.inv(skin.bind_pose)
        expected = np.einsum("vij,vj->vi", M[dom[rigid], :3, :3], skin.vertices[rigid])
        expected += M[dom[rigid], :3, 3]
        err = np.linalg.norm(P[rigid] - expected, axis=1)
        assert err.max() <= 1e-2 * 2.0 * extent
        # and the skin does not fly apart: every vertex stays near some bone of its pose
        assert np.linalg.norm(P - P.mean(axis=0), axis=1).max() < 1.5 * extent
    assert rigid.mean() > 0.2


def test_builtin_hand_fingers_follow_only_their_finger_and_the_palm():
    import armik
    from armik.skin.builtin import builtin_skin

    hand = armik.load_model("hand")
    skin = builtin_skin(hand)
    bones = np.array(skin.bones)
    inf = skin.influences
    dom = bones[inf.dominant]
    for f in ("thumb", "index", "middle", "ring", "pinky"):
        mine = np.char.startswith(dom, f + "_")
        assert mine.sum() > 100
        used = set(bones[np.unique(inf.indices[mine][inf.weights[mine] > 0])])
        assert used <= {f"{f}_1", f"{f}_2", f"{f}_3", f"{f}_tip", "palm"}, (f, used)


def test_humanoid_skin_follows_its_floating_root_rigidly():
    """Moving only the floating root (pelvis 0.3 m forward, 0.2 m right, 0.1 m up, turned 90
    deg about z) moves every skin vertex by that same rigid motion about the pelvis centre."""
    import armik
    from armik.skin.builtin import builtin_skin

    model = armik.load_model("humanoid")
    skin = builtin_skin(model)
    q = model.rest_pose()
    q[model.joint_slice("pelvis")] = (0.3, -0.2, 0.1, 0.0, 0.0, np.pi / 2)
    P, N = skin.deform(model.forward_array(q))
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    centre = np.array([0.0, 0.0, 0.98])
    want = (skin.vertices - centre) @ turn.T + centre + (0.3, -0.2, 0.1)
    np.testing.assert_allclose(P, want, atol=1e-9)
    np.testing.assert_allclose(N, skin.normals @ turn.T, atol=1e-9)


def test_builtin_humanoid_skin_keeps_the_colours_of_its_face_and_hair():
    """Vertex colours come from the primitive a vertex lies on, not only the link's largest
    one: the top of the head is hair-coloured, the eyes' pupils are dark, the face is skin."""
    import armik
    from armik.skin.builtin import builtin_skin, vertex_colors

    model = armik.load_model("humanoid")
    skin = builtin_skin(model)
    colors = vertex_colors(model, skin)
    head = next(link for link in model.links if link.name == "head")
    by_color = {tuple(round(c, 3) for c in g.color[:3]): g for g in head.geometry}
    hair = np.array([0.3, 0.2, 0.13])
    assert tuple(hair) in by_color
    top = int(np.argmax(skin.vertices[:, 2]))  # the highest point of the body: the crown
    np.testing.assert_allclose(colors[top, :3], hair, atol=0.02)
    front = int(np.argmax(np.where(skin.vertices[:, 2] > 1.6, skin.vertices[:, 0], -np.inf)))
    # the foremost point of the head is the nose, coloured like the nose, not like hair
    nose = next(g for g in head.geometry if g.shape.value == "ellipsoid" and g.xyz[0] > 0.1)
    np.testing.assert_allclose(colors[front, :3], nose.color[:3], atol=0.02)
    dark = (colors[:, :3].max(axis=1) < 0.2) & (skin.vertices[:, 2] > 1.7)
    assert dark.sum() >= 8  # two pupils
    assert np.all((colors >= -1e-9) & (colors <= 1.0 + 1e-9))  # weights sum to 1 (1e-12)
    np.testing.assert_allclose(colors[:, 3], 1.0)


def test_tessellation_follows_the_size_of_each_part():
    """A full figure's eyes and fingers are not hundreds of sub-pixel triangles (llvmpipe pays
    per triangle): at the default view of the humanoid most triangles cover over a pixel,
    while its largest parts keep the full 16 / 24 vertices around."""
    import armik
    from armik.skin import builtin as b
    from armik.viewer.offscreen import default_camera

    assert b._around_for(0.06, 1.8, 16) == 16  # a leg of a 1.8 m figure: full
    assert b._around_for(0.0095, 1.8, 16) == b._MIN_AROUND  # its finger: the least
    assert b._around_for(0.01, 0.3, 16) == 16  # the same finger on a hand model: full
    assert b._around_for(0.02, 0.0, 16) == 16  # no size: full
    assert all(b._around_for(r, 1.0, 16) % 2 == 0 for r in np.linspace(0.001, 0.05, 40))
    model = armik.load_model("humanoid")
    skin = b.builtin_skin(model)
    size = (960, 540)
    cam = default_camera(model, size)
    P = np.array([cam.project(p, size)[:2] for p in skin.vertices])
    e1 = P[skin.faces[:, 1]] - P[skin.faces[:, 0]]
    e2 = P[skin.faces[:, 2]] - P[skin.faces[:, 0]]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])  # [px^2]
    assert np.median(area) > 1.5  # it was 0.32 px^2 with 16 around everywhere
    assert np.mean(area < 1.0) < 0.4  # and 61 % of the triangles covered under a pixel
    assert len(skin.faces) < 18000  # (25184 then)
