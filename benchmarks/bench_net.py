"""``armik serve`` on the loopback interface: goal-to-servo latency and state-stream loss.

1. Latency: a client (this process) sends a new goal; the figure is the time until the served
   stream's Sync Write puts it into servo 1's Goal Position register of a sim/ bus (served on a
   pty by a thread of this process, so both ends read the same perf_counter). Goals are sent at
   random phases of the stream cycle and alternate by 0.5 deg (inside the velocity cap, so the
   safety gate never trims them). Target: median within one stream cycle + 2 ms.
2. Loss: the state stream at the file's stream rate (100 Hz for planar3) for ``--seconds``
   (default 60) [s], counted by its sequence numbers on armik's ``state`` key and on the ROS
   ``/joint_states`` key (rmw_zenoh attachment); target: at most 1 % lost.

Run by hand: ``python3 benchmarks/bench_net.py [--seconds 60] [--goals 300]``. Prints figures
and the host's load average; exit status 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from armik import data  # noqa: E402
from armik.hardware.config import load_hardware  # noqa: E402
from armik.hardware.registers import load_catalog  # noqa: E402
from armik.net import ros  # noqa: E402
from armik.net.client import RemoteArm  # noqa: E402
from benchmarks._common import load_average, median_p95, stop_process  # noqa: E402
from sim import SimBus, SimServo  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class GoalWatch:
    """Records (perf_counter, tick) whenever the stream writes servo 1's Goal Position."""

    def __init__(self, servo: SimServo) -> None:
        self.cond = threading.Condition()
        self.writes: list[tuple[float, int]] = []
        orig = servo._apply
        goal_addr = servo._a_goal

        def hooked(address: int, data_: bytes) -> None:
            orig(address, data_)
            if address == goal_addr and len(data_) == 4:
                with self.cond:
                    self.writes.append((time.perf_counter(), struct.unpack("<i", data_)[0]))
                    self.cond.notify_all()

        servo._apply = hooked  # type: ignore[method-assign]

    def wait(self, tick: int, after: float, timeout: float) -> float | None:
        deadline = time.perf_counter() + timeout
        with self.cond:
            while True:
                for t, v in reversed(self.writes):
                    if t < after:
                        break
                    if v == tick:
                        return t
                left = deadline - time.perf_counter()
                if left <= 0:
                    return None
                self.cond.wait(left)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="state-loss run [s]")
    ap.add_argument("--goals", type=int, default=300, help="latency samples")
    args = ap.parse_args()

    catalog = load_catalog()
    cfg = load_hardware(data.builtin_dir("hardware") / "planar3.toml", catalog)
    bus = SimBus([SimServo(s.id, s.model, position=float(s.zero_tick)) for s in cfg.servos],
                 baud=cfg.bus.baud)
    watch = GoalWatch(bus.servo(1))
    period = 1.0 / cfg.bus.stream_hz
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with bus.serve_pty(switch_interval_s=0.0005) as pty:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        srv = subprocess.Popen([sys.executable, "-m", "armik", "serve", "--hardware", "planar3",
                                "--port", pty, "--listen", endpoint, "--retries", "20"],
                               cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
        try:
            return _run(args, endpoint, watch, period, srv)
        finally:
            stop_process(srv)


def _run(args, endpoint, watch, period, srv) -> int:  # type: ignore[no-untyped-def]
    ok = True
    with RemoteArm(endpoint, timeout_s=60.0) as arm:
        assert arm.take_lease() == "", "lease refused"
        arm.wait_present(30)
        arm.send(np.zeros(3))
        assert arm.control("torque", on=True)["ok"]
        arm.wait_torque(True, 30)
        # 1. latency
        lat = []
        missed = 0
        step = np.radians(0.5)
        ticks_per_rad = 4096 / (2 * np.pi)
        for k in range(args.goals):
            q = np.array([step * (k % 2 + 1), 0.0, 0.0])
            tick = round(2048 + q[0] * ticks_per_rad)
            time.sleep(random.uniform(0.02, 0.03))  # a random phase of the 10 ms cycle
            t0 = time.perf_counter()
            arm.send(q)
            t1 = watch.wait(tick, t0, timeout=1.0)
            if t1 is None:
                missed += 1
            else:
                lat.append(t1 - t0)
        med, p95 = median_p95(lat, 1e3)
        target = period * 1e3 + 2.0
        ok &= med <= target
        print(f"goal -> Goal Position over serve (loopback, {1 / period:.0f} Hz stream): median "
              f"{med:.2f} ms, p95 {p95:.2f} ms, max {max(lat) * 1e3:.2f} ms over {len(lat)} "
              f"goals ({missed} not seen within 1 s); target median <= {target:.1f} ms "
              f"[{'ok' if med <= target else 'MISSED'}]")

        # 2. state loss, armik key and ROS key
        seqs: list[int] = []
        ros_seqs: list[int] = []
        gaps: list[float] = []
        last = [0.0]

        def on_state(st) -> None:  # type: ignore[no-untyped-def]
            now = time.perf_counter()
            if last[0]:
                gaps.append(now - last[0])
            last[0] = now
            seqs.append(st.seq)

        def on_ros(sample) -> None:  # type: ignore[no-untyped-def]
            att = sample.attachment
            if att is not None:
                ros_seqs.append(ros.parse_attachment(bytes(att)).seq)

        key = ros.topic_key(0, "/joint_states", ros.JOINT_STATE)
        sub = arm._session.declare_subscriber(key, on_ros)
        time.sleep(0.5)
        arm.on_state = on_state
        time.sleep(args.seconds)
        arm.on_state = None
        sub.undeclare()
        for name, s in (("armik state", seqs), ("ROS /joint_states", ros_seqs)):
            if len(s) < 2:
                print(f"{name}: {len(s)} samples received")
                ok = False
                continue
            expected = s[-1] - s[0] + 1
            lost = expected - len(set(s))
            share = 100.0 * lost / expected
            ok &= share <= 1.0
            print(f"{name}: {len(set(s))} of {expected} samples over {args.seconds:g} s "
                  f"({len(set(s)) / args.seconds:.1f} Hz), lost {lost} = {share:.2f} % "
                  f"[{'ok' if share <= 1.0 else 'MISSED'}]")
        gm, gp = median_p95(gaps, 1e3)
        print(f"state inter-arrival: median {gm:.2f} ms, p95 {gp:.2f} ms, max "
              f"{max(gaps) * 1e3:.1f} ms")
        arm.control("torque", on=False)
    print(f"load average {load_average():.2f} on {os.cpu_count()} cores")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
