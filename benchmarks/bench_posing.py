"""Posing keeps up with the pointer whatever the frame rate (issue 13 item 3).

Run by hand: ``python3 benchmarks/bench_posing.py`` (``--budget-ms B``, ``--rest-s R``).

The humanoid wave: both feet pinned, the right hand dragged (a direct drag, as a press on the
hand would start) up over 1 s, then waved side to side for 2 s, then the cursor rests. The
cursor moves in window pixels under the default camera at 960x540 and every frame its ray meets
the drag plane (through the pressed point, facing the camera): that is the cursor's view-plane
point. Frames come at 15 and at 60 FPS of simulated time; each frame runs the posing session's
IK on the real clock with its time budget (default 4 ms), exactly as the viewer does. Printed
per rate: the hand's distance to the cursor's view-plane point while waving (median, max, the
share of frames over 5 mm) and after the cursor has rested; the feet's drift; the chest's
tilt; steps and IK time per frame. Target: the two rates' rest distances within 1 mm of each
other.

Measured (load 6-7, 4 ms budget): lag median 0.04 / p95 1.09 / max 1.14 mm at 15 FPS, 0.01 /
1.05 / 1.14 mm at 60 FPS, rest 0.0000 mm at both, chest 0.1 deg. With a 1 ms budget: 0.12 /
1.26 / 1.81 mm and 0.05 / 1.12 / 2.34 mm.

The mid-wave lag this benchmark once showed (a third of the frames up to 69 mm behind at both
rates, median 0.01 mm; main until 4d075d3) was the posture pull, not a local minimum: every
pointer move restarts the pull, so through a wave it never stops; on the inward swing the
fixed-pelvis humanoid's right arm sits at its stops (shoulder y 1.047 and z 1.571 rad, the
wrist at both of its), only the stiff spine and chest can still carry the hand, and the pull
(0.2 of the way back to the drag's start per step, on exactly those joints) balanced the tasks
7 cm short. With the pull off the lag was 6 mm (but the chest leaned 22 deg); a full solve from
a lagging frame took 5 iterations and no restart. Since the humanoid's pelvis floats (4d075d3)
the root turns and shifts where the arm cannot, and the lag is gone at both rates.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import armik
from armik.control.session import PosingSession
from armik.core.transforms import log_so3
from armik.viewer.views import Layout, default_view
from benchmarks._common import load_average, median_p95

SIZE = (960, 540)
UP_S, WAVE_S = 1.0, 2.0
UP_PX, WAVE_PX = 60.0, 20.0


def cursor_at(t: float, start: tuple[float, float]) -> tuple[float, float]:
    """The cursor [px] at time ``t`` [s]: up UP_PX over UP_S, then a sine wave of +-WAVE_PX
    (two periods over WAVE_S), then at rest where the wave ended."""
    x0, y0 = start
    if t <= UP_S:
        return (x0, y0 - UP_PX * t / UP_S)
    tw = min(t - UP_S, WAVE_S)
    return (x0 + WAVE_PX * math.sin(2.0 * math.pi * tw / (WAVE_S / 2.0)), y0 - UP_PX)


def run(fps: float, budget_s: float, rest_s: float) -> dict[str, float]:
    model = armik.load_model("humanoid")
    rest = model.forward(model.rest_pose())
    camera, _ = default_view(model, SIZE, Layout(panel_width=316.0, hud=(420.0, 70.0),
                                                 bottom=160.0))
    s = PosingSession([model], budget_s=budget_s)
    s.toggle_mode()
    for foot in ("foot_l", "foot_r"):
        s.set_pick(foot, (0.0, 0.0, 0.0), s.point_world(foot, (0.0, 0.0, 0.0)))
        s.add_pin()
    # press where the hand's first primitive is drawn: the ray's hit on its surface is the
    # dragged point, as in the viewer
    from armik.viewer.picking import PickScene, geometry_transform

    spec = next(k for k in model.links if k.name == "hand_r")
    centre = (rest["hand_r"] @ geometry_transform(spec.geometry[0]))[:3, 3]
    start = camera.project(centre, SIZE)[:2]
    hit = PickScene.from_links(model.links).pick(camera.pick_ray(*start, SIZE), s.poses())
    assert hit is not None and hit.link == "hand_r", hit
    palm = tuple(float(v) for v in hit.point_link)
    s.begin_direct_drag("hand_r", palm, camera.forward)
    feet0 = {f: s.point_world(f, (0.0, 0.0, 0.0)) for f in ("foot_l", "foot_r")}
    n_frames = round((UP_S + WAVE_S + rest_s) * fps)
    lag, steps, ik_s = [], [], []
    for k in range(n_frames + 1):
        t = k / fps
        x, y = cursor_at(t, start)
        ray = camera.pick_ray(x, y, SIZE)
        s.drag_ray(ray.origin, ray.direction)
        t0 = time.perf_counter()
        steps.append(s.step(time.perf_counter))
        ik_s.append(time.perf_counter() - t0)
        d = float(np.linalg.norm(s.point_world("hand_r", palm) - np.array(s.pins[-1].target)))
        if UP_S < t <= UP_S + WAVE_S:
            lag.append(d)
    end = s.point_world("hand_r", palm)
    cursor_point = np.array(s.pins[-1].target)
    chest = s.link_rotation("chest") @ rest["chest"][:3, :3].T
    return {
        "lag_median_mm": 1e3 * float(np.median(lag)),
        "lag_p95_mm": 1e3 * float(np.percentile(lag, 95)),
        "lag_max_mm": 1e3 * float(np.max(lag)),
        "lag_over_5mm": float(np.mean(np.asarray(lag) > 5e-3)),
        "rest_mm": 1e3 * float(np.linalg.norm(end - cursor_point)),
        "feet_mm": 1e3 * max(float(np.linalg.norm(s.point_world(f, (0.0, 0.0, 0.0)) - p))
                             for f, p in feet0.items()),
        "chest_deg": math.degrees(float(np.linalg.norm(log_so3(chest)))),
        "steps": float(np.mean(steps)),
        "ik_ms": median_p95(ik_s, 1e3)[0],
        "ik_p95_ms": median_p95(ik_s, 1e3)[1],
        "end": end,  # type: ignore[dict-item]
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-ms", type=float, default=4.0)
    ap.add_argument("--rest-s", type=float, default=0.5, help="rest after the wave [s]")
    args = ap.parse_args(argv)
    print(f"humanoid wave, IK budget {args.budget_ms:g} ms/frame, cursor rests {args.rest_s} s, "
          f"load {load_average():.1f}")
    print(f"{'FPS':>4} {'lag med mm':>10} {'lag p95 mm':>10} {'lag max mm':>10} {'rest mm':>8} "
          f"{'feet mm':>8} "
          f"{'>5 mm':>6} {'chest deg':>9} {'steps/fr':>8} {'IK ms':>6} {'IK p95':>6}")
    ends = {}
    for fps in (15.0, 60.0):
        r = run(fps, args.budget_ms / 1e3, args.rest_s)
        ends[fps] = r.pop("end")
        print(f"{fps:4.0f} {r['lag_median_mm']:10.2f} {r['lag_p95_mm']:10.2f} "
              f"{r['lag_max_mm']:10.2f} "
              f"{r['rest_mm']:8.4f} {r['feet_mm']:8.4f} {r['lag_over_5mm']:6.0%} "
              f"{r['chest_deg']:9.2f} "
              f"{r['steps']:8.1f} {r['ik_ms']:6.2f} {r['ik_p95_ms']:6.2f}")
    gap = 1e3 * float(np.linalg.norm(ends[15.0] - ends[60.0]))
    print(f"hand at rest, 15 FPS vs 60 FPS: {gap:.4f} mm apart (target < 1 mm)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
