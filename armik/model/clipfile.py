"""Read and write clip files (docs/clip_format.md): versioned TOML naming the model and joints.

A clip file never plays on the wrong arm: it names its model and every movable joint, and the
loader checks both against the model, the key times, and every value against the joint limits.
Every problem is one line naming the file and the field. Saves are atomic (temp file in the same
directory, fsync, ``os.replace``): a crash leaves the old file or the new one, never half a file.

Values are SI: [rad] for revolute joints and ball rotation vectors, [m] for prismatic joints;
a free joint (a floating root) takes six, ``[x, y, z, rx, ry, rz]``: its translation [m] and its
rotation vector [rad]. A clip that does not list a model's free joint (one written before the
model had a floating root) keeps that joint at its rest pose; every other movable joint must be
listed.

Versions: 2 (written) adds ``[camera]`` and ``[[props]]``; a version 1 file (keys only) still
loads, through :func:`migrate` (nothing to change in its layout), and is written back as
version 2 when saved.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from armik import data
from armik.anim.clip import Clip, JointChannel, Keyframe
from armik.anim.props import ClipCamera, Prop, PropEvent, PropShape
from armik.anim.spline import Interpolation
from armik.core.spec import JointKind, JointSpec, entry_names
from armik.errors import ConfigError, UnknownNameError
from armik.model.fields import (
    ANGLE,
    LENGTH,
    NAME_MAX,
    TIME,
    Bound,
    Fields,
    check_name,
    show,
)
from armik.model.files import parse_toml, read_text, write_atomic
from armik.model.load import load_model

FORMAT = "armik-clip"
VERSION = 2
#: Versions this armik reads; older ones are brought up to VERSION by :func:`migrate`.
READS = (1, 2)
TOP_KEYS = ("format", "version", "model", "name", "interpolation", "joints", "keys",
            "camera", "props")
TOP_KEYS_V1 = TOP_KEYS[:7]
KEY_KEYS = ("t", "q")
CAMERA_KEYS = ("yaw", "pitch")
PROP_KEYS = ("name", "shape", "size", "color", "xyz", "rpy", "events")
EVENT_KEYS = ("t", "attach", "detach")
MAX_PROPS = 64
MAX_EVENTS = 1000
#: The largest prop armik draws [m] (a room; a clip is for an arm on a desk or a body).
PROP_SIZE = Bound(100.0, "m")


class _Limits(Protocol):
    @property
    def lower(self) -> NDArray[np.float64]: ...

    @property
    def upper(self) -> NDArray[np.float64]: ...

    @property
    def wraps(self) -> NDArray[np.bool_]: ...


class ModelLike(Protocol):
    """What the clip loader needs of a model (``armik.core.tree.Model`` has it)."""

    @property
    def name(self) -> str:
        """The model's name."""

    @property
    def joints(self) -> tuple[JointSpec, ...]:
        """Every joint of the model, parents before children."""

    @property
    def limits(self) -> _Limits:
        """The model's joint position and velocity limits."""


def empty_clip(model: ModelLike, name: str = "",
               interpolation: Interpolation = Interpolation.CATMULL_ROM) -> Clip:
    """A clip with no keys for ``model``'s movable joints, in q order."""
    chans = tuple(JointChannel(j.name, j.kind) for j in model.joints if j.kind.nq > 0)
    return Clip(model.name, chans, (), interpolation, name)


# ---------------------------------------------------------------------------- reading


def load_clip(path: str | Path, model: ModelLike | None = None) -> Clip:
    """Read and check a clip file: a path, or a clip name (see :mod:`armik.data`). Without
    ``model`` the model the clip names is loaded."""
    path = data.resolve("clips", path)
    text = read_text(path, kind="clip", missing="no such clip file",
                     hint="check the path, or give a shipped clip by name: "
                          + ", ".join(data.names("clips")))
    return loads_clip(text, model, path=path)


def loads_clip(text: str, model: ModelLike | None = None, *, path: str | Path = "<clip>") -> Clip:
    """Parse clip TOML ``text`` (``path`` is used in messages only)."""
    return _parse(parse_toml(text, path), model, Path(path))


