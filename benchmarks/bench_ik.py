"""IK benchmark (run by hand): ``python3 benchmarks/bench_ik.py [--n 500] [--seed 0]``.

For each chain: N random reachable targets (the end link's origin at random joint vectors within
limits, fixed seed), each solved from the rest pose with ``armik.solve_ik`` (default tolerance
1e-6 m). Prints success rates at 1e-4 m and 1e-6 m (q within limits), median and p95 solve
time and median iterations; then the cost of one ``armik.ik_step`` on planar10 with one pin and
on humanoid with four pins (both hands, both feet). All figures come from this one run.

Then (issue 12) full 6-DoF poses (``armik.full_pose``: Pin + Orient of the end link) on UR5 and
Panda, success at 1e-6 m and 1e-6 rad; the natural-posture case (humanoid: both feet pinned
where they rest, the right hand pinned at random reachable points above its shoulder) with the
largest chest/pelvis turn [deg]; and one ``ik_step`` with the four pins plus a Posture.

Peers, side by side in the same run (benchmarks/peers.py, built from the same models; each
checked against armik's FK first): roboticstoolbox's C++ ``ik_LM`` on the same goals from the
same start (position mask, then the full mask for full poses), and pinocchio's stacked-Jacobian
step on the same moving targets. They are not armik dependencies: run this in a scratch venv
that has them (``pip install roboticstoolbox-python pin``) with the checkout on PYTHONPATH;
without them (or with ``--no-peers``) their columns read n/a.

Targets (issue 12): success >= 99.8 % at 1e-6 m on every chain, median <= 2x ik_LM in the same
run (planar3, planar10, desk_arm = OpenManipulator-X, UR5, Panda); full pose on UR5 and Panda
>= 99.8 % at 1e-6 m and 1e-6 rad, median <= 2x ik_LM full mask; one ik_step <= 0.5x
pinocchio's step on planar10 (1 pin) and the humanoid (4 pins).

armik's figures are those of the compiled path (``--jit 1``, loaded before the first figure;
``--jit 0`` for the float path, ``--jit auto`` for what a user's session gets).

Times are wall clock (``perf_counter``) and, because the machine may be shared, also CPU time of
this process (``process_time``), which excludes the time other processes held the CPU (for the
peers too: "cpu ratio" compares CPU medians, "ratio" wall-clock medians); the load
average at the start and at the end is printed with the tables. On a loaded box the p95 figures
move from run to run by tens of percent: compare versions in alternating runs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # this checkout's armik, not an installed one

import numpy as np  # noqa: E402

import armik  # noqa: E402
from armik.core import jit  # noqa: E402
from armik.core.transforms import log_so3  # noqa: E402
from benchmarks import peers  # noqa: E402
from benchmarks._common import load_average, median_p95  # noqa: E402

CHAINS = (
    ("planar3", "planar3", "tip"),
    ("planar10", "planar10", "tip"),
    ("desk_arm", "desk_arm", "end_effector_link"),
    ("ur5 (URDF)", str(HERE / "urdf" / "ur5.urdf"), "tool0"),
    ("panda (URDF)", str(HERE / "urdf" / "panda.urdf"), "tool0"),
)

HUMANOID_PINS = ("hand_l", "hand_r", "foot_l", "foot_r")


def _peer_ok(model: armik.Model, link: str, q: np.ndarray | None, T: np.ndarray,
             full: bool) -> bool:
    """A peer's answer within armik's limits (1e-9) and 1e-6 m (and 1e-6 rad when ``full``)."""
    if q is None:
        return False
    qa = model.rest_pose()
    qa[list(model.moving_entries(link))] = q
    if not np.all((qa >= model.limits.lower - 1e-9) & (qa <= model.limits.upper + 1e-9)):
        return False
    got = model.forward(np.clip(qa, model.limits.lower, model.limits.upper))[link]
    ok = float(np.linalg.norm(got[:3, 3] - T[:3, 3])) <= 1e-6
    return ok and (not full or float(np.linalg.norm(log_so3(T[:3, :3] @ got[:3, :3].T))) <= 1e-6)


def bench_chain(label: str, source: str, link: str, n: int, seed: int,
                rtb: bool = False) -> dict[str, float]:
    model = armik.load_model(source)
    rng = np.random.default_rng(seed)
    q_rest = model.rest_pose()
    lo, hi = model.limits.lower, model.limits.upper
    goals = [model.forward(rng.uniform(lo, hi))[link] for _ in range(n)]
    ets = peers.ets_for(model, link) if rtb else None
    cols = list(model.moving_entries(link))
    times, cpu, iters, ptimes, pcpu = [], [], [], [], []
    ok4 = ok6 = pok = 0
    for T in goals:
        target = T[:3, 3]
        pins = [armik.Pin(link, (0.0, 0.0, 0.0), target)]
        c0 = time.process_time()
        t0 = time.perf_counter()
        res = armik.solve_ik(model, pins, q_rest)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        iters.append(res.iterations)
        inside = model.limits.contains(res.q)
        err = float(np.linalg.norm(model.forward(res.q)[link][:3, 3] - target))
        ok4 += inside and err <= 1e-4
        ok6 += inside and err <= 1e-6
        if ets is not None:
            c0 = time.process_time()
            t0 = time.perf_counter()
            qp = peers.ik_lm(ets, T, q_rest[cols], full=False)
            ptimes.append(time.perf_counter() - t0)
            pcpu.append(time.process_time() - c0)
            pok += _peer_ok(model, link, qp, T, full=False)
    return {
        "label": label,
        "dof": model.dof,
        "ok4": 100.0 * ok4 / n,
        "ok6": 100.0 * ok6 / n,
        **dict(zip(("med_ms", "p95_ms"), median_p95(times, 1e3))),
        **dict(zip(("cpu_med_ms", "cpu_p95_ms"), median_p95(cpu, 1e3))),
        "iters": statistics.median(iters),
        "rtb_ms": median_p95(ptimes, 1e3)[0] if ptimes else math.nan,
        "rtb_cpu_ms": median_p95(pcpu, 1e3)[0] if pcpu else math.nan,
        "rtb_ok": 100.0 * pok / n if ptimes else math.nan,
    }


def bench_step(source: str, links: tuple[str, ...], reps: int, seed: int, pin: bool = False
               ) -> tuple[float, float, float, float, float, float]:
    """Median and p95 [us] of one ik_step towards moving targets near the current pose (wall
    clock, then CPU time), and the medians (wall, CPU) of pinocchio's stacked-Jacobian step on
    the same targets (NaN without pinocchio)."""
    model = armik.load_model(source)
    rng = np.random.default_rng(seed)
    q = model.rest_pose()
    poses = model.forward(q)
    base = [poses[lk][:3, 3] for lk in links]
    peer = peers.PinStep(model, links) if pin else None
    qp = peer.q(q) if peer is not None else None
    times, cpu, ptimes, pcpu = [], [], [], []
    for i in range(reps):
        offs = 0.05 * np.sin(0.01 * i + np.arange(len(links)))[:, None] * rng.normal(size=(1, 3))
        targets = [b + o for b, o in zip(base, offs)]
        pins = [armik.Pin(lk, (0.0, 0.0, 0.0), t) for lk, t in zip(links, targets)]
        c0 = time.process_time()
        t0 = time.perf_counter()
        q = armik.ik_step(model, pins, q, damping=1e-3)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if peer is not None:
            c0 = time.process_time()
            t0 = time.perf_counter()
            qp = peer.step(qp, targets, 1e-3)
            ptimes.append(time.perf_counter() - t0)
            pcpu.append(time.process_time() - c0)
    pmed = median_p95(ptimes, 1e6)[0] if ptimes else math.nan
    pcmed = median_p95(pcpu, 1e6)[0] if pcpu else math.nan
    return (*median_p95(times, 1e6), *median_p95(cpu, 1e6), pmed, pcmed)


def bench_full_pose(label: str, source: str, link: str, n: int, seed: int, rtb: bool = False
                    ) -> dict[str, float]:
    """Full 6-DoF targets (the end link's pose at random q within limits) from the rest pose;
    rtb's ik_LM with the full mask on the same goals."""
    model = armik.load_model(source)
    rng = np.random.default_rng(seed)
    lo, hi = model.limits.lower, model.limits.upper
    goals = [model.forward(rng.uniform(lo, hi))[link] for _ in range(n)]
    ets = peers.ets_for(model, link) if rtb else None
    cols = list(model.moving_entries(link))
    times, cpu, iters, ptimes, pcpu = [], [], [], [], []
    ok = pok = 0
    for T in goals:
        tasks = list(armik.full_pose(link, T))
        c0 = time.process_time()
        t0 = time.perf_counter()
        res = armik.solve_ik(model, tasks, model.rest_pose())
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        iters.append(res.iterations)
        got = model.forward(res.q)[link]
        d = float(np.linalg.norm(got[:3, 3] - T[:3, 3]))
        a = float(np.linalg.norm(log_so3(T[:3, :3] @ got[:3, :3].T)))
        ok += model.limits.contains(res.q) and d <= 1e-6 and a <= 1e-6
        if ets is not None:
            c0 = time.process_time()
            t0 = time.perf_counter()
            qp = peers.ik_lm(ets, T, model.rest_pose()[cols], full=True)
            ptimes.append(time.perf_counter() - t0)
            pcpu.append(time.process_time() - c0)
            pok += _peer_ok(model, link, qp, T, full=True)
    return {"label": label, "dof": model.dof, "ok": 100.0 * ok / n,
            **dict(zip(("med_ms", "p95_ms"), median_p95(times, 1e3))),
            **dict(zip(("cpu_med_ms", "cpu_p95_ms"), median_p95(cpu, 1e3))),
            "iters": statistics.median(iters),
            "rtb_ms": median_p95(ptimes, 1e3)[0] if ptimes else math.nan,
            "rtb_cpu_ms": median_p95(pcpu, 1e3)[0] if pcpu else math.nan,
            "rtb_ok": 100.0 * pok / n if ptimes else math.nan}


def _turn_deg(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(log_so3(B[:3, :3] @ A[:3, :3].T))))


