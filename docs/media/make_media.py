"""Regenerate the pictures in README.md and docs/ from the real program, offscreen.

Run from the repository root: ``python3 docs/media/make_media.py`` (needs no display: SDL's
offscreen driver + EGL, as ``armik render`` uses). Every picture is drawn by armik's own code
paths: the viewer window (:class:`armik.viewer.app.ViewerApp` with ``armik view``'s
extensions, driven by the session API as a user's keys and mouse would), ``armik render``'s
frame pipeline for the clips, and ``armik mirror``'s viewer on the simulated servo bus. Poses,
cameras and frame times are fixed, and llvmpipe draws the same pixels each run, so the
output is the same from run to run on the same software stack (checked: two runs, identical
files) -- except ``mirror.png``, whose bus figures (rate, latency) and servo positions are
measured on the running simulated bus. ``python3 docs/media/make_media.py gif`` redraws one
picture (names: viewer, clips, hand, gif, mirror).

Writes into docs/media/ (each file <= 1 MB):

* ``viewer.png``: the viewer in IK mode, the humanoid posed by four pins (README, viewer.md);
* ``pick_place.gif``: the desk arm picking up and placing a block, a 6 s loop, 480x270
  (README);
* ``clips.png``: one frame of each shipped clip (animation.md);
* ``hand_count.png``: the hand counting, four moments (animation.md);
* ``mirror.png``: ``armik demo``: the desk arm mirrored to simulated servos, the servos'
  present pose as the ghost, the bus HUD (hardware.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

MAX_BYTES = 1_000_000
SIZE = (960, 540)


def _save(image: np.ndarray, name: str) -> Path:
    from armik.viewer.capture import save_png

    path = save_png(image, HERE / name)
    print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size / 1e3:.0f} kB)")
    return Path(path)


def _shrink(image: np.ndarray, factor: int) -> np.ndarray:
    """Average ``factor`` x ``factor`` blocks (a clean downscale of an anti-aliased frame)."""
    h, w = image.shape[0] // factor * factor, image.shape[1] // factor * factor
    blocks = image[:h, :w].reshape(h // factor, factor, w // factor, factor, 3)
    return np.asarray(blocks.mean(axis=(1, 3)) + 0.5, dtype=np.uint8)


# ---------------------------------------------------------------------------- the viewer


def viewer_screenshot() -> None:
    """The humanoid in IK mode: both hands and feet pinned, the right hand pulled up."""
    from armik.cli.view import default_extensions
    from armik.control.session import Mode
    from armik.viewer.app import ViewerApp

    with tempfile.TemporaryDirectory() as tmp:
        app = ViewerApp(["humanoid"], extensions=default_extensions(tmp), size=SIZE)
        with app:
            app.keep_pixels = True
            s = app.session
            if s.mode is not Mode.IK:
                s.toggle_mode()
            poses = s.poses()
            for foot in ("foot_l", "foot_r"):
                s.add_pin(foot, (0.0, 0.0, 0.0), poses[foot][:3, 3])
            s.add_pin("hand_r", (0.0, 0.0, -0.08), (0.25, -0.35, 1.45))
            s.add_pin("hand_l", (0.0, 0.0, -0.08), (0.3, 0.25, 1.05))
            s.selected_pin = 2
            for _ in range(90):  # the IK runs a few steps per frame, as when dragging
                app.frame(1.0 / 30.0)
            _save(app.pixels, "viewer.png")


# ---------------------------------------------------------------------------- clips


def _clip_frames(name: str, times: list[float], size: tuple[int, int] = SIZE,
                 title: str | None = None) -> list[np.ndarray]:
    """Frames of a shipped clip at clip ``times`` [s], drawn as ``armik render`` draws them."""
    from armik.anim.sampler import ClipSampler
    from armik.cli.anim import clip_camera, plan_frames
    from armik.model import load_model
    from armik.model.clipfile import load_clip
    from armik.viewer.caption import Caption
    from armik.viewer.offscreen import OffscreenRenderer
    from armik.viewer.props import clip_props

    clip = load_clip(name)
    model = load_model(clip.model)
    sampler = ClipSampler(clip)
    props = clip_props(model, clip)
    plan = plan_frames(clip.start, clip.end, name=name)
    camera = clip_camera(model, sampler, plan.times, size, props=props, view=clip.camera)
    from armik.skin.builtin import vertex_colors
    from armik.skin.choose import skin_for

    worn = skin_for(model, None, None)  # the skin armik render draws (hand, humanoid)
    out = []
    with OffscreenRenderer(size) as r:
        from armik.viewer.skin_view import SkinMesh

        skin = None if worn is None else SkinMesh(worn, vertex_colors(model, worn))
        caption = Caption(title, size, card_s=0.0) if title else None
        for t in times:
            frame = r.render(model, sampler.pose(t), camera, props=props, t=t, bones=False,
                             skin=skin)
            out.append(caption.apply(frame, 10.0) if caption else frame)
    return out


def clips_overview() -> None:
    """One telling frame of each shipped clip, 2 x 2, with its name as a caption."""
    picks = [("desk_arm_pick_place", 4.7, "desk_arm_pick_place: the block carried"),
             ("hand_count", 3.9, "hand_count: three"),
             ("humanoid_wave", 2.0, "humanoid_wave"),
             ("planar10_snake", 5.0, "planar10_snake")]
    tiles = [_shrink(_clip_frames(n, [t], title=c)[0], 2) for n, t, c in picks]
    grid = np.concatenate([np.concatenate(tiles[:2], axis=1),
                           np.concatenate(tiles[2:], axis=1)], axis=0)
    _save(grid, "clips.png")


def hand_strip() -> None:
    """The hand counting: fist, one, three, five."""
    frames = _clip_frames("hand_count", [0.3, 1.5, 3.9, 6.7])
    _save(np.concatenate([_shrink(f, 2) for f in frames], axis=1)[:, :, :], "hand_count.png")


def pick_place_gif() -> None:
    """The desk arm's pick and place, 480x270 at 12.5 fps, looping, as a palette GIF."""
    import imageio_ffmpeg


    fps = 12.5
    times = [float(t) for t in np.arange(1.4, 8.6, 1.0 / fps)]  # reach, grasp, carry, place
    frames = [_shrink(f, 2) for f in _clip_frames("desk_arm_pick_place", times)]
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    out = HERE / "pick_place.gif"
    h, w = frames[0].shape[:2]
    graph = ("split[a][b];[a]palettegen=max_colors=128:stats_mode=full[p];"
             "[b][p]paletteuse=dither=bayer:bayer_scale=4")
    cmd = [exe, "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
           "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", str(fps), "-i", "-",
           "-filter_complex", graph, "-loop", "0", str(out)]
    subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=True)
    print(f"wrote {out.relative_to(ROOT)} ({out.stat().st_size / 1e3:.0f} kB, "
          f"{len(frames)} frames)")


