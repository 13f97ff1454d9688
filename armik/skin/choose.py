"""Which skin a model wears: files given on the command line, the model file's ``[skin]``
table, or the generated skin of the built-in hand and humanoid. No GL: the CLI checks the
files before any window or GL context exists."""

from __future__ import annotations

from typing import Any

from armik.skin.blend import Skin
from armik.skin.builtin import builtin_skin
from armik.skin.files import load_skin

#: Models drawn with their generated skin by default.
BUILTIN_SKINS = ("hand", "humanoid")


def model_skin_files(model: Any) -> tuple[str | None, str | None] | None:
    """The (mesh, weights) paths of the model file's ``[skin]`` table (relative paths already
    made relative to the model file), or None if it has none."""
    spec = getattr(model, "spec", None)
    meta = getattr(spec, "metadata", None) or {}
    mesh, weights = meta.get("skin_mesh"), meta.get("skin_weights")
    if mesh is None and weights is None:
        return None
    return mesh, weights


def skin_for(
    model: Any,
    mesh: str | None = None,
    weights: str | None = None,
    *,
    builtin: tuple[str, ...] = BUILTIN_SKINS,
) -> Skin | None:
    """The skin ``model`` is drawn with: from ``mesh`` / ``weights`` files if given (as
    ``--skin`` / ``--weights``), else from the model file's ``[skin]`` table, else the
    generated one for the models named in ``builtin``; None for none. Bad files raise the
    loader's one-line :class:`~armik.errors.ConfigError`."""
    if mesh is not None or weights is not None:
        return load_skin(model, mesh, weights)
    files = model_skin_files(model)
    if files is not None:
        return load_skin(model, *files)
    if model.name in builtin:
        try:
            return builtin_skin(model)
        except ValueError:  # no geometry to wrap
            return None
    return None