def bench_natural_posture(n: int, seed: int) -> dict[str, float]:
    """Humanoid: feet pinned at rest, the right hand at random points above its shoulder."""
    model = armik.load_model("humanoid")
    q0 = model.rest_pose()
    rest = model.forward(q0)
    rng = np.random.default_rng(seed)
    shoulder = rest["upper_arm_r"][:3, 3]
    times = []
    ok = 0
    worst = 0.0
    for _ in range(n):
        hand = shoulder + np.array([rng.uniform(0.0, 0.2), rng.uniform(-0.15, 0.05),
                                    rng.uniform(0.3, 0.5)])
        pins = [armik.Pin("foot_l", (0, 0, 0), rest["foot_l"][:3, 3]),
                armik.Pin("foot_r", (0, 0, 0), rest["foot_r"][:3, 3]),
                armik.Pin("hand_r", (0, 0, 0), hand)]
        t0 = time.perf_counter()
        res = armik.solve_ik(model, pins, q0)
        times.append(time.perf_counter() - t0)
        got = model.forward(res.q)
        turn = max(_turn_deg(rest[lk], got[lk]) for lk in ("chest", "pelvis"))
        worst = max(worst, turn)
        ok += res.converged and max(res.errors) <= 1e-3 and turn <= 10.0
    med, p95 = median_p95(times, 1e3)
    return {"ok": 100.0 * ok / n, "med_ms": med, "p95_ms": p95, "worst_deg": worst}