# ---------------------------------------------------------------------------- hardware


def _frames(app: object, seconds: float) -> None:
    """Run the window's frames for ``seconds`` of wall clock (the servos move in real time)."""
    last = time.monotonic()
    end = last + seconds
    while last < end:
        time.sleep(1.0 / 60.0)
        now = time.monotonic()
        app.frame(now - last)  # type: ignore[attr-defined]
        last = now


def mirror_screenshot() -> None:
    """``armik demo``: the desk arm mirrored to the simulated bus, the servos' present pose as
    the ghost catching up with a pose set in the viewer."""
    import armik
    from armik.cli.hardware import bus_port, load_config
    from armik.cli.hardware_view import MirrorExtension
    from armik.hardware.arm import Arm
    from armik.hardware.config import q_index as servo_q_index
    from armik.hardware.link import HardwareLink
    from armik.hardware.stream import Stream
    from armik.viewer.app import ViewerApp

    cfg, catalog = load_config("desk_arm")
    model = armik.load_model(cfg.bus.model)
    with bus_port(cfg, None) as port:
        arm = Arm(cfg, catalog, port=port)
        stream = Stream(arm, lost_after=4)
        with arm:
            link = HardwareLink(stream, servo_q_index(cfg, model), model.dof)
            app = ViewerApp([model], link=link,
                            extensions=[MirrorExtension(link, on_ready=stream.start)], size=SIZE)
            try:
                with app:
                    app.keep_pixels = True
                    for attempt in range(4):  # a loaded host may make the bus hiccup
                        app.session.set_q(model.rest_pose())
                        _frames(app, 3.0)  # torque on, the servos at rest
                        q = model.rest_pose().copy()
                        q[:4] = np.radians([35.0, -25.0, 20.0, 40.0])
                        app.session.set_q(q)
                        _frames(app, 0.5)  # the servos on their way: the ghost lags behind
                        if not app.ctx.active_messages():  # no "did not answer" line shown
                            break
                        print(f"mirror: the bus said {app.ctx.active_messages()}; again "
                              f"({attempt + 1})")
                    _save(app.pixels, "mirror.png")
            finally:
                stream.stop()


PICTURES = {"viewer": viewer_screenshot, "clips": clips_overview, "hand": hand_strip,
            "gif": pick_place_gif, "mirror": mirror_screenshot}


def main() -> int:
    """Write every picture (or those named on the command line: viewer, clips, hand, gif,
    mirror); returns the exit status (1 if one is over 1 MB)."""
    for name in sys.argv[1:] or PICTURES:
        PICTURES[name]()
    too_big = [p for p in HERE.iterdir() if p.suffix in (".png", ".gif")
               and p.stat().st_size > MAX_BYTES]
    for p in too_big:
        print(f"{p.relative_to(ROOT)} is {p.stat().st_size / 1e6:.2f} MB, over 1 MB")
    return 1 if too_big else 0


if __name__ == "__main__":
    sys.exit(main())
