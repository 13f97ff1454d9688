"""The reply timeout on a busy host: a reply that has arrived is read, not reported as a silent
servo (:meth:`armik.hardware.port.ExclusivePort.isPacketTimeout`), and the in-process sim says
when a late reply is its own fault (:meth:`sim.transport.PtyServer.owes_reply`)."""

from __future__ import annotations

import errno
import os
import time

import pytest

from armik.hardware.port import LATE_READ_MS, PTY_TIMEOUT_MS, ExclusivePort, is_pty
from sim.bus import SimBus
from sim.servo import SimServo
from sim.transport import PtyServer, serving

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    port = ExclusivePort(os.ttyname(slave))
    port.baudrate = 1_000_000
    assert port.setupPort(0)
    yield master, port
    port.closePort()
    os.close(slave)
    os.close(master)


def test_bytes_that_arrived_are_no_timeout_until_read(pty_pair):
    master, port = pty_pair
    port.setPacketTimeoutMillis(5)
    time.sleep(0.02)  # the host was away past the timeout ...
    assert port.getTimeSinceStart() > port.packet_timeout
    os.write(master, b"\xff\xff\xfd\x00")  # ... while the reply arrived
    deadline = time.monotonic() + 10
    while not port.ser.in_waiting and time.monotonic() < deadline:
        time.sleep(0.001)
    assert port.isPacketTimeout() is False  # read it first
    assert port.readPort(16) == b"\xff\xff\xfd\x00"
    assert port.isPacketTimeout() is True  # nothing more came: out of time now
    assert port.packet_timeout == 0  # as the SDK's own test leaves it


def test_nothing_waiting_is_a_timeout_and_waiting_bytes_are_capped(pty_pair):
    master, port = pty_pair
    port.setPacketTimeoutMillis(5)
    time.sleep(0.02)
    assert port.isPacketTimeout() is True
    # bytes that keep waiting are read for at most LATE_READ_MS past the timeout
    os.write(master, b"\x00")
    port.setPacketTimeoutMillis(1)
    port.packet_start_time -= LATE_READ_MS + 10  # [ms] started long ago
    assert port.isPacketTimeout() is True


def _bus() -> SimBus:
    return SimBus([SimServo(1, "XL430-W250")], baud=1_000_000)


def test_the_sim_owes_a_reply_until_the_exchange_is_through_and_not_when_idle():
    server = PtyServer(_bus())
    path = server.start()
    ping = bytes.fromhex("fffffd00010300011" "94e")
    try:
        assert serving(path) is server
        assert server.owes_reply() is False  # idle: a client's wait would be a real timeout
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            # written by the client, not yet through the kernel's pty queue (as a loaded host
            # leaves it): owed
            server.client_wrote(len(ping))
            assert server.owes_reply() is True
            with server.bus._lock:  # arrived, but the serving thread is kept from answering
                os.write(fd, ping)
                time.sleep(0.01)
                assert server.owes_reply() is True
            deadline = time.monotonic() + 10  # served now: the ping's status comes back
            got = b""
            while (len(got) < 7 or len(got) < 7 + got[5] + (got[6] << 8)) \
                    and time.monotonic() < deadline:
                time.sleep(0.002)
                try:
                    got += os.read(fd, 64)
                except BlockingIOError:
                    pass
            assert got[:5] == b"\xff\xff\xfd\x00\x01" and got[7] == 0x55  # a status
            while server.bytes_out < len(got) and time.monotonic() < deadline:
                time.sleep(0.002)  # the server counts a write once os.write has returned
            assert server.bytes_out == len(got) and server.owes_reply() is True  # not taken yet
            server.client_took(len(got))
            assert server.owes_reply() is False  # through: nothing is owed
            server.client_wrote(len(ping))  # another ping, whose status the client drops
            os.write(fd, ping)
            deadline = time.monotonic() + 10
            while server.bytes_out == len(got) and time.monotonic() < deadline:
                time.sleep(0.002)
            server.client_flushed()
            assert server.owes_reply() is False
        finally:
            os.close(fd)
    finally:
        server.stop()
    assert serving(path) is None and server.owes_reply() is False


def test_stop_unplugs_at_once_even_while_the_serving_thread_is_busy():
    bus = _bus()
    server = PtyServer(bus)
    port = ExclusivePort(server.start())
    port.baudrate = 1_000_000
    assert port.setupPort(0)
    try:
        with bus._lock:  # the serving thread is kept from answering
            assert port.writePort(bytes.fromhex("fffffd00010300011" "94e")) == 10
            time.sleep(0.01)
            server.unplug()
            # the serving thread has not run since, and the port is already gone: the read
            # fails as on a pulled USB adapter (EIO), instead of timing out like a silent servo
            with pytest.raises(OSError) as err:
                port.readPort(16)
            assert err.value.errno == errno.EIO
    finally:
        server.stop()
        port.closePort()


def test_a_pty_gets_a_longer_reply_timeout_and_a_scan_its_own(pty_pair):
    _master, port = pty_pair
    assert port.pty
    port.setPacketTimeout(14)
    assert port.packet_timeout == PTY_TIMEOUT_MS  # the SDK's own is ~34 ms
    port.timeout_override_ms = 3.0  # a scan's tight probe still sets its own
    port.setPacketTimeout(14)
    assert port.packet_timeout == 3.0
    port.timeout_override_ms = None
    port.pty = False  # a USB adapter: the SDK's 2 x 16 ms latency timer + the bytes + 2 ms
    port.setPacketTimeout(14)
    assert 30 < port.packet_timeout < 40


def test_only_a_pseudo_terminal_is_a_pty(tmp_path):
    master, slave = os.openpty()
    r, w = os.pipe()
    f = os.open(tmp_path / "file", os.O_CREAT | os.O_RDWR)
    null = os.open(os.devnull, os.O_RDONLY)
    try:
        assert is_pty(slave)
        assert not is_pty(r) and not is_pty(f) and not is_pty(null)
    finally:
        for fd in (master, slave, r, w, f, null):
            os.close(fd)


def test_bytes_dropped_without_a_word_are_not_owed_for_ever(monkeypatch):
    from sim import transport

    monkeypatch.setattr(transport, "IN_FLIGHT_S", 0.05)
    server = PtyServer(_bus())
    server.start()
    try:
        server.client_wrote(10)  # bytes that never arrive (a client that says it wrote them)
        assert server.owes_reply() is True  # in flight, for now
        time.sleep(0.1)
        assert server.owes_reply() is False  # long past any pty delay: not the sim's fault
    finally:
        server.stop()
