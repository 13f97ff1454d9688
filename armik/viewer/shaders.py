"""The viewer's GLSL programs (GLSL 1.30 on a compatibility context) and how they are built.

The programs read the fixed-function inputs (``gl_Vertex``, ``gl_Normal``, ``gl_Color``, the
modelview / projection / normal matrices and ``gl_FrontMaterial.emission``), so the display
lists and vertex buffers the renderer submits are drawn by them unchanged. The skin has its
own vertex shader (skinning on the GPU, :mod:`armik.viewer.skin_gpu`) in front of
:data:`LIT_FRAGMENT`. Colours come in as sRGB (as a model file gives them), are lit in linear
light and leave gamma-encoded again; the framebuffer holds sRGB values.

* ``LIT``: per-pixel lighting with three lights fixed to the camera (key from the upper left,
  a cool fill from the right, a rim from behind that outlines silhouettes), a sky / ground
  hemisphere ambient, Blinn-Phong highlights, and a floor for the albedo so black parts still
  show their shape.
* ``SHADOW``: writes the height of each occluder above the floor into the shadow target,
  projected along the light onto the floor plane.
* ``RECEIVE``: darkens the floor under the model: a penumbra that widens with the occluder's
  height (contact-hardening): a 5-tap blocker search, then 12 filtered taps. It is drawn
  only over the shadow's footprint: llvmpipe pays for every shaded pixel, so the floor and
  its grid are plain geometry with per-vertex fading instead of a full-screen shader.

Every function here needs a current GL context.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from OpenGL import GL

from armik.errors import DisplayError

LIT_VERTEX = """
#version 130
out vec3 v_pos;      // eye space [m]
out vec3 v_normal;   // eye space
out vec4 v_color;    // sRGB, alpha
void main() {
    vec4 p = gl_ModelViewMatrix * gl_Vertex;
    v_pos = p.xyz;
    v_normal = gl_NormalMatrix * gl_Normal;
    v_color = gl_Color;
    gl_ClipVertex = p;   // the floor's clip plane (eye space) applies to lit geometry too
    gl_Position = gl_ProjectionMatrix * p;
}
"""

LIT_FRAGMENT = """
#version 130
in vec3 v_pos;
in vec3 v_normal;
in vec4 v_color;
uniform vec3 u_up;   // world up (+z) in eye space
const vec3 KEY_DIR = vec3(-0.42, 0.62, 0.66);
const vec3 KEY = vec3(1.30, 1.24, 1.14);
const vec3 FILL_DIR = vec3(0.80, -0.10, 0.59);
const vec3 FILL = vec3(0.26, 0.31, 0.42);
const vec3 RIM_DIR = vec3(0.10, 0.55, -0.83);
const vec3 RIM = vec3(0.70, 0.72, 0.80);
const vec3 SKY = vec3(0.17, 0.19, 0.24);
const vec3 GROUND = vec3(0.05, 0.045, 0.05);

