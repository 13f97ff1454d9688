"""The skin deformed in the vertex shader (armik.viewer.skin_gpu) against the CPU deform
(armik.skin.blend): the positions the GPU computes, read back by transform feedback, and the
pixels of both paths; the CPU deform runs only when a pick needs it."""

from __future__ import annotations

import ctypes
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import armik
from armik.skin.blend import SkinMethod
from armik.skin.builtin import builtin_skin, vertex_colors
from armik.viewer.extension import ViewerContext
from armik.viewer.offscreen import OffscreenRenderer, default_camera
from armik.viewer.scene import SceneOptions, draw_scene
from armik.viewer.skin_gpu import (
    INDEX_ATTRIB,
    WEIGHT_ATTRIB,
    bone_uniforms,
    gpu_bone_limit,
    skin_vertex_source,
)
from armik.viewer.skin_view import SkinExtension, SkinMesh

SIZE = (320, 240)
METHODS = (SkinMethod.LINEAR, SkinMethod.DUAL_QUATERNION)


@pytest.fixture(scope="module")
def offscreen():
    with OffscreenRenderer(SIZE) as r:
        yield r


@pytest.fixture(scope="module")
def humanoid():
    m = armik.load_model("humanoid")
    return m, builtin_skin(m)


def _random_q(model, rng, spread=0.8):
    q = np.asarray(model.rest_pose(), dtype=float).copy()
    for j in model.joints:
        sl = model.joint_slice(j.name)
        if j.kind.nq == 1:
            lo, hi = float(j.lower[0]), float(j.upper[0])
            mid = 0.5 * (lo + hi)
            q[sl] = mid + spread * 0.5 * (hi - lo) * rng.uniform(-1, 1)
    return q


def _bones(model, skin, q):
    poses = model.forward(q)
    return np.stack([poses[b] for b in skin.bones])


# ----------------------------------------------------------------------------- shader maths

_CAPTURE_FRAGMENT = "#version 130\nvoid main() { gl_FragColor = vec4(1.0); }\n"


def _gpu_positions(skin, method, T):
    """The world positions the skinning shader computes for every vertex, read back with
    transform feedback (identity modelview, so its eye space is the world)."""
    from OpenGL import GL

    from armik.viewer.shaders import _compile

    vs = _compile(GL.GL_VERTEX_SHADER, skin_vertex_source(method, len(skin.bones)), "capture")
    fs = _compile(GL.GL_FRAGMENT_SHADER, _CAPTURE_FRAGMENT, "capture")
    prog = GL.glCreateProgram()
    GL.glAttachShader(prog, vs)
    GL.glAttachShader(prog, fs)
    GL.glBindAttribLocation(prog, INDEX_ATTRIB, "a_index")
    GL.glBindAttribLocation(prog, WEIGHT_ATTRIB, "a_weight")
    names = (ctypes.c_char_p * 1)(b"v_pos")
    GL.glTransformFeedbackVaryings(prog, 1, ctypes.cast(names, ctypes.POINTER(
        ctypes.POINTER(GL.GLchar))), GL.GL_INTERLEAVED_ATTRIBS)
    GL.glLinkProgram(prog)
    assert GL.glGetProgramiv(prog, GL.GL_LINK_STATUS), GL.glGetProgramInfoLog(prog)
    V = skin.n_vertices
    out = int(GL.glGenBuffers(1))
    GL.glBindBuffer(GL.GL_TRANSFORM_FEEDBACK_BUFFER, out)
    GL.glBufferData(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 12 * V, None, GL.GL_STATIC_READ)
    GL.glBindBufferBase(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0, out)
    GL.glUseProgram(prog)
    M = skin.skinning_matrices(T)
    rows = bone_uniforms(method, M)
    GL.glUniform4fv(GL.glGetUniformLocation(prog, "u_bones"), len(rows), rows)
    GL.glUniform1f(GL.glGetUniformLocation(prog, "u_alpha"), 1.0)
    GL.glMatrixMode(GL.GL_MODELVIEW)
    GL.glPushMatrix()
    GL.glLoadIdentity()
    pos = np.ascontiguousarray(skin.vertices, np.float32)
    nrm = np.ascontiguousarray(skin.normals, np.float32)
    idx = np.ascontiguousarray(skin.influences.indices, np.float32)
    wts = np.ascontiguousarray(skin.influences.weights, np.float32)
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    GL.glVertexPointer(3, GL.GL_FLOAT, 0, pos)
    GL.glNormalPointer(GL.GL_FLOAT, 0, nrm)
    GL.glEnableVertexAttribArray(INDEX_ATTRIB)
    GL.glVertexAttribPointer(INDEX_ATTRIB, 4, GL.GL_FLOAT, GL.GL_FALSE, 0, idx)
    GL.glEnableVertexAttribArray(WEIGHT_ATTRIB)
    GL.glVertexAttribPointer(WEIGHT_ATTRIB, 4, GL.GL_FLOAT, GL.GL_FALSE, 0, wts)
    GL.glEnable(GL.GL_RASTERIZER_DISCARD)
    GL.glBeginTransformFeedback(GL.GL_POINTS)
    GL.glDrawArrays(GL.GL_POINTS, 0, V)
    GL.glEndTransformFeedback()
    GL.glDisable(GL.GL_RASTERIZER_DISCARD)
    GL.glDisableVertexAttribArray(INDEX_ATTRIB)
    GL.glDisableVertexAttribArray(WEIGHT_ATTRIB)
    GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
    GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
    GL.glPopMatrix()
    data = GL.glGetBufferSubData(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0, 12 * V)
    GL.glBindBufferBase(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0, 0)
    GL.glBindBuffer(GL.GL_TRANSFORM_FEEDBACK_BUFFER, 0)
    GL.glDeleteBuffers(1, [out])
    GL.glUseProgram(0)
    GL.glDeleteProgram(prog)
    return np.frombuffer(bytes(data), dtype=np.float32).reshape(V, 3).astype(np.float64)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), method=st.sampled_from(METHODS))