def bench_crouch(n: int, seed: int) -> dict[str, float]:
    """Humanoid on its floating root: feet pinned at rest, the pelvis pinned 0.15 m lower (the
    first case), then random crouches 0.05-0.3 m down with a weight shift of up to 5 cm."""
    model = armik.load_model("humanoid")
    q0 = model.rest_pose()
    rest = model.forward(q0)
    rng = np.random.default_rng(seed)
    feet = [armik.Pin(f, (0, 0, 0), rest[f][:3, 3]) for f in ("foot_l", "foot_r")]
    times = []
    ok = 0
    worst_mm = 0.0
    worst_deg = 0.0
    for i in range(n):
        drop = np.array([0.0, 0.0, -0.15]) if i == 0 else np.array(
            [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), -rng.uniform(0.05, 0.3)])
        pins = [*feet, armik.Pin("pelvis", (0, 0, 0), rest["pelvis"][:3, 3] + drop)]
        t0 = time.perf_counter()
        res = armik.solve_ik(model, pins, q0)
        times.append(time.perf_counter() - t0)
        got = model.forward(res.q)
        miss = max(float(np.linalg.norm(got[p.link][:3, 3] - p.target)) for p in pins)
        worst_mm = max(worst_mm, 1e3 * miss)
        worst_deg = max(worst_deg, _turn_deg(rest["chest"], got["chest"]))
        ok += res.converged and miss <= 1e-3
    med, p95 = median_p95(times, 1e3)
    return {"ok": 100.0 * ok / n, "med_ms": med, "p95_ms": p95, "worst_mm": worst_mm,
            "worst_deg": worst_deg}


