"""Leader-to-follower latency of ``armik teleop``: the time from a leader servo being moved by hand
to the follower's Goal Position write that follows it, in milliseconds and in stream cycles,
with the follower on this computer and served by ``armik serve`` (loopback).

The leader: a simulated bus in a process of its own (``python3 -m sim --hardware koch_leader``,
as ``armik teleop`` starts it), moved through the sim's stdin (``1:hand:40``); the moment the
sim reports the move on its stderr is the start. The stepping is the one ``armik teleop`` runs
(:class:`armik.hardware.teleop.Teleop`, ``STEPS_PER_CYCLE`` steps per follower period).

- local: the follower's sim in a process of its own, its Stream here; the end is the first
  cycle whose goal for that servo reflects the move (``Stream.last_sent``).
- remote: the follower's sim bus served on a pty by a thread of this process, driven by
  ``armik serve --hardware koch_follower`` in another process; teleop sends the goals through
  :class:`armik.net.client.RemoteArm` (``--follower-remote``); the end is the server's Sync
  Write putting a new value into servo 1's Goal Position register (both ends read this
  process's clock).

Target: the median within two cycles in both. Run by hand:
``python3 benchmarks/bench_teleop.py [--trials N] [--case local|remote|both]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import armik  # noqa: E402
from armik.hardware.arm import Arm  # noqa: E402
from armik.hardware.config import load_hardware, q_index  # noqa: E402
from armik.hardware.link import HardwareLink  # noqa: E402
from armik.hardware.registers import load_catalog  # noqa: E402
from armik.hardware.stream import Stream  # noqa: E402
from armik.hardware.teleop import STEPS_PER_CYCLE, Teleop, read_teleop_map  # noqa: E402
from armik.net.client import RemoteArm  # noqa: E402
from benchmarks._common import load_average, median_p95, stop_process  # noqa: E402
from benchmarks.bench_net import GoalWatch, free_port  # noqa: E402
from sim import SimBus, SimServo  # noqa: E402

HW = ROOT / "armik" / "data" / "hardware"


def start_sim(name: str) -> subprocess.Popen[str]:
    """``python3 -m sim --hardware NAME`` with stdin and stderr as pipes (stdout: the path)."""
    return subprocess.Popen([sys.executable, "-m", "sim", "--hardware", str(HW / f"{name}.toml")],
                            cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, bufsize=1)


def stop_sim(p: subprocess.Popen[str]) -> None:
    if p.poll() is None:
        p.stdin.write("quit\n")  # type: ignore[union-attr]
        p.stdin.flush()  # type: ignore[union-attr]
    p.wait(timeout=10)


class Pump:
    """Steps ``teleop`` ``STEPS_PER_CYCLE`` times a follower period in a thread (as
    ``armik teleop`` does) while in its ``with`` block."""

    def __init__(self, teleop: Teleop, period: float) -> None:
        self.teleop, self.period = teleop, period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            self.teleop.step(time.monotonic())
            next_t += self.period / STEPS_PER_CYCLE
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def __enter__(self) -> Pump:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def hand_moves(args: argparse.Namespace, lsim: subprocess.Popen[str],
               settled: Callable[[], bool], goal_now: Callable[[], int],
               changed: Callable[[int, float], float | None], clock: Callable[[], float]
               ) -> list[float]:
    """``args.trials`` (+2 warm-up) hand moves of the leader's servo 1, alternating sign: each
    waits for the follower to settle (``settled``), notes its goal (``goal_now``), moves the
    leader and measures until ``changed(before, t0)`` (the time of the first new goal)."""
    lat: list[float] = []
    sign = 1
    for _ in range(args.trials + 2):  # the first two: warm-up, not counted
        deadline = time.monotonic() + 10.0
        while not settled() and time.monotonic() < deadline:
            time.sleep(0.05)
        before = goal_now()
        lsim.stdin.write(f"1:hand:{sign * args.ticks}\n")  # type: ignore[union-attr]
        lsim.stdin.flush()  # type: ignore[union-attr]
        lsim.stderr.readline()  # type: ignore[union-attr]  # "sim: servo 1: ..." once moved
        t0 = clock()
        t1 = changed(before, t0)
        lat.append((t1 if t1 is not None else clock()) - t0)
        sign = -sign
    return lat[2:]


def local_case(args, catalog, lcfg, fcfg, model, mapping, lsim,  # type: ignore[no-untyped-def]
               lport) -> tuple[list[float], float]:
    fsim = start_sim("koch_follower")
    try:
        assert fsim.stdout is not None
        fport = fsim.stdout.readline().strip()
        with Arm(lcfg, catalog, port=lport, retries=5) as leader, \
                Arm(fcfg, catalog, port=fport, retries=5) as follower, \
                Stream(leader, torque=False, lost_after=6) as lstream, \
                Stream(follower, lost_after=6) as fstream:
            llink = HardwareLink(lstream, q_index(lcfg, model), model.dof)
            teleop = Teleop(llink, fstream.command, mapping)
            last: list[np.ndarray | None] = [None]
            rates: list[float] = []

            def settled() -> bool:
                now_sent = fstream.last_sent
                ok = (now_sent is not None and last[0] is not None
                      and np.array_equal(now_sent, last[0]) and teleop.last is not None
                      and fstream.sent_goal(teleop.last))
                last[0] = None if now_sent is None else now_sent.copy()
                return ok

            def changed(before: int, t0: float) -> float | None:
                deadline = t0 + 2.0
                while int(fstream.last_sent[0]) == before and time.monotonic() < deadline:
                    time.sleep(0.0002)
                rates.append(fstream.stats().rate_hz)
                return time.monotonic()

            with Pump(teleop, fstream.period):
                lat = hand_moves(args, lsim, settled,
                                 lambda: int(fstream.last_sent[0]), changed, time.monotonic)
            return lat, float(np.median(rates[2:]))
    finally:
        stop_sim(fsim)


def remote_case(args, catalog, lcfg, fcfg, model, mapping, lsim,  # type: ignore[no-untyped-def]
                lport) -> tuple[list[float], float]:
    bus = SimBus([SimServo(s.id, s.model, position=float(s.zero_tick)) for s in fcfg.servos],
                 baud=fcfg.bus.baud)
    watch = GoalWatch(bus.servo(1))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with bus.serve_pty(switch_interval_s=0.0005) as pty:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        srv = subprocess.Popen([sys.executable, "-m", "armik", "serve", "--hardware",
                                "koch_follower", "--port", pty, "--listen", endpoint,
                                "--retries", "20"], cwd=ROOT, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            with Arm(lcfg, catalog, port=lport, retries=5) as leader, \
                    Stream(leader, torque=False, lost_after=6) as lstream, \
                    RemoteArm(endpoint, timeout_s=60.0) as arm:
                assert arm.take_lease() == "", "lease refused"
                arm.wait_present(30)
                llink = HardwareLink(lstream, q_index(lcfg, model), model.dof)
                teleop = Teleop(llink, arm.send, mapping)
                rates: list[float] = []

                def settled() -> bool:  # the last 20 writes (0.2 s) all the same goal
                    with watch.cond:
                        tail = [v for _, v in watch.writes[-20:]]
                    return len(tail) == 20 and len(set(tail)) == 1

                def goal_now() -> int:
                    with watch.cond:
                        return watch.writes[-1][1]

                def changed(before: int, t0: float) -> float | None:
                    deadline = time.perf_counter() + 2.0
                    with watch.cond:
                        while True:
                            for t, v in watch.writes[-50:]:
                                if t >= t0 and v != before:
                                    st = arm.state()
                                    rates.append(np.nan if st is None else st.rate_hz)
                                    return t
                            left = deadline - time.perf_counter()
                            if left <= 0:
                                return None
                            watch.cond.wait(left)

                with Pump(teleop, arm.period):
                    deadline = time.monotonic() + 5.0
                    while teleop.last is None and time.monotonic() < deadline:
                        time.sleep(0.01)
                    assert arm.control("torque", on=True)["ok"]
                    arm.wait_torque(True, 30)
                    lat = hand_moves(args, lsim, settled, goal_now, changed,
                                     time.perf_counter)
                return lat, float(np.nanmedian(rates[2:]))
        finally:
            stop_process(srv)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--ticks", type=int, default=40, help="each hand move [ticks]")
    ap.add_argument("--case", choices=("local", "remote", "both"), default="both")
    args = ap.parse_args()
    catalog = load_catalog()
    lcfg = load_hardware(HW / "koch_leader.toml", catalog)
    fcfg = load_hardware(HW / "koch_follower.toml", catalog)
    model = armik.load_model("koch")
    mapping = read_teleop_map(fcfg).bind(model, fcfg.path)
    period = 1.0 / fcfg.bus.stream_hz
    load_before = load_average()
    lsim = start_sim("koch_leader")
    results = []
    try:
        assert lsim.stdout is not None and lsim.stderr is not None
        lport = lsim.stdout.readline().strip()
        lsim.stderr.readline()  # "sim: serving ..."
        cases = ("local", "remote") if args.case == "both" else (args.case,)
        for case in cases:
            run = local_case if case == "local" else remote_case
            lat, rate = run(args, catalog, lcfg, fcfg, model, mapping, lsim, lport)
            results.append((case, lat, rate))
    finally:
        stop_sim(lsim)
    print(f"load average (1 min) {load_before:.1f} before, {load_average():.1f} after, on "
          f"{os.cpu_count()} cores")
    for case, lat, rate in results:
        med, p95 = median_p95(lat, 1e3)
        where = ("follower here" if case == "local" else
                 "follower served by armik serve (loopback)")
        print(f"{case:6s} ({where}): leader -> follower goal, {len(lat)} hand moves of "
              f"{args.ticks} ticks: median {med:.1f} ms, p95 {p95:.1f} ms, max "
              f"{max(lat) * 1e3:.1f} ms")
        print(f"       = {med / (period * 1e3):.2f} cycles median ({p95 / (period * 1e3):.2f} "
              f"p95) of the file's {fcfg.bus.stream_hz:g} Hz; the stream measured {rate:.0f} "
              f"Hz, i.e. {med * rate / 1e3:.2f} of its own cycles median (target <= 2)")


if __name__ == "__main__":
    main()
