"""Cycles per second of (sync write goal + sync read present) with the real dynamixel-sdk
against sim/: over the pty, in process, and with wire timing at 1 and 4 Mbps (Return Delay
Time 0 and the factory 250 = 500 us), next to the computed wire-time limit.

Run by hand: ``python3 benchmarks/bench_sim.py [--seconds S]``; narrow it with
``--servos 4 --baud 4000000 --rdt 0 --transport "pty proc"`` (each repeatable) and repeat
each configuration ``--runs`` times (one row per run: on a shared host the figures of one run
say little). The host's load average is printed with the table. Transports: in-process port;
pty served by a thread of this process (default, and with a 0.5 ms GIL switch interval);
pty served by ``python3 -m sim`` in its own process. Figures: medians and p95 of
per-cycle times from one run; "med/comp" = measured median cycle time / computed wire time
(target with wire timing: within 15 %), "min/comp" the same for the fastest cycle (what the
emulation gives when the shared machine does not preempt the host).

``--starvation S`` instead measures what the tests' in-process servers suffer: the pty served
by a thread of this process (no wire timing, 1 Mbps, 4 servos), one sync write + sync read
every 2 ms for S seconds, with the SDK's own busy-polling PortHandler and with a port whose
empty read waits in select() (tests/sim's fixtures); timed-out cycles in percent. Start CPU
hogs beside it to see the difference (``timeout 600 python3 -c 'while 1: pass' &``).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dynamixel_sdk as dxl  # noqa: E402

from benchmarks._common import load_average  # noqa: E402
from sim import SimBus, SimServo  # noqa: E402

GOAL, PRESENT, L = 116, 132, 4


def computed_cycle_s(n: int, baud: int, rdt_units: int) -> float:
    """Wire time of one cycle: sync write + sync read instruction + n status packets [s]."""
    sync_write = 14 + n * (1 + L)
    sync_read = 14 + n
    status = n * (11 + L)
    return (sync_write + sync_read + status) * 10 / baud + n * rdt_units * 2e-6


def sync_groups(port: Any, ids: list[int]) -> tuple[Any, Any]:
    """The cycle's sync write (goal 2048 for each of ``ids``) and sync read (present)."""
    ph = dxl.PacketHandler(2.0)
    sw = dxl.GroupSyncWrite(port, ph, GOAL, L)
    sr = dxl.GroupSyncRead(port, ph, PRESENT, L)
    for i in ids:
        sw.addParam(i, list((2048).to_bytes(4, "little")))
        sr.addParam(i)
    return sw, sr


def run_cycles(port: Any, ids: list[int], seconds: float) -> tuple[list[float], int]:
    sw, sr = sync_groups(port, ids)
    times: list[float] = []
    failures = 0
    goal = 2048
    for _ in range(20):  # warm up
        sw.txPacket()
        sr.txRxPacket()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        goal = 2048 + (goal - 2047) % 200
        for i in ids:
            sw.changeParam(i, list(goal.to_bytes(4, "little")))
        t0 = time.perf_counter()
        sw.txPacket()
        result = sr.txRxPacket()
        t1 = time.perf_counter()
        if result == dxl.COMM_SUCCESS:
            times.append(t1 - t0)
        else:  # a timed-out cycle: left out; flush its late replies before the next one
            failures += 1
            time.sleep(0.05)
            port.clearPort()
    return times, failures


class WaitingPort(dxl.PortHandler):  # type: ignore[misc]
    """The SDK's PortHandler whose empty read waits up to 1 ms in select() (the GIL released)
    instead of returning at once; the same as tests/sim's ``WaitingPort``."""

    def readPort(self, length: int) -> bytes:  # noqa: N802 - PortHandler's name; the SDK calls it
        data: bytes = self.ser.read(length)
        if not data and select.select([self.ser.fd], [], [], 0.001)[0]:
            data = self.ser.read(length)
        return data


def starvation(client: str, seconds: float) -> tuple[int, int, list[float]]:
    """Cycles, timed-out cycles and the answered cycles' times [s] of a 2 ms-paced loop
    against a pty served by a thread of this process, with ``client`` = "busy-poll" (the
    SDK's PortHandler) or "waiting" (:class:`WaitingPort`)."""
    ids = [1, 2, 3, 4]
    bus = SimBus([SimServo(i, "XM430-W350") for i in ids], baud=1_000_000, log_limit=1000)
    times: list[float] = []
    failures = 0
    with bus.serve_pty() as path:
        port = (WaitingPort if client == "waiting" else dxl.PortHandler)(path)
        port.openPort()
        port.setBaudRate(1_000_000)
        sw, sr = sync_groups(port, ids)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t0 = time.perf_counter()
            sw.txPacket()
            result = sr.txRxPacket()
            if result == dxl.COMM_SUCCESS:
                times.append(time.perf_counter() - t0)
            else:
                failures += 1
                time.sleep(0.05)
                port.clearPort()
            time.sleep(0.002)
        port.closePort()
    return len(times) + failures, failures, times


def main_starvation(seconds: float, runs: int) -> None:
    """Print the starvation rows, the two clients alternating ``runs`` times."""
    load_before = load_average()
    rows = []
    for _ in range(max(1, runs)):
        for client in ("busy-poll", "waiting"):
            rows.append((client, *starvation(client, seconds)))
    print(f"load average (1 min) {load_before:.1f} before, {load_average():.1f} after, on "
          f"{os.cpu_count()} cores; pty served by a thread, 1 Mbps, no wire timing, 4 servos")
    print(f"{'client':<10} {'cycles':>7} {'timeouts':>8} {'%':>6} {'median ms':>9} "
          f"{'p99 ms':>7} {'max ms':>7}")
    for client, cycles, failed, times in rows:
        times.sort()
        p99 = times[int(0.99 * (len(times) - 1))] if times else math.nan
        print(f"{client:<10} {cycles:7d} {failed:8d} {100 * failed / max(1, cycles):6.2f} "
              f"{statistics.median(times) * 1e3 if times else math.nan:9.2f} "
              f"{p99 * 1e3:7.2f} {times[-1] * 1e3 if times else math.nan:7.2f}")


