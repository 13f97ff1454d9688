"""Skinning time per frame against vertex count.

Run by hand: ``python3 benchmarks/bench_skinning.py`` (or ``-m benchmarks.bench_skinning``
from the checkout root). Synthetic skin:
V vertices on a tube around a chain of B bones, automatic weights (4 influences per vertex),
every bone moved each frame. Times one ``Skin.deform`` call (positions and normals) for linear
blend (LBS) and dual-quaternion skinning (DQS). Target (issue 7): 10k vertices < 2 ms.
Then the built-in hand and humanoid skins: FK + skinning per frame at random poses.
Prints medians and p95 over the repeats of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's armik

from armik.skin.blend import Skin, SkinMethod
from armik.skin.mesh import tube, vertex_normals
from armik.skin.weights import automatic_weights
from benchmarks._common import median_p95

TARGET_10K_MS = 2.0


def _skin(n_vertices: int, n_bones: int) -> Skin:
    around = 32
    rings = max(2, n_vertices // around)
    length = 0.1 * n_bones
    mesh = tube([[0, 0, 0], [0, 0, length]], [0.03, 0.03], around=around,
                spacing=length / (rings - 1), cap_rings=1)
    z = np.linspace(0.0, length, n_bones + 1)
    a = np.stack([np.zeros(n_bones), np.zeros(n_bones), z[:-1]], axis=1)
    b = np.stack([np.zeros(n_bones), np.zeros(n_bones), z[1:]], axis=1)
    inf = automatic_weights(mesh.vertices, a, b, mesh.faces)
    bind = np.tile(np.eye(4), (n_bones, 1, 1))
    bind[:, :3, 3] = a
    return Skin(mesh.vertices, vertex_normals(mesh.vertices, mesh.faces), mesh.faces,
                tuple(f"bone{i}" for i in range(n_bones)), bind, inf)


def _poses(skin: Skin, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        T = skin.bind_pose.copy()
        ang = rng.uniform(-0.5, 0.5, size=len(T))
        c, s = np.cos(ang), np.sin(ang)
        R = np.zeros((len(T), 3, 3))
        R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s, 1.0, -s, c
        T[:, :3, :3] = R
        out.append(T)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--bones", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"bones={args.bones}, influences<=4, repeats={args.repeats}, float64, with normals")
    print(f"{'vertices':>9} {'method':>6} {'median ms':>10} {'p95 ms':>8} {'us/kvert':>9}"
          f" {'vs 2 ms':>8}")
    for n in (1_000, 10_000, 50_000):
        skin = _skin(n, args.bones)
        poses = _poses(skin, args.repeats, rng)
        for method in (SkinMethod.LINEAR, SkinMethod.DUAL_QUATERNION):
            skin.deform(poses[0], method)  # warm up
            ts = []
            for T in poses:
                t0 = time.perf_counter()
                skin.deform(T, method)
                ts.append(time.perf_counter() - t0)
            med, p95 = median_p95(ts, 1e3)
            name = "LBS" if method is SkinMethod.LINEAR else "DQS"
            print(f"{skin.n_vertices:>9} {name:>6} {med:>10.3f} {p95:>8.3f}"
                  f" {med * 1e6 / skin.n_vertices:>9.1f} {med / TARGET_10K_MS:>7.2f}x")
    builtin_rows(args.repeats)


def builtin_rows(repeats: int) -> None:
    import armik
    from armik.skin.builtin import builtin_skin

    print(f"\nbuilt-in skins: FK + deform (positions and normals), {repeats} random poses")
    print(f"{'model':>9} {'vertices':>9} {'method':>6} {'FK ms':>7} {'skin ms':>8} {'p95 ms':>8}")
    rng = np.random.default_rng(1)
    for name in ("hand", "humanoid"):
        model = armik.load_model(name)
        skin = builtin_skin(model)
        lo, hi = model.limits.sampling_bounds()  # the humanoid's root turns freely
        qs = [lo + rng.random(model.dof) * (hi - lo) for _ in range(repeats)]
        for method in (SkinMethod.LINEAR, SkinMethod.DUAL_QUATERNION):
            t_fk, t_skin = [], []
            for q in qs:
                t0 = time.perf_counter()
                T = model.forward_array(q)
                t1 = time.perf_counter()
                skin.deform(T, method)
                t2 = time.perf_counter()
                t_fk.append(t1 - t0)
                t_skin.append(t2 - t1)
            tag = "LBS" if method is SkinMethod.LINEAR else "DQS"
            fk, _ = median_p95(t_fk, 1e3)
            med, p95 = median_p95(t_skin, 1e3)
            print(f"{name:>9} {skin.n_vertices:>9} {tag:>6} {fk:>7.3f} {med:>8.3f} {p95:>8.3f}")


if __name__ == "__main__":
    main()