def test_the_shader_deforms_every_vertex_as_the_cpu_does(offscreen, humanoid, seed, method):
    model, skin = humanoid
    T = _bones(model, skin, _random_q(model, np.random.default_rng(seed)))
    gpu = _gpu_positions(skin, method, T)
    cpu, _ = skin.deform(T, method)
    moved = np.linalg.norm(cpu - skin.vertices, axis=1)
    assert moved.max() > 0.05  # a real pose, not the bind pose
    # float32 in the shader: within a few micrometres on a 1.8 m figure
    assert np.abs(gpu - cpu).max() < 2e-5, np.abs(gpu - cpu).max()


def test_bone_uniforms_hold_the_skinning_matrices_or_their_dual_quaternions(humanoid):
    model, skin = humanoid
    T = _bones(model, skin, _random_q(model, np.random.default_rng(3)))
    M = skin.skinning_matrices(T)
    lin = bone_uniforms(SkinMethod.LINEAR, M)
    assert lin.shape == (3 * len(skin.bones), 4) and lin.dtype == np.float32
    np.testing.assert_allclose(lin.reshape(-1, 3, 4), M[:, :3, :], atol=1e-6)
    dq = bone_uniforms(SkinMethod.DUAL_QUATERNION, M).reshape(-1, 8)
    np.testing.assert_allclose(np.linalg.norm(dq[:, :4], axis=1), 1.0, atol=1e-6)
    # the real part is the rotation (w x y z): its angle is that of M's rotation
    angle = 2 * np.arccos(np.clip(np.abs(dq[:, 0]), 0, 1))
    trace = np.clip((np.trace(M[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)
    np.testing.assert_allclose(angle, np.arccos(trace), atol=1e-3)


def test_bone_limit_follows_the_uniform_space():
    assert gpu_bone_limit(16384, SkinMethod.LINEAR) == (16384 - 512) // 12
    assert gpu_bone_limit(16384, SkinMethod.DUAL_QUATERNION) == (16384 - 512) // 8
    assert gpu_bone_limit(1024, SkinMethod.LINEAR) == 42  # GL 3.0's minimum
    assert gpu_bone_limit(100, SkinMethod.LINEAR) == 0


# ----------------------------------------------------------------------------- pixels


def _frame(r, model, q, method, *, renderer, drawer_limit=None, alpha=1.0):
    """The skin of ``model`` at ``q`` over the floor, drawn by the GPU (``renderer``) or from
    the CPU deform; ``drawer_limit``: the bones the GPU may hold (0: stream from the CPU)."""
    mesh = _mesh(model)
    mesh.method = method
    mesh.update(model.forward(q))
    cam = default_camera(model, SIZE)
    draw_scene(r.renderer, model, q, cam, SIZE, floor=r.floor_for(model),
               options=SceneOptions(show_model=False))
    if drawer_limit is not None:
        r.renderer.skin_drawer._limit[method] = drawer_limit
    mesh.draw(None, alpha, r.renderer if renderer else None)
    r.renderer.skin_drawer._limit.pop(method, None)
    px = r.renderer.read_pixels()
    import pygame

    pygame.display.flip()
    return px, mesh


_MESHES: dict[str, SkinMesh] = {}


def _mesh(model):
    if model.name not in _MESHES:
        skin = builtin_skin(model)
        _MESHES[model.name] = SkinMesh(skin, vertex_colors(model, skin))
    return _MESHES[model.name]


def _compare(a, b):
    diff = np.abs(a.astype(int) - b.astype(int)).max(axis=2)
    return float(np.mean(diff > 40)), float(diff.mean())


@pytest.mark.parametrize("name", ["hand", "humanoid"])
@pytest.mark.parametrize("method", METHODS, ids=lambda m: m.value)
def test_gpu_and_cpu_skins_draw_the_same_pixels(offscreen, name, method):
    model = armik.load_model(name)
    q = _random_q(model, np.random.default_rng(11), spread=0.6)
    _MESHES.pop(name, None)
    gpu, mesh = _frame(offscreen, model, q, method, renderer=True)
    assert mesh.cpu_deforms == 0  # the GPU deformed it; nothing asked for the CPU's
    cpu, _ = _frame(offscreen, model, q, method, renderer=False)
    assert mesh.cpu_deforms == 1
    share, mean = _compare(gpu, cpu)
    assert share < 0.002 and mean < 0.3, (share, mean)
    # and it is a picture of the skin: far from the empty floor
    empty = offscreen.render(model, q, show_model=False)
    assert np.mean(np.abs(gpu.astype(int) - empty.astype(int)).max(axis=2) > 30) > 0.01
    # a see-through skin too
    gpu_a, _ = _frame(offscreen, model, q, method, renderer=True, alpha=0.3)
    cpu_a, _ = _frame(offscreen, model, q, method, renderer=False, alpha=0.3)
    share, mean = _compare(gpu_a, cpu_a)
    assert share < 0.002 and mean < 0.3, (share, mean)
    assert _compare(gpu_a, gpu)[1] > 1.0  # it is see-through


def test_a_skin_with_more_bones_than_uniforms_is_streamed_from_the_cpu(offscreen):
    model = armik.load_model("hand")
    q = _random_q(model, np.random.default_rng(5), spread=0.6)
    _MESHES.pop("hand", None)
    gpu, mesh = _frame(offscreen, model, q, SkinMethod.LINEAR, renderer=True)
    assert mesh.cpu_deforms == 0
    streamed, _ = _frame(offscreen, model, q, SkinMethod.LINEAR, renderer=True,
                         drawer_limit=0)
    assert mesh.cpu_deforms == 1
    share, mean = _compare(gpu, streamed)
    assert share < 0.002 and mean < 0.3, (share, mean)


def test_draws_leave_no_buffer_bound_and_no_array_enabled(offscreen):
    from OpenGL import GL

    model = armik.load_model("hand")
    _frame(offscreen, model, model.rest_pose(), SkinMethod.LINEAR, renderer=True)
    assert GL.glGetIntegerv(GL.GL_ARRAY_BUFFER_BINDING) == 0
    assert GL.glGetIntegerv(GL.GL_ELEMENT_ARRAY_BUFFER_BINDING) == 0
    for cap in (GL.GL_VERTEX_ARRAY, GL.GL_NORMAL_ARRAY, GL.GL_COLOR_ARRAY):
        assert not GL.glIsEnabled(cap)
    for attrib in (INDEX_ATTRIB, WEIGHT_ATTRIB):
        enabled = GL.glGetVertexAttribiv(attrib, GL.GL_VERTEX_ATTRIB_ARRAY_ENABLED)
        assert not np.asarray(enabled).ravel()[0]


def test_picking_deforms_on_the_cpu_once_per_pose(offscreen):
    model = armik.load_model("hand")
    q = model.rest_pose()
    ext = SkinExtension()
    cam = default_camera(model, SIZE)
    session = SimpleNamespace(model=model, q=q, poses=lambda: model.forward(q))
    ctx = ViewerContext(session=session, camera=cam, frame_size=SIZE)
    ctx.renderer = offscreen.renderer
    ext.update(0.0, ctx)
    draw_scene(offscreen.renderer, model, q, cam, SIZE, floor=offscreen.floor_for(model),
               options=SceneOptions(show_model=ctx.show_model))
    ext.draw_scene(ctx)
    offscreen.renderer.read_pixels()
    mesh = ext.mesh_for(model)
    assert mesh.cpu_deforms == 0
    palm = model.forward(q)["palm"][:3, 3]
    x, y, _ = cam.project(palm, SIZE)
    ray = cam.pick_ray(x, y, SIZE)
    hits = [ext.pick(ray, ctx) for _ in range(3)]
    assert all(h is not None for h in hits)
    assert mesh.cpu_deforms <= 1  # the rest pose is the bind pose: maybe none at all
    q2 = q.copy()
    q2[model.joint_slice("index_pip")] = 0.7
    session.q = q2
    session.poses = lambda: model.forward(q2)
    before = mesh.cpu_deforms
    for _ in range(3):
        ext.pick(ray, ctx)
    assert mesh.cpu_deforms == before + 1
