"""Where armik finds its files: the ones it ships, and the user's own.

armik ships three kinds of file as package data, read with :mod:`importlib.resources` so an
installed wheel finds them exactly as a checkout does:

* ``models``: ``armik/data/models/<name>.toml`` (planar2, planar3, planar10, hand, humanoid,
  desk_arm, koch)
* ``hardware``: ``armik/data/hardware/<name>.toml`` (desk_arm, koch_follower, koch_leader,
  planar3)
* ``clips``: ``armik/data/clips/<name>.toml`` (desk_arm_pick_place, hand_count, humanoid_wave,
  planar10_snake)

Wherever a command takes one of these it takes a path or a name. A name is looked up first in
the user folder, then among the shipped files, so a file in the user folder of the same name
takes the place of a shipped one. The user folder is ``$ARMIK_HOME`` if that is set, else
``$XDG_CONFIG_HOME/armik``, else ``~/.config/armik``; it holds ``models/``, ``hardware/`` and
``clips/``. Calibration files for a shipped hardware file are written to the user folder's
``hardware/`` (the installed package is no place for them).

Nothing here reads a file's contents; it only turns names into paths.
"""

from __future__ import annotations

import os
import re
from importlib import resources
from pathlib import Path
from typing import Literal

from armik.errors import ArmikError, UnknownNameError

Kind = Literal["models", "hardware", "clips"]
KINDS: tuple[Kind, ...] = ("models", "hardware", "clips")

#: File name endings accepted for each kind, first the one a bare name gets.
SUFFIXES: dict[Kind, tuple[str, ...]] = {
    "models": (".toml", ".urdf"),
    "hardware": (".toml",),
    "clips": (".toml",),
}

#: What a name of each kind is called in messages.
WORDS: dict[Kind, str] = {"models": "model", "hardware": "hardware file", "clips": "clip"}

CALIBRATION_SUFFIX = ".calibration.toml"


def user_dir() -> Path:
    """The user folder: ``$ARMIK_HOME``, else ``$XDG_CONFIG_HOME/armik``, else ``~/.config/armik``.

    It need not exist; armik creates only the ``hardware/`` sub-folder, and only when it writes
    a calibration file for a shipped hardware file."""
    home = os.environ.get("ARMIK_HOME")
    if home:
        return Path(home).expanduser()
    xdg = os.environ.get("XDG_CONFIG_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".config"
    return base / "armik"


def builtin_dir(kind: Kind) -> Path:
    """The folder of the files armik ships of ``kind`` (inside the installed package)."""
    folder = resources.files(__name__).joinpath(kind)
    if not isinstance(folder, Path):  # pragma: no cover - only a zipped install gets here
        raise ArmikError(f"armik's {kind} are not on the file system ({folder}); install armik "
                         "with pip into a folder, not as a zip")
    return folder


def _natural(name: str) -> list[str | int]:
    """Sort key: planar2 before planar10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _stems(folder: Path, kind: Kind) -> list[str]:
    if not folder.is_dir():
        return []
    return sorted({f.stem for f in folder.iterdir()
                   if f.suffix in SUFFIXES[kind] and not f.name.endswith(CALIBRATION_SUFFIX)},
                  key=_natural)


def builtin_names(kind: Kind) -> tuple[str, ...]:
    """The names of the shipped files of ``kind``, sorted (planar2 before planar10)."""
    return tuple(_stems(builtin_dir(kind), kind))


def user_names(kind: Kind) -> tuple[str, ...]:
    """The names of the files of ``kind`` in the user folder, sorted."""
    return tuple(_stems(user_dir() / kind, kind))


def names(kind: Kind) -> tuple[str, ...]:
    """Every name of ``kind`` that :func:`find` resolves: the user's, then the shipped ones."""
    user = user_names(kind)
    return user + tuple(n for n in builtin_names(kind) if n not in user)


def builtin_path(kind: Kind, name: str) -> Path:
    """The shipped file ``name`` of ``kind`` (it exists when ``name`` is in builtin_names)."""
    return builtin_dir(kind) / f"{name}{SUFFIXES[kind][0]}"


def _exists(p: Path, *, file: bool = False) -> bool:
    """``p.is_file()`` / ``p.exists()``, False for a name the system refuses (too long, NUL)."""
    try:
        return p.is_file() if file else p.exists()
    except (OSError, ValueError):
        return False


def find(kind: Kind, name: str) -> Path | None:
    """The file a bare ``name`` means: in the user folder, then shipped; None if neither."""
    if not name or "/" in name or os.sep in name or name.startswith("."):
        return None
    for folder in (user_dir() / kind, builtin_dir(kind)):
        for suffix in SUFFIXES[kind]:
            candidate = folder / f"{name}{suffix}"
            if _exists(candidate, file=True):
                return candidate
    return None


def is_name(text: str | Path) -> bool:
    """True when ``text`` reads as a bare name (no folder, no file ending), not a path."""
    p = Path(text)
    return str(text) != "" and p.name == str(text) and p.suffix == ""


def resolve(kind: Kind, name_or_path: str | Path) -> Path:
    """A path as given (it has a folder or a file ending), else the file the name means.

    Raises UnknownNameError listing the names there are, and how else to give a file."""
    text = str(name_or_path)
    p = Path(text)
    if not is_name(text):
        return p
    found = find(kind, text)
    if found is not None:
        return found
    if _exists(p):  # a file without an ending in the working folder: let the reader say why
        return p
    raise unknown(kind, text)


def unknown(kind: Kind, name: str) -> UnknownNameError:
    """The error for a name of ``kind`` that is neither a file nor found by :func:`find`."""
    endings = " or ".join(SUFFIXES[kind])
    return UnknownNameError(
        WORDS[kind], name, names(kind),
        hint=f"or give a {endings} file path, or put {name}{SUFFIXES[kind][0]} in "
             f"{user_dir() / kind}",
    )


def calibration_file(hardware_path: Path) -> Path:
    """Where the calibration of ``hardware_path`` lives.

    ``desk_arm.toml`` -> ``desk_arm.calibration.toml`` beside it; for a shipped hardware file,
    in the user folder's ``hardware/`` instead."""
    name = hardware_path.stem + CALIBRATION_SUFFIX
    try:
        shipped = hardware_path.resolve().parent == builtin_dir("hardware").resolve()
    except OSError:
        shipped = False
    return (user_dir() / "hardware" / name) if shipped else hardware_path.with_name(name)