def _parse(doc: dict[str, Any], model: ModelLike | None, path: Path) -> Clip:
    def err(field: str, problem: str, hint: str | None = None) -> ConfigError:
        return ConfigError(problem, path=path, field=field, hint=hint)

    top = Fields(doc, path, "")
    if doc.get("format") != FORMAT:
        raise err("format", f"is {show(doc.get('format'))}, not '{FORMAT}'",
                  "this is not an armik clip file")
    version = doc.get("version")
    if version not in READS or isinstance(version, bool):
        raise err("version", f"clip format version {show(version)} is not supported",
                  f"this armik reads versions {', '.join(map(str, READS))}")
    if version == 1:
        top.check_keys(TOP_KEYS_V1)
    doc = migrate(doc)
    top = Fields(doc, path, "")
    top.check_keys(TOP_KEYS)
    model_name = doc.get("model")
    if not isinstance(model_name, str) or not model_name:
        raise err("model", "missing or not a string", "name the model, e.g. model = \"desk_arm\"")
    check_name(model_name, path, "model")
    model = _resolve_model(model_name, model, path)
    interp_name = doc.get("interpolation", Interpolation.CATMULL_ROM.value)
    known = [m.value for m in Interpolation]
    if interp_name not in known:
        raise UnknownNameError("interpolation", str(interp_name)[:60], known, path=path,
                               field="interpolation")
    name = top.string("name", "", max_len=NAME_MAX)
    template = empty_clip(model, name, Interpolation(interp_name))
    order = _joint_order(doc.get("joints"), template, path)
    raw_keys = doc.get("keys", [])
    if not isinstance(raw_keys, list) or not all(isinstance(k, dict) for k in raw_keys):
        raise err("keys", "must be an array of tables [[keys]]")
    rest = np.clip(0.0, model.limits.lower, model.limits.upper).tolist()  # an unlisted root
    keys = [_key(i, k, order, template, path, rest) for i, k in enumerate(raw_keys)]
    camera = _camera(top)
    props = _props(top, model, path)
    try:
        clip = Clip(template.model, template.joints, tuple(keys), template.interpolation, name,
                    props, camera)
    except ConfigError as e:
        raise ConfigError(e.problem, path=path, field=e.field, hint=e.hint) from None
    _check_limits(clip, model, order, path)
    return clip


def migrate(doc: dict[str, Any]) -> dict[str, Any]:
    """A parsed clip document of any version in :data:`READS` as a version-2 document (a new
    dict). Version 1 had keys only; its fields mean the same in version 2."""
    out = dict(doc)
    if out.get("version") == 1:
        out["version"] = 2
    return out


def _camera(top: Fields) -> ClipCamera | None:
    if not top.has("camera"):
        return None
    f = top.table_of("camera")
    f.check_keys(CAMERA_KEYS)
    yaw = f.number("yaw", bound=ANGLE)
    pitch = f.number("pitch", 0.35, bound=ANGLE)
    if not abs(pitch) <= 1.55:
        raise f.error("pitch", f"{pitch:g} rad is outside -1.55..1.55",
                      "look from above (> 0) or below (< 0), not straight up or down")
    return ClipCamera(yaw, pitch)


def _props(top: Fields, model: ModelLike, path: Path) -> tuple[Prop, ...]:
    top.at_most("props", MAX_PROPS, "props")
    links = _link_names(model)
    out = []
    for i, f in enumerate(top.each("props")):
        f.check_keys(PROP_KEYS)
        name = f.name("name")
        shape_name = f.string("shape", max_len=NAME_MAX)
        known = [s.value for s in PropShape]
        if shape_name not in known:
            raise UnknownNameError("shape", shape_name[:60], known, path=path,
                                   field=f.field("shape"))
        shape = PropShape(shape_name)
        size = f.scalar_or_vector("size", shape.n_size, bound=PROP_SIZE)
        if size is None:
            raise f.error("size", "missing",
                          f"give the {shape.value}'s size [m]: {_SIZE_HINT[shape]}")
        if shape is PropShape.SPHERE and f.has("size") and isinstance(f.table["size"], list):
            raise f.error("size", "a sphere's size is its radius, one number [m]",
                          "write size = 0.02")
        if not all(v > 0.0 for v in size):
            raise f.error("size", f"{[round(v, 6) for v in size]} must be positive [m]",
                          _SIZE_HINT[shape])
        color = _color(f)
        xyz = f.vector("xyz", 3, (0.0, 0.0, 0.0), bound=LENGTH)
        rpy = f.vector("rpy", 3, (0.0, 0.0, 0.0), bound=ANGLE)
        f.at_most("events", MAX_EVENTS, "events")
        events = [_event(g, links, model.name) for g in f.each("events")]
        try:
            out.append(Prop(name, shape, size[: shape.n_size], color, xyz,  # type: ignore[arg-type]
                            rpy, tuple(events)))  # type: ignore[arg-type]
        except ConfigError as e:
            field = (e.field or "").replace(f"props '{name}'", f"props[{i}]")
            raise ConfigError(e.problem, path=path, field=field, hint=e.hint) from None
    return tuple(out)


