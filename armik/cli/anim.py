"""``armik render`` (a clip as a short video), ``armik replay`` (a clip on the servos) and
``armik record`` (the arm moved by hand, reduced to a clip). Replay and record live in
:mod:`armik.cli.replay`; this module registers all three.

``armik render CLIP -o out.mp4``, headless:

960x540, 30 fps H.264 (imageio-ffmpeg), at most 10 s. A longer clip is refused unless
``--speed S`` (play S times faster) or ``--max-seconds T`` (render only the first T seconds of
the clip) makes it fit. ``--frames DIR`` writes PNG frames instead of (or as well as) the MP4.
The camera frames the whole motion (every pose of the clip stays in view); ``--orbit`` turns
it slowly about the vertical axis (18 deg/s). A progress bar goes to stderr. The MP4 appears
under its name only once complete: a full disk, Ctrl-C or SIGTERM leaves no file there (an
older one is kept), and says so in one line.

``armik replay CLIP --hardware F [--port P]`` plays the clip on the servos of hardware file F
(without --port, and with the file's port empty, on a simulated bus). Before anything moves the
whole spline is checked against the servos' position and velocity limits (and the model's): a
clip that breaks one is refused with the joint, time and value; ``--time-scale S`` slows it by
S (``auto``: just enough to fit the velocity limits). Then a soft move from the present pose to
the first key, playback at the stream rate, ``--loop N`` times, and with ``--return-home`` a
soft move to the model's rest pose. Ctrl-C or SIGTERM stops: torque goes off (unless --hold).

``armik record OUT --hardware F`` switches torque off, reads the present pose at the stream
rate until Ctrl-C (or ``--seconds``) and saves the fewest keyframes that reproduce the
recording within ``--tol-deg`` / ``--tol-mm``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from armik import data
from armik.cli.hardware import (
    add_calibration_arg,
    add_hardware_args,
    add_remote_args,
    add_retries_arg,
    sigterm_as_interrupt,
)
from armik.cli.helptext import add_command
from armik.errors import ArmikError

SIZE = (960, 540)
FPS = 30
MAX_VIDEO_SECONDS = 10.0
ORBIT_RAD_S = math.radians(18.0)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``render``, ``replay`` and ``record`` commands to the subparsers ``sub``."""
    p = add_command(
        sub, "render", help="export a clip as a 960x540 30 fps MP4 (<= 10 s), headless",
        description="""\
Render a clip as a video: 960x540, 30 fps H.264 MP4, at most 10 s, headless (no display
needed). CLIP is a clip file or a name: a shipped clip (desk_arm_pick_place, hand_count,
humanoid_wave, planar10_snake) or a clip in the user folder ($ARMIK_HOME, else
~/.config/armik, in clips/).

A longer clip is refused unless --speed S (play S times faster) or --max-seconds T (only the
first T seconds) makes it fit. --frames DIR writes PNG frames instead of, or as well as, the
MP4. The camera frames the whole motion, from the direction the clip asks for (its [camera])
or the viewer's default; --orbit turns it slowly about the vertical axis (18 deg/s). --title
TEXT opens with a title card and keeps TEXT as a caption. The clip's props (a block the arm
picks up...) are drawn. A progress bar goes to stderr.""",
        example=["armik render humanoid_wave -o wave.mp4",
                 "armik render planar10_snake -o snake.mp4 --speed 2 --orbit",
                 "armik render desk_arm_pick_place -o pick.mp4 --title 'Pick and place'",
                 "armik render my_clip.toml --frames frames/ --model my_arm.urdf"])
    p.add_argument("clip", type=Path, help="clip file (.toml), or a clip name: "
                   + ", ".join(data.names("clips")))
    p.add_argument("-o", "--output", type=Path, help="MP4 file to write")
    p.add_argument("--frames", type=Path, metavar="DIR", help="write PNG frames into DIR")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--speed", type=float, metavar="S", help="play the clip S times faster")
    g.add_argument("--max-seconds", type=float, metavar="T",
                   help="render only the first T seconds of the clip (T <= 10)")
    p.add_argument("--orbit", action="store_true", help="orbit the camera slowly")
    p.add_argument("--title", metavar="TEXT", help="a title card for the first 1.5 s, then "
                   "TEXT as a caption at the bottom")
    p.add_argument("--model", metavar="FILE", help="the model file (.toml/.urdf) the clip was "
                   "made for, when it is not a built-in model")
    p.add_argument("--skin", metavar="MESH.obj", help="draw this skin mesh (OBJ) instead of the "
                   "model's own (its [skin], or the built-in hand / humanoid skin)")
    p.add_argument("--weights", metavar="W.json", help="the skin's weights file (default: "
                   "automatic weights; a weights file naming its mesh needs no --skin)")
    p.add_argument("--no-skin", action="store_true",
                   help="draw the model's primitives, not its skin")
    p.set_defaults(func=run_render)

    p = add_command(
        sub, "replay", help="play a clip on the servos (or a simulated bus), after checking it "
        "against their limits",
        description="""\
Play a clip on the servos of a hardware file; without --port, and with an empty port in the
file, on a simulated bus. CLIP is a clip file or a clip name (see armik render --help).

Before anything moves, the whole spline is checked against the servos' position and velocity
limits and the model's: a clip that breaks one is refused with the joint, time and value.
--time-scale S slows it S times ('auto': just enough to fit the velocity limits). Then a soft
move from the present pose to the first key, playback at the stream rate --loop N times, and
with --return-home a soft move to the rest pose. Ctrl-C or SIGTERM stops; torque goes off
unless --hold.""",
        example=["armik replay desk_arm_pick_place --hardware desk_arm",
                 "armik replay my_clip.toml --hardware desk_arm --port /dev/ttyUSB0 "
                 "--time-scale auto --view"])
    p.add_argument("clip", type=Path, help="clip file (.toml), or a clip name: "
                   + ", ".join(data.names("clips")))
    add_hardware_args(p)
    p.add_argument("--view", action="store_true", help="show the arm in the viewer while it plays")
    p.add_argument("--time-scale", default=None, metavar="S",
                   help="stretch time by S (> 1 is slower), or 'auto' to fit the speed limits")
    p.add_argument("--loop", type=int, default=1, metavar="N", help="play N times (default 1)")
    add_retries_arg(p, stream=True)
    p.add_argument("--return-home", action="store_true",
                   help="finish with a soft move to the model's rest pose")
    p.add_argument("--hold", action="store_true",
                   help="keep torque on at exit (an unbraked arm falls when torque goes off)")
    add_calibration_arg(p)
    add_remote_args(p)
    p.set_defaults(func=run_replay)

    p = add_command(
        sub, "record", help="record the arm moved by hand (torque off) and reduce it to a clip",
        description="Torque off; move the arm by hand. The present pose is read at the stream "
        "rate until Ctrl-C (or --seconds), then reduced to as few keyframes as reproduce it "
        "within the tolerance, and saved as a clip (replay it with armik replay).",
        example=["armik record wave.toml --hardware desk_arm --port /dev/ttyUSB0 --seconds 20"])
    p.add_argument("output", type=Path, help="clip file to write (.toml)")
    add_hardware_args(p)
    p.add_argument("--seconds", type=float, help="stop after this long (default: Ctrl-C)")
    p.add_argument("--tol-deg", type=float, default=0.5,
                   help="largest error of the reduced clip on revolute joints [deg] (0.5)")
    p.add_argument("--tol-mm", type=float, default=0.5,
                   help="largest error on prismatic joints [mm] (0.5)")
    p.add_argument("--interpolation", default="monotone",
                   help="catmull_rom, natural, clamped or monotone (default monotone)")
    add_retries_arg(p, stream=True)
    add_calibration_arg(p)
    p.set_defaults(func=run_record)


