"""``armik render``'s time per frame, split into pose, draw, read-back, flip and encode.

Run by hand: ``python3 benchmarks/bench_render.py [CLIP ...] [--preset P]`` (default: every
shipped clip). Each clip is rendered the way ``armik render`` does (offscreen 960x540, the
clip's camera and props, no skeleton lines) into an H.264 MP4 through
:class:`armik.viewer.video.VideoWriter`, with ``glFinish`` after the draw so each stage's
figure is its own:

* ``pose``: sampling the clip and forward kinematics;
* ``draw``: the scene (shadow pass, floor, model, props, multisample resolve), llvmpipe's
  threads included in the CPU figure;
* ``read``: ``glReadPixels`` into numpy; ``flip``: the offscreen swap;
* ``encode``: handing the frame to ffmpeg (the pipe write; it waits when ffmpeg is behind);
* ``finish``: ffmpeg draining its queue and writing the file after the last frame.

``wall`` figures depend on what else runs on the machine (the load average is printed);
``CPU`` is this process's CPU time per frame (all threads) and ``ffmpeg CPU`` the encoder's,
which contention does not inflate much: their sum over 2 cores bounds the wall time an idle
2-core machine can reach. Target (issue 14): a 10 s clip in under 10 s wall.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

from benchmarks._common import load_average

STAGES = ("pose", "draw", "read", "flip", "encode", "finish")


def _now() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def bench_clip(name: str, preset: str | None, out_dir: Path) -> None:
    """Render clip ``name`` to an MP4 in ``out_dir`` and print its stage table."""
    import pygame
    from OpenGL import GL

    import armik.cli.anim as render
    from armik.anim.sampler import ClipSampler
    from armik.model import load_model
    from armik.model.clipfile import load_clip
    from armik.viewer.offscreen import OffscreenRenderer
    from armik.viewer.props import clip_props
    from armik.viewer.scene import SceneOptions, draw_scene
    from armik.viewer.video import VideoWriter

    clip = load_clip(name)
    model = load_model(clip.model)
    sampler = ClipSampler(clip)
    props = clip_props(model, clip)
    plan = render.plan_frames(clip.start, clip.end, name=name)
    camera = render.clip_camera(model, sampler, plan.times, props=props, view=clip.camera)
    wall = dict.fromkeys(STAGES, 0.0)
    cpu = dict.fromkeys(STAGES, 0.0)

    def add(stage: str, a: tuple[float, float], b: tuple[float, float]) -> None:
        wall[stage] += b[0] - a[0]
        cpu[stage] += b[1] - a[1]

    out = out_dir / f"{name}.mp4"
    ffmpeg0 = _children_cpu()
    start = _now()
    with OffscreenRenderer(render.SIZE) as r:
        writer = VideoWriter(out, render.SIZE, plan.fps)
        if preset is not None:
            writer.PRESET = preset or None
        floor = r.floor_for(model)
        opts = SceneOptions(bones=False)
        with writer:
            for t in plan.times:
                a = _now()
                q = sampler.pose(float(t))
                poses = model.forward(q)
                b = _now()
                draw_scene(r.renderer, model, q, camera, render.SIZE, floor=floor,
                           options=opts, poses=poses, props=props, t=float(t))
                r.renderer.end_scene()
                GL.glFinish()
                c = _now()
                pixels = r.renderer.read_pixels()
                d = _now()
                pygame.display.flip()
                e = _now()
                writer.write(pixels)
                f = _now()
                for stage, x, y in (("pose", a, b), ("draw", b, c), ("read", c, d),
                                    ("flip", d, e), ("encode", e, f)):
                    add(stage, x, y)
            a = _now()
        add("finish", a, _now())
    end = _now()
    n = len(plan.times)
    ffmpeg = _children_cpu() - ffmpeg0
    print(f"{name}: {n} frames ({n / plan.fps:.1f} s of video), preset "
          f"{writer.PRESET or 'medium'}, {out.stat().st_size / 1e6:.2f} MB, "
          f"load {load_average():.1f}")
    print(f"  total wall {end[0] - start[0]:6.2f} s   CPU {end[1] - start[1]:6.2f} s   "
          f"ffmpeg CPU {ffmpeg:6.2f} s   (CPU + ffmpeg) / 2 cores = "
          f"{(end[1] - start[1] + ffmpeg) / 2:5.2f} s")
    print(f"  {'stage':8s} {'wall ms/frame':>14s} {'CPU ms/frame':>13s}")
    for stage in STAGES:
        print(f"  {stage:8s} {1e3 * wall[stage] / n:14.2f} {1e3 * cpu[stage] / n:13.2f}")


def main() -> int:
    """Parse the arguments and benchmark each clip; returns the exit status."""
    from armik import data

    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("clips", nargs="*", help="clip names (default: every shipped clip)")
    parser.add_argument("--preset", default=None,
                        help="libx264 preset to compare ('' for ffmpeg's default, medium)")
    args = parser.parse_args()
    names = args.clips or list(data.names("clips"))
    with tempfile.TemporaryDirectory(prefix="armik-bench-render-") as tmp:
        for name in names:
            bench_clip(name, args.preset, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