_SIZE_HINT = {
    PropShape.BOX: "size = [sx, sy, sz], full edge lengths",
    PropShape.CYLINDER: "size = [radius, length]",
    PropShape.SPHERE: "size = radius",
}


def _color(f: Fields) -> tuple[float, float, float, float]:
    if not f.has("color"):
        return (0.85, 0.35, 0.25, 1.0)
    raw = f.table["color"]
    n = len(raw) if isinstance(raw, list) and len(raw) in (3, 4) else 3
    c = f.vector("color", n, bound=Bound(1.0))
    if not all(0.0 <= v <= 1.0 for v in c):
        raise f.error("color", f"{list(c)} has a value outside 0..1", "write [r, g, b], each 0..1")
    return (c[0], c[1], c[2], c[3] if n == 4 else 1.0)


def _event(f: Fields, links: tuple[str, ...], model_name: str) -> PropEvent:
    f.check_keys(EVENT_KEYS)
    t = f.number("t", bound=TIME)
    if f.has("attach") == f.has("detach"):
        raise f.error("attach", "an event either attaches (attach = \"LINK\") or detaches "
                      "(detach = true)", "write { t = 2.0, attach = \"link5\" } or "
                      "{ t = 4.0, detach = true }")
    if f.has("detach"):
        if not f.boolean("detach", False):
            raise f.error("detach", "must be true (leave the event out to keep the prop held)")
        return PropEvent(t, None)
    link = f.name("attach")
    if link not in links:
        raise UnknownNameError("link", link, links, context=f"model '{model_name}'",
                               path=f.path, field=f.field("attach"))
    return PropEvent(t, link)


def _link_names(model: ModelLike) -> tuple[str, ...]:
    names = getattr(model, "link_names", None)
    if names is not None:
        return tuple(names)
    out: list[str] = []
    for j in model.joints:
        for n in (j.parent, j.child):
            if n not in out:
                out.append(n)
    return tuple(out)


def _resolve_model(name: str, model: ModelLike | None, path: Path) -> ModelLike:
    if model is not None:
        if model.name != name:
            raise ConfigError(f"the clip is for model '{name}', not '{model.name}'", path=path,
                              field="model", hint="load the clip with the model it was made for")
        return model
    if data.find("models", name) is None:
        raise UnknownNameError("model", name, data.names("models"), path=path, field="model")
    return load_model(name)


def _joint_order(raw: Any, template: Clip, path: Path) -> list[int]:
    """For each joint listed in the file, its index in the model's q-ordered channels."""
    if not isinstance(raw, list) or not all(isinstance(n, str) for n in raw):
        raise ConfigError("must be a list of joint names", path=path, field="joints")
    names = template.joint_names
    order: list[int] = []
    for i, n in enumerate(raw):
        check_name(n, path, f"joints[{i}]")
        if n not in names:
            raise UnknownNameError("joint", n, names, context=f"model '{template.model}'",
                                   path=path, field=f"joints[{i}]")
        if names.index(n) in order:
            raise ConfigError(f"joint '{n}' is listed twice", path=path, field=f"joints[{i}]")
        order.append(names.index(n))
    missing = [n for k, n in enumerate(names)
               if k not in order and template.joints[k].kind is not JointKind.FREE]
    if missing:
        raise ConfigError(f"does not list joint(s) {', '.join(missing)} of model "
                          f"'{template.model}'", path=path, field="joints",
                          hint="a clip gives every movable joint of its model")
    return order