@dataclass(frozen=True)
class RenderPlan:
    """Which clip times the video's frames show. ``times`` (n,) [s]; the video lasts n / fps."""

    times: np.ndarray
    fps: int = FPS

    @property
    def seconds(self) -> float:
        """Length of the video [s]."""
        return len(self.times) / self.fps


def plan_frames(start: float, end: float, *, speed: float | None = None,
                max_seconds: float | None = None, fps: int = FPS,
                limit: float = MAX_VIDEO_SECONDS, name: str = "clip") -> RenderPlan:
    """Frame times for a clip spanning [start, end] [s]; refuses what would exceed ``limit``.

    n = round(video seconds * fps) frames, the first showing ``start`` and the last the end of
    the rendered span, evenly spaced; a still clip (one key) gives one second of frames.
    """
    duration = end - start
    if speed is not None and not (speed > 0 and math.isfinite(speed)):
        raise ArmikError(f"--speed {speed} must be a positive number")
    if max_seconds is not None and not (0 < max_seconds <= limit):
        raise ArmikError(f"--max-seconds {max_seconds} must be in (0, {limit:g}]")
    span = duration
    if max_seconds is not None:
        span = min(duration, max_seconds)
    video = span / (speed or 1.0)
    if video > limit + 1e-9:
        raise ArmikError(
            f"{name} lasts {duration:.2f} s, longer than the {limit:g} s a video may last; "
            f"pass --speed {duration / limit:.3g} to fit it, or --max-seconds {limit:g} to cut it")
    if video <= 0.0:
        return RenderPlan(np.full(fps, start), fps)
    n = max(2, int(np.rint(video * fps)))
    return RenderPlan(np.linspace(start, start + span, n), fps)


