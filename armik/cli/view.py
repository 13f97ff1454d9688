"""``armik view [MODEL] [--model-file F]``: pose models on screen with FK and IK.

Ctrl-C or SIGTERM closes the window at the next frame (a second one stops at once); armik then
prints ``armik: interrupted`` and exits 130, as every command does on Ctrl-C.
"""

from __future__ import annotations

import argparse

from armik.cli.helptext import add_command


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``view`` command to the subparsers ``sub``."""
    p = add_command(
        sub, "view",
        help="open the interactive viewer (FK sliders, IK pins dragged with the mouse)",
        description="Open the viewer to pose a model: FK with sliders and keys, or IK (Space): "
        "drag a link (Shift keeps the pin), P pins the clicked point, L / A pin its "
        "orientation / one axis (drag a ring to turn it). Keys 1-9 switch between the built-in "
        "models (and the files given with --model-file); H in the window lists every key. "
        "Without a display, set SDL_VIDEODRIVER=offscreen PYOPENGL_PLATFORM=egl.",
        example=["armik view", "armik view humanoid",
                 "armik view --model-file my_arm.urdf --size 1280x720",
                 "armik view hand --skin my_hand.obj --weights my_hand.json"],
    )
    p.add_argument(
        "model",
        nargs="?",
        default=None,
        help="model name or .toml/.urdf file to show first (default: the first "
        "--model-file, else planar3)",
    )
    p.add_argument(
        "--model-file",
        action="append",
        default=[],
        metavar="F",
        help="add a model file to the 1-9 list (repeatable)",
    )
    p.add_argument("--skin", default=None, metavar="MESH.obj",
                   help="draw the first model shown with this skin mesh (OBJ, in the model's "
                   "rest pose, metres; see docs/skin_format.md) instead of its own")
    p.add_argument("--weights", default=None, metavar="W.json",
                   help="the skin's weights file (default: automatic weights; a weights file "
                   "that names its mesh needs no --skin)")
    p.add_argument("--size", default="960x540", help="window size WxH [px] (default 960x540)")
    p.add_argument(
        "--screenshot-dir",
        default=".",
        metavar="DIR",
        help="where F12 screenshots, F9 recordings and Ctrl+S clips go (default: .)",
    )
    p.add_argument("--max-frames", type=int, default=None, help=argparse.SUPPRESS)
    # end-to-end tests: write the final session state as JSON when the window closes
    p.add_argument(
        "--report", default=None, metavar="FILE",
        help="on exit, write the session and view as JSON to FILE (model, q, pins, camera "
        "matrices, window, links_px: each link origin's window pixel; see docs/viewer.md)",
    )
    p.set_defaults(func=run)


def parse_size(text: str) -> tuple[int, int]:
    """A ``WIDTHxHEIGHT`` size in pixels, each 64..8192 (one-line ConfigError otherwise)."""
    from armik.errors import ConfigError

    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size must look like 960x540, got '{text}'") from None
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise ConfigError(f"--size {w}x{h} is outside 64..8192 pixels per side")
    return (w, h)


def default_extensions(directory: str, skins: dict[str, object] | None = None) -> list[object]:
    """The viewer extensions ``armik view`` runs with: the animation timeline (K, Enter, ...),
    F9 window recording, and skins (V); ``skins`` maps model names to skins loaded from files
    (the others: their model file's ``[skin]``, else the built-in hand and humanoid skins)."""
    from armik.viewer.skin_view import SkinExtension
    from armik.viewer.timeline import anim_extensions

    return [*anim_extensions(directory=directory), SkinExtension(skins)]  # type: ignore[arg-type]


def file_skins(models: list[object], first: int, mesh: str | None, weights: str | None
               ) -> dict[str, object]:
    """Skins read now, so a bad file is one line and exit 2 before the window opens: the
    first model's from ``--skin`` / ``--weights``, and every loaded model's ``[skin]``.
    ``models[first]`` is loaded if it is still a name."""
    import armik
    from armik.skin.choose import model_skin_files, skin_for

    if mesh is not None or weights is not None:
        m0 = models[first]
        if isinstance(m0, str):
            models[first] = armik.load_model(m0)
    out: dict[str, object] = {}
    for i, m in enumerate(models):
        if isinstance(m, str):
            continue
        if i == first and (mesh is not None or weights is not None):
            out[m.name] = skin_for(m, mesh, weights)  # type: ignore[attr-defined]
        elif model_skin_files(m) is not None:
            out[m.name] = skin_for(m)  # type: ignore[attr-defined]
    return out


def run(args: argparse.Namespace) -> int:
    """``armik view``: open the interactive viewer on a model; returns the exit status (a
    signal: KeyboardInterrupt once the window has closed, see :mod:`armik.cli.quit_signals`)."""
    from armik.cli.quit_signals import quit_on_signals

    with quit_on_signals() as stop:  # before the models load and SDL starts
        return _run(args, stop)


def _run(args: argparse.Namespace, stop: object) -> int:
    import armik

    size = parse_size(args.size)
    names: list[str] = list(armik.builtin_names())
    models: list[object] = list(names)  # built-ins load when first selected
    models += [armik.load_model(f) for f in args.model_file]
    if args.model is None:
        first = len(names) if args.model_file else names.index("planar3")
    elif args.model in names:
        first = names.index(args.model)
    else:
        models.append(armik.load_model(args.model))
        first = len(models) - 1
    if first >= 9:  # keys 1-9 reach the first nine; keep the requested one reachable
        models.insert(8, models.pop(first))
        first = 8
    skins = file_skins(models, first, args.skin, args.weights)
    from armik.viewer.app import run_viewer

    return run_viewer(
        models,
        extensions=[stop, *default_extensions(args.screenshot_dir, skins)],
        report=args.report,
        size=size,
        max_frames=args.max_frames,
        screenshot_dir=args.screenshot_dir,
        initial_model=first,
    )