def _key(i: int, raw: dict[str, Any], order: list[int], template: Clip, path: Path,
         rest: list[float]) -> Keyframe:
    where = f"keys[{i}]"
    f = Fields(raw, path, where)
    f.check_keys(KEY_KEYS)
    t = f.number("t", bound=TIME)
    q = raw.get("q")
    if not isinstance(q, list) or len(q) != len(order):
        n = len(q) if isinstance(q, list) else "no"
        raise ConfigError(f"has {n} entries, the clip lists {len(order)} joints", path=path,
                          field=f"{where}.q", hint="one entry per name in 'joints', in that order")
    slices = template.joint_slices()
    values = list(rest)  # every listed joint's entries are replaced below
    for c, (k, v) in enumerate(zip(order, q)):
        chan = template.joints[k]
        field = f"q[{c}]"
        bound = LENGTH if chan.kind is JointKind.PRISMATIC else ANGLE
        if chan.kind is JointKind.BALL:
            if not (isinstance(v, list) and len(v) == 3 and all(_number(x) for x in v)):
                raise f.error(field, f"ball joint '{chan.name}' needs a rotation vector "
                              f"[x, y, z] [rad], got {show(v)}")
            comps = [f.value(field, x, bound, what=f"joint '{chan.name}'") for x in v]
        elif chan.kind is JointKind.FREE:
            if not (isinstance(v, list) and len(v) == 6 and all(_number(x) for x in v)):
                raise f.error(field, f"free joint '{chan.name}' needs [x, y, z, rx, ry, rz] "
                              f"(translation [m], rotation vector [rad]), got {show(v)}")
            comps = [f.value(field, x, LENGTH if e < 3 else ANGLE, what=f"joint '{chan.name}'")
                     for e, x in enumerate(v)]
        else:
            if not _number(v):
                raise f.error(field, f"joint '{chan.name}' needs a number, got {show(v)}")
            comps = [f.value(field, v, bound, what=f"joint '{chan.name}'")]
        values[slices[k]] = comps
    return Keyframe(t, tuple(values))


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_limits(clip: Clip, model: ModelLike, order: list[int], path: Path) -> None:
    lo, hi, wraps = model.limits.lower, model.limits.upper, model.limits.wraps
    slices = clip.joint_slices()
    column = {k: c for c, k in enumerate(order)}
    for i, key in enumerate(clip.keys):
        q = np.asarray(key.q)
        bad = (~wraps) & ((q < lo - 1e-12) | (q > hi + 1e-12))
        if not bad.any():
            continue
        e = int(np.argmax(bad))
        k = next(k for k, sl in enumerate(slices) if sl.start <= e < sl.stop)
        chan = clip.joints[k]
        unit = "m" if chan.kind.is_length(e - slices[k].start) else "rad"
        comp = ("" if chan.nq == 1 else
                f" component {entry_names('', chan.kind)[e - slices[k].start][1:]}")
        raise ConfigError(
            f"joint '{chan.name}'{comp} = {q[e]:.6g} {unit} at t = {key.time:.6g} s is outside "
            f"its limits [{lo[e]:.6g}, {hi[e]:.6g}] {unit}", path=path,
            field=f"keys[{i}].q[{column[k]}]", hint="move the key inside the model's limits")


# ---------------------------------------------------------------------------- writing


def _f(x: float) -> str:
    return repr(float(x))


def dumps_clip(clip: Clip) -> str:
    """The clip as clip-format TOML text (floats written exactly, so a round trip is lossless)."""
    lines = [
        "# armik clip: keyframes for one model; format described in docs/clip_format.md.",
        "# Units: rad (revolute joints, ball rotation vectors), m (prismatic joints), s (t);",
        "# a free joint: [x, y, z] m then a rotation vector [rx, ry, rz] rad.",
        f'format = "{FORMAT}"',
        f"version = {VERSION}",
        f"model = {_toml_str(clip.model)}",
        f"name = {_toml_str(clip.name)}",
        f'interpolation = "{clip.interpolation.value}"',
        "joints = [" + ", ".join(_toml_str(n) for n in clip.joint_names) + "]",
    ]
    if clip.camera is not None:
        lines += ["", "[camera]", f"yaw = {_f(clip.camera.yaw)}",
                  f"pitch = {_f(clip.camera.pitch)}"]
    for p in clip.props:
        lines += ["", "[[props]]", f"name = {_toml_str(p.name)}", f'shape = "{p.shape.value}"',
                  "size = " + (_f(p.size[0]) if p.shape is PropShape.SPHERE
                               else "[" + ", ".join(map(_f, p.size)) + "]"),
                  "color = [" + ", ".join(map(_f, p.color)) + "]",
                  "xyz = [" + ", ".join(map(_f, p.xyz)) + "]",
                  "rpy = [" + ", ".join(map(_f, p.rpy)) + "]"]
        events = [f"{{ t = {_f(e.time)}, attach = {_toml_str(e.link)} }}" if e.link is not None
                  else f"{{ t = {_f(e.time)}, detach = true }}" for e in p.events]
        lines.append("events = [" + ", ".join(events) + "]")
    slices = clip.joint_slices()
    for key in clip.keys:
        entries = []
        for j, sl in zip(clip.joints, slices):
            vals = key.q[sl]
            entries.append(_f(vals[0]) if j.nq == 1 else "[" + ", ".join(map(_f, vals)) + "]")
        lines += ["", "[[keys]]", f"t = {_f(key.time)}", "q = [" + ", ".join(entries) + "]"]
    return "\n".join(lines) + "\n"


def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    out = "".join(c if c >= " " else f"\\u{ord(c):04x}" for c in out)
    return f'"{out}"'


def save_clip(clip: Clip, path: str | Path) -> Path:
    """Write ``clip`` to ``path`` atomically; returns the path."""
    return write_atomic(path, dumps_clip(clip))
