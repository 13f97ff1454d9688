"""``armik view [MODEL] [--model-file F]``: pose models on screen with FK and IK."""

from __future__ import annotations

import argparse

from armik.cli.helptext import add_command


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``view`` command to the subparsers ``sub``."""
    p = add_command(
        sub, "view",
        help="open the interactive viewer (FK sliders, IK pins dragged with the mouse)",
        description="Open the viewer to pose a model: FK with sliders and keys, or IK (Space): "
        "click a link, P pins the point, drag the pin. Keys 1-9 switch between the built-in "
        "models (and the files given with --model-file); H in the window lists every key. "
        "Without a display, set SDL_VIDEODRIVER=offscreen PYOPENGL_PLATFORM=egl.",
        example=["armik view", "armik view humanoid",
                 "armik view --model-file my_arm.urdf --size 1280x720"],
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


def default_extensions(directory: str) -> list[object]:
    """The viewer extensions ``armik view`` runs with: the animation timeline (K, Enter, ...),
    F9 window recording, and skins (V)."""
    from armik.viewer.skin_view import SkinExtension
    from armik.viewer.timeline import anim_extensions

    return [*anim_extensions(directory=directory), SkinExtension()]


def run(args: argparse.Namespace) -> int:
    """``armik view``: open the interactive viewer on a model; returns the exit status."""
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
    from armik.viewer.app import run_viewer

    return run_viewer(
        models,
        extensions=default_extensions(args.screenshot_dir),
        report=args.report,
        size=size,
        max_frames=args.max_frames,
        screenshot_dir=args.screenshot_dir,
        initial_model=first,
    )
