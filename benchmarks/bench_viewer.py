"""Viewer frame time, split into IK step, picking, UI and rendering, while dragging pins.

Run by hand: ``python3 benchmarks/bench_viewer.py`` (or ``-m benchmarks.bench_viewer``; add
``--frames N``, ``--size WxH``). Uses the real window loop
(:class:`armik.viewer.app.ViewerApp`) on SDL's offscreen driver (EGL, llvmpipe on machines
without a GPU): pins are added by clicking links with posted mouse events, then one pin is
dragged in a circle by posted MOUSEMOTION events, one
per frame, exactly as a user would drag it.

Scenarios (issue 4): planar10 with one pin dragged; humanoid with four pins (hands and feet),
one hand dragged; every other built-in model with its tip pinned and dragged. The viewer runs
with ``armik view``'s extensions (timeline, skin), so the hand and the humanoid are drawn with
their skins, as a user sees them. Target: >= 60 frames per second at 960x540 for every model
while dragging, IK step < 10% of the frame.

A second table splits the renderer's own work (issue 14's shader pipeline) per stage, drawn
offscreen with ``glFinish`` after each stage so each figure is that stage's CPU time (all
threads, llvmpipe's included): shadow pass, background (clear of the 4x multisampled target
with the floor and grid, or from the second frame of a still camera their copy), floor (the
shadow on it), model (primitives or skin), resolve of the samples, read-back.
A third table is the idle cost: the real loop (``ViewerApp.run``) with the window open and
nothing changing, CPU % of one core over ``--idle`` seconds (target < 5 %).
Prints medians and p95 over the frames of one run; ``pick`` also times one hover ray cast per
frame (what moving the mouse without dragging costs); ``other`` is the rest of the frame (event
handling, extensions, and on a loaded machine the time the process was not scheduled).
``render`` includes ``flip``; llvmpipe rasterises on its own threads, so with 2 cores shared by
other processes the wall-clock figures vary by +-30% or more between runs (the load average is
printed). ``CPU`` is the process's CPU time per frame (all threads), which contention does not
inflate: ``CPU FPS`` = 1000 / CPU ms is what the frame costs, the rate an idle core reaches.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

TARGET_FPS = 60.0
TARGET_IK_SHARE = 0.10


def _post(pygame, kind, pos, button=1):
    pos = (int(np.rint(pos[0])), int(np.rint(pos[1])))
    if kind == "down":
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=button, pos=pos))
    elif kind == "up":
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, button=button, pos=pos))
    else:
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=pos, rel=(0, 0),
                                             buttons=(1, 0, 0)))


def _pin_links(model, n_pins: int) -> list[str]:
    names = list(model.link_names)
    if n_pins == 1:
        return [names[-1]]
    leaves = [n for n in names if n not in {j.parent for j in model.joints}]
    prefer = [n for n in leaves if any(k in n.lower() for k in ("hand", "foot", "wrist", "ankle"))]
    picked = (prefer + [n for n in leaves if n not in prefer] + names[::-1])[:n_pins]
    return list(dict.fromkeys(picked))[:n_pins]


def run_scenario(app, index: int, n_pins: int, frames: int) -> dict[str, np.ndarray] | None:
    import pygame

    from armik.control.session import Mode

    s = app.session
    try:
        s.select_model(index)
    except Exception as err:  # a model that does not load is reported, not fatal
        print(f"  {s.model_names()[index]}: cannot load ({err})")
        return None
    app.model_changed()
    if s.mode is not Mode.IK:
        s.toggle_mode()
    for _ in range(3):
        app.frame(1 / 60)
    for link in _pin_links(s.model, n_pins):
        point = np.zeros(3)
        geoms = next(lk.geometry for lk in s.model.links if lk.name == link)
        if geoms:
            point = np.array(geoms[0].xyz, dtype=float)
        x, y, _ = app.camera.project(s.point_world(link, point), app.size)
        _post(pygame, "down", (x, y))
        _post(pygame, "up", (x, y))
        app.frame(1 / 60)
        if s.pick is None or s.pick.link != link:  # hidden behind another link: pin directly
            s.add_pin(link, point)
        else:
            s.add_pin()
    dragged = len(s.pins) - 1
    tx, ty, _ = app.camera.project(np.array(s.pins[dragged].target), app.size)
    _post(pygame, "down", (tx, ty))
    app.frame(1 / 60)
    assert s.drag is not None, "the drag did not start"
    rows = {k: [] for k in ("total", "ik", "pick", "ui", "render", "cpu")}
    scene = app.pick_scene
    radius = 60.0
    warmup = 30  # llvmpipe compiles its shaders for new GL states during the first frames
    for i in range(-warmup, frames):
        a = 2 * math.pi * i / 120.0
        _post(pygame, "move", (tx + radius * (math.cos(a) - 1), ty + radius * math.sin(a)))
        c0 = time.process_time()
        t0 = time.perf_counter()
        app.frame()
        t1 = time.perf_counter()
        ray = app.camera.pick_ray(app.size[0] / 3, app.size[1] / 2, app.size)
        scene.pick(ray, s.model.forward(s.q))  # what hover picking adds
        hover = time.perf_counter() - t1
        cpu = time.process_time() - c0
        t = app.times
        if i < 0:
            continue
        rows["total"].append(t1 - t0 + hover)
        rows["ik"].append(t.ik)
        rows["pick"].append(t.pick + hover)
        rows["ui"].append(t.ui)
        rows["render"].append(t.render)
        rows["cpu"].append(cpu)
    _post(pygame, "up", (tx, ty))
    app.frame(1 / 60)
    return {k: 1000.0 * np.asarray(v) for k, v in rows.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=240)
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--idle", type=float, default=10.0, metavar="S",
                        help="seconds of idle window per model for the idle CPU table (0: skip)")
    parser.add_argument("--only-idle", action="store_true", help="only the idle CPU table")
    args = parser.parse_args()
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's armik
    import armik
    from armik.viewer.app import ViewerApp
    from benchmarks._common import load_average

    w, h = (int(v) for v in args.size.split("x"))
    names = list(armik.builtin_names())
    if args.only_idle:
        idle_cpu(names, (w, h), args.idle)
        return 0
    plan = [("planar10", 1), ("humanoid", 4)] + [(n, 1) for n in names if n != "planar10"]
    print(f"viewer frame time at {w}x{h}, offscreen (SDL offscreen + EGL), {args.frames} "
          f"frames each, one pin dragged per frame; times in ms (median / p95)")
    print(f"{'model':10} {'pins':>4} {'frame':>13} {'FPS':>5} {'IK':>11} {'IK %':>5} "
          f"{'pick':>11} {'UI':>11} {'render':>11} {'other':>6} {'CPU':>6} {'CPU FPS':>7}  target")
    import tempfile

    from armik.cli.view import default_extensions

    shots = tempfile.mkdtemp(prefix="armik_bench_")
    app = ViewerApp(names, size=(w, h), extensions=default_extensions(shots))
    with app:
        for name, n_pins in plan:
            if name not in names:
                continue
            r = run_scenario(app, names.index(name), n_pins, args.frames)
            if r is None:
                continue
            med = {k: float(np.median(v)) for k, v in r.items()}
            p95 = {k: float(np.percentile(v, 95)) for k, v in r.items()}
            fps = 1000.0 / med["total"]
            share = med["ik"] / med["total"]
            ok = fps >= TARGET_FPS and share < TARGET_IK_SHARE
            cell = {k: f"{med[k]:5.2f}/{p95[k]:5.2f}" for k in med}
            parts = r["ik"] + r["pick"] + r["ui"] + r["render"]
            other = float(np.median(r["total"] - parts))  # events, link, extensions, scheduling
            print(f"{name:10} {len(app.session.pins):>4} {cell['total']:>13} {fps:5.0f} "
                  f"{cell['ik']:>11} {100 * share:4.1f}% {cell['pick']:>11} {cell['ui']:>11} "
                  f"{cell['render']:>11} {other:6.2f} {med['cpu']:6.2f} {1000 / med['cpu']:7.0f}  "
                  f"{'ok' if ok else 'MISSED'}")
    print(f"target: >= {TARGET_FPS:.0f} FPS and IK < {100 * TARGET_IK_SHARE:.0f}% of the frame; "
          f"load average now {load_average():.1f} on {os.cpu_count()} cores")
    render_split(names, (w, h), max(20, args.frames // 4))
    print(f"load average now {load_average():.1f} on {os.cpu_count()} cores")
    if args.idle > 0:
        idle_cpu(names, (w, h), args.idle)
    return 0


SPLIT = ("shadow", "backgr", "floor", "model", "resolve", "read")


def render_split(names, size, frames: int) -> None:
    """The renderer's stages, CPU ms per frame (median), each closed with glFinish."""
    from OpenGL import GL

    import armik
    from armik.viewer.extension import ViewerContext
    from armik.viewer.offscreen import OffscreenRenderer, default_camera
    from armik.viewer.skin_view import SkinExtension

    print(f"\nrenderer split at {size[0]}x{size[1]}, offscreen, {frames} frames each; CPU ms per "
          f"frame (median), every stage closed with glFinish")
    print(f"{'model':14} " + " ".join(f"{k:>7}" for k in SPLIT) + f" {'total':>7} {'CPU FPS':>7}")
    with OffscreenRenderer(size) as r:
        R = r.renderer
        for name in names:
            model = armik.load_model(name)
            q = model.rest_pose()
            poses = model.forward(q)
            floor = r.floor_for(model)
            cam = default_camera(model, size)
            skin = SkinExtension()
            ctx = ViewerContext(session=_Session(model, q, poses), camera=cam, frame_size=size)
            ctx.renderer = R
            skin.update(0.0, ctx)
            label = name + (" (skin)" if not ctx.show_model else "")
            rows: dict[str, list[float]] = {k: [] for k in SPLIT}
            centre = np.asarray(floor.centre)
            for i in range(frames + 5):
                GL.glFinish()
                marks = [time.process_time()]
                R.shadow_pass(model.links, poses, floor.z, centre, floor.half_extent)
                GL.glFinish()
                marks.append(time.process_time())
                R.begin_frame(cam, size, (floor.z, floor.centre, floor.half_extent))
                GL.glFinish()
                marks.append(time.process_time())
                R.draw_floor(floor.z, centre, floor.half_extent, shadow=True)
                GL.glFinish()
                marks.append(time.process_time())
                if ctx.show_model:
                    R.draw_model(model.links, poses)
                skin.draw_scene(ctx)
                GL.glFinish()
                marks.append(time.process_time())
                R.end_scene()
                GL.glFinish()
                marks.append(time.process_time())
                R.read_pixels()
                marks.append(time.process_time())
                import pygame

                pygame.display.flip()
                if i >= 5:  # the first frames compile llvmpipe's shader variants
                    for k, a, b in zip(SPLIT, marks, marks[1:]):
                        rows[k].append(1000.0 * (b - a))
            med = {k: float(np.median(v)) for k, v in rows.items()}
            total = sum(med.values())
            print(f"{label:14} " + " ".join(f"{med[k]:7.2f}" for k in SPLIT)
                  + f" {total:7.2f} {1000.0 / total:7.0f}")