def clip_camera(model: Any, sampler: Any, times: np.ndarray, size: tuple[int, int] = SIZE,
                *, props: Any = None, view: Any = None) -> Any:
    """A camera aimed at and framing every pose the clip passes through (and its ``props``, a
    PropScene), from ``view`` (a ClipCamera: yaw, pitch) or the viewer's default direction."""
    from armik.viewer.camera import Camera
    from armik.viewer.render import model_bounds

    ts = np.linspace(times[0], times[-1], 24)
    pts = []
    for t in ts:
        poses = model.forward(sampler.pose(t))
        pts.append(model_bounds(model.links, poses))
        if props:
            pts.append(model_bounds(props.links, props.poses(float(t), poses)))
    allpts = np.concatenate(pts)
    cam = Camera()
    extent = allpts.max(axis=0) - allpts.min(axis=0)
    if view is not None:
        cam = replace(cam, yaw=view.yaw, pitch=view.pitch)
    elif extent[2] < 0.25 * max(extent[0], extent[1]):  # a flat motion: look down on it
        cam = replace(cam, pitch=math.radians(55.0))
    return centred(cam.frame(allpts, aspect=size[0] / size[1], margin=1.0), allpts,
                   size[0] / size[1], margin=1.08)


def centred(cam: Any, pts: np.ndarray, aspect: float, margin: float = 1.08,
            rounds: int = 4) -> Any:
    """``cam`` moved (same direction) so the points' projection is centred on the screen and
    spans it, shrunk by ``margin``: framing the bounding box's centre leaves perspective
    pictures off-centre (the near part looks bigger)."""
    ty = math.tan(cam.fov_y / 2.0) / margin
    tx = ty * aspect
    for _ in range(rounds):
        rel = pts - cam.eye
        depth = np.maximum(rel @ cam.forward, 1e-6)
        u, v = (rel @ cam.right) / depth, (rel @ cam.up) / depth
        cu, cv = (u.max() + u.min()) / 2.0, (v.max() + v.min()) / 2.0
        target = np.asarray(cam.target) + cam.distance * (cu * cam.right + cv * cam.up)
        fill = max((u.max() - u.min()) / (2.0 * tx), (v.max() - v.min()) / (2.0 * ty))
        distance = max(cam.distance * (1.0 + 0.8 * (fill - 1.0)), 0.05)
        cam = replace(cam, target=tuple(float(x) for x in target), distance=float(distance))
    return cam


