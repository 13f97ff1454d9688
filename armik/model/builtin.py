"""The built-in models: ``armik/data/models/<name>.toml``, shipped inside the package."""

from __future__ import annotations

from pathlib import Path

from armik import data

#: The shipped models, in the order the viewer lists them.
BUILTIN_NAMES = ("planar2", "planar3", "planar10", "hand", "humanoid", "desk_arm", "koch")


def builtin_names() -> tuple[str, ...]:
    """Names accepted by :func:`armik.load_model` besides file paths."""
    return BUILTIN_NAMES


def builtin_path(name: str) -> Path:
    """The shipped file of the built-in model ``name``."""
    return data.builtin_path("models", name)