TARGET_IDLE_CPU = 5.0  # [% of a core]


def idle_cpu(names, size, seconds: float) -> None:
    """CPU used by the real window loop (``ViewerApp.run``, the loop ``armik view`` runs)
    while nothing changes: each model is shown for ``seconds`` [s] of wall time, the first
    second (the default view settling) not counted; QUIT is posted from a timer thread.
    Process CPU time (all threads, llvmpipe's included) from ``resource.getrusage``."""
    import resource
    import tempfile
    import threading

    import pygame

    from armik.cli.view import default_extensions
    from armik.viewer.app import ViewerApp

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    print(f"\nidle: the window open and nothing changing, {seconds:.0f} s each, CPU % of one "
          f"core (target < {TARGET_IDLE_CPU:.0f} %)")
    print(f"{'model':10} {'CPU %':>6} {'frames drawn':>12} {'loops':>6}  target")
    shots = tempfile.mkdtemp(prefix="armik_bench_idle_")
    for name in ("humanoid", "hand", "desk_arm", "planar10"):
        if name not in names:
            continue
        app = ViewerApp(names, size=size, extensions=default_extensions(shots),
                        initial_model=names.index(name))
        marks: dict[str, tuple[float, float, int, int]] = {}

        def mark(key: str, app=app, marks=marks) -> None:
            marks[key] = (time.perf_counter(), cpu(), app.frames_drawn, app.frames)
            if key == "end":
                pygame.event.post(pygame.event.Event(pygame.QUIT))

        with app:
            timers = [threading.Timer(1.0, mark, ("start",)),
                      threading.Timer(1.0 + seconds, mark, ("end",))]
            for t in timers:
                t.start()
            app.run()
            for t in timers:
                t.join()
        (w0, c0, d0, f0), (w1, c1, d1, f1) = marks["start"], marks["end"]
        share = 100.0 * (c1 - c0) / (w1 - w0)
        print(f"{name:10} {share:6.1f} {d1 - d0:12d} {f1 - f0:6d}  "
              f"{'ok' if share < TARGET_IDLE_CPU else 'MISSED'}")


class _Session:
    def __init__(self, model, q, poses):
        self.model, self.q, self._poses = model, q, poses

    def poses(self):
        return self._poses


if __name__ == "__main__":
    raise SystemExit(main())
