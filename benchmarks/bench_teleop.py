"""Leader-to-follower latency of ``armik teleop``: the time from a leader servo being moved by hand
to the follower's Goal Position write that follows it, in milliseconds and in stream cycles.

Two simulated buses in processes of their own (``python3 -m sim --hardware koch_leader`` and
``koch_follower``, as ``armik teleop`` starts them), the leader moved through the sim's stdin
(``1:hand:40``); the moment the sim reports the move on its stderr is the start; the end is the
first cycle whose goal for that servo reflects it (``Stream.last_sent``). The stepping is the
one ``armik teleop`` runs (:class:`armik.hardware.teleop.Teleop`, ``STEPS_PER_CYCLE`` steps
per follower period). Target: the median within two cycles.

Run by hand: ``python3 benchmarks/bench_teleop.py [--trials N]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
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
from benchmarks._common import load_average, median_p95  # noqa: E402

HW = ROOT / "armik" / "data" / "hardware"


def start_sim(name: str) -> subprocess.Popen[str]:
    """``python3 -m sim --hardware NAME`` with stdin and stderr as pipes (stdout: the path)."""
    return subprocess.Popen([sys.executable, "-m", "sim", "--hardware", str(HW / f"{name}.toml")],
                            cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, bufsize=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--ticks", type=int, default=40, help="each hand move [ticks]")
    args = ap.parse_args()
    catalog = load_catalog()
    lcfg = load_hardware(HW / "koch_leader.toml", catalog)
    fcfg = load_hardware(HW / "koch_follower.toml", catalog)
    model = armik.load_model("koch")
    mapping = read_teleop_map(fcfg).bind(model, fcfg.path)
    load_before = load_average()
    lsim, fsim = start_sim("koch_leader"), start_sim("koch_follower")
    lat: list[float] = []
    rates: list[float] = []
    try:
        assert lsim.stdout is not None and fsim.stdout is not None and lsim.stderr is not None
        lport, fport = lsim.stdout.readline().strip(), fsim.stdout.readline().strip()
        lsim.stderr.readline()  # "sim: serving ..."
        with Arm(lcfg, catalog, port=lport, retries=5) as leader, \
                Arm(fcfg, catalog, port=fport, retries=5) as follower, \
                Stream(leader, torque=False, lost_after=6) as lstream, \
                Stream(follower, lost_after=6) as fstream:
            llink = HardwareLink(lstream, q_index(lcfg, model), model.dof)
            teleop = Teleop(llink, fstream.command, mapping)
            stop = threading.Event()

            def pump() -> None:
                next_t = time.monotonic()
                while not stop.is_set():
                    teleop.step(time.monotonic())
                    next_t += fstream.period / STEPS_PER_CYCLE
                    stop.wait(max(0.0, next_t - time.monotonic()))

            thread = threading.Thread(target=pump, daemon=True)
            thread.start()
            try:
                sign = 1
                for _ in range(args.trials + 2):  # the first two: warm-up, not counted
                    settled = time.monotonic() + 10.0  # the follower at rest at the last goal
                    last = None
                    while time.monotonic() < settled:
                        now_sent = fstream.last_sent
                        if now_sent is not None and last is not None and \
                                np.array_equal(now_sent, last) and teleop.last is not None and \
                                fstream.sent_goal(teleop.last):
                            break
                        last = None if now_sent is None else now_sent.copy()
                        time.sleep(0.05)
                    before = int(fstream.last_sent[0])
                    lsim.stdin.write(f"1:hand:{sign * args.ticks}\n")  # type: ignore[union-attr]
                    lsim.stdin.flush()  # type: ignore[union-attr]
                    lsim.stderr.readline()  # "sim: servo 1: ..." once the servo has moved
                    t0 = time.monotonic()
                    deadline = t0 + 2.0
                    while int(fstream.last_sent[0]) == before and time.monotonic() < deadline:
                        time.sleep(0.0002)
                    lat.append(time.monotonic() - t0)
                    rates.append(fstream.stats().rate_hz)
                    sign = -sign
            finally:
                stop.set()
                thread.join(timeout=5)
    finally:
        for p in (lsim, fsim):
            if p.poll() is None:
                p.stdin.write("quit\n")  # type: ignore[union-attr]
                p.stdin.flush()  # type: ignore[union-attr]
            p.wait(timeout=10)
    lat = lat[2:]
    rate = float(np.median(rates[2:]))
    period = 1.0 / fcfg.bus.stream_hz
    med, p95 = median_p95(lat, 1e3)
    print(f"load average (1 min) {load_before:.1f} before, {load_average():.1f} after, on "
          f"{os.cpu_count()} cores")
    print(f"leader -> follower goal, {len(lat)} hand moves of {args.ticks} ticks: median "
          f"{med:.1f} ms, p95 {p95:.1f} ms, max {max(lat) * 1e3:.1f} ms")
    print(f"= {med / (period * 1e3):.2f} cycles median ({p95 / (period * 1e3):.2f} p95) of the "
          f"file's {fcfg.bus.stream_hz:g} Hz; the streams measured {rate:.0f} Hz, i.e. "
          f"{med * rate / 1e3:.2f} of their own cycles median (target <= 2)")


if __name__ == "__main__":
    main()