def bench_process(n: int, baud: int, rdt: int, wire: bool, seconds: float
                  ) -> tuple[list[float], int]:
    """The sim in its own process (``python3 -m sim``), as armik's SimProcess runs it."""
    ids = list(range(1, n + 1))
    cmd = [sys.executable, "-m", "sim", "--baud", str(baud), "--return-delay", str(rdt)]
    cmd += [a for i in ids for a in ("--servo", f"{i}:XM430-W350")]
    if wire:
        cmd.append("--wire-timing")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        port = dxl.PortHandler(path)
        port.openPort()
        port.setBaudRate(baud)
        ph = dxl.PacketHandler(2.0)
        for i in ids:
            ph.write1ByteTxRx(port, i, 64, 1)
        result = run_cycles(port, ids, seconds)
        port.closePort()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=10)
    return result


def bench(transport: str, n: int, baud: int, rdt: int, wire: bool, seconds: float
          ) -> tuple[float, float, float, int]:
    if transport == "pty proc":
        times, failed = bench_process(n, baud, rdt, wire, seconds)
        times.sort()
        return statistics.median(times), times[int(0.95 * (len(times) - 1))], times[0], failed
    ids = list(range(1, n + 1))
    servos = [SimServo(i, "XM430-W350") for i in ids]
    for s in servos:
        s.write_register("Return Delay Time", rdt)
        s.write_register("Torque Enable", 1)
    bus = SimBus(servos, baud=baud, wire_timing=wire, log_limit=1000)
    if transport.startswith("pty"):
        si = 0.0005 if transport == "pty si" else None
        with bus.serve_pty(switch_interval_s=si) as path:
            port = dxl.PortHandler(path)
            port.openPort()
            port.setBaudRate(baud)
            times, failed = run_cycles(port, ids, seconds)
            port.closePort()
    else:
        port = bus.in_process_port(clock=time.monotonic)
        port.setBaudRate(baud)
        times, failed = run_cycles(port, ids, seconds)
    times.sort()
    return statistics.median(times), times[int(0.95 * (len(times) - 1))], times[0], failed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="per configuration")
    ap.add_argument("--runs", type=int, default=1, help="runs of each configuration")
    ap.add_argument("--servos", type=int, action="append", help="servo count (4, 12)")
    ap.add_argument("--baud", type=int, action="append", help="1000000 and/or 4000000")
    ap.add_argument("--rdt", type=int, action="append", help="Return Delay Time (0, 250)")
    ap.add_argument("--transport", action="append",
                    help="in-process, pty, pty si, pty proc")
    ap.add_argument("--starvation", type=float, metavar="S",
                    help="only the in-process starvation probe, S seconds per run")
    args = ap.parse_args()
    if args.starvation:
        main_starvation(args.starvation, args.runs)
        return
    rows = []
    load_before = load_average()
    for n in args.servos or (4, 12):
        configs = [("in-process", 1_000_000, 0, False), ("pty", 1_000_000, 0, False),
                   ("pty si", 1_000_000, 0, False), ("pty proc", 1_000_000, 0, False)]
        for transport in ("in-process", "pty", "pty si", "pty proc"):
            for baud in (1_000_000, 4_000_000):
                for rdt in (0, 250):
                    configs.append((transport, baud, rdt, True))
        if args.baud or args.rdt:  # a narrowed run is about wire timing
            configs = [c for c in configs if c[3] and (not args.baud or c[1] in args.baud)
                       and (not args.rdt or c[2] in args.rdt)]
        if args.transport:
            configs = [c for c in configs if c[0] in args.transport]
        for transport, baud, rdt, wire in configs:
            for _ in range(max(1, args.runs)):
                med, p95, best, failed = bench(transport, n, baud, rdt, wire, args.seconds)
                comp = computed_cycle_s(n, baud, rdt)
                rows.append((transport, n, baud, rdt, wire, med, p95, best, comp, failed))
    print(f"load average (1 min) {load_before:.1f} before, {load_average():.1f} after, on "
          f"{os.cpu_count()} cores")
    head = (f"{'transport':<11} {'n':>3} {'baud':>8} {'RDT':>4} {'wire':>5} "
            f"{'cycles/s':>9} {'median ms':>9} {'p95 ms':>7} {'min ms':>7} {'limit/s':>8} "
            f"{'med/comp':>8} {'min/comp':>8} {'fail':>4}")
    print(head)
    print("-" * len(head))
    for transport, n, baud, rdt, wire, med, p95, best, comp, failed in rows:
        ratios = f"{med / comp:8.2f} {best / comp:8.2f}" if wire else f"{'-':>8} {'-':>8}"
        print(f"{transport:<11} {n:>3} {baud:>8} {rdt:>4} {'on' if wire else 'off':>5} "
              f"{1 / med:9.0f} {med * 1e3:9.3f} {p95 * 1e3:7.3f} {best * 1e3:7.3f} "
              f"{1 / comp:8.0f} {ratios} {failed:4d}")
    print("\nfail = timed-out cycles (the SDK's ~34 ms), left out of the figures (the port is")
    print("flushed after each).")
    print("limit/s = 1 / computed wire time; RDT in 2 us units (250 = factory 500 us).")
    print("pty = served by a thread in this process; pty si = same with a 0.5 ms GIL switch")
    print("interval; pty proc = python3 -m sim in its own process.")


if __name__ == "__main__":
    main()
