"""Shared helpers for tests/sim (imported by conftest and the test modules)."""

from __future__ import annotations

import select
import time

import pytest

from sim import SimBus, SimServo

dxl = pytest.importorskip("dynamixel_sdk")

IDS = (1, 2, 3, 4)
MODELS = ("XM430-W350", "XL430-W250", "XL330-M288", "XM430-W350")


class WaitingPort(dxl.PortHandler):  # type: ignore[misc,name-defined]
    """The SDK's PortHandler, except that a read finding nothing waits up to 1 ms in select()
    for a byte instead of returning at once.

    The SDK polls ``readPort`` in a tight Python loop until its reply is complete. When the sim
    serves the pty from a thread of the same process (``bus.serve_pty()``), that loop holds the
    GIL the server needs to read the instruction and answer: Python hands it over only once a
    switch interval (5 ms) has passed per hand-over, and on a loaded host, where the polling
    thread is also preempted while holding it, replies missed the SDK's ~34 ms timeout
    (``benchmarks/bench_sim.py --starvation``, two CPU hogs, load 7-11: 6-33 % of cycles
    timed out with the SDK's port, 0-0.17 % with this one). select() releases the GIL until a
    byte arrives, as a blocking driver would; framing, CRC and timeouts stay the SDK's.
    ``test_sim_cli`` keeps the SDK's own PortHandler against a sim in its own process."""

    def readPort(self, length: int) -> bytes:  # noqa: N802 - PortHandler's name; the SDK calls it
        data: bytes = super().readPort(length)
        if not data and select.select([self.ser.fd], [], [], 0.001)[0]:
            data = super().readPort(length)
        return data


def make_bus(**kw: object) -> SimBus:
    servos = [SimServo(i, m, position=1000.0 + 100 * i) for i, m in zip(IDS, MODELS)]
    return SimBus(servos, **kw)  # type: ignore[arg-type]


class Sdk:
    """The real SDK's port + packet handler on a sim bus."""

    def __init__(self, bus: SimBus, port: object) -> None:
        self.bus = bus
        self.port = port
        self.raw = dxl.PacketHandler(2.0)  # no retries: for timeout / fault tests
        self.ph = Retrying(self.raw)




def ok(fn, *args, attempts: int = 3):  # type: ignore[no-untyped-def]
    """Call an SDK transaction until it returns COMM_SUCCESS (at most ``attempts`` times).

    The SDK's fixed ~34 ms timeout can expire when the shared test machine starves the
    server thread; tests that are not about timeouts retry instead of flaking. Returns the
    SDK's own return value (tuple or int)."""
    port = args[0] if args and hasattr(args[0], "getBytesAvailable") else getattr(
        getattr(fn, "__self__", None), "port", None)
    for k in range(attempts):
        out = fn(*args)
        if result_of(out) == dxl.COMM_SUCCESS:
            return out
        if port is not None and k + 1 < attempts:
            settle(port)
    return out


def settle(port, quiet_s: float = 0.1, limit_s: float = 3.0) -> None:  # type: ignore[no-untyped-def]
    """After a timeout, wait until no byte has arrived for ``quiet_s``: the late status of the
    failed try lands now, and the next transaction's flush drops it, instead of it landing
    mid-retry and being parsed as the retry's answer (wrong length: wrong data or IndexError)."""
    seen, since, t0 = -1, time.monotonic(), time.monotonic()
    while time.monotonic() - since < quiet_s and time.monotonic() - t0 < limit_s:
        n = port.getBytesAvailable()
        if n != seen:
            seen, since = n, time.monotonic()
        time.sleep(0.002)


def result_of(out):  # type: ignore[no-untyped-def]
    """The COMM_* result inside whatever an SDK call returned."""
    if isinstance(out, int):
        return out
    if len(out) == 3:  # ping, readNByteTxRx: (value, result, error)
        return out[1]
    return out[1] if isinstance(out[0], dict) else out[0]  # broadcastPing | writeTxRx


class Retrying:
    """A PacketHandler whose ``*TxRx`` / ``ping`` calls retry a timeout (see :func:`ok`)."""

    def __init__(self, ph: object) -> None:
        self._ph = ph

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        attr = getattr(self._ph, name)
        if callable(attr) and (name.endswith("TxRx") or name == "ping"):
            return lambda *a: ok(attr, *a)
        return attr