// sRGB <-> linear with gamma 2 (one multiply / one square root: a software rasteriser pays
// for every pow per pixel; gamma 2 is close to the sRGB curve)
vec3 to_linear(vec3 c) { return c * c; }

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(-v_pos);
    vec3 albedo = to_linear(v_color.rgb);
    // black still shows its shape: lift colours darker than 0.085 (linear), keeping the hue
    // of brighter ones
    albedo += vec3(max(0.085 - max(max(albedo.r, albedo.g), albedo.b), 0.0));
    vec3 k = normalize(KEY_DIR);
    vec3 f = normalize(FILL_DIR);
    vec3 r = normalize(RIM_DIR);
    float up = dot(n, u_up) * 0.5 + 0.5;
    vec3 light = mix(GROUND, SKY, up);
    light += KEY * max(dot(n, k), 0.0);
    light += FILL * max(dot(n, f), 0.0);
    vec3 c = albedo * light;
    // highlights: key (Blinn-Phong, exponent 64) and rim (a grazing sheen on the silhouette)
    float nv = max(dot(n, v), 0.0);
    float sp = max(dot(n, normalize(k + v)), 0.0);
    sp *= sp; sp *= sp; sp *= sp; sp *= sp; sp *= sp; sp *= sp;
    c += 0.12 * sp * KEY * (0.3 + 0.7 * albedo);
    float e = 1.0 - nv;
    float edge = e * e * e;
    c += RIM * edge * (0.08 + 0.6 * max(dot(n, r) + 0.35, 0.0)) * (0.25 + 0.75 * albedo);
    c += to_linear(gl_FrontMaterial.emission.rgb) * 1.5;
    // a soft shoulder above 0.8 instead of clipping (keeps bright colours' hue)
    vec3 over = max(c - vec3(0.8), vec3(0.0));
    c = min(c, vec3(0.8)) + over / (vec3(1.0) + 5.0 * over);
    gl_FragColor = vec4(sqrt(c), v_color.a);
}
"""

RECEIVE_VERTEX = """
#version 130
out vec2 v_floor;
void main() {
    v_floor = gl_Vertex.xy;   // the modelview holds only the view: vertices are world [m]
    gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex;
}
"""

RECEIVE_FRAGMENT = """
#version 130
in vec2 v_floor;
uniform sampler2D u_shadow;   // r: occluder height / u_height_max, g: coverage (0 or 1)
uniform vec4 u_shadow_rect;   // x0, y0 [m], 1 / width, 1 / height [1/m]
uniform float u_height_max;   // [m]
uniform float u_texel;        // shadow texel size [m]
uniform float u_search;       // blocker search radius [m] (the widest penumbra)
uniform float u_softness;     // penumbra radius per metre of occluder height
uniform float u_strength;     // the darkest shadow keeps 1 - u_strength of the light
// 12 points of a golden-angle (Vogel) disc of radius 1
const vec2 DISC[12] = vec2[12](
    vec2(0.204, 0.000), vec2(-0.261, 0.239), vec2(0.040, -0.455), vec2(0.329, 0.429),
    vec2(-0.603, -0.107), vec2(0.571, -0.363), vec2(-0.191, 0.711), vec2(-0.364, -0.702),
    vec2(0.791, 0.289), vec2(-0.822, 0.339), vec2(0.396, -0.847), vec2(0.293, 0.934));