class Progress:
    """A one-line text progress bar on ``stream`` (redrawn at most every 0.1 s)."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None) -> None:
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.perf_counter()
        self._last = -1.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._tenth = -1
        self._open_line = False

    def update(self, done: int) -> None:
        """Redraw for ``done`` of ``total`` frames: in place on a terminal (at most every
        0.1 s), else one line per tenth of the work."""
        now = time.perf_counter()
        tenth = 10 * done // max(self.total, 1)
        if self._tty:
            if done < self.total and now - self._last < 0.1:
                return
        elif tenth == self._tenth:
            return
        self._last, self._tenth = now, tenth
        filled = int(30 * done / max(self.total, 1))
        bar = "#" * filled + "." * (30 - filled)
        end = "\n" if done >= self.total or not self._tty else ""
        start = "\r" if self._tty else ""
        self.stream.write(f"{start}{self.label} [{bar}] {done}/{self.total} frames "
                          f"{now - self.t0:5.1f} s{end}")
        self.stream.flush()
        self._open_line = not end

    def close(self) -> None:
        """End a bar left half drawn on a terminal (an interrupt or an error message then
        starts its own line)."""
        if self._open_line:
            self.stream.write("\n")
            self.stream.flush()
            self._open_line = False


def render_clip(clip_path: Path, output: Path | None, frames_dir: Path | None = None, *,
                speed: float | None = None, max_seconds: float | None = None,
                orbit: bool = False, progress: TextIO | None = None,
                model_file: str | Path | None = None, skin_mesh: str | None = None,
                skin_weights: str | None = None, skin: bool = True,
                title: str | None = None) -> RenderPlan:
    """Render ``clip_path`` to ``output`` (MP4) and/or PNGs in ``frames_dir``; the model wears
    its skin as in the viewer (``skin_mesh`` / ``skin_weights`` files, else the model file's
    ``[skin]``, else the built-in hand / humanoid skin) unless ``skin`` is False; ``title``
    opens with a title card and stays as a caption."""
    import os
    from contextlib import ExitStack

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

    from armik.anim.sampler import ClipSampler
    from armik.model import load_model
    from armik.model.clipfile import load_clip
    from armik.viewer.offscreen import OffscreenRenderer
    from armik.viewer.video import PngFrames, VideoWriter

    if output is None and frames_dir is None:
        raise ArmikError("say where to write: -o OUT.mp4 and/or --frames DIR")
    clip_path = data.resolve("clips", clip_path)  # a clip name: the user's, else a shipped one
    if model_file is not None:
        model = load_model(model_file)
        clip = load_clip(clip_path, model)
    else:
        clip = load_clip(clip_path)
        model = load_model(clip.model)
    if not clip.keys:
        raise ArmikError(f"{clip_path}: the clip has no keys to render")
    if not skin and (skin_mesh is not None or skin_weights is not None):
        raise ArmikError("--no-skin with --skin / --weights: keep one of them")
    from armik.skin.builtin import vertex_colors
    from armik.skin.choose import skin_for

    worn = skin_for(model, skin_mesh, skin_weights) if skin else None  # bad files: one line
    sampler = ClipSampler(clip)
    plan = plan_frames(clip.start, clip.end, speed=speed, max_seconds=max_seconds,
                       name=f"{clip_path}")
    from armik.viewer.props import clip_props

    props = clip_props(model, clip)
    camera = clip_camera(model, sampler, plan.times, props=props, view=clip.camera)
    if title is not None and (not title.strip() or len(title) > 120):
        raise ArmikError("--title must be 1..120 characters of text")
    bar = Progress(len(plan.times), f"render {clip_path.name}", progress)
    # SIGTERM as Ctrl-C, installed before SDL starts (SDL leaves a handler that is not the
    # default alone): either unwinds the stack below, so ffmpeg is stopped and no file is left.
    with ExitStack() as stack:
        stack.callback(bar.close)
        stack.enter_context(sigterm_as_interrupt())
        sinks: list[Any] = []
        if output is not None:
            sinks.append(stack.enter_context(VideoWriter(output, SIZE, plan.fps)))
        if frames_dir is not None:
            sinks.append(stack.enter_context(PngFrames(frames_dir, SIZE)))
        renderer = stack.enter_context(OffscreenRenderer(SIZE))
        skin_view = None
        if worn is not None:  # GL code: imported once the offscreen context exists
            from armik.viewer.skin_view import SkinMesh

            skin_view = SkinMesh(worn, vertex_colors(model, worn))
        caption = None
        if title is not None:
            from armik.viewer.caption import Caption

            caption = Caption(title, SIZE)
        for k, t in enumerate(plan.times):
            cam = camera
            if orbit:
                cam = replace(camera, yaw=camera.yaw + ORBIT_RAD_S * k / plan.fps)
            frame = renderer.render(model, sampler.pose(float(t)), cam, skin=skin_view,
                                    props=props, t=float(t),
                                    bones=False)  # a video shows the bodies, not the skeleton
            if caption is not None:
                frame = caption.apply(frame, k / plan.fps)
            for s in sinks:
                s.write(frame)
            bar.update(k + 1)
    return plan


def run_render(args: argparse.Namespace) -> int:
    """``armik render``: write the clip's video and/or frames; returns the exit status."""
    plan = render_clip(args.clip, args.output, args.frames, speed=args.speed,
                       max_seconds=args.max_seconds, orbit=args.orbit, model_file=args.model,
                       skin_mesh=args.skin, skin_weights=args.weights, skin=not args.no_skin,
                       title=args.title)
    where = " and ".join(str(p) for p in (args.output, args.frames) if p is not None)
    print(f"wrote {len(plan.times)} frames ({plan.seconds:.2f} s at {plan.fps} fps, "
          f"{SIZE[0]}x{SIZE[1]}) to {where}")
    return 0


