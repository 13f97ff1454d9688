"""Pose files: one q of a model, by q entry name, in SI units.

::

    model = "humanoid"
    [q]                  # q entry name (as `armik info` lists them) -> value [rad] or [m]
    "spine.x" = 0.0
    elbow_r = 1.2

Entries left out keep the model's rest value (so a pose saved before the humanoid had its
floating root, without ``pelvis.x`` ... ``pelvis.rz``, stands where it always stood); unknown
names are errors with suggestions.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from armik.core.tree import Model
from armik.errors import ConfigError, UnknownNameError
from armik.model.fields import ANY, Fields
from armik.model.files import parse_toml, read_text, write_atomic


def read_pose(path: str | Path, model: Model) -> np.ndarray:
    """The q stored in ``path`` for ``model`` (rest values where the file has none)."""
    p = Path(path)
    doc = parse_toml(read_text(p, kind="pose", unreadable="cannot read pose file ({reason})"), p)
    top = Fields(doc, p, "")
    top.check_keys(("model", "q"))
    name = top.string("model", model.name)
    if name != model.name:
        raise ConfigError(f"a pose of model '{name}', not of '{model.name}'", path=p,
                          field="model", hint=f"pose {name}, or use a pose of {model.name}")
    table = doc.get("q", {})
    if not isinstance(table, dict):
        raise ConfigError("q must be a table of q entry names", path=p, field="q",
                          hint='write [q] and then lines like elbow = 0.5')
    q = model.rest_pose()
    index = {n: i for i, n in enumerate(model.q_names)}
    qf = Fields(table, p, "q")
    for key in table:
        if key not in index:
            raise UnknownNameError("q name", key, model.q_names, path=p, field=f"q.{key}",
                                   context=f"model '{model.name}'")
        q[index[key]] = qf.number(key, bound=ANY)
    return q


def format_pose(model: Model, q: np.ndarray) -> str:
    """The text of a pose file holding ``q`` (every entry, model order, repr precision)."""
    lines = [f"model = {_quote(model.name)}", "",
             "[q]  # [rad]; [m] for prismatic joints and a free joint's x, y, z"]
    for name, v in zip(model.q_names, np.asarray(q, dtype=np.float64)):
        if not math.isfinite(float(v)):
            raise ConfigError(f"q entry {name} is not finite", field=name)
        lines.append(f"{_quote(name)} = {float(v)!r}")
    return "\n".join(lines) + "\n"


def write_pose(path: str | Path, model: Model, q: np.ndarray) -> Path:
    """Write ``q`` as a pose file (atomically)."""
    return write_atomic(path, format_pose(model, q))


def _quote(s: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's: control characters come out escaped)."""
    return json.dumps(s)