void main() {
    vec2 uv = (v_floor - u_shadow_rect.xy) * u_shadow_rect.zw;
    // blocker search: the mean height of the occluders around (bilinear taps, lod 0: the
    // cheap path of a software rasteriser)
    vec2 s = vec2(u_search) * u_shadow_rect.zw;
    vec2 b = texture(u_shadow, uv).rg;
    b += texture(u_shadow, uv + vec2(s.x, 0.0)).rg;
    b += texture(u_shadow, uv - vec2(s.x, 0.0)).rg;
    b += texture(u_shadow, uv + vec2(0.0, s.y)).rg;
    b += texture(u_shadow, uv - vec2(0.0, s.y)).rg;
    if (b.g < 1e-3) discard;
    float h = b.r / b.g * u_height_max;
    // filtered coverage over the penumbra, which widens with the occluder's height
    float r = max(1.5 * u_texel, u_softness * h);   // [m]
    vec2 o = vec2(r) * u_shadow_rect.zw;
    float c = 0.0;
    for (int i = 0; i < 12; i++) c += texture(u_shadow, uv + DISC[i] * o).g;
    float light = 1.0 - u_strength * (c / 12.0);
    // blended as dst * (1 - alpha): darkening the (gamma 2) floor by sqrt(light) is the same
    // as darkening it by ``light`` in linear light
    gl_FragColor = vec4(0.0, 0.0, 0.0, 1.0 - sqrt(light));
}
"""

SHADOW_VERTEX = """
#version 130
out float v_height;
uniform float u_floor_z;
void main() {
    vec4 w = gl_ModelViewMatrix * gl_Vertex;   // the modelview holds link poses: world [m]
    v_height = w.z - u_floor_z;
    gl_Position = gl_ProjectionMatrix * w;
}
"""

SHADOW_FRAGMENT = """
#version 130
in float v_height;
uniform float u_height_max;
void main() {
    gl_FragColor = vec4(clamp(v_height / u_height_max, 0.0, 1.0), 1.0, 0.0, 1.0);
}
"""


@dataclass
class Program:
    """A linked GL program and its uniform locations (looked up once)."""

    name: str
    handle: int
    uniforms: dict[str, int] = field(default_factory=dict)

    def loc(self, uniform: str) -> int:
        """The location of ``uniform`` (-1 if the program has none), asked of GL once."""
        at = self.uniforms.get(uniform)
        if at is None:
            at = self.uniforms[uniform] = int(GL.glGetUniformLocation(self.handle, uniform))
        return at

    def use(self) -> None:
        """Make this the current GL program."""
        GL.glUseProgram(self.handle)

    def set_float(self, uniform: str, *values: float) -> None:
        """Set a float, vec2, vec3 or vec4 uniform (1 to 4 values) of the current program."""
        at = self.loc(uniform)
        (GL.glUniform1f, GL.glUniform2f, GL.glUniform3f, GL.glUniform4f)[len(values) - 1](
            at, *values
        )

    def set_int(self, uniform: str, value: int) -> None:
        """Set an int (or sampler unit) uniform of the current program."""
        GL.glUniform1i(self.loc(uniform), int(value))


def _compile(kind: int, source: str, name: str) -> int:
    shader = GL.glCreateShader(kind)
    GL.glShaderSource(shader, source)
    GL.glCompileShader(shader)
    if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
        log = GL.glGetShaderInfoLog(shader)
        log = log.decode(errors="replace") if isinstance(log, bytes) else str(log)
        GL.glDeleteShader(shader)
        raise DisplayError(_unsupported(f"the {name} shader does not compile: {_line(log)}"))
    return int(shader)


def _line(log: str) -> str:
    """A driver's info log on one line."""
    return "; ".join(part.strip() for part in log.splitlines() if part.strip())


def _unsupported(what: str) -> str:
    version = GL.glGetString(GL.GL_VERSION)
    found = version.decode(errors="replace") if isinstance(version, bytes) else str(version)
    return (
        f"the viewer needs OpenGL 3.0 with GLSL 1.30 (found OpenGL {found}): {what}; "
        "update the graphics driver or use Mesa (LIBGL_ALWAYS_SOFTWARE=1)"
    )


def build_program(name: str, vertex: str, fragment: str,
                  attributes: Mapping[str, int] | None = None) -> Program:
    """Compile and link ``vertex`` + ``fragment``, with the generic vertex ``attributes``
    (name -> location) bound before linking; raises DisplayError (one line) if the context
    cannot."""
    vs = _compile(GL.GL_VERTEX_SHADER, vertex, name)
    fs = _compile(GL.GL_FRAGMENT_SHADER, fragment, name)
    prog = GL.glCreateProgram()
    GL.glAttachShader(prog, vs)
    GL.glAttachShader(prog, fs)
    for attribute, location in (attributes or {}).items():
        GL.glBindAttribLocation(prog, location, attribute)
    GL.glLinkProgram(prog)
    GL.glDeleteShader(vs)
    GL.glDeleteShader(fs)
    if not GL.glGetProgramiv(prog, GL.GL_LINK_STATUS):
        log = GL.glGetProgramInfoLog(prog)
        log = log.decode(errors="replace") if isinstance(log, bytes) else str(log)
        raise DisplayError(_unsupported(f"the {name} program does not link: {_line(log)}"))
    return Program(name, int(prog))


@dataclass
class Programs:
    """The viewer's three programs (see the module docstring): lit, shadow receiver, shadow."""

    lit: Program
    receive: Program
    shadow: Program

    @classmethod
    def build(cls) -> Programs:
        """Compile and link all three; DisplayError naming the program if GL refuses one."""
        return cls(
            build_program("lit", LIT_VERTEX, LIT_FRAGMENT),
            build_program("receive", RECEIVE_VERTEX, RECEIVE_FRAGMENT),
            build_program("shadow", SHADOW_VERTEX, SHADOW_FRAGMENT),
        )