# --------------------------------------------------------------------------- replay
# (implemented in armik.cli.replay; registered here so `armik replay` sits next to render)


def run_replay(args: argparse.Namespace) -> int:
    """``armik replay``: play a clip on the servos (checked before anything moves); returns the exit
    status."""
    from armik.cli.replay import play, prepare, replay_with_view

    prep = prepare(data.resolve("clips", args.clip), args.hardware,
                   time_scale=args.time_scale, loops=args.loop,
                   calibration=not args.no_calibration)
    kw = dict(port=args.port, loops=args.loop, return_home=args.return_home, hold=args.hold,
              retries=args.retries, remote=args.remote, remote_name=args.remote_name,
              remote_config=args.remote_config)
    rec = replay_with_view(prep, **kw) if args.view else play(prep, **kw)
    state = "stopped early" if rec.stopped else "replayed"
    print(f"{state} {args.clip} ({rec.plan.duration:.2f} s planned, {len(rec.sent)} goals)")
    return 0


def run_record(args: argparse.Namespace) -> int:
    """``armik record``: record the arm moved by hand into a clip file; returns the exit status."""
    from armik.cli.replay import record
    from armik.model.files import check_writable

    check_writable(args.output)  # before the user moves the arm for a minute, not after
    record(args.hardware, args.output, port=args.port, seconds=args.seconds,
           tol_deg=args.tol_deg, tol_m=args.tol_mm / 1000.0, interpolation=args.interpolation,
           calibration=not args.no_calibration, status=sys.stdout, retries=args.retries)
    return 0
