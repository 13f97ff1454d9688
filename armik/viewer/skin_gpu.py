"""The skin deformed by the GPU: linear blend or dual-quaternion skinning in a vertex shader.

The mesh at its bind pose (positions, normals, colours, four bone indices and weights per
vertex, the triangles) lives in static vertex buffer objects, uploaded once per GL context;
a frame uploads only the bones: 3 rows of each skinning matrix ``M_b = T_b inv(B_b)`` (linear
blend) or each bone's unit dual quaternion (2 x vec4). The shader does per vertex what
:mod:`armik.skin.blend` does on the CPU, in float32:

* linear: ``p' = (sum_k w_k M_k) p``; normals by the cofactor of the blended 3x3, written with
  its columns ``a_i`` as ``n' = n_x a_1 x a_2 + n_y a_2 x a_0 + n_z a_0 x a_1``;
* dual quaternions: the bones' dual quaternions blended with the sign of those opposite the
  vertex's heaviest bone flipped, then the rigid motion of the (normalised) blend.

The fragment stage is the renderer's lit program (:data:`armik.viewer.shaders.LIT_FRAGMENT`),
so the skin is lit exactly as before. Picking still uses the CPU deform
(:class:`armik.viewer.skin_view.SkinMesh`), computed only when a pick asks for it.

A skin with more bones than the context's vertex uniforms hold is drawn from CPU-deformed
positions streamed into a buffer each frame (:func:`draw_streamed`).

Every function drawing here needs a current GL context; GL objects are made on first draw and
kept in the renderer (one per context), never in a constructor.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np
from OpenGL import GL

from armik.skin.blend import MAX_INFLUENCES, Skin, SkinMethod, dual_quaternions
from armik.viewer.shaders import LIT_FRAGMENT, Program, build_program

#: Generic attribute locations of the bone indices and weights. 6 and 7 alias no
#: fixed-function array on any driver (NVIDIA aliases 0, 2, 3, 8-15 to gl_Vertex, gl_Normal,
#: gl_Color and the texture coordinates).
INDEX_ATTRIB = 6
WEIGHT_ATTRIB = 7
#: Vertex uniform components the compatibility context's own matrices may need besides ours.
_RESERVED_COMPONENTS = 512

SKIN_VERTEX = """
#version 130
#define N_BONES {n_bones}
#define {method}
in vec4 a_index;    // four bone indices (as floats)
in vec4 a_weight;   // their weights, summing to 1
uniform vec4 u_bones[{rows} * N_BONES];
uniform float u_alpha;   // scales the vertex colours' alpha (a see-through skin)
out vec3 v_pos;      // eye space [m]
out vec3 v_normal;   // eye space
out vec4 v_color;    // sRGB, alpha
void main() {{
    vec3 p;
    vec3 n;
#ifdef LINEAR
    vec4 r0 = vec4(0.0), r1 = vec4(0.0), r2 = vec4(0.0);
    for (int k = 0; k < 4; k++) {{
        int b = 3 * int(a_index[k] + 0.5);
        float w = a_weight[k];
        r0 += w * u_bones[b];
        r1 += w * u_bones[b + 1];
        r2 += w * u_bones[b + 2];
    }}
    vec4 x = vec4(gl_Vertex.xyz, 1.0);
    p = vec3(dot(r0, x), dot(r1, x), dot(r2, x));
    vec3 a0 = vec3(r0.x, r1.x, r2.x);
    vec3 a1 = vec3(r0.y, r1.y, r2.y);
    vec3 a2 = vec3(r0.z, r1.z, r2.z);
    n = gl_Normal.x * cross(a1, a2) + gl_Normal.y * cross(a2, a0) + gl_Normal.z * cross(a0, a1);
#else
    int b0 = 2 * int(a_index[0] + 0.5);
    vec4 q0 = u_bones[b0];
    vec4 r = vec4(0.0), d = vec4(0.0);
    for (int k = 0; k < 4; k++) {{
        int b = 2 * int(a_index[k] + 0.5);
        vec4 qr = u_bones[b];
        float w = a_weight[k];
        if (w > 0.0 && dot(q0, qr) < 0.0) w = -w;   // the shortest path from the heaviest
        r += w * qr;
        d += w * u_bones[b + 1];
    }}
    // (w, x, y, z) in .xyzw: w = r.x, vector part r.yzw
    float s = 2.0 / dot(r, r);
    vec3 v = r.yzw;
    vec3 t = s * (r.x * d.yzw - d.x * v + cross(v, d.yzw));
    vec3 wv = s * r.x * v;
    vec3 c0 = vec3(1.0 - s * (v.y * v.y + v.z * v.z), s * v.x * v.y + wv.z,
                   s * v.x * v.z - wv.y);
    vec3 c1 = vec3(s * v.x * v.y - wv.z, 1.0 - s * (v.x * v.x + v.z * v.z),
                   s * v.y * v.z + wv.x);
    vec3 c2 = vec3(s * v.x * v.z + wv.y, s * v.y * v.z - wv.x,
                   1.0 - s * (v.x * v.x + v.y * v.y));
    mat3 R = mat3(c0, c1, c2);
    p = R * gl_Vertex.xyz + t;
    n = R * gl_Normal;
#endif
    vec4 e = gl_ModelViewMatrix * vec4(p, 1.0);   // the modelview holds the view: p is world
    v_pos = e.xyz;
    v_normal = normalize(gl_NormalMatrix * n);
    v_color = vec4(gl_Color.rgb, gl_Color.a * u_alpha);
    gl_ClipVertex = e;
    gl_Position = gl_ProjectionMatrix * e;
}}
"""

_ROWS = {SkinMethod.LINEAR: 3, SkinMethod.DUAL_QUATERNION: 2}


def skin_vertex_source(method: SkinMethod, n_bones: int) -> str:
    """The skinning vertex shader for ``method`` and ``n_bones`` bones (GLSL 1.30)."""
    return SKIN_VERTEX.format(n_bones=max(1, int(n_bones)), rows=_ROWS[method],
                              method="LINEAR" if method is SkinMethod.LINEAR else "DUAL")


def bone_uniforms(method: SkinMethod, skinning: np.ndarray) -> np.ndarray:
    """What the shader's ``u_bones`` holds for skinning matrices ``skinning`` (B, 4, 4):
    (3B, 4) float32 rows of each ``M_b[:3]`` (linear), or (2B, 4) float32, each bone's unit
    dual quaternion (real w x y z, dual w x y z) (dual quaternions)."""
    M = np.asarray(skinning, dtype=np.float64)
    if method is SkinMethod.LINEAR:
        rows = M[:, :3, :].reshape(-1, 4)
    else:
        rows = dual_quaternions(M).reshape(-1, 4)
    return np.ascontiguousarray(rows, dtype=np.float32)


def gpu_bone_limit(max_vertex_uniform_components: int, method: SkinMethod) -> int:
    """The most bones the skinning shader holds in a context offering that many vertex
    uniform components."""
    free = max(0, int(max_vertex_uniform_components) - _RESERVED_COMPONENTS)
    return free // (4 * _ROWS[method])


@dataclass
class _Buffers:
    """The static buffers of one skin in one context."""

    position: int
    normal: int
    color: int  # 0: the skin has no per-vertex colours
    index: int
    weight: int
    faces: int
    n_indices: int


def _buffer(target: int, data: np.ndarray, usage: int = GL.GL_STATIC_DRAW) -> int:
    handle = int(GL.glGenBuffers(1))
    GL.glBindBuffer(target, handle)
    GL.glBufferData(target, data.nbytes, data, usage)
    GL.glBindBuffer(target, 0)
    return handle


class SkinDrawer:
    """Draws skins in one GL context: their static buffers (made on first draw of each skin)
    and the skinning programs. Kept by the renderer (one per context)."""

    def __init__(self) -> None:
        self._buffers: dict[int, tuple[Skin, _Buffers]] = {}
        self._programs: dict[tuple[SkinMethod, int], Program | None] = {}
        self._limit: dict[SkinMethod, int] = {}
        self._stream = 0  # the CPU path's streamed positions, normals and colours

    # ------------------------------------------------------------------ GL objects
    def _buffers_for(self, skin: Skin, colors: np.ndarray | None) -> _Buffers:
        hit = self._buffers.get(id(skin))
        if hit is not None and hit[0] is skin:
            return hit[1]
        inf = skin.influences
        f32 = np.float32
        A = GL.GL_ARRAY_BUFFER
        bufs = _Buffers(
            position=_buffer(A, np.ascontiguousarray(skin.vertices, dtype=f32)),
            normal=_buffer(A, np.ascontiguousarray(skin.normals, dtype=f32)),
            color=0 if colors is None else _buffer(A, np.ascontiguousarray(colors, dtype=f32)),
            index=_buffer(A, np.ascontiguousarray(inf.indices, dtype=f32)),
            weight=_buffer(A, np.ascontiguousarray(inf.weights, dtype=f32)),
            faces=_buffer(GL.GL_ELEMENT_ARRAY_BUFFER,
                          np.ascontiguousarray(skin.faces, dtype=np.uint32)),
            n_indices=int(skin.faces.size),
        )
        self._buffers[id(skin)] = (skin, bufs)  # the skin is kept, so its id stays unique
        return bufs

    def program(self, method: SkinMethod, n_bones: int) -> Program | None:
        """The skinning program for ``method`` with room for ``n_bones`` (rounded up to a
        multiple of 16, so skins share programs), or None if the context cannot hold that
        many bones or build it."""
        limit = self._limit.get(method)
        if limit is None:
            comps = int(GL.glGetIntegerv(GL.GL_MAX_VERTEX_UNIFORM_COMPONENTS))
            limit = self._limit[method] = gpu_bone_limit(comps, method)
        size = -(-max(1, n_bones) // 16) * 16
        if n_bones > limit:
            return None
        size = min(size, limit)  # >= n_bones
        key = (method, size)
        if key not in self._programs:
            from armik.errors import DisplayError

            try:
                self._programs[key] = build_program(
                    f"skin ({method.value})", skin_vertex_source(method, size), LIT_FRAGMENT,
                    attributes={"a_index": INDEX_ATTRIB, "a_weight": WEIGHT_ATTRIB},
                )
            except DisplayError:
                self._programs[key] = None  # drawn from the CPU deform instead
        return self._programs[key]

    # ------------------------------------------------------------------ drawing
    def draw(self, skin: Skin, colors: np.ndarray | None, method: SkinMethod,
             skinning: np.ndarray, up_eye: tuple[float, float, float],
             color: tuple[float, float, float, float] | None, alpha: float) -> bool:
        """Draw ``skin`` deformed by the skinning matrices ``skinning`` (B, 4, 4) in the
        current (world) modelview, lit like the renderer's primitives (``up_eye``: world up in
        eye space): in ``color``, or (None) in its per-vertex ``colors``, the alpha scaled by
        ``alpha``. False (nothing drawn) if this context cannot skin on the GPU."""
        prog = self.program(method, len(skin.bones))
        if prog is None:
            return False
        bufs = self._buffers_for(skin, colors)
        prog.use()
        prog.set_float("u_up", *up_eye)
        per_vertex = color is None and bufs.color != 0
        prog.set_float("u_alpha", alpha if per_vertex else 1.0)
        GL.glUniform4fv(prog.loc("u_bones"), len(skin.bones) * _ROWS[method],
                        bone_uniforms(method, skinning))
        _draw(bufs.faces, bufs.n_indices, (bufs.position, 0), (bufs.normal, 0),
              (bufs.color, 0) if per_vertex else None, _constant(color, alpha),
              (bufs.index, bufs.weight))
        return True

    def draw_streamed(self, skin: Skin, positions: np.ndarray, normals: np.ndarray,
                      colors: np.ndarray | None,
                      color: tuple[float, float, float, float] | None, alpha: float) -> None:
        """Draw CPU-deformed ``positions`` / ``normals`` (V, 3) [m] of ``skin`` with the
        current (lit) program, colours as :meth:`draw`: streamed into one buffer (orphaned
        each frame), the triangles from their static buffer."""
        bufs = self._buffers_for(skin, colors)
        parts = [np.asarray(positions, np.float32).ravel(),
                 np.asarray(normals, np.float32).ravel()]
        per_vertex = color is None and colors is not None
        if per_vertex:
            rgba = np.array(colors, dtype=np.float32).reshape(-1, 4)
            rgba[:, 3] *= alpha
            parts.append(rgba.ravel())
        data = np.concatenate(parts)
        if not self._stream:
            self._stream = int(GL.glGenBuffers(1))
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self._stream)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, data.nbytes, None, GL.GL_STREAM_DRAW)  # orphan
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, data.nbytes, data)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)
        n = 4 * parts[0].size
        _draw(bufs.faces, bufs.n_indices, (self._stream, 0), (self._stream, n),
              (self._stream, 2 * n) if per_vertex else None, _constant(color, alpha), None)


def _constant(color: tuple[float, float, float, float] | None,
              alpha: float) -> tuple[float, float, float, float]:
    c = color or (1.0, 1.0, 1.0, 1.0)
    return (c[0], c[1], c[2], c[3] * alpha)


Array = tuple[int, int]  # (buffer, byte offset)


def _draw(faces: int, n_indices: int, position: Array, normal: Array, color: Array | None,
          constant: tuple[float, float, float, float], bones: tuple[int, int] | None) -> None:
    """One ``glDrawElements`` of the triangles in buffer ``faces`` with vertex, normal and
    colour arrays from buffers (else the ``constant`` colour) and the bone indices and weights
    (``bones``), leaving no buffer bound and no array enabled afterwards: client-side arrays
    drawn later (imgui's, a display list being compiled) would otherwise read our buffers."""
    A = GL.GL_ARRAY_BUFFER
    GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
    GL.glBindBuffer(A, position[0])
    GL.glVertexPointer(3, GL.GL_FLOAT, 0, ctypes.c_void_p(position[1]))
    GL.glEnableClientState(GL.GL_NORMAL_ARRAY)
    GL.glBindBuffer(A, normal[0])
    GL.glNormalPointer(GL.GL_FLOAT, 0, ctypes.c_void_p(normal[1]))
    if color is not None:
        GL.glEnableClientState(GL.GL_COLOR_ARRAY)
        GL.glBindBuffer(A, color[0])
        GL.glColorPointer(4, GL.GL_FLOAT, 0, ctypes.c_void_p(color[1]))
    else:
        GL.glColor4f(*constant)
    if bones is not None:
        for attrib, buf in zip((INDEX_ATTRIB, WEIGHT_ATTRIB), bones):
            GL.glEnableVertexAttribArray(attrib)
            GL.glBindBuffer(A, buf)
            GL.glVertexAttribPointer(attrib, MAX_INFLUENCES, GL.GL_FLOAT, GL.GL_FALSE, 0,
                                     ctypes.c_void_p(0))
    GL.glBindBuffer(A, 0)
    GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, faces)
    try:
        GL.glDrawElements(GL.GL_TRIANGLES, n_indices, GL.GL_UNSIGNED_INT, ctypes.c_void_p(0))
    finally:
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, 0)
        if bones is not None:
            GL.glDisableVertexAttribArray(INDEX_ATTRIB)
            GL.glDisableVertexAttribArray(WEIGHT_ATTRIB)
        GL.glDisableClientState(GL.GL_COLOR_ARRAY)
        GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
        GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