def bench_posture_step(reps: int, seed: int) -> tuple[float, float]:
    """One ik_step on the humanoid: four pins and a Posture towards the rest pose."""
    model = armik.load_model("humanoid")
    rng = np.random.default_rng(seed)
    q = model.rest_pose()
    poses = model.forward(q)
    base = [poses[lk][:3, 3] for lk in HUMANOID_PINS]
    posture = armik.Posture(model.rest_pose(), 1e-2)
    times = []
    for i in range(reps):
        offs = 0.05 * np.sin(0.01 * i + np.arange(4))[:, None] * rng.normal(size=(1, 3))
        tasks = [armik.Pin(lk, (0, 0, 0), b + o) for lk, b, o in zip(HUMANOID_PINS, base, offs)]
        t0 = time.perf_counter()
        q = armik.ik_step(model, [*tasks, posture], q, damping=1e-3)
        times.append(time.perf_counter() - t0)
    return median_p95(times, 1e6)


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}x" if math.isfinite(b) and b > 0 else "n/a"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=500, help="targets per chain")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3000, help="ik_step calls per step benchmark")
    ap.add_argument("--n-pose", type=int, default=200, help="targets per full-pose chain")
    ap.add_argument("--no-peers", action="store_true", help="armik's figures only")
    ap.add_argument("--jit", choices=("1", "0", "auto"), default="1",
                    help="compiled IK (armik.core.jit): loaded before the first figure (1, the "
                         "default), never (0: the float path), or as a user gets it (auto)")
    args = ap.parse_args()
    jit.set_mode(args.jit)
    t0 = time.perf_counter()
    ready = jit.kernels() is not None
    state = jit.status()
    print(f"compiled IK: --jit {args.jit}: " + (
        f"loaded in {time.perf_counter() - t0:.2f} s before the figures" if ready else
        f"not loaded ({state['failed'] or 'auto: after ' + str(jit.AUTO_AFTER_S) + ' s of IK'})"
    ))
    have = {} if args.no_peers else peers.available()
    rtb, pin = "rtb" in have, "pin" in have
    load = load_average()
    print(f"armik IK benchmark: {args.n} random reachable targets per chain, seed {args.seed}, "
          f"solve_ik from the rest pose, tol 1e-6 m; {os.cpu_count()} CPUs, load {load:.2f}")
    print("peers in this run: " + (", ".join(f"{'roboticstoolbox' if k == 'rtb' else 'pinocchio'}"
                                             f" {v}" for k, v in have.items()) or "none"))
    head = (f"{'chain':<14}{'dof':>4}{'ok@1e-4':>9}{'ok@1e-6':>9}{'median ms':>11}"
            f"{'p95 ms':>8}{'cpu med':>9}{'med iters':>11}{'rtb ms':>9}{'rtb cpu':>9}"
            f"{'rtb ok':>8}{'ratio':>8}{'cpu ratio':>10}")
    print(head)
    print("-" * len(head))
    for label, source, link in CHAINS:
        r = bench_chain(label, source, link, args.n, args.seed, rtb)
        print(f"{r['label']:<14}{r['dof']:>4}{r['ok4']:>8.1f}%{r['ok6']:>8.1f}%"
              f"{r['med_ms']:>11.3f}{r['p95_ms']:>8.3f}{r['cpu_med_ms']:>9.3f}"
              f"{r['iters']:>11.0f}{peers.finite(r['rtb_ms']):>9}"
              f"{peers.finite(r['rtb_cpu_ms']):>9}{r['rtb_ok']:>7.1f}%"
              f"{_ratio(r['med_ms'], r['rtb_ms']):>8}"
              f"{_ratio(r['cpu_med_ms'], r['rtb_cpu_ms']):>10}", flush=True)
    print("targets: ok@1e-6 >= 99.8 %, median <= 2x rtb ik_LM (position mask) in this run")
    print()
    head = (f"{'one ik_step':<30}{'median us':>11}{'p95 us':>8}{'cpu med':>9}{'cpu p95':>9}"
            f"{'pin us':>9}{'pin cpu':>9}{'ratio':>8}{'cpu ratio':>10}")
    print(head)
    print("-" * len(head))
    for label, source, links in (
        ("planar10, 1 pin", "planar10", ("tip",)),
        ("humanoid, 4 pins (hands+feet)", "humanoid", HUMANOID_PINS),
    ):
        med, p95, cmed, cp95, pmed, pcmed = bench_step(source, links, args.reps, args.seed, pin)
        print(f"{label:<30}{med:>11.1f}{p95:>8.1f}{cmed:>9.1f}{cp95:>9.1f}"
              f"{pmed:>9.1f}{pcmed:>9.1f}{_ratio(med, pmed):>8}{_ratio(cmed, pcmed):>10}",
              flush=True)
    print("target: <= 0.5x pinocchio's stacked-Jacobian step (same targets) in this run")
    print()
    head = (f"{'full pose (Pin+Orient)':<22}{'dof':>4}{'ok@1e-6':>9}{'median ms':>11}"
            f"{'p95 ms':>8}{'cpu med':>9}{'med iters':>11}{'rtb ms':>9}{'rtb cpu':>9}"
            f"{'rtb ok':>8}{'ratio':>8}{'cpu ratio':>10}")
    print(head)
    print("-" * len(head))
    for label, source, link in CHAINS[3:]:
        r = bench_full_pose(label, source, link, args.n_pose, args.seed, rtb)
        print(f"{r['label']:<22}{r['dof']:>4}{r['ok']:>8.1f}%{r['med_ms']:>11.3f}"
              f"{r['p95_ms']:>8.3f}{r['cpu_med_ms']:>9.3f}{r['iters']:>11.0f}"
              f"{peers.finite(r['rtb_ms']):>9}{peers.finite(r['rtb_cpu_ms']):>9}"
              f"{r['rtb_ok']:>7.1f}%{_ratio(r['med_ms'], r['rtb_ms']):>8}"
              f"{_ratio(r['cpu_med_ms'], r['rtb_cpu_ms']):>10}", flush=True)
    print("ok: within limits, 1e-6 m and 1e-6 rad; targets: ok >= 99.8 %, median <= 2x rtb "
          "ik_LM (full mask) in this run")
    print()
    r = bench_natural_posture(max(20, args.n_pose // 4), args.seed)
    print(f"natural posture (humanoid, feet + right hand above the shoulder): ok {r['ok']:.1f}% "
          f"(pins 1 mm, chest and pelvis within 10 deg; worst turn {r['worst_deg']:.1f} deg), "
          f"median {r['med_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms")
    med, p95 = bench_posture_step(max(200, args.reps // 10), args.seed)
    print(f"one ik_step, humanoid, 4 pins + Posture: median {med:.0f} us, p95 {p95:.0f} us")
    r = bench_crouch(max(20, args.n_pose // 4), args.seed)
    print(f"crouch (humanoid, feet pinned, pelvis 0.15 m lower, then 0.05-0.3 m with a shift): "
          f"ok {r['ok']:.1f}% (every pin within 1 mm; worst {r['worst_mm']:.2g} mm, chest turn "
          f"up to {r['worst_deg']:.1f} deg), median {r['med_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms")
    end = load_average()
    print(f"load at the end {end:.2f}")


if __name__ == "__main__":
    main()
